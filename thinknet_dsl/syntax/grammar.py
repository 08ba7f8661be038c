"""The `.tnet` grammar file, apart from the parser so that reading it loads neither lark nor
`importlib.resources` (a cached `tnetc check` reads it for the tool's fingerprint)."""

from __future__ import annotations

import os

#: The grammar, a file of the installed package.
GRAMMAR_FILE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "grammar", "tnet.lark")


def grammar_text() -> str:
    with open(GRAMMAR_FILE, encoding="utf-8") as grammar:
        return grammar.read()
