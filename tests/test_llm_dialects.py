"""Structured-output dialects against loopback servers that each take only one: named, found by
`auto`, remembered per base URL, refused."""

from __future__ import annotations

import json
import logging

import pytest
from openai_stub import OpenAIStub, ask_all, dialect_of, fault, reply, taking

from thinknet_dsl.base.usercache import default_folder
from thinknet_dsl.llm import LLMRejected, OpenAIChat, Reply, Request
from thinknet_dsl.llm import dialects as dialects_module
from thinknet_dsl.llm.dialects import DIALECTS, refuses, remember, remembered, strict_schema

SCHEMA = {"type": "object", "properties": {"ok": {"type": "boolean"}}, "required": ["ok"], "minProperties": 1}
GRAMMAR = 'root ::= "{\\"ok\\": true}"'
REQUEST = Request(messages=[{"role": "user", "content": "Answer."}], schema=SCHEMA, grammar=GRAMMAR, node="Top")
#: What each dialect sends: its fields, for a request with a schema and a grammar.
SENT = {
    "json_schema": {
        "response_format": {
            "type": "json_schema",
            # a server not OpenAI's own enforces the whole schema: it goes out as it is
            "json_schema": {"name": "reply", "schema": SCHEMA, "strict": False},
        }
    },
    "json_object+schema": {"response_format": {"type": "json_object", "schema": SCHEMA}},
    "grammar": {"grammar": GRAMMAR},
    "guided": {"guided_grammar": GRAMMAR},
    "json": {"response_format": {"type": "json_object"}},
    "none": {},
}
FIELDS = {"response_format", "grammar", "guided_json", "guided_grammar"}


@pytest.fixture(autouse=True)
def no_env(monkeypatch):
    for name in ("TNETC_LLM_API_KEY", "OPENAI_API_KEY", "TNETC_LLM_BASE_URL", "TNETC_NO_CACHE"):
        monkeypatch.delenv(name, raising=False)


def chat(base_url: str, **options) -> OpenAIChat:
    return OpenAIChat("m", base_url=base_url, **{"backoff": 0.01, "max_wait": 1.0, **options})


def ask(llm: OpenAIChat, *requests: Request) -> list[Reply]:
    return ask_all(llm, requests or (REQUEST,))


def fallback_lines(caplog) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.name == "thinknet_dsl.llm" and r.levelno == logging.WARNING]


@pytest.mark.parametrize("dialect", DIALECTS)
def test_a_named_dialect_is_what_goes_out_and_its_server_takes_it(dialect):
    with OpenAIStub(respond=taking(dialect), default=reply('{"ok": true}')) as stub:
        (answer,) = ask(chat(stub.base_url, structured=dialect))
    (sent,) = stub.requests
    assert {key: sent.body[key] for key in FIELDS & set(sent.body)} == SENT[dialect]
    assert answer.text == '{"ok": true}' and answer.meta["dialect"] == dialect


@pytest.mark.parametrize("dialect", DIALECTS)
def test_auto_finds_the_one_dialect_a_server_takes_says_so_once_and_remembers_it(dialect, caplog):
    caplog.set_level(logging.INFO)
    with OpenAIStub(respond=taking(dialect), default=reply('{"ok": true}')) as stub:
        answers = ask(chat(stub.base_url), REQUEST, REQUEST, REQUEST)  # at once: they fall back together
        first_run = [dialect_of(r.body) for r in stub.requests]
        refused = DIALECTS[: DIALECTS.index(dialect)]
        assert all(a.meta["dialect"] == dialect for a in answers)
        assert set(first_run) == {*refused, dialect} and first_run.count(dialect) == 3
        lines = fallback_lines(caplog)
        if refused:
            assert lines == [f"server at {stub.base_url} refused {', '.join(refused)}; using {dialect} (remembered)"]
            assert remembered(stub.base_url) == dialect
        else:
            assert lines == [] and remembered(stub.base_url) is None
        caplog.clear()
        stub.requests.clear()
        ask(chat(stub.base_url), REQUEST, REQUEST)  # the next run starts where the last one ended
    assert [dialect_of(r.body) for r in stub.requests] == [dialect, dialect]
    assert fallback_lines(caplog) == []


