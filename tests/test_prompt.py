"""The prompt backend: the paper's input JSON, the rendered prompt, templates and their failures."""

from __future__ import annotations

import json
import re
from pathlib import Path

import jinja2
import pytest
from hypothesis import given
from hypothesis import strategies as st
from jinja2 import meta

from thinknet_dsl.backends import prompt
from thinknet_dsl.backends.prompt import TemplateProblem, emit_prompts, render_prompt, thinknet_input
from thinknet_dsl.model import ir, patterns
from thinknet_dsl.model.lookup import UnknownName
from thinknet_dsl.syntax.load import load

KIT = """
domain kit "Build small kits with one arm."
type part
type screw : part

/// Take one part with the gripper.
action PickPart(p: part "the single part to take") {}
/// Drive one screw.
action Fasten(s: screw "the screw to drive", turns: int = 3 "how many turns", tags: list[text] "notes") {}
/// Say that the kit is done.
action Report(msg: text "what to say") {}

/// Split the guide into ordered steps.
task PlanAssembly(guide: text "the part of the guide still to plan", depth: int = 0 "recursion depth") {
  subtasks PlanAssembly, PickPart "take the next part of this paragraph", Fasten
  sequence (PickPart Fasten){1,3}
  sequence PlanAssembly{2,3}
  until "only concrete steps on single parts remain"
  rule "One part per PickPart."
  rule "Never skip a screw."
  clarify guide "count every screw and name its position"
}

/// Build the whole kit.
task Build(what: text "the product") {
  subtasks PlanAssembly, Report
  sequence PlanAssembly Report
  until "the kit is reported done"
}

manager Build

problem lamp {
  describe "Make a desk lamp from a shade and two screws."
  objects { shade: part "half ping-pong ball" aka "half ball", "cup"; s: screw[2] "a small screw"; }
}

/// Long guides are split first.
example split_guide for PlanAssembly {
  input { guide = "attach the shade, then drive both screws" }
  output { PlanAssembly("attach the shade") PlanAssembly(guide = "drive both screws") }
}

/// A concrete step becomes actions.
example one_step for PlanAssembly {
  input { guide = "attach the shade with a screw" }
  output { PickPart(shade) Fasten(s[1], tags = ["tight"]) }
}
"""


def write(tmp_path: Path, text: str, name: str = "kit.tnet") -> ir.KnowledgeBase:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    resolution = load(path)
    assert not resolution.diagnostics, resolution.diagnostics
    return resolution.kb


@pytest.fixture
def kit(tmp_path: Path) -> ir.KnowledgeBase:
    return write(tmp_path, KIT)


def json_blocks(text: str) -> list:
    return [json.loads(block) for block in re.findall(r"```json\n(.*?)\n```", text, re.S)]


# ----------------------------------------------------------------------------- the input JSON


def test_input_has_exactly_the_papers_keys_in_order(kit):
    assert list(thinknet_input(kit, "PlanAssembly")) == [
        "task",
        "introduction",
        "task_parameters",
        "possible_subtasks",
        "subtask_descriptions",
        "subtask_parameters",
        "possible_subtask_sequences",
    ]


def test_input_values(kit):
    data = thinknet_input(kit, "PlanAssembly")
    assert data["task"] == "PlanAssembly"
    assert data["introduction"] == "Split the guide into ordered steps."
    assert data["task_parameters"]["guide"] == "<text> the part of the guide still to plan"
    assert data["task_parameters"]["depth"].startswith("<int> recursion depth")
    assert "0" in data["task_parameters"]["depth"]
    assert data["possible_subtasks"] == ["PlanAssembly", "PickPart", "Fasten"]
    assert data["subtask_descriptions"] == {
        "PlanAssembly": "Split the guide into ordered steps.",
        "PickPart": "take the next part of this paragraph",
        "Fasten": "Drive one screw.",
    }
    assert data["subtask_parameters"]["Fasten"] == {
        "s": {"type": "screw", "description": "the screw to drive"},
        "turns": {"type": "int", "description": "how many turns", "default": 3},
        "tags": {"type": "list[text]", "description": "notes"},
    }
    assert list(data["subtask_parameters"]) == ["PlanAssembly", "PickPart", "Fasten"]


