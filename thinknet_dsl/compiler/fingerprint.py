"""A fingerprint of tnetc itself, which every cache entry's key includes.

It changes whenever any of tnetc's modules or its grammar does, so an entry written by another
build of tnetc is never reused. (A new version comes with new modules; the version string itself
is not read, as `importlib.metadata` takes longer to load than the rest of a cached `tnetc check`.)
"""

from __future__ import annotations

import functools
import hashlib
import os

from thinknet_dsl.syntax.grammar import grammar_text


@functools.cache
def tool_fingerprint() -> str:
    """The SHA-256 (hex) of the grammar and the path and modification time of every module."""
    code = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # the package, not this folder
    stamps = []
    for folder, subfolders, names in os.walk(code):
        subfolders[:] = [name for name in subfolders if name != "__pycache__"]
        for path in (os.path.join(folder, name) for name in names if name.endswith(".py")):
            stamps.append(f"{path[len(code) :]}:{os.stat(path).st_mtime_ns}")
    return hashlib.sha256("\n".join([grammar_text(), *sorted(stamps)]).encode()).hexdigest()
