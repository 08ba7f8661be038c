"""What the tests of one language construct through every stage share: the CLI in-process, a
marker's position, a plan from steps, and the PDDL and HDDL export of a knowledge base."""

from __future__ import annotations

import importlib.resources
import subprocess
import sys
from pathlib import Path

from click.testing import CliRunner

from thinknet_dsl.cli import main
from thinknet_dsl.verify.plan import PlanFile, Step


def invoke(*args: str) -> tuple[int, str]:
    """`tnetc ARGS --no-cache` in this process: its exit code and output."""
    result = CliRunner().invoke(main, [*args, "--no-cache"])
    return result.exit_code, result.output


def where(text: str, marker: str) -> tuple[int, int]:
    """The 1-based line and column where `marker` first starts in `text`."""
    at = text.index(marker)
    return text.count("\n", 0, at) + 1, at - text.rfind("\n", 0, at)


def plan(*steps: tuple[str, dict[str, str]]) -> PlanFile:
    """A plan file of these (action, parameters) steps."""
    return PlanFile("plan.json", tuple(Step(action, parameters) for action, parameters in steps))


def export(source: Path, out: Path, *problem: str) -> Path:
    """`tnetc compile SOURCE -t pddl -t hddl [--problem P] -o OUT`, which must succeed with no warning."""
    options = ("--problem", *problem) if problem else ()
    code, output = invoke("compile", str(source), "-t", "pddl", "-t", "hddl", *options, "-o", str(out))
    assert code == 0 and "warning" not in output, output
    return out


def fast_downward(folder: Path, domain: str, problem: str) -> list[str]:
    """The steps Fast Downward's own driver (up-fast-downward's copy) plans for the exported
    `DOMAIN.domain.pddl` and `PROBLEM.problem.pddl` in `folder`, optimally (A* blind)."""
    driver = importlib.resources.files("up_fast_downward").joinpath("downward/fast-downward.py")
    sas = folder / "sas_plan"
    files = [f"{domain}.domain.pddl", f"{problem}.problem.pddl"]
    done = subprocess.run(
        [sys.executable, str(driver), "--plan-file", str(sas), *files, "--search", "astar(blind())"],
        cwd=folder,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stdout[-2000:]
    return [line for line in sas.read_text().splitlines() if not line.startswith(";")]
