"""The knowledge base read as a grammar: tasks are nonterminals, each task's `sequence` patterns its
productions (regular right-hand sides, one position automaton per task), actions the terminals.

Object parameters are attributes: a pattern word `PickPart(part)` says that the child's `part`
equals its parent's `part` (a `Binding`). A `Grammar` builds each task's `Table` on first use and
is shared by everything that reads trees and sequences of one knowledge base (`decompose`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property

from thinknet_dsl.model import ir, patterns
from thinknet_dsl.model.calls import PatternBinding as Binding
from thinknet_dsl.model.calls import pattern_bindings
from thinknet_dsl.verify.objects import is_object_type
from thinknet_dsl.verify.plan import JSON


class DecompositionLimit(ValueError):
    """The decomposition search would exceed its cap (or a task's patterns are too large)."""


Env = tuple[JSON, ...]  # a task word's object parameters, in declaration order; None: not known yet


Move = tuple[int, tuple[tuple[int, int], ...], tuple[tuple[int, JSON], ...]]  # position, links, literals


@dataclass(frozen=True)
class Table:
    """One task's automaton as states and transitions, with each position's bindings."""

    task: ir.Task
    automaton: patterns.Automaton
    begin: int
    next: Sequence[Mapping[str, Sequence[int]]]
    final: frozenset[int]
    bindings: tuple[tuple[Binding, ...], ...]
    """Per position: the bindings its word writes."""
    links: tuple[tuple[tuple[int, int], ...], ...]
    """Per position: (callee slot, task slot) for object parameters bound to the task's."""
    moves: tuple[dict[str, tuple[Move, ...]], ...]
    """Per state: for each word, the positions it reaches, with their links and their literals
    ((callee slot, value) for object parameters bound to a literal)."""


def slots(kb: ir.KnowledgeBase, word: ir.TaskWord) -> tuple[str, ...]:
    """A word's object parameters: the attributes the grammar unifies."""
    return tuple(p.name for p in word.params if is_object_type(kb, p.type))


class Grammar:
    """A knowledge base's tasks as productions, each task's table built on first use."""

    def __init__(self, kb: ir.KnowledgeBase) -> None:
        self.kb = kb
        self._tables: dict[str, Table] = {}
        self._slots: dict[str, tuple[str, ...]] = {}

    def slots(self, name: str) -> tuple[str, ...]:
        if name not in self._slots:
            word = self.kb.task_word(name)
            self._slots[name] = slots(self.kb, word) if word else ()
        return self._slots[name]

    def table(self, name: str) -> Table:
        """The table of task `name`; raises `DecompositionLimit` if its patterns are too large."""
        if name not in self._tables:
            task = self.kb.tasks[name]
            try:
                automaton = patterns.compile_patterns(task.sequences)
            except patterns.PatternTooLarge as error:
                raise DecompositionLimit(f"the patterns of `{name}` are too large: {error}") from error
            # The automaton keeps its transition table private; the parser needs it state by state.
            table, begin, final = automaton.transitions, automaton.start, automaton.accepting
            bindings = tuple(pattern_bindings(self.kb, position.word) for position in automaton.positions)
            own = {slot: i for i, slot in enumerate(self.slots(name))}
            links, literals = [], []
            for position, found in zip(automaton.positions, bindings, strict=True):
                callee = {slot: i for i, slot in enumerate(self.slots(position.name))}
                links.append(
                    tuple((callee[b.param], own[b.parent]) for b in found if b.param in callee and b.parent in own)
                )
                literals.append(
                    tuple((callee[b.param], b.literal) for b in found if b.param in callee and b.parent is None)
                )
            moves = tuple(
                {word: tuple((q, links[q], literals[q]) for q in targets) for word, targets in row.items()}
                for row in table
            )
            self._tables[name] = Table(task, automaton, begin, table, final, bindings, tuple(links), moves)
        return self._tables[name]

    @cached_property
    def nullable(self) -> dict[str, tuple[tuple[str, int], ...]]:
        """Tasks that can expand to nothing, each with the (word, position) children of one way to.

        A fixpoint: a task is nullable once some path of its automaton from the start to a final
        state passes only tasks already known to be nullable; so every path found is finite."""
        found: dict[str, tuple[tuple[str, int], ...]] = {}
        changed = True
        while changed:
            changed = False
            for name in self.kb.tasks:
                if name not in found and (path := self._empty_path(name, found)) is not None:
                    found[name] = path
                    changed = True
        return found

    def _empty_path(self, name: str, nullable: Mapping[str, object]) -> tuple[tuple[str, int], ...] | None:
        table = self.table(name)
        came: dict[int, tuple[int, str] | None] = {table.begin: None}
        todo = [table.begin]
        while todo:
            state = todo.pop()
            if state in table.final:
                path = []
                while (back := came[state]) is not None:
                    path.append((back[1], state))
                    state = back[0]
                return tuple(reversed(path))
            for symbol, targets in table.next[state].items():
                if symbol in nullable:
                    for target in targets:
                        if target not in came:
                            came[target] = (state, symbol)
                            todo.append(target)
        return None
