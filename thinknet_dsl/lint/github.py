"""Findings as GitHub Actions workflow commands (`::error file=...,line=...::message`).

GitHub shows at most 10 annotations of each type per step; the findings beyond that are
printed after a summary line, one per line, so the log still has them all.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

from thinknet_dsl.diagnostics import Diagnostic, render

#: The annotations GitHub shows per type and step.
SHOWN = 10
_COMMANDS = {"error": "error", "warning": "warning", "info": "notice"}


def escape_data(text: str) -> str:
    """A command's message, escaped as GitHub's toolkit does."""
    return text.replace("%", "%25").replace("\r", "%0D").replace("\n", "%0A")


def escape_property(text: str) -> str:
    """A command's property value: also `:` and `,`, which delimit properties."""
    return escape_data(text).replace(":", "%3A").replace(",", "%2C")


def annotation(finding: Diagnostic) -> str:
    """One finding as a workflow command."""
    properties: list[tuple[str, object]] = []
    span = finding.span
    if span:
        properties += [("file", span.file), ("line", span.line), ("endLine", span.end_line)]
        if span.end_line == span.line:  # GitHub takes columns only within one line
            properties += [("col", span.column), ("endColumn", max(span.column, span.end_column - 1))]
    properties.append(("title", finding.code))
    message = finding.message + (f"\nhelp: {finding.help}" if finding.help else "")
    listed = ",".join(f"{key}={escape_property(str(value))}" for key, value in properties)
    return f"::{_COMMANDS[finding.level.value]} {listed}::{escape_data(message)}\n"


def annotations(findings: Sequence[Diagnostic]) -> str:
    """The workflow commands of the first `SHOWN` findings of each type, then the rest as plain lines."""
    seen: Counter[str] = Counter()
    shown, rest = [], []
    for finding in findings:
        seen[finding.level.value] += 1
        (shown if seen[finding.level.value] <= SHOWN else rest).append(finding)
    out = "".join(annotation(f) for f in shown)
    if rest:
        more = Counter(f.level.value for f in rest)
        counts = ", ".join(f"{more[level]} {_COMMANDS[level]}(s)" for level in _COMMANDS if more[level])
        out += f"tnetc: GitHub shows {SHOWN} annotations of each type per step; {counts} more:\n"
        out += render.concise(rest)
    return out
