"""Bounded JSON readers (issue 11, items 4 and 7): plan, run, replay and knowledge-base files.

Special files are refused at once; sizes, nesting and integer digits are bounded; bytes that are
not UTF-8 are located; lone surrogates are mended where the JSON enters. Each hostile file gets
the reader's own located error, never a traceback; a fuzz test holds every reader to that.
"""

from __future__ import annotations

import asyncio
import copy
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner, Result
from conftest import need_extra
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from thinknet_dsl.backends.thinknet_json import read_thinknet_json
from thinknet_dsl.cli import main
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.llm import LLMConfigError
from thinknet_dsl.llm.replay import Replay
from thinknet_dsl.runtime.tree import Run, RunFileError
from thinknet_dsl.syntax.format import format_module
from thinknet_dsl.verify.plan import PlanFile, parse_plan, read_plan

ROOT = Path(__file__).parent.parent.parent
ASSEMBLY = ROOT / "examples" / "assembly.tnet"
LAMP = ["--no-cache", str(ASSEMBLY), "--problem", "desk_lamp"]
KB_JSON = {
    "Tidy": {
        "isFunc": False,
        "isPlanner": True,
        "rules": {
            "action_description": "tidy the room",
            "possible_subtasks": ["Go"],
            "subtask_descriptions": ["Go-walk there"],
            "possible_subtask_sequences": [["Go", "Go"]],
        },
        "parameters": [{"name": "room", "type": "str", "description": "which"}],
        "planner": "planner_Tidy",
        "function": "none",
    },
    "Go": {
        "isFunc": True,
        "isPlanner": False,
        "rules": {"action_description": "go", "possible_subtasks": [], "subtask_descriptions": []},
        "parameters": [{"name": "to", "type": "List[str]", "description": "where"}],
        "function": "base.go",
    },
}
PLAN_JSON = {
    "subtask_sequence": [{"action": "PickPart", "parameters": {"part": "wire", "n": [1, {"a": None}]}}],
    "tree": {"task": "LOAD", "parameters": {}, "children": [{"action": "PickPart", "parameters": {"part": "wire"}}]},
}


def nested(depth: int) -> str:
    return "[" * depth + "]" * depth


def deep_value(depth: int) -> list:
    value: list = []
    for _ in range(depth - 1):
        value = [value]
    return value


@pytest.fixture
def run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """`tnetc ARGS` in-process, in `tmp_path`; an exception that escapes fails the test."""
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()
    return lambda *args: runner.invoke(main, [str(a) for a in args], catch_exceptions=False)


def tnetc(cwd: Path, *args: object) -> subprocess.CompletedProcess[str]:
    """`tnetc ARGS` in a subprocess, for special files: a regression would hang or fill memory."""
    command = ["prlimit", "--as=2000000000", sys.executable, "-m", "thinknet_dsl.cli", *map(str, args)]
    return subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=60, check=False)


def clean(result: Result | subprocess.CompletedProcess[str], code: int, *says: str) -> str:
    """Assert exit `code`, no traceback, and each of `says` in the output; return the output."""
    output = result.stdout + result.stderr
    exit_code = result.returncode if isinstance(result, subprocess.CompletedProcess) else result.exit_code
    assert exit_code == code and "Traceback" not in output, output[-2000:]
    for text in says:
        assert text in output, output[-2000:]
    return output


@pytest.fixture
def fifo(tmp_path: Path) -> Path:
    path = tmp_path / "fifo.json"
    os.mkfifo(path)
    return path


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """A finished offline run of the desk lamp, as JSON."""
    need_extra("planners")
    folder = tmp_path_factory.mktemp("recorded")
    with pytest.MonkeyPatch.context() as patch:  # elsewhere than the tests' folders: the same knowledge-base hash
        patch.chdir(folder)
        result = CliRunner().invoke(main, ["plan", *LAMP], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    return json.loads((folder / "run.json").read_text(encoding="utf-8"))


def write(path: Path, content: str | bytes | object) -> Path:
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content if isinstance(content, str) else json.dumps(content), encoding="utf-8")
    return path


