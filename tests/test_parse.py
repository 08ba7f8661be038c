"""The parser: every construct lands in the IR it should, with spans; errors are located."""

from __future__ import annotations

import pytest

from thinknet_dsl.model import ir
from thinknet_dsl.syntax.parse import parse_text


def parse_ok(source: str) -> list[ir.Declaration]:
    result = parse_text(source, "t.tnet")
    assert result.diagnostics == []
    return list(result.module.declarations)


def only(source: str) -> ir.Declaration:
    (declaration,) = parse_ok(source)
    return declaration


def test_domain_import_and_doc_comments() -> None:
    domain, imported = parse_ok(
        '/// The house.\n/// Second line.\ndomain kitchen "Cook things."\nimport "lib/common.tnet"'
    )
    assert domain == ir.Domain(
        name="kitchen", description="Cook things.", doc="The house. Second line.", span=domain.span
    )
    assert imported.path == "lib/common.tnet"
    assert (domain.span.line, domain.span.column) == (3, 8)


def test_wrapped_text_is_folded_like_markdown() -> None:
    source = '''
/// First paragraph
/// wraps here.
///
/// - a list item
/// - another one
///     indented stays
domain d """
    The guide
    wraps too.

    1. step one
    2) step two
"""
'''
    domain = only(source)
    assert domain.doc == "First paragraph wraps here.\n\n- a list item\n- another one\n    indented stays"
    assert domain.description == "The guide wraps too.\n\n1. step one\n2) step two"
    assert only('domain d "one\\ntwo"').description == "one\ntwo"  # escapes in one-line strings stay


def test_four_slashes_are_a_plain_comment() -> None:
    declaration = only("//// not a doc\ntype part")
    assert declaration.doc == ""


def test_types_share_a_parent_and_description() -> None:
    screw, bolt = parse_ok('type screw, bolt : fastener "small parts"')
    assert (screw.name, bolt.name) == ("screw", "bolt")
    assert screw.parent.name == bolt.parent.name == "fastener"
    assert screw.doc == "small parts"
    assert bolt.span.column == 13


def test_predicate_with_typed_params_and_nullary() -> None:
    attached, empty = parse_ok("predicate attached(p: part, to: part)\npredicate hand_empty")
    assert [(p.name, p.type.name) for p in attached.params] == [("p", "part"), ("to", "part")]
    assert empty.params == ()


def test_action_statements() -> None:
    action = only(
        """
        /// Take one part.
        action PickPart(p: part "the part", n: int = 2 "how many", tags: list[text] = ["a", "b"]) {
          "With the gripper."
          requires hand_empty, located(p)
          requires not broken(p)
          effect   holding(p), not hand_empty
          skill    arm.pick(p, speed = 0.5)
        }
        """
    )
    assert action.doc == "Take one part.\nWith the gripper."
    assert [str(a) for a in action.requires] == ["hand_empty", "located(p)", "not broken(p)"]
    assert [str(a) for a in action.effect] == ["holding(p)", "not hand_empty"]
    n, tags = action.params[1], action.params[2]
    assert (n.type.name, n.default, n.description) == ("int", 2, "how many")
    assert (str(tags.type), tags.default) == ("list[text]", ["a", "b"])
    assert action.skill.name == "arm.pick"
    assert action.skill.args[1] == ir.Arg(
        name="speed",
        value=ir.ConstValue(value=0.5, span=action.skill.args[1].value.span),
        span=action.skill.args[1].span,
    )


def test_an_action_may_leave_out_requires_and_effect() -> None:
    assert only("action Wave { effect waved }").requires == ()
    assert only("action Look { requires lit }").effect == ()
    nothing = only("action Report {}")
    assert (nothing.requires, nothing.effect, nothing.params) == ((), (), ())


def test_task_statements() -> None:
    task = only(
        """
        task PlanAssembly(guide: text "the guide") {
          "Split the guide."
          subtasks PlanAssembly, AssembleParts "assemble exactly one part"
          sequence AssembleParts{1,6}
          sequence PlanAssembly{2,4}
          until    "only single steps remain"
          rule     "one part per command"
          rule     "positions are explicit"
          clarify  guide "restate counts"
        }
        """
    )
    assert [(s.name, s.description) for s in task.subtasks] == [
        ("PlanAssembly", None),
        ("AssembleParts", "assemble exactly one part"),
    ]
    assert len(task.sequences) == 2
    first = task.sequences[0]
    assert isinstance(first, ir.Repeat) and (first.low, first.high) == (1, 6)
    assert first.body.call.name == "AssembleParts"
    assert task.until == "only single steps remain"
    assert task.rules == ("one part per command", "positions are explicit")
    assert task.clarify[0].param == "guide" and task.clarify[0].text == "restate counts"


