"""What verification reports: a `Diagnostic` with the plan step or tree node it is about."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.diagnostics.render import diagnostic_row
from thinknet_dsl.model.ir import Span


@dataclass(frozen=True)
class Finding:
    """One verification finding; `facts` hold its details for programs (atoms, states, names)."""

    diagnostic: Diagnostic
    step: int | None = None
    """The plan step (1-based) it is about, if any."""
    node: str | None = None
    """The tree node it is about, as a path such as `LOAD/4:PlanAssembly/2:AssembleParts`."""
    facts: Mapping[str, object] = field(default_factory=dict)

    @property
    def is_error(self) -> bool:
        return self.diagnostic.is_error

    def as_json(self) -> dict[str, object]:
        return {
            **diagnostic_row(self.diagnostic),
            "step": self.step,
            "node": self.node,
            "facts": dict(self.facts),
        }


@dataclass(frozen=True)
class Where:
    """The subject of findings: `label` starts their messages, `step` or `node` locates them."""

    label: str
    step: int | None = None
    node: str | None = None

    def finding(self, code: str, message: str, span: Span | None = None, help: str | None = None, **facts) -> Finding:
        return Finding(Diagnostic(code, f"{self.label}: {message}", span, help=help), self.step, self.node, facts)