# ------------------------------------------------------------ plan files (`tnetc verify`, `tnetc simulate`)


PLAN_READERS = pytest.mark.parametrize("command", ["verify", "simulate"])


@PLAN_READERS
def test_a_special_plan_file_is_refused_at_once(tmp_path: Path, fifo: Path, command: str) -> None:
    clean(tnetc(tmp_path, command, *LAMP, fifo), 2, f"cannot read plan file `{fifo}`: it is a FIFO")
    clean(tnetc(tmp_path, command, *LAMP, "/dev/zero"), 2, "cannot read plan file `/dev/zero`: it is a character")


@pytest.mark.parametrize(
    ("content", "says"),
    [
        ('{"subtask_sequence": ' + nested(20_000) + "}", "exceeds a limit: nested deeper than 20000 levels"),
        ('{"subtask_sequence": [' + "9" * 5000 + "]}", "exceeds a limit: an integer has 5,000 digits (at most 100)"),
        (
            '{"subtask_sequence": [{"action": "PickPart", "parameters": {"x": ' + nested(900) + "}}]}",
            "at $.subtask_sequence[0].parameters.x: a parameter value nests lists and objects deeper than 128 levels",
        ),
        (
            b'{"subtask_sequence": [{"action": "Caf\xe9"}]}',
            "plan.json:1:38: TN708 [error] `plan.json` is not UTF-8 text",
        ),
    ],
    ids=["nested-20000", "integer-5000-digits", "parameter-900-deep", "not-utf8"],
)
@PLAN_READERS
def test_a_hostile_plan_file_is_reported_at_its_place(
    run, tmp_path: Path, content: str | bytes, says: str, command: str
) -> None:
    write(tmp_path / "plan.json", content)
    clean(run(command, *LAMP, "plan.json"), 2, says)


def test_a_plan_file_with_lone_surrogates_is_verified_and_printed(run, tmp_path: Path) -> None:
    write(
        tmp_path / "plan.json",
        '{"subtask_sequence": [{"action": "Pick\\ud83d", "parameters": {"p\\udc00": "\\ud800"}}]}',
    )
    clean(run("verify", *LAMP, "plan.json"), 1, "Pick\ufffd")
    result = run("verify", *LAMP, "plan.json", "--json")
    clean(result, 1)
    report = json.loads(result.stdout)
    assert report["valid"] is False and report["steps"] == 1 and "Pick\ufffd" in result.stdout


def test_a_deep_tree_is_still_read() -> None:
    deep = '{"task": "T", "children": [' * 5000 + '{"action": "A"}' + "]}" * 5000
    plan, diagnostics = parse_plan('{"tree": ' + deep + "}", "deep.json")
    assert diagnostics == [] and [s.action for s in plan.flat()] == ["A"]


# ------------------------------------------------------------------- run files (`tnetc plan --resume`, `Run.load`)


def test_run_load_refuses_a_fifo_at_once(fifo: Path) -> None:
    with pytest.raises(
        RunFileError, match=r"fifo\.json: cannot read the run file \(it is a FIFO, not a regular file\)"
    ):
        Run.load(fifo)


def with_parameter(run: dict[str, Any], value: object) -> bytes:
    damaged = copy.deepcopy(run)
    damaged["tree"][0]["parameters"]["x"] = value
    return json.dumps(damaged).encode("utf-8")


HOSTILE_RUNS = {  # name: (the recorded run made hostile, what the error says)
    "nested": (lambda r: json.dumps({**r, "allocation": [deep_value(300)]}).encode(), "nested deeper than 200 levels"),
    "parameters-900-deep": (lambda r: with_parameter(r, deep_value(900)), "the run file exceeds a limit: nested"),
    "parameter-150-deep": (lambda r: with_parameter(r, deep_value(150)), "node `LOAD`: the value of `x` nests deeper"),
    "not-utf8": (lambda r: json.dumps(r).encode().replace(b"desk_lamp", b"desk_l\xe1mp", 1), "is not UTF-8 text"),
    "integer": (
        lambda r: with_parameter(r, 0).replace(b'"x": 0', b'"x": ' + b"7" * 5000),
        "an integer has 5,000 digits",
    ),
}


