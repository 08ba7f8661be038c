"""Sequence patterns: matching (checked against Python's `re`), explanations, examples, bounds."""

from __future__ import annotations

import itertools
import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from thinknet_dsl.model import ir
from thinknet_dsl.model.patterns import (
    MAX_SIZE,
    PatternTooLarge,
    can_avoid,
    compile_patterns,
    examples,
    is_empty_only,
    length_bounds,
    sequences,
    uses_only,
)
from thinknet_dsl.syntax.parse import parse_text


def seqs(*sources: str) -> tuple[ir.Pattern, ...]:
    """The patterns of a task with one `sequence` statement per source."""
    lines = "\n".join(f"  sequence {source}" for source in sources)
    result = parse_text(f"task T {{\n  subtasks A, B\n{lines}\n}}\n", "t.tnet")
    assert not result.diagnostics, result.diagnostics
    return result.module.declarations[0].sequences


def word(name: str) -> ir.Word:
    return ir.Word(call=ir.Call(name=name))


def fits(sources: str | tuple[str, ...], words: str) -> bool:
    sources = (sources,) if isinstance(sources, str) else sources
    return compile_patterns(seqs(*sources)).match(words.split()) is not None


# ----------------------------------------------------------------------------- matching

MATCH_CASES = [
    ("A B C", "A B C", True),
    ("A B C", "A B", False),
    ("A B C", "A C B", False),
    ("A B C", "A B C C", False),
    ("A?", "", True),
    ("A?", "A A", False),
    ("A*", "", True),
    ("A*", "A A A A", True),
    ("A+", "", False),
    ("A+", "A A", True),
    ("A{2}", "A", False),
    ("A{2}", "A A", True),
    ("A{2}", "A A A", False),
    ("A{2,3}", "A A A", True),
    ("A{2,3}", "A A A A", False),
    ("A{2,}", "A", False),
    ("A{2,}", "A A A A A", True),
    ("A{0} B", "B", True),
    ("A{0} B", "A B", False),
    ("A{3,1}", "A", False),
    ("A{3,1}", "", False),
    ("A{3,1} | B", "B", True),
    ("A (B | C)? D", "A D", True),
    ("A (B | C)? D", "A C D", True),
    ("A (B | C)? D", "A B C D", False),
    ("(A | B C)+ D", "B C A D", True),
    ("(A | B C)+ D", "B D", False),
    ("(A B?)* C", "A A B A C", True),
    ("(A B?)* C", "B C", False),
    ("(A? B?){2}", "B A", True),
    ("(A? B?){2}", "B A B", True),
    ("(A? B?){2}", "B B B", False),
    ("(A?){2}", "A", True),
    ("(A?){2,3} B", "B", True),
    ("(A?){2,3} B", "A B", True),
    ("(A?){2,3} B", "A A A B", True),
    ("(A?){2,3} B", "A A A A B", False),
    (("A B", "C+"), "C C", True),
    (("A B", "C+"), "A B", True),
    (("A B", "C+"), "A C", False),
    (("A B", "C?"), "", True),
]


@pytest.mark.parametrize(("sources", "words", "expected"), MATCH_CASES)
def test_match_table(sources: str | tuple[str, ...], words: str, expected: bool) -> None:
    assert fits(sources, words) is expected


def test_alignment_returns_the_bound_words() -> None:
    (pattern,) = seqs("IdentifyPart(p) PickPart(p) PlacePart(p, onto=base)")
    found = compile_patterns([pattern]).match(["IdentifyPart", "PickPart", "PlacePart"])
    assert found is not None and found.pattern == 0
    assert found.words == pattern.items
    place = found.words[2].call
    assert [(a.name, a.value.name) for a in place.args] == [(None, "p"), ("onto", "base")]
    assert (found.words[1].span.line, found.words[1].span.column) == (3, 28)


def test_alignment_is_one_consistent_path() -> None:
    """`Pick` is ambiguous at step 1; only the second alternative explains step 2."""
    first, second = seqs("Pick(a) Place(a)", "Pick(b) Drop(b)")
    found = compile_patterns([first, second]).match(["Pick", "Drop"])
    assert found is not None and found.pattern == 1
    assert found.words == second.items


