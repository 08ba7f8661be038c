"""Binding a call's positional and keyword arguments to a task word's parameters."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from thinknet_dsl.model import ir


@dataclass
class Binding:
    """Arguments by parameter name, and what did not fit (code, message, offending arg)."""

    values: dict[str, ir.ObjectValue | ir.ConstValue] = field(default_factory=dict)
    problems: list[tuple[str, str, ir.Arg]] = field(default_factory=list)


def bind_arguments(word: str, params: Sequence[ir.Param], args: Sequence[ir.Arg]) -> Binding:
    """Match `args` to `params` as Python does: positional first, then by keyword."""
    binding = Binding()
    names = [p.name for p in params]
    for index, arg in enumerate(args):
        if arg.name is None:
            if index >= len(names):
                binding.problems.append(
                    ("TN206", f"`{word}` takes {len(names)} argument(s) but {index + 1} or more are given", arg)
                )
                continue
            name = names[index]
        elif arg.name not in names:
            listed = ", ".join(f"`{n}`" for n in names) or "none"
            binding.problems.append(("TN208", f"`{word}` has no parameter `{arg.name}` (it has {listed})", arg))
            continue
        else:
            name = arg.name
        if name in binding.values:
            binding.problems.append(("TN208", f"parameter `{name}` of `{word}` is given twice", arg))
            continue
        binding.values[name] = arg.value
    return binding


@dataclass(frozen=True)
class PatternBinding:
    """How a pattern word binds one parameter of its callee: to a parameter of the pattern's task
    (`parent`) or to a fixed value (`literal`: a literal, or a domain constant's name)."""

    param: str
    parent: str | None
    literal: ir.LiteralValue | None = None


def pattern_bindings(kb: ir.KnowledgeBase, word: ir.Word) -> tuple[PatternBinding, ...]:
    """What pattern word `word` binds of its callee's parameters: each to a parameter of the pattern's
    task or to a fixed value, a literal or a constant (`_` binds nothing)."""
    callee = kb.task_word(word.call.name)
    if callee is None:
        return ()
    values = bind_arguments(callee.name, callee.params, word.call.args).values
    return tuple(
        PatternBinding(name, value.name)
        if isinstance(value, ir.ObjectValue) and value.name not in kb.constants
        else PatternBinding(name, None, plain_value(value))
        for name, value in values.items()
        if not (isinstance(value, ir.ObjectValue) and value.name == ir.UNBOUND)
    )


def plain_value(value: ir.ObjectValue | ir.ConstValue) -> ir.LiteralValue:
    """The JSON value of an argument: an object's name or the literal itself."""
    return value.name if isinstance(value, ir.ObjectValue) else value.value


def step_of(word: str, params: Sequence[ir.Param], args: Sequence[ir.Arg]) -> dict:
    """A call in the paper's output format: `{"action": word, "parameters": {...}}`."""
    binding = bind_arguments(word, params, args)
    return {"action": word, "parameters": {k: plain_value(v) for k, v in binding.values.items()}}
