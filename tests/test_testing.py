"""`tnetc test`'s logic: each expectation against hand-made plans, reference plans from the planner, JUnit XML."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from conftest import knowledge_base

from thinknet_dsl.model import ir
from thinknet_dsl.testing.junit import junit_xml
from thinknet_dsl.testing.run import (
    ExpectationResult,
    Options,
    Subject,
    TestResult,
    check_expectation,
    run_test,
    selected,
)
from thinknet_dsl.verify.plan import Node, Step
from thinknet_dsl.verify.problem import ProblemContext

PACK = """
domain pack "Packing items."
type item
predicate hand_empty "the hand is empty"
predicate holding(i: item "the item") "the hand holds i"
predicate packed(i: item "the item") "i is packed"
action Pick(i: item "the item to pick") {
  requires hand_empty
  effect   holding(i), not hand_empty
}
action Pack(i: item "the item to pack", note: text = "carefully" "how to pack it") {
  requires holding(i)
  effect   packed(i), hand_empty, not holding(i)
}
task PackOne(i: item "the item") {
  subtasks Pick "take it", Pack "pack it"
  sequence Pick(i) Pack(i)
}
task PackAll(what: text "what to pack") {
  subtasks PackOne "pack one item"
  sequence PackOne+
}
manager PackAll
problem two {
  objects { cup: item "a cup" aka "mug"; box: item[2] "a box" }
  init { hand_empty }
  goal { packed(cup), packed(box[1]) }
  task PackAll(what = "the cup and the first box")
}
problem stuck {
  objects { cup: item "a cup" }
  goal { packed(cup) }
  task PackAll(what = "the cup")
}
test order {
  problem two
  check  plan contains Pick(mug) Pack(i = "Cup") Pick(box[1])
  assert plan contains Pack(cup, note = "carefully") Pack(box[1])
  check  plan contains Pick(box[2])
  assert plan contains Pack(cup) Pick(cup)
}
test exact {
  problem two
  assert plan equals { Pick(cup) Pack(cup) Pick("Box 1") Pack(box_1) }
  check  plan equals { Pick(cup) Pack(cup) }
  assert plan equals { Pick(cup) Pick(box[1]) Pack(cup) Pack(box[1]) }
}
test sizes {
  problem two
  assert steps <= 4
  assert steps < 4
  check  steps >= 5
  check  steps == 4
  assert steps > 3
}
test goals {
  problem two
  assert goal reached
  assert solvable
}
test tree {
  problem two
  check expands PackOne
  check expands PackAll
}
test unsolvable {
  problem stuck
  assert solvable
  check  goal reached
  check  steps <= 3
  check  expands PackOne
}
"""

GOOD = (
    Step("Pick", {"i": "cup"}),
    Step("Pack", {"i": "cup"}),
    Step("Pick", {"i": "box_1"}),
    Step("Pack", {"i": "box_1", "note": "carefully"}),
)


@pytest.fixture(scope="module")
def pack(tmp_path_factory: pytest.TempPathFactory) -> ir.KnowledgeBase:
    return knowledge_base(tmp_path_factory, "pack", PACK)


def verdicts(kb: ir.KnowledgeBase, test: str, subject: Subject) -> list[ExpectationResult]:
    return [check_expectation(ProblemContext(kb, kb.problems["two"]), subject, e) for e in kb.tests[test].expectations]


def test_contains_finds_calls_in_order_with_gaps_and_any_name_of_an_object(pack: ir.KnowledgeBase) -> None:
    alias, default, absent, backwards = verdicts(pack, "order", Subject("hand-made", GOOD))
    assert alias.passed and alias.detail == "at steps 1, 2, 3"  # "mug" and "Cup" are the cup
    assert default.passed and default.detail == "at steps 2, 4"  # box_1's note is the default, given or not
    assert not absent.passed and absent.outcome == "review"
    assert (
        "no `Pick(i=box_2)`" in absent.detail
        and "its `Pick` steps: 1 `Pick(i=cup)`, 3 `Pick(i=box_1)`" in absent.detail
    )
    assert not backwards.passed and backwards.outcome == "fail"
    assert "no `Pick(i=cup)` after step 2 `Pack(i=cup)`" in backwards.detail
    assert "call 2 of 2; it occurs only earlier, at step 1" in backwards.detail


def test_a_wrong_parameter_does_not_match(pack: ir.KnowledgeBase) -> None:
    noted = (GOOD[0], Step("Pack", {"i": "cup", "note": "roughly"}), *GOOD[2:])
    _, default, _, _ = verdicts(pack, "order", Subject("hand-made", noted))
    assert not default.passed and default.detail.startswith(
        "the plan has no `Pack(i=cup, note=carefully)` (call 1 of 2;"
    )


def test_equals_wants_every_step_in_order(pack: ir.KnowledgeBase) -> None:
    same, short, swapped = verdicts(pack, "exact", Subject("hand-made", GOOD))
    assert same.passed and same.detail == "all 4 steps as listed"
    assert not short.passed and short.outcome == "review"
    assert short.detail == "the plan has 4 steps, the test lists 2: the plan goes on with `Pick(i=box_1)`"
    assert not swapped.passed and swapped.detail == "step 2 is `Pack(i=cup)`, the test expects `Pick(i=box_1)`"
    ended = verdicts(pack, "exact", Subject("hand-made", GOOD[:3]))[0]
    assert ended.detail == "the plan has 3 steps, the test lists 4: the plan ends before `Pack(i=box_1)`"


def test_steps_compare_the_plan_length(pack: ir.KnowledgeBase) -> None:
    results = verdicts(pack, "sizes", Subject("hand-made", GOOD))
    assert [r.outcome for r in results] == ["pass", "fail", "review", "pass", "pass"]
    assert results[1].detail == "the plan has 4 steps, the test allows fewer than 4"
    assert results[2].detail == "the plan has 4 steps, the test allows at least 5"
    one = verdicts(pack, "sizes", Subject("hand-made", GOOD[:1]))[4]
    assert one.detail == "the plan has 1 step, the test allows more than 3"


def test_goal_reached_runs_the_plan_from_the_initial_state(pack: ir.KnowledgeBase) -> None:
    assert verdicts(pack, "goals", Subject("hand-made", GOOD))[0].passed
    unmet = verdicts(pack, "goals", Subject("hand-made", GOOD[:2]))[0]
    assert not unmet.passed and unmet.detail == "1 goal(s) not reached after the last step: `packed(box_1)`"
    stuck = verdicts(pack, "goals", Subject("hand-made", (GOOD[0], GOOD[2])))[0]
    assert not stuck.passed and stuck.detail.startswith("step 2 `Pick(i=box_1)`: cannot run: precondition `hand_empty`")


def test_no_plan_fails_what_needs_one_with_the_reason(pack: ir.KnowledgeBase) -> None:
    goal, solvable = verdicts(pack, "goals", Subject("nothing", None, reason="the planner found no plan: time"))
    assert not goal.passed and not solvable.passed and solvable.detail == "the planner found no plan: time"


def test_expands_looks_for_a_node_of_the_task_in_the_tree(pack: ir.KnowledgeBase) -> None:
    leaf = Node(task="Pick", parameters={"i": "cup"})
    roots = (
        Node(
            task="PackAll", parameters={}, children=(Node(task="PackOne", parameters={"i": "cup"}, children=(leaf,)),)
        ),
    )
    one, top = verdicts(pack, "tree", Subject("hand-made", GOOD, tree=lambda: (roots, "a drawn tree")))
    assert one.passed and one.detail == "1 `PackOne` node(s) in the tree (a drawn tree)"
    assert top.passed
    flat = (Node(task="PackAll", parameters={}, children=(leaf,)),)
    missing, _ = verdicts(pack, "tree", Subject("hand-made", GOOD, tree=lambda: (flat, "a drawn tree")))
    assert not missing.passed and missing.detail.endswith("has no `PackOne` node; its expanded tasks: `PackAll`")
    none, _ = verdicts(pack, "tree", Subject("hand-made", GOOD, tree=lambda: (None, "the planner gave up")))
    assert not none.passed and none.detail == "no task tree: the planner gave up"


@pytest.mark.extra("planners")
def test_reference_plans_run_every_expectation(
    pack: ir.KnowledgeBase, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # Fast Downward writes its scratch files into the working directory
    options = Options()
    good = run_test(pack, pack.tests["goals"], options)
    assert good.outcome == "pass" and good.source == "reference plan by fast-downward (flat)"
    tree = run_test(pack, pack.tests["tree"], options)  # the offline runtime's tree over the same plan
    assert tree.outcome == "pass" and "the offline runtime's expansion" in tree.results[0].detail
    bad = run_test(pack, pack.tests["unsolvable"], options)
    assert [r.outcome for r in bad.results] == ["fail", "review", "review", "review"]
    assert bad.outcome == "fail" and "proved that no plan reaches its goal" in bad.results[0].detail


def test_a_test_without_a_problem_or_a_replay_cannot_run(pack: ir.KnowledgeBase) -> None:
    bare = ir.Test(name="bare", expectations=pack.tests["goals"].expectations)
    result = run_test(pack, bare, Options())
    assert result.outcome == "fail" and result.error == "the test names no problem and no run to replay"


def test_a_missing_replay_file_is_the_tests_error(pack: ir.KnowledgeBase) -> None:
    test = pack.tests["goals"].model_copy(update={"replay": "nowhere.json"})
    result = run_test(pack, test, Options())
    assert result.outcome == "fail" and "nowhere.json: cannot read the run file" in (result.error or "")


def test_selection_by_substring_or_glob() -> None:
    names = ["desk_lamp_builds", "solar_car_builds", "lamp"]
    assert selected(names, ()) == names
    assert selected(names, ("lamp",)) == ["desk_lamp_builds", "lamp"]
    assert selected(names, ("lamp*",)) == ["lamp"]
    assert selected(names, ("*_builds", "lamp")) == names
    assert selected(names, ("so?ar*",)) == ["solar_car_builds"]


def test_junit_xml_has_a_failure_for_asserts_and_a_skip_for_checks(pack: ir.KnowledgeBase, tmp_path: Path) -> None:
    subject = Subject("hand-made", GOOD)
    sizes = pack.tests["sizes"]
    failed = TestResult(sizes, subject.source, tuple(verdicts(pack, "sizes", subject)), seconds=0.5)
    review_only = sizes.model_copy(update={"expectations": (sizes.expectations[0], sizes.expectations[2])})
    review = TestResult(
        review_only,
        subject.source,
        tuple(
            check_expectation(ProblemContext(pack, pack.problems["two"]), subject, e) for e in review_only.expectations
        ),
    )
    passed = TestResult(pack.tests["goals"], subject.source, tuple(verdicts(pack, "goals", subject)))
    root = ET.fromstring(junit_xml([("pack.tnet", pack, [failed, review, passed])]))
    assert root.get("tests") == "3" and root.get("failures") == "1" and root.get("skipped") == "1"
    suite = root.find("testsuite")
    assert suite is not None and suite.get("name") == "pack.tnet"
    cases = suite.findall("testcase")
    failure = cases[0].find("failure")
    assert (
        failure is not None
        and failure.get("message") == "assert steps < 4: the plan has 4 steps, the test allows fewer than 4"
    )
    assert failure.text is not None and "REVIEW check steps >= 5" in failure.text  # a failed check is listed too
    assert cases[0].get("file", "").endswith("pack.tnet") and cases[0].get("line") == str(sizes.span.line)
    skipped = cases[1].find("skipped")
    assert skipped is not None and skipped.get("message", "").startswith("needs review: check steps >= 5")
    assert cases[2].find("failure") is None and cases[2].find("skipped") is None
    subject_property = cases[2].find("properties/property")
    assert subject_property is not None and subject_property.get("value") == "hand-made"
