"""Simulation speed: the reference plans of `solar_car` and `desk_lamp` run without rendering, then rendered frames.

Run: `python bench/simulate.py [--repeat 3] [--frames 60] [--json out.json]`. For each problem it
plans with Fast Downward (`tnetc solve`, not timed), then times building the scene (MJCF and
compiling it), running every step (skills, guards, effect checks: the real-time factor is the
simulated time over this wall time, best of `--repeat`), judging the goals (the joints shaken
included), and one `mj_step` on the final scene. Rendering: milliseconds per 480x360 frame with
EGL (shadows and multisampling off), from the overview camera, over `--frames` frames.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco

from thinknet_dsl.backends.planning.solve import solve
from thinknet_dsl.compiler import compile_file
from thinknet_dsl.sim.execute import Runner
from thinknet_dsl.sim.render import Camera
from thinknet_dsl.verify.plan import Step

ASSEMBLY = Path(__file__).parent.parent / "examples" / "assembly.tnet"


def measure(kb, problem: str, repeat: int) -> dict[str, float]:
    plan, _ = solve(kb, problem)
    steps = [Step(s["action"], s["parameters"]) for s in plan["subtask_sequence"]]
    best: dict[str, float] = {}
    for _ in range(repeat):
        started = time.perf_counter()
        runner = Runner(kb, kb.problems[problem])
        built = time.perf_counter()
        results = runner.run(steps)
        ran = time.perf_counter()
        goals = runner.goals()
        judged = time.perf_counter()
        assert all(r.ok for r in results) and all(g.holds for g in goals), problem
        simulated = sum(r.sim_time for r in results)
        row = {
            "steps": len(steps),
            "bodies": len(runner.scene.bodies),
            "build_s": built - started,
            "run_s": ran - built,
            "goals_s": judged - ran,
            "simulated_s": simulated,
            "real_time_factor": simulated / (ran - built),
        }
        if not best or row["run_s"] < best["run_s"]:
            best = row
    world = runner.world
    count = 2000
    started = time.perf_counter()
    for _ in range(count):
        mujoco.mj_step(world.model, world.data)
    best["mj_step_us"] = (time.perf_counter() - started) / count * 1e6
    return best


def render(kb, frames: int) -> dict[str, float]:
    runner = Runner(kb, kb.problems["solar_car"])
    camera = Camera(runner.world)
    camera.frame()  # the first frame creates the OpenGL context
    started = time.perf_counter()
    for _ in range(frames):
        runner.world.step(50)
        camera.frame()
    total = time.perf_counter() - started
    runner.world.on_step.clear()
    started = time.perf_counter()
    for _ in range(frames):
        runner.world.step(50)
    stepping = time.perf_counter() - started
    return {"frames": frames, "ms_per_frame": (total - stepping) / frames * 1000, "backend": os.environ["MUJOCO_GL"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    kb = compile_file(ASSEMBLY).kb
    rows = {problem: measure(kb, problem, args.repeat) for problem in ("solar_car", "desk_lamp")}
    print(
        f"{'problem':<10} {'steps':>5} {'bodies':>6} {'build s':>8} {'run s':>7} {'goals s':>8} "
        f"{'simulated s':>11} {'x real time':>11} {'mj_step us':>10}"
    )
    for problem, r in rows.items():
        print(
            f"{problem:<10} {r['steps']:>5} {r['bodies']:>6} {r['build_s']:>8.2f} {r['run_s']:>7.2f} "
            f"{r['goals_s']:>8.2f} {r['simulated_s']:>11.1f} {r['real_time_factor']:>11.0f} {r['mj_step_us']:>10.1f}"
        )
    frames = render(kb, args.frames)
    print(
        f"rendering ({frames['backend']}, 480x360, no shadows or multisampling): {frames['ms_per_frame']:.1f} ms/frame"
    )
    if args.json:
        args.json.write_text(json.dumps({"runs": rows, "render": frames}, indent=2) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
