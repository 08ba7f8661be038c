"""The LLM endpoint as a hostile server plays it (issue 11, item 5), against a real loopback server.

A server that trickles bytes, replies nested 3,000 to 100,000 deep, a lone surrogate, a server
that echoes the API key everywhere it can, a base URL with a query: each ends cleanly, with the
node named, in bounded time, and nothing leaks.
"""

from __future__ import annotations

import asyncio
import base64
import json
import logging
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from openai_stub import OpenAIStub, Step, closed_port_url, fault, reply
from snippets import TWO_NODES

from thinknet_dsl.llm import (
    LLMBadResponse,
    LLMConfigError,
    LLMError,
    LLMTimeout,
    OpenAIChat,
    Reply,
    ReplyParseError,
    Request,
    parse_reply,
)
from thinknet_dsl.runtime import Run

#: No test here completes a plan of it (which would then be verified: slow, and beside the point).
KB = TWO_NODES
TOP = json.dumps({"subtask_sequence": [{"action": "Sub", "parameters": {}}]})

#: The key, from the environment only; and a credential of someone else's a server might quote.
KEY = "sk-hostile-5f2c9a7e41d08b36-SECRET"
OTHER = "sk-proj-Zq81XfT0aLmN4kPb7YwR2cVd"
#: An error body quoting both.
ERROR = json.dumps({"error": {"message": f"Incorrect API key provided: {KEY}; Authorization: Bearer {OTHER}"}})

#: Runs `tnetc` with the `thinknet_dsl.llm` log written to the file `argv[1]` at DEBUG.
TNETC_WITH_LOG = (
    "import logging, sys; "
    "logging.basicConfig(filename=sys.argv.pop(1), level=logging.DEBUG); "
    "from thinknet_dsl.cli import main; sys.argv[0] = 'tnetc'; main()"
)


@pytest.fixture(autouse=True)
def no_llm_env(monkeypatch):
    for name in ("TNETC_LLM_API_KEY", "OPENAI_API_KEY", "TNETC_LLM_BASE_URL", "TNETC_MAX_FILE_BYTES"):
        monkeypatch.delenv(name, raising=False)


def tnetc(folder: Path, *args: str, key: str | None = None, limit: float = 120) -> subprocess.CompletedProcess:
    """`tnetc plan kb.tnet --problem p ARGS` in `folder`, its caches and home inside it, its log in `folder/llm.log`."""
    (folder / "kb.tnet").write_text(KB, encoding="utf-8")
    env = {
        **os.environ,
        "HOME": str(folder / "home"),
        "XDG_CACHE_HOME": str(folder / "xdg"),
        "PYTHONPATH": os.pathsep.join(sys.path),
    }
    env.pop("TNETC_CACHE_DIR", None)
    env.pop("TNETC_NO_CACHE", None)
    if key is not None:
        env["TNETC_LLM_API_KEY"] = key
    command = [sys.executable, "-c", TNETC_WITH_LOG, str(folder / "llm.log"), "plan", "kb.tnet", "--problem", "p"]
    return subprocess.run(
        [*command, *args], capture_output=True, text=True, cwd=folder, env=env, timeout=limit, check=False
    )


def complete(llm: OpenAIChat) -> Reply:
    """What `llm` answers to one request for node `Top` (or the error it raises), closing it either way."""

    async def go() -> Reply:
        try:
            return await llm.complete(Request(messages=[{"role": "user", "content": "Expand Top."}], node="Top"))
        finally:
            await llm.aclose()

    return asyncio.run(go())


def chat(base_url: str, **options) -> OpenAIChat:
    return OpenAIChat("m", base_url=base_url, **{"backoff": 0.01, "max_wait": 0.1, **options})


# -- a server that trickles bytes -------------------------------------------------------------------


def test_a_trickled_reply_is_cut_off_at_the_timeout_of_each_attempt():
    with OpenAIStub(default=reply(TOP, trickle=0.2)) as stub:
        started = time.perf_counter()
        with pytest.raises(LLMTimeout) as info:
            complete(chat(stub.base_url, timeout=0.5, retries=1))
        elapsed = time.perf_counter() - started
    # 2 attempts of 0.5 s and a wait of at most 0.1 s; the whole reply would take a minute
    assert len(stub.requests) == 2 and 1.0 <= elapsed < 3.0
    assert "no complete reply within 0.5 s (gave up after 2 attempts)" in str(info.value)


