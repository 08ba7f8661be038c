"""The Allocator: each executable step bound to a robot that can perform it, work balanced."""

from __future__ import annotations

from pathlib import Path

from thinknet_dsl.compiler import compile_file
from thinknet_dsl.model import ir
from thinknet_dsl.runtime.allocate import allocate

SOURCE = """
predicate done
action Pick { effect done }
action Place { effect done }
action Wave { effect done }
robot left { can Pick, Place }
robot right { can Pick }
robot camera { can Wave }
"""


def kb_of(tmp_path: Path, source: str) -> ir.KnowledgeBase:
    path = tmp_path / "kb.tnet"
    path.write_text(source, encoding="utf-8")
    return compile_file(path).kb


def steps(*names: str) -> list[dict]:
    return [{"action": name, "parameters": {}} for name in names]


def test_work_is_balanced_across_capable_robots(tmp_path: Path) -> None:
    kb = kb_of(tmp_path, SOURCE)
    assignments, findings = allocate(kb, steps("Pick", "Pick", "Place", "Pick", "Wave", "Pick"))
    assert findings == []
    # Pick: left (0 steps) then right (0), Place: only left, then Pick goes to the less loaded right.
    assert [a.robot for a in assignments] == ["left", "right", "left", "right", "camera", "left"]
    assert [a.step for a in assignments] == [1, 2, 3, 4, 5, 6]


def test_a_step_no_robot_can_do_is_located_at_the_action(tmp_path: Path) -> None:
    kb = kb_of(tmp_path, SOURCE + "action Fly { effect done }\n")
    assignments, (finding,) = allocate(kb, steps("Pick", "Fly"))
    assert assignments[1].robot is None
    assert finding.code == "TN801" and "step 2 `Fly`" in finding.message
    assert finding.span.line == SOURCE.count("\n") + 1
    assert "left, right, camera" in finding.help


def test_without_robots_nothing_is_allocated(tmp_path: Path) -> None:
    kb = kb_of(tmp_path, "predicate done\naction Pick { effect done }\n")
    assignments, findings = allocate(kb, steps("Pick"))
    assert findings == [] and assignments[0].robot is None
