"""`tnetc check` and `tnetc schema`, and the front end as every command that loads a knowledge
base calls it: `compiled` (diagnostics and IR) and `usable` (free of errors, or exit)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from thinknet_dsl.base.suggest import did_you_mean
from thinknet_dsl.compiler import Compilation, compile_file
from thinknet_dsl.diagnostics import Diagnostic, has_errors, render
from thinknet_dsl.shell import (
    EXIT_FINDINGS,
    EXIT_OK,
    EXIT_USAGE,
    cache_folder,
    echo_diagnostics,
    fail,
    given_project,
    is_io_failure,
    refuse_errors,
    with_cache_options,
)


def compiled(path: Path, cache_dir: Path | None, no_cache: bool, *, need_kb: bool = True) -> Compilation:
    """The front end for one command; the IR then lives until exit, so the collector skips it.

    `need_kb=False` (for `check`) leaves a cached IR unread: its diagnostics are all it needs
    (`read_kb` reads it later)."""
    import gc

    from thinknet_dsl.base import gcpause

    with gcpause.paused():
        compilation = compile_file(path, cache_folder(cache_dir, no_cache), given_project())
        gc.freeze()
    if need_kb:
        read_kb(compilation)
    return compilation


def read_kb(compilation: Compilation) -> None:
    """Read a cached IR now, while the collector is paused, and freeze it: it lives until exit."""
    import gc

    from thinknet_dsl.base import gcpause

    with gcpause.paused():
        compilation.kb  # noqa: B018
        gc.freeze()


def usable(
    file: Path,
    cache_dir: Path | None,
    no_cache: bool,
    outcome: str,
    *,
    problem: str | None = None,
    fmt: str = "text",
    code: int | None = None,
) -> Compilation:
    """The compilation of FILE for a command that needs it free of errors (and declaring
    `problem`, when given); otherwise print why and exit."""
    compilation = compiled(file, cache_dir, no_cache)
    refuse_errors(compilation, outcome, fmt, code)
    require_problem(file, compilation, problem)
    return compilation


def require_problem(file: Path, compilation: Compilation, problem: str | None) -> None:
    """Exit unless FILE declares `problem` (when one is asked for)."""
    if problem is not None and problem not in compilation.kb.problems:
        hint = did_you_mean(problem, compilation.kb.problems)
        fail(f"`{file}` declares no problem `{problem}`" + (f"; {hint}" if hint else ""))


@click.command()
@click.argument("files", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--format", "fmt", type=click.Choice(["text", "concise", "json"]), default="text", show_default=True)
@with_cache_options
def check(files: tuple[Path, ...], fmt: str, cache_dir: Path | None, no_cache: bool) -> None:
    """Check FILES (and what they import) for errors and warnings."""
    found: list[Diagnostic] = []
    read: set[str] = set()
    for path in files:
        compilation = compiled(path, cache_dir, no_cache, need_kb=False)
        found.extend(compilation.diagnostics)
        read |= compilation.files
    echo_diagnostics(found, fmt, files=read)
    if fmt != "json":
        click.echo(render.summary(found, len(files)), err=True)
    if is_io_failure(found):
        sys.exit(EXIT_USAGE)
    sys.exit(EXIT_FINDINGS if has_errors(found) else EXIT_OK)


@click.command()
def schema() -> None:
    """Print the JSON Schema of the IR that `compile --target json` writes."""
    from thinknet_dsl.model.ir import KnowledgeBase

    click.echo(json.dumps(KnowledgeBase.model_json_schema(), indent=2))
