"""Import and export of the paper's knowledge-base JSON."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from thinknet_dsl.backends.planning.solve import solve
from thinknet_dsl.backends.thinknet_json import export_thinknet_json, import_thinknet_json
from thinknet_dsl.compiler import compile_file
from thinknet_dsl.diagnostics.codes import Severity
from thinknet_dsl.model import ir
from thinknet_dsl.model.compare import strip_spans
from thinknet_dsl.syntax.format import format_module
from thinknet_dsl.syntax.parse import parse_text
from thinknet_dsl.verify.plan import PlanFile, Step
from thinknet_dsl.verify.problem import ProblemContext
from thinknet_dsl.verify.report import verify

REFERENCE = Path(__file__).parent.parent.parent / "shared" / "reference" / "think_net_prompt" / "planner_LOAD.json"


def knowledge_base(module: ir.Module) -> ir.KnowledgeBase:
    """A `KnowledgeBase` of one module's declarations (what the resolver does for a single file)."""
    decls = module.declarations
    return ir.KnowledgeBase(
        domain=next(d for d in decls if isinstance(d, ir.Domain)),
        actions={d.name: d for d in decls if isinstance(d, ir.Action)},
        tasks={d.name: d for d in decls if isinstance(d, ir.Task)},
        managers=tuple(d for d in decls if isinstance(d, ir.Manager)),
        planners={d.name: d for d in decls if isinstance(d, ir.Planner)},
    )


def imported(data: object, path: str = "kb.json") -> ir.Module:
    module, diagnostics = import_thinknet_json(data, path)
    assert diagnostics == []
    return module


def through_source(module: ir.Module) -> ir.Module:
    """`module` printed as `.tnet` and parsed back."""
    result = parse_text(format_module(module), module.path)
    assert result.diagnostics == []
    return result.module


def kept(data: dict[str, Any]) -> dict[str, Any]:
    """`data` without what the module docstring says a round trip does not keep."""
    out = copy.deepcopy(data)
    for entry in out.values():
        entry["rules"].pop("parameters_description")
        entry["rules"]["subtask_descriptions"].sort()
        if not entry["isFunc"] and entry.get("function") == "none":
            entry["function"] = None
    return out


def declarations(module: ir.Module) -> dict[str, ir.Node]:
    return {getattr(d, "name", type(d).__name__): d for d in module.declarations}


def word(name: str) -> ir.Word:
    return ir.Word(call=ir.Call(name=name))


def repeat(name: str, count: int) -> ir.Repeat:
    return ir.Repeat(body=word(name), low=count, high=count)


# ----------------------------------------------------------------------------- the paper's file


@pytest.fixture(scope="module")
def reference() -> dict[str, Any]:
    if not REFERENCE.exists():
        pytest.skip("the paper's knowledge base is not available")
    return json.loads(REFERENCE.read_text(encoding="utf-8"))


def test_reference_imports_every_word(reference: dict[str, Any]) -> None:
    module = imported(reference, str(REFERENCE))
    found = declarations(module)
    domain = module.declarations[0]
    assert isinstance(domain, ir.Domain)
    assert domain.name == "planner_LOAD"
    for name, entry in reference.items():
        decl = found[name]
        assert isinstance(decl, ir.Action if entry["isFunc"] else ir.Task)
        assert decl.doc == entry["rules"]["action_description"]
        assert [(p.name, str(p.type), p.description) for p in decl.params] == [
            (p["name"], {"str": "text", "List[str]": "list[text]"}[p["type"]], p["description"])
            for p in entry["parameters"]
        ]
    assert found["LocateParts"].params[0].description.startswith(" 需要")
    assert found["ClassifyParts"].skill.name == "function_ClassifyParts"
    assert [ref.name for ref in found["Manager"].tasks] == ["LOAD"]
    (planner,) = [d for d in module.declarations if isinstance(d, ir.Planner)]
    assert (planner.name, [ref.name for ref in planner.tasks]) == ("planner_LOAD", ["LOAD"])


