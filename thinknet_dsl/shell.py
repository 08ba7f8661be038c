"""What every `tnetc` command shares: exit codes, `fail`, the front end's options, printing
diagnostics and writing outputs. Only command modules (`*/command.py`) import this module; they
alone print or exit.

Exit codes: 0 success, 1 findings or a failed check, 2 usage or I/O problems.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Collection, Iterable
from pathlib import Path
from typing import NoReturn, Protocol

import click

from thinknet_dsl.diagnostics import Diagnostic, render

EXIT_OK, EXIT_FINDINGS, EXIT_USAGE = 0, 1, 2

PLANNERS_MISSING = "unified-planning is not installed: pip install 'thinknet-dsl[planners]'"


def fail(message: str, code: int = EXIT_USAGE) -> NoReturn:
    """Print `error: message` and exit with `code` (a usage error unless told otherwise)."""
    click.echo(f"error: {message}", err=True)
    sys.exit(code)


class Loaded(Protocol):
    """What `refuse_errors` reads of a compilation."""

    diagnostics: list[Diagnostic]
    files: frozenset[str]


def echo_diagnostics(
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


def is_io_failure(diagnostics: list[Diagnostic]) -> bool:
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


def refuse_errors(compilation: Loaded, outcome: str, fmt: str = "text", code: int | None = None) -> None:
    """Print the errors of a knowledge base that cannot be used, and exit: `outcome` says what
    did not happen ("Nothing was written.")."""
    errors = [d for d in compilation.diagnostics if d.is_error]
    if not errors:
        return
    echo_diagnostics(errors, fmt, files=compilation.files)
    if fmt != "json":
        click.echo(f"{render.summary(compilation.diagnostics, 1)} {outcome}", err=True)
    sys.exit(code if code is not None else EXIT_USAGE if is_io_failure(errors) else EXIT_FINDINGS)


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
    from thinknet_dsl.base import output

    for check, paths in ((output.check_file, files), (output.check_folder, folders)):
        for path in filter(None, paths):
            try:
                check(path)
            except OSError as error:
                fail(output.cannot_write(path, error))


def write_output(path: Path, data: str | bytes) -> None:
    """Write an output file whole (`output.write_file`); a failed write is a usage error."""
    from thinknet_dsl.base import output

    try:
        output.write_file(path, data)
    except OSError as error:
        fail(output.cannot_write(path, error))


def emit_text(text: str, out: Path | None) -> None:
    """Print `text`, or write it to `out`; a failed write is a usage error."""
    if out is None:
        click.echo(text, nl=False)
    else:
        write_output(out, text)


def cache_folder(cache_dir: Path | None, no_cache: bool) -> Path | None:
    import os

    from thinknet_dsl.base.usercache import default_folder

    if no_cache or os.environ.get("TNETC_NO_CACHE"):
        return None
    named = cache_dir or os.environ.get("TNETC_CACHE_DIR")
    return Path(named) if named else default_folder()
