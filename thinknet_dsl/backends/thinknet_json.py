"""Import and export the knowledge-base JSON of the Think_Net_Prompt paper (`planner_LOAD.json`).

The format is one object keyed by task word::

    {"LOAD": {"isFunc": false, "isPlanner": true,
              "rules": {"action_description": "...", "parameters_description": "...",
                        "possible_subtasks": ["LocateParts", ...],
                        "subtask_descriptions": ["LocateParts-text", ...],
                        "possible_subtask_sequences": [["LocateParts", ...], ...]},
              "parameters": [{"name": "object", "type": "str", "description": "..."}],
              "planner": "planner_LOAD", "function": "none"}}

An `isFunc` word becomes an `action` (its `function` the skill), any other a `task`; every
`isPlanner` word is listed by one `manager`, and each `planner` value becomes a `planner` group.
What a round trip through `.tnet` does not keep:

- `parameters_description` is free text derived from the parameters: import drops it, export
  writes `name-description` pairs joined by spaces (null when there are no parameters);
- `subtask_descriptions` come back in the order of `possible_subtasks`; a subtask that had no
  description gets its own `action_description`;
- a task word's `function` (the paper writes "none" or null) has no `.tnet` form: export writes null;
- type spellings are normalised (`list[str]` comes back as `List[str]`, object types as `str`);
- parameter defaults and what the format cannot say (conditions, effects, rules, ...) are not exported.

Imported nodes and diagnostics all carry the span of the JSON file's start (the data arrives
already decoded); diagnostics name the JSON path of what is wrong, e.g. `$.LOAD.rules.possible_subtasks[2]`.
"""

from __future__ import annotations

import itertools
import json
import re
from pathlib import Path
from typing import Any

from thinknet_dsl.backends.errors import BackendError
from thinknet_dsl.backends.targets import Emitted, Job, target
from thinknet_dsl.base import jsonfile
from thinknet_dsl.base.output import write_file
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.diagnostics.codes import Severity
from thinknet_dsl.model import ir
from thinknet_dsl.syntax.load import display_path, identifier

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_DOTTED = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*")
_LIST = re.compile(r"(?:List|list)\[(.*)\]", re.DOTALL)
_TO_TNET = {"str": "text", "int": "int", "float": "float", "bool": "bool"}
_TO_KB = {"text": "str", "int": "int", "float": "float", "bool": "bool"}
_NO_FUNCTION = (None, "", "none")
_NO_RULES: tuple[str, list[str], dict[str, str], tuple[ir.Pattern, ...]] = ("", [], {}, ())
_KINDS: dict[str, tuple[type, ...]] = {
    "an object": (dict,),
    "a list": (list,),
    "a string": (str,),
    "true or false": (bool,),
    "a string or null": (str, type(None)),
}
#: The most words one exported sequence may have.
MAX_WORDS = 10_000
#: The deepest `List[List[...]]` an imported parameter type may be.
MAX_LIST_NESTING = 16


def import_thinknet_json(data: object, path: str) -> tuple[ir.Module, list[Diagnostic]]:
    """A `Module` for knowledge-base JSON `data` read from `path`, with what is wrong in it."""
    importer = _Importer(path)
    return importer.module(data), importer.diagnostics


def read_thinknet_json(path: Path) -> tuple[ir.Module | None, list[Diagnostic]]:
    """Read and import a knowledge-base JSON file (the bounded way: `jsonfile.read`); a file that
    cannot be read, is not UTF-8 or not JSON, or exceeds a bound is a located diagnostic."""
    shown = display_path(path)
    try:
        parsed = jsonfile.read(path)
    except jsonfile.JSONFileError as error:
        return None, [_unusable(error, shown)]
    return import_thinknet_json(parsed, shown)


