"""The `.tnet` files of the paths given to `tnetc lint`: files as given, folders searched recursively."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

SUFFIX = ".tnet"


class DiscoveryError(ValueError):
    """A path that does not exist."""


def _in_folder(folder: Path) -> list[Path]:
    """The `.tnet` files under `folder`, skipping hidden folders (`.git`, `.venv`, `.tnetc_cache`)."""
    found = []
    for parent, folders, files in os.walk(folder):
        folders[:] = [name for name in folders if not name.startswith(".")]
        found += [Path(parent, name) for name in files if name.endswith(SUFFIX)]
    return sorted(found)


def discover(paths: Iterable[Path]) -> list[Path]:
    """Every file to lint, each once, in the order of `paths` (a folder's files sorted)."""
    found: dict[str, Path] = {}
    for path in paths:
        if path.is_dir():
            files = _in_folder(path)
        elif path.exists():
            files = [path]
        else:
            raise DiscoveryError(f"`{path}` does not exist")
        for file in files:
            found.setdefault(os.path.abspath(file), file)
    return list(found.values())