def test_reference_subtasks_and_sequences(reference: dict[str, Any]) -> None:
    found = declarations(imported(reference))
    load = found["LOAD"]
    assert [s.name for s in load.subtasks] == reference["LOAD"]["rules"]["possible_subtasks"]
    by_name = {s.name: s.description for s in load.subtasks}
    # LocateParts' own doc lacks the note on counts that LOAD's description adds; ClassifyParts' is the same.
    assert by_name["LocateParts"] == "根据指定的零件信息，查找并定位所有需要的零件，注意保留零件的个数信息"
    assert by_name["ClassifyParts"] is None
    plan = found["PlanAssembly"]
    assert strip_spans(plan.sequences) == strip_spans(
        (
            repeat("AssembleParts", 6),
            repeat("AssembleParts", 3),
            repeat("PlanAssembly", 2),
            repeat("PlanAssembly", 4),
            ir.Concat(items=(repeat("PlanAssembly", 2), repeat("AssembleParts", 2))),
        )
    )
    assert strip_spans(load.sequences[0]) == strip_spans(
        ir.Concat(items=tuple(map(word, reference["LOAD"]["rules"]["possible_subtasks"])))
    )


def test_reference_export_gives_the_file_back(reference: dict[str, Any]) -> None:
    exported = export_thinknet_json(knowledge_base(imported(reference)))
    assert kept(exported) == kept(reference)
    assert exported["ClassifyParts"]["rules"]["parameters_description"] is None
    assert exported["FinalCheck"]["rules"]["parameters_description"] == "checkPoints-需要检查的项目列表"
    assert exported["LOAD"]["function"] is None


def test_reference_round_trip_through_source(reference: dict[str, Any]) -> None:
    exported = export_thinknet_json(knowledge_base(through_source(imported(reference))))
    assert kept(exported) == kept(reference)
    assert list(exported) == list(reference)
    assert list(exported["LOAD"]) == ["isFunc", "isPlanner", "rules", "parameters", "planner", "function"]
    assert list(exported["LOAD"]["rules"]) == list(reference["LOAD"]["rules"])
    assert list(exported["PickPart"]) == list(reference["PickPart"])
    plan = exported["PlanAssembly"]["rules"]
    assert [d.split("-")[0] for d in plan["subtask_descriptions"]] == plan["possible_subtasks"]


@pytest.mark.extra("planners")
def test_reference_plans_by_its_hierarchy_alone(reference: dict[str, Any], tmp_path: Path) -> None:
    """Its actions have neither `requires` nor `effect`: to a planner they always run and change
    nothing, so Aries plans by the task hierarchy alone, and the plan verifies."""
    path = tmp_path / "planner_LOAD.tnet"
    text = format_module(imported(reference)) + '\nproblem lamp {\n  describe "Make a desk lamp."\n}\n'
    path.write_text(text, encoding="utf-8")
    kb = compile_file(path).kb
    plan, _ = solve(kb, "lamp", hierarchical=True)
    steps = [step["action"] for step in plan["subtask_sequence"]]
    assert plan["tree"]["task"] == "LOAD" and steps[-1] == "ReportCompletion"
    assert set(steps) <= {name for name, entry in reference.items() if entry["isFunc"]}
    sequence = tuple(Step(step["action"], step["parameters"]) for step in plan["subtask_sequence"])
    report = verify(ProblemContext(kb, kb.problems["lamp"]), PlanFile("plan.json", sequence))
    assert report.valid and report.cross.valid is True, [f.diagnostic.message for f in report.findings]


# ----------------------------------------------------------------------------- knowledge bases of our own

