"""The language server: pygls handlers over the index, the completion scanner and the compiler.

Diagnostics are computed after every change, once no other message has come in for 2 ms:
changes that arrive during a check are folded into the next one, so a fast typist never queues
checks.
Other open documents that import the changed one are checked again after it. Every handler
logs its own failure and answers empty: an exception never reaches pygls or stops the server.
Messages are read with bounds by `framing` (an oversized, malformed or mistyped message gets a
JSON-RPC error); a request about a document the editor has not opened is refused, never read.
"""

from __future__ import annotations

import asyncio
import functools
import logging
import re
import sys
import threading
from collections.abc import Callable, Iterable
from importlib import metadata
from pathlib import Path
from typing import Any, BinaryIO, TypeVar
from urllib.parse import unquote

from lsprotocol import types as lsp
from pygls.exceptions import JsonRpcException, JsonRpcInvalidParams
from pygls.io_ import StdoutWriter
from pygls.lsp.server import LanguageServer
from pygls.uris import from_fs_path, to_fs_path
from pygls.workspace import TextDocument

from thinknet_dsl.base.lines import line_indexes, normalize, split_lines
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.diagnostics.codes import Severity
from thinknet_dsl.lsp.complete import Candidate, complete
from thinknet_dsl.lsp.describe import describe, signature
from thinknet_dsl.lsp.framing import Input, TnetProtocol, serve
from thinknet_dsl.lsp.index import Occurrence, Symbol, SymbolIndex, name_span
from thinknet_dsl.lsp.workspace import Parses, absolute, check_buffer, workspace_files
from thinknet_dsl.model import ir
from thinknet_dsl.syntax.format import FormatError, format_source
from thinknet_dsl.syntax.keywords import DECLARATION_LINE
from thinknet_dsl.syntax.load import display_path

logger = logging.getLogger(__name__)
T = TypeVar("T")

RENAMEABLE = ("word", "type", "predicate", "constant")
#: How long the message stream must be quiet before a check starts (seconds).
SETTLE = 0.002
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_IMPORT = re.compile(r'^import\s+"([^"\n]*)"', re.MULTILINE)

_SEVERITY = {
    Severity.ERROR: lsp.DiagnosticSeverity.Error,
    Severity.WARNING: lsp.DiagnosticSeverity.Warning,
    Severity.INFO: lsp.DiagnosticSeverity.Information,
}
_COMPLETION_KIND = {
    "word": lsp.CompletionItemKind.Function,
    "type": lsp.CompletionItemKind.Class,
    "predicate": lsp.CompletionItemKind.Interface,
    "param": lsp.CompletionItemKind.Variable,
    "object": lsp.CompletionItemKind.Value,
    "constant": lsp.CompletionItemKind.Constant,
    "problem": lsp.CompletionItemKind.Struct,
    "keyword": lsp.CompletionItemKind.Keyword,
}
_SYMBOL_KIND: dict[type, lsp.SymbolKind] = {
    ir.Domain: lsp.SymbolKind.Package,
    ir.Import: lsp.SymbolKind.File,
    ir.TypeDecl: lsp.SymbolKind.Class,
    ir.PredicateDecl: lsp.SymbolKind.Interface,
    ir.Constant: lsp.SymbolKind.Constant,
    ir.Action: lsp.SymbolKind.Function,
    ir.Task: lsp.SymbolKind.Method,
    ir.Manager: lsp.SymbolKind.Namespace,
    ir.Planner: lsp.SymbolKind.Object,
    ir.Robot: lsp.SymbolKind.Object,
    ir.Problem: lsp.SymbolKind.Struct,
    ir.Example: lsp.SymbolKind.Event,
    ir.Test: lsp.SymbolKind.Event,
}


def _version() -> str:
    try:
        return metadata.version("thinknet-dsl")
    except metadata.PackageNotFoundError:
        return "dev"


def _safe(default: Callable[[], T]) -> Callable[[Callable[..., T]], Callable[..., T]]:
    """Log a handler's failure and answer `default()` instead; protocol errors pass through."""

    def wrap(handler: Callable[..., T]) -> Callable[..., T]:
        @functools.wraps(handler)
        def run(*args: Any) -> T:
            try:
                return handler(*args)
            except JsonRpcException:
                raise
            except Exception:
                logger.exception("%s failed", handler.__name__)
                return default()

        return run

    return wrap


