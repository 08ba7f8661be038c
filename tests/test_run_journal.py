"""The run file's journal (issue 12, item 7): a run appends what each exchange adds, a killed run
leaves a file and a journal that resume and every reader apply, and the end compacts them."""

from __future__ import annotations

import asyncio
import fcntl
import json
import logging
import os
import signal
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner
from openai_stub import OpenAIStub, Step, reply

from thinknet_dsl.base import journal
from thinknet_dsl.cli import main
from thinknet_dsl.compiler import compile_file
from thinknet_dsl.llm import Message, Reply, Request
from thinknet_dsl.llm.replay import Replay
from thinknet_dsl.model import ir
from thinknet_dsl.runtime import Exchange, Failure, Limits, Run, RunFileError, TaskNode, create_llm, start_run
from thinknet_dsl.runtime.expand import Status
from thinknet_dsl.runtime.repair import expand_and_repair
from thinknet_dsl.runtime.runfile import RunFile, locate
from thinknet_dsl.verify.plan import read_plan
from thinknet_dsl.verify.problem import ProblemContext

ROOT = Path(__file__).parent.parent
ASSEMBLY = ROOT / "examples" / "assembly.tnet"
PLAN = ["plan", "--no-cache", str(ASSEMBLY), "--problem", "desk_lamp"]


@pytest.fixture(scope="module")
def assembly() -> ir.KnowledgeBase:
    compilation = compile_file(ASSEMBLY)
    assert compilation.ok
    return compilation.kb


@pytest.fixture
def run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """`tnetc ARGS` in-process, in `tmp_path`."""
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()
    return lambda *args: runner.invoke(main, [str(a) for a in args], catch_exceptions=False)


def a_run(nodes: int = 3) -> Run:
    """A small run: a root expanded into `nodes` pending children, one exchange."""
    children = [TaskNode(task="T", parameters={"i": i}) for i in range(nodes)]
    return Run(kb_hash="k", problem="p", llm="offline", tree=[TaskNode(task="R", children=children, status="expanded")])


def lines(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()]


# ----------------------------------------------------------------------------- the journal holds the run


class Flawed:
    """`offline` on the desk lamp, except that the first reply mounting two or more parts leaves the
    last one out (as `test_runtime_repair.Assembler`): a plan that a repair round fixes."""

    name = "flawed"

    def __init__(self, kb: ir.KnowledgeBase) -> None:
        self.offline = create_llm("offline", context=ProblemContext.named(kb, "desk_lamp"))
        self.faulty = True

    async def complete(self, request: Request) -> Reply:
        prompt = request.messages[0].content  # feedback and all: offline answers the node's own prompt
        value = json.loads((await self.offline.complete(Request((Message("user", prompt),)))).text)
        mounts = [s for s in value["subtask_sequence"] if s["action"] == "AssembleParts"]
        if self.faulty and len(mounts) >= 2:
            self.faulty = False
            value["subtask_sequence"].remove(mounts[-1])
        return Reply(json.dumps(value), "flawed")

    async def aclose(self) -> None:
        return None


@pytest.mark.extra("planners")
@pytest.mark.parametrize(
    ("spec", "problem", "calls"),
    [
        ("offline", "solar_car", 1000),
        ("noisy:offline?rate=0.5&seed=4", "solar_car", 1000),  # refused replies, repairs, failed nodes
        ("offline", "solar_car", 3),  # a bound stops the run
        ("flawed", "desk_lamp", 1000),  # a repair round reopens a subtree
    ],
)
def test_after_every_exchange_the_file_and_its_journal_read_as_the_run(
    assembly: ir.KnowledgeBase, tmp_path: Path, spec: str, problem: str, calls: int
) -> None:
    out = tmp_path / "run.json"
    run_file = RunFile(out)
    checked = []

    def progress(run: Run, status: Status) -> None:
        run_file.sync(run)
        assert journal.read(out, 200) == json.loads(run.text())  # what the whole-file save wrote
        assert Run.load(out) == run
        checked.append(len(run.exchanges) + len(run.failures))

    async def go() -> Run:
        context = ProblemContext.named(assembly, problem)
        llm = Flawed(assembly) if spec == "flawed" else create_llm(spec, context=context)
        run = start_run(context, spec)
        limits = Limits(max_calls=calls, retries=1)
        await expand_and_repair(context, run, llm, rounds=2, limits=limits, progress=progress)
        return run

    run = asyncio.run(go())
    assert checked == list(range(1, len(run.exchanges) + len(run.failures) + 1))  # one sync per call
    appended = lines(journal.journal_path(out))
    assert appended[0] == {"journal": 1, "base": appended[0]["base"]}
    assert sum(line.get("at") == ["exchanges"] for line in appended) == len(run.exchanges) - 1  # the 1st is in the base
    if calls == 3:
        assert run.stopped and [n for n, _, _ in run.walk() if n.status == "failed"]
    if spec == "flawed":
        assert run.repairs and any(line.get("at") == ["repairs"] for line in appended) and run.complete
    if spec.startswith("noisy"):
        assert any(not e.accepted for e in run.exchanges)
    run_file.close(run)
    assert out.read_text(encoding="utf-8") == run.text()  # compacted: the file the whole-file save wrote
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.json"]


