"""The compile targets of `tnetc compile`, each registered by the backend module that emits it.

A backend declares its target with `@target(NAME, SUMMARY)` on a function from a `Job` to the
files it wrote. `targets()` imports every module of `thinknet_dsl.backends` once, so a new module
with a `@target` is a new target: nothing else to edit (see docs/architecture.md).
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.model import ir

if TYPE_CHECKING:
    from thinknet_dsl.backends.manifest import Manifest


@dataclass(frozen=True)
class Job:
    """What one compile asks of a target: the knowledge base, the output folder and options."""

    kb: ir.KnowledgeBase
    out: Path
    problem: str | None = None
    templates: Path | None = None
    #: What the last compile into `out` wrote (`backends.manifest`): a target that renders only
    #: what changed reads and updates it; None renders everything.
    manifest: Manifest | None = None


@dataclass(frozen=True)
class Emitted:
    """The files a target wrote, and the warnings it has about what it could not say exactly."""

    files: list[Path]
    diagnostics: list[Diagnostic] = field(default_factory=list)


@dataclass(frozen=True)
class Target:
    name: str
    summary: str
    emit: Callable[[Job], Emitted]
    #: The extra of pyproject.toml whose packages `emit` imports, if any (`planners`).
    extra: str | None = None


_REGISTERED: dict[str, Target] = {}


def target(name: str, summary: str, *, extra: str | None = None) -> Callable[[Callable[[Job], Emitted]], Callable]:
    """Register the decorated function as the compile target `name`."""

    def register(emit: Callable[[Job], Emitted]) -> Callable[[Job], Emitted]:
        if name in _REGISTERED:
            raise ValueError(f"two compile targets are named `{name}`")
        _REGISTERED[name] = Target(name, summary, emit, extra)
        return emit

    return register


def targets() -> dict[str, Target]:
    """Every compile target by name, in name order (importing the backends registers them)."""
    from thinknet_dsl import backends

    for module in pkgutil.walk_packages(backends.__path__, f"{backends.__name__}."):
        if not module.name.endswith(".command"):
            importlib.import_module(module.name)
    return dict(sorted(_REGISTERED.items()))
