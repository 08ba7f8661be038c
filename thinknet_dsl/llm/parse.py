"""Tolerant parsing of an LLM reply into JSON, each repair reported as a warning.

Markdown fences and prose around the JSON are cut away; invalid JSON (trailing commas, single
quotes, Python literals, comments, unquoted keys) and JSON cut off mid-way are repaired by the
`json-repair` library. A reply with no JSON object or array is a `ReplyParseError`.

Replies come from a server, or from files someone else wrote: the JSON is read with
`fileio.load_json`'s bounds (nesting, integer digits, size; lone surrogates mended), so no reply
makes a later reader recurse without bound; json-repair, whose time grows faster than its input,
gets at most `MAX_REPAIR_CHARS` characters, and what it makes must pass the same bounds.
"""

from __future__ import annotations

import json
import re
from typing import Any

import json_repair

from thinknet_dsl.base.fileio import load_json
from thinknet_dsl.llm.base import excerpt

_FENCE = re.compile(r"```[ \t]*([A-Za-z0-9_+-]*)[^\n`{\[]*\n?(.*?)(?:```|\Z)", re.DOTALL)

#: What a repair fixed, recognised in the invalid JSON text.
_REPAIRS = (
    (re.compile(r",\s*[}\]]"), "trailing comma"),
    (re.compile(r"[{\[,:]\s*'|'\s*[:,}\]]"), "single quotes"),
    (re.compile(r"\b(?:True|False|None)\b"), "Python literals"),
    (re.compile(r"(?:^|[\s,{\[])//|/\*"), "comments"),
    (re.compile(r"[{,]\s*[A-Za-z_][\w-]*\s*:"), "unquoted keys"),
)


#: The longest invalid JSON handed to json-repair, whose worst inputs take about 10-50 µs a character
#: here, more than linear beyond (1 MB: 45 s).
MAX_REPAIR_CHARS = 65_536


class ReplyParseError(ValueError):
    """The reply holds nothing that parses as a JSON object or array."""


def _value_end(text: str, start: int) -> int | None:
    """The index just past the bracketed value opening at `start`, or None if the text ends first."""
    depth, quote, escaped = 0, "", False
    for index in range(start, len(text)):
        char = text[index]
        if quote:
            if escaped:
                escaped = False
            elif char == "\\":
                escaped = True
            elif char == quote:
                quote = ""
        elif char in "\"'":
            quote = char
        elif char in "{[":
            depth += 1
        elif char in "}]":
            depth -= 1
            if depth == 0:
                return index + 1
    return None


def _unfence(text: str) -> tuple[str, str, str, list[str]]:
    """(text before, inside, after) the first fenced block holding JSON, and a warning; the whole text if none."""
    for fence in _FENCE.finditer(text):
        inside = fence.group(2)
        if "{" in inside or "[" in inside:
            return text[: fence.start()], inside, text[fence.end() :], [f"removed a ```{fence.group(1)} fence"]
    return "", text, "", []


def _repair(candidate: str, truncated: bool, error: ValueError) -> tuple[Any, list[str]]:
    """`candidate`, which failed to load with `error`, repaired; and what was fixed."""
    if not isinstance(error, json.JSONDecodeError):
        raise ReplyParseError(f"the reply's JSON is beyond a bound: {error}")
    if truncated:
        detail, fixed = "it is cut off", "the reply was cut off; the JSON was closed"
    else:
        found = [label for pattern, label in _REPAIRS if pattern.search(candidate)]
        detail = ", ".join(found) or f"{error.msg} at line {error.lineno} column {error.colno}"
        fixed = f"repaired invalid JSON ({detail})"
    if len(candidate) > MAX_REPAIR_CHARS:
        raise ReplyParseError(
            f"the reply's JSON is invalid ({detail}) and too long to repair: "
            f"{len(candidate):,} characters (at most {MAX_REPAIR_CHARS:,})"
        )
    try:
        # load_json(dumps(...)): what json-repair made passes the same bounds as valid JSON
        return load_json(json.dumps(json_repair.loads(candidate))), [fixed]
    except (ValueError, RecursionError) as failure:
        raise ReplyParseError(f"the reply's JSON is invalid ({detail}) and cannot be repaired: {failure}") from None


def parse_reply(text: str) -> tuple[Any, list[str]]:
    """The JSON object or array in `text` and a warning for each repair made to get it."""
    before, body, after, fenced = _unfence(text)
    starts = sorted(i for i in (body.find("{"), body.find("[")) if i >= 0)
    if not starts:
        what = "is empty" if not text.strip() else f"holds no JSON object or array: {excerpt(text)!r}"
        raise ReplyParseError(f"the reply {what}")
    # A second opening bracket is a candidate only after the first's value ends ("Plan [v2]: {...}").
    ends = {start: _value_end(body, start) for start in starts}
    candidates = [s for s in starts if s == starts[0] or (ends[starts[0]] or len(body)) <= s]
    repaired: list[str] = []
    errors: dict[int, ValueError] = {}
    for start in candidates:
        end = ends[start]
        try:
            value = load_json(body[start:end])  # to the end of the text if the value is not closed
            break
        except ValueError as error:  # invalid JSON, or beyond a bound
            errors[start] = error
    else:
        start = max(candidates, key=lambda s: (ends[s] or len(body)) - s)
        end = ends[start]
        value, repaired = _repair(body[start:end], end is None, errors[start])
    if not isinstance(value, dict | list):
        raise ReplyParseError(f"the reply holds no JSON object or array: {excerpt(text)!r}")
    before += body[:start]
    if end is not None:
        after = body[end:] + after
    ignored_before = [f"ignored text before the JSON: {excerpt(before, 40)!r}"] if before.strip() else []
    ignored_after = [f"ignored text after the JSON: {excerpt(after, 40)!r}"] if after.strip() else []
    return value, fenced + ignored_before + repaired + ignored_after
