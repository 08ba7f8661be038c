"""Sequence patterns: position (Glushkov) automata, and what else can be read from a pattern.

A task's `sequence` statements are regular patterns over task words; their union says which
subtask sequences fit the task. `compile_patterns` builds one automaton for them whose positions
are the `Word` occurrences once repetition is expanded (`X{2,4}` = `X X (X X?)?`, `X{2,}` =
`X X+`), so a match tells which written word (its argument bindings, its span) each step stands
for. Matching is a set simulation, linear in the sequence times the live positions. Every walk
over a pattern is iterative, so deep nesting cannot exhaust the Python stack; only the expanded
size and the number of follow pairs are limited (`PatternTooLarge`).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple, TypeVar

from thinknet_dsl.model import ir

T = TypeVar("T")

MAX_SIZE = 10_000
"""The most nodes (words and operators) one pattern may have once its repetition is expanded."""
MAX_FOLLOWS = 250_000
"""The most follow pairs the automaton of a task's patterns may have."""


class PatternTooLarge(ValueError):
    """A pattern whose expansion or automaton exceeds the limits; `index` is its `sequence` (0-based)."""

    def __init__(self, message: str, index: int) -> None:
        super().__init__(message)
        self.index = index


# ----------------------------------------------------------------------------- walking


def walk(pattern: ir.Pattern) -> Iterator[ir.Pattern]:
    """Every node of a pattern in source order, without recursion."""
    stack = [pattern]
    while stack:
        node = stack.pop()
        yield node
        if isinstance(node, ir.Concat):
            stack.extend(reversed(node.items))
        elif isinstance(node, ir.Choice):
            stack.extend(reversed(node.options))
        elif isinstance(node, ir.Repeat):
            stack.append(node.body)


def _children(node: ir.Pattern) -> Sequence[ir.Pattern]:
    if isinstance(node, ir.Concat):
        return node.items
    if isinstance(node, ir.Choice):
        return node.options
    if isinstance(node, ir.Repeat):
        return (node.body,)
    return ()


def _fold(
    pattern: ir.Pattern,
    word: Callable[[ir.Word], T],
    combine: Callable[[ir.Pattern, list[T]], T],
    children: Callable[[ir.Pattern], Sequence[ir.Pattern]] = _children,
) -> T:
    """Evaluate `pattern` bottom-up without recursion; `children` may list a node's child twice."""
    stack: list[tuple[ir.Pattern, int]] = [(pattern, -1)]
    values: list[T] = []
    while stack:
        node, arity = stack.pop()
        if isinstance(node, ir.Word):
            values.append(word(node))
        elif arity < 0:
            kids = children(node)
            stack.append((node, len(kids)))
            stack.extend((kid, -1) for kid in reversed(kids))
        else:
            parts = values[len(values) - arity :]
            del values[len(values) - arity :]
            values.append(combine(node, parts))
    return values[0]


def _valid(node: ir.Repeat) -> bool:
    """Whether some count fits a repetition's bounds (`{3,1}` fits none)."""
    return node.high is None or node.high >= node.low


def _copies(node: ir.Repeat) -> int:
    """How many copies of its body a repetition expands to."""
    if node.high is None:
        return max(node.low, 1)
    return node.high if _valid(node) else 0


# ----------------------------------------------------------------------------- the automaton


@dataclass(frozen=True, slots=True)
class Position:
    """One word occurrence of the expanded patterns, and the `sequence` (0-based) it is in."""

    word: ir.Word
    pattern: int

    @property
    def name(self) -> str:
        return self.word.call.name


@dataclass(frozen=True)
class Match:
    """One way a word sequence fits: the pattern word each step stands for, all from one `sequence`."""

    words: tuple[ir.Word, ...]
    pattern: int


def _either(items: Sequence[str]) -> str:
    return items[0] if len(items) == 1 else f"{', '.join(items[:-1])} or {items[-1]}"


@dataclass(frozen=True)
class Mismatch:
    """Where a word sequence stops fitting; `str()` gives a message for people and repair prompts.

    `words[:index]` fits as a prefix; `words[index]` does not fit after it, or the sequence ends
    too early when `index == len(words)`. `expected` are the words allowed at `index`, `can_end`
    whether the sequence could have ended there instead.
    """

    words: tuple[str, ...]
    index: int
    expected: tuple[str, ...]
    can_end: bool
    unknown: bool
    """The offending word appears in no pattern at all."""

    def __str__(self) -> str:
        i, words = self.index, self.words
        allowed = [f"`{w}`" for w in self.expected] + (["the end of the sequence"] if self.can_end else [])
        if not allowed:
            return "no sequence fits these patterns: they match nothing"
        if i == len(words):
            where = f"ends too early after step {i} `{words[i - 1]}`" if i else "is empty"
            return f"the sequence {where}; expected {_either(allowed)}{' next' if i else ''}"
        place = f"cannot follow `{words[i - 1]}`" if i else "cannot start the sequence"
        if self.expected:
            want = f"expected {_either(allowed)}"
        else:
            want = f"the sequence must end after step {i}" if i else "the sequence must be empty"
        note = f" (`{words[i]}` appears in no sequence)" if self.unknown else ""
        return f"step {i + 1} `{words[i]}` {place}; {want}{note}"


