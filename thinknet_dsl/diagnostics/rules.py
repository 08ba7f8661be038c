"""The one kind of rule registry, for the check rules (`check`) and the style rules (`lint.style`).

A rule is a function from what it inspects to findings, registered with `@registry.rule(CODE, ...)`
for the codes it emits. Its docstring documents them: the first line repeats the code's summary,
the rest (the sections of docs/diagnostics.md) becomes each code's reference in `codes.DOCS`.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Iterable
from typing import Generic, TypeVar

from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.diagnostics.codes import DOCS, document

Subject = TypeVar("Subject")
Rule = Callable[[Subject], Iterable[Diagnostic]]


class Rules(Generic[Subject]):
    """The rules of one stage, run in the order they were registered."""

    def __init__(self) -> None:
        self.entries: list[tuple[tuple[str, ...], Rule[Subject]]] = []

    def rule(self, *codes: str) -> Callable[[Rule[Subject]], Rule[Subject]]:
        """Register a rule emitting `codes`; its docstring becomes their reference."""

        def register(function: Rule[Subject]) -> Rule[Subject]:
            self.entries.append((codes, function))
            reference = inspect.cleandoc(function.__doc__ or "").partition("\n")[2]
            for code in codes:
                document(code, reference)
            return function

        return register

    @property
    def codes(self) -> list[str]:
        """Every code the rules emit, in registration order."""
        return [code for codes, _ in self.entries for code in codes]

    def docs(self) -> dict[str, str]:
        """The reference of each of the rules' codes."""
        return {code: DOCS[code] for code in self.codes}

    def findings(self, subject: Subject) -> list[Diagnostic]:
        """Every rule's findings for `subject`, sorted by place."""
        return sorted((found for _, run in self.entries for found in run(subject)), key=Diagnostic.sort_key)
