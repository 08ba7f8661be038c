"""Running a plan in the simulator, step by step, then judging the problem's goals physically.

Each step is grounded as `tnetc verify` grounds it (objects by name or alias), then its action's
skill binding picks the skill and its arguments. A step fails when it names no action or object,
its action has no skill binding or one to an unknown skill, its skill raises a `SkillError`, or
afterwards one of its action's positive physical effects (`holding(part)`, `attached(p, to)`,
`hand_empty`, ...) does not hold in the world. Negative effects are not measured: a gripper
steadying a placed part still holds it. After a successful step the action's effects on
predicates without physical meaning are applied to a logical state, which judges those goals.
The first failing step ends the run.
"""

from __future__ import annotations

import inspect
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from thinknet_dsl.model import ir
from thinknet_dsl.sim.goals import GoalResult, evaluate, is_physical, measure
from thinknet_dsl.sim.scene import Scene, build_scene
from thinknet_dsl.sim.skills import SKILLS, SkillContext, split
from thinknet_dsl.sim.state import Snapshot, restore, save
from thinknet_dsl.sim.world import SkillError, World
from thinknet_dsl.verify.execute import GroundAtom, Grounded, ground, ground_steps, show_atom
from thinknet_dsl.verify.findings import Finding
from thinknet_dsl.verify.objects import Objects
from thinknet_dsl.verify.plan import JSON, Step


@dataclass(frozen=True)
class StepResult:
    """One step's outcome; `where` is the `.tnet` source the failure is located at."""

    index: int
    call: str
    ok: bool
    why: str
    sim_time: float
    wall_time: float
    where: ir.Span | None = None

    @property
    def message(self) -> str:
        """The located one-line account of a failed step."""
        prefix = f"{self.where}: " if self.where else ""
        return f"{prefix}step {self.index} `{self.call}`: {self.why}"

    def as_json(self) -> dict[str, object]:
        return {
            "step": self.index,
            "call": self.call,
            "ok": self.ok,
            "note" if self.ok else "why": self.why,
            "where": str(self.where) if self.where else None,
            "sim_time": round(self.sim_time, 4),
            "wall_time": round(self.wall_time, 4),
        }


@dataclass
class Report:
    """A whole run: each step that ran (the last one failed, if any did), then the goals (when all ran)."""

    problem: str
    total: int
    steps: list[StepResult] = field(default_factory=list)
    goals: list[GoalResult] = field(default_factory=list)

    @property
    def completed(self) -> bool:
        return len(self.steps) == self.total and all(s.ok for s in self.steps)

    @property
    def ok(self) -> bool:
        return self.completed and all(g.holds for g in self.goals)

    def as_json(self) -> dict[str, object]:
        return {
            "problem": self.problem,
            "ok": self.ok,
            "steps": [s.as_json() for s in self.steps],
            "goals": [g.as_json() for g in self.goals],
            "sim_time": round(sum(s.sim_time for s in self.steps), 4),
            "wall_time": round(sum(s.wall_time for s in self.steps), 4),
        }


class StepFailure(Exception):
    def __init__(self, why: str, where: ir.Span | None) -> None:
        super().__init__(why)
        self.why, self.where = why, where


def hand_robots(kb: ir.KnowledgeBase) -> list[str]:
    """The robots that need a gripper: those bound to a skill that moves things, in declaration order."""
    robots = []
    for action in kb.actions.values():
        if action.skill is None:
            continue
        robot, name = split(action.skill.name)
        skill = SKILLS.get(name)
        if skill is not None and skill.hand and (robot or "hand") not in robots:
            robots.append(robot or "hand")
    return robots


def _arguments(binding: ir.SkillBinding, action: ir.Action, values: dict[str, JSON]) -> list[JSON]:
    defaults = {p.name: p.default for p in action.params}
    found = []
    for arg in binding.args:
        if isinstance(arg.value, ir.ObjectValue):
            found.append(values.get(arg.value.name, defaults.get(arg.value.name, arg.value.name)))
        else:
            found.append(arg.value.value)
    return found


