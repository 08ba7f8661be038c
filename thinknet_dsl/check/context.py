"""What every rule reads, computed once per check: name tables, reference sites, automata.

A *site* is one place a rule looks at: a state atom with the names its arguments may use
(`AtomSite`), a call of a task word in a pattern or a problem's `task` line (`CallSite`), or a
reference to a task word that must be declared (`WordRef`). Building the sites in one pass keeps
every rule a short loop and the whole check linear in the size of the knowledge base.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal

from thinknet_dsl.base.suggest import did_you_mean
from thinknet_dsl.diagnostics.rules import Rules
from thinknet_dsl.model import ir, patterns
from thinknet_dsl.model.calls import Binding, bind_arguments
from thinknet_dsl.model.patterns import walk
from thinknet_dsl.model.types import type_fits

#: Every check rule with the codes it emits, in registration order (`@rule(CODE)` adds one).
RULES: Rules[Context] = Rules()
rule = RULES.rule

SCALARS = frozenset({"text", "int", "float", "bool"})
_SUGGESTED_INSTANCES = 100  # counted objects offered in "did you mean" per declaration


# ----------------------------------------------------------------------------- scopes and types


@dataclass(frozen=True)
class Scope:
    """The names an argument may use, with their types: a word's parameters or a problem's objects."""

    types: Mapping[str, ir.TypeRef]
    #: Counted objects (`screw: part[4]`) by declared name: how many, and their type.
    counted: Mapping[str, tuple[int, ir.TypeRef]] = field(default_factory=dict)

    def type_of(self, name: str) -> ir.TypeRef | None:
        if name in self.types:
            return self.types[name]
        base = self.counted_base(name)
        return self.counted[base][1] if base is not None else None

    def counted_base(self, name: str) -> str | None:
        """The counted declaration `name` is an instance of (`screw` for `screw_2`), if any."""
        base, _, index = name.rpartition("_")
        entry = self.counted.get(base)
        if entry and index.isdigit() and index[0] != "0" and len(index) < 19 and int(index) <= entry[0]:
            return base
        return None

    def names(self) -> list[str]:
        """Candidates for "did you mean" (a long count contributes its first instances only)."""
        counted = (
            ir.counted_name(base, i)
            for base, (count, _) in self.counted.items()
            for i in range(1, min(count, _SUGGESTED_INSTANCES) + 1)
        )
        return [*self.types, *counted]


def param_scope(params: Iterable[ir.Param], constants: Mapping[str, ir.TypeRef] | None = None) -> Scope:
    """A word's parameters, and the domain's constants it may name as well."""
    return Scope({**(constants or {}), **{p.name: p.type for p in params}})


def bound_scope(scope: Scope, forall: ir.Forall) -> Scope:
    """`scope` with a `forall`'s bound variables added: the names its body may use."""
    return Scope({**scope.types, **{v.name: v.type for v in forall.variables}})


def object_scope(problem: ir.Problem) -> Scope:
    """A problem's objects by instance name, without expanding counted declarations."""
    plain: dict[str, ir.TypeRef] = {}
    counted: dict[str, tuple[int, ir.TypeRef]] = {}
    for decl in problem.objects:
        ref = ir.TypeRef(name=decl.type.name, span=decl.type.span)
        if decl.count is None:
            plain.setdefault(decl.name, ref)
        else:
            counted.setdefault(decl.name, (decl.count, ref))
    return Scope(plain, counted)


def show_literal(value: ir.LiteralValue) -> str:
    shown = json.dumps(value, ensure_ascii=False)
    return shown if len(shown) <= 40 else shown[:37] + "..."


def object_names(params: Iterable[ir.Param]) -> list[str]:
    """Parameters of an object type (not `text`, `int`, `float`, `bool` or a list)."""
    return [p.name for p in params if p.type.name not in ir.BUILTIN_TYPES]


# ----------------------------------------------------------------------------- sites


@dataclass(frozen=True)
class AtomSite:
    """A state atom: in an action (arguments are parameters) or a problem (arguments are objects)."""

    atom: ir.Atom
    scope: Scope
    owner: str
    in_problem: bool


@dataclass(frozen=True)
class EqualitySite:
    """An `a = b` or `a != b` of a word, whose sides are its parameters or constants."""

    equality: ir.Equality
    scope: Scope
    owner: str


@dataclass(frozen=True)
class CallSite:
    """A call of a declared task word in a task's pattern or a problem's `task` line."""

    call: ir.Call
    callee: ir.TaskWord
    binding: Binding
    scope: Scope
    owner: str
    in_problem: bool


@dataclass(frozen=True)
class WordRef:
    """A name that must be a declared task word; `want` says which kind."""

    name: str
    span: ir.Span | None
    owner: str
    want: Literal["task", "action", "word"]


