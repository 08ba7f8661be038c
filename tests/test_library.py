"""tnetc from Python: the entry points of `thinknet_dsl` itself."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import thinknet_dsl as tnet

EXAMPLE = Path(__file__).parent.parent / "examples" / "assembly.tnet"


def test_importing_the_package_imports_none_of_its_stages() -> None:
    code = (
        "import sys, thinknet_dsl; "
        "print(sorted(m for m in sys.modules if m.startswith(('thinknet_dsl.', 'pydantic', 'lark'))))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"


def test_compile_file_checks_and_gives_the_ir(tmp_path: Path) -> None:
    compilation = tnet.compile_file(str(EXAMPLE))
    assert compilation.ok
    assert isinstance(compilation.kb, tnet.ir.KnowledgeBase)
    assert "AssembleParts" in compilation.kb.tasks
    broken = tmp_path / "broken.tnet"
    broken.write_text("task T { subtasks Missing }\n", encoding="utf-8")
    found = tnet.compile_file(broken).diagnostics
    undefined = [d for d in found if d.code == "TN201"]
    assert isinstance(undefined[0], tnet.Diagnostic) and undefined[0].span.line == 1


def test_load_resolves_without_checking(tmp_path: Path) -> None:
    source = tmp_path / "kb.tnet"
    source.write_text("task T { subtasks Missing }\n", encoding="utf-8")
    resolution = tnet.load(source)
    assert resolution.diagnostics == [] and "T" in resolution.kb.tasks
    assert tnet.CODES["TN201"].name == "undefined-task-word"


def test_targets_emit_from_python(tmp_path: Path) -> None:
    kb = tnet.compile_file(EXAMPLE).kb
    emitted = tnet.targets()["schema"].emit(tnet.Job(kb, tmp_path))
    assert sorted(p.name for p in emitted.files) == sorted(f"{task}.schema.json" for task in kb.tasks)
    assert all(p.is_file() for p in emitted.files)


def test_unknown_names_are_attribute_errors() -> None:
    with pytest.raises(AttributeError, match="no attribute 'compile'"):
        tnet.compile  # noqa: B018
    assert dir(tnet) == sorted(tnet.__all__)
    assert all(getattr(tnet, name) is not None for name in tnet.__all__)
