"""The canonical printer: round trips, idempotence, strings, pattern precedence."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from thinknet_dsl.model import ir
from thinknet_dsl.model.compare import strip_spans
from thinknet_dsl.syntax.format import format_module, format_pattern
from thinknet_dsl.syntax.parse import parse_text

EXAMPLES = sorted((Path(__file__).resolve().parent.parent / "examples").glob("*.tnet"))

EVERYTHING = '''
/// Assembly of small kits.
/// Second doc line.
domain assembly "Assemble kits with one arm."

import "shared/common.tnet"
import "other.tnet"

/// Anything the arm can hold.
type part
type screw, bolt : part "a fastener"
type location

predicate hand_empty
predicate holding(p: part)
/// One part fixed onto another.
predicate attached(p: part, to: part "the base")

/// Take one part.
action PickPart(part: part "the single part to take", speed: float = 0.25, tries: int = -3) {
  "Use the gripper."
  requires hand_empty, not holding(part)
  effect holding(part), not hand_empty,
  skill arm.pick(part, speed=speed, force=1.5e-3, label="grip \\"now\\"", ok=true);
}

action PlacePart(p: part, onto: part, where: list[list[text]] = [["top", "left"], []], flag: bool = false) {
  requires holding(p)
  effect attached(p, onto)
  effect hand_empty
  skill gripper.place
}

action Wait() {}

task Assemble(guide: text "the guide", parts: list[part], n: int = 4, note: text = "默认") {
  """
      Assemble the kit.
        Step by step.

      Done.
  """
  subtasks PickPart "take exactly one", PlacePart
  subtasks Assemble "", Wait
  sequence PickPart(_) PlacePart(p=_, onto=base) | Wait
  sequence (PickPart PlacePart)+ Assemble? Wait*
  sequence PickPart{4} PlacePart{2,3} Wait{1,} (PickPart | Wait){0,2}
  sequence ((PickPart)) (Wait) ((PickPart?)*)
  sequence PickPart (PlacePart Wait) | (Wait | PickPart)
  sequence PickPart(screw[2], 3, "x", 1.0, [1, 2])
  until "only single steps remain"
  rule "One part per step."
  rule """two
    line rule"""
  clarify guide "Restate counts: 四个 screws."
  clarify n "Say the number."
}

manager Assemble
manager Assemble, Wait {
  "The top level."
  model "gpt-4o"
  template "manager.j2"
}

planner assembly_planner {
  "Expands assembly words."
  tasks Assemble, PickPart
  tasks PlacePart
  model "local"
  template "planner.j2"
}

/// An arm.
robot arm {
  can PickPart, PlacePart
  limit reach 0.85
  limit payload 2
}

problem desk_lamp {
  "A lamp."
  describe "Make a small desk lamp from half a ping-pong ball ..."
  objects {
    shade: part "half ping-pong ball" aka "half ball", "dome" { color = "white", size = 3 };
    cap, base: part
    screw: screw[4] { weight = 0.5 }
    table: location aka "desk"
  }
  objects { spare: part; extra, more: part }
  init { hand_empty }
  init {}
  goal { attached(shade, base), attached(screw[1], base), not holding(cap) }
  task Assemble(guide="build it", parts=[1, 2], n=2)
}

example simple for Assemble {
  "The shortest plan."
  input { guide = "put the cap on", n = 1, ratio = 0.5, ok = true, tags = ["a", "b"] }
  output { PickPart(cap) PlacePart(cap, base) Wait }
}

example empty for Wait {}

test lamp_builds {
  "The lamp can be built."
  problem desk_lamp
  replay "runs/lamp.jsonl"
  assert solvable
  assert goal reached
  assert plan contains PickPart(cap) PlacePart
  assert plan equals { PickPart(cap) PlacePart(cap, base) }
  check plan equals {}
  check steps <= 12
  check expands Assemble
}

// a plain comment disappears
'''


def parsed(text: str, path: str = "<string>") -> ir.Module:
    result = parse_text(text, path)
    assert result.diagnostics == [], result.diagnostics
    return result.module


def assert_round_trip(module: ir.Module) -> str:
    """Format `module`, check that parsing gives it back and that formatting again changes nothing."""
    text = format_module(module)
    again = parsed(text, module.path)
    assert strip_spans(again) == strip_spans(module), text
    assert format_module(again) == text
    return text


def task_with(*sequences: ir.Pattern, doc: str = "") -> ir.Module:
    subtasks = tuple(ir.Subtask(name=name) for name in "ABC")
    task = ir.Task(name="T", doc=doc, subtasks=subtasks, sequences=sequences)
    return ir.Module(path="<string>", declarations=(task,))


def word(name: str, *args: ir.Arg) -> ir.Word:
    return ir.Word(call=ir.Call(name=name, args=args))


def test_every_construct_round_trips() -> None:
    module = parsed(EVERYTHING)
    kinds = {type(d) for d in module.declarations}
    assert kinds == {
        ir.Domain,
        ir.Import,
        ir.TypeDecl,
        ir.PredicateDecl,
        ir.Action,
        ir.Task,
        ir.Manager,
        ir.Planner,
        ir.Robot,
        ir.Problem,
        ir.Example,
        ir.Test,
    }
    assert_round_trip(module)


def test_fixture_details_survive() -> None:
    """Spot checks that the fixture exercises what it claims (a round trip alone would pass on a lossy parse)."""
    again = parsed(format_module(parsed(EVERYTHING)))
    by_name = {getattr(d, "name", None): d for d in again.declarations}
    task = by_name["Assemble"]
    assert task.doc == "Assemble the kit.\n  Step by step.\n\nDone."
    assert task.rules == ("One part per step.", "two\nline rule")
    assert [s.description for s in task.subtasks] == ["take exactly one", None, "", None]
    assert task.params[3].default == "默认"
    problem = by_name["desk_lamp"]
    assert [o.name for o in problem.objects] == ["shade", "cap", "base", "screw", "table", "spare", "extra", "more"]
    assert problem.goal[1].args[0].name == "screw_1"
    assert problem.objects[3].count == 4
    pick = by_name["PickPart"]
    assert pick.doc == "Take one part.\nUse the gripper."
    assert isinstance(pick.params[1].default, float)
    assert [a.value.value for a in pick.skill.args[2:]] == [1.5e-3, 'grip "now"', True]
    robot = by_name["arm"]
    assert robot.limits == {"reach": 0.85, "payload": 2.0}


def test_layout_of_an_action() -> None:
    source = """
    action PickPart(part: part "the single part to take") {
    "Take one part with the gripper."
         skill arm.pick(part)  requires hand_empty, identified(part) effect holding(part), not hand_empty
    }
    """
    assert format_module(parsed(source)) == (
        'action PickPart(part: part "the single part to take") {\n'
        '  "Take one part with the gripper."\n'
        "  requires hand_empty, identified(part)\n"
        "  effect   holding(part), not hand_empty\n"
        "  skill    arm.pick(part)\n"
        "}\n"
    )


def test_layout_between_declarations() -> None:
    source = "type a type b predicate p predicate q(x: a) /// doc\npredicate r action A {} action B {}"
    assert format_module(parsed(source)) == (
        "type a\ntype b\n\npredicate p\npredicate q(x: a)\n\n/// doc\npredicate r\n\naction A {}\n\naction B {}\n"
    )


def test_problem_objects_one_per_line() -> None:
    source = 'problem p { objects { a, b: part; s: screw[2] "tiny" aka "bolt" } goal { at(s[2]) } }'
    assert format_module(parsed(source)) == (
        "problem p {\n"
        "  objects {\n"
        "    a: part\n"
        "    b: part\n"
        '    s: screw[2] "tiny" aka "bolt"\n'
        "  }\n"
        "  goal    { at(s_2) }\n"
        "}\n"
    )


def test_empty_module() -> None:
    assert format_module(ir.Module(path="x")) == ""


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("(A | B) C", "(A | B) C"),
        ("(A B)*", "(A B)*"),
        ("A | B C", "A | B C"),
        ("(A?)*", "(A?)*"),
        ("A | (B C)", "A | B C"),
        ("((A)) (B)", "A B"),
        ("A (B C)", "A (B C)"),
        ("(A | B) | C", "(A | B) | C"),
        ("A{0,1} B{2,} C{0,} D{1,} E{3,3} F{1,2}", "A? B{2,} C* D+ E{3} F{1,2}"),
        ("(A(x) B(y=1))+ C", "(A(x) B(y=1))+ C"),
    ],
)
def test_pattern_precedence(source: str, expected: str) -> None:
    module = parsed(f"task T {{ sequence {source} }}")
    (pattern,) = module.declarations[0].sequences
    assert format_pattern(pattern) == expected
    assert_round_trip(module)


def test_nested_repeat_keeps_its_tree() -> None:
    pattern = ir.Repeat(body=ir.Repeat(body=word("A"), low=0, high=1), low=0, high=None)
    assert format_pattern(pattern) == "(A?)*"
    assert_round_trip(task_with(pattern))


@pytest.mark.parametrize(
    ("text", "literal"),
    [
        ('say "hi"', '"say \\"hi\\""'),
        ("back\\slash", '"back\\\\slash"'),
        ("tab\there", '"tab\\there"'),
        ("bell\x07", '"bell\\u0007"'),
        ("零件：四个齿轮", '"零件：四个齿轮"'),
        ("  padded  ", '"  padded  "'),
    ],
)
def test_one_line_strings(text: str, literal: str) -> None:
    module = ir.Module(path="<string>", declarations=(ir.Domain(name="d", description=text),))
    assert assert_round_trip(module) == f"domain d {literal}\n"


def test_multi_line_text_uses_long_strings() -> None:
    doc = '识别零件。\n  then "quote" and """triple""" and \\n literally\n\nend'
    text = assert_round_trip(task_with(word("A"), doc=doc))
    assert text.startswith('task T {\n  """\n  识别零件。\n    then "quote"')
    assert '\\"""triple\\"""' in text


