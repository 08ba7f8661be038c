"""`tnetc plan`: the runtime from the command line, offline and against a loopback server."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner
from openai_stub import OpenAIStub, reply
from snippets import ROUTED

from thinknet_dsl.cli import main
from thinknet_dsl.compiler import compile_file

ROOT = Path(__file__).parent.parent
ASSEMBLY = ROOT / "examples" / "assembly.tnet"
KEY = "sk-test-plan-0123456789abcdefghij"


@pytest.fixture
def run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()
    return lambda *args: runner.invoke(main, list(args), catch_exceptions=False)


@pytest.mark.extra("planners")
def test_offline_plans_the_desk_lamp_to_a_verified_plan(run, tmp_path: Path) -> None:
    result = run("plan", "--no-cache", str(ASSEMBLY), "--problem", "desk_lamp", "--show", "sequence")
    assert result.exit_code == 0, result.output
    steps = result.stdout.splitlines()
    assert len(steps) == 21 and steps[0].endswith("LocateParts(parts=[])  [camera]") and "ReportCompletion" in steps[-1]
    assert "not an LLM" in result.stderr and "is valid for problem `desk_lamp`" in result.stderr
    saved = json.loads((tmp_path / "run.json").read_text(encoding="utf-8"))
    assert saved["problem"] == "desk_lamp" and saved["tree"][0]["task"] == "LOAD"
    assert len(saved["exchanges"]) == 6  # one call per task node: LOAD, PlanAssembly, four AssembleParts


@pytest.mark.extra("planners")
def test_resume_of_a_finished_run_makes_no_call(run, tmp_path: Path) -> None:
    assert run("plan", "--no-cache", str(ASSEMBLY), "--problem", "desk_lamp").exit_code == 0
    before = json.loads((tmp_path / "run.json").read_text(encoding="utf-8"))
    with OpenAIStub() as stub:  # any call would reach this server and fail the plan
        result = run(
            "plan",
            "--no-cache",
            str(ASSEMBLY),
            "--problem",
            "desk_lamp",
            "--resume",
            "--llm",
            "openai:m",
            "--base-url",
            stub.base_url,
        )
    assert result.exit_code == 0, result.output
    assert stub.requests == []
    assert json.loads((tmp_path / "run.json").read_text(encoding="utf-8"))["exchanges"] == before["exchanges"]


def test_a_model_that_never_answers_validly_fails_cleanly_and_keeps_the_transcript(
    run, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("TNETC_LLM_API_KEY", KEY)
    bad = json.dumps({"subtask_sequence": [{"action": "Teleport", "parameters": {}}]})
    with OpenAIStub(default=reply(bad)) as stub:
        result = run(
            "plan",
            "--no-cache",
            str(ASSEMBLY),
            "--problem",
            "desk_lamp",
            "--llm",
            "openai:m",
            "--base-url",
            stub.base_url,
            "--retries",
            "1",
        )
    assert result.exit_code == 1
    assert "node `LOAD` failed" in result.stderr and "Teleport" in result.stderr
    assert stub.requests[0].headers.get("authorization") == f"Bearer {KEY}"
    text = (tmp_path / "run.json").read_text(encoding="utf-8")
    assert len(json.loads(text)["exchanges"]) == 2  # the first try and one repair, both kept
    assert KEY not in text and KEY not in result.output


def test_unknown_problem_and_backend_are_usage_errors(run) -> None:
    result = run("plan", "--no-cache", str(ASSEMBLY), "--problem", "desk_lamb")
    assert result.exit_code == 2 and "did you mean `desk_lamp`?" in result.stderr
    result = run("plan", "--no-cache", str(ASSEMBLY), "--problem", "desk_lamp", "--llm", "opnai:m")
    assert result.exit_code == 2 and "opnai" in result.stderr


@pytest.mark.extra("planners")
def test_the_plan_binds_every_step_to_a_capable_robot(run, tmp_path: Path) -> None:
    result = run("plan", "--no-cache", str(ASSEMBLY), "--problem", "desk_lamp", "--show", "sequence")
    assert result.exit_code == 0, result.output
    robots = {line.split()[1].split("(")[0]: line.rsplit("[", 1)[1].rstrip("]") for line in result.stdout.splitlines()}
    assert robots["IdentifyPart"] == "camera" and robots["PlacePart"] == "arm"
    allocation = json.loads((tmp_path / "run.json").read_text(encoding="utf-8"))["allocation"]
    assert len(allocation) == 21 and all(step["robot"] in ("arm", "camera") for step in allocation)


def test_a_planner_group_with_its_own_model_gets_its_nodes(run, tmp_path: Path) -> None:
    (tmp_path / "kb.tnet").write_text(ROUTED, encoding="utf-8")
    top = json.dumps({"subtask_sequence": [{"action": "Sub", "parameters": {}}]})
    sub = json.dumps({"subtask_sequence": [{"action": "Act", "parameters": {}}]})
    with OpenAIStub([reply(top), reply(sub)]) as stub:
        result = run(
            "plan", "--no-cache", "kb.tnet", "--problem", "p", "--llm", "openai:big-model", "--base-url", stub.base_url
        )
    assert result.exit_code == 0, result.output
    assert [r.body["model"] for r in stub.requests] == ["big-model", "small-model"]


def test_offline_without_the_planners_says_what_to_install(tmp_path: Path) -> None:
    import subprocess
    import sys

    code = (
        "import sys; sys.modules['unified_planning'] = None; from thinknet_dsl.cli import main; "
        f"sys.argv = ['tnetc', 'plan', '--no-cache', {str(ASSEMBLY)!r}, '--problem', 'desk_lamp']; main()"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, check=False)
    assert done.returncode == 2
    assert "pip install 'thinknet-dsl[planners]'" in done.stderr and "Traceback" not in done.stderr


TELEPORT = json.dumps({"subtask_sequence": [{"action": "Teleport", "parameters": {}}]})


def _plan_with(run, stub: OpenAIStub, *args: str):
    common = ["plan", "--no-cache", str(ASSEMBLY), "--problem", "desk_lamp", "--llm", "openai:m"]
    return run(*common, "--base-url", stub.base_url, *args)


def test_a_failed_nodes_findings_keep_their_code_and_span_in_the_run_file_and_on_stderr(
    run, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("TNETC_LLM_API_KEY", KEY)
    with OpenAIStub(default=reply(TELEPORT)) as stub:
        result = _plan_with(run, stub, "--retries", "0")
    assert result.exit_code == 1
    load = compile_file(ASSEMBLY).kb.tasks["LOAD"]
    root = json.loads((tmp_path / "run.json").read_text(encoding="utf-8"))["tree"][0]
    assert root["status"] == "failed"
    first = root["findings"][0]
    assert first["code"] == "TN706" and first["span"] == load.span.model_dump() and first["help"] is None
    assert first["message"] == "node `LOAD` (after 1 attempts): step 1: `Teleport` is not a possible subtask of " + (
        "`LOAD` (possible: `LocateParts`, `PickParts`, `ClassifyParts`, `PlanAssembly`, `FinalCheck`, "
        "`ReportCompletion`)"
    )
    exchange = json.loads((tmp_path / "run.json").read_text(encoding="utf-8"))["exchanges"][0]
    assert [f["code"] for f in exchange["findings"]] == ["TN706", "TN706"]  # no such subtask; no pattern fits
    # on stderr: the summary line, then each coded finding at its `.tnet` line with the line quoted
    assert "node `LOAD` failed: node `LOAD` (after 1 attempts): step 1: `Teleport`" in result.stderr
    assert f"{load.span}: TN706 [error] node `LOAD` (after 1 attempts): step 1: `Teleport`" in result.stderr
    assert f"{load.span.line} | task LOAD(" in result.stderr


def test_a_user_repair_template_is_the_repair_prompt_the_model_receives(
    run, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("TNETC_LLM_API_KEY", KEY)
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "repair.j2").write_text(
        "FIX {{ findings | length }}:\n"
        "{% for f in findings %}{{ f.code }} at {{ f.span }}: {{ f.message }}\n{% endfor %}",
        encoding="utf-8",
    )
    with OpenAIStub(default=reply(TELEPORT)) as stub:
        result = _plan_with(run, stub, "--retries", "1", "--templates", str(folder))
    assert result.exit_code == 1 and len(stub.requests) == 2
    span = compile_file(ASSEMBLY).kb.tasks["LOAD"].span
    first, repair = stub.requests[0].body["messages"], stub.requests[1].body["messages"]
    assert [m["role"] for m in repair] == ["user", "assistant", "user"] and repair[0] == first[0]
    lines = repair[2]["content"].splitlines()
    assert lines[0] == "FIX 2:" and lines[1].startswith(f"TN706 at {span}: step 1: `Teleport` is not a possible")
    assert lines[2].startswith("TN706 at ") and "does not fit a pattern of `LOAD`" in lines[2]
    saved = json.loads((tmp_path / "run.json").read_text(encoding="utf-8"))["exchanges"][1]["messages"][2]
    assert saved["content"] == repair[2]["content"]  # the run file records what was sent


def test_a_repair_template_that_fails_is_a_located_error(run, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("TNETC_LLM_API_KEY", KEY)
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "repair.j2").write_text("Wrong:\n{{ finding.code }}\n", encoding="utf-8")
    with OpenAIStub(default=reply(TELEPORT)) as stub:
        result = _plan_with(run, stub, "--retries", "1", "--templates", str(folder))
    assert result.exit_code == 1 and len(stub.requests) == 1 and "Traceback" not in result.stderr
    assert f"{folder / 'repair.j2'}:2: 'finding' is undefined; templates receive findings" in result.stderr
    assert "the run so far is saved in `run.json`" in result.stderr


@pytest.mark.extra("planners")
def test_a_planning_run_builds_the_problems_object_index_once(run, monkeypatch: pytest.MonkeyPatch) -> None:
    from thinknet_dsl.verify import objects

    built = []
    index = objects.Objects.__init__

    def counted(self, *args, **kwargs) -> None:
        built.append(args[1].name)
        index(self, *args, **kwargs)

    monkeypatch.setattr(objects.Objects, "__init__", counted)
    result = run("plan", "--no-cache", str(ASSEMBLY), "--problem", "desk_lamp")
    assert result.exit_code == 0, result.output
    assert "is valid for problem `desk_lamp`" in result.stderr  # validated, decomposed offline, verified
    assert built == ["desk_lamp"]  # validator, offline decomposition, verifier: one index
