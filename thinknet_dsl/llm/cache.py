"""A content-addressed on-disk cache in front of any LLM backend.

An entry is `FOLDER/ab/abcdef….json`, named by `request_key(request, llm.name)` (model, messages,
schema, temperature, max tokens). A hit is answered without a call (`Reply.cached` is true);
identical requests in flight at once make one call. Entries are written atomically (a temporary
file, then a rename); an unreadable or corrupt entry is a miss and is overwritten.
"""

from __future__ import annotations

import asyncio
import json
import logging
import os
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from thinknet_dsl.llm.base import LLM, Reply, Request, request_key

log = logging.getLogger("thinknet_dsl.llm")


class CachedLLM:
    """`inner` behind a cache in `folder` (created when first written)."""

    def __init__(self, inner: LLM, folder: str | Path) -> None:
        self.inner = inner
        self.folder = Path(folder)
        self.name = inner.name
        self._pending: dict[str, asyncio.Future[Reply]] = {}

    def __repr__(self) -> str:
        return f"CachedLLM({self.inner!r}, {str(self.folder)!r})"

    def entry_path(self, request: Request) -> Path:
        """Where the reply to `request` is (or would be) kept."""
        return self._path(request_key(request, self.name))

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

    def _path(self, key: str) -> Path:
        return self.folder / key[:2] / f"{key}.json"

    async def _fetch(self, key: str, request: Request) -> Reply:
        reply = await self.inner.complete(request)
        self._write(key, request, reply)
        return reply

    def _read(self, key: str) -> Reply | None:
        try:
            entry = json.loads(self._path(key).read_text(encoding="utf-8"))
            reply = Reply.from_dict(entry["reply"])
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            return None
        return reply if entry.get("key") == key and isinstance(reply.text, str) else None

    def _write(self, key: str, request: Request, reply: Reply) -> None:
        path = self._path(key)
        entry = {"key": key, "llm": self.name, "request": request.to_dict(), "reply": reply.to_dict()}
        temporary = None
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.NamedTemporaryFile("w", encoding="utf-8", dir=path.parent, suffix=".tmp", delete=False) as f:
                temporary = Path(f.name)
                json.dump(entry, f, ensure_ascii=False)
            os.replace(temporary, path)
        except OSError as error:
            if temporary is not None:
                temporary.unlink(missing_ok=True)
            log.warning("cannot write the LLM cache entry %s: %s", path, error)
