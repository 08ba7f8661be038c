"""Plans run in the simulator: reference plans reach every goal physically, faults fail at the right step."""

from __future__ import annotations

import asyncio
import os
import tempfile
from pathlib import Path

import pytest
from conftest import need_extra

from thinknet_dsl.compiler import compile_file
from thinknet_dsl.model import ir
from thinknet_dsl.runtime import create_llm, expand, start_run
from thinknet_dsl.verify.plan import Step, read_plan
from thinknet_dsl.verify.problem import ProblemContext

need_extra("sim")

import numpy as np  # noqa: E402

from thinknet_dsl.sim.execute import Report, Runner, simulate  # noqa: E402
from thinknet_dsl.sim.gripper import Gripper, mount_target  # noqa: E402
from thinknet_dsl.sim.state import difference  # noqa: E402
from thinknet_dsl.sim.world import SkillError  # noqa: E402

ASSEMBLY = Path(__file__).parent.parent / "examples" / "assembly.tnet"


@pytest.fixture(scope="module")
def kb() -> ir.KnowledgeBase:
    return compile_file(ASSEMBLY).kb


def reference(kb: ir.KnowledgeBase, problem: str) -> list[Step]:
    """The plan of `tnetc solve` (Fast Downward) for `problem`."""
    need_extra("planners")
    from thinknet_dsl.backends.planning.solve import solve

    # Fast Downward writes `output.sas` into the working directory: runs that share one clobber it.
    here = os.getcwd()
    with tempfile.TemporaryDirectory() as private:
        os.chdir(private)
        try:
            plan, _ = solve(kb, problem)
        finally:
            os.chdir(here)
    return [Step(s["action"], s["parameters"]) for s in plan["subtask_sequence"]]


@pytest.fixture(scope="module")
def solar(kb: ir.KnowledgeBase) -> list[Step]:
    return reference(kb, "solar_car")


@pytest.fixture(scope="module")
def lamp(kb: ir.KnowledgeBase) -> list[Step]:
    return reference(kb, "desk_lamp")


@pytest.fixture(scope="module")
def lamp_report(kb: ir.KnowledgeBase, lamp: list[Step]) -> tuple[Report, Runner]:
    runner = Runner(kb, kb.problems["desk_lamp"])
    return simulate(kb, kb.problems["desk_lamp"], lamp, runner), runner


def first(steps: list[Step], action: str, **parameters: str) -> int:
    """The 0-based index of the first step of `action` with these parameters."""
    return next(
        i
        for i, s in enumerate(steps)
        if s.action == action and all(s.parameters.get(k) == v for k, v in parameters.items())
    )


def assert_all_true(report: Report) -> None:
    assert report.completed, [s.message for s in report.steps if not s.ok]
    assert report.goals and all(g.holds for g in report.goals), [(g.atom, g.why) for g in report.goals]


def test_the_reference_plan_of_the_solar_car_builds_it(kb: ir.KnowledgeBase, solar: list[Step]) -> None:
    report = simulate(kb, kb.problems["solar_car"], solar)
    assert_all_true(report)
    physical = {g.atom for g in report.goals if g.physical}
    assert "attached(nut_4, screw_4)" in physical and "attached(wire_2, motor)" in physical
    assert {g.atom for g in report.goals if not g.physical} == {"reported"}
    assert sum(s.sim_time for s in report.steps) > 10  # the arm really moved


def test_the_reference_plan_of_the_desk_lamp_builds_it(lamp_report: tuple[Report, Runner]) -> None:
    report, runner = lamp_report
    assert_all_true(report)
    world = runner.world
    assert all(world.joined(*joint) for joint in [("wire", "shade"), ("wire", "bulb"), ("wire", "cap")])
    assert world.held("arm") is None
    # The lamp is one rigid body now: its parts moved together to where the shade stands.
    assert world.group("shade") == {"shade", "wire", "bulb", "cap", "weight"}


@pytest.mark.extra("planners")
def test_the_offline_runtimes_run_file_builds_the_lamp(kb: ir.KnowledgeBase, tmp_path: Path) -> None:
    async def go():
        context = ProblemContext.named(kb, "desk_lamp")
        llm = create_llm("offline", context=context)
        return await expand(context, start_run(context, llm.name), llm)

    run = asyncio.run(go())
    run.save(tmp_path / "run.json")
    read, diagnostics = read_plan(tmp_path / "run.json")
    assert read is not None and read.sequence is None and read.roots, diagnostics
    assert_all_true(simulate(kb, kb.problems["desk_lamp"], read.flat(kb.tasks)))


