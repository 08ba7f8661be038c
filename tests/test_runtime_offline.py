"""The `offline` backend: a symbolic decomposition answers every node, through the unchanged pipeline."""

from __future__ import annotations

import asyncio
import json
from collections import Counter
from pathlib import Path

import pytest
from conftest import need_extra
from test_runtime_stub import SHOP

from thinknet_dsl.compiler import compile_file
from thinknet_dsl.llm import LLMConfigError, LLMError, Message, Request, make_llm
from thinknet_dsl.model import ir
from thinknet_dsl.runtime import Limits, Run, create_llm, expand, start_run
from thinknet_dsl.verify.plan import PlanFile, Step
from thinknet_dsl.verify.problem import ProblemContext
from thinknet_dsl.verify.report import verify

ROOT = Path(__file__).parent.parent
ASSEMBLY = ROOT / "examples" / "assembly.tnet"


@pytest.fixture(scope="module")
def assembly() -> ir.KnowledgeBase:
    compilation = compile_file(ASSEMBLY)
    assert compilation.ok
    return compilation.kb


def plan(kb: ir.KnowledgeBase, problem: str) -> Run:
    context = ProblemContext.named(kb, problem)

    async def go() -> Run:
        llm = create_llm("offline", context=context)
        return await expand(context, start_run(context, llm.name), llm)

    return asyncio.run(go())


@pytest.fixture(scope="module")
def lamp(assembly: ir.KnowledgeBase) -> Run:
    need_extra("planners")
    return plan(assembly, "desk_lamp")


def test_offline_plans_the_desk_lamp_to_a_complete_tree(assembly: ir.KnowledgeBase, lamp: Run) -> None:
    assert lamp.complete and not lamp.stopped
    assert lamp.llm == "offline" and all(e.reply.model == "offline" for e in lamp.exchanges)
    root = lamp.tree[0]
    assert root.task == "LOAD" and root.parameters["object"] == "a small desk lamp"
    # Every leaf is an action, every inner node a task, every reply accepted at the first attempt.
    for node, _, _ in lamp.walk():
        assert (node.status == "leaf") == (node.task in assembly.actions)
        assert node.status != "expanded" or (node.format_ok and node.parameters_ok)
    assert all(e.accepted and e.attempt == 1 for e in lamp.exchanges)
    tasks = sum(1 for n, _, _ in lamp.walk() if n.task in assembly.tasks)
    assert len(lamp.exchanges) == tasks  # one call per task node


def test_the_offline_leaves_pass_verify_and_decompose(assembly: ir.KnowledgeBase, lamp: Run) -> None:
    problem = assembly.problems["desk_lamp"]
    steps = tuple(Step(s["action"], s["parameters"]) for s in lamp.leaves())
    joints = {(s.parameters["part"], s.parameters["onto"]) for s in steps if s.action == "PlacePart"}
    assert joints == {("wire", "shade"), ("wire", "bulb"), ("wire", "cap"), ("weight", "cap")}
    flat = verify(ProblemContext(assembly, problem), PlanFile("offline", sequence=steps))
    assert flat.valid, [f.diagnostic.message for f in flat.findings]
    assert flat.parse is not None and flat.parse.tree is not None
    tree = verify(ProblemContext(assembly, problem), PlanFile("offline", sequence=steps, roots=(lamp.tree[0],)))
    assert tree.valid, [f.diagnostic.message for f in tree.findings]


def test_the_offline_run_file_is_what_verify_reads(lamp: Run, tmp_path: Path) -> None:
    path = tmp_path / "run.json"
    lamp.save(path)
    data = json.loads(path.read_text(encoding="utf-8"))
    assert data["tree"][0]["task"] == "LOAD" and data["tree"][0]["children"][3]["task"] == "PlanAssembly"
    assert Run.load(path) == lamp


@pytest.mark.extra("planners")
def test_offline_plans_the_solar_car(assembly: ir.KnowledgeBase) -> None:
    run = plan(assembly, "solar_car")
    assert run.complete
    steps = tuple(Step(s["action"], s["parameters"]) for s in run.leaves())
    report = verify(ProblemContext(assembly, assembly.problems["solar_car"]), PlanFile("offline", sequence=steps))
    assert report.valid, [f.diagnostic.message for f in report.findings]
    # texts no plan determines are filled distinctly: no two nodes get the same prompt, as with a model
    prompts = [run.exchanges[node.exchanges[-1]].messages[0]["content"] for node, _, _ in run.walk() if node.exchanges]
    assert len(prompts) == len(run.exchanges) > 30 and len(set(prompts)) == len(prompts)
    guides = [n.parameters["guide"] for n, _, _ in run.walk() if n.task == "PlanAssembly"]
    assert len(guides) > 2 and all("offline: no model wrote this text; node LOAD/" in g for g in guides[1:])


@pytest.mark.extra("planners")
def test_offline_falls_back_to_the_hierarchical_planner_for_the_dinner() -> None:
    compilation = compile_file(ROOT / "examples" / "clear_table.tnet")
    assert compilation.ok
    kb = compilation.kb
    run = plan(kb, "after_dinner")
    assert run.complete
    steps = tuple(Step(s["action"], s["parameters"]) for s in run.leaves())
    report = verify(ProblemContext(kb, kb.problems["after_dinner"]), PlanFile("offline", sequence=steps))
    assert report.valid, [f.diagnostic.message for f in report.findings]


