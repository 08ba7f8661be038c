"""Running an evaluation: every chosen problem, N samples, planned with one LLM spec, then verified
(and simulated, where a simulator is given) and measured.

Runs go concurrently, at most `concurrency` at once; each run's own calls are concurrent as the
runtime makes them. Samples of one problem differ only where the backend does (a model's sampling,
the fault injector's seed); `offline` gives the same run every time.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from thinknet_dsl.evaluation.metrics import RunMetrics, measure
from thinknet_dsl.llm.base import LLM
from thinknet_dsl.model import ir
from thinknet_dsl.runtime.expand import Limits, start_run
from thinknet_dsl.runtime.repair import expand_and_repair
from thinknet_dsl.runtime.tree import Run
from thinknet_dsl.verify.execute import Execution, execute
from thinknet_dsl.verify.plan import Step
from thinknet_dsl.verify.problem import ProblemContext

Simulator = Callable[[ir.KnowledgeBase, str, Sequence[Step], Path | None], bool]
"""Whether a plan's steps reach every goal of the named problem in simulation; with a path, a
picture of the end of the run is written there (if this machine can render)."""


def physics() -> Simulator | None:
    """The MuJoCo simulator of `tnetc simulate`, if the `sim` extra is installed (else None)."""
    try:
        from thinknet_dsl.sim.execute import Runner, simulate
        from thinknet_dsl.sim.render import RenderError, write_final_picture
        from thinknet_dsl.sim.scene import SceneError
    except ImportError:
        return None

    def reaches_goals(kb: ir.KnowledgeBase, problem: str, steps: Sequence[Step], picture: Path | None) -> bool:
        try:
            runner = Runner(kb, kb.problems[problem])
        except SceneError:  # a problem the simulator cannot build a scene of: no plan of it succeeds there
            return False
        ok = simulate(kb, kb.problems[problem], steps, runner).ok
        if picture is not None:
            with contextlib.suppress(RenderError):  # no rendering here: the report goes without the picture
                write_final_picture(runner, picture)
        return ok

    return reaches_goals


LLMFactory = Callable[[ProblemContext, int], LLM]
"""The backend for a problem (its context) and a sample number (the caller closes what it made)."""


@dataclass(frozen=True)
class Trial:
    """One measured run, with the run itself (for reports)."""

    metrics: RunMetrics
    run: Run


def _reached(context: ProblemContext, steps: Sequence[Step], execution: Execution) -> int:
    """How many goal atoms hold after the executable prefix: the execution's own count, unless it
    stopped early (then it judged no goal, and the prefix is run again)."""
    if execution.stopped is not None:
        execution = execute(context, steps[: execution.executed])
    return len(context.problem.goal) - len(execution.unmet)


async def trial(
    context: ProblemContext,
    sample: int,
    llm: LLM,
    *,
    limits: Limits,
    repair_rounds: int = 0,
    simulate: Simulator | None = None,
    picture: Path | None = None,
) -> Trial:
    """Plan the context's problem once with `llm`, verify (repairing up to `repair_rounds` rounds), simulate
    (with a picture of the end at `picture`), measure."""
    began = time.perf_counter()
    kb, problem, declared = context.kb, context.problem.name, context.problem
    run = start_run(context, llm.name)
    source = f"{problem}#{sample}"
    report = await expand_and_repair(context, run, llm, rounds=repair_rounds, source=source, limits=limits)
    wall = time.perf_counter() - began
    steps = tuple(Step(s["action"], s["parameters"]) for s in run.leaves())
    executed = report.execution.executed if report is not None else 0
    simulated = None
    if simulate is not None and report is not None and report.valid:
        simulated = await asyncio.to_thread(simulate, kb, problem, steps, picture)
    metrics = measure(
        run,
        sample=sample,
        goals=len(declared.goal),
        goals_reached=_reached(context, steps, report.execution) if report is not None else 0,
        plan_steps=len(steps),
        executable_steps=executed,
        symbolic_ok=report is not None and report.valid,
        simulated_ok=simulated,
        wall_s=wall,
    )
    return Trial(metrics, run)


async def evaluate(
    kb: ir.KnowledgeBase,
    problems: Sequence[str],
    llm_for: LLMFactory,
    samples: int,
    *,
    concurrency: int = 4,
    limits: Limits | None = None,
    repair_rounds: int = 0,
    simulate: Simulator | None = None,
    pictures: Path | None = None,
) -> list[Trial]:
    """Every problem `samples` times, at most `concurrency` runs at once, in (problem, sample) order;
    with `pictures`, the end of each simulated run is drawn to `pictures/PROBLEM-SAMPLE.png`."""
    gate = asyncio.Semaphore(concurrency)
    contexts = {problem: ProblemContext.named(kb, problem) for problem in problems}  # one per problem, for every sample

    async def one(problem: str, sample: int) -> Trial:
        async with gate:
            llm = llm_for(contexts[problem], sample)
            picture = pictures / f"{problem}-{sample}.png" if pictures is not None else None
            options = {"repair_rounds": repair_rounds, "simulate": simulate, "picture": picture}
            return await trial(contexts[problem], sample, llm, limits=limits or Limits(), **options)

    return list(await asyncio.gather(*(one(p, s) for p in problems for s in range(samples))))
