"""Shared fixtures: the Node tools of tests/node/ (installed by `.ci/run` with `npm ci`)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

NODE_TOOLS = Path(__file__).parent / "node"


@pytest.fixture(scope="session")
def node_modules() -> Path:
    """tests/node/node_modules: skipped where it was not installed, a failure in CI (CI=true)."""
    modules = NODE_TOOLS / "node_modules"
    if modules.is_dir() and shutil.which("node"):
        return modules
    message = "the Node tools are not installed: run `npm ci --prefix tests/node`"
    if os.environ.get("CI"):
        pytest.fail(message)
    pytest.skip(message)
