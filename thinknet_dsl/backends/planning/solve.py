"""Reference plans from unified-planning's engines, in the paper's output format.

`solve` builds the flat or hierarchical problem, runs one installed one-shot planner (Fast
Downward for flat problems, Aries for hierarchical ones, unless another is named) within a time
limit, and maps the plan back to IR names: `{"subtask_sequence": [{"action", "parameters"}],
"planner", "problem"}`, plus for hierarchical plans `"tree"`, the decomposition over IR task words
only (auxiliary tasks are flattened into their parent; no tree for an empty task network). Only
object-typed parameters appear: the others are the LLM's. The plans are not checked here: `tnetc
solve` verifies each (`verify.solution`) before it hands it out.

Traps handled here: the credits banner engines print (silenced); Aries's log file, which it
writes into the system temporary directory on every call unless given a stream (it gets one in
a private directory, removed afterwards); Fast Downward's `output.sas`, which it writes into the
working directory, where concurrent runs would overwrite each other's (it runs in the private
directory); engines that ignore their time limit (ended after a grace period); engines that
cannot read the task hierarchy (refused for hierarchical problems instead of silently planning
without it); Aries's empty plans, which come as time-triggered plans, not sequential ones; a flat
problem's actions that change nothing, which unified-planning writes without `:effect` and Fast
Downward then refuses (left out of the search: no flat plan needs one).
"""

from __future__ import annotations

import contextlib
import gc
import tempfile
import threading
from collections.abc import Iterable
from pathlib import Path
from subprocess import Popen
from typing import IO, Any

from thinknet_dsl.backends.errors import BackendError
from thinknet_dsl.backends.planning.build import Planning, planning_problem
from thinknet_dsl.backends.planning.depth import shallowest
from thinknet_dsl.backends.planning.hierarchy import Hierarchy
from thinknet_dsl.base.suggest import did_you_mean
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.model import ir
from thinknet_dsl.model.lookup import default_top, find_problem

DEFAULT_TIMEOUT = 60.0
"""Seconds a planner may search unless told otherwise."""
DEFAULT_PLANNERS = {False: "fast-downward", True: "aries"}
GRACE_S = 5.0
"""How long past its time limit an engine may take to stop by itself before it is ended."""

DEPTH_OPTIONS = {"aries": ("min-depth", "max-depth")}
"""The engine options that bound the decomposition depth from below and above, per engine that has them."""


class PlanningError(BackendError):
    """No plan: the problem is unsolvable, the time ran out, or the engine failed."""


class PlannerChoiceError(PlanningError):
    """The planner asked for is not installed, or cannot solve this kind of problem."""


def _factory() -> Any:
    from unified_planning.shortcuts import get_environment

    environment = get_environment()
    environment.credits_stream = None
    return environment.factory


def planners(hierarchical: bool) -> list[str]:
    """The installed one-shot planners that can solve flat (or hierarchical) problems."""
    factory = _factory()
    found = []
    for name in factory.engines:
        engine = factory.engine(name)
        kind = engine.supported_kind()
        if engine.is_oneshot_planner() and (kind.has_hierarchical() if hierarchical else kind.has_action_based()):
            found.append(name)
    return found


#: The `.tnet` construct behind a unified-planning problem feature a planner may lack.
_SAID_BY = {
    "UNIVERSAL_CONDITIONS": " (a `forall` in an action's `requires`)",
    "EQUALITIES": " (an `=` or `!=` in an action's `requires`)",
    "NEGATIVE_CONDITIONS": " (a `not` atom in an action's `requires`)",
}


