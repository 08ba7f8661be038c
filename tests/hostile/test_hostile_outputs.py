"""Safe writes (issue 11, item 2): no output follows or replaces a planted link, FIFO or device,
a missing folder is made, concurrent writers never clash, and each refusal comes before the work."""

from __future__ import annotations

import gc
import json
import os
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner, Result

from thinknet_dsl.base.output import write_file
from thinknet_dsl.cli import main
from thinknet_dsl.runtime.tree import Run, RunFileError, TaskNode

ROOT = Path(__file__).parent.parent.parent
ASSEMBLY = ROOT / "examples" / "assembly.tnet"
PLAN = ["plan", "--no-cache", str(ASSEMBLY), "--problem", "desk_lamp"]
KB_JSON = {
    "Go": {
        "isFunc": True,
        "isPlanner": False,
        "rules": {"action_description": "go", "possible_subtasks": [], "subtask_descriptions": []},
        "parameters": [],
        "function": "base.go",
    }
}


@pytest.fixture
def run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """`tnetc ARGS` in-process, in `tmp_path`; an exception that escapes fails the test."""
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()
    return lambda *args: runner.invoke(main, [str(a) for a in args], catch_exceptions=False)


def tnetc(cwd: Path, *args: object, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    """`tnetc ARGS` in a subprocess (for what could hang: a FIFO opened for writing blocks)."""
    command = [sys.executable, "-m", "thinknet_dsl.cli", *map(str, args)]
    return subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=timeout, check=False)


def listing(folder: Path) -> dict[str, str]:
    """Every entry under `folder` with what it is (a link: its target, a file: its content, never
    opening anything else): to show that nothing was written."""
    found = {}
    for path in sorted(folder.rglob("*")):
        mode = os.lstat(path).st_mode
        if stat.S_ISLNK(mode):
            kind = "-> " + os.readlink(path)
        elif stat.S_ISREG(mode):
            kind = path.read_text(encoding="utf-8", errors="replace")
        else:
            kind = "folder" if stat.S_ISDIR(mode) else "FIFO" if stat.S_ISFIFO(mode) else "other"
        found[str(path.relative_to(folder))] = kind
    return found


def planted(tmp_path: Path) -> tuple[Path, Path]:
    """A symlink `link.json` to a file `target.txt` with content that must survive."""
    target = tmp_path / "target.txt"
    target.write_text("precious\n", encoding="utf-8")
    link = tmp_path / "link.json"
    link.symlink_to(target.name)
    return link, target


def refused(result: Result | subprocess.CompletedProcess[str], path: object, what: str) -> None:
    """Exit 2 with `cannot write `PATH`: it is WHAT; ...` and advice, and no traceback."""
    stderr = result.stderr
    assert result.returncode == 2 if isinstance(result, subprocess.CompletedProcess) else result.exit_code == 2
    assert f"cannot write `{path}`: it is {what}" in stderr, stderr
    assert "choose another output" in stderr and "Traceback" not in stderr


# ----------------------------------------------------------------------------- `-o` onto what is not a file


def test_plan_onto_a_symlink_is_refused_and_its_target_kept(run, tmp_path: Path) -> None:
    link, target = planted(tmp_path)
    before = listing(tmp_path)
    started = time.perf_counter()
    result = run(*PLAN, "-o", link.name)
    refused(result, link.name, "a symbolic link")
    assert time.perf_counter() - started < 5  # before the knowledge base is even compiled
    assert "Using `offline`" not in result.stderr
    assert target.read_text(encoding="utf-8") == "precious\n" and listing(tmp_path) == before


def test_plan_onto_a_fifo_is_refused_at_once(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "fifo")
    result = tnetc(tmp_path, *PLAN, "-o", "fifo", timeout=60)
    refused(result, "fifo", "a FIFO")
    assert listing(tmp_path) == {"fifo": "FIFO"}


def test_plan_onto_a_device_is_refused_and_the_device_kept(run, tmp_path: Path) -> None:
    before = os.stat(os.devnull)
    result = run(*PLAN, "-o", os.devnull)
    refused(result, os.devnull, "a character device")
    after = os.stat(os.devnull)
    assert stat.S_ISCHR(after.st_mode) and after.st_ino == before.st_ino and listing(tmp_path) == {}


