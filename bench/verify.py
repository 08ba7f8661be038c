"""Verify speed: a 1,000-step plan, checked flat (STRIPS, and unified-planning) and explained by the hierarchy.

Run: `python bench/verify.py [--steps 1000] [--json out.json]`. Two knowledge bases:
- `chain`: a synthetic one whose recursive task repeats a 4-step pattern
  (`Repeat(p) = Mount(_, p) Repeat(p)?`, `Mount(i, p) = Locate(i) Grab(i) Put(i, p) Check(i, p)`),
  with a problem of `steps / 4` items and their goals, and its valid plan;
- `assembly`: the bundled `examples/assembly.tnet`, problem `desk_lamp` with `steps / 4` extra parts
  mounted onto the cap, whose `PlanAssembly` can split a run of mounts in every way (the parser's
  worst case: ambiguous recursion).
For each it reports the time of the flat check (`execute`), of unified-planning's validator
(`cross_check`, building the problem included, importing unified-planning not), of the
decomposition (`parse_sequence`) with its chart size and moves, and of the whole `tnetc verify`
in a fresh process.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from thinknet_dsl.compiler import compile_file
from thinknet_dsl.model import ir
from thinknet_dsl.verify.crosscheck import cross_check
from thinknet_dsl.verify.decompose import parse_sequence
from thinknet_dsl.verify.execute import execute
from thinknet_dsl.verify.plan import Step
from thinknet_dsl.verify.problem import ProblemContext

ROOT = Path(__file__).parent.parent


def chain_kb(items: int) -> str:
    """A knowledge base whose plan for its problem `line` is `items` mounts of 4 steps."""
    goals = ",\n    ".join(f"checked(item[{i}])" for i in range(1, items + 1))
    return f"""\
domain chain "Mount items one after the other: a recursive task over a 4-step pattern."

type item
type place
predicate hand_empty
predicate located(i: item)
predicate holding(i: item)
predicate placed(i: item)
predicate at(i: item, p: place)
predicate checked(i: item)

action Locate(i: item) {{ requires hand_empty effect located(i) }}
action Grab(i: item) {{ requires located(i), hand_empty effect holding(i), not hand_empty }}
action Put(i: item, p: place) {{ requires holding(i) effect at(i, p), placed(i), not holding(i) }}
action Check(i: item, p: place) {{ requires placed(i), at(i, p) effect checked(i), hand_empty, not placed(i) }}

task Repeat(p: place) {{
  subtasks Mount, Repeat
  sequence Mount(_, p) Repeat(p)?
  until "every item is mounted"
}}

task Mount(i: item, p: place) {{
  subtasks Locate, Grab, Put, Check
  sequence Locate(i) Grab(i) Put(i, p) Check(i, p)
}}

manager Repeat

