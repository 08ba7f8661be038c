"""Checking one parsed LLM reply that expands a task node, with findings fit to quote in a repair prompt.

A reply is `{"subtask_sequence": [{"action": WORD, "parameters": {...}}, ...]}`. It must name only
possible subtasks of the node's task, spell one of the task's `sequence` patterns, give each
subtask the parameters of its signature with values of the right types, name the problem's
objects (an alias is resolved to its object and noted), and agree with the arguments the pattern
binds to the parent's values, and give no placeholder or marker copied from the prompt (TN713).
`null` for a parameter with a default means the default. Each finding is a `Remark` with the code
`tnetc verify` gives the same fault in a tree (TN703, TN704, TN706, TN709; TN710 for a note) and
the `.tnet` span involved; one about the reply's shape has no code.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from thinknet_dsl.backends.example import copied_placeholder
from thinknet_dsl.base.suggest import did_you_mean
from thinknet_dsl.model import ir
from thinknet_dsl.model.patterns import Automaton, compile_patterns
from thinknet_dsl.runtime.remarks import Remark
from thinknet_dsl.verify.decompose import pattern_span
from thinknet_dsl.verify.findings import Where
from thinknet_dsl.verify.grammar import pattern_bindings
from thinknet_dsl.verify.objects import bind_call
from thinknet_dsl.verify.plan import quote
from thinknet_dsl.verify.problem import ProblemContext


@dataclass(frozen=True)
class Child:
    """One subtask of a valid reply: its word and its parameter values (objects by name, defaults filled)."""

    task: str
    parameters: dict[str, Any]


@dataclass
class Validation:
    """What checking a reply found. `format_ok` and `parameters_ok` are the paper's per-node facts."""

    children: list[Child] = field(default_factory=list)
    findings: list[Remark] = field(default_factory=list)
    notes: list[Remark] = field(default_factory=list)
    format_ok: bool = True
    parameters_ok: bool = True
    steps: int = 0
    """The subtasks the reply generated."""
    steps_ok: int = 0
    """Those of them whose parameters were all valid (the paper's parameter success, per subtask)."""

    @property
    def ok(self) -> bool:
        return not self.findings


def _shape(reply: Any) -> tuple[list[tuple[int, str, dict]], list[Remark]]:
    """The (step number, action, parameters) steps of `reply`, and what is wrong with its shape."""
    if not isinstance(reply, dict) or "subtask_sequence" not in reply:
        return [], [Remark(message='the reply must be a JSON object with a "subtask_sequence" list')]
    sequence = reply["subtask_sequence"]
    if not isinstance(sequence, list):
        return [], [Remark(message='"subtask_sequence" must be a list of {"action", "parameters"} objects')]
    steps, problems = [], []
    for index, item in enumerate(sequence, 1):
        if not isinstance(item, dict) or not isinstance(item.get("action"), str):
            problems.append(Remark(message=f'step {index}: expected an object with an "action" name and "parameters"'))
            continue
        parameters = item.get("parameters", {})
        if parameters is None:
            parameters = {}
        if not isinstance(parameters, dict):
            problems.append(Remark(message=f'step {index} `{item["action"]}`: "parameters" must be an object'))
            continue
        steps.append((index, item["action"], parameters))
    return steps, problems


