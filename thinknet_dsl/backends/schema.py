"""JSON Schema (draft 2020-12) of the reply a task word's planner must give.

The reply is the Think_Net output format `{"subtask_sequence": [{"action", "parameters"}]}`.
Each step is `anyOf` one object schema per possible subtask (OpenAI strict structured outputs
accept `anyOf`, not `oneOf`); the sequence length comes from the task's patterns. With a
problem, object-typed parameters accept only the names and aliases of its objects.

A node's schema (`schema(task, values)`, the node's parameter values known) is narrower: each
step is one of the pattern words that can stand there, the parameters a word binds to the
parent's values or to literals `const`; a task whose patterns spell one sequence only gets one
schema per step (`prefixItems`, no further items), one whose patterns spell a few sequences
(`MAX_SEQUENCES`) gets `anyOf` them, each so (their steps in `$defs`).
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from thinknet_dsl.backends.targets import Emitted, Job, target
from thinknet_dsl.base.output import make_folder, write_file
from thinknet_dsl.model import ir, patterns
from thinknet_dsl.model.calls import pattern_bindings
from thinknet_dsl.model.lookup import find_problem, find_task

DRAFT = "https://json-schema.org/draft/2020-12/schema"

_JSON_TYPES = {"text": "string", "int": "integer", "float": "number", "bool": "boolean"}

#: The most word sequences a node's schema spells out one by one (`anyOf` fixed sequences); a node
#: whose patterns allow more, or unboundedly many, gets `items`: the words that can stand anywhere.
MAX_SEQUENCES = 32


def subtask_description(kb: ir.KnowledgeBase, subtask: ir.Subtask) -> str:
    """The per-parent override of a subtask's description, else the subtask's own doc."""
    if subtask.description is not None:
        return subtask.description
    word = kb.task_word(subtask.name)
    return word.doc if word else ""


def subtask_params(kb: ir.KnowledgeBase, name: str) -> tuple[ir.Param, ...]:
    word = kb.task_word(name)
    return word.params if word else ()


class ReplySchemas:
    """Reply schemas of one knowledge base, optionally for one problem's objects."""

    def __init__(self, kb: ir.KnowledgeBase, problem: str | None = None) -> None:
        self.kb = kb
        self.problem = find_problem(kb, problem)
        self._choices: dict[str, list[str]] = {}
        self._automata: dict[str, patterns.Automaton] = {}

    def choices(self, type_name: str) -> list[str]:
        """Names and aliases of the problem's objects of type `type_name` or a subtype; a counted
        group's aliases (`wheel: part[4] "plastic tyre"`) stand for all its copies, not one, and are left out."""
        if type_name not in self._choices:
            found: dict[str, None] = {}
            for name, decl in self.problem.instances().items():
                if self.kb.is_subtype(decl.type.name, type_name):
                    found[name] = None
                    if decl.count is None:
                        found.update(dict.fromkeys(decl.aliases))
            self._choices[type_name] = list(found)
        return self._choices[type_name]

    def value_schema(self, type_ref: ir.TypeRef) -> dict:
        if type_ref.name == "list":
            return {"type": "array", "items": self.value_schema(type_ref.item)} if type_ref.item else {"type": "array"}
        if type_ref.name in _JSON_TYPES:
            return {"type": _JSON_TYPES[type_ref.name]}
        if self.problem is None:
            return {"type": "string"}
        return {"type": "string", "enum": self.choices(type_ref.name)}

    def param_schema(self, param: ir.Param) -> dict:
        schema = self.value_schema(param.type)
        if param.description:
            schema["description"] = param.description
        if param.default is not None:
            schema["default"] = param.default
        return schema

    def automaton(self, task: str) -> patterns.Automaton:
        """The automaton of `task`'s patterns (built once)."""
        if task not in self._automata:
            self._automata[task] = patterns.compile_patterns(find_task(self.kb, task).sequences)
        return self._automata[task]

    def fixed(self, word: ir.Word, values: Mapping[str, Any] | None) -> dict[str, Any]:
        """The parameters pattern word `word` fixes: to literals, and to the parent's `values` where known."""
        found = {}
        for binding in pattern_bindings(self.kb, word):
            if binding.parent is None:
                found[binding.param] = binding.literal
            elif values is not None and values.get(binding.parent) is not None:
                found[binding.param] = values[binding.parent]
        return found

    def step_schema(self, subtask: ir.Subtask, fixed: Mapping[str, Any] | None = None) -> dict:
        """One step doing `subtask`, the parameters in `fixed` held to their values."""
        params = subtask_params(self.kb, subtask.name)
        fixed = fixed or {}

        def param(p: ir.Param) -> dict:
            schema = self.param_schema(p)
            if p.name in fixed:
                schema = {"const": fixed[p.name], **({"description": p.description} if p.description else {})}
            return schema

        step = {
            "type": "object",
            "properties": {
                "action": {"const": subtask.name},
                "parameters": {
                    "type": "object",
                    "properties": {p.name: param(p) for p in params},
                    "required": [p.name for p in params if p.default is None or p.name in fixed],
                    "additionalProperties": False,
                },
            },
            "required": ["action", "parameters"],
            "additionalProperties": False,
        }
        description = subtask_description(self.kb, subtask)
        return {"description": description, **step} if description else step

    def schema(self, task: str, values: Mapping[str, Any] | None = None) -> dict:
        """The schema of a reply expanding `task`; with `values`, of the node whose parameters have them."""
        decl = find_task(self.kb, task)
        low, high = patterns.length_bounds(decl.sequences)
        sequence: dict = {"type": "array", "minItems": low}
        if high is not None:
            sequence["maxItems"] = high
        defs: dict[str, dict] = {}
        if values is None:
            steps = [self.step_schema(s) for s in decl.subtasks]
            sequence["items"] = {"anyOf": steps} if steps else False
        else:
            items, defs = self.node_items(task, values)
            sequence.update(items)
        where = f":problem:{self.problem.name}" if self.problem else ""
        schema = {
            "$schema": DRAFT,
            "$id": f"urn:tnet:{self.kb.domain.name}:reply:{task}{where}",
            "title": f"Reply expanding task {task}" + (f" in problem {self.problem.name}" if self.problem else ""),
        }
        if decl.doc:
            schema["description"] = decl.doc
        return {
            **schema,
            "type": "object",
            "properties": {"subtask_sequence": sequence},
            "required": ["subtask_sequence"],
            "additionalProperties": False,
            **({"$defs": defs} if defs else {}),
        }

    def steps(self, task: str, positions: Iterable[int], values: Mapping[str, Any]) -> list[dict]:
        """The distinct step schemas of these positions of `task`'s automaton."""
        decl = self.kb.tasks[task]
        subtasks = {s.name: s for s in decl.subtasks}
        found: dict[str, dict] = {}
        for q in positions:
            word = self.automaton(task).positions[q].word
            step = self.step_schema(
                subtasks.get(word.call.name, ir.Subtask(name=word.call.name)), self.fixed(word, values)
            )
            found.setdefault(json.dumps(step, sort_keys=True), step)
        return list(found.values())

    def node_items(self, task: str, values: Mapping[str, Any]) -> tuple[dict, dict[str, dict]]:
        """`items`, `prefixItems` or `anyOf` fixed sequences of a node's sequence (the pattern words
        that can stand at each step), and the `$defs` that the steps of several sequences refer to."""
        automaton = self.automaton(task)
        found = patterns.sequences(automaton, MAX_SEQUENCES)
        if found is None:
            reached = sorted({q for row in automaton.transitions for targets in row.values() for q in targets})
            steps = self.steps(task, reached, values)
            return {"items": _any(steps) if steps else False}, {}
        if len(found) == 1:
            return {"prefixItems": [_any(self.steps(task, step, values)) for step in found[0]], "items": False}, {}
        defs: dict[str, dict] = {}
        names: dict[str, str] = {}

        def ref(step: dict) -> dict:
            key = json.dumps(step, sort_keys=True)
            if key not in names:
                action = step["properties"]["action"]["const"]
                others = (f"{action}_{i}" for i in itertools.count(2))
                name = next(n for n in itertools.chain([action], others) if n not in defs)
                names[key], defs[name] = name, step  # `_2`...: the same word with other bound values
            return {"$ref": f"#/$defs/{names[key]}"}

        def fixed(sequence: list[list[int]]) -> dict:
            steps = [_any([ref(s) for s in self.steps(task, step, values)]) for step in sequence]
            length = len(steps)  # `prefixItems` alone allows fewer
            return {
                "type": "array",
                **({"prefixItems": steps} if steps else {}),
                "items": False,
                "minItems": length,
                "maxItems": length,
            }

        return {"anyOf": [fixed(sequence) for sequence in found]}, defs

    def emit_schema(self, out: Path, task: str) -> Path:
        path = out / f"{task}.schema.json"
        write_file(path, json.dumps(self.schema(task), indent=2, ensure_ascii=False) + "\n")
        return path


def _any(schemas: list[dict]) -> dict:
    return schemas[0] if len(schemas) == 1 else {"anyOf": schemas}


def reply_schema(kb: ir.KnowledgeBase, task: str, problem: str | None = None) -> dict:
    """The JSON Schema of a reply expanding `task` (object parameters limited to `problem`'s objects)."""
    return ReplySchemas(kb, problem).schema(task)


@target("schema", "the JSON Schema of each task's reply, for structured output")
def schema_target(job: Job) -> Emitted:
    return Emitted(emit_schemas(job.kb, job.out, job.problem))


def emit_schemas(kb: ir.KnowledgeBase, out: Path, problem: str | None = None) -> list[Path]:
    """Write `out/<Task>.schema.json` for every task word; return the paths written."""
    schemas = ReplySchemas(kb, problem)
    make_folder(out)
    return [schemas.emit_schema(out, task) for task in kb.tasks]
