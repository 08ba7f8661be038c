"""`--repair-plan`: the verifier's findings go back to the subtrees responsible; progress and the LLM cache."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest
from click.testing import CliRunner
from openai_stub import OpenAIStub, Step, reply

from thinknet_dsl.cli import main
from thinknet_dsl.compiler import compile_file
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.llm import Message, Request
from thinknet_dsl.runtime import (
    Offline,
    Remark,
    Run,
    TaskNode,
    create_llm,
    expand,
    feedback_prompt,
    repair_prompt,
    start_run,
)
from thinknet_dsl.runtime.command import status_line
from thinknet_dsl.runtime.expand import Status
from thinknet_dsl.runtime.repair import reopen, responsible, verify_run
from thinknet_dsl.verify.findings import Finding
from thinknet_dsl.verify.problem import ProblemContext

ROOT = Path(__file__).parent.parent
ASSEMBLY = ROOT / "examples" / "assembly.tnet"
FEEDBACK_START = "A symbolic check of the whole plan found"  # how the shipped feedback.j2 begins


class Assembler:
    """A model that answers every desk-lamp node as the offline plan does (the offline stand-in
    itself, given the whole prompt, feedback and all), except that the first reply mounting two or
    more parts leaves the last one out (a wrong part count that only the symbolic check sees): a
    flawed plan that a repair round can fix."""

    def __init__(self, faulty: bool = True) -> None:
        kb = compile_file(ASSEMBLY).kb
        self.offline = Offline(ProblemContext.named(kb, "desk_lamp"))
        self.faulty = faulty
        self.prompts: list[str] = []

    def __call__(self, body: dict) -> Step:
        prompt = body["messages"][0]["content"]
        self.prompts.append(prompt)
        answer = asyncio.run(self.offline.complete(Request((Message("user", prompt),))))
        value = json.loads(answer.text)
        mounts = [s for s in value["subtask_sequence"] if s["action"] == "AssembleParts"]
        if self.faulty and len(mounts) >= 2:
            self.faulty = False
            value["subtask_sequence"].remove(mounts[-1])
        return reply(json.dumps(value))


@pytest.fixture
def plan(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()

    def invoke(stub: OpenAIStub, *args: str):
        base = ["plan", str(ASSEMBLY), "--problem", "desk_lamp", "--llm", "openai:m", "--base-url", stub.base_url]
        return runner.invoke(main, [*base, *args], catch_exceptions=False, env={"OPENAI_API_KEY": "sk-x"})

    return invoke


@pytest.mark.extra("planners")
def test_a_plan_that_misses_a_part_fails_verification_without_repair(plan) -> None:
    with OpenAIStub(respond=Assembler()) as stub:
        result = plan(stub, "--no-cache")
    assert result.exit_code == 1
    assert "TN705" in result.stderr and "is not reached" in result.stderr


@pytest.mark.extra("planners")
def test_a_repair_round_plans_the_responsible_subtree_again_with_the_findings(plan, tmp_path: Path) -> None:
    model = Assembler()
    with OpenAIStub(respond=model) as stub:
        result = plan(stub, "--no-cache", "--repair-plan", "2")
    assert result.exit_code == 0, result.stderr
    assert "repair round 1: the plan failed verification; planning `LOAD/4:PlanAssembly` again" in result.stderr
    assert "repair round 2" not in result.stderr
    run = Run.load(tmp_path / "run.json")
    assert [(r.round, r.node) for r in run.repairs] == [(1, "LOAD/4:PlanAssembly")]
    assert any("is not reached" in str(f) for f in run.repairs[0].findings)
    asked_again = [p for p in model.prompts if FEEDBACK_START in p]
    assert len(asked_again) == 1 and "is not reached" in asked_again[0]
    # the flawed subtree's exchanges stay in the run file; the new tree verifies
    assert len(run.exchanges) == len(model.prompts) and run.complete


@pytest.mark.extra("planners")
def test_a_user_feedback_template_reaches_the_model_and_the_findings_keep_their_codes(
    plan, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from thinknet_dsl.verify import objects

    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "feedback.j2").write_text(
        "Verifier says:\n{% for f in findings %}* {{ f.code }} ({{ f.span }}) {{ f.message }}\n{% endfor %}",
        encoding="utf-8",
    )
    built = []
    index = objects.Objects.__init__
    monkeypatch.setattr(objects.Objects, "__init__", lambda self, *a: built.append(1) or index(self, *a))
    model = Assembler()
    built.clear()  # the model's own offline plan is not the run's
    with OpenAIStub(respond=model) as stub:
        result = plan(stub, "--no-cache", "--repair-plan", "1", "--templates", str(folder))
    assert result.exit_code == 0, result.stderr  # the stand-in answered the prompt with this feedback too
    assert len(built) == 1  # one object index for the run: validation, two verifications, the repair
    run = Run.load(tmp_path / "run.json")
    (repair,) = run.repairs
    goal = next(f for f in repair.findings if "is not reached" in f.message)
    kb = compile_file(ASSEMBLY).kb
    assert goal.code == "TN705" and goal.span in [g.span for g in kb.problems["desk_lamp"].goal]
    asked_again = [p for p in model.prompts if "\n\nVerifier says:\n" in p]
    assert len(asked_again) == 1 and f"* TN705 ({goal.span}) {goal.message}" in asked_again[0]
    assert FEEDBACK_START not in asked_again[0]  # the shipped feedback template was not used


@pytest.mark.extra("planners")
def test_repair_rounds_are_bounded(plan, tmp_path: Path) -> None:
    class Stubborn(Assembler):
        def __call__(self, body: dict) -> Step:
            self.faulty = True  # leaves a part out every time
            return super().__call__(body)

    with OpenAIStub(respond=Stubborn()) as stub:
        result = plan(stub, "--no-cache", "--repair-plan", "2")
    assert result.exit_code == 1
    assert "repair round 2:" in result.stderr and "repair round 3" not in result.stderr
    rounds = [r.round for r in Run.load(tmp_path / "run.json").repairs]
    assert rounds[0] == 1 and rounds[-1] == 2


@pytest.mark.extra("planners")
def test_a_second_run_is_answered_from_the_llm_cache_and_the_switch_turns_it_off(plan, tmp_path: Path) -> None:
    cache = str(tmp_path / "cache")
    with OpenAIStub(respond=Assembler(faulty=False)) as stub:
        first = plan(stub, "--cache-dir", cache, "-o", "first.json")
        calls = len(stub.requests)
        second = plan(stub, "--cache-dir", cache, "-o", "second.json")
        assert (first.exit_code, second.exit_code) == (0, 0)
        assert calls > 0 and len(stub.requests) == calls  # the second run made no call
        third = plan(stub, "--cache-dir", cache, "--no-llm-cache", "-o", "third.json")
        assert third.exit_code == 0 and len(stub.requests) == 2 * calls
    assert any(Path(cache, "llm").rglob("*.json"))


def _run(*paths: str) -> Run:
    """A run whose tree is LOAD > (PlanAssembly > (AssembleParts > (Pick, Place)), Report)."""
    pick, place = TaskNode(task="Pick", status="leaf"), TaskNode(task="Place", status="leaf")
    mount = TaskNode(task="AssembleParts", status="expanded", children=[pick, place])
    planning = TaskNode(task="PlanAssembly", status="expanded", children=[mount])
    report = TaskNode(task="ReportCompletion", status="leaf")
    root = TaskNode(task="LOAD", status="expanded", children=[planning, report])
    return Run(
        kb_hash="x", problem="p", llm="m", tree=[root], repairs=[{"round": 1, "node": p, "findings": []} for p in paths]
    )


class _Report:
    def __init__(self, *findings: Finding) -> None:
        self.findings = findings


def _finding(step: int | None = None, node: str | None = None, goal: str | None = None) -> Finding:
    facts = {"goal": goal} if goal else {}
    return Finding(Diagnostic("TN701", "bad"), step=step, node=node, facts=facts)


def test_a_step_is_charged_to_its_parent_and_a_goal_to_the_subtree_that_can_reach_it() -> None:
    context = ProblemContext.named(compile_file(ASSEMBLY).kb, "desk_lamp")
    tree = "LOAD/1:PlanAssembly/1:AssembleParts"
    assert list(responsible(context, _run(), _Report(_finding(step=2)))) == [tree]
    # no subtree of this tree holds PlacePart, the action adding `attached`: the root plans again
    assert list(responsible(context, _run(), _Report(_finding(goal="attached(a, b)")))) == ["LOAD"]


def test_a_node_charged_again_after_its_repair_passes_the_charge_up_and_ancestors_absorb() -> None:
    context = ProblemContext.named(compile_file(ASSEMBLY).kb, "desk_lamp")
    tree = "LOAD/1:PlanAssembly/1:AssembleParts"
    charged = responsible(context, _run(tree), _Report(_finding(step=1), _finding(node="LOAD/1:PlanAssembly")))
    assert list(charged) == ["LOAD/1:PlanAssembly"] and len(charged["LOAD/1:PlanAssembly"]) == 2


def test_the_status_line_shows_nodes_calls_in_flight_and_tokens() -> None:
    line = status_line(Status(3, 5, 2, 1, 2, 7, 12345, 1.25))
    assert line == "3 expanded, 5 actions, 2 to expand, 1 failed | 2 call(s) in flight, 7 made | 12,345 tokens | 1.2 s"


@pytest.mark.extra("planners")
def test_the_verifier_reads_the_runs_own_tree_and_names_its_nodes_as_the_run_does() -> None:
    context = ProblemContext.named(compile_file(ASSEMBLY).kb, "desk_lamp")

    async def go() -> Run:
        run = start_run(context, "offline")
        return await expand(context, run, create_llm("offline", context=context))

    run = asyncio.run(go())
    assert verify_run(context, run, "lamp").valid
    place = run.tree[0].children[3].children[0].children[2]  # the first mount's PlacePart
    assert place.task == "PlacePart"
    place.parameters["onto"] = "shade" if place.parameters["onto"] != "shade" else "bulb"  # breaks the binding
    report = verify_run(context, run, "lamp")
    (mismatch,) = [f for f in report.findings if f.diagnostic.code == "TN709"]
    assert mismatch.node == "LOAD/4:PlanAssembly/1:AssembleParts/3:PlacePart"  # the run's own path (`Run.walk`)
    charged = responsible(context, run, report)
    assert list(charged) == ["LOAD/4:PlanAssembly/1:AssembleParts"]
    (node,) = reopen(run, charged, 1)
    assert node.status == "pending" and "TN709" in [f.code for f in node.feedback]


def test_the_shipped_messages_say_what_the_runtime_always_said() -> None:
    """Requests keep their content, so replay files, the LLM cache and `noisy:` draws stay valid."""
    findings = [Remark(code="TN703", message="step 1 `Pick`: `p` names `x`", help="did you mean `shade`?")]
    findings.append(Remark(message="step 2: expected an object"))
    assert repair_prompt(findings) == (
        "Your reply above cannot be used:\n"
        "- step 1 `Pick`: `p` names `x` (did you mean `shade`?)\n"
        "- step 2: expected an object\n"
        'Answer again with the whole corrected JSON object {"subtask_sequence": [...]} and nothing else.'
    )
    assert feedback_prompt(findings[1:]) == (
        "A symbolic check of the whole plan found these problems in the part of the plan that this task expands to:\n"
        "- step 2: expected an object\n"
        "Plan this task again so that they cannot occur."
    )
