"""Inline suppression: `// tnet: ignore[CODE, ...]` comments, and TN600 for those that do nothing.

A comment after code covers its own line. A comment on a line of its own covers the next line
of code (doc comments and other comments between are skipped); when that line starts a
top-level declaration, it covers the whole declaration, up to the next one. Errors cannot be
suppressed: `tnetc compile` would refuse the knowledge base all the same.
"""

from __future__ import annotations

import bisect
import heapq
import re
import textwrap
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from thinknet_dsl.base.lines import split_lines
from thinknet_dsl.base.suggest import did_you_mean
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.diagnostics.codes import CODES, Severity, document
from thinknet_dsl.model.ir import Span
from thinknet_dsl.syntax.comments import Comment, comments

UNUSED = "TN600"

_DIRECTIVE = re.compile(r"//\s*tnet\s*:")
_FORM = re.compile(r"//\s*tnet\s*:\s*ignore\s*\[(?P<codes>[^\]]*)\]")
_CODE = re.compile(r"[^,\s]+")
_FORM_HELP = "write `// tnet: ignore[TN306]`, or several codes: `// tnet: ignore[TN306, TN308]`"

_DOC = """
    ## What it does
    Reports a `// tnet: ignore[...]` comment, or one of its codes, that suppresses no finding:
    nothing with that code is on the lines it covers (any more), the code is unknown, the code
    is an error's (errors cannot be suppressed), or the comment is malformed. A code that the
    configuration does not select is not reported.

    A comment after code covers its line; a comment on a line of its own covers the next line
    of code, or the whole declaration that starts there.

    ## Why is this bad?
    A stale suppression hides the next real finding at that place, and a malformed one
    suppresses nothing while it seems to.

    ## Example
    ```tnet
    // tnet: ignore[TN306]
    task Tidy(p: part "the part") { subtasks Stow "put it away"; sequence Stow(p) }
    ```

    ## Use instead
    ```tnet
    task Tidy(p: part "the part") { subtasks Stow "put it away"; sequence Stow(p) }
    ```
"""

document(UNUSED, textwrap.dedent(_DOC))


@dataclass(frozen=True)
class Suppression:
    """One code of one suppression comment: where the code is written and the lines it covers."""

    code: str
    span: Span
    lines: range


def _code_lines(lines: Sequence[str]) -> list[int | None]:
    """For each 0-based line index `n`, the 1-based number of the first line after line `n + 1`
    that is neither blank nor a comment (None when there is none); one pass from the end."""
    found: list[int | None] = [None] * len(lines)
    for index in range(len(lines) - 1, 0, -1):
        text = lines[index].strip()
        found[index - 1] = index + 1 if text and not text.startswith("//") else found[index]
    return found


def _covered(comment: Comment, code_lines: list[int | None], starts: Sequence[int], last: int) -> range:
    """The lines a suppression comment covers: its own line for one after code; else the next code
    line, or the whole declaration that starts there (`last` is the file's last line)."""
    if not comment.own_line:
        return range(comment.line, comment.line + 1)
    target = code_lines[comment.line - 1]
    if target is None:
        return range(0)
    index = bisect.bisect_left(starts, target)
    if index == len(starts) or starts[index] != target:
        return range(comment.line + 1, target + 1)
    return range(comment.line + 1, starts[index + 1] if index + 1 < len(starts) else last + 1)


def _finding(span: Span, message: str, help: str | None) -> Diagnostic:
    return Diagnostic(UNUSED, message, span, help=help)


def _problem(code: str) -> tuple[str, str | None] | None:
    """Why `code` cannot be suppressed, with a help line; None if it can."""
    if code not in CODES:
        return f"`{code}` is not a diagnostic code", did_you_mean(code, CODES) or "see `tnetc rule CODE`"
    if CODES[code].severity is Severity.ERROR or code == UNUSED:
        return f"`{code}` cannot be suppressed", "fix the finding instead"
    return None


def read_suppressions(text: str, file: str, starts: Sequence[int]) -> tuple[list[Suppression], list[Diagnostic]]:
    """The suppressions of a file's `text`, and TN600 findings for malformed ones or unsuppressible codes.

    `starts` are the lines where the file's top-level declarations start, in order."""
    lines = split_lines(text)
    code_lines = _code_lines(lines)
    found: list[Suppression] = []
    problems: list[Diagnostic] = []
    for comment in comments(text):
        if not _DIRECTIVE.match(comment.text):
            continue
        whole = Span(file, comment.line, comment.column, comment.line, comment.column + len(comment.text))
        form = _FORM.match(comment.text)
        codes = list(_CODE.finditer(form["codes"])) if form else []
        if not codes:
            problems.append(_finding(whole, "malformed suppression comment", _FORM_HELP))
            continue
        covered = _covered(comment, code_lines, starts, len(lines))
        for match in codes:
            start = comment.column + form.start("codes") + match.start()
            span = Span(file, comment.line, start, comment.line, start + len(match[0]))
            code = match[0].upper()
            problem = _problem(code)
            if problem:
                problems.append(_finding(span, *problem))
            else:
                found.append(Suppression(code, span, covered))
    return found, problems


def apply_suppressions(
    findings: Iterable[Diagnostic], suppressions: Iterable[Suppression]
) -> tuple[list[Diagnostic], list[Diagnostic]]:
    """The findings no suppression covers, and a TN600 finding for each suppression that covered none."""
    findings = list(findings)
    by_place: dict[tuple[str, str], list[Suppression]] = {}
    for suppression in suppressions:
        by_place.setdefault((suppression.span.file, suppression.code), []).append(suppression)
    waiting: dict[tuple[str, str], list[Diagnostic]] = {}
    for finding in findings:
        if finding.span is not None and not finding.is_error and (finding.span.file, finding.code) in by_place:
            waiting.setdefault((finding.span.file, finding.code), []).append(finding)
    used: set[Suppression] = set()
    covered: set[int] = set()
    for place, group in waiting.items():
        covered.update(id(f) for f in _sweep(group, by_place[place], used))
    unused = [
        _finding(
            s.span,
            f"unused suppression: no {s.code} finding on the lines it covers",
            "delete this code from the comment",
        )
        for places in by_place.values()
        for s in places
        if s not in used
    ]
    return [f for f in findings if id(f) not in covered], unused


def _sweep(findings: list[Diagnostic], suppressions: list[Suppression], used: set[Suppression]) -> list[Diagnostic]:
    """The findings (of one file and code) that a suppression covers, adding those that cover one
    to `used`: one pass over both in line order, so many of each take no quadratic time."""
    ordered = sorted(suppressions, key=lambda s: s.lines.start)
    active: list[tuple[int, int]] = []  # a heap of (end line, index) of the ranges begun
    fresh: set[int] = set()  # the active ones not yet used
    following = 0
    covered = []
    for finding in sorted(findings, key=lambda f: f.span.line):
        line = finding.span.line
        while following < len(ordered) and ordered[following].lines.start <= line:
            heapq.heappush(active, (ordered[following].lines.stop, following))
            fresh.add(following)
            following += 1
        while active and active[0][0] <= line:
            fresh.discard(heapq.heappop(active)[1])
        if active:
            covered.append(finding)
            used.update(ordered[index] for index in fresh)
            fresh.clear()
    return covered