@pytest.mark.parametrize("name", HOSTILE_RUNS)
def test_resume_reports_a_hostile_run_file(run, tmp_path: Path, recorded: dict[str, Any], name: str) -> None:
    make, says = HOSTILE_RUNS[name]
    write(tmp_path / "run.json", make(recorded))
    before = (tmp_path / "run.json").read_bytes()
    output = clean(run("plan", *LAMP, "--resume"), 2, says)
    assert "run.json" in output and (tmp_path / "run.json").read_bytes() == before  # left as it was


def test_a_run_file_with_lone_surrogates_resumes_and_saves(run, tmp_path: Path, recorded: dict[str, Any]) -> None:
    damaged = copy.deepcopy(recorded)
    damaged["exchanges"][0]["notes"] = ["\ud83d lone", "\udc00"]
    write(tmp_path / "run.json", json.dumps(damaged))  # ASCII, with the surrogates escaped
    clean(run("plan", *LAMP, "--resume", "--show", "json"), 0)
    saved = (tmp_path / "run.json").read_bytes().decode("utf-8")  # strict: the run file is UTF-8
    notes = json.loads(saved)["exchanges"][0]["notes"]  # plain strings of an old run file, saved as remarks
    assert [note["message"] for note in notes] == ["\ufffd lone", "\ufffd"]


# ----------------------------------------------------------------------------- replay files (`--llm replay:`)


def test_replay_refuses_a_special_file_at_once(tmp_path: Path, fifo: Path) -> None:
    clean(tnetc(tmp_path, "plan", *LAMP, "--llm", f"replay:{fifo}"), 2, "cannot read the replay file (it is a FIFO")
    clean(tnetc(tmp_path, "plan", *LAMP, "--llm", "replay:/dev/zero"), 2, "(it is a character device")


WRONG_TYPES = [
    ("usage", {"prompt_tokens": "many"}, "at `reply.usage.prompt_tokens`: Input should be a valid integer"),
    ("meta", "not an object", "at `reply.meta`: Input should be a valid dictionary"),
    ("text", 5, "at `reply.text`: Input should be a valid string"),
    ("model", None, "at `reply.model`: Input should be a valid string"),
]


@pytest.mark.parametrize(("field", "value", "says"), WRONG_TYPES, ids=[w[0] for w in WRONG_TYPES])
def test_replay_entries_of_the_wrong_types_are_located(
    run, tmp_path: Path, recorded: dict[str, Any], field: str, value: object, says: str
) -> None:
    damaged = copy.deepcopy(recorded)
    damaged["exchanges"][2]["reply"][field] = value
    write(tmp_path / "replay.json", damaged)
    clean(run("plan", *LAMP, "--llm", "replay:replay.json"), 2, 'replay.json: exchange 2 needs a "key"', says)
    assert not (tmp_path / "run.json").exists()


@pytest.mark.parametrize(
    "entry", ["a string", 7, {"key": 1, "reply": {}}, {"key": "k", "reply": []}], ids=["str", "int", "key", "reply"]
)
def test_replay_entries_that_are_not_exchanges_are_located(run, tmp_path: Path, entry: object) -> None:
    write(tmp_path / "replay.json", {"exchanges": [entry]})
    clean(run("plan", *LAMP, "--llm", "replay:replay.json"), 2, "exchange 0 needs a")


def test_a_recorded_node_of_the_wrong_type_is_ignored(run, tmp_path: Path, recorded: dict[str, Any]) -> None:
    damaged = copy.deepcopy(recorded)
    for exchange in damaged["exchanges"]:
        exchange["request"] = {"node": ["not", "a", "name"]}
    write(tmp_path / "replay.json", damaged)
    clean(run("plan", *LAMP, "--llm", "replay:replay.json"), 0, "is valid for problem `desk_lamp`")


