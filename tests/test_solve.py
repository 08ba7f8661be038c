"""`tnetc solve`: reference plans by Fast Downward (flat) and Aries (HTN), checked against the IR's own semantics."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from thinknet_dsl.backends.planning.hierarchy import object_params
from thinknet_dsl.backends.planning.solve import solve
from thinknet_dsl.cli import main
from thinknet_dsl.compiler import compile_file
from thinknet_dsl.model import ir
from thinknet_dsl.model.calls import bind_arguments
from thinknet_dsl.model.patterns import compile_patterns

ROOT = Path(__file__).parent.parent
ASSEMBLY = ROOT / "examples" / "assembly.tnet"
CLEAR_TABLE = ROOT / "examples" / "clear_table.tnet"

# A stool of nine parts: more than one PlanAssembly can mount, so the plan must recurse.
STOOL = f"""
import "{ASSEMBLY.as_posix()}"

problem stool {{
  describe "Screw four legs under the seat and push a cap onto each leg."
  objects {{ seat: part "the seat"  leg: part[4] "a leg"  cap: part[4] "a rubber cap" }}
  init {{ hand_empty, camera_ready }}
  goal {{
    attached(leg[1], seat), attached(leg[2], seat), attached(leg[3], seat), attached(leg[4], seat),
    attached(cap[1], leg[1]), attached(cap[2], leg[2]), attached(cap[3], leg[3]), attached(cap[4], leg[4]),
    reported
  }}
  task LOAD(object = "a stool", info = "legs first, then the caps")
}}
"""

UNREACHABLE = """
domain d "a goal no action can reach"
type thing
predicate ready
predicate done(t: thing)
action Prepare { requires not ready effect ready }
task Work { subtasks Prepare  sequence Prepare }
manager Work
problem p { objects { x: thing } goal { ready, done(x) } }
"""


def load(path: Path) -> ir.KnowledgeBase:
    compilation = compile_file(path, project=Path("/"))  # the stool, in a temporary folder, imports the assembly
    assert not [d for d in compilation.diagnostics if d.is_error], compilation.diagnostics
    return compilation.kb


@pytest.fixture(scope="module")
def kbs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, ir.KnowledgeBase]:
    stool = tmp_path_factory.mktemp("stool") / "stool.tnet"
    stool.write_text(STOOL, encoding="utf-8")
    return {"assembly": load(ASSEMBLY), "clear_table": load(CLEAR_TABLE), "stool": load(stool)}


def run(kb: ir.KnowledgeBase, problem: ir.Problem, steps: list[dict]) -> set[tuple]:
    """Execute a plan by the IR's semantics (not unified-planning's); the state after it."""
    objects = problem.instances()

    def fact(atom: ir.Atom, values: dict[str, str]) -> tuple:
        return (atom.predicate, *(values.get(a.name, a.name) for a in atom.args))

    state = {fact(a, {}) for a in problem.init if not a.negated}
    for index, step in enumerate(steps):
        action = kb.actions[step["action"]]
        values = step["parameters"]
        assert set(values) == {p.name for p in object_params(action.params)}, (index, step)
        for param in object_params(action.params):
            assert kb.is_subtype(objects[values[param.name]].type.name, param.type.name), (index, step)
        for atom in action.requires:
            assert (fact(atom, values) in state) != atom.negated, (index, step, str(atom))
        state -= {fact(a, values) for a in action.effect if a.negated}
        state |= {fact(a, values) for a in action.effect if not a.negated}
    return state


def assert_reaches_goal(kb: ir.KnowledgeBase, problem: str, plan: dict) -> None:
    source = kb.problems[problem]
    state = run(kb, source, plan["subtask_sequence"])
    for atom in source.goal:
        assert ((atom.predicate, *(a.name for a in atom.args)) in state) != atom.negated, str(atom)


def leaves(node: dict) -> list[dict]:
    if not node["children"]:
        return [{"action": node["task"], "parameters": node["parameters"]}]
    return [leaf for child in node["children"] for leaf in leaves(child)]


def assert_valid_tree(kb: ir.KnowledgeBase, node: dict) -> None:
    """Every inner node is an IR task whose children fit its patterns and bound arguments."""
    if not node["children"]:
        assert node["task"] in kb.actions
        return
    task = kb.tasks[node["task"]]
    assert set(node["parameters"]) == {p.name for p in object_params(task.params)}
    names = [child["task"] for child in node["children"]]
    match = compile_patterns(task.sequences).match(names)
    assert match is not None, (task.name, names)
    for word, child in zip(match.words, node["children"], strict=True):
        callee = kb.task_word(word.call.name)
        for param, value in bind_arguments(callee.name, callee.params, word.call.args).values.items():
            if isinstance(value, ir.ObjectValue) and value.name in node["parameters"]:
                assert child["parameters"][param] == node["parameters"][value.name]
        assert_valid_tree(kb, child)


def uses_recursion(node: dict, task: str, inside: bool = False) -> bool:
    here = node["task"] == task
    return (here and inside) or any(uses_recursion(c, task, inside or here) for c in node["children"])


FLAT = [
    ("assembly", "solar_car"),
    ("assembly", "desk_lamp"),
    ("clear_table", "after_dinner"),
    ("clear_table", "lunch_for_one"),
]
HTN = [("assembly", "desk_lamp"), ("stool", "stool"), ("clear_table", "after_dinner"), ("clear_table", "lunch_for_one")]
RECURSIVE = {"stool": "PlanAssembly", "after_dinner": "UnstackBowls"}  # a task the plan must nest in itself


@pytest.mark.extra("planners")
@pytest.mark.parametrize(("kb_name", "problem"), FLAT)
def test_fast_downward_plans_reach_the_goal(kbs: dict, kb_name: str, problem: str) -> None:
    kb = kbs[kb_name]
    plan, diagnostics = solve(kb, problem)
    assert (plan["planner"], plan["problem"], diagnostics) == ("fast-downward", problem, [])
    assert "tree" not in plan
    assert_reaches_goal(kb, problem, plan)


@pytest.mark.extra("planners")
@pytest.mark.parametrize(("kb_name", "problem"), HTN)
def test_aries_plans_decompose_the_top_task(kbs: dict, kb_name: str, problem: str) -> None:
    kb = kbs[kb_name]
    plan, _ = solve(kb, problem, hierarchical=True, timeout=120)
    assert plan["planner"] == "aries"
    assert_reaches_goal(kb, problem, plan)
    tree = plan["tree"]
    top = kb.problems[problem].tasks[0].name
    assert tree["task"] == top
    assert_valid_tree(kb, tree)
    assert leaves(tree) == plan["subtask_sequence"]
    if problem in RECURSIVE:
        assert uses_recursion(tree, RECURSIVE[problem])


@pytest.mark.extra("planners")
@pytest.mark.parametrize("planner", ["fast-downward-opt", "aries"])
def test_any_installed_planner_can_be_named(kbs: dict, planner: str) -> None:
    plan, _ = solve(kbs["assembly"], "desk_lamp", planner=planner)
    assert plan["planner"] == planner
    assert_reaches_goal(kbs["assembly"], "desk_lamp", plan)


# ----------------------------------------------------------------------------- the command


def invoke(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(main, ["solve", *args, "--no-cache"])
    return result.exit_code, result.stdout, result.stderr


@pytest.mark.extra("planners")
def test_cli_writes_the_plan_file(tmp_path: Path) -> None:
    out = tmp_path / "plan.json"
    code, _, err = invoke(str(ASSEMBLY), "--problem", "desk_lamp", "--hierarchical", "-o", str(out))
    assert code == 0, err
    plan = json.loads(out.read_text(encoding="utf-8"))
    assert set(plan) == {"problem", "planner", "subtask_sequence", "tree"}
    assert f"{len(plan['subtask_sequence'])} step(s)" in err


@pytest.mark.extra("planners")
def test_no_files_are_left_in_the_temporary_directory(tmp_path: Path) -> None:
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    env = {**os.environ, "TMPDIR": str(scratch), "TNETC_NO_CACHE": "1"}
    cli = [sys.executable, "-m", "thinknet_dsl.cli"]
    subprocess.run([*cli, "check", str(ASSEMBLY)], env=env, capture_output=True, check=True)
    before = set(os.listdir(scratch))  # lark keeps its grammar cache there: not ours, and made once
    for mode in ("--hierarchical", "--flat"):
        done = subprocess.run(
            [*cli, "solve", str(ASSEMBLY), "--problem", "desk_lamp", mode],
            env=env,
            capture_output=True,
            text=True,
            check=False,
        )
        assert done.returncode == 0, done.stderr
        assert json.loads(done.stdout)["subtask_sequence"]  # stdout is the plan alone: no credits banner
        assert set(os.listdir(scratch)) == before
    # the trap is real: Aries left alone writes its log there
    probe = """
