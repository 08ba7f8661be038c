"""The canonical printer: round trips, idempotence, strings, pattern precedence, long-line layout."""

from __future__ import annotations

import re
import unicodedata
from pathlib import Path

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from thinknet_dsl.backends.thinknet_json import read_thinknet_json
from thinknet_dsl.model import ir
from thinknet_dsl.model.compare import strip_spans
from thinknet_dsl.syntax.comments import comments
from thinknet_dsl.syntax.format import FormatError, format_module, format_pattern, format_source
from thinknet_dsl.syntax.parse import fold, parse_text
from thinknet_dsl.syntax.placement import place

REFERENCE = Path(__file__).parent.parent.parent / "shared" / "reference" / "think_net_prompt" / "planner_LOAD.json"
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
    assert task.rules == ("One part per step.", "two line rule")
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
        "/// Take one part with the gripper.\n"
        'action PickPart(part: part "the single part to take") {\n'
        "  requires hand_empty, identified(part)\n"
        "  effect   holding(part), not hand_empty\n"
        "  skill    arm.pick(part)\n"
        "}\n"
    )


def test_layout_between_declarations() -> None:
    source = "type a type b predicate p predicate q(x: a) /// doc\n/// more\npredicate r action A {} action B {}"
    assert format_module(parsed(source)) == (
        'type a\ntype b\n\npredicate p\npredicate q(x: a)\npredicate r "doc more"\n\naction A {}\n\naction B {}\n'
    )


def test_docs_of_bodied_declarations_are_wrapped_doc_comments_or_leading_strings() -> None:
    words = " ".join(["word"] * 30)  # 149 columns: two `///` lines
    source = f'task T {{ "{words}" }} robot r {{ "{words}" }} manager T {{ "short" }}'
    assert formatted(source) == (
        f"/// {' '.join(['word'] * 19)}\n/// {' '.join(['word'] * 11)}\ntask T {{}}\n\n"
        f'robot r {{\n  """\n    {words[:94]}\n    {words[95:]}\n  """\n}}\n\n'
        'manager T {\n  "short"\n}\n'
    )


def test_a_doc_that_doc_comments_cannot_carry_stays_a_string() -> None:
    module = ir.Module(path="<string>", declarations=(ir.Action(name="A", doc=" padded"),))
    assert assert_round_trip(module) == 'action A {\n  " padded"\n}\n'


def test_predicate_docs_follow_one_line_parameters_on_the_next_line() -> None:
    assert formatted('predicate on(x: item, y: item) "x lies on y" predicate free "nothing held"') == (
        'predicate on(x: item, y: item)\n  "x lies on y"\npredicate free "nothing held"\n'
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
        "  goal {\n"
        "    at(s[2])\n"
        "  }\n"
        "}\n"
    )


def test_counted_objects_keep_their_brackets_where_the_module_counts_them() -> None:
    source = "problem p { objects { s: screw[2] } init { at(s[2]), at(s_3), at(t_1) } task T(s[1]) }"
    text = formatted(source)
    assert "at(s[2]), at(s_3), at(t_1)" in text  # s_3 is beyond the count, t is not counted
    assert "task T(s[1])" in text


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
        ("(A(x) B(y=1))+ C", "(A(x) B(y = 1))+ C"),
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


def rule_module(rule: str) -> ir.Module:
    return ir.Module(path="<string>", declarations=(ir.Task(name="T", rules=(rule,)),))


def test_multi_line_text_uses_long_strings() -> None:
    rule = '识别零件。\n  then "quote" and """triple""" and \\n literally\n\nend'
    text = assert_round_trip(rule_module(rule))
    assert text.startswith('task T {\n  rule """\n    识别零件。\n      then "quote"')
    assert text.endswith('\n\n    end\n  """\n}\n')
    assert '\\"""triple\\"""' in text


def test_multi_line_doc_comments_keep_their_lines() -> None:
    doc = "识别零件。\n  then step by step\n\nend"
    assert assert_round_trip(task_with(word("A"), doc=doc)).startswith(
        "/// 识别零件。\n///   then step by step\n///\n/// end\n"
    )