def test_a_nested_replay_file_is_refused(run, tmp_path: Path) -> None:
    write(tmp_path / "replay.json", '{"exchanges": ' + nested(5000) + "}")
    clean(run("plan", *LAMP, "--llm", "replay:replay.json"), 2, "the replay file exceeds a limit: nested deeper")


# ------------------------------------------------------------------- the paper's knowledge base (`tnetc import`)


def test_import_refuses_a_special_file_at_once(tmp_path: Path, fifo: Path) -> None:
    clean(tnetc(tmp_path, "import", fifo, "-o", "kb.tnet"), 2, "TN001", "it is a FIFO, not a regular file")
    clean(tnetc(tmp_path, "import", "/dev/zero", "-o", "kb.tnet"), 2, "it is a character device")
    assert not (tmp_path / "kb.tnet").exists()


@pytest.mark.parametrize(
    ("content", "code", "says"),
    [
        ('{"Tidy": ' + nested(20_000) + "}", 1, "TN007 [error] `kb.json` exceeds a limit: nested deeper than 128"),
        ('{"Tidy": {"isFunc": ' + "7" * 5000 + "}}", 1, "exceeds a limit: an integer has 5,000 digits"),
        (b'{"Caf\xe9": {}}', 1, "kb.json:1:6: TN001 [error] this file is not valid UTF-8 text"),
    ],
    ids=["nested-20000", "integer-5000-digits", "not-utf8"],
)
def test_import_reports_a_hostile_file(run, tmp_path: Path, content: str | bytes, code: int, says: str) -> None:
    write(tmp_path / "kb.json", content)
    clean(run("import", "kb.json", "-o", "kb.tnet"), code, says, "nothing was written")
    assert not (tmp_path / "kb.tnet").exists()


def test_import_mends_lone_surrogates_and_bounds_nested_types(run, tmp_path: Path) -> None:
    kb = copy.deepcopy(KB_JSON)
    kb["Go"]["rules"]["action_description"] = "go \ud83d"
    kb["Go"]["parameters"].append(
        {"name": "deep", "type": "List[" * 5000 + "str" + "]" * 5000, "description": "\udc00"}
    )
    write(tmp_path / "kb.json", json.dumps(kb))
    clean(run("import", "kb.json", "-o", "kb.tnet"), 0, "TN006", "nests `List[...]` more than 16 deep")
    text = (tmp_path / "kb.tnet").read_bytes().decode("utf-8")  # strict
    assert "/// go \ufffd" in text and 'deep: text "\ufffd"' in text and "to: list[text]" in text


# ----------------------------------------------------------------------------- fuzz: every reader, any input

CHARACTERS = st.sampled_from(["\ud83d", "\udc00", "\x00", "\u2028"]) | st.characters(exclude_categories=())
JSON = st.recursive(
    st.none()
    | st.booleans()
    | st.integers()
    | st.sampled_from([10**150, -(10**101), 1e308])  # integers over the digit bound
    | st.floats(allow_nan=False)
    | st.text(CHARACTERS, max_size=6),  # lone surrogates included
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=8,
)
HOSTILE_VALUES = st.sampled_from(["\ud83d", {"\udc00": 1}, 10**150, 1e308, "x" * 10_000]) | st.builds(
    deep_value,
    st.integers(100, 300),  # past the bounds of values (128) and of run files (200)
)
HOSTILE = [b"[" * 300, b"{" * 300, b"9" * 200, b"\xff", b"\xe9", b'"\\ud83d"', b"\\udc00", b"\x00", b"]}", b",", b'"']


def places(value: Any, prefix: tuple = ()) -> list[tuple]:
    items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else []
    return [prefix] + [p for key, child in items for p in places(child, (*prefix, key))]


def replaced(seed: Any, edits: list[tuple[tuple, Any]]) -> Any:
    """`seed` with the value at each place replaced (a place an earlier edit removed is skipped)."""
    copied = copy.deepcopy(seed)
    for place, value in edits:
        if not place:
            return value
        try:
            parent = copied
            for key in place[:-1]:
                parent = parent[key]
            parent[place[-1]] = copy.deepcopy(value)  # never a value shared with another edit
        except (KeyError, IndexError, TypeError):
            continue
    return copied


