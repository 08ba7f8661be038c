"""The skills a plan's actions run, by the name in their skill binding (`arm.pick(part)` runs `pick`).

A skill takes a `SkillContext` (the world and its robot) and the binding's arguments (object
names, or the step's text and list values), acts on the world and returns a short note; it raises
`SkillError` when it cannot do its job. Skills that move things need a gripper (`Skill.hand`); the
robot is the binding's prefix (`arm` of `arm.pick`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from thinknet_dsl.sim.gripper import SLOW, SPEED, TOLERANCE, Gripper, mount_target
from thinknet_dsl.sim.scene import TABLE
from thinknet_dsl.sim.world import SkillError, World, angle, relative

ANGLE_TOLERANCE = 2.0  # degrees
REST_SPEED = 0.02  # m/s: an object moving slower lies still
OFF_TABLE = -0.01  # m: an object lower than this has fallen off the table
SLOW_FROM = 0.01  # m: the guarded last stretch of an insertion
REST_GAP = 0.01  # m between the bottom of an object and the top of what it lies on
REST_HEIGHT = 0.001  # m above the table where a carried assembly is put down
LOOP_TOLERANCE = (0.02, 15.0)  # m, degrees: a joint that closes a loop pulls its parts the last bit together


@dataclass
class SkillContext:
    """What a skill acts on: the world and the robot that runs it."""

    world: World
    robot: str

    @property
    def gripper(self) -> Gripper:
        return Gripper(self.world, self.robot)


@dataclass(frozen=True)
class Skill:
    """A skill: the function that runs it, and whether it needs a gripper."""

    run: Callable[..., str]
    hand: bool
    """It needs a gripper."""


def joint_error(world: World, part: str, onto: str) -> tuple[float, float]:
    """How far `part` is from its mount on `onto`: metres and degrees."""
    pos, quat = relative(*world.pose(onto), *world.pose(part))
    mount = world.scene.mounts[(part, onto)]
    return float(np.linalg.norm(pos - np.array(mount.pos))), angle(quat)


def joint_problem(world: World, part: str, onto: str) -> str | None:
    """Why the joint of `part` on `onto` is not made, or None when it is."""
    if (part, onto) not in world.scene.mounts:
        return f"`{onto}` has no mount for `{part}`"
    if not world.joined(part, onto):
        return f"`{part}` is not joined to `{onto}`"
    distance, degrees = joint_error(world, part, onto)
    if distance > TOLERANCE or degrees > ANGLE_TOLERANCE:
        return f"`{part}` is {distance * 1000:.1f} mm and {degrees:.1f}° off its mount on `{onto}`"
    return None


def _where(world: World, name: str) -> str:
    pos, _ = world.pose(name)
    velocity = float(np.linalg.norm(world.data.cvel[world.body[name]][3:]))
    if pos[2] < OFF_TABLE or abs(pos[0]) > TABLE[0] or abs(pos[1]) > TABLE[1]:
        raise SkillError(f"`{name}` is not on the table: it is at ({pos[0]:.2f}, {pos[1]:.2f}, {pos[2]:.2f})")
    if velocity > REST_SPEED and world.held_by(name) is None:
        raise SkillError(f"`{name}` is still moving ({velocity:.2f} m/s)")
    return f"({pos[0]:.3f}, {pos[1]:.3f}, {pos[2]:.3f})"


def locate(ctx: SkillContext, *parts: object) -> str:
    """Find every object of the problem from the simulator's state: each on the table, at rest."""
    for name in ctx.world.scene.bodies:
        _where(ctx.world, name)
    return f"located {len(ctx.world.scene.bodies)} objects"


def identify(ctx: SkillContext, part: str) -> str:
    """Find one object: where it lies now."""
    return f"`{part}` at {_where(ctx.world, part)}"


def classify(ctx: SkillContext) -> str:
    """Recognise every object by kind (each one found where it lies)."""
    return locate(ctx).replace("located", "classified")


def lay_out(ctx: SkillContext, *parts: object) -> str:
    """The loose parts lie laid out on the work area from the start: check that each does."""
    world = ctx.world
    loose = [n for n in world.scene.bodies if n not in world.scene.products]
    for name in loose:
        _where(world, name)
    return f"{len(loose)} parts laid out"


