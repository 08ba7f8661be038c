"""`tnetc simulate`: run a plan or run file in the simulator and judge the problem's goals physically.

Exit status: 0 every step ran and every goal holds, 1 a step failed or a goal does not hold,
2 a usage or input error (a knowledge base with errors, an unknown problem, an unreadable plan,
a problem that cannot become a scene, no rendering backend).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import click

from thinknet_dsl.compiler.command import usable
from thinknet_dsl.shell import (
    EXIT_FINDINGS,
    EXIT_OK,
    EXIT_USAGE,
    check_outputs,
    echo_diagnostics,
    fail,
    with_cache_options,
)


def _step_line(step) -> str:
    mark = "ok" if step.ok else "FAILED"
    timing = f"{step.sim_time:6.2f} s sim {step.wall_time * 1000:7.1f} ms"
    return f"{step.index:>4}. {mark:<6} {step.call:<48} {timing}  {step.why if step.ok else ''}".rstrip()


def report_text(report, plan: str, wall: float) -> str:
    """The report as text: a line per step, the failure located, then the goals and a summary."""
    lines = [_step_line(step) for step in report.steps]
    failed = [s for s in report.steps if not s.ok]
    lines += [f"error: {s.message}" for s in failed]
    for goal in report.goals:
        how = "physical" if goal.physical else "logical"
        state = "holds" if goal.holds else "does NOT hold"
        why = f": {goal.why}" if goal.why and not goal.holds else ""
        where = f"{goal.span}: " if goal.span and not goal.holds else ""
        lines.append(f"{where}goal `{goal.atom}` {state} ({how}){why}")
    simulated = sum(s.sim_time for s in report.steps)
    speed = f"{simulated:.1f} s simulated in {wall:.2f} s ({simulated / wall:.0f}x real time)" if wall > 0 else ""
    if failed:
        verdict = f"step {failed[0].index} of {report.total} failed"
    elif not report.completed:
        verdict = "the plan has no steps" if report.total == 0 else "the run stopped early"
    else:
        true = sum(g.holds for g in report.goals)
        verdict = f"all {report.total} steps ran; {true} of {len(report.goals)} goals hold"
    lines.append(f"Simulated `{plan}` for problem `{report.problem}`: {verdict}; {speed}.")
    return "\n".join(lines) + "\n"


@click.command(name="simulate")
@click.argument("file", type=click.Path(path_type=Path))
@click.argument("plan", type=click.Path(path_type=Path))
@click.option("--problem", required=True, help="The problem of FILE the plan is for.")
@click.option(
    "--render",
    "gif",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write a GIF of the run here.",
)
@click.option(
    "--frames",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Write the run's frames as PNG files into this folder.",
)
@click.option(
    "--picture",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write one PNG of the final state here (camera `product:BASE` of the first product).",
)
@click.option("--camera", default="overview", show_default=True, help="The camera of --render and --frames.")
@click.option("--fps", type=click.IntRange(1, 60), default=10, show_default=True, help="Frames per simulated second.")
@click.option(
    "--json",
    "json_out",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Also write the report as JSON here.",
)
@with_cache_options
def simulate(
    file: Path,
    plan: Path,
    problem: str,
    gif: Path | None,
    frames: Path | None,
    picture: Path | None,
    camera: str,
    fps: int,
    json_out: Path | None,
    cache_dir: Path | None,
    no_cache: bool,
) -> None:
    """Run PLAN (a plan or run file) for a problem of FILE in a physics simulation; check the goals physically."""
    if gif is not None and frames is not None:
        fail("give --render or --frames, not both")
    check_outputs([gif, picture, json_out], [frames])
    kb = usable(file, cache_dir, no_cache, "Nothing was simulated.", problem=problem, code=EXIT_USAGE).kb
    from thinknet_dsl.base.output import cannot_write, write_file
    from thinknet_dsl.verify.plan import read_plan

    read, diagnostics = read_plan(plan)
    if read is None:
        echo_diagnostics(diagnostics)
        sys.exit(EXIT_USAGE)
    try:
        from thinknet_dsl.sim.execute import Runner
        from thinknet_dsl.sim.execute import simulate as run_plan
        from thinknet_dsl.sim.render import Camera, Recorder, RenderError, write_final_picture, write_gif, write_pngs
        from thinknet_dsl.sim.scene import SceneError
    except ImportError as error:
        fail(f"the simulator is not installed ({error.name}): pip install 'thinknet-dsl[sim]'")
    started = time.perf_counter()
    try:
        runner = Runner(kb, kb.problems[problem])
        recorder = Recorder(Camera(runner.world, camera), fps) if gif or frames else None
    except (SceneError, RenderError) as error:
        fail(str(error))
    report = run_plan(kb, kb.problems[problem], read.flat(kb.tasks), runner)
    wall = time.perf_counter() - started
    click.echo(report_text(report, str(plan), wall), nl=False)
    try:
        if recorder is not None and gif is not None:
            write_gif(recorder.frames, gif, fps)
        elif recorder is not None and frames is not None:
            write_pngs(recorder.frames, frames)
        if picture is not None:
            write_final_picture(runner, picture)
        if json_out is not None:
            write_file(json_out, json.dumps(report.as_json(), indent=2, ensure_ascii=False) + "\n")
    except RenderError as error:
        fail(str(error))
    except OSError as error:
        fail(cannot_write(error.filename, error))
    sys.exit(EXIT_OK if report.ok else EXIT_FINDINGS)
