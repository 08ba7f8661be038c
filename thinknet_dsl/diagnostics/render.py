"""Render diagnostics for people (`text`, `concise`) and for programs (`json`).

Renderers are pure functions of the diagnostics and a way to read source lines. Only the lines of
files read as `.tnet` source in this run are ever quoted: a diagnostic may name any path (a plan
file, a JSON import, a file an import points at), and its text is not ours to print.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Callable, Collection, Sequence

from thinknet_dsl.base.fileio import read_text
from thinknet_dsl.base.lines import split_lines
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.diagnostics.codes import CODES

#: Returns the lines of a source file, or None when it cannot be read.
SourceLines = Callable[[str], list[str] | None]
#: The widest source line an excerpt shows; a longer one is cut around the finding.
EXCERPT_WIDTH = 160


def disk_lines(files: Collection[str]) -> SourceLines:
    """A memoising reader of the source `files` (as diagnostics name them) from disk; any other
    path has no lines."""
    cache: dict[str, list[str] | None] = {}

    def read(path: str) -> list[str] | None:
        if path not in files:
            return None
        if path not in cache:
            try:
                cache[path] = split_lines(read_text(path))
            except (OSError, UnicodeDecodeError):
                cache[path] = None
        return cache[path]

    return read


def _location(d: Diagnostic) -> str:
    return str(d.span) if d.span else "tnetc"


def concise(diagnostics: Sequence[Diagnostic]) -> str:
    """One line per finding: `path:line:col: CODE [severity] message`."""
    return "".join(f"{_location(d)}: {d.code} [{d.level.value}] {d.message}\n" for d in diagnostics)


def _window(text: str, column: int, end: int) -> tuple[str, int, int]:
    """`text` cut to `EXCERPT_WIDTH` characters around `column` (1-based) when longer, `…` marking
    each cut; with `column` and `end` (exclusive) moved to the cut text."""
    if len(text) <= EXCERPT_WIDTH:
        return text, column, end
    left = max(0, min(column - 1 - EXCERPT_WIDTH // 4, len(text) - EXCERPT_WIDTH))
    right = left + EXCERPT_WIDTH
    shift = (1 if left else 0) - left
    shown = ("…" if left else "") + text[left:right] + ("…" if right < len(text) else "")
    return shown, column + shift, min(end, right + 1) + shift


def _excerpt(d: Diagnostic, lines: SourceLines) -> list[str]:
    span = d.span
    source = lines(span.file) if span else None
    if not span or source is None or not 1 <= span.line <= len(source):
        return []
    line = source[span.line - 1].expandtabs(1)
    text, column, end = _window(line, span.column, span.end_column if span.end_line == span.line else len(line) + 1)
    width = max(1, min(end, len(text) + 1) - column)
    gutter = " " * len(str(span.line))
    return [
        f"{gutter} |",
        f"{span.line} | {text}",
        f"{gutter} | {' ' * (column - 1)}{'^' * width}",
    ]


def text(diagnostics: Sequence[Diagnostic], lines: SourceLines) -> str:
    """Findings with the source line, a caret under the span and the help line."""
    out: list[str] = []
    for d in diagnostics:
        out.append(f"{_location(d)}: {d.code} [{d.level.value}] {d.message}")
        excerpt = _excerpt(d, lines)
        out.extend(excerpt)
        if d.help:
            pad = " " * (len(str(d.span.line)) if excerpt and d.span else 0)
            out.append(f"{pad} = help: {d.help}")
        out.append("")
    return "\n".join(out) + "\n" if out else ""


def summary(diagnostics: Sequence[Diagnostic], files: int) -> str:
    counts = Counter(d.level.value for d in diagnostics)
    if not diagnostics:
        return f"All clear: {files} file(s) checked, no problems."
    parts = [f"{counts[level]} {level}{'s' if counts[level] != 1 else ''}" for level in ("error", "warning", "info")]
    return f"Found {', '.join(p for p in parts if not p.startswith('0 '))} in {files} file(s)."


def diagnostic_row(d: Diagnostic) -> dict[str, object]:
    """One finding in the stable JSON shape: code, name, severity, message, help, span (1-based)."""
    return {
        "code": d.code,
        "name": CODES[d.code].name,
        "severity": d.level.value,
        "message": d.message,
        "help": d.help,
        "span": d.span.model_dump() if d.span else None,
    }


def as_json(diagnostics: Sequence[Diagnostic]) -> str:
    """The findings as a JSON list of `diagnostic_row`s."""
    return json.dumps([diagnostic_row(d) for d in diagnostics], indent=2, ensure_ascii=False) + "\n"
