"""The user's cache: where it lives, its secret key, and entries no one else can forge.

tnetc caches resolved knowledge bases (`compiler`) and LLM replies (`llm.cache`) under
`$XDG_CACHE_HOME/tnetc`, else `~/.cache/tnetc`, or in a folder `--cache-dir` names, which may lie
in a repository nobody vetted. So an entry is data only (JSON, validated by whoever reads it) and
is used only when it carries an HMAC-SHA256, over its name and bytes, made with this user's key:
32 random bytes in `<user cache>/key`, made on first use (mode 0600, its folder 0700) and refused
when it is a symbolic link, not the user's, or open to others. A planted, foreign, stale or
truncated entry is a miss, replaced by the next write; a cache folder that is a symbolic link is
not used. None of this costs correctness: without a usable key or folder tnetc runs uncached, and
says why once.
"""

from __future__ import annotations

import errno
import functools
import hashlib
import hmac
import os
import stat
from pathlib import Path

from thinknet_dsl.base.fileio import FileRefused, read_bytes, write_atomic

#: The length of the key (bytes).
KEY_BYTES = 32
#: The largest entry read (bytes): the resolved IR of some 80,000 task words.
MAX_ENTRY_BYTES = 256 * 1024 * 1024
#: How an entry's first line starts; the HMAC follows in hex, the payload on the next line.
MAGIC = b"tnetc-cache-1 "

#: The logger the cache warns on (logging is imported only to warn: a cached `tnetc check` never does).
LOGGER = "thinknet_dsl.cache"


def default_folder() -> Path | None:
    """`$XDG_CACHE_HOME/tnetc` (when absolute, as XDG requires), else `~/.cache/tnetc`; None
    without a home folder."""
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    if os.path.isabs(xdg):
        return Path(xdg) / "tnetc"
    try:
        return Path.home() / ".cache" / "tnetc"
    except RuntimeError:
        return None


def secret_key() -> bytes | None:
    """This user's key, made on first use; None (with a warning, once) when it cannot be used."""
    folder = default_folder()
    if folder is None:
        _warn("there is no home folder to keep its key in (set XDG_CACHE_HOME)")
        return None
    return _key(folder / "key")


@functools.cache
def _key(path: Path) -> bytes | None:
    try:
        return _read_key(path)
    except (FileNotFoundError, NotADirectoryError):
        pass  # not made yet (or cannot be: making it says why)
    except OSError as error:
        why = error.strerror if isinstance(error, FileRefused) else f"cannot be read: {error.strerror or error}"
        _warn(f"its key `{path}` {why} (delete it to have a new one made, or pass --no-cache)")
        return None
    try:
        _make_key(path)
        return _read_key(path)
    except OSError as error:
        _warn(f"its key `{path}` cannot be made: {error.strerror or error} (set XDG_CACHE_HOME, or pass --no-cache)")
        return None


