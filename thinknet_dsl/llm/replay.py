"""The replay backend (`replay:RUN.json`): answers from a recorded run, deterministic and free.

A recorded run is a JSON object with a list of exchanges (other keys are ignored, so a run file
serves as it is)::

    {"exchanges": [{"key": "<sha256>", "request": {...Request...}, "reply": {...Reply...}}]}

`key` is `request_key(request)`: the content hash of the messages, schema, temperature and
max tokens, independent of the model, so a run recorded with any model replays. `record`
makes an entry. A request recorded several times is answered in recorded order, the last
answer repeating.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

from pydantic import TypeAdapter, ValidationError

from thinknet_dsl.base import journal, jsonfile
from thinknet_dsl.llm.base import LLMConfigError, LLMError, Reply, Request, excerpt, request_key

#: Checks a recorded reply as a run file's exchanges are checked (`tree.Exchange.reply`).
_REPLY = TypeAdapter(Reply)


def record(request: Request, reply: Reply) -> dict[str, Any]:
    """The exchange entry for `request` answered by `reply`."""
    return {"key": request_key(request), "request": request.to_dict(), "reply": reply.to_dict()}


def _load(path: Path) -> list[Any]:
    try:
        data = journal.read(path, max_depth=jsonfile.RUN_DEPTH)  # a run file is a replay file, its journal too
    except jsonfile.JSONFileError as error:
        raise LLMConfigError(error.message(path, "replay file")) from None
    exchanges = data.get("exchanges") if isinstance(data, dict) else None
    if not isinstance(exchanges, list):
        raise LLMConfigError(f'{path}: not a recorded run: expected an object with an "exchanges" list')
    return exchanges


class Replay:
    """Answers requests from the exchanges recorded in `path`; an unrecorded request is an `LLMError`."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.name = f"replay:{path}"
        self._answers: dict[str, list[Reply]] = {}
        self._nodes: set[str] = set()
        for index, entry in enumerate(_load(self.path)):
            key, reply = self._entry(index, entry)
            self._answers.setdefault(key, []).append(reply)
            recorded = entry.get("request")
            if isinstance(recorded, dict) and isinstance(recorded.get("node"), str) and recorded["node"]:
                self._nodes.add(recorded["node"])

    def _entry(self, index: int, entry: Any) -> tuple[str, Reply]:
        """The key and reply of exchange `index`; a wrong shape or type is an `LLMConfigError` saying where."""
        needs = f'{self.path}: exchange {index} needs a "key" and a "reply" with "text" and "model"'
        if not isinstance(entry, dict) or not isinstance(entry.get("key"), str) or "reply" not in entry:
            raise LLMConfigError(needs)
        try:
            return entry["key"], _REPLY.validate_python(entry["reply"])
        except ValidationError as error:
            first = error.errors()[0]
            where = ".".join(str(part) for part in ("reply", *first["loc"]))
            raise LLMConfigError(f"{needs} (at `{where}`: {first['msg']})") from None

    def __repr__(self) -> str:
        return f"Replay({str(self.path)!r}, {sum(map(len, self._answers.values()))} exchanges)"

    async def complete(self, request: Request) -> Reply:
        key = request_key(request)
        answers = self._answers.get(key)
        if not answers:
            raise LLMError(self._missing(request, key))
        reply = answers.pop(0) if len(answers) > 1 else answers[0]
        return replace(reply, latency_s=0.0, meta={**reply.meta, "replayed_from": str(self.path)})

    async def aclose(self) -> None:
        return None

    def _missing(self, request: Request, key: str) -> str:
        node = f"node `{request.node}`" if request.node else "a request"
        prompt = next((m.content for m in reversed(request.messages) if m.role == "user"), "")
        known = (
            f"the run recorded `{request.node}` with a different prompt; "
            if request.node and request.node in self._nodes
            else ""
        )
        return (
            f"{self.path}: no recorded reply for {node} (key {key[:12]}, prompt {excerpt(prompt)!r}); {known}"
            "the knowledge base, problem or prompt changed since that run: record it again with a live model"
        )