class TnetServer(LanguageServer):
    """A pygls server with the state of the open knowledge bases."""

    protocol: TnetProtocol

    def __init__(self) -> None:
        super().__init__(
            "tnetc", _version(), text_document_sync_kind=lsp.TextDocumentSyncKind.Incremental, protocol_cls=TnetProtocol
        )
        self.parses = Parses()
        #: The files (absolute) each open document's last check read.
        self.reads: dict[str, set[Path]] = {}
        #: Documents waiting for a check, with whether their importers follow.
        self.pending: dict[str, bool] = {}
        self.checking: asyncio.Task | None = None
        #: How many times a check was asked for: tells whether changes are still arriving.
        self.requests = 0

    def start_io(self, stdin: BinaryIO | None = None, stdout: BinaryIO | None = None) -> None:
        """Serve over standard input and output, messages read with bounds (`framing.serve`)."""
        self._stop_event = threading.Event()
        self.protocol.set_writer(StdoutWriter(stdout or sys.stdout.buffer))
        try:
            asyncio.run(serve(self.protocol, Input(stdin or sys.stdin.buffer, self.thread_pool), self._stop_event))
        except BrokenPipeError:
            logger.error("the connection to the client is lost: stopping")
        except (KeyboardInterrupt, SystemExit):
            pass
        finally:
            self.shutdown()

    # ------------------------------------------------------------------ documents and positions

    def buffers(self) -> dict[Path, str]:
        return {absolute(d.path): d.source for d in self.workspace.text_documents.values()}

    def is_open(self, uri: str) -> bool:
        return unquote(uri) in self.workspace.text_documents

    def document(self, uri: str) -> TextDocument:
        """An open document; a request about any other is refused (pygls would read it from disk)."""
        document = self.workspace.text_documents.get(unquote(uri))
        if document is None:
            message = f"`{uri[:200]}` is not open: tnetc answers only about documents open in the editor"
            raise JsonRpcInvalidParams(message)
        return document

    def lines(self, path: Path) -> list[str]:
        """The lines of a file as this request read it (its parse is fresh), else as it is now."""
        entry = self.parses.entries.get(path)
        return split_lines(entry.text if entry else self.parses.text(path, self.buffers()) or "")

    def to_range(self, span: ir.Span | None, lines: list[str]) -> lsp.Range:
        if span is None:
            return lsp.Range(lsp.Position(0, 0), lsp.Position(0, 0))
        start = lsp.Position(span.line - 1, span.column - 1)
        end = lsp.Position(span.end_line - 1, span.end_column - 1)
        return self.workspace.position_codec.range_to_client_units(lines, lsp.Range(start, end))

    def location(self, span: ir.Span) -> lsp.Location:
        path = absolute(span.file)
        return lsp.Location(from_fs_path(str(path)) or str(path), self.to_range(span, self.lines(path)))

    def position(self, uri: str, position: lsp.Position) -> tuple[TextDocument, int, int]:
        """The document and the 1-based line and column of a client position."""
        document = self.document(uri)
        lines = split_lines(document.source)
        copy = lsp.Position(position.line, position.character)  # the codec may change what it is given
        point = self.workspace.position_codec.position_from_client_units(lines, copy)
        return document, point.line + 1, point.character + 1

    def symbols(self, document: TextDocument) -> SymbolIndex:
        return self.parses.symbols(absolute(document.path), self.buffers())

    def occurrence(self, uri: str, position: lsp.Position) -> tuple[SymbolIndex, Occurrence | None]:
        document, line, column = self.position(uri, position)
        symbols = self.symbols(document)
        return symbols, symbols.at(_shown(document), line, column)

    # ------------------------------------------------------------------ diagnostics

    def schedule(self, uri: str, importers: bool = True) -> None:
        """Check `uri` once the input is quiet (and then the open documents that import it)."""
        self.pending[uri] = self.pending.get(uri, False) or importers
        self.requests += 1
        if self.checking is None or self.checking.done():
            self.checking = asyncio.get_running_loop().create_task(self._check_pending())

    async def _check_pending(self) -> None:
        while self.pending:
            await self._quiet()
            uri = next(iter(self.pending))
            importers = self.pending.pop(uri)
            if not self.is_open(uri):
                continue
            self.publish(uri)
            if importers:
                changed = absolute(self.document(uri).path)
                for other, read in list(self.reads.items()):
                    if other != uri and changed in read:
                        self.pending.setdefault(other, False)

    async def _quiet(self) -> None:
        """Return once no change has come in for `SETTLE` seconds: the messages of a burst that
        are already on their way are read first and checked once."""
        seen = -1
        while seen != self.requests:
            seen = self.requests
            await asyncio.sleep(SETTLE)

    @_safe(lambda: None)
    def publish(self, uri: str) -> None:
        document = self.document(uri)
        root = absolute(document.path)
        checked = check_buffer(root, self.buffers(), self.parses.parser)
        self.reads[uri] = {absolute(f) for f in checked.files}
        lines = split_lines(document.source)
        own: list[Diagnostic] = []
        elsewhere: list[Diagnostic] = []
        for diagnostic in checked.diagnostics:
            here = diagnostic.span is None or absolute(diagnostic.span.file) == root
            (own if here else elsewhere).append(diagnostic)
        found = [self.to_lsp(d, lines) for d in own] + self.imported_errors(document, elsewhere, lines)
        self.text_document_publish_diagnostics(
            lsp.PublishDiagnosticsParams(uri=uri, diagnostics=found, version=document.version)
        )

    def to_lsp(self, diagnostic: Diagnostic, lines: list[str]) -> lsp.Diagnostic:
        message = diagnostic.message + (f"\nhelp: {diagnostic.help}" if diagnostic.help else "")
        return lsp.Diagnostic(
            range=self.to_range(diagnostic.span, lines),
            message=message,
            severity=_SEVERITY[diagnostic.level],
            code=diagnostic.code,
            source="tnetc",
        )

    def imported_errors(
        self, document: TextDocument, elsewhere: list[Diagnostic], lines: list[str]
    ) -> list[lsp.Diagnostic]:
        """One error per imported file with errors, at the `import` that reads it (or the first
        import), its errors as related information."""
        by_file: dict[str, list[Diagnostic]] = {}
        for diagnostic in elsewhere:
            if diagnostic.is_error and diagnostic.span is not None:
                by_file.setdefault(diagnostic.span.file, []).append(diagnostic)
        source = normalize(document.source)
        imports = [(m, absolute(Path(document.path).parent / m.group(1))) for m in _IMPORT.finditer(source)]
        found = []
        for file, errors in by_file.items():
            match = next((m for m, path in imports if path == absolute(file)), imports[0][0] if imports else None)
            line = source.count("\n", 0, match.start()) if match else 0
            found.append(
                lsp.Diagnostic(
                    range=lsp.Range(lsp.Position(line, 0), lsp.Position(line, len(lines[line]) if match else 0)),
                    message=f"`{file}` has {len(errors)} error(s); the first: {errors[0].message}",
                    severity=lsp.DiagnosticSeverity.Error,
                    code=errors[0].code,
                    source="tnetc",
                    related_information=[
                        lsp.DiagnosticRelatedInformation(self.location(e.span), f"{e.code} {e.message}")
                        for e in errors
                        if e.span is not None
                    ],
                )
            )
        return found

    # ------------------------------------------------------------------ cross-file search

    def symbol_indexes(self) -> Iterable[SymbolIndex]:
        """The symbol indexes of every open document and every `.tnet` file of the workspace folders."""
        folders = [Path(p) for f in self.workspace.folders.values() if (p := to_fs_path(f.uri))]
        if not folders and self.workspace.root_path:
            folders = [Path(self.workspace.root_path)]
        roots = dict.fromkeys([*self.buffers(), *workspace_files(folders)])
        buffers = self.buffers()
        for root in roots:
            yield self.parses.symbols(root, buffers)

    def everywhere(self, symbol: Symbol, declaration: Occurrence) -> list[Occurrence]:
        """Every occurrence of `symbol` in a file whose knowledge base sees `declaration`."""
        found: dict[tuple, Occurrence] = {}
        for symbols in self.symbol_indexes():
            seen = symbols.definition(symbol)
            if seen is not None and seen.span == declaration.span:
                for occurrence in symbols.occurrences(symbol):
                    found.setdefault(tuple(occurrence.span), occurrence)
        return sorted(found.values(), key=lambda o: tuple(o.span))


