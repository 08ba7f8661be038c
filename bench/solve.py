"""Solve speed: reference plans for every example problem, flat (Fast Downward) and HTN (Aries).

Run: `python bench/solve.py [--timeout 60] [--mounts 4 8 16 24 25] [--json out.json]`. Reports
- for each problem of `examples/*.tnet`: the time of `solve` in this process (building the
  problem, the engine, mapping the plan back) with Fast Downward on the flat problem and with
  Aries on the hierarchical one, and the plan's length, or why there is none;
- the same for `mount_N` problems (assembly's domain, N parts mounted onto one base), to show
  how Aries's time grows with the depth the decomposition needs: `PlanAssembly` mounts at most 6
  parts itself and splits into at most 4, so up to 24 parts need depth 4 and 25 need depth 5;
- once, the wall time of `tnetc solve examples/assembly.tnet --problem desk_lamp --hierarchical`
  in a fresh process (start-up and imports included).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from thinknet_dsl.backends.planning.solve import PlanningError, solve
from thinknet_dsl.compiler import compile_file
from thinknet_dsl.model import ir

ROOT = Path(__file__).parent.parent
EXAMPLES = sorted((ROOT / "examples").glob("*.tnet"))


def mount_kb(counts: list[int]) -> str:
    """Problems `mount_N` over the assembly example: N parts, each to be attached to one base."""
    problems = []
    for count in counts:
        goals = ", ".join(f"attached(piece[{i}], base)" for i in range(1, count + 1))
        problems.append(
            f'problem mount_{count} {{\n  describe "Mount {count} pieces onto the base."\n'
            f'  objects {{ base: part "the base"  piece: part[{count}] "a piece" }}\n'
            f"  init {{ hand_empty, camera_ready }}\n  goal {{ {goals}, reported }}\n"
            f'  task LOAD(object = "a base with {count} pieces", info = "one piece after the other")\n}}\n'
        )
    return f'import "{(ROOT / "examples" / "assembly.tnet").as_posix()}"\n\n' + "\n".join(problems)


def attempt(kb: ir.KnowledgeBase, problem: str, hierarchical: bool, timeout: float) -> dict:
    start = time.perf_counter()
    try:
        plan, _ = solve(kb, problem, hierarchical=hierarchical, timeout=timeout)
        outcome = {"steps": len(plan["subtask_sequence"])}
    except PlanningError as error:
        outcome = {"failed": str(error).splitlines()[0]}
    return {"seconds": round(time.perf_counter() - start, 3), **outcome}


def measure(kb: ir.KnowledgeBase, problem: str, timeout: float) -> dict:
    return {
        "problem": problem,
        "flat": attempt(kb, problem, False, timeout),
        "htn": attempt(kb, problem, True, timeout),
    }


def fresh_process() -> float:
    command = ["solve", str(ROOT / "examples" / "assembly.tnet"), "--problem", "desk_lamp", "--hierarchical"]
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "thinknet_dsl.cli", *command, "--no-cache"], capture_output=True, check=True)
    return round(time.perf_counter() - start, 3)


def show(row: dict) -> str:
    def cell(result: dict) -> str:
        what = f"{result['steps']} steps" if "steps" in result else result["failed"][:60]
        return f"{result['seconds']:>8.2f} s  {what:<62}"

    return f"{row['problem']:<16}{cell(row['flat'])}{cell(row['htn'])}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timeout", type=float, default=60.0, help="seconds per planner run")
    parser.add_argument("--mounts", type=int, nargs="*", default=[4, 8, 16, 24, 25])
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = parser.parse_args()
    rows = []
    print(f"{'problem':<16}{'   Fast Downward (flat)':<74}   Aries (HTN)")
    for path in EXAMPLES:
        kb = compile_file(path).kb
        for problem in kb.problems:
            rows.append(measure(kb, problem, args.timeout))
            print(show(rows[-1]), flush=True)
    with tempfile.TemporaryDirectory() as scratch:
        mounts = Path(scratch) / "mounts.tnet"
        mounts.write_text(mount_kb(args.mounts), encoding="utf-8")
        kb = compile_file(mounts).kb
        for count in args.mounts:
            rows.append(measure(kb, f"mount_{count}", args.timeout))
            print(show(rows[-1]), flush=True)
    wall = fresh_process()
    print(f"tnetc solve desk_lamp --hierarchical, fresh process: {wall:.2f} s")
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "fresh_process_s": wall}, indent=2) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