from unified_planning.shortcuts import *
from unified_planning.model.htn import HierarchicalProblem, Method, Task
get_environment().credits_stream = None
problem = HierarchicalProblem("p")
task = Task("t")
problem.add_task(task)
method = Method("m")
method.set_task(task)
problem.add_method(method)
problem.task_network.add_subtask(task)
with OneshotPlanner(name="aries") as planner:
    print(planner.solve(problem).status)
"""
    subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, check=True)
    assert [name for name in set(os.listdir(scratch)) - before if name.startswith("aries-")]


@pytest.mark.extra("planners")
def test_fast_downward_leaves_nothing_in_the_working_directory(
    kbs: dict, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Its intermediate `output.sas` would be overwritten by a concurrent run in the same folder."""
    monkeypatch.chdir(tmp_path)
    plan, _ = solve(kbs["assembly"], "desk_lamp")
    assert plan["subtask_sequence"] and list(tmp_path.iterdir()) == [] and Path.cwd() == tmp_path


@pytest.mark.extra("planners")
def test_timeout_gives_a_clear_message() -> None:
    start = time.monotonic()
    code, _, err = invoke(str(ASSEMBLY), "--problem", "solar_car", "--hierarchical", "--timeout", "1")
    assert code == 1
    assert "`aries` found no plan for `solar_car` within 1 s (raise --timeout)" in err
    assert time.monotonic() - start < 30


