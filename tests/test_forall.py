"""`forall(x: t) condition` in an action's `requires` through every stage: parse (a `Forall` node),
check, fmt, the language server, the PDDL/HDDL export (`:universal-preconditions`) read back and
solved by Fast Downward, `verify` (the STRIPS run over the problem's objects and unified-planning's
validator) and `solve`, where the `forall` is what makes the plan load both packages first. Aries
refuses universal conditions; `solve --hierarchical` says so."""

from __future__ import annotations

from pathlib import Path

import pytest
from construct import export, fast_downward, invoke, plan, where

from thinknet_dsl.backends.planning.solve import PlannerChoiceError, solve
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

# The depot closes once no package is in it. Without the `forall`, `Close(depot)` alone reaches the goal.
DEPOT = """\
domain depot "A depot closes once no package is left in it."

type place
type package
type truck

constant depot: place

predicate at(p: package, l: place)
predicate loaded(p: package, t: truck)
predicate truck_at(t: truck, l: place)
predicate closed(l: place)

manager Wrap

/// Load a package onto a truck at the same place.
action Load(
  t: truck "the truck",
  p: package "the package",
  l: place "where both are",
) {
  requires truck_at(t, l), at(p, l)
  effect   loaded(p, t), not at(p, l)
}

/// Close a place that no package is left in.
action Close(l: place "the place to close") {
  requires forall(p: package) not at(p, l)
  effect   closed(l)
}

/// Empty a place and close it.
task Wrap(l: place "the place to close") {
  subtasks Load, Close
  sequence Load(_, _, l)* Close(l)
}

problem two_parcels {
  objects {
    van: truck
    a:   package
    b:   package
  }
  init {
    truck_at(van, depot), at(a, depot), at(b, depot)
  }
  goal {
    closed(depot)
  }
  task Wrap(depot)
}
"""
LOAD_A = ("Load", {"t": "van", "p": "a", "l": "depot"})
LOAD_B = ("Load", {"t": "van", "p": "b", "l": "depot"})
CLOSE = ("Close", {"l": "depot"})
FORALL = "forall(p: package) not at(p, l)"


@pytest.fixture()
def source(tmp_path: Path) -> Path:
    path = tmp_path / "depot.tnet"
    path.write_text(DEPOT, encoding="utf-8")
    return path


@pytest.fixture()
def kb(source: Path) -> ir.KnowledgeBase:
    return compile_file(source).kb


def errors(tmp_path: Path, text: str) -> list[tuple[str, int, int]]:
    path = tmp_path / "kb.tnet"
    path.write_text(text, encoding="utf-8")
    return [(d.code, d.span.line, d.span.column) for d in compile_file(path).diagnostics if d.is_error]


# ----------------------------------------------------------------------------- the language


def test_a_forall_is_its_own_node_and_checks_clean(source: Path, kb: ir.KnowledgeBase) -> None:
    assert invoke("check", str(source)) == (0, "All clear: 1 file(s) checked, no problems.\n")
    close = kb.actions["Close"]
    assert close.requires == () and close.equalities == ()  # no fake atom
    (forall,) = close.foralls
    assert [(v.name, v.type.name) for v in forall.variables] == [("p", "package")]
    assert isinstance(forall.body, ir.Atom) and forall.body.negated
    assert [a.name for a in forall.body.args] == ["p", "l"]
    assert (forall.span.line, forall.span.column) == where(DEPOT, FORALL)
    assert (forall.span.end_line, forall.span.end_column) == (forall.body.span.end_line, forall.body.span.end_column)


