"""The dinner table in the simulator: two robots, stacks from the init, locations from the goal."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import need_extra

from thinknet_dsl.compiler import compile_file
from thinknet_dsl.model import ir
from thinknet_dsl.verify.plan import Step

need_extra("sim")

from test_sim_execute import reference  # noqa: E402

from thinknet_dsl.sim.execute import Report, Runner, simulate  # noqa: E402

CLEAR_TABLE = Path(__file__).parent.parent / "examples" / "clear_table.tnet"


@pytest.fixture(scope="module")
def kb() -> ir.KnowledgeBase:
    return compile_file(CLEAR_TABLE).kb


@pytest.mark.parametrize("problem", ["after_dinner", "lunch_for_one"])
def test_the_reference_plans_clear_the_table(kb: ir.KnowledgeBase, problem: str) -> None:
    runner = Runner(kb, kb.problems[problem])
    assert set(runner.scene.hands) == {"arm", "picker"}
    report = simulate(kb, kb.problems[problem], reference(kb, problem), runner)
    assert report.completed, [s.message for s in report.steps if not s.ok]
    assert all(g.holds for g in report.goals), [(g.atom, g.why) for g in report.goals]
    stored = [g for g in report.goals if g.atom.startswith("stored(")]
    assert stored and all(g.physical for g in stored)
    world = runner.world
    for goal in kb.problems[problem].goal:
        if goal.predicate == "stored":
            item, place = (a.name for a in goal.args)
            (x, y, _), (px, py, _) = world.pose(item)[0], world.pose(place)[0]
            half = runner.scene.bodies[place].half
            assert abs(x - px) <= half[0] and abs(y - py) <= half[1], item


def test_the_stack_of_the_init_stands_on_the_table(kb: ir.KnowledgeBase) -> None:
    runner = Runner(kb, kb.problems["after_dinner"])
    world = runner.world
    world.step(250)  # half a second: a stack that was not built right falls
    for top, below in [("bowl_2", "bowl_1"), ("bowl_3", "bowl_2"), ("chopstick_1", "bowl_3")]:
        assert abs(world.bottom({top}) - world.top(below)) < 0.005, top
        assert abs(world.pose(top)[0][0] - world.pose(below)[0][0]) < 0.005, top
    assert runner.scene.bodies["dish_rack"].fixed and not runner.scene.bodies["bowl_1"].fixed


def run(kb: ir.KnowledgeBase, *steps: tuple[str, dict]) -> Report:
    return simulate(kb, kb.problems["after_dinner"], [Step(a, p) for a, p in steps])


def test_a_dish_under_another_cannot_be_taken(kb: ir.KnowledgeBase) -> None:
    report = run(
        kb,
        ("SurveyTable", {}),
        ("LiftUtensil", {"utensil": "chopstick_1", "support": "bowl_3"}),
        ("DropInBin", {"utensil": "chopstick_1", "bin": "cutlery_bin"}),
        ("Unstack", {"top": "bowl_2", "below": "bowl_1"}),
    )
    failed = report.steps[-1]
    assert len(report.steps) == 4 and not failed.ok and all(s.ok for s in report.steps[:-1])
    assert "`bowl_3` lie(s) on `bowl_2`: take it off first" in failed.why
    assert failed.where.line == kb.actions["Unstack"].span.line


def test_lifting_off_the_wrong_support_and_storing_in_the_wrong_place_fail(kb: ir.KnowledgeBase) -> None:
    """The rack is the wrong place for a chopstick by its type already: grounding says so, at the parameter."""
    report = run(kb, ("SurveyTable", {}), ("LiftUtensil", {"utensil": "chopstick_2", "support": "bowl_3"}))
    assert not report.steps[-1].ok and "`chopstick_2` does not lie on `bowl_3`" in report.steps[-1].why
    report = run(
        kb,
        ("SurveyTable", {}),
        ("PickUtensil", {"utensil": "chopstick_2"}),
        ("DropInBin", {"utensil": "chopstick_2", "bin": "dish_rack"}),
    )
    failed = report.steps[-1]
    assert len(report.steps) == 3 and not failed.ok
    assert "`bin` expects an object of type `bin`, but `dish_rack` is a `rack`" in failed.why
    bin_param = next(p for p in kb.actions["DropInBin"].params if p.name == "bin")
    assert failed.where == bin_param.span
