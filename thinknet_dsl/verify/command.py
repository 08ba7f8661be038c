"""`tnetc verify`: a plan or run file checked against a problem of a knowledge base; `tnetc solve`:
a planner's plan for a problem, verified before it is handed out."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from thinknet_dsl.base.suggest import did_you_mean
from thinknet_dsl.compiler.command import usable
from thinknet_dsl.shell import (
    EXIT_FINDINGS,
    EXIT_OK,
    EXIT_USAGE,
    PLANNERS_MISSING,
    check_outputs,
    echo_diagnostics,
    emit_text,
    fail,
    stdout_or_file,
    with_cache_options,
)


@click.command(name="verify")
@click.argument("file", type=click.Path(path_type=Path))
@click.argument("plan", type=click.Path(path_type=Path))
@click.option("--problem", required=True, help="The problem of FILE the plan is for.")
@click.option(
    "--top",
    default=None,
    help="The task a bare sequence must decompose (default: the problem's task, or its task lines in order).",
)
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON (the shape is in docs/verify.md).")
@with_cache_options
def verify_command(
    file: Path, plan: Path, problem: str, top: str | None, as_json: bool, cache_dir: Path | None, no_cache: bool
) -> None:
    """Verify PLAN, a plan or run file, for a problem of FILE: run it, check its tree, explain it by the tasks."""
    from thinknet_dsl.base.jsontext import dumps
    from thinknet_dsl.verify.decompose import DecompositionLimit
    from thinknet_dsl.verify.plan import read_plan
    from thinknet_dsl.verify.problem import ProblemContext
    from thinknet_dsl.verify.report import as_json as report_json
    from thinknet_dsl.verify.report import summary, verify

    fmt = "json" if as_json else "text"
    kb = usable(file, cache_dir, no_cache, "Nothing was verified.", problem=problem, fmt=fmt, code=EXIT_USAGE).kb
    if top is not None and top not in kb.tasks:
        hint = did_you_mean(top, kb.tasks)
        fail(f"`{file}` declares no task `{top}`" + (f"; {hint}" if hint else ""))
    read, diagnostics = read_plan(plan)
    if read is None:
        echo_diagnostics(diagnostics, fmt)
        sys.exit(EXIT_USAGE)
    try:
        report = verify(ProblemContext(kb, kb.problems[problem]), read, top)
    except DecompositionLimit as error:
        fail(f"cannot verify `{plan}`: {error}")
    if as_json:
        click.echo(dumps(report_json(report, kb)))  # a decomposition may nest 20,000 levels deep
    else:
        echo_diagnostics([f.diagnostic for f in report.findings], files=kb.files)
        click.echo(summary(report), nl=False)
    sys.exit(EXIT_OK if report.valid else EXIT_FINDINGS)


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
    """Find a reference plan for a problem of FILE with a symbolic planner, in the paper's output format.

    The plan is verified first: one the planner got wrong is reported, not written."""
    from thinknet_dsl.verify.problem import ProblemContext
    from thinknet_dsl.verify.solution import invalid_plan, plan_errors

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
    echo_diagnostics(diagnostics, err=True, files=kb.files)  # stdout is the plan's alone
    text = json.dumps(plan, indent=2, ensure_ascii=False) + "\n"
    errors = plan_errors(ProblemContext.named(kb, problem), text)
    if errors:
        echo_diagnostics([f.diagnostic for f in errors], err=True, files=kb.files)
        unused = f"not written to `{out}`" if out is not None else "not printed"
        fail(f"{invalid_plan(problem, plan, errors)}; the plan was {unused}", EXIT_FINDINGS)
    emit_text(text, out)
    steps = len(plan["subtask_sequence"])
    click.echo(f"Plan for `{problem}` by {plan['planner']}: {steps} step(s), verified.", err=True)