def test_fmt_keeps_foralls_and_is_a_fixed_point() -> None:
    assert format_source(DEPOT) == DEPOT
    loose = DEPOT.replace(FORALL, "forall ( p:package , ) not at(p,l)")
    assert loose != DEPOT and format_source(loose) == DEPOT
    # several variables, an (in)equality as the body; atoms, then comparisons, then foralls
    many = DEPOT.replace(
        "  requires truck_at(t, l), at(p, l)\n",
        "  requires forall(q: package, m: place) not loaded(q, t), forall(u: truck) u != t, at(p, l), l != depot\n",
    )
    formatted = format_source(many)
    assert "  requires at(p, l),\n" in formatted or "requires at(p, l), l != depot, forall(" in formatted
    (load,) = (d for d in parse_text(formatted).module.declarations if getattr(d, "name", "") == "Load")
    assert [str(f) for f in load.foralls] == [
        "forall(q: package, m: place) not loaded(q, t)",
        "forall(u: truck) u != t",
    ]
    assert format_source(formatted) == formatted


@pytest.mark.parametrize(
    ("new", "expected"),
    [
        ("forall(p: parcel) not at(p, l)", [("TN202", "parcel)")]),  # an undeclared type
        # only objects are ranged over; the atom's argument is then no package either
        ("forall(p: text) not at(p, l)", [("TN202", "text)"), ("TN207", "p, l)")]),
        ("forall(l: package) not at(l, depot)", [("TN205", "l: package")]),  # shadows the parameter
        ("forall(depot: package) not at(depot, l)", [("TN212", "depot: package")]),  # a constant's name
        ("forall(p: package) not at(p, k)", [("TN204", "k)")]),  # a name bound to nothing
        ("forall(p: truck) not at(p, l)", [("TN207", "p, l)")]),  # a truck where a package goes
        ("forall(p: package) p = l", [("TN207", "p = l")]),  # a package and a place are never equal
    ],
)
def test_misused_foralls_are_located_errors(tmp_path: Path, new: str, expected: list[tuple[str, str]]) -> None:
    changed = DEPOT.replace(FORALL, new)
    close = changed.index(new)  # each marker is looked for in the forall
    line, column = where(changed, new)
    located = [(code, line, column + changed.index(marker, close) - close) for code, marker in expected]
    assert errors(tmp_path, changed) == located


def test_an_unused_variable_is_warned_and_a_body_use_counts_for_the_parameter(tmp_path: Path) -> None:
    path = tmp_path / "kb.tnet"
    path.write_text(DEPOT.replace(FORALL, "forall(p: package, t: truck) not at(p, l)"), encoding="utf-8")
    found = [(d.code, d.message) for d in compile_file(path).diagnostics]
    assert found == [("TN308", "`forall` variable `t` of `Close` is used by no name of its condition")]
    # `l` is used by the forall alone and is no unused parameter (TN308 is not reported above)


# ----------------------------------------------------------------------------- the language server


def test_the_index_and_hover_see_a_forall() -> None:
    module = parse_text(DEPOT, "depot.tnet").module
    symbols = SymbolIndex([module], [index_module(module)])
    line, column = where(DEPOT, FORALL)
    variable = symbols.at("depot.tnet", line, column + len("forall("))
    assert variable.definition and variable.symbol.name == "p"
    body_p = symbols.at("depot.tnet", line, column + len("forall(p: package) not at("))
    assert body_p.symbol == variable.symbol and not body_p.definition  # the variable, not `Load`'s `p`
    # renaming the variable renames its two places, not `Load`'s parameter `p`
    assert [(o.span.line, o.span.column) for o in symbols.occurrences(variable.symbol)] == [
        (line, column + len("forall(")),
        (line, column + len("forall(p: package) not at(")),
    ]
    body_l = symbols.at("depot.tnet", line, column + len("forall(p: package) not at(p, "))
    assert body_l.symbol == Symbol("param", "l", "word Close")
    assert symbols.at("depot.tnet", line, column + len("forall(p: package) not ")).symbol == Symbol("predicate", "at")
    hover = describe(Symbol("word", "Close"), symbols.node(Symbol("word", "Close")), symbols)
    assert f"  requires {FORALL}\n" in hover
    shown = describe(variable.symbol, symbols.node(variable.symbol), symbols)
    assert "(`forall` variable in Close) p: package" in shown