def _read_key(path: Path) -> bytes:
    """The key in `path`: a regular file of this user's that no one else may read or change."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as error:
        if error.errno == errno.ELOOP:
            raise FileRefused(errno.ELOOP, "is a symbolic link", str(path)) from None
        raise
    try:
        problem = _unsafe(os.fstat(fd))
        if problem:
            raise FileRefused(errno.EPERM, problem, str(path))
        key = os.read(fd, KEY_BYTES + 1)
    finally:
        os.close(fd)
    if len(key) != KEY_BYTES:
        raise FileRefused(errno.EINVAL, f"does not hold a key of {KEY_BYTES} bytes", str(path))
    return key


def _unsafe(info: os.stat_result) -> str | None:
    """Why a key file with this status must not be trusted, if it must not."""
    if not stat.S_ISREG(info.st_mode):
        return "is not a regular file"
    if hasattr(os, "geteuid"):  # POSIX: owners and modes mean something
        if info.st_uid != os.geteuid():
            return "belongs to another user"
        if info.st_mode & 0o077:
            return f"may be read or changed by others (mode {stat.S_IMODE(info.st_mode):o}, not 600)"
    return None


def _make_key(path: Path) -> None:
    """A new random key in `path`, whole from the start: written to a unique temporary file (0600,
    `O_EXCL`, `O_NOFOLLOW`), then linked into place, which never replaces a key (or a link) that
    is already there."""
    import secrets
    import tempfile

    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    fd, temporary = tempfile.mkstemp(dir=path.parent, prefix=".key.")
    try:
        with os.fdopen(fd, "wb") as out:
            out.write(secrets.token_bytes(KEY_BYTES))
        os.link(temporary, path)
    except FileExistsError:
        pass  # another tnetc made one first: that one is used
    finally:
        os.unlink(temporary)


@functools.cache
def _warn(why: str) -> None:
    import logging

    logging.getLogger(LOGGER).warning("tnetc: not using the cache: %s", why)


class CacheFolder:
    """Entries under `root`, each named by a relative path (`ab/abcd.json`) and signed with the
    user's key. `context` binds an entry to something its reader knows (another entry's content)."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)

    def read(self, name: str, context: str = "") -> bytes | None:
        """The payload of entry `name`, if this user's key signed it for `name` and `context`."""
        key = secret_key()
        path = self.root / name
        try:
            if key is None or not self._folders_ready(path, create=False) or path.is_symlink():
                return None
            data = read_bytes(path, MAX_ENTRY_BYTES)
        except OSError:
            return None
        header, _, payload = data.partition(b"\n")
        return payload if hmac.compare_digest(header, _header(key, name, context, payload)) else None

    def write(self, name: str, payload: bytes, context: str = "") -> None:
        """Sign and write entry `name` whole (a planted link in its place is replaced, not
        followed); nothing without a key or a usable folder, or when it is too large to be read
        back. A failed write raises `OSError`."""
        key = secret_key()
        path = self.root / name
        if key is None or len(MAGIC) + 65 + len(payload) > MAX_ENTRY_BYTES:  # 65: the HMAC in hex, a newline
            return
        if self._folders_ready(path, create=True):
            write_atomic(path, _header(key, name, context, payload) + b"\n" + payload, replace_links=True, mode=0o600)

    def keep_out_of_git(self) -> None:
        """Give the folder a `.gitignore` of `*` unless it has one (a planted link is replaced)."""
        path = self.root / ".gitignore"
        usable = secret_key() is not None and self._folders_ready(path, create=True)
        if usable and (path.is_symlink() or not path.is_file()):
            write_atomic(path, "*\n", replace_links=True, mode=0o600)

    def _folders_ready(self, path: Path, create: bool) -> bool:
        """Whether each folder on the way to `path` is a real folder, made when missing if
        `create`: the root (and each part of a relative root, inside the working directory, which
        may be a repository), then the entry's subfolders. One that is a symbolic link, which
        could lead anywhere, turns the cache off with a warning."""
        first = len(self.root.parts) if self.root.is_absolute() else 1
        for folder in (Path(*path.parts[:end]) for end in range(first, len(path.parts))):
            try:
                mode = os.lstat(folder).st_mode
            except FileNotFoundError:
                if not create:
                    return False
                folder.mkdir(mode=0o700, parents=True, exist_ok=True)
                mode = os.lstat(folder).st_mode
            if stat.S_ISLNK(mode):
                _warn(f"`{folder}` is a symbolic link (remove it, or choose another --cache-dir)")
                return False
            if not stat.S_ISDIR(mode):
                raise NotADirectoryError(errno.ENOTDIR, "it is not a folder", str(folder))
        return True


def _header(key: bytes, name: str, context: str, payload: bytes) -> bytes:
    """An entry's first line: `MAGIC` and the HMAC-SHA256 of its name, context and payload."""
    mac = hmac.new(key, digestmod=hashlib.sha256)
    for part in (name.encode(), b"\0", context.encode(), b"\0", payload):
        mac.update(part)
    return MAGIC + mac.hexdigest().encode()
