"""`--structured` on `tnetc plan` and `tnetc eval`: a server that refuses `json_schema` is found out
and remembered with no flag; a named dialect goes out as it is."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner
from openai_stub import OpenAIStub, Step, dialect_of, reply, taking
from snippets import ROUTED

from thinknet_dsl.cli import main

ROOT = Path(__file__).parent.parent
ASSEMBLY = ROOT / "examples" / "assembly.tnet"
TOP = json.dumps({"subtask_sequence": [{"action": "Sub", "parameters": {}}]})
SUB = json.dumps({"subtask_sequence": [{"action": "Act", "parameters": {}}]})


@pytest.fixture(autouse=True)
def no_env(monkeypatch):
    for name in ("TNETC_LLM_API_KEY", "OPENAI_API_KEY", "TNETC_LLM_BASE_URL", "TNETC_NO_CACHE"):
        monkeypatch.delenv(name, raising=False)


def tnetc(folder: Path, *args: str, base_url: str) -> subprocess.CompletedProcess:
    """`tnetc ARGS` in `folder` as a user runs it (its stderr as a terminal would show it), against `base_url`."""
    env = {**os.environ, "TNETC_LLM_BASE_URL": base_url, "PYTHONPATH": os.pathsep.join(sys.path)}
    command = [sys.executable, "-m", "thinknet_dsl.cli", *args]
    return subprocess.run(command, capture_output=True, text=True, cwd=folder, env=env, timeout=120, check=False)


def answers_from(*run_files: Path):
    """A `respond` answering each prompt as the runs in `run_files` answered it."""
    exchanges = [e for file in run_files for e in json.loads(file.read_text(encoding="utf-8"))["exchanges"]]
    by_prompt = {json.dumps(e["messages"]): e["reply"]["text"] for e in exchanges}

    def then(body) -> Step:
        return reply(by_prompt[json.dumps(body["messages"])])

    return then


@pytest.mark.extra("planners")
def test_plan_with_no_flag_falls_back_by_itself_plans_and_remembers(tmp_path: Path) -> None:
    """The issue's server: llama-cpp-python refuses `json_schema` (HTTP 500) and takes `json_object` + `schema`."""
    plan = ["plan", "--no-cache", str(ASSEMBLY), "--problem", "desk_lamp", "--llm", "openai:m", "--no-llm-cache"]
    offline = tnetc(tmp_path, *plan[:5], "-o", "offline.json", base_url="http://127.0.0.1:9/v1")
    assert offline.returncode == 0, offline.stderr
    with OpenAIStub(respond=taking("json_object+schema", then=answers_from(tmp_path / "offline.json"))) as stub:
        first = tnetc(tmp_path, *plan, base_url=stub.base_url)
        assert first.returncode == 0, first.stderr
        assert "is valid for problem `desk_lamp`" in first.stderr
        line = f"server at {stub.base_url} refused json_schema; using json_object+schema (remembered)"
        assert [text for text in first.stderr.splitlines() if "refused" in text] == [line]
        sent = [dialect_of(r.body) for r in stub.requests]
        assert sent[0] == "json_schema" and sent.count("json_object+schema") == 6  # one call per task node
        assert set(sent) == {"json_schema", "json_object+schema"}
        saved = json.loads((tmp_path / "run.json").read_text(encoding="utf-8"))
        assert all(e["reply"]["meta"]["dialect"] == "json_object+schema" for e in saved["exchanges"])
        stub.requests.clear()
        again = tnetc(tmp_path, *plan, base_url=stub.base_url)
    assert again.returncode == 0, again.stderr
    assert [dialect_of(r.body) for r in stub.requests] == ["json_object+schema"] * 6  # nothing refused
    assert "refused" not in again.stderr


@pytest.fixture
def run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "kb.tnet").write_text(ROUTED, encoding="utf-8")
    runner = CliRunner()
    return lambda *args: runner.invoke(main, list(args), catch_exceptions=False)


