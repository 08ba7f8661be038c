"""A robot's gripper: a mocap body moved in straight lines, grasping by a weld at the current relative pose.

Moves are guarded while the gripper holds something: a contact force on the held assembly above
`FORCE_LIMIT`, or the held part lagging behind the gripper (it is blocked), stops the move with a
`SkillError` instead of pushing things aside. Targets beyond the robot's reach, grasping while
holding and lifting more than the robot's payload are refused before anything moves.
"""

from __future__ import annotations

import math

import numpy as np

from thinknet_dsl.sim.world import TIMESTEP, SkillError, World, compose, relative

SPEED = 0.5  # m/s, moving freely
SLOW = 0.04  # m/s, the guarded last centimetres of an insertion
FORCE_LIMIT = 15.0  # N
LAG_LIMIT = 0.02  # m between where the held part is and where the gripper carries it
CLEARANCE = 0.05  # m above the tallest thing on the table while travelling
GUARD_EVERY = 5  # steps between guard checks
SETTLE = 0.04  # s to let things come to rest after a move
TOLERANCE = 0.003  # m: a part is where it should be


def _name(names: set[str]) -> str:
    return ", ".join(f"`{n}`" for n in sorted(names))


class Gripper:
    """The gripper of `robot` in `world`."""

    def __init__(self, world: World, robot: str) -> None:
        self.world = world
        self.robot = robot
        self.hand = world.scene.hands[robot]

    @property
    def held(self) -> str | None:
        return self.world.held(self.robot)

    @property
    def pos(self) -> np.ndarray:
        return self.world.gripper_pos(self.robot)

    def _eq(self, name: str) -> int:
        return self.world.grip[(self.robot, name)]

    def check_reach(self, point: np.ndarray) -> None:
        distance = float(np.linalg.norm(point - np.array(self.hand.base)))
        if distance > self.hand.reach:
            raise SkillError(
                f"the target ({point[0]:.2f}, {point[1]:.2f}, {point[2]:.2f}) is out of reach of `{self.robot}`: "
                f"{distance:.2f} m from its base, its reach is {self.hand.reach:.2f} m"
            )

    def _guard(self, carried: set[str]) -> None:
        world = self.world
        for other, force in world.contacts(carried):
            if force > FORCE_LIMIT:
                raise SkillError(
                    f"contact force {force:.1f} N between {_name(carried)} and `{other}` exceeds the limit "
                    f"of {FORCE_LIMIT:.0f} N"
                )
        held = self.held
        if held is None:
            return
        offset = world.model.eq_data[self._eq(held), 3:6]
        expected = self.pos + offset
        lag = float(np.linalg.norm(world.pose(held)[0] - expected))
        if lag > LAG_LIMIT:
            raise SkillError(f"`{held}` is blocked: it lags {lag * 1000:.0f} mm behind the gripper")

    def move(self, target: np.ndarray, speed: float = SPEED, guard: bool = True) -> None:
        """Move the gripper in a straight line to `target`, then let things settle."""
        self.check_reach(target)
        world = self.world
        mocap = world.mocap[self.robot]
        start = self.pos
        count = max(1, math.ceil(float(np.linalg.norm(target - start)) / (speed * TIMESTEP)))
        held = self.held
        carried = world.group(held) if held and guard else set()
        for k in range(1, count + 1):
            world.data.mocap_pos[mocap] = start + (target - start) * (k / count)
            world.step()
            if carried and k % GUARD_EVERY == 0:
                self._guard(carried)
        world.step(round(SETTLE / TIMESTEP))
        if carried:
            self._guard(carried)

    def travel_height(self) -> float:
        """The gripper's height for travelling: what it carries clears the tallest other thing on the table."""
        world = self.world
        held = self.held
        carried = world.group(held) if held else set()
        others = [n for n in world.scene.bodies if n not in carried]
        top = max((float(world.pose(n)[0][2]) + world.scene.bodies[n].half[2] for n in others), default=0.0)
        hang = float(self.pos[2]) - world.bottom(carried) if carried else 0.0
        return max(top, 0.0) + CLEARANCE + hang

    def travel(self, target: np.ndarray, final_speed: float = SPEED, slow_from: float = 0.0) -> None:
        """Up, across and down to `target`; the last `slow_from` metres at `final_speed`."""
        self.check_reach(target)
        height = max(self.travel_height(), float(target[2]) + slow_from)
        here = self.pos
        self.move(np.array([here[0], here[1], height]))
        self.move(np.array([target[0], target[1], height]))
        if slow_from > 0:
            self.move(np.array([target[0], target[1], float(target[2]) + slow_from]))
        self.move(target, final_speed)

    def grasp(self, name: str, payload: bool = True) -> None:
        """Hold `name` (and what is joined to it) by a weld at the current relative pose; `payload`: refuse
        what is heavier than the robot may lift."""
        held = self.held
        if held is not None:
            raise SkillError(f"the gripper of `{self.robot}` already holds `{held}`")
        world = self.world
        carried = world.group(name)
        mass = world.mass(carried)
        if payload and self.hand.payload is not None and mass > self.hand.payload:
            raise SkillError(
                f"{_name(carried)} weigh {mass:.2f} kg, more than the payload of `{self.robot}` "
                f"({self.hand.payload:.2f} kg)"
            )
        pos, quat = relative(self.pos, world.data.mocap_quat[world.mocap[self.robot]], *world.pose(name))
        eq = self._eq(name)
        world.model.eq_data[eq, 3:6] = pos
        world.model.eq_data[eq, 6:10] = quat
        world.data.eq_active[eq] = 1

    def release(self) -> None:
        held = self.held
        if held is not None:
            self.world.data.eq_active[self._eq(held)] = 0

    def grasp_point(self, name: str) -> np.ndarray:
        pos, _ = self.world.pose(name)
        return pos + np.array([0.0, 0.0, self.world.scene.bodies[name].half[2]])

    def carry_to(self, part_target: np.ndarray, speed: float = SPEED, slow_from: float = 0.0) -> None:
        """Move the held part's origin to `part_target`, carrying what is joined to it."""
        held = self.held
        assert held is not None
        offset = self.pos - self.world.pose(held)[0]
        self.travel(part_target + offset, speed, slow_from)
        error = float(np.linalg.norm(self.world.pose(held)[0] - part_target))
        if error > TOLERANCE:
            raise SkillError(f"`{held}` ended {error * 1000:.1f} mm from its target")


def mount_target(world: World, part: str, onto: str) -> np.ndarray:
    """Where `part`'s origin goes on `onto` now."""
    mount = world.scene.mounts[(part, onto)]
    pos, _ = compose(*world.pose(onto), np.array(mount.pos), np.array([1.0, 0.0, 0.0, 0.0]))
    return pos
