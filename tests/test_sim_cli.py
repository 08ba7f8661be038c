"""`tnetc simulate`: the report, the exit status, the JSON report, rendering (EGL, in a subprocess)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner
from conftest import missing, need_extra

from thinknet_dsl.cli import main
from thinknet_dsl.compiler import compile_file

need_extra("sim")

import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402
from test_sim_execute import reference  # noqa: E402

ASSEMBLY = Path(__file__).parent.parent / "examples" / "assembly.tnet"


@pytest.fixture(scope="module")
def lamp_plan(tmp_path_factory: pytest.TempPathFactory) -> Path:
    steps = reference(compile_file(ASSEMBLY).kb, "desk_lamp")
    path = tmp_path_factory.mktemp("plans") / "lamp.json"
    path.write_text(json.dumps({"subtask_sequence": [s.as_json() for s in steps]}), encoding="utf-8")
    return path


def simulate(*args: str):
    return CliRunner().invoke(main, ["simulate", str(ASSEMBLY), "--no-cache", *args])


def test_a_good_plan_reports_every_step_and_goal_and_exits_0(lamp_plan: Path, tmp_path: Path) -> None:
    out = tmp_path / "report.json"
    result = simulate("--problem", "desk_lamp", str(lamp_plan), "--json", str(out))
    assert result.exit_code == 0, result.output
    steps = json.loads(lamp_plan.read_text())["subtask_sequence"]
    assert result.output.count(" ok ") == len(steps)
    assert "goal `attached(wire, shade)` holds (physical)" in result.output
    assert "goal `reported` holds (logical)" in result.output
    assert f"all {len(steps)} steps ran; 5 of 5 goals hold" in result.output
    report = json.loads(out.read_text())
    assert report["ok"] is True and len(report["steps"]) == len(steps)
    assert all(s["ok"] and s["wall_time"] >= 0 for s in report["steps"])
    assert {g["judged"] for g in report["goals"]} == {"physical", "logical"}
    assert report["sim_time"] == pytest.approx(sum(s["sim_time"] for s in report["steps"]), abs=1e-3)


def test_a_failing_step_is_located_and_exits_1(lamp_plan: Path, tmp_path: Path) -> None:
    data = json.loads(lamp_plan.read_text())
    steps = data["subtask_sequence"]
    pick = next(i for i, s in enumerate(steps) if s["action"] == "PickPart")
    del steps[pick]
    broken = tmp_path / "broken.json"
    broken.write_text(json.dumps(data), encoding="utf-8")
    result = simulate("--problem", "desk_lamp", str(broken), "--json", str(tmp_path / "r.json"))
    assert result.exit_code == 1, result.output
    span = compile_file(ASSEMBLY).kb.actions["PlacePart"].span
    assert f"error: {span.file}:{span.line}:{span.column}: step {pick + 1} `PlacePart(" in result.output
    assert f"step {pick + 1} of {len(steps)} failed" in result.output
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["ok"] is False and report["steps"][-1]["where"] == f"{span.file}:{span.line}:{span.column}"
    assert report["goals"] == []


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--problem", "desk_lamps", "PLAN"], "declares no problem `desk_lamps`"),
        (["--problem", "desk_lamp", "PLAN", "--render", "a.gif", "--frames", "f"], "--render or --frames, not both"),
        (["--problem", "desk_lamp", "NOT_JSON"], "is not valid JSON"),
    ],
)
def test_usage_and_input_errors_exit_2(lamp_plan: Path, tmp_path: Path, args: list[str], message: str) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{not json", encoding="utf-8")
    args = [str(lamp_plan) if a == "PLAN" else str(bad) if a == "NOT_JSON" else a for a in args]
    result = simulate(*args)
    assert result.exit_code == 2 and message in result.output, result.output
    assert "Traceback" not in result.output


def test_the_command_and_check_import_no_simulator() -> None:
    code = (
        "import sys; from thinknet_dsl.cli import main; import thinknet_dsl.sim.command; "
        "print(sorted({m.split('.')[0] for m in sys.modules} & {'mujoco', 'dm_control', 'numpy', 'PIL'}))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "[]"


def test_rendering_writes_a_gif_and_a_picture(lamp_plan: Path, tmp_path: Path) -> None:
    gif, png = tmp_path / "run.gif", tmp_path / "lamp.png"
    command = [
        sys.executable,
        "-m",
        "thinknet_dsl.cli",
        "simulate",
        str(ASSEMBLY),
        "--no-cache",
        "--problem",
        "desk_lamp",
        str(lamp_plan),
        "--render",
        str(gif),
        "--fps",
        "2",
        "--picture",
        str(png),
    ]
    result = subprocess.run(command, capture_output=True, text=True, env={**os.environ, "MUJOCO_GL": "egl"})
    if result.returncode == 2 and "cannot render" in result.stderr:
        missing(f"no EGL here: {result.stderr.strip()}")
    assert result.returncode == 0, result.stderr
    with Image.open(gif) as image:
        assert image.n_frames > 5 and image.size == (480, 360)
        image.seek(image.n_frames // 2)
        middle = np.asarray(image.convert("RGB"), dtype=float)
    assert middle.std() > 10  # not blank: table, parts and gripper differ in colour
    with Image.open(png) as image:
        picture = np.asarray(image.convert("RGB"), dtype=float)
    assert picture.shape == (360, 480, 3) and len(np.unique(picture.reshape(-1, 3), axis=0)) > 20


def test_no_rendering_backend_is_a_usage_error(lamp_plan: Path, tmp_path: Path) -> None:
    result = simulate("--problem", "desk_lamp", str(lamp_plan), "--render", str(tmp_path / "a.gif"))
    assert result.exit_code == 2 and "error: cannot render (MUJOCO_GL=disable)" in result.output, result.output
    assert not (tmp_path / "a.gif").exists()


def test_bad_shape_properties_are_a_located_usage_error(tmp_path: Path) -> None:
    text = ASSEMBLY.read_text(encoding="utf-8").replace(
        'aka "bottle cap", "lamp base"', 'aka "bottle cap", "lamp base" { shape = "cone" }'
    )
    (tmp_path / "lamp.tnet").write_text(text, encoding="utf-8")
    plan = tmp_path / "plan.json"
    plan.write_text('{"subtask_sequence": []}', encoding="utf-8")
    result = CliRunner().invoke(
        main, ["simulate", str(tmp_path / "lamp.tnet"), "--no-cache", "--problem", "desk_lamp", str(plan)]
    )
    line = next(i for i, t in enumerate(text.splitlines(), 1) if t.strip().startswith("cap:"))  # the object
    assert result.exit_code == 2, result.output
    assert f"lamp.tnet:{line}:" in result.output and "`shape` is one of box, cylinder, sphere" in result.output


def test_frames_are_written_as_numbered_pngs(tmp_path: Path) -> None:
    from thinknet_dsl.sim.render import write_pngs

    frames = [np.full((4, 6, 3), value, dtype=np.uint8) for value in (0, 128, 255)]
    written = write_pngs(frames, tmp_path / "frames")
    assert [p.name for p in written] == ["frame_00001.png", "frame_00002.png", "frame_00003.png"]
    with Image.open(written[1]) as image:
        assert image.size == (6, 4) and image.getpixel((0, 0)) == (128, 128, 128)