def test_completion_offers_types_in_the_binder_and_the_variables_in_the_condition_only() -> None:
    module = parse_text(DEPOT, "depot.tnet").module
    symbols = SymbolIndex([module], [index_module(module)])
    start = DEPOT.index(FORALL)

    def labels(text: str, offset: int) -> set[str]:
        return {c.label for c in complete(text, offset, symbols)}

    assert labels(DEPOT, start + len("forall(p: ")) == {"package", "place", "truck"}
    assert labels(DEPOT, start + len("forall(")) == set()  # a variable is a new name
    body = labels(DEPOT, start + len("forall(p: package) "))
    assert {"at", "closed", "p", "l", "depot"} <= body
    assert labels(DEPOT, start + len("forall(p: package) not at(")) == {"p", "l", "depot"}
    # the next condition of `requires` binds no `p`
    after = DEPOT.replace(FORALL, f"{FORALL}, at(")
    assert labels(after, after.index(FORALL) + len(FORALL) + len(", at(")) == {"l", "depot"}


# ----------------------------------------------------------------------------- PDDL and HDDL


@pytest.fixture()
def exported(source: Path, tmp_path: Path) -> Path:
    return export(source, tmp_path / "planning", "two_parcels")


@pytest.mark.extra("planners")
@pytest.mark.parametrize("ext", ["pddl", "hddl"])
def test_the_export_writes_universal_preconditions(exported: Path, ext: str) -> None:
    from unified_planning.io import PDDLReader

    domain = (exported / f"depot.domain.{ext}").read_text(encoding="utf-8")
    assert ":universal-preconditions" in domain.split("(:requirements", 1)[1].split(")", 1)[0]
    close = domain.split("(:action close", 1)[1]
    assert "(forall (?p" in close and "- package)" in close
    read = PDDLReader().parse_problem(
        str(exported / f"depot.domain.{ext}"), str(exported / f"two_parcels.problem.{ext}")
    )
    (condition,) = read.action("close").preconditions
    assert condition.is_forall() and [v.type.name for v in condition.variables()] == ["package"]
    assert read.kind.has_universal_conditions()


@pytest.mark.extra("planners")
def test_fast_downward_solves_the_exported_files_loading_both_packages(exported: Path, tmp_path: Path) -> None:
    steps = fast_downward(exported, "depot", "two_parcels")
    assert sorted(steps[:2]) == ["(load van a depot)", "(load van b depot)"] and steps[2:] == ["(close depot)"]


# ----------------------------------------------------------------------------- verify and solve


@pytest.mark.extra("planners")
def test_verify_stops_at_a_step_whose_forall_fails_naming_the_object(kb: ir.KnowledgeBase) -> None:
    context = ProblemContext(kb, kb.problems["two_parcels"])
    assert verify(context, plan(LOAD_B, LOAD_A, CLOSE)).valid
    report = verify(context, plan(LOAD_A, CLOSE))
    assert not report.valid and report.execution.stopped == 2
    (finding,) = report.findings
    assert finding.diagnostic.code == "TN701"
    message = finding.diagnostic.message
    assert "precondition `forall(p: package) not at(p, depot)` of `Close` does not hold for `p` = `b`" in message
    assert finding.diagnostic.help.startswith("`at(b, depot)` is true before step 2, since the initial state")
    assert (finding.diagnostic.span.line, finding.diagnostic.span.column) == where(DEPOT, FORALL)
    assert report.cross.valid is False and report.cross.failed_step == 2  # unified-planning agrees


