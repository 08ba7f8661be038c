"""Finding `.tnet` files: the one walk behind `tnetc lint`, `tnetc fmt` and the language server's workspace.

A folder is searched recursively, its entries in sorted order (so the files come out sorted, one
at a time); hidden folders (`.git`, `.venv`, `.tnetc_cache`) and links to folders are not entered,
and only names ending in `.tnet` are taken. What a command does beyond that is a `Finder`'s
fields. Whether a file found may be read is `thinknet_dsl.base.project`'s question, asked when it is.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from thinknet_dsl.base.project import SOURCE_SUFFIX


@dataclass(frozen=True)
class Finder:
    """Which `.tnet` files a command takes from the folders it is given.

    `skip`: names of folders not entered either (the language server's `node_modules`);
    `hidden_files`: take files whose name starts with `.` too; `regular_only`: take only regular
    files, links followed (no broken link, FIFO or device)."""

    skip: frozenset[str] = frozenset()
    hidden_files: bool = True
    regular_only: bool = False

    def named(self, paths: Iterable[Path]) -> Iterator[Path]:
        """Each path as given, and in place of each folder its `.tnet` files (`under`)."""
        for path in paths:
            if path.is_dir():
                yield from self.under(path)
            else:
                yield path

    def under(self, folder: Path) -> Iterator[Path]:
        """The `.tnet` files under `folder`, sorted (nothing if it cannot be listed)."""
        pending = [_entries(folder)]
        while pending:
            entry = next(pending[-1], None)
            if entry is None:
                pending.pop()
            elif _is(entry.is_dir):
                if self._enters(entry):
                    pending.append(_entries(entry.path))
            elif self._takes(entry):
                yield Path(entry.path)

    def _enters(self, folder: os.DirEntry[str]) -> bool:
        return not folder.is_symlink() and not folder.name.startswith(".") and folder.name not in self.skip

    def _takes(self, file: os.DirEntry[str]) -> bool:
        return (
            file.name.endswith(SOURCE_SUFFIX)
            and (self.hidden_files or not file.name.startswith("."))
            and (not self.regular_only or _is(file.is_file))
        )


def _entries(folder: str | Path) -> Iterator[os.DirEntry[str]]:
    """The entries of `folder` by name (none if it cannot be listed, as `os.walk` has it)."""
    try:
        with os.scandir(folder) as scan:
            return iter(sorted(scan, key=lambda entry: entry.name))
    except OSError:
        return iter(())


def _is(test: Callable[[], bool]) -> bool:
    """`entry.is_dir()` or `entry.is_file()`, false when the entry cannot be examined."""
    try:
        return test()
    except OSError:
        return False