def test_each_sync_appends_only_what_the_exchange_added(tmp_path: Path) -> None:
    out = tmp_path / "run.json"
    run = a_run(200)
    run_file = RunFile(out)
    run_file.sync(run)
    base = out.read_bytes()
    node = run.tree[0].children[150]
    node.status, node.children = "expanded", [TaskNode(task="Leaf", status="leaf")]
    run.failures.append(Failure(node="R/151:T", attempt=1, messages=[{"role": "user", "content": "x"}], error="no"))
    run.stopped.append("a bound was hit")
    run_file.sync(run)
    assert out.read_bytes() == base  # the file is written once
    _, failure, stopped, changed = lines(journal.journal_path(out))
    assert failure == {"op": "append", "at": ["failures"], "value": json.loads(run.failures[0].model_dump_json())}
    assert stopped == {"op": "set", "at": ["stopped"], "value": ["a bound was hit"]}
    assert changed == {"op": "set", "at": ["tree", 0, "children", 150], "value": json.loads(node.model_dump_json())}
    assert Run.load(out) == run


def test_locate_finds_a_node_by_its_tree_path() -> None:
    run = a_run(3)
    run.tree[0].children[2].children = [TaskNode(task="U"), TaskNode(task="V")]
    paths = {path: node for node, path, _ in run.walk()}
    assert locate(run, "R/3:T/2:V") == (["tree", 0, "children", 2, "children", 1], paths["R/3:T/2:V"])
    forest = Run(kb_hash="k", problem="p", llm="x", tree=[TaskNode(task="A"), TaskNode(task="B")])
    assert locate(forest, "2:B") == (["tree", 1], forest.tree[1])


def test_a_journal_gets_the_permissions_of_its_file(tmp_path: Path) -> None:
    out = tmp_path / "run.json"
    out.write_text("{}", encoding="utf-8")
    out.chmod(0o600)
    run_file = RunFile(out)
    run_file.sync(a_run())
    assert stat.S_IMODE(os.lstat(journal.journal_path(out)).st_mode) == 0o600
    assert run_file.journal is not None and fcntl.fcntl(run_file.journal.fd, fcntl.F_GETFL) & os.O_APPEND


# ----------------------------------------------------------------------------- a killed run


class Slow:
    """The loopback model: each desk-lamp node answered as `offline` answers it, the n-th request
    of a slow phase after n × `step` seconds (so that the concurrent nodes of a level finish one
    after another); it counts the requests."""

    def __init__(self, kb: ir.KnowledgeBase) -> None:
        self.offline = create_llm("offline", context=ProblemContext.named(kb, "desk_lamp"))
        self.step = 0.0
        self.count = 0
        self.lock = threading.Lock()

    def __call__(self, body: dict) -> Step:
        with self.lock:
            self.count += 1
            delay = self.step * self.count
        answer = asyncio.run(self.offline.complete(Request((Message("user", body["messages"][0]["content"]),))))
        return reply(answer.text, delay=delay)


def comparable(path: Path) -> dict[str, Any]:
    """A run file without what differs between two runs of the same plan: times, response ids, the
    order in which concurrent calls came back (exchange ids become the requests' content keys)."""
    data = json.loads(path.read_text(encoding="utf-8"))
    keys = {e["id"]: e["key"] for e in data["exchanges"]}
    for exchange in data["exchanges"]:
        del exchange["id"], exchange["started_s"], exchange["reply"]["latency_s"], exchange["reply"]["meta"]["id"]
    data["exchanges"].sort(key=lambda e: (e["node"], e["attempt"]))
    stack = list(data["tree"])
    while stack:
        node = stack.pop()
        node["exchanges"] = [keys[i] for i in node["exchanges"]]
        stack.extend(node["children"])
    return data


