"""Verifying a plan or run file against a problem: every check, one report, its text and JSON forms.

- the flat sequence (the file's `subtask_sequence`, else the tree's leaves) runs with STRIPS
  semantics (`execute`), and unified-planning's validator gives a second opinion (`cross_check`);
- a tree is checked node by node (`check_tree`), and its leaves must spell the sequence if both
  are given;
- a bare sequence is parsed (`decompose`): does some decomposition of the top task, or of the
  problem's several `task` lines in order, yield it?
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from thinknet_dsl.model import ir
from thinknet_dsl.model.lookup import default_top
from thinknet_dsl.verify.crosscheck import CrossCheck, cross_check
from thinknet_dsl.verify.decompose import MAX_WORK, Parse, check_tree, decompose
from thinknet_dsl.verify.execute import Execution, execute, step_where
from thinknet_dsl.verify.findings import Finding, Where
from thinknet_dsl.verify.plan import JSON, Node, PlanFile, Step, walk
from thinknet_dsl.verify.problem import ProblemContext

SHAPE_VERSION = 1
"""The version of the `--json` shape; it changes only when a key changes meaning or goes away."""


@dataclass(frozen=True)
class Report:
    """Everything `tnetc verify` found about one plan file."""

    plan: PlanFile
    problem: str
    top: str | None
    execution: Execution
    cross: CrossCheck | None
    parse: Parse | None
    """The decomposition search, for a bare sequence (None for a tree, or with no task to decompose)."""
    findings: tuple[Finding, ...]

    @property
    def valid(self) -> bool:
        return not any(f.is_error for f in self.findings)


def _same_steps(sequence: Sequence[Step], tree: Sequence[Step]) -> list[Finding]:
    """TN711 where the tree's leaves stop spelling the sequence."""
    for index, (step, leaf) in enumerate(zip(sequence, tree, strict=False), 1):
        common = step.parameters.keys() & leaf.parameters.keys()
        if step.action != leaf.action or any(step.parameters[k] != leaf.parameters[k] for k in common):
            message = f"the tree's leaf {index} is `{leaf}` ({leaf.path})"
            return [step_where(index, step).finding("TN711", message, help="the tree's leaves must spell the sequence")]
    if len(sequence) != len(tree):
        message = f"the sequence has {len(sequence)} steps, the tree's leaves {len(tree)}"
        return [Where("the plan").finding("TN711", message, help="the tree's leaves must spell the sequence")]
    return []


def _decomposed(parse: Parse) -> str:
    """What a parse decomposes, for messages: `` `Task` `` or the problem's tasks."""
    return f"the tasks of problem `{parse.top.removeprefix('problem ')}`" if parse.network else f"`{parse.top}`"


def _no_decomposition(parse: Parse, steps: Sequence[Step], kb: ir.KnowledgeBase, problem: ir.Problem) -> Finding:
    """TN707, at the first step no decomposition of the top task (or the network) continues with."""
    top, wanted = _decomposed(parse), parse.expected
    facts = {"fitted": parse.fitted, "expected": {name: list(tasks) for name, tasks in wanted.items()}}
    listed = ", ".join(f"`{name}` (in `{tasks[0]}`)" for name, tasks in wanted.items())
    if parse.fitted == parse.steps:
        where, message = Where(f"after the last step ({parse.steps})"), f"no decomposition of {top} ends here"
    else:
        step = steps[parse.fitted]
        where = step_where(parse.fitted + 1, step)
        if step.action in wanted and wanted[step.action][0] in kb.tasks:
            task = kb.tasks[wanted[step.action][0]]
            message = f"no decomposition of {top} takes `{step.action}` here with these objects"
            help = f"`{task.name}`'s pattern binds them to the objects of earlier steps"
            return where.finding("TN707", message, task.span, help, **facts)
        after = f"after step {parse.fitted}" if parse.fitted else "at the start"
        message = f"no decomposition of {top} continues with `{step.action}` {after}"
    first = next(iter(wanted.values()))[0] if wanted else parse.top
    span = kb.tasks[first].span if first in kb.tasks else problem.span  # else the network: the problem's
    help = f"expected {listed}" if listed else "no further step fits"
    return where.finding("TN707", message, span, help, **facts)


def _disagreement(execution: Execution, cross: CrossCheck) -> Finding:
    def verdict(valid: bool | None, step: int | None) -> str:
        return "valid" if valid else f"step {step} cannot run" if step else "the goals are not reached"

    ours, theirs = verdict(execution.valid, execution.stopped), verdict(cross.valid, cross.failed_step)
    message = f"tnetc says {ours}, {cross.validator} says {theirs} ({cross.detail})"
    help = "an internal error of tnetc or of its planning backend: please report it with this plan"
    return Where("internal error").finding("TN712", message, help=help)


