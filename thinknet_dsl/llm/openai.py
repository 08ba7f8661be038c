"""The OpenAI-compatible chat-completions backend (`openai:MODEL`) over httpx.

One protocol serves OpenAI, Ollama, vLLM, llama.cpp's server and LM Studio: `POST
{base_url}/chat/completions`. The reply schema goes out as a strict `json_schema` response format
(made strict-compatible by `strict_schema`), or as plain JSON mode, or not at all. Transient
failures (429, 500, 502, 503, 504, timeouts, connection errors) are retried with exponential
backoff and jitter, honouring `Retry-After` on 429 and 503; a semaphore caps requests in flight.

The API key is sent as a bearer token and kept out of every message, repr, log and reply.
"""

from __future__ import annotations

import asyncio
import email.utils
import logging
import os
import random
import re
import time
from dataclasses import asdict
from datetime import UTC, datetime
from typing import Any
from urllib.parse import urlsplit

import httpx
from tenacity import AsyncRetrying, RetryCallState, retry_if_exception_type, stop_after_attempt

from thinknet_dsl.llm.base import (
    LLMBadResponse,
    LLMConfigError,
    LLMError,
    LLMRateLimited,
    LLMRejected,
    LLMTimeout,
    LLMUnavailable,
    Reply,
    Request,
    Usage,
    excerpt,
)

log = logging.getLogger("thinknet_dsl.llm")

DEFAULT_BASE_URL = "https://api.openai.com/v1"
BASE_URL_ENV = "TNETC_LLM_BASE_URL"
KEY_ENVS = ("TNETC_LLM_API_KEY", "OPENAI_API_KEY")
RESPONSE_FORMATS = ("json_schema", "json_object", "none")

_RETRIED = {429, 500, 502, 503, 504}
_HONOUR_RETRY_AFTER = {429, 503}

#: Keywords OpenAI's strict structured outputs reject (or some compatible servers do); the
#: runtime validates replies against the full schema afterwards, so nothing is lost.
_STRICT_DROPPED = frozenset(
    {
        "$schema",
        "$id",
        "default",
        "minItems",
        "maxItems",
        "uniqueItems",
        "contains",
        "minContains",
        "maxContains",
        "unevaluatedItems",
        "minLength",
        "maxLength",
        "pattern",
        "format",
        "minimum",
        "maximum",
        "exclusiveMinimum",
        "exclusiveMaximum",
        "multipleOf",
        "minProperties",
        "maxProperties",
        "patternProperties",
        "propertyNames",
        "unevaluatedProperties",
    }
)


def _json_type(value: Any) -> str:
    for kind, name in ((bool, "boolean"), (int, "integer"), (float, "number"), (str, "string"), (list, "array")):
        if isinstance(value, kind):
            return name
    return "null" if value is None else "object"


def _nullable(schema: Any) -> Any:
    """`schema` that also accepts null (how strict mode spells an optional property)."""
    if not isinstance(schema, dict):
        return schema
    if "anyOf" in schema:
        return {**schema, "anyOf": [*schema["anyOf"], {"type": "null"}]}
    kind = schema.get("type")
    if kind is None:
        return {"anyOf": [schema, {"type": "null"}]}
    kinds = kind if isinstance(kind, list) else [kind]
    if "null" in kinds:
        return schema
    out = {**schema, "type": [*kinds, "null"]}
    if "const" in out:
        out["enum"] = [out.pop("const")]
    if "enum" in out:
        out["enum"] = [*out["enum"], None]
    return out


def strict_schema(schema: Any) -> Any:
    """A copy of `schema` that OpenAI's strict mode accepts.

    Every object lists all its properties as `required` (optional ones become nullable) and sets
    `additionalProperties: false`; `oneOf` becomes `anyOf`; `const`/`enum` get an explicit type;
    keywords strict mode rejects are dropped.
    """
    if not isinstance(schema, dict):
        return schema
    out: dict[str, Any] = {}
    for key, value in schema.items():
        if key in _STRICT_DROPPED:
            continue
        if key in ("properties", "$defs", "definitions"):
            out[key] = {name: strict_schema(sub) for name, sub in value.items()}
        elif key in ("anyOf", "oneOf"):
            out["anyOf"] = [strict_schema(sub) for sub in value]
        elif key == "items":
            out[key] = [strict_schema(sub) for sub in value] if isinstance(value, list) else strict_schema(value)
        else:
            out[key] = value
    if "type" not in out and ("const" in out or "enum" in out):
        kinds = sorted({_json_type(v) for v in ([out["const"]] if "const" in out else out["enum"])})
        out["type"] = kinds[0] if len(kinds) == 1 else kinds
    if out.get("type") == "object" or "properties" in out:
        required = set(schema.get("required", ()))
        properties = out.get("properties", {})
        out["properties"] = {name: sub if name in required else _nullable(sub) for name, sub in properties.items()}
        out["required"] = list(properties)
        out["additionalProperties"] = False
    return out