def _unusable(error: jsonfile.JSONFileError, shown: str) -> Diagnostic:
    """The diagnostic for a file that cannot be imported at all, at the line and column at fault where known."""
    if error.kind == "unreadable":
        return Diagnostic("TN001", f"cannot read `{shown}`: {error.detail}")
    if error.kind == "limit":  # no one place is at fault: no excerpt
        return Diagnostic(
            "TN007", f"`{shown}` {error.reason}", help="no knowledge base needs this: check where the file came from"
        )
    span = ir.Span(shown, error.line, error.column, error.line, error.column + 1)
    if error.kind == "encoding":
        return Diagnostic("TN001", "this file is not valid UTF-8 text", span, help="save the file with UTF-8 encoding")
    help = "fix the JSON syntax (the paper's own example inputs often need this)"
    return Diagnostic("TN007", f"this is not valid JSON: {error.detail}", span, help=help)


@target("thinknet-kb", "the knowledge base in the Think_Net paper's JSON format")
def thinknet_json_target(job: Job) -> Emitted:
    path = job.out / f"{job.kb.domain.name}.json"
    write_file(path, json.dumps(export_thinknet_json(job.kb), indent=2, ensure_ascii=False) + "\n")
    return Emitted([path])


def export_thinknet_json(kb: ir.KnowledgeBase) -> dict[str, Any]:
    """The knowledge-base JSON of `kb`, task words in source order.

    Raises `BackendError` for a sequence pattern too large to list.
    """
    managed = set(kb.manager_tasks)
    groups: dict[str, str] = {}
    for planner in kb.planners.values():
        for ref in planner.tasks:
            groups.setdefault(ref.name, planner.name)
    words = sorted([*kb.actions.values(), *kb.tasks.values()], key=lambda word: _source_order(kb, word))
    return {word.name: _entry(kb, word, word.name in managed, groups.get(word.name)) for word in words}


# ----------------------------------------------------------------------------- import