@pytest.mark.parametrize(
    ("pattern", "low", "high"),
    [("A?", 0, 1), ("A*", 0, None), ("A+", 1, None), ("A{3}", 3, 3), ("A{2,5}", 2, 5), ("A{2,}", 2, None)],
)
def test_quantifiers(pattern: str, low: int, high: int | None) -> None:
    (repeat,) = only(f"task T {{ sequence {pattern} }}").sequences
    assert (repeat.low, repeat.high) == (low, high)


def test_pattern_precedence_and_groups() -> None:
    (pattern,) = only("task T { sequence A B | (C | D)* E }").sequences
    assert isinstance(pattern, ir.Choice)
    left, right = pattern.options
    assert [w.call.name for w in left.items] == ["A", "B"]
    star, last = right.items
    assert isinstance(star, ir.Repeat) and isinstance(star.body, ir.Choice)
    assert last.call.name == "E"


def test_word_with_arguments_versus_word_then_group() -> None:
    (with_args,) = only("task T { sequence A(x, y = _) }").sequences
    assert [(a.name, a.value.name) for a in with_args.call.args] == [(None, "x"), ("y", "_")]
    (then_group,) = only("task T { sequence A (B | C) }").sequences
    assert isinstance(then_group, ir.Concat) and then_group.items[0].call.args == ()


def test_call_span_covers_name_only_at_start() -> None:
    (word,) = only("task T {\n  sequence PickPart(p)\n}").sequences
    assert (word.span.line, word.span.column) == (2, 12)
    assert word.call.name == "PickPart"


def test_entities() -> None:
    manager, planner, robot = parse_ok(
        """
        manager LOAD, Other { model "gpt-4o" template "manager.j2" }
        planner assembly { tasks PlanAssembly, AssembleParts model "local" }
        robot arm { "A six-axis arm." can PickPart, PlacePart limit payload 0.5 limit reach 1 }
        """
    )
    assert [t.name for t in manager.tasks] == ["LOAD", "Other"]
    assert (manager.model, manager.template) == ("gpt-4o", "manager.j2")
    assert [t.name for t in planner.tasks] == ["PlanAssembly", "AssembleParts"]
    assert robot.limits == {"payload": 0.5, "reach": 1.0}
    assert robot.doc == "A six-axis arm."


def test_manager_without_body() -> None:
    manager = only("manager LOAD")
    assert manager.model is None and [t.name for t in manager.tasks] == ["LOAD"]


def test_problem() -> None:
    problem = only(
        '''
        problem lamp {
          describe """
            Make a lamp.
              Indented line.
          """
          objects {
            shade: part "half ball" aka "half ping-pong ball", "ball" { mass = 0.01, shape = "sphere" };
            cap, base: part
            screw: part[4]
          }
          init { hand_empty, at(screw[2], table) }
          goal { attached(shade, cap) }
          task LOAD(object = "a lamp", count = 3)
        }
        '''
    )
    assert problem.description == "Make a lamp.\n  Indented line."
    shade, cap, base, screw = problem.objects
    assert shade.aliases == ("half ping-pong ball", "ball")
    assert shade.properties == {"mass": 0.01, "shape": "sphere"}
    assert (cap.name, base.name, base.type.name) == ("cap", "base", "part")
    assert screw.count == 4
    assert list(problem.instances())[-4:] == ["screw_1", "screw_2", "screw_3", "screw_4"]
    assert problem.init[1].args[0].name == "screw_2"
    assert problem.tasks[0].name == "LOAD"
    assert [(a.name, a.value.value) for a in problem.tasks[0].args] == [("object", "a lamp"), ("count", 3)]


