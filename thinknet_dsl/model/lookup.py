"""Looking things up in a knowledge base by the names users give: tasks, problems, a problem's top task.

A name that is not declared raises `UnknownName`, whose message suggests the closest one.
"""

from __future__ import annotations

from thinknet_dsl.base.suggest import did_you_mean
from thinknet_dsl.model import ir
from thinknet_dsl.model.calls import bind_arguments, plain_value

JSON = None | bool | int | float | str | list["JSON"] | dict[str, "JSON"]


class UnknownName(KeyError):
    """A task or problem name that the knowledge base does not declare."""

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message

    def __str__(self) -> str:
        return self.message


def _lookup(what: str, name: str, table: dict):
    if name in table:
        return table[name]
    hint = did_you_mean(name, table)
    raise UnknownName(f"unknown {what} `{name}`" + (f"; {hint}" if hint else ""))


def find_task(kb: ir.KnowledgeBase, name: str) -> ir.Task:
    """The non-terminal task word `name`, or `UnknownName` with a suggestion."""
    if name in kb.actions:
        raise UnknownName(f"`{name}` is an action, not a task: only tasks are expanded by a planner")
    return _lookup("task", name, kb.tasks)


def find_problem(kb: ir.KnowledgeBase, name: str | None) -> ir.Problem | None:
    """The problem `name` (None for None), or `UnknownName` with a suggestion."""
    return None if name is None else _lookup("problem", name, kb.problems)


def default_top(kb: ir.KnowledgeBase, problem: ir.Problem) -> str | None:
    """The task a problem's plan decomposes: its `task` line's, else the first manager task."""
    if problem.start is not None:
        return problem.start.name
    return next((name for name in kb.manager_tasks if name in kb.tasks), None)


def start_values(kb: ir.KnowledgeBase, problem: ir.Problem, task: str) -> dict[str, ir.LiteralValue]:
    """The arguments the problem's `task` line gives `task` (none if the line calls another word)."""
    start, word = problem.start, kb.task_word(task)
    if start is None or word is None or start.name != task:
        return {}
    return {name: plain_value(value) for name, value in bind_arguments(task, word.params, start.args).values.items()}