@pytest.mark.parametrize("rule", [" leading\nx", "trailing\n", "a\n   \nb", "a\n\t\nb"])
def test_multi_line_text_that_dedenting_would_change(rule: str) -> None:
    text = assert_round_trip(rule_module(rule))
    assert '"""' not in text or rule == "a\n\t\nb"


def test_long_text_is_wrapped_into_a_long_string_within_the_width() -> None:
    rule = " ".join(f"word{i}" for i in range(40))  # 269 columns
    text = assert_round_trip(rule_module(rule))
    lines = text.splitlines()
    assert lines[1] == '  rule """' and lines[-2] == '  """'
    assert all(len(line) <= 100 and line.startswith("    word") for line in lines[2:-2])
    assert len(lines) == 4 + 3


def test_wrapping_never_starts_a_line_with_a_list_item() -> None:
    """A line starting `2. ` would not be joined back to the one before: the break goes elsewhere."""
    rule = "x" * 90 + " 2. y " + "z" * 90
    text = assert_round_trip(rule_module(rule))
    assert "\n    2. " not in text


@pytest.mark.parametrize("doc", ["one line", "two\nlines", "", "  padded", "a\n\nb"])
def test_docs_of_bodiless_declarations(doc: str) -> None:
    module = ir.Module(
        path="<string>",
        declarations=(
            ir.Domain(name="d", doc=fold(doc.strip())),  # a domain doc comes only from `///` lines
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
@example(doc="0\r0", description="")  # a lone CR ends a `///` line: such a doc must become a string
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


# ----------------------------------------------------------------------------- long lines

STRING = re.compile(r'"(?:[^"\\]|\\.)*"')


def columns(line: str) -> int:
    return sum(2 if unicodedata.east_asian_width(char) in {"W", "F"} else 1 for char in line)


def hanging(items: list[str], column: int, separator: str = ",") -> str:
    """`items` one a line, every line after the first indented to `column`."""
    return f"{separator}\n{' ' * column}".join(items)


def formatted(source: str) -> str:
    """`source` formatted, after checking that the layout round trips."""
    return assert_round_trip(parsed(source))


LONG_PARAMS = 'part: part "the part to fasten onto the base", tool: tool "the screwdriver to use", torque: float = 0.5'
BROKEN_PARAMS = (
    "(\n"
    '  part: part "the part to fasten onto the base",\n'
    '  tool: tool "the screwdriver to use",\n'
    "  torque: float = 0.5,\n"
    ")"
)


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        (
            f"action Fasten({LONG_PARAMS}) {{ skill arm.fasten }}",
            f"action Fasten{BROKEN_PARAMS} {{\n  skill arm.fasten()\n}}\n",
        ),
        (f"action Fasten({LONG_PARAMS}) {{}}", f"action Fasten{BROKEN_PARAMS} {{}}\n"),
        (f'task Fasten({LONG_PARAMS}) {{ rule "r" }}', f'task Fasten{BROKEN_PARAMS} {{\n  rule "r"\n}}\n'),
        (f"predicate fastened({LONG_PARAMS})", f"predicate fastened{BROKEN_PARAMS}\n"),
        (f"/// Doc.\npredicate fastened({LONG_PARAMS})", f'predicate fastened{BROKEN_PARAMS} "Doc."\n'),
        (
            f"/// Doc.\n///\n/// More.\npredicate fastened({LONG_PARAMS})",
            f"/// Doc.\n///\n/// More.\npredicate fastened{BROKEN_PARAMS}\n",
        ),
        (f'predicate fastened({LONG_PARAMS}) " padded doc"', f'predicate fastened{BROKEN_PARAMS} " padded doc"\n'),
    ],
)
def test_long_parameter_lists_are_one_a_line(source: str, expected: str) -> None:
    assert formatted(source) == expected


