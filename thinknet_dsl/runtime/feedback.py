"""The messages the runtime adds to a node's conversation, rendered from templates beside the prompt
templates (`--templates DIR` overrides them as it does prompts):

- `repair.j2`, the repair prompt: what checking the node's last reply found, after that reply;
- `feedback.j2`, the feedback a node planned again (`--repair-plan`) gets after its prompt: what
  the plan's verification found in the subtree it expands to.

Each template is given `findings`, one per `Remark`: `code`, `message`, `span` (`file:line:col`),
`help` and `text` (the message with its help). The message is the rendered text without the
newline a template file ends with.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from thinknet_dsl.backends.prompt import FEEDBACK_TEMPLATE, REPAIR_TEMPLATE, render_template
from thinknet_dsl.runtime.remarks import Remark


def _message(name: str, findings: Iterable[Remark], templates: Path | None) -> str:
    variables = {"findings": [finding.variables() for finding in findings]}
    return render_template(name, variables, templates).removesuffix("\n")


def repair_prompt(findings: Iterable[Remark], templates: Path | None = None) -> str:
    """The message asking the model to fix its last reply, quoting what was wrong with it."""
    return _message(REPAIR_TEMPLATE, findings, templates)


def feedback_prompt(findings: Iterable[Remark], templates: Path | None = None) -> str:
    """The text added to a reopened node's prompt (after a blank line)."""
    return _message(FEEDBACK_TEMPLATE, findings, templates)
