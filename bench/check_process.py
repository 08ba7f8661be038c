"""`tnetc check` as a user feels it: the whole process, start-up and imports included.

Run: `python bench/check_process.py [--runs 21] [--file examples/assembly.tnet] [--against DIR]
[--json out.json]`. Each run is a fresh `python -m thinknet_dsl.cli check FILE` of this checkout
(under the interpreter this script runs under, so no shell shim's start-up counts). Two cases,
interleaved run by run so that a busy machine weighs on both alike:
- warm: the normal run, the cache (a temporary `--cache-dir`, filled once first) answering,
- cold: `--no-cache`, so every run parses, resolves and checks.
A bare `python -c pass` is timed the same way, to tell the interpreter's own start-up from tnetc's;
`--against DIR` times the tnetc of another checkout (an older commit, say) in the same rounds.
The children may write bytecode (`PYTHONDONTWRITEBYTECODE` is dropped), as an installed tnetc has
its modules compiled. Reported per case: median and minimum wall time, and the median CPU time
(user + system) of the child. Target (issue 12): warm median < 250 ms for `examples/assembly.tnet`.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).parent.parent


def run(command: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Wall and CPU time (user + system) of one fresh process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, check=False, env=env)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    assert done.returncode in (0, 1), done.stderr.decode()[-2000:]
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def summary(times: list[tuple[float, float]]) -> dict[str, float]:
    walls = [wall for wall, _ in times]
    return {
        "median_ms": statistics.median(walls) * 1000,
        "min_ms": min(walls) * 1000,
        "cpu_median_ms": statistics.median(cpu for _, cpu in times) * 1000,
    }


def cases(checkout: Path, file: Path, cache: str, label: str = "") -> dict[str, tuple[list[str], dict[str, str]]]:
    """The commands timed for the tnetc of `checkout`, each with its environment."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(checkout), os.environ.get("PYTHONPATH")]))}
    tnetc = [sys.executable, "-m", "thinknet_dsl.cli", "check"]
    return {
        f"warm{label}": ([*tnetc, "--cache-dir", cache, str(file)], env),
        f"cold{label}": ([*tnetc, "--no-cache", str(file)], env),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=21)
    parser.add_argument("--file", type=Path, default=ROOT / "examples" / "assembly.tnet")
    parser.add_argument("--against", type=Path, default=None, help="another checkout to time in the same rounds")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as other_cache:
        commands = cases(ROOT, args.file.resolve(), cache)
        if args.against:
            commands |= cases(args.against.resolve(), args.file.resolve(), other_cache, f" ({args.against})")
        commands["python -c pass"] = ([sys.executable, "-c", "pass"], dict(os.environ))
        for name, command in commands.items():
            if name.startswith("warm"):
                run(*command)  # fills the cache
        times: dict[str, list[tuple[float, float]]] = {name: [] for name in commands}
        for _ in range(args.runs):
            for name, command in commands.items():
                times[name].append(run(*command))
    report = {name: summary(found) for name, found in times.items()}
    for name, row in report.items():
        print(
            f"{name:>15}: median {row['median_ms']:.0f} ms, min {row['min_ms']:.0f} ms"
            f" (CPU median {row['cpu_median_ms']:.0f} ms) over {args.runs} runs"
        )
    print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if args.json:
        args.json.write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
