"""A planner's plan checked before `tnetc solve` hands it out: planners are not trusted.

The plan is read back from the JSON text `solve` would write, as a plan file, and checked the way
`tnetc verify` checks one: its steps run in the problem (the first step that cannot run, with its
failing preconditions, or the goals left unmet) and, for a hierarchical plan, its tree is checked
against the knowledge base (every node's children fit its task's patterns and arguments, the
leaves spell the sequence). A flat plan is not asked to decompose the problem's task: it was
planned without the hierarchy. unified-planning's second opinion is not asked either: the
planner's plan came through the same library.
"""

from __future__ import annotations

import json
from typing import Any

from thinknet_dsl.verify.execute import execute
from thinknet_dsl.verify.findings import Finding
from thinknet_dsl.verify.plan import parse_plan
from thinknet_dsl.verify.problem import ProblemContext
from thinknet_dsl.verify.report import verify


def plan_errors(context: ProblemContext, text: str) -> list[Finding]:
    """The errors found in `text`, a plan `solve` returned for the context's problem, in order; none
    when it is valid. The caller's context is used, so its object index is built once per run."""
    read, diagnostics = parse_plan(text, "the planner's plan")
    if read is None:  # solve wrote a shape tnetc cannot read: its own fault, reported all the same
        return [Finding(d) for d in diagnostics]
    if read.roots is None:
        findings = execute(context, read.flat()).findings
    else:
        findings = verify(context, read, second_opinion=False).findings
    return [f for f in findings if f.is_error]


def invalid_plan(problem: str, plan: dict[str, Any], errors: list[Finding]) -> str:
    """The message for `plan`, which `errors` (not empty) found invalid: the planner and the first error."""
    return f"`{plan['planner']}` returned an invalid plan for `{problem}`: {errors[0].diagnostic.message}"


def plan_fault(context: ProblemContext, plan: dict[str, Any]) -> str | None:
    """Why `plan`, as `solve` returned it for the context's problem, is invalid (see `invalid_plan`);
    None when it is valid."""
    errors = plan_errors(context, json.dumps(plan, ensure_ascii=False))
    return invalid_plan(context.problem.name, plan, errors) if errors else None
