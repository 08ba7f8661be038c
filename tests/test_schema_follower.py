"""`tnetc plan` against a loopback server that follows each request's schema and reads nothing else
of it (no prompt): the node schemas alone constrain each reply enough that every node of the
assembly problems is accepted on its first call, with no binding error and no repair.

The server is sent the full schema: with the defaults (`json_schema`, not strict on a server that
is not OpenAI's), and in `json_object+schema` (llama-cpp-python's dialect). OpenAI's strict
`json_schema` cannot carry it whole: strict mode takes no `prefixItems`, so a fixed sequence's
order is not in the strict schema (docs/llm.md), and only the prompt or a grammar pins it there.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from jsonschema import Draft202012Validator
from openai_stub import NEUTRAL_TEXT, OpenAIStub, following_schema, instance_of, sent_schema

ROOT = Path(__file__).parent.parent
ASSEMBLY = ROOT / "examples" / "assembly.tnet"
#: The dialects that send each node's whole schema: the default's and llama-cpp-python's.
DIALECTS = ("auto", "json_object+schema")


@pytest.fixture(autouse=True)
def no_env(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("TNETC_LLM_API_KEY", "OPENAI_API_KEY", "TNETC_LLM_BASE_URL", "TNETC_NO_CACHE"):
        monkeypatch.delenv(name, raising=False)


def walk(nodes: list[dict]) -> list[dict]:
    """The nodes of a run file's tree, depth first."""
    return [found for node in nodes for found in (node, *walk(node["children"]))]


def plan(folder: Path, problem: str, pick: int, *options: str, dialect: str = "auto") -> tuple[dict, str]:
    """The run file and stderr of `tnetc plan` on `problem` against a server following the schema
    (each choice the `pick`-th); every reply it gave is checked to be valid for the schema it was sent."""
    run_file = folder / "run.json"
    command = [sys.executable, "-m", "thinknet_dsl.cli", "plan", "--no-cache", str(ASSEMBLY), "--problem", problem,
               "--llm", "openai:m", "--no-llm-cache", "--structured", dialect, "-o", str(run_file)]  # fmt: skip
    command += options
    with OpenAIStub(respond=following_schema(pick)) as stub:
        env = {**os.environ, "TNETC_LLM_BASE_URL": stub.base_url, "PYTHONPATH": os.pathsep.join(sys.path)}
        started = time.monotonic()
        done = subprocess.run(command, capture_output=True, text=True, cwd=folder, env=env, timeout=120, check=False)
        seconds = time.monotonic() - started
    saved = json.loads(run_file.read_text(encoding="utf-8"))
    exchanges = saved["exchanges"]
    print(f"{problem}, pick {pick}: {len(walk(saved['tree']))} nodes, {len(exchanges)} calls, {seconds:.2f} s")
    assert len(stub.requests) == len(exchanges)
    schemas = {json.dumps(r.body["messages"]): sent_schema(r.body) for r in stub.requests}  # sent in any order
    for exchange in exchanges:  # the server was honest: each reply is valid for the schema it was sent
        schema = schemas[json.dumps(exchange["messages"])]
        assert list(Draft202012Validator(schema).iter_errors(json.loads(exchange["reply"]["text"]))) == []
    return saved, done.stderr


def assert_first_calls_only(saved: dict) -> None:
    """Every call was accepted on its first attempt, with no finding, no repair and no failed call;
    one call per expanded node."""
    exchanges, nodes = saved["exchanges"], walk(saved["tree"])
    assert saved["failures"] == [] and saved["repairs"] == []
    assert [(e["attempt"], e["accepted"], e["findings"]) for e in exchanges] == [(1, True, [])] * len(exchanges)
    assert len(exchanges) == len([n for n in nodes if n["status"] == "expanded"]) >= 3
    assert all(n["findings"] == [] for n in nodes if n["status"] != "failed")


@pytest.mark.extra("planners")
@pytest.mark.parametrize("dialect", DIALECTS)
@pytest.mark.parametrize("problem", ["solar_car", "desk_lamp"])
def test_a_server_following_only_the_schema_gets_every_node_accepted_first_time(
    tmp_path: Path, problem: str, dialect: str
) -> None:
    saved, stderr = plan(tmp_path, problem, 0, dialect=dialect)
    assert_first_calls_only(saved)
    assert saved["stopped"] == [] and all(n["status"] in ("expanded", "leaf") for n in walk(saved["tree"]))
    # The tree fits the knowledge base; only the goals are missed: a server that reads no prompt
    # cannot know which part goes onto which (the schema allows every part of the problem).
    assert "the tree fits the knowledge base" in stderr
    assert set(re.findall(r"\bTN\d{3}\b", stderr)) == {"TN705"}
    assert NEUTRAL_TEXT in {n["parameters"].get("guide") for n in walk(saved["tree"])}  # PlanAssembly's text


@pytest.mark.extra("planners")
def test_a_server_taking_the_last_choice_recurses_until_the_depth_bound_every_node_accepted(tmp_path: Path) -> None:
    """PlanAssembly's last sequence is its longest, two PlanAssembly first: the same neutral guide
    goes down the tree until `--max-depth` stops it; each node still fits on its first call."""
    saved, stderr = plan(tmp_path, "solar_car", -1, "--max-depth", "4")
    assert_first_calls_only(saved)
    assert saved["stopped"] == ["the tree reached its depth bound of 4 (runaway recursion? raise it)"]
    assert "TN709" not in stderr and "the plan is incomplete" in stderr.lower()


def test_an_instance_is_made_from_the_schema_alone() -> None:
    step = {"type": "object", "properties": {"a": {"const": "A"}, "n": {"type": "integer"}}, "required": ["a"]}
    schema = {
        "type": "object",
        "properties": {
            "fixed": {"type": "array", "prefixItems": [step, {"enum": ["x", "y"]}], "items": False},
            "some": {"type": "array", "items": {"anyOf": [{"type": ["string", "null"]}, step]}, "minItems": 2},
            "flag": {"type": "boolean"},
            "either": {"type": "array", "minItems": 1, "anyOf": [{"items": {"type": "integer"}}, {"items": step}]},
        },
        "required": ["fixed", "some", "flag", "either"],
    }
    first, last = instance_of(schema), instance_of(schema, -1)
    assert first == {"fixed": [{"a": "A"}, "x"], "some": [NEUTRAL_TEXT] * 2, "flag": False, "either": [0]}
    assert last == {"fixed": [{"a": "A"}, "y"], "some": [{"a": "A"}] * 2, "flag": False, "either": [{"a": "A"}]}
    assert Draft202012Validator(schema).is_valid(first) and Draft202012Validator(schema).is_valid(last)
