"""The click commands `tnetc lint` and `tnetc rule`."""

from __future__ import annotations

import json
import re
import sys
from dataclasses import replace
from importlib import metadata
from pathlib import Path

import click

from thinknet_dsl.base.suggest import did_you_mean
from thinknet_dsl.compiler.command import compiled
from thinknet_dsl.diagnostics import render
from thinknet_dsl.diagnostics.codes import CODES
from thinknet_dsl.lint.config import LEVELS, Config, ConfigError, code_problem, find_config, load_config
from thinknet_dsl.lint.discover import DiscoveryError, discover
from thinknet_dsl.lint.engine import Report, lint
from thinknet_dsl.shell import EXIT_FINDINGS, EXIT_OK, emit_text, fail, stdout_or_file, with_cache_options

FORMATS = ("text", "concise", "json", "sarif", "github")


def _version() -> str:
    try:
        return metadata.version("thinknet-dsl")
    except metadata.PackageNotFoundError:
        return "0.0.0"


def _rendered(report: Report, fmt: str) -> str:
    findings = report.findings
    if fmt == "text":
        return render.text(findings, render.disk_lines(report.read))
    if fmt == "concise":
        return render.concise(findings)
    if fmt == "json":
        return render.as_json(findings)
    if fmt == "github":
        from thinknet_dsl.lint.github import annotations

        return annotations(findings)
    from thinknet_dsl.lint.sarif import sarif

    log = sarif(findings, render.disk_lines(report.read), Path.cwd(), _version())
    return json.dumps(log, indent=2, ensure_ascii=False) + "\n"


def _codes(option: str, values: tuple[str, ...], *, ignoring: bool) -> tuple[str, ...]:
    """The codes of a repeatable, comma-separated `--select`/`--ignore`; a bad one is a usage error."""
    codes = tuple(code.strip() for value in values for code in value.split(",") if code.strip())
    for code in codes:
        if (problem := code_problem(code, ignoring=ignoring)) is not None:
            fail(f"{option} `{code}` {problem}")
    return codes


def _config(
    paths: tuple[Path, ...],
    config_file: Path | None,
    fail_on: str | None,
    select: tuple[str, ...],
    ignore: tuple[str, ...],
) -> Config:
    """The configuration file's settings, with the command line's over them: `--select` replaces the
    file's `select`, `--ignore` adds to its `ignore`."""
    found = config_file or find_config(paths)
    config = load_config(found) if found else Config()
    return replace(
        config,
        fail_on=fail_on or config.fail_on,
        select=select or config.select,
        ignore=(*config.ignore, *ignore),
    )


@click.command(name="lint")
@click.argument("paths", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--format", "fmt", type=click.Choice(FORMATS), default="text", show_default=True)
@click.option(
    "--fail-on",
    type=click.Choice(LEVELS),
    default=None,
    help="The least severity that makes the exit code 1 (default: the configuration's `fail-on`, else error).",
)
@click.option(
    "--select",
    multiple=True,
    metavar="CODES",
    help="Report only these codes or prefixes (comma-separated, repeatable; replaces the configuration's).",
)
@click.option(
    "--ignore",
    multiple=True,
    metavar="CODES",
    help="Do not report these warning or info codes or prefixes (added to the configuration's).",
)
@click.option(
    "--config",
    "config_file",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="The tnet.toml or pyproject.toml to use (default: the nearest to PATHS).",
)
@stdout_or_file("report")
@with_cache_options
def lint_command(
    paths: tuple[Path, ...],
    fmt: str,
    fail_on: str | None,
    select: tuple[str, ...],
    ignore: tuple[str, ...],
    config_file: Path | None,
    out: Path | None,
    cache_dir: Path | None,
    no_cache: bool,
) -> None:
    """Lint PATHS (.tnet files, and folders searched for them): every check rule and the style rules."""
    try:
        files = discover(paths)
        config = _config(
            paths,
            config_file,
            fail_on,
            _codes("--select", select, ignoring=False),
            _codes("--ignore", ignore, ignoring=True),
        )
    except (DiscoveryError, ConfigError) as error:
        fail(str(error))
    report = lint(files, config, lambda path: compiled(path, cache_dir, no_cache))
    if report.unreadable:
        fail("; ".join(report.unreadable))
    emit_text(_rendered(report, fmt), out)
    if fmt in ("text", "concise", "github"):
        summary = render.summary(report.findings, report.files)
        click.echo(f"{summary[:-1]}; {report.suppressed} suppressed." if report.suppressed else summary, err=True)
    sys.exit(EXIT_FINDINGS if config.fails(report.findings) else EXIT_OK)


def _terminal(reference: str) -> str:
    """A code's reference with its headings raised two levels, to read on its own."""
    return re.sub(r"^###(#?) ", r"#\1 ", reference, flags=re.MULTILINE)


@click.command(name="rule")
@click.argument("code")
def rule_command(code: str) -> None:
    """Explain the rule CODE (`TN306`, or its name `unused-subtask`): what it reports, why, and the fix."""
    from thinknet_dsl.lint.reference import explain

    names = {meta.name: meta.id for meta in CODES.values()}
    found = code.upper() if code.upper() in CODES else names.get(code.lower())
    if found is None:
        hint = did_you_mean(code, [*CODES, *names])
        fail(f"unknown rule `{code}`" + (f"; {hint}" if hint else "; the codes are listed in docs/diagnostics.md"))
    click.echo(_terminal(explain(found)), nl=False)