TIDY: dict[str, Any] = {
    "TidyRoom": {
        "isFunc": False,
        "isPlanner": True,
        "rules": {
            "action_description": "Put every item away, one shelf at a time.",
            "parameters_description": "items-what lies around",
            "possible_subtasks": ["PutAway", "TidyRoom"],
            "subtask_descriptions": [
                "PutAway-put one item away - never two at once",
                "TidyRoom-Put every item away, one shelf at a time.",
            ],
            "possible_subtask_sequences": [
                ["PutAway"],
                ["PutAway", "PutAway", "TidyRoom"],
                ["TidyRoom", "PutAway", "TidyRoom", "TidyRoom"],
            ],
        },
        "parameters": [
            {"name": "items", "type": "List[str]", "description": "what lies around"},
            {"name": "count", "type": "int", "description": "how many"},
        ],
        "planner": "tidy",
        "function": None,
    },
    "PutAway": {
        "isFunc": True,
        "isPlanner": False,
        "rules": {
            "action_description": "Put one item on its shelf.",
            "parameters_description": "item-the item",
            "possible_subtasks": [],
            "subtask_descriptions": [],
        },
        "parameters": [{"name": "item", "type": "str", "description": "the item"}],
        "planner": "tidy",
        "function": "arm.put_away",
    },
}

ODD: dict[str, Any] = {
    "Measure": {
        "isFunc": True,
        "isPlanner": True,
        "rules": {
            "action_description": "测量零件",
            "parameters_description": None,
            "possible_subtasks": [],
            "subtask_descriptions": [],
        },
        "parameters": [
            {"name": "spec", "type": "Dict[str, float]", "description": "规格"},
            {"name": "tags", "type": "list[tuple]", "description": ""},
            {"name": "scale", "type": "float", "description": "比例"},
        ],
        "function": "none",
    }
}


def test_own_knowledge_base_imports() -> None:
    found = declarations(imported(TIDY))
    tidy = found["TidyRoom"]
    assert [(s.name, s.description) for s in tidy.subtasks] == [
        ("PutAway", "put one item away - never two at once"),
        ("TidyRoom", None),
    ]
    assert strip_spans(tidy.sequences) == strip_spans(
        (
            word("PutAway"),
            ir.Concat(items=(repeat("PutAway", 2), word("TidyRoom"))),
            ir.Concat(items=(word("TidyRoom"), word("PutAway"), repeat("TidyRoom", 2))),
        )
    )
    assert [str(p.type) for p in tidy.params] == ["list[text]", "int"]
    assert found["PutAway"].skill.name == "arm.put_away"
    assert [ref.name for ref in found["tidy"].tasks] == ["TidyRoom", "PutAway"]
    assert found["kb"].name == "kb"


def test_own_knowledge_base_round_trip() -> None:
    exported = export_thinknet_json(knowledge_base(through_source(imported(TIDY))))
    assert kept(exported) == kept(TIDY)
    assert exported["TidyRoom"]["rules"]["subtask_descriptions"] == TIDY["TidyRoom"]["rules"]["subtask_descriptions"]
    assert exported["TidyRoom"]["rules"]["parameters_description"] == "items-what lies around count-how many"
    assert exported["PutAway"]["planner"] == "tidy"


def test_unknown_type_spellings_warn() -> None:
    module, diagnostics = import_thinknet_json(ODD, "odd.json")
    assert [(d.code, d.level) for d in diagnostics] == [("TN006", Severity.WARNING)] * 2
    assert "`$.Measure.parameters[0].type`" in diagnostics[0].message
    assert "`Dict[str, float]`" in diagnostics[0].message
    assert "`$.Measure.parameters[1].type`" in diagnostics[1].message
    measure = declarations(module)["Measure"]
    assert [str(p.type) for p in measure.params] == ["text", "list[text]", "float"]
    assert measure.skill is None
    exported = export_thinknet_json(knowledge_base(through_source(module)))["Measure"]
    assert [p["type"] for p in exported["parameters"]] == ["str", "List[str]", "float"]
    assert exported["function"] is None
    assert exported["isPlanner"] is True
    assert "planner" not in exported


