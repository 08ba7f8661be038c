"""The simulator: a scene built as MJCF with dm-control's `mjcf`, stepped by MuJoCo.

Grippers are mocap bodies that touch nothing; a grasp is a weld equality constraint from the
gripper to the object, a joint a weld from the mounted-onto part to the mounted part. Parts of
one assembly do not collide with each other (their mounts may overlap); everything else collides.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np
from dm_control import mjcf

from thinknet_dsl.sim.scene import TABLE, Scene

TIMESTEP = 0.002  # seconds
# Stiff welds: a chain of light parts carried by one of them sags well under a millimetre and a
# degree (with the default torque scale of 1 a wire carrying the solar panel and the motor tilts 6°).
WELD_SOLREF = (0.005, 1.0)
WELD_SOLIMP = (0.99, 0.999, 0.001)
WELD_TORQUESCALE = 20
GRIPPER_RGBA = (0.25, 0.25, 0.28, 1.0)
START_HEIGHT = 0.25  # the grippers' home above their base
GRIPPER_GROUP = 1  # the geom group of the grippers and their bases (a picture may hide it)


class SkillError(Exception):
    """A skill could not do its job; the message says why, physically."""


def _gripper(root: mjcf.RootElement, scene: Scene, robot: str) -> None:
    hand = scene.hands[robot]
    x, y, _ = hand.base
    root.worldbody.add(
        "geom",
        name=f"base:{robot}",
        type="cylinder",
        size=[0.04, 0.003],
        pos=[x, y, 0.003],
        rgba=[0.3, 0.3, 0.35, 1],
        group=GRIPPER_GROUP,
        contype=0,
        conaffinity=0,
    )
    body = root.worldbody.add("body", name=f"gripper:{robot}", mocap=True, pos=[x, y, START_HEIGHT])
    visual = {"contype": 0, "conaffinity": 0, "rgba": GRIPPER_RGBA, "group": GRIPPER_GROUP}
    body.add("geom", type="box", size=[0.03, 0.012, 0.008], pos=[0, 0, 0.05], **visual)
    body.add("geom", type="cylinder", size=[0.008, 0.08], pos=[0, 0, 0.13], **visual)
    for side in (-1, 1):
        body.add("geom", type="box", size=[0.004, 0.008, 0.02], pos=[side * 0.026, 0, 0.025], **visual)


def to_mjcf(scene: Scene) -> mjcf.RootElement:
    """The MJCF model of `scene`."""
    root = mjcf.RootElement(model=scene.problem)
    root.option.timestep = TIMESTEP
    root.visual.quality.shadowsize = 0
    root.visual.quality.offsamples = 0
    root.visual.headlight.ambient = [0.35, 0.35, 0.35]
    root.worldbody.add("light", directional=True, castshadow=False, pos=[0, -0.5, 1.5], dir=[0, 0.3, -1])
    root.worldbody.add(
        "geom",
        name="floor",
        type="plane",
        size=[2, 2, 0.1],
        pos=[0, 0, -0.75],
        rgba=[0.85, 0.85, 0.82, 1],
        contype=0,
        conaffinity=0,
    )
    root.worldbody.add(
        "geom",
        name="table",
        type="box",
        size=list(TABLE),
        pos=[0, 0, -TABLE[2]],
        rgba=[0.72, 0.6, 0.45, 1],
        friction=[0.8, 0.01, 0.001],
    )
    root.worldbody.add("camera", name="overview", pos=[0, -0.75, 0.6], xyaxes=[1, 0, 0, 0, 0.7, 0.75])
    for product in scene.products:
        x, y, _ = scene.bodies[product].pos
        root.worldbody.add(
            "camera", name=f"product:{product}", pos=[x, y - 0.32, 0.26], mode="targetbody", target=product
        )
    for body in scene.bodies.values():
        element = root.worldbody.add("body", name=body.name, pos=list(body.pos))
        if not body.fixed:
            element.add("freejoint", name=body.name)
        element.add(
            "geom",
            type=body.shape,
            size=list(body.geom_size),
            mass=body.mass,
            rgba=list(body.rgba),
            friction=[0.8, 0.01, 0.001],
        )
    for mount in scene.mounts.values():
        target = root.find("body", mount.onto)
        target.add(
            "site",
            name=f"mount:{mount.part}:{mount.onto}",
            pos=list(mount.pos),
            size=[0.003],
            rgba=[1, 0, 0, 0.5],
            group=3,
        )
        root.equality.add(
            "weld",
            name=f"mount:{mount.part}:{mount.onto}",
            body1=mount.onto,
            body2=mount.part,
            relpose=[*mount.pos, 1, 0, 0, 0],
            active=False,
            solref=list(WELD_SOLREF),
            solimp=list(WELD_SOLIMP),
            torquescale=WELD_TORQUESCALE,
        )
    for robot in scene.hands:
        _gripper(root, scene, robot)
        for name in scene.bodies:
            root.equality.add(
                "weld",
                name=f"grip:{robot}:{name}",
                body1=f"gripper:{robot}",
                body2=name,
                active=False,
                solref=list(WELD_SOLREF),
                solimp=list(WELD_SOLIMP),
                torquescale=WELD_TORQUESCALE,
            )
    for members in scene.components:
        for i, a in enumerate(members):
            for b in members[i + 1 :]:
                root.contact.add("exclude", body1=a, body2=b)
    return root


def relative(pos_a: np.ndarray, quat_a: np.ndarray, pos_b: np.ndarray, quat_b: np.ndarray):
    """The pose of frame b in frame a."""
    inverse = np.zeros(4)
    mujoco.mju_negQuat(inverse, quat_a)
    pos, quat = np.zeros(3), np.zeros(4)
    mujoco.mju_rotVecQuat(pos, pos_b - pos_a, inverse)
    mujoco.mju_mulQuat(quat, inverse, quat_b)
    return pos, quat


def compose(pos_a: np.ndarray, quat_a: np.ndarray, pos_b: np.ndarray, quat_b: np.ndarray):
    """Frame b, given in frame a, in the world."""
    pos, quat = np.zeros(3), np.zeros(4)
    mujoco.mju_rotVecQuat(pos, pos_b, quat_a)
    mujoco.mju_mulQuat(quat, quat_a, quat_b)
    return pos + pos_a, quat


def angle(quat: np.ndarray) -> float:
    """The rotation angle of a unit quaternion, in degrees."""
    return float(np.degrees(2 * np.arccos(min(1.0, abs(float(quat[0]))))))


class World:
    """A scene's model and data, with names for its bodies, grippers and welds."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self.model = mujoco.MjModel.from_xml_string(to_mjcf(scene).to_xml_string())
        self.model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_SLEEP
        self.data = mujoco.MjData(self.model)
        model = self.model
        self.body = {name: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) for name in scene.bodies}
        self.names = {index: name for name, index in self.body.items()}
        self.mocap = {
            robot: int(model.body_mocapid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"gripper:{robot}")])
            for robot in scene.hands
        }
        self.grip = {
            (robot, name): mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, f"grip:{robot}:{name}")
            for robot in scene.hands
            for name in scene.bodies
        }
        self.joint = {
            key: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, f"mount:{key[0]}:{key[1]}")
            for key in scene.mounts
        }
        self.on_step: list[Callable[[World], None]] = []
        mujoco.mj_forward(model, self.data)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def step(self, count: int = 1) -> None:
        for _ in range(count):
            mujoco.mj_step(self.model, self.data)
            for hook in self.on_step:
                hook(self)

    def pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        index = self.body[name]
        return self.data.xpos[index].copy(), self.data.xquat[index].copy()

    def gripper_pos(self, robot: str) -> np.ndarray:
        return self.data.mocap_pos[self.mocap[robot]].copy()

    def held(self, robot: str) -> str | None:
        """The object `robot`'s gripper holds, if any."""
        return next((name for (r, name), eq in self.grip.items() if r == robot and self.data.eq_active[eq]), None)

    def held_by(self, name: str) -> str | None:
        """The robot whose gripper holds `name` or something joined to it, if any."""
        carried = self.group(name)
        return next((robot for robot in self.scene.hands if self.held(robot) in carried), None)

    def joined(self, part: str, onto: str) -> bool:
        eq = self.joint.get((part, onto))
        return eq is not None and bool(self.data.eq_active[eq])

    def group(self, name: str) -> set[str]:
        """The objects rigidly joined to `name` by active joints (itself included)."""
        found, queue = {name}, [name]
        while queue:
            node = queue.pop()
            for (part, onto), eq in self.joint.items():
                if self.data.eq_active[eq] and node in (part, onto):
                    other = onto if node == part else part
                    if other not in found:
                        found.add(other)
                        queue.append(other)
        return found

    def mass(self, names: set[str]) -> float:
        return float(sum(self.model.body_mass[self.body[n]] for n in names))

    def bottom(self, names: set[str]) -> float:
        """The lowest z of the bounding boxes of `names`."""
        return min(float(self.data.xpos[self.body[n]][2]) - self.scene.bodies[n].half[2] for n in names)

    def top(self, name: str) -> float:
        return float(self.data.xpos[self.body[name]][2]) + self.scene.bodies[name].half[2]

    def contacts(self, names: set[str]) -> list[tuple[str, float]]:
        """Contacts of bodies `names` with anything else: the other body's name and the normal force (N)."""
        data, model = self.data, self.model
        if data.ncon == 0:
            return []
        ids = np.array([self.body[n] for n in names])
        bodies = model.geom_bodyid[data.contact.geom[: data.ncon]]
        inside = np.isin(bodies, ids)
        found = []
        force = np.zeros(6)
        for i in np.nonzero(inside[:, 0] != inside[:, 1])[0]:
            mujoco.mj_contactForce(model, data, int(i), force)
            other = int(bodies[i][1] if inside[i][0] else bodies[i][0])
            found.append((self.names.get(other, "the table"), float(force[0])))
        return found
