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


def initial_tasks(kb: ir.KnowledgeBase, problem: ir.Problem) -> tuple[ir.Call, ...]:
    """The problem's initial task network, in order: its `task` lines, else the first manager task
    (without arguments), else none."""
    if problem.tasks:
        return problem.tasks
    return next(((ir.Call(name=name),) for name in kb.manager_tasks if name in kb.tasks), ())


def default_top(kb: ir.KnowledgeBase, problem: ir.Problem) -> str | None:
    """The one task a problem's plan decomposes: its one `task` line's, else the first manager task;
    None for a network of several tasks (see `initial_tasks`) or none."""
    network = initial_tasks(kb, problem)
    return network[0].name if len(network) == 1 else None


def call_values(kb: ir.KnowledgeBase, call: ir.Call) -> dict[str, ir.LiteralValue]:
    """The arguments a problem's `task` line `call` gives its word's parameters (none for an undeclared word)."""
    word = kb.task_word(call.name)
    if word is None:
        return {}
    binding = bind_arguments(call.name, word.params, call.args)
    return {name: plain_value(value) for name, value in binding.values.items()}


def start_values(kb: ir.KnowledgeBase, problem: ir.Problem, task: str) -> dict[str, ir.LiteralValue]:
    """The arguments the problem's one `task` line gives `task` (none if the line calls another word,
    or the problem has several)."""
    if len(problem.tasks) != 1 or problem.tasks[0].name != task:
        return {}
    return call_values(kb, problem.tasks[0])