def inputs(seed: Any) -> st.SearchStrategy[bytes]:
    """Arbitrary JSON; `seed` with one value replaced by arbitrary or hostile JSON; `seed`'s bytes mutated."""
    text = json.dumps(seed).encode("utf-8")
    mutation = st.tuples(
        st.integers(0, len(text)), st.integers(0, 8), st.sampled_from(HOSTILE) | st.binary(min_size=1, max_size=4)
    )

    def mutate(edits: list[tuple[int, int, bytes]]) -> bytes:
        data = text
        for at, cut, insert in edits:
            data = data[:at] + insert + data[at + cut :]
        return data

    edits = st.lists(st.tuples(st.sampled_from(places(seed)), JSON | HOSTILE_VALUES), min_size=1, max_size=6)
    return st.one_of(
        JSON.map(lambda v: json.dumps(v).encode("utf-8")),
        st.builds(replaced, st.just(seed), edits).map(lambda v: json.dumps(v).encode("utf-8")),
        st.lists(mutation, min_size=1, max_size=4).map(mutate),
    )


FUZZ = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@pytest.fixture(scope="module")
def scratch(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


def usable(plan: PlanFile | None, diagnostics: list[Diagnostic]) -> None:
    """A plan whose every step can be shown and written as UTF-8, or TN708 diagnostics saying why not."""
    assert (plan is None) == bool(diagnostics) and all(d.code == "TN708" for d in diagnostics)
    if plan is not None:
        shown = [str(step) for step in plan.flat()] + [json.dumps(step.as_json()) for step in plan.flat()]
        "".join(shown).encode("utf-8")


@FUZZ
@given(inputs(PLAN_JSON))
def test_fuzz_plan_files_give_a_plan_or_located_diagnostics(data: bytes) -> None:
    usable(*parse_plan(data, "plan.json"))


def test_fuzz_plan_files_on_disk(scratch: Path) -> None:
    @FUZZ
    @given(inputs(PLAN_JSON))
    def check(data: bytes) -> None:
        usable(*read_plan(write(scratch / "plan.json", data)))

    check()


def test_fuzz_run_files_give_a_run_that_saves_or_a_run_file_error(scratch: Path, recorded: dict[str, Any]) -> None:
    @FUZZ
    @given(inputs(recorded))
    def check(data: bytes) -> None:
        try:
            loaded = Run.load(write(scratch / "run.json", data))
        except RunFileError as error:
            assert "run.json" in str(error)
            return
        loaded.save(scratch / "again.json")  # every run read can be written again, and read back
        assert Run.load(scratch / "again.json").model_dump(exclude={"tree", "allocation"}) == loaded.model_dump(
            exclude={"tree", "allocation"}  # (a parameter `Infinity`, which `json` reads, is written `null`)
        )

    check()


def test_fuzz_replay_files_give_replies_or_a_configuration_error(scratch: Path, recorded: dict[str, Any]) -> None:
    @FUZZ
    @given(inputs(recorded))
    def check(data: bytes) -> None:
        try:
            replay = Replay(write(scratch / "replay.json", data))
        except LLMConfigError as error:
            assert "replay.json" in str(error)
            return
        for answers in replay._answers.values():
            for reply in answers:
                assert isinstance(reply.text, str) and isinstance(reply.model, str) and isinstance(reply.meta, dict)
                assert isinstance(reply.usage.prompt_tokens, int) and isinstance(reply.usage.completion_tokens, int)
        asyncio.run(replay.aclose())

    check()


def test_fuzz_knowledge_bases_import_or_give_diagnostics(scratch: Path) -> None:
    @FUZZ
    @given(inputs(KB_JSON))
    def check(data: bytes) -> None:
        module, diagnostics = read_thinknet_json(write(scratch / "kb.json", data))
        assert all(d.code in {"TN001", "TN006", "TN007"} for d in diagnostics)
        if module is not None:
            format_module(module).encode("utf-8")  # what `tnetc import` writes

    check()