@pytest.mark.extra("planners")
def test_a_forall_ranges_over_the_constants_of_its_type_too(tmp_path: Path) -> None:
    changed = DEPOT.replace("constant depot: place\n", "constant depot: place\nconstant spare: package\n")
    changed = changed.replace("at(b, depot)\n", "at(b, depot), at(spare, depot)\n")
    path = tmp_path / "kb.tnet"
    path.write_text(changed, encoding="utf-8")
    kb = compile_file(path).kb
    report = verify(ProblemContext(kb, kb.problems["two_parcels"]), plan(LOAD_A, LOAD_B, CLOSE))
    (finding,) = report.findings
    assert finding.step == 3 and finding.diagnostic.message.endswith("does not hold for `p` = `spare`")
    assert report.cross.valid is False


@pytest.mark.extra("planners")
def test_verify_names_the_other_object_of_an_equality_forall(tmp_path: Path) -> None:
    # `Close` by the only truck there is: with a second truck, `u = t` fails for it
    changed = DEPOT.replace('action Close(l: place "the place to close") {', "action Close(l: place, t: truck) {")
    changed = changed.replace(FORALL, f"{FORALL}, forall(u: truck) u = t")
    changed = changed.replace("    van: truck\n", "    van: truck\n    cab: truck\n")
    path = tmp_path / "kb.tnet"
    path.write_text(changed, encoding="utf-8")
    kb = compile_file(path).kb
    context = ProblemContext(kb, kb.problems["two_parcels"])
    report = verify(context, plan(LOAD_A, LOAD_B, ("Close", {"l": "depot", "t": "van"})))
    (finding,) = report.findings
    assert "`forall(u: truck) u = van` of `Close` does not hold for `u` = `cab`" in finding.diagnostic.message
    assert finding.diagnostic.help == "`u` and `t` are `cab` and `van`"
    assert report.cross.valid is False


@pytest.mark.extra("planners")
def test_solve_flat_respects_the_forall_and_aries_refuses_it_clearly(kb: ir.KnowledgeBase, tmp_path: Path) -> None:
    context = ProblemContext(kb, kb.problems["two_parcels"])
    found, _ = solve(kb, "two_parcels")  # Fast Downward
    sequence = [(s["action"], s["parameters"]) for s in found["subtask_sequence"]]
    assert sorted(p["p"] for a, p in sequence[:2] if a == "Load") == ["a", "b"] and sequence[2:] == [CLOSE]
    report = verify(context, PlanFile("plan.json", tuple(Step(a, p) for a, p in sequence)))
    assert report.valid and report.cross.valid is True
    with pytest.raises(PlannerChoiceError, match=r"`aries` cannot solve .*\(a `forall` in an action.s `requires`\)"):
        solve(kb, "two_parcels", hierarchical=True)
    # the control: without the forall the planner's shortest plan is closing at once
    path = tmp_path / "loose.tnet"
    path.write_text(DEPOT.replace(f"  requires {FORALL}\n", ""), encoding="utf-8")
    loose, _ = solve(compile_file(path).kb, "two_parcels")
    assert [(s["action"], s["parameters"]) for s in loose["subtask_sequence"]] == [CLOSE]


@pytest.mark.extra("planners")
def test_solve_and_verify_on_the_command_line(source: Path, tmp_path: Path) -> None:
    out = tmp_path / "plan.json"
    code, output = invoke("solve", str(source), "--problem", "two_parcels", "-o", str(out))
    assert code == 0 and "3 step(s), verified" in output, output
    code, output = invoke("verify", str(source), str(out), "--problem", "two_parcels")
    assert code == 0 and "is valid" in output, output
    code, output = invoke("solve", str(source), "--problem", "two_parcels", "--hierarchical")
    assert code != 0 and "universal_conditions (a `forall` in an action's `requires`)" in output, output


@pytest.mark.extra("planners")
def test_the_offline_stand_in_plans_a_run_that_verifies(source: Path, tmp_path: Path) -> None:
    run = tmp_path / "run.json"
    code, output = invoke("plan", str(source), "--problem", "two_parcels", "--llm", "offline", "-o", str(run))
    assert code == 0, output
    code, output = invoke("verify", str(source), str(run), "--problem", "two_parcels")
    assert code == 0 and "is valid" in output and "all 3 steps run" in output, output
