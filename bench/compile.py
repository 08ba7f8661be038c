"""Compile speed: parse, resolve, check and emit on synthetic knowledge bases.

Run: `python bench/compile.py [--sizes 100 1000] [--json out.json]`. For each size it writes a
synthetic knowledge base in one file (one file may hold at most 100,000 tokens, TN111: about
1,500 task words; `bench/compile_warm.py` times 10,000 words split into files), then reports, on
the same file:
- lark's bare parse (a `Lark.parse` building a tree, as lark's users call it; also with the
  garbage collector paused, which is what tnetc does while it parses),
- tnetc's stages in this process: parse, resolve (merge), check, emit (`--target prompt`),
- the whole `tnetc compile --target prompt --no-cache` as a user runs it (a fresh process:
  start-up, imports, front end, emission), and the same with the cache on, first and second run,
- a second `tnetc check` over the unchanged file (answered from the cache),
- and, once, the wall time of `tnetc check examples/assembly.tnet` in a fresh process.
Targets (issue 2): whole <= 1.5 x lark's bare parse; 10x input <= 11x time; cached 10,000-word
run < 1 s; `tnetc check` on the example < 300 ms.
"""

from __future__ import annotations

import argparse
import gc
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

import lark
from synthetic import synthetic_kb

from thinknet_dsl.backends.prompt import emit_prompts
from thinknet_dsl.check import check
from thinknet_dsl.compiler import compile_file
from thinknet_dsl.syntax.load import merge
from thinknet_dsl.syntax.parse import grammar_text, parse_text

ROOT = Path(__file__).parent.parent


def timed(function, *args, **kwargs) -> tuple[float, object]:
    start = time.perf_counter()
    result = function(*args, **kwargs)
    return time.perf_counter() - start, result


def bare_parse(parser: lark.Lark, text: str, collect: bool) -> float:
    if not collect:
        gc.disable()
    try:
        return timed(parser.parse, text)[0]
    finally:
        gc.enable()


def measure(words: int, workdir: Path, parser: lark.Lark) -> dict[str, float]:
    text = synthetic_kb(words)
    path = workdir / f"kb_{words}.tnet"
    path.write_text(text, encoding="utf-8")
    megabytes = len(text.encode()) / 1e6
    row: dict[str, float] = {"words": words, "megabytes": round(megabytes, 3)}
    row["lark_bare_parse_s"] = bare_parse(parser, text, collect=True)
    row["lark_bare_parse_nogc_s"] = bare_parse(parser, text, collect=False)
    gc.collect()

    row["parse_s"], parsed = timed(parse_text, text, path.name)
    assert not parsed.diagnostics, parsed.diagnostics[:3]
    row["resolve_s"], (kb, problems) = timed(merge, [parsed.module], parsed.module, path.stem)
    assert not problems
    row["check_s"], found = timed(check, kb)
    assert not any(d.is_error for d in found), [d for d in found if d.is_error][:3]
    out = workdir / f"out_{words}"
    gc.freeze()  # as the CLI does once the front end is done
    row["emit_prompt_s"], files = timed(emit_prompts, kb, out)
    gc.unfreeze()
    row["prompts_written"] = len(files)
    shutil.rmtree(out, ignore_errors=True)

    row["whole_s"] = tnetc("compile", "--no-cache", "-t", "prompt", "-o", out, path)
    row["whole_over_bare"] = row["whole_s"] / row["lark_bare_parse_s"]
    row["whole_over_bare_nogc"] = row["whole_s"] / row["lark_bare_parse_nogc_s"]
    row["mb_per_s"] = megabytes / row["whole_s"]
    cache = workdir / "cache"
    row["whole_cache_first_s"] = tnetc("compile", "--cache-dir", cache, "-t", "prompt", "-o", out, path)
    row["whole_cache_second_s"] = tnetc("compile", "--cache-dir", cache, "-t", "prompt", "-o", out, path)
    row["check_cached_s"] = tnetc("check", "--cache-dir", cache, path)
    row["cache_hit_front_end_s"], hit = timed(compile_file, path, cache)
    assert hit.from_cache
    shutil.rmtree(out, ignore_errors=True)
    return row


def tnetc(*args: object) -> float:
    """Wall time of one `tnetc` command in a fresh process (exit 0 or 1 both count as done)."""
    command = [sys.executable, "-m", "thinknet_dsl.cli", *map(str, args)]
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    elapsed = time.perf_counter() - start
    assert done.returncode in (0, 1), done.stderr[-2000:]
    return elapsed


def check_wall_time(runs: int = 5) -> float:
    """Best wall time of `tnetc check` on the bundled example in a fresh process (no cache)."""
    command = [sys.executable, "-m", "thinknet_dsl.cli", "check", "--no-cache", str(ROOT / "examples/assembly.tnet")]
    best = float("inf")
    for _ in range(runs):
        start = time.perf_counter()
        subprocess.run(command, check=False, capture_output=True)
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[100, 1000])
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    bare = lark.Lark(grammar_text(), parser="lalr", lexer="contextual", maybe_placeholders=True)
    parse_text("domain warm_up", "warm.tnet")
    with tempfile.TemporaryDirectory() as tmp:
        rows = [measure(n, Path(tmp), bare) for n in args.sizes]
    report = {"sizes": rows, "tnetc_check_example_wall_s": check_wall_time()}
    if len(rows) >= 2:
        small, large = rows[0], rows[-1]
        report["time_ratio_largest_over_smallest"] = large["whole_s"] / small["whole_s"]
        report["input_ratio_largest_over_smallest"] = large["megabytes"] / small["megabytes"]
    for row in rows:
        print(
            f"{row['words']:>6} words {row['megabytes']:.2f} MB | lark bare {row['lark_bare_parse_s']:.2f}s"
            f" (gc paused {row['lark_bare_parse_nogc_s']:.2f}s) | parse {row['parse_s']:.2f}s"
            f" resolve {row['resolve_s']:.3f}s check {row['check_s']:.2f}s emit {row['emit_prompt_s']:.2f}s"
            f"\n        whole `tnetc compile -t prompt` {row['whole_s']:.2f}s = {row['whole_over_bare']:.2f}x bare"
            f" ({row['whole_over_bare_nogc']:.2f}x gc-paused bare), {row['mb_per_s']:.2f} MB/s"
            f" | with cache: first {row['whole_cache_first_s']:.2f}s, second {row['whole_cache_second_s']:.2f}s"
            f" | second `tnetc check` {row['check_cached_s']:.2f}s (cache hit in-process"
            f" {row['cache_hit_front_end_s']:.2f}s)"
        )
    if "time_ratio_largest_over_smallest" in report:
        print(
            f"scaling: {report['input_ratio_largest_over_smallest']:.1f}x input -> "
            f"{report['time_ratio_largest_over_smallest']:.1f}x time"
        )
    print(f"tnetc check examples/assembly.tnet: {report['tnetc_check_example_wall_s'] * 1000:.0f} ms wall")
    if args.json:
        args.json.write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
