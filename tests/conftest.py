"""Shared fixtures: tools the tests drive (Node packages of tests/node/, Vim) and the extras of
pyproject.toml, installed by `.ci/run`; without them a test is skipped here and fails in CI."""

from __future__ import annotations

import functools
import os
import shutil
import tomllib
from collections.abc import Iterable
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path

import pytest
from hypothesis import settings
from packaging.requirements import Requirement

# Before dm_control is first imported: no test renders in this process (the rendering test runs
# `tnetc simulate` in a subprocess with MUJOCO_GL=egl).
os.environ.setdefault("MUJOCO_GL", "disable")

# Property tests explore new random examples on every local run; in CI they replay a fixed
# sequence, so that a submission's result does not depend on the draw (a found failure becomes an
# `@example` of its test).
settings.register_profile("ci", derandomize=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

NODE_TOOLS = Path(__file__).parent / "node"

#: `python -c MEASURED COMMAND...` runs COMMAND and reports its peak memory (KiB) as the last line
#: of standard error. The measuring parent keeps the forking pytest's own memory out of the figure
#: (Linux keeps a process's pre-exec peak in its ru_maxrss).
MEASURED = (
    "import resource, subprocess, sys; code = subprocess.call(sys.argv[1:]); "
    "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, file=sys.stderr); sys.exit(code)"
)
PYPROJECT = Path(__file__).parent.parent / "pyproject.toml"


@pytest.fixture(autouse=True)
def own_user_cache(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A fresh `XDG_CACHE_HOME` for every test (and the commands it runs), so that no test reads
    or writes the user's real cache or key; `TNETC_CACHE_DIR` is unset for the same reason."""
    folder = tmp_path_factory.mktemp("xdg")
    monkeypatch.setenv("XDG_CACHE_HOME", str(folder))
    monkeypatch.delenv("TNETC_CACHE_DIR", raising=False)
    return folder


def in_ci() -> bool:
    """Whether this is CI (CI=true), where `.ci/run` installs every tool and extra."""
    return bool(os.environ.get("CI"))


def missing(message: str) -> None:
    """A tool a test needs is not installed: skip here, fail in CI, where `.ci/run` installs it."""
    __tracebackhide__ = True  # reported at the test or module that needs it
    if in_ci():
        pytest.fail(message)
    pytest.skip(message, allow_module_level=True)


def need(*programs: str) -> None:
    """Skip (fail in CI) unless every program is on PATH."""
    __tracebackhide__ = True
    absent = [p for p in programs if not shutil.which(p)]
    if absent:
        missing(f"not on PATH: {', '.join(absent)} (`.ci/run` installs them)")


@functools.cache
def not_installed(extra: str) -> tuple[str, ...]:
    """The distributions that `extra` of pyproject.toml lists and that are not installed."""
    listed = tomllib.loads(PYPROJECT.read_text(encoding="utf-8"))["project"]["optional-dependencies"][extra]
    absent = []
    for name in (Requirement(line).name for line in listed):
        try:
            distribution(name)
        except PackageNotFoundError:
            absent.append(name)
    return tuple(absent)


def lacking(extras: Iterable[str]) -> str | None:
    """What to install for the extras that are not installed, or None if all are."""
    absent = [extra for extra in dict.fromkeys(extras) if not_installed(extra)]
    if not absent:
        return None
    named = " and ".join(f"`{extra}`" for extra in absent) + (" extras" if len(absent) > 1 else " extra")
    names = ", ".join(name for extra in absent for name in not_installed(extra))
    return f"needs the {named}: pip install 'thinknet-dsl[{','.join(absent)}]' (not installed: {names})"


def need_extra(*extras: str) -> None:
    """Skip (fail in CI) unless every extra of pyproject.toml named is installed: at a module's top,
    before the imports that need them, or in a fixture. A test says `@pytest.mark.extra(...)`."""
    __tracebackhide__ = True
    if reason := lacking(extras):
        missing(reason)


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "extra(*names): needs these extras of pyproject.toml; skipped without them")


@pytest.hookimpl(tryfirst=True)  # before the skipping plugin's own (registered earlier), which then skips
def pytest_runtest_setup(item: pytest.Item) -> None:
    """A test marked `extra(...)` (or in a module whose `pytestmark` is) without those extras: skipped,
    reported at its own line, before any fixture is set up; failed in CI."""
    if reason := lacking(extra for mark in item.iter_markers("extra") for extra in mark.args):
        if in_ci():
            pytest.fail(reason)
        item.add_marker(pytest.mark.skip(reason=reason))


@pytest.fixture(scope="session")
def node_modules() -> Path:
    """tests/node/node_modules: skipped where it was not installed, a failure in CI."""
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
