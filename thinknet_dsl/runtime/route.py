"""Which LLM expands which task word: the planner group that owns a word, or the manager, may
name its own model (`planner assembly { tasks ... model "small-model" }`).

Only a scheme whose target is a model (`Scheme.routed`, e.g. `openai:MODEL`) routes: the group's
model under the same scheme, with the same options. Other specs (`replay:`, `offline`, `noisy:`)
answer every node themselves.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from thinknet_dsl.llm.base import LLM
from thinknet_dsl.llm.spec import LLMSpec
from thinknet_dsl.model import ir
from thinknet_dsl.runtime.schemes import create_llm
from thinknet_dsl.verify.problem import ProblemContext


def planner_llms(
    kb: ir.KnowledgeBase, spec: LLMSpec, *, context: ProblemContext, templates: Path | None = None, **options: Any
) -> dict[str, LLM]:
    """The LLM of each task word whose planner group or manager names a model of its own."""
    if not spec.scheme.routed:
        return {}
    owners = [(p.model, p.tasks) for p in kb.planners.values()] + [(m.model, m.tasks) for m in kb.managers]
    by_model: dict[str, LLM] = {}
    routes: dict[str, LLM] = {}
    for model, tasks in owners:
        if model:
            if model not in by_model:
                by_model[model] = create_llm(spec.routed_to(model), context=context, templates=templates, **options)
            routes.update((ref.name, by_model[model]) for ref in tasks)
    return routes
