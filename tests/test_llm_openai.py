"""The OpenAI-compatible backend against a real HTTP server on loopback: wire format, faults, secrecy."""

from __future__ import annotations

import json
import logging
import time
import traceback
from datetime import UTC, datetime
from pathlib import Path

import pytest
from jsonschema import Draft202012Validator
from openai_stub import OpenAIStub, ask_all, closed_port_url, fault, reply

from thinknet_dsl.backends.schema import reply_schema
from thinknet_dsl.llm import (
    LLMBadResponse,
    LLMConfigError,
    LLMError,
    LLMRateLimited,
    LLMRejected,
    LLMTimeout,
    LLMUnavailable,
    OpenAIChat,
    Reply,
    Request,
    record,
    strict_schema,
)
from thinknet_dsl.llm.openai import retry_after_seconds
from thinknet_dsl.syntax.load import load

KEY = "sk-test-0123456789abcdef-SECRET"

SHOP = """
domain shop "A workbench."
type part
type screw : part
action Pick(p: part "the part to pick") {}
action Drive(s: screw "the screw", turns: int = 3 "turns") {}
task Assemble(guide: text "what to build") {
  subtasks Pick, Drive "drive one screw"
  sequence Pick Drive{1,3}
}
problem bench {
  objects { shade: part aka "lamp shade"; s: screw[2]; }
}
"""

SIMPLE = {"type": "object", "properties": {"ok": {"type": "boolean"}}, "required": ["ok"]}

REQUEST = Request(
    messages=[{"role": "system", "content": "You plan."}, {"role": "user", "content": "Expand Assemble."}],
    schema=SIMPLE,
    schema_name="Assemble reply",
    temperature=0.0,
    max_tokens=256,
    node="root/Assemble",
)


@pytest.fixture(autouse=True)
def no_env(monkeypatch):
    for name in ("TNETC_LLM_API_KEY", "OPENAI_API_KEY", "TNETC_LLM_BASE_URL"):
        monkeypatch.delenv(name, raising=False)


def chat(base_url: str, **options) -> OpenAIChat:
    return OpenAIChat("stub-model", base_url=base_url, **{"backoff": 0.01, "max_wait": 2.0, **options})


def ask(llm: OpenAIChat, *requests: Request) -> list[Reply]:
    return ask_all(llm, requests or (REQUEST,))


def failure(llm: OpenAIChat, kind: type[LLMError] = LLMError) -> LLMError:
    with pytest.raises(kind) as info:
        ask(llm)
    return info.value


def test_sends_a_chat_completion_and_reads_the_reply():
    with OpenAIStub([reply('{"ok": true}')]) as stub:
        (answer,) = ask(chat(stub.base_url))
    (sent,) = stub.requests
    assert sent.path == "/v1/chat/completions"
    assert sent.headers["content-type"] == "application/json"
    assert sent.body["model"] == "stub-model"
    assert sent.body["messages"] == [
        {"role": "system", "content": "You plan."},
        {"role": "user", "content": "Expand Assemble."},
    ]
    assert (sent.body["temperature"], sent.body["max_tokens"]) == (0.0, 256)
    assert answer.text == '{"ok": true}' and answer.model == "stub-model" and not answer.cached
    assert (answer.usage.prompt_tokens, answer.usage.completion_tokens) == (11, 7)
    assert answer.latency_s > 0
    assert answer.meta["finish_reason"] == "stop" and answer.meta["attempts"] == 1
    assert answer.meta["endpoint"] == f"{stub.base_url}/chat/completions"


def test_unset_sampling_settings_are_not_sent():
    with OpenAIStub() as stub:
        ask(chat(stub.base_url), Request(messages=[{"role": "user", "content": "hi"}]))
    assert "temperature" not in stub.requests[0].body and "max_tokens" not in stub.requests[0].body


@pytest.mark.parametrize(
    ("env", "expected"),
    [
        ({}, None),
        ({"OPENAI_API_KEY": KEY}, f"Bearer {KEY}"),
        ({"TNETC_LLM_API_KEY": KEY, "OPENAI_API_KEY": "sk-other"}, f"Bearer {KEY}"),
    ],
)
def test_the_key_is_a_bearer_token_sent_only_when_set(monkeypatch, env, expected):
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    with OpenAIStub() as stub:
        ask(chat(stub.base_url))
    assert stub.requests[0].headers.get("authorization") == expected


def test_base_url_comes_from_the_environment(monkeypatch):
    with OpenAIStub() as stub:
        monkeypatch.setenv("TNETC_LLM_BASE_URL", stub.base_url + "/")
        ask(OpenAIChat("m"))
    assert len(stub.requests) == 1