@pytest.mark.parametrize("doc", [" leading\nx", "trailing\n", "a\n   \nb", "a\n\t\nb"])
def test_multi_line_text_that_dedenting_would_change(doc: str) -> None:
    text = assert_round_trip(task_with(word("A"), doc=doc))
    assert '"""' not in text or doc == "a\n\t\nb"


@pytest.mark.parametrize("doc", ["one line", "two\nlines", "", "  padded", "a\n\nb"])
def test_docs_of_bodiless_declarations(doc: str) -> None:
    module = ir.Module(
        path="<string>",
        declarations=(
            ir.Domain(name="d", doc=doc.strip()),
            ir.TypeDecl(name="t", doc=doc),
            ir.PredicateDecl(name="p", doc=doc),
        ),
    )
    text = assert_round_trip(module)
    assert ("///" in text) == (doc.strip() != "")


def test_floats_round_trip_exactly() -> None:
    values = [0.1, 1e-300, 1.7976931348623157e308, float("inf"), -0.0, 3.0, 1e16]
    params = tuple(ir.Param(name=f"x{i}", type=ir.TypeRef(name="float"), default=v) for i, v in enumerate(values))
    module = ir.Module(path="<string>", declarations=(ir.Action(name="A", params=params),))
    again = parsed(assert_round_trip(module))
    defaults = [p.default for p in again.declarations[0].params]
    assert [(type(d), repr(d)) for d in defaults] == [(float, repr(v)) for v in values]