class Runner:
    """A plan's run in one world: its steps, a logical state, and snapshots to replay from."""

    def __init__(self, kb: ir.KnowledgeBase, problem: ir.Problem, scene: Scene | None = None) -> None:
        self.kb, self.problem = kb, problem
        self.scene = scene or build_scene(kb, problem, hand_robots(kb))
        self.world = World(self.scene)
        self.objects = Objects(kb, problem)
        self.logical: set[GroundAtom] = {
            ground(a, {}) for a in problem.init if not a.negated and not is_physical(a.predicate, len(a.args))
        }

    def snapshot(self) -> tuple[Snapshot, frozenset[GroundAtom]]:
        return save(self.world), frozenset(self.logical)

    def restore(self, snapshot: tuple[Snapshot, frozenset[GroundAtom]]) -> None:
        restore(self.world, snapshot[0])
        self.logical = set(snapshot[1])

    def _skill(self, g: Grounded) -> str:
        """Run the step's skill; its note."""
        action = g.action
        assert action is not None
        binding = action.skill
        if binding is None:
            raise StepFailure(f"action `{action.name}` has no skill binding: add `skill robot.skill(...)`", action.span)
        robot, name = split(binding.name)
        skill = SKILLS.get(name)
        if skill is None:
            known = ", ".join(f"`{s}`" for s in SKILLS)
            raise StepFailure(f"`{binding.name}` of `{action.name}` names no skill (the skills: {known})", binding.span)
        args = _arguments(binding, action, g.bound.values)
        context = SkillContext(self.world, robot or "hand")
        try:
            inspect.signature(skill.run).bind(context, *args)
        except TypeError:
            wanted = ", ".join(list(inspect.signature(skill.run).parameters)[1:])
            raise StepFailure(
                f"skill `{name}` takes ({wanted}); `{binding.name}` gives {len(args)}", binding.span
            ) from None
        try:
            note = skill.run(context, *args)
        except SkillError as error:
            raise StepFailure(f"skill `{binding.name}` failed: {error}", action.span) from None
        except mujoco.FatalError as error:
            raise StepFailure(f"the simulator failed in skill `{binding.name}`: {error}", action.span) from None
        if not np.all(np.isfinite(self.world.data.qpos)):
            raise StepFailure(f"the simulation became unstable in skill `{binding.name}`", action.span)
        return note

    def _effects(self, g: Grounded) -> None:
        action = g.action
        assert action is not None
        for effect in action.effect:
            atom = ground(effect, g.bound.values)
            if effect.negated or not is_physical(atom[0], len(atom[1])):
                continue
            why = measure(self.world, self.kb, atom)
            if why is not None:
                raise StepFailure(f"effect `{show_atom(atom)}` of `{action.name}` does not hold: {why}", effect.span)
        for negated in (True, False):
            for effect in action.effect:
                atom = ground(effect, g.bound.values)
                if effect.negated == negated and not is_physical(atom[0], len(atom[1])):
                    (self.logical.discard if negated else self.logical.add)(atom)

    def run_step(self, g: Grounded, finding: Finding | None = None) -> StepResult:
        """Run one grounded step; `finding` is the first error grounding found in it, if any."""
        started, sim_started = time.perf_counter(), self.world.time
        note, failure = "", None
        try:
            if finding is not None or g.action is None:
                span = finding.diagnostic.span if finding else None
                why = finding.diagnostic.message.split(": ", 1)[-1] if finding else f"`{g.step.action}` names no action"
                raise StepFailure(why, span)
            note = self._skill(g)
            self._effects(g)
        except StepFailure as failed:
            failure = failed
        return StepResult(
            g.index,
            str(g.step),
            failure is None,
            note if failure is None else failure.why,
            self.world.time - sim_started,
            time.perf_counter() - started,
            None if failure is None else failure.where,
        )

    def run(self, steps: Sequence[Step], start: int = 1) -> list[StepResult]:
        """Run `steps` from the `start`-th (1-based) on, until one fails."""
        grounded, findings = ground_steps(self.objects, steps)
        errors: dict[int, Finding] = {}
        for f in findings:
            if f.is_error and f.step is not None:
                errors.setdefault(f.step, f)
        results = []
        for g in grounded[start - 1 :]:
            results.append(self.run_step(g, errors.get(g.index)))
            if not results[-1].ok:
                break
        return results

    def goals(self) -> list[GoalResult]:
        return evaluate(self.world, self.kb, self.problem, self.logical)


def simulate(kb: ir.KnowledgeBase, problem: ir.Problem, steps: Sequence[Step], runner: Runner | None = None) -> Report:
    """Run `steps` in a new world of `problem` (or in `runner`'s) and judge its goals when every step ran."""
    runner = runner or Runner(kb, problem)
    report = Report(problem.name, len(steps), runner.run(steps))
    if report.completed:
        report.goals = runner.goals()
    return report