@pytest.fixture
def shop_schema(tmp_path: Path) -> dict:
    path = tmp_path / "shop.tnet"
    path.write_text(SHOP, encoding="utf-8")
    resolution = load(path)
    assert not [d for d in resolution.diagnostics if d.is_error]
    return reply_schema(resolution.kb, "Assemble", "bench")


def walk(node):
    if isinstance(node, dict):
        yield node
        for value in node.values():
            yield from walk(value)
    elif isinstance(node, list):
        for value in node:
            yield from walk(value)


def test_the_reply_schema_goes_out_strict(shop_schema):
    request = Request(messages=[{"role": "user", "content": "Expand."}], schema=shop_schema, schema_name="Assemble")
    with OpenAIStub() as stub:
        ask(chat(stub.base_url, strict=True), request)
    response_format = stub.requests[0].body["response_format"]
    assert response_format["type"] == "json_schema"
    spec = response_format["json_schema"]
    assert spec["name"] == "Assemble" and spec["strict"] is True
    sent = spec["schema"]
    objects = [node for node in walk(sent) if node.get("type") == "object" or "properties" in node]
    assert len(objects) >= 5  # the root, two steps, two parameter objects
    for node in objects:
        assert node["additionalProperties"] is False
        assert sorted(node["required"]) == sorted(node["properties"])
    assert not {"$schema", "minItems", "maxItems", "default"} & {key for node in walk(sent) for key in node}
    steps = sent["properties"]["subtask_sequence"]["items"]["anyOf"]
    assert [step["properties"]["action"]["const"] for step in steps] == ["Pick", "Drive"]
    assert all(step["properties"]["action"]["type"] == "string" for step in steps)
    assert steps[1]["properties"]["parameters"]["properties"]["turns"]["type"] == ["integer", "null"]
    validator = Draft202012Validator(sent)
    pick = {"action": "Pick", "parameters": {"p": "shade"}}
    drive = {"action": "Drive", "parameters": {"s": "s_1", "turns": None}}
    assert validator.is_valid({"subtask_sequence": [pick, drive]})
    assert not validator.is_valid({"subtask_sequence": [{"action": "Drive", "parameters": {"s": "s_1"}}]})
    assert not validator.is_valid({"subtask_sequence": [{**pick, "why": "extra"}]})


def test_strict_schema_makes_optional_properties_nullable():
    schema = {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "type": "object",
        "properties": {
            "name": {"type": "string", "minLength": 1},
            "mode": {"type": "string", "enum": ["fast", "slow"], "default": "fast"},
            "kind": {"const": "x"},
            "tags": {"type": "array", "items": {"type": "string"}, "maxItems": 3},
            "pick": {"oneOf": [{"type": "integer"}, {"type": "string"}]},
        },
        "required": ["name"],
    }
    assert strict_schema(schema) == {
        "type": "object",
        "properties": {
            "name": {"type": "string"},
            "mode": {"type": ["string", "null"], "enum": ["fast", "slow", None]},
            "kind": {"type": ["string", "null"], "enum": ["x", None]},
            "tags": {"type": ["array", "null"], "items": {"type": "string"}},
            "pick": {"anyOf": [{"type": "integer"}, {"type": "string"}, {"type": "null"}]},
        },
        "required": ["name", "mode", "kind", "tags", "pick"],
        "additionalProperties": False,
    }


@pytest.mark.parametrize(
    ("options", "request_schema", "expected"),
    [
        ({"json_mode": True}, SIMPLE, {"type": "json_object"}),
        ({"response_format": "json_object"}, None, {"type": "json_object"}),
        ({"response_format": "none"}, SIMPLE, None),
        ({}, None, None),
    ],
)
def test_json_mode_and_no_response_format(options, request_schema, expected):
    request = Request(messages=[{"role": "user", "content": "Answer in JSON."}], schema=request_schema)
    with OpenAIStub() as stub:
        ask(chat(stub.base_url, **options), request)
    assert stub.requests[0].body.get("response_format") == expected


@pytest.mark.parametrize(
    ("base_url", "strict"),
    [
        ("https://api.openai.com/v1", True),
        ("https://eu.api.openai.com/v1", True),
        ("https://my-deployment.openai.azure.com/openai/v1", True),
        ("http://127.0.0.1:8000/v1", False),
        ("https://api.openai.com.example.org/v1", False),
        ("http://localhost:11434/v1", False),
    ],
)
def test_json_schema_is_strict_by_default_only_on_openais_own_hosts(base_url, strict):
    assert OpenAIChat("m", base_url=base_url, api_key="sk-test").strict is strict
    assert OpenAIChat("m", base_url=base_url, api_key="sk-test", strict=not strict).strict is not strict


