"""The metric arithmetic on hand-built runs: format, parameter and plan success, before and after repair."""

from __future__ import annotations

import pytest

from thinknet_dsl.evaluation.metrics import RunMetrics, measure, rates
from thinknet_dsl.llm.base import Reply, Usage
from thinknet_dsl.runtime.tree import Exchange, Run, TaskNode


def exchange(ident: int, node: str, attempt: int, accepted: bool, steps: int, steps_ok: int) -> Exchange:
    reply = Reply(text="{}", model="m", usage=Usage(prompt_tokens=100, completion_tokens=10))
    return Exchange(
        id=ident, node=node, attempt=attempt, key="k", messages=[], reply=reply,
        accepted=accepted, steps=steps, steps_ok=steps_ok,
    )  # fmt: skip


def hand_built(repaired: bool) -> Run:
    """LOAD (3 subtasks, all fine) > Plan (first reply: 4 subtasks, 1 with a bad object; then 4 fine)."""
    plan = TaskNode(
        task="Plan",
        status="expanded",
        exchanges=[1, 2] if repaired else [1],
        format_ok=True,
        parameters_ok=False,
        children=[TaskNode(task="Pick", status="leaf") for _ in range(4)],
    )
    root = TaskNode(
        task="LOAD",
        status="expanded",
        exchanges=[0],
        format_ok=True,
        parameters_ok=True,
        children=[TaskNode(task="Locate", status="leaf"), plan, TaskNode(task="Report", status="leaf")],
    )
    exchanges = [exchange(0, "LOAD", 1, True, 3, 3), exchange(1, "LOAD/2:Plan", 1, False, 4, 3)]
    if repaired:
        exchanges.append(exchange(2, "LOAD/2:Plan", 2, True, 4, 4))
    else:
        plan.status, plan.children = "failed", []
    return Run(kb_hash="h", problem="p", llm="m", tree=[root], exchanges=exchanges)


def metrics(run: Run, sample: int = 0, **overrides) -> RunMetrics:
    facts = dict(goals=4, goals_reached=4, plan_steps=6, executable_steps=6, symbolic_ok=True, simulated_ok=True)
    return measure(run, sample=sample, wall_s=1.5, **{**facts, **overrides})


def test_a_run_repaired_to_completion() -> None:
    m = metrics(hand_built(repaired=True))
    assert (m.complete, m.format_ok_before, m.format_ok_after) == (True, True, True)
    assert (m.subtasks_before, m.subtasks_ok_before) == (3 + 4, 3 + 3)
    assert (m.subtasks_after, m.subtasks_ok_after) == (3 + 4, 3 + 4)
    assert (m.nodes, m.nodes_repaired, m.calls, m.tokens) == (2, 1, 3, 330)
    assert m.plan_ok


def test_a_failed_node_fails_the_format_after_repair_and_counts_no_accepted_subtasks() -> None:
    m = metrics(hand_built(repaired=False), symbolic_ok=False, simulated_ok=None)
    assert (m.complete, m.format_ok_before, m.format_ok_after) == (False, False, False)
    assert (m.subtasks_after, m.subtasks_ok_after) == (3, 3)
    assert m.nodes_repaired == 0 and m.plan_ok is False


def test_rates_are_shares_of_runs_and_of_subtasks() -> None:
    good = metrics(hand_built(repaired=True))
    unsimulated = metrics(hand_built(repaired=True), sample=1, simulated_ok=None, goals_reached=2)
    failed = metrics(
        hand_built(repaired=False), sample=2, symbolic_ok=False, simulated_ok=False, executable_steps=3, goals_reached=1
    )
    found = rates([good, unsimulated, failed])
    assert found["runs"] == 3
    assert found["format_success_rate"] == {
        "before_repair": pytest.approx(2 / 3, abs=1e-4),
        "after_repair": pytest.approx(2 / 3, abs=1e-4),
    }
    # subtasks: before 6 + 6 + 6 of 7 + 7 + 7; after 7 + 7 + 3 of 7 + 7 + 3
    assert found["parameter_success_rate"] == {"before_repair": pytest.approx(18 / 21, abs=1e-4), "after_repair": 1.0}
    # a valid plan not simulated is not judged; the simulation rate is over simulated runs only
    assert found["plan_success_rate"] == 0.5
    assert found["symbolic_success_rate"] == pytest.approx(2 / 3, abs=1e-4)
    assert found["simulation_success_rate"] == 0.5
    assert found["executability"] == pytest.approx((1 + 1 + 0.5) / 3, abs=1e-4)
    assert found["goal_recall"] == pytest.approx((1 + 0.5 + 0.25) / 3, abs=1e-4)
    assert (found["nodes_repaired"], found["calls"], found["wall_s"]) == (2, pytest.approx(8 / 3, abs=1e-4), 1.5)


def test_no_runs_measure_nothing() -> None:
    found = rates([])
    assert found["plan_success_rate"] is None and found["parameter_success_rate"]["before_repair"] is None
