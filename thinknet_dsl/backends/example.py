"""What a prompt shows of one node: the subtask parameters its patterns fix, the objects its subtasks
can take, and a filled reply for one of its sequences; and how to tell a reply that copied the
prompt's placeholders.

A filled reply has the node's real values where a pattern binds them, the pattern's literals,
defaults, the problem's first fitting object for a free object parameter, and a marker (`«text»`)
only where nothing but the model can write the value (a free text). `copied_placeholder` finds a
value that is such a marker or a compile-time placeholder (`<part> the part to take`).
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from thinknet_dsl.model import ir, patterns
from thinknet_dsl.model.calls import PatternBinding, pattern_bindings

_PLACEHOLDER = re.compile(r"\s*<[A-Za-z_][\w.]*(\[[\w.\[\]]*\])?>")
_SCALARS: dict[str, Any] = {"int": 0, "float": 0.0, "bool": False}


def marker(type_ref: ir.TypeRef) -> str:
    """The marker a filled example writes for a value only the model can give: `«text»`."""
    return f"«{type_ref}»"


def copied_placeholder(value: Any) -> str | None:
    """The placeholder or marker `value` holds (a string, or any item of a list), if it is one."""
    if isinstance(value, list):
        return next((found for item in value if (found := copied_placeholder(item)) is not None), None)
    if not isinstance(value, str):
        return None
    text = value.strip()
    if text.startswith("«") and text.endswith("»"):
        return text
    match = _PLACEHOLDER.match(value)
    return match.group(0).strip() if match else None


def is_object_type(type_ref: ir.TypeRef) -> bool:
    return type_ref.name not in ir.BUILTIN_TYPES


def object_type(type_ref: ir.TypeRef) -> str | None:
    """The object type a parameter takes (itself, or a list's items), if any."""
    if type_ref.name == "list":
        return object_type(type_ref.item) if type_ref.item else None
    return type_ref.name if is_object_type(type_ref) else None


@dataclass(frozen=True)
class Fixed:
    """A subtask parameter a pattern word fixes: to this node's parameter `parent`, or to a literal."""

    param: str
    parent: str | None
    value: Any
    """The value it is fixed to; None when the node's value is not known (a compile without values)."""


class NodeView:
    """The per-task facts a node's prompt is made from (patterns, bindings, object candidates), each
    computed once; `fixed`, `objects` and `reply` give them for one node's values."""

    def __init__(self, kb: ir.KnowledgeBase, task: ir.Task, problem: ir.Problem | None) -> None:
        self.kb, self.task, self.problem = kb, task, problem
        self.automaton = patterns.compile_patterns(task.sequences)
        self.instances = problem.instances() if problem else {}
        self._params = {p.name: p for p in task.params}

    def _known(self, values: Mapping[str, Any] | None, name: str) -> Any:
        """The node's value of parameter `name`, or None where it is not known (or a placeholder)."""
        value = (values or {}).get(name)
        return None if value is None or copied_placeholder(value) is not None else value

    def _bound(self, binding: PatternBinding, values: Mapping[str, Any] | None) -> Fixed:
        if binding.parent is None:
            return Fixed(binding.param, None, binding.literal)
        return Fixed(binding.param, binding.parent, self._known(values, binding.parent))

    def fixed(self, values: Mapping[str, Any] | None) -> list[dict]:
        """What the pattern words fix, one entry per value: `value` (its JSON text; None when the
        node's value is not known), `parent` (the node's parameter it is, or None for a literal),
        `text` (whether it is a text) and `params`, the subtask parameters it fixes (`Word.param`, or
        `Word(args).param` for a subtask the patterns call in several ways), in subtask order."""
        calls: dict[str, dict[tuple[PatternBinding, ...], ir.Word]] = {}
        for position in self.automaton.positions:
            key = tuple(pattern_bindings(self.kb, position.word))
            calls.setdefault(position.name, {}).setdefault(key, position.word)
        groups: dict[tuple, dict] = {}
        for subtask in self.task.subtasks:
            ways = calls.get(subtask.name, {})
            for bindings, word in ways.items():
                label = _call_text(word) if len(ways) > 1 else subtask.name
                for binding in bindings:
                    fixed = self._bound(binding, values)
                    shown = None if fixed.value is None else json.dumps(fixed.value, ensure_ascii=False)
                    entry = {"value": shown, "parent": fixed.parent, "text": isinstance(fixed.value, str), "params": []}
                    groups.setdefault((fixed.parent, shown), entry)["params"].append(f"{label}.{fixed.param}")
        return list(groups.values())

    def _candidates(self, type_name: str) -> list[str]:
        return [name for name, decl in self.instances.items() if self.kb.is_subtype(decl.type.name, type_name)]

    def objects(self, values: Mapping[str, Any] | None) -> list[str]:
        """The problem's objects this node's subtasks can take (bindings followed), and those its own
        parameters name, in the problem's order."""
        wanted: set[str] = set()
        for name, param in self._params.items():
            value = self._known(values, name)
            if object_type(param.type) is not None:
                wanted.update(_names(value))
        for position in self.automaton.positions:
            callee = self.kb.task_word(position.name)
            if callee is None:
                continue
            bound = {b.param: self._bound(b, values) for b in pattern_bindings(self.kb, position.word)}
            for param in callee.params:
                kind = object_type(param.type)
                if kind is None:
                    continue
                fixed = bound.get(param.name)
                if fixed is not None and fixed.value is not None:
                    wanted.update(_names(fixed.value))
                else:
                    wanted.update(self._candidates(kind))
        return [name for name in self.instances if name in wanted]

    def _sample(self, type_ref: ir.TypeRef, taken: set[str]) -> Any:
        """A value of `type_ref` for a free parameter: an object of the problem not `taken` by another
        parameter of the step (if it has one), a number, else a marker."""
        if type_ref.name == "list":
            return [self._sample(type_ref.item, taken)] if type_ref.item else []
        if type_ref.name in _SCALARS:
            return _SCALARS[type_ref.name]
        if is_object_type(type_ref):
            found = self._candidates(type_ref.name)
            if found:
                pick = next((name for name in found if name not in taken), found[0])
                taken.add(pick)
                return pick
        return marker(type_ref)

    def reply(self, sequence: Sequence[str], values: Mapping[str, Any] | None) -> list[dict]:
        """The steps of a filled reply spelling `sequence` (one the patterns accept)."""
        match = self.automaton.match(list(sequence))
        words = match.words if match is not None else ()
        steps = []
        for index, name in enumerate(sequence):
            callee = self.kb.task_word(name)
            bound = {b.param: self._bound(b, values) for b in pattern_bindings(self.kb, words[index])} if words else {}
            params: dict[str, Any] = {}
            taken = {f.value for f in bound.values() if isinstance(f.value, str)}
            for param in callee.params if callee else ():
                fixed = bound.get(param.name)
                if fixed is not None and fixed.value is not None:
                    params[param.name] = fixed.value
                elif fixed is not None:  # bound to a value not known yet
                    params[param.name] = f"«{fixed.parent}»"
                elif param.default is not None:
                    params[param.name] = param.default
                else:
                    params[param.name] = self._sample(param.type, taken)
            steps.append({"action": name, "parameters": params})
        return steps


def _names(value: Any) -> list[str]:
    """The object names a value of an object parameter (or a list of them) gives."""
    return [v for v in (value if isinstance(value, list) else [value]) if isinstance(v, str)]


def _call_text(word: ir.Word) -> str:
    """A pattern word as written: `PlacePart(part, onto = plan)`."""
    if not word.call.args:
        return word.call.name
    args = []
    for arg in word.call.args:
        value = arg.value.name if isinstance(arg.value, ir.ObjectValue) else json.dumps(arg.value.value)
        args.append(f"{arg.name} = {value}" if arg.name else value)
    return f"{word.call.name}({', '.join(args)})"
