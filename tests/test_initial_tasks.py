"""A problem's initial task network of several `task` lines, through every stage: parse, check, fmt,
the language server's index, HDDL export, Aries, verify and the offline runtime."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from thinknet_dsl.cli import main
from thinknet_dsl.compiler import compile_file
from thinknet_dsl.lsp.index import Symbol, index_module
from thinknet_dsl.model import ir
from thinknet_dsl.model.calls import plain_value
from thinknet_dsl.model.compare import strip_spans
from thinknet_dsl.syntax.format import format_source
from thinknet_dsl.syntax.parse import parse_text
from thinknet_dsl.verify.plan import parse_plan
from thinknet_dsl.verify.problem import ProblemContext
from thinknet_dsl.verify.report import as_json, verify

COURIER = """\
domain courier "Carry parcels between rooms."

type parcel
type room
predicate at(p: parcel, r: room)
predicate holding(p: parcel)
predicate hand_empty

action Pick(p: parcel "the parcel", r: room "where it lies") {
  requires at(p, r), hand_empty
  effect   holding(p), not at(p, r), not hand_empty
}

action Drop(p: parcel "the parcel", r: room "where it goes") {
  requires holding(p)
  effect   at(p, r), hand_empty, not holding(p)
}

/// Carry one parcel from a room to another.
task Deliver(p: parcel "the parcel", from: room "where it is", to: room "where it goes", how: text "care") {
  subtasks Pick, Drop
  sequence Pick(p, from) Drop(p, to)
}

manager Deliver

