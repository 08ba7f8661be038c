"""Which LLM expands which task word: the planner group that owns a word, or the manager, may
name its own model (`planner assembly { tasks ... model "small-model" }`).

Only OpenAI-compatible specs (`openai:MODEL`) route by model: the other model on the same server,
with the same options. `replay:` and `offline` answer every node themselves.
"""

from __future__ import annotations

from typing import Any

from thinknet_dsl.llm import LLM, make_llm
from thinknet_dsl.model import ir

_ROUTED_SCHEME = "openai:"


def planner_llms(kb: ir.KnowledgeBase, spec: str, **options: Any) -> dict[str, LLM]:
    """The LLM of each task word whose planner group or manager names a model of its own."""
    if not spec.strip().lower().startswith(_ROUTED_SCHEME):
        return {}
    owners = [(p.model, p.tasks) for p in kb.planners.values()] + [(m.model, m.tasks) for m in kb.managers]
    by_model: dict[str, LLM] = {}
    routes: dict[str, LLM] = {}
    for model, tasks in owners:
        if model:
            llm = by_model.get(model) or by_model.setdefault(model, make_llm(_ROUTED_SCHEME + model, **options))
            routes.update((ref.name, llm) for ref in tasks)
    return routes
