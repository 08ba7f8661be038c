"""The `offline` backend: not an LLM, a symbolic stand-in that needs no model.

It solves the problem flat with Fast Downward, parses that plan against the hierarchy
(`decompose`, of the problem's one task or its several `task` lines; if it has none, the
hierarchical planner's plan instead) and answers the
prompt of each task node with the children of the matching node of that decomposition, in the
paper's output format, so the whole pipeline (validation included) runs unchanged. A node is
matched by its prompt, that is by its task word and parameter values; identical prompts are
answered in the decomposition's order; a node planned again (its prompt followed by feedback, in
whatever words the feedback template gives it) is answered as its prompt was. Values a flat plan
does not determine (texts, lists) are taken from the parent where the pattern binds them, else
from the parameter's default, else filled with a short neutral value saying what the node does and
where it stands in the tree.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from thinknet_dsl.llm.base import LLMConfigError, LLMError, Reply, Request, Usage, excerpt
from thinknet_dsl.model import ir
from thinknet_dsl.model.patterns import compile_patterns
from thinknet_dsl.verify.decompose import decompose
from thinknet_dsl.verify.grammar import pattern_bindings
from thinknet_dsl.verify.plan import Node, Step, show_call
from thinknet_dsl.verify.problem import ProblemContext
from thinknet_dsl.verify.solution import plan_fault
from thinknet_dsl.verify.trail import Trail

NAME = "offline"
_FILLERS = {"int": 0, "float": 0.0, "bool": False, "list": []}


def _filler(param: ir.Param, word: str, objects: dict[str, Any], place: str) -> Any:
    """A neutral value for a parameter no plan determines; a text says which step it is and where
    it stands in the tree (`place`), so that no two nodes' prompts are the same, as with a model."""
    if param.type.name == "text":
        return f"{show_call(word, objects)} (offline: no model wrote this text; node {place})"
    return _FILLERS.get(param.type.name)


def _decomposition(context: ProblemContext) -> tuple[Node, ...]:
    """A decomposition of the problem's initial tasks (one root each) reaching its goal: Fast
    Downward's flat plan parsed against the hierarchy, else the hierarchical planner's plan (a flat
    plan may order steps in a way no decomposition allows); a planner's invalid plan is not used."""
    from thinknet_dsl.backends.planning.solve import PlanningError, solve

    kb, problem = context.kb, context.problem
    if not problem.goal:
        raise LLMConfigError(f"offline: problem `{problem.name}` has no goal, so there is nothing to plan towards")
    reasons = []
    for hierarchical, planner in ((False, "the flat planner"), (True, "the hierarchical planner")):
        try:
            plan, _ = solve(kb, problem.name, hierarchical=hierarchical)
        except PlanningError as error:
            reasons.append(f"{planner}: {error}")
            continue
        fault = plan_fault(context, plan)
        if fault is not None:
            reasons.append(f"{planner}: {fault}")
            continue
        steps = [Step(s["action"], s["parameters"]) for s in plan["subtask_sequence"]]
        roots = decompose(context, None, steps).roots
        if roots is not None:
            return roots
        reasons.append(f"{planner}: its plan has no decomposition in the task hierarchy")
    raise LLMConfigError(f"offline: no decomposition found for `{problem.name}`: {'; '.join(reasons)}")


class Offline:
    """Answers the prompts of one problem's nodes from a symbolic decomposition."""

    name = NAME

    def __init__(self, context: ProblemContext, *, templates: Path | None = None) -> None:
        roots = _decomposition(context)
        self.kb = context.kb
        self.prompts = context.prompts(templates)
        self._answers: dict[str, list[str]] = {}
        self._index(roots)

    def __repr__(self) -> str:
        return f"Offline({sum(map(len, self._answers.values()))} answers)"

    def _child_values(self, child: Node, word: ir.Word, parent: dict[str, Any], place: str) -> dict[str, Any]:
        decl = self.kb.task_word(child.task)
        assert decl is not None
        bound = {b.param: b for b in pattern_bindings(self.kb, word)}
        objects = {k: v for k, v in child.parameters.items() if v is not None}
        values: dict[str, Any] = {}
        for param in decl.params:
            b = bound.get(param.name)
            if param.name in objects:
                values[param.name] = objects[param.name]
            elif b is not None and b.parent is not None and parent.get(b.parent) is not None:
                values[param.name] = parent[b.parent]
            elif b is not None and b.parent is None:
                values[param.name] = b.literal
            elif param.default is not None:
                values[param.name] = param.default
            else:
                values[param.name] = _filler(param, child.task, objects, place)
        return values

    def _index(self, roots: tuple[Node, ...]) -> None:
        """Record the answer to the prompt of each task node of the forest `roots`, in pre-order
        (without recursion: a decomposition of a long plan may be as deep as the plan is long)."""
        named = [(root, f"{i}:{root.task}" if len(roots) > 1 else root.task) for i, root in enumerate(roots, 1)]
        stack = [(root, dict(root.parameters), Trail(name)) for root, name in reversed(named)]
        while stack:
            node, values, place = stack.pop()
            if node.task not in self.kb.tasks:
                continue
            match = compile_patterns(self.kb.tasks[node.task].sequences).match([c.task for c in node.children])
            assert match is not None, "decompose returns trees that fit the patterns"
            kids = []
            for i, (child, word) in enumerate(zip(node.children, match.words, strict=True), 1):
                trail = place.child(f"/{i}")
                kids.append((child, self._child_values(child, word, values, str(trail)), trail))
            answer = {"subtask_sequence": [{"action": c.task, "parameters": v} for c, v, _ in kids]}
            prompt = self.prompts.prompt(node.task, values)
            self._answers.setdefault(prompt, []).append(json.dumps(answer, ensure_ascii=False))
            stack.extend(reversed(kids))

    def _recorded(self, message: str) -> tuple[str, list[str] | None]:
        """The prompt `message` begins with, and the answers recorded for it: the whole message, or
        the longest part before a blank line (where feedback follows) that is a node's prompt."""
        cut = len(message)
        while cut > 0:
            answers = self._answers.get(message[:cut])
            if answers is not None:
                return message[:cut], answers
            cut = message.rfind("\n\n", 0, cut)
        return message, None

    async def complete(self, request: Request) -> Reply:
        prompt, answers = self._recorded(next((m.content for m in request.messages if m.role == "user"), ""))
        if not answers:
            node = f"node `{request.node}`" if request.node else "a prompt"
            raise LLMError(
                f"offline: {node} is not in the symbolic decomposition (prompt {excerpt(prompt)!r}); "
                "the offline backend answers only the nodes of its own plan"
            )
        text = answers.pop(0) if len(answers) > 1 else answers[0]
        return Reply(text=text, model=NAME, usage=Usage(), meta={"offline": True})

    async def aclose(self) -> None:
        return None
