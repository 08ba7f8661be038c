"""Where each unified-planning name came from: the IR name, its kind and its `.tnet` span.

unified-planning wants one namespace for types, fluents, actions, tasks, methods and objects, and
its PDDL writer lower-cases every name. `Names` hands out names that stay distinct once
lower-cased, so the writer renames nothing but keywords and every problem of a knowledge base
shares one domain text; each name keeps its `Origin`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from thinknet_dsl.model import ir

Kind = Literal["type", "predicate", "action", "task", "method", "object"]


@dataclass(frozen=True)
class Origin:
    """What a unified-planning name stands for.

    `name` is the IR name; for a method or an auxiliary task, the IR task it belongs to. `span`
    is the declaration's, a method's alternative's, or an auxiliary task's pattern's."""

    kind: Kind
    name: str
    span: ir.Span | None
    auxiliary: bool = False

    def to_json(self) -> dict[str, object]:
        found: dict[str, object] = {"kind": self.kind, "name": self.name, "span": str(self.span) if self.span else None}
        if self.auxiliary:
            found["auxiliary"] = True
        return found


@dataclass
class Names:
    """The unified-planning names in use, each with its origin."""

    origins: dict[str, Origin] = field(default_factory=dict)
    _taken: set[str] = field(default_factory=set)

    def claim(self, wanted: str, origin: Origin) -> str:
        """A fresh name for `origin`: `wanted`, or `wanted_2`, ... if another name equals it but for case."""
        name, index = wanted, 1
        while name.lower() in self._taken:
            index += 1
            name = f"{wanted}_{index}"
        self._taken.add(name.lower())
        self.origins[name] = origin
        return name

    def copy(self) -> Names:
        return Names(dict(self.origins), set(self._taken))