@pytest.mark.extra("planners")
def test_unreachable_goal_gives_a_clear_message(tmp_path: Path) -> None:
    path = tmp_path / "unreachable.tnet"
    path.write_text(UNREACHABLE, encoding="utf-8")
    code, out, err = invoke(str(path), "--problem", "p")
    assert (code, out) == (1, "")
    assert "`p` has no plan" in err and "Traceback" not in err
    code, _, err = invoke(str(path), "--problem", "p", "--hierarchical", "--depth", "3")
    assert code == 1 and "within depth 3 (raise --depth)" in err


@pytest.mark.extra("planners")
def test_a_depth_bound_below_what_the_goals_need_is_refused_without_planning() -> None:
    start = time.monotonic()
    code, _, err = invoke(str(ASSEMBLY), "--problem", "solar_car", "--hierarchical", "--depth", "5")
    assert code == 1
    assert "`solar_car` has no plan within depth 5: its goals on `attached` need a task tree at least 6 deep" in err
    assert time.monotonic() - start < 5  # Aries would take minutes to prove it


def shallowest_of(kb: ir.KnowledgeBase, problem: ir.Problem) -> tuple[int, str] | None:
    from thinknet_dsl.backends.planning.depth import shallowest
    from thinknet_dsl.backends.planning.hierarchy import compile_hierarchy
    from thinknet_dsl.model.lookup import default_top

    return shallowest(kb, compile_hierarchy(kb), problem, default_top(kb, problem))