def test_example_and_test() -> None:
    example, test = parse_ok(
        """
        example split for PlanAssembly {
          "Long guides split in two."
          input  { guide = "step 1 ... step 8", n = 2 }
          output { PlanAssembly(guide = "steps 1-4") PlanAssembly("steps 5-8") }
        }
        test solvable_lamp {
          problem lamp
          replay "runs/lamp.json"
          assert solvable
          assert goal reached
          check plan contains PickPart(shade) PlacePart(shade, cap)
          assert plan equals { PickPart(shade) }
          assert steps <= 40
          check expands PlanAssembly
        }
        """
    )
    assert example.task.name == "PlanAssembly" and example.input == {"guide": "step 1 ... step 8", "n": 2}
    assert [c.name for c in example.output] == ["PlanAssembly", "PlanAssembly"]
    assert test.problem.name == "lamp" and test.replay == "runs/lamp.json"
    kinds = [(e.severity, e.what) for e in test.expectations]
    assert kinds == [
        ("assert", "solvable"),
        ("assert", "goal"),
        ("check", "contains"),
        ("assert", "equals"),
        ("assert", "steps"),
        ("check", "expands"),
    ]
    assert (test.expectations[4].compare, test.expectations[4].count) == ("<=", 40)
    assert len(test.expectations[2].calls) == 2


def test_string_escapes_and_unicode() -> None:
    domain = only(r'domain d "tab\there \"quoted\" \u00e9 中文 back\\slash"')
    assert domain.description == 'tab\there "quoted" é 中文 back\\slash'


def test_unknown_escape_is_a_warning_not_a_failure() -> None:
    result = parse_text(r'domain d "odd \q"', "t.tnet")
    assert [d.code for d in result.diagnostics] == ["TN106"]
    assert result.module.declarations[0].description == "odd \\q"


# ----------------------------------------------------------------------------- errors


def codes(source: str) -> list[tuple[str, int, int]]:
    return [(d.code, d.span.line, d.span.column) for d in parse_text(source, "t.tnet").diagnostics]


def test_unexpected_token_says_what_was_expected() -> None:
    (diagnostic,) = parse_text("action A {\n  requires\n}", "t.tnet").diagnostics
    assert diagnostic.code == "TN101"
    assert (diagnostic.span.line, diagnostic.span.column) == (3, 1)
    assert "`}`" in diagnostic.message
    assert diagnostic.help == "expected `forall`, `not`, a name"


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("problem p { objects { a part } }", "expected `,`, `:`"),
        ("action A(p: part {", "expected `)`, `,`, `=`, `[`, a string"),
        ("test t { assert }", "expected `expands`, `goal`, `plan`, `solvable`, `steps`"),
    ],
)
def test_expected_lists_name_only_what_may_stand_there(source: str, expected: str) -> None:
    (diagnostic,) = parse_text(source, "t.tnet").diagnostics
    assert diagnostic.help == expected


def test_unterminated_string() -> None:
    assert codes('domain d "no end\ntype part') == [("TN103", 1, 10)]


def test_invalid_character() -> None:
    (diagnostic,) = parse_text("type part\ntype $bad", "t.tnet").diagnostics
    assert (diagnostic.code, diagnostic.span.line, diagnostic.span.column) == ("TN102", 2, 6)
    assert "`$`" in diagnostic.message


def test_end_of_file_is_located_at_the_last_line() -> None:
    (diagnostic,) = parse_text("task T {\n  sequence A\n", "t.tnet").diagnostics
    assert diagnostic.message == "unexpected end of file"
    assert diagnostic.span.line == 2


def test_recovery_reports_every_broken_declaration_and_keeps_the_rest() -> None:
    source = "type part\naction A( {\n}\ntype place\ntask T {\n  sequence ?\n}\naction B { effect x }\n"
    result = parse_text(source, "t.tnet")
    assert [(d.code, d.span.line) for d in result.diagnostics] == [("TN101", 2), ("TN101", 6)]
    names = [d.name for d in result.module.declarations]
    assert names == ["part", "place", "B"]
    assert result.broken_names == {"A", "T"}
    assert result.module.declarations[-1].span.line == 8


def test_duplicate_and_misplaced_statements() -> None:
    source = 'task T {\n  until "a"\n  until "b"\n  requires x\n  sequence A\n}'
    assert codes(source) == [("TN101", 4, 3)]
    source = 'task T {\n  until "a"\n  until "b"\n  sequence A\n}\nrobot r { model "m" }'
    assert codes(source) == [("TN104", 3, 9), ("TN105", 6, 17)]
