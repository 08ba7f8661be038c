"""The planning backend: IR -> HTN structure, unified-planning problems, PDDL/HDDL files and their name map."""

from __future__ import annotations

import itertools
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner
from conftest import need_extra

from thinknet_dsl.backends.planning.build import planning_problem, planning_problems
from thinknet_dsl.backends.planning.hierarchy import Hierarchy, compile_hierarchy
from thinknet_dsl.cli import main
from thinknet_dsl.compiler import compile_file
from thinknet_dsl.model import ir
from thinknet_dsl.model.patterns import compile_patterns

ROOT = Path(__file__).parent.parent
EXAMPLES = {"assembly": ROOT / "examples" / "assembly.tnet", "clear_table": ROOT / "examples" / "clear_table.tnet"}


def load(path: Path) -> ir.KnowledgeBase:
    compilation = compile_file(path)
    assert not [d for d in compilation.diagnostics if d.is_error], compilation.diagnostics
    return compilation.kb


def kb_of(tmp_path: Path, text: str, name: str = "kb.tnet") -> ir.KnowledgeBase:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return load(path)


@pytest.fixture(scope="module")
def assembly() -> ir.KnowledgeBase:
    return load(EXAMPLES["assembly"])


@pytest.fixture(scope="module")
def clear_table() -> ir.KnowledgeBase:
    return load(EXAMPLES["clear_table"])


def source_line(path: Path, pattern: str) -> int:
    """The 1-based line of the first match of `pattern` in a file (read from the source, not the IR)."""
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if re.search(pattern, line):
            return number
    raise AssertionError(f"{pattern!r} not in {path}")


# ----------------------------------------------------------------------------- lazy import