def test_the_remembered_dialect_is_per_base_url():
    with OpenAIStub(respond=taking("json"), default=reply("{}")) as one, OpenAIStub(default=reply("{}")) as other:
        ask(chat(one.base_url))
        ask(chat(other.base_url))
    assert remembered(one.base_url) == "json" and remembered(other.base_url) is None
    assert dialect_of(other.requests[0].body) == "json_schema"


def test_a_server_refusing_every_dialect_gives_one_error_naming_them(caplog):
    with OpenAIStub(respond=taking()) as stub, pytest.raises(LLMRejected) as info:
        ask(chat(stub.base_url))
    assert [dialect_of(r.body) for r in stub.requests] == list(DIALECTS)  # each tried once, none retried
    message = str(info.value)
    assert message.startswith(f"{stub.base_url}/chat/completions: HTTP 400: the server rejected the request")
    assert "without a structured-output field too: this server answers structured requests only" in message
    assert message.endswith("it refused every dialect tried: json_schema, json_object+schema, grammar, guided, json")
    assert fallback_lines(caplog) == [] and remembered(stub.base_url) is None


def test_a_named_dialect_that_is_refused_is_not_retried_nor_replaced():
    with OpenAIStub(respond=taking("json_object+schema")) as stub, pytest.raises(LLMRejected) as info:
        ask(chat(stub.base_url, structured="json_schema"))
    assert len(stub.requests) == 1  # a 500 that names response_format: a refusal, not a failing server
    message = str(info.value)
    assert "HTTP 500: 1 validation error for CreateChatCompletionRequest response_format.type" in message
    assert "refused the structured-output dialect `json_schema`; choose another with --structured" in message


def test_a_validation_error_without_an_error_object_is_read_too(caplog):
    detail = {"detail": [{"loc": ["body", "response_format", "type"], "msg": "Input should be 'json_object'"}]}
    with OpenAIStub([fault(422, json.dumps(detail)), reply('{"ok": true}')]) as stub:
        (answer,) = ask(chat(stub.base_url))
    assert [dialect_of(r.body) for r in stub.requests] == ["json_schema", "json_object+schema"]
    assert answer.meta["dialect"] == "json_object+schema" and len(fallback_lines(caplog)) == 1


def test_a_server_error_that_names_no_dialect_is_retried_and_changes_nothing():
    script = [fault(500), reply('{"ok": true}')]
    with OpenAIStub(script) as stub:
        (answer,) = ask(chat(stub.base_url))
    assert [dialect_of(r.body) for r in stub.requests] == ["json_schema", "json_schema"]
    assert answer.meta["attempts"] == 2 and remembered(stub.base_url) is None


def test_a_request_without_a_grammar_goes_in_the_next_dialect():
    plain = Request(messages=[{"role": "user", "content": "Answer."}], schema=SCHEMA)
    with OpenAIStub(respond=taking("guided"), default=reply("{}")) as stub:
        (named,) = ask(chat(stub.base_url, structured="grammar"), plain)
        (found,) = ask(chat(stub.base_url), plain)
    assert named.meta["dialect"] == "guided" and stub.requests[0].body["guided_json"] == SCHEMA
    # auto: json_schema and json_object+schema refused, grammar skipped (nothing to send), guided taken
    assert [dialect_of(r.body) for r in stub.requests[1:]] == ["json_schema", "json_object+schema", "guided"]
    assert found.meta["dialect"] == "guided"


