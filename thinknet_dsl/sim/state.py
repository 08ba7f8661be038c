"""Saving and restoring the whole simulator state, so that a run can be replayed from any step.

`physics.get_state()` and `mjSTATE_PHYSICS` leave out which equality constraints are active,
and a grasp also writes the weld's relative pose into the model (`eq_data`): a snapshot keeps
MuJoCo's integration state (time, positions, velocities, mocap poses, constraint activations,
warm start) and the welds' data.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from thinknet_dsl.sim.world import World

SPEC = mujoco.mjtState.mjSTATE_INTEGRATION


@dataclass(frozen=True)
class Snapshot:
    """The simulator's state at one moment."""

    state: np.ndarray
    eq_data: np.ndarray


def save(world: World) -> Snapshot:
    state = np.empty(mujoco.mj_stateSize(world.model, SPEC))
    mujoco.mj_getState(world.model, world.data, state, SPEC)
    return Snapshot(state, world.model.eq_data.copy())


def restore(world: World, snapshot: Snapshot) -> None:
    """Put `world` (of the same scene) in the state of `snapshot`."""
    mujoco.mj_setState(world.model, world.data, snapshot.state, SPEC)
    world.model.eq_data[:] = snapshot.eq_data
    mujoco.mj_forward(world.model, world.data)


def difference(a: World, b: World) -> float:
    """The largest distance (m) between the positions of one object in two worlds of the same scene."""
    return max(float(np.linalg.norm(a.pose(name)[0] - b.pose(name)[0])) for name in a.scene.bodies)
