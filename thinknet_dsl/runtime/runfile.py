"""Saving a run as it grows: the run file written whole once, then what each exchange adds appended
to its journal (`thinknet_dsl.base.journal`), and the file written whole again at the end.

Rewriting the file after every exchange made a run of N calls write O(N²) bytes; now each
exchange costs what it adds: the exchange (or failure), the node it expanded with its new
children, the repairs and bounds recorded since. A run killed in between leaves its file and the
journal, which `Run.load` (so `--resume`), `replay:` and the plan reader apply. The journal is
updated when the engine reports progress, which it does once a node reflects its exchange.
"""

from __future__ import annotations

import json
from pathlib import Path

from thinknet_dsl.base.journal import Journal, Pointer, discard, entry, journal_path
from thinknet_dsl.runtime.tree import Run, TaskNode, writing


def locate(run: Run, path: str) -> tuple[Pointer, TaskNode]:
    """The JSON pointer and the node of the tree path `path` (`LOAD/4:PlanAssembly`, see `Run.walk`)."""
    first, *rest = path.split("/")
    index = 0 if len(run.tree) == 1 else int(first.split(":", 1)[0]) - 1
    at: Pointer = ["tree", index]
    node = run.tree[index]
    for step in rest:
        index = int(step.split(":", 1)[0]) - 1
        at += ["children", index]
        node = node.children[index]
    return at, node


def _topmost(paths: set[str]) -> list[str]:
    """`paths` without those below another of them, parents first."""
    kept: list[str] = []
    for path in sorted(paths, key=lambda p: p.count("/")):
        if not any(path.startswith(top + "/") for top in kept):
            kept.append(path)
    return kept


class RunFile:
    """The run file `path` of one `tnetc plan`: `sync` after each exchange, `close` at the end.

    Errors are `RunFileError`s naming the file that could not be written."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.journal: Journal | None = None
        self.exchanges = self.failures = self.repairs = 0
        self.stopped: list[str] = []

    def sync(self, run: Run) -> None:
        """Record what `run` gained since the last call: the first call writes the file whole and
        begins the journal (in place of one left over), later ones append to it."""
        if self.journal is None:
            written = run.save(self.path)
            with writing(journal_path(self.path)):
                self.journal = Journal(self.path, written)
        else:
            with writing(journal_path(self.path)):
                self.journal.append(self._changes(run))
        self.exchanges, self.failures, self.repairs = len(run.exchanges), len(run.failures), len(run.repairs)
        self.stopped = list(run.stopped)

    def _changes(self, run: Run) -> list[str]:
        """The journal lines for what `run` gained since the last `sync`."""
        added = [
            ("exchanges", run.exchanges[self.exchanges :]),
            ("failures", run.failures[self.failures :]),
            ("repairs", run.repairs[self.repairs :]),
        ]
        lines = [entry("append", [key], item.model_dump_json()) for key, items in added for item in items]
        if run.stopped != self.stopped:
            lines.append(entry("set", ["stopped"], json.dumps(run.stopped, ensure_ascii=False)))
        for path in _topmost({item.node for _, items in added for item in items}):
            at, node = locate(run, path)
            lines.append(entry("set", at, node.model_dump_json()))
        return lines

    def close(self, run: Run) -> None:
        """Write the run file whole and remove the journal (which stays, still valid, if the write fails)."""
        run.save(self.path)
        with writing(journal_path(self.path)):
            if self.journal is not None:
                self.journal.remove()
                self.journal = None
            else:  # a journal left by a killed run: the file now holds everything it had
                discard(self.path)