def test_plan_sends_the_dialect_named(run) -> None:
    with OpenAIStub([reply(TOP), reply(SUB)]) as stub:
        result = run("plan", "--no-cache", "kb.tnet", "--problem", "p", "--llm", "openai:m", "--base-url",
                     stub.base_url, "--structured", "guided")  # fmt: skip
    assert result.exit_code == 0, result.output
    assert [dialect_of(r.body) for r in stub.requests] == ["guided", "guided"]
    assert all("guided_grammar" in r.body for r in stub.requests)  # each request carries its node's grammar


def test_json_mode_is_structured_json_and_says_it_is_deprecated(run) -> None:
    with OpenAIStub([reply(TOP), reply(SUB)]) as stub:
        args = ["plan", "--no-cache", "kb.tnet", "--problem", "p", "--llm", "openai:m", "--base-url", stub.base_url]
        result = run(*args, "--json-mode")
        assert result.exit_code == 0, result.output
        assert "--json-mode is deprecated: use --structured json." in result.stderr
        assert [r.body["response_format"] for r in stub.requests] == [{"type": "json_object"}] * 2
        contradiction = run(*args, "--json-mode", "--structured", "grammar")
    assert contradiction.exit_code == 2 and "--json-mode contradicts --structured grammar" in contradiction.stderr
    assert len(stub.requests) == 2


def test_a_dialect_for_a_backend_without_dialects_is_a_clear_error(run) -> None:
    result = run("plan", "--no-cache", "kb.tnet", "--problem", "p", "--structured", "json")
    assert result.exit_code == 2 and "`offline` takes no option structured" in result.stderr


def test_eval_sends_the_dialect_named(run) -> None:
    with OpenAIStub([reply(TOP), reply(SUB)], respond=taking("json_object+schema")) as stub:
        result = run("eval", "--no-cache", "kb.tnet", "--llm", "openai:m", "--base-url", stub.base_url,
                     "--no-simulate", "--structured", "json_object+schema")  # fmt: skip
    assert result.exit_code == 0, result.output
    assert [dialect_of(r.body) for r in stub.requests] == ["json_object+schema"] * 2


@pytest.mark.extra("planners")
def test_eval_over_several_problems_finds_the_dialect_once(tmp_path: Path) -> None:
    problems = ("desk_lamp", "solar_car")
    for problem in problems:
        offline = ["plan", "--no-cache", str(ASSEMBLY), "--problem", problem, "-o", f"{problem}.json"]
        assert tnetc(tmp_path, *offline, base_url="http://127.0.0.1:9/v1").returncode == 0
    answers = answers_from(*(tmp_path / f"{problem}.json" for problem in problems))
    with OpenAIStub(respond=taking("json_object+schema", then=answers)) as stub:
        done = tnetc(tmp_path, "eval", "--no-cache", str(ASSEMBLY), "--llm", "openai:m", "--no-simulate",
                     base_url=stub.base_url)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "| `openai:m` | **all** | 2 | 100.0 % |" in done.stdout  # both runs planned, every reply fitting
    said = [line for line in done.stderr.splitlines() if "refused" in line]
    assert said == [f"server at {stub.base_url} refused json_schema; using json_object+schema (remembered)"]


def test_a_planner_group_with_its_own_model_starts_from_what_the_manager_found(run, caplog) -> None:
    with OpenAIStub([reply(TOP), reply(SUB)], respond=taking("json")) as stub:
        result = run("plan", "--no-cache", "kb.tnet", "--problem", "p", "--llm", "openai:big-model", "--base-url",
                     stub.base_url)  # fmt: skip
    assert result.exit_code == 0, result.output
    sent = [(r.body["model"], dialect_of(r.body)) for r in stub.requests]
    assert sent[-2:] == [("big-model", "json"), ("small-model", "json")]  # the group's model: nothing refused
    assert {dialect for _, dialect in sent[:-2]} == {"json_schema", "json_object+schema", "grammar", "guided"}
    said = [r.getMessage() for r in caplog.records if "refused" in r.getMessage()]
    assert said == [
        f"server at {stub.base_url} refused json_schema, json_object+schema, grammar, guided; using json (remembered)"
    ]