NAMES = st.sampled_from(["A", "B", "C"])
PATTERNS = st.recursive(
    st.builds(word, NAMES),
    lambda inner: st.one_of(
        st.builds(ir.Concat, items=st.lists(inner, min_size=2, max_size=3).map(tuple)),
        st.builds(ir.Choice, options=st.lists(inner, min_size=2, max_size=3).map(tuple)),
        st.tuples(inner, st.integers(0, 3), st.one_of(st.none(), st.integers(0, 2))).map(
            lambda t: ir.Repeat(body=t[0], low=t[1], high=None if t[2] is None else t[1] + t[2])
        ),
    ),
    max_leaves=8,
)


@settings(max_examples=300, deadline=None)
@given(PATTERNS)
def test_random_patterns_round_trip(pattern: ir.Pattern) -> None:
    assert_round_trip(task_with(pattern))


TEXT = st.text(st.one_of(st.sampled_from(' \n\t"\\/u{}'), st.characters(codec="utf-8")), max_size=30)


@settings(max_examples=300, deadline=None)
@given(TEXT, TEXT)
def test_random_text_round_trips(doc: str, description: str) -> None:
    action = ir.Action(
        name="A", doc=doc, params=(ir.Param(name="x", type=ir.TypeRef(name="text"), description=description),)
    )
    task = ir.Task(name="T", rules=(doc,), until=description)
    assert_round_trip(ir.Module(path="<string>", declarations=(action, ir.TypeDecl(name="t", doc=doc), task)))


@pytest.mark.parametrize("source", ["task T { subtasks A }", "problem P { objects { a: part } }"])
def test_single_subtask_and_single_object(source: str) -> None:
    assert_round_trip(parsed(source))


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_examples_round_trip(path: Path) -> None:
    assert_round_trip(parse_text(path.read_text(encoding="utf-8"), str(path)).module)
