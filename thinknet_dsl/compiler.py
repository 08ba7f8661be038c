"""The front end as one call: load (parse + resolve), check, with a content-hash cache.

`compile_file` is what every command and backend starts from. A cache entry holds the
resolved knowledge base and its diagnostics, keyed by the root path and valid while the
SHA-256 of every file it read is unchanged (as ruff and mypy keep theirs).
"""

from __future__ import annotations

import hashlib
import os
import pickle
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

from thinknet_dsl.diagnostics import Diagnostic, has_errors
from thinknet_dsl.model import ir
from thinknet_dsl.model.resolve import display_path, load
from thinknet_dsl.syntax.parse import grammar_text

DEFAULT_CACHE_DIR = Path(".tnetc_cache")


@dataclass
class Compilation:
    kb: ir.KnowledgeBase
    diagnostics: list[Diagnostic]
    from_cache: bool = False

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


def _entry_path(cache_dir: Path, root: Path) -> Path:
    key = hashlib.sha256(f"{_fingerprint()}\n{root.resolve()}\n{Path.cwd()}".encode()).hexdigest()
    return cache_dir / f"{key[:32]}.pickle"


def _file_hash(path: str) -> str | None:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def _lookup(entry: Path) -> Compilation | None:
    try:
        hashes, kb, diagnostics = pickle.loads(entry.read_bytes())
    except Exception:  # a stale, truncated or foreign entry is simply a miss
        return None
    if any(_file_hash(path) != digest for path, digest in hashes.items()):
        return None
    return Compilation(kb, diagnostics, from_cache=True)


def _store(entry: Path, hashes: dict[str, str], compilation: Compilation) -> None:
    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
        (entry.parent / ".gitignore").write_text("*\n")
        temporary = entry.with_suffix(f".{os.getpid()}.tmp")
        temporary.write_bytes(pickle.dumps((hashes, compilation.kb, compilation.diagnostics), protocol=5))
        temporary.replace(entry)
    except OSError:
        pass  # a read-only or full disk costs speed, never correctness


def compile_file(path: Path, cache_dir: Path | None = None) -> Compilation:
    """Parse, resolve and check `path` and its imports; `cache_dir=None` disables caching."""
    from thinknet_dsl.check import check

    entry = _entry_path(cache_dir, path) if cache_dir else None
    if entry and (hit := _lookup(entry)):
        return hit
    resolution = load(path)
    diagnostics = resolution.diagnostics + check(resolution.kb, resolution.broken_names)
    diagnostics.sort(key=Diagnostic.sort_key)
    compilation = Compilation(resolution.kb, diagnostics)
    if entry and resolution.hashes and display_path(path) in resolution.hashes:
        _store(entry, resolution.hashes, compilation)
    return compilation
