"""The paper's metrics, measured on planning runs instead of judged by raters.

Per run (`measure`):

- format: every node's reply parsed and fitted its task's patterns and nesting rules. *Before
  repair* looks at each node's first reply; *after repair* at the run's end (every node expanded);
- parameters: of the subtasks the replies generated, those whose parameters were all valid (names,
  types, objects of the problem, the pattern's bindings). Before repair: the first replies; after:
  the accepted ones;
- plan: the executable sequence is valid for the symbolic validator (it runs and reaches every
  goal) and reaches every goal in simulation; each is kept apart too. A plan the validator passed
  but that was not simulated is left out of the plan rate (and counted in the symbolic one);
- executability (the share of steps before the first that cannot run), goal-condition recall (the
  share of goal atoms true after the executable prefix), calls, tokens and wall time.

`rates` aggregates runs: each rate is a share of runs (format, plan) or of subtasks (parameters).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

from thinknet_dsl.runtime.tree import Run


@dataclass(frozen=True)
class RunMetrics:
    """What one run of one problem measured."""

    problem: str
    sample: int
    complete: bool
    format_ok_before: bool
    format_ok_after: bool
    subtasks_before: int
    subtasks_ok_before: int
    subtasks_after: int
    subtasks_ok_after: int
    nodes: int
    nodes_repaired: int
    """Nodes whose first reply was refused and that were expanded all the same."""
    plan_steps: int
    executable_steps: int
    goals: int
    goals_reached: int
    symbolic_ok: bool
    simulated_ok: bool | None
    """None when the plan was not simulated."""
    calls: int
    tokens: int
    wall_s: float

    @property
    def plan_ok(self) -> bool | None:
        """Valid for the validator and in simulation; None if it passed the validator but was not simulated."""
        if not self.symbolic_ok:
            return False
        return self.simulated_ok

    def as_json(self) -> dict[str, object]:
        return {**asdict(self), "plan_ok": self.plan_ok}


def _first_and_accepted(run: Run) -> tuple[list, list]:
    first, accepted = [], []
    for node, _, _ in run.walk():
        tries = [run.exchanges[i] for i in node.exchanges]
        if tries:
            first.append(tries[0])
            accepted += [e for e in tries if e.accepted][-1:]
    return first, accepted


def measure(
    run: Run,
    *,
    sample: int,
    goals: int,
    goals_reached: int,
    plan_steps: int,
    executable_steps: int,
    symbolic_ok: bool,
    simulated_ok: bool | None,
    wall_s: float,
) -> RunMetrics:
    """The metrics of `run`, given what verifying (and simulating) its plan found."""
    first, accepted = _first_and_accepted(run)
    tasks = [node for node, _, _ in run.walk() if node.status != "leaf"]
    return RunMetrics(
        problem=run.problem,
        sample=sample,
        complete=run.complete,
        format_ok_before=run.complete and all(node.format_ok for node in tasks),
        format_ok_after=run.complete,
        subtasks_before=sum(e.steps for e in first),
        subtasks_ok_before=sum(e.steps_ok for e in first),
        subtasks_after=sum(e.steps for e in accepted),
        subtasks_ok_after=sum(e.steps_ok for e in accepted),
        nodes=len(tasks),
        nodes_repaired=sum(node.status == "expanded" and not (node.format_ok and node.parameters_ok) for node in tasks),
        plan_steps=plan_steps,
        executable_steps=executable_steps,
        goals=goals,
        goals_reached=goals_reached,
        symbolic_ok=symbolic_ok,
        simulated_ok=simulated_ok,
        calls=len(run.exchanges) + len(run.failures),
        tokens=run.tokens,
        wall_s=round(wall_s, 3),
    )


def _share(part: float, whole: float) -> float | None:
    return round(part / whole, 4) if whole else None


def _mean(values: Sequence[float]) -> float | None:
    return round(sum(values) / len(values), 4) if values else None


def rates(runs: Sequence[RunMetrics]) -> dict[str, object]:
    """The rates over `runs` (None where nothing was measured), with their counts."""
    simulated = [r for r in runs if r.simulated_ok is not None]
    judged = [r for r in runs if r.plan_ok is not None]  # a plan the validator passed needs the simulation too
    return {
        "runs": len(runs),
        "format_success_rate": {
            "before_repair": _share(sum(r.format_ok_before for r in runs), len(runs)),
            "after_repair": _share(sum(r.format_ok_after for r in runs), len(runs)),
        },
        "parameter_success_rate": {
            "before_repair": _share(sum(r.subtasks_ok_before for r in runs), sum(r.subtasks_before for r in runs)),
            "after_repair": _share(sum(r.subtasks_ok_after for r in runs), sum(r.subtasks_after for r in runs)),
        },
        "plan_success_rate": _share(sum(bool(r.plan_ok) for r in judged), len(judged)),
        "symbolic_success_rate": _share(sum(r.symbolic_ok for r in runs), len(runs)),
        "simulation_success_rate": _share(sum(bool(r.simulated_ok) for r in simulated), len(simulated)),
        "executability": _mean([r.executable_steps / r.plan_steps for r in runs if r.plan_steps]),
        "goal_recall": _mean([r.goals_reached / r.goals for r in runs if r.goals]),
        "nodes_repaired": sum(r.nodes_repaired for r in runs),
        "calls": _mean([r.calls for r in runs]),
        "tokens": _mean([r.tokens for r in runs]),
        "wall_s": _mean([r.wall_s for r in runs]),
    }
