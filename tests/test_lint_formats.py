"""`tnetc lint`'s output formats on the fixture of tests/data/lint: hand-written snapshots, SARIF
checked by Microsoft's validator (with GitHub's ingestion rules) and the SARIF schema, and the
GitHub workflow commands' escaping and limits."""

from __future__ import annotations

import json
import shutil
import subprocess
from importlib import metadata
from pathlib import Path

import jsonschema
import pytest
from click.testing import CliRunner

from thinknet_dsl.cli import main
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.diagnostics.codes import CODES
from thinknet_dsl.lint.github import annotation, annotations, escape_data, escape_property
from thinknet_dsl.lint.reference import explain
from thinknet_dsl.model.ir import Span

FIXTURE = Path(__file__).parent / "data" / "lint"
SNAPSHOTS = FIXTURE / "snapshots"

#: What the fixture's SARIF results must be: rule, level, URI and region (start and end line and column).
RESULTS = [
    ("TN602", "warning", "kb/tidy.tnet", (7, 6, 7, 12)),
    ("TN604", "warning", "kb/tidy.tnet", (12, 20, 12, 29)),
    ("TN304", "warning", "kb/tidy.tnet", (25, 8, 25, 13)),
    ("TN306", "warning", "kb/tidy.tnet", (33, 64, 33, 69)),
    ("TN605", "warning", "kb/tidy.tnet", (33, 64, 33, 69)),
    ("TN606", "note", "kb/tidy.tnet", (35, 12, 35, 47)),
    ("TN600", "warning", "kb/tidy.tnet", (35, 65, 35, 70)),
]
RULE_NAMES = {
    "TN304": "UnreachableTaskWord",
    "TN306": "UnusedSubtask",
    "TN600": "UnusedSuppression",
    "TN602": "SnakeCaseNaming",
    "TN604": "MissingParameterDescription",
    "TN605": "MissingSubtaskDescription",
    "TN606": "OverlongPattern",
}


@pytest.fixture
def lint(monkeypatch: pytest.MonkeyPatch):
    """`tnetc lint --no-cache ARGS` run in the fixture's folder."""
    monkeypatch.chdir(FIXTURE)
    runner = CliRunner()
    return lambda *args: runner.invoke(main, ["lint", "--no-cache", *args], catch_exceptions=False)


@pytest.mark.parametrize("fmt", ["text", "concise", "github"])
def test_the_format_prints_its_snapshot(lint, fmt: str) -> None:
    result = lint("kb", "--format", fmt)
    assert result.exit_code == 0  # warnings and an info only: below the default `fail-on`
    assert result.stdout == (SNAPSHOTS / f"{fmt}.txt").read_text(encoding="utf-8")
    assert result.stderr == "Found 6 warnings, 1 info in 2 file(s); 2 suppressed.\n"


def test_json_prints_its_snapshot_and_nothing_else(lint) -> None:
    result = lint("kb", "--format", "json")
    assert json.loads(result.stdout) == json.loads((SNAPSHOTS / "json.json").read_text(encoding="utf-8"))
    assert result.stderr == ""


def test_json_of_a_clean_file_is_an_empty_list(lint) -> None:
    assert lint("kb/common.tnet", "--format", "json").stdout == "[]\n"


def _sarif(lint, tmp_path: Path, *paths: str) -> dict:
    out = tmp_path / "lint.sarif"
    result = lint(*paths, "--format", "sarif", "-o", str(out))
    assert result.stdout == "" and result.stderr == ""
    return json.loads(out.read_text(encoding="utf-8"))


def test_sarif_results_rules_and_tool(lint, tmp_path: Path) -> None:
    log = _sarif(lint, tmp_path, "kb")
    (run,) = log["runs"]
    assert (log["version"], run["tool"]["driver"]["name"]) == ("2.1.0", "tnetc")
    assert run["tool"]["driver"]["version"] == metadata.version("thinknet-dsl")
    assert run["originalUriBaseIds"] == {"%SRCROOT%": {"uri": FIXTURE.as_uri() + "/"}}
    rules = run["tool"]["driver"]["rules"]
    found = []
    for result in run["results"]:
        (location,) = result["locations"]
        artifact, region = location["physicalLocation"]["artifactLocation"], location["physicalLocation"]["region"]
        assert artifact["uriBaseId"] == "%SRCROOT%"
        assert rules[result["ruleIndex"]]["id"] == result["ruleId"]
        bounds = (region["startLine"], region["startColumn"], region["endLine"], region["endColumn"])
        found.append((result["ruleId"], result["level"], artifact["uri"], bounds))
    assert found == RESULTS
    assert {rule["id"]: rule["name"] for rule in rules} == RULE_NAMES
    for rule in rules:
        assert rule["shortDescription"]["text"] == CODES[rule["id"]].summary
        assert rule["help"]["markdown"] == explain(rule["id"])  # what `tnetc rule` shows
        assert rule["fullDescription"]["text"].endswith(".") and "####" not in rule["fullDescription"]["text"]
    assert run["results"][0]["message"]["text"] == "Type `Drawer` is not snake_case. Rename it `drawer`, and its uses."