def pick(ctx: SkillContext, part: str) -> str:
    """Take `part` (with what is joined to it): over it, down onto its top, grasp, lift, back over the base."""
    gripper = ctx.gripper
    if gripper.held is not None:
        raise SkillError(f"the gripper of `{ctx.robot}` already holds `{gripper.held}`")
    carried = ctx.world.group(part)
    on_top = [n for n in ctx.world.scene.bodies if n not in carried and resting_problem(ctx.world, n, part) is None]
    if on_top:
        raise SkillError(f"{', '.join(f'`{n}`' for n in on_top)} lie(s) on `{part}`: take it off first")
    gripper.travel(gripper.grasp_point(part))
    gripper.grasp(part)
    height = gripper.travel_height()
    gripper.move(np.array([*gripper.pos[:2], height]))
    gripper.move(np.array([*gripper.hand.base[:2], height]))  # out of the other robots' way
    return f"holding `{part}`"


def lift(ctx: SkillContext, part: str, support: str) -> str:
    """Take `part` off the object it lies on (unstack): refused when it does not lie on `support`."""
    problem = resting_problem(ctx.world, part, support)
    if problem is not None:
        raise SkillError(problem)
    return pick(ctx, part)


def resting_problem(world: World, part: str, support: str) -> str | None:
    """Why `part` does not lie on `support`, or None when it does."""
    if world.held_by(part) is not None:
        return f"`{part}` is held, it lies on nothing"
    (x, y, _), (sx, sy, _) = world.pose(part)[0], world.pose(support)[0]
    half = world.scene.bodies[support].half
    bottom, top = world.bottom({part}), world.top(support)
    if abs(bottom - top) > REST_GAP or abs(x - sx) > half[0] or abs(y - sy) > half[1]:
        return f"`{part}` does not lie on `{support}`"
    return None


def _held_part(ctx: SkillContext, part: str) -> Gripper:
    """The gripper, checked to hold `part`."""
    gripper = ctx.gripper
    held = gripper.held
    if held is None:
        raise SkillError(f"the gripper of `{ctx.robot}` holds nothing: `{part}` must be picked first")
    if held != part:
        raise SkillError(f"the gripper of `{ctx.robot}` holds `{held}`, not `{part}`")
    return gripper


def place(ctx: SkillContext, item: str, location: str) -> str:
    """Put the held `item` down at its slot at `location` and let go of it."""
    world = ctx.world
    gripper = _held_part(ctx, item)
    slot = world.scene.slots.get((item, location))
    if slot is None:
        goal = [f"`{p}`" for i, p in world.scene.slots if i == item]
        where = f"; the goal puts it at {', '.join(goal)}" if goal else "; the goal puts it nowhere"
        raise SkillError(f"`{location}` has no place for `{item}`{where}")
    target = world.pose(location)[0] + np.array(slot.pos)
    carried = world.group(item)
    _check_free(world, carried, location, target - world.pose(item)[0])
    gripper.carry_to(target)
    gripper.release()
    gripper.move(gripper.pos + np.array([0.0, 0.0, 0.04]), guard=False)
    return f"`{item}` put at `{location}`"


def wipe(ctx: SkillContext, *area: object) -> str:
    """Sweep the free hand over the work area, a hand's height above the table."""
    gripper = ctx.gripper
    if gripper.held is not None:
        raise SkillError(f"the gripper of `{ctx.robot}` holds `{gripper.held}`: it cannot wipe")
    base = np.array(gripper.hand.base)
    height = gripper.travel_height()
    for dx, dy in ((-0.15, -0.15), (0.15, -0.15), (0.15, -0.05), (-0.15, -0.05)):
        gripper.move(base + np.array([dx, dy, height]))
    return "wiped"