def test_alignment_through_repetition_keeps_the_written_word() -> None:
    (pattern,) = seqs("Step(p){2} (Done(p) | Abort(p))")
    found = compile_patterns([pattern]).match(["Step", "Step", "Abort"])
    assert found is not None
    step, choice = pattern.items[0].body, pattern.items[1]
    assert found.words == (step, step, choice.options[1])


def test_empty_sequence_matches_the_nullable_pattern() -> None:
    automaton = compile_patterns(seqs("A B", "C?"))
    found = automaton.match([])
    assert found is not None and found.words == () and found.pattern == 1
    assert compile_patterns(seqs("A B")).match([]) is None


# ----------------------------------------------------------------------------- explanations

PARTS = "IdentifyPart(p) PickPart(p) PlacePart(p)"
EXPLAIN_CASES = [
    (
        (PARTS,),
        "IdentifyPart PlacePart",
        1,
        "step 2 `PlacePart` cannot follow `IdentifyPart`; expected `PickPart`",
    ),
    (
        (PARTS,),
        "IdentifyPart",
        1,
        "the sequence ends too early after step 1 `IdentifyPart`; expected `PickPart` next",
    ),
    ((PARTS,), "", 0, "the sequence is empty; expected `IdentifyPart`"),
    (
        (PARTS,),
        "PickPart",
        0,
        "step 1 `PickPart` cannot start the sequence; expected `IdentifyPart`",
    ),
    (("A B? C",), "A D", 1, "step 2 `D` cannot follow `A`; expected `B` or `C` (`D` appears in no sequence)"),
    (("A B? | C",), "A C", 1, "step 2 `C` cannot follow `A`; expected `B` or the end of the sequence"),
    (("A B",), "A B B", 2, "step 3 `B` cannot follow `B`; the sequence must end after step 2"),
    (("A B", "A C D", "E"), "A D", 1, "step 2 `D` cannot follow `A`; expected `B` or `C`"),
    (("A (B | C | D)",), "A A", 1, "step 2 `A` cannot follow `A`; expected `B`, `C` or `D`"),
    (("A{2,3}",), "A A A A", 3, "step 4 `A` cannot follow `A`; the sequence must end after step 3"),
    (("A{0}",), "A", 0, "step 1 `A` cannot start the sequence; the sequence must be empty"),
    (("A{3,1}",), "A", 0, "no sequence fits these patterns: they match nothing"),
]


@pytest.mark.parametrize(("sources", "words", "index", "message"), EXPLAIN_CASES)
def test_explain_table(sources: tuple[str, ...], words: str, index: int, message: str) -> None:
    mismatch = compile_patterns(seqs(*sources)).explain(words.split())
    assert mismatch is not None
    assert mismatch.index == index
    assert str(mismatch) == message


def test_explain_fields() -> None:
    mismatch = compile_patterns(seqs("A (B | C)?", "A D")).explain(("A", "E", "B"))
    assert mismatch is not None
    assert (mismatch.index, mismatch.expected, mismatch.can_end, mismatch.unknown) == (1, ("B", "C", "D"), True, True)


def test_explain_is_none_when_the_sequence_fits() -> None:
    assert compile_patterns(seqs("A B*")).explain(["A", "B", "B"]) is None


# ----------------------------------------------------------------------------- relations

RELATION_CASES = [
    (("A B? C",), {"A"}, {"C"}, {("A", "B"), ("B", "C"), ("A", "C")}, False),
    (("(A B)+",), {"A"}, {"B"}, {("A", "B"), ("B", "A")}, False),
    (("A* B",), {"A", "B"}, {"B"}, {("A", "A"), ("A", "B")}, False),
    (("A?",), {"A"}, {"A"}, set(), True),
    (("A B", "C"), {"A", "C"}, {"B", "C"}, {("A", "B")}, False),
    (("A{3,1} B | C",), {"C"}, {"C"}, set(), False),
]


