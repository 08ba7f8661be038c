"""The `//` comments of a source text, which the grammar ignores.

The formatter keeps them and the linter reads its suppressions (`// tnet: ignore[CODE]`) from
them. A scan that skips string literals finds them, in broken files too: a string left open runs
to the end of its line (a `\"\"\"` one to the end of the text), as the lexer would read it.
`///` doc comments are tokens of the grammar, not comments, and are not listed.
"""

from __future__ import annotations

import re
from typing import NamedTuple

from thinknet_dsl.base.lines import normalize

_TOKENS = re.compile(
    r'"""[^"\\]*(?:(?:\\.|"(?!""))[^"\\]*)*(?:"""|\Z)'  # a long string, perhaps unterminated
    r'|"[^"\\\n]*(?:\\.[^"\\\n]*)*(?:"|$)'  # a string, perhaps unterminated
    r"|///(?!/)[^\n]*"  # a doc comment
    r"|(?P<comment>//[^\n]*)",
    re.DOTALL | re.MULTILINE,
)


class Comment(NamedTuple):
    """One `//` comment: 1-based line and column of its `//`, its text (from `//` to the line's
    end, trailing blanks dropped), and whether only blanks stand before it on its line."""

    line: int
    column: int
    text: str
    own_line: bool


def comments(text: str) -> list[Comment]:
    """Every `//` comment of `text`, in order (CR, LF and CRLF each end a line)."""
    text = normalize(text)
    found = []
    line, counted = 1, 0  # the line of offset `counted`
    for match in _TOKENS.finditer(text):
        if match.lastgroup != "comment":
            continue
        start = match.start()
        line, counted = line + text.count("\n", counted, start), start
        line_start = text.rfind("\n", 0, start) + 1
        found.append(
            Comment(
                line=line,
                column=start - line_start + 1,
                text=match.group().rstrip(),
                own_line=not text[line_start:start].strip(),
            )
        )
    return found
