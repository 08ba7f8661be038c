"""The `.tnet` grammar file, apart from the parser so that reading it loads neither lark nor
`importlib.resources` (a cached `tnetc check` reads it for the tool's fingerprint)."""

from __future__ import annotations

from thinknet_dsl.base.resources import data_folder


def grammar_text() -> str:
    """The LALR grammar of the language, `grammar/tnet.lark`."""
    return (data_folder("grammar") / "tnet.lark").read_text(encoding="utf-8")
