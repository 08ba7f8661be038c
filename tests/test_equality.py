"""`a = b` and `a != b` in an action's `requires` through every stage: parse (an `Equality` node, not
an atom), check, fmt, the language server, the PDDL/HDDL export (`:equality`) read back and solved by
Fast Downward, `verify` (the STRIPS run and unified-planning's validator) and `solve` with Fast
Downward and Aries, where `!=` is what makes the plan two steps long."""

from __future__ import annotations

from pathlib import Path

import pytest
from construct import export, fast_downward, invoke, plan, where

from thinknet_dsl.backends.planning.solve import solve
from thinknet_dsl.compiler import compile_file
from thinknet_dsl.lsp.complete import complete
from thinknet_dsl.lsp.describe import describe
from thinknet_dsl.lsp.index import Symbol, SymbolIndex, index_module
from thinknet_dsl.model import ir
from thinknet_dsl.syntax.format import format_source
from thinknet_dsl.syntax.parse import parse_text
from thinknet_dsl.verify.plan import PlanFile, Step
from thinknet_dsl.verify.problem import ProblemContext
from thinknet_dsl.verify.report import verify

# A robot leaves home and comes back. Without `from != to`, `Move(bot, a, a)` alone reaches the goal.
ROUND = """\
domain moves "A robot leaves a place and comes back."

type place
type robot

constant dock: place "where robots charge"

predicate at(r: robot, p: place)
predicate visited(p: place)
predicate charged(r: robot)

manager Return

/// Drive to a different place.
action Move(
  r: robot "who drives",
  from: place "where it is",
  to: place "where it goes",
) {
  requires at(r, from), from != to
  effect   at(r, to), not at(r, from), visited(to)
}

/// Charge at the dock.
action Charge(
  r: robot "who charges",
  p: place "where it is",
) {
  requires at(r, p), p = dock
  effect   charged(r)
}

/// Leave home and come back, charging on the way if at the dock.
task Return(
  r: robot "the robot",
  home: place "where it starts",
) {
  subtasks Move, Charge
  sequence Move(r, home, _) Charge(r, _)? Move(r, _, home)
}

problem round_trip {
  objects {
    bot: robot
    a:   place
    b:   place
  }
  init {
    at(bot, a)
  }
  goal {
    visited(a)
  }
  task Return(bot, a)
}
"""
GOOD = [("Move", {"r": "bot", "from": "a", "to": "b"}), ("Move", {"r": "bot", "from": "b", "to": "a"})]
SELF = [("Move", {"r": "bot", "from": "a", "to": "a"})] * 2  # reaches the goal and fits `Return`


@pytest.fixture()
def source(tmp_path: Path) -> Path:
    path = tmp_path / "moves.tnet"
    path.write_text(ROUND, encoding="utf-8")
    return path


@pytest.fixture()
def kb(source: Path) -> ir.KnowledgeBase:
    return compile_file(source).kb


# ----------------------------------------------------------------------------- the language


def test_equalities_are_their_own_nodes_and_check_clean(source: Path, kb: ir.KnowledgeBase) -> None:
    assert invoke("check", str(source)) == (0, "All clear: 1 file(s) checked, no problems.\n")
    move, charge = kb.actions["Move"], kb.actions["Charge"]
    assert [a.predicate for a in move.requires] == ["at"]  # no fake predicate
    (different,) = move.equalities
    assert (different.left.name, different.right.name, different.negated) == ("from", "to", True)
    assert (different.span.line, different.span.column) == where(ROUND, "from != to")
    assert different.span.end_column - different.span.column == len("from != to")
    (same,) = charge.equalities
    assert (str(same), same.negated) == ("p = dock", False)


def test_fmt_keeps_equalities_and_is_a_fixed_point() -> None:
    assert format_source(ROUND) == ROUND
    loose = ROUND.replace("requires at(r, from), from != to", "requires from!=to ,at(r, from)")
    assert loose != ROUND
    assert format_source(loose) == ROUND  # atoms first, then the (in)equalities in source order
    two = ROUND.replace("from != to\n", "from != to, to != dock, r = r\n")
    (move,) = (d for d in parse_text(format_source(two)).module.declarations if getattr(d, "name", "") == "Move")
    assert [str(e) for e in move.equalities] == ["from != to", "to != dock", "r = r"]


