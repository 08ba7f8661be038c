"""`tnetc eval`: the paper's rates measured on every problem, N samples per LLM spec, side by side."""

from __future__ import annotations

import asyncio
import json
import re
from pathlib import Path

import click

from thinknet_dsl.compiler.command import usable
from thinknet_dsl.llm.spec import LLMSpec
from thinknet_dsl.runtime.command import (
    SchemesOption,
    llm_spec,
    max_calls_option,
    max_depth_option,
    repair_plan_option,
    save,
    structured_option,
    structured_options,
)
from thinknet_dsl.shell import PLANNERS_MISSING, check_outputs, fail, with_cache_options, write_output


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "run"


def _folder(report: Path, file: Path, spec: str) -> Path:
    """Where the pages, run files and pictures of one knowledge base and spec go (made if missing;
    a link or a file in its place is a usage error)."""
    from thinknet_dsl.base.output import cannot_write, make_folder

    folder = report / _slug(file.stem)
    try:
        return make_folder(make_folder(folder) / _slug(spec))
    except OSError as error:
        fail(cannot_write(error.filename or folder, error))


async def _trials(kb, spec: LLMSpec, problems: list[str], samples: int, backend: dict, **options):
    """The trials of one knowledge base with one spec: one backend shared by every run (per problem
    for a scheme that needs the problem), made with the `backend` options, so that a server's
    dialect is found and said once; `options` go to `evaluate`."""
    from thinknet_dsl.evaluation.run import evaluate
    from thinknet_dsl.runtime import create_llm
    from thinknet_dsl.runtime.noisy import Noisy

    made = {}

    def llm_for(context, sample: int):
        key = context.problem.name if spec.scheme.needs_problem else None
        if key not in made:
            made[key] = create_llm(spec, context=context, **backend)
        shared = made[key]
        return shared.for_sample(sample) if isinstance(shared, Noisy) else shared  # other faults per sample

    try:
        return await evaluate(kb, problems, llm_for, samples, **options)
    finally:
        for llm in made.values():
            await llm.aclose()


@click.command(name="eval")
@click.argument("files", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "--llm",
    "specs",
    multiple=True,
    default=["offline"],
    show_default=True,
    cls=SchemesOption,
    metavar="SPEC",
    help="A backend as for `tnetc plan` ({forms}); repeat to compare.",
)
@click.option("--samples", type=click.IntRange(min=1), default=1, show_default=True, help="Runs per problem.")
@click.option("--problem", "problems", multiple=True, help="Only these problems (repeatable; default: all).")
@click.option("--concurrency", type=click.IntRange(min=1), default=4, show_default=True, help="Runs at once.")
@repair_plan_option
@max_calls_option
@max_depth_option
@click.option("--base-url", default=None, help="For `openai:` specs (default: $TNETC_LLM_BASE_URL or OpenAI).")
@structured_option
@click.option(
    "--json",
    "json_out",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write every rate and run's metrics here (shape in docs/evaluation.md).",
)
@click.option(
    "--report",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Write report.md and, per run, an HTML page, the run file and the simulation's last frame here.",
)
@click.option(
    "--plot",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Draw the three rates per model as a PNG (needs the `eval` extra: matplotlib).",
)
@click.option(
    "--simulate/--no-simulate",
    default=True,
    show_default=True,
    help="Execute every plan the validator passed in MuJoCo (the `sim` extra) for the plan success rate.",
)
@with_cache_options
def evaluate_command(
    files: tuple[Path, ...],
    specs: tuple[str, ...],
    samples: int,
    problems: tuple[str, ...],
    concurrency: int,
    repair_plan: int,
    max_calls: int,
    max_depth: int,
    base_url: str | None,
    structured: str,
    json_out: Path | None,
    report: Path | None,
    plot: Path | None,
    simulate: bool,
    cache_dir: Path | None,
    no_cache: bool,
) -> None:
    """Plan every problem of FILES (or those named) N times with each LLM and measure the paper's
    format, parameter and plan success rates, with executability, goal recall, calls and tokens."""
    from thinknet_dsl.evaluation.report import Evaluation, as_json, markdown, run_page
    from thinknet_dsl.evaluation.report import plot as draw
    from thinknet_dsl.evaluation.run import physics
    from thinknet_dsl.llm import LLMError
    from thinknet_dsl.runtime import Limits

    check_outputs([json_out, plot], [report])
    parsed = [llm_spec(text) for text in specs]
    simulator = physics() if simulate else None
    if simulate and simulator is None:
        click.echo("The `sim` extra is not installed: plans are not simulated, so no plan success rate.", err=True)
    limits = Limits(max_calls=max_calls, max_depth=max_depth)
    backend = {"base_url": base_url, **structured_options(structured)}
    options = {"concurrency": concurrency, "limits": limits, "repair_rounds": repair_plan, "simulate": simulator}
    evaluations = []
    for file in files:
        kb = usable(file, cache_dir, no_cache, "Nothing was evaluated.").kb
        chosen = list(problems) or [name for name, p in kb.problems.items() if p.goal]
        unknown = [name for name in chosen if name not in kb.problems]
        if unknown:
            fail(f"{file}: no problem {', '.join(f'`{n}`' for n in unknown)} (it has: {', '.join(kb.problems)})")
        for spec in parsed:
            pictures = _folder(report, file, spec.text) if report is not None and simulator is not None else None
            try:
                trials = asyncio.run(_trials(kb, spec, chosen, samples, backend, pictures=pictures, **options))
            except LLMError as error:
                fail(f"--llm {spec}: {error}")
            except ImportError:
                fail(PLANNERS_MISSING)
            evaluations.append(Evaluation(str(file), spec.text, trials))
    table = markdown(evaluations)
    click.echo(table, nl=False)
    if json_out is not None:
        write_output(json_out, json.dumps(as_json(evaluations), indent=1) + "\n")
    if plot is not None:
        try:
            write_output(plot, draw(evaluations, plot.suffix.lstrip(".").lower() or "png"))
        except ImportError:
            fail("--plot needs matplotlib: pip install 'thinknet-dsl[eval]'")
        except ValueError as error:  # a format matplotlib cannot write
            fail(f"--plot `{plot}`: {error}")
    if report is not None:
        write_output(report / "report.md", "# Evaluation\n\n" + table)
        for evaluation in evaluations:
            folder = _folder(report, Path(evaluation.file), evaluation.llm)
            for trial in evaluation.trials:
                name = f"{trial.metrics.problem}-{trial.metrics.sample}"
                title = f"{trial.metrics.problem}, sample {trial.metrics.sample}, {evaluation.llm}"
                picture = f"{name}.png" if (folder / f"{name}.png").is_file() else None
                write_output(folder / f"{name}.html", run_page(trial, title, picture))
                save(trial.run, folder / f"{name}.run.json")
        click.echo(f"Report written to {report}/ (report.md, one HTML page and run file per run).", err=True)