def test_plan_onto_a_folder_is_a_usage_error(run, tmp_path: Path) -> None:
    (tmp_path / "runs").mkdir()
    result = run(*PLAN, "-o", "runs")
    assert result.exit_code == 2 and "'runs' is a directory" in result.stderr
    assert listing(tmp_path) == {"runs": "folder"}


def test_plan_under_a_file_is_refused_naming_the_file(run, tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("x", encoding="utf-8")
    result = run(*PLAN, "-o", "notes.txt/run.json")
    assert result.exit_code == 2
    assert "cannot write `notes.txt/run.json`: `notes.txt` is a file, not a folder" in result.stderr


@pytest.mark.extra("planners")
def test_a_shipped_run_json_tmp_symlink_has_no_effect(run, tmp_path: Path) -> None:
    target = tmp_path / "target.txt"
    target.write_text("precious\n", encoding="utf-8")
    (tmp_path / "run.json.tmp").symlink_to(target.name)
    result = run(*PLAN, "-o", "run.json")
    assert result.exit_code == 0, result.output
    assert target.read_text(encoding="utf-8") == "precious\n"
    assert os.readlink(tmp_path / "run.json.tmp") == target.name
    assert Run.load(tmp_path / "run.json").complete
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.json", "run.json.tmp", "target.txt"]  # no temporary left


@pytest.mark.extra("planners")
def test_plan_into_a_missing_folder_makes_it(run, tmp_path: Path) -> None:
    result = run(*PLAN, "-o", "missing/dir/run.json")
    assert result.exit_code == 0, result.output
    assert Run.load(tmp_path / "missing" / "dir" / "run.json").complete


@pytest.mark.extra("planners")
def test_a_run_file_that_cannot_be_written_mid_run_is_a_clean_usage_error(
    run, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    writes = []

    def filling(path: Path, data: str) -> None:  # the disk fills up after the first exchange
        writes.append(path)
        if len(writes) > 1:
            raise OSError(28, "No space left on device", str(path))
        write_file(path, data)

    monkeypatch.setattr("thinknet_dsl.runtime.tree.write_file", filling)
    result = run(*PLAN, "-o", "run.json")
    gc.collect()  # a task left with its exception would be reported now
    assert result.exit_code == 2 and "Traceback" not in result.output
    assert "cannot write `run.json`: No space left on device; check the path and its permissions" in result.stderr
    assert not [r for r in caplog.records if r.name == "asyncio"]  # the run's tasks ended cleanly
    assert Run.load(tmp_path / "run.json").exchanges  # the first save is whole


def test_max_depth_beyond_what_a_run_file_holds_is_a_usage_error(run, tmp_path: Path) -> None:
    result = run(*PLAN, "--max-depth", "65")
    assert result.exit_code == 2 and "--max-depth" in result.stderr and "1<=x<=64" in result.stderr
    assert listing(tmp_path) == {}


# ----------------------------------------------------------------------------- concurrent writers


@pytest.mark.extra("planners")
def test_four_concurrent_plans_onto_one_file_never_crash_and_leave_a_whole_run(tmp_path: Path) -> None:
    command = [sys.executable, "-m", "thinknet_dsl.cli", *PLAN, "-o", "same.json"]
    processes = [
        subprocess.Popen(command, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        for _ in range(4)
    ]
    outcomes = [(p.wait(timeout=600), p.stderr.read()) for p in processes]
    assert all(code == 0 and "Traceback" not in err for code, err in outcomes), outcomes
    assert Run.load(tmp_path / "same.json").complete
    assert [p.name for p in tmp_path.iterdir()] == ["same.json"]  # every temporary renamed or removed


def test_run_saves_racing_from_eight_processes_leave_one_whole_file(tmp_path: Path) -> None:
    script = (
        "import sys\n"
        "from thinknet_dsl.runtime.tree import Run, TaskNode\n"
        "me = int(sys.argv[1])\n"
        "run = Run(kb_hash='k', problem='p', llm='offline', tree=[TaskNode(task='T', parameters={'who': me})])\n"
        "for _ in range(100):\n"
        "    run.save('same.json')\n"
    )
    processes = [
        subprocess.Popen([sys.executable, "-c", script, str(i)], cwd=tmp_path, stderr=subprocess.PIPE, text=True)
        for i in range(8)
    ]
    outcomes = [(p.wait(timeout=300), p.stderr.read()) for p in processes]
    assert outcomes == [(0, "")] * 8
    assert Run.load(tmp_path / "same.json").tree[0].parameters["who"] in range(8)
    assert [p.name for p in tmp_path.iterdir()] == ["same.json"]


# ----------------------------------------------------------------------------- eval, compile, import, graph, test, sim


@pytest.mark.extra("planners")
def test_eval_json_into_a_missing_folder_makes_it(run, tmp_path: Path) -> None:
    result = run("eval", "--no-cache", ASSEMBLY, "--problem", "desk_lamp", "--no-simulate", "--json", "missing/x")
    assert result.exit_code == 0, result.output
    assert json.loads((tmp_path / "missing" / "x").read_text(encoding="utf-8"))


def test_eval_report_onto_a_device_is_refused_before_any_run(run, tmp_path: Path) -> None:
    result = run("eval", "--no-cache", ASSEMBLY, "--no-simulate", "--report", os.devnull)
    assert result.exit_code == 2 and result.stdout == ""  # no rate table: nothing was planned
    assert f"cannot write `{os.devnull}`: it is a character device; remove it or choose another output folder" in (
        result.stderr
    )


def test_eval_report_into_a_linked_folder_is_refused(run, tmp_path: Path) -> None:
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "report").symlink_to("elsewhere")
    result = run("eval", "--no-cache", ASSEMBLY, "--no-simulate", "--report", "report")
    refused(result, "report", "a symbolic link")
    assert list((tmp_path / "elsewhere").iterdir()) == []


def test_eval_plot_onto_a_fifo_is_refused_at_once(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "rates.png")
    result = tnetc(tmp_path, "eval", "--no-cache", ASSEMBLY, "--no-simulate", "--plot", "rates.png", timeout=60)
    refused(result, "rates.png", "a FIFO")


def test_compile_into_a_linked_folder_is_refused(run, tmp_path: Path) -> None:
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "out").symlink_to("elsewhere")  # the default output folder, shipped as a link
    result = run("compile", "--no-cache", ASSEMBLY)
    refused(result, "out", "a symbolic link")
    assert list((tmp_path / "elsewhere").iterdir()) == []


def test_compile_onto_a_planted_link_inside_the_folder_is_refused(run, tmp_path: Path) -> None:
    _, target = planted(tmp_path)
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "assembly.ir.json").symlink_to(target)
    result = run("compile", "--no-cache", ASSEMBLY, "-t", "json")
    refused(result, Path("out") / "assembly.ir.json", "a symbolic link")
    assert target.read_text(encoding="utf-8") == "precious\n"


