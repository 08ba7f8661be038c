"""What a warm run reuses, and that it never changes a result.

A `tnetc check` answered from the cache loads neither pydantic, the IR's models nor the parser. A
prompt compile renders only what changed: a task word's files are made again when what they are
made from changed (its declaration, what its prompt reads, the problem, a template) or when they
were changed by hand, an unchanged file is not rewritten, a forged or malformed manifest is a
miss, and every result equals a compile without the cache.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from thinknet_dsl.base.span import Span
from thinknet_dsl.base.usercache import MAGIC, CacheFolder
from thinknet_dsl.cli import main
from thinknet_dsl.compiler import head as cache_head
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.diagnostics.codes import Severity

SHOP = """\
domain shop "A workbench."

type part
predicate ready(p: part)

/// Take one part.
action Pick(p: part "the part") { requires ready(p) effect ready(p) }
/// Put one part down.
action Place(p: part "the part") { requires ready(p) effect ready(p) }
/// Drive one screw into a part.
action Screw(p: part "the part") { requires ready(p) effect ready(p) }

/// Pick a part up and put it down elsewhere.
task Move(p: part "the part to move") {
  subtasks Pick, Place
  sequence Pick(p) Place(p)
}

/// Put a part down and fix it.
task Fix(p: part "the part to fix") {
  subtasks Place, Screw
  sequence Place(p) Screw(p)
}

/// Tighten a part.
task Tighten(p: part "the part to tighten") {
  subtasks Screw
  sequence Screw(p)
}

/// Build the product.
task Build(p: part "the base part") {
  subtasks Move, Fix, Tighten
  sequence Move(p) Fix(p) Tighten(p)
}

manager Build

problem bench {
  describe "One part on the bench."
  objects { a: part "a part"; b: part "another part" }
  goal { ready(a) }
}
"""
TASKS = ("Build", "Fix", "Move", "Tighten")
FILES = sorted([*(f"{t}.json" for t in TASKS), *(f"{t}.prompt.txt" for t in TASKS), "index.json"])


@pytest.fixture
def shop(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The working directory, holding SHOP as `shop.tnet` (and, later, `cache/` and `out/`)."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "shop.tnet").write_text(SHOP, encoding="utf-8")
    return tmp_path


def compile_prompts(*options: str, out: str = "out") -> str:
    """`tnetc compile shop.tnet` with the cache in `cache/`; its last line."""
    done = CliRunner().invoke(main, ["compile", "shop.tnet", "--cache-dir", "cache", "-o", out, *options])
    assert done.exit_code == 0, done.output
    return done.output.strip().splitlines()[-1]


def stamps(folder: Path) -> dict[str, tuple[int, int]]:
    """Each file's inode and modification time: what a rewrite changes."""
    return {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in folder.iterdir()}


def contents(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def assert_as_without_cache(*options: str) -> None:
    """`out/` holds exactly what a compile with `--no-cache` writes."""
    fresh = CliRunner().invoke(main, ["compile", "shop.tnet", "--no-cache", "-o", "fresh", *options])
    assert fresh.exit_code == 0, fresh.output
    assert contents(Path("out")) == contents(Path("fresh"))


def rewritten(before: dict[str, tuple[int, int]]) -> set[str]:
    return {name for name, stamp in stamps(Path("out")).items() if before.get(name) != stamp}


def manifest_entry() -> Path:
    (entry,) = Path("cache", "outputs").iterdir()
    return entry


# ----------------------------------------------------------------------------- tnetc check


def test_a_cached_check_loads_neither_pydantic_nor_the_ir_nor_the_parser(shop: Path) -> None:
    script = (
        "import sys\nfrom thinknet_dsl.cli import main\n"
        "try:\n    main(['check', '--cache-dir', 'cache', 'shop.tnet'])\nexcept SystemExit as done:\n"
        "    loaded = [m for m in ('pydantic', 'thinknet_dsl.model.ir', 'lark', 'jinja2') if m in sys.modules]\n"
        "    print(done.code, loaded)\n"
    )
    runs = [subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True) for _ in "12"]
    assert runs[0].stdout.startswith("0 ['pydantic', 'thinknet_dsl.model.ir', 'lark'")  # filling the cache
    assert runs[1].stdout == "0 []\n", runs[1].stderr  # answered from the cache
    assert runs[1].stderr == runs[0].stderr == "All clear: 1 file(s) checked, no problems.\n"