def test_offline_needs_a_goal(tmp_path: Path) -> None:
    path = tmp_path / "shop.tnet"
    path.write_text(SHOP, encoding="utf-8")
    kb = compile_file(path).kb
    with pytest.raises(LLMConfigError, match="problem `bench` has no goal, so there is nothing to plan towards"):
        create_llm("offline", context=ProblemContext.named(kb, "bench"))


@pytest.mark.extra("planners")
def test_offline_answers_only_nodes_of_its_own_plan(assembly: ir.KnowledgeBase) -> None:
    llm = create_llm("offline", context=ProblemContext.named(assembly, "desk_lamp"))
    request = Request((Message("user", "plan something else"),), node="LOAD")
    with pytest.raises(LLMError, match="node `LOAD` is not in the symbolic decomposition"):
        asyncio.run(llm.complete(request))


def test_the_factory_passes_other_specs_to_make_llm_and_keeps_its_errors(assembly: ir.KnowledgeBase) -> None:
    context = ProblemContext.named(assembly, "desk_lamp")
    llm = create_llm("openai:m", context=context, base_url="http://127.0.0.1:9/v1")
    assert llm.name == "openai:m"
    with pytest.raises(LLMConfigError, match="`offline` takes no option base_url"):
        create_llm("offline", context=context, base_url="http://x")
    with pytest.raises(LLMConfigError, match="`offline` needs the knowledge base and the problem, which the runtime"):
        make_llm("offline")


@pytest.mark.extra("planners")
def test_offline_with_a_tight_call_bound_stops_cleanly(assembly: ir.KnowledgeBase) -> None:
    context = ProblemContext.named(assembly, "desk_lamp")

    async def go() -> Run:
        llm = create_llm("offline", context=context)
        return await expand(context, start_run(context, llm.name), llm, limits=Limits(max_calls=2))

    run = asyncio.run(go())
    assert len(run.exchanges) == 2 and not run.complete
    assert run.stopped == ["the run reached its bound of 2 LLM calls (raise the call limit)"]
    failed = [(path, n.findings) for n, path, _ in run.walk() if n.status == "failed"]
    assert [path for path, _ in failed] == [f"LOAD/4:PlanAssembly/{i}:AssembleParts" for i in range(1, 5)]
    assert [str(f) for f in failed[1][1]] == [
        "node `LOAD/4:PlanAssembly/2:AssembleParts` was not expanded: "
        "the run reached its bound of 2 LLM calls (raise the call limit)"
    ]


@pytest.mark.extra("planners")
@pytest.mark.parametrize("spec, calls", [("offline", 1000), ("offline", 3), ("noisy:offline?rate=0.5&seed=3", 1000)])
def test_each_progress_report_counts_the_tree_and_the_tokens_as_they_are(
    assembly: ir.KnowledgeBase, spec: str, calls: int
) -> None:
    """The engine keeps its counts as running totals: each report must still equal a count of the tree."""
    context = ProblemContext.named(assembly, "desk_lamp")
    reports = []

    def progress(run: Run, status) -> None:
        states = Counter(node.status for node, _, _ in run.walk())
        counted = (states["expanded"], states["leaf"], states["pending"], states["failed"], run.tokens)
        reports.append(counted == (status.expanded, status.leaves, status.pending, status.failed, status.tokens))

    async def go() -> Run:
        llm = create_llm(spec, context=context)
        return await expand(context, start_run(context, spec), llm, limits=Limits(max_calls=calls), progress=progress)

    run = asyncio.run(go())
    assert reports and all(reports) and len(reports) == len(run.exchanges) + len(run.failures)
    assert any(n.status == "failed" for n, _, _ in run.walk()) == (calls == 3 or not run.complete)


@pytest.mark.extra("planners")
def test_an_invalid_plan_from_either_planner_is_not_used(
    assembly: ir.KnowledgeBase, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Both planners return their real plan less its first step: `tnetc plan` stops, naming each planner and step."""
    from click.testing import CliRunner
    from test_solve import first_fault, planner_returning, without_step

    from thinknet_dsl.cli import main

    change = without_step(0)
    returned = planner_returning(monkeypatch, change)
    out = tmp_path / "run.json"
    result = CliRunner().invoke(
        main, ["plan", str(ROOT / "examples" / "assembly.tnet"), "--problem", "desk_lamp", "--no-cache", "-o", str(out)]
    )
    assert (result.exit_code, out.exists()) == (2, False), result.output
    err = result.stderr
    assert "offline: no decomposition found for `desk_lamp`" in err and "Traceback" not in err
    assert [p["planner"] for p in returned] == ["fast-downward", "aries"]
    for label, real in zip(("the flat planner", "the hierarchical planner"), returned, strict=True):
        bad = change(real)
        step, predicate = first_fault(assembly, "desk_lamp", bad["subtask_sequence"])
        action = bad["subtask_sequence"][step - 1]["action"]
        said = f"{label}: `{real['planner']}` returned an invalid plan for `desk_lamp`: step {step} `{action}"
        assert said in err and predicate in err, err
