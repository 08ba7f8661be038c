"""The JSON files tnetc reads (plan, run, replay and knowledge-base files), read the bounded way.

`read` and `parse` are `fileio.read_bytes` and `fileio.load_json` (regular files only, a size
limit, bounded nesting and integer digits, lone surrogates mended) with every way a file can
fail as one `JSONFileError` that says why and, where it can, at which line and column; each
reader turns it into its own located error.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any, Literal

from thinknet_dsl.base.fileio import MAX_JSON_DEPTH, JSONLimitError, load_json, read_bytes

Kind = Literal["unreadable", "encoding", "syntax", "limit", "shape"]
#: The deepest nesting of a run file (and so of a replay file, which a run file is); within it
#: pydantic validates and writes a run without reaching its own recursion bound (about 250 levels).
RUN_DEPTH = 200
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


class JSONFileError(ValueError):
    """A JSON file that cannot be used: `kind` of failure, `detail` (why), `line` and `column` when known.

    `shape` is JSON of the wrong shape, where `detail` is the whole reason (`journal.read` uses it)."""

    def __init__(self, kind: Kind, detail: str, line: int | None = None, column: int | None = None) -> None:
        super().__init__(detail)
        self.kind, self.detail, self.line, self.column = kind, detail, line, column

    def message(self, path: str | Path, what: str) -> str:
        """`run.json:2:13: the run file is not JSON: Expecting value`, for `what` = "run file"."""
        if self.kind == "unreadable":
            return f"{path}: cannot read the {what} ({self.detail})"
        where = f"{path}:{self.line}:{self.column}" if self.line is not None else str(path)
        return f"{where}: the {what} {self.reason}"

    @property
    def reason(self) -> str:
        """What is wrong with the file's content, as the end of a sentence about it."""
        return {
            "encoding": "is not UTF-8 text",
            "syntax": f"is not JSON: {self.detail}",
            "limit": f"exceeds a limit: {self.detail}",
        }.get(self.kind, self.detail)


def _position(data: bytes, offset: int) -> tuple[int, int]:
    line_start = data.rfind(b"\n", 0, offset) + 1
    return data.count(b"\n", 0, offset) + 1, offset - line_start + 1


def parse(data: str | bytes, max_depth: int = MAX_JSON_DEPTH) -> Any:
    """`load_json(data)` (its size was bounded where it was read); any failure a `JSONFileError`."""
    try:
        return load_json(data, max_bytes=len(data), max_depth=max_depth)
    except UnicodeDecodeError as error:
        raise JSONFileError("encoding", "not UTF-8 text", *_position(data, error.start)) from None
    except json.JSONDecodeError as error:
        raise JSONFileError("syntax", error.msg, error.lineno, error.colno) from None
    except JSONLimitError as error:
        raise JSONFileError("limit", str(error)) from None


def read(path: str | Path, max_depth: int = MAX_JSON_DEPTH) -> Any:
    """The JSON value in the regular file `path` (`fileio.read_bytes`), or a `JSONFileError`."""
    try:
        data = read_bytes(path)
    except OSError as error:
        raise JSONFileError("unreadable", error.strerror or str(error)) from None
    return parse(data, max_depth)


def nesting(value: Any) -> int:
    """How deeply lists and objects nest in `value` (a scalar: 0), found without recursion."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict | list):
            deepest = max(deepest, depth)
            stack.extend((child, depth + 1) for child in (item.values() if isinstance(item, dict) else item))
    return deepest


def member(where: str, key: str) -> str:
    """The JSON path of `key` in the object at `where`: `$.LOAD.rules`, `$["two words"]`."""
    return f"{where}.{key}" if _NAME.fullmatch(key) else f"{where}[{json.dumps(key, ensure_ascii=False)}]"
