"""The CLI reference, generated from the click commands themselves: `python -m thinknet_dsl.clidoc > docs/cli.md`.

A test keeps docs/cli.md equal to what this prints, so the reference never drifts from the code.
"""

from __future__ import annotations

import inspect

import click

from thinknet_dsl.cli import main

HEADER = """# CLI reference

Generated from the commands' own definitions (`python -m thinknet_dsl.clidoc > docs/cli.md`);
a test keeps this page current. Exit codes: 0 success, 1 findings or a failed check, 2 usage or
I/O problems (commands that differ say so).
"""


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def _option(param: click.Parameter, ctx: click.Context) -> str:
    record = param.get_help_record(ctx)
    assert record is not None
    names, help_text = record
    return f"| `{_cell(names)}` | {_cell(help_text)} |"


def command_page(name: str, command: click.Command, ctx: click.Context) -> str:
    """The section of one command: usage, description, arguments and options."""
    sub = click.Context(command, info_name=name, parent=ctx)
    usage = " ".join(command.collect_usage_pieces(sub))
    lines = [f"## `tnetc {name}`", "", "```", f"tnetc {name} {usage}", "```", ""]
    lines += [inspect.cleandoc(command.help or ""), ""]
    options = [
        p for p in command.get_params(sub) if isinstance(p, click.Option) and not p.hidden and "--help" not in p.opts
    ]
    if options:
        lines += ["| option | meaning |", "| --- | --- |", *(_option(p, sub) for p in options), ""]
    return "\n".join(lines)


def reference() -> str:
    ctx = click.Context(main, info_name="tnetc")
    sections = [HEADER]
    for name in main.list_commands(ctx):
        command = main.get_command(ctx, name)
        assert command is not None
        sections.append(command_page(name, command, ctx))
    return "\n".join(sections)


if __name__ == "__main__":
    print(reference(), end="")
