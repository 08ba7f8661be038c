"""The Allocator: bind each executable step to a robot that can perform it.

A robot can perform the actions its `can` statement lists. Among the capable robots, each step
goes to the one with the fewest steps so far (ties: the first declared), which balances work
across interchangeable robots. A step no robot can perform is a finding at the action's `.tnet`
line. A knowledge base that declares no robot at all is not allocated.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.model import ir


@dataclass(frozen=True)
class Assignment:
    step: int  # 1-based
    action: str
    parameters: Mapping[str, object]
    robot: str | None


def capable_robots(kb: ir.KnowledgeBase) -> dict[str, list[str]]:
    """For each action, the robots that list it in `can`, in declaration order."""
    found: dict[str, list[str]] = {}
    for robot in kb.robots.values():
        for ref in robot.can:
            found.setdefault(ref.name, []).append(robot.name)
    return found


def allocate(kb: ir.KnowledgeBase, steps: Sequence[Mapping[str, object]]) -> tuple[list[Assignment], list[Diagnostic]]:
    """Assign `steps` (`{"action", "parameters"}`) to robots; findings for steps none can do."""
    if not kb.robots:
        return [
            Assignment(i, str(s["action"]), dict(s.get("parameters") or {}), None) for i, s in enumerate(steps, 1)
        ], []
    capable = capable_robots(kb)
    load = dict.fromkeys(kb.robots, 0)
    assignments: list[Assignment] = []
    findings: list[Diagnostic] = []
    for index, step in enumerate(steps, 1):
        action = str(step["action"])
        robots = capable.get(action, [])
        robot = min(robots, key=load.__getitem__) if robots else None
        if robot is None:
            declared = kb.actions.get(action)
            findings.append(
                Diagnostic(
                    "TN801",
                    f"step {index} `{action}`: no robot can perform it",
                    declared.span if declared else None,
                    help=f"add `{action}` to the `can` list of a robot ({', '.join(kb.robots)})",
                )
            )
        else:
            load[robot] += 1
        assignments.append(Assignment(index, action, dict(step.get("parameters") or {}), robot))
    return assignments, findings