problem line {{
  objects {{
    item: item[{items}]
    shelf: place
  }}
  init {{ hand_empty }}
  goal {{
    {goals}
  }}
  task Repeat(p = shelf)
}}
"""


def mounts(parts: list[str], onto: str, names: tuple[str, str, str, str], keys: tuple[str, str]) -> list[Step]:
    locate, grab, put, check = names
    part, place = keys
    return [
        step
        for name in parts
        for step in (
            Step(locate, {part: name}),
            Step(grab, {part: name}),
            Step(put, {part: name, place: onto}),
            Step(check, {part: name, place: onto}),
        )
    ]


def chain_case(steps: int, workdir: Path) -> tuple[Path, str, ir.KnowledgeBase, ir.Problem, list[Step]]:
    path = workdir / "chain.tnet"
    path.write_text(chain_kb(steps // 4), encoding="utf-8")
    kb = compile_file(path).kb
    items = [ir.counted_name("item", i) for i in range(1, steps // 4 + 1)]
    plan = mounts(items, "shelf", ("Locate", "Grab", "Put", "Check"), ("i", "p"))
    return path, "line", kb, kb.problems["line"], plan


def assembly_case(steps: int, workdir: Path) -> tuple[Path, str, ir.KnowledgeBase, ir.Problem, list[Step]]:
    """The desk lamp with extra parts mounted onto the cap, around the lamp's own 21 steps."""
    extra = max(1, round((steps - 21) / 4))
    source = (ROOT / "examples" / "assembly.tnet").read_text(encoding="utf-8")
    marker = "    weight: part "
    source = source.replace(marker, f'    bit: part[{extra}] "a small extra part"\n{marker}', 1)
    path = workdir / "assembly.tnet"
    path.write_text(source, encoding="utf-8")
    kb = compile_file(path).kb
    keys, names = ("part", "onto"), ("IdentifyPart", "PickPart", "PlacePart", "CheckPartAssembly")
    plan = [Step("LocateParts", {}), Step("PickParts", {}), Step("ClassifyParts", {})]
    for part, onto in (("wire", "shade"), ("wire", "bulb"), ("wire", "cap"), ("weight", "cap")):
        plan += mounts([part], onto, names, keys)
    plan += mounts([ir.counted_name("bit", i) for i in range(1, extra + 1)], "cap", names, keys)
    plan += [Step("FinalCheck", {}), Step("ReportCompletion", {})]
    return path, "desk_lamp", kb, kb.problems["desk_lamp"], plan


def timed(function, *args, **kwargs):
    start = time.perf_counter()
    result = function(*args, **kwargs)
    return time.perf_counter() - start, result


def measure(case, steps: int, workdir: Path) -> dict[str, object]:
    path, name, kb, problem, plan = case(steps, workdir)
    # each measured with a context of its own, so that each time includes the indexes it builds
    flat_s, execution = timed(lambda: execute(ProblemContext(kb, problem), plan))
    assert execution.valid, [f.diagnostic.message for f in execution.findings]
    up_s, cross = timed(lambda: cross_check(ProblemContext(kb, problem), execution))
    parse_s, found = timed(lambda: parse_sequence(ProblemContext(kb, problem), problem.start.name, plan))
    assert found.tree is not None
    plan_path = workdir / f"{path.stem}.plan.json"
    plan_path.write_text(json.dumps({"subtask_sequence": [s.as_json() for s in plan]}), encoding="utf-8")
    command = [sys.executable, "-m", "thinknet_dsl.cli", "verify", "--no-cache", str(path), "--problem", name]
    cli_s, done = timed(subprocess.run, [*command, str(plan_path)], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
    return {
        "case": path.stem,
        "steps": len(plan),
        "flat_check_s": flat_s,
        "unified_planning_s": up_s,
        "unified_planning_valid": cross.valid,
        "decomposition_s": parse_s,
        "chart_items": found.items,
        "parser_moves": found.work,
        "tnetc_verify_s": cli_s,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, nargs="+", default=[1000])
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    import_s, _ = timed(__import__, "unified_planning.engines.plan_validator")
    print(f"importing unified-planning: {import_s:.2f}s (once per process, not in the figures below)")
    rows = []
    with tempfile.TemporaryDirectory(prefix="tnetc-bench-verify-") as scratch:
        for steps in args.steps:
            for case in (chain_case, assembly_case):
                rows.append(measure(case, steps, Path(scratch)))
    print(f"{'case':10} {'steps':>6} {'flat':>9} {'up':>9} {'decomp':>9} {'items':>8} {'moves':>9} {'cli':>8}")
    for r in rows:
        times = [f"{r[key] * 1e3:>7.1f}ms" for key in ("flat_check_s", "unified_planning_s", "decomposition_s")]
        counts = f"{r['chart_items']:>8} {r['parser_moves']:>9}"
        print(f"{r['case']:10} {r['steps']:>6} {' '.join(times)} {counts} {r['tnetc_verify_s']:>7.2f}s")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
