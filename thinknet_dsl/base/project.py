"""The project root, and what a knowledge base may make tnetc read: its own `.tnet` files and templates.

A knowledge base is someone else's input (`tnetc lint` runs on pull requests), so its imports and
template names must not reach other files. The project root of a root file is the nearest folder,
from the file's own folder upward, that holds `tnet.toml`, `pyproject.toml` or `.git` (so the walk
never leaves a repository), else the file's folder; `--root DIR` sets it instead. A file is read as
`.tnet` source only when its real path (every link followed) lies inside the project root and ends
in `.tnet`. Template names are relative paths inside the templates folder.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

#: The files or folders that mark a project's top folder.
MARKERS = ("tnet.toml", "pyproject.toml", ".git")
SOURCE_SUFFIX = ".tnet"

_DRIVE = re.compile(r"[A-Za-z]:")
_UNPRINTABLE = re.compile(r"[\x00-\x1f\x7f\ud800-\udfff]")


def printable(text: str) -> str:
    """`text` with control characters and lone surrogates escaped (`\\x00`, `\\ud800`), to quote
    a path written in a file in a message."""
    return _UNPRINTABLE.sub(lambda m: m[0].encode("unicode_escape").decode("ascii"), text)


def project_root(file: Path) -> Path:
    """The project root of the root file `file` (absolute; links in `file`'s path not followed)."""
    folder = Path(os.path.abspath(file)).parent
    for candidate in (folder, *folder.parents):
        if any(os.path.exists(candidate / marker) for marker in MARKERS):
            return candidate
    return folder


def refusal(path: Path, project: Path) -> str | None:
    """Why `path` may not be read as `.tnet` source of the project rooted at `project` (None: it may).

    A path that cannot name a file (a NUL, a lone surrogate) raises `ValueError`."""
    real = os.path.realpath(path)
    link = os.path.islink(path)
    if not Path(real).is_relative_to(os.path.realpath(project)):
        return f"{'it links to a file' if link else 'it is'} outside the project root `{project}`"
    if not real.endswith(SOURCE_SUFFIX):
        return f"{'it links to a file that is' if link else 'it is'} not a `{SOURCE_SUFFIX}` file"
    return None


def template_name_problem(name: str) -> str | None:
    """What makes `name` no name of a template inside the templates folder (None: nothing)."""
    if "\\" in name:
        return "has a backslash (separate folders with `/`)"
    if name.startswith("/"):
        return "is an absolute path"
    if _DRIVE.match(name):
        return "starts with a drive letter"
    if ".." in name.split("/"):
        return "goes up out of the templates folder with `..`"
    if "\0" in name:
        return "has a NUL character"
    return None