def test_possible_sequences_are_the_ordered_union_of_pattern_examples(kit):
    task = kit.tasks["PlanAssembly"]
    sequences = thinknet_input(kit, "PlanAssembly")["possible_subtask_sequences"]
    assert ["PickPart", "Fasten"] in sequences
    assert ["PlanAssembly", "PlanAssembly"] in sequences
    assert sequences.index(["PickPart", "Fasten"]) < sequences.index(["PlanAssembly", "PlanAssembly"])
    automaton = patterns.compile_patterns(task.sequences)
    assert all(automaton.match(s) for s in sequences)
    assert sequences == [s for p in task.sequences for s in patterns.examples(p)]  # no overlap here


def test_possible_sequences_drop_duplicates_across_patterns(tmp_path):
    kb = write(tmp_path, "action A {}\naction B {}\ntask T { subtasks A, B; sequence A B?; sequence A | A B }\n")
    sequences = thinknet_input(kb, "T")["possible_subtask_sequences"]
    assert sorted(map(tuple, sequences)) == [("A",), ("A", "B")]


def test_values_fill_the_task_parameters(kit):
    data = thinknet_input(kit, "PlanAssembly", {"guide": "attach the shade"})
    assert data["task_parameters"] == {"guide": "attach the shade", "depth": 0}


def test_unknown_value_name_suggests_the_parameter(kit):
    with pytest.raises(UnknownName, match="did you mean `guide`"):
        thinknet_input(kit, "PlanAssembly", {"gide": "x"})


def test_unknown_task_is_a_key_error_with_a_suggestion(kit):
    with pytest.raises(KeyError) as caught:
        render_prompt(kit, "PlanAssembli")
    assert "did you mean `PlanAssembly`" in str(caught.value)


def test_unknown_problem(kit):
    with pytest.raises(UnknownName, match="did you mean `lamp`"):
        render_prompt(kit, "PlanAssembly", problem="lamps")


# ----------------------------------------------------------------------------- the prompt


def test_prompt_carries_the_input_json_and_an_output_example(kit):
    text = render_prompt(kit, "PlanAssembly")
    blocks = json_blocks(text)
    assert blocks[0] == thinknet_input(kit, "PlanAssembly")
    example = blocks[1]
    assert list(example) == ["subtask_sequence"]
    assert [step["action"] for step in example["subtask_sequence"]] == ["PickPart", "Fasten"]
    fasten = example["subtask_sequence"][1]["parameters"]
    assert set(fasten) == {"s", "turns", "tags"}
    assert fasten["turns"] == 3 and isinstance(fasten["tags"], list)


def test_prompt_states_rules_recursion_stop_and_clarify(kit):
    text = render_prompt(kit, "PlanAssembly")
    assert "One part per PickPart." in text and "Never skip a screw." in text
    assert text.index("One part per PickPart.") < text.index("Never skip a screw.")
    assert re.search(r"stop recursing[^\n]*only concrete steps on single parts remain", text)
    assert re.search(r"`guide`[^\n]*restate precisely: count every screw and name its position", text)
    build = render_prompt(kit, "Build")
    assert "the kit is reported done" in build and "recursing" not in build


def test_examples_are_given_in_source_order_and_the_shipped_prompt_shows_the_first(kit, tmp_path):
    emitter = prompt.PromptEmitter(kit)
    examples = emitter.context("PlanAssembly", emitter.input("PlanAssembly"))["examples"]
    assert [e["doc"] for e in examples] == ["Long guides are split first.", "A concrete step becomes actions."]
    assert json.loads(examples[1]["input_json"]) == {
        "task": "PlanAssembly",
        "task_parameters": {"guide": "attach the shade with a screw"},
    }
    assert json.loads(examples[1]["output_json"]) == {
        "subtask_sequence": [
            {"action": "PickPart", "parameters": {"p": "shade"}},
            {"action": "Fasten", "parameters": {"s": "s_1", "tags": ["tight"]}},
        ]
    }
    text = render_prompt(kit, "PlanAssembly")  # each example shown lengthens every call: one is
    assert "Long guides are split first." in text and "A concrete step becomes actions." not in text
    assert json_blocks(text)[-1] == {
        "subtask_sequence": [
            {"action": "PlanAssembly", "parameters": {"guide": "attach the shade"}},
            {"action": "PlanAssembly", "parameters": {"guide": "drive both screws"}},
        ]
    }
    user = tmp_path / "templates"
    user.mkdir()
    every = '{% extends "_base.j2" %}{% block examples %}{% for e in examples %}{{ e.output_json }}\n{% endfor %}'
    every += "{% endblock %}"
    (user / "task.j2").write_text(every, encoding="utf-8")
    shown = render_prompt(kit, "PlanAssembly", templates=user)
    assert shown.index('"attach the shade"') < shown.index('"p": "shade"')


