"""The front end as one call: load (parse + resolve), check, with a content-hash cache.

`compile_file` is what every command and backend starts from. A cache entry holds the
diagnostics and (apart, read only when needed) the resolved knowledge base, keyed by the root
path and valid while the SHA-256 of every file it read is unchanged (as ruff and mypy keep
theirs). Entries are JSON, signed with the user's key and validated when read (`usercache`):
one that is planted, forged, stale or malformed is a miss, never code that runs.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING

from thinknet_dsl.base import fileio, gcpause
from thinknet_dsl.base.project import project_root
from thinknet_dsl.base.usercache import CacheFolder
from thinknet_dsl.compiler import head as cache_head
from thinknet_dsl.compiler.fingerprint import tool_fingerprint
from thinknet_dsl.diagnostics import Diagnostic, has_errors

if TYPE_CHECKING:  # a cache hit that needs only the diagnostics loads neither the IR nor the parser
    from thinknet_dsl.model import ir


class Compilation:
    """A checked knowledge base. From the cache, the IR is read only when first asked for:
    `tnetc check` needs just the diagnostics. `files` are the files read as `.tnet` source (as
    diagnostics name them): the only ones whose lines a report may quote. `digest` digests them
    and their SHA-256 (`hashes`): the same digest, the same knowledge base."""

    def __init__(
        self,
        kb: ir.KnowledgeBase | Callable[[], ir.KnowledgeBase],
        diagnostics: list[Diagnostic],
        from_cache: bool = False,
        hashes: Mapping[str, str] | None = None,
    ) -> None:
        self._kb = kb
        self.diagnostics = diagnostics
        self.from_cache = from_cache
        self.files = frozenset(hashes or ())
        self.digest = _digest(hashes or {})

    @property
    def kb(self) -> ir.KnowledgeBase:
        if callable(self._kb):
            self._kb = self._kb()
        return self._kb

    @property
    def ok(self) -> bool:
        return not has_errors(self.diagnostics)


def _entry_names(root: Path, project: Path | None) -> tuple[str, str]:
    """The entry's two files: the head (file hashes and diagnostics), and the IR. The project root
    is part of the key: what it lets in is part of the result."""
    where = f"{os.path.abspath(root)}\n{Path.cwd()}\n{os.path.abspath(project) if project else project_root(root)}"
    key = hashlib.sha256(f"{tool_fingerprint()}\n{where}".encode()).hexdigest()[:32]
    return f"{key}.diagnostics.json", f"{key}.ir.json"


def _file_hash(path: str) -> str | None:
    try:
        return hashlib.sha256(fileio.read_bytes(path)).hexdigest()
    except OSError:
        return None


def _digest(hashes: Mapping[str, str]) -> str:
    return hashlib.sha256(repr(sorted(hashes.items())).encode()).hexdigest()


def _lookup(folder: CacheFolder, names: tuple[str, str], root: Path, project: Path | None) -> Compilation | None:
    payload = folder.read(names[0])
    head = cache_head.decode(payload) if payload is not None else None  # malformed, though signed: a miss
    if head is None or any(_file_hash(path) != digest for path, digest in head[0].items()):
        return None
    hashes, diagnostics = head

    def read_ir() -> ir.KnowledgeBase:
        from thinknet_dsl.model import ir
        from thinknet_dsl.syntax.load import load

        # Signed for these file hashes: an IR a run over other contents wrote meanwhile is a miss.
        payload = folder.read(names[1], context=_digest(hashes))
        with gcpause.paused():
            if payload is not None:
                with contextlib.suppress(ValueError):  # signed by this user, yet malformed: resolve anew
                    return ir.KnowledgeBase.model_validate_json(payload, strict=True)
            return load(root, project=project).kb

    return Compilation(read_ir, diagnostics, from_cache=True, hashes=hashes)


def _ir_json(kb: ir.KnowledgeBase) -> bytes | None:
    """The IR as JSON (spans as lists), or None when it nests too deep for JSON. Duck-typed
    serialisation fails at once there, where a union's serialiser would retry each member at
    each level, which takes exponential time."""
    try:
        with gcpause.paused():
            return kb.model_dump_json(serialize_as_any=True).encode()
    except ValueError:
        return None


def _store(folder: CacheFolder, names: tuple[str, str], hashes: dict[str, str], compilation: Compilation) -> None:
    """The IR first (unless too deep: then it is resolved again when needed), then the head: an
    entry is valid once its head is in place."""
    try:
        folder.keep_out_of_git()
        if (body := _ir_json(compilation.kb)) is not None:
            folder.write(names[1], body, context=_digest(hashes))
        folder.write(names[0], cache_head.encode(hashes, compilation.diagnostics))
    except OSError:
        pass  # a read-only or full disk costs speed, never correctness


def compile_file(
    path: str | os.PathLike[str], cache_dir: Path | None = None, project: Path | None = None
) -> Compilation:
    """Parse, resolve and check `path` and its imports, read from the project rooted at `project`
    (default: `project.project_root(path)`); `cache_dir=None` disables caching."""
    path = Path(path)
    entry = (CacheFolder(cache_dir), _entry_names(path, project)) if cache_dir else None
    if entry and (hit := _lookup(*entry, path, project)):
        return hit
    from thinknet_dsl.check import check
    from thinknet_dsl.syntax.load import display_path, load

    with gcpause.paused():
        resolution = load(path, project=project)
        read = display_path(path) in resolution.hashes
        diagnostics = resolution.diagnostics + (check(resolution.kb, resolution.broken_names) if read else [])
    diagnostics.sort(key=Diagnostic.sort_key)
    compilation = Compilation(resolution.kb, diagnostics, hashes=resolution.hashes)
    if entry and read and resolution.complete:
        _store(*entry, resolution.hashes, compilation)
    return compilation
