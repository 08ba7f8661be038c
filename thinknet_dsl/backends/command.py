"""`tnetc compile` (to every registered target), `tnetc import` and `tnetc graph`."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

import click

from thinknet_dsl.backends.errors import BackendError
from thinknet_dsl.backends.targets import Job
from thinknet_dsl.backends.targets import targets as all_targets
from thinknet_dsl.base import output
from thinknet_dsl.base.suggest import did_you_mean
from thinknet_dsl.compiler import Compilation
from thinknet_dsl.compiler.command import compiled, read_kb, require_problem, usable
from thinknet_dsl.diagnostics import has_errors
from thinknet_dsl.model.lookup import UnknownName
from thinknet_dsl.shell import (
    EXIT_FINDINGS,
    EXIT_USAGE,
    cache_folder,
    check_outputs,
    echo_diagnostics,
    emit_text,
    fail,
    is_io_failure,
    refuse_errors,
    stdout_or_file,
    with_cache_options,
    write_output,
)

if TYPE_CHECKING:
    from thinknet_dsl.backends.manifest import Manifest


@click.command(name="compile")
@click.argument("file", type=click.Path(path_type=Path))
@click.option(
    "--target",
    "-t",
    "targets",
    multiple=True,
    default=["prompt"],
    show_default=True,
    help="What to emit (repeatable): " + "; ".join(f"`{t.name}`, {t.summary}" for t in all_targets().values()) + ".",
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
    known = all_targets()
    for name in targets:
        if name not in known:
            hint = did_you_mean(name, known)
            fail(f"unknown target `{name}`" + (f"; {hint}" if hint else f" (choose from {', '.join(known)})"))
    check_outputs(folders=[out])
    compilation = compiled(file, cache_dir, no_cache, need_kb=False)
    refuse_errors(compilation, "Nothing was written.")
    cache = cache_folder(cache_dir, no_cache)
    manifest = _prompt_manifest(out, templates, cache) if cache and "prompt" in targets else None
    source = manifest.source_key(compilation.digest, problem) if manifest else ""
    if manifest and set(targets) == {"prompt"} and manifest.current(source):  # the IR is not even read
        _say_written(file, compilation, out, 0, manifest.unchanged)
        return
    read_kb(compilation)
    require_problem(file, compilation, problem)
    job = Job(compilation.kb, out, problem, templates, manifest)
    written: list[Path] = []
    for name in targets:
        try:
            emitted = known[name].emit(job)
        except ImportError:
            extra = known[name].extra
            if extra is None:
                raise
            fail(f"`--target {name}` needs the `{extra}` extra, not installed: pip install 'thinknet-dsl[{extra}]'")
        except (BackendError, UnknownName) as error:
            fail(str(error), EXIT_FINDINGS)
        except OSError as error:
            fail(output.cannot_write(error.filename or out, error))
        echo_diagnostics(emitted.diagnostics, files=compilation.kb.files)
        written += emitted.files
    if manifest:
        manifest.save(source)
    _say_written(file, compilation, out, len(written), manifest.unchanged if manifest else 0)


def _prompt_manifest(out: Path, templates: Path | None, cache_dir: Path) -> Manifest:
    """What the last prompt compile wrote into `out`, kept in the cache."""
    from thinknet_dsl.backends.manifest import Manifest
    from thinknet_dsl.base.usercache import CacheFolder

    return Manifest(out, CacheFolder(cache_dir), templates)


def _say_written(file: Path, compilation: Compilation, out: Path, written: int, unchanged: int) -> None:
    """`Wrote N file(s) to OUT (M unchanged; K warning(s): ...).`"""
    warnings = len(compilation.diagnostics)
    notes = [f"{unchanged} unchanged"] if unchanged else []
    notes += [f"{warnings} warning(s): run `tnetc check {file}`"] if warnings else []
    click.echo(f"Wrote {written} file(s) to {out}" + (f" ({'; '.join(notes)})" if notes else "") + ".", err=True)


@click.command(name="import")
@click.argument("source", type=click.Path(path_type=Path))
@click.option(
    "-o", "--out", type=click.Path(dir_okay=False, path_type=Path), required=True, help="The .tnet file to write."
)
def import_command(source: Path, out: Path) -> None:
    """Import a knowledge base in the Think_Net paper's JSON format and write it as .tnet."""
    from thinknet_dsl.backends.thinknet_json import read_thinknet_json
    from thinknet_dsl.syntax.format import format_module

    check_outputs([out])
    module, diagnostics = read_thinknet_json(source)
    echo_diagnostics(diagnostics)
    if module is None or has_errors(diagnostics):
        click.echo(f"Could not import `{source}`; nothing was written.", err=True)
        sys.exit(EXIT_USAGE if is_io_failure(diagnostics) else EXIT_FINDINGS)
    write_output(out, format_module(module))
    click.echo(f"Wrote {out}: {len(module.declarations)} declaration(s).", err=True)


@click.command()
@click.argument("file", type=click.Path(path_type=Path))
@click.option("--format", "fmt", type=click.Choice(["mermaid", "dot"]), default="mermaid", show_default=True)
@stdout_or_file("graph")
@with_cache_options
def graph(file: Path, fmt: str, out: Path | None, cache_dir: Path | None, no_cache: bool) -> None:
    """Draw the task-word graph: may-generate and may-follow edges, recursion marked."""
    from thinknet_dsl.backends.graph import dot, mermaid

    text = (mermaid if fmt == "mermaid" else dot)(usable(file, cache_dir, no_cache, "Nothing was drawn.").kb)
    emit_text(text, out)