def verify(
    context: ProblemContext,
    plan: PlanFile,
    top: str | None = None,
    *,
    second_opinion: bool = True,
    limit: int = MAX_WORK,
) -> Report:
    """Every check of `plan` in the context's problem; `top` (default: the problem's task) is the task a bare
    sequence decomposes.

    Raises `DecompositionLimit` when explaining a bare sequence would take more than `limit` parser moves."""
    kb, problem = context.kb, context.problem
    steps = plan.flat(kb.tasks)
    execution = execute(context, steps)
    findings = list(execution.findings)
    cross = cross_check(context, execution) if second_opinion else None
    if cross is not None and not cross.agrees(execution):
        findings.append(_disagreement(execution, cross))
    parse = None
    top = top or default_top(kb, problem)
    if plan.roots is not None:
        findings += check_tree(context, plan.roots, plan.forest, leaves=plan.sequence is not None)
        if plan.sequence is not None:
            findings += _same_steps(plan.sequence, plan.leaves(kb.tasks))
    elif top is not None or len(problem.tasks) > 1:
        parse = decompose(context, top, steps, limit)
        if parse.tree is None:
            findings.append(_no_decomposition(parse, steps, kb, problem))
    return Report(plan, problem.name, top, execution, cross, parse, tuple(findings))


# ----------------------------------------------------------------------------- output


def tree_json(node: Node, kb: ir.KnowledgeBase) -> dict[str, JSON]:
    """A tree in the run-file shape: tasks with `children`, actions as `{"action", "parameters"}` leaves."""
    built: list[dict[str, JSON]] = []  # in reversed pre-order, a node's children are built just before it
    for item in reversed(list(walk([node]))):
        kids = [built.pop() for _ in item.children]
        if item.task in kb.tasks or kids:
            built.append({"task": item.task, "parameters": dict(item.parameters), "children": kids})
        else:
            built.append({"action": item.task, "parameters": dict(item.parameters)})
    return built[0]


def _validators(report: Report) -> list[dict[str, JSON]]:
    execution = report.execution
    out: list[dict[str, JSON]] = [
        {"name": execution.validator, "valid": execution.valid, "failed_step": execution.stopped, "detail": None}
    ]
    if report.cross is not None:
        cross = report.cross
        out.append(
            {"name": cross.validator, "valid": cross.valid, "failed_step": cross.failed_step, "detail": cross.detail}
        )
    return out


def as_json(report: Report, kb: ir.KnowledgeBase) -> dict[str, JSON]:
    """The stable `--json` shape (see docs/verify.md)."""
    execution, parse = report.execution, report.parse
    decomposition = None
    if parse is not None:
        roots = [tree_json(root, kb) for root in parse.roots or ()]
        decomposition = {
            "top": None if parse.network else parse.top,
            "found": parse.tree is not None,
            "fitted": parse.fitted,
            "items": parse.items,
            "work": parse.work,
            "tree": (roots if parse.network else roots[0]) if parse.tree is not None else None,
        }
    return {
        "version": SHAPE_VERSION,
        "plan": report.plan.source,
        "problem": report.problem,
        "top": report.top,
        "valid": report.valid,
        "steps": execution.steps,
        "executed": execution.executed,
        "stopped_at": execution.stopped,
        "unmet_goals": list(execution.unmet),
        "validators": _validators(report),
        "tree": None if report.plan.roots is None else {"nodes": sum(1 for _ in walk(report.plan.roots))},
        "decomposition": decomposition,
        "findings": [f.as_json() for f in report.findings],
    }


def _all_steps(count: int) -> str:
    return {0: "it has no steps", 1: "its one step runs"}.get(count, f"all {count} steps run")


def summary(report: Report) -> str:
    """One paragraph for people: the verdict, how far the run got, the decomposition and the validators."""
    execution = report.execution
    verdict = "valid" if report.valid else "invalid"
    if execution.stopped is not None:
        run = f"step {execution.stopped} of {execution.steps} cannot run"
    elif execution.unmet:
        run = f"{_all_steps(execution.steps)}, {len(execution.unmet)} goal(s) not reached"
    else:
        run = f"{_all_steps(execution.steps)} and every goal is reached"
    parts = [run]
    if report.plan.roots is not None:
        bad = len({f.node for f in report.findings if f.node is not None and f.is_error})
        parts.append(
            f"the tree breaks the knowledge base at {bad} node(s)" if bad else "the tree fits the knowledge base"
        )
    elif report.parse is not None:
        found = report.parse.tree is not None
        parts.append(f"{'a' if found else 'no'} decomposition of {_decomposed(report.parse)} yields the steps")
    else:
        parts.append("no task to decompose (the problem has no `task` line: give --top)")
    validators = [execution.validator]
    if report.cross is not None:
        cross = report.cross
        said = "agrees" if cross.valid is not None and cross.agrees(execution) else "disagrees"
        validators.append(
            f"{cross.validator} {said}" if cross.valid is not None else f"{cross.validator} {cross.detail}"
        )
    return (
        f"Plan `{report.plan.source}` is {verdict} for problem `{report.problem}`: {'; '.join(parts)}.\n"
        f"Validated by {'; '.join(validators)}.\n"
    )