def retry_after_seconds(value: str | None, now: datetime | None = None) -> float | None:
    """The wait a `Retry-After` header asks for (seconds or an HTTP date), or None if absent or unreadable."""
    if not value or not value.strip():
        return None
    try:
        return max(0.0, float(value))
    except ValueError:
        pass
    try:
        when = email.utils.parsedate_to_datetime(value)
    except (TypeError, ValueError):
        return None
    if when.tzinfo is None:
        when = when.replace(tzinfo=UTC)
    return max(0.0, (when - (now or datetime.now(UTC))).total_seconds())


def _count(value: Any) -> int:
    return value if isinstance(value, int) and not isinstance(value, bool) else 0


def _display_url(url: str) -> str:
    """`url` without user info or query, safe to show."""
    parts = urlsplit(url)
    host = parts.hostname or ""
    netloc = f"{host}:{parts.port}" if parts.port else host
    return f"{parts.scheme}://{netloc}{parts.path}"


class _Secret:
    """A string that never shows itself."""

    def __init__(self, value: str) -> None:
        self._value = value

    def reveal(self) -> str:
        return self._value

    def __repr__(self) -> str:
        return "'***'"

    __str__ = __repr__


class _Transient(Exception):
    """A failure worth retrying; after the last attempt it becomes `kind`."""

    def __init__(self, kind: type[LLMError], reason: str, advice: str, retry_after: float | None = None) -> None:
        super().__init__(reason)
        self.kind, self.reason, self.advice, self.retry_after = kind, reason, advice, retry_after


