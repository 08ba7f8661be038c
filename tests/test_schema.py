"""The schema backend: JSON Schema (draft 2020-12) of each task word's reply."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest
from conftest import need_extra
from jsonschema import Draft202012Validator
from test_runtime_stub import SHOP as STUB_SHOP

from thinknet_dsl.backends.schema import ReplySchemas, emit_schemas, reply_schema
from thinknet_dsl.compiler import compile_file
from thinknet_dsl.model import calls, ir
from thinknet_dsl.model.lookup import UnknownName
from thinknet_dsl.runtime import Run, create_llm, expand, start_run
from thinknet_dsl.runtime.validate import ReplyValidator
from thinknet_dsl.syntax.load import load
from thinknet_dsl.verify.problem import ProblemContext

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"

SHOP = """
domain shop "A workbench."
type part
type screw : part
type tool

action Pick(p: part "the part to pick") {}
action Drive(s: screw "the screw", turns: int = 3 "turns", speed: float "rpm", tight: bool, notes: list[text]) {}
action Wait {}

/// Put the parts together.
task Assemble(guide: text "what to build") {
  subtasks Pick, Drive "drive one screw", Wait
  sequence Pick Drive{1,3}
  sequence Wait
}

task Forever {
  subtasks Pick, Wait
  sequence Pick+ Wait?
}