def test_non_strict_json_schema_sends_the_schema_as_it_is():
    with OpenAIStub() as stub:
        ask(chat(stub.base_url, strict=False))
    assert stub.requests[0].body["response_format"]["json_schema"] == {
        "name": "Assemble_reply",
        "schema": SIMPLE,
        "strict": False,
    }


def test_server_errors_are_retried_until_an_answer_comes():
    with OpenAIStub([fault(500), fault(502, "Bad Gateway"), reply('{"ok": true}')]) as stub:
        (answer,) = ask(chat(stub.base_url))
    assert len(stub.requests) == 3 and answer.text == '{"ok": true}' and answer.meta["attempts"] == 3


def test_persistent_server_errors_end_in_unavailable():
    with OpenAIStub(default=fault(503, '{"error": {"message": "overloaded"}}')) as stub:
        error = failure(chat(stub.base_url, retries=2), LLMUnavailable)
    assert len(stub.requests) == 3
    message = str(error)
    assert f"{stub.base_url}/chat/completions" in message
    assert "HTTP 503: overloaded" in message and "3 attempts" in message


def test_retry_after_seconds_is_honoured_on_429():
    with OpenAIStub([fault(429, headers={"Retry-After": "1"}), reply('{"ok": true}')]) as stub:
        started = time.perf_counter()
        (answer,) = ask(chat(stub.base_url))
        elapsed = time.perf_counter() - started
    assert len(stub.requests) == 2 and answer.meta["attempts"] == 2
    assert elapsed >= 0.95


def test_retry_after_is_capped_by_max_wait():
    with OpenAIStub([fault(503, headers={"Retry-After": "100"}), reply('{"ok": true}')]) as stub:
        started = time.perf_counter()
        ask(chat(stub.base_url, max_wait=0.2))
        elapsed = time.perf_counter() - started
    assert len(stub.requests) == 2 and elapsed < 2


def test_retry_after_is_not_honoured_on_500():
    with OpenAIStub([fault(500, headers={"Retry-After": "5"}), reply('{"ok": true}')]) as stub:
        started = time.perf_counter()
        ask(chat(stub.base_url, max_wait=10.0))
    assert len(stub.requests) == 2 and time.perf_counter() - started < 2


@pytest.mark.parametrize(
    ("header", "expected"),
    [
        ("2.5", 2.5),
        ("Wed, 21 Oct 2015 07:28:00 GMT", 30.0),
        ("Wed, 21 Oct 2015 07:27:00 GMT", 0.0),
        ("soon", None),
        ("", None),
        (None, None),
    ],
)
def test_retry_after_reads_seconds_and_http_dates(header, expected):
    now = datetime(2015, 10, 21, 7, 27, 30, tzinfo=UTC)
    assert retry_after_seconds(header, now) == expected


def test_persistent_429_ends_in_rate_limited():
    with OpenAIStub(default=fault(429, headers={"Retry-After": "0"})) as stub:
        error = failure(chat(stub.base_url, retries=1), LLMRateLimited)
    assert len(stub.requests) == 2
    assert "429" in str(error) and "concurrency" in str(error) and "2 attempts" in str(error)


def test_a_slow_server_times_out_after_retries():
    with OpenAIStub(default=reply('{"ok": true}', delay=1.0)) as stub:
        started = time.perf_counter()
        error = failure(chat(stub.base_url, timeout=0.2, retries=1), LLMTimeout)
        elapsed = time.perf_counter() - started
    assert len(stub.requests) == 2 and elapsed < 1.0
    assert "no complete reply within 0.2 s" in str(error) and stub.base_url in str(error)


def test_a_timeout_is_retried():
    with OpenAIStub([reply("{}", delay=1.0), reply('{"ok": true}')]) as stub:
        (answer,) = ask(chat(stub.base_url, timeout=0.2))
    assert len(stub.requests) == 2 and answer.text == '{"ok": true}'


def test_connection_refused_ends_in_unavailable():
    url = closed_port_url()
    error = failure(chat(url, retries=1), LLMUnavailable)
    message = str(error)
    assert f"{url}/chat/completions" in message and "is the server running?" in message
    assert "2 attempts" in message


def test_a_server_hanging_up_is_retried():
    with OpenAIStub([fault(200, hangup=True), reply('{"ok": true}')]) as stub:
        (answer,) = ask(chat(stub.base_url))
    assert len(stub.requests) == 2 and answer.text == '{"ok": true}'