@pytest.mark.parametrize(
    ("old", "new", "code", "marker"),
    [
        # a side that is neither a parameter nor a constant
        ("from != to\n", "from != too\n", "TN204", "too\n"),
        # two types no object has both of
        ("from != to\n", "r != to\n", "TN207", "r != to"),
        # only objects compare: a `text` parameter is the LLM's
        ('to: place "where it goes",', 'to: place "where it goes", note: text,', "TN207", "note != to"),
    ],
)
def test_misused_equalities_are_located_errors(tmp_path: Path, old: str, new: str, code: str, marker: str) -> None:
    assert old in ROUND
    changed = ROUND.replace(old, new)
    if "note" in new:
        changed = changed.replace("from != to\n", "from != to, note != to\n")
    path = tmp_path / "kb.tnet"
    path.write_text(changed, encoding="utf-8")
    errors = [(d.code, d.span.line, d.span.column) for d in compile_file(path).diagnostics if d.is_error]
    assert errors == [(code, *where(changed, marker))]


def test_a_subtype_compares_with_its_parent_and_counts_as_a_use(tmp_path: Path) -> None:
    changed = ROUND.replace("type robot\n", "type robot\ntype bay : place\n").replace(
        '  to: place "where it goes",\n', '  to: place "where it goes",\n  spare: bay "a bay that is not the goal",\n'
    )
    changed = changed.replace("from != to\n", "from != to, spare != to\n")
    path = tmp_path / "kb.tnet"
    path.write_text(changed, encoding="utf-8")
    found = [d.code for d in compile_file(path).diagnostics]
    assert "TN207" not in found and "TN308" not in found  # `spare` is used by its inequality alone
    unused = changed.replace(", spare != to\n", "\n")
    path.write_text(unused, encoding="utf-8")
    assert "TN308" in [d.code for d in compile_file(path).diagnostics]


# ----------------------------------------------------------------------------- the language server


def test_the_index_hover_and_completion_see_the_names_of_an_equality() -> None:
    module = parse_text(ROUND, "moves.tnet").module
    symbols = SymbolIndex([module], [index_module(module)])
    line, column = where(ROUND, "from != to")
    to = symbols.at("moves.tnet", line, column + len("from != "))
    assert to.symbol == Symbol("param", "to", "word Move")
    assert (line, column + len("from != ")) in [
        (o.span.line, o.span.column) for o in symbols.occurrences(to.symbol) if not o.definition
    ]
    # a constant on a side is the constant, so that renaming it renames this use too
    dock_line, dock_column = where(ROUND, "dock\n  effect")
    dock = Symbol("constant", "dock")
    assert symbols.at("moves.tnet", dock_line, dock_column).symbol == dock
    assert (dock_line, dock_column) in [(o.span.line, o.span.column) for o in symbols.occurrences(dock)]
    hover = describe(Symbol("word", "Move"), symbols.node(Symbol("word", "Move")), symbols)
    assert "  requires at(r, from), from != to\n" in hover
    # after `!=` the action's parameters and the constants are offered, not predicates
    offset = ROUND.index("from != to") + len("from != ")
    labels = {c.label for c in complete(ROUND, offset, symbols)}
    assert {"r", "from", "to", "dock"} <= labels and "at" not in labels


# ----------------------------------------------------------------------------- PDDL and HDDL


@pytest.fixture()
def exported(source: Path, tmp_path: Path) -> Path:
    return export(source, tmp_path / "planning", "round_trip")


@pytest.mark.extra("planners")
@pytest.mark.parametrize("ext", ["pddl", "hddl"])
def test_the_export_writes_equality_preconditions(exported: Path, ext: str) -> None:
    from unified_planning.io import PDDLReader

    domain = (exported / f"moves.domain.{ext}").read_text(encoding="utf-8")
    assert ":equality" in domain.split("(:requirements", 1)[1].split(")", 1)[0]
    assert "(not (= ?from ?to))" in domain and "(= ?p dock)" in domain
    read = PDDLReader().parse_problem(
        str(exported / f"moves.domain.{ext}"), str(exported / f"round_trip.problem.{ext}")
    )
    move = read.action("move")
    assert [str(p) for p in move.preconditions] in (
        ["(at(r, from) and (not (from == to)))"],
        ["at(r, from)", "(not (from == to))"],
    )
    assert read.kind.has_equalities()


