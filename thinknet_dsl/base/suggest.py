"""Suggestions for a misspelt name: the "did you mean" of every message about an unknown name."""

from __future__ import annotations

from collections.abc import Iterable


def did_you_mean(name: str, candidates: Iterable[str]) -> str | None:
    """A help line naming the closest candidate to a misspelt `name`, if any is close.

    Case is ignored: `pickpart` finds `PickPart` first, then `PikcPart` finds it by spelling.
    """
    import difflib  # only for a misspelt name: a clean `tnetc check` never needs it

    by_lower: dict[str, str] = {}
    for candidate in candidates:
        by_lower.setdefault(candidate.lower(), candidate)
    key = name.lower()
    close = [key] if key in by_lower else difflib.get_close_matches(key, list(by_lower), n=1, cutoff=0.6)
    return f"did you mean `{by_lower[close[0]]}`?" if close else None