def test_export_from_source() -> None:
    source = """
    domain d
    type part
    task Build(p: part, ps: list[part], n: int = 2) {
      "Build it."
      subtasks Fetch "fetch the part for Build", Join
      sequence Fetch{2} Join
      sequence (Fetch Join){2}
    }
    action Fetch(p: part) { "Fetch one part." skill arm.fetch(p) }
    action Join { "Join two parts." }
    manager Build
    planner builders { tasks Build, Fetch }
    planner others { tasks Fetch }
    """
    module = parse_text(source).module
    exported = export_thinknet_json(knowledge_base(module))
    assert list(exported) == ["Build", "Fetch", "Join"]
    build = exported["Build"]
    assert [p["type"] for p in build["parameters"]] == ["str", "List[str]", "int"]
    assert build["rules"]["subtask_descriptions"] == ["Fetch-fetch the part for Build", "Join-Join two parts."]
    assert build["rules"]["possible_subtask_sequences"] == [
        ["Fetch", "Fetch", "Join"],
        ["Fetch", "Join", "Fetch", "Join"],
    ]
    assert (build["isPlanner"], build["planner"], build["function"]) == (True, "builders", None)
    assert (exported["Fetch"]["planner"], exported["Fetch"]["function"]) == ("builders", "arm.fetch")
    assert exported["Join"]["function"] is None
    assert "planner" not in exported["Join"]


def test_export_of_general_patterns_lists_examples() -> None:
    from thinknet_dsl.model import patterns

    module = parse_text("domain d task T { subtasks A, B sequence A B? | B+ } action A {} action B {}").module
    exported = export_thinknet_json(knowledge_base(module))
    task = declarations(module)["T"]
    assert exported["T"]["rules"]["possible_subtask_sequences"] == patterns.examples(task.sequences[0])


# ----------------------------------------------------------------------------- malformed input


def sample() -> dict[str, Any]:
    return {
        "A": {
            "isFunc": False,
            "isPlanner": True,
            "rules": {
                "action_description": "a",
                "parameters_description": None,
                "possible_subtasks": ["B"],
                "subtask_descriptions": ["B-b"],
                "possible_subtask_sequences": [["B"]],
            },
            "parameters": [{"name": "x", "type": "str", "description": "x"}],
            "planner": None,
            "function": None,
        },
        "B": {
            "isFunc": True,
            "isPlanner": False,
            "rules": {
                "action_description": "b",
                "parameters_description": None,
                "possible_subtasks": [],
                "subtask_descriptions": [],
            },
            "parameters": [],
            "function": "f",
        },
    }


DELETE = object()


def broken(*keys: str | int, value: object = DELETE) -> dict[str, Any]:
    """`sample()` with the value at `keys` replaced, or deleted."""
    data = sample()
    parent = data
    for key in keys[:-1]:
        parent = parent[key]
    if value is DELETE:
        del parent[keys[-1]]
    else:
        parent[keys[-1]] = value
    return data


MALFORMED = [
    (["x"], "$"),
    (None, "$"),
    ({**sample(), "A": 3}, "$.A"),
    ({**sample(), "bad name": sample()["B"]}, '$["bad name"]'),
    (broken("A", "isFunc"), "$.A.isFunc"),
    (broken("A", "isFunc", value="yes"), "$.A.isFunc"),
    (broken("A", "isPlanner", value=1), "$.A.isPlanner"),
    (broken("A", "rules"), "$.A.rules"),
    (broken("A", "rules", value=[]), "$.A.rules"),
    (broken("A", "rules", "action_description", value=5), "$.A.rules.action_description"),
    (broken("A", "rules", "parameters_description", value=[]), "$.A.rules.parameters_description"),
    (broken("A", "rules", "possible_subtasks", value="B"), "$.A.rules.possible_subtasks"),
    (broken("A", "rules", "possible_subtasks", value=["B", 3]), "$.A.rules.possible_subtasks[1]"),
    (broken("A", "rules", "subtask_descriptions", value=["B: b"]), "$.A.rules.subtask_descriptions[0]"),
    (broken("A", "rules", "subtask_descriptions", value=[7]), "$.A.rules.subtask_descriptions[0]"),
    (broken("A", "rules", "subtask_descriptions", value=["B-b", "C-c"]), "$.A.rules.subtask_descriptions[1]"),
    (broken("A", "rules", "subtask_descriptions", value=["B-b", "B-c"]), "$.A.rules.subtask_descriptions[1]"),
    (broken("A", "rules", "possible_subtask_sequences"), "$.A.rules.possible_subtask_sequences"),
    (broken("A", "rules", "possible_subtask_sequences", value=[["B"], "B"]), "$.A.rules.possible_subtask_sequences[1]"),
    (broken("A", "rules", "possible_subtask_sequences", value=[[]]), "$.A.rules.possible_subtask_sequences[0]"),
    (
        broken("A", "rules", "possible_subtask_sequences", value=[["B"], ["B", 3]]),
        "$.A.rules.possible_subtask_sequences[1][1]",
    ),
    (broken("A", "parameters"), "$.A.parameters"),
    (broken("A", "parameters", value={}), "$.A.parameters"),
    (broken("A", "parameters", value=["x"]), "$.A.parameters[0]"),
    (broken("A", "parameters", 0, "name"), "$.A.parameters[0].name"),
    (broken("A", "parameters", 0, "name", value="x y"), "$.A.parameters[0].name"),
    (broken("A", "parameters", 0, "type", value=3), "$.A.parameters[0].type"),
    (broken("A", "parameters", 0, "description", value=None), "$.A.parameters[0].description"),
    (broken("A", "planner", value=3), "$.A.planner"),
    (broken("A", "planner", value="my planner"), "$.A.planner"),
    (broken("B", "function", value="do it!"), "$.B.function"),
    (broken("B", "rules", "possible_subtasks", value=["A"]), "$.B.rules"),
]


