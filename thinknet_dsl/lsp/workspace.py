"""The knowledge bases behind open documents: diagnostics of a buffer, and the index of its names.

Open documents are read from their (unsaved) buffers, every other file from disk, and only files
of the document's project (`thinknet_dsl.base.project`), as `tnetc check` reads them. Diagnostics
come from the compiler's own `load` and `check`, so they equal `tnetc check`'s; both they and
the symbol index parse through one `IncrementalParser`, so a check or a request after an edit
parses only the declarations that changed.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from thinknet_dsl.base.fileio import read_bytes
from thinknet_dsl.base.project import project_root, refusal
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.lsp.incremental import IncrementalParser
from thinknet_dsl.lsp.index import ModuleIndex, SymbolIndex, index_module
from thinknet_dsl.model import ir
from thinknet_dsl.syntax.files import Finder
from thinknet_dsl.syntax.load import decode, display_path, load

#: Open documents' texts by absolute path.
Buffers = Mapping[Path, str]

#: What the language server finds in the workspace folders: tool folders are skipped too.
_WORKSPACE = Finder(skip=frozenset({"node_modules", "__pycache__", "venv"}))
MAX_WORKSPACE_FILES = 2000


def absolute(path: str | Path) -> Path:
    """An absolute, normalised path (diagnostics and spans give paths relative to the working directory)."""
    return Path(os.path.abspath(path))


@dataclass
class Checked:
    """The diagnostics of one root file and the files it read (by display path)."""

    diagnostics: list[Diagnostic]
    files: set[str]


def check_buffer(root: Path, buffers: Buffers, parser: IncrementalParser) -> Checked:
    """`tnetc check` of `root`, reading open documents from their buffers (and parsing with `parser`)."""
    from thinknet_dsl.base import gcpause
    from thinknet_dsl.check import check

    def read(path: Path) -> bytes:
        text = buffers.get(path)
        return text.encode("utf-8") if text is not None else read_bytes(path)

    with gcpause.paused():
        resolution = load(root, read, parser.parse)
        diagnostics = resolution.diagnostics
        if display_path(root) in resolution.hashes:
            diagnostics = diagnostics + check(resolution.kb, resolution.broken_names)
    return Checked(sorted(diagnostics, key=Diagnostic.sort_key), set(resolution.hashes))


@dataclass
class _Parsed:
    text: str
    module: ir.Module
    index: ModuleIndex


@dataclass
class Parses:
    """Parses and indexes by absolute path, each valid while its file's text is unchanged."""

    entries: dict[Path, _Parsed] = field(default_factory=dict)
    parser: IncrementalParser = field(default_factory=IncrementalParser)

    def text(self, path: Path, buffers: Buffers) -> str | None:
        """The text of a file: its buffer, else its contents on disk (None if unreadable)."""
        if path in buffers:
            return buffers[path]
        try:
            text, _ = decode(read_bytes(path), display_path(path))
        except OSError:
            return None
        return text

    def get(self, path: Path, buffers: Buffers) -> _Parsed | None:
        text = self.text(path, buffers)
        if text is None:
            self.entries.pop(path, None)
            return None
        entry = self.entries.get(path)
        if entry is None or entry.text != text:
            module = self.parser.parse(text, display_path(path)).module
            entry = self.entries[path] = _Parsed(text, module, index_module(module))
        return entry

    def symbols(self, root: Path, buffers: Buffers) -> SymbolIndex:
        """The names of `root` and every file it imports, imports first (files `tnetc check` would
        not read left out)."""
        order: list[_Parsed] = []
        seen: set[Path] = set()
        project = project_root(root)

        def visit(path: Path) -> None:
            seen.add(path)
            try:
                if refusal(path, project) is not None:
                    return
            except ValueError:  # no file can have this name
                return
            entry = self.get(path, buffers)
            if entry is None:
                return
            for decl in entry.module.declarations:
                if isinstance(decl, ir.Import) and (target := absolute(path.parent / decl.path)) not in seen:
                    visit(target)
            order.append(entry)

        visit(absolute(root))
        return SymbolIndex([e.module for e in order], [e.index for e in order])


def workspace_files(folders: list[Path]) -> list[Path]:
    """The `.tnet` files under the workspace folders (hidden and tool folders skipped), each folder's
    sorted, at most `MAX_WORKSPACE_FILES`."""
    found = (file for folder in folders for file in _WORKSPACE.under(absolute(folder)))
    return list(itertools.islice(found, MAX_WORKSPACE_FILES))