def _choose(name: str | None, hierarchical: bool, problem_kind: Any) -> str:
    """The name of the engine to run, refusing one that is unknown or cannot solve this kind of problem."""
    factory = _factory()
    fitting = planners(hierarchical)
    kind = "hierarchical" if hierarchical else "flat"
    name = name or DEFAULT_PLANNERS[hierarchical]
    if name not in factory.engines or not factory.engine(name).is_oneshot_planner():
        hint = did_you_mean(name, fitting)
        listed = ", ".join(fitting) or "none (pip install 'thinknet-dsl[planners]')"
        raise PlannerChoiceError(f"no installed planner `{name}`; " + (hint or f"{kind} planners installed: {listed}"))
    engine = factory.engine(name)
    if hierarchical and not engine.supported_kind().has_hierarchical():
        raise PlannerChoiceError(
            f"`{name}` cannot read a task hierarchy and would plan without it; "
            f"hierarchical planners installed: {', '.join(fitting) or 'none'} (or solve with --flat)"
        )
    if not engine.supports(problem_kind):
        missing = sorted(set(problem_kind.features) - set(engine.supported_kind().features))
        lacks = ", ".join(f"{f.lower()}{_SAID_BY.get(f, '')}" for f in missing)
        others = [other for other in fitting if other != name and factory.engine(other).supports(problem_kind)]
        hint = f"; planners that can: {', '.join(others)}" if others else ""
        flat = "; solve with --flat instead" if hierarchical and not others else ""
        raise PlannerChoiceError(f"`{name}` cannot solve this problem: it lacks {lacks}{hint}{flat}")
    return name


def _object(value: Any, planning: Planning) -> str:
    return planning.names.origins[value.object().name].name


def _parameters(params: Iterable[Any], values: Iterable[Any], planning: Planning) -> dict[str, str]:
    return {param.name: _object(value, planning) for param, value in zip(params, values, strict=True)}


def _searched(planning: Planning) -> Any:
    """The problem the engine searches: a flat one without its actions that change nothing (a
    hierarchical one keeps them for its methods)."""
    problem = planning.problem
    if planning.hierarchy is not None or all(action.effects for action in problem.actions):
        return problem
    searched = problem.clone()
    searched.clear_actions()
    searched.add_actions(action for action in problem.actions if action.effects)
    return searched


def _step(instance: Any, planning: Planning) -> dict:
    action = instance.action
    return {
        "action": planning.names.origins[action.name].name,
        "parameters": _parameters(action.parameters, instance.actual_parameters, planning),
    }


def _ordered(decomposition: Any, network: Any) -> list[Any]:
    """A decomposition's instances in the order of the network's subtasks."""
    order = network.total_order() or [subtask.identifier for subtask in network.subtasks]
    return [decomposition.subtasks[ident] for ident in order if ident in decomposition.subtasks]


def _nodes(decomposition: Any, network: Any, planning: Planning) -> list[dict]:
    """The tree nodes of a decomposition; an auxiliary task's children take its place."""
    from unified_planning.plans import ActionInstance

    nodes = []
    for instance in _ordered(decomposition, network):
        if isinstance(instance, ActionInstance):
            step = _step(instance, planning)
            nodes.append({"task": step["action"], "parameters": step["parameters"], "children": []})
            continue
        method = instance.method
        children = _nodes(instance.decomposition, method, planning)
        origin = planning.names.origins[method.achieved_task.task.name]
        if origin.auxiliary:
            nodes.extend(children)
            continue
        values = dict(zip((p.name for p in method.parameters), instance.parameters, strict=True))
        task_params = method.achieved_task.parameters
        nodes.append(
            {
                "task": origin.name,
                "parameters": {p.name: _object(values[p.name], planning) for p in task_params},
                "children": children,
            }
        )
    return nodes


def _actions(plan: Any) -> list[Any]:
    """A plan's action instances in order; Aries returns an empty plan as a time-triggered one."""
    from unified_planning.plans import TimeTriggeredPlan

    if isinstance(plan, TimeTriggeredPlan):
        return [action for _, action, _ in sorted(plan.timed_actions, key=lambda timed: timed[0])]
    return list(plan.actions)


def _failure(status: str, name: str, problem: str, timeout: float, depth: int | None, log: str) -> PlanningError:
    """The message for a run without a plan; `status` is the result's, or the engine's exception."""
    if status == "TIMEOUT":
        return PlanningError(f"`{name}` found no plan for `{problem}` within {timeout:g} s (raise --timeout)")
    if status == "UNSOLVABLE_PROVEN":
        return PlanningError(f"`{problem}` has no plan: `{name}` proved that no plan reaches its goal")
    if status == "UNSOLVABLE_INCOMPLETELY":
        if depth is not None:
            return PlanningError(f"`{name}` found no plan for `{problem}` within depth {depth} (raise --depth)")
        return PlanningError(f"`{name}` found no plan for `{problem}` (it cannot prove that none exists)")
    lines = [line for line in log.splitlines() if line.strip() and not line.startswith(" ")]  # no backtraces
    tail = "\n".join(lines[-8:])
    return PlanningError(f"`{name}` failed on `{problem}` ({status})" + (f"; its log ends:\n{tail}" if tail else ""))