@pytest.mark.parametrize(
    ("description", "broken"),
    [("a" * 77, False), ("a" * 78, True), ("零" * 38 + "a", False), ("零" * 39, True)],
)
def test_parameter_lists_break_past_100_columns(description: str, broken: bool) -> None:
    """`action A(x: text "…") {}` is 23 columns besides the description; wide characters count two."""
    text = formatted(f'action A(x: text "{description}") {{}}')
    one_line = f'action A(x: text "{description}") {{}}\n'
    assert text == (f'action A(\n  x: text "{description}",\n) {{}}\n' if broken else one_line)


def test_broken_predicates_leave_their_group() -> None:
    text = formatted(f"predicate p predicate fastened({LONG_PARAMS}) predicate q")
    assert text == f"predicate p\n\npredicate fastened{BROKEN_PARAMS}\n\npredicate q\n"


def test_described_subtasks_are_one_a_line_in_a_column() -> None:
    subtasks = 'LocateParts "find and locate every part", PickParts "take out every part", ClassifyParts'
    source = f"task Assemble {{ subtasks {subtasks} }}"
    assert formatted(source) == (
        "task Assemble {\n"
        '  subtasks LocateParts    "find and locate every part",\n'
        '           PickParts      "take out every part",\n'
        "           ClassifyParts\n"
        "}\n"
    )


def test_subtask_descriptions_align_under_the_longest_name_even_when_empty() -> None:
    source = 'task T { sequence A subtasks A, LongerName, B "" clarify x "say x" }'
    assert formatted(source) == (
        "task T {\n"
        "  subtasks A,\n"
        "           LongerName,\n"
        '           B           ""\n'
        "  sequence A\n"
        '  clarify  x "say x"\n'
        "}\n"
    )


@pytest.mark.parametrize(
    ("names", "expected"),
    [
        (["A"], "  subtasks A"),
        (["A", "B"], "  subtasks A, B"),
        (["Stepping"] * 8 + ["Finishing"], "  subtasks " + ", ".join(["Stepping"] * 8 + ["Finishing"])),
        (["Stepping"] * 8 + ["Finishings"], "  subtasks " + hanging(["Stepping"] * 8 + ["Finishings"], 11)),
    ],
)
def test_subtasks_without_descriptions_break_only_past_100_columns(names: list[str], expected: str) -> None:
    """`  subtasks `, eight names of 8 characters, one of 9 and eight `, ` make exactly 100 columns."""
    assert formatted(f"task T {{ subtasks {', '.join(names)} }}") == f"task T {{\n{expected}\n}}\n"


def test_one_described_subtask_stays_on_its_line() -> None:
    assert formatted('task T { subtasks A "only one" }') == 'task T {\n  subtasks A  "only one"\n}\n'


@pytest.mark.parametrize(("last", "broken"), [("clean(base)", False), ("clean(base_plate)", True)])
def test_long_atom_lists_break_after_commas(last: str, broken: bool) -> None:
    atoms = ["holding(p)", "aligned(p, base)", "tool_ready(screwdriver)", "not fastened(p, base)", last]
    source = f"action Fasten(p: part) {{ effect fastened(p, base) requires {', '.join(atoms)} }}"
    requires = hanging(atoms, 11) if broken else ", ".join(atoms)
    assert formatted(source) == f"action Fasten(p: part) {{\n  requires {requires}\n  effect   fastened(p, base)\n}}\n"


LONG_NAMES = [
    "LocateEveryPart",
    "PickEveryPart",
    "ClassifyEveryPart",
    "PlanTheAssembly",
    "AssembleEveryPart",
    "CheckTheAssembly",
    "ReportCompletion",
]


def test_long_name_lists_break_aligned_after_the_keyword() -> None:
    names = ", ".join(LONG_NAMES)
    source = f'robot arm {{ can {names} limit reach 0.85 }} planner p {{ template "t.j2" tasks {names} }}'
    assert formatted(source) == (
        "robot arm {\n"
        f"  can   {hanging(LONG_NAMES, 8)}\n"
        "  limit reach 0.85\n"
        "}\n"
        "\n"
        "planner p {\n"
        f"  tasks    {hanging(LONG_NAMES, 11)}\n"
        '  template "t.j2"\n'
        "}\n"
    )


