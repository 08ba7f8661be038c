"""Goal atoms on the physical state.

A predicate with a physical meaning is measured: `attached(p, to)` holds when the joint's weld
is active and `p` sits at its mount within tolerance, also while the product is lifted and
moved by its base; `holding(x)` (or `gripping`, `pinching`) when a gripper's weld holds `x`;
`hand_empty` (or `gripper_free`, `tongs_free`) when the gripper holds nothing; `on(x, y)` when
`x` lies on `y`, `on_table(x)` on the table, `clear(x)` when nothing lies on `x`, `stored(x, at)`
(or `at(x, at)`) when `x` lies at the location `at`, let go of. A hand
predicate is about the robots whose actions change it. Every other predicate (`reported`,
`checked`, ...) has no physical meaning: it holds when the skills of the steps that establish
it ran successfully ("logical").
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from thinknet_dsl.model import ir
from thinknet_dsl.sim.gripper import Gripper
from thinknet_dsl.sim.skills import REST_GAP, joint_problem, resting_problem, split
from thinknet_dsl.sim.state import restore, save
from thinknet_dsl.sim.world import TIMESTEP, World
from thinknet_dsl.verify.execute import GroundAtom, show_atom

SHAKE = np.array([0.05, 0.03, 0.06])  # m: how far the base is moved to test the joints
SHAKE_SPEED = 0.3  # m/s

Measure = Callable[[World, tuple[str, ...], tuple[str, ...]], str | None]


def _attached(world: World, robots: tuple[str, ...], args: tuple[str, ...]) -> str | None:
    return joint_problem(world, args[0], args[1])


def _holding(world: World, robots: tuple[str, ...], args: tuple[str, ...]) -> str | None:
    if any(world.held(robot) == args[0] for robot in robots):
        return None
    holds = [f"`{robot}` holds `{world.held(robot)}`" for robot in robots if world.held(robot)]
    return f"no gripper holds `{args[0]}`" + (f" ({', '.join(holds)})" if holds else "")


def _hand_empty(world: World, robots: tuple[str, ...], args: tuple[str, ...]) -> str | None:
    holds = [f"the gripper of `{robot}` holds `{world.held(robot)}`" for robot in robots if world.held(robot)]
    return "; ".join(holds) or None


def _on(world: World, robots: tuple[str, ...], args: tuple[str, ...]) -> str | None:
    return resting_problem(world, args[0], args[1])


def _on_table(world: World, robots: tuple[str, ...], args: tuple[str, ...]) -> str | None:
    if world.held_by(args[0]) is not None or world.bottom({args[0]}) > REST_GAP:
        return f"`{args[0]}` does not lie on the table"
    return None


def _clear(world: World, robots: tuple[str, ...], args: tuple[str, ...]) -> str | None:
    on_it = [n for n in world.scene.bodies if n != args[0] and resting_problem(world, n, args[0]) is None]
    return f"{', '.join(f'`{n}`' for n in on_it)} lie(s) on `{args[0]}`" if on_it else None


def _stored(world: World, robots: tuple[str, ...], args: tuple[str, ...]) -> str | None:
    item, place = args
    (x, y, _), (px, py, _) = world.pose(item)[0], world.pose(place)[0]
    half = world.scene.bodies[place].half
    inside = abs(x - px) <= half[0] and abs(y - py) <= half[1] and world.bottom({item}) >= world.top(place) - REST_GAP
    if world.held_by(item) is not None or not inside:
        return f"`{item}` is not at `{place}`"
    return None


PHYSICAL: dict[str, tuple[int, Measure]] = {
    "on": (2, _on),
    "on_table": (1, _on_table),
    "clear": (1, _clear),
    "stored": (2, _stored),
    "at": (2, _stored),
    "attached": (2, _attached),
    "holding": (1, _holding),
    "gripping": (1, _holding),
    "pinching": (1, _holding),
    "hand_empty": (0, _hand_empty),
    "gripper_free": (0, _hand_empty),
    "tongs_free": (0, _hand_empty),
}


def is_physical(predicate: str, arity: int) -> bool:
    return predicate in PHYSICAL and PHYSICAL[predicate][0] == arity


def hands_for(kb: ir.KnowledgeBase, predicate: str, hands: Iterable[str]) -> tuple[str, ...]:
    """The grippers a hand predicate is about: those of the robots whose actions' effects change it."""
    hands = tuple(hands)
    robots = {
        split(action.skill.name)[0]
        for action in kb.actions.values()
        if action.skill is not None and any(e.predicate == predicate for e in action.effect)
    }
    return tuple(h for h in hands if h in robots) or hands


