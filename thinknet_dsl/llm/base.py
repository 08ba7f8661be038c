"""The one small async interface every LLM backend implements, its values and its errors.

A backend takes a `Request` (chat messages, the reply's JSON Schema, sampling settings) and
returns a `Reply` (the text, token usage, timing). Failures are `LLMError`s whose messages name
the endpoint and say what to do; they never contain an API key.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from typing import Any, Protocol


@dataclass(frozen=True)
class Message:
    """One chat message: `role` is `system`, `user` or `assistant`."""

    role: str
    content: str


@dataclass(frozen=True)
class Request:
    """What to ask: the messages, the reply schema (or None), the reply grammar (GBNF, or None)
    and sampling settings.

    `node` labels the request in logs and errors (e.g. the task node being expanded); it is not
    part of the request's identity. `messages` may be given as `{"role", "content"}` dicts.
    """

    messages: tuple[Message, ...]
    schema: dict[str, Any] | None = None
    schema_name: str = "reply"
    #: The reply's whole language as a GBNF grammar (the node's patterns, bindings and objects), for
    #: backends that decode under a grammar; None leaves the schema alone to constrain the reply.
    grammar: str | None = None
    temperature: float | None = None
    max_tokens: int | None = None
    node: str = ""

    def __post_init__(self) -> None:
        messages = tuple(m if isinstance(m, Message) else Message(m["role"], m["content"]) for m in self.messages)
        object.__setattr__(self, "messages", messages)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Request:
        return cls(**{**data, "messages": tuple(Message(**m) for m in data["messages"])})


@dataclass(frozen=True)
class Usage:
    prompt_tokens: int = 0
    completion_tokens: int = 0


@dataclass(frozen=True)
class Reply:
    """What came back. `meta` holds the response's metadata (id, finish reason, attempts), never a secret."""

    text: str
    model: str
    usage: Usage = field(default_factory=Usage)
    latency_s: float = 0.0
    cached: bool = False
    meta: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Reply:
        return cls(**{**data, "usage": Usage(**data.get("usage", {}))})


class LLM(Protocol):
    """An LLM backend. `name` is its spec (e.g. `openai:gpt-4o-mini`); `aclose` frees its connections."""

    name: str

    async def complete(self, request: Request) -> Reply: ...

    async def aclose(self) -> None: ...


class LLMError(Exception):
    """An LLM call failed; the message names the endpoint and says what to do."""


class LLMTimeout(LLMError):
    """The server did not answer in time, after retries."""


class LLMUnavailable(LLMError):
    """The server cannot be reached (refused, DNS) or kept failing (5xx), after retries."""


class LLMRateLimited(LLMError):
    """The server kept answering 429 Too Many Requests, after retries."""


class LLMBadResponse(LLMError):
    """The HTTP body is not JSON or not a chat completion (or the model refused)."""


class LLMRejected(LLMError):
    """The server rejected the request itself (HTTP 4xx other than 401/403/404/429), e.g. the schema."""


class LLMConfigError(LLMError):
    """The backend is misconfigured: no model, a bad base URL, a missing or refused key, a bad replay file."""


def canonical_json(value: Any) -> str:
    """A stable JSON text of `value`: sorted keys, no spaces, Unicode kept."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), ensure_ascii=False)


def request_key(request: Request, model: str | None = None) -> str:
    """The sha256 content hash of what `request` asks (messages, schema, grammar, temperature, max tokens).

    With `model`, the key also depends on the model (the cache's key); without, it does not (replay's key).
    """
    content = {
        "messages": [asdict(m) for m in request.messages],
        "schema": request.schema,
        "temperature": request.temperature,
        "max_tokens": request.max_tokens,
    }
    if request.grammar is not None:  # a request without one keeps the key it always had
        content["grammar"] = request.grammar
    if model is not None:
        content["model"] = model
    return hashlib.sha256(canonical_json(content).encode("utf-8")).hexdigest()


def excerpt(text: str, limit: int = 80) -> str:
    """`text` on one line, cut to `limit` characters."""
    flat = " ".join(text.split())
    return flat if len(flat) <= limit else flat[: limit - 1] + "…"
