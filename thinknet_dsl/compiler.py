"""The front end as one call: load (parse + resolve), check, with a content-hash cache.

`compile_file` is what every command and backend starts from. A cache entry holds the
resolved knowledge base and its diagnostics, keyed by the root path and valid while the
SHA-256 of every file it read is unchanged (as ruff and mypy keep theirs).
"""

from __future__ import annotations

import hashlib
import os
import pickle
from collections.abc import Callable, Collection
from importlib import metadata
from pathlib import Path

from thinknet_dsl import collector
from thinknet_dsl.diagnostics import Diagnostic, has_errors
from thinknet_dsl.fileio import read_bytes
from thinknet_dsl.model import ir
from thinknet_dsl.model.resolve import display_path, load
from thinknet_dsl.syntax.parse import grammar_text

DEFAULT_CACHE_DIR = Path(".tnetc_cache")


class Compilation:
    """A checked knowledge base. From the cache, the IR is read only when first asked for:
    `tnetc check` needs just the diagnostics. `files` are the files read as `.tnet` source (as
    diagnostics name them): the only ones whose lines a report may quote."""

    def __init__(
        self,
        kb: ir.KnowledgeBase | Callable[[], ir.KnowledgeBase],
        diagnostics: list[Diagnostic],
        from_cache: bool = False,
        files: Collection[str] = (),
    ) -> None:
        self._kb = kb
        self.diagnostics = diagnostics
        self.from_cache = from_cache
        self.files = frozenset(files)

    @property
    def kb(self) -> ir.KnowledgeBase:
        if callable(self._kb):
            self._kb = self._kb()
        return self._kb

    @property
    def ok(self) -> bool:
        return not has_errors(self.diagnostics)


def _fingerprint() -> str:
    """Changes whenever the tool or its grammar does, so old entries are never reused."""
    try:
        version = metadata.version("thinknet-dsl")
    except metadata.PackageNotFoundError:
        version = "dev"
    code = Path(__file__).parent
    stamps = sorted(f"{p.relative_to(code)}:{p.stat().st_mtime_ns}" for p in code.rglob("*.py"))
    return hashlib.sha256("\n".join([version, grammar_text(), *stamps]).encode()).hexdigest()


def _entry_paths(cache_dir: Path, root: Path, project: Path | None) -> tuple[Path, Path]:
    """The entry's two files: the file hashes with the diagnostics, and the IR."""
    where = f"{os.path.abspath(root)}\n{Path.cwd()}\n{project and os.path.abspath(project)}"
    key = hashlib.sha256(f"{_fingerprint()}\n{where}".encode()).hexdigest()[:32]
    return cache_dir / f"{key}.diagnostics.pickle", cache_dir / f"{key}.ir.pickle"


def _file_hash(path: str) -> str | None:
    try:
        return hashlib.sha256(read_bytes(path)).hexdigest()
    except OSError:
        return None


def _unpickle(path: Path) -> object:
    with collector.paused():
        return pickle.loads(path.read_bytes())


def _digest(hashes: dict[str, str]) -> str:
    return hashlib.sha256(repr(sorted(hashes.items())).encode()).hexdigest()


def _lookup(head: Path, body: Path, root: Path, project: Path | None) -> Compilation | None:
    try:
        hashes, diagnostics = _unpickle(head)
    except Exception:  # a missing, stale, truncated or foreign entry is simply a miss
        return None
    if not body.exists() or any(_file_hash(path) != digest for path, digest in hashes.items()):
        return None

    def read_ir() -> ir.KnowledgeBase:
        try:
            digest, kb = _unpickle(body)
            if digest == _digest(hashes):
                return kb
        except Exception:  # overwritten meanwhile by a run over other contents: resolve anew
            pass
        with collector.paused():
            return load(root, project=project).kb

    return Compilation(read_ir, diagnostics, from_cache=True, files=hashes)


def _store(head: Path, body: Path, hashes: dict[str, str], compilation: Compilation) -> None:
    try:
        head.parent.mkdir(parents=True, exist_ok=True)
        (head.parent / ".gitignore").write_text("*\n")
        # The IR first: an entry is valid once its head is in place, and each file lands whole.
        ir_value = (_digest(hashes), compilation.kb)
        for path, value in ((body, ir_value), (head, (hashes, compilation.diagnostics))):
            with collector.paused():
                data = pickle.dumps(value, protocol=5)
            temporary = path.with_suffix(f".{os.getpid()}.tmp")
            temporary.write_bytes(data)
            temporary.replace(path)
    except OSError:
        pass  # a read-only or full disk costs speed, never correctness


def compile_file(path: Path, cache_dir: Path | None = None, project: Path | None = None) -> Compilation:
    """Parse, resolve and check `path` and its imports, read from the project rooted at `project`
    (default: `project.project_root(path)`); `cache_dir=None` disables caching."""
    from thinknet_dsl.check import check

    entry = _entry_paths(cache_dir, path, project) if cache_dir else None
    if entry and (hit := _lookup(*entry, path, project)):
        return hit
    with collector.paused():
        resolution = load(path, project=project)
        read = display_path(path) in resolution.hashes
        diagnostics = resolution.diagnostics + (check(resolution.kb, resolution.broken_names) if read else [])
    diagnostics.sort(key=Diagnostic.sort_key)
    compilation = Compilation(resolution.kb, diagnostics, files=resolution.hashes)
    if entry and read:
        _store(*entry, resolution.hashes, compilation)
    return compilation
