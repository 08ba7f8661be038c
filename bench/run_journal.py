"""The cost per exchange of keeping the run file up to date: rewritten whole, or journaled.

Run: `python bench/run_journal.py [--sizes 10 100 1000] [--repeat 3] [--json out.json]`.

A run grows as the engine grows it: each exchange expands the next pending node (breadth first)
into two task nodes and an action, with a prompt of 8,500 characters (the average of
`bench/expand.py`'s solar_car run) and a reply of about 600. After each exchange the run is
persisted as `tnetc plan` persists it, and at the end once more:

- `rewrite`: `Run.save` after every exchange and at the end (the run file before the journal);
- `journal`: `RunFile.sync` after every exchange (the file written whole at the first, then what
  each exchange adds appended to `run.json.journal`), `RunFile.close` at the end (compaction).

Only the persisting is timed (best of `--repeat`; one run where a run takes over 10 s, as the
rewrite of 1,000 does), and divided by the exchanges: a figure flat
from 10 to 1,000 exchanges means the run's total cost is linear in its length. Also reported:
the bytes written (from `/proc/self/io`, where there is one).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import tempfile
import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

from thinknet_dsl.llm.base import Reply, Usage
from thinknet_dsl.runtime.runfile import RunFile
from thinknet_dsl.runtime.tree import Exchange, Run, TaskNode, child_path

PROMPT_CHARS = 8_500
WORDS = ("the", "part", "bracket", "base", "mount", "arm", "camera", "check", "place", "screw", "robot", "step")
STRATEGIES = ("rewrite", "journal")


def _text(seed: int, chars: int) -> str:
    return " ".join(WORDS[(seed * 7 + i * 13) % len(WORDS)] for i in range(chars // 5))[:chars]


def _written() -> int | None:
    """The bytes this process has written so far, or None where the system does not say."""
    try:
        text = Path("/proc/self/io").read_text(encoding="ascii")
    except OSError:
        return None
    return int(next(line.split()[1] for line in text.splitlines() if line.startswith("wchar:")))


def _expand(run: Run, node: TaskNode, path: str, number: int) -> list[tuple[TaskNode, str]]:
    """Record exchange `number`, which expands `node` into two tasks and an action; the new tasks."""
    children = [
        TaskNode(task="Assemble", parameters={"part": f"part_{number}_{i}", "onto": "base"}) for i in (1, 2)
    ] + [TaskNode(task="Check", parameters={"part": f"part_{number}"}, status="leaf")]
    steps = [{"action": c.task, "parameters": c.parameters} for c in children]
    prompt = _text(number, PROMPT_CHARS)
    run.exchanges.append(
        Exchange(
            id=number,
            node=path,
            attempt=1,
            key=hashlib.sha256(prompt.encode()).hexdigest(),
            messages=[{"role": "user", "content": prompt}],
            reply=Reply(
                text=json.dumps({"subtask_sequence": steps, "reasoning": _text(number + 1, 400)}),
                model="bench",
                usage=Usage(prompt_tokens=2_100, completion_tokens=150),
                latency_s=1.25,
                meta={"id": f"chatcmpl-{number}", "finish_reason": "stop"},
            ),
            accepted=True,
            steps=3,
            steps_ok=3,
            started_s=float(number),
        )
    )
    node.exchanges.append(number)
    node.children, node.status, node.format_ok, node.parameters_ok = children, "expanded", True, True
    return [(c, child_path(path, i, c)) for i, c in enumerate(children, 1) if c.status == "pending"]


def grow(exchanges: int, strategy: str, folder: Path) -> tuple[float, int | None]:
    """One run of `exchanges` exchanges persisted by `strategy`: the seconds spent persisting and
    the bytes written."""
    out = folder / f"{strategy}-{exchanges}.json"
    run_file = RunFile(out)
    after: Callable[[Run], object] = run_file.sync if strategy == "journal" else lambda run: run.save(out)
    end: Callable[[Run], object] = run_file.close if strategy == "journal" else lambda run: run.save(out)
    run = Run(kb_hash="0" * 64, problem="bench", llm="bench", tree=[TaskNode(task="Assemble")])
    pending = deque([(run.tree[0], "Assemble")])
    spent, start = 0.0, _written()
    for number in range(exchanges):
        node, path = pending.popleft()
        pending.extend(_expand(run, node, path, number))
        began = time.perf_counter()
        after(run)
        spent += time.perf_counter() - began
    began = time.perf_counter()
    end(run)
    spent += time.perf_counter() - began
    finish = _written()
    for path in folder.iterdir():
        path.unlink()
    return spent, None if start is None or finish is None else finish - start


@dataclass(frozen=True)
class Row:
    exchanges: int
    strategy: str
    total_s: float
    bytes_written: int | None

    @property
    def ms_per_exchange(self) -> float:
        return self.total_s / self.exchanges * 1000


def bench(sizes: list[int], repeat: int) -> list[Row]:
    """Each size with each strategy, best of `repeat` runs (of one, where a run takes over 10 s)."""
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for size in sizes:
            for strategy in STRATEGIES:
                trials = [grow(size, strategy, Path(folder))]
                while len(trials) < repeat and trials[0][0] < 10:
                    trials.append(grow(size, strategy, Path(folder)))
                rows.append(Row(size, strategy, min(seconds for seconds, _ in trials), trials[0][1]))
    return rows


def show(rows: list[Row]) -> str:
    lines = [
        "| exchanges | strategy | persisting, total | per exchange | written |",
        "| ---: | --- | ---: | ---: | ---: |",
    ]
    for row in rows:
        written = "?" if row.bytes_written is None else f"{row.bytes_written / 1e6:,.1f} MB"
        lines.append(
            f"| {row.exchanges:,} | {row.strategy} | {row.total_s:.3f} s | {row.ms_per_exchange:.2f} ms | {written} |"
        )
    lines.append("")
    for strategy in STRATEGIES:
        costs = [row.ms_per_exchange for row in rows if row.strategy == strategy]
        lines.append(f"{strategy}: cost per exchange at the largest size / at the smallest: {costs[-1] / costs[0]:.2f}")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000], help="exchanges per run")
    parser.add_argument("--repeat", type=int, default=3, help="runs per size and strategy (the best is kept)")
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = parser.parse_args()
    rows = bench(sorted(args.sizes), args.repeat)
    print(show(rows))
    if args.json:
        figures = [{**asdict(row), "ms_per_exchange": round(row.ms_per_exchange, 3)} for row in rows]
        args.json.write_text(json.dumps(figures, indent=2) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