def test_problem_objects_and_description(kit):
    text = render_prompt(kit, "PlanAssembly", problem="lamp")
    for name in ("shade", "s_1", "s_2"):  # the copies of a counted object on one line
        assert re.search(rf"^- (`\w+`, )*`{name}`(, `\w+`)* \((part|screw)\)", text, re.M), name
    assert re.search(r"^- `s_1`, `s_2` \(screw\): a small screw$", text, re.M)
    assert '"half ball"' in text and '"cup"' in text and "half ping-pong ball" in text
    assert "Make a desk lamp from a shade and two screws." not in text  # only the Manager needs it
    assert "s_3" not in text
    assert "s_1" not in render_prompt(kit, "PlanAssembly").split("# Examples")[0]


def test_manager_prompt_states_the_problem_description_as_the_task(kit):
    manager = render_prompt(kit, "Build", problem="lamp")
    planner = render_prompt(kit, "PlanAssembly", problem="lamp")
    heading = "# Task description\nMake a desk lamp from a shade and two screws."
    assert heading in manager and heading not in planner


def test_user_template_overrides_one_template(kit, tmp_path):
    user = tmp_path / "templates"
    user.mkdir()
    (user / "manager.j2").write_text("MANAGER {{ task }} / {{ problem.name }}\n", encoding="utf-8")
    assert render_prompt(kit, "Build", problem="lamp", templates=user) == "MANAGER Build / lamp\n"
    assert render_prompt(kit, "PlanAssembly", templates=user) == render_prompt(kit, "PlanAssembly")


def test_user_base_template_is_used_by_the_shipped_templates(kit, tmp_path):
    user = tmp_path / "templates"
    user.mkdir()
    (user / "_base.j2").write_text("BASE {% block goal %}{% endblock %}", encoding="utf-8")
    assert render_prompt(kit, "PlanAssembly", templates=user).startswith("BASE # Goal\nExpand one task node")


def test_planner_template_overrides_the_file_name(tmp_path):
    kb = write(tmp_path, KIT + 'planner splitter { tasks PlanAssembly template "split.j2" }\n')
    user = tmp_path / "templates"
    user.mkdir()
    (user / "split.j2").write_text("SPLIT {{ task }}", encoding="utf-8")
    assert render_prompt(kb, "PlanAssembly", templates=user) == "SPLIT PlanAssembly"


def test_manager_template_overrides_the_file_name(tmp_path):
    kb = write(tmp_path, KIT.replace("manager Build", 'manager Build { template "boss.j2" }'))
    user = tmp_path / "templates"
    user.mkdir()
    (user / "boss.j2").write_text("BOSS {{ task }}", encoding="utf-8")
    assert render_prompt(kb, "Build", templates=user) == "BOSS Build"
    assert render_prompt(kb, "PlanAssembly", templates=user).startswith("You are a robot task planner")


def test_missing_template_names_the_declaration_that_asked_for_it(tmp_path):
    kb = write(tmp_path, KIT + 'planner splitter { tasks PlanAssembly template "split.j2" }\n')
    with pytest.raises(TemplateProblem) as caught:
        render_prompt(kb, "PlanAssembly")
    message = str(caught.value)
    assert "`split.j2`" in message and "planner `splitter`" in message and "kit.tnet:" in message


def test_broken_user_template_reports_file_and_line(kit, tmp_path):
    user = tmp_path / "templates"
    user.mkdir()
    (user / "task.j2").write_text("first line\n{{ task }}\n{% if %}\n", encoding="utf-8")
    with pytest.raises(TemplateProblem) as caught:
        render_prompt(kit, "PlanAssembly", templates=user)
    assert str(caught.value).startswith(f"{user / 'task.j2'}:3:")
    assert caught.value.line == 3


def test_broken_parent_template_reports_the_parent(kit, tmp_path):
    user = tmp_path / "templates"
    user.mkdir()
    (user / "_base.j2").write_text("a\nb\n{% for x in %}\n", encoding="utf-8")
    with pytest.raises(TemplateProblem, match=re.escape(f"{user / '_base.j2'}:3:")):
        render_prompt(kit, "PlanAssembly", templates=user)


