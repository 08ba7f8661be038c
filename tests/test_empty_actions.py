"""Actions without `requires` (they can always run) or `effect` (they change nothing), through every stage:
check, fmt, prompt and schema, the PDDL/HDDL export read back and solved by the real planners, `solve`,
`verify` and `plan --llm offline`."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from construct import export, fast_downward, invoke

from thinknet_dsl.backends.planning.solve import solve
from thinknet_dsl.compiler import compile_file
from thinknet_dsl.model import ir
from thinknet_dsl.syntax.format import format_source
from thinknet_dsl.syntax.parse import parse_text
from thinknet_dsl.verify.plan import PlanFile, Step
from thinknet_dsl.verify.problem import ProblemContext
from thinknet_dsl.verify.report import verify

# The empty initial state: `Carry` must run without any precondition. `Check` guards the order
# without changing anything, `Report` is a step that neither needs nor changes anything.
CHORES = """\
domain chores "Deliver a parcel, check that it arrived and report."

type parcel
type place

predicate at(p: parcel, l: place)

manager Deliver

/// Carry a parcel: always possible.
action Carry(
  p: parcel "the parcel",
  from: place "where it is",
  to: place "where it goes",
) {
  effect at(p, to), not at(p, from)
}

/// Look that the parcel is where it should be: changes nothing.
action Check(
  p: parcel "the parcel",
  where: place "where it should be",
) {
  requires at(p, where)
}

/// Say that the work is done.
action Report {}

/// Deliver one parcel.
task Deliver(
  p: parcel "the parcel",
  from: place "where it is",
  to: place "where it goes",
) {
  subtasks Carry, Check, Report
  sequence Carry(p, from, to) Check(p, to) Report
}

