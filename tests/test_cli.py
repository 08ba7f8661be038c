"""The `tnetc` command line: outputs, files written and exit codes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner
from snippets import BROKEN

from thinknet_dsl.cli import main

ROOT = Path(__file__).parent.parent
ASSEMBLY = ROOT / "examples" / "assembly.tnet"
REFERENCE = ROOT.parent / "shared" / "reference" / "think_net_prompt" / "planner_LOAD.json"


@pytest.fixture
def run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()

    def invoke(*args: str):
        return runner.invoke(main, list(args), catch_exceptions=False)

    return invoke


def write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def test_check_clean_example_exits_0(run) -> None:
    result = run("check", "--no-cache", str(ASSEMBLY))
    assert result.exit_code == 0, result.output
    assert "error" not in result.stdout


def test_check_reports_located_errors_with_caret_and_help(run, tmp_path: Path) -> None:
    write(tmp_path / "kb.tnet", BROKEN)
    result = run("check", "--no-cache", "kb.tnet")
    assert result.exit_code == 1
    lines = result.stdout.splitlines()
    header = next(line for line in lines if line.startswith("kb.tnet:6:12: TN201"))
    assert "`PickPrt`" in header
    at = lines.index(header)
    assert lines[at + 2] == "6 |   subtasks PickPrt"
    assert lines[at + 3] == "  |            ^^^^^^^"
    assert "did you mean `PickPart`?" in lines[at + 4]
    assert "error" in result.stderr


def test_check_concise_and_json_formats(run, tmp_path: Path) -> None:
    write(tmp_path / "kb.tnet", BROKEN)
    concise = run("check", "--no-cache", "--format", "concise", "kb.tnet")
    assert concise.exit_code == 1
    assert all(line.startswith("kb.tnet:") for line in concise.stdout.splitlines())
    rows = json.loads(run("check", "--no-cache", "--format", "json", "kb.tnet").stdout)
    first = next(r for r in rows if r["code"] == "TN201")
    assert first["span"] == {"file": "kb.tnet", "line": 6, "column": 12, "end_line": 6, "end_column": 19}
    assert first["severity"] == "error" and first["name"] == "undefined-task-word"


def test_check_missing_file_is_a_usage_error(run) -> None:
    result = run("check", "--no-cache", "absent.tnet")
    assert result.exit_code == 2
    assert "absent.tnet" in result.stdout
    assert "Traceback" not in result.output


def test_check_uses_and_refreshes_the_cache(run, tmp_path: Path, own_user_cache: Path) -> None:
    kb = write(tmp_path / "kb.tnet", BROKEN)
    assert run("check", "kb.tnet").exit_code == 1
    assert any((own_user_cache / "tnetc").glob("*.diagnostics.json"))
    assert not (tmp_path / ".tnetc_cache").exists()  # the working tree is left alone
    assert run("check", "kb.tnet").exit_code == 1
    write(kb, BROKEN.replace("PickPrt", "PickPart"))
    assert run("check", "kb.tnet").exit_code == 0


def test_compile_prompt_and_schema(run, tmp_path: Path) -> None:
    result = run(
        "compile", "--no-cache", str(ASSEMBLY), "-t", "prompt", "-t", "schema", "--problem", "solar_car", "-o", "out"
    )
    assert result.exit_code == 0, result.output
    out = tmp_path / "out"
    tasks = {"LOAD", "PlanAssembly", "AssembleParts"}
    assert {p.name.split(".")[0] for p in out.glob("*.schema.json")} == tasks
    assert {p.name.split(".")[0] for p in out.glob("*.prompt.txt")} == tasks
    thinknet = json.loads((out / "AssembleParts.json").read_text(encoding="utf-8"))
    assert list(thinknet) == [
        "task",
        "introduction",
        "task_parameters",
        "possible_subtasks",
        "subtask_descriptions",
        "subtask_parameters",
        "possible_subtask_sequences",
    ]
    schema = json.loads((out / "AssembleParts.schema.json").read_text(encoding="utf-8"))
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"


def test_compile_refuses_a_knowledge_base_with_errors(run, tmp_path: Path) -> None:
    write(tmp_path / "kb.tnet", BROKEN)
    result = run("compile", "--no-cache", "kb.tnet", "-o", "out")
    assert result.exit_code == 1
    assert "Nothing was written" in result.stderr
    assert not (tmp_path / "out").exists()


def test_compile_unknown_target_and_problem_suggest_names(run) -> None:
    result = run("compile", "--no-cache", str(ASSEMBLY), "-t", "promt", "-o", "out")
    assert result.exit_code == 2 and "did you mean `prompt`?" in result.stderr
    result = run("compile", "--no-cache", str(ASSEMBLY), "-t", "schema", "--problem", "solar_cra", "-o", "out")
    assert result.exit_code == 2 and "did you mean `solar_car`?" in result.stderr


def test_compile_json_target_round_trips_through_the_ir_schema(run, tmp_path: Path) -> None:
    from thinknet_dsl.model.ir import KnowledgeBase

    assert run("compile", "--no-cache", str(ASSEMBLY), "-t", "json", "-o", "out").exit_code == 0
    (written,) = (tmp_path / "out").glob("*.ir.json")
    kb = KnowledgeBase.model_validate_json(written.read_text(encoding="utf-8"))
    assert "PlanAssembly" in kb.tasks and kb.tasks["PlanAssembly"].span.line > 1
    schema = json.loads(run("schema").stdout)
    assert "KnowledgeBase" in schema["title"]


def test_compile_broken_user_template_is_a_clear_error(run, tmp_path: Path) -> None:
    templates = tmp_path / "templates"
    templates.mkdir()
    write(templates / "task.j2", "{% extends '_base.j2' %}\n{% block goal %}{{ nope }}{% endblock %}\n")
    result = run("compile", "--no-cache", str(ASSEMBLY), "--templates", str(templates), "-o", "out")
    assert result.exit_code == 1
    assert "task.j2" in result.stderr and "nope" in result.stderr
    assert "Traceback" not in result.output


@pytest.mark.skipif(not REFERENCE.exists(), reason="the paper's knowledge base is not in ../shared")
def test_import_the_paper_knowledge_base_then_check_and_compile(run, tmp_path: Path) -> None:
    result = run("import", str(REFERENCE), "-o", "planner_LOAD.tnet")
    assert result.exit_code == 0, result.output
    text = (tmp_path / "planner_LOAD.tnet").read_text(encoding="utf-8")
    assert "task PlanAssembly" in text and "装配" in text
    check = run("check", "--no-cache", "--format", "json", "planner_LOAD.tnet")
    assert check.exit_code == 0
    assert all(row["severity"] != "error" for row in json.loads(check.stdout))
    assert run("compile", "--no-cache", "planner_LOAD.tnet", "-o", "out").exit_code == 0
    assert (tmp_path / "out" / "PlanAssembly.prompt.txt").exists()
    assert run("compile", "--no-cache", "planner_LOAD.tnet", "-t", "thinknet-kb", "-o", "kb").exit_code == 0
    exported = json.loads((tmp_path / "kb" / "planner_LOAD.json").read_text(encoding="utf-8"))
    original = json.loads(REFERENCE.read_text(encoding="utf-8"))
    assert list(exported) == list(original)


def test_import_invalid_json_is_located(run, tmp_path: Path) -> None:
    write(tmp_path / "bad.json", '{"A": {"isFunc": true,,}}')
    result = run("import", "bad.json", "-o", "bad.tnet")
    assert result.exit_code == 1
    assert "bad.json:1:23: TN007" in result.stdout
    assert not (tmp_path / "bad.tnet").exists()


def test_graph_mermaid_and_dot(run) -> None:
    mermaid = run("graph", "--no-cache", str(ASSEMBLY)).stdout
    assert mermaid.startswith("flowchart TD")
    assert "PlanAssembly ==>|recurses| PlanAssembly" in mermaid
    assert "LOAD --> LocateParts" in mermaid
    assert "LocateParts -.->|then| PickParts" in mermaid
    dot = run("graph", "--no-cache", "--format", "dot", str(ASSEMBLY)).stdout
    assert dot.startswith('digraph "assembly"') and dot.rstrip().endswith("}")
    assert '"PlanAssembly" -> "PlanAssembly" [penwidth=2.5' in dot


def test_installed_console_script_runs_without_traceback(tmp_path: Path) -> None:
    """The real entry point in a fresh process, on junk input."""
    junk = tmp_path / "junk.tnet"
    junk.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")
    env = {**os.environ, "TNETC_NO_CACHE": "1"}
    done = subprocess.run(
        [sys.executable, "-m", "thinknet_dsl.cli", "check", str(junk)],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    assert done.returncode == 1
    assert "binary file" in done.stdout and "Traceback" not in done.stderr
