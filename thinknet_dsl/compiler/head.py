"""The head of a compile-cache entry: the SHA-256 of every file read, and the diagnostics.

JSON, read back strictly by hand (every field of its type, no other keys, every code known),
so that a `tnetc check` answered from the cache loads neither pydantic nor the IR's models.
"""

from __future__ import annotations

import json
from typing import Any

from thinknet_dsl.base.span import Span
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.diagnostics.codes import CODES, Severity

_FIELDS = frozenset({"code", "message", "span", "severity", "help"})
_SEVERITIES = {level.value: level for level in Severity}


def encode(hashes: dict[str, str], diagnostics: list[Diagnostic]) -> bytes:
    """The head's JSON."""
    rows = [
        {
            "code": d.code,
            "message": d.message,
            "span": d.span._asdict() if d.span else None,
            "severity": d.severity.value if d.severity else None,
            "help": d.help,
        }
        for d in diagnostics
    ]
    return json.dumps({"hashes": hashes, "diagnostics": rows}).encode()


def decode(payload: bytes) -> tuple[dict[str, str], list[Diagnostic]] | None:
    """The file hashes and diagnostics of a head, or None when `payload` is not one."""
    try:
        head = json.loads(payload)
        if type(head) is not dict or head.keys() != {"hashes", "diagnostics"}:
            return None
        hashes, rows = head["hashes"], head["diagnostics"]
        if type(hashes) is not dict or not all(type(v) is str for v in hashes.values()) or type(rows) is not list:
            return None
        return hashes, [_diagnostic(row) for row in rows]
    except (ValueError, RecursionError):  # not JSON, nested past the interpreter's limit, or a wrong shape
        return None


def _diagnostic(row: Any) -> Diagnostic:
    if type(row) is not dict or row.keys() != _FIELDS:
        raise ValueError("not a diagnostic")
    code, severity = _text(row["code"]), row["severity"]
    if code not in CODES or (severity is not None and (type(severity) is not str or severity not in _SEVERITIES)):
        raise ValueError("an unknown code or severity")
    return Diagnostic(
        code,
        _text(row["message"]),
        _span(row["span"]),
        _SEVERITIES[severity] if severity is not None else None,
        None if row["help"] is None else _text(row["help"]),
    )


def _text(value: Any) -> str:
    if type(value) is not str:
        raise ValueError("not a string")
    return value


def _span(value: Any) -> Span | None:
    if value is None:
        return None
    if type(value) is not dict or value.keys() != set(Span._fields):
        raise ValueError("not a span")
    file, *numbers = (value[name] for name in Span._fields)
    if any(type(n) is not int for n in numbers):
        raise ValueError("not a span")
    return Span(_text(file), *numbers)
