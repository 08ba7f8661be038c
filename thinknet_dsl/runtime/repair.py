"""Plan repair: what the symbolic verifier finds in a complete run goes back to the subtrees
responsible, which are expanded anew with the findings quoted in their prompts.

Each error is charged to one task node:

- a finding about a plan step (it cannot run, names a wrong object) to the task whose reply
  produced that step, i.e. the leaf's parent;
- a finding about a tree node to that node (its children are wrong) or, for a leaf, its parent;
- an unmet goal to the topmost subtrees that hold an action adding the goal's predicate: the
  Manager's output is kept and those subtrees are planned again; to the roots if none has one.

A node charged again after a round had already reopened it passes the charge to its parent, so
a fault whose cause lies in an earlier sibling is repaired one level up. Of a node and its
ancestor both charged, only the ancestor is reopened (with both sets of findings). The verifier
reads the run's tree itself (a `TaskNode` is a verify `Node`), in the run's problem context.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from thinknet_dsl.runtime.remarks import Remark
from thinknet_dsl.runtime.tree import Repair, Run, TaskNode
from thinknet_dsl.verify.problem import ProblemContext

if TYPE_CHECKING:
    from thinknet_dsl.llm.base import LLM
    from thinknet_dsl.verify.findings import Finding
    from thinknet_dsl.verify.report import Report


def _parent(path: str) -> str | None:
    return path.rsplit("/", 1)[0] if "/" in path else None


def _goal(finding: Finding) -> tuple[str, bool] | None:
    """The predicate of an unmet goal's finding and whether the goal is negated; None for others."""
    goal = finding.facts.get("goal")
    if not isinstance(goal, str):
        return None
    return goal.removeprefix("not ").split("(", 1)[0], goal.startswith("not ")


class _Charges:
    """The findings charged to each node path of one run."""

    def __init__(self, context: ProblemContext, run: Run) -> None:
        self.context, self.run = context, run
        self.nodes = {path: node for node, path, _ in run.walk()}
        self.leaves = [path for path, node in self.nodes.items() if node.status == "leaf"]  # in tree order
        self.reopened = {repair.node for repair in run.repairs}
        self.charged: dict[str, list[Remark]] = {}

    def charge(self, path: str | None, message: Remark) -> None:
        if path is None:
            return
        if path in self.reopened and _parent(path) is not None:
            path = _parent(path)
        assert path is not None
        self.charged.setdefault(path, []).append(message)

    def task_node(self, path: str) -> str | None:
        """`path` if it names a task node, else its parent's path."""
        node = self.nodes.get(path)
        return path if node is not None and node.status != "leaf" else _parent(path)

    def goal_owners(self, goal: tuple[str, bool] | None) -> list[str]:
        """The topmost subtrees below the roots holding an action that makes `goal` true (else the roots)."""
        actions = set(self.context.makers(*goal)) if goal else set()
        roots = [path for _, path, depth in self.run.walk() if depth == 0]
        owners = [
            child_path
            for root in roots
            for child_path in self._children(root)
            if self.nodes[child_path].status != "leaf" and self._holds(child_path, actions)
        ]
        return owners or roots

    def _children(self, path: str) -> list[str]:
        return [p for p in self.nodes if _parent(p) == path]

    def _holds(self, path: str, actions: set[str]) -> bool:
        return any(p.startswith(path + "/") and self.nodes[p].task in actions for p in self.nodes)

    def add(self, finding: Finding) -> None:
        message = Remark.of(finding)
        if finding.step is not None and finding.step <= len(self.leaves):
            self.charge(_parent(self.leaves[finding.step - 1]), message)
        elif finding.node is not None:
            self.charge(self.task_node(finding.node), message)
        else:
            for owner in self.goal_owners(_goal(finding)):
                self.charge(owner, message)

    def topmost(self) -> dict[str, list[Remark]]:
        """The charged nodes none of whose ancestors is charged, each with its subtree's findings."""
        out: dict[str, list[Remark]] = {}
        for path in sorted(self.charged, key=lambda p: p.count("/")):
            top = next((t for t in out if path.startswith(t + "/")), path)
            out.setdefault(top, []).extend(self.charged[path])
        return out


def responsible(context: ProblemContext, run: Run, report: Report) -> dict[str, list[Remark]]:
    """The node paths to plan again, each with the findings to quote (see the module docstring)."""
    charges = _Charges(context, run)
    for finding in report.findings:
        if finding.is_error:
            charges.add(finding)
    return charges.topmost()


def reopen(run: Run, charged: dict[str, list[Remark]], round_number: int) -> list[TaskNode]:
    """Make each charged node pending again, without its old subtree, with its findings as feedback;
    the old exchanges stay in the run, and each reopening is recorded in `run.repairs`."""
    nodes = {path: node for node, path, _ in run.walk()}
    reopened = []
    for path, findings in charged.items():
        node = nodes[path]
        node.children, node.status, node.findings, node.feedback = [], "pending", [], list(findings)
        run.repairs.append(Repair(round=round_number, node=path, findings=list(findings)))
        reopened.append(node)
    return reopened


def verify_run(context: ProblemContext, run: Run, source: str) -> Report:
    """The verification of a complete run's tree and executable sequence (as `tnetc verify` makes it of
    the run file), named `source`; its nodes are named by their paths in the run (`Run.walk`)."""
    from thinknet_dsl.verify.plan import PlanFile
    from thinknet_dsl.verify.report import verify

    return verify(context, PlanFile(source, roots=tuple(run.tree), forest=len(run.tree) > 1))


async def expand_and_repair(
    context: ProblemContext,
    run: Run,
    llm: LLM,
    *,
    rounds: int = 0,
    source: str = "run",
    on_round: Callable[[int, dict[str, list[Remark]]], None] | None = None,
    **options: Any,
) -> Report | None:
    """Expand `run`, verify it, and for up to `rounds` rounds plan the subtrees charged with its
    errors again (`on_round` is told each round's charges). The last verification, None if the
    run is incomplete. `options` go to `expand` (limits, templates, progress, planners)."""
    from thinknet_dsl.runtime.expand import expand

    await expand(context, run, llm, **options)
    report = verify_run(context, run, source) if run.complete else None
    for round_number in range(1, rounds + 1):
        if report is None or report.valid:
            break
        charged = responsible(context, run, report)
        if on_round is not None:
            on_round(round_number, charged)
        reopen(run, charged, round_number)
        await expand(context, run, llm, **options)
        report = verify_run(context, run, source) if run.complete else None
    return report
