"""The text of the `.tnet` grammar, apart from the parser so that reading it does not load lark."""

from __future__ import annotations

from importlib import resources


def grammar_text() -> str:
    return resources.files("thinknet_dsl").joinpath("grammar/tnet.lark").read_text(encoding="utf-8")