problem two {
  describe "Bring both parcels to the office, a first."
  objects {
    a, b: parcel
    hall, office: room
  }
  init { hand_empty, at(a, hall), at(b, hall) }
  goal { at(a, office), at(b, office) }
  task Deliver(a, hall, office, "gently")
  task Deliver(b, hall, office, how = "upright")
}
"""

A_THEN_B = [("Pick", "a", "hall"), ("Drop", "a", "office"), ("Pick", "b", "hall"), ("Drop", "b", "office")]


def line_of(text: str, fragment: str) -> int:
    return next(n for n, line in enumerate(text.splitlines(), 1) if fragment in line)


def kb_of(tmp_path: Path, text: str = COURIER) -> ir.KnowledgeBase:
    path = tmp_path / "courier.tnet"
    path.write_text(text, encoding="utf-8")
    compilation = compile_file(path)
    assert not [d for d in compilation.diagnostics if d.is_error], compilation.diagnostics
    return compilation.kb


def steps(*triples: tuple[str, str, str]) -> list[dict]:
    return [{"action": a, "parameters": {"p": p, "r": r}} for a, p, r in triples]


def report(kb: ir.KnowledgeBase, plan: dict):
    read, diagnostics = parse_plan(json.dumps(plan), "plan.json")
    assert read is not None, diagnostics
    return verify(ProblemContext.named(kb, "two"), read, second_opinion=False)


def codes(found) -> list[tuple[str, int | None]]:
    return [(f.diagnostic.code, f.diagnostic.span.line if f.diagnostic.span else None) for f in found.findings]


# ----------------------------------------------------------------------------- language


def test_several_task_lines_are_the_network_in_source_order() -> None:
    problem = next(d for d in parse_text(COURIER, "c.tnet").module.declarations if isinstance(d, ir.Problem))
    assert [(c.name, [plain_value(a.value) for a in c.args]) for c in problem.tasks] == [
        ("Deliver", ["a", "hall", "office", "gently"]),
        ("Deliver", ["b", "hall", "office", "upright"]),
    ]
    assert not parse_text(COURIER, "c.tnet").diagnostics  # no TN104: `task` may repeat in a problem


def test_each_task_line_is_checked_at_its_line(tmp_path: Path) -> None:
    bad = COURIER.replace(
        '  task Deliver(b, hall, office, how = "upright")\n',
        "  task Deliver(c, hall, office)\n  task Pick(a, hall)\n"
        '  task Deliver(a, hall, office, "x", b)\n  task Deliver(q = a)\n',
    )
    path = tmp_path / "bad.tnet"
    path.write_text(bad, encoding="utf-8")
    found = sorted((d.code, d.span.line) for d in compile_file(path).diagnostics if d.is_error)
    assert found == [
        ("TN206", line_of(bad, '"x", b)')),
        ("TN208", line_of(bad, "q = a")),
        ("TN313", line_of(bad, "task Pick")),
        ("TN401", line_of(bad, "Deliver(c,")),
    ]


def test_fmt_keeps_every_task_line_in_order() -> None:
    source = COURIER.replace("  task Deliver(b,", "  // then the second\n  task Deliver(b,")
    formatted = format_source(source, "c.tnet")
    assert "  // then the second\n  task Deliver(b," in formatted
    assert format_source(formatted, "c.tnet") == formatted
    problem = formatted[formatted.index("problem two") :].splitlines()
    lines = [line.strip() for line in problem if line.strip().startswith("task ")]
    assert lines == ['task Deliver(a, hall, office, "gently")', 'task Deliver(b, hall, office, how = "upright")']
    before, after = (parse_text(t, "c.tnet").module for t in (source, formatted))
    assert strip_spans(before) == strip_spans(after)


def test_the_index_sees_every_task_line() -> None:
    index = index_module(parse_text(COURIER, "c.tnet").module)
    uses = [o.span.line for o in index.occurrences if o.symbol == Symbol("word", "Deliver") and not o.definition]
    assert uses == [line_of(COURIER, "manager Deliver"), line_of(COURIER, "Deliver(a,"), line_of(COURIER, "Deliver(b,")]
    objects = {o.symbol.name for o in index.occurrences if o.span.line == line_of(COURIER, "Deliver(b,")}
    assert {"b", "hall", "office"} <= objects


# ----------------------------------------------------------------------------- planning


@pytest.mark.extra("planners")
def test_hddl_export_orders_the_network(tmp_path: Path) -> None:
    from unified_planning.io import PDDLReader

    path = tmp_path / "courier.tnet"
    text = COURIER.replace('task Deliver(b, hall, office, how = "upright")', "task Deliver(b, to = office)")
    path.write_text(text, encoding="utf-8")
    result = CliRunner().invoke(main, ["compile", str(path), "-t", "hddl", "--problem", "two", "-o", str(tmp_path)])
    assert result.exit_code == 0, result.output
    text = (tmp_path / "two.problem.hddl").read_text(encoding="utf-8")
    assert ":ordered-subtasks" in text
    read = PDDLReader().parse_problem(str(tmp_path / "courier.domain.hddl"), str(tmp_path / "two.problem.hddl"))
    network = read.task_network
    assert network.total_order() == ["t1", "t2"]
    first, second = (network.get_subtask(ident) for ident in ("t1", "t2"))
    assert [str(p) for p in first.parameters] == ["a", "hall", "office"]
    assert [str(p) for p in second.parameters] == ["b", "from_t2", "office"]  # left out: the planner's choice
    assert [v.name for v in network.variables] == ["from_t2"]


@pytest.mark.extra("planners")
def test_aries_solves_two_initial_tasks_and_the_plan_verifies(tmp_path: Path) -> None:
    from thinknet_dsl.backends.planning.solve import solve

    kb = kb_of(tmp_path)
    plan, _ = solve(kb, "two", hierarchical=True, timeout=60)
    assert plan["planner"] == "aries"
    assert [(s["action"], s["parameters"]["p"], s["parameters"]["r"]) for s in plan["subtask_sequence"]] == A_THEN_B
    roots = plan["tree"]
    assert [(r["task"], r["parameters"]["p"]) for r in roots] == [("Deliver", "a"), ("Deliver", "b")]
    checked = report(kb, plan)
    assert checked.valid, checked.findings
    out = tmp_path / "plan.json"
    cli = ["solve", str(tmp_path / "courier.tnet"), "--problem", "two", "--hierarchical", "-o", str(out)]
    result = CliRunner().invoke(main, cli)
    assert result.exit_code == 0, result.output
    assert len(json.loads(out.read_text(encoding="utf-8"))["tree"]) == 2


# ----------------------------------------------------------------------------- verify


def test_a_bare_sequence_decomposes_the_lines_in_order(tmp_path: Path) -> None:
    kb = kb_of(tmp_path)
    found = report(kb, {"subtask_sequence": steps(*A_THEN_B)})
    assert found.valid and found.parse is not None and found.parse.network
    roots = found.parse.roots
    assert roots is not None and [(r.task, r.parameters) for r in roots] == [
        ("Deliver", {"p": "a", "from": "hall", "to": "office", "how": "gently"}),
        ("Deliver", {"p": "b", "from": "hall", "to": "office", "how": "upright"}),
    ]
    shape = as_json(found, kb)["decomposition"]
    assert shape["top"] is None and [r["parameters"]["p"] for r in shape["tree"]] == ["a", "b"]
    # b first runs and reaches the goals, but the network says a first
    swapped = report(kb, {"subtask_sequence": steps(*A_THEN_B[2:], *A_THEN_B[:2])})
    assert swapped.execution.valid and not swapped.valid
    assert [c for c, _ in codes(swapped)] == ["TN707"]


def test_a_tree_has_one_root_per_line_with_its_arguments(tmp_path: Path) -> None:
    kb = kb_of(tmp_path)

    def root(p: str) -> dict:
        children = [{"action": a, "parameters": {"p": p, "r": r}} for a, r in (("Pick", "hall"), ("Drop", "office"))]
        parameters = {"p": p, "from": "hall", "to": "office", "how": "with care"}
        return {"task": "Deliver", "parameters": parameters, "children": children}

    assert report(kb, {"tree": [root("a"), root("b")]}).valid
    swapped = report(kb, {"tree": [root("b"), root("a")]})
    lines = (line_of(COURIER, "Deliver(a,"), line_of(COURIER, "Deliver(b,"))
    assert sorted(codes(swapped)) == [("TN709", lines[0]), ("TN709", lines[1])]
    alone = report(kb, {"tree": [root("a")]})
    assert sorted(codes(alone)) == [
        ("TN705", line_of(COURIER, "goal {")),
        ("TN706", line_of(COURIER, "problem two")),
    ]  # b is left behind


# ----------------------------------------------------------------------------- runtime


@pytest.mark.extra("planners")
def test_offline_plans_one_root_per_line(tmp_path: Path) -> None:
    from thinknet_dsl.runtime import Run, create_llm, expand, start_run

    kb = kb_of(tmp_path)
    context = ProblemContext.named(kb, "two")

    async def go() -> Run:
        llm = create_llm("offline", context=context)
        return await expand(context, start_run(context, llm.name), llm)

    run = asyncio.run(go())
    assert run.complete and [(r.task, r.parameters["p"]) for r in run.tree] == [("Deliver", "a"), ("Deliver", "b")]
    assert [e.node for e in run.exchanges] == ["1:Deliver", "2:Deliver"]
    path = tmp_path / "run.json"
    run.save(path)
    assert Run.load(path).tree == run.tree
    result = CliRunner().invoke(main, ["verify", str(tmp_path / "courier.tnet"), "--problem", "two", str(path)])
    assert result.exit_code == 0, result.output


@pytest.mark.extra("planners")
def test_aries_chooses_what_a_task_line_leaves_out(tmp_path: Path) -> None:
    from thinknet_dsl.backends.planning.solve import solve

    kb = kb_of(
        tmp_path, COURIER.replace('task Deliver(b, hall, office, how = "upright")', "task Deliver(b, to = office)")
    )
    plan, _ = solve(kb, "two", hierarchical=True, timeout=60)
    assert [(r["parameters"]["p"], r["parameters"]["from"]) for r in plan["tree"]] == [("a", "hall"), ("b", "hall")]
    assert report(kb, plan).valid
