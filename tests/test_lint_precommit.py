"""The pre-commit hooks of `.pre-commit-hooks.yaml`, run by pre-commit itself on a copy of the project.

`pre-commit try-repo` builds a virtual environment and pip-installs the project into it (about
15 s here), once: the second run reuses it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest
from conftest import need

ROOT = Path(__file__).parent.parent
PROJECT = ["pyproject.toml", "README.md", ".pre-commit-hooks.yaml", "thinknet_dsl", "grammar", "templates", "examples"]

pytestmark = pytest.mark.extra("dev")  # pre-commit, and the PyYAML it brings


def test_the_hooks_lint_and_format_check_tnet_files() -> None:
    import yaml

    hooks = {hook["id"]: hook for hook in yaml.safe_load((ROOT / ".pre-commit-hooks.yaml").read_text())}
    assert {name: hook["entry"] for name, hook in hooks.items()} == {
        "tnetc-lint": "tnetc lint",
        "tnetc-fmt": "tnetc fmt --check",
    }
    assert all(hook["language"] == "python" and hook["files"] == r"\.tnet$" for hook in hooks.values())


def _git(repo: Path, *args: str) -> None:
    subprocess.run(["git", *args], cwd=repo, check=True, capture_output=True)


def test_pre_commit_try_repo_runs_the_lint_hook(tmp_path: Path) -> None:
    need("pre-commit", "git")
    repo = tmp_path / "repo"
    repo.mkdir()
    for name in PROJECT:
        source = ROOT / name
        if source.is_dir():
            shutil.copytree(source, repo / name, ignore=shutil.ignore_patterns("__pycache__", ".tnetc_cache"))
        else:
            shutil.copy(source, repo / name)
    _git(repo, "init", "-q")
    _git(repo, "add", "-A")
    _git(repo, "-c", "user.name=test", "-c", "user.email=test@example.com", "commit", "-qm", "the project")
    (repo / "broken.tnet").write_text("task Tidy { subtasks Stwo; sequence Stwo }\n", encoding="utf-8")
    env = {**os.environ, "PRE_COMMIT_HOME": str(tmp_path / "pre-commit"), "TNETC_NO_CACHE": "1"}

    def try_repo(file: str) -> subprocess.CompletedProcess:
        command = ["pre-commit", "try-repo", ".", "tnetc-lint", "--files", file]
        return subprocess.run(command, cwd=repo, env=env, capture_output=True, text=True, timeout=600)

    clean = try_repo("examples/assembly.tnet")
    assert clean.returncode == 0, clean.stdout + clean.stderr
    assert "tnetc lint" in clean.stdout and "Passed" in clean.stdout
    broken = try_repo("broken.tnet")
    assert broken.returncode == 1, broken.stdout + broken.stderr
    assert "Failed" in broken.stdout
    assert "broken.tnet:1:22: TN201 [error] task `Tidy` uses `Stwo`" in broken.stdout