class _Frag(NamedTuple):
    nullable: bool
    first: list[int]
    last: list[int]


class _Builder:
    """Glushkov's construction: positions, and for each position the positions that may follow it."""

    def __init__(self) -> None:
        self.positions: list[Position] = []
        self.follow: list[set[int]] = []
        self.pairs = 0
        self.pattern = 0
        self.size = 0

    def children(self, node: ir.Pattern) -> Sequence[ir.Pattern]:
        """A node's children with repetition expanded, counting the expanded nodes against `MAX_SIZE`."""
        kids = _children(node)
        count = _copies(node) if isinstance(node, ir.Repeat) else len(kids)
        self.size += count
        if self.size > MAX_SIZE:
            raise PatternTooLarge(f"pattern expands to more than {MAX_SIZE} words and operators", self.pattern)
        return kids * count if isinstance(node, ir.Repeat) else kids

    def word(self, word: ir.Word) -> _Frag:
        index = len(self.positions)
        self.positions.append(Position(word, self.pattern))
        self.follow.append(set())
        return _Frag(False, [index], [index])

    def link(self, last: list[int], first: list[int]) -> None:
        self.pairs += len(last) * len(first)
        if self.pairs > MAX_FOLLOWS:
            raise PatternTooLarge(f"patterns need more than {MAX_FOLLOWS} follow pairs", self.pattern)
        for position in last:
            self.follow[position].update(first)

    def concat(self, parts: Sequence[_Frag]) -> _Frag:
        nullable, first, tail = True, [], []
        for part in parts:
            self.link(tail, part.first)
            if nullable:
                first = first + part.first
            tail = part.last + tail if part.nullable else part.last
            nullable = nullable and part.nullable
        return _Frag(nullable, first, tail)

    def combine(self, node: ir.Pattern, parts: list[_Frag]) -> _Frag:
        if isinstance(node, ir.Concat):
            return self.concat(parts)
        if isinstance(node, ir.Choice):
            first = [p for part in parts for p in part.first]
            return _Frag(any(part.nullable for part in parts), first, [p for part in parts for p in part.last])
        assert isinstance(node, ir.Repeat)
        if not _valid(node) or not parts:  # reversed bounds match nothing, zero copies the empty sequence
            return _Frag(_valid(node), [], [])
        # The copies are identical, so passing over an empty copy never needs an edge of its own.
        for before, after in itertools.pairwise(parts):
            self.link(before.last, after.first)
        if node.high is None:  # X{m,} = X^(m-1) X+
            self.link(parts[-1].last, parts[-1].first)
        skip = parts[0].nullable
        last = [p for count, part in enumerate(parts, 1) if skip or count >= node.low for p in part.last]
        return _Frag(skip or node.low == 0, parts[0].first, last)


def _closure(seeds: Iterable[int], step: Callable[[int], Iterable[int]]) -> set[int]:
    seen = set(seeds)
    todo = list(seen)
    while todo:
        for nxt in step(todo.pop()):
            if nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    return seen