@pytest.mark.parametrize(
    ("body", "says"),
    [
        ("<html>Gateway page</html>", "not JSON: '<html>Gateway page</html>'"),
        ('{"result": 1}', "not a chat completion"),
        ('{"choices": []}', "not a chat completion"),
        (
            '{"choices": [{"message": {"role": "assistant", "content": null, "refusal": "I cannot help"}}]}',
            "the model refused: 'I cannot help'",
        ),
    ],
)
def test_a_body_that_is_not_a_completion_is_a_bad_response(body, says):
    with OpenAIStub([fault(200, body)]) as stub:
        error = failure(chat(stub.base_url), LLMBadResponse)
    assert len(stub.requests) == 1
    assert says in str(error) and f"{stub.base_url}/chat/completions" in str(error)


def test_a_rejected_request_is_not_retried_and_quotes_the_server():
    body = '{"error": {"message": "Invalid schema for response_format: bad"}}'
    with OpenAIStub([fault(400, body)]) as stub:
        error = failure(chat(stub.base_url, structured="json_schema"), LLMRejected)
    assert len(stub.requests) == 1
    assert "HTTP 400" in str(error) and "Invalid schema for response_format: bad" in str(error)
    assert "refused the structured-output dialect `json_schema`; choose another with --structured" in str(error)


def test_a_refused_key_is_a_configuration_error():
    with OpenAIStub([fault(401, '{"error": {"message": "Incorrect API key"}}')]) as stub:
        error = failure(chat(stub.base_url), LLMConfigError)
    assert len(stub.requests) == 1 and "HTTP 401" in str(error) and "TNETC_LLM_API_KEY" in str(error)


def test_a_wrong_base_url_path_is_a_configuration_error():
    with OpenAIStub() as stub:
        error = failure(chat(stub.base_url.removesuffix("/v1")), LLMConfigError)
    assert "HTTP 404" in str(error) and "/v1" in str(error) and "stub-model" in str(error)


@pytest.mark.parametrize(("concurrency", "calls"), [(3, 9), (8, 12)])
def test_the_concurrency_cap_holds(concurrency, calls):
    with OpenAIStub(default=reply('{"ok": true}', delay=0.1)) as stub:
        answers = ask(chat(stub.base_url, concurrency=concurrency), *[REQUEST] * calls)
    assert len(answers) == calls and len(stub.requests) == calls
    assert stub.max_in_flight == concurrency


def test_the_key_never_leaks(monkeypatch, caplog):
    """The server sees the key; no error, repr, reply, record, setting or log line holds it."""
    monkeypatch.setenv("TNETC_LLM_API_KEY", KEY)
    caplog.set_level(logging.DEBUG)
    seen: list[str] = []
    script = [
        fault(500),
        reply('{"ok": true}'),
        fault(400, json.dumps({"error": {"message": f"Incorrect API key provided: {KEY}"}})),
        fault(401),
        fault(200, f"<html>your key {KEY}</html>"),
    ]
    with OpenAIStub(script) as stub:
        llm = chat(stub.base_url, retries=1)
        (answer,) = ask(llm)
        seen += [repr(llm), repr(vars(llm)), json.dumps(llm.settings()), repr(answer)]
        seen += [json.dumps(answer.to_dict()), json.dumps(record(REQUEST, answer))]
        for _ in range(3):
            error = failure(llm)
            seen += [str(error), repr(error), "".join(traceback.format_exception(error))]
        seen.append(str(failure(chat(closed_port_url(), retries=0))))
    assert all(r.headers["authorization"] == f"Bearer {KEY}" for r in stub.requests)
    assert llm.settings()["auth"] == "bearer"
    seen.append(caplog.text)
    assert caplog.text  # the calls were logged
    assert not [text for text in seen if KEY in text]


def test_user_info_in_the_base_url_is_never_shown():
    llm = OpenAIChat("m", base_url="http://alice:hunter2@127.0.0.1:9/v1?token=abc")
    shown = repr(llm) + llm.endpoint + json.dumps(llm.settings())
    assert "hunter2" not in shown and "token" not in shown and "127.0.0.1:9/v1" in shown


@pytest.mark.parametrize(
    ("model", "options", "says"),
    [
        ("gpt-4o-mini", {}, "TNETC_LLM_API_KEY or OPENAI_API_KEY"),
        ("", {"base_url": "http://127.0.0.1:9/v1"}, "no model given"),
        ("m", {"base_url": "localhost:11434/v1"}, "base URL `localhost:11434/v1` is not an http(s) URL"),
        ("m", {"base_url": "http://127.0.0.1:9/v1", "response_format": "xml"}, "unknown response format `xml`"),
        ("m", {"base_url": "http://127.0.0.1:9/v1", "json_mode": True, "response_format": "none"}, "contradicts"),
        ("m", {"base_url": "http://127.0.0.1:9/v1", "concurrency": 0}, "concurrency must be at least 1"),
    ],
)
def test_configuration_errors(model, options, says):
    with pytest.raises(LLMConfigError, match=None) as info:
        OpenAIChat(model, **options)
    assert says in str(info.value)
