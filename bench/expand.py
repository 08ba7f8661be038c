"""Expansion speed and prompt size: a tree of 100+ nodes planned against a loopback server that waits per call.

Run: `python bench/expand.py [--problem solar_car] [--delay 0.1] [--concurrency N] [--nagle] [--json out.json]`.

1. The `offline` backend (symbolic, not an LLM) plans the problem once; its exchanges give the
   correct reply to every node's prompt (its filler texts name each node's place in the tree, so
   no two nodes' prompts are alike, as with a model).
2. A loopback OpenAI-compatible server (`tests/openai_stub.py`) serves exactly those replies,
   keyed by the request's messages, each after `--delay` seconds. Its sockets get TCP_NODELAY
   (as asyncio servers such as uvicorn's, hence vLLM's, set): Python's `http.server` writes a
   response's headers and body apart, and with Nagle's algorithm on loopback each call would
   wait ~40 ms more for a delayed ACK; `--nagle` turns the algorithm back on to show it.
3. `openai:bench` plans the problem against it four times: uncached (every exchange is a call),
   first in the process (one-time warm-up included) and again; through `CachedLLM` over an empty
   folder (which fills it); through `CachedLLM` over that folder again, which must make no call.

Reported: nodes, tree depth, call levels (sequential rounds of calls, the deepest expanded node's
depth + 1), calls the server received, wall time of `expand` against levels × delay (the engine
expands a level's nodes concurrently; the target is at most 1.2), and the characters of the
messages of each call against the paper's hand-written prompt (about 18,500 for every call).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing
import sys
import tempfile
import time
from collections import Counter
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from thinknet_dsl.compiler import compile_file
from thinknet_dsl.llm import LLM, CachedLLM, OpenAIChat
from thinknet_dsl.model import ir
from thinknet_dsl.runtime import Run, create_llm, expand, start_run
from thinknet_dsl.verify.problem import ProblemContext

ROOT = Path(__file__).parent.parent
sys.path.insert(0, str(ROOT / "tests"))
from openai_stub import OpenAIStub, Step, fault, reply  # noqa: E402

PAPER_PROMPT_CHARS = 18_500
TARGET = 1.2


def _key(messages: list[dict[str, str]]) -> str:
    return json.dumps([[m["role"], m["content"]] for m in messages], ensure_ascii=False)


class DispatchStub(OpenAIStub):
    """The loopback stub answering each request with the reply recorded for its messages, after `delay` s.

    Identical messages recorded with several replies get them in order (the last one is kept)."""

    def __init__(self, replies: dict[str, list[str]], delay: float, nagle: bool) -> None:
        self.nagle = nagle
        super().__init__(default=fault(500, '{"error": {"message": "bench: no reply recorded for this prompt"}}'))
        self.recorded, self.delay = replies, delay
        self.rewind()

    def rewind(self) -> None:
        """Serve the recorded replies from the first again."""
        self.replies = {key: list(texts) for key, texts in self.recorded.items()}

    def _handler(self) -> type:
        handler = super()._handler()
        return type("Handler", (handler,), {"disable_nagle_algorithm": False}) if self.nagle else handler

    def _take(self, path: str, query: str, headers: dict[str, str], raw: bytes) -> tuple[Step, Any]:
        step, body = super()._take(path, query, headers, raw)
        with self._lock:
            texts = self.replies.get(_key(body["messages"])) if isinstance(body, dict) else None
            if not texts:
                return step, body
            text = texts.pop(0) if len(texts) > 1 else texts[0]
        return reply(text, delay=self.delay), body


def _serve(pipe: Connection, replies: dict[str, list[str]], delay: float, nagle: bool) -> None:
    """The server process: the stub, and a loop answering the bench's commands."""
    with DispatchStub(replies, delay, nagle) as stub:
        pipe.send(stub.base_url)
        while (command := pipe.recv()) != "stop":
            if command == "rewind":
                stub.rewind()
                pipe.send(None)
            else:  # "stats"
                pipe.send(([r.body for r in stub.requests], stub.max_in_flight))