@pytest.mark.parametrize(("sources", "first", "last", "follows", "nullable"), RELATION_CASES)
def test_relations(sources: tuple[str, ...], first: set, last: set, follows: set, nullable: bool) -> None:
    automaton = compile_patterns(seqs(*sources))
    assert (automaton.first, automaton.last, automaton.follows) == (first, last, follows)
    assert automaton.nullable is nullable


def test_words_are_every_name_written() -> None:
    assert compile_patterns(seqs("A{3,1} B | C", "D{0}")).words == {"A", "B", "C", "D"}


# ----------------------------------------------------------------------------- reading patterns

BOUNDS_CASES = [
    (("A B C",), (3, 3)),
    (("A?",), (0, 1)),
    (("A*",), (0, None)),
    (("A+ B",), (2, None)),
    (("A{2,5}",), (2, 5)),
    (("(A B){2,3} | C",), (1, 6)),
    (("(A{0})*",), (0, 0)),
    (("(A? B){2,}",), (2, None)),
    (("A{3,1}",), (0, 0)),
    (("A{3,1} | B C",), (2, 2)),
    (("A B", "C{4}"), (2, 4)),
    (("A", "B*"), (0, None)),
]


@pytest.mark.parametrize(("sources", "bounds"), BOUNDS_CASES)
def test_length_bounds(sources: tuple[str, ...], bounds: tuple[int, int | None]) -> None:
    assert length_bounds(seqs(*sources)) == bounds


def test_can_avoid_recursion() -> None:
    assert not can_avoid(seqs("PlanAssembly{2,4}"), {"PlanAssembly"})
    assert can_avoid(seqs("AssembleParts{1,6}", "PlanAssembly{2,4}"), {"PlanAssembly"})
    assert can_avoid(seqs("A PlanAssembly*"), {"PlanAssembly"})
    assert not can_avoid(seqs("A (PlanAssembly | B PlanAssembly)"), {"PlanAssembly"})


def test_uses_only() -> None:
    assert uses_only(seqs("A (B | C)"), {"A", "C"})
    assert not uses_only(seqs("A (B | C)"), {"A"})
    assert uses_only(seqs("A B*"), {"A"})
    assert not uses_only(seqs("A{3,1}"), {"A"})
    assert uses_only(seqs("A{0}"), set())


@pytest.mark.parametrize(
    ("sources", "expected"),
    [(("A{0}",), True), (("A{3,1}",), True), (("(A{0})*",), True), (("A?",), False), (("A{0}", "B"), False)],
)
def test_is_empty_only(sources: tuple[str, ...], expected: bool) -> None:
    assert is_empty_only(seqs(*sources)) is expected


# ----------------------------------------------------------------------------- examples


def lists(text: str) -> list[list[str]]:
    """`"A B | C"` -> `[["A", "B"], ["C"]]`; `"-"` is the empty list."""
    return [[] if item.strip() == "-" else item.split() for item in text.split("|")]


EXAMPLE_CASES = [
    ("A{6}", "A A A A A A"),
    ("A B C", "A B C"),
    ("A*", "- | A | A A"),
    ("A+", "A | A A"),
    ("A{2,}", "A A | A A A"),
    ("X{1,6}", "X | X X X X X X | X X X"),
    ("A{1,3} (B | C)?", "A | A A A C | A A B"),
    ("A (B | C | D) E?", "A B | A C E | A D"),
]


@pytest.mark.parametrize(("source", "expected"), EXAMPLE_CASES)
def test_examples_table(source: str, expected: str) -> None:
    assert examples(seqs(source)[0]) == lists(expected)


def test_examples_cover_choices_and_optionals() -> None:
    found = examples(seqs("A (B | C | D | E) F?")[0])
    assert {seq[1] for seq in found} == {"B", "C", "D", "E"}
    assert {seq[-1] == "F" for seq in found} == {True, False}
    assert sorted(examples(seqs("(A | B)? C")[0])) == sorted(lists("C | A C | B C"))


def test_examples_limit() -> None:
    assert examples(seqs("A | B | C | D")[0], limit=2) == [["A"], ["B"]]
    assert examples(seqs("A | B")[0], limit=0) == []


