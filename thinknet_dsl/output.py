"""Where tnetc writes its outputs: each path checked before the work that fills it, each file written whole.

An output is never written through what a repository may have planted: an existing symlink,
FIFO, device or folder where a file goes (or anything but a real folder where a folder goes) is
refused with `FileRefused`, as is a path under a file. Files go through `fileio.write_atomic` (a
unique temporary beside the target, then a rename: concurrent writers never clash, the last one
wins whole) and then get the permissions an ordinary write gives: those of the file replaced, or
`0666` less the umask for a new one (`write_atomic`'s temporary is private, `0600`).
"""

from __future__ import annotations

import errno
import functools
import os
import stat
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from thinknet_dsl.fileio import FileRefused, check_writable, write_atomic
from thinknet_dsl.fileio import _kind as _special_kind

_NO_FOLLOW = os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)


def _kind(mode: int) -> str:
    return "a file" if stat.S_ISREG(mode) else _special_kind(mode)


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


@functools.cache
def _umask() -> int:
    # Read by setting it; the brief value set is the most private one, so a file another thread
    # creates meanwhile is never more open than it should be.
    mask = os.umask(0o077)
    os.umask(mask)
    return mask


def write_file(path: str | Path, data: str | bytes) -> None:
    """Write `data` (text as UTF-8) to `path` whole, after `check_file`; missing folders are made."""
    path = Path(path)
    with _naming(path):
        check_file(path)
        try:
            mode = stat.S_IMODE(os.stat(path).st_mode)
        except FileNotFoundError:
            mode = 0o666 & ~_umask()
        write_atomic(path, data)
    try:  # the file just renamed there, never what a link put in its place since
        fd = os.open(path, _NO_FOLLOW)
    except OSError:
        return  # replaced meanwhile: it keeps the private mode, or is another writer's
    try:
        os.fchmod(fd, mode)
    finally:
        os.close(fd)


def cannot_write(path: str | Path, error: OSError) -> str:
    """The message for an output that could not be written: the path, why, and what to do."""
    reason = error.strerror or str(error)
    advice = "" if isinstance(error, FileRefused) else "; check the path and its permissions, or choose another"
    return f"cannot write `{path}`: {reason}{advice}"
