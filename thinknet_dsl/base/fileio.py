"""Reading and writing files a repository may have planted: bounded reads, safe writes, bounded JSON.

Everything tnetc reads from a working tree is data from someone else (`tnetc lint` runs on pull
requests). Reads here take only regular files, never block on a FIFO or a device, and never take
more than a limit. Writes go to a unique temporary file beside the target and are renamed over it,
so a planted symlink is replaced, never followed, a reader never sees half a file, and concurrent
writers never clash (the last one wins whole). `load_json` parses with bounds on size, nesting
and integer digits, and mends lone surrogates, so no reply or file can crash what reads it later.
"""

from __future__ import annotations

import errno
import functools
import json
import os
import re
import stat
from itertools import accumulate
from pathlib import Path
from typing import Any

#: The largest file tnetc reads (bytes); `TNETC_MAX_FILE_BYTES` changes it.
DEFAULT_MAX_FILE_BYTES = 8 * 1024 * 1024
#: The deepest nesting of lists and objects any JSON reader accepts.
MAX_JSON_DEPTH = 128
#: The most digits an integer in JSON may have.
MAX_INT_DIGITS = 100


class FileRefused(OSError):
    """A file tnetc will not read or write; `strerror` says why, as `OSError`'s does."""


def max_file_bytes() -> int:
    """The read limit in force: `TNETC_MAX_FILE_BYTES` or the default."""
    value = os.environ.get("TNETC_MAX_FILE_BYTES", "")
    return int(value) if value.isdigit() and int(value) > 0 else DEFAULT_MAX_FILE_BYTES