@pytest.mark.parametrize("last", ["the white cover on top", "the white cover on top!"])
def test_long_objects_continue_under_the_description(last: str) -> None:
    """`    shade: part ` puts the description at column 17; the continuation is exactly 100 columns wide."""
    aliases = f'"half ball", "dome", "lamp shade", "{last}"'
    source = f'problem p {{ objects {{ shade: part "half a ping-pong ball" aka {aliases} {{ color = "white" }} }} }}'
    under = " " * 16
    rest = (
        f'{under}aka {aliases} {{ color = "white" }}'
        if len(last) < 24
        else f'{under}aka {aliases}\n{under}{{ color = "white" }}'
    )
    assert (
        formatted(source) == f'problem p {{\n  objects {{\n    shade: part "half a ping-pong ball"\n{rest}\n  }}\n}}\n'
    )


def test_objects_are_in_columns() -> None:
    source = 'problem p { objects { a: part "first" long_name: tool[2] "second" aka "x" b: part } }'
    assert formatted(source) == (
        "problem p {\n"
        "  objects {\n"
        '    a:         part    "first"\n'
        '    long_name: tool[2] "second" aka "x"\n'
        "    b:         part\n"
        "  }\n"
        "}\n"
    )


@pytest.mark.parametrize(("count", "broken"), [(39, False), (40, True)])
def test_object_lines_count_wide_characters_twice(count: int, broken: bool) -> None:
    """`    s: part "…" aka "a"` is 22 columns besides the description, which takes two per character."""
    head = f'    s: part "{"零" * count}"'
    text = formatted(f'problem p {{ objects {{ {head.strip()} aka "a" }} }}')
    line = f'{head}\n{" " * 12}aka "a"' if broken else f'{head} aka "a"'
    assert text == f"problem p {{\n  objects {{\n{line}\n  }}\n}}\n"


def test_long_aliases_and_properties_break_again_on_their_own_lines() -> None:
    aliases = [f'"alias number {i}"' for i in range(8)]
    properties = [f'key{i} = "value number {i}"' for i in range(5)]
    source = f"problem p {{ objects {{ s: part aka {', '.join(aliases)} {{ {', '.join(properties)} }} }} }}"
    assert formatted(source) == (
        "problem p {\n"
        "  objects {\n"
        "    s: part\n"
        f"            aka {hanging(aliases, 16)}\n"
        f"            {{ {hanging(properties, 14)} }}\n"
        "  }\n"
        "}\n"
    )


def test_problem_states_are_filled_blocks_and_a_long_start_call_has_one_argument_a_line() -> None:
    goal = ["attached(wire, shade)", "attached(wire, bulb)", "attached(wire, cap)", "attached(weight, cap)"]
    goal += ["attached(shade, cap)", "reported"]
    args = ['object="a small desk lamp"', 'position="in front of the robot arm"', 'info="make it from the parts"']
    source = f"problem p {{ init {{ a }} goal {{ {', '.join(goal)} }} task Build({', '.join(args)}) }}"
    assert formatted(source) == (
        "problem p {\n"
        "  init {\n    a\n  }\n"
        f"  goal {{\n    {', '.join(goal[:4])},\n    {', '.join(goal[4:])}\n  }}\n"
        "  task Build(\n"
        '    object = "a small desk lamp",\n'
        '    position = "in front of the robot arm",\n'
        '    info = "make it from the parts",\n'
        "  )\n"
        "}\n"
    )


