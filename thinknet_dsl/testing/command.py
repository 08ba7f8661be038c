"""`tnetc test`: run the `test` blocks of FILES and report each expectation (docs/testing.md).

Exit codes: 0 every selected test passed; 1 an `assert` failed (or a test could not run);
3 no assert failed but a `check` needs review; 4 no test was found or selected; 2 usage or input
errors (a file with errors, an unusable planner, an unwritable --junit file).
"""

from __future__ import annotations

import sys
from pathlib import Path

import click

from thinknet_dsl.compiler.command import usable
from thinknet_dsl.model import ir
from thinknet_dsl.shell import (
    EXIT_FINDINGS,
    EXIT_OK,
    EXIT_USAGE,
    PLANNERS_MISSING,
    check_outputs,
    fail,
    with_cache_options,
    write_output,
)
from thinknet_dsl.testing.run import LABELS, Options, TestResult, run_test, selected, verdicts

EXIT_REVIEW, EXIT_NO_TESTS = 3, 4


def show_result(kb: ir.KnowledgeBase, result: TestResult, verbose: bool) -> str:
    """A test's verdict line, then its failed (with `verbose`, all) expectations, each at its location."""
    head = f"{LABELS[result.outcome]:<6} {result.test.name}  ({result.source}, {result.seconds:.1f} s)\n"
    shown = verdicts(kb, result, ("pass", "fail", "review") if verbose else ("fail", "review"))
    return head + "".join(f"    {where}: {LABELS[outcome]} {text}\n" for where, outcome, text in shown)


def tally(results: list[TestResult], seconds: float) -> str:
    """The summary line: `3 test(s): 1 passed, 1 failed, 1 need(s) review in 4.2 s`."""
    outcomes = [r.outcome for r in results]
    counts = f"{outcomes.count('pass')} passed, {outcomes.count('fail')} failed, {outcomes.count('review')} need review"
    return f"{len(results)} test(s): {counts} in {seconds:.1f} s"


def exit_code(results: list[TestResult]) -> int:
    outcomes = {r.outcome for r in results}
    if not results:
        return EXIT_NO_TESTS
    if "fail" in outcomes:
        return EXIT_FINDINGS
    return EXIT_REVIEW if "review" in outcomes else EXIT_OK


@click.command(name="test")
@click.argument("files", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "-k",
    "patterns",
    multiple=True,
    metavar="NAME",
    help="Run only the tests whose name contains NAME, or matches it as a glob (`*lamp*`); repeatable.",
)
@click.option(
    "--junit", type=click.Path(dir_okay=False, path_type=Path), default=None, help="Write JUnit XML here, for CI."
)
@click.option(
    "--hierarchical/--flat",
    default=False,
    show_default=True,
    help="Find reference plans through the task hierarchy (HDDL, slower), or with the actions alone (PDDL).",
)
@click.option("--planner", default=None, help="An installed unified-planning engine (default: fast-downward, aries).")
@click.option(
    "--timeout",
    type=click.FloatRange(min=0, min_open=True),
    default=60.0,
    show_default=True,
    help="Seconds the planner may search, per problem.",
)
@click.option("-v", "--verbose", is_flag=True, help="Show every expectation, passed ones too.")
@with_cache_options
def test(
    files: tuple[Path, ...],
    patterns: tuple[str, ...],
    junit: Path | None,
    hierarchical: bool,
    planner: str | None,
    timeout: float,
    verbose: bool,
    cache_dir: Path | None,
    no_cache: bool,
) -> None:
    """Run the `test` blocks of FILES: each expectation against a reference plan or a replayed run."""
    import time

    from thinknet_dsl.backends.planning.solve import PlannerChoiceError

    check_outputs([junit])
    began = time.perf_counter()
    kbs = [(str(file), usable(file, cache_dir, no_cache, "No test was run.", code=EXIT_USAGE).kb) for file in files]
    chosen = [(file, kb, selected(kb.tests, patterns)) for file, kb in kbs]
    options = Options(hierarchical=hierarchical, timeout=timeout, planner=planner)
    suites: list[tuple[str, ir.KnowledgeBase, list[TestResult]]] = []
    for file, kb, names in chosen:
        if names:
            click.echo(f"{file}: {len(names)} test(s)")
        results = []
        for name in names:
            try:
                result = run_test(kb, kb.tests[name], options)
            except ImportError:
                fail(PLANNERS_MISSING)
            except PlannerChoiceError as error:
                fail(str(error))
            results.append(result)
            click.echo(show_result(kb, result, verbose), nl=False)
        suites.append((file, kb, results))
    everything = [r for _, _, results in suites for r in results]
    if junit is not None:
        from thinknet_dsl.testing.junit import junit_xml

        write_output(junit, junit_xml(suites))
    if not everything:
        found = sum(len(kb.tests) for _, kb in kbs)
        asked = " or ".join(f"`{p}`" for p in patterns)
        why = f"none of the {found} test(s) matches -k {asked}" if found else "the files declare no `test` blocks"
        click.echo(f"No tests to run: {why}.", err=True)
        sys.exit(EXIT_NO_TESTS)
    click.echo(tally(everything, time.perf_counter() - began), err=True)
    sys.exit(exit_code(everything))
