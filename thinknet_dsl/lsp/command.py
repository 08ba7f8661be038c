"""The `tnetc lsp` command: run the language server over standard input and output."""

from __future__ import annotations

import click


@click.command(name="lsp")
@click.option("--stdio", is_flag=True, help="Talk over standard input and output (the default and only transport).")
@click.option(
    "--log-level",
    type=click.Choice(["error", "warning", "info", "debug"]),
    default="warning",
    show_default=True,
    help="What the server logs to standard error.",
)
def lsp(stdio: bool, log_level: str) -> None:
    """Run the language server for editors: diagnostics, hover, definitions, completion, formatting."""
    import logging

    from thinknet_dsl.shell import fail

    try:
        from thinknet_dsl.lsp.server import create_server
    except ImportError as error:
        fail(f"the language server needs pygls ({error.name} is missing): pip install 'thinknet-dsl[lsp]'")
    logging.basicConfig(level=log_level.upper(), format="tnetc lsp %(levelname)s %(name)s: %(message)s")
    create_server().start_io()
