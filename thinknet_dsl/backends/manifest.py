"""What a prompt compile last wrote into an output folder, so that an unchanged output is neither
rendered nor written again.

The manifest of a folder lives in the user cache (`usercache`: JSON signed with the user's key,
validated when read; a forged, planted or malformed one is a miss, and every output is made anew).
It holds:
- `source`: the digest of all a compile's prompts are made from (the knowledge base's files, the
  problem, every template, tnetc itself). When it is unchanged and every output is as it was
  written, `current()` says so before the knowledge base is even read.
- `tasks`: per task word, the digest of what its prompt and input JSON are made from (its template,
  its input JSON and the other template variables, the problem, every template, tnetc itself): a
  task word whose digest is unchanged and whose files are as they were written is not rendered.
- `files`: per output file, its SHA-256 and the status it had once written (inode, size, change and
  modification times): a file that would be written with the bytes it holds is not rewritten. A
  file changed, replaced or removed since is made again.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from thinknet_dsl.backends.templates import templates_digest
from thinknet_dsl.base.output import write_file
from thinknet_dsl.base.usercache import CacheFolder
from thinknet_dsl.compiler.fingerprint import tool_fingerprint

#: A file's record: its SHA-256, then its inode, size, and modification and change times (ns).
Record = tuple[str, int, int, int, int]


def _digest(*parts: object) -> str:
    return hashlib.sha256(json.dumps(parts).encode()).hexdigest()


def _status(path: str) -> tuple[int, int, int, int] | None:
    try:
        info = os.lstat(path)
    except OSError:
        return None
    return info.st_ino, info.st_size, info.st_mtime_ns, info.st_ctime_ns


class Manifest:
    """The outputs of one folder `out`: those kept from the last compile, and those written now.

    Without a cache folder, nothing is known and every output is written."""

    def __init__(self, out: Path, cache: CacheFolder | None = None, templates: Path | None = None) -> None:
        self.out = out
        self._folder = os.fspath(out)
        self._cache = cache
        self._name = f"outputs/{_digest(os.path.abspath(out))[:32]}.json"
        #: What every output is made from besides its own inputs: tnetc and every template.
        self.made_with = _digest(tool_fingerprint(), templates_digest(templates)) if cache else ""
        self._old_source, self._old_tasks, self._old_files = self._read()
        self._tasks: dict[str, str] = {}
        self._files: dict[str, Record] = {}
        self.written: list[Path] = []
        self.unchanged = 0

    @property
    def keeps(self) -> bool:
        """Whether outputs are compared with those of the last compile at all (there is a cache)."""
        return self._cache is not None

    def source_key(self, knowledge_base: str, problem: str | None) -> str:
        """The digest of all a compile's prompts are made from, for the knowledge base whose files
        have the digest `knowledge_base` (`Compilation.digest`)."""
        return _digest(self.made_with, knowledge_base, problem)

    def current(self, source: str) -> bool:
        """Whether the folder holds, as they were written, the outputs of a compile of `source`:
        then nothing needs to be made (`unchanged` counts them)."""
        if not self._old_files or self._old_source != source:
            return False
        if not all(self._as_written(name, record) for name, record in self._old_files.items()):
            return False
        self.unchanged = len(self._old_files)
        return True

    def kept(self, task: str, key: str, names: Iterable[str]) -> bool:
        """Whether the files `names` of `task` were made from `key` and are as they were written;
        if so they are kept as they are."""
        if self._old_tasks.get(task) != key:
            return False
        records: dict[str, Record] = {}
        for name in names:
            record = self._old_files.get(name)
            if record is None or not self._as_written(name, record):
                return False
            records[name] = record
        self._tasks[task] = key
        self._files.update(records)
        self.unchanged += len(records)
        return True

    def made(self, task: str, key: str) -> None:
        """`task`'s outputs are now those made from `key`."""
        self._tasks[task] = key

    def write(self, name: str, data: str) -> None:
        """Write output `name` unless it holds exactly `data` as it was written last time."""
        payload = data.encode()
        digest = hashlib.sha256(payload).hexdigest()
        path = self.out / name
        record = self._old_files.get(name)
        if record is not None and record[0] == digest and self._as_written(name, record):
            self._files[name] = record
            self.unchanged += 1
            return
        write_file(path, payload)
        self.written.append(path)
        if (status := _status(os.fspath(path))) is not None:
            self._files[name] = (digest, *status)

    def save(self, source: str) -> None:
        """Keep what the folder now holds as the outputs of a compile of `source` (nothing without a
        cache; a cache that cannot be written costs speed next time, never correctness)."""
        if self._cache is None:
            return
        body = {"source": source, "tasks": self._tasks, "files": self._files}
        try:
            self._cache.keep_out_of_git()
            self._cache.write(self._name, json.dumps(body).encode())
        except OSError:
            pass

    def _as_written(self, name: str, record: Record) -> bool:
        return _status(os.path.join(self._folder, name)) == record[1:]  # not pathlib: 3 times faster

    def _read(self) -> tuple[str | None, dict[str, str], dict[str, Record]]:
        payload = self._cache.read(self._name) if self._cache is not None else None
        try:
            return _parse(json.loads(payload)) if payload is not None else (None, {}, {})
        except (ValueError, RecursionError):  # signed by this user, yet malformed: a miss
            return None, {}, {}


def _parse(body: Any) -> tuple[str, dict[str, str], dict[str, Record]]:
    """A manifest's JSON, checked field by field; `ValueError` when it has another shape."""
    if type(body) is not dict or body.keys() != {"source", "tasks", "files"}:
        raise ValueError("not a manifest")
    source, tasks, files = body["source"], body["tasks"], body["files"]
    if type(source) is not str or type(tasks) is not dict or type(files) is not dict:
        raise ValueError("not a manifest")
    if not all(type(key) is str for key in tasks.values()):
        raise ValueError("a task's key is not a string")
    records: dict[str, Record] = {}
    for name, record in files.items():
        if os.sep in name or "/" in name or name in ("", ".", ".."):
            raise ValueError("an output that is not a file of the folder")
        if type(record) is not list or len(record) != 5 or type(record[0]) is not str:
            raise ValueError("not a file's record")
        if not all(type(number) is int for number in record[1:]):
            raise ValueError("not a file's record")
        records[name] = tuple(record)  # type: ignore[assignment]
    return source, tasks, records