class Automaton:
    """The position automaton of a task's sequence patterns (their union); build it with `compile_patterns`.

    Positions that no fitting sequence passes through (behind `A{3,1}`, say) are trimmed, so
    `first`, `last` and `follows` only name what some fitting sequence really does.
    """

    def __init__(self, builder: _Builder, final: set[int], nullable: list[int], patterns: Sequence[ir.Pattern]):
        follow = builder.follow  # its last entry is the start state's, before any position
        self._begin = begin = len(follow) - 1
        reach = _closure([begin], follow.__getitem__)
        back: list[list[int]] = [[] for _ in follow]
        for p in reach:
            for q in follow[p]:
                back[q].append(p)
        useful = _closure(final & reach, back.__getitem__)
        names = [position.name for position in builder.positions]
        self._next: list[dict[str, list[int]]] = [{} for _ in follow]
        for p in useful:
            for q in sorted(follow[p] & useful):
                self._next[p].setdefault(names[q], []).append(q)  # in position order: earlier words first
        self._final = frozenset(final & useful)
        self._patterns = tuple(patterns)
        self.positions: tuple[Position, ...] = tuple(builder.positions)
        self.nullable_patterns: tuple[int, ...] = tuple(nullable)

    @property
    def start(self) -> int:
        """The start state (it stands before every position)."""
        return self._begin

    @property
    def transitions(self) -> list[dict[str, list[int]]]:
        """For each state, the next states by word name, earlier positions first (read-only)."""
        return self._next

    @property
    def accepting(self) -> frozenset[int]:
        """The states in which a fitting sequence may end."""
        return self._final

    @property
    def nullable(self) -> bool:
        """Whether the empty sequence fits."""
        return bool(self.nullable_patterns)

    @cached_property
    def words(self) -> frozenset[str]:
        """Every task-word name written in the patterns."""
        names = (_fold(p, lambda word: {word.call.name}, lambda _, parts: set().union(*parts)) for p in self._patterns)
        return frozenset().union(*names)

    @cached_property
    def first(self) -> frozenset[str]:
        """The words a fitting sequence can start with."""
        return frozenset(self._next[self._begin])

    @cached_property
    def last(self) -> frozenset[str]:
        """The words a fitting sequence can end with."""
        return frozenset(self.positions[p].name for p in self._final if p != self._begin)

    @cached_property
    def follows(self) -> frozenset[tuple[str, str]]:
        """The pairs `(a, b)` where `b` may directly follow `a` in a fitting sequence."""
        return frozenset(
            (self.positions[p].name, b) for p, table in enumerate(self._next[: self._begin]) for b in table
        )

    def _run(self, words: Sequence[str]) -> list[dict[int, int]]:
        """The start state, then for each step that fits so far the positions reached, each with where it came from."""
        trail = [{self._begin: self._begin}]
        for name in words:
            reached: dict[int, int] = {}
            for p in trail[-1]:
                for q in self._next[p].get(name, ()):
                    reached.setdefault(q, p)
            if not reached:
                break
            trail.append(reached)
        return trail

    def match(self, words: Sequence[str]) -> Match | None:
        """One alignment of `words` to the patterns, or None if they do not fit."""
        trail = self._run(words)
        ends = [p for p in trail[-1] if p in self._final] if len(trail) > len(words) else []
        if not ends:
            return None
        if not words:
            return Match((), self.nullable_patterns[0])
        path = [min(ends)]
        for reached in reversed(trail[2:]):
            path.append(reached[path[-1]])
        return Match(tuple(self.positions[p].word for p in reversed(path)), self.positions[path[0]].pattern)

    def explain(self, words: Sequence[str]) -> Mismatch | None:
        """Where `words` stop fitting the patterns, or None if they fit."""
        trail = self._run(words)
        index, current = len(trail) - 1, trail[-1]
        can_end = any(p in self._final for p in current)
        if index == len(words) and can_end:
            return None
        targets = sorted(q for p in current for qs in self._next[p].values() for q in qs)
        expected = tuple(dict.fromkeys(self.positions[q].name for q in targets))
        unknown = index < len(words) and words[index] not in self.words
        return Mismatch(tuple(words), index, expected, can_end, unknown)


def compile_patterns(patterns: Sequence[ir.Pattern]) -> Automaton:
    """The automaton of the union of `patterns`; raises `PatternTooLarge` past `MAX_SIZE` or `MAX_FOLLOWS`."""
    builder = _Builder()
    start: set[int] = set()
    final: set[int] = set()
    nullable: list[int] = []
    for index, pattern in enumerate(patterns):
        builder.pattern, builder.size = index, 1
        frag = _fold(pattern, builder.word, builder.combine, builder.children)
        start.update(frag.first)
        final.update(frag.last)
        if frag.nullable:
            nullable.append(index)
    builder.follow.append(start)
    return Automaton(builder, final | ({len(builder.positions)} if nullable else set()), nullable, patterns)


def sequences(automaton: Automaton, limit: int) -> list[list[list[int]]] | None:
    """Every word sequence the automaton accepts, shortest first, if there are at most `limit`
    (and finitely many); each as, for each of its steps, the positions that can stand there
    (several when patterns spell the same word differently). None past `limit`."""
    found: list[list[list[int]]] = []
    stack: list[list[list[int]]] = [[[automaton.start]]]
    while stack:
        path = stack.pop()
        if len(path) > len(automaton.positions) + 1:  # a position came twice: a loop, unboundedly many
            return None
        current = path[-1]
        if any(p in automaton.accepting for p in current):
            found.append(path[1:])
            if len(found) > limit:
                return None
        table = [automaton.transitions[p] for p in current]
        names = dict.fromkeys(name for row in table for name in row)
        for name in reversed(names):  # popped in position order
            stack.append([*path, sorted({q for row in table for q in row.get(name, ())})])
    return sorted(found, key=len)


def only_sequence(automaton: Automaton) -> list[list[int]] | None:
    """If the automaton accepts exactly one word sequence: for each of its steps, the positions that
    can stand there (several when patterns spell the same word differently); else None."""
    found = sequences(automaton, 1)
    return found[0] if found else None


# ----------------------------------------------------------------------------- reading patterns