def failure(report: Report):
    assert not report.completed and not report.goals
    failed = report.steps[-1]
    assert not failed.ok and all(s.ok for s in report.steps[:-1])
    return failed


def located_at(failed, kb: ir.KnowledgeBase, action: str) -> None:
    span = kb.actions[action].span
    assert failed.where is not None and failed.where.line == span.line and failed.where.file == span.file
    assert failed.message.startswith(f"{span.file}:{span.line}:")


def test_a_removed_pick_fails_at_the_place(kb: ir.KnowledgeBase, lamp: list[Step]) -> None:
    pick = first(lamp, "PickPart")
    steps = lamp[:pick] + lamp[pick + 1 :]
    failed = failure(simulate(kb, kb.problems["desk_lamp"], steps))
    assert failed.index == pick + 1 and steps[pick].action == "PlacePart"
    assert f"step {pick + 1} `{steps[pick]}`" in failed.message
    assert "holds nothing" in failed.why and "must be picked first" in failed.why
    located_at(failed, kb, "PlacePart")


def test_a_place_before_its_pick_fails(kb: ir.KnowledgeBase, lamp: list[Step]) -> None:
    pick = first(lamp, "PickPart")
    steps = list(lamp)
    steps[pick], steps[pick + 1] = steps[pick + 1], steps[pick]
    failed = failure(simulate(kb, kb.problems["desk_lamp"], steps))
    assert failed.index == pick + 1 and "holds nothing" in failed.why
    located_at(failed, kb, "PlacePart")


def test_the_wrong_part_fails_where_it_is_used(kb: ir.KnowledgeBase, lamp: list[Step]) -> None:
    pick = first(lamp, "PickPart")
    right = lamp[pick].parameters["part"]
    wrong = next(n for n in ("bulb", "shade", "cap") if n != right)
    steps = list(lamp)
    steps[pick] = Step("PickPart", {"part": wrong})
    failed = failure(simulate(kb, kb.problems["desk_lamp"], steps))
    assert failed.index == pick + 2  # the pick of the wrong part works; mounting the right one cannot
    assert f"holds `{wrong}`, not `{right}`" in failed.why
    located_at(failed, kb, "PlacePart")


def test_a_part_mounted_where_the_goal_does_not_put_it_fails(kb: ir.KnowledgeBase, lamp: list[Step]) -> None:
    place = first(lamp, "PlacePart")
    steps = list(lamp)
    part = steps[place].parameters["part"]
    steps[place] = Step("PlacePart", {"part": part, "onto": "bulb" if part == "weight" else "weight"})
    failed = failure(simulate(kb, kb.problems["desk_lamp"], steps))
    assert failed.index == place + 1 and "has no mount for" in failed.why and "the goal mounts it onto" in failed.why


def test_an_occupied_target_fails_the_place(kb: ir.KnowledgeBase, solar: list[Step]) -> None:
    place = first(solar, "PlacePart", onto="chassis")
    part = solar[place].parameters["part"]
    runner = Runner(kb, kb.problems["solar_car"])
    world = runner.world
    target = mount_target(world, part, "chassis")
    address = world.model.jnt_qposadr[world.model.body_jntadr[world.body["screwdriver"]]]
    world.data.qpos[address : address + 3] = target + np.array([0.0, 0.0, 0.03])  # dropped onto the mount
    failed = failure(simulate(kb, kb.problems["solar_car"], solar[: place + 1], runner))
    assert failed.index == place + 1
    assert f"the place of `{part}` on `chassis` is occupied by `screwdriver`" in failed.why
    located_at(failed, kb, "PlacePart")


def test_a_second_grasp_is_refused(kb: ir.KnowledgeBase, lamp: list[Step]) -> None:
    pick = first(lamp, "PickPart")
    steps = [*lamp[: pick + 1], Step("PickPart", {"part": "bulb"})]
    failed = failure(simulate(kb, kb.problems["desk_lamp"], steps))
    assert failed.index == pick + 2 and "already holds" in failed.why
    located_at(failed, kb, "PickPart")