@pytest.mark.parametrize(("data", "path"), MALFORMED, ids=[path for _, path in MALFORMED])
def test_malformed_input_is_reported_at_its_json_path(data: object, path: str) -> None:
    module, diagnostics = import_thinknet_json(data, "kb.json")
    assert [d.code for d in diagnostics] == ["TN007"]
    assert f"`{path}`" in diagnostics[0].message
    assert diagnostics[0].is_error
    assert str(diagnostics[0].span) == "kb.json:1:1"
    assert isinstance(module.declarations[0], ir.Domain)


def test_good_words_survive_a_bad_one() -> None:
    module, diagnostics = import_thinknet_json({**sample(), "C": []}, "kb.json")
    assert len(diagnostics) == 1
    assert {"A", "B"} <= set(declarations(module))


def test_a_task_with_a_function_warns() -> None:
    module, diagnostics = import_thinknet_json(broken("A", "function", value="function_A"), "kb.json")
    assert [(d.code, d.level) for d in diagnostics] == [("TN007", Severity.WARNING)]
    assert "`$.A.function`" in diagnostics[0].message
    assert isinstance(declarations(module)["A"], ir.Task)


JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner, max_size=3),
    max_leaves=6,
)


def paths(value: object, prefix: tuple[str | int, ...] = ()) -> list[tuple[str | int, ...]]:
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else []
    return [prefix] + [p for key, child in items for p in paths(child, (*prefix, key))]


SAMPLE_PATHS = paths(sample())[1:]


@given(JSON)
def test_any_json_document_gives_diagnostics_not_exceptions(value: object) -> None:
    module, diagnostics = import_thinknet_json(value, "kb.json")
    assert isinstance(module.declarations[0], ir.Domain)
    assert all(d.code in {"TN006", "TN007"} for d in diagnostics)


@given(st.sampled_from(SAMPLE_PATHS), JSON)
def test_any_json_in_any_field_gives_diagnostics_not_exceptions(path: tuple[str | int, ...], value: object) -> None:
    module, diagnostics = import_thinknet_json(broken(*path, value=value), "kb.json")
    assert isinstance(module, ir.Module)
    assert all(d.code in {"TN006", "TN007"} for d in diagnostics)


@pytest.mark.parametrize(("stem", "name"), [("planner_LOAD", "planner_LOAD"), ("my kb-2", "my_kb_2"), ("3d", "_3d")])
def test_domain_is_named_after_the_file(stem: str, name: str) -> None:
    module, _ = import_thinknet_json({}, f"/some/dir/{stem}.json")
    assert module.declarations[0].name == name
