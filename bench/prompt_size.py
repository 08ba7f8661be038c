"""Prompt size per call: the prompt of every node an offline run expands, against the paper's hand-written one.

Run: `python bench/prompt_size.py [--file examples/assembly.tnet] [--problem solar_car] [--json out.json]`.

The `offline` backend (symbolic, not an LLM) plans the problem; every node it expands is one call
of a real run, and its prompt is rendered again here as the engine renders it (shipped templates).
Reported: the characters of those prompts (mean, min, max, per task word) and the mean against the
paper's hand-written prompt (about 18,500 characters for every call; the target is at most 25 %).
To compare with another checkout, run the same command with `PYTHONPATH` set to it.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

from thinknet_dsl.compiler import compile_file
from thinknet_dsl.runtime import create_llm, expand, start_run
from thinknet_dsl.verify.problem import ProblemContext

ROOT = Path(__file__).parent.parent
PAPER_PROMPT_CHARS = 18_500
TARGET = 0.25


def measure(file: Path, problem: str) -> dict[str, Any]:
    compilation = compile_file(file)
    if not compilation.ok:
        raise SystemExit(f"{file} does not compile")
    context = ProblemContext.named(compilation.kb, problem)
    run = asyncio.run(expand(context, start_run(context, "offline"), create_llm("offline", context=context)))
    if not run.complete:
        raise SystemExit(f"the offline backend could not plan `{problem}`: {run.stopped or 'a node failed'}")
    prompts = context.prompts()
    by_task: dict[str, list[int]] = defaultdict(list)
    for node, _, _ in run.walk():
        if node.status == "expanded":
            by_task[node.task].append(len(prompts.prompt(node.task, node.parameters)))
    sizes = [size for found in by_task.values() for size in found]
    mean = sum(sizes) / len(sizes)
    return {
        "file": str(file),
        "problem": problem,
        "calls": len(sizes),
        "mean": round(mean),
        "min": min(sizes),
        "max": max(sizes),
        "mean_vs_paper": round(mean / PAPER_PROMPT_CHARS, 3),
        "tasks": {task: {"calls": len(s), "mean": round(sum(s) / len(s))} for task, s in by_task.items()},
    }


def show(results: dict[str, Any]) -> str:
    verdict = "within" if results["mean_vs_paper"] <= TARGET else "over"
    lines = [
        f"problem {results['problem']}: {results['calls']} calls (nodes an offline run expands); prompt characters "
        f"per call: mean {results['mean']}, min {results['min']}, max {results['max']}",
        f"the paper's hand-written prompt: ~{PAPER_PROMPT_CHARS} every call; the mean is "
        f"{results['mean_vs_paper']:.1%} of it ({verdict} the target of {TARGET:.0%})",
    ]
    lines += [f"  {task:<20}{t['calls']:>4} calls  mean {t['mean']}" for task, t in results["tasks"].items()]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--file", type=Path, default=ROOT / "examples" / "assembly.tnet")
    parser.add_argument("--problem", default="solar_car")
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = parser.parse_args()
    results = measure(args.file, args.problem)
    print(show(results))
    if args.json:
        args.json.write_text(json.dumps(results, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    sys.exit(0 if results["mean_vs_paper"] <= TARGET else 1)


if __name__ == "__main__":
    main()