def test_two_runs_of_one_plan_end_in_the_same_state(kb: ir.KnowledgeBase, lamp: list[Step], lamp_report) -> None:
    _, first_run = lamp_report
    again = Runner(kb, kb.problems["desk_lamp"])
    assert_all_true(simulate(kb, kb.problems["desk_lamp"], lamp, again))
    assert difference(first_run.world, again.world) < 1e-4


def test_a_run_replays_from_a_saved_step_with_its_grasp(kb: ir.KnowledgeBase, lamp: list[Step], lamp_report) -> None:
    _, full = lamp_report
    pick = first(lamp, "PickPart")
    part = lamp[pick].parameters["part"]
    original = Runner(kb, kb.problems["desk_lamp"])
    assert all(r.ok for r in original.run(lamp[: pick + 1]))
    saved = original.snapshot()
    fresh = Runner(kb, kb.problems["desk_lamp"])
    assert fresh.world.held("arm") is None
    fresh.restore(saved)
    assert fresh.world.held("arm") == part  # the grasp's weld is active again, at its relative pose
    assert np.allclose(fresh.world.data.qpos, original.world.data.qpos)
    rest = fresh.run(lamp, start=pick + 2)
    assert len(rest) == len(lamp) - pick - 1 and all(r.ok for r in rest), [r.message for r in rest if not r.ok]
    assert all(g.holds for g in fresh.goals())
    assert difference(fresh.world, full.world) < 1e-3


def test_goals_are_judged_on_the_physical_state(lamp_report: tuple[Report, Runner], kb: ir.KnowledgeBase) -> None:
    _, runner = lamp_report
    saved = runner.snapshot()
    try:
        runner.world.data.eq_active[runner.world.joint[("wire", "shade")]] = 0  # the joint comes loose
        goals = {g.atom: g for g in runner.goals()}
        assert not goals["attached(wire, shade)"].holds and goals["attached(wire, shade)"].physical
        assert "not joined" in goals["attached(wire, shade)"].why
        assert goals["attached(weight, cap)"].holds
        assert goals["reported"].holds and not goals["reported"].physical
        span = goals["attached(wire, shade)"].span
        assert span is not None and span.line == kb.problems["desk_lamp"].goal[0].span.line
    finally:
        runner.restore(saved)


KIT = """
domain kit "a test kit"
type part "a part"
predicate attached(p: part "mounted", to: part "onto") "p is fixed onto to"
predicate holding(p: part "held") "the gripper holds p"
predicate hand_empty "the gripper is free"
action Take(p: part "the part") {
  requires hand_empty
  effect   holding(p), not hand_empty
  skill    arm.pick(p)
}
action Push(p: part "the part", to: part "onto") {
  requires holding(p)
  effect   attached(p, to), hand_empty, not holding(p)
  skill    arm.insert(p, to)
}
action Let(p: part "the part", to: part "onto") {
  requires attached(p, to)
  effect   hand_empty
  skill    arm.check(p, to)
}
action Stick(p: part "the part", to: part "onto") {
  requires holding(p)
  effect   attached(p, to), not holding(p)
  skill    arm.attach(p, to)
}
action Sink(p: part "the part", to: part "onto") {
  requires holding(p)
  effect   attached(p, to), not holding(p)
  skill    arm.insert(p, to)
}
action Wave(p: part "the part") {
  requires hand_empty
  effect   hand_empty
}
action Fly(p: part "the part") {
  requires hand_empty
  effect   hand_empty
  skill    arm.fly(p)
}
robot arm {
  "an arm"
  can Take, Push, Let, Stick, Sink, Wave, Fly
  limit reach_m REACH
  limit payload_kg PAYLOAD
}
problem pin {
  objects {
    block: part { size = [0.06, 0.06, 0.03] }
    pin:   part { shape = "cylinder", size = [0.01, 0.04], mass = 0.01 }
  }
  init { hand_empty }
  goal { attached(pin, block), hand_empty }
}
"""


def kit(tmp_path: Path, reach: float = 0.8, payload: float = 1.0) -> ir.KnowledgeBase:
    path = tmp_path / "kit.tnet"
    path.write_text(KIT.replace("REACH", str(reach)).replace("PAYLOAD", str(payload)), encoding="utf-8")
    compilation = compile_file(path)
    assert compilation.ok, [d.message for d in compilation.diagnostics]
    return compilation.kb