def _kill_engines() -> None:
    """End the engine processes of a planning call that overran its time: those of up-aries's
    servers, which unified-planning gives no other handle on (their process is killed when the
    server object is collected, which a call blocked on it never allows)."""
    for thing in gc.get_objects():
        if type(thing).__module__ == "up_aries.solver" and isinstance(getattr(thing, "_process", None), Popen):
            thing._process.kill()


def _depth_bounds(kb: ir.KnowledgeBase, hierarchy: Hierarchy, problem: str, name: str, depth: int | None) -> dict:
    """The engine's depth options: from the counting bound of `depth.shallowest` up to `depth`."""
    lowest, highest = DEPTH_OPTIONS[name]
    found = find_problem(kb, problem)
    assert found is not None, "planning_problem found it"
    top = default_top(kb, found)  # a network of several tasks gets no bound: each root may need less
    bound = shallowest(kb, hierarchy, found, top) if top is not None else None
    params = {} if depth is None else {highest: str(depth)}
    if bound is None:
        return params
    least, predicate = bound
    if depth is not None and least > depth:
        raise PlanningError(
            f"`{problem}` has no plan within depth {depth}: its goals on `{predicate}` need a task tree "
            f"at least {least} deep (raise --depth)"
        )
    return {**params, lowest: str(least)}


def solve(
    kb: ir.KnowledgeBase,
    problem: str,
    *,
    hierarchical: bool = False,
    planner: str | None = None,
    timeout: float = DEFAULT_TIMEOUT,
    depth: int | None = None,
) -> tuple[dict, list[Diagnostic]]:
    """A reference plan for `problem` in the paper's output format and the export's diagnostics.

    Raises `PlannerChoiceError` for a planner that is not installed or does not fit, `PlanningError`
    when there is no plan (unsolvable, out of time or depth, the engine failed)."""
    from unified_planning.shortcuts import OneshotPlanner

    planning = planning_problem(kb, problem, hierarchical=hierarchical)
    name = _choose(planner, hierarchical, planning.problem.kind)
    params = {}
    if depth is not None and name not in DEPTH_OPTIONS:
        raise PlannerChoiceError(f"--depth bounds the search of {', '.join(DEPTH_OPTIONS)} only, not of `{name}`")
    if name in DEPTH_OPTIONS and planning.hierarchy is not None:
        params.update(_depth_bounds(kb, planning.hierarchy, problem, name, depth))
    searched = _searched(planning)
    outcome: dict[str, Any] = {}

    def run(log: IO[str], scratch: str) -> None:
        try:  # in `scratch`: Fast Downward writes its `output.sas` into the working directory
            with contextlib.chdir(scratch), OneshotPlanner(name=name, params=params) as running:
                outcome["result"] = running.solve(searched, timeout=timeout, output_stream=log)
        except Exception as error:  # the boundary to a foreign engine: any failure is its failure
            outcome["crash"] = f"{type(error).__name__}: {' '.join(str(error).split())[:200]}"

    with tempfile.TemporaryDirectory(prefix="tnetc-solve-") as scratch:
        log_path = Path(scratch) / "planner.log"
        with log_path.open("w", encoding="utf-8") as log:
            worker = threading.Thread(target=run, args=(log, scratch), daemon=True)
            worker.start()
            worker.join(timeout + GRACE_S)
            if worker.is_alive():  # the engine does not watch its clock (Aries while it encodes a deep level)
                _kill_engines()
                worker.join()
                outcome = {"crash": "TIMEOUT"}
        log_text = log_path.read_text(encoding="utf-8", errors="replace")
    result = outcome.get("result")
    if result is None or result.plan is None:
        status = outcome.get("crash") or result.status.name
        raise _failure(status, name, problem, timeout, depth, log_text)
    steps = _actions(result.plan.action_plan if hierarchical else result.plan)
    found: dict[str, Any] = {
        "problem": problem,
        "planner": name,
        "subtask_sequence": [_step(step, planning) for step in steps],
    }
    if hierarchical:
        network = planning.problem.task_network
        roots = _nodes(result.plan.decomposition, network, planning)
        if roots:  # one root per task of the network (none: a problem without a task whose goals hold)
            found["tree"] = roots[0] if len(roots) == 1 else roots
    return found, planning.diagnostics
