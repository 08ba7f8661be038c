"""JSON text of values nested to any depth: no recursion, and text linear in the value.

`json.dumps` recurses once per level (a tree 20,000 deep overflows Python's stack, or C's with
a raised recursion limit), and with `indent` every line of a level d holds d indents, so the text
of a deep value grows with the square of its depth. `dumps` writes the same text as
`json.dumps(value, indent=indent, ensure_ascii=False)` down to `PRETTY_DEPTH` levels and the
levels below those on one line each, walking the value with a stack of its own.
"""

from __future__ import annotations

import json
from typing import Any

#: The levels laid out one item a line; deeper ones are written inline.
PRETTY_DEPTH = 40

_SCALAR = json.JSONEncoder(ensure_ascii=False).encode


def dumps(value: Any, indent: int = 2) -> str:
    """`value` as JSON text, laid out `indent` spaces a level down to `PRETTY_DEPTH` levels."""
    out: list[str] = []
    stack: list[list[Any]] = []  # per open container: its items, closing bracket, depth, keyed, items written

    def start(item: Any, depth: int) -> None:
        if isinstance(item, dict) and item:
            out.append("{")
            stack.append([iter(item.items()), "}", depth, True, 0])
        elif isinstance(item, list | tuple) and item:
            out.append("[")
            stack.append([iter(item), "]", depth, False, 0])
        else:
            out.append(_SCALAR(item))

    start(value, 0)
    while stack:
        frame = stack[-1]
        items, closing, depth, keyed, written = frame
        pretty = depth < PRETTY_DEPTH
        item = next(items, _END)
        if item is _END:
            stack.pop()
            out.append(("\n" + " " * (indent * depth) if pretty else "") + closing)
            continue
        frame[4] += 1
        if written:
            out.append(",")
        out.append("\n" + " " * (indent * (depth + 1)) if pretty else " " if written else "")
        if keyed:
            key, item = item
            out.append(_SCALAR(key if isinstance(key, str) else json.dumps(key)) + ": ")
        start(item, depth + 1)
    return "".join(out)


_END = object()