def test_examples_are_blocks_and_tests_and_skills_break_aligned_under_the_first_item() -> None:
    inputs = ['guide = "screw the four legs into the holes under the seat"', "n = 4", 'note = "felt pad last"']
    outputs = [
        'PlanAssembly(guide = "legs first")',
        'PlanAssembly(guide = "then the caps")',
        "AssembleParts(part = pad)",
    ]
    calls = ["LocateParts", "PickPart(part = bracket_1)", "PlacePart(part = bracket_1, onto = chassis)", "FinalCheck"]
    args = ["part = bracket_1", "onto = chassis", "torque = 0.5", 'label = "front-left bracket"', "slow = true"]
    source = (
        f"example e for T {{ input {{ {', '.join(inputs)} }} output {{ {' '.join(outputs)} }} }}"
        f" test t {{ check plan contains {' '.join(calls)} assert plan equals {{ {' '.join(calls)} }}"
        f" check plan equals {{}} }} action A {{ skill arm.fasten({', '.join(args)}) }}"
    )
    assert formatted(source) == (
        "example e for T {\n"
        f"  input {{\n{''.join(f'    {i},{chr(10)}' for i in inputs)}  }}\n"
        f"  output {{\n{''.join(f'    {o}{chr(10)}' for o in outputs)}  }}\n"
        "}\n\n"
        "test t {\n"
        f"  check  plan contains {hanging(calls, 23, '')}\n"
        f"  assert plan equals {{ {hanging(calls, 23, '')} }}\n"
        "  check  plan equals {}\n"
        "}\n\n"
        "action A {\n"
        f"  skill arm.fasten({hanging(args, 19)})\n"
        "}\n"
    )


def test_long_string_arguments_become_long_strings_inside_their_call() -> None:
    guide = " ".join(["Screw the leg into the hole."] * 5)  # 144 columns
    text = formatted(f'example e for T {{ output {{ Plan(guide = "{guide}") Do(a = 1, b = "{guide}") }} }}')
    assert '    Plan(guide = """\n      Screw the leg' in text
    assert '\n    """)\n    Do(\n      a = 1,\n      b = """\n        Screw' in text


def test_long_alternations_break_before_each_bar() -> None:
    source = (
        "task T { sequence LocateParts PickParts ClassifyParts PlanAssembly"
        " | LocateParts PlanAssembly FinalCheck | (ReportCompletion | FinalCheck) }"
    )
    assert formatted(source) == (
        "task T {\n"
        "  sequence LocateParts PickParts ClassifyParts PlanAssembly\n"
        "           | LocateParts PlanAssembly FinalCheck\n"
        "           | (ReportCompletion | FinalCheck)\n"
        "}\n"
    )


def test_long_patterns_without_a_top_level_bar_stay_on_one_line() -> None:
    pattern = (
        "(LocateParts PickParts | ClassifyParts) PlanAssembly LocateParts PlanAssembly FinalCheck ReportCompletion"
    )
    assert formatted(f"task T {{ sequence {pattern} }}") == f"task T {{\n  sequence {pattern}\n}}\n"


def test_reference_knowledge_base_layout() -> None:
    if not REFERENCE.exists():
        pytest.skip("the paper's knowledge base is not available")
    module, diagnostics = read_thinknet_json(REFERENCE)
    assert diagnostics == [] and module is not None
    text = assert_round_trip(module)
    assert "\ntask LOAD(\n  object: text " in text
    assert '  subtasks LocateParts       "' in text
    assert "\n           ClassifyParts,\n" in text
    for line in text.splitlines():
        unbreakable_doc = line.startswith("/// ") and " " not in line[4:]  # Chinese text has no blanks to wrap at
        assert columns(line) <= 100 or len(STRING.findall(line)) == 1 or unbreakable_doc, line


