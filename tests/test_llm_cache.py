"""The content-addressed cache: identical requests make no second call; corrupt entries are misses."""

from __future__ import annotations

import asyncio
import json
import logging
from dataclasses import replace
from pathlib import Path

import pytest
from openai_stub import OpenAIStub, fault, reply

from thinknet_dsl.llm import CachedLLM, LLMRejected, OpenAIChat, Reply, Request

REQUEST = Request(
    messages=[{"role": "user", "content": "Expand Assemble."}],
    schema={"type": "object"},
    temperature=0.0,
    max_tokens=100,
    node="root",
)


def cached(stub: OpenAIStub, folder: Path, model: str = "stub-model") -> CachedLLM:
    return CachedLLM(OpenAIChat(model, base_url=stub.base_url, backoff=0.01), folder)


def ask(llm: CachedLLM, *requests: Request) -> list[Reply]:
    async def go() -> list[Reply]:
        try:
            return list(await asyncio.gather(*(llm.complete(r) for r in requests)))
        finally:
            await llm.aclose()

    return asyncio.run(go())


def payload(entry: Path) -> dict:
    """The JSON an entry holds below its signature line."""
    signature, body = entry.read_text(encoding="utf-8").split("\n", 1)
    assert signature.startswith("tnetc-cache-1 ")
    return json.loads(body)


def test_an_identical_request_is_answered_from_the_cache(tmp_path):
    with OpenAIStub([reply('{"n": 1}'), reply('{"n": 2}')]) as stub:
        llm = cached(stub, tmp_path)
        (first,) = ask(llm, REQUEST)
        (second,) = ask(llm, replace(REQUEST, node="elsewhere"))
        (third,) = ask(cached(stub, tmp_path), REQUEST)  # a second run over the same folder
    assert len(stub.requests) == 1
    assert not first.cached and second.cached and third.cached
    assert first.text == second.text == third.text == '{"n": 1}'
    assert second.usage == first.usage and second.model == first.model
    entry = payload(llm.entry_path(REQUEST))
    assert entry["reply"]["text"] == '{"n": 1}' and entry["request"]["messages"][0]["content"] == "Expand Assemble."


def test_a_named_dialect_keeps_its_replies_apart(tmp_path):
    with OpenAIStub([reply('{"n": 1}'), reply('{"n": 2}'), reply('{"n": 3}')]) as stub:
        (default,) = ask(cached(stub, tmp_path), REQUEST)
        as_json = CachedLLM(OpenAIChat("stub-model", base_url=stub.base_url, structured="json"), tmp_path)
        (plain,) = ask(as_json, REQUEST)  # the same request, decoded otherwise: not the default's reply
        (again,) = ask(
            CachedLLM(OpenAIChat("stub-model", base_url=stub.base_url, structured="json"), tmp_path), REQUEST
        )
    assert (default.text, plain.text, again.text) == ('{"n": 1}', '{"n": 2}', '{"n": 2}')
    assert not plain.cached and again.cached and len(stub.requests) == 2
    assert as_json.name == "openai:stub-model (json)"


@pytest.mark.parametrize(
    ("model", "change"),
    [
        ("stub-model", {"temperature": 0.7}),
        ("stub-model", {"max_tokens": 50}),
        ("stub-model", {"schema": None}),
        ("stub-model", {"messages": ({"role": "user", "content": "Expand Other."},)}),
        ("other-model", {}),
    ],
)
def test_a_different_request_or_model_is_a_miss(tmp_path, model, change):
    with OpenAIStub() as stub:
        ask(cached(stub, tmp_path), REQUEST)
        (answer,) = ask(cached(stub, tmp_path, model), replace(REQUEST, **change))
    assert len(stub.requests) == 2 and not answer.cached


@pytest.mark.parametrize("garbage", ["{not json", '{"key": "elsewhere", "reply": {"text": "x", "model": "m"}}', "[]"])
def test_a_corrupt_entry_is_a_miss_and_is_replaced(tmp_path, garbage):
    with OpenAIStub([reply('{"n": 1}'), reply('{"n": 2}')]) as stub:
        llm = cached(stub, tmp_path)
        ask(llm, REQUEST)
        llm.entry_path(REQUEST).write_text(garbage, encoding="utf-8")
        (answer,) = ask(llm, REQUEST)
        (again,) = ask(llm, REQUEST)
    assert len(stub.requests) == 2
    assert answer.text == '{"n": 2}' and not answer.cached and again.cached and again.text == '{"n": 2}'


def test_entries_are_written_whole_without_temporary_files(tmp_path):
    with OpenAIStub() as stub:
        llm = cached(stub, tmp_path)
        ask(llm, *[replace(REQUEST, temperature=t / 10) for t in range(5)])
    files = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert len(files) == 5 and all(p.suffix == ".json" for p in files)
    assert all(payload(p)["key"] == p.stem for p in files)


def test_identical_requests_in_flight_make_one_call(tmp_path):
    with OpenAIStub(default=reply('{"n": 1}', delay=0.2)) as stub:
        answers = ask(cached(stub, tmp_path), REQUEST, REQUEST, REQUEST)
    assert len(stub.requests) == 1
    assert sorted(a.cached for a in answers) == [False, True, True]
    assert {a.text for a in answers} == {'{"n": 1}'}


def test_failures_are_not_cached(tmp_path):
    with OpenAIStub([fault(400, '{"error": {"message": "bad"}}'), reply('{"n": 1}')]) as stub:
        llm = cached(stub, tmp_path)
        with pytest.raises(LLMRejected):
            ask(llm, REQUEST)
        (answer,) = ask(llm, REQUEST)
    assert len(stub.requests) == 2 and answer.text == '{"n": 1}' and not answer.cached


def test_an_unwritable_cache_still_answers(tmp_path, caplog):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder", encoding="utf-8")
    caplog.set_level(logging.WARNING, logger="thinknet_dsl.llm")
    with OpenAIStub() as stub:
        (answer,) = ask(cached(stub, blocker / "cache"), REQUEST)
    assert answer.text and "cannot write the LLM cache entry" in caplog.text