def _mount(ctx: SkillContext, part: str, onto: str, slow: bool) -> str:
    world, gripper = ctx.world, _held_part(ctx, part)
    if (part, onto) not in world.scene.mounts:
        goal = [f"`{o}`" for p, o in world.scene.mounts if p == part]
        where = f"; the goal mounts it onto {', '.join(goal)}" if goal else "; the goal mounts it nowhere"
        raise SkillError(f"`{onto}` has no mount for `{part}`{where}")
    if world.joined(part, onto):
        raise SkillError(f"`{part}` is already joined to `{onto}`")
    carried = world.group(part)
    if onto in carried:  # a joint that closes a loop: the parts are in place already; put them down
        distance, degrees = joint_error(world, part, onto)
        if distance > LOOP_TOLERANCE[0] or degrees > LOOP_TOLERANCE[1]:
            raise SkillError(
                f"`{onto}` moves with `{part}`, {distance * 1000:.1f} mm and {degrees:.1f}° off its mount: "
                "it cannot be reached"
            )
        down = world.pose(part)[0] - np.array([0.0, 0.0, world.bottom(carried) - REST_HEIGHT])
        gripper.carry_to(down, SLOW if slow else SPEED)
    else:
        target = mount_target(world, part, onto)
        _check_free(world, carried, onto, target - world.pose(part)[0])
        gripper.carry_to(target, SLOW if slow else SPEED, SLOW_FROM if slow else 0.0)
    world.data.eq_active[world.joint[(part, onto)]] = 1
    world.step(20)
    return f"`{part}` joined to `{onto}`"


def _check_free(world: World, carried: set[str], onto: str, shift: np.ndarray) -> None:
    """Refuse to mount when something lies where the carried parts would go (parts of one product pass)."""
    around = world.group(onto) | set(world.scene.component(onto))
    for name in carried:
        pos = world.pose(name)[0] + shift
        half = np.array(world.scene.bodies[name].half) - 0.001
        for other in world.scene.bodies:
            if other in carried or other in around:
                continue
            other_pos = world.pose(other)[0]
            other_half = np.array(world.scene.bodies[other].half)
            if np.all(np.abs(pos - other_pos) < half + other_half):
                raise SkillError(f"the place of `{name}` on `{onto}` is occupied by `{other}`")


def attach(ctx: SkillContext, part: str, onto: str, *how: object) -> str:
    """Put the held `part` at its mount on `onto` and join them; the gripper keeps holding it."""
    return _mount(ctx, part, onto, slow=False)


def insert(ctx: SkillContext, part: str, onto: str, *how: object) -> str:
    """Like `attach`, the last centimetre a slow guarded descent (a screw is driven the same way)."""
    return _mount(ctx, part, onto, slow=True)


def check(ctx: SkillContext, part: str, onto: str, *checkpoints: object) -> str:
    """Let go of `part` (if the gripper holds it) and lift the gripper, then check its joint on `onto` physically."""
    world, gripper = ctx.world, ctx.gripper
    if gripper.held is not None and gripper.held in world.group(part):
        gripper.release()
        gripper.move(gripper.pos + np.array([0.0, 0.0, 0.04]), guard=False)
    problem = joint_problem(world, part, onto)
    if problem is not None:
        raise SkillError(problem)
    distance, _ = joint_error(world, part, onto)
    return f"`{part}` on `{onto}` within {distance * 1000:.1f} mm"


def inspect(ctx: SkillContext, *checkpoints: object) -> str:
    """Check every joint made so far, and that nothing fell off the table."""
    world = ctx.world
    made = [key for key in world.scene.mounts if world.joined(*key)]
    for part, onto in made:
        problem = joint_problem(world, part, onto)
        if problem is not None:
            raise SkillError(problem)
    for name in world.scene.bodies:
        _where(world, name)
    return f"{len(made)} joints hold"


def report(ctx: SkillContext, *what: object) -> str:
    """Report completion (nothing physical)."""
    return "reported"


SKILLS: dict[str, Skill] = {
    "locate": Skill(locate, hand=False),
    "identify": Skill(identify, hand=False),
    "classify": Skill(classify, hand=False),
    "lay_out": Skill(lay_out, hand=False),
    "pick": Skill(pick, hand=True),
    "attach": Skill(attach, hand=True),
    "insert": Skill(insert, hand=True),
    "screw": Skill(insert, hand=True),
    "check": Skill(check, hand=True),
    "lift": Skill(lift, hand=True),
    "place": Skill(place, hand=True),
    "wipe": Skill(wipe, hand=True),
    "inspect": Skill(inspect, hand=False),
    "report": Skill(report, hand=False),
}


def split(binding: str) -> tuple[str | None, str]:
    """`arm.pick` -> (`arm`, `pick`); a binding without a robot -> (None, name)."""
    robot, _, name = binding.rpartition(".")
    return robot or None, name