IDENTIFIERS = st.from_regex(r"[A-Z][a-z]{0,14}", fullmatch=True)
DESCRIPTIONS = st.one_of(st.none(), st.text(alphabet="ab 零", max_size=40))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(IDENTIFIERS, DESCRIPTIONS), min_size=1, max_size=12))
def test_random_lists_stay_within_100_columns(entries: list[tuple[str, str | None]]) -> None:
    """Every list breaks where it may: only a line with a string is ever wider than 100 columns."""
    names = [name for name, _ in entries]
    params = tuple(ir.Param(name=f"x{n}", type=ir.TypeRef(name="text"), description=d or "") for n, d in entries)
    atoms = tuple(ir.Atom(predicate=f"p{n}", args=(ir.ObjectValue(name=f"o{n}"),)) for n in names)
    task = ir.Task(
        name="T",
        params=params,
        subtasks=tuple(ir.Subtask(name=n, description=d) for n, d in entries),
        sequences=(ir.Choice(options=tuple(map(word, names))),) if len(names) > 1 else (),
    )
    action = ir.Action(name="A", params=params, requires=atoms, effect=atoms)
    robot = ir.Robot(name="r", can=tuple(ir.NameRef(name=n) for n in names))
    problem = ir.Problem(
        name="p",
        goal=atoms,
        tasks=(ir.Call(name="T", args=tuple(ir.Arg(name=f"x{n}", value=ir.ObjectValue(name=f"o{n}")) for n in names)),),
    )
    text = assert_round_trip(ir.Module(path="<string>", declarations=(task, action, robot, problem)))
    for line in text.splitlines():
        assert columns(line) <= 100 or '"' in line, line


# ----------------------------------------------------------------------------- source text and comments


def comment_texts(text: str) -> list[str]:
    return [c.text for c in comments(text)]


def assert_source_round_trip(source: str) -> str:
    """Format `source`: same IR, same comments, and formatting again changes nothing."""
    text = format_source(source)
    assert strip_spans(parsed(text)) == strip_spans(parsed(source)), text
    assert sorted(comment_texts(text)) == sorted(comment_texts(source)), text
    assert format_source(text) == text
    return text


def test_format_source_refuses_syntax_errors_with_located_diagnostics() -> None:
    with pytest.raises(FormatError) as raised:
        format_source("type a\ntask {\n", "kb.tnet")
    assert isinstance(raised.value, ValueError)
    (diagnostic,) = raised.value.diagnostics
    assert (diagnostic.code, diagnostic.span.file, diagnostic.span.line, diagnostic.span.column) == (
        "TN101",
        "kb.tnet",
        2,
        6,
    )
    assert "kb.tnet:2:6" in str(raised.value)


def test_format_source_refuses_statements_the_parser_drops() -> None:
    """A misplaced statement is left out of the IR: formatting would lose it."""
    with pytest.raises(FormatError, match="TN105"):
        format_source("robot r { tasks A }")


def test_comments_before_after_and_inside_declarations() -> None:
    source = """// file header

// section
type a   // the a type
type b
/// Doc of T.
task T {   // opens T
  // before the rule
  rule "r"  // after the rule
  // end of T
}
// end of file
"""
    assert assert_source_round_trip(source) == (
        "// file header\n"
        "\n"
        "// section\n"
        "type a  // the a type\n"
        "type b\n"
        "\n"
        "/// Doc of T.\n"
        "task T {  // opens T\n"
        "  // before the rule\n"
        '  rule "r"  // after the rule\n'
        "  // end of T\n"
        "}\n"
        "// end of file\n"
    )


def test_a_comment_before_a_doc_comment_stays_above_it() -> None:
    source = "type a\n\n// about T\n/// Doc of T.\ntask T {}\n"
    assert assert_source_round_trip(source) == source
    moved = "/// Doc of T.\n// between\ntask T {}\n"
    assert assert_source_round_trip(moved) == "// between\n/// Doc of T.\ntask T {}\n"


def test_blank_lines_collapse_to_one_and_stay_between_grouped_declarations() -> None:
    source = "type a\n\n\n\ntype b\ntype c\n\n\n// note\n\n\ntype d\n"
    assert assert_source_round_trip(source) == "type a\n\ntype b\ntype c\n\n// note\n\ntype d\n"


def test_blank_lines_between_statements_stay_but_not_at_the_edges_of_a_body() -> None:
    source = 'problem p {\n\n  describe "d"\n\n\n  init { a }\n\n}\n'
    assert assert_source_round_trip(source) == 'problem p {\n  describe "d"\n\n  init {\n    a\n  }\n}\n'


def test_comments_on_lines_that_are_joined_keep_their_order() -> None:
    source = "action A {\n  requires a,  // first\n    b,  // second\n    c\n}\n"
    assert assert_source_round_trip(source) == ("action A {\n  requires a, b, c  // first\n  // second\n}\n")