@pytest.mark.extra("planners")
def test_a_killed_run_resumes_from_its_journal_to_the_run_an_uninterrupted_one_makes(
    run, tmp_path: Path, assembly: ir.KnowledgeBase
) -> None:
    model = Slow(assembly)
    with OpenAIStub(respond=model) as stub:
        llm = ["--llm", "openai:m", "--base-url", stub.base_url, "--no-llm-cache"]
        assert run(*PLAN, *llm, "-o", "whole.json").exit_code == 0
        whole = model.count
        assert whole == 6 and not (tmp_path / "whole.json.journal").exists()

        model.step, model.count = 0.25, 0
        command = [sys.executable, "-m", "thinknet_dsl.cli", *PLAN, *llm, "-o", "run.json"]
        process = subprocess.Popen(command, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        try:
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and process.poll() is None:
                if (tmp_path / "run.json.journal").exists() and len(
                    journal.read(tmp_path / "run.json")["exchanges"]
                ) >= 4:
                    break
                time.sleep(0.01)
            process.send_signal(signal.SIGKILL)
            assert process.wait(10) == -signal.SIGKILL, process.stderr.read()
        finally:
            process.kill()
            process.wait()
            process.stderr.close()
        assert sorted(p.name for p in tmp_path.iterdir()) == ["run.json", "run.json.journal", "whole.json"]
        killed = Run.load(tmp_path / "run.json")
        assert 4 <= len(killed.exchanges) < whole and not killed.complete  # killed mid-level
        assert len(json.loads((tmp_path / "run.json").read_text(encoding="utf-8"))["exchanges"]) == 1  # the base

        model.step, model.count = 0.0, 0
        result = run(*PLAN, *llm, "-o", "run.json", "--resume")
    assert result.exit_code == 0, result.output
    assert model.count == whole - len(killed.exchanges)  # no finished call was made again
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.json", "whole.json"]  # compacted
    assert comparable(tmp_path / "run.json") == comparable(tmp_path / "whole.json")


# ----------------------------------------------------------------------------- what a kill leaves


def killed_run(tmp_path: Path) -> tuple[Path, Run]:
    """A run file and a journal, as a run killed after three exchanges leaves them."""
    out = tmp_path / "run.json"
    run = a_run(3)
    run_file = RunFile(out)
    run_file.sync(run)
    for i, node in enumerate(run.tree[0].children[:2]):
        run.exchanges.append(
            Exchange(id=i, node=f"R/{i + 1}:T", attempt=1, key=f"k{i}", messages=[], reply=Reply("{}", "m"))
        )
        node.status, node.exchanges = "expanded", [i]
        run_file.sync(run)
    return out, run


def test_a_cut_last_line_is_ignored_with_a_warning(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    out, _ = killed_run(tmp_path)
    path = journal.journal_path(out)
    whole = path.read_bytes()
    before_last = whole[: whole.rstrip(b"\n").rfind(b"\n") + 1]
    path.write_bytes(whole[:-25])  # the kill came while the last change was being written
    caplog.set_level(logging.WARNING, logger="thinknet_dsl.base.journal")
    loaded = Run.load(out)
    assert "run.json.journal:5: the journal's last line is cut short" in caplog.text and "it is ignored" in caplog.text
    path.write_bytes(before_last)
    assert loaded == Run.load(out)  # as if the cut line had not been written
    assert [e.id for e in loaded.exchanges] == [0, 1] and loaded.tree[0].children[1].status == "pending"


def test_a_journal_of_an_earlier_file_is_ignored_with_a_warning(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    out, run = killed_run(tmp_path)
    run.save(out)  # as a compaction whose journal could not be removed leaves it
    caplog.set_level(logging.WARNING, logger="thinknet_dsl.base.journal")
    run.exchanges.clear()
    run.save(out)
    assert Run.load(out).exchanges == []  # the journal's exchanges are not applied again
    assert "continues an earlier version of" in caplog.text


@pytest.mark.parametrize(
    ("line", "message"),
    [
        (
            '{"op": "append", "at": ["exchanges"], "value": [}\n',
            "run.json.journal:3:49: the run file's journal is not JSON",
        ),
        (
            '{"op": "set", "at": ["tree", 0, "children", 9], "value": 1}\n',
            "run.json.journal:3: the run file's journal does not fit the file: it has no `$.tree[0].children[9]`",
        ),
        ('{"op": "append", "at": ["problem"], "value": 1}\n', "does not fit the file: `$.problem` is not a list there"),
        ('{"op": "drop", "at": ["tree"]}\n', "run.json.journal:3: the run file's journal is not a change"),
        ('{"op": "set", "at": [], "value": 1}\n', "`at` must be a list of object keys and list indexes"),
        (
            '{"op": "set", "at": ["tree", 0, "parameters"], "value": ' + "[" * 198 + "]" * 198 + "}\n",
            "run.json.journal:3: the run file's journal exceeds a limit: its value would nest 201 levels deep",
        ),
    ],
)
def test_a_broken_journal_line_is_an_error_naming_its_line(tmp_path: Path, line: str, message: str) -> None:
    out, _ = killed_run(tmp_path)
    path = journal.journal_path(out)
    kept = path.read_text(encoding="utf-8").splitlines(keepends=True)
    path.write_text("".join([*kept[:2], line, *kept[2:]]), encoding="utf-8")
    with pytest.raises(RunFileError) as raised:
        Run.load(out)
    assert str(raised.value).startswith(str(path)) and message in str(raised.value)


def test_a_journal_without_its_header_is_an_error(tmp_path: Path) -> None:
    out, _ = killed_run(tmp_path)
    path = journal.journal_path(out)
    path.write_text('{"op": "set", "at": ["llm"], "value": "x"}\n', encoding="utf-8")
    with pytest.raises(RunFileError, match=r"run\.json\.journal:1: the run file's journal is not a journal"):
        Run.load(out)


def test_every_reader_applies_a_left_journal(tmp_path: Path) -> None:
    out, _ = killed_run(tmp_path)
    replay = Replay(out)  # `replay:run.json`
    assert repr(replay).endswith("2 exchanges)")
    plan, problems = read_plan(out)  # `tnetc verify run.json`, `tnetc simulate`, `tnetc test`
    assert problems == [] and plan is not None
    assert [n.task for n in plan.roots[0].children] == ["T", "T", "T"]
    journal.journal_path(out).write_text("{", encoding="utf-8")  # cut: only the header was begun
    assert repr(Replay(out)).endswith("0 exchanges)")


def test_a_broken_journal_is_a_located_finding_of_the_plan_reader(tmp_path: Path) -> None:
    out, _ = killed_run(tmp_path)
    with journal.journal_path(out).open("a", encoding="utf-8") as appended:
        appended.write("nonsense\n")
    plan, problems = read_plan(out)
    assert plan is None and [p.code for p in problems] == ["TN708"]
    assert problems[0].message.startswith(f"{journal.journal_path(out)}:6:1: the plan file's journal is not JSON")


# ----------------------------------------------------------------------------- planted paths


def test_plan_refuses_a_symlinked_journal_before_any_work(run, tmp_path: Path) -> None:
    target = tmp_path / "target.txt"
    target.write_text("precious\n", encoding="utf-8")
    (tmp_path / "run.json.journal").symlink_to(target.name)
    result = run(*PLAN, "-o", "run.json")
    assert result.exit_code == 2 and result.stdout == ""
    assert "cannot write `run.json.journal`: it is a symbolic link; remove it or choose another output path" in (
        result.stderr
    )
    assert target.read_text(encoding="utf-8") == "precious\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.json.journal", "target.txt"]


def test_a_journal_planted_as_a_link_mid_run_is_refused_not_followed(tmp_path: Path) -> None:
    target = tmp_path / "target.txt"
    target.write_text("precious\n", encoding="utf-8")
    out = tmp_path / "run.json"
    out.write_text("{}", encoding="utf-8")
    journal.journal_path(out).symlink_to(target.name)
    with pytest.raises(RunFileError, match=r"cannot write `.*run\.json\.journal`: it is a symbolic link"):
        RunFile(out).sync(a_run())
    with pytest.raises(
        RunFileError, match=r"run\.json\.journal: cannot read the run file's journal \(it is a symbolic link"
    ):
        Run.load(out)
    assert target.read_text(encoding="utf-8") == "precious\n"


def test_a_journal_path_that_is_a_fifo_is_refused_without_blocking(tmp_path: Path) -> None:
    out, _ = killed_run(tmp_path)
    path = journal.journal_path(out)
    path.unlink()
    os.mkfifo(path)
    with pytest.raises(RunFileError, match=r"cannot read the run file's journal \(it is a FIFO"):
        Run.load(out)
    with pytest.raises(RunFileError, match=r"cannot write `.*run\.json\.journal`: it is a FIFO"):
        RunFile(out).close(a_run())


@pytest.mark.extra("planners")
def test_a_journal_that_cannot_be_appended_to_ends_the_run_cleanly(
    run, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def full(self: journal.Journal, lines: Any) -> None:
        raise OSError(28, "No space left on device", str(self.path))

    monkeypatch.setattr(journal.Journal, "append", full)
    result = run(*PLAN, "-o", "run.json")
    assert result.exit_code == 1 and "Traceback" not in result.output
    assert "cannot write `run.json.journal`: No space left on device" in result.stderr
    assert "(the run so far is saved in `run.json`)" in result.stderr
    assert Run.load(tmp_path / "run.json").exchanges and sorted(p.name for p in tmp_path.iterdir()) == ["run.json"]


def test_a_second_writer_never_removes_the_journal_of_another(tmp_path: Path) -> None:
    out = tmp_path / "run.json"
    first, second = RunFile(out), RunFile(out)
    first.sync(a_run())
    second.sync(a_run(4))  # its journal replaces the first one's
    first.close(a_run())
    assert journal.journal_path(out).exists()  # the second's, still in use
    second.close(a_run(4))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.json"] and len(Run.load(out).tree[0].children) == 4