def kind_of(mode: int) -> str:
    """What a non-regular file is, for messages: `a FIFO`, `a folder`, ..."""
    for test, name in (
        (stat.S_ISDIR, "a folder"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
        (stat.S_ISLNK, "a symbolic link"),
    ):
        if test(mode):
            return name
    return "not a regular file"


def read_bytes(path: str | Path, limit: int | None = None) -> bytes:
    """The bytes of the regular file `path` (links to one are followed); anything else, or a file
    over `limit` bytes (default: `max_file_bytes()`), raises `FileRefused` at once."""
    limit = max_file_bytes() if limit is None else limit
    # O_NONBLOCK: opening a FIFO must not wait for a writer; it is refused just below.
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise FileRefused(errno.EINVAL, f"it is {kind_of(mode)}, not a regular file", str(path))
        chunks: list[bytes] = []
        size = 0
        while chunk := os.read(fd, min(1 << 20, limit + 1 - size)):
            chunks.append(chunk)
            size += len(chunk)
            if size > limit:
                raise FileRefused(
                    errno.EFBIG,
                    f"it is larger than the limit of {limit:,} bytes (set TNETC_MAX_FILE_BYTES to raise it)",
                    str(path),
                )
        return b"".join(chunks)
    finally:
        os.close(fd)


def read_text(path: str | Path, limit: int | None = None, encoding: str = "utf-8-sig") -> str:
    """`read_bytes` decoded; a decoding error is a `UnicodeDecodeError` as `Path.read_text` gives."""
    return read_bytes(path, limit).decode(encoding)


def check_writable(path: str | Path) -> None:
    """Raise `FileRefused` when `path` exists as something other than a regular file (a symlink,
    a FIFO, a device, a folder): an output never replaces or follows one."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    if not stat.S_ISREG(mode):
        raise FileRefused(errno.EEXIST, f"it is {kind_of(mode)}; remove it or choose another output path", str(path))


@functools.cache
def _umask() -> int:
    # Read by setting it; the brief value set is the most private one, so a file another thread
    # creates meanwhile is never more open than it should be.
    mask = os.umask(0o077)
    os.umask(mask)
    return mask


def _ordinary_mode(path: Path) -> int:
    """The permissions an ordinary write of `path` leaves: those of the regular file replaced, or
    `0666` less the umask for a new one."""
    try:
        status = os.lstat(path)
    except FileNotFoundError:
        return 0o666 & ~_umask()
    return stat.S_IMODE(status.st_mode) if stat.S_ISREG(status.st_mode) else 0o666 & ~_umask()


def write_atomic(path: str | Path, data: str | bytes, *, replace_links: bool = False, mode: int | None = None) -> None:
    """Write `data` (text as UTF-8) to `path` whole: a unique temporary file in its folder, given
    `mode` (default: the permissions an ordinary write leaves), then a rename. Missing folders are
    created. An existing `path` that is not a regular file is refused (`FileRefused`), except that
    `replace_links=True` (for tnetc's own cache files) replaces a symlink instead of refusing it;
    the link's target is never written."""
    path = Path(path)
    if not replace_links:
        check_writable(path)
    elif path.is_dir() and not path.is_symlink():
        raise FileRefused(errno.EISDIR, "it is a folder", str(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = data.encode("utf-8") if isinstance(data, str) else data
    final_mode = _ordinary_mode(path) if mode is None else mode
    import tempfile  # not loaded by a run that writes nothing (a cached `tnetc check`)

    fd, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as out:
            out.write(payload)
            os.fchmod(out.fileno(), final_mode)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


class JSONLimitError(ValueError):
    """JSON that is valid but exceeds a bound (size, nesting, integer digits)."""


#: A JSON string (or an unterminated one, to the end), skipped whole at C speed.
_STRING = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"?')
#: Everything but brackets, once strings are gone.
_NOT_BRACKET = re.compile(r"[^\[\]{}]+")
#: A string or a bracket, to find where nesting goes too deep.
_STRING_OR_BRACKET = re.compile(rf"{_STRING.pattern}|[\[\]{{}}]")


def _check_depth(text: str, limit: int) -> None:
    """Raise `JSONLimitError` when brackets outside strings nest deeper than `limit`; linear, and
    done before parsing so that no parser or later walker recurses without bound."""
    brackets = _NOT_BRACKET.sub("", _STRING.sub("", text))
    if max(accumulate(1 if char in "[{" else -1 for char in brackets), default=0) <= limit:
        return
    depth = 0
    for token in _STRING_OR_BRACKET.finditer(text):  # only to say where
        depth += {"[": 1, "{": 1, "]": -1, "}": -1}.get(token.group(), 0)
        if depth > limit:
            raise JSONLimitError(f"nested deeper than {limit} levels (at character {token.start() + 1})")


def _parse_int(digits: str) -> int:
    if len(digits.lstrip("-")) > MAX_INT_DIGITS:
        raise JSONLimitError(f"an integer has {len(digits.lstrip('-')):,} digits (at most {MAX_INT_DIGITS})")
    return int(digits)


def _mend_surrogates(value: Any) -> Any:
    """`value` with every lone surrogate in its strings replaced by U+FFFD (iteratively)."""

    mend = mend_surrogates
    if isinstance(value, str):
        return mend(value)
    stack = [value]
    while stack:
        item = stack.pop()
        if isinstance(item, list):
            for i, element in enumerate(item):
                if isinstance(element, str):
                    item[i] = mend(element)
                elif isinstance(element, list | dict):
                    stack.append(element)
        elif isinstance(item, dict):
            for key in list(item):
                element = item[key]
                if isinstance(key, str) and _has_surrogate(key):
                    del item[key]
                    key = mend(key)
                    item[key] = element
                if isinstance(element, str):
                    item[key] = mend(element)
                elif isinstance(element, list | dict):
                    stack.append(element)
    return value


#: A surrogate code point: one left in a `str` is always unpaired (pairs decode to one character).
_SURROGATE = re.compile("[\ud800-\udfff]")


#: A JSON escape of a surrogate (`\\ud83d`): only text with one can decode to a lone surrogate.
_SURROGATE_ESCAPE = re.compile(r"\\u[dD][89a-fA-F]")


def _has_surrogate(text: str) -> bool:
    return _SURROGATE.search(text) is not None


def mend_surrogates(text: str) -> str:
    """`text` with each lone surrogate replaced by U+FFFD, so it can be encoded as UTF-8."""
    return _SURROGATE.sub("\ufffd", text)


def load_json(text: str | bytes, *, max_bytes: int | None = None, max_depth: int = MAX_JSON_DEPTH) -> Any:
    """Parse JSON with bounds: at most `max_bytes` (default `max_file_bytes()`), nesting at most
    `max_depth`, integers of at most `MAX_INT_DIGITS` digits; lone surrogates become U+FFFD.
    Malformed JSON raises `json.JSONDecodeError`, a bound `JSONLimitError` (both `ValueError`);
    bytes that are not UTF-8 raise `UnicodeDecodeError` (also a `ValueError`)."""
    if isinstance(text, bytes):
        text = text.decode("utf-8-sig")
    limit = max_file_bytes() if max_bytes is None else max_bytes
    if len(text) > limit:
        raise JSONLimitError(f"{len(text):,} characters (at most {limit:,})")
    _check_depth(text, max_depth)
    value = json.loads(text, parse_int=_parse_int)
    return _mend_surrogates(value) if _SURROGATE_ESCAPE.search(text) or _has_surrogate(text) else value