def test_a_head_keeps_every_field_of_a_diagnostic() -> None:
    found = [
        Diagnostic("TN201", "no `Pikc` \udcff here", Span("a/kb.tnet", 3, 7, 4, 1), Severity.WARNING, "did you mean"),
        Diagnostic("TN001", "cannot read `kb.tnet`"),
    ]
    hashes = {"a/kb.tnet": "0" * 64}
    assert cache_head.decode(cache_head.encode(hashes, found)) == (hashes, found)


@pytest.mark.parametrize(
    "row",
    [
        {"code": "TN201", "message": "m", "span": None, "severity": "fatal", "help": None},
        {"code": "TN201", "message": "m", "span": None, "severity": ["error"], "help": None},
        {"code": "TN201", "message": "m", "span": [1, 2], "severity": None, "help": None},
        {"code": "TN201", "message": "m", "span": None, "severity": None, "help": 3},
        {"code": "TN201", "message": "m", "span": None, "severity": None},
        {"code": 201, "message": "m", "span": None, "severity": None, "help": None},
        {"code": "TN201", "message": "m", "help": None, "severity": None, "span": {"file": "f", "line": True}},
        {"code": "TN201", "message": "m", "span": dict.fromkeys(Span._fields, 1), "severity": None, "help": None},
    ],
)
def test_a_head_of_another_shape_is_no_head(row: dict) -> None:
    assert cache_head.decode(json.dumps({"hashes": {}, "diagnostics": [row]}).encode()) is None


@pytest.mark.parametrize("payload", [b"[" * 100_000, b'{"hashes": {}, "diagnostics": [' * 20_000, b"\xff", b"[]"])
def test_a_head_that_is_not_a_heads_json_is_no_head(payload: bytes) -> None:
    assert cache_head.decode(payload) is None


# ----------------------------------------------------------------------------- tnetc compile -t prompt


def test_an_unchanged_compile_writes_nothing_and_reads_no_ir(shop: Path) -> None:
    assert compile_prompts() == "Wrote 9 file(s) to out."
    before = stamps(Path("out"))
    (ir,) = Path("cache").glob("*.ir.json")
    ir.unlink()  # were the IR needed, it would be resolved again, and cached again
    assert compile_prompts() == "Wrote 0 file(s) to out (9 unchanged)."
    assert stamps(Path("out")) == before and not list(Path("cache").glob("*.ir.json"))
    assert_as_without_cache()


def test_a_changed_word_remakes_exactly_the_prompts_that_read_it(shop: Path) -> None:
    compile_prompts()
    before = stamps(Path("out"))
    Path("shop.tnet").write_text(SHOP.replace("/// Put one part down.", "/// Set one part down gently."))
    assert compile_prompts() == "Wrote 4 file(s) to out (5 unchanged)."
    assert rewritten(before) == {"Move.json", "Move.prompt.txt", "Fix.json", "Fix.prompt.txt"}
    assert "Set one part down gently." in Path("out/Move.prompt.txt").read_text(encoding="utf-8")
    assert_as_without_cache()


def test_a_changed_parameter_remakes_its_task_and_the_task_that_calls_it(shop: Path) -> None:
    compile_prompts()
    before = stamps(Path("out"))
    Path("shop.tnet").write_text(SHOP.replace('"the part to tighten"', '"the part whose screw is loose"'))
    compile_prompts()
    assert rewritten(before) == {"Tighten.json", "Tighten.prompt.txt", "Build.json", "Build.prompt.txt"}
    assert_as_without_cache()


def test_moved_lines_remake_nothing(shop: Path) -> None:
    compile_prompts()
    before = stamps(Path("out"))
    Path("shop.tnet").write_text("// A comment moves every declaration down.\n\n" + SHOP)
    assert compile_prompts() == "Wrote 0 file(s) to out (9 unchanged)."
    assert rewritten(before) == set()


def test_another_problem_remakes_every_prompt_and_no_input(shop: Path) -> None:
    compile_prompts()
    before = stamps(Path("out"))
    assert compile_prompts("--problem", "bench") == "Wrote 5 file(s) to out (4 unchanged)."
    assert rewritten(before) == {*(f"{t}.prompt.txt" for t in TASKS), "index.json"}
    assert_as_without_cache("--problem", "bench")
    before = stamps(Path("out"))
    assert compile_prompts("--problem", "bench") == "Wrote 0 file(s) to out (9 unchanged)."
    assert stamps(Path("out")) == before


