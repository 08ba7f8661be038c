"""Shared fixtures: tools the tests drive (Node packages of tests/node/, Vim), installed by `.ci/run`."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

# Before dm_control is first imported: no test renders in this process (the rendering test runs
# `tnetc simulate` in a subprocess with MUJOCO_GL=egl).
os.environ.setdefault("MUJOCO_GL", "disable")

NODE_TOOLS = Path(__file__).parent / "node"


@pytest.fixture(autouse=True)
def own_user_cache(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A fresh `XDG_CACHE_HOME` for every test (and the commands it runs), so that no test reads
    or writes the user's real cache or key; `TNETC_CACHE_DIR` is unset for the same reason."""
    folder = tmp_path_factory.mktemp("xdg")
    monkeypatch.setenv("XDG_CACHE_HOME", str(folder))
    monkeypatch.delenv("TNETC_CACHE_DIR", raising=False)
    return folder


def missing(message: str) -> None:
    """A tool a test needs is not installed: skip here, fail in CI (CI=true), where `.ci/run` installs it."""
    if os.environ.get("CI"):
        pytest.fail(message)
    pytest.skip(message)


def need(*programs: str) -> None:
    """Skip (fail in CI) unless every program is on PATH."""
    absent = [p for p in programs if not shutil.which(p)]
    if absent:
        missing(f"not on PATH: {', '.join(absent)} (`.ci/run` installs them)")


@pytest.fixture(scope="session")
def node_modules() -> Path:
    """tests/node/node_modules: skipped where it was not installed, a failure in CI (CI=true)."""
    modules = NODE_TOOLS / "node_modules"
    if not (modules.is_dir() and shutil.which("node")):
        missing("the Node tools are not installed: run `npm ci --prefix tests/node`")
    return modules


def knowledge_base(factory: pytest.TempPathFactory, name: str, text: str):
    """`text` compiled as `NAME.tnet` in a fresh temporary folder; it must have no errors."""
    from thinknet_dsl.compiler import compile_file

    path = factory.mktemp(name) / f"{name}.tnet"
    path.write_text(text, encoding="utf-8")
    compilation = compile_file(path)
    assert compilation.ok, compilation.diagnostics
    return compilation.kb
