"""A content-addressed on-disk cache in front of any LLM backend.

An entry is `FOLDER/ab/abcdef….json`, named by `request_key(request, llm.name)` (model, messages,
schema, temperature, max tokens). A hit is answered without a call (`Reply.cached` is true);
identical requests in flight at once make one call. An entry is used only if this user's key
signed it and it is well-formed JSON of the right shape (`usercache`): a planted, forged, corrupt
or unreadable one is a miss and is overwritten. A repository's recorded runs are used only when
named as a replay (`replay:`).
"""

from __future__ import annotations

import asyncio
import json
import logging
import time
from dataclasses import replace
from pathlib import Path

from pydantic import TypeAdapter

from thinknet_dsl.base.fileio import load_json
from thinknet_dsl.base.usercache import CacheFolder
from thinknet_dsl.llm.base import LLM, Reply, Request, request_key

log = logging.getLogger("thinknet_dsl.llm")


class CachedLLM:
    """`inner` behind a cache in `folder` (created when first written)."""

    def __init__(self, inner: LLM, folder: str | Path) -> None:
        self.inner = inner
        self.folder = Path(folder)
        self._entries = CacheFolder(self.folder)
        self.name = inner.name
        self._pending: dict[str, asyncio.Future[Reply]] = {}

    def __repr__(self) -> str:
        return f"CachedLLM({self.inner!r}, {str(self.folder)!r})"

    def entry_path(self, request: Request) -> Path:
        """Where the reply to `request` is (or would be) kept."""
        return self.folder / _name(request_key(request, self.name))

    async def complete(self, request: Request) -> Reply:
        started = time.perf_counter()
        key = request_key(request, self.name)
        pending = self._pending.get(key)
        if pending is not None:
            reply = await asyncio.shield(pending)
        elif (reply := self._read(key)) is None:
            task = asyncio.ensure_future(self._fetch(key, request))
            self._pending[key] = task
            try:
                return await task
            finally:
                self._pending.pop(key, None)
        return replace(reply, cached=True, latency_s=time.perf_counter() - started)

    async def aclose(self) -> None:
        await self.inner.aclose()

    async def _fetch(self, key: str, request: Request) -> Reply:
        reply = await self.inner.complete(request)
        self._write(key, request, reply)
        return reply

    def _read(self, key: str) -> Reply | None:
        payload = self._entries.read(_name(key))
        if payload is None:
            return None
        try:
            entry = load_json(payload)
            if isinstance(entry, dict) and entry.get("key") == key:
                return _REPLY.validate_python(entry.get("reply"))
        except ValueError:  # signed by this user, yet malformed: a miss
            pass
        return None

    def _write(self, key: str, request: Request, reply: Reply) -> None:
        entry = {"key": key, "llm": self.name, "request": request.to_dict(), "reply": reply.to_dict()}
        try:
            self._entries.write(_name(key), json.dumps(entry).encode())
        except OSError as error:
            log.warning("cannot write the LLM cache entry %s: %s", self.folder / _name(key), error)


_REPLY = TypeAdapter(Reply)


def _name(key: str) -> str:
    return f"{key[:2]}/{key}.json"