@dataclass(frozen=True)
class Compiled:
    """What the rules read from one task's compiled sequences."""

    error: patterns.PatternTooLarge | None = None
    #: Whether some word sequence (perhaps the empty one) fits at all.
    fits: bool = True
    #: The sequences (0-based) that the empty sequence fits.
    nullable: tuple[int, ...] = ()


def _call_site(call: ir.Call, callee: ir.TaskWord, scope: Scope, owner: str, in_problem: bool) -> CallSite:
    return CallSite(call, callee, bind_arguments(call.name, callee.params, call.args), scope, owner, in_problem)


def span_of(*nodes: ir.Node | None) -> ir.Span | None:
    """The span of the first node that has one."""
    return next((n.span for n in nodes if n is not None and n.span is not None), None)


class Context:
    """A knowledge base with the tables the rules share; each is built on first use."""

    def __init__(self, kb: ir.KnowledgeBase, broken_names: Iterable[str] = ()) -> None:
        self.kb = kb
        self.broken = frozenset(broken_names)
        self._fits: dict[tuple[str, str], bool] = {}
        self._automata: dict[str, patterns.Automaton | None] = {}

    def known(self, name: str, names: Mapping[str, object]) -> bool:
        """Whether `name` is declared in `names` or belongs to a declaration that failed to parse."""
        return name in names or name in self.broken

    def undefined(self, name: str, names: Mapping[str, object]) -> bool:
        return not self.known(name, names)

    @cached_property
    def words(self) -> dict[str, ir.TaskWord]:
        return {**self.kb.actions, **self.kb.tasks}

    def candidates(self, want: str) -> list[str]:
        """Names to suggest for a misspelt task word of kind `want`."""
        table = {"task": self.kb.tasks, "action": self.kb.actions}.get(want, self.words)
        return list(table)

    def suggest(self, name: str, candidates: Iterable[str], otherwise: str | None = None) -> str | None:
        return did_you_mean(name, candidates) or otherwise

    # --------------------------------------------------------------- patterns

    def fits(self, actual: ir.TypeRef, expected: ir.TypeRef) -> bool:
        """`type_fits`, remembered for types without items (nearly all of them)."""
        if actual.item or expected.item:
            return type_fits(self.kb, actual, expected)
        key = (actual.name, expected.name)
        if key not in self._fits:
            self._fits[key] = type_fits(self.kb, actual, expected)
        return self._fits[key]

    @cached_property
    def constants(self) -> dict[str, ir.TypeRef]:
        """The domain's constants with their types: names every action and task may use."""
        return {c.name: ir.TypeRef(name=c.type.name, span=c.type.span) for c in self.kb.constants.values()}

    @cached_property
    def params(self) -> dict[str, dict[str, ir.Param]]:
        """Each task word's parameters by name."""
        return {name: {p.name: p for p in word.params} for name, word in self.words.items()}

    # --------------------------------------------------------------- patterns

    @cached_property
    def _pattern_nodes(self) -> dict[str, tuple[list[ir.Word], list[ir.Repeat]]]:
        found: dict[str, tuple[list[ir.Word], list[ir.Repeat]]] = {}
        for name, task in self.kb.tasks.items():
            words, repeats = found[name] = ([], [])
            for node in (n for p in task.sequences for n in walk(p)):
                if isinstance(node, ir.Word):
                    words.append(node)
                elif isinstance(node, ir.Repeat):
                    repeats.append(node)
        return found

    @cached_property
    def pattern_words(self) -> dict[str, list[ir.Word]]:
        """Every word written in each task's sequences, in source order."""
        return {name: nodes[0] for name, nodes in self._pattern_nodes.items()}

    @cached_property
    def repeats(self) -> dict[str, list[ir.Repeat]]:
        """Every repetition in each task's sequences, in source order."""
        return {name: nodes[1] for name, nodes in self._pattern_nodes.items()}

    @cached_property
    def children(self) -> dict[str, set[str]]:
        """The may-generate relation: the word names each task's sequences use."""
        return {name: {w.call.name for w in words} for name, words in self.pattern_words.items()}

    def _compile(self, task: str) -> patterns.Automaton | patterns.PatternTooLarge:
        try:
            return patterns.compile_patterns(self.kb.tasks[task].sequences)
        except patterns.PatternTooLarge as error:
            return error

    def automaton(self, task: str) -> patterns.Automaton | None:
        """The automaton of a task's sequences, built once; None for no task or patterns too large."""
        if task not in self._automata:
            found = self._compile(task) if task in self.kb.tasks else None
            self._automata[task] = found if isinstance(found, patterns.Automaton) else None
        return self._automata[task]

    @cached_property
    def compiled(self) -> dict[str, Compiled]:
        """What the rules read from each task's compiled sequences.

        Every task is compiled once; only the automata examples are matched against are kept
        (holding them all would make a large check mostly garbage-collector work).
        """
        keep = {example.task.name for example in self.kb.examples}
        found: dict[str, Compiled] = {}
        for name in self.kb.tasks:
            automaton = self._automata.get(name) or self._compile(name)
            if isinstance(automaton, patterns.PatternTooLarge):
                found[name] = Compiled(error=automaton)
                continue
            if name in keep:
                self._automata[name] = automaton
            found[name] = Compiled(None, bool(automaton.first) or automaton.nullable, automaton.nullable_patterns)
        return found

    @cached_property
    def cycles(self) -> dict[str, list[str]]:
        """For each recursive task, the tasks of its cycle (its strongly connected component)."""
        graph = {name: [c for c in kids if c in self.kb.tasks] for name, kids in self.children.items()}
        found: dict[str, list[str]] = {}
        for component in components(graph):
            if len(component) > 1 or component[0] in graph[component[0]]:
                for name in component:
                    found[name] = component
        return found

    # --------------------------------------------------------------- sites

    @cached_property
    def atom_sites(self) -> list[AtomSite]:
        sites: list[AtomSite] = []
        for action in self.kb.actions.values():
            scope, owner = param_scope(action.params, self.constants), f"action `{action.name}`"
            sites += [AtomSite(atom, scope, owner, False) for atom in (*action.requires, *action.effect)]
            sites += [
                AtomSite(f.body, bound_scope(scope, f), owner, False)
                for f in action.foralls
                if isinstance(f.body, ir.Atom)
            ]
        for problem in self.kb.problems.values():
            scope, owner = object_scope(problem), f"problem `{problem.name}`"
            sites += [AtomSite(atom, scope, owner, True) for atom in (*problem.init, *problem.goal)]
        return sites

    @cached_property
    def equality_sites(self) -> list[EqualitySite]:
        sites: list[EqualitySite] = []
        for action in self.kb.actions.values():
            scope, owner = param_scope(action.params, self.constants), f"action `{action.name}`"
            sites += [EqualitySite(equality, scope, owner) for equality in action.equalities]
            sites += [
                EqualitySite(f.body, bound_scope(scope, f), owner)
                for f in action.foralls
                if isinstance(f.body, ir.Equality)
            ]
        return sites

    @cached_property
    def call_sites(self) -> list[CallSite]:
        sites: list[CallSite] = []
        for name, words in self.pattern_words.items():
            scope, owner = param_scope(self.kb.tasks[name].params, self.constants), f"task `{name}`"
            for word in words:
                if callee := self.words.get(word.call.name):
                    sites.append(_call_site(word.call, callee, scope, owner, False))
        for problem in self.kb.problems.values():
            for call in problem.tasks:
                if callee := self.words.get(call.name):
                    sites.append(_call_site(call, callee, object_scope(problem), f"problem `{problem.name}`", True))
        return sites

    @cached_property
    def word_refs(self) -> list[WordRef]:
        kb = self.kb
        refs: list[WordRef] = []
        for task in kb.tasks.values():
            owner = f"task `{task.name}`"
            refs += [WordRef(s.name, s.span, owner, "word") for s in task.subtasks]
            refs += [WordRef(w.call.name, w.span, owner, "word") for w in self.pattern_words[task.name]]
        for manager in kb.managers:
            refs += [WordRef(r.name, r.span, "the manager", "task") for r in manager.tasks]
        for planner in kb.planners.values():
            refs += [WordRef(r.name, r.span, f"planner `{planner.name}`", "task") for r in planner.tasks]
        for robot in kb.robots.values():
            refs += [WordRef(r.name, r.span, f"robot `{robot.name}`", "action") for r in robot.can]
        for problem in kb.problems.values():
            refs += [WordRef(c.name, c.span, f"problem `{problem.name}`", "task") for c in problem.tasks]
        for example in kb.examples:
            refs.append(WordRef(example.task.name, example.task.span, f"example `{example.name}`", "task"))
        return refs


def components(graph: Mapping[str, list[str]]) -> Iterator[list[str]]:
    """Strongly connected components (Tarjan's algorithm, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(graph[root]))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, edges = work[-1]
            child = next(edges, None)
            if child is None:
                work.pop()
                if work:
                    parent = work[-1][0]
                    low[parent] = min(low[parent], low[node])
                if low[node] == index[node]:
                    component: list[str] = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    yield component[::-1]
            elif child not in index:
                index[child] = low[child] = len(index)
                stack.append(child)
                on_stack.add(child)
                work.append((child, iter(graph[child])))
            elif child in on_stack:
                low[node] = min(low[node], index[child])
