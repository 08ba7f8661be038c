"""The import contract: imports point one way, between the parts of `thinknet_dsl` and between its
modules. Every import statement counts, lazy ones inside functions and `TYPE_CHECKING` ones too.

A *part* is a subpackage (`syntax`, `check`, ...) or a module at the package's top (`cli`,
`compiler`, ...). The package's own `__init__` is the library's front door: it may import
anything, and no module of the package imports names from it.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Callable, Iterable
from pathlib import Path

import pytest

from thinknet_dsl.check.context import components

PACKAGE = Path(__file__).parent.parent / "thinknet_dsl"
ROOT = "thinknet_dsl"


def _modules() -> dict[str, Path]:
    found = {}
    for file in PACKAGE.rglob("*.py"):
        parts = (ROOT, *file.relative_to(PACKAGE).with_suffix("").parts)
        found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = file
    return found


MODULES = _modules()


def _imported(module: str, file: Path) -> set[str]:
    """The modules of the package that `module` imports (`from a import b` counts `a.b` when `b` is
    a module, else `a`)."""
    is_package = file.name == "__init__.py"
    found: set[str] = set()
    for node in ast.walk(ast.parse(file.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = module.split(".")[: len(module.split(".")) - node.level + is_package]
                base = ".".join([*anchor, *([base] if base else [])])
            for alias in node.names:
                found.add(f"{base}.{alias.name}" if f"{base}.{alias.name}" in MODULES else base)
    return {_owner(name) for name in found if name.split(".")[0] == ROOT} - {module}


def _owner(name: str) -> str:
    """The module of the package that `name` (a module or a name in one) belongs to."""
    while name not in MODULES:
        name = name.rpartition(".")[0]
    return name


IMPORTS = {module: _imported(module, file) for module, file in MODULES.items()}


def _part(module: str) -> str:
    return module.split(".")[1] if "." in module else module


def _cycles(nodes: Iterable[str], successors: Callable[[str], Iterable[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (the checker's own algorithm, which
    finds recursion in knowledge bases)."""
    graph = {node: sorted(successors(node)) for node in nodes}
    return [sorted(component) for component in components(graph) if len(component) > 1]


def _explained(cycles: list[list[str]], edges: Callable[[str, str], list[str]]) -> str:
    lines = []
    for cycle in cycles:
        lines.append(" <-> ".join(cycle))
        lines += [f"    {edge}" for a in cycle for b in cycle if a != b for edge in edges(a, b)]
    return "\n".join(lines)


def test_the_contract_sees_lazy_relative_and_type_checking_imports(tmp_path: Path) -> None:
    source = tmp_path / "probe.py"
    source.write_text(
        "from typing import TYPE_CHECKING\n"
        "from .base import fileio\n"
        "from .model.ir import Span\n"
        "if TYPE_CHECKING:\n"
        "    from thinknet_dsl.check.context import Context\n"
        "def later():\n"
        "    import thinknet_dsl.diagnostics.render\n"
        "    from thinknet_dsl.base import limits\n",
        encoding="utf-8",
    )
    found = _imported("thinknet_dsl.probe", source)
    assert found == {
        "thinknet_dsl.base.fileio",
        "thinknet_dsl.model.ir",
        "thinknet_dsl.check.context",
        "thinknet_dsl.diagnostics.render",
        "thinknet_dsl.base.limits",
    }
    assert _cycles("abc", {"a": "b", "b": "c", "c": "a"}.__getitem__) == [["a", "b", "c"]]
    assert _cycles("abc", {"a": "b", "b": "c", "c": ""}.__getitem__) == []


def test_no_cycle_between_parts() -> None:
    parts = {_part(m) for m in MODULES if m != ROOT}
    uses = {part: set() for part in parts}
    for module, imported in IMPORTS.items():
        if module != ROOT:
            uses[_part(module)].update(_part(i) for i in imported if i != ROOT and _part(i) != _part(module))

    def edges(a: str, b: str) -> list[str]:
        return [
            f"{m} -> {i}"
            for m, imported in IMPORTS.items()
            if m != ROOT and _part(m) == a
            for i in sorted(imported)
            if i != ROOT and _part(i) == b
        ]

    cycles = _cycles(sorted(parts), uses.__getitem__)
    assert not cycles, "parts of thinknet_dsl import each other:\n" + _explained(cycles, edges)


def test_no_cycle_between_modules() -> None:
    cycles = _cycles(sorted(MODULES), IMPORTS.__getitem__)

    def edges(a: str, b: str) -> list[str]:
        return [f"{a} -> {b}"] if b in IMPORTS[a] else []

    assert not cycles, "modules of thinknet_dsl import each other:\n" + _explained(cycles, edges)


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m != ROOT))
def test_no_module_imports_the_front_door(module: str) -> None:
    assert ROOT not in IMPORTS[module], f"{module} imports names from thinknet_dsl/__init__.py"


ARCHITECTURE = PACKAGE.parent / "docs" / "architecture.md"


def _layers() -> list[set[str]]:
    """The layers of docs/architecture.md's import rule, bottom first."""
    text = ARCHITECTURE.read_text(encoding="utf-8")
    block = text.split("## The import rule", 1)[1].split("```text\n", 1)[1].split("```", 1)[0]
    return [set(line.split()) for line in reversed(block.strip().splitlines())]


def test_every_part_is_on_one_layer_of_the_import_rule() -> None:
    placed = [part for layer in _layers() for part in layer]
    assert sorted(placed) == sorted({_part(m) for m in MODULES if m != ROOT})


def test_imports_point_down_the_layers_of_the_import_rule() -> None:
    layers = _layers()
    level = {part: index for index, layer in enumerate(layers) for part in layer}
    wrong = [
        f"{module} -> {imported}"
        for module, imports in IMPORTS.items()
        if module != ROOT
        for imported in sorted(imports)
        if imported != ROOT and _part(imported) != _part(module) and level[_part(imported)] >= level[_part(module)]
    ]
    assert not wrong, "imports that do not point down docs/architecture.md's layers:\n" + "\n".join(wrong)


def test_the_recipes_name_files_that_exist() -> None:
    text = ARCHITECTURE.read_text(encoding="utf-8")
    named = set(re.findall(r"`((?:thinknet_dsl|tests|docs)/[\w/]+\.(?:py|md))`", text))
    assert len(named) > 10
    missing = [path for path in sorted(named) if "NAME" not in path and not (PACKAGE.parent / path).exists()]
    assert missing == []
