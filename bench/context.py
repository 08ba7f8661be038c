"""How often a problem's object index (`verify.objects.Objects`) is built by one command.

Run: `python bench/context.py`. It runs, in this process, `tnetc plan examples/assembly.tnet
--problem desk_lamp --llm offline` (with and without `--repair-plan 2`) and `tnetc verify` of the
run file it wrote, counting the `Objects` made and the calls of `Problem.instances()` (the list of
a problem's objects every index starts from). One problem context per run makes one index.
"""

from __future__ import annotations

import tempfile
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

from click.testing import CliRunner

from thinknet_dsl.cli import main
from thinknet_dsl.model import ir
from thinknet_dsl.verify import objects

ROOT = Path(__file__).parent.parent
ASSEMBLY = str(ROOT / "examples" / "assembly.tnet")
COUNTS: Counter[str] = Counter()


def _counted(key: str, function: Callable[..., Any]) -> Callable[..., Any]:
    def call(*args: Any, **kwargs: Any) -> Any:
        COUNTS[key] += 1
        return function(*args, **kwargs)

    return call


def measure(*args: str) -> dict[str, int]:
    COUNTS.clear()
    result = CliRunner().invoke(main, list(args))
    if result.exit_code != 0:
        raise SystemExit(f"tnetc {' '.join(args)} failed:\n{result.output}")
    return dict(COUNTS)


def report() -> None:
    objects.Objects.__init__ = _counted("Objects", objects.Objects.__init__)  # type: ignore[method-assign]
    ir.Problem.instances = _counted("instances", ir.Problem.instances)  # type: ignore[method-assign]
    with tempfile.TemporaryDirectory(prefix="tnetc-bench-context-") as scratch:
        run = str(Path(scratch) / "run.json")
        plan = ["plan", ASSEMBLY, "--problem", "desk_lamp", "--llm", "offline", "--no-cache", "-o", run]
        rows = [
            ("tnetc plan (offline)", measure(*plan)),
            ("tnetc plan (offline, --repair-plan 2)", measure(*plan, "--repair-plan", "2")),
            ("tnetc verify (the run file)", measure("verify", ASSEMBLY, run, "--problem", "desk_lamp", "--no-cache")),
        ]
    for name, counts in rows:
        built, listed = counts.get("Objects", 0), counts.get("instances", 0)
        print(f"{name:<40} Objects built: {built}   Problem.instances(): {listed}")


if __name__ == "__main__":
    report()
