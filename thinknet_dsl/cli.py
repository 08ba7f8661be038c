"""`tnetc`: the command-line shell around the pure stages. Only this module prints or exits.

Exit codes: 0 success, 1 findings or a failed check, 2 usage or I/O problems.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Collection, Iterable
from pathlib import Path

import click

from thinknet_dsl import render
from thinknet_dsl.diagnostics import Diagnostic, did_you_mean, has_errors

EXIT_OK, EXIT_FINDINGS, EXIT_USAGE = 0, 1, 2


def _echo_diagnostics(
    diagnostics: list[Diagnostic], fmt: str = "text", err: bool = False, files: Collection[str] = ()
) -> None:
    """Print `diagnostics`; the text format quotes source lines of `files` (the `.tnet` files read) only."""
    if not diagnostics:
        return
    if fmt == "json":
        click.echo(render.as_json(diagnostics), nl=False, err=err)
    elif fmt == "concise":
        click.echo(render.concise(diagnostics), nl=False, err=err)
    else:
        click.echo(render.text(diagnostics, render.disk_lines(files)), nl=False, err=err)


def _is_io_failure(diagnostics: list[Diagnostic]) -> bool:
    """The root file itself could not be read: a usage/I-O problem, not a finding."""
    return any(d.code == "TN001" and d.span is None for d in diagnostics)


_PROJECT = "tnetc.project"


def _remember_project(ctx: click.Context, _param: click.Parameter, value: Path | None) -> None:
    ctx.meta[_PROJECT] = value


#: `--root DIR`, the project root: kept in the click context, where `given_project` finds it, so
#: that every command loading a knowledge base takes it without passing it along.
project_option = click.option(
    "--root",
    type=click.Path(file_okay=False, exists=True, path_type=Path),
    default=None,
    expose_value=False,
    callback=_remember_project,
    help="The project root: imports and files outside it are not read (default: the nearest folder"
    " up from each file with tnet.toml, pyproject.toml or .git, else the file's folder).",
)


def given_project() -> Path | None:
    """The `--root` of the command being run, if any."""
    ctx = click.get_current_context(silent=True)
    return ctx.meta.get(_PROJECT) if ctx else None


cache_options = [
    click.option(
        "--cache-dir",
        type=click.Path(file_okay=False, path_type=Path),
        default=None,
        help="Where to keep the cache of resolved files "
        "(default: $TNETC_CACHE_DIR, else $XDG_CACHE_HOME/tnetc, else ~/.cache/tnetc).",
    ),
    click.option("--no-cache", is_flag=True, help="Neither read nor write the cache."),
    project_option,
]


def with_cache_options(command: Callable) -> Callable:
    """The front end's options (the cache's and `--root`) on a command that loads knowledge bases."""
    for option in reversed(cache_options):
        command = option(command)
    return command


def _compile(path: Path, cache_dir: Path | None, no_cache: bool, *, need_kb: bool = True):
    """The front end for one command; the IR then lives until exit, so the collector skips it.

    `need_kb=False` (for `check`) leaves a cached IR unread: its diagnostics are all it needs
    (`_read_kb` reads it later)."""
    import gc

    from thinknet_dsl import collector
    from thinknet_dsl.compiler import compile_file

    with collector.paused():
        compilation = compile_file(path, _cache_dir(cache_dir, no_cache), given_project())
        gc.freeze()
    if need_kb:
        _read_kb(compilation)
    return compilation


def _read_kb(compilation) -> None:
    """Read a cached IR now, while the collector is paused, and freeze it: it lives until exit."""
    import gc

    from thinknet_dsl import collector

    with collector.paused():
        compilation.kb  # noqa: B018
        gc.freeze()


def _refuse_errors(compilation, outcome: str, fmt: str = "text", code: int | None = None) -> None:
    """Print the errors of a knowledge base that cannot be used, and exit: `outcome` says what
    did not happen ("Nothing was written.")."""
    errors = [d for d in compilation.diagnostics if d.is_error]
    if not errors:
        return
    _echo_diagnostics(errors, fmt, files=compilation.files)
    if fmt != "json":
        click.echo(f"{render.summary(compilation.diagnostics, 1)} {outcome}", err=True)
    sys.exit(code if code is not None else EXIT_USAGE if _is_io_failure(errors) else EXIT_FINDINGS)


def _usable(
    file: Path,
    cache_dir: Path | None,
    no_cache: bool,
    outcome: str,
    *,
    problem: str | None = None,
    fmt: str = "text",
    code: int | None = None,
):
    """The compilation of FILE for a command that needs it free of errors (and declaring
    `problem`, when given); otherwise print why and exit."""
    compilation = _compile(file, cache_dir, no_cache)
    _refuse_errors(compilation, outcome, fmt, code)
    _require_problem(file, compilation, problem)
    return compilation


def _require_problem(file: Path, compilation, problem: str | None) -> None:
    """Exit unless FILE declares `problem` (when one is asked for)."""
    if problem is not None and problem not in compilation.kb.problems:
        hint = did_you_mean(problem, compilation.kb.problems)
        _fail(f"`{file}` declares no problem `{problem}`" + (f"; {hint}" if hint else ""))


def stdout_or_file(what: str) -> Callable:
    """The `-o/--out` option of a command that prints `what` unless told to write a file."""
    return click.option(
        "-o",
        "--out",
        type=click.Path(dir_okay=False, path_type=Path),
        default=None,
        help=f"Write the {what} here instead of standard output.",
    )


def check_outputs(files: Iterable[Path | None] = (), folders: Iterable[Path | None] = ()) -> None:
    """Before any work: exit with a usage error naming the first output (a file, or a folder) that
    could not be written where it is asked (a symlink, FIFO or device there, a file above it)."""
    from thinknet_dsl import output

    for check, paths in ((output.check_file, files), (output.check_folder, folders)):
        for path in filter(None, paths):
            try:
                check(path)
            except OSError as error:
                _fail(output.cannot_write(path, error))


def write_output(path: Path, data: str | bytes) -> None:
    """Write an output file whole (`output.write_file`); a failed write is a usage error."""
    from thinknet_dsl import output

    try:
        output.write_file(path, data)
    except OSError as error:
        _fail(output.cannot_write(path, error))


def _emit_text(text: str, out: Path | None) -> None:
    """Print `text`, or write it to `out`; a failed write is a usage error."""
    if out is None:
        click.echo(text, nl=False)
    else:
        write_output(out, text)


def _cache_dir(cache_dir: Path | None, no_cache: bool) -> Path | None:
    import os

    from thinknet_dsl.usercache import default_folder

    if no_cache or os.environ.get("TNETC_NO_CACHE"):
        return None
    named = cache_dir or os.environ.get("TNETC_CACHE_DIR")
    return Path(named) if named else default_folder()


class _Commands(click.Group):
    """The group of `tnetc`'s commands; those of `ELSEWHERE` are imported only when used or listed."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted([*super().list_commands(ctx), *ELSEWHERE])

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in ELSEWHERE:
            return super().get_command(ctx, name)
        import importlib

        module, attribute = ELSEWHERE[name].split(":")
        return getattr(importlib.import_module(module), attribute)