def _shown(document: TextDocument) -> str:
    return display_path(absolute(document.path))


def _extents(text: str) -> list[int]:
    """The 0-based lines where top-level declarations start, with the line count at the end."""
    text = normalize(text)
    *starts, last = line_indexes(text, [*(m.start() for m in DECLARATION_LINE.finditer(text)), len(text)])
    return [*starts, last + 1]


def _extent(line: int, starts: list[int], lines: list[str]) -> tuple[int, int]:
    """The first and last line (0-based) of the declaration whose name is on `line`."""
    first = max((s for s in starts[:-1] if s <= line), default=line)
    last = min(s for s in starts if s > first) - 1
    while last > line and (not lines[last].strip() or lines[last].lstrip().startswith("//")):
        last -= 1
    return first, max(last, line)


def _symbol(server: TnetServer, node: ir.Node, lines: list[str], starts: list[int]) -> lsp.DocumentSymbol | None:
    if node.span is None:
        return None
    if isinstance(node, ir.Manager):
        name = "manager " + ", ".join(ref.name for ref in node.tasks)
    else:
        name = getattr(node, "name", None) or getattr(node, "path", "")
    whole_span = isinstance(node, (ir.Manager, ir.Import))
    selection = server.to_range(node.span if whole_span else name_span(node.span, name), lines)
    first, last = _extent(node.span.line - 1, starts, lines)
    whole = lsp.Range(lsp.Position(first, 0), lsp.Position(last, len(lines[last])))
    children = [*getattr(node, "params", ()), *getattr(node, "objects", ())]
    return lsp.DocumentSymbol(
        name=name,
        kind=_SYMBOL_KIND[type(node)],
        range=whole,
        selection_range=selection,
        detail=signature(node)
        if isinstance(node, (ir.Action, ir.Task, ir.PredicateDecl, ir.TypeDecl, ir.Constant))
        else None,
        children=[
            lsp.DocumentSymbol(
                name=child.name,
                kind=lsp.SymbolKind.Variable,
                range=(inner := server.to_range(child.span, lines)),
                selection_range=inner,
                detail=signature(child),
            )
            for child in children
            if child.span is not None and first <= child.span.line - 1 <= last
        ],
    )


