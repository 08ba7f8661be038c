"""Deep decompositions: a bare 20,000-step plan of a right-recursive task, and a run file whose tree
is 20,000 levels deep, verified by `tnetc verify` in seconds and bounded memory; the walkers and
writers they go through stay linear."""

from __future__ import annotations

import json
import random
import resource
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import MEASURED

from thinknet_dsl.base.jsontext import PRETTY_DEPTH, dumps
from thinknet_dsl.compiler import compile_file
from thinknet_dsl.verify.decompose import node_paths, parse_sequence
from thinknet_dsl.verify.plan import Node, Step, walk
from thinknet_dsl.verify.problem import ProblemContext
from thinknet_dsl.verify.trail import KEEP

MEMORY = 1_500_000_000  # bytes of address space `tnetc verify` may take
STEPS = 20_000

CHAIN = """\
type thing
predicate seen(t: thing)
action A(t: thing) { requires seen(t) effect seen(t) }
task Chain(t: thing) {
  subtasks A, Chain
  sequence A(t) Chain(t)?
  until "the last step is done"
}
manager Chain
problem long { objects { a: thing } init { seen(a) } goal { seen(a) } task Chain(t = a) }
"""

STEP = {"action": "A", "parameters": {"t": "a"}}


@pytest.fixture(scope="module")
def kb_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("chain") / "chain.tnet"
    path.write_text(CHAIN, encoding="utf-8")
    return path


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY, MEMORY))


def verify(kb_file: Path, plan: Path, *options: str) -> tuple[int, str, str, float, int]:
    """`tnetc verify` under RLIMIT_AS: exit code, stdout, stderr, seconds and peak memory (bytes)."""
    started = time.monotonic()
    command = ["-m", "thinknet_dsl.cli", "verify", str(kb_file), str(plan), "--problem", "long", "--no-cache"]
    done = subprocess.run(
        [sys.executable, "-c", MEASURED, sys.executable, *command, *options],
        capture_output=True,
        text=True,
        timeout=300,
        preexec_fn=_limit_memory,
    )
    err, _, peak = done.stderr.rstrip("\n").rpartition("\n")
    return done.returncode, done.stdout, err, time.monotonic() - started, int(peak) * 1024


def test_a_bare_sequence_of_20000_steps_of_a_right_recursive_task(kb_file: Path, tmp_path: Path) -> None:
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps({"subtask_sequence": [STEP] * STEPS}), encoding="utf-8")
    code, out, err, seconds, peak = verify(kb_file, plan, "--json")
    assert code == 0, err
    head = json.loads(out[: out.index(',\n  "validators"')] + "}")  # the report is too deep for `json.loads`
    assert head["valid"] and head["steps"] == head["executed"] == STEPS
    decomposition = out[out.index('"decomposition": {') :]
    assert '"found": true' in decomposition and decomposition.count('"task": "Chain"') == STEPS
    assert decomposition.count('"action": "A"') == STEPS  # each `Chain` an `A` and (but the last) a `Chain`
    assert seconds < 120 and peak < 600_000_000


def _deep_run_file(path: Path, levels: int) -> Path:
    leaf = json.dumps(STEP)
    chain = '{"task": "Chain", "parameters": {"t": "a"}, "children": [' + leaf
    path.write_text('{"tree": ' + (chain + ", ") * (levels - 1) + chain + "]}" * levels + "}", encoding="utf-8")
    return path


def test_a_run_file_whose_tree_is_9000_levels_deep(kb_file: Path, tmp_path: Path) -> None:
    """As deep as a plan file may nest (`MAX_PLAN_DEPTH` JSON levels, two per tree level)."""
    levels = 9_000
    code, out, err, seconds, peak = verify(kb_file, _deep_run_file(tmp_path / "run.json", levels))
    assert code == 0, err
    assert f"is valid for problem `long`: all {levels} steps run" in out and "the tree fits the knowledge base" in out
    assert seconds < 120 and peak < 1_000_000_000


def test_a_run_file_whose_tree_is_20000_levels_deep_is_refused_at_the_bound(kb_file: Path, tmp_path: Path) -> None:
    code, out, err, seconds, peak = verify(kb_file, _deep_run_file(tmp_path / "run.json", STEPS))
    assert code == 2 and "Traceback" not in err
    assert "nested deeper than 20000 levels" in err + out
    assert seconds < 60 and peak < 1_000_000_000


def _chain(kb_file: Path, steps: int) -> tuple[Node, int, int]:
    kb = compile_file(kb_file).kb
    found = parse_sequence(ProblemContext(kb, kb.problems["long"]), "Chain", [Step("A", {"t": "a"})] * steps)
    assert found.tree is not None
    return found.tree, found.work, found.items


def test_right_recursion_parses_in_linear_work(kb_file: Path) -> None:
    (_, small_work, small_items), (large, large_work, large_items) = _chain(kb_file, 500), _chain(kb_file, 5000)
    assert large_work <= 10.5 * small_work and large_items <= 10.5 * small_items
    assert sum(1 for _ in walk([large])) == 2 * 5000  # 5,000 `Chain` nodes and 5,000 `A` leaves


def test_paths_of_a_deep_tree_stay_whole_to_twice_keep_levels_then_short_and_unique(kb_file: Path) -> None:
    tree, _, _ = _chain(kb_file, 3000)
    paths = [path for node, path, _ in node_paths([tree], False) if node.task == "Chain"]
    assert paths[1] == "Chain/2:Chain" and paths[2 * KEEP - 1] == "Chain" + "/2:Chain" * (2 * KEEP - 1)
    deep = paths[2 * KEEP]
    assert deep.startswith("Chain" + "/2:Chain" * (KEEP - 1) + "…1 levels, ")
    assert deep.endswith("…" + "/2:Chain" * KEEP)
    assert len(set(paths)) == len(paths) == 3000
    assert max(map(len, paths)) < 2 * KEEP * len("/2:Chain") + 40  # not 3,000 segments


def test_json_text_is_json_dumps_and_linear_when_deep() -> None:
    rng = random.Random(11)

    def value(depth: int) -> object:
        roll = rng.random()
        if depth > 4 or roll < 0.3:
            return rng.choice([0, -1.5, 10**30, 'é"\\\n', "", None, True, [], {}])
        if roll < 0.65:
            return [value(depth + 1) for _ in range(rng.randint(0, 3))]
        return {f"k{i}": value(depth + 1) for i in range(rng.randint(0, 3))}

    for _ in range(500):
        shallow = value(0)
        assert dumps(shallow) == json.dumps(shallow, indent=2, ensure_ascii=False)
    deep: list = []
    innermost = deep
    for _ in range(STEPS):
        innermost.append([])
        innermost = innermost[0]
    text = dumps({"tree": deep})
    assert len(text) < 3 * (STEPS + PRETTY_DEPTH**2)  # the levels past PRETTY_DEPTH are inline
    assert text.count("[") == STEPS + 1 and text.startswith('{\n  "tree": [\n    [\n      [')