@pytest.mark.parametrize(("parts", "depth"), [(1, 4), (6, 4), (7, 5), (24, 5), (25, 6), (27, 6)])
def test_the_counting_bound_follows_how_many_parts_one_tree_level_can_mount(kbs: dict, parts: int, depth: int) -> None:
    """LOAD > PlanAssembly > AssembleParts > PlacePart mounts at most 6 parts at depth 4; one
    level more of PlanAssembly{2,4} at most 4 x 6 = 24; 25 or more need a third level."""
    kb = kbs["assembly"]
    solar = kb.problems["solar_car"]
    attached = [a for a in solar.goal if a.predicate == "attached"]
    assert len(attached) == 27
    problem = solar.model_copy(update={"goal": tuple(attached[:parts])})
    assert shallowest_of(kb, problem) == (depth, "attached")


def test_goals_that_hold_initially_or_need_one_step_give_no_bound(kbs: dict) -> None:
    kb = kbs["assembly"]
    solar = kb.problems["solar_car"]
    done = solar.goal[0]
    assert shallowest_of(kb, solar.model_copy(update={"init": (done,), "goal": (done,)})) is None
    assert shallowest_of(kb, solar.model_copy(update={"goal": ()})) is None


@pytest.mark.extra("planners")
@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--planner", "fast-downwrd"], "no installed planner `fast-downwrd`; did you mean `fast-downward`?"),
        (["--planner", "fast-downward", "--hierarchical"], "`fast-downward` cannot read a task hierarchy"),
        (["--depth", "3"], "--depth bounds the search of aries only, not of `fast-downward`"),
        (["--planner", "sequential_plan_validator"], "no installed planner `sequential_plan_validator`"),
    ],
)
def test_planner_choice_errors_are_usage_errors(args: list[str], message: str) -> None:
    code, out, err = invoke(str(ASSEMBLY), "--problem", "desk_lamp", *args)
    assert (code, out) == (2, "")
    assert message in err


def test_unknown_problem_suggests_one() -> None:
    code, _, err = invoke(str(ASSEMBLY), "--problem", "desk_lam")
    assert code == 2 and "did you mean `desk_lamp`?" in err


# ----------------------------------------------------------------------------- every plan is verified


def first_fault(kb: ir.KnowledgeBase, problem: str, steps: list[dict]) -> tuple[int, str] | tuple[None, str]:
    """Where a plan breaks by the IR's semantics (not the verifier's): the 1-based step that cannot run
    and one predicate it lacks, else (None, an unmet goal's predicate)."""
    source = kb.problems[problem]
    state = {(a.predicate, *(x.name for x in a.args)) for a in source.init if not a.negated}
    for index, step in enumerate(steps, 1):
        action, values = kb.actions[step["action"]], step["parameters"]

        def fact(atom: ir.Atom, values: dict = values) -> tuple:
            return (atom.predicate, *(values.get(a.name, a.name) for a in atom.args))

        failing = [a for a in action.requires if (fact(a) in state) == a.negated]
        if failing:
            return index, failing[0].predicate
        state -= {fact(a) for a in action.effect if a.negated}
        state |= {fact(a) for a in action.effect if not a.negated}
    unmet = [a for a in source.goal if ((a.predicate, *(x.name for x in a.args)) in state) == a.negated]
    assert unmet, "the plan is valid"
    return None, unmet[0].predicate


def drop_leaf(node: dict, keep: list[bool]) -> dict:
    """`node` without the leaves whose entry in `keep` (consumed left to right) is False."""
    children = []
    for child in node["children"]:
        if child["children"]:
            children.append(drop_leaf(child, keep))
        elif keep.pop(0):
            children.append(child)
    return {**node, "children": children}


def planner_returning(monkeypatch: pytest.MonkeyPatch, change: object) -> list[dict]:
    """Make `tnetc solve`'s planner return its real plan as `change` alters it; the real plans, as returned."""
    from thinknet_dsl.backends.planning import solve as module

    real, returned = module.solve, []

    def wrapped(*args: object, **kwargs: object) -> tuple[dict, list]:
        plan, diagnostics = real(*args, **kwargs)
        returned.append(json.loads(json.dumps(plan)))
        return change(plan), diagnostics

    monkeypatch.setattr(module, "solve", wrapped)
    return returned