def test_compiled_files_get_the_permissions_of_an_ordinary_write(run, tmp_path: Path) -> None:
    mask = os.umask(0o022)
    try:
        (tmp_path / "out").mkdir()
        kept = tmp_path / "out" / "assembly.ir.json"
        kept.write_text("{}", encoding="utf-8")
        kept.chmod(0o640)
        assert run("compile", "--no-cache", ASSEMBLY, "-t", "json", "-t", "schema").exit_code == 0
    finally:
        os.umask(mask)
    assert stat.S_IMODE(kept.stat().st_mode) == 0o640 and json.loads(kept.read_text(encoding="utf-8"))["domain"]
    schema = next((tmp_path / "out").glob("*.schema.json"))
    assert stat.S_IMODE(schema.stat().st_mode) == 0o644  # not the temporary file's private 0600


def test_import_onto_a_symlink_is_refused_before_reading(run, tmp_path: Path) -> None:
    link, target = planted(tmp_path)
    (tmp_path / "kb.json").write_text(json.dumps(KB_JSON), encoding="utf-8")
    result = run("import", "kb.json", "-o", link.name)
    refused(result, link.name, "a symbolic link")
    assert target.read_text(encoding="utf-8") == "precious\n"
    assert run("import", "kb.json", "-o", "made/kb.tnet").exit_code == 0
    assert "action Go" in (tmp_path / "made" / "kb.tnet").read_text(encoding="utf-8")


def test_graph_onto_a_fifo_is_refused_at_once(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "graph.md")
    refused(tnetc(tmp_path, "graph", "--no-cache", ASSEMBLY, "-o", "graph.md", timeout=60), "graph.md", "a FIFO")


def test_junit_onto_a_symlink_is_refused_before_any_test(run, tmp_path: Path) -> None:
    link, target = planted(tmp_path)
    result = run("test", "--no-cache", ASSEMBLY, "--junit", link.name)
    refused(result, link.name, "a symbolic link")
    assert "test(s)" not in result.stdout and target.read_text(encoding="utf-8") == "precious\n"


