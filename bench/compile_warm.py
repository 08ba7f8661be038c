"""A warm `tnetc compile --target prompt`: an unchanged knowledge base compiled again.

Run: `python bench/compile_warm.py [--words 10000] [--runs 7] [--against DIR] [--json out.json]`.
It writes the synthetic knowledge base of `--words` task words (`bench/synthetic.py`, in files of
1,000 words that the root file imports), compiles it once to fill a temporary cache and output
folder, then times, each in a fresh process of this checkout (`python -m thinknet_dsl.cli`):
- warm: the same command again, `--runs` times (nothing changed: nothing needs rendering),
- one word changed: the doc of one action edited, so that the files are parsed again and the
  prompts of the tasks that list that action change (two at 10,000 words),
- the same with `--no-cache` (every prompt rendered and written, as every compile did before).
Reported: wall and CPU time (user + system) of each, and how many files each wrote (from the
command's last line). `--against DIR` measures the tnetc of another checkout (an older commit,
say) the same way afterwards. Target (issue 12): warm median < 1 s at 10,000 words.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from synthetic import write_synthetic

ROOT = Path(__file__).parent.parent
#: The action whose doc the "one word changed" run edits, and where it is written.
CHANGED = "/// Action number 5: move one item and mark it handled."


def tnetc(checkout: Path, *args: object) -> dict[str, float]:
    """Wall and CPU time of one `tnetc` command of `checkout` in a fresh process, and the files it wrote."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(checkout), os.environ.get("PYTHONPATH")]))}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "thinknet_dsl.cli", *map(str, args)],
        capture_output=True,
        text=True,
        check=False,
        env=env,
    )
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    assert done.returncode == 0, done.stderr[-2000:]
    wrote = re.search(r"Wrote (\d+) file", done.stderr)
    assert wrote, done.stderr
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu, "written": int(wrote[1])}


def measure(checkout: Path, words: int, runs: int) -> dict[str, object]:
    """The four cases for the tnetc of `checkout`, on a knowledge base of `words` task words."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        (folder / "kb").mkdir()
        root = write_synthetic(words, folder / "kb")
        compile_prompts = ["compile", "--cache-dir", folder / "cache", "-t", "prompt", "-o", folder / "out", root]
        report: dict[str, object] = {"checkout": str(checkout), "first": tnetc(checkout, *compile_prompts)}
        warm = [tnetc(checkout, *compile_prompts) for _ in range(runs)]
        report["warm"] = {
            "median_s": statistics.median(run["wall_s"] for run in warm),
            "min_s": min(run["wall_s"] for run in warm),
            "cpu_median_s": statistics.median(run["cpu_s"] for run in warm),
            "written": max(run["written"] for run in warm),
        }
        part = folder / "kb" / "part_0.tnet"
        part.write_text(part.read_text(encoding="utf-8").replace(CHANGED, "/// Action number 5: changed."))
        report["one_word_changed"] = tnetc(checkout, *compile_prompts)
        report["no_cache"] = tnetc(checkout, *compile_prompts[:1], "--no-cache", *compile_prompts[3:])
    return report


def show(report: dict, words: int, runs: int) -> None:
    first, changed, uncached, row = report["first"], report["one_word_changed"], report["no_cache"], report["warm"]
    print(f"{words} task words, `tnetc compile -t prompt` of {report['checkout']} in a fresh process:")
    print(f"  first (cache empty):  {first['wall_s']:.2f} s wall, {first['cpu_s']:.2f} s CPU, {first['written']} files")
    print(
        f"  warm (unchanged):     median {row['median_s']:.2f} s, min {row['min_s']:.2f} s wall,"
        f" {row['cpu_median_s']:.2f} s CPU over {runs} runs, {row['written']} files written"
    )
    print(
        f"  one word changed:     {changed['wall_s']:.2f} s wall, {changed['cpu_s']:.2f} s CPU,"
        f" {changed['written']} files written"
    )
    print(
        f"  --no-cache:           {uncached['wall_s']:.2f} s wall, {uncached['cpu_s']:.2f} s CPU,"
        f" {uncached['written']} files written"
    )
    print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--words", type=int, default=10_000)
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--against", type=Path, default=None, help="another checkout to measure after this one")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    os.environ.pop("PYTHONDONTWRITEBYTECODE", None)  # an installed tnetc has its modules compiled
    reports = []
    for checkout in filter(None, [ROOT, args.against]):
        reports.append(measure(checkout.resolve(), args.words, args.runs))
        show(reports[-1], args.words, args.runs)
    if args.json:
        args.json.write_text(json.dumps({"words": args.words, "runs": args.runs, "reports": reports}, indent=2) + "\n")


if __name__ == "__main__":
    main()