ELSEWHERE: dict[str, str] = {
    # command name: "module:click command", one line per command defined outside this module
    "test": "thinknet_dsl.testing.command:test",
    "plan": "thinknet_dsl.runtime.command:plan",
    "eval": "thinknet_dsl.evaluation.command:evaluate_command",
    "simulate": "thinknet_dsl.sim.command:simulate",
    "fmt": "thinknet_dsl.fmt:fmt",
    "lsp": "thinknet_dsl.lsp.command:lsp",
    "lint": "thinknet_dsl.lint.command:lint_command",
    "rule": "thinknet_dsl.lint.command:rule_command",
}


@click.group(cls=_Commands, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="thinknet-dsl", prog_name="tnetc")
def main() -> None:
    """tnetc: compile expert task knowledge (.tnet) to LLM prompts, schemas and planning files."""


@main.command()
@click.argument("files", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--format", "fmt", type=click.Choice(["text", "concise", "json"]), default="text", show_default=True)
@with_cache_options
def check(files: tuple[Path, ...], fmt: str, cache_dir: Path | None, no_cache: bool) -> None:
    """Check FILES (and what they import) for errors and warnings."""
    found: list[Diagnostic] = []
    read: set[str] = set()
    for path in files:
        compilation = _compile(path, cache_dir, no_cache, need_kb=False)
        found.extend(compilation.diagnostics)
        read |= compilation.files
    _echo_diagnostics(found, fmt, files=read)
    if fmt != "json":
        click.echo(render.summary(found, len(files)), err=True)
    if _is_io_failure(found):
        sys.exit(EXIT_USAGE)
    sys.exit(EXIT_FINDINGS if has_errors(found) else EXIT_OK)


def _emit_prompt(kb, out: Path, problem: str | None, templates: Path | None, manifest=None) -> list[Path]:
    from thinknet_dsl.backends.prompt import emit_prompts

    return emit_prompts(kb, out, problem=problem, templates=templates, manifest=manifest)


def _emit_schema(kb, out: Path, problem: str | None, templates: Path | None) -> list[Path]:
    from thinknet_dsl.backends.schema import emit_schemas

    return emit_schemas(kb, out, problem=problem)


def _write_json(path: Path, data: object) -> list[Path]:
    from thinknet_dsl.output import write_file

    write_file(path, json.dumps(data, indent=2, ensure_ascii=False) + "\n")
    return [path]


def _emit_json(kb, out: Path, problem: str | None, templates: Path | None) -> list[Path]:
    return _write_json(out / f"{kb.domain.name}.ir.json", kb.model_dump(mode="json"))


def _emit_thinknet_kb(kb, out: Path, problem: str | None, templates: Path | None) -> list[Path]:
    from thinknet_dsl.backends.thinknet_kb import export_kb

    return _write_json(out / f"{kb.domain.name}.json", export_kb(kb))


PLANNERS_MISSING = "unified-planning is not installed: pip install 'thinknet-dsl[planners]'"


def _emit_planning(kb, out: Path, problem: str | None, *, hierarchical: bool) -> list[Path]:
    try:
        from thinknet_dsl.backends.planning.export import export

        written, diagnostics = export(kb, out, hierarchical=hierarchical, problem=problem)
    except ImportError:
        _fail(PLANNERS_MISSING)
    _echo_diagnostics(diagnostics, files=kb.files)
    return written


def _emit_pddl(kb, out: Path, problem: str | None, templates: Path | None) -> list[Path]:
    return _emit_planning(kb, out, problem, hierarchical=False)


def _emit_hddl(kb, out: Path, problem: str | None, templates: Path | None) -> list[Path]:
    return _emit_planning(kb, out, problem, hierarchical=True)


TARGETS: dict[str, Callable[..., list[Path]]] = {
    "prompt": _emit_prompt,
    "schema": _emit_schema,
    "json": _emit_json,
    "thinknet-kb": _emit_thinknet_kb,
    "pddl": _emit_pddl,
    "hddl": _emit_hddl,
}


def _fail(message: str, code: int = EXIT_USAGE) -> None:
    click.echo(f"error: {message}", err=True)
    sys.exit(code)


@main.command(name="compile")
@click.argument("file", type=click.Path(path_type=Path))
@click.option(
    "--target",
    "-t",
    "targets",
    multiple=True,
    default=["prompt"],
    show_default=True,
    help=f"What to emit: {', '.join(TARGETS)} (repeatable).",
)
@click.option("-o", "--out", type=click.Path(file_okay=False, path_type=Path), default=Path("out"), show_default=True)
@click.option(
    "--problem", default=None, help="Restrict object parameters to this problem's objects; write only its PDDL/HDDL."
)
@click.option(
    "--templates",
    type=click.Path(file_okay=False, exists=True, path_type=Path),
    default=None,
    help="A folder of jinja2 templates that override the built-in ones.",
)
@with_cache_options
def compile_command(
    file: Path,
    targets: tuple[str, ...],
    out: Path,
    problem: str | None,
    templates: Path | None,
    cache_dir: Path | None,
    no_cache: bool,
) -> None:
    """Compile FILE to prompts, reply schemas, the IR as JSON, the original KB format, or PDDL/HDDL."""
    for target in targets:
        if target not in TARGETS:
            hint = did_you_mean(target, TARGETS)
            _fail(f"unknown target `{target}`" + (f"; {hint}" if hint else f" (choose from {', '.join(TARGETS)})"))
    check_outputs(folders=[out])
    compilation = _compile(file, cache_dir, no_cache, need_kb=False)
    _refuse_errors(compilation, "Nothing was written.")
    cache = _cache_dir(cache_dir, no_cache)
    manifest = _prompt_manifest(out, templates, cache) if cache and "prompt" in targets else None
    source = manifest.source_key(compilation.digest, problem) if manifest else ""
    if manifest and set(targets) == {"prompt"} and manifest.current(source):  # the IR is not even read
        _say_written(file, compilation, out, 0, manifest.unchanged)
        return
    _read_kb(compilation)
    _require_problem(file, compilation, problem)
    from thinknet_dsl import output
    from thinknet_dsl.backends.errors import BackendError

    written: list[Path] = []
    for target in targets:
        try:
            if target == "prompt":
                written += _emit_prompt(compilation.kb, out, problem, templates, manifest)
            else:
                written += TARGETS[target](compilation.kb, out, problem, templates)
        except BackendError as error:
            _fail(str(error), EXIT_FINDINGS)
        except OSError as error:
            _fail(output.cannot_write(error.filename or out, error))
    if manifest:
        manifest.save(source)
    _say_written(file, compilation, out, len(written), manifest.unchanged if manifest else 0)


def _prompt_manifest(out: Path, templates: Path | None, cache_dir: Path):
    """What the last prompt compile wrote into `out`, kept in the cache."""
    from thinknet_dsl.backends.manifest import Manifest
    from thinknet_dsl.usercache import CacheFolder

    return Manifest(out, CacheFolder(cache_dir), templates)


def _say_written(file: Path, compilation, out: Path, written: int, unchanged: int) -> None:
    """`Wrote N file(s) to OUT (M unchanged; K warning(s): ...).`"""
    warnings = len(compilation.diagnostics)
    notes = [f"{unchanged} unchanged"] if unchanged else []
    notes += [f"{warnings} warning(s): run `tnetc check {file}`"] if warnings else []
    click.echo(f"Wrote {written} file(s) to {out}" + (f" ({'; '.join(notes)})" if notes else "") + ".", err=True)


@main.command(name="import")
@click.argument("source", type=click.Path(path_type=Path))
@click.option(
    "-o", "--out", type=click.Path(dir_okay=False, path_type=Path), required=True, help="The .tnet file to write."
)
def import_command(source: Path, out: Path) -> None:
    """Import a knowledge base in the Think_Net paper's JSON format and write it as .tnet."""
    from thinknet_dsl.backends.thinknet_kb import read_kb_json
    from thinknet_dsl.syntax.format import format_module

    check_outputs([out])
    module, diagnostics = read_kb_json(source)
    _echo_diagnostics(diagnostics)
    if module is None or has_errors(diagnostics):
        click.echo(f"Could not import `{source}`; nothing was written.", err=True)
        sys.exit(EXIT_USAGE if _is_io_failure(diagnostics) else EXIT_FINDINGS)
    write_output(out, format_module(module))
    click.echo(f"Wrote {out}: {len(module.declarations)} declaration(s).", err=True)


@main.command()
@click.argument("file", type=click.Path(path_type=Path))
@click.option("--format", "fmt", type=click.Choice(["mermaid", "dot"]), default="mermaid", show_default=True)
@stdout_or_file("graph")
@with_cache_options
def graph(file: Path, fmt: str, out: Path | None, cache_dir: Path | None, no_cache: bool) -> None:
    """Draw the task-word graph: may-generate and may-follow edges, recursion marked."""
    from thinknet_dsl.backends.graph import dot, mermaid

    text = (mermaid if fmt == "mermaid" else dot)(_usable(file, cache_dir, no_cache, "Nothing was drawn.").kb)
    _emit_text(text, out)


@main.command(name="verify")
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
    from thinknet_dsl.jsontext import dumps
    from thinknet_dsl.verify.decompose import DecompositionLimit
    from thinknet_dsl.verify.plan import read_plan
    from thinknet_dsl.verify.report import as_json as report_json
    from thinknet_dsl.verify.report import summary, verify

    fmt = "json" if as_json else "text"
    kb = _usable(file, cache_dir, no_cache, "Nothing was verified.", problem=problem, fmt=fmt, code=EXIT_USAGE).kb
    if top is not None and top not in kb.tasks:
        hint = did_you_mean(top, kb.tasks)
        _fail(f"`{file}` declares no task `{top}`" + (f"; {hint}" if hint else ""))
    read, diagnostics = read_plan(plan)
    if read is None:
        _echo_diagnostics(diagnostics, fmt)
        sys.exit(EXIT_USAGE)
    try:
        report = verify(kb, kb.problems[problem], read, top)
    except DecompositionLimit as error:
        _fail(f"cannot verify `{plan}`: {error}")
    if as_json:
        click.echo(dumps(report_json(report, kb)))  # a decomposition may nest 20,000 levels deep
    else:
        _echo_diagnostics([f.diagnostic for f in report.findings], files=kb.files)
        click.echo(summary(report), nl=False)
    sys.exit(EXIT_OK if report.valid else EXIT_FINDINGS)


@main.command(name="solve")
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
    kb = _usable(file, cache_dir, no_cache, "Nothing was solved.", problem=problem).kb
    try:
        from thinknet_dsl.backends.planning.solve import PlannerChoiceError, PlanningError, solve

        plan, diagnostics = solve(kb, problem, hierarchical=hierarchical, planner=planner, timeout=timeout, depth=depth)
    except ImportError:
        _fail(PLANNERS_MISSING)
    except PlannerChoiceError as error:
        _fail(str(error))
    except PlanningError as error:
        _fail(str(error), EXIT_FINDINGS)
    _echo_diagnostics(diagnostics, files=kb.files)
    text = json.dumps(plan, indent=2, ensure_ascii=False) + "\n"
    _emit_text(text, out)
    steps = len(plan["subtask_sequence"])
    click.echo(f"Plan for `{problem}` by {plan['planner']}: {steps} step(s).", err=True)


@main.command()
def schema() -> None:
    """Print the JSON Schema of the IR that `compile --target json` writes."""
    from thinknet_dsl.model.ir import KnowledgeBase

    click.echo(json.dumps(KnowledgeBase.model_json_schema(), indent=2))


if __name__ == "__main__":
    main()
