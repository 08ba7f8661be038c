"""Plan verification: valid plans pass, injected faults are caught, each at the `.tnet` line involved.

The valid plans are written by hand from the examples' actions (their preconditions and effects),
the expected locations are found in the example files' text, and every verdict of tnetc's own
STRIPS run is compared with unified-planning's validator.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from thinknet_dsl.cli import main
from thinknet_dsl.compiler import compile_file
from thinknet_dsl.model import ir
from thinknet_dsl.verify.crosscheck import UP_VALIDATOR
from thinknet_dsl.verify.execute import VALIDATOR, execute
from thinknet_dsl.verify.plan import Node, PlanFile, Step, leaves, parse_plan, read_plan
from thinknet_dsl.verify.problem import ProblemContext
from thinknet_dsl.verify.report import Report, verify

ROOT = Path(__file__).parent.parent
ASSEMBLY = ROOT / "examples" / "assembly.tnet"
CLEAR_TABLE = ROOT / "examples" / "clear_table.tnet"


@pytest.fixture(scope="module")
def assembly() -> ir.KnowledgeBase:
    compilation = compile_file(ASSEMBLY)
    assert compilation.ok
    return compilation.kb


@pytest.fixture(scope="module")
def clear_table() -> ir.KnowledgeBase:
    compilation = compile_file(CLEAR_TABLE)
    assert compilation.ok
    return compilation.kb


def step(action: str, **parameters: object) -> Step:
    return Step(action, parameters)


def mount(part: str, onto: str) -> list[Step]:
    return [
        step("IdentifyPart", part=part),
        step("PickPart", part=part),
        step("PlacePart", part=part, onto=onto),
        step("CheckPartAssembly", part=part, onto=onto),
    ]


JOINTS = [("wire", "shade"), ("wire", "bulb"), ("wire", "cap"), ("weight", "cap")]
LAMP = [
    step("LocateParts"),
    step("PickParts"),
    step("ClassifyParts"),
    *(s for part, onto in JOINTS for s in mount(part, onto)),
    step("FinalCheck"),
    step("ReportCompletion"),
]
DINNER = [
    step("SurveyTable"),
    step("LiftUtensil", utensil="chopstick_1", support="bowl_3"),
    step("DropInBin", utensil="chopstick_1", bin="cutlery_bin"),
    step("PickUtensil", utensil="chopstick_2"),
    step("DropInBin", utensil="chopstick_2", bin="cutlery_bin"),
    step("Unstack", top="bowl_3", below="bowl_2"),
    step("PutInRack", dish="bowl_3", rack="dish_rack"),
    step("Unstack", top="bowl_2", below="bowl_1"),
    step("PutInRack", dish="bowl_2", rack="dish_rack"),
    step("PickUp", dish="bowl_1"),
    step("PutInRack", dish="bowl_1", rack="dish_rack"),
]


def position(path: Path, text: str, after: str = "") -> tuple[int, int]:
    """The 1-based line and column of `text` in a file, at its first occurrence after `after`."""
    source = path.read_text(encoding="utf-8")
    offset = source.index(text, source.index(after) if after else 0)
    line = source.count("\n", 0, offset) + 1
    return line, offset - source.rfind("\n", 0, offset)


def at(finding, path: Path) -> tuple[int, int]:
    span = finding.diagnostic.span
    assert span is not None and span.file.endswith(path.name), finding
    return span.line, span.column


def run(kb: ir.KnowledgeBase, problem: str, steps: list[Step]) -> Report:
    return verify(ProblemContext(kb, kb.problems[problem]), PlanFile("plan.json", tuple(steps)))


def codes(report: Report) -> list[str]:
    return [f.diagnostic.code for f in report.findings if f.is_error]


# ----------------------------------------------------------------------------- valid plans


@pytest.mark.extra("planners")
def test_lamp_plan_is_valid_and_has_a_decomposition(assembly: ir.KnowledgeBase) -> None:
    assert len(LAMP) == 21
    report = run(assembly, "desk_lamp", LAMP)
    assert report.valid, [f.diagnostic.message for f in report.findings]
    assert report.execution.executed == 21 and report.cross.valid is True
    tree = report.parse.tree
    assert tree.task == "LOAD" and [c.task for c in tree.children][3] == "PlanAssembly"
    mounts = tree.children[3].children
    assert [(m.task, m.parameters["part"], m.parameters["onto"]) for m in mounts] == [
        ("AssembleParts", part, onto) for part, onto in JOINTS
    ]
    assert leaves([tree], assembly.tasks) == tuple(LAMP)


def test_dinner_plan_is_valid_and_has_a_decomposition(clear_table: ir.KnowledgeBase) -> None:
    assert len(DINNER) == 11
    report = run(clear_table, "after_dinner", DINNER)
    assert report.valid, [f.diagnostic.message for f in report.findings]
    tree = report.parse.tree
    assert tree.task == "ClearTable" and tree.parameters["rack"] == "dish_rack"
    assert [c.task for c in tree.children] == ["SurveyTable", "PutAwayUtensil", "PutAwayUtensil", "ClearDishes"]
    assert tree.children[1].parameters == {"utensil": "chopstick_1", "into": "cutlery_bin"}
    assert leaves([tree], clear_table.tasks) == tuple(DINNER)


def test_an_alias_names_its_object_and_is_reported(assembly: ir.KnowledgeBase) -> None:
    steps = list(LAMP)
    steps[4] = step("PickPart", part="lead wire")
    report = run(assembly, "desk_lamp", steps)
    assert report.valid
    (note,) = report.findings
    assert note.diagnostic.code == "TN710" and note.step == 5 and "`wire`" in note.diagnostic.message


# ----------------------------------------------------------------------------- injected faults


def test_a_dropped_step_is_the_first_that_cannot_run(assembly: ir.KnowledgeBase) -> None:
    steps = LAMP[:3] + LAMP[4:]  # IdentifyPart(wire) dropped: PickPart(wire) is now step 4
    report = run(assembly, "desk_lamp", steps)
    assert not report.valid and report.execution.stopped == 4
    failure = next(f for f in report.findings if f.diagnostic.code == "TN701")
    assert failure.step == 4 and "`PickPart(part=wire)`" in failure.diagnostic.message
    assert failure.facts["precondition"] == "identified(wire)"
    assert at(failure, ASSEMBLY) == position(ASSEMBLY, "identified(part)", after="action PickPart(")
    assert "`IdentifyPart` adds `identified` atoms" in failure.diagnostic.help
    assert "TN707" in codes(report)


def test_two_swapped_steps_name_the_failing_precondition(clear_table: ir.KnowledgeBase) -> None:
    steps = list(DINNER)
    steps[5], steps[6] = steps[6], steps[5]  # PutInRack(bowl_3) before Unstack(bowl_3)
    report = run(clear_table, "after_dinner", steps)
    (failure,) = [f for f in report.findings if f.diagnostic.code == "TN701"]
    assert failure.step == 6 and failure.facts["precondition"] == "gripping(bowl_3)"
    assert at(failure, CLEAR_TABLE) == position(CLEAR_TABLE, "gripping(dish)", after="action PutInRack")
    assert failure.facts["state"] == []  # nothing is gripped before step 6


def test_a_negative_precondition_says_since_when_it_is_true(assembly: ir.KnowledgeBase) -> None:
    steps = [*LAMP[:19], LAMP[19], *mount("weight", "cap")]  # mounting again after the final check
    report = run(assembly, "desk_lamp", steps)
    (failure,) = [f for f in report.findings if f.diagnostic.code == "TN701"]
    assert failure.step == 22 and failure.facts["precondition"] == "not final_checked"
    assert "since step 20 `FinalCheck`" in failure.diagnostic.help
    assert at(failure, ASSEMBLY) == position(ASSEMBLY, "final_checked", after="action PickPart(")


def test_a_wrong_object_gets_a_suggestion(assembly: ir.KnowledgeBase) -> None:
    steps = list(LAMP)
    steps[4] = step("PickPart", part="wrie")
    report = run(assembly, "desk_lamp", steps)
    (unknown,) = [f for f in report.findings if f.diagnostic.code == "TN703"]
    assert unknown.step == 5 and unknown.diagnostic.help == "did you mean `wire`?"
    assert at(unknown, ASSEMBLY) == position(ASSEMBLY, "part: part", after="action PickPart(")
    assert report.execution.stopped == 5


def test_an_alias_of_counted_objects_is_ambiguous(clear_table: ir.KnowledgeBase) -> None:
    steps = list(DINNER)
    steps[9] = step("PickUp", dish="rice bowl")
    (ambiguous,) = [f for f in run(clear_table, "after_dinner", steps).findings if f.diagnostic.code == "TN703"]
    assert "3 objects" in ambiguous.diagnostic.message and "`bowl_1`" in ambiguous.diagnostic.message


def test_an_object_of_the_wrong_type_and_bad_parameter_names(clear_table: ir.KnowledgeBase) -> None:
    steps = list(DINNER)
    steps[9] = step("PickUp", dish="dish_rack")
    steps[10] = step("PutInRack", dsh="bowl_1", rack="dish_rack")
    report = run(clear_table, "after_dinner", steps)
    messages = [(f.step, f.diagnostic.message) for f in report.findings if f.diagnostic.code == "TN704"]
    assert any(s == 10 and "`dish_rack` is a `rack`" in m for s, m in messages)
    assert any(s == 11 and "no parameter `dsh`" in m for s, m in messages)
    assert any(s == 11 and "`dish` of `PutInRack` is missing" in m for s, m in messages)


def test_a_task_used_as_a_step_is_not_executable(assembly: ir.KnowledgeBase) -> None:
    steps = [*LAMP[:3], step("AssembleParts", part="wire", onto="shade"), *LAMP[7:]]
    report = run(assembly, "desk_lamp", steps)
    (failure,) = [f for f in report.findings if f.diagnostic.code == "TN702"]
    assert failure.step == 4 and "is a task, not an executable action" in failure.diagnostic.message
    assert at(failure, ASSEMBLY) == position(ASSEMBLY, "AssembleParts", after="task AssembleParts")
    assert report.execution.stopped == 4 and report.parse.tree is None


def test_an_unknown_action_gets_a_suggestion(assembly: ir.KnowledgeBase) -> None:
    steps = [*LAMP[:2], step("ClasifyParts"), *LAMP[3:]]
    (failure,) = [f for f in run(assembly, "desk_lamp", steps).findings if f.diagnostic.code == "TN702"]
    assert failure.diagnostic.help == "did you mean `ClassifyParts`?" and failure.diagnostic.span is None


def test_an_unmet_goal_is_reported_at_the_goal(assembly: ir.KnowledgeBase) -> None:
    report = run(assembly, "desk_lamp", LAMP[:-1])
    assert report.execution.stopped is None and report.execution.unmet == ("reported",)
    (goal,) = [f for f in report.findings if f.diagnostic.code == "TN705"]
    assert at(goal, ASSEMBLY) == position(ASSEMBLY, "reported", after="problem desk_lamp")
    assert "`ReportCompletion` adds `reported` atoms" in goal.diagnostic.help


def test_a_sequence_outside_the_hierarchy_is_executable_but_has_no_decomposition(assembly: ir.KnowledgeBase) -> None:
    steps = [*LAMP[:19], *mount("weight", "shade"), *LAMP[19:]]  # a fifth joint: the plan still runs
    report = run(assembly, "desk_lamp", steps)
    assert report.execution.valid and codes(report) == []  # PlanAssembly may hold 5 mounts
    steps = [*LAMP[:3], *LAMP[7:11], *LAMP[3:7], *LAMP[11:]]  # joints reordered: runs and decomposes
    assert run(assembly, "desk_lamp", steps).valid
    steps = [*LAMP[:4], step("ClassifyParts"), *LAMP[4:]]  # classifying again, inside a mount
    report = run(assembly, "desk_lamp", steps)
    assert report.execution.valid and codes(report) == ["TN707"]
    (missing,) = [f for f in report.findings if f.diagnostic.code == "TN707"]
    assert missing.step == 5 and "(in `AssembleParts`)" in missing.diagnostic.help


# ----------------------------------------------------------------------------- trees


def lamp_tree(joints: list[tuple[str, str]] = JOINTS) -> Node:
    def leaf(s: Step) -> Node:
        return Node(task=s.action, parameters=s.parameters)

    mounts = tuple(
        Node(
            task="AssembleParts",
            parameters={"part": part, "onto": onto},
            children=tuple(leaf(s) for s in mount(part, onto)),
        )
        for part, onto in joints
    )
    head = tuple(leaf(s) for s in LAMP[:3])
    tail = tuple(leaf(s) for s in LAMP[-2:])
    return Node(
        task="LOAD",
        parameters={"object": "a desk lamp"},
        children=(*head, Node(task="PlanAssembly", parameters={}, children=mounts), *tail),
    )


def tree_report(kb: ir.KnowledgeBase, root: Node, with_sequence: bool = False) -> Report:
    sequence = leaves([root]) if with_sequence else None
    return verify(ProblemContext(kb, kb.problems["desk_lamp"]), PlanFile("run.json", sequence, (root,)))


def test_a_valid_tree_passes(assembly: ir.KnowledgeBase) -> None:
    report = tree_report(assembly, lamp_tree())
    assert report.valid and report.parse is None and report.execution.steps == 21
    assert tree_report(assembly, lamp_tree(), with_sequence=True).valid


def test_a_child_sequence_that_breaks_its_parents_pattern(assembly: ir.KnowledgeBase) -> None:
    root = lamp_tree()
    plan = root.children[3]
    first, *rest = plan.children
    shortened = Node(
        task=first.task, parameters=first.parameters, children=first.children[:3]
    )  # CheckPartAssembly moved up a level
    moved = Node(task="PlanAssembly", parameters={}, children=(shortened, first.children[3], *rest))
    root = Node(task=root.task, parameters=root.parameters, children=(*root.children[:3], moved, *root.children[4:]))
    report = tree_report(assembly, root)
    assert report.execution.valid  # the leaves are the same 21 steps
    broken = {f.node: f for f in report.findings if f.diagnostic.code == "TN706"}
    assert set(broken) == {"LOAD/4:PlanAssembly", "LOAD/4:PlanAssembly/1:AssembleParts"}
    inner = broken["LOAD/4:PlanAssembly/1:AssembleParts"]
    assert "ends too early after step 3 `PlacePart`; expected `CheckPartAssembly`" in inner.diagnostic.message
    assert at(inner, ASSEMBLY) == position(ASSEMBLY, "IdentifyPart(part) PickPart(part)", after="task AssembleParts")
    outer = broken["LOAD/4:PlanAssembly"]
    assert at(outer, ASSEMBLY) == position(ASSEMBLY, "PlanAssembly", after="task PlanAssembly")


def test_a_bound_argument_that_disagrees_with_its_parent(assembly: ir.KnowledgeBase) -> None:
    root = lamp_tree()
    plan = root.children[3]
    first = plan.children[0]
    wrong = Node(
        task=first.task, parameters={"part": "wire", "onto": "bulb"}, children=first.children
    )  # its children mount onto the shade
    moved = Node(task="PlanAssembly", parameters={}, children=(wrong, *plan.children[1:]))
    root = Node(task=root.task, parameters=root.parameters, children=(*root.children[:3], moved, *root.children[4:]))
    report = tree_report(assembly, root)
    assert report.execution.valid
    mismatches = [f for f in report.findings if f.diagnostic.code == "TN709"]
    assert {f.node for f in mismatches} == {
        "LOAD/4:PlanAssembly/1:AssembleParts/3:PlacePart",
        "LOAD/4:PlanAssembly/1:AssembleParts/4:CheckPartAssembly",
    }
    place = next(f for f in mismatches if f.node.endswith("PlacePart"))
    assert "`onto` is `shade`" in place.diagnostic.message and "parent's `onto` (`bulb`)" in place.diagnostic.message
    assert at(place, ASSEMBLY) == position(ASSEMBLY, "PlacePart(part, onto, plan)", after="task AssembleParts")


def test_leaves_that_do_not_spell_the_sequence(assembly: ir.KnowledgeBase) -> None:
    root = lamp_tree()
    plan = PlanFile("run.json", (*LAMP[:-1], step("FinalCheck")), (root,))
    report = verify(ProblemContext(assembly, assembly.problems["desk_lamp"]), plan)
    (mismatch,) = [f for f in report.findings if f.diagnostic.code == "TN711"]
    assert mismatch.step == 21 and "`ReportCompletion`" in mismatch.diagnostic.message


def test_root_arguments_must_match_the_problems_task_line(clear_table: ir.KnowledgeBase) -> None:
    root = Node(
        task="ClearTable",
        parameters={"rack": "dish_rack", "bin": "cutlery_bin"},
        children=(Node(task="SurveyTable", parameters={}),),
    )
    report = verify(
        ProblemContext(clear_table, clear_table.problems["after_dinner"]), PlanFile("run.json", None, (root,))
    )
    assert "TN709" not in codes(report)
    root = Node(task="ClearTable", parameters={"rack": "cutlery_bin"}, children=root.children)
    report = verify(
        ProblemContext(clear_table, clear_table.problems["after_dinner"]), PlanFile("run.json", None, (root,))
    )
    assert any(f.diagnostic.code == "TN709" and f.node == "ClearTable" for f in report.findings)


# ----------------------------------------------------------------------------- the second opinion

FAULTS = {
    "valid": lambda: LAMP,
    "dropped": lambda: LAMP[:3] + LAMP[4:],
    "swapped": lambda: [LAMP[0], LAMP[2], LAMP[1], *LAMP[3:]],
    "wrong object": lambda: [*LAMP[:4], step("PickPart", part="wrie"), *LAMP[5:]],
    "wrong object late": lambda: [*LAMP[:-1], step("ReportCompletion", extra="x"), step("PickPart", part="x")],
    "task as step": lambda: [*LAMP[:3], step("AssembleParts", part="wire", onto="shade"), *LAMP[7:]],
    "unmet goal": lambda: LAMP[:-1],
    "empty": lambda: [],
}


@pytest.mark.extra("planners")
@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_unified_planning_agrees_on_every_case(assembly: ir.KnowledgeBase, fault: str) -> None:
    report = run(assembly, "desk_lamp", FAULTS[fault]())
    cross = report.cross
    assert cross.valid is not None, cross.detail
    assert cross.valid == report.execution.valid == (fault == "valid")
    assert cross.agrees(report.execution)
    assert "TN712" not in codes(report)


def test_a_disagreement_is_an_internal_error(assembly: ir.KnowledgeBase, monkeypatch: pytest.MonkeyPatch) -> None:
    from thinknet_dsl.verify import crosscheck, report

    monkeypatch.setattr(report, "cross_check", lambda *_: crosscheck.CrossCheck(False, 3, 21, "made up"))
    found = run(assembly, "desk_lamp", LAMP)
    (internal,) = [f for f in found.findings if f.diagnostic.code == "TN712"]
    assert "step 3 cannot run" in internal.diagnostic.message and not found.valid


def test_execute_alone_names_its_validator(assembly: ir.KnowledgeBase) -> None:
    execution = execute(ProblemContext(assembly, assembly.problems["desk_lamp"]), LAMP)
    assert execution.valid and execution.validator == VALIDATOR


# ----------------------------------------------------------------------------- plan files

BAD_FILES = [
    ('{"subtask_sequence": [\n  {"action": "PickPart",\n  }\n]}', "not valid JSON", (3, 3)),
    ("[1, 2]", "at $: expected an object with `subtask_sequence`", None),
    ('{"subtask_sequence": {"action": "X"}}', "at $.subtask_sequence: expected a list of steps", None),
    ('{"subtask_sequence": [{"action": 3}]}', "at $.subtask_sequence[0].action: expected a task word's name", None),
    ('{"subtask_sequence": [{"action": "A", "parameters": []}]}', "$.subtask_sequence[0].parameters", None),
    ('{"tree": {"task": "A", "children": [{"parameters": {}}]}}', "at $.tree.children[0]: expected one of", None),
    ('{"tree": {"task": "A", "action": "B"}}', "not both", None),
    ('{"tree": []}', "at $.tree: expected at least one root", None),
    ("", "not valid JSON", (1, 1)),
]


@pytest.mark.parametrize(("text", "message", "where"), BAD_FILES)
def test_malformed_plan_files_are_located(text: str, message: str, where: tuple[int, int] | None) -> None:
    plan, diagnostics = parse_plan(text, "plan.json")
    assert plan is None and diagnostics
    assert all(d.code == "TN708" for d in diagnostics)
    assert any(message in d.message for d in diagnostics), [d.message for d in diagnostics]
    if where:
        assert (diagnostics[0].span.file, diagnostics[0].span.line, diagnostics[0].span.column) == ("plan.json", *where)


def test_run_files_read_trees_forests_and_deep_nesting() -> None:
    plan, _ = parse_plan('{"tree": [{"task": "A", "children": [{"action": "B"}]}, {"task": "C"}]}', "run.json")
    assert plan.forest and [r.task for r in plan.roots] == ["A", "C"]
    assert [s.action for s in plan.flat()] == ["B", "C"] and plan.flat()[0].path == "$.tree[0].children[0]"
    deep = '{"task": "T", "children": [' * 3000 + '{"action": "A"}' + "]}" * 3000
    plan, diagnostics = parse_plan('{"tree": ' + deep + "}", "deep.json")
    assert diagnostics == [] and [s.action for s in plan.flat()] == ["A"]


def test_an_unreadable_plan_file_is_reported(tmp_path: Path) -> None:
    plan, (diagnostic,) = read_plan(tmp_path / "absent.json")
    assert plan is None and diagnostic.code == "TN708" and "absent.json" in diagnostic.message


# ----------------------------------------------------------------------------- the command


@pytest.fixture
def cli(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()

    def invoke(*args: str):
        return runner.invoke(main, ["verify", "--no-cache", *args], catch_exceptions=False)

    return invoke


def plan_file(path: Path, steps: list[Step], **extra: object) -> str:
    path.write_text(json.dumps({"subtask_sequence": [s.as_json() for s in steps], **extra}), encoding="utf-8")
    return str(path)


@pytest.mark.extra("planners")
def test_cli_valid_plan_exits_0_and_names_the_validators(cli, tmp_path: Path) -> None:
    result = cli(str(ASSEMBLY), "--problem", "desk_lamp", plan_file(tmp_path / "p.json", LAMP))
    assert result.exit_code == 0, result.output
    assert "is valid for problem `desk_lamp`" in result.stdout
    assert "a decomposition of `LOAD` yields the steps" in result.stdout
    assert VALIDATOR in result.stdout and f"{UP_VALIDATOR} agrees" in result.stdout


def test_cli_invalid_plan_exits_1_with_a_located_excerpt(cli, tmp_path: Path) -> None:
    result = cli(str(ASSEMBLY), "--problem", "desk_lamp", plan_file(tmp_path / "p.json", LAMP[:3] + LAMP[4:]))
    assert result.exit_code == 1
    line, column = position(ASSEMBLY, "identified(part)", after="action PickPart(")
    lines = result.stdout.splitlines()
    header = next(x for x in lines if " TN701 " in x)
    assert header.startswith(f"{ASSEMBLY}:{line}:{column}: TN701 [error] step 4 `PickPart(part=wire)`")
    assert lines[lines.index(header) + 2].startswith(f"{line} |   requires identified(part)")
    assert "is invalid" in result.stdout


def test_cli_json_has_the_documented_shape(cli, tmp_path: Path) -> None:
    result = cli(str(CLEAR_TABLE), "--problem", "after_dinner", "--json", plan_file(tmp_path / "p.json", DINNER))
    assert result.exit_code == 0
    data = json.loads(result.stdout)
    assert set(data) == {
        "version", "plan", "problem", "top", "valid", "steps", "executed", "stopped_at",
        "unmet_goals", "validators", "tree", "decomposition", "findings",
    }  # fmt: skip
    assert data["valid"] and data["steps"] == data["executed"] == 11 and data["top"] == "ClearTable"
    assert [v["name"] for v in data["validators"]] == [VALIDATOR, UP_VALIDATOR]
    tree = data["decomposition"]["tree"]
    assert tree["task"] == "ClearTable" and tree["children"][0] == {"action": "SurveyTable", "parameters": {}}
    again, _ = parse_plan(json.dumps({"tree": tree}), "again.json")
    assert [s.as_json() for s in again.flat()] == [s.as_json() for s in DINNER]


def test_cli_json_findings_carry_step_and_span(cli, tmp_path: Path) -> None:
    result = cli(str(ASSEMBLY), "--problem", "desk_lamp", "--json", plan_file(tmp_path / "p.json", LAMP[:-1]))
    assert result.exit_code == 1
    data = json.loads(result.stdout)
    (goal,) = [f for f in data["findings"] if f["code"] == "TN705"]
    line, column = position(ASSEMBLY, "reported", after="problem desk_lamp")
    assert goal["name"] == "goal-not-reached" and (goal["span"]["line"], goal["span"]["column"]) == (line, column)
    assert goal["facts"]["goal"] == "reported" and data["unmet_goals"] == ["reported"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--problem", "desk_lam"], "did you mean `desk_lamp`?"),
        (["--problem", "desk_lamp", "--top", "PlanAssembli"], "did you mean `PlanAssembly`?"),
    ],
)
def test_cli_usage_errors_exit_2(cli, tmp_path: Path, args: list[str], message: str) -> None:
    result = cli(str(ASSEMBLY), *args, plan_file(tmp_path / "p.json", LAMP))
    assert result.exit_code == 2 and message in result.stderr


def test_cli_bad_plan_file_exits_2_at_its_line(cli, tmp_path: Path) -> None:
    (tmp_path / "p.json").write_text('{"subtask_sequence": [\n  {"action": "X",}\n]}', encoding="utf-8")
    result = cli(str(ASSEMBLY), "--problem", "desk_lamp", str(tmp_path / "p.json"))
    assert result.exit_code == 2 and "Traceback" not in result.output
    assert f"{tmp_path / 'p.json'}:2:18: TN708" in result.stdout


def test_cli_top_option_decomposes_another_task(cli, tmp_path: Path) -> None:
    steps = [s for part, onto in JOINTS for s in mount(part, onto)]
    path = plan_file(tmp_path / "p.json", [*LAMP[:3], *steps])
    result = cli(str(ASSEMBLY), "--problem", "desk_lamp", "--top", "PlanAssembly", "--json", path)
    data = json.loads(result.stdout)
    assert data["unmet_goals"] == ["reported"]  # not a valid plan: no final check
    assert data["decomposition"]["found"] is False and data["decomposition"]["fitted"] == 0
    result = cli(
        str(ASSEMBLY),
        "--problem",
        "desk_lamp",
        "--top",
        "PlanAssembly",
        "--json",
        plan_file(tmp_path / "q.json", steps),
    )
    assert json.loads(result.stdout)["decomposition"]["tree"]["task"] == "PlanAssembly"


# ----------------------------------------------------------------------------- the planners' own plans


@pytest.mark.extra("planners")
@pytest.mark.parametrize(("path", "problem"), [(ASSEMBLY, "desk_lamp"), (CLEAR_TABLE, "after_dinner")])
def test_the_hierarchical_planners_plans_verify(path: Path, problem: str) -> None:
    from thinknet_dsl.backends.planning.solve import solve

    kb = compile_file(path).kb
    found, _ = solve(kb, problem, hierarchical=True, timeout=60)
    plan, diagnostics = parse_plan(json.dumps(found), "solved.json")
    assert diagnostics == [] and plan.roots
    report = verify(ProblemContext(kb, kb.problems[problem]), plan)
    assert report.valid, [f.diagnostic.message for f in report.findings]
    bare = verify(ProblemContext(kb, kb.problems[problem]), PlanFile("bare.json", plan.sequence))
    assert bare.valid and bare.parse.tree is not None


def test_verify_modules_load_unified_planning_only_when_cross_checking() -> None:
    code = "import sys, thinknet_dsl.cli, thinknet_dsl.verify.report; print('unified_planning' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "False"