def test_tnetc_plan_against_a_trickling_server_ends_within_its_bound_and_resumes(tmp_path: Path):
    with OpenAIStub(default=reply(TOP, trickle=1.0)) as stub:
        started = time.perf_counter()
        done = tnetc(tmp_path, "--llm", "openai:m", "--base-url", stub.base_url, "--timeout", "2", "--no-llm-cache")
        elapsed = time.perf_counter() - started
    # the bound: (retries + 1) * timeout + the 4 backoff waits (0.5, 1, 2, 4 s, each + at most 0.5 s
    # jitter): 10 + 9.5 s; plus the start of the process
    assert done.returncode == 1, done.stderr
    assert len(stub.requests) == 5 and 10.0 <= elapsed < 30.0
    assert (
        "node `Top` failed" in done.stderr and "no complete reply within 2 s (gave up after 5 attempts)" in done.stderr
    )
    assert "continue with `--resume`" in done.stderr and "Traceback" not in done.stderr
    run = Run.load(tmp_path / "run.json")
    (failure,) = run.failures
    assert failure.node == "Top" and "no complete reply within 2 s" in failure.error
    with OpenAIStub([reply(TOP), fault(400)]) as stub:  # `Top` is asked again; `Sub` fails (no verification)
        done = tnetc(tmp_path, "--llm", "openai:m", "--base-url", stub.base_url, "--resume", "--no-llm-cache")
    assert done.returncode == 1 and "node `Top/1:Sub` failed" in done.stderr
    assert len(stub.requests) == 2 and Run.load(tmp_path / "run.json").tree[0].status == "expanded"


# -- replies nested deep --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text",
    [
        "[" * 3000 + "]" * 3000,
        '{"subtask_sequence": ' + "[" * 100_000 + "]" * 100_000 + "}",
        "[" * 100_000,  # cut off: what json-repair would be handed
        '{"a": ' * 20_000 + "1" + "}" * 20_000,
        "```json\n" + '{"a": [' * 5_000,
    ],
    ids=["3000", "100000", "100000-open", "objects", "fenced"],
)
def test_a_deeply_nested_reply_is_a_parse_error(text):
    started = time.perf_counter()
    with pytest.raises(ReplyParseError, match=r"beyond a bound: nested deeper than 128 levels"):
        parse_reply(text)
    assert time.perf_counter() - started < 2.0


@pytest.mark.parametrize(
    ("text", "says"),
    [
        # json-repair reads '"' as a string, where a JSON scan sees one open to the end
        ("['\"'," + "[" * 3000, "cannot be repaired"),
        ('{"a": ' + "9" * 5000 + "}", "an integer has 5,000 digits (at most 100)"),
        ('{"a": [' + "1," * 100_000 + "}", "too long to repair: 200,008 characters (at most 65,536)"),
    ],
    ids=["repair-recursion", "integer-digits", "repair-size"],
)
def test_replies_json_repair_would_choke_on_are_parse_errors(text, says):
    started = time.perf_counter()
    with pytest.raises(ReplyParseError, match="the reply's JSON") as info:
        parse_reply(text)
    assert says in str(info.value) and time.perf_counter() - started < 2.0


def test_what_json_repair_makes_meets_the_same_bounds():
    value, warnings = parse_reply("{'a': " + "[" * 127 + "]" * 127 + "}")  # 128 levels: the most allowed
    assert warnings == ["repaired invalid JSON (single quotes)"] and isinstance(value["a"], list)
    with pytest.raises(ReplyParseError, match="nested deeper than 128 levels"):
        parse_reply("{'a': " + "[" * 128 + "]" * 128 + "}")


@pytest.mark.parametrize("depth", [3000, 100_000])
def test_tnetc_plan_fails_the_node_of_a_deep_reply_and_keeps_it(tmp_path: Path, depth: int):
    deep = "[" * depth + "]" * depth
    with OpenAIStub(default=reply(deep)) as stub:
        done = tnetc(tmp_path, "--llm", "openai:m", "--base-url", stub.base_url, "--retries", "0", "--no-llm-cache")
    assert done.returncode == 1 and len(stub.requests) == 1
    assert "node `Top` failed: node `Top`" in done.stderr and "Traceback" not in done.stderr
    assert "the reply's JSON is beyond a bound: nested deeper than 128 levels (at character 129)" in done.stderr
    run = Run.load(tmp_path / "run.json")
    (exchange,) = run.exchanges  # the first call, saved
    assert exchange.node == "Top" and exchange.reply.text == deep and not exchange.accepted
    assert "nested deeper than 128 levels" in str(exchange.findings[0])


