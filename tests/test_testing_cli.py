"""`tnetc test` from the command line: verdicts at their locations, exit codes, JUnit XML, replayed runs."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from click.testing import CliRunner
from test_testing import PACK

from thinknet_dsl.cli import main

ROOT = Path(__file__).parent.parent
ASSEMBLY = ROOT / "examples" / "assembly.tnet"

SUITE = """
test passing {
  problem two
  assert solvable
  assert goal reached
  check  plan contains Pick(mug) Pack(i = "Cup")
  assert steps <= 4
}
test needs_review {
  problem two
  assert solvable
  check  steps < 4
}
test failing {
  problem two
  assert steps >= 10
  check  plan equals { Pick(cup) }
}
"""


@pytest.fixture
def run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.chdir(tmp_path)  # the planner's scratch files stay in here
    runner = CliRunner()
    return lambda *args: runner.invoke(main, ["test", "--no-cache", *args], catch_exceptions=False)


@pytest.fixture
def suite(tmp_path: Path) -> Path:
    path = tmp_path / "pack.tnet"
    path.write_text(PACK.split("test order")[0] + SUITE, encoding="utf-8")
    return path


def line_of(path: Path, text: str) -> int:
    return next(i for i, line in enumerate(path.read_text().splitlines(), 1) if text in line)


@pytest.mark.extra("planners")
def test_exit_codes_tell_passed_failed_review_and_no_tests(run, suite: Path) -> None:
    assert run(str(suite), "-k", "passing").exit_code == 0
    review = run(str(suite), "-k", "needs_review")
    assert review.exit_code == 3
    where = f"{suite.name}:{line_of(suite, 'check  steps < 4')}:"
    assert f"{where}3: REVIEW check steps < 4: the plan has 4 steps, the test allows fewer than 4" in review.stdout
    failed = run(str(suite))
    assert failed.exit_code == 1
    assert f":{line_of(suite, 'assert steps >= 10')}:3: FAIL assert steps >= 10: the plan has 4 steps" in failed.stdout
    assert "3 test(s): 1 passed, 1 failed, 1 need review" in failed.stderr
    none = run(str(suite), "-k", "nothing*")
    assert none.exit_code == 4 and "none of the 3 test(s) matches -k `nothing*`" in none.stderr


def test_a_file_without_tests_and_a_broken_file(run, tmp_path: Path, suite: Path) -> None:
    bare = tmp_path / "bare.tnet"
    bare.write_text(PACK.split("test order")[0], encoding="utf-8")
    empty = run(str(bare))
    assert empty.exit_code == 4 and "the files declare no `test` blocks" in empty.stderr
    broken = tmp_path / "broken.tnet"
    broken.write_text(PACK.split("test order")[0] + "test bad { problem three }\n", encoding="utf-8")
    result = run(str(suite), str(broken))
    assert result.exit_code == 2 and "TN504" in result.output and "No test was run." in result.stderr
    assert run(str(tmp_path / "missing.tnet")).exit_code == 2


@pytest.mark.extra("planners")
def test_junit_xml_is_written_for_ci(run, tmp_path: Path, suite: Path) -> None:
    out = tmp_path / "junit.xml"
    assert run(str(suite), "--junit", str(out)).exit_code == 1
    root = ET.parse(out).getroot()
    cases = {case.get("name"): case for case in root.iter("testcase")}
    assert set(cases) == {"passing", "needs_review", "failing"}
    assert cases["failing"].find("failure") is not None and cases["needs_review"].find("skipped") is not None
    assert root.get("failures") == "1" and root.get("skipped") == "1"
    assert run(str(suite), "--junit", str(tmp_path / "new" / "dir.xml")).exit_code == 1  # the folder is made
    assert ET.parse(tmp_path / "new" / "dir.xml").getroot().get("failures") == "1"
    unwritable = run(str(suite), "--junit", str(out / "dir.xml"))  # under a file: refused before any test runs
    assert unwritable.exit_code == 2 and f"cannot write `{out / 'dir.xml'}`" in unwritable.stderr
    assert "test(s)" not in unwritable.output


@pytest.mark.extra("planners")
def test_a_replayed_run_is_tested_against_its_tree(run, tmp_path: Path, suite: Path) -> None:
    (tmp_path / "runs").mkdir()
    planned = CliRunner().invoke(
        main, ["plan", "--no-cache", str(suite), "--problem", "two", "-o", str(tmp_path / "runs" / "two.json")]
    )
    assert planned.exit_code == 0, planned.output
    replayed = tmp_path / "replayed.tnet"
    tests = """