_Bounds = tuple[int, int | None] | None  # None: no sequence fits


def _union_bounds(parts: Iterable[_Bounds]) -> _Bounds:
    options = [part for part in parts if part is not None]
    if not options:
        return None
    highs = [high for _, high in options]
    return min(low for low, _ in options), None if None in highs else max(highs)


def _bounds(node: ir.Pattern, parts: list[_Bounds]) -> _Bounds:
    if isinstance(node, ir.Choice):
        return _union_bounds(parts)
    if isinstance(node, ir.Concat):
        if None in parts:
            return None
        highs = [part[1] for part in parts]
        return sum(part[0] for part in parts), None if None in highs else sum(highs)
    assert isinstance(node, ir.Repeat)
    body = parts[0]
    if not _valid(node) or body is None:
        return (0, 0) if _valid(node) and node.low == 0 else None
    low, high = body
    most = 0 if 0 in (node.high, high) else None if node.high is None or high is None else node.high * high
    return node.low * low, most


def length_bounds(patterns: Sequence[ir.Pattern]) -> tuple[int, int | None]:
    """The fewest and most steps of a sequence fitting the union (most None: unbounded; (0, 0) if none fits)."""
    return _union_bounds(_fold(p, lambda _: (1, 1), _bounds) for p in patterns) or (0, 0)


def is_empty_only(patterns: Sequence[ir.Pattern]) -> bool:
    """Whether the union matches only the empty sequence, or nothing."""
    return length_bounds(patterns)[1] == 0


def _has_sequence(patterns: Sequence[ir.Pattern], ok: Callable[[str], bool]) -> bool:
    def combine(node: ir.Pattern, parts: list[bool]) -> bool:
        if isinstance(node, ir.Concat):
            return all(parts)
        if isinstance(node, ir.Choice):
            return any(parts)
        assert isinstance(node, ir.Repeat)
        return _valid(node) and (node.low == 0 or parts[0])

    return any(_fold(p, lambda word: ok(word.call.name), combine) for p in patterns)


def can_avoid(patterns: Sequence[ir.Pattern], forbidden: set[str]) -> bool:
    """Whether some sequence fitting the union uses no word in `forbidden`."""
    return _has_sequence(patterns, lambda name: name not in forbidden)


def uses_only(patterns: Sequence[ir.Pattern], allowed: set[str]) -> bool:
    """Whether some sequence fitting the union uses only words in `allowed`."""
    return _has_sequence(patterns, lambda name: name in allowed)


_Variants = list[tuple[str, ...]]  # [shortest, longest if bounded, others...]; [] when none fits


def _distinct(seqs: Iterable[tuple[str, ...]], limit: int) -> _Variants:
    return list(dict.fromkeys(seqs))[:limit]


def _longest(variants: _Variants) -> tuple[str, ...]:
    return variants[min(1, len(variants) - 1)]


def _variants(node: ir.Pattern, parts: list[_Variants], limit: int) -> _Variants:
    if isinstance(node, ir.Concat):
        if not all(parts):
            return []
        width = max((len(part) for part in parts), default=1)
        pick = [[part[j] if j < len(part) else part[0] for part in parts] for j in range(width)]
        return _distinct((tuple(w for seq in seqs for w in seq) for seqs in pick), limit)
    if isinstance(node, ir.Choice):
        options = [part for part in parts if part]
        if not options:
            return []
        shortest = min((part[0] for part in options), key=len)
        longest = max((_longest(part) for part in options), key=len)
        rest = (part[j] for j in range(limit) for part in options if j < len(part))
        return _distinct([shortest, longest, *rest], limit)
    assert isinstance(node, ir.Repeat)
    body, low, high = parts[0], node.low, node.high
    if not _valid(node) or not body:
        return [()] if _valid(node) and low == 0 else []
    short = body[0]
    if high is None:
        head = [short * low, short * (low + 1)] + ([short * 2] if low == 0 else [])
        copies = max(low, 1)
    else:
        head = [short * low, _longest(body) * high, short * ((low + high) // 2)]
        copies = min(max(low, 1), high)
    cover = [seq + short * (copies - 1) for seq in body] if copies else []
    return _distinct([*head, *cover], limit)


def examples(pattern: ir.Pattern, limit: int = 8) -> list[list[str]]:
    """Up to `limit` distinct word lists fitting `pattern`, for prompts: always the shortest, the
    longest when bounded, then covering each choice and each optional part while `limit` allows.
    Raises `PatternTooLarge` (with `index` 0) where `compile_patterns` would."""
    if limit < 1:
        return []
    _fold(pattern, lambda _: None, lambda _node, _parts: None, _Builder().children)  # PatternTooLarge?
    found = _fold(pattern, lambda word: [(word.call.name,)], lambda node, parts: _variants(node, parts, limit))
    return [list(seq) for seq in found]