def test_a_changed_template_remakes_the_prompts(shop: Path) -> None:
    templates = shop / "templates"
    templates.mkdir()
    (templates / "task.j2").write_text("Task {{ task }}.\n", encoding="utf-8")
    compile_prompts("--templates", "templates")
    before = stamps(Path("out"))
    (templates / "task.j2").write_text("The task {{ task }}.\n", encoding="utf-8")
    assert compile_prompts("--templates", "templates") == "Wrote 3 file(s) to out (6 unchanged)."
    assert rewritten(before) == {"Fix.prompt.txt", "Move.prompt.txt", "Tighten.prompt.txt"}  # Build's is manager.j2
    assert Path("out/Fix.prompt.txt").read_text(encoding="utf-8") == "The task Fix.\n"
    (templates / "extra.j2").write_text("{# a template that nothing includes yet #}", encoding="utf-8")
    assert compile_prompts("--templates", "templates") == "Wrote 0 file(s) to out (9 unchanged)."
    assert_as_without_cache("--templates", "templates")


def test_an_output_changed_or_removed_by_hand_is_made_again(shop: Path) -> None:
    compile_prompts()
    before = stamps(Path("out"))
    Path("out/Fix.prompt.txt").write_text("edited by hand", encoding="utf-8")
    Path("out/Move.json").unlink()
    assert compile_prompts() == "Wrote 2 file(s) to out (7 unchanged)."
    assert rewritten(before) == {"Fix.prompt.txt", "Move.json"}
    assert_as_without_cache()


def test_no_cache_writes_every_file_and_no_manifest(shop: Path) -> None:
    compile_prompts()
    entry = manifest_entry().read_bytes()
    before = stamps(Path("out"))
    done = CliRunner().invoke(main, ["compile", "shop.tnet", "--no-cache", "-o", "out"])
    assert done.output.strip().splitlines()[-1] == "Wrote 9 file(s) to out."
    assert rewritten(before) == set(FILES) and manifest_entry().read_bytes() == entry


def test_other_targets_are_written_beside_reused_prompts(shop: Path) -> None:
    compile_prompts()
    assert compile_prompts("-t", "prompt", "-t", "schema") == "Wrote 4 file(s) to out (9 unchanged)."
    assert sorted(p.name for p in Path("out").glob("*.schema.json")) == sorted(f"{t}.schema.json" for t in TASKS)


def forge(entry: Path, how: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Rewrite the manifest `entry` to call the hand-edited `out/Fix.prompt.txt` current: unsigned,
    with a bad signature, signed by another user, or (signed by this user) in another shape."""
    body = json.loads(CacheFolder(entry.parents[1]).read(f"outputs/{entry.name}"))
    info = os.lstat("out/Fix.prompt.txt")
    body["files"]["Fix.prompt.txt"][1:] = [info.st_ino, info.st_size, info.st_mtime_ns, info.st_ctime_ns]
    payload = json.dumps(body).encode()
    if how == "unsigned":
        entry.write_bytes(payload)
    elif how == "bad signature":
        entry.write_bytes(MAGIC + b"0" * 64 + b"\n" + payload)
    else:
        if how == "malformed, signed by this user":
            payload = json.dumps({**body, "files": {"../../Fix.prompt.txt": body["files"]["Fix.prompt.txt"]}}).encode()
        with monkeypatch.context() as patch:
            if how == "signed by another user":
                patch.setenv("XDG_CACHE_HOME", str(tmp_path / "another-user"))
            CacheFolder(entry.parents[1]).write(f"outputs/{entry.name}", payload)


@pytest.mark.parametrize(
    "how", ["unsigned", "bad signature", "signed by another user", "malformed, signed by this user"]
)
def test_a_forged_or_malformed_manifest_is_a_miss(shop: Path, how: str, monkeypatch: pytest.MonkeyPatch) -> None:
    compile_prompts()
    Path("out/Fix.prompt.txt").write_text("planted", encoding="utf-8")
    forge(manifest_entry(), how, shop, monkeypatch)
    assert compile_prompts() == "Wrote 9 file(s) to out."  # nothing known: every file is made
    assert_as_without_cache()
    assert compile_prompts() == "Wrote 0 file(s) to out (9 unchanged)."  # the good manifest is back