def test_sarif_fingerprints_are_distinct_and_survive_moved_lines(
    lint, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    before = _sarif(lint, tmp_path, "kb")["runs"][0]["results"]
    moved = tmp_path / "moved"
    shutil.copytree(FIXTURE / "kb", moved / "kb")
    shutil.copy(FIXTURE / "tnet.toml", moved)
    tidy = moved / "kb" / "tidy.tnet"
    tidy.write_text("\n\n" + tidy.read_text(encoding="utf-8"), encoding="utf-8")
    monkeypatch.chdir(moved)
    after = _sarif(lint, tmp_path, "kb")["runs"][0]["results"]
    prints = [r["partialFingerprints"]["tnetc/v1"] for r in before]
    assert len(set(prints)) == len(prints)
    assert [r["partialFingerprints"]["tnetc/v1"] for r in after] == prints
    assert [r["locations"][0]["physicalLocation"]["region"]["startLine"] for r in after] == [
        bounds[0] + 2 for *_, bounds in RESULTS
    ]


def test_sarif_passes_microsofts_validator_with_githubs_rules(lint, tmp_path: Path, node_modules: Path) -> None:
    broken = tmp_path / "broken.tnet"  # an error, in a file outside the working directory
    broken.write_text('domain broken "b"\ntask Tidy { subtasks Stwo; sequence Stwo }\nmanager Tidy\n', encoding="utf-8")
    log = _sarif(lint, tmp_path, "kb", str(broken))
    assert {r["level"] for r in log["runs"][0]["results"]} == {"error", "warning", "note"}
    (schema_file,) = node_modules.glob("@microsoft/sarif-multitool-*/sarif-2.1.0.json")
    schema = json.loads(schema_file.read_text(encoding="utf-8"))
    jsonschema.validators.validator_for(schema)(schema).validate(log)  # the validator does not report these
    checked = tmp_path / "validation.sarif"
    # `.bin/sarif-multitool` runs the tool through a shell: the `;` list is quoted for it.
    command = [str(node_modules / ".bin" / "sarif-multitool"), "validate", str(tmp_path / "lint.sarif")]
    command += ["--rule-kind", '"Sarif;Gh"', "-o", str(checked), "--log", "ForceOverwrite"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    findings = json.loads(checked.read_text(encoding="utf-8"))["runs"][0]["results"]
    errors = [f["message"] for f in findings if f.get("level", "warning") == "error"]
    assert errors == [], done.stdout
    # the one warning: no `informationUri`, as the project has no home page yet
    assert {f["ruleId"] for f in findings} <= {"SARIF2005"}, done.stdout


def test_github_escapes_data_and_properties_as_the_toolkit_does() -> None:
    assert escape_data("50% done\r\nnext: a,b") == "50%25 done%0D%0Anext: a,b"
    assert escape_property("C:\\kb,v2%.tnet\n") == "C%3A\\kb%2Cv2%25.tnet%0A"
    finding = Diagnostic("TN306", "100% sure: a, b", Span("dir,1/a:b.tnet", 3, 2, 5, 4))
    assert annotation(finding) == "::warning file=dir%2C1/a%3Ab.tnet,line=3,endLine=5,title=TN306::100%25 sure: a, b\n"


def test_github_shows_ten_of_each_type_and_lists_the_rest() -> None:
    def finding(code: str, line: int) -> Diagnostic:
        return Diagnostic(code, f"finding {line}", Span("kb.tnet", line, 1, line, 2))

    found = [finding("TN306", line) for line in range(1, 13)] + [finding("TN201", 20), finding("TN606", 21)]
    lines = annotations(found).splitlines()
    assert [line.split(" ")[0] for line in lines[:12]] == ["::warning"] * 10 + ["::error", "::notice"]
    assert lines[12:] == [
        "tnetc: GitHub shows 10 annotations of each type per step; 2 warning(s) more:",
        "kb.tnet:11:1: TN306 [warning] finding 11",
        "kb.tnet:12:1: TN306 [warning] finding 12",
    ]