class ReplyValidator:
    """Validates replies against one problem (its context's knowledge base and objects)."""

    def __init__(self, context: ProblemContext) -> None:
        self.kb, self.objects = context.kb, context.objects
        self._automata: dict[str, Automaton] = {}

    def automaton(self, task: str) -> Automaton:
        if task not in self._automata:
            self._automata[task] = compile_patterns(self.kb.tasks[task].sequences)
        return self._automata[task]

    def validate(self, task: str, values: Mapping[str, Any], reply: Any) -> Validation:
        """Check `reply` expanding node `task` whose parameters are `values`."""
        decl = self.kb.tasks[task]
        result = Validation()
        steps, problems = _shape(reply)
        result.findings += problems
        possible = [s.name for s in decl.subtasks]
        for index, action, _ in steps:
            if action not in possible:
                hint = did_you_mean(action, possible)
                listed = ", ".join(f"`{n}`" for n in possible)
                message = f"step {index}: `{action}` is not a possible subtask of `{task}`" + (
                    f"; {hint}" if hint else f" (possible: {listed})"
                )
                result.findings.append(Remark(code="TN706", message=message, span=decl.span))
        names = [action for _, action, _ in steps]
        mismatch = self.automaton(task).explain(names)
        if mismatch is not None and not problems:
            message = f"the sequence does not fit a pattern of `{task}`: {mismatch}"
            result.findings.append(Remark(code="TN706", message=message, span=pattern_span(decl)))
        result.format_ok = not result.findings
        before = len(result.findings)
        result.steps = len(steps) + len(problems)
        clean = set()  # the children whose parameters fit
        for index, action, parameters in steps:
            word = self.kb.task_word(action)
            if word is not None and action in possible:
                found = len(result.findings)
                result.children.append(Child(action, self._parameters(index, word, parameters, result)))
                if len(result.findings) == found:
                    clean.add(len(result.children))
        if result.format_ok:
            clean -= self._agree(task, values, result)
        result.steps_ok = len(clean)
        result.parameters_ok = len(result.findings) == before
        if not result.ok:
            result.children = []
        return result

    def _parameters(self, index: int, word: ir.TaskWord, given: dict, result: Validation) -> dict[str, Any]:
        label = f"step {index} `{word.name}`"
        filled = dict(given)
        reported = []  # the params found missing or copied here, which `bind_call` would report again
        for param in word.params:
            if (copied := copied_placeholder(given.get(param.name))) is not None:
                reported.append(param.span)
                message = (
                    f"{label}: `{param.name}` is {quote(copied)}, copied from the prompt's placeholders, not a value: "
                    f"write the {param.type} itself" + (f" ({param.description})" if param.description else "")
                )
                result.findings.append(Remark(code="TN713", message=message, span=param.span))
                del filled[param.name]
                continue
            if given.get(param.name) is not None:
                continue
            if param.default is not None:
                filled[param.name] = param.default
                continue
            reported.append(param.span)
            if param.name in given:
                message = f"{label}: `{param.name}` is null, but it has no default: give a value"
            else:
                message = f"{label}: required parameter `{param.name}` is missing"
            result.findings.append(Remark(code="TN704", message=message, span=param.span))
        present = {k: v for k, v in filled.items() if v is not None}
        bound = bind_call(self.objects, word, present, Where(label, step=index))
        for finding in bound.findings:
            if finding.diagnostic.span is not None and finding.diagnostic.span in reported:
                continue
            (result.findings if finding.is_error else result.notes).append(Remark.of(finding))
        return {**present, **bound.values}

    def _conflicts(self, task: str, values: Mapping[str, Any], child: Child, word: ir.Word) -> list[str]:
        """How `child` breaks what pattern word `word` binds: to the parent's values, literals or constants."""
        out = []
        for b in pattern_bindings(self.kb, word):
            wanted = values.get(b.parent) if b.parent is not None else b.literal
            if wanted is None or b.param not in child.parameters or child.parameters[b.param] == wanted:
                continue
            if b.parent is not None:
                origin = f"the parent's `{b.parent}`"
            else:
                origin = (
                    f"the constant `{wanted}`"
                    if isinstance(wanted, str) and wanted in self.kb.constants
                    else "a literal"
                )
            out.append(
                f"`{b.param}` is {quote(child.parameters[b.param])}, but the pattern of `{task}` binds it to {origin}: "
                f"use {quote(wanted)}"
            )
        return out

    def _agree(self, task: str, values: Mapping[str, Any], result: Validation) -> set[int]:
        """Some alignment of the children to the patterns agrees with every binding; else report one's
        conflicts. The (1-based) children in conflict."""
        automaton = self.automaton(task)
        words = [position.word for position in automaton.positions]
        current = {automaton.start}
        for child in result.children:
            current = {
                q
                for p in current
                for q in automaton.transitions[p].get(child.task, ())
                if not self._conflicts(task, values, child, words[q])
            }
        if current & automaton.accepting:
            return set()
        match = automaton.match([c.task for c in result.children])
        assert match is not None, "the children fit the patterns"
        conflicted = set()
        for index, (child, word) in enumerate(zip(result.children, match.words, strict=True), 1):
            label = f"step {index} `{child.task}`"
            conflicts = self._conflicts(task, values, child, word)
            result.findings += [Remark(code="TN709", message=f"{label}: {c}", span=word.span) for c in conflicts]
            if conflicts:
                conflicted.add(index)
        return conflicted