def _modules_after(commands: list[list[str]], out: Path) -> bool:
    """Run CLI commands in a fresh interpreter; whether unified_planning was imported by them."""
    code = f"""
import sys
from click.testing import CliRunner
from thinknet_dsl.cli import main
for args in {commands!r}:
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, (args, result.output)
print(any(name.split(".")[0] == "unified_planning" for name in sys.modules))
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    return done.stdout.strip() == "True"


@pytest.mark.extra("planners")
def test_check_and_prompt_compile_do_not_load_unified_planning(tmp_path: Path) -> None:
    file = str(EXAMPLES["assembly"])
    light = [["check", file, "--no-cache"], ["compile", file, "-t", "prompt", "-o", str(tmp_path), "--no-cache"]]
    assert _modules_after(light, tmp_path) is False
    # the same probe sees it once a planning target runs
    assert _modules_after([["compile", file, "-t", "pddl", "-o", str(tmp_path), "--no-cache"]], tmp_path) is True


# ----------------------------------------------------------------------------- hierarchy (no unified-planning)


def methods_of(hierarchy: Hierarchy, task: str) -> list[list[str]]:
    return [[step.word for step in m.steps] for m in hierarchy.methods if m.task == task]


def test_sequence_statements_become_methods_and_auxiliary_tasks(assembly: ir.KnowledgeBase) -> None:
    h = compile_hierarchy(assembly)
    plan = methods_of(h, "PlanAssembly")
    # sequence AssembleParts{1,6}: one method per count; sequence PlanAssembly{2,4}: likewise (recursive)
    assert plan[:6] == [["AssembleParts"] * k for k in range(1, 7)]
    assert plan[6:9] == [["PlanAssembly"] * k for k in range(2, 5)]
    # sequence PlanAssembly{1,2} AssembleParts{1,4}: two auxiliary tasks in order
    (first, second), rest = plan[9], plan[10:]
    assert rest == []
    assert methods_of(h, first) == [["PlanAssembly"], ["PlanAssembly"] * 2]
    assert methods_of(h, second) == [["AssembleParts"] * k for k in range(1, 5)]
    for aux in (first, second):
        spec = h.tasks[aux]
        assert spec.auxiliary and spec.word == "PlanAssembly" and aux.startswith("PlanAssembly__")
        assert spec.params == ()  # PlanAssembly has only a text parameter
    assert methods_of(h, "LOAD") == [
        ["LocateParts", "PickParts", "ClassifyParts", "PlanAssembly", "FinalCheck", "ReportCompletion"]
    ]
    assert h.diagnostics == []


def test_bound_arguments_are_shared_and_unbound_ones_free(assembly: ir.KnowledgeBase) -> None:
    h = compile_hierarchy(assembly)
    (mount,) = [m for m in h.methods if m.task == "AssembleParts"]
    assert [(v.name, v.type) for v in mount.params] == [("part", "part"), ("onto", "part")]  # `plan` is text
    assert [step.args for step in mount.steps] == [("part",), ("part",), ("part", "onto"), ("part", "onto")]
    two = next(
        m for m in h.methods if m.task == "PlanAssembly" and len(m.steps) == 2 and m.steps[0].word == "AssembleParts"
    )
    # AssembleParts written without arguments: each occurrence gets its own free part and onto
    args = [a for step in two.steps for a in step.args]
    assert len(set(args)) == 4 and {v.type for v in two.params} == {"part"}


def test_nested_choice_and_repetition_carry_the_parameters_they_use(clear_table: ir.KnowledgeBase) -> None:
    h = compile_hierarchy(clear_table)
    (clear,) = [m for m in h.methods if m.task == "ClearTable"]
    # sequence SurveyTable PutAwayUtensil(_, bin)* ClearDishes(rack)? WipeTable?
    assert clear.steps[0].word == "SurveyTable"
    star, dishes, wipe = (h.tasks[s.word] for s in clear.steps[1:])
    assert [v.name for v in star.params] == ["bin"]
    assert [v.name for v in dishes.params] == ["rack"]
    assert wipe.params == ()
    assert methods_of(h, star.name) == [[], ["PutAwayUtensil", star.name]]  # recursive: () | body rest
    assert methods_of(h, dishes.name) == [[], ["ClearDishes"]]
    recursive = next(m for m in h.methods if m.task == star.name and m.steps)
    utensil, into = recursive.steps[0].args
    assert into == "bin" and next(v.type for v in recursive.params if v.name == utensil) == "utensil"
    # (PickUtensil(utensil) | LiftUtensil(utensil, _)) DropInBin(utensil, into)
    (put,) = [m for m in h.methods if m.task == "PutAwayUtensil"]
    choice = h.tasks[put.steps[0].word]
    assert [v.name for v in choice.params] == ["utensil"]
    assert methods_of(h, choice.name) == [["PickUtensil"], ["LiftUtensil"]]
    assert methods_of(h, "UnstackBowls") == [["PutAwayDish"], ["Unstack", "PutInRack", "UnstackBowls"]]


HEADER = """
domain d "test"
type thing
predicate ready
action A(t: thing) { requires ready effect ready }
action B { requires ready effect ready }
action C(t: thing) { requires ready effect ready }
"""


def language(h: Hierarchy, task: str, actions: set[str], limit: int) -> set[tuple[str, ...]]:
    """Every action sequence of at most `limit` steps that `task` decomposes into (a fixpoint)."""
    found: dict[str, set[tuple[str, ...]]] = {name: set() for name in h.tasks}
    changed = True
    while changed:
        changed = False
        for method in h.methods:
            seqs: set[tuple[str, ...]] = {()}
            for step in method.steps:
                options = {(step.word,)} if step.word in actions else found[step.word]
                seqs = {a + b for a in seqs for b in options if len(a) + len(b) <= limit}
            if not seqs <= found[method.task]:
                found[method.task] |= seqs
                changed = True
    return found[task]


@pytest.mark.parametrize(
    "pattern",
    [
        "A B? C*",
        "(A | B C)+",
        "A{2,4} B",
        "(A B){0,2} | C",
        "A{3,}",
        "(A | B){1,3} C?",
        "((A | B) C?){2}",
        "A (B | C{2,3})* A",
    ],
)
def test_methods_derive_exactly_what_the_pattern_matches(tmp_path: Path, pattern: str) -> None:
    kb = kb_of(tmp_path, HEADER + f"task T {{ subtasks A, B, C\n sequence {pattern} }}\nmanager T\n")
    limit = 6
    derived = language(compile_hierarchy(kb), "T", set(kb.actions), limit)
    automaton = compile_patterns(kb.tasks["T"].sequences)
    words = ["A", "B", "C"]
    matched = {
        seq
        for n in range(limit + 1)
        for seq in itertools.product(words, repeat=n)
        if automaton.match(list(seq)) is not None
    }
    assert derived == matched


def test_large_repetition_stays_linear(tmp_path: Path) -> None:
    kb = kb_of(tmp_path, HEADER + "task T { subtasks A\n sequence A{1,40} }\nmanager T\n")
    h = compile_hierarchy(kb)
    assert len(h.methods) <= 2 * 40 + 10
    assert sum(len(m.steps) for m in h.methods) <= 4 * 40 + 40
    lengths = {len(seq) for seq in language(h, "T", {"A"}, 45)}
    assert lengths == set(range(1, 41))


EMPTY_CLAUSES = """
domain d "test"
type thing
predicate done(t: thing)
action Mark(t: thing) { effect done(t) }
action Check(t: thing) { requires done(t) }
action Report {}
task T(t: thing) {
  subtasks Mark, Check, Report
  sequence Mark(t) Check(t) Report | Report
}
manager T
problem p { objects { x: thing } goal { done(x) } task T(t = x) }
"""


@pytest.mark.extra("planners")
def test_actions_without_requires_or_effect_are_exported_as_such(tmp_path: Path) -> None:
    kb = kb_of(tmp_path, EMPTY_CLAUSES)
    h = compile_hierarchy(kb)
    assert methods_of(h, "T") == [["Mark", "Check", "Report"], ["Report"]] and h.diagnostics == []
    planning = planning_problem(kb, "p", hierarchical=True)
    actions = {a.name: a for a in planning.problem.actions}
    assert sorted(actions) == ["Check", "Mark", "Report"] and planning.diagnostics == []
    assert (actions["Mark"].preconditions, [str(e) for e in actions["Mark"].effects]) == ([], ["done(t) := true"])
    assert ([str(c) for c in actions["Check"].preconditions], actions["Check"].effects) == (["done(t)"], [])
    assert (actions["Report"].parameters, actions["Report"].preconditions, actions["Report"].effects) == ([], [], [])


# ----------------------------------------------------------------------------- unified-planning problems


@pytest.mark.extra("planners")
def test_types_predicates_and_actions(clear_table: ir.KnowledgeBase, assembly: ir.KnowledgeBase) -> None:
    from unified_planning.shortcuts import Not

    problem = planning_problem(clear_table, "after_dinner", hierarchical=False).problem
    bowl = problem.user_type("bowl")
    assert bowl.father.name == "dish" and bowl.father.father.name == "item"
    flat = planning_problem(assembly, "desk_lamp", hierarchical=False).problem
    assert [p.name for p in flat.action("PlacePart").parameters] == ["part", "onto"]  # `plan: text` dropped
    assert flat.action("LocateParts").parameters == []  # `parts: list[text]` dropped
    pick = flat.action("PickPart")
    final_checked = flat.fluent("final_checked")
    assert Not(final_checked()) in pick.preconditions
    effects = {(str(e.fluent), e.value.bool_constant_value()) for e in pick.effects}
    assert effects == {("holding(part)", True), ("hand_empty", False), ("camera_ready", True)}


@pytest.mark.extra("planners")
def test_objects_init_and_goals(assembly: ir.KnowledgeBase) -> None:
    source = assembly.problems["solar_car"]
    problem = planning_problem(assembly, "solar_car", hierarchical=False).problem
    names = {o.name for o in problem.all_objects}
    assert {"bracket_1", "bracket_2", "bracket_3", "bracket_4", "screwdriver", "chassis"} <= names
    assert "bracket" not in names
    assert len(names) == sum(decl.count or 1 for decl in source.objects)
    assert problem.object("screwdriver").type.name == "tool"
    true = {str(f) for f, v in problem.initial_values.items() if v.is_true()}
    assert true == {"hand_empty", "camera_ready"}  # closed world: everything else is false
    assert len(problem.goals) == len(source.goal)


@pytest.mark.extra("planners")
def test_initial_task_network(assembly: ir.KnowledgeBase, clear_table: ir.KnowledgeBase, tmp_path: Path) -> None:
    lamp = planning_problem(assembly, "desk_lamp", hierarchical=True).problem
    assert [str(t) for t in lamp.task_network.subtasks] == ["t1: LOAD()"]
    dinner = planning_problem(clear_table, "after_dinner", hierarchical=True).problem
    assert [str(t) for t in dinner.task_network.subtasks] == ["t1: ClearTable(dish_rack, cutlery_bin)"]
    # an object argument left out of the problem's `task` call is chosen by the planner
    kb = kb_of(tmp_path, EMPTY_CLAUSES.replace("task T(t = x)", ""))
    network = planning_problem(kb, "p", hierarchical=True).problem.task_network
    assert [v.name for v in network.variables] == ["t"]


@pytest.mark.extra("planners")
def test_names_that_clash_in_pddl_stay_distinct(tmp_path: Path) -> None:
    kb = kb_of(
        tmp_path,
        """