problem one {
  describe "Bring the box from a to b."
  objects {
    box: parcel
    a:   place
    b:   place
  }
  goal {
    at(box, b)
  }
  task Deliver(box, a, b)
}
"""
DELIVERY = [("Carry", {"p": "box", "from": "a", "to": "b"}), ("Check", {"p": "box", "where": "b"}), ("Report", {})]


@pytest.fixture()
def chores(tmp_path: Path) -> Path:
    path = tmp_path / "chores.tnet"
    path.write_text(CHORES, encoding="utf-8")
    return path


@pytest.fixture()
def kb(chores: Path) -> ir.KnowledgeBase:
    return compile_file(chores).kb


def action_blocks(text: str) -> dict[str, str]:
    """Each `(:action NAME ...)` of a PDDL/HDDL domain text, by name."""
    return {m[1]: m[0] for m in re.finditer(r"\(:action (\S+)(?:(?!\(:action ).)*", text, re.DOTALL)}


# ----------------------------------------------------------------------------- the language


def test_leaving_the_clauses_out_checks_clean(chores: Path) -> None:
    assert invoke("check", str(chores)) == (0, "All clear: 1 file(s) checked, no problems.\n")
    assert [d.code for d in compile_file(chores).diagnostics] == []


@pytest.mark.parametrize("clause", ["requires", "effect"])
def test_a_clause_without_atoms_is_a_located_syntax_error(clause: str) -> None:
    (error,) = parse_text(f"action Report {{ {clause} }}\n", "<string>").diagnostics
    assert (error.code, error.span.line, error.span.column) == ("TN101", 1, 17 + len(clause) + 1)


def test_the_formatter_keeps_empty_clauses_out_and_is_stable() -> None:
    assert format_source(CHORES) == CHORES
    loose = CHORES.replace("action Report {}", "action Report {\n  ;\n}").replace(
        "{\n  effect at(p, to)", "{ effect   at(p, to)"
    )
    assert loose != CHORES and format_source(loose) == CHORES


# ----------------------------------------------------------------------------- prompts and reply schemas


def test_prompt_and_schema_offer_the_empty_actions(chores: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    code, output = invoke("compile", str(chores), "-t", "prompt", "-t", "schema", "--problem", "one", "-o", str(out))
    assert code == 0 and "warning" not in output, output
    prompt = (out / "Deliver.prompt.txt").read_text(encoding="utf-8")
    assert "Say that the work is done." in prompt and "changes nothing" in prompt
    schema = json.loads((out / "Deliver.schema.json").read_text(encoding="utf-8"))
    assert {"Carry", "Check", "Report"} <= set(re.findall(r'"(Carry|Check|Report)"', json.dumps(schema)))


# ----------------------------------------------------------------------------- PDDL and HDDL


@pytest.fixture()
def exported(chores: Path, tmp_path: Path) -> Path:
    return export(chores, tmp_path / "planning")


@pytest.mark.extra("planners")
@pytest.mark.parametrize("ext", ["pddl", "hddl"])
def test_the_export_writes_empty_preconditions_and_effects(exported: Path, ext: str) -> None:
    blocks = action_blocks((exported / f"chores.domain.{ext}").read_text(encoding="utf-8"))
    assert sorted(blocks) == ["carry", "check", "report"]
    assert ":precondition ()" in blocks["carry"] and ":precondition ()" in blocks["report"]
    assert ":effect ()" in blocks["check"] and ":effect ()" in blocks["report"]
    assert ":precondition (and (at" in blocks["check"] and ":effect (and (at" in blocks["carry"]


@pytest.mark.extra("planners")
@pytest.mark.parametrize("ext", ["pddl", "hddl"])
def test_unified_planning_reads_the_export_back(exported: Path, ext: str) -> None:
    from unified_planning.io import PDDLReader

    read = PDDLReader().parse_problem(str(exported / f"chores.domain.{ext}"), str(exported / f"one.problem.{ext}"))
    shape = {a.name: (len(a.parameters), len(a.preconditions), len(a.effects)) for a in read.actions}
    assert shape == {"carry": (3, 0, 2), "check": (2, 1, 0), "report": (0, 0, 0)}


@pytest.mark.extra("planners")
def test_pddl_parses_with_the_independent_pddl_package(exported: Path) -> None:
    from pddl import parse_domain

    domain = parse_domain(exported / "chores.domain.pddl")
    assert {a.name for a in domain.actions} == {"carry", "check", "report"}


@pytest.mark.extra("planners")
def test_fast_downward_solves_the_exported_files(exported: Path, tmp_path: Path) -> None:
    steps = fast_downward(exported, "chores", "one")
    assert steps == ["(carry box a b)"]


@pytest.mark.extra("planners")
def test_aries_solves_the_exported_hddl(exported: Path) -> None:
    from unified_planning.io import PDDLReader
    from unified_planning.shortcuts import OneshotPlanner

    read = PDDLReader().parse_problem(str(exported / "chores.domain.hddl"), str(exported / "one.problem.hddl"))
    read.environment.credits_stream = None
    with OneshotPlanner(name="aries") as planner:
        result = planner.solve(read, timeout=60)
    assert [str(a) for a in result.plan.action_plan.actions] == ["carry(box, a, b)", "check(box, b)", "report"]


# ----------------------------------------------------------------------------- solve, verify, plan


@pytest.mark.extra("planners")
def test_solve_flat_and_hierarchical(kb: ir.KnowledgeBase) -> None:
    flat, _ = solve(kb, "one")  # Fast Downward: the steps that change nothing are never needed
    assert [(s["action"], s["parameters"]) for s in flat["subtask_sequence"]] == DELIVERY[:1]
    htn, _ = solve(kb, "one", hierarchical=True)  # Aries: the task's sequence needs them
    assert [(s["action"], s["parameters"]) for s in htn["subtask_sequence"]] == DELIVERY
    assert [c["task"] for c in htn["tree"]["children"]] == ["Carry", "Check", "Report"]


@pytest.mark.extra("planners")
def test_verify_runs_them_and_unified_planning_agrees(kb: ir.KnowledgeBase) -> None:
    context = ProblemContext(kb, kb.problems["one"])
    good = verify(context, PlanFile("plan.json", tuple(Step(a, p) for a, p in DELIVERY)))
    assert good.valid and good.cross.valid is True and good.cross.judged == 3
    early = [DELIVERY[1], DELIVERY[0], DELIVERY[2]]  # the check before the parcel is there
    bad = verify(context, PlanFile("plan.json", tuple(Step(a, p) for a, p in early)))
    assert not bad.valid and bad.execution.stopped == 1
    assert bad.cross.valid is False and bad.cross.failed_step == 1  # the second opinion ran and agrees
    assert "TN701" in {f.diagnostic.code for f in bad.findings}


@pytest.mark.extra("planners")
def test_plan_with_the_offline_stand_in_expands_to_them(chores: Path, tmp_path: Path) -> None:
    run = tmp_path / "run.json"
    code, output = invoke("plan", str(chores), "--problem", "one", "--llm", "offline", "-o", str(run))
    assert code == 0, output
    tree = json.loads(run.read_text(encoding="utf-8"))["tree"]
    root = tree[0] if isinstance(tree, list) else tree
    assert [c["task"] for c in root["children"]] == ["Carry", "Check", "Report"]
    code, output = invoke("verify", str(chores), str(run), "--problem", "one")
    assert code == 0 and "is valid" in output and "SequentialPlanValidator agrees" in output, output


@pytest.mark.parametrize(
    ("source", "found"),
    [
        ("action Wave {}", ["TN310"]),  # changes nothing, and no task uses it
        ("action Look(p: parcel, l: place) { requires at(p, l) }", ["TN310"]),
        ("action Open(p: parcel, l: place) { effect at(p, l) }", []),  # a flat planner may need it
        ("manager Deliver\naction Wave {}", ["TN304"]),  # with a manager, TN304 says it (once)
    ],
)
def test_tn310_warns_only_about_an_action_no_plan_can_contain(tmp_path: Path, source: str, found: list[str]) -> None:
    path = tmp_path / "kb.tnet"
    path.write_text(CHORES.replace("manager Deliver\n", source + "\n"), encoding="utf-8")
    diagnostics = compile_file(path).diagnostics
    assert [d.code for d in diagnostics if d.code in {"TN304", "TN310"}] == found
    assert not [d for d in diagnostics if d.is_error]
