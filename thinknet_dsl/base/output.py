"""Where tnetc writes its outputs: each path checked before the work that fills it, each file written whole.

An output is never written through what a repository may have planted: an existing symlink,
FIFO, device or folder where a file goes (or anything but a real folder where a folder goes) is
refused with `FileRefused`, as is a path under a file. Files go through `fileio.write_atomic` (a
unique temporary beside the target, with the permissions an ordinary write gives, then a rename:
concurrent writers never clash, the last one wins whole).
"""

from __future__ import annotations

import errno
import os
import stat
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from thinknet_dsl.base.fileio import FileRefused, check_writable, kind_of, write_atomic


def _kind(mode: int) -> str:
    return "a file" if stat.S_ISREG(mode) else kind_of(mode)


def _check_parents(path: Path) -> None:
    """Refuse `path` when its nearest existing ancestor is not a folder (it could never be made)."""
    for ancestor in path.parents:
        try:
            mode = os.stat(ancestor).st_mode
        except (FileNotFoundError, NotADirectoryError):
            if os.path.islink(ancestor):
                raise FileRefused(errno.ENOTDIR, f"`{ancestor}` is a broken symbolic link", str(path)) from None
            continue
        if not stat.S_ISDIR(mode):
            raise FileRefused(errno.ENOTDIR, f"`{ancestor}` is {_kind(mode)}, not a folder", str(path))
        return


def check_file(path: str | Path) -> None:
    """Raise `FileRefused` unless `path` can be written as a file: absent or a regular file, under a folder."""
    path = Path(path)
    _check_parents(path)
    check_writable(path)


def check_folder(path: str | Path) -> None:
    """Raise `FileRefused` unless `path` can be an output folder: absent or a folder (not a link to one)."""
    path = Path(path)
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        _check_parents(path)
        return
    if not stat.S_ISDIR(mode):
        raise FileRefused(errno.ENOTDIR, f"it is {_kind(mode)}; remove it or choose another output folder", str(path))


@contextmanager
def _naming(path: Path) -> Iterator[None]:
    """An `OSError` raised inside names `path`, the output, not (say) the temporary file beside it."""
    try:
        yield
    except OSError as error:
        if error.filename == str(path):
            raise
        raise type(error)(error.errno, error.strerror or str(error), str(path)) from error


def make_folder(path: str | Path) -> Path:
    """`path` made (with its parents) as an output folder, after `check_folder`."""
    path = Path(path)
    with _naming(path):
        check_folder(path)
        path.mkdir(parents=True, exist_ok=True)
    return path


def write_file(path: str | Path, data: str | bytes) -> None:
    """Write `data` (text as UTF-8) to `path` whole, after `check_file`; missing folders are made."""
    path = Path(path)
    with _naming(path):
        check_file(path)
        write_atomic(path, data)


def cannot_write(path: str | Path, error: OSError) -> str:
    """The message for an output that could not be written: the path, why, and what to do."""
    reason = error.strerror or str(error)
    advice = "" if isinstance(error, FileRefused) else "; check the path and its permissions, or choose another"
    return f"cannot write `{path}`: {reason}{advice}"
