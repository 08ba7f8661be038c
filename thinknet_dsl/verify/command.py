"""`tnetc verify`: a plan or run file checked against a problem of a knowledge base."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from thinknet_dsl.base.suggest import did_you_mean
from thinknet_dsl.compiler.command import usable
from thinknet_dsl.shell import EXIT_FINDINGS, EXIT_OK, EXIT_USAGE, echo_diagnostics, fail, with_cache_options


@click.command(name="verify")
@click.argument("file", type=click.Path(path_type=Path))
@click.argument("plan", type=click.Path(path_type=Path))
@click.option("--problem", required=True, help="The problem of FILE the plan is for.")
@click.option("--top", default=None, help="The task a bare sequence must decompose (default: the problem's task).")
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
