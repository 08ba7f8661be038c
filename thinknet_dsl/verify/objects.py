"""Grounding calls in a problem: objects by name or alias, and the parameters a call gives.

A plan names objects as the LLM wrote them: by name (`wire`, `bowl_2`), by an alias
(`"lead wire"`), or by another spelling of either (`"Bowl 2"`, `bowl[2]`, `"metal bracket 3"`:
case, blanks, `_`, `-` and `[n]` do not matter). A name other than the object's own is resolved to
it and noted (TN710). Counts are enforced: the name or an alias of a counted declaration
(`screw: part[4] aka "screw"`) stands for several objects and is refused, and so is a copy
beyond the count (`screw 5`), with the copies there are.
Values that only an LLM fills in (text, numbers, lists) may be left out of a call: a planner's
plan never carries them. Object parameters without a default must be given.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field

from thinknet_dsl.base.suggest import did_you_mean
from thinknet_dsl.model import ir
from thinknet_dsl.model.types import literal_fits
from thinknet_dsl.verify.findings import Finding, Where
from thinknet_dsl.verify.plan import JSON, show_value

_LISTED = 12  # objects named in a help line


def is_object_type(kb: ir.KnowledgeBase, ref: ir.TypeRef) -> bool:
    return ref.name in kb.types


_SEPARATORS = re.compile(r"[\s_\-]+")
_COPY = re.compile(r"^(?P<group>.*?) ?#?(?P<index>[0-9]+)$")


def spelling(name: str) -> str:
    """A name as compared loosely: lower case, `[n]` as ` n`, blanks, `_` and `-` as one blank."""
    return _SEPARATORS.sub(" ", re.sub(r"\[([0-9]+)\]", r" \1", name.lower())).strip()


@dataclass(frozen=True)
class Lookup:
    """What a name stands for: one object (`alias` when the name is not the object's own), several
    objects (a whole counted declaration), or none; `beyond` is the copy number that exceeds the
    count of the declaration in `objects`."""

    objects: tuple[str, ...]
    alias: bool = False
    beyond: int | None = None


class Objects:
    """A problem's objects by instance name (`screw_2` of `screw: part[4]`), with their aliases."""

    def __init__(self, kb: ir.KnowledgeBase, problem: ir.Problem) -> None:
        self.kb = kb
        self.problem = problem
        self.types = {name: decl.type.name for name, decl in problem.instances().items()}
        self.aliases: dict[str, tuple[str, ...]] = {}
        self.spellings: dict[str, tuple[str, ...]] = {}  # by `spelling`: names, aliases, counted groups
        for decl in problem.objects:
            names = (
                (decl.name,)
                if decl.count is None
                else tuple(ir.counted_name(decl.name, i) for i in range(1, decl.count + 1))
            )
            for alias in decl.aliases:
                self.aliases.setdefault(alias, names)
            for label in (decl.name, *decl.aliases):
                self._spell(label, names)
        for name in self.types:
            self._spell(name, (name,))

    def _spell(self, label: str, names: tuple[str, ...]) -> None:
        """Add a loose spelling; one that two objects share stands for both."""
        known = self.spellings.setdefault(spelling(label), names)
        if known != names:
            self.spellings[spelling(label)] = (*known, *(n for n in names if n not in known))

    def lookup(self, name: str) -> Lookup:
        if name in self.types:
            return Lookup((name,))
        if name in self.aliases:
            return Lookup(self.aliases[name], alias=True)
        loose = spelling(name)
        if loose in self.spellings:
            return Lookup(self.spellings[loose], alias=True)
        if loose.endswith("s") and len(self.spellings.get(loose[:-1], ())) > 1:  # "brackets"
            return Lookup(self.spellings[loose[:-1]], alias=True)
        copy = _COPY.match(loose)
        group = self.spellings.get(copy["group"], ()) if copy else ()
        if copy is None or len(group) < 2:
            return Lookup((), alias=True)
        index = int(copy["index"])
        if 1 <= index <= len(group):
            return Lookup((group[index - 1],), alias=True)
        return Lookup(group, alias=True, beyond=index)

    def of_type(self, type_name: str) -> list[str]:
        return [name for name, kind in self.types.items() if self.kb.is_subtype(kind, type_name)]

    def unknown_help(self, name: str, type_name: str) -> str:
        fitting = self.of_type(type_name)
        hint = did_you_mean(name, [*fitting, *self.aliases])
        if hint:
            return hint
        if not fitting:
            return f"problem `{self.problem.name}` has no object of type `{type_name}`"
        more = f" and {len(fitting) - _LISTED} more" if len(fitting) > _LISTED else ""
        listed = ", ".join(f"`{n}`" for n in fitting[:_LISTED])
        return f"objects of type `{type_name}` in problem `{self.problem.name}`: {listed}{more}"


@dataclass
class Bound:
    """A call's given parameters (object values resolved to object names), and what did not fit."""

    values: dict[str, JSON] = field(default_factory=dict)
    findings: list[Finding] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not any(f.is_error for f in self.findings)


class _Binder:
    def __init__(self, objects: Objects, word: ir.TaskWord, where: Where) -> None:
        self.objects, self.word, self.where = objects, word, where
        self.bound = Bound()

    def report(self, code: str, message: str, span: ir.Span | None, help: str | None = None, **facts) -> None:
        self.bound.findings.append(self.where.finding(code, message, span, help, **facts))

    def object(self, param: ir.Param, expected: str, value: JSON) -> JSON:
        """The object `value` names, checked against type `expected`; the value itself if it names none."""
        if not isinstance(value, str):
            self.report(
                "TN704", f"`{param.name}` expects an object of type `{expected}`, found {show_value(value)}", param.span
            )
            return value
        found = self.objects.lookup(value)
        problem = f"problem `{self.objects.problem.name}`"
        if not found.objects:
            help = self.objects.unknown_help(value, expected)
            self.report(
                "TN703",
                f"`{param.name}` names `{value}`, which is no object of {problem}",
                param.span,
                help,
                object=value,
            )
            return value
        if len(found.objects) > 1:
            count, names = len(found.objects), ", ".join(f"`{n}`" for n in found.objects[:_LISTED])
            if found.beyond is not None:
                message = f'`{param.name}` names "{value}", but {problem} has only {count} of them: {names}'
                help = "name one of these objects"
            else:
                message = f'`{param.name}` names "{value}", which stands for {count} objects of {problem}: {names}'
                help = "name one object: one step per object"
            self.report("TN703", message, param.span, help, object=value)
            return value
        name = found.objects[0]
        if found.alias:
            self.report("TN710", f'"{value}" is taken as object `{name}`', param.span, object=name)
        kind = self.objects.types[name]
        if not self.objects.kb.is_subtype(kind, expected):
            message = f"`{param.name}` expects an object of type `{expected}`, but `{name}` is a `{kind}`"
            self.report("TN704", message, param.span, self.objects.unknown_help(name, expected), object=name)
        return name

    def value(self, param: ir.Param, value: JSON) -> JSON:
        kb, ref = self.objects.kb, param.type
        if is_object_type(kb, ref):
            return self.object(param, ref.name, value)
        if ref.name == "list" and ref.item is not None and is_object_type(kb, ref.item):
            if isinstance(value, list):
                return [self.object(param, ref.item.name, item) for item in value]
        elif literal_fits(kb, value, ref, names_objects=False):
            return value
        self.report("TN704", f"`{param.name}` expects `{ref}`, found {show_value(value)}", param.span)
        return value


def bind_call(objects: Objects, word: ir.TaskWord, parameters: Mapping[str, JSON], where: Where) -> Bound:
    """Check a call's parameters against `word`'s signature and ground its object values."""
    binder = _Binder(objects, word, where)
    params = {p.name: p for p in word.params}
    for key, value in parameters.items():
        param = params.get(key)
        if param is None:
            listed = ", ".join(f"`{n}`" for n in params) or "none"
            help = did_you_mean(key, params) or f"its parameters: {listed}"
            binder.report("TN704", f"`{word.name}` has no parameter `{key}`", word.span, help)
        else:
            binder.bound.values[key] = binder.value(param, value)
    for param in word.params:
        if param.name in parameters or not is_object_type(objects.kb, param.type):
            continue
        if param.default is None:
            binder.report("TN704", f"object parameter `{param.name}` of `{word.name}` is missing", param.span)
        else:
            binder.bound.values[param.name] = binder.value(param, param.default)
    return binder.bound
