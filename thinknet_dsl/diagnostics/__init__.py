"""One `Diagnostic` type for every finding: syntax, names, structure, problems, examples.

Every diagnostic has a stable code from `CODES`, a severity, a span and a message a
person can act on; `help` says how to fix it. Codes are never reused.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from thinknet_dsl.base.span import Span
from thinknet_dsl.diagnostics.codes import CODES, Severity


@dataclass(frozen=True)
class Diagnostic:
    code: str
    message: str
    span: Span | None = None
    severity: Severity | None = None
    help: str | None = None

    @property
    def level(self) -> Severity:
        return self.severity or CODES[self.code].severity

    @property
    def is_error(self) -> bool:
        return self.level is Severity.ERROR

    def sort_key(self) -> tuple:
        span = self.span
        return (span.file, span.line, span.column, self.code) if span else ("", 0, 0, self.code)


def has_errors(diagnostics: Iterable[Diagnostic]) -> bool:
    return any(d.is_error for d in diagnostics)