def run_kit(kb: ir.KnowledgeBase, *steps: tuple[str, dict]) -> Report:
    return simulate(kb, kb.problems["pin"], [Step(a, p) for a, p in steps])


def test_an_insertion_is_slower_than_an_attachment_and_both_make_the_joint(tmp_path: Path) -> None:
    kb = kit(tmp_path)
    times = {}
    for action in ("Stick", "Sink"):
        joint = {"p": "pin", "to": "block"}
        report = run_kit(kb, ("Take", {"p": "pin"}), (action, joint), ("Let", joint))
        assert_all_true(report)
        times[action] = report.steps[1].sim_time
    assert times["Sink"] > times["Stick"] + 0.1  # the last centimetre at 4 cm/s


def test_a_positive_physical_effect_that_does_not_hold_fails_the_step(tmp_path: Path) -> None:
    kb = kit(tmp_path)
    report = run_kit(kb, ("Take", {"p": "pin"}), ("Push", {"p": "pin", "to": "block"}))
    # `insert` keeps holding the part: the action's effect `hand_empty` does not hold physically.
    failed = failure(report)
    assert failed.index == 2 and "effect `hand_empty` of `Push` does not hold" in failed.why
    assert "holds `pin`" in failed.why
    effect = kb.actions["Push"].effect[1]
    assert failed.where is not None and failed.where.line == effect.span.line


def test_an_action_without_a_skill_or_with_an_unknown_one_fails_at_its_line(tmp_path: Path) -> None:
    kb = kit(tmp_path)
    failed = failure(run_kit(kb, ("Wave", {"p": "pin"})))
    assert "has no skill binding" in failed.why
    located_at(failed, kb, "Wave")
    failed = failure(run_kit(kb, ("Fly", {"p": "pin"})))
    assert "`arm.fly` of `Fly` names no skill" in failed.why
    assert failed.where == kb.actions["Fly"].skill.span


def test_unreachable_targets_and_heavy_loads_are_refused(tmp_path: Path) -> None:
    failed = failure(run_kit(kit(tmp_path, reach=0.05), ("Take", {"p": "pin"})))
    assert "out of reach of `arm`" in failed.why and "its reach is 0.05 m" in failed.why
    failed = failure(run_kit(kit(tmp_path, payload=0.001), ("Take", {"p": "pin"})))
    assert "more than the payload of `arm` (0.00 kg)" in failed.why


def test_steps_that_do_not_fit_the_problem_fail_with_verifys_message(tmp_path: Path) -> None:
    kb = kit(tmp_path)
    failed = failure(run_kit(kb, ("Take", {"p": "peg"})))
    assert failed.index == 1 and "`peg`, which is no object of problem `pin`" in failed.why
    failed = failure(run_kit(kb, ("Jump", {})))
    assert "`Jump` names no action" in failed.why


def test_a_held_part_pushed_into_the_table_stops_the_move(tmp_path: Path) -> None:
    kb = kit(tmp_path)
    runner = Runner(kb, kb.problems["pin"])
    assert all(r.ok for r in runner.run([Step("Take", {"p": "pin"})]))
    gripper = Gripper(runner.world, "arm")
    with pytest.raises(SkillError, match=r"contact force .* N between `pin` and `the table` exceeds|`pin` is blocked"):
        gripper.move(gripper.pos - np.array([0.0, 0.0, 0.3]))
    assert runner.world.pose("pin")[0][2] > -0.005  # stopped, not pushed through


def test_a_weak_joint_fails_its_goal_when_the_product_is_moved(lamp_report: tuple[Report, Runner]) -> None:
    _, runner = lamp_report
    model, eq = runner.world.model, runner.world.joint[("weight", "cap")]
    stiff = model.eq_solref[eq].copy()
    model.eq_solref[eq] = (2.0, 1.0)  # a joint that gives way under load
    try:
        goals = {g.atom: g for g in runner.goals()}
    finally:
        model.eq_solref[eq] = stiff
    weak = goals["attached(weight, cap)"]
    assert not weak.holds and "does not hold when the product is moved" in weak.why
    assert goals["attached(wire, cap)"].holds
    assert all(g.holds for g in runner.goals())  # the world was restored after the shake