def _excerpt(text: str, limit: int = 60) -> str:
    """`text`, cut to about `limit` characters for a message."""
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _describe(value: object) -> str:
    """What kind of JSON value `value` is, for messages."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, str):
        return f"the string {json.dumps(_excerpt(value), ensure_ascii=False)}"
    if isinstance(value, list):
        return "a list" if value else "an empty list"
    return "an object" if isinstance(value, dict) else "a number"


def _override(text: str | None, own: str | None) -> str | None:
    """A subtask's description for its parent, kept only where it differs from the subtask's own."""
    return None if text is None or text == own else text


def _own_doc(entry: object) -> str | None:
    rules = entry.get("rules") if isinstance(entry, dict) else None
    doc = rules.get("action_description") if isinstance(rules, dict) else None
    return doc if isinstance(doc, str) else None


class _Importer:
    def __init__(self, path: str) -> None:
        self.path = path
        self.span = ir.Span(file=path, line=1, column=1, end_line=1, end_column=1)
        self.diagnostics: list[Diagnostic] = []

    def report(self, where: str, message: str, help: str | None = None, code: str = "TN007", **extra: Any) -> None:
        self.diagnostics.append(Diagnostic(code, f"`{where}` {message}", self.span, help=help, **extra))

    def field(self, parent: dict[str, Any], key: str, where: str, kind: str, optional: bool = False) -> Any:
        """`parent[key]` when it is `kind`; None (reported unless optional and absent) otherwise."""
        at = jsonfile.member(where, key)
        if key not in parent:
            if not optional:
                self.report(at, f"is missing; expected {kind}")
            return None
        value = parent[key]
        if isinstance(value, _KINDS[kind]):
            return value
        self.report(at, f"must be {kind}, not {_describe(value)}")
        return None

    def name(self, value: object, where: str) -> bool:
        """Whether `value` is a `.tnet` name; reports it when not."""
        if isinstance(value, str) and _NAME.fullmatch(value):
            return True
        self.report(
            where,
            f"must be a name, not {_describe(value)}",
            help="use letters, digits and `_`, not starting with a digit",
        )
        return False

    # ------------------------------------------------------------------ file
    def module(self, data: object) -> ir.Module:
        declarations: list[ir.Declaration] = [ir.Domain(name=identifier(Path(self.path).stem), span=self.span)]
        if not isinstance(data, dict):
            self.report("$", f"must be an object keyed by task word, not {_describe(data)}")
            return ir.Module(path=self.path, declarations=tuple(declarations), span=self.span)
        entries: dict[str, dict[str, Any]] = {}
        for name, entry in data.items():
            where = jsonfile.member("$", name)
            if not self.name(name, where):
                continue
            if isinstance(entry, dict):
                entries[name] = entry
            else:
                self.report(where, f"must be an object describing the task word, not {_describe(entry)}")
        docs = {name: _own_doc(entry) for name, entry in entries.items()}
        managed: list[str] = []
        groups: dict[str, list[str]] = {}
        for name, entry in entries.items():
            where = jsonfile.member("$", name)
            declarations.append(self.word(name, where, entry, docs))
            if self.field(entry, "isPlanner", where, "true or false"):
                managed.append(name)
            planner = self.field(entry, "planner", where, "a string or null", optional=True)
            if planner is not None and self.name(planner, jsonfile.member(where, "planner")):
                groups.setdefault(planner, []).append(name)
        if managed:
            declarations.append(ir.Manager(tasks=self.refs(managed), span=self.span))
        declarations += [ir.Planner(name=n, tasks=self.refs(words), span=self.span) for n, words in groups.items()]
        return ir.Module(path=self.path, declarations=tuple(declarations), span=self.span)

    def refs(self, names: list[str]) -> tuple[ir.NameRef, ...]:
        return tuple(ir.NameRef(name=name, span=self.span) for name in names)

    # ------------------------------------------------------------------ task words
    def word(self, name: str, where: str, entry: dict[str, Any], docs: dict[str, str | None]) -> ir.TaskWord:
        is_func = self.field(entry, "isFunc", where, "true or false")
        rules_at = jsonfile.member(where, "rules")
        rules = self.field(entry, "rules", where, "an object")
        doc, subtasks, descriptions, sequences = (
            self.rules(rules, rules_at, bool(is_func)) if rules is not None else _NO_RULES
        )
        params = self.params(entry, where)
        function = self.field(entry, "function", where, "a string or null", optional=True)
        if is_func:
            if subtasks or descriptions or sequences:
                self.report(rules_at, "lists subtasks or sequences, but the word is executable (`isFunc` is true)")
            return ir.Action(name=name, params=params, doc=doc, skill=self.skill(function, where), span=self.span)
        if function not in _NO_FUNCTION:
            self.report(
                jsonfile.member(where, "function"),
                "names a function, but the word is not executable (`isFunc` is false); it is dropped",
                severity=Severity.WARNING,
            )
        return ir.Task(
            name=name,
            params=params,
            doc=doc,
            subtasks=tuple(
                ir.Subtask(name=s, description=_override(descriptions.get(s), docs.get(s)), span=self.span)
                for s in subtasks
            ),
            sequences=sequences,
            span=self.span,
        )

    def rules(
        self, rules: dict[str, Any], where: str, executable: bool
    ) -> tuple[str, list[str], dict[str, str], tuple[ir.Pattern, ...]]:
        """A word's doc, subtasks, subtask descriptions and sequences."""
        doc = self.field(rules, "action_description", where, "a string") or ""
        self.field(rules, "parameters_description", where, "a string or null", optional=True)
        subtasks = self.names(rules, "possible_subtasks", where)
        descriptions = self.descriptions(rules, where, subtasks)
        return doc, subtasks or [], descriptions, self.sequences(rules, where, optional=executable)

    def names(self, rules: dict[str, Any], key: str, where: str) -> list[str] | None:
        """The valid names of a list field, or None when the field is not a list."""
        items = self.field(rules, key, where, "a list")
        if items is None:
            return None
        at = jsonfile.member(where, key)
        return [item for index, item in enumerate(items) if self.name(item, f"{at}[{index}]")]

    def descriptions(self, rules: dict[str, Any], where: str, subtasks: list[str] | None) -> dict[str, str]:
        """The `Name-text` entries of `subtask_descriptions` by name (the text may contain `-`).

        Names are checked against `subtasks` unless those are unknown (None)."""
        found: dict[str, str] = {}
        at = jsonfile.member(where, "subtask_descriptions")
        for index, item in enumerate(self.field(rules, "subtask_descriptions", where, "a list") or []):
            spot = f"{at}[{index}]"
            name, dash, text = item.partition("-") if isinstance(item, str) else ("", "", "")
            if not dash or not _NAME.fullmatch(name):
                self.report(spot, f'must be a "Name-text" string, not {_describe(item)}')
            elif subtasks is not None and name not in subtasks:
                self.report(spot, f"describes `{name}`, which is not in `possible_subtasks`")
            elif name in found:
                self.report(spot, f"describes `{name}` a second time")
            else:
                found[name] = text
        return found

    def sequences(self, rules: dict[str, Any], where: str, optional: bool) -> tuple[ir.Pattern, ...]:
        patterns: list[ir.Pattern] = []
        at = jsonfile.member(where, "possible_subtask_sequences")
        for index, item in enumerate(self.field(rules, "possible_subtask_sequences", where, "a list", optional) or []):
            spot = f"{at}[{index}]"
            if not isinstance(item, list) or not item:
                self.report(spot, f"must be a non-empty list of task-word names, not {_describe(item)}")
            elif all([self.name(word, f"{spot}[{i}]") for i, word in enumerate(item)]):
                patterns.append(self.pattern(item))
        return tuple(patterns)

    def pattern(self, words: list[str]) -> ir.Pattern:
        """A concrete sequence with each run of one word as `Word{n}`."""
        items: list[ir.Pattern] = []
        for name, run in itertools.groupby(words):
            word = ir.Word(call=ir.Call(name=name, span=self.span), span=self.span)
            count = len(list(run))
            items.append(word if count == 1 else ir.Repeat(body=word, low=count, high=count, span=self.span))
        return items[0] if len(items) == 1 else ir.Concat(items=tuple(items), span=self.span)

    def skill(self, function: str | None, where: str) -> ir.SkillBinding | None:
        if function in _NO_FUNCTION:
            return None
        if not _DOTTED.fullmatch(function):
            self.report(
                jsonfile.member(where, "function"),
                f"must be a skill name such as `arm.pick`, not {_describe(function)}",
            )
            return None
        return ir.SkillBinding(name=function, span=self.span)

    # ------------------------------------------------------------------ parameters
    def params(self, entry: dict[str, Any], where: str) -> tuple[ir.Param, ...]:
        params: list[ir.Param] = []
        at = jsonfile.member(where, "parameters")
        for index, item in enumerate(self.field(entry, "parameters", where, "a list") or []):
            spot = f"{at}[{index}]"
            if not isinstance(item, dict):
                self.report(spot, f"must be an object with `name`, `type` and `description`, not {_describe(item)}")
                continue
            name = self.field(item, "name", spot, "a string")
            spelling = self.field(item, "type", spot, "a string")
            description = self.field(item, "description", spot, "a string")
            if name is not None and self.name(name, jsonfile.member(spot, "name")):
                type_ = self.type(spelling, jsonfile.member(spot, "type")) if spelling is not None else self.text()
                params.append(ir.Param(name=name, type=type_, description=description or "", span=self.span))
        return tuple(params)

    def text(self) -> ir.TypeRef:
        return ir.TypeRef(name="text", span=self.span)

    def type(self, spelling: str, where: str) -> ir.TypeRef:
        """The `.tnet` type for a Python-style spelling such as `List[str]`; unknown ones (inside
        lists: the items) become `text`, as does a list nested deeper than `MAX_LIST_NESTING`."""
        stripped, lists = spelling.strip(), 0
        while (match := _LIST.fullmatch(stripped)) and lists <= MAX_LIST_NESTING:
            stripped, lists = match.group(1).strip(), lists + 1
        if lists > MAX_LIST_NESTING:
            self.unknown_type(where, _excerpt(spelling.strip()), f"nests `List[...]` more than {MAX_LIST_NESTING} deep")
            return self.text()
        if stripped in _TO_TNET:
            type_ = ir.TypeRef(name=_TO_TNET[stripped], span=self.span)
        else:
            self.unknown_type(where, _excerpt(stripped), "has no .tnet equivalent")
            type_ = self.text()
        for _ in range(lists):
            type_ = ir.TypeRef(name="list", item=type_, span=self.span)
        return type_

    def unknown_type(self, where: str, spelling: str, why: str) -> None:
        self.report(
            where,
            f"has the type `{spelling}`, which {why}; `text` is used",
            help="use str, int, float, bool or List[...] of them",
            code="TN006",
        )


