"""The OpenAI-compatible chat-completions backend (`openai:MODEL`) over httpx.

One protocol serves OpenAI, Ollama, vLLM, llama.cpp's server, llama-cpp-python and LM Studio:
`POST {base_url}/chat/completions`. The reply's schema or grammar goes out in a structured-output
dialect (`llm.dialects`): one named (`structured`), or, with `auto`, the first the server takes,
starting from the one remembered for its base URL (else `json_schema`, strict on OpenAI's hosts);
a refused dialect is not retried but replaced by the next, once per run, and the one that works is
remembered. Transient failures (429, 500, 502, 503, 504, timeouts, connection errors) are retried
with exponential backoff and jitter, honouring `Retry-After` on 429 and 503; a semaphore caps
requests in flight.

`timeout` bounds each attempt whole, from connecting to the body's last byte, so one call takes
at most `(retries + 1) * timeout + retries * max_wait` seconds (plus the wait for a free slot
under `concurrency`), and a run of N calls at most N times that. The body is read up to
`TNETC_MAX_FILE_BYTES` (8 MiB by default) and parsed with `fileio.load_json`'s bounds.

Everything the server sends is untrusted: each of its strings (the reply, a refusal, `id`,
`model`, an error body) and every transport error message is scrubbed of the API key, of a
password in the base URL and of anything shaped like a credential before it leaves this module,
so no message, log line, run file or cache entry can carry one. The key is sent as a bearer token.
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
from urllib.parse import SplitResult, unquote, urlsplit, urlunsplit

import httpx
from tenacity import AsyncRetrying, RetryCallState, retry_if_exception_type, stop_after_attempt

from thinknet_dsl.base.fileio import JSONLimitError, load_json, max_file_bytes
from thinknet_dsl.llm import dialects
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
from thinknet_dsl.llm.dialects import AUTO, DIALECTS

log = logging.getLogger("thinknet_dsl.llm")

DEFAULT_BASE_URL = "https://api.openai.com/v1"
#: The hosts whose `json_schema` must be in OpenAI's strict subset to be enforced at all.
STRICT_HOSTS = re.compile(r"(.+\.)?(api\.openai\.com|openai\.azure\.com)")
BASE_URL_ENV = "TNETC_LLM_BASE_URL"
KEY_ENVS = ("TNETC_LLM_API_KEY", "OPENAI_API_KEY")
#: The older spelling of a dialect (`response_format=`) and the dialect it names.
RESPONSE_FORMATS = {"json_schema": "json_schema", "json_object": "json", "none": "none"}

_RETRIED = {429, 500, 502, 503, 504}
_HONOUR_RETRY_AFTER = {429, 503}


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


def _display_url(parts: SplitResult) -> str:
    """The URL without user info, query or a trailing slash, safe to show."""
    host = parts.hostname or ""
    netloc = f"{host}:{parts.port}" if parts.port else host
    return f"{parts.scheme}://{netloc}{parts.path.rstrip('/')}"


def _base_parts(base: str) -> SplitResult:
    """The parts of `base`; anything but an http(s) URL with a host (and a valid port) is an `LLMConfigError`."""
    parts = urlsplit(base)
    try:
        parts.port  # noqa: B018  (raises ValueError on a port that is not a number from 0 to 65535)
        valid = parts.scheme in ("http", "https") and bool(parts.hostname)
    except ValueError:
        valid = False
    if not valid:
        shown = base if "@" not in base else f"{parts.scheme}://…@{base.rpartition('@')[2]}"
        raise LLMConfigError(
            f"base URL `{shown}` is not an http(s) URL: pass e.g. --base-url http://localhost:11434/v1 "
            f"or set {BASE_URL_ENV}"
        )
    return parts


def _completions_url(parts: SplitResult) -> str:
    """`…/chat/completions` under the base URL's path, its query (e.g. `?api-version=…`) kept, its
    user info left out (it goes as basic auth, so that no URL logged by httpx carries a password)."""
    netloc = parts.netloc.rpartition("@")[2]
    path = parts.path.rstrip("/") + "/chat/completions"
    return urlunsplit(parts._replace(netloc=netloc, path=path, fragment=""))


#: Text shaped like a credential: an authorization header's value, a bearer token (one with a
#: digit, so that prose such as "the bearer of" is left alone), an API key of a known form (OpenAI
#: and Anthropic `sk-…`, GitHub, Slack, Google), a password in a URL.
_CREDENTIAL = re.compile(
    r"(?i:(authorization\s*[:=]\s*)(?:bearer|basic|digest|token)\s+)\S+"
    r"|(?i:(authorization\s*[:=]\s*|bearer\s+))(?=[\w.~+/=-]*\d)[\w.~+/=-]{8,}"
    r"|\bsk-[A-Za-z0-9_-]{16,}"
    r"|\b(?:gh[pousr]_|github_pat_)[A-Za-z0-9_]{20,}"
    r"|\bxox[abprs]-[A-Za-z0-9-]{10,}"
    r"|\bAIza[A-Za-z0-9_-]{30,}"
    r"|(?<=://)[^\s/@:]+:[^\s/@]+(?=@)"
)


def _mask(match: re.Match[str]) -> str:
    return f"{match.group(1) or match.group(2) or ''}***"


class _Scrubber:
    """Removes secrets (exact values) and anything shaped like a credential from text; never shows them."""

    def __init__(self, *secrets: str | None) -> None:
        self._secrets = sorted({s for s in secrets if s}, key=len, reverse=True)

    def __repr__(self) -> str:
        return "_Scrubber(***)"

    def __call__(self, text: str) -> str:
        for secret in self._secrets:
            text = text.replace(secret, "***")
        return _CREDENTIAL.sub(_mask, text)

    def tree(self, value: Any) -> Any:
        """Parsed JSON (nested at most `load_json`'s depth) with every string, keys included, scrubbed."""
        if isinstance(value, str):
            return self(value)
        if isinstance(value, list):
            return [self.tree(item) for item in value]
        if isinstance(value, dict):
            return {self(key): self.tree(item) for key, item in value.items()}
        return value


class _Secret:
    """A string that never shows itself."""

    def __init__(self, value: str) -> None:
        self._value = value

    def reveal(self) -> str:
        return self._value

    def __repr__(self) -> str:
        return "'***'"

    __str__ = __repr__


def _dialect(structured: str, response_format: str | None, json_mode: bool) -> str:
    """The dialect `structured`, `response_format` (the older spelling) and `json_mode` name together."""
    named = {structured} - {AUTO}
    if response_format is not None:
        if response_format not in RESPONSE_FORMATS:
            raise LLMConfigError(
                f"unknown response format `{response_format}`: use one of {', '.join(RESPONSE_FORMATS)}"
            )
        named.add(RESPONSE_FORMATS[response_format])
    if json_mode:
        named.add("json")
    if len(named) > 1:
        first, second = sorted(named)[:2]
        raise LLMConfigError(f"structured-output dialect `{first}` contradicts `{second}`: choose one")
    chosen = named.pop() if named else AUTO
    if chosen not in (AUTO, *DIALECTS):
        raise LLMConfigError(f"unknown structured-output dialect `{chosen}`: use auto or one of {', '.join(DIALECTS)}")
    return chosen


class _Refused(Exception):
    """The server refused the request's structured-output field: `status` and its message (`detail`)."""

    def __init__(self, status: int, detail: str) -> None:
        super().__init__(f"HTTP {status}{detail}")
        self.status, self.detail = status, detail


class _Transient(Exception):
    """A failure worth retrying; after the last attempt it becomes `kind`."""

    def __init__(self, kind: type[LLMError], reason: str, advice: str, retry_after: float | None = None) -> None:
        super().__init__(reason)
        self.kind, self.reason, self.advice, self.retry_after = kind, reason, advice, retry_after


class OpenAIChat:
    """An OpenAI-compatible chat-completions endpoint.

    `base_url` defaults to `$TNETC_LLM_BASE_URL`, else OpenAI's; the key comes from `api_key`,
    `$TNETC_LLM_API_KEY` or `$OPENAI_API_KEY` and is required only for OpenAI's own URL.
    `structured` is the structured-output dialect (`llm.dialects.DIALECTS`), or `auto` (the first the
    server takes, remembered per base URL unless `remember` is false); `json_mode=True` is `json`,
    `response_format` the older spelling (`json_schema`, `json_object`, `none`); `strict` makes
    `json_schema` strict, in OpenAI's subset of JSON Schema (by default only for OpenAI's own hosts,
    which enforce no other; other servers enforce the whole schema, fixed sequences included).
    `timeout` bounds each attempt, connect to last byte, `connect_timeout` its connection;
    `retries` extra attempts wait `backoff` × 2ⁿ plus jitter, or what `Retry-After` says, at most
    `max_wait` s (so a call takes at most `(retries + 1) * timeout + retries * max_wait` s).
    """

    def __init__(
        self,
        model: str,
        *,
        base_url: str | None = None,
        api_key: str | None = None,
        structured: str = AUTO,
        response_format: str | None = None,
        json_mode: bool = False,
        strict: bool | None = None,
        remember: bool = True,
        timeout: float = 60.0,
        connect_timeout: float = 10.0,
        retries: int = 4,
        backoff: float = 0.5,
        max_wait: float = 30.0,
        concurrency: int = 8,
    ) -> None:
        if not model.strip():
            raise LLMConfigError("no model given: write `openai:MODEL`, e.g. `openai:gpt-4o-mini` or `openai:llama3.1`")
        structured = _dialect(structured, response_format, json_mode)
        if concurrency < 1 or retries < 0 or timeout <= 0 or connect_timeout <= 0:
            raise LLMConfigError("concurrency must be at least 1, retries at least 0 and timeouts positive")
        parts = _base_parts((base_url or os.environ.get(BASE_URL_ENV) or DEFAULT_BASE_URL).strip())
        key = api_key or next((os.environ[name] for name in KEY_ENVS if os.environ.get(name)), None)
        if key is None and _display_url(parts) == DEFAULT_BASE_URL:
            raise LLMConfigError(
                f"{DEFAULT_BASE_URL} needs an API key: set {KEY_ENVS[0]} or {KEY_ENVS[1]} "
                f"(a local server such as Ollama needs none: pass its --base-url)"
            )
        self.model = model.strip()
        # a named dialect is part of the name, which keys the cache: `json` replies are not `json_schema` ones
        self.name = f"openai:{self.model}" + ("" if structured == AUTO else f" ({structured})")
        self.base_url = _display_url(parts)
        self.endpoint = f"{self.base_url}/chat/completions"
        if strict is None:
            strict = STRICT_HOSTS.fullmatch(parts.hostname or "") is not None
        self.structured, self.strict, self.remember = structured, strict, remember
        self.timeout, self.connect_timeout = timeout, connect_timeout
        self.retries, self.backoff, self.max_wait = retries, backoff, max_wait
        self.concurrency = concurrency
        self._url = _completions_url(parts)
        self._key = _Secret(key) if key else None
        user, password = unquote(parts.username or ""), unquote(parts.password or "")
        self._auth = httpx.BasicAuth(user, password) if user or password else None  # as httpx does with a URL's
        self._scrub = _Scrubber(key, password, parts.password)
        # auto: the dialects in the order tried (the remembered one first, read at the first call),
        # those the server refused in this run, and how many of those were already said
        self._order: tuple[str, ...] | None = None
        self._refused: list[str] = []
        self._said = 0
        # made now, not at the first call, which would wait 100-300 ms more: an httpx client's TLS
        # set-up, and anyio's asyncio backend, which httpcore loads at its first request
        import anyio._backends._asyncio  # noqa: F401

        self._client: httpx.AsyncClient | None = self._new_client()
        self._semaphore: asyncio.Semaphore | None = asyncio.Semaphore(concurrency)

    def __repr__(self) -> str:
        return (
            f"OpenAIChat(model={self.model!r}, base_url={self.base_url!r}, structured={self.structured!r}, "
            f"key={'set' if self._key else 'not set'})"
        )

    def settings(self) -> dict[str, Any]:
        """The configuration, fit for a run file: everything but the key (only whether one is sent)."""
        return {
            "name": self.name,
            "base_url": self.base_url,
            "structured": self.structured,
            "strict": self.strict,
            "timeout": self.timeout,
            "connect_timeout": self.connect_timeout,
            "retries": self.retries,
            "backoff": self.backoff,
            "max_wait": self.max_wait,
            "concurrency": self.concurrency,
            "auth": "basic" if self._auth else "bearer" if self._key else "none",
        }

    async def complete(self, request: Request) -> Reply:
        client, semaphore = self._session()
        started = time.perf_counter()
        async with semaphore:
            while True:
                dialect = self.dialect(request)
                try:
                    answer, attempts = await self._send(client, request, dialect)
                    break
                except _Refused as refusal:
                    self._refuse(dialect, refusal)
        self._settle(dialect)
        return self._reply(answer, time.perf_counter() - started, attempts, dialect)

    async def aclose(self) -> None:
        if self._client is not None:
            await self._client.aclose()
        self._client = self._semaphore = None

    def dialect(self, request: Request) -> str:
        """The dialect `request` goes out in now: the one named (or the next that can carry it), or,
        with `auto`, the first the server has not refused, starting from the remembered one."""
        if self.structured != AUTO:
            return dialects.usable(self.structured, request)
        if self._order is None:
            first = (dialects.remembered(self.base_url) if self.remember else None) or DIALECTS[0]
            self._order = (first, *(d for d in DIALECTS if d != first))
        # `none` carries no field, so it is never refused: there is always one left
        return next(d for d in self._order if d not in self._refused and dialects.applies(d, request))

    def payload(self, request: Request, structured: dict[str, Any] | None = None) -> dict[str, Any]:
        """The JSON body sent for `request`, with its `structured` output fields (default: those of
        the dialect it goes out in now)."""
        body: dict[str, Any] = {"model": self.model, "messages": [asdict(m) for m in request.messages]}
        if request.temperature is not None:
            body["temperature"] = request.temperature
        if request.max_tokens is not None:
            body["max_tokens"] = request.max_tokens
        if structured is None:
            structured = dialects.fields(self.dialect(request), request, self.strict)
        return body | structured

    async def _send(self, client: httpx.AsyncClient, request: Request, dialect: str) -> tuple[tuple[int, bytes], int]:
        """The answer to `request` in `dialect` and the attempts it took, transient failures retried."""
        structured = dialects.fields(dialect, request, self.strict)
        payload = self.payload(request, structured)
        attempts = 0
        retrying = AsyncRetrying(
            stop=stop_after_attempt(self.retries + 1),
            wait=self._wait,
            retry=retry_if_exception_type(_Transient),
            before_sleep=self._log_retry(request),
            reraise=True,
        )
        try:
            async for attempt in retrying:
                with attempt:
                    attempts = attempt.retry_state.attempt_number
                    answer = await self._post(client, payload, request, attempts, bool(structured))
        except _Transient as failure:
            tries = f"{attempts} attempt{'s' if attempts > 1 else ''}"
            message = f"{self.endpoint}: {failure.reason} (gave up after {tries}); {failure.advice}"
            raise failure.kind(message) from None
        return answer, attempts

    def _refuse(self, dialect: str, refusal: _Refused) -> None:
        """The server refused `dialect`: with `auto`, the next one is tried; else an `LLMRejected`."""
        if self.structured != AUTO:
            raise LLMRejected(
                f"{self.endpoint}: {refusal}: the server refused the structured-output dialect `{dialect}`; "
                f"choose another with --structured (one of {', '.join(DIALECTS)}) or let `auto` find one"
            )
        if dialect not in self._refused:
            self._refused.append(dialect)
            log.info("%s refused the structured-output dialect %s (%s)", self.endpoint, dialect, refusal)

    def _settle(self, dialect: str) -> None:
        """After a reply in `dialect`: say once, in one line, which dialects the server refused since
        last said, and remember `dialect` for its base URL."""
        if len(self._refused) == self._said or dialect in self._refused:
            return
        refused = ", ".join(self._refused[self._said :])
        self._said = len(self._refused)
        kept = self.remember and dialects.remember(self.base_url, dialect)
        how = "remembered" if kept else "not remembered"
        log.warning("server at %s refused %s; using %s (%s)", self.base_url, refused, dialect, how)

    def _new_client(self) -> httpx.AsyncClient:
        headers = {"Authorization": f"Bearer {self._key.reveal()}"} if self._key else {}
        timeout = httpx.Timeout(self.timeout, connect=self.connect_timeout)
        return httpx.AsyncClient(headers=headers, auth=self._auth, timeout=timeout)

    def _session(self) -> tuple[httpx.AsyncClient, asyncio.Semaphore]:
        """The client and the cap on concurrent requests; made anew after `aclose`."""
        if self._client is None or self._semaphore is None:
            self._client, self._semaphore = self._new_client(), asyncio.Semaphore(self.concurrency)
        return self._client, self._semaphore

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

    async def _post(
        self, client: httpx.AsyncClient, payload: dict, request: Request, attempt: int, carried: bool
    ) -> tuple[int, bytes]:
        """One attempt, all of it within `timeout` s: the status and the body of a response under 400.
        When the payload `carried` a structured-output field, a refusal of it is a `_Refused`."""
        started = time.perf_counter()
        try:
            async with asyncio.timeout(self.timeout), client.stream("POST", self._url, json=payload) as response:
                status, retry_after = response.status_code, response.headers.get("retry-after")
                body = await self._read(response)
        except (TimeoutError, httpx.ReadTimeout, httpx.WriteTimeout, httpx.PoolTimeout):
            raise _Transient(
                LLMTimeout,
                f"no complete reply within {self.timeout:g} s",
                "raise the timeout (--timeout) or use a smaller or faster model",
            ) from None
        except httpx.ConnectTimeout:
            raise _Transient(
                LLMTimeout, f"no connection within {self.connect_timeout:g} s", "check the server is up and reachable"
            ) from None
        except httpx.RequestError as error:
            shown = self._scrub(str(error).replace(self._url, self.endpoint)) or "no detail"
            raise _Transient(
                LLMUnavailable,
                f"cannot reach the server ({type(error).__name__}: {shown})",
                f"is the server running? check --base-url or {BASE_URL_ENV}",
            ) from None
        log.debug(
            "%s node %r attempt %d: HTTP %d in %.3f s",
            self.endpoint,
            request.node,
            attempt,
            status,
            time.perf_counter() - started,
        )
        if status < 400:
            return status, body
        text = self._server_text(body)
        detail = f": {excerpt(text, 200)}" if text.strip() else ""
        if carried and dialects.refuses(status, text):
            raise _Refused(status, detail)
        if status in _RETRIED:
            wait = retry_after_seconds(retry_after) if status in _HONOUR_RETRY_AFTER else None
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
        if self._refused:
            raise LLMRejected(
                f"{self.endpoint}: HTTP {status}: the server rejected the request without a structured-output "
                f"field too{detail}; it refused every dialect tried: {', '.join(self._refused)}"
            )
        raise LLMRejected(f"{self.endpoint}: HTTP {status}: the server rejected the request{detail}")

    async def _read(self, response: httpx.Response) -> bytes:
        """The body, decoded from its content encoding; one over `max_file_bytes()` is an `LLMBadResponse`."""
        limit = max_file_bytes()
        body = bytearray()
        async for chunk in response.aiter_bytes():
            body += chunk
            if len(body) > limit:
                raise LLMBadResponse(
                    f"{self.endpoint} (HTTP {response.status_code}) answered more than {limit:,} bytes; "
                    f"set TNETC_MAX_FILE_BYTES to raise the limit"
                )
        return bytes(body)

    def _text(self, body: bytes) -> str:
        """The body as scrubbed text, to quote."""
        return self._scrub(body.decode("utf-8", "replace"))

    def _server_text(self, body: bytes) -> str:
        """The server's error message from an error response's body (its `error`, else the body as
        it is, e.g. FastAPI's `detail`), scrubbed."""
        try:
            error = load_json(body).get("error")
            text = error.get("message") if isinstance(error, dict) else error
        except (ValueError, AttributeError):
            text = None
        return self._scrub(str(text) if text else body.decode("utf-8", "replace"))

    def _reply(self, answer: tuple[int, bytes], latency: float, attempts: int, dialect: str) -> Reply:
        status, data = answer
        where = f"{self.endpoint} (HTTP {status})"
        try:
            body = self._scrub.tree(load_json(data))
        except JSONLimitError as error:
            raise LLMBadResponse(f"{where} answered JSON beyond tnetc's bounds: {error}") from None
        except ValueError:
            raise LLMBadResponse(
                f"{where} answered with a body that is not JSON: {excerpt(self._text(data))!r}; "
                f"is the base URL an OpenAI-compatible API (it usually ends in /v1)?"
            ) from None
        try:
            choice = body["choices"][0]
            message = choice["message"]
        except (KeyError, IndexError, TypeError):
            raise LLMBadResponse(
                f"{where} answered JSON that is not a chat completion (no `choices[0].message`): "
                f"{excerpt(self._text(data))!r}; is the base URL an OpenAI-compatible API?"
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
            "dialect": dialect,
        }
        model = body.get("model")
        return Reply(
            text=content,
            model=model if isinstance(model, str) and model else self.model,
            usage=Usage(_count(usage.get("prompt_tokens")), _count(usage.get("completion_tokens"))),
            latency_s=latency,
            meta={k: v for k, v in meta.items() if v is not None},
        )