def test_json_mode_and_the_older_response_formats_name_dialects():
    url = "http://127.0.0.1:9/v1"
    assert chat(url, json_mode=True).structured == "json"
    assert chat(url, response_format="json_object").structured == "json"
    assert chat(url, response_format="none").settings()["structured"] == "none"
    assert chat(url).settings()["structured"] == "auto"
    with pytest.raises(Exception, match="unknown structured-output dialect `xml`"):
        chat(url, structured="xml")
    with pytest.raises(Exception, match="`grammar` contradicts `json`"):
        chat(url, structured="grammar", json_mode=True)


def test_nothing_is_remembered_when_told_not_to_or_when_caching_is_off(monkeypatch, caplog):
    with OpenAIStub(respond=taking("json"), default=reply("{}")) as stub:
        ask(chat(stub.base_url, remember=False))
        monkeypatch.setenv("TNETC_NO_CACHE", "1")
        ask(chat(stub.base_url))
        assert remembered(stub.base_url) is None
        monkeypatch.delenv("TNETC_NO_CACHE")
        assert remembered(stub.base_url) is None
    assert (
        fallback_lines(caplog)
        == [
            f"server at {stub.base_url} refused json_schema, json_object+schema, grammar, "
            f"guided; using json (not remembered)"
        ]
        * 2
    )


def test_a_planted_or_foreign_entry_is_not_used():
    url = "http://127.0.0.1:9/v1"
    assert remember(url, "json")
    entry = default_folder() / dialects_module._entry(url)
    header, _, payload = entry.read_bytes().partition(b"\n")
    assert json.loads(payload) == {"base_url": url, "dialect": "json"}
    entry.write_bytes(header + b"\n" + json.dumps({"base_url": url, "dialect": "none"}).encode())  # tampered
    assert remembered(url) is None
    entry.write_bytes(b'{"base_url": "http://127.0.0.1:9/v1", "dialect": "none"}')  # unsigned
    assert remembered(url) is None
    assert remember("http://127.0.0.1:10/v1", "guided") and remembered(url) is None


@pytest.mark.parametrize(
    ("status", "message", "expected"),
    [
        (400, "Invalid schema for response_format 'reply'", True),
        (422, "body.guided_json: extra fields not permitted", True),
        (500, "response_format.type: Input should be 'text' or 'json_object'", True),
        (400, "This model's maximum context length is 2048 tokens", False),  # llama-cpp-python's long prompt
        (500, "CUDA out of memory", False),
        (401, "grammar: bad key", False),
        (404, "no json_schema route", False),
        (429, "json_object: slow down", False),
    ],
)
def test_what_counts_as_a_refusal(status, message, expected):
    assert refuses(status, message) is expected


def test_strict_schema_turns_a_fixed_sequence_into_items_of_its_steps() -> None:
    step = {"type": "object", "properties": {"action": {"const": "A"}}, "required": ["action"]}
    other = {"type": "object", "properties": {"action": {"const": "B"}}, "required": ["action"]}
    schema = {"type": "array", "prefixItems": [step, other, step], "items": False, "minItems": 3, "maxItems": 3}
    strict = strict_schema(schema)
    assert "prefixItems" not in strict and "minItems" not in strict  # strict mode takes neither
    assert strict["items"] == {"anyOf": [strict_schema(step), strict_schema(other)]}
    assert strict["items"]["anyOf"][0]["properties"]["action"] == {"const": "A", "type": "string"}


def test_strict_schema_makes_fixed_sequences_that_read_the_same_one_branch() -> None:
    a, b = {"$ref": "#/$defs/A"}, {"$ref": "#/$defs/B"}

    def fixed(*steps: dict) -> dict:
        return {"type": "array", "prefixItems": list(steps), "items": False, "minItems": len(steps)}

    schema = {"type": "array", "anyOf": [fixed(a), fixed(a, a), fixed(b, a), fixed(a, b), fixed(b)]}
    assert strict_schema(schema)["anyOf"] == [
        {"type": "array", "items": {"anyOf": [a]}},
        {"type": "array", "items": {"anyOf": [b, a]}},
        {"type": "array", "items": {"anyOf": [a, b]}},
        {"type": "array", "items": {"anyOf": [b]}},
    ]