@pytest.fixture
def empty_plan(tmp_path: Path) -> Path:
    path = tmp_path / "empty.json"
    path.write_text('{"subtask_sequence": []}', encoding="utf-8")
    return path


def test_simulate_json_onto_a_symlink_is_refused_before_simulating(run, tmp_path: Path, empty_plan: Path) -> None:
    link, target = planted(tmp_path)
    result = run("simulate", "--no-cache", ASSEMBLY, empty_plan, "--problem", "desk_lamp", "--json", link.name)
    refused(result, link.name, "a symbolic link")
    assert result.stdout == "" and target.read_text(encoding="utf-8") == "precious\n"


@pytest.mark.extra("sim")
def test_simulate_json_into_a_missing_folder_makes_it(run, tmp_path: Path, empty_plan: Path) -> None:
    result = run("simulate", "--no-cache", ASSEMBLY, empty_plan, "--problem", "desk_lamp", "--json", "new/r.json")
    assert result.exit_code == 1 and "all 0 steps ran; 0 of 5 goals hold" in result.stdout
    assert json.loads((tmp_path / "new" / "r.json").read_text(encoding="utf-8"))["steps"] == []


def test_simulate_frames_into_a_file_is_refused(run, tmp_path: Path, empty_plan: Path) -> None:
    (tmp_path / "frames").write_text("x", encoding="utf-8")
    result = run("simulate", "--no-cache", ASSEMBLY, empty_plan, "--problem", "desk_lamp", "--frames", "frames")
    assert result.exit_code == 2 and result.stdout == ""
    assert "'frames' is a file" in result.stderr or "cannot write `frames`: it is" in result.stderr


# ----------------------------------------------------------------------------- fmt's in-place rewrite


MESSY = "domain d\ntype   part\n"


def test_fmt_does_not_follow_a_symlinked_file(run, tmp_path: Path) -> None:
    (tmp_path / "tnet.toml").write_text("", encoding="utf-8")  # the link's target is inside the project
    (tmp_path / "real").mkdir()
    target = tmp_path / "real" / "kb.tnet"
    target.write_text(MESSY, encoding="utf-8")
    (tmp_path / "kb").mkdir()
    (tmp_path / "kb" / "link.tnet").symlink_to(target)
    result = run("fmt", "kb")
    assert result.exit_code == 2
    assert "cannot write kb/link.tnet: it is a symbolic link (to `" in result.stderr
    assert "which fmt does not follow: format that file instead" in result.stderr
    assert target.read_text(encoding="utf-8") == MESSY and (tmp_path / "kb" / "link.tnet").is_symlink()
    assert run("fmt", "--check", "kb").exit_code == 1  # reading through the link is harmless


def test_fmt_rewrites_whole_and_keeps_the_permissions(run, tmp_path: Path) -> None:
    path = tmp_path / "kb.tnet"
    path.write_text(MESSY, encoding="utf-8")
    path.chmod(0o640)
    assert run("fmt", "kb.tnet").exit_code == 0
    assert path.read_text(encoding="utf-8") == "domain d\n\ntype part\n"
    assert stat.S_IMODE(path.stat().st_mode) == 0o640 and [p.name for p in tmp_path.iterdir()] == ["kb.tnet"]


# ----------------------------------------------------------------------------- the writer itself


def test_a_run_too_deep_to_write_is_a_run_file_error_and_nothing_is_written(tmp_path: Path) -> None:
    value: list = []
    for _ in range(900):
        value = [value]
    run = Run(kb_hash="k", problem="p", llm="offline", tree=[TaskNode(task="T", parameters={"x": value})])
    with pytest.raises(RunFileError, match=r"cannot write `.*run\.json`: the run cannot be written as JSON"):
        run.save(tmp_path / "run.json")
    assert list(tmp_path.iterdir()) == []


def test_write_file_refuses_what_is_not_a_file_and_writes_nothing(tmp_path: Path) -> None:
    link, target = planted(tmp_path)
    os.mkfifo(tmp_path / "fifo")
    for path in (link, tmp_path / "fifo", tmp_path, Path(os.devnull)):
        with pytest.raises(OSError, match="remove it or choose another output path"):
            write_file(path, "x")
    assert target.read_text(encoding="utf-8") == "precious\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fifo", "link.json", "target.txt"]