def test_a_comment_never_goes_inside_a_long_string() -> None:
    rule = " ".join(["word"] * 40)
    source = f'task T {{\n  clarify x  // about x\n  "{rule}"\n}}\n'
    text = assert_source_round_trip(source)
    assert '  clarify x """  // about x\n' not in text
    assert '  """  // about x\n' in text


def test_a_comment_after_a_doc_string_that_becomes_a_doc_comment_stays_out_of_it() -> None:
    source = 'action A { "the doc"  // about the doc\n  requires a }'
    assert assert_source_round_trip(source) == "/// the doc\naction A {  // about the doc\n  requires a\n}\n"
    # placed on its own: a comment that follows the doc's token never joins the `///` line
    assert place('"the doc"  // about the doc\ntype t\n', "/// the doc\ntype t\n") == (
        "// about the doc\n/// the doc\ntype t\n"
    )


def test_comment_like_text_in_strings_is_not_moved() -> None:
    source = 'type a "http://example.org"  // real\n'
    assert assert_source_round_trip(source) == source


def test_examples_keep_their_comments_in_order() -> None:
    for path in EXAMPLES:
        source = path.read_text(encoding="utf-8")
        text = assert_source_round_trip(source)
        assert comment_texts(text) == comment_texts(source), path


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_examples_are_formatted(path: Path) -> None:
    source = path.read_text(encoding="utf-8")
    assert format_source(source, str(path)) == source


def safe_line_ends(text: str) -> set[int]:
    """The lines of `text` after which a `//` comment is a comment of its own (not inside a string,
    a doc comment or another comment), found by the comment scanner."""
    probed = "\n".join(f"{line} //probe{index}" for index, line in enumerate(text.split("\n")))
    return {int(c.text[len("//probe") :]) for c in comments(probed) if c.text.startswith("//probe")}


@st.composite
def commented(draw: st.DrawFn, base: str) -> str:
    """`base` with comments put in between lines and at line ends where they stay comments."""
    safe = safe_line_ends(base)
    out: list[str] = []
    for index, line in enumerate(base.split("\n")):
        if (index == 0 or index - 1 in safe) and draw(st.integers(0, 3)) == 0:
            out.append(f"{' ' * draw(st.integers(0, 6))}// own {index}")
        if index in safe and draw(st.integers(0, 3)) == 0:
            line += f"{' ' * draw(st.integers(1, 3))}// after {index}"
        out.append(line)
    return "\n".join(out)


@settings(max_examples=30, deadline=None)
@given(st.one_of(commented(EVERYTHING), commented(format_module(parsed(EVERYTHING)))))
def test_sprinkled_comments_are_kept_once(source: str) -> None:
    assert parse_text(source).diagnostics == []
    assert_source_round_trip(source)


@settings(max_examples=6, deadline=None)
@given(st.sampled_from(EXAMPLES).flatmap(lambda path: commented(path.read_text(encoding="utf-8"))))
def test_sprinkled_comments_in_the_examples_are_kept_once(source: str) -> None:
    assert_source_round_trip(source)


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("", ""),
        ("\n\n", ""),
        ("// only a comment", "// only a comment\n"),
        ("\n\n// a\n\n\n// b\n\n", "// a\n\n// b\n"),
        ("type a\r\n// c\r\ntype b  // d\r\n", "type a\n// c\ntype b  // d\n"),
        ("\ufefftype a\t// tab\n", "type a  // tab\n"),
        ('task T {\n\t// tabbed\n\trule "x"\n}\n', 'task T {\n  // tabbed\n  rule "x"\n}\n'),
    ],
)
def test_edge_cases_of_source_text(source: str, expected: str) -> None:
    assert assert_source_round_trip(source) == expected


def test_declarations_that_split_in_two_keep_their_comments() -> None:
    source = '// kinds\ntype a, b : part "a fastener"  // both\n'
    assert assert_source_round_trip(source) == (
        '// kinds\ntype a : part "a fastener"  // both\ntype b : part "a fastener"\n'
    )
