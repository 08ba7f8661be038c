"""Lint files: each one's check findings and style findings, selected by the configuration and
filtered by the suppression comments of every file read.

Check findings are reported as `tnetc check` reports them, in imported files too (a finding
about a whole knowledge base at line 1 of its root); style findings and unused suppressions
only in the linted files. A file imported by several linted files is analysed with each; its
findings are reported once.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from thinknet_dsl.base.fileio import read_text
from thinknet_dsl.compiler import Compilation, compile_file
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.lint.config import Config
from thinknet_dsl.lint.style import style
from thinknet_dsl.lint.suppress import Suppression, apply_suppressions, read_suppressions
from thinknet_dsl.model import ir
from thinknet_dsl.syntax.load import display_path


@dataclass(frozen=True)
class Report:
    """What a lint found: the findings to show (sorted), and what was left out."""

    findings: list[Diagnostic]
    files: int
    suppressed: int
    #: The messages of linted files that could not be read at all (a usage problem).
    unreadable: list[str]
    #: The files read as `.tnet` source (as findings name them): the only ones a report may quote.
    read: frozenset[str]


def declaration_starts(kb: ir.KnowledgeBase) -> dict[str, list[int]]:
    """The lines where top-level declarations start, by file, in order."""
    nodes: Iterable[ir.Node] = [
        kb.domain,
        *kb.types.values(),
        *kb.predicates.values(),
        *kb.actions.values(),
        *kb.tasks.values(),
        *kb.managers,
        *kb.planners.values(),
        *kb.robots.values(),
        *kb.problems.values(),
        *kb.examples,
        *kb.tests.values(),
    ]
    starts: dict[str, set[int]] = {}
    for node in nodes:
        if node.span is not None:
            starts.setdefault(node.span.file, set()).add(node.span.line)
    return {file: sorted(lines) for file, lines in starts.items()}


def _suppressions(starts: dict[str, list[int]], files: Iterable[str]) -> tuple[list[Suppression], list[Diagnostic]]:
    found: list[Suppression] = []
    problems: list[Diagnostic] = []
    for file in files:
        try:
            text = read_text(file)
        except (OSError, UnicodeDecodeError):  # reported as TN001 by the front end
            continue
        suppressions, malformed = read_suppressions(text, file, starts.get(file, []))
        found += suppressions
        problems += malformed
    return found, problems


def lint(files: Sequence[Path], config: Config, front_end: Callable[[Path], Compilation] = compile_file) -> Report:
    """Lint `files` (and what they import) under `config`; `front_end` compiles one file."""
    found: dict[Diagnostic, None] = {}
    starts: dict[str, list[int]] = {}
    read: dict[str, None] = {}
    sources: set[str] = set()
    unreadable: list[str] = []
    linted = {display_path(path) for path in files}
    for path in files:
        compilation = front_end(path)
        unreadable += [d.message for d in compilation.diagnostics if d.code == "TN001" and d.span is None]
        sources |= compilation.files
        kb = compilation.kb
        whole = ir.Span(display_path(path), 1, 1, 1, 1)  # for findings about the whole knowledge base
        checked = [d if d.span else replace(d, span=whole) for d in compilation.diagnostics]
        found.update(dict.fromkeys([*checked, *(d for d in style(kb) if d.span and d.span.file in linted)]))
        starts.update(declaration_starts(kb))
        unread = {d.span.file for d in compilation.diagnostics if d.code == "TN111" and d.span}  # nor its comments
        read.update(dict.fromkeys(file for file in kb.files if file not in unread))
    selected = [d for d in found if config.reports(d)]
    suppressions, malformed = _suppressions(starts, read)
    active = [s for s in suppressions if config.enabled(s.code, s.span.file)]
    kept, unused = apply_suppressions(selected, active)
    extra = [d for d in [*malformed, *unused] if d.span.file in linted and config.reports(d)]
    findings = sorted([*kept, *extra], key=Diagnostic.sort_key)
    return Report(findings, len(files), len(selected) - len(kept), unreadable, frozenset(sources))