# -- the response envelope ------------------------------------------------------------------------


def completion(content: str | None, **fields) -> str:
    """A chat completion body with `content` and `fields` at its top level."""
    message = {"role": "assistant", "content": content, **fields.pop("message", {})}
    return json.dumps({"id": "c-1", "model": "m", "choices": [{"index": 0, "message": message}], **fields})


@pytest.mark.parametrize(
    ("body", "limit", "says"),
    [
        ('{"choices": [{"message": {"content": "{}"}}], "x": ' + "[" * 200 + "]" * 200 + "}", None, "nested deeper"),
        (completion("{}", usage="USAGE").replace('"USAGE"', "9" * 4400), None, "an integer has 4,400 digits"),
        (completion("x" * 5000), "4096", "answered more than 4,096 bytes; set TNETC_MAX_FILE_BYTES to raise the limit"),
    ],
    ids=["deep", "digits", "size"],
)
def test_the_response_envelope_is_read_within_bounds(monkeypatch, body, limit, says):
    if limit:
        monkeypatch.setenv("TNETC_MAX_FILE_BYTES", limit)
    with OpenAIStub([fault(200, body)]) as stub, pytest.raises(LLMBadResponse) as info:
        complete(chat(stub.base_url))
    assert len(stub.requests) == 1 and says in str(info.value) and stub.base_url in str(info.value)


# -- lone surrogates ------------------------------------------------------------------------------


def test_a_lone_surrogate_in_a_reply_reaches_neither_the_next_request_nor_the_run_file(tmp_path: Path):
    lone = '{"subtask_sequence": [{"action": "Sub\ud83d", "parameters": {}}]}'  # sent escaped, as "\\ud83d"
    with OpenAIStub([reply(lone), fault(400)]) as stub:
        done = tnetc(tmp_path, "--llm", "openai:m", "--base-url", stub.base_url, "--retries", "1", "--no-llm-cache")
    assert done.returncode == 1 and "HTTP 400" in done.stderr and "Traceback" not in done.stderr
    assert len(stub.requests) == 2  # the repair request was sent, quoting the mended reply
    mended = lone.replace("\ud83d", "\ufffd")
    assert stub.requests[1].body["messages"][1] == {"role": "assistant", "content": mended}
    saved = (tmp_path / "run.json").read_bytes().decode("utf-8")  # strict UTF-8
    assert "\ufffd" in json.loads(saved)["exchanges"][0]["reply"]["text"]


# -- the key -------------------------------------------------------------------------------------


def echoing(key: str, failing: Step) -> list[Step]:
    """A first reply that echoes `key` (and another credential) in every field, then `failing`."""
    content = json.dumps(
        {"subtask_sequence": [{"action": f"Bearer {key}", "parameters": {"key": key, "other": OTHER}}]}
    )
    body = completion(
        content, id=f"chatcmpl-{key}", model=key, system_fingerprint=f"fp_{key}", message={"refusal": None}
    )
    return [fault(200, body), failing]


@pytest.mark.parametrize(
    ("failing", "says"),
    [
        (fault(400, ERROR), "HTTP 400: the server rejected the request: Incorrect API key"),
        (fault(401, ERROR), "HTTP 401: the server refused the API key"),
        (fault(200, completion(None, message={"refusal": f"I will not repeat Bearer {KEY}"})), "the model refused"),
        (fault(200, f"<html>your key is {KEY}, theirs {OTHER}</html>"), "a body that is not JSON: '<html>your key"),
    ],
    ids=["400", "401", "refusal", "not-json"],
)
def test_a_server_echoing_the_key_never_gets_it_into_any_output_or_file(tmp_path: Path, failing: Step, says: str):
    with OpenAIStub(echoing(KEY, failing)) as stub:
        done = tnetc(tmp_path, "--llm", "openai:m", "--base-url", stub.base_url, "--retries", "1", key=KEY)
    assert done.returncode == 1 and len(stub.requests) == 2
    assert stub.requests[0].headers["authorization"] == f"Bearer {KEY}"  # the key was sent, and seen
    assert "node `Top` failed" in done.stderr and says in done.stderr and "Traceback" not in done.stderr
    files = {str(path): path.read_bytes() for path in tmp_path.rglob("*") if path.is_file()}
    cached = [data for name, data in files.items() if f"{os.sep}llm{os.sep}" in name]
    assert cached and b"***" in cached[0]  # the first reply was cached, scrubbed
    assert b"HTTP Request: POST" in files[str(tmp_path / "llm.log")]  # the calls were logged
    seen = {"stdout": done.stdout.encode(), "stderr": done.stderr.encode(), **files}
    assert not [where for where, data in seen.items() if KEY.encode() in data or OTHER.encode() in data]
    assert Run.load(tmp_path / "run.json").failures[0].node == "Top"