class OpenAIChat:
    """An OpenAI-compatible chat-completions endpoint.

    `base_url` defaults to `$TNETC_LLM_BASE_URL`, else OpenAI's; the key comes from `api_key`,
    `$TNETC_LLM_API_KEY` or `$OPENAI_API_KEY` and is required only for OpenAI's own URL.
    `response_format` is `json_schema` (strict by default), `json_object` (`json_mode=True`) or
    `none`. `timeout` bounds each read, `connect_timeout` each connection; `retries` extra
    attempts wait `backoff` × 2ⁿ plus jitter, or what `Retry-After` says, at most `max_wait` s.
    """

    def __init__(
        self,
        model: str,
        *,
        base_url: str | None = None,
        api_key: str | None = None,
        response_format: str = "json_schema",
        json_mode: bool = False,
        strict: bool = True,
        timeout: float = 60.0,
        connect_timeout: float = 10.0,
        retries: int = 4,
        backoff: float = 0.5,
        max_wait: float = 30.0,
        concurrency: int = 8,
    ) -> None:
        if not model.strip():
            raise LLMConfigError("no model given: write `openai:MODEL`, e.g. `openai:gpt-4o-mini` or `openai:llama3.1`")
        if json_mode:
            if response_format not in ("json_schema", "json_object"):
                raise LLMConfigError(f"json mode contradicts response format `{response_format}`: choose one")
            response_format = "json_object"
        if response_format not in RESPONSE_FORMATS:
            raise LLMConfigError(
                f"unknown response format `{response_format}`: use one of {', '.join(RESPONSE_FORMATS)}"
            )
        if concurrency < 1 or retries < 0 or timeout <= 0 or connect_timeout <= 0:
            raise LLMConfigError("concurrency must be at least 1, retries at least 0 and timeouts positive")
        base = (base_url or os.environ.get(BASE_URL_ENV) or DEFAULT_BASE_URL).strip().rstrip("/")
        if urlsplit(base).scheme not in ("http", "https") or not urlsplit(base).hostname:
            shown = base if "@" not in base else _display_url(base)
            raise LLMConfigError(
                f"base URL `{shown}` is not an http(s) URL: pass e.g. --base-url http://localhost:11434/v1 "
                f"or set {BASE_URL_ENV}"
            )
        key = api_key or next((os.environ[name] for name in KEY_ENVS if os.environ.get(name)), None)
        if key is None and base == DEFAULT_BASE_URL:
            raise LLMConfigError(
                f"{DEFAULT_BASE_URL} needs an API key: set {KEY_ENVS[0]} or {KEY_ENVS[1]} "
                f"(a local server such as Ollama needs none: pass its --base-url)"
            )
        self.model = model.strip()
        self.name = f"openai:{self.model}"
        self.base_url = _display_url(base)
        self.endpoint = f"{self.base_url}/chat/completions"
        self.response_format, self.strict = response_format, strict
        self.timeout, self.connect_timeout = timeout, connect_timeout
        self.retries, self.backoff, self.max_wait = retries, backoff, max_wait
        self.concurrency = concurrency
        self._url = f"{base}/chat/completions"
        self._key = _Secret(key) if key else None
        # made now, not at the first call, which would wait 100-300 ms more: an httpx client's TLS
        # set-up, and anyio's asyncio backend, which httpcore loads at its first request
        import anyio._backends._asyncio  # noqa: F401

        self._client: httpx.AsyncClient | None = self._new_client()
        self._semaphore: asyncio.Semaphore | None = asyncio.Semaphore(concurrency)

    def __repr__(self) -> str:
        return (
            f"OpenAIChat(model={self.model!r}, base_url={self.base_url!r}, response_format={self.response_format!r}, "
            f"key={'set' if self._key else 'not set'})"
        )

    def settings(self) -> dict[str, Any]:
        """The configuration, fit for a run file: everything but the key (only whether one is sent)."""
        return {
            "name": self.name,
            "base_url": self.base_url,
            "response_format": self.response_format,
            "strict": self.strict,
            "timeout": self.timeout,
            "connect_timeout": self.connect_timeout,
            "retries": self.retries,
            "backoff": self.backoff,
            "max_wait": self.max_wait,
            "concurrency": self.concurrency,
            "auth": "bearer" if self._key else "none",
        }

    async def complete(self, request: Request) -> Reply:
        client, semaphore = self._session()
        payload = self.payload(request)
        attempts = 0
        started = time.perf_counter()
        retrying = AsyncRetrying(
            stop=stop_after_attempt(self.retries + 1),
            wait=self._wait,
            retry=retry_if_exception_type(_Transient),
            before_sleep=self._log_retry(request),
            reraise=True,
        )
        async with semaphore:
            try:
                async for attempt in retrying:
                    with attempt:
                        attempts = attempt.retry_state.attempt_number
                        response = await self._post(client, payload, request, attempts)
            except _Transient as failure:
                tries = f"{attempts} attempt{'s' if attempts > 1 else ''}"
                message = f"{self.endpoint}: {failure.reason} (gave up after {tries}); {failure.advice}"
                raise failure.kind(message) from None
        return self._reply(response, time.perf_counter() - started, attempts)

    async def aclose(self) -> None:
        if self._client is not None:
            await self._client.aclose()
        self._client = self._semaphore = None

    def payload(self, request: Request) -> dict[str, Any]:
        """The JSON body sent for `request`."""
        body: dict[str, Any] = {"model": self.model, "messages": [asdict(m) for m in request.messages]}
        if request.temperature is not None:
            body["temperature"] = request.temperature
        if request.max_tokens is not None:
            body["max_tokens"] = request.max_tokens
        if self.response_format == "json_object":
            body["response_format"] = {"type": "json_object"}
        elif self.response_format == "json_schema" and request.schema is not None:
            name = re.sub(r"[^A-Za-z0-9_-]", "_", request.schema_name)[:64] or "reply"
            schema = strict_schema(request.schema) if self.strict else request.schema
            spec = {"name": name, "schema": schema, "strict": self.strict}
            body["response_format"] = {"type": "json_schema", "json_schema": spec}
        return body

    def _new_client(self) -> httpx.AsyncClient:
        headers = {"Authorization": f"Bearer {self._key.reveal()}"} if self._key else {}
        return httpx.AsyncClient(headers=headers, timeout=httpx.Timeout(self.timeout, connect=self.connect_timeout))

    def _session(self) -> tuple[httpx.AsyncClient, asyncio.Semaphore]:
        """The client and the cap on concurrent requests; made anew after `aclose`."""
        if self._client is None or self._semaphore is None:
            self._client, self._semaphore = self._new_client(), asyncio.Semaphore(self.concurrency)
        return self._client, self._semaphore

    def _scrub(self, text: str) -> str:
        return text.replace(self._key.reveal(), "***") if self._key else text

    def _wait(self, state: RetryCallState) -> float:
        failure = state.outcome.exception() if state.outcome else None
        if isinstance(failure, _Transient) and failure.retry_after is not None:
            return min(failure.retry_after, self.max_wait)
        return min(self.max_wait, self.backoff * 2 ** (state.attempt_number - 1) + random.uniform(0, self.backoff))

    def _log_retry(self, request: Request):
        def before_sleep(state: RetryCallState) -> None:
            failure = state.outcome.exception() if state.outcome else None
            wait = state.next_action.sleep if state.next_action else 0.0
            log.info("%s: %s for node %r; retrying in %.2f s", self.endpoint, failure, request.node, wait)

        return before_sleep

    async def _post(self, client: httpx.AsyncClient, payload: dict, request: Request, attempt: int) -> httpx.Response:
        started = time.perf_counter()
        try:
            response = await client.post(self._url, json=payload)
        except httpx.ConnectTimeout:
            raise _Transient(
                LLMTimeout, f"no connection within {self.connect_timeout} s", "check the server is up and reachable"
            ) from None
        except httpx.TimeoutException:
            raise _Transient(
                LLMTimeout, f"no answer within {self.timeout} s", "raise the timeout or use a smaller or faster model"
            ) from None
        except httpx.RequestError as error:
            reason = f"cannot reach the server ({type(error).__name__}: {self._scrub(str(error)) or 'no detail'})"
            raise _Transient(
                LLMUnavailable, reason, f"is the server running? check --base-url or {BASE_URL_ENV}"
            ) from None
        status = response.status_code
        log.debug(
            "%s node %r attempt %d: HTTP %d in %.3f s",
            self.endpoint,
            request.node,
            attempt,
            status,
            time.perf_counter() - started,
        )
        if status < 400:
            return response
        detail = self._server_message(response)
        if status in _RETRIED:
            wait = retry_after_seconds(response.headers.get("retry-after")) if status in _HONOUR_RETRY_AFTER else None
            if status == 429:
                raise _Transient(
                    LLMRateLimited, f"HTTP 429 Too Many Requests{detail}", "lower the concurrency or wait", wait
                )
            raise _Transient(LLMUnavailable, f"HTTP {status}{detail}", "the server is failing; try again later", wait)
        if status in (401, 403):
            raise LLMConfigError(
                f"{self.endpoint}: HTTP {status}: the server refused the API key; check {KEY_ENVS[0]} or {KEY_ENVS[1]}"
            )
        if status == 404:
            raise LLMConfigError(
                f"{self.endpoint}: HTTP 404{detail}: check the base URL (it usually ends in /v1) "
                f"and that the server has model `{self.model}`"
            )
        raise LLMRejected(
            f"{self.endpoint}: HTTP {status}: the server rejected the request{detail}; if it rejects the "
            f"response format `{self.response_format}`, try another (json_schema, json_object or none)"
        )

    def _server_message(self, response: httpx.Response) -> str:
        """`: <the server's error message>` from an error response, or empty."""
        try:
            error = response.json().get("error")
            text = error.get("message") if isinstance(error, dict) else error
        except (ValueError, AttributeError):
            text = response.text
        return f": {excerpt(self._scrub(str(text)), 200)}" if text and str(text).strip() else ""

    def _reply(self, response: httpx.Response, latency: float, attempts: int) -> Reply:
        where = f"{self.endpoint} (HTTP {response.status_code})"
        try:
            body = response.json()
        except ValueError:
            raise LLMBadResponse(
                f"{where} answered with a body that is not JSON: {excerpt(self._scrub(response.text))!r}; "
                f"is the base URL an OpenAI-compatible API (it usually ends in /v1)?"
            ) from None
        try:
            choice = body["choices"][0]
            message = choice["message"]
        except (KeyError, IndexError, TypeError):
            raise LLMBadResponse(
                f"{where} answered JSON that is not a chat completion (no `choices[0].message`): "
                f"{excerpt(self._scrub(response.text))!r}; is the base URL an OpenAI-compatible API?"
            ) from None
        content = message.get("content") if isinstance(message, dict) else None
        if not isinstance(content, str):
            refusal = message.get("refusal") if isinstance(message, dict) else None
            reason = f"the model refused: {excerpt(str(refusal), 200)!r}" if refusal else "the message has no text"
            raise LLMBadResponse(f"{where}: {reason}")
        usage = body.get("usage") if isinstance(body.get("usage"), dict) else {}
        meta = {
            "id": body.get("id"),
            "finish_reason": choice.get("finish_reason"),
            "system_fingerprint": body.get("system_fingerprint"),
            "endpoint": self.endpoint,
            "attempts": attempts,
        }
        return Reply(
            text=content,
            model=str(body.get("model") or self.model),
            usage=Usage(_count(usage.get("prompt_tokens")), _count(usage.get("completion_tokens"))),
            latency_s=latency,
            meta={k: v for k, v in meta.items() if v is not None},
        )
