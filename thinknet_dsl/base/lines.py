"""Line ends as every part of tnetc counts them: CR, LF and CRLF each end a line.

That is how editors and the Language Server Protocol count lines. No other character ends one:
`str.splitlines` also splits at form feeds, U+2028 and others, which the lexer reads as blanks
or text, so it must not be used on `.tnet` source.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

_LINE = re.compile(r"[^\r\n]*(?:\r\n|\r|\n)|[^\r\n]+\Z")


def normalize(text: str) -> str:
    """`text` with every line end (CR, LF or CRLF) written LF."""
    return text.replace("\r\n", "\n").replace("\r", "\n") if "\r" in text else text


def split_lines(text: str) -> list[str]:
    """The lines of `text`, without their ends (a text that ends with a line end ends with `""`)."""
    return normalize(text).split("\n")


def lines_with_ends(text: str) -> list[str]:
    """The lines of `text` with their ends, as they are (`str.splitlines(keepends=True)` for tnetc)."""
    return _LINE.findall(text)


def line_indexes(text: str, offsets: Iterable[int]) -> list[int]:
    """The 0-based line of each offset (in ascending order) of `text`, whose line ends are LF, in
    one pass over it."""
    found, line, counted = [], 0, 0
    for offset in offsets:
        line += text.count("\n", counted, offset)
        counted = offset
        found.append(line)
    return found
