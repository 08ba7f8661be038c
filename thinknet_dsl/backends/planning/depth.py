"""A lower bound on the decomposition depth of every plan of a problem, by counting.

Every positive goal atom `p(...)` that does not hold initially must be added by some step, and a
step of action `a` adds at most as many `p` atoms as `a` has positive `p` effects. A task tree of
depth `D` (the measure of depth-bounded HTN planners such as Aries: the initial task at depth 1,
each method's subtasks one deeper, actions included) holds a bounded number of such steps:

    leaves(action a, D) = effects of a on p   if D >= 1
    leaves(task t, D)   = max over the methods of t of the sum of leaves(subtask, D - 1)

so a plan needs the least `D` at which the initial task's bound reaches every predicate's count.
A planner told to start there skips the shallower depths, where proving that no plan exists is a
pigeonhole problem (27 parts into 24 slots), among the hardest a clause-learning solver can meet.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator
from itertools import islice

from thinknet_dsl.backends.planning.hierarchy import Hierarchy, MethodSpec
from thinknet_dsl.model import ir

MAX_DEPTH = 64
"""The deepest depth the bound looks at; a problem that needs more gets no bound."""


def goal_counts(problem: ir.Problem) -> Counter[str]:
    """How many positive goal atoms of each predicate do not hold initially."""
    initial = {(a.predicate, a.args) for a in problem.init if not a.negated}
    return Counter(a.predicate for a in problem.goal if not a.negated and (a.predicate, a.args) not in initial)


def _adds(kb: ir.KnowledgeBase, predicate: str) -> dict[str, int]:
    return {
        name: sum(1 for e in action.effect if e.predicate == predicate and not e.negated)
        for name, action in kb.actions.items()
    }


def _capacities(hierarchy: Hierarchy, adds: dict[str, int], top: str) -> Iterator[int]:
    """The most steps adding the predicate that a tree of `top` can hold within depth 1, 2, ..."""
    methods: dict[str, list[MethodSpec]] = {name: [] for name in hierarchy.tasks}
    for method in hierarchy.methods:
        methods[method.task].append(method)
    if top not in methods:  # an action
        while True:
            yield adds.get(top, 0)
    within = dict.fromkeys(methods, 0)  # leaves(task, d) at the depth d reached
    while True:
        yield within[top]
        within = {
            name: max((sum(within.get(s.word, adds.get(s.word, 0)) for s in m.steps) for m in found), default=0)
            for name, found in methods.items()
        }


def shallowest(kb: ir.KnowledgeBase, hierarchy: Hierarchy, problem: ir.Problem, top: str) -> tuple[int, str] | None:
    """The least depth a plan of `problem` from task `top` can have, with the predicate that needs
    it; None when counting gives no bound above 1 or none within `MAX_DEPTH`."""
    best: tuple[int, str] | None = None
    for predicate, needed in goal_counts(problem).items():
        reach = islice(_capacities(hierarchy, _adds(kb, predicate), top), MAX_DEPTH)
        depth = next((d for d, capacity in enumerate(reach, 1) if capacity >= needed), None)
        if depth is None:
            continue
        if best is None or depth > best[0]:
            best = depth, predicate
    return best if best is not None and best[0] > 1 else None