# ----------------------------------------------------------------------------- export


def _source_order(kb: ir.KnowledgeBase, word: ir.TaskWord) -> tuple[int, int, int]:
    span = word.span
    if span is None:
        return (len(kb.files) + 1, 0, 0)
    rank = kb.files.index(span.file) if span.file in kb.files else len(kb.files)
    return (rank, span.line, span.column)


def _kb_type(ref: ir.TypeRef) -> str:
    if ref.name == "list":
        return f"List[{_kb_type(ref.item) if ref.item else 'str'}]"
    return _TO_KB.get(ref.name, "str")


def _exact(pattern: ir.Pattern) -> list[str] | None:
    """The one word list a pattern of words, concatenations and exact repetitions matches; else None."""
    if isinstance(pattern, ir.Word):
        return [pattern.call.name]
    if isinstance(pattern, ir.Repeat) and pattern.low == pattern.high:
        body = _exact(pattern.body)
        if body is not None and len(body) * pattern.low > MAX_WORDS:
            raise BackendError(f"{pattern.span or 'a sequence'}: this repetition is too long to list")
        return None if body is None else body * pattern.low
    if isinstance(pattern, ir.Concat):
        parts = [_exact(item) for item in pattern.items]
        if any(part is None for part in parts):
            return None
        words = [word for part in parts if part for word in part]
        if len(words) > MAX_WORDS:
            raise BackendError(f"{pattern.span or 'a sequence'}: this sequence is too long to list")
        return words
    return None


