"""A real OpenAI-compatible HTTP server on loopback, for tests: scripted replies and faults.

`OpenAIStub(script)` listens on 127.0.0.1 on a free port and answers each
`POST /v1/chat/completions` with the next `Step` of its script (then `default`), or with what
`respond(body)` returns for the request's JSON body, where it returns a `Step`. It records
every request (path, query, headers and JSON body) and the most requests it held at once.
`taking(DIALECT)` makes a `respond` for a server that takes only one structured-output dialect.
"""

from __future__ import annotations

import asyncio
import json
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

USAGE = {"prompt_tokens": 11, "completion_tokens": 7, "total_tokens": 18}


@dataclass(frozen=True)
class Step:
    """One scripted answer: a chat completion with `content`, else `body` as it is, after `delay` s.

    `hangup` closes the connection without answering; `trickle` sends the body one byte every
    `trickle` s (the headers at once), as a server that never quite stops answering.
    """

    status: int = 200
    content: str | None = None
    body: str | None = None
    headers: dict[str, str] = field(default_factory=dict)
    delay: float = 0.0
    hangup: bool = False
    trickle: float = 0.0
    finish_reason: str = "stop"


def reply(content: str, **options: Any) -> Step:
    return Step(content=content, **options)


def fault(status: int, body: str = "", **options: Any) -> Step:
    return Step(status=status, body=body, **options)


@dataclass
class Received:
    path: str
    headers: dict[str, str]
    body: Any
    query: str = ""


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    request_queue_size = 64

    def handle_error(self, request, client_address) -> None:
        """A client that gave up (timeout) leaves a broken pipe behind: not an error here."""


class OpenAIStub:
    def __init__(
        self,
        script: list[Step] | tuple[Step, ...] = (),
        default: Step | None = None,
        respond: Callable[[Any], Step | None] | None = None,
    ) -> None:
        self.script = list(script)
        self.respond = respond
        self.default = default or reply('{"subtask_sequence": []}')
        self.requests: list[Received] = []
        self.in_flight = 0
        self.max_in_flight = 0
        self._lock = threading.Lock()
        self._stopping = threading.Event()
        self._server = _Server(("127.0.0.1", 0), self._handler())
        self._thread = threading.Thread(target=self._server.serve_forever, args=(0.02,), daemon=True)

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self._server.server_address[1]}/v1"

    def __enter__(self) -> OpenAIStub:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stopping.set()
        self._server.shutdown()
        self._server.server_close()

    def _take(self, path: str, query: str, headers: dict[str, str], raw: bytes) -> tuple[Step, Any]:
        try:
            body = json.loads(raw)
        except ValueError:
            body = raw.decode("utf-8", "replace")
        with self._lock:
            self.requests.append(Received(path, headers, body, query))
            self.in_flight += 1
            self.max_in_flight = max(self.max_in_flight, self.in_flight)
            answer = self.respond(body) if self.respond else None
            return answer or (self.script.pop(0) if self.script else self.default), body

    def _done(self) -> None:
        with self._lock:
            self.in_flight -= 1

    def _completion(self, step: Step, model: str) -> str:
        return json.dumps(
            {
                "id": f"chatcmpl-{len(self.requests)}",
                "object": "chat.completion",
                "created": int(time.time()),
                "model": model,
                "choices": [
                    {
                        "index": 0,
                        "message": {"role": "assistant", "content": step.content},
                        "finish_reason": step.finish_reason,
                    }
                ],
                "usage": USAGE,
            }
        )

    def _handler(self) -> type[BaseHTTPRequestHandler]:
        stub = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"
            # TCP_NODELAY, as asyncio servers (uvicorn, hence vLLM) set it: `http.server` writes a
            # response's headers and body apart, and with Nagle's algorithm each would wait ~40 ms
            disable_nagle_algorithm = True

            def log_message(self, format: str, *args: Any) -> None:
                """Quiet."""

            def do_POST(self) -> None:
                raw = self.rfile.read(int(self.headers.get("Content-Length") or 0))
                headers = {k.lower(): v for k, v in self.headers.items()}
                path, _, query = self.path.partition("?")
                if path != "/v1/chat/completions":
                    self._send(404, json.dumps({"error": {"message": f"no route {path}"}}), {})
                    return
                step, request = stub._take(path, query, headers, raw)
                try:
                    if step.delay and stub._stopping.wait(step.delay):
                        return
                    if step.hangup:
                        self.close_connection = True
                        return
                    body = step.body
                    if step.content is not None:
                        model = request.get("model", "stub") if isinstance(request, dict) else "stub"
                        body = stub._completion(step, model)
                    self._send(step.status, body or "", step.headers, step.trickle)
                finally:
                    stub._done()

            def _send(self, status: int, body: str, headers: dict[str, str], trickle: float = 0.0) -> None:
                data = body.encode("utf-8")
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                for name, value in headers.items():
                    self.send_header(name, value)
                self.end_headers()
                if not trickle:
                    self.wfile.write(data)
                    return
                for index in range(len(data)):
                    self.wfile.write(data[index : index + 1])
                    self.wfile.flush()
                    if stub._stopping.wait(trickle):
                        return

        return Handler