def test_unknown_variable_is_caught_with_its_line(kit, tmp_path):
    user = tmp_path / "templates"
    user.mkdir()
    (user / "task.j2").write_text("{{ task }}\n\n{{ subtask_list }}\n", encoding="utf-8")
    with pytest.raises(TemplateProblem) as caught:
        render_prompt(kit, "PlanAssembly", templates=user)
    message = str(caught.value)
    assert message.startswith(f"{user / 'task.j2'}:3:") and "subtask_list" in message


def test_unknown_attribute_and_runtime_errors_are_template_problems(kit, tmp_path):
    user = tmp_path / "templates"
    user.mkdir()
    (user / "task.j2").write_text("{{ domain.nickname }}", encoding="utf-8")
    (user / "manager.j2").write_text("x\n{{ 1 // 0 }}", encoding="utf-8")
    with pytest.raises(TemplateProblem, match="nickname"):
        render_prompt(kit, "PlanAssembly", templates=user)
    with pytest.raises(TemplateProblem, match=re.escape(f"{user / 'manager.j2'}:2: ZeroDivisionError")):
        render_prompt(kit, "Build", templates=user)


def test_the_sandbox_refuses_unsafe_access(kit, tmp_path):
    user = tmp_path / "templates"
    user.mkdir()
    (user / "task.j2").write_text("{{ task.__class__.__mro__[1].__subclasses__() }}", encoding="utf-8")
    with pytest.raises(TemplateProblem):
        render_prompt(kit, "PlanAssembly", templates=user)


def test_include_of_a_missing_template_is_located(kit, tmp_path):
    user = tmp_path / "templates"
    user.mkdir()
    (user / "task.j2").write_text("a\n{% include 'nowhere.j2' %}", encoding="utf-8")
    with pytest.raises(TemplateProblem, match=re.escape(f"{user / 'task.j2'}:2: template `nowhere.j2` not found")):
        render_prompt(kit, "PlanAssembly", templates=user)


# ----------------------------------------------------------------------------- shipped templates


def _undeclared(env: jinja2.Environment, name: str) -> tuple[set[str], list[str]]:
    source = env.loader.get_source(env, name)[0]
    tree = env.parse(source)
    return meta.find_undeclared_variables(tree), [t for t in meta.find_referenced_templates(tree) if t]


def test_every_shipped_template_uses_exactly_the_variables_supplied(kit):
    env = prompt.environment()
    shipped = prompt.shipped_templates()
    assert {"task.j2", "manager.j2"} <= set(shipped)
    for name in shipped:
        assert _undeclared(env, name)[0] <= prompt.template_variables(name), name
    for name, supplied in prompt.MESSAGE_TEMPLATES.items():  # the runtime's messages: each uses all it is given
        assert name in shipped and _undeclared(env, name) == (set(supplied), []), name
    for entry in (prompt.TASK_TEMPLATE, prompt.MANAGER_TEMPLATE):
        used: set[str] = set()
        todo = [entry]
        while todo:
            variables, referenced = _undeclared(env, todo.pop())
            used |= variables
            todo += referenced
        assert used == prompt.template_variables() - {"introduction"}, entry  # said once: in the input JSON
    emitter = prompt.PromptEmitter(kit, "lamp")
    assert set(emitter.context("PlanAssembly", emitter.input("PlanAssembly"))) == prompt.template_variables()


def test_shipped_templates_render_every_task_with_and_without_a_problem(kit):
    for problem in (None, "lamp"):
        for task in kit.tasks:
            text = render_prompt(kit, task, problem=problem)
            assert task in text and "{{" not in text and "{%" not in text


# ----------------------------------------------------------------------------- the neighbourhood rule


def _large_kb(size: int) -> str:
    lines = ["domain big", "type thing"]
    lines += [f'/// Do step {i}.\naction Act{i}(x: thing "a thing") {{}}' for i in range(size)]
    for i in range(size):
        subs = [f"Act{i}", f"Act{(i + 1) % size}"] + ([f"Job{i + 1}"] if i + 1 < size else [])
        lines.append(
            f"/// Job number {i}.\ntask Job{i}(x: thing) {{\n  subtasks {', '.join(subs)}\n"
            f'  sequence {" ".join(subs)}\n  rule "keep job {i} small"\n}}'
        )
        lines.append(f"example ex{i} for Job{i} {{ output {{ {' '.join(f'{s}(o1)' for s in subs)} }} }}")
    lines.append("manager Job0")
    lines.append("problem world { objects { o1: thing; o2: thing; } }")
    return "\n".join(lines) + "\n"


