"""Pictures of a run, rendered headless (EGL unless `MUJOCO_GL` says otherwise): a GIF, PNG frames, one PNG.

Shadows and multisampling are off in the model (`visual/quality`), for speed.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np
from PIL import Image

from thinknet_dsl.base.output import make_folder, write_file
from thinknet_dsl.sim.world import GRIPPER_GROUP, TIMESTEP, World

if TYPE_CHECKING:
    from thinknet_dsl.sim.execute import Runner

SIZE = (480, 360)  # width, height in pixels


class RenderError(Exception):
    """Rendering is not possible here (no OpenGL backend), or a camera is unknown."""


def cameras(world: World) -> list[str]:
    return [mujoco.mj_id2name(world.model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(world.model.ncam)]


class Camera:
    """Renders `world` from one of its cameras."""

    def __init__(
        self, world: World, camera: str = "overview", size: tuple[int, int] = SIZE, grippers: bool = True
    ) -> None:
        if camera not in cameras(world):
            raise RenderError(f"no camera `{camera}`; the cameras: {', '.join(f'`{c}`' for c in cameras(world))}")
        self.world, self.camera = world, camera
        self.option = mujoco.MjvOption()
        self.option.geomgroup[GRIPPER_GROUP] = grippers
        try:
            self.renderer = mujoco.Renderer(world.model, size[1], size[0])
        except Exception as error:
            raise RenderError(f"cannot render (MUJOCO_GL={_backend()}): {error}") from None

    def frame(self) -> np.ndarray:
        self.renderer.update_scene(self.world.data, camera=self.camera, scene_option=self.option)
        return self.renderer.render().copy()

    def close(self) -> None:
        self.renderer.close()


def _backend() -> str:
    import os

    return os.environ.get("MUJOCO_GL", "")


class Recorder:
    """Collects a frame every 1/`fps` simulated seconds while the world steps."""

    def __init__(self, camera: Camera, fps: int) -> None:
        self.camera = camera
        self.every = max(1, round(1 / (fps * TIMESTEP)))
        self.fps = fps
        self.frames: list[np.ndarray] = []
        self._count = 0
        camera.world.on_step.append(self._step)
        self.frames.append(camera.frame())

    def _step(self, world: World) -> None:
        self._count += 1
        if self._count % self.every == 0:
            self.frames.append(self.camera.frame())


def _encoded(image: Image.Image, fmt: str, **options: object) -> bytes:
    buffer = io.BytesIO()
    image.save(buffer, format=fmt, **options)
    return buffer.getvalue()


def write_gif(frames: list[np.ndarray], path: Path, fps: int) -> None:
    images = [Image.fromarray(f) for f in frames]
    options = {
        "save_all": True,
        "append_images": images[1:],
        "duration": round(1000 / fps),
        "loop": 0,
        "optimize": True,
    }
    write_file(path, _encoded(images[0], "GIF", **options))


def write_pngs(frames: list[np.ndarray], folder: Path) -> list[Path]:
    make_folder(folder)
    written = []
    for index, frame in enumerate(frames, 1):
        path = folder / f"frame_{index:05d}.png"
        write_png(frame, path)
        written.append(path)
    return written


def write_png(frame: np.ndarray, path: Path) -> None:
    write_file(path, _encoded(Image.fromarray(frame), "PNG"))


def write_final_picture(runner: Runner, path: Path) -> None:
    """A PNG of the end of a run: the first product's camera (the overview if none), no gripper."""
    runner.world.on_step.clear()
    products = runner.scene.products
    view = Camera(runner.world, f"product:{products[0]}" if products else "overview", grippers=False)
    write_png(view.frame(), path)