def test_examples_are_from_one_pattern() -> None:
    assert examples(seqs("A B", "C")[1]) == [["C"]]


# ----------------------------------------------------------------------------- limits


def test_too_large_repetition() -> None:
    with pytest.raises(PatternTooLarge) as raised:
        compile_patterns(seqs("A", "A{1,100000}"))
    assert raised.value.index == 1
    with pytest.raises(PatternTooLarge):
        examples(seqs("A{1,100000}")[0])
    with pytest.raises(PatternTooLarge):
        compile_patterns(seqs("((A{100}){100}){100}"))
    with pytest.raises(PatternTooLarge):
        compile_patterns(seqs("(A{0}){1,1000000000}"))


def test_too_many_follow_pairs() -> None:
    optional = ir.Repeat(body=word("A"), low=0, high=1)
    with pytest.raises(PatternTooLarge, match="follow pairs"):
        compile_patterns([ir.Concat(items=(optional,) * 1500)])


def test_bounds_of_a_huge_pattern_need_no_expansion() -> None:
    assert length_bounds(seqs("A{1,100000}")) == (1, 100000)


def nest(depth: int, wrap) -> ir.Pattern:
    pattern: ir.Pattern = word("A")
    for _ in range(depth):
        pattern = wrap(pattern)
    return pattern


@pytest.mark.parametrize(
    "wrap",
    [
        lambda p: ir.Concat(items=(p,)),
        lambda p: ir.Choice(options=(p,)),
        lambda p: ir.Repeat(body=p, low=0, high=1),
    ],
)
def test_deep_nesting_is_walked_without_recursion(wrap) -> None:
    deep = nest(5000, wrap)
    automaton = compile_patterns([deep])
    assert automaton.match(["A"]) is not None
    assert automaton.explain(["A", "A"]) is not None
    assert length_bounds([deep])[1] == 1
    assert examples(deep)[-1] == ["A"]
    assert uses_only([deep], {"A"}) and automaton.words == {"A"}
    with pytest.raises(PatternTooLarge):
        compile_patterns([nest(MAX_SIZE + 1, wrap)])


# ----------------------------------------------------------------------------- properties

ALPHABET = "ABC"


def _extend(children: st.SearchStrategy[ir.Pattern]) -> st.SearchStrategy[ir.Pattern]:
    items = st.lists(children, min_size=0, max_size=3).map(tuple)
    bounds = st.tuples(st.integers(0, 2), st.none() | st.integers(0, 3))
    return st.one_of(
        items.map(lambda xs: ir.Concat(items=xs)),
        items.map(lambda xs: ir.Choice(options=xs)),
        st.tuples(children, bounds).map(lambda x: ir.Repeat(body=x[0], low=x[1][0], high=x[1][1])),
    )


patterns = st.recursive(st.sampled_from(ALPHABET).map(word), _extend, max_leaves=8)


def regex(pattern: ir.Pattern) -> str:
    """The pattern as a Python regular expression over one-letter words: the independent oracle."""
    if isinstance(pattern, ir.Word):
        return pattern.call.name
    if isinstance(pattern, ir.Concat):
        return "(?:" + "".join(regex(item) for item in pattern.items) + ")"
    if isinstance(pattern, ir.Choice):
        return "(?:" + "|".join(regex(o) for o in pattern.options) + ")" if pattern.options else "(?!)"
    if pattern.high is not None and pattern.high < pattern.low:
        return "(?!)"
    return f"(?:{regex(pattern.body)}){{{pattern.low},{'' if pattern.high is None else pattern.high}}}"


UP_TO = 6
ALL_WORDS = ["".join(w) for n in range(UP_TO + 1) for w in itertools.product(ALPHABET, repeat=n)]


def language(pattern: ir.Pattern) -> list[str]:
    """Every sequence of at most `UP_TO` words that fits, according to `re`."""
    compiled = re.compile(regex(pattern))
    return [w for w in ALL_WORDS if compiled.fullmatch(w)]


