"""`tnetc fmt`: rewriting in place, --check, --diff, folders, standard input, broken and unreadable files."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from thinknet_dsl.cli import main
from thinknet_dsl.syntax.comments import comments

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
MESSY = "type   a   // the a type\ntype b\n\n\n\npredicate p(x:a)\n"
TIDY = "type a  // the a type\ntype b\n\npredicate p(x: a)\n"
BROKEN = "type a\ntask {\n"


@pytest.fixture
def run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()

    def invoke(*args: str, input: str | None = None):
        return runner.invoke(main, ["fmt", *args], input=input, catch_exceptions=False)

    return invoke


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


def test_rewrites_files_that_change_and_counts_them(run, tmp_path: Path) -> None:
    messy, tidy = write(tmp_path / "messy.tnet", MESSY), write(tmp_path / "tidy.tnet", TIDY)
    result = run("messy.tnet", "tidy.tnet")
    assert result.exit_code == 0, result.output
    assert messy.read_text(encoding="utf-8") == TIDY
    assert tidy.read_text(encoding="utf-8") == TIDY
    assert "1 file reformatted, 1 unchanged" in result.stderr
    assert run("messy.tnet").exit_code == 0  # idempotent: nothing left to do
    assert "0 files reformatted, 1 unchanged" in run("messy.tnet").stderr


def test_folders_are_searched_for_tnet_files_outside_hidden_folders(run, tmp_path: Path) -> None:
    nested = write(tmp_path / "kb" / "deep" / "er" / "a.tnet", MESSY)
    other = write(tmp_path / "kb" / "notes.txt", MESSY)
    hidden = write(tmp_path / "kb" / ".cache" / "b.tnet", MESSY)
    result = run("kb")
    assert result.exit_code == 0, result.output
    assert nested.read_text(encoding="utf-8") == TIDY
    assert other.read_text(encoding="utf-8") == MESSY
    assert hidden.read_text(encoding="utf-8") == MESSY


def test_check_lists_what_would_change_and_writes_nothing(run, tmp_path: Path) -> None:
    messy = write(tmp_path / "messy.tnet", MESSY)
    write(tmp_path / "tidy.tnet", TIDY)
    result = run("--check", ".")
    assert result.exit_code == 1
    assert result.stdout == "would reformat messy.tnet\n"
    assert "1 file would be reformatted, 1 unchanged" in result.stderr
    assert messy.read_text(encoding="utf-8") == MESSY
    assert run("--check", "tidy.tnet").exit_code == 0


def test_diff_prints_a_unified_diff_and_writes_nothing(run, tmp_path: Path) -> None:
    messy = write(tmp_path / "messy.tnet", MESSY)
    result = run("--diff", "messy.tnet")
    assert result.exit_code == 1
    lines = result.stdout.splitlines()
    assert lines[:2] == ["--- messy.tnet", "+++ messy.tnet"]
    assert "-type   a   // the a type" in lines and "+type a  // the a type" in lines
    assert "-predicate p(x:a)" in lines and "+predicate p(x: a)" in lines
    assert messy.read_text(encoding="utf-8") == MESSY
    assert run("--diff", write(tmp_path / "tidy.tnet", TIDY).name).stdout == ""


def test_a_file_without_a_final_newline_is_marked_in_the_diff(run, tmp_path: Path) -> None:
    write(tmp_path / "a.tnet", "type a")
    assert "-type a\n\\ No newline at end of file\n+type a\n" in run("--diff", "a.tnet").stdout


def test_a_broken_file_is_reported_with_located_diagnostics_and_left_alone(run, tmp_path: Path) -> None:
    broken, messy = write(tmp_path / "broken.tnet", BROKEN), write(tmp_path / "messy.tnet", MESSY)
    result = run(".")
    assert result.exit_code == 1
    assert "broken.tnet:2:6: TN101 [error] unexpected `{`" in result.stderr
    assert "2 | task {\n  |      ^" in result.stderr
    assert "1 with syntax errors left unchanged" in result.stderr
    assert broken.read_text(encoding="utf-8") == BROKEN
    assert messy.read_text(encoding="utf-8") == TIDY


def test_missing_and_unreadable_files_exit_2(run, tmp_path: Path) -> None:
    (tmp_path / "latin1.tnet").write_bytes("type caf\xe9".encode("latin-1"))
    result = run("missing.tnet", "latin1.tnet")
    assert result.exit_code == 2
    assert "error: cannot read missing.tnet: No such file or directory" in result.stderr
    assert "error: cannot read latin1.tnet:" in result.stderr


def test_standard_input_goes_to_standard_output(run) -> None:
    result = run("-", input=MESSY)
    assert (result.exit_code, result.stdout) == (0, TIDY)
    assert run("--check", "-", input=MESSY).exit_code == 1
    assert run("--check", "-", input=TIDY).exit_code == 0
    assert "+type a  // the a type" in run("--diff", "-", input=MESSY).stdout


def test_broken_standard_input_prints_nothing_but_its_diagnostics(run) -> None:
    result = run("-", input=BROKEN)
    assert (result.exit_code, result.stdout) == (1, "")
    assert "<stdin>:2:6: TN101" in result.stderr


def test_standard_input_with_other_paths_is_a_usage_error(run, tmp_path: Path) -> None:
    write(tmp_path / "a.tnet", MESSY)
    result = run("-", "a.tnet", input=MESSY)
    assert result.exit_code == 2
    assert (tmp_path / "a.tnet").read_text(encoding="utf-8") == MESSY


def test_formatted_examples_keep_their_comments_and_still_check(run, tmp_path: Path) -> None:
    shutil.copytree(EXAMPLES, tmp_path / "examples")
    assert run("examples").exit_code == 0
    for path in sorted(EXAMPLES.glob("*.tnet")):
        before, after = (
            path.read_text(encoding="utf-8"),
            (tmp_path / "examples" / path.name).read_text(encoding="utf-8"),
        )
        assert [c.text for c in comments(after)] == [c.text for c in comments(before)]
        checked = CliRunner().invoke(main, ["check", "--no-cache", f"examples/{path.name}"])
        assert checked.exit_code == 0, checked.output
    assert run("--check", "examples").exit_code == 0


def test_the_example_in_the_docs_is_what_fmt_prints(run) -> None:
    page = (Path(__file__).resolve().parent.parent / "docs" / "format.md").read_text(encoding="utf-8")
    before, after = re.findall(r"```tnet\n(.*?)```", page, re.DOTALL)
    result = run("-", input=before)
    assert (result.exit_code, result.stdout) == (0, after)
    assert before != after and [c.text for c in comments(before)] == [c.text for c in comments(after)]
