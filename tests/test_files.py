"""Finding `.tnet` files: `tnetc lint`, `tnetc fmt` and the language server's workspace search one
way (`thinknet_dsl.syntax.files`), and differ only where each command says so."""

from __future__ import annotations

import inspect
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from thinknet_dsl.cli import main
from thinknet_dsl.lint.discover import discover
from thinknet_dsl.lsp.workspace import workspace_files
from thinknet_dsl.syntax.files import Finder

MESSY = "type   a\n"


def write(path: Path, text: str = MESSY) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


def formatted(root: Path) -> list[Path]:
    """The files `tnetc fmt --check` reads under `root` (every file written here would change)."""
    result = CliRunner().invoke(main, ["fmt", "--check", str(root)], catch_exceptions=False)
    assert result.exit_code in (0, 1), result.output
    assert "unreadable" not in result.stderr, result.stderr
    return [Path(line.removeprefix("would reformat ")) for line in result.stdout.splitlines()]


@pytest.fixture
def tree(tmp_path: Path) -> Path:
    """Nested folders, a hidden folder, a link to a folder, a file that is no `.tnet` file."""
    root = tmp_path / "kb"
    for name in ["a.tnet", "kb/c.tnet", "kb/deep/er/b.tnet", "kb/z.tnet", ".hidden/d.tnet", "kb/notes.txt"]:
        write(root / name)
    write(root / "tnet.toml", "")  # the project root: a link to a file in it may be read
    write(tmp_path / "elsewhere" / "e.tnet")
    (root / "kb" / "linked").symlink_to(tmp_path / "elsewhere", target_is_directory=True)
    (root / "kb" / "inside").symlink_to(root / "kb" / "deep", target_is_directory=True)
    return root


def test_lint_fmt_and_the_language_server_find_the_same_files(tree: Path) -> None:
    expected = [tree / name for name in ["a.tnet", "kb/c.tnet", "kb/deep/er/b.tnet", "kb/z.tnet"]]
    assert discover([tree]) == expected
    assert formatted(tree) == expected
    assert workspace_files([tree]) == expected


def test_each_command_keeps_its_own_choices(tree: Path, tmp_path: Path) -> None:
    hidden = write(tree / "kb" / ".x.tnet")
    tool = write(tree / "node_modules" / "n.tnet")
    broken = tree / "kb" / "gone.tnet"
    broken.symlink_to(tmp_path / "nowhere.tnet")
    linked_file = tree / "kb" / "same.tnet"
    linked_file.symlink_to(tree / "a.tnet")
    found = {tree / name for name in ["a.tnet", "kb/c.tnet", "kb/deep/er/b.tnet", "kb/z.tnet"]}
    # lint: every name ending in .tnet outside hidden folders, links to files too (read or refused later)
    assert set(discover([tree])) == found | {hidden, tool, broken, linked_file}
    # fmt: regular files only, hidden ones left out
    assert set(formatted(tree)) == found | {tool, linked_file}
    # the language server: tool folders left out
    assert set(workspace_files([tree])) == found | {hidden, broken, linked_file}


def test_files_named_come_as_given_and_folders_sorted(tree: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tree)
    found = list(Finder().named([Path("kb"), Path("kb/notes.txt"), Path("missing.tnet"), Path(".")]))
    assert [p.as_posix() for p in found] == [
        "kb/c.tnet",
        "kb/deep/er/b.tnet",
        "kb/z.tnet",
        "kb/notes.txt",
        "missing.tnet",
        "a.tnet",
        "kb/c.tnet",
        "kb/deep/er/b.tnet",
        "kb/z.tnet",
    ]
    once = discover([Path("kb"), Path(".")])  # each file once, where it is first found
    assert [p.as_posix() for p in once] == ["kb/c.tnet", "kb/deep/er/b.tnet", "kb/z.tnet", "a.tnet"]


def test_a_folder_given_is_searched_even_when_hidden_or_a_link(tree: Path, tmp_path: Path) -> None:
    assert list(Finder().under(tree / ".hidden")) == [tree / ".hidden" / "d.tnet"]
    assert list(Finder().under(tree / "kb" / "linked")) == [tree / "kb" / "linked" / "e.tnet"]
    assert list(Finder().under(tree / "kb" / "notes.txt")) == []
    assert list(Finder().under(tmp_path / "missing")) == []


def test_a_deep_tree_is_walked_without_recursion(tmp_path: Path) -> None:
    deep = tmp_path
    for _ in range(200):
        deep = deep / "d"
        deep.mkdir()
    write(deep / "x.tnet")
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(len(inspect.stack()) + 100)  # fewer frames than folders
    try:
        found = list(Finder().under(tmp_path))
    finally:
        sys.setrecursionlimit(limit)
    assert found == [deep / "x.tnet"]


def test_the_language_server_takes_at_most_its_limit(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ["a.tnet", "b/c.tnet", "d.tnet"]:
        write(tmp_path / name)
    monkeypatch.setattr("thinknet_dsl.lsp.workspace.MAX_WORKSPACE_FILES", 2)
    assert workspace_files([tmp_path, tmp_path]) == [tmp_path / "a.tnet", tmp_path / "b" / "c.tnet"]