def _item(candidate: Candidate) -> lsp.CompletionItem:
    return lsp.CompletionItem(
        label=candidate.label,
        kind=_COMPLETION_KIND.get(candidate.kind, lsp.CompletionItemKind.Text),
        detail=candidate.detail or None,
        documentation=lsp.MarkupContent(lsp.MarkupKind.Markdown, candidate.documentation)
        if candidate.documentation
        else None,
        insert_text=candidate.insert,
    )


def create_server() -> TnetServer:
    """A server with every feature registered; `start_io()` runs it over stdio."""
    server = TnetServer()

    @server.feature(lsp.TEXT_DOCUMENT_DID_OPEN)
    @_safe(lambda: None)
    def did_open(params: lsp.DidOpenTextDocumentParams) -> None:
        server.schedule(params.text_document.uri)

    @server.feature(lsp.TEXT_DOCUMENT_DID_CHANGE)
    @_safe(lambda: None)
    def did_change(params: lsp.DidChangeTextDocumentParams) -> None:
        server.schedule(params.text_document.uri)

    @server.feature(lsp.TEXT_DOCUMENT_DID_CLOSE)
    @_safe(lambda: None)
    def did_close(params: lsp.DidCloseTextDocumentParams) -> None:
        uri = params.text_document.uri
        server.pending.pop(uri, None)
        server.reads.pop(uri, None)
        server.text_document_publish_diagnostics(lsp.PublishDiagnosticsParams(uri=uri, diagnostics=[]))

    @server.feature(lsp.TEXT_DOCUMENT_HOVER)
    @_safe(lambda: None)
    def hover(params: lsp.HoverParams) -> lsp.Hover | None:
        symbols, occurrence = server.occurrence(params.text_document.uri, params.position)
        node = symbols.node(occurrence.symbol) if occurrence else None
        if occurrence is None or node is None:
            return None
        text = describe(occurrence.symbol, node, symbols)
        lines = split_lines(server.document(params.text_document.uri).source)
        return lsp.Hover(lsp.MarkupContent(lsp.MarkupKind.Markdown, text), server.to_range(occurrence.span, lines))

    @server.feature(lsp.TEXT_DOCUMENT_DEFINITION)
    @_safe(lambda: None)
    def definition(params: lsp.DefinitionParams) -> lsp.Location | None:
        symbols, occurrence = server.occurrence(params.text_document.uri, params.position)
        declared = symbols.definition(occurrence.symbol) if occurrence else None
        return server.location(declared.span) if declared else None

    @server.feature(lsp.TEXT_DOCUMENT_REFERENCES)
    @_safe(list)
    def references(params: lsp.ReferenceParams) -> list[lsp.Location]:
        symbols, occurrence = server.occurrence(params.text_document.uri, params.position)
        declared = symbols.definition(occurrence.symbol) if occurrence else None
        if occurrence is None or declared is None:
            return []
        found = server.everywhere(occurrence.symbol, declared)
        keep = params.context.include_declaration
        return [server.location(o.span) for o in found if keep or not o.definition]

    @server.feature(lsp.TEXT_DOCUMENT_PREPARE_RENAME)
    @_safe(lambda: None)
    def prepare_rename(params: lsp.PrepareRenameParams) -> lsp.Range | None:
        symbols, occurrence = server.occurrence(params.text_document.uri, params.position)
        if occurrence is None or occurrence.symbol.kind not in RENAMEABLE or not symbols.definition(occurrence.symbol):
            return None
        return server.to_range(occurrence.span, split_lines(server.document(params.text_document.uri).source))

    @server.feature(lsp.TEXT_DOCUMENT_RENAME)
    @_safe(lambda: None)
    def rename(params: lsp.RenameParams) -> lsp.WorkspaceEdit | None:
        symbols, occurrence = server.occurrence(params.text_document.uri, params.position)
        declared = symbols.definition(occurrence.symbol) if occurrence else None
        if occurrence is None or declared is None or occurrence.symbol.kind not in RENAMEABLE:
            raise JsonRpcInvalidParams("only a declared task word, type, predicate or constant can be renamed here")
        new = params.new_name
        if not _NAME.fullmatch(new):
            raise JsonRpcInvalidParams(f"`{new}` is not a name: use letters, digits and `_`, not first a digit")
        if symbols.definition(Symbol(occurrence.symbol.kind, new)):
            raise JsonRpcInvalidParams(f"`{new}` is already declared")
        changes: dict[str, list[lsp.TextEdit]] = {}
        for found in server.everywhere(occurrence.symbol, declared):
            location = server.location(found.span)
            changes.setdefault(location.uri, []).append(lsp.TextEdit(location.range, new))
        return lsp.WorkspaceEdit(changes=changes)

    @server.feature(lsp.TEXT_DOCUMENT_COMPLETION, lsp.CompletionOptions(trigger_characters=["(", ",", ":", "[", "="]))
    @_safe(lambda: None)
    def completion(params: lsp.CompletionParams) -> lsp.CompletionList:
        document, line, column = server.position(params.text_document.uri, params.position)
        text = normalize(document.source)
        offset = sum(len(row) + 1 for row in text.split("\n")[: line - 1]) + column - 1
        candidates = complete(text, offset, server.symbols(document))
        return lsp.CompletionList(is_incomplete=False, items=[_item(c) for c in candidates])

    @server.feature(lsp.TEXT_DOCUMENT_DOCUMENT_SYMBOL)
    @_safe(list)
    def document_symbols(params: lsp.DocumentSymbolParams) -> list[lsp.DocumentSymbol]:
        document = server.document(params.text_document.uri)
        module = server.symbols(document).modules.get(_shown(document))
        if module is None:
            return []
        lines = split_lines(document.source)
        starts = _extents(document.source)
        found = (_symbol(server, d, lines, starts) for d in module.declarations)
        return [s for s in found if s is not None]

    @server.feature(lsp.TEXT_DOCUMENT_FORMATTING)
    @_safe(list)
    def formatting(params: lsp.DocumentFormattingParams) -> list[lsp.TextEdit]:
        document = server.document(params.text_document.uri)
        text = document.source
        try:
            formatted = format_source(text, _shown(document))
        except FormatError:
            return []
        if formatted == text:
            return []
        lines = split_lines(text)
        end = server.workspace.position_codec.position_to_client_units(
            lines, lsp.Position(len(lines) - 1, len(lines[-1]))
        )
        return [lsp.TextEdit(lsp.Range(lsp.Position(0, 0), end), formatted)]

    return server