test from_the_run {
  problem two
  replay "runs/two.json"
  assert solvable
  assert goal reached
  assert expands PackOne
  check  plan contains Pick(box[2])
}
test wrong_problem {
  problem stuck
  replay "runs/two.json"
  assert solvable
}
"""
    replayed.write_text(PACK.split("test order")[0] + tests, encoding="utf-8")
    result = run(str(replayed), "-v")
    assert result.exit_code == 1
    assert "PASS   from_the_run" not in result.stdout and "REVIEW from_the_run  (replayed run `" in result.stdout
    assert "PASS assert expands PackOne: 2 `PackOne` node(s) in the tree (the replayed run)" in result.stdout
    assert "the run is for problem `two`, the test's is `stuck`" in result.stdout
    recorded = json.loads((tmp_path / "runs" / "two.json").read_text(encoding="utf-8"))
    recorded["exchanges"][1]["reply"]["text"] = '{"subtask_sequence": []}'  # replies are validated again
    (tmp_path / "runs" / "two.json").write_text(json.dumps(recorded), encoding="utf-8")
    tampered = run(str(replayed), "-k", "from_the_run")
    assert tampered.exit_code == 1
    assert (
        "FAIL assert solvable: the replayed run is incomplete: node `PackAll/1:PackOne`: its reply was refused: "
        in (tampered.stdout)
    )


@pytest.mark.extra("planners")
def test_the_desk_lamp_test_of_the_assembly_example_passes(run) -> None:
    result = run(str(ASSEMBLY), "-k", "desk_lamp")
    assert result.exit_code == 0, result.output
    assert "PASS   desk_lamp_builds  (reference plan by fast-downward (flat)" in result.stdout


@pytest.mark.extra("planners")
def test_hierarchical_reference_plans_bring_their_own_tree(run) -> None:
    result = run(str(ASSEMBLY), "-k", "desk_lamp", "--hierarchical", "-v")
    assert result.exit_code in (0, 1), result.output  # aries's plans vary in length: 25 or 29 steps
    assert "(reference plan by aries (hierarchical)" in result.stdout
    assert "PASS check expands PlanAssembly: 1 `PlanAssembly` node(s) in the tree (the planner's tree)" in result.stdout


@pytest.mark.extra("planners")
def test_an_unknown_planner_is_a_usage_error(run, suite: Path) -> None:
    result = run(str(suite), "--planner", "nope")
    assert result.exit_code == 2 and "error: no installed planner `nope`" in result.stderr


@pytest.mark.extra("planners")
@pytest.mark.parametrize("mode", ["--flat", "--hierarchical"])
def test_an_invalid_reference_plan_fails_the_test_naming_planner_and_step(
    run, monkeypatch: pytest.MonkeyPatch, mode: str
) -> None:
    """The planner returns its real plan less its first step: the test cannot run, and says why."""
    from test_solve import first_fault, planner_returning, without_step

    from thinknet_dsl.compiler import compile_file

    change = without_step(0)
    returned = planner_returning(monkeypatch, change)
    result = run(str(ASSEMBLY), "-k", "desk_lamp", mode)
    assert result.exit_code == 1, result.output
    bad = change(returned[0])
    step, predicate = first_fault(compile_file(ASSEMBLY).kb, "desk_lamp", bad["subtask_sequence"])
    action = bad["subtask_sequence"][step - 1]["action"]
    said = f"`{bad['planner']}` returned an invalid plan for `desk_lamp`: step {step} `{action}"
    assert f"FAIL the test could not run: {said}" in result.stdout, result.output
    assert predicate in result.stdout and "Traceback" not in result.output
