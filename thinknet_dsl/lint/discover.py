"""The `.tnet` files of the paths given to `tnetc lint`: files as given, folders searched recursively
(`thinknet_dsl.syntax.files`), each file once."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from thinknet_dsl.syntax.files import Finder

_FILES = Finder()


class DiscoveryError(ValueError):
    """A path that does not exist."""


def discover(paths: Iterable[Path]) -> list[Path]:
    """Every file to lint, each once, in the order of `paths` (a folder's files sorted)."""
    paths = list(paths)
    missing = next((path for path in paths if not path.exists()), None)
    if missing is not None:
        raise DiscoveryError(f"`{missing}` does not exist")
    found: dict[str, Path] = {}
    for file in _FILES.named(paths):
        found.setdefault(os.path.abspath(file), file)
    return list(found.values())