def _sequences(pattern: ir.Pattern) -> list[list[str]]:
    """Concrete word lists for `pattern`: exactly its one list, or examples of a general pattern."""
    exact = _exact(pattern)
    if exact is not None:
        return [exact]
    from thinknet_dsl.model.patterns import PatternTooLarge, examples

    try:
        return examples(pattern)
    except PatternTooLarge as error:
        raise BackendError(f"{pattern.span or 'a sequence'}: {error}") from error


def _entry(kb: ir.KnowledgeBase, word: ir.TaskWord, is_planner: bool, planner: str | None) -> dict[str, Any]:
    rules: dict[str, Any] = {
        "action_description": word.doc,
        "parameters_description": " ".join(f"{p.name}-{p.description}" for p in word.params) or None,
    }
    parameters = [{"name": p.name, "type": _kb_type(p.type), "description": p.description} for p in word.params]
    if isinstance(word, ir.Action):
        rules |= {"possible_subtasks": [], "subtask_descriptions": []}
        entry = {"isFunc": True, "isPlanner": is_planner, "rules": rules, "parameters": parameters}
        if planner is not None:
            entry["planner"] = planner
        entry["function"] = word.skill.name if word.skill else None
        return entry
    rules |= {
        "possible_subtasks": [s.name for s in word.subtasks],
        "subtask_descriptions": [f"{s.name}-{_subtask_text(kb, s)}" for s in word.subtasks],
        "possible_subtask_sequences": [seq for pattern in word.sequences for seq in _sequences(pattern)],
    }
    return {
        "isFunc": False,
        "isPlanner": is_planner,
        "rules": rules,
        "parameters": parameters,
        "planner": planner,
        "function": None,
    }


def _subtask_text(kb: ir.KnowledgeBase, subtask: ir.Subtask) -> str:
    if subtask.description is not None:
        return subtask.description
    own = kb.task_word(subtask.name)
    return own.doc if own else ""
