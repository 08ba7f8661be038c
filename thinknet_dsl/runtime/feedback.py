"""The feedback a reopened node's prompt ends with: the verifier's findings for its subtree."""

from __future__ import annotations

from collections.abc import Iterable

FEEDBACK = (
    "A symbolic check of the whole plan found these problems in the part of the plan that this task "
    "expands to:\n{findings}\nPlan this task again so that they cannot occur."
)


FEEDBACK_START = "\n\n" + FEEDBACK.split("{", 1)[0].split(":", 1)[0]
"""How the feedback a reopened node's prompt ends with begins."""


def feedback_prompt(findings: Iterable[str]) -> str:
    """The text added to a reopened node's prompt."""
    return FEEDBACK.format(findings="\n".join(f"- {f}" for f in findings))