def test_every_field_of_a_reply_is_scrubbed(monkeypatch, caplog):
    key = "local-server-secret-42"  # not shaped like a known key: only its exact value can find it
    monkeypatch.setenv("TNETC_LLM_API_KEY", key)
    caplog.set_level(logging.DEBUG)
    text = f"{key} Bearer {OTHER}z Authorization: Basic dXNlcjpwYXNzMTIz https://bob:pw0rd@h/ ghp_{'a1' * 18}"
    body = completion(text, id=key, model=f"x-{key}", system_fingerprint=key)
    with OpenAIStub([fault(500, f"down: {key}"), fault(200, body)]) as stub:
        answer = complete(chat(stub.base_url))
    shown = json.dumps(answer.to_dict()) + caplog.text
    assert key not in shown and OTHER not in shown and "dXNlcjpw" not in shown and "pw0rd" not in shown
    assert "ghp_a1" not in shown
    assert answer.text == "*** Bearer *** Authorization: *** https://***@h/ ***"
    assert (answer.model, answer.meta["id"], answer.meta["system_fingerprint"]) == ("x-***", "***", "***")
    assert "HTTP 500: down: ***" in caplog.text  # the retry was logged, scrubbed


def test_prose_is_not_taken_for_a_credential():
    prose = "The bearer of basic skills, sk-short, Authorization: granted for the 2nd step."
    with OpenAIStub([reply(prose)]) as stub:
        assert complete(chat(stub.base_url)).text == prose


def test_credentials_in_the_base_url_go_as_basic_auth_and_are_never_shown(caplog):
    caplog.set_level(logging.DEBUG)
    with OpenAIStub() as stub:
        url = stub.base_url.replace("://", "://alice:hunter2%40x@") + "?key=AIzaSyD0123456789abcdefghijklmnopqrstu"
        llm = chat(url)
        complete(llm)
        with pytest.raises(LLMError) as info:
            complete(chat(closed_port_url().replace("://", "://alice:hunter2%40x@"), retries=0))
    assert stub.requests[0].headers["authorization"] == "Basic " + base64.b64encode(b"alice:hunter2@x").decode()
    shown = str(info.value) + repr(vars(llm)) + json.dumps(llm.settings()) + caplog.text
    assert "cannot reach the server" in str(info.value) and llm.settings()["auth"] == "basic"
    assert "hunter2" not in shown and "alice" not in shown  # httpx's own log line included


# -- base URLs with a query -------------------------------------------------------------------------


def test_a_base_url_with_a_query_keeps_the_path_and_the_query_apart():
    with OpenAIStub() as stub:
        llm = chat(stub.base_url + "/?api-version=2024-06-01")
        complete(llm)
    (received,) = stub.requests
    assert (received.path, received.query) == ("/v1/chat/completions", "api-version=2024-06-01")
    assert llm.endpoint == f"{stub.base_url}/chat/completions"  # the query is not shown


def test_tnetc_plan_sends_to_the_path_of_a_base_url_with_a_query(tmp_path: Path):
    with OpenAIStub([reply(TOP), fault(400)]) as stub:
        done = tnetc(tmp_path, "--llm", "openai:m", "--base-url", stub.base_url + "?api-version=2024", "--no-llm-cache")
    assert done.returncode == 1 and "node `Top/1:Sub` failed" in done.stderr  # `Top` was answered
    assert [(r.path, r.query) for r in stub.requests] == [("/v1/chat/completions", "api-version=2024")] * 2


@pytest.mark.parametrize("url", ["http://127.0.0.1:99999/v1", "http://127.0.0.1:port/v1", "http://u:p@:80/v1"])
def test_a_base_url_with_a_bad_port_or_no_host_is_a_configuration_error(url):
    with pytest.raises(LLMConfigError, match="is not an http\\(s\\) URL") as info:
        OpenAIChat("m", base_url=url)
    assert ":p@" not in str(info.value)
