"""What the runtime found, kept with its code and span: a `Remark` per finding, in the tree, the run
file and the prompts that quote it.

A remark about the knowledge base's terms (a wrong object, a broken pattern, an unmet goal) has
its TN7xx code and the `.tnet` span involved; one about the reply's text itself (not JSON, the
wrong shape) or about the run (a failed call, a bound reached) has neither.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, model_validator

from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.model.ir import Span
from thinknet_dsl.verify.findings import Finding


class Remark(BaseModel):
    """One finding: its code (None when no code names it), message, `.tnet` span and help.

    A run file written before remarks had codes holds plain strings: each is read as a remark
    with that message only."""

    model_config = ConfigDict(frozen=True)

    code: str | None = None
    message: str
    span: Span | None = None
    help: str | None = None

    @model_validator(mode="before")
    @classmethod
    def _from_text(cls, data: Any) -> Any:
        return {"message": data} if isinstance(data, str) else data

    @classmethod
    def of(cls, finding: Finding) -> Remark:
        """The remark of a verification finding (its step or node is in its message)."""
        d = finding.diagnostic
        return cls(code=d.code, message=d.message, span=d.span, help=d.help)

    def __str__(self) -> str:
        """The message with its help in parentheses, as the shipped repair and feedback templates quote it."""
        return self.message + (f" ({self.help})" if self.help else "")

    def under(self, prefix: str) -> Remark:
        """The same remark, its message led by `prefix` (`node `Build` (after 3 attempts): `)."""
        return self.model_copy(update={"message": prefix + self.message})

    def diagnostic(self) -> Diagnostic | None:
        """The remark as a diagnostic, to print with its source line; None without a code."""
        return None if self.code is None else Diagnostic(self.code, self.message, self.span, help=self.help)

    def variables(self) -> dict[str, str | None]:
        """What a template quoting the remark is given: `code`, `message`, `span` (`file:line:col`),
        `help`, and `text` (the message with its help)."""
        span = str(self.span) if self.span is not None else None
        return {"code": self.code, "message": self.message, "span": span, "help": self.help, "text": str(self)}
