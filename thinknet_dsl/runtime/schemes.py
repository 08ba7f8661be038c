"""The runtime's LLM schemes, registered when the runtime is imported: `offline` (a symbolic stand-in)
and `noisy:` (a fault injector), both needing the knowledge base and the problem; and `create_llm`,
which makes the backend of any spec with them at hand."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from thinknet_dsl.llm.base import LLM
from thinknet_dsl.llm.schemes import Scheme, register
from thinknet_dsl.llm.spec import LLMSpec, make_llm
from thinknet_dsl.verify.problem import ProblemContext

register(
    Scheme(
        "offline",
        "offline",
        "a symbolic stand-in, not an LLM",
        "thinknet_dsl.runtime.offline:Offline",
        needs_problem=True,
        notice="a symbolic stand-in that answers from a planner's decomposition, not an LLM",
    )
)
register(
    Scheme(
        "noisy",
        "noisy:SPEC?rate=R&seed=S&faults=F,...",
        "SPEC's replies with faults injected",
        "thinknet_dsl.runtime.noisy:wrap",
        target="model to wrap",
        query=("rate", "seed", "faults"),
        needs_problem=True,
        wraps=True,
    )
)


def create_llm(spec: LLMSpec | str, *, context: ProblemContext, templates: Path | None = None, **options: Any) -> LLM:
    """The backend `spec` names, for the problem of `context` (`offline`, `noisy:` and any other
    registered scheme: a factory that declares `context` or `templates` is given them)."""
    return make_llm(spec, context={"context": context, "templates": templates}, **options)