def test_a_prompt_mentions_only_the_task_and_its_subtasks(tmp_path):
    kb = write(tmp_path, _large_kb(12), "big.tnet")
    names = set(kb.tasks) | set(kb.actions)
    for problem in (None, "world"):
        for task, decl in kb.tasks.items():
            text = render_prompt(kb, task, problem=problem)
            near = {task} | {s.name for s in decl.subtasks}
            assert near <= set(re.findall(r"\b(?:Act|Job)\d+\b", text))
            leaked = {n for n in names - near if re.search(rf"\b{n}\b", text)}
            assert not leaked, (task, leaked)


# ----------------------------------------------------------------------------- emitting files


def test_emit_prompts_writes_inputs_prompts_and_an_index(kit, tmp_path):
    out = tmp_path / "out"
    paths = emit_prompts(kit, out, problem="lamp")
    assert sorted(p.name for p in paths) == sorted(
        ["Build.json", "Build.prompt.txt", "PlanAssembly.json", "PlanAssembly.prompt.txt", "index.json"]
    )
    assert json.loads((out / "PlanAssembly.json").read_text(encoding="utf-8")) == thinknet_input(kit, "PlanAssembly")
    text = (out / "Build.prompt.txt").read_text(encoding="utf-8")
    assert text == render_prompt(kit, "Build", problem="lamp")
    index = json.loads((out / "index.json").read_text(encoding="utf-8"))
    assert index["problem"] == "lamp"
    assert {(e["task"], e["template"], e["input"], e["prompt"]) for e in index["tasks"]} == {
        ("Build", "manager.j2", "Build.json", "Build.prompt.txt"),
        ("PlanAssembly", "task.j2", "PlanAssembly.json", "PlanAssembly.prompt.txt"),
    }


def test_emitted_files_are_utf8_without_escapes(tmp_path):
    source = (
        "/// 拿起零件\naction Pick {}\naction Put {}\n"
        '/// 装配\ntask Load { subtasks Pick "取出", Put; sequence Pick Put }\n'
    )
    kb = write(tmp_path, source)
    out = tmp_path / "out"
    emit_prompts(kb, out)
    raw = (out / "Load.json").read_text(encoding="utf-8")
    assert "取出" in raw and "\\u" not in raw
    assert "装配" in (out / "Load.prompt.txt").read_text(encoding="utf-8")


# ----------------------------------------------------------------------------- JSON layout

_json = st.recursive(
    st.none() | st.booleans() | st.integers() | st.text(max_size=30),
    lambda inner: st.lists(inner, max_size=8) | st.dictionaries(st.text(max_size=12), inner, max_size=6),
    max_leaves=60,
)


@given(_json)
def test_pretty_json_round_trips_and_keeps_lines_short(value):
    text = prompt.pretty_json(value)
    assert json.loads(text) == value
    for line in text.splitlines():
        if len(line) > 100:  # only a line holding one over-long scalar or key may be wider
            assert line.strip().rstrip(",").count('", "') == 0, line


# ----------------------------------------------------------------------------- one node's values

SHOP = """
domain shop "A workbench."
type part
type tool
action Pick(p: part "the part to pick") {}
action Place(p: part "the part", onto: part "where it goes", how: text "how", turns: int = 3 "turns") {}
action Note(what: text "what to note", tags: list[text] "tags") {}
/// Mount one part.
task Mount(p: part "the part to mount", onto: part "where it goes", how: text "how to mount it") {
  subtasks Pick "take the part", Place "put it in place"
  sequence Pick(p) Place(p, onto, how)
}
task Either(a: part "one part", b: part "another part") {
  subtasks Pick "take one of them"
  sequence Pick(a)
  sequence Pick(b) Pick(b)
}
task Build(guide: text "what to build") {
  subtasks Mount "mount one part", Note "note what was done"
  sequence Mount{1,4} Note
}
task Write(guide: text "what to write") {
  subtasks Note
  sequence Note
}
problem bench {
  objects { base: part "the base plate"; bolt: part[2] "a bolt" aka "screw"; drill: tool "a drill"; }
}
"""


@pytest.fixture
def shop(tmp_path: Path) -> ir.KnowledgeBase:
    return write(tmp_path, SHOP, "shop.tnet")