def measure(world: World, kb: ir.KnowledgeBase, atom: GroundAtom) -> str | None:
    """Why a physical atom does not hold now, or None when it does."""
    predicate, args = atom
    return PHYSICAL[predicate][1](world, hands_for(kb, predicate, world.scene.hands), args)


def shaken(world: World, product: str, joints: Iterable[tuple[str, str]]) -> dict[tuple[str, str], str | None]:
    """Lift and move `product` by its base with a gripper, then measure `joints`; the world is restored after.

    The shake is no part of the run: the world's step hooks (a recorder) do not see it."""
    snapshot, hooks = save(world), world.on_step[:]
    world.on_step.clear()
    try:
        robot = next(iter(world.scene.hands))
        gripper = Gripper(world, robot)
        gripper.release()
        world.data.mocap_pos[world.mocap[robot]] = gripper.grasp_point(product)
        world.step()
        gripper.grasp(product, payload=False)
        start = gripper.pos
        steps = round(float(np.linalg.norm(SHAKE)) / SHAKE_SPEED / TIMESTEP)
        for k in range(1, steps + 1):
            world.data.mocap_pos[world.mocap[robot]] = start + SHAKE * (k / steps)
            world.step()
        world.step(round(0.1 / TIMESTEP))
        return {joint: joint_problem(world, *joint) for joint in joints}
    finally:
        restore(world, snapshot)
        world.on_step[:] = hooks


@dataclass(frozen=True)
class GoalResult:
    """One goal atom of the problem: whether it holds, how it was judged, and why not."""

    atom: str
    holds: bool
    physical: bool
    why: str | None = None
    span: ir.Span | None = None

    def as_json(self) -> dict[str, object]:
        return {
            "goal": self.atom,
            "holds": self.holds,
            "judged": "physical" if self.physical else "logical",
            "why": self.why,
            "where": str(self.span) if self.span else None,
        }


def evaluate(world: World, kb: ir.KnowledgeBase, problem: ir.Problem, logical: set[GroundAtom]) -> list[GoalResult]:
    """Every goal atom of `problem` judged on the world (physical predicates) or on `logical` (the others)."""
    atoms = [(goal, (goal.predicate, tuple(a.name for a in goal.args))) for goal in problem.goal]
    moved: dict[tuple[str, str], str | None] = {}
    wanted = [atom[1] for goal, atom in atoms if atom[0] == "attached" and len(atom[1]) == 2]
    for product in world.scene.products:
        members = set(world.scene.component(product))
        joints = [j for j in wanted if j in world.scene.mounts and j[0] in members]
        if joints and all(joint_problem(world, *j) is None for j in joints):
            moved.update(shaken(world, product, joints))
    results = []
    for goal, atom in atoms:
        shown = show_atom(atom)
        if is_physical(atom[0], len(atom[1])):
            why = measure(world, kb, atom)
            if why is None and atom[0] == "attached" and atom[1] in moved and moved[atom[1]] is not None:
                why = f"the joint does not hold when the product is moved: {moved[atom[1]]}"
            holds = (why is None) != goal.negated
            results.append(GoalResult(f"{'not ' if goal.negated else ''}{shown}", holds, True, why, goal.span))
        else:
            holds = (atom in logical) != goal.negated
            why = None if holds else "no step that establishes it ran" if not goal.negated else "a step established it"
            results.append(GoalResult(f"{'not ' if goal.negated else ''}{shown}", holds, False, why, goal.span))
    return results