@pytest.mark.extra("planners")
def test_fast_downward_solves_the_exported_files_with_two_different_moves(exported: Path, tmp_path: Path) -> None:
    steps = fast_downward(exported, "moves", "round_trip")
    assert steps == ["(move bot a b)", "(move bot b a)"]


# ----------------------------------------------------------------------------- verify and solve


@pytest.mark.extra("planners")
def test_verify_stops_at_a_step_whose_inequality_fails(kb: ir.KnowledgeBase) -> None:
    context = ProblemContext(kb, kb.problems["round_trip"])
    assert verify(context, plan(*GOOD)).valid
    report = verify(context, plan(*SELF))
    assert not report.valid and report.execution.stopped == 1
    (finding,) = report.findings
    assert finding.diagnostic.code == "TN701"
    assert "precondition `a != a` of `Move` does not hold" in finding.diagnostic.message
    assert finding.diagnostic.help == "`from` and `to` are both `a`"
    assert (finding.diagnostic.span.line, finding.diagnostic.span.column) == where(ROUND, "from != to")
    assert report.cross.valid is False and report.cross.failed_step == 1  # unified-planning agrees
    # `p = dock`: charging anywhere but at the dock cannot run either
    away = [GOOD[0], ("Charge", {"r": "bot", "p": "b"}), GOOD[1]]
    charged = verify(context, plan(*away))
    assert charged.execution.stopped == 2 and charged.cross.valid is False
    assert "precondition `b = dock` of `Charge`" in charged.findings[0].diagnostic.message


@pytest.mark.extra("planners")
def test_solve_flat_and_hierarchical_respect_the_inequality(kb: ir.KnowledgeBase, tmp_path: Path) -> None:
    context = ProblemContext(kb, kb.problems["round_trip"])
    for hierarchical in (False, True):  # Fast Downward, then Aries
        found, _ = solve(kb, "round_trip", hierarchical=hierarchical)
        sequence = found["subtask_sequence"]
        moves = [s["parameters"] for s in sequence if s["action"] == "Move"]
        assert len(moves) == 2 and all(m["from"] != m["to"] for m in moves), sequence
        assert all(s["parameters"]["p"] == "dock" for s in sequence if s["action"] == "Charge"), sequence
        steps = tuple(Step(s["action"], s["parameters"]) for s in found["subtask_sequence"])
        report = verify(context, PlanFile("plan.json", steps))
        assert report.valid and report.cross.valid is True
    # the control: without `from != to` the planner's shortest plan is the one self-move
    path = tmp_path / "loose.tnet"
    path.write_text(ROUND.replace(", from != to\n", "\n"), encoding="utf-8")
    loose, _ = solve(compile_file(path).kb, "round_trip")
    assert [s["parameters"] for s in loose["subtask_sequence"]] == [{"r": "bot", "from": "a", "to": "a"}]


@pytest.mark.extra("planners")
def test_verify_on_the_command_line_names_the_failing_inequality(source: Path, tmp_path: Path) -> None:
    bad = tmp_path / "self.json"
    steps = ", ".join('{"action": "Move", "parameters": {"r": "bot", "from": "a", "to": "a"}}' for _ in range(2))
    bad.write_text(f'{{"subtask_sequence": [{steps}]}}', encoding="utf-8")
    code, output = invoke("verify", str(source), str(bad), "--problem", "round_trip")
    line, column = where(ROUND, "from != to")
    assert code == 1 and f"moves.tnet:{line}:{column}: TN701" in output, output
    assert "unified-planning SequentialPlanValidator agrees" in output


@pytest.mark.extra("planners")
def test_the_offline_stand_in_plans_a_run_that_verifies(source: Path, tmp_path: Path) -> None:
    run = tmp_path / "run.json"
    code, output = invoke("plan", str(source), "--problem", "round_trip", "--llm", "offline", "-o", str(run))
    assert code == 0, output
    code, output = invoke("verify", str(source), str(run), "--problem", "round_trip")
    assert code == 0 and "is valid" in output, output
