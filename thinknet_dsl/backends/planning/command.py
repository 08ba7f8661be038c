"""`tnetc solve`: a reference plan for a problem from a symbolic planner (unified-planning)."""

from __future__ import annotations

import json
from pathlib import Path

import click

from thinknet_dsl.compiler.command import usable
from thinknet_dsl.shell import (
    EXIT_FINDINGS,
    PLANNERS_MISSING,
    check_outputs,
    echo_diagnostics,
    emit_text,
    fail,
    stdout_or_file,
    with_cache_options,
)


@click.command(name="solve")
@click.argument("file", type=click.Path(path_type=Path))
@click.option("--problem", required=True, help="The problem of FILE to plan for.")
@click.option(
    "--planner", default=None, help="An installed unified-planning engine (default: fast-downward flat, aries HTN)."
)
@click.option(
    "--hierarchical/--flat",
    default=False,
    show_default=True,
    help="Plan through the task hierarchy (HDDL), or with the actions alone (PDDL).",
)
@click.option(
    "--timeout",
    type=click.FloatRange(min=0, min_open=True),
    default=60.0,
    show_default=True,
    help="Seconds the planner may search.",
)
@click.option("--depth", type=click.IntRange(min=0), default=None, help="The deepest decomposition aries tries.")
@stdout_or_file("plan")
@with_cache_options
def solve_command(
    file: Path,
    problem: str,
    planner: str | None,
    hierarchical: bool,
    timeout: float,
    depth: int | None,
    out: Path | None,
    cache_dir: Path | None,
    no_cache: bool,
) -> None:
    """Find a reference plan for a problem of FILE with a symbolic planner, in the paper's output format."""
    check_outputs([out])
    kb = usable(file, cache_dir, no_cache, "Nothing was solved.", problem=problem).kb
    try:
        from thinknet_dsl.backends.planning.solve import PlannerChoiceError, PlanningError, solve

        plan, diagnostics = solve(kb, problem, hierarchical=hierarchical, planner=planner, timeout=timeout, depth=depth)
    except ImportError:
        fail(PLANNERS_MISSING)
    except PlannerChoiceError as error:
        fail(str(error))
    except PlanningError as error:
        fail(str(error), EXIT_FINDINGS)
    echo_diagnostics(diagnostics, files=kb.files)
    text = json.dumps(plan, indent=2, ensure_ascii=False) + "\n"
    emit_text(text, out)
    steps = len(plan["subtask_sequence"])
    click.echo(f"Plan for `{problem}` by {plan['planner']}: {steps} step(s).", err=True)
