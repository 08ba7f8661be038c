"""`tnetc plan` against a loopback server that follows each request's schema and reads nothing else
of it (no prompt): the node schemas alone constrain each reply enough that every node of the
assembly problems is accepted on its first call, with no binding error and no repair.

The server is sent the full schema in `json_object+schema` (llama-cpp-python's dialect). Strict
`json_schema` cannot carry it whole: strict mode takes no `prefixItems`, so a fixed sequence's
order is not in the strict schema (docs/llm.md), and only the prompt or a grammar pins it.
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
#: The dialect that sends each node's whole schema.
DIALECT = "json_object+schema"


@pytest.fixture(autouse=True)
def no_env(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("TNETC_LLM_API_KEY", "OPENAI_API_KEY", "TNETC_LLM_BASE_URL", "TNETC_NO_CACHE"):
        monkeypatch.delenv(name, raising=False)


def expanded(nodes: list[dict]) -> list[dict]:
    """The nodes of a run file's tree that were expanded by a call (not leaves), depth first."""
    found = []
    for node in nodes:
        if node["status"] != "leaf":
            found.append(node)
        found.extend(expanded(node["children"]))
    return found


@pytest.mark.extra("planners")
@pytest.mark.parametrize("problem", ["solar_car", "desk_lamp"])
def test_a_server_following_only_the_schema_gets_every_node_accepted_first_time(tmp_path: Path, problem: str) -> None:
    run_file = tmp_path / "run.json"
    command = [sys.executable, "-m", "thinknet_dsl.cli", "plan", "--no-cache", str(ASSEMBLY), "--problem", problem,
               "--llm", "openai:m", "--no-llm-cache", "--structured", DIALECT, "-o", str(run_file)]  # fmt: skip
    with OpenAIStub(respond=following_schema) as stub:
        env = {**os.environ, "TNETC_LLM_BASE_URL": stub.base_url, "PYTHONPATH": os.pathsep.join(sys.path)}
        started = time.monotonic()
        done = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path, env=env, timeout=120, check=False)
        seconds = time.monotonic() - started
    saved = json.loads(run_file.read_text(encoding="utf-8"))
    exchanges, nodes = saved["exchanges"], expanded(saved["tree"])
    print(f"{problem}: {len(nodes)} nodes, {len(exchanges)} calls, {seconds:.2f} s")
    for request, exchange in zip(stub.requests, exchanges, strict=True):  # the server was honest
        schema = sent_schema(request.body)
        assert list(Draft202012Validator(schema).iter_errors(json.loads(exchange["reply"]["text"]))) == []
    assert saved["failures"] == [] and saved["stopped"] == [] and saved["repairs"] == []
    assert [(e["attempt"], e["accepted"], e["findings"]) for e in exchanges] == [(1, True, [])] * len(exchanges)
    assert len(exchanges) == len(nodes) >= 3  # the top task, PlanAssembly and an AssembleParts at least
    assert all(n["findings"] == [] for n in nodes)
    # The tree fits the knowledge base; only the goals are missed: a server that reads no prompt
    # cannot know which part goes onto which (the schema allows every part of the problem).
    assert "the tree fits the knowledge base" in done.stderr
    assert set(re.findall(r"\bTN\d{3}\b", done.stderr)) == {"TN705"}
    assert NEUTRAL_TEXT in {n["parameters"].get("guide") for n in nodes}  # the recursive node's text


def test_an_instance_is_made_from_the_schema_alone() -> None:
    step = {"type": "object", "properties": {"a": {"const": "A"}, "n": {"type": "integer"}}, "required": ["a"]}
    schema = {
        "type": "object",
        "properties": {
            "fixed": {"type": "array", "prefixItems": [step, {"enum": ["x", "y"]}], "items": False},
            "some": {"type": "array", "items": {"anyOf": [{"type": ["string", "null"]}, step]}, "minItems": 2},
            "flag": {"type": "boolean"},
        },
        "required": ["fixed", "some", "flag"],
    }
    made = instance_of(schema)
    assert made == {"fixed": [{"a": "A"}, "x"], "some": [NEUTRAL_TEXT, NEUTRAL_TEXT], "flag": False}
    assert list(Draft202012Validator(schema).iter_errors(made)) == []
