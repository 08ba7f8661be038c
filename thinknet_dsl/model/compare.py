"""Compare IR regardless of source positions."""

from __future__ import annotations

from pydantic import BaseModel


def strip_spans(node: object) -> object:
    """`node` as plain dicts and lists with every node's `span` left out (dict keys stay)."""
    if isinstance(node, BaseModel):
        return {name: strip_spans(value) for name, value in node if name != "span"}
    if isinstance(node, dict):
        return {key: strip_spans(value) for key, value in node.items()}
    if isinstance(node, (list, tuple)):
        return [strip_spans(item) for item in node]
    return node