def without_step(index: int) -> object:
    """A change that drops step `index` (0-based, negative from the end) from the sequence and the tree."""

    def change(plan: dict) -> dict:
        steps = plan["subtask_sequence"]
        keep = [True] * len(steps)
        keep[index] = False
        changed = {**plan, "subtask_sequence": [s for s, k in zip(steps, keep, strict=True) if k]}
        if "tree" in plan:
            changed["tree"] = drop_leaf(plan["tree"], keep)
        return changed

    return change


@pytest.mark.extra("planners")
@pytest.mark.parametrize(
    ("mode", "index"),
    [("--flat", 0), ("--hierarchical", 0), ("--hierarchical", -1)],
    ids=["flat-step-cannot-run", "htn-step-cannot-run", "htn-goal-unmet"],
)
def test_an_invalid_plan_from_the_planner_is_reported_and_not_written(
    kbs: dict, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, mode: str, index: int
) -> None:
    change = without_step(index)
    returned = planner_returning(monkeypatch, change)
    out = tmp_path / "plan.json"
    code, stdout, err = invoke(str(ASSEMBLY), "--problem", "desk_lamp", mode, "-o", str(out))
    assert (code, stdout, out.exists()) == (1, "", False), err
    bad = change(returned[0])
    planner = bad["planner"]
    step, predicate = first_fault(kbs["assembly"], "desk_lamp", bad["subtask_sequence"])
    last = err.strip().splitlines()[-1]
    assert last.startswith(f"error: `{planner}` returned an invalid plan for `desk_lamp`: "), err
    assert last.endswith(f"the plan was not written to `{out}`")
    if step is not None:
        action = bad["subtask_sequence"][step - 1]["action"]
        assert f"step {step} `{action}" in last and "cannot run" in last and predicate in last
    else:
        assert f"goal `{predicate}" in last and "not reached" in last
    assert "assembly.tnet:" in err and "Traceback" not in err  # located at the `.tnet` source


@pytest.mark.extra("planners")
def test_a_tree_that_does_not_fit_the_hierarchy_is_reported(monkeypatch: pytest.MonkeyPatch) -> None:
    """The sequence runs and reaches the goal; only the tree drops a leaf."""

    def change(plan: dict) -> dict:
        keep = [True] * len(plan["subtask_sequence"])
        keep[0] = False
        return {**plan, "tree": drop_leaf(plan["tree"], keep)}

    planner_returning(monkeypatch, change)
    code, stdout, err = invoke(str(ASSEMBLY), "--problem", "desk_lamp", "--hierarchical")
    assert (code, stdout) == (1, ""), err
    assert "`aries` returned an invalid plan for `desk_lamp`: " in err and "the plan was not printed" in err
    assert "LOAD" in err.strip().splitlines()[-1]  # the root, whose children no longer fit its pattern


@pytest.mark.extra("planners")
@pytest.mark.parametrize("mode", ["--flat", "--hierarchical"])
def test_a_valid_plan_comes_out_unchanged(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, mode: str) -> None:
    returned = planner_returning(monkeypatch, lambda plan: plan)
    out = tmp_path / "plan.json"
    code, _, err = invoke(str(ASSEMBLY), "--problem", "desk_lamp", mode, "-o", str(out))
    assert code == 0, err
    assert json.loads(out.read_text(encoding="utf-8")) == returned[0]
    assert "verified" in err


GOALS_HOLD = """
domain d "no task, and the goal holds at the start"
predicate ready
action Prepare { requires not ready effect ready }
task Work { subtasks Prepare  sequence Prepare }
problem p { init { ready } goal { ready } }
"""


@pytest.mark.extra("planners")
def test_an_empty_hierarchical_plan_is_a_plan_without_a_tree(tmp_path: Path) -> None:
    """Aries returns it as a time-triggered plan, not a sequential one."""
    path = tmp_path / "holds.tnet"
    path.write_text(GOALS_HOLD, encoding="utf-8")
    code, out, err = invoke(str(path), "--problem", "p", "--hierarchical")
    assert code == 0, err
    assert json.loads(out) == {"problem": "p", "planner": "aries", "subtask_sequence": []}