@settings(max_examples=300, deadline=None)
@given(patterns, st.lists(st.sampled_from(ALPHABET), max_size=8))
def test_match_agrees_with_re(pattern: ir.Pattern, words: list[str]) -> None:
    automaton = compile_patterns([pattern])
    found = automaton.match(words)
    assert (found is not None) == bool(re.fullmatch(regex(pattern), "".join(words)))
    mismatch = automaton.explain(words)
    assert (mismatch is None) == (found is not None)
    if found is not None:
        assert [w.call.name for w in found.words] == words
        return
    assert 0 <= mismatch.index <= len(words)
    for allowed in mismatch.expected:  # each expected word does fit at the failing step
        extended = automaton.explain([*words[: mismatch.index], allowed])
        assert extended is None or extended.index > mismatch.index
    if mismatch.index < len(words):
        assert automaton.explain(words[: mismatch.index + 1]).index == mismatch.index
        assert words[mismatch.index] not in mismatch.expected


@settings(max_examples=200, deadline=None)
@given(patterns)
def test_examples_fit_their_pattern(pattern: ir.Pattern) -> None:
    found = examples(pattern)
    automaton = compile_patterns([pattern])
    oracle = re.compile(regex(pattern))
    assert len(found) <= 8 and len({tuple(seq) for seq in found}) == len(found)
    for seq in found:
        assert automaton.match(seq) is not None and oracle.fullmatch("".join(seq))
    low, high = length_bounds([pattern])
    if found:
        assert min(map(len, found)) == low
        if high is not None:
            assert max(map(len, found)) == high
    else:  # nothing fits at all
        assert not language(pattern) and (low, high) == (0, 0)


@settings(max_examples=200, deadline=None)
@given(patterns)
def test_reading_agrees_with_the_language(pattern: ir.Pattern) -> None:
    """Checked against every fitting sequence of at most `UP_TO` words; exact when that is all of them."""
    fitting = language(pattern)
    automaton = compile_patterns([pattern])
    assert [w for w in ALL_WORDS if automaton.match(w)] == fitting
    first = {w[0] for w in fitting if w}
    last = {w[-1] for w in fitting if w}
    follows = {(a, b) for w in fitting for a, b in itertools.pairwise(w)}
    assert first <= automaton.first and last <= automaton.last and follows <= automaton.follows
    assert automaton.nullable == ("" in fitting)
    low, high = length_bounds([pattern])
    if fitting:
        assert low == min(map(len, fitting))
    for allowed in ({"A"}, {"A", "B"}):
        if any(set(w) <= allowed for w in fitting):
            assert uses_only([pattern], allowed) and can_avoid([pattern], set(ALPHABET) - allowed)
    if high is not None and high <= UP_TO:  # every fitting sequence is in `fitting`
        assert (automaton.first, automaton.last, automaton.follows) == (first, last, follows)
        assert high == (max(map(len, fitting)) if fitting else 0)
        assert is_empty_only([pattern]) == all(w == "" for w in fitting)
        for allowed in ({"A"}, {"A", "B"}):
            assert uses_only([pattern], allowed) == any(set(w) <= allowed for w in fitting)


# ----------------------------------------------------------------------------- every sequence


def spelt(sources: tuple[str, ...], limit: int) -> list[list[str]] | None:
    automaton = compile_patterns(seqs(*sources))
    found = sequences(automaton, limit)
    return None if found is None else [[automaton.positions[step[0]].name for step in seq] for seq in found]


def test_sequences_lists_every_fitting_sequence_shortest_first() -> None:
    assert spelt(("A{1,2} B?", "B A"), 8) == [["A"], ["A", "A"], ["A", "B"], ["B", "A"], ["A", "A", "B"]]
    assert spelt(("A?",), 8) == [[], ["A"]]
    assert spelt(("A B", "A B"), 1) == [["A", "B"]]  # one sequence, spelt twice


def test_sequences_gives_up_past_its_limit_and_on_unboundedly_many() -> None:
    assert spelt(("A{1,2} B?", "B A"), 4) is None
    assert spelt(("A+",), 100) is None and spelt(("B A*",), 100) is None
    assert spelt(("A{0}",), 8) == [[]]
