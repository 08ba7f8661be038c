"""A JSON file's journal: changes appended beside it as JSON lines, applied whenever the file is read.

A file rewritten whole after every change costs quadratic time over its life. With a journal it
is written whole once, each change is then one line appended to `FILE.journal` (`Journal`), and
at the end the file is written whole again and the journal removed. A process killed in between
leaves the file and its journal; `read` gives the file with the journal applied, that is what
the process had when it was killed.

The first line names the file the journal continues, `{"journal": 1, "base": SHA256}`: the hash of
the file's bytes when the journal began, so that a journal left beside a file written since (by a
later process, or by a compaction that could not remove it) is ignored, with a warning. Each
further line is `{"op": "append" | "set", "at": POINTER, "value": VALUE}`: `append` adds VALUE to
the list at POINTER, `set` puts it at POINTER (a list of object keys and list indexes from the
top). A last line cut short (the process was killed while writing it) is ignored, with a warning.

A journal is written as every tnetc output is: a symlink, FIFO or device planted at its path is
refused; it is made as a unique temporary file renamed into place (concurrent writers never clash;
each removes only its own journal), with the permissions of the file it belongs to, and appended
to with `O_APPEND`, each batch of lines in one write. It is read the bounded way
(`fileio.read_bytes`), and a journal path that is not a regular file (a symlink too) is refused.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import secrets
import stat
from collections.abc import Iterable
from pathlib import Path
from typing import Any, Literal

from thinknet_dsl.base.fileio import MAX_JSON_DEPTH, check_writable, kind_of, read_bytes
from thinknet_dsl.base.jsonfile import JSONFileError, Kind, member, nesting, parse

VERSION = 1
Op = Literal["append", "set"]
Pointer = list[str | int]
log = logging.getLogger("thinknet_dsl.base.journal")
_CLOEXEC = getattr(os, "O_CLOEXEC", 0)


def journal_path(path: str | Path) -> Path:
    """Where the journal of `path` is: `run.json.journal` beside `run.json`."""
    path = Path(path)
    return path.with_name(path.name + ".journal")


class JournalError(JSONFileError):
    """A journal that cannot be read or applied; its message names the journal and the line."""

    def __init__(
        self, journal: Path, kind: Kind, detail: str, line: int | None = None, column: int | None = None
    ) -> None:
        super().__init__(kind, detail, line, column)
        self.journal = journal

    def message(self, path: str | Path, what: str) -> str:
        """`run.json.journal:7: the run file's journal is not JSON: ...`, for `what` = "run file"."""
        if self.kind == "unreadable":
            return f"{self.journal}: cannot read the {what}'s journal ({self.detail})"
        where = ":".join(str(part) for part in (self.journal, self.line, self.column) if part is not None)
        return f"{where}: the {what}'s journal {self.reason}"


def _show(at: Pointer) -> str:
    """`$.tree[0].children[3]`, for messages."""
    where = "$"
    for step in at:
        where = f"{where}[{step}]" if isinstance(step, int) else member(where, step)
    return where


def _has(container: Any, step: str | int) -> bool:
    if isinstance(container, dict):
        return isinstance(step, str) and step in container
    return isinstance(container, list) and isinstance(step, int) and 0 <= step < len(container)


def _apply(document: Any, entry: Any, max_depth: int) -> tuple[Kind, str] | None:
    """Apply one journal entry to `document` in place; what is wrong with it (a kind and why), or None."""
    if not isinstance(entry, dict) or entry.get("op") not in ("append", "set") or "value" not in entry:
        return "shape", 'is not a change: expected {"op": "append" or "set", "at": [...], "value": ...}'
    op, at, value = entry["op"], entry.get("at"), entry["value"]
    if not isinstance(at, list) or not at or not all(isinstance(s, str) or type(s) is int for s in at):
        return "shape", "is not a change: `at` must be a list of object keys and list indexes"
    depth = len(at) + (op == "append") + nesting(value)
    if depth > max_depth:
        return "limit", f"its value would nest {depth} levels deep in the file (at most {max_depth})"
    container = document
    for index, step in enumerate(at[:-1]):
        if not _has(container, step):
            return "shape", f"does not fit the file: it has no `{_show(at[: index + 1])}`"
        container = container[step]
    last = at[-1]
    if op == "append":
        if not _has(container, last) or not isinstance(container[last], list):
            return "shape", f"does not fit the file: `{_show(at)}` is not a list there"
        container[last].append(value)
    elif _has(container, last) or (isinstance(container, dict) and isinstance(last, str)):
        container[last] = value
    else:
        return "shape", f"does not fit the file: it has no `{_show(at)}`"
    return None


def _lines(journal: Path) -> list[bytes] | None:
    """The whole lines of `journal` (a cut last one dropped, with a warning); None when there is no journal."""
    try:
        mode = os.lstat(journal).st_mode
    except FileNotFoundError:
        return None
    except OSError as error:
        raise JournalError(journal, "unreadable", error.strerror or str(error)) from None
    if not stat.S_ISREG(mode):
        raise JournalError(journal, "unreadable", f"it is {kind_of(mode)}, not a regular file; remove it")
    try:
        data = read_bytes(journal)
    except OSError as error:
        raise JournalError(journal, "unreadable", error.strerror or str(error)) from None
    *lines, cut = data.split(b"\n")
    if cut:
        log.warning(
            "tnetc: %s:%d: the journal's last line is cut short (the process writing it was killed); it is ignored",
            journal,
            len(lines) + 1,
        )
    return lines


def _parse(journal: Path, line: bytes, number: int, max_depth: int) -> Any:
    try:
        return parse(line, max_depth)
    except JSONFileError as error:
        raise JournalError(journal, error.kind, error.detail, number, error.column) from None


def read(path: str | Path, max_depth: int = MAX_JSON_DEPTH) -> Any:
    """The JSON value in the regular file `path` with the journal left beside it applied, if any;
    a `JSONFileError` (a `JournalError` for the journal) if either cannot be read or used."""
    try:
        data = read_bytes(path)
    except OSError as error:
        raise JSONFileError("unreadable", error.strerror or str(error)) from None
    document = parse(data, max_depth)
    journal = journal_path(path)
    lines = _lines(journal)
    if not lines:
        return document
    header = _parse(journal, lines[0], 1, max_depth)
    if not isinstance(header, dict) or header.get("journal") != VERSION or not isinstance(header.get("base"), str):
        raise JournalError(
            journal, "shape", f'is not a journal: its first line is not {{"journal": {VERSION}, ...}}', 1
        )
    if header["base"] != hashlib.sha256(data).hexdigest():
        log.warning(
            "tnetc: %s: it continues an earlier version of `%s`, not the one there now; it is ignored", journal, path
        )
        return document
    for number, line in enumerate(lines[1:], 2):
        if (wrong := _apply(document, _parse(journal, line, number, max_depth), max_depth)) is not None:
            raise JournalError(journal, *wrong, number)
    return document


def entry(op: Op, at: Pointer, value: str) -> str:
    """One journal line: `op` with `value` (JSON text on one line, as `json.dumps` writes it) at `at`."""
    return f'{{"op":"{op}","at":{json.dumps(at, ensure_ascii=False)},"value":{value}}}\n'


class Journal:
    """The journal of `path`, begun anew: lines appended one batch at a time, then removed."""

    def __init__(self, path: str | Path, written: bytes) -> None:
        """Begin the journal of `path`, whose bytes are `written` (as just written whole), in place
        of any journal left there; an `OSError` (`FileRefused` for a symlink, FIFO or device
        there) if it cannot be made."""
        self.path = journal_path(path)
        check_writable(self.path)
        temporary = self.path.with_name(f".{self.path.name}.{secrets.token_hex(8)}.tmp")
        # made new (`O_EXCL` never follows a link), private until it has the file's permissions
        fd = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_APPEND | _CLOEXEC, 0o600)
        try:
            os.fchmod(fd, stat.S_IMODE(os.stat(path).st_mode))
            header = {"journal": VERSION, "base": hashlib.sha256(written).hexdigest()}
            self._write(fd, json.dumps(header) + "\n")
            os.replace(temporary, self.path)
        except BaseException:
            os.close(fd)
            Path(temporary).unlink(missing_ok=True)
            raise
        self.fd: int | None = fd

    @staticmethod
    def _write(fd: int, text: str) -> None:
        data = memoryview(text.encode("utf-8"))
        while data:
            data = data[os.write(fd, data) :]

    def append(self, lines: Iterable[str]) -> None:
        """Append `lines` (each made by `entry`) in one write."""
        assert self.fd is not None, "the journal was removed"
        if text := "".join(lines):
            self._write(self.fd, text)

    def remove(self) -> None:
        """Close the journal and remove it, unless another process's journal has replaced it since."""
        if self.fd is None:
            return
        ours = os.fstat(self.fd)
        os.close(self.fd)
        self.fd = None
        try:
            there = os.lstat(self.path)
        except FileNotFoundError:
            return
        if (there.st_dev, there.st_ino) == (ours.st_dev, ours.st_ino):
            self.path.unlink(missing_ok=True)


def discard(path: str | Path) -> None:
    """Remove a journal left beside `path` (the file now holds everything); a symlink, FIFO or
    device there is refused (`FileRefused`), never removed or followed."""
    journal = journal_path(path)
    check_writable(journal)
    journal.unlink(missing_ok=True)
