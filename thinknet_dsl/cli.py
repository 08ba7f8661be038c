"""`tnetc`: the command group. Each command lives in its package's `command.py` and is imported
only when it runs or is listed; what the commands share is in `shell`.
"""

from __future__ import annotations

import importlib

import click

#: Every command: its name and "module:click command". A new command is one line here.
COMMANDS: dict[str, str] = {
    "check": "thinknet_dsl.compiler.command:check",
    "compile": "thinknet_dsl.backends.command:compile_command",
    "eval": "thinknet_dsl.evaluation.command:evaluate_command",
    "fmt": "thinknet_dsl.syntax.command:fmt",
    "graph": "thinknet_dsl.backends.command:graph",
    "import": "thinknet_dsl.backends.command:import_command",
    "lint": "thinknet_dsl.lint.command:lint_command",
    "lsp": "thinknet_dsl.lsp.command:lsp",
    "plan": "thinknet_dsl.runtime.command:plan",
    "rule": "thinknet_dsl.lint.command:rule_command",
    "schema": "thinknet_dsl.compiler.command:schema",
    "simulate": "thinknet_dsl.sim.command:simulate",
    "solve": "thinknet_dsl.verify.command:solve_command",
    "test": "thinknet_dsl.testing.command:test",
    "verify": "thinknet_dsl.verify.command:verify_command",
}


class _Commands(click.Group):
    """`tnetc`'s commands, each imported from its module when used or listed."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in COMMANDS:
            return None
        module, attribute = COMMANDS[name].split(":")
        return getattr(importlib.import_module(module), attribute)


@click.group(cls=_Commands, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="thinknet-dsl", prog_name="tnetc")
def main() -> None:
    """tnetc: compile expert task knowledge (.tnet) to LLM prompts, schemas and planning files."""


if __name__ == "__main__":
    main()