def sections(text: str) -> dict[str, str]:
    return {part.split("\n", 1)[0]: part for part in re.split(r"(?m)^(?=# )", text)}


def test_the_prompt_states_what_the_patterns_fix_to_the_nodes_values(shop):
    values = {"p": "bolt_1", "onto": "base", "how": "screw it in"}
    text = render_prompt(shop, "Mount", values=values, problem="bench")
    assert sections(text)["# Fixed values"].splitlines()[1:4] == [
        "The sequences fix these parameters; write exactly:",
        '- "bolt_1" (this node\'s `p`) for `Pick.p`, `Place.p`',
        '- "base" (this node\'s `onto`) for `Place.onto`',
    ]
    assert '- "screw it in" (this node\'s `how`) for `Place.how`' in text
    long = render_prompt(shop, "Mount", values={**values, "how": "screw it in " * 5}, problem="bench")
    assert "- this node's `how` for `Place.how`" in long
    unknown = render_prompt(shop, "Mount")  # a compile: the values are not known yet
    assert "- this node's `p` for `Pick.p`, `Place.p`" in unknown
    either = render_prompt(shop, "Either", values={"a": "base", "b": "bolt_2"}, problem="bench")
    assert '- "base" (this node\'s `a`) for `Pick(a).p`' in either
    assert '- "bolt_2" (this node\'s `b`) for `Pick(b).p`' in either
    assert "# Fixed values" not in render_prompt(shop, "Build", problem="bench")


def test_the_output_example_is_a_reply_with_the_nodes_real_values(shop):
    values = {"p": "bolt_1", "onto": "base", "how": "screw it in"}
    text = render_prompt(shop, "Mount", values=values, problem="bench")
    assert json_blocks(sections(text)["# Output format"]) == [
        {
            "subtask_sequence": [
                {"action": "Pick", "parameters": {"p": "bolt_1"}},
                {"action": "Place", "parameters": {"p": "bolt_1", "onto": "base", "how": "screw it in", "turns": 3}},
            ]
        }
    ]
    assert "<" not in text.split("# Output format")[1] and "«" not in text
    build = json_blocks(sections(render_prompt(shop, "Build", problem="bench"))["# Output format"])[0]
    assert build["subtask_sequence"] == [  # free objects: the problem's, one per parameter; free texts: markers
        {"action": "Mount", "parameters": {"p": "base", "onto": "bolt_1", "how": "«text»"}},
        {"action": "Note", "parameters": {"what": "«text»", "tags": ["«text»"]}},
    ]
    unknown = json_blocks(sections(render_prompt(shop, "Mount"))["# Output format"])[0]
    assert unknown["subtask_sequence"][1]["parameters"] == {"p": "«p»", "onto": "«onto»", "how": "«how»", "turns": 3}


def test_every_marker_of_a_shipped_example_is_refused_and_a_filled_example_is_accepted(shop):
    from thinknet_dsl.runtime.validate import ReplyValidator
    from thinknet_dsl.verify.problem import ProblemContext

    validator = ReplyValidator(ProblemContext(shop, shop.problems["bench"]))
    values = {"Mount": {"p": "bolt_1", "onto": "base", "how": "screw it in"}, "Either": {"a": "base", "b": "bolt_2"}}
    for task in shop.tasks:
        text = render_prompt(shop, task, values=values.get(task), problem="bench")
        example = json_blocks(sections(text)["# Output format"])[0]
        found = validator.validate(task, values.get(task, {"guide": "g"}), example)
        markers = re.findall(r"«[^»]*»", json.dumps(example, ensure_ascii=False))
        assert [f.code for f in found.findings] == ["TN713"] * len(markers), task
        assert found.format_ok, task


def test_a_prompt_lists_only_the_objects_its_subtasks_can_take(shop):
    build = sections(render_prompt(shop, "Build", problem="bench"))["# Objects"]
    assert '- `bolt_1`, `bolt_2` (part): a bolt; also called "screw"' in build
    assert "`base` (part): the base plate" in build and "drill" not in build
    mount = render_prompt(shop, "Mount", values={"p": "bolt_1", "onto": "base", "how": "x"}, problem="bench")
    listed = re.findall(r"`(\w+)`", sections(mount)["# Objects"].split("\n", 2)[2])
    assert listed == ["base", "bolt_1"]  # the pattern binds every object parameter: only the node's own objects
    assert "# Objects" not in render_prompt(shop, "Write", problem="bench")  # its subtasks take no object