problem bench {
  objects { shade: part aka "lamp shade"; s: screw[2] aka "small screw"; hammer: tool; }
}
"""

PICK = {"action": "Pick", "parameters": {"p": "shade"}}
DRIVE = {"action": "Drive", "parameters": {"s": "s_1", "speed": 1.5, "tight": True, "notes": ["snug"]}}


@pytest.fixture
def shop(tmp_path: Path) -> ir.KnowledgeBase:
    path = tmp_path / "shop.tnet"
    path.write_text(SHOP, encoding="utf-8")
    resolution = load(path)
    assert not resolution.diagnostics, resolution.diagnostics
    return resolution.kb


def validator(kb: ir.KnowledgeBase, task: str, problem: str | None = None) -> Draft202012Validator:
    schema = reply_schema(kb, task, problem)
    Draft202012Validator.check_schema(schema)
    return Draft202012Validator(schema)


def reply(*steps: dict) -> dict:
    return {"subtask_sequence": list(steps)}


def with_params(step: dict, **changes) -> dict:
    params = {k: v for k, v in {**step["parameters"], **changes}.items() if v is not ...}
    return {"action": step["action"], "parameters": params}


def test_header_names_the_task(shop):
    schema = reply_schema(shop, "Assemble")
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert "Assemble" in schema["$id"] and "Assemble" in schema["title"]
    assert schema["required"] == ["subtask_sequence"] and schema["additionalProperties"] is False
    assert reply_schema(shop, "Assemble", "bench")["$id"] != schema["$id"]


def test_step_shape_follows_the_subtasks(shop):
    sequence = reply_schema(shop, "Assemble")["properties"]["subtask_sequence"]
    steps = sequence["items"]["anyOf"]
    assert [s["properties"]["action"] for s in steps] == [{"const": "Pick"}, {"const": "Drive"}, {"const": "Wait"}]
    drive = steps[1]["properties"]["parameters"]
    assert drive["required"] == ["s", "speed", "tight", "notes"]
    assert drive["properties"]["turns"] == {"type": "integer", "description": "turns", "default": 3}
    assert drive["properties"]["notes"] == {"type": "array", "items": {"type": "string"}}
    assert drive["properties"]["s"] == {"type": "string", "description": "the screw"}
    assert steps[1]["description"] == "drive one screw"
    assert (sequence["minItems"], sequence["maxItems"]) == (1, 4)


GOOD = [
    reply(PICK, DRIVE),
    reply(PICK, DRIVE, with_params(DRIVE, turns=5), DRIVE),
    reply({"action": "Wait", "parameters": {}}),
    reply(PICK, with_params(DRIVE, speed=2)),  # an integer is a number
]

BAD = {
    "unknown action": reply(PICK, {"action": "Hammer", "parameters": {}}),
    "wrong int": reply(PICK, with_params(DRIVE, turns="three")),
    "float for int": reply(PICK, with_params(DRIVE, turns=2.5)),
    "wrong bool": reply(PICK, with_params(DRIVE, tight="yes")),
    "wrong list item": reply(PICK, with_params(DRIVE, notes=["a", 1])),
    "missing param": reply(PICK, with_params(DRIVE, speed=...)),
    "extra param": reply(PICK, with_params(DRIVE, colour="red")),
    "missing parameters": reply({"action": "Wait"}),
    "extra step key": reply({"action": "Wait", "parameters": {}, "why": "x"}),
    "too many steps": reply(PICK, DRIVE, DRIVE, DRIVE, DRIVE),
    "too few steps": reply(),
    "extra top-level key": {"subtask_sequence": [PICK, DRIVE], "note": "hi"},
    "no sequence": {},
}


@pytest.mark.parametrize("good", GOOD)
def test_good_replies_validate(shop, good):
    assert list(validator(shop, "Assemble").iter_errors(good)) == []


@pytest.mark.parametrize("name", BAD)
def test_bad_replies_are_rejected(shop, name):
    assert not validator(shop, "Assemble").is_valid(BAD[name])


def test_unbounded_sequence_has_no_max_items(shop):
    sequence = reply_schema(shop, "Forever")["properties"]["subtask_sequence"]
    assert sequence["minItems"] == 1 and "maxItems" not in sequence
    assert validator(shop, "Forever").is_valid(reply(*[PICK] * 50))


def test_problem_restricts_objects_to_its_names_aliases_and_subtypes(shop):
    check = validator(shop, "Assemble", "bench")
    for name in ("shade", "lamp shade", "s_1", "s_2"):
        assert check.is_valid(reply(with_params(PICK, p=name), DRIVE)), name
    for name in ("hammer", "ghost", "s", "s_3", "small screw"):  # a counted group's alias is no one object
        assert not check.is_valid(reply(with_params(PICK, p=name), DRIVE)), name
    assert not check.is_valid(reply(PICK, with_params(DRIVE, s="shade")))
    assert check.is_valid(reply(PICK, with_params(DRIVE, s="s_2")))
    assert validator(shop, "Assemble").is_valid(reply(with_params(PICK, p="ghost"), DRIVE))


def test_unknown_names_suggest_the_closest(shop):
    with pytest.raises(UnknownName, match="did you mean `Assemble`"):
        reply_schema(shop, "Asemble")
    with pytest.raises(KeyError, match="did you mean `bench`"):
        reply_schema(shop, "Assemble", "bnch")
    with pytest.raises(UnknownName, match="`Pick` is an action, not a task"):
        reply_schema(shop, "Pick")


def test_emit_schemas_writes_one_file_per_task(shop, tmp_path):
    out = tmp_path / "out"
    paths = emit_schemas(shop, out, problem="bench")
    assert sorted(p.name for p in paths) == ["Assemble.schema.json", "Forever.schema.json"]
    written = json.loads((out / "Assemble.schema.json").read_text(encoding="utf-8"))
    assert written == reply_schema(shop, "Assemble", "bench")


def test_every_example_in_examples_validates_against_its_schema():
    files = sorted(EXAMPLES.glob("*.tnet"))
    if not files:
        pytest.skip("no examples/*.tnet yet")
    checked = 0
    for path in files:
        kb = load(path).kb
        for example in kb.examples:
            steps = [calls.step_of(c.name, kb.task_word(c.name).params, c.args) for c in example.output]
            errors = list(validator(kb, example.task.name).iter_errors(reply(*steps)))
            assert not errors, (path.name, example.name, [e.message for e in errors])
            checked += 1
    if not checked:
        pytest.skip("the examples declare no `example`")


# ----------------------------------------------------------------------------- a node's schema


@pytest.fixture(scope="module")
def stub_shop(tmp_path_factory: pytest.TempPathFactory) -> ir.KnowledgeBase:
    path = tmp_path_factory.mktemp("stub") / "shop.tnet"
    path.write_text(STUB_SHOP, encoding="utf-8")
    return load(path).kb


def params_of(step: dict) -> dict:
    return step["properties"]["parameters"]


def test_node_schema_fixes_the_bound_values_of_a_fixed_sequence(stub_shop):
    schemas = ReplySchemas(stub_shop, "bench")
    sequence = schemas.schema("Mount", {"p": "shade", "onto": "base"})["properties"]["subtask_sequence"]
    assert sequence["items"] is False and (sequence["minItems"], sequence["maxItems"]) == (2, 2)
    pick, place = sequence["prefixItems"]
    assert params_of(pick)["properties"]["p"] == {"const": "shade", "description": "the part to pick"}
    assert params_of(place)["properties"]["onto"] == {"const": "base", "description": "where it goes"}
    assert params_of(place)["required"] == ["p", "onto"]
    assert params_of(place)["properties"]["turns"]["type"] == "integer"  # not bound: free
    check = Draft202012Validator(schemas.schema("Mount", {"p": "shade", "onto": "base"}))
    place_step = {"action": "Place", "parameters": {"p": "shade", "onto": "base"}}
    assert check.is_valid(reply({"action": "Pick", "parameters": {"p": "shade"}}, place_step))
    assert not check.is_valid(reply({"action": "Pick", "parameters": {"p": "base"}}, place_step))
    assert not check.is_valid(reply(place_step, {"action": "Pick", "parameters": {"p": "shade"}}))  # the order
    assert not check.is_valid(reply({"action": "Pick", "parameters": {"p": "shade"}}))
    # The task word's schema (no node) leaves them free, as `--target schema` writes it.
    assert "prefixItems" not in reply_schema(stub_shop, "Mount", "bench")["properties"]["subtask_sequence"]


def test_node_schema_offers_each_pattern_word_that_can_stand_at_a_step(stub_shop):
    schemas = ReplySchemas(stub_shop, "bench")
    check = Draft202012Validator(schemas.schema("Either", {"a": "shade", "b": "base"}))
    for part, ok in (("shade", True), ("base", True), ("arm", False)):
        assert check.is_valid(reply({"action": "Pick", "parameters": {"p": part}})) is ok, part
    build = schemas.schema("Build", {"guide": "g"})
    sequence = build["properties"]["subtask_sequence"]
    assert (sequence["minItems"], sequence["maxItems"]) == (1, 6) and "prefixItems" not in sequence
    assert len(sequence["anyOf"]) == 4 + 6 + 2 and list(build["$defs"]) == ["Mount", "Check", "Build"]


def test_node_schema_spells_out_the_few_sequences_its_patterns_allow(stub_shop):
    """`Mount{1,4} | Check{1,6} | Build{1,2}`: each word alone, as often as its pattern says, never mixed."""
    check = Draft202012Validator(ReplySchemas(stub_shop, "bench").schema("Build", {"guide": "g"}))
    mount = {"action": "Mount", "parameters": {"p": "shade", "onto": "base"}}
    look = {"action": "Check", "parameters": {"p": "arm"}}
    build = {"action": "Build", "parameters": {"guide": "the shade"}}
    assert all(check.is_valid(reply(*[mount] * n)) for n in range(1, 5))
    assert check.is_valid(reply(*[look] * 6)) and check.is_valid(reply(build, build))
    assert not check.is_valid(reply(*[mount] * 5)) and not check.is_valid(reply(*[build] * 3))
    assert not check.is_valid(reply(mount, look)) and not check.is_valid(reply(build, mount))
    assert not check.is_valid(reply()) and not check.is_valid(reply(with_params(mount, p="lamp")))


def test_one_word_with_other_bound_values_is_another_step(tmp_path):
    path = tmp_path / "shop.tnet"
    path.write_text(STUB_SHOP.replace("sequence Pick(b)\n", "sequence Pick(b) Pick(b)\n"), encoding="utf-8")
    either = ReplySchemas(load(path).kb, "bench").schema("Either", {"a": "shade", "b": "base"})
    bound = {name: params_of(step)["properties"]["p"]["const"] for name, step in either["$defs"].items()}
    assert bound == {"Pick": "shade", "Pick_2": "base"}
    check = Draft202012Validator(either)
    assert check.is_valid(reply(*[{"action": "Pick", "parameters": {"p": "base"}}] * 2))
    assert not check.is_valid(reply(*[{"action": "Pick", "parameters": {"p": "shade"}}] * 2))


def test_node_schema_of_unboundedly_many_sequences_offers_the_words_at_every_step(shop):
    sequence = ReplySchemas(shop).schema("Forever", {})["properties"]["subtask_sequence"]  # Pick+ Wait?
    assert "maxItems" not in sequence and "anyOf" not in sequence
    assert [s["properties"]["action"]["const"] for s in sequence["items"]["anyOf"]] == ["Pick", "Wait"]


def test_node_schema_holds_literals(tmp_path):
    path = tmp_path / "lit.tnet"
    path.write_text(SHOP.replace("Pick Drive{1,3}", 'Pick Drive(_, 5, 1.5, true, ["x"])'), encoding="utf-8")
    resolution = load(path)
    assert not resolution.diagnostics, resolution.diagnostics
    check = Draft202012Validator(ReplySchemas(resolution.kb).schema("Assemble", {"guide": "g"}))
    drive = {"action": "Drive", "parameters": {"s": "s_1", "turns": 5, "speed": 1.5, "tight": True, "notes": ["x"]}}
    assert check.is_valid(reply(PICK, drive))
    assert not check.is_valid(reply(PICK, with_params(drive, turns=4)))
    assert not check.is_valid(reply(PICK, with_params(drive, tight=False)))
    assert not check.is_valid(reply(PICK, with_params(drive, turns=...)))  # a bound default must be given
    assert check.is_valid(reply({"action": "Wait", "parameters": {}}))


@pytest.fixture(scope="module")
def offline_runs() -> dict[str, tuple[ProblemContext, Run]]:
    need_extra("planners")
    kb = compile_file(EXAMPLES / "assembly.tnet").kb
    runs = {}
    for problem in ("desk_lamp", "solar_car"):
        context = ProblemContext.named(kb, problem)

        async def go(context: ProblemContext = context) -> Run:
            llm = create_llm("offline", context=context)
            return await expand(context, start_run(context, llm.name), llm)

        runs[problem] = (context, asyncio.run(go()))
    return runs


def step_variants(schema: dict, steps: list[dict], index: int) -> list[dict]:
    """The step schemas of `schema` that can stand at `index` of a reply of these `steps` and do its action."""
    sequence = schema["properties"]["subtask_sequence"]
    branches = [
        b["prefixItems"] for b in sequence.get("anyOf", [sequence]) if len(b.get("prefixItems", ())) == len(steps)
    ]
    items = [branch[index] for branch in branches] if branches else [sequence["items"]]
    options = [option for item in items for option in item.get("anyOf", [item])]
    options = [schema["$defs"][o["$ref"].removeprefix("#/$defs/")] if "$ref" in o else o for o in options]
    return [o for o in options if o["properties"]["action"]["const"] == steps[index]["action"]]


@pytest.mark.parametrize("problem", ["desk_lamp", "solar_car"])
def test_every_offline_reply_fits_its_node_schema_and_a_wrong_bound_value_does_not(offline_runs, problem):
    context, run = offline_runs[problem]
    nodes = {path: node for node, path, _ in run.walk()}
    validator = ReplyValidator(context)
    wrong = 0
    for exchange in run.exchanges:
        node = nodes[exchange.node]
        check = Draft202012Validator(context.schemas.schema(node.task, node.parameters))
        answer = json.loads(exchange.reply.text)
        assert list(check.iter_errors(answer)) == [], exchange.node
        for index, step in enumerate(answer["subtask_sequence"]):
            variants = step_variants(check.schema, answer["subtask_sequence"], index)
            for name, value in step["parameters"].items():
                if not all("const" in params_of(v)["properties"][name] for v in variants):
                    continue
                assert all(params_of(v)["properties"][name]["const"] == value for v in variants)
                steps = list(answer["subtask_sequence"])
                steps[index] = {"action": step["action"], "parameters": {**step["parameters"], name: f"not {value}"}}
                assert not check.is_valid(reply(*steps)), (exchange.node, name)
                assert not validator.validate(node.task, node.parameters, reply(*steps)).ok  # the validator agrees
                wrong += 1
    assert wrong >= 10  # the pattern binds many values: each one is pinned