#: How a server that does not take a structured-output dialect says so (llama-cpp-python's answer to
#: `json_schema`; the others as OpenAI, vLLM and LM Studio word theirs).
REFUSALS = {
    "json_schema": (
        500,
        "1 validation error for CreateChatCompletionRequest\nresponse_format.type\n  Input should be 'text' or "
        "'json_object' [type=literal_error, input_value='json_schema', input_type=str]",
    ),
    "json_object+schema": (400, "response_format.schema: Extra inputs are not permitted"),
    "grammar": (400, "Unrecognized request argument supplied: grammar"),
    "guided": (400, "Unrecognized request argument supplied: guided_json, guided_grammar"),
    "json": (400, "'response_format.type' must be 'json_schema'"),
    "none": (400, "this server answers structured requests only"),
}


def dialect_of(body: Any) -> str:
    """The structured-output dialect a request body is in (as `thinknet_dsl.llm.dialects` names them)."""
    if "grammar" in body:
        return "grammar"
    if "guided_json" in body or "guided_grammar" in body:
        return "guided"
    form = body.get("response_format") or {}
    if form.get("type") == "json_object":
        return "json_object+schema" if "schema" in form else "json"
    return "json_schema" if form.get("type") == "json_schema" else "none"


def refusal(dialect: str) -> Step:
    status, message = REFUSALS[dialect]
    return fault(status, json.dumps({"error": {"message": message, "type": "invalid_request_error"}}))


def taking(*dialects: str, then: Callable[[Any], Step | None] | None = None) -> Callable[[Any], Step | None]:
    """A `respond` for a server that takes only `dialects` and refuses the others (`REFUSALS`); a
    request it takes gets what `then` returns (else the script's next step)."""

    def respond(body: Any) -> Step | None:
        dialect = dialect_of(body)
        if dialect not in dialects:
            return refusal(dialect)
        return then(body) if then else None

    return respond


def closed_port_url() -> str:
    """A loopback base URL where nothing listens (connection refused)."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    return f"http://127.0.0.1:{port}/v1"


def ask_all(llm: Any, requests: Any) -> list[Any]:
    """The replies of `llm` (an `OpenAIChat`) to `requests`, sent at once; the client is closed after."""

    async def go() -> list[Any]:
        try:
            return list(await asyncio.gather(*(llm.complete(r) for r in requests)))
        finally:
            await llm.aclose()

    return asyncio.run(go())


#: The text a schema-follower writes wherever its schema asks for a string it leaves free.
NEUTRAL_TEXT = "as the guide says"


def sent_schema(body: Any) -> Any:
    """The JSON Schema a request body asks its reply to follow, in whichever dialect it is sent
    (None for one without a schema)."""
    form = body.get("response_format") or {}
    if form.get("type") == "json_schema":
        return form["json_schema"]["schema"]
    return form.get("schema") or body.get("guided_json")


def instance_of(schema: Any, pick: int = 0, root: Any = None) -> Any:
    """A value `schema` allows, made from the schema alone, the same every time: a `const`, the
    `pick`-th (0: first, -1: last) of an `enum` or an `anyOf`/`oneOf`, the first type of a list that
    is not null, every `prefixItems` step, `minItems` of the `items` (none without it), the required
    properties, `NEUTRAL_TEXT` for a free string, the `minimum` (else 0) for a number and false for
    a boolean."""
    root = schema if root is None else root
    if schema is True or not isinstance(schema, dict):
        return None
    if "$ref" in schema:
        target = root
        for part in schema["$ref"].removeprefix("#/").split("/"):
            target = target[part] if part else target
        return instance_of(target, pick, root)
    if "const" in schema:
        return schema["const"]
    if "enum" in schema:
        return schema["enum"][pick]
    for key in ("anyOf", "oneOf"):
        if key in schema:
            chosen = schema[key][pick]
            rest = {k: v for k, v in schema.items() if k != key}  # `type`, lengths beside the branches
            return instance_of({**rest, **chosen} if isinstance(chosen, dict) else chosen, pick, root)
    kinds = schema.get("type")
    kinds = kinds if isinstance(kinds, list) else [kinds]
    kind = next((k for k in kinds if k != "null"), kinds[0])
    if kind == "object" or "properties" in schema:
        properties = schema.get("properties", {})
        return {name: instance_of(properties.get(name, True), pick, root) for name in schema.get("required", ())}
    if kind == "array" or "items" in schema or "prefixItems" in schema:
        steps = [instance_of(step, pick, root) for step in schema.get("prefixItems", ())]
        more = max(schema.get("minItems", 0) - len(steps), 0)
        return steps + [instance_of(schema.get("items", True), pick, root) for _ in range(more)]
    if kind == "string":
        return NEUTRAL_TEXT
    if kind in ("integer", "number"):
        return schema.get("minimum", 0)
    return False if kind == "boolean" else None


def following_schema(pick: int = 0) -> Callable[[Any], Step]:
    """A `respond` for a server that follows each request's schema and reads nothing else of it (no
    prompt): its reply is `instance_of` the schema sent, each choice the `pick`-th."""

    def respond(body: Any) -> Step:
        return reply(json.dumps(instance_of(sent_schema(body), pick)))

    return respond
