"""Replay of a recorded run: recorded requests are answered by content, unknown ones refused."""

from __future__ import annotations

import asyncio
import json
from dataclasses import replace
from pathlib import Path

import pytest
from openai_stub import OpenAIStub, reply

from thinknet_dsl.llm import LLM, LLMConfigError, LLMError, OpenAIChat, Reply, Request, make_llm, record, request_key

ROOT = Request(
    messages=[{"role": "system", "content": "You plan."}, {"role": "user", "content": "Expand LOAD for the car."}],
    schema={"type": "object"},
    temperature=0.0,
    node="LOAD",
)
CHILD = replace(ROOT, messages=(*ROOT.messages[:1], {"role": "user", "content": "Expand AssembleParts."}), node="1")


def ask(llm: LLM, *requests: Request) -> list[Reply]:
    async def go() -> list[Reply]:
        try:
            return [await llm.complete(r) for r in requests]
        finally:
            await llm.aclose()

    return asyncio.run(go())


def write_run(path: Path, entries: list[dict]) -> Path:
    path.write_text(json.dumps({"kb_hash": "abc", "exchanges": entries}), encoding="utf-8")
    return path


@pytest.fixture
def recorded(tmp_path) -> tuple[Path, list[Reply]]:
    """A run recorded against the loopback server with a model the replay never names."""
    with OpenAIStub([reply('{"root": true}'), reply('{"child": true}')]) as stub:
        live = ask(OpenAIChat("model-a", base_url=stub.base_url), ROOT, CHILD)
    return write_run(tmp_path / "run.json", [record(ROOT, live[0]), record(CHILD, live[1])]), live


def test_recorded_requests_are_answered_as_recorded(recorded):
    path, live = recorded
    replayed = ask(make_llm(f"replay:{path}"), CHILD, ROOT, replace(ROOT, node="renamed"))
    assert [r.text for r in replayed] == ['{"child": true}', '{"root": true}', '{"root": true}']
    assert replayed[1].usage == live[0].usage and replayed[1].model == "model-a"
    assert replayed[0].meta["replayed_from"] == str(path)


def test_an_unrecorded_request_is_refused_naming_node_and_prompt(recorded):
    path, _ = recorded
    changed = replace(ROOT, messages=(*ROOT.messages[:1], {"role": "user", "content": "Expand LOAD for the lamp."}))
    with pytest.raises(LLMError) as info:
        ask(make_llm(f"replay:{path}"), changed)
    message = str(info.value)
    assert str(path) in message and "node `LOAD`" in message and "Expand LOAD for the lamp." in message
    assert "the run recorded `LOAD` with a different prompt" in message
    with pytest.raises(LLMError) as info:
        ask(make_llm(f"replay:{path}"), replace(ROOT, node="9.9", temperature=1.0))
    assert "node `9.9`" in str(info.value) and "different prompt" not in str(info.value)


def test_a_request_recorded_twice_is_answered_in_order_then_repeats(tmp_path):
    answers = [Reply(text=t, model="m") for t in ("first", "second")]
    path = write_run(tmp_path / "run.json", [record(ROOT, a) for a in answers])
    assert [r.text for r in ask(make_llm(f"replay:{path}"), ROOT, ROOT, ROOT)] == ["first", "second", "second"]


def test_record_keys_by_content_and_keeps_the_request():
    entry = record(ROOT, Reply(text="{}", model="m"))
    assert entry["key"] == request_key(replace(ROOT, node="other")) != request_key(CHILD)
    assert entry["key"] != request_key(ROOT, "openai:m")
    assert Request.from_dict(json.loads(json.dumps(entry["request"]))) == ROOT
    assert Reply.from_dict(json.loads(json.dumps(entry["reply"]))) == Reply(text="{}", model="m")


@pytest.mark.parametrize(
    ("content", "says"),
    [
        (None, "cannot read the replay file"),
        ('{"exchanges": [\n  {"key": 1,}\n]}', ":2:13: the replay file is not JSON"),
        ('{"runs": []}', 'expected an object with an "exchanges" list'),
        ('{"exchanges": [{"key": "k"}]}', 'exchange 0 needs a "key" and a "reply"'),
        ('{"exchanges": [{"key": "k", "reply": {"txt": "x"}}]}', 'exchange 0 needs a "key" and a "reply"'),
    ],
)
def test_a_bad_replay_file_is_a_located_configuration_error(tmp_path, content, says):
    path = tmp_path / "run.json"
    if content is not None:
        path.write_text(content, encoding="utf-8")
    with pytest.raises(LLMConfigError) as info:
        make_llm(f"replay:{path}")
    assert str(path) in str(info.value) and says in str(info.value)
