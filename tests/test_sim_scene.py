"""The scene of a problem: shapes from properties, mounts from the goal, a deterministic layout (no physics)."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

from thinknet_dsl.compiler import compile_file
from thinknet_dsl.model import ir
from thinknet_dsl.sim.scene import TABLE, SceneError, build_scene, half_extents

ASSEMBLY = Path(__file__).parent.parent / "examples" / "assembly.tnet"

KIT = """
domain kit "a test kit"
type part "a part"
predicate attached(p: part "mounted", to: part "onto") "p is fixed onto to"
action Mount(p: part "the part", to: part "onto") {
  requires not attached(p, to)
  effect   attached(p, to)
  skill    arm.attach(p, to)
}
problem ring {
  objects {
    base:  part { shape = "cylinder", size = [0.06, 0.01], mass = 0.2 }
    a:     part { size = 0.02 }
    b:     part
    ball:  part { shape = "sphere", size = 0.03 }
  }
  goal { attached(a, base), attached(b, a), attached(b, base), attached(ball, b) }
}
"""


def kb_of(tmp_path: Path, text: str) -> ir.KnowledgeBase:
    path = tmp_path / "kit.tnet"
    path.write_text(text, encoding="utf-8")
    compilation = compile_file(path)
    assert compilation.ok, [d.message for d in compilation.diagnostics]
    return compilation.kb


def test_shapes_sizes_and_masses_come_from_properties_else_the_type(tmp_path: Path) -> None:
    kb = kb_of(tmp_path, KIT)
    scene = build_scene(kb, kb.problems["ring"], ["arm"])
    base, a, b, ball = (scene.bodies[n] for n in ("base", "a", "b", "ball"))
    assert (base.shape, base.geom_size, base.mass) == ("cylinder", (0.03, 0.005), 0.2)
    assert (a.shape, a.geom_size) == ("box", (0.01, 0.01, 0.01))  # one number: a cube
    assert (b.shape, b.size, b.mass) == ("box", (0.03, 0.03, 0.03), 0.03)  # the defaults of `part`
    assert (ball.shape, ball.geom_size) == ("sphere", (0.015,))
    for body in scene.bodies.values():  # each stands on the table
        assert body.pos[2] == pytest.approx(body.half[2], abs=0.001)


def test_each_goal_joint_is_a_mount_and_the_base_is_never_mounted(tmp_path: Path) -> None:
    kb = kb_of(tmp_path, KIT)
    scene = build_scene(kb, kb.problems["ring"], ["arm"])
    assert set(scene.mounts) == {("a", "base"), ("b", "a"), ("b", "base"), ("ball", "b")}
    assert scene.products == ("base",)
    assert set(scene.component("ball")) == {"base", "a", "b", "ball"}
    # The mounts of a loop agree: b on base = (b on a) + (a on base).
    b_on_base = scene.mounts[("b", "base")].pos
    chained = [x + y for x, y in zip(scene.mounts[("b", "a")].pos, scene.mounts[("a", "base")].pos, strict=True)]
    assert b_on_base == pytest.approx(chained)
    # Mounted parts stand beside what they are mounted onto, without overlapping it.
    for mount in scene.mounts.values():
        part, onto = half_extents(*_shape(scene, mount.part)), half_extents(*_shape(scene, mount.onto))
        dx, dy, _ = mount.pos
        assert abs(dx) >= part[0] + onto[0] or abs(dy) >= part[1] + onto[1]


def _shape(scene, name: str) -> tuple[str, tuple[float, ...]]:
    return scene.bodies[name].shape, scene.bodies[name].size


def test_the_solar_car_fits_the_table_within_reach_and_the_layout_is_deterministic() -> None:
    kb = compile_file(ASSEMBLY).kb
    problem = kb.problems["solar_car"]
    scene = build_scene(kb, problem, ["arm"])
    assert scene == build_scene(kb, problem, ["arm"])
    assert set(scene.products) == {"chassis", "solar_panel"}
    assert len(scene.mounts) == sum(1 for g in problem.goal if g.predicate == "attached")
    hand = scene.hands["arm"]
    assert hand.reach == 0.6 and hand.payload == 0.5  # the robot's limits
    for body in scene.bodies.values():
        x, y, _ = body.pos
        assert abs(x) + body.half[0] <= TABLE[0] and abs(y) + body.half[1] <= TABLE[1], body.name
        assert (x**2 + y**2) ** 0.5 < hand.reach, body.name
    for one, other in itertools.combinations(scene.bodies.values(), 2):  # no two objects start overlapping
        apart = [abs(one.pos[i] - other.pos[i]) >= one.half[i] + other.half[i] for i in (0, 1)]
        assert any(apart), (one.name, other.name)


@pytest.mark.parametrize(
    ("properties", "message"),
    [
        ('{ shape = "cone" }', "`shape` is one of box, cylinder, sphere"),
        ('{ shape = "cylinder", size = [0.01, 0.02, 0.03] }', "`size` of a cylinder is [diameter, height]"),
        ("{ size = [0.01, -0.02, 0.03] }", "all > 0"),
        ('{ mass = "heavy" }', "`mass` is a number of kilograms > 0"),
    ],
)
def test_bad_properties_are_located_errors(tmp_path: Path, properties: str, message: str) -> None:
    kb = kb_of(tmp_path, KIT.replace("    b:     part\n", f"    b:     part {properties}\n"))
    with pytest.raises(SceneError, match=message.replace("[", r"\[").replace("]", r"\]")) as caught:
        build_scene(kb, kb.problems["ring"], ["arm"])
    span = caught.value.span
    assert span is not None and span.file.endswith("kit.tnet")
    assert (tmp_path / "kit.tnet").read_text().splitlines()[span.line - 1].strip().startswith("b:")