class ServerProcess:
    """The stub in a process of its own, as a real server is: it shares no interpreter lock with
    the client, whose time is what is measured."""

    def __init__(self, replies: dict[str, list[str]], delay: float, nagle: bool) -> None:
        context = multiprocessing.get_context("fork")
        self._pipe, child = context.Pipe()
        self._process = context.Process(target=_serve, args=(child, replies, delay, nagle), daemon=True)

    def __enter__(self) -> ServerProcess:
        self._process.start()
        self.base_url: str = self._pipe.recv()
        return self

    def __exit__(self, *exc: object) -> None:
        self._pipe.send("stop")
        self._process.join(10)

    def rewind(self) -> None:
        self._pipe.send("rewind")
        self._pipe.recv()

    def stats(self) -> tuple[list[Any], int]:
        """The JSON bodies of every request so far, and the most requests held at once."""
        self._pipe.send("stats")
        return self._pipe.recv()


def recorded_replies(run: Run) -> dict[str, list[str]]:
    replies: dict[str, list[str]] = {}
    for exchange in run.exchanges:
        replies.setdefault(_key(exchange.messages), []).append(exchange.reply.text)
    return replies


def shape(run: Run) -> dict[str, Any]:
    """Nodes, depth, call levels and the widest level of a run's tree."""
    nodes = list(run.walk())
    expanded = Counter(depth for node, _, depth in nodes if node.status == "expanded")
    return {
        "nodes": len(nodes),
        "depth": max(depth for _, _, depth in nodes),
        "levels": max(expanded) + 1 if expanded else 0,
        "widest": max(expanded.values(), default=0),
        "complete": run.complete,
    }


async def timed(context: ProblemContext, llm: LLM) -> tuple[Run, float]:
    run = start_run(context, llm.name)
    started = time.perf_counter()
    try:
        await expand(context, run, llm)
    finally:
        await llm.aclose()
    return run, time.perf_counter() - started


def prompt_sizes(bodies: list[Any]) -> dict[str, Any]:
    sizes = [sum(len(m["content"]) for m in body["messages"]) for body in bodies]
    if not sizes:
        return {"calls": 0}
    mean = sum(sizes) / len(sizes)
    bodies = [len(json.dumps(body, ensure_ascii=False)) for body in bodies]
    return {
        "body_mean": round(sum(bodies) / len(bodies)),
        "calls": len(sizes),
        "mean": round(mean),
        "min": min(sizes),
        "max": max(sizes),
        "total": sum(sizes),
        "mean_vs_paper": round(mean / PAPER_PROMPT_CHARS, 3),
        "total_vs_paper": round(sum(sizes) / (PAPER_PROMPT_CHARS * len(sizes)), 3),
    }


async def bench(
    kb: ir.KnowledgeBase, problem: str, delay: float, concurrency: int | None, nagle: bool
) -> dict[str, Any]:
    context = ProblemContext.named(kb, problem)
    offline, offline_s = await timed(context, create_llm("offline", context=context))
    if not offline.complete:
        raise SystemExit(f"the offline backend could not plan `{problem}`: {offline.stopped or 'a node failed'}")
    reference = shape(offline)
    cap = concurrency or max(8, reference["widest"])
    results: dict[str, Any] = {
        "problem": problem,
        "delay_s": delay,
        "concurrency": cap,
        "nagle": nagle,
        "offline_s": round(offline_s, 3),
    }
    with tempfile.TemporaryDirectory() as cache, ServerProcess(recorded_replies(offline), delay, nagle) as stub:

        def chat() -> OpenAIChat:
            return OpenAIChat("bench", base_url=stub.base_url, api_key="bench-key", concurrency=cap, retries=0)

        runs = {}
        for name, llm in (
            ("uncached", lambda: chat()),
            ("uncached 2", lambda: chat()),
            ("cache cold", lambda: CachedLLM(chat(), cache)),
            ("cache warm", lambda: CachedLLM(chat(), cache)),
        ):
            stub.rewind()
            before = len(stub.stats()[0])
            run, wall = await timed(context, llm())
            bodies = stub.stats()[0][before:]
            tree = shape(run)
            ideal = tree["levels"] * delay
            runs[name] = {
                **tree,
                "exchanges": len(run.exchanges),
                "failures": len(run.failures),
                "calls": len(bodies),
                "wall_s": round(wall, 3),
                "ideal_s": round(ideal, 3),
                "ratio": round(wall / ideal, 3) if ideal else None,
                "same_leaves_as_offline": run.leaves() == offline.leaves(),
                "prompts": prompt_sizes(bodies),
            }
        results["max_in_flight"] = stub.stats()[1]
    results["offline"] = reference
    results["runs"] = runs
    return results