domain d "test"
type pick
predicate Pick(p: pick)
action PICK(p: pick) { requires Pick(p) effect not Pick(p) }
problem q { objects { pIck: pick } init { Pick(pIck) } goal { not Pick(pIck) } }
""",
    )
    planning = planning_problem(kb, "q", hierarchical=False)
    kinds = {(o.kind, o.name) for o in planning.names.origins.values()}
    assert kinds == {("type", "pick"), ("predicate", "Pick"), ("action", "PICK"), ("object", "pIck")}
    assert len({name.lower() for name in planning.names.origins}) == 4


# ----------------------------------------------------------------------------- PDDL / HDDL files


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> Path:
    need_extra("planners")
    out = tmp_path_factory.mktemp("pddl")
    for path in EXAMPLES.values():
        result = CliRunner().invoke(
            main, ["compile", str(path), "-t", "pddl", "-t", "hddl", "-o", str(out / path.stem), "--no-cache"]
        )
        assert result.exit_code == 0, result.output
    return out


@pytest.mark.parametrize("example", sorted(EXAMPLES))
def test_files_written(exported: Path, example: str) -> None:
    kb = load(EXAMPLES[example])
    files = sorted(p.name for p in (exported / example).iterdir())
    expected = [f"{kb.domain.name}.domain.{ext}" for ext in ("hddl", "pddl")]
    expected += [f"{name}.problem.{ext}" for name in kb.problems for ext in ("hddl", "pddl")]
    assert files == sorted([*expected, f"{kb.domain.name}.names.hddl.json", f"{kb.domain.name}.names.pddl.json"])


@pytest.mark.parametrize("example", sorted(EXAMPLES))
def test_pddl_parses_with_the_independent_pddl_package(exported: Path, example: str) -> None:
    from pddl import parse_domain, parse_problem

    kb = load(EXAMPLES[example])
    domain = parse_domain(exported / example / f"{kb.domain.name}.domain.pddl")
    assert {a.name for a in domain.actions} == {name.lower() for name in kb.actions}
    assert {str(t) for t in domain.types} >= set(kb.types)
    for name, source in kb.problems.items():
        problem = parse_problem(exported / example / f"{name}.problem.pddl")
        assert problem.name == name and problem.domain_name == domain.name
        assert {o.name for o in problem.objects} == set(source.instances())
        assert len(problem.goal.operands) == len(source.goal)


def test_pddl_keeps_the_type_hierarchy(exported: Path) -> None:
    from pddl import parse_domain

    domain = parse_domain(exported / "clear_table" / "clear_table.domain.pddl")
    parents = {str(k): str(v) for k, v in domain.types.items()}
    assert parents["bowl"] == "dish" and parents["dish"] == "item" and parents["rack"] == "place"


@pytest.mark.parametrize("example", sorted(EXAMPLES))
@pytest.mark.parametrize("ext", ["pddl", "hddl"])
def test_unified_planning_reads_every_export_back(exported: Path, example: str, ext: str) -> None:
    from unified_planning.io import PDDLReader

    kb = load(EXAMPLES[example])
    hierarchy = compile_hierarchy(kb)
    for name, source in kb.problems.items():
        read = PDDLReader().parse_problem(
            str(exported / example / f"{kb.domain.name}.domain.{ext}"),
            str(exported / example / f"{name}.problem.{ext}"),
        )
        assert len(read.actions) == len(kb.actions)
        assert len(read.all_objects) == len(source.instances())
        if ext == "hddl":
            assert len(read.methods) == len(hierarchy.methods)
            assert len(read.tasks) == len(hierarchy.tasks)
            assert len(read.task_network.subtasks) == 1


@pytest.mark.extra("planners")
def test_one_domain_fits_every_problem(assembly: ir.KnowledgeBase, clear_table: ir.KnowledgeBase) -> None:
    from unified_planning.io import PDDLWriter

    for kb in (assembly, clear_table):
        for hierarchical in (False, True):
            _, plannings = planning_problems(kb, hierarchical=hierarchical)
            texts = {PDDLWriter(p.problem).get_domain() for p in plannings.values()}
            assert len(texts) == 1


def test_the_name_map_leads_back_to_the_source(exported: Path) -> None:
    path = EXAMPLES["assembly"]
    names = json.loads((exported / "assembly" / "assembly.names.hddl.json").read_text(encoding="utf-8"))
    domain_text = (exported / "assembly" / names["domain_file"]).read_text(encoding="utf-8")
    declared = re.findall(r"\(:(?:action|task|method) (\S+)", domain_text)
    assert declared and all(name in names["names"] for name in declared)
    pick = names["names"]["pickpart"]
    line = source_line(path, r"^action PickPart\(")
    assert (pick["kind"], pick["name"], pick["span"].split(":")[1]) == ("action", "PickPart", str(line))
    assert pick["parameters"] == {"?part": "part"}
    assert names["names"]["placepart"]["parameters"] == {"?part": "part", "?onto": "onto"}
    aux = [entry for entry in names["names"].values() if entry.get("auxiliary") and entry["kind"] == "task"]
    assert {entry["name"] for entry in aux} == {"PlanAssembly"}
    seq_line = source_line(path, r"sequence PlanAssembly\{1,2\} AssembleParts\{1,4\}")
    assert {int(entry["span"].split(":")[1]) for entry in aux} == {seq_line}
    bracket = names["problems"]["solar_car"]["objects"]["bracket_2"]
    assert (bracket["name"], bracket["span"].split(":")[1]) == (
        "bracket_2",
        str(source_line(path, r"bracket: +part\[4\]")),
    )


def test_the_excerpts_in_the_docs_are_what_the_compiler_writes(exported: Path) -> None:
    blocks = re.findall(r"```(pddl|hddl)\n(.*?)```", (ROOT / "docs" / "planning.md").read_text(encoding="utf-8"), re.S)
    assert len(blocks) >= 5
    for ext, block in blocks:
        written = "".join(p.read_text(encoding="utf-8") for p in exported.glob(f"*/*.{ext}"))
        assert block in written, block
