"""`tnetc fmt`: rewrite `.tnet` files in the canonical layout, or say which would change.

The canonical layout ends every line with LF: a file with CR or CRLF line ends is rewritten.

Exit codes: 0 nothing to do (or all rewritten), 1 a file would change (`--check`, `--diff`) or
has syntax errors, 2 a usage or I/O problem. Files are read as `tnetc check` reads them: `.tnet`
files of their project only (`thinknet_dsl.base.project`), regular files up to the size limit.
"""

from __future__ import annotations

import difflib
import errno
import os
import sys
from pathlib import Path

import click

from thinknet_dsl.base.fileio import FileRefused, read_text
from thinknet_dsl.base.lines import lines_with_ends, split_lines
from thinknet_dsl.base.output import write_file
from thinknet_dsl.base.project import project_root, refusal
from thinknet_dsl.diagnostics import render
from thinknet_dsl.shell import EXIT_FINDINGS, EXIT_OK, EXIT_USAGE, given_project, project_option
from thinknet_dsl.syntax.files import Finder
from thinknet_dsl.syntax.format import FormatError, format_source

STDIN = "-"
_FILES = Finder(hidden_files=False, regular_only=True)


def unified_diff(before: str, after: str, name: str) -> str:
    """`git diff`-style differences from `before` to `after`, both named `name`."""
    lines = difflib.unified_diff(lines_with_ends(before), lines_with_ends(after), name, name)
    return "".join(line if line.endswith("\n") else line + "\n\\ No newline at end of file\n" for line in lines)


def _read(path: Path) -> str:
    """The text of the `.tnet` file `path`, read as `tnetc check` reads it: `OSError` (`FileRefused`
    for a file of another project, a FIFO, a device or a file over the size limit) or
    `UnicodeDecodeError` when it cannot be read."""
    if (outside := refusal(path, given_project() or project_root(path))) is not None:
        raise FileRefused(errno.EACCES, outside, str(path))
    return read_text(path, encoding="utf-8")


def _report(error: FormatError, text: str, name: str) -> None:
    source = split_lines(text)
    click.echo(render.text(error.diagnostics, lambda path: source if path == name else None), err=True, nl=False)


def _rewrite(path: Path, text: str) -> str | None:
    """Rewrite `path` with `text` in place (whole, keeping its permissions); why not, if it was not.

    A symbolic link is not followed: the file it points to may be anywhere (a repository can ship
    the link), so it is left alone and named."""
    if path.is_symlink():
        return f"it is a symbolic link (to `{os.readlink(path)}`), which fmt does not follow: format that file instead"
    try:
        write_file(path, text)
    except OSError as error:
        return error.strerror or str(error)
    return None


def _plural(count: int, what: str) -> str:
    return f"{count} {what}{'s' if count != 1 else ''}"


def _stdin(check: bool, show_diff: bool) -> None:
    text = sys.stdin.read()
    try:
        formatted = format_source(text, "<stdin>")
    except FormatError as error:
        _report(error, text, "<stdin>")
        sys.exit(EXIT_FINDINGS)
    if show_diff:
        click.echo(unified_diff(text, formatted, STDIN), nl=False)
    elif not check:
        click.echo(formatted, nl=False)
    sys.exit(EXIT_FINDINGS if (check or show_diff) and formatted != text else EXIT_OK)


@click.command(name="fmt")
@click.argument("paths", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--check", is_flag=True, help="Write nothing; list the files that would change, exit 1 if any.")
@click.option("--diff", "show_diff", is_flag=True, help="Write nothing; print a unified diff, exit 1 if any.")
@project_option
def fmt(paths: tuple[Path, ...], check: bool, show_diff: bool) -> None:
    """Format PATHS (files, and the .tnet files in folders) in the canonical layout, keeping comments.

    Without --check or --diff, files that change are rewritten in place. `-` formats standard input
    to standard output. A file with syntax errors is reported and left as it is.
    """
    if STDIN in map(str, paths):
        if len(paths) > 1:
            raise click.UsageError("`-` (standard input) cannot be combined with other paths")
        _stdin(check, show_diff)
    changed, unchanged, broken, unreadable = [], 0, 0, 0
    for path in _FILES.named(paths):
        try:
            text = _read(path)
            formatted = format_source(text, str(path))
        except FormatError as error:
            _report(error, text, str(path))
            broken += 1
            continue
        except (OSError, UnicodeDecodeError) as error:
            click.echo(f"error: cannot read {path}: {getattr(error, 'strerror', None) or error}", err=True)
            unreadable += 1
            continue
        if formatted == text:
            unchanged += 1
            continue
        changed.append(path)
        if show_diff:
            click.echo(unified_diff(text, formatted, str(path)), nl=False)
        elif check:
            click.echo(f"would reformat {path}")
        elif why := _rewrite(path, formatted):
            click.echo(f"error: cannot write {path}: {why}", err=True)
            changed.pop()
            unreadable += 1
    verb = "would be reformatted" if check or show_diff else "reformatted"
    parts = [f"{_plural(len(changed), 'file')} {verb}", f"{unchanged} unchanged"]
    parts += [f"{broken} with syntax errors left unchanged"] if broken else []
    parts += [f"{unreadable} unreadable"] if unreadable else []
    click.echo(", ".join(parts), err=True)
    if unreadable:
        sys.exit(EXIT_USAGE)
    sys.exit(EXIT_FINDINGS if broken or ((check or show_diff) and changed) else EXIT_OK)