def show(results: dict[str, Any]) -> str:
    head = (
        f"problem {results['problem']}: {results['offline']['nodes']} nodes, depth {results['offline']['depth']}, "
        f"{results['offline']['levels']} call levels, widest level {results['offline']['widest']}; "
        f"server delay {results['delay_s'] * 1000:.0f} ms per call; client concurrency cap {results['concurrency']} "
        f"(most requests the server held at once: {results['max_in_flight']}); "
        f"replies recorded from the offline backend (symbolic, not an LLM) in {results['offline_s']:.2f} s"
    )
    columns = f"{'run':<12}{'nodes':>6}{'levels':>7}{'calls':>6}{'wall s':>8}{'ideal s':>8}{'ratio':>7}  complete"
    lines = [head, "", columns]
    for name, r in results["runs"].items():
        ratio = f"{r['ratio']:.2f}" if r["ratio"] is not None else "-"
        lines.append(
            f"{name:<12}{r['nodes']:>6}{r['levels']:>7}{r['calls']:>6}{r['wall_s']:>8.3f}{r['ideal_s']:>8.3f}"
            f"{ratio:>7}  {r['complete']} (leaves as offline: {r['same_leaves_as_offline']})"
        )
    p = results["runs"]["uncached"]["prompts"]
    lines += [
        "",
        f"prompt characters per call (messages, uncached run, {p['calls']} calls): mean {p['mean']}, "
        f"min {p['min']}, max {p['max']}; the paper's hand-written prompt: ~{PAPER_PROMPT_CHARS} every call "
        f"(mean is {p['mean_vs_paper']:.0%} of it); whole JSON body with the reply schema: mean {p['body_mean']}",
    ]
    cold, warm = results["runs"]["cache cold"], results["runs"]["cache warm"]
    verdict = "no call" if warm["calls"] == 0 else f"{warm['calls']} calls (expected none)"
    lines.append(f"second run from the cache (filled by the cold run's {cold['calls']} calls): {verdict}")
    first, again = results["runs"]["uncached"]["ratio"], results["runs"]["uncached 2"]["ratio"]
    if first is not None and again is not None:
        lines.append(
            f"wall / (levels × delay), uncached: {first:.2f} first in the process, {again:.2f} again "
            f"(target ≤ {TARGET})"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--file", type=Path, default=ROOT / "examples" / "assembly.tnet")
    parser.add_argument("--problem", default="solar_car")
    parser.add_argument("--delay", type=float, default=0.1, help="seconds the server waits per call")
    parser.add_argument("--concurrency", type=int, default=None, help="client cap (default: the widest level, ≥ 8)")
    parser.add_argument("--nagle", action="store_true", help="turn Nagle's algorithm back on for the stub's sockets")
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = parser.parse_args()
    compilation = compile_file(args.file)
    if not compilation.ok:
        raise SystemExit(f"{args.file} does not compile")
    results = asyncio.run(bench(compilation.kb, args.problem, args.delay, args.concurrency, args.nagle))
    print(show(results))
    if args.json:
        args.json.write_text(json.dumps(results, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
