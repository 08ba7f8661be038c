"""`tnetc lsp` end to end: a real client (pytest-lsp) drives the server over stdio."""

from __future__ import annotations

import asyncio
import sys
from pathlib import Path

import pytest
from conftest import need_extra

need_extra("lsp", "dev")  # pygls, and pytest-lsp of the test tools

import pytest_lsp  # noqa: E402
from lsprotocol import types as lsp  # noqa: E402
from pygls.exceptions import JsonRpcInvalidParams  # noqa: E402
from pytest_lsp import ClientServerConfig, LanguageClient, client_capabilities  # noqa: E402

from thinknet_dsl.syntax.format import format_source  # noqa: E402

pytestmark = pytest.mark.asyncio(loop_scope="module")

LIB = """\
type part "a piece of the kit"

predicate holding(p: part "the part held")
  "the gripper holds p"
predicate hand_empty "the gripper holds nothing"

/// Take a part with the gripper.
action Pick(p: part "the part to take") {
  requires hand_empty
  effect   holding(p), not hand_empty
}

/// Put the held part down.
action Drop(p: part "the part to put down") {
  requires holding(p)
  effect   hand_empty, not holding(p)
}
"""

MAIN = """\
import "lib.tnet"

/// Move one part: take it, then put it down.
task Move(p: part "the part to move") {
  subtasks Pick "take it 😀", Drop
  sequence Pick(p) Drop(p)
}

manager Move
"""


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("kb")
    (folder / "lib.tnet").write_text(LIB, encoding="utf-8")
    (folder / "main.tnet").write_text(MAIN, encoding="utf-8")
    return folder


@pytest_lsp.fixture(
    config=ClientServerConfig(server_command=[sys.executable, "-m", "thinknet_dsl.cli", "lsp"]), scope="module"
)
async def client(lsp_client: LanguageClient, folder: Path):
    await lsp_client.initialize_session(
        lsp.InitializeParams(
            capabilities=client_capabilities("visual-studio-code"),
            workspace_folders=[lsp.WorkspaceFolder(uri=folder.as_uri(), name="kb")],
        )
    )
    yield
    await lsp_client.shutdown_session()


class Published(dict):
    """The client's latest diagnostics by URI that also logs every publication, in order."""

    def __init__(self) -> None:
        super().__init__()
        self.log: list[tuple[str, list[lsp.Diagnostic]]] = []

    def __setitem__(self, uri: str, diagnostics: list[lsp.Diagnostic]) -> None:
        super().__setitem__(uri, diagnostics)
        self.log.append((uri, list(diagnostics)))


class Documents:
    """Open documents of the test client, with their versions."""

    def __init__(self, client: LanguageClient, folder: Path) -> None:
        self.client, self.folder, self.versions = client, folder, {}
        self.published = client.diagnostics = Published()

    def uri(self, name: str) -> str:
        return (self.folder / name).as_uri()

    async def open(self, name: str, text: str) -> list[lsp.Diagnostic]:
        uri = self.uri(name)
        if uri in self.versions:
            return await self.change(name, text)
        self.versions[uri] = 1
        since = len(self.published.log)
        self.client.text_document_did_open(
            lsp.DidOpenTextDocumentParams(lsp.TextDocumentItem(uri=uri, language_id="tnet", version=1, text=text))
        )
        return await self.diagnostics(uri, since)

    async def change(self, name: str, text: str, span: lsp.Range | None = None) -> list[lsp.Diagnostic]:
        """Replace the whole text, or (with `span`) that range of it, as an editor does."""
        uri = self.uri(name)
        self.versions[uri] += 1
        change = (
            lsp.TextDocumentContentChangeWholeDocument(text)
            if span is None
            else lsp.TextDocumentContentChangePartial(range=span, text=text)
        )
        since = len(self.published.log)
        self.client.text_document_did_change(
            lsp.DidChangeTextDocumentParams(
                lsp.VersionedTextDocumentIdentifier(uri=uri, version=self.versions[uri]), [change]
            )
        )
        return await self.diagnostics(uri, since)

    async def diagnostics(self, uri: str, since: int) -> list[lsp.Diagnostic]:
        """The first diagnostics published for `uri` after the `since`-th publication."""
        for _ in range(2000):
            found = [d for u, d in self.published.log[since:] if u == uri]
            if found:
                return found[0]
            await asyncio.sleep(0.01)
        raise TimeoutError(f"no diagnostics for {uri}")


@pytest.fixture(scope="module")
def docs(client: LanguageClient, folder: Path) -> Documents:
    return Documents(client, folder)


def at(text: str, marker: str, after: int = 0) -> lsp.Position:
    """The position (UTF-16, as VS Code counts) of the first `marker` in `text`, plus `after` characters."""
    offset = text.index(marker) + after
    line = text.count("\n", 0, offset)
    column = text[text.rfind("\n", 0, offset) + 1 : offset]
    return lsp.Position(line, len(column.encode("utf-16-le")) // 2)


def doc(client: LanguageClient, docs: Documents, name: str) -> lsp.TextDocumentIdentifier:
    return lsp.TextDocumentIdentifier(docs.uri(name))


async def test_diagnostics_on_open_and_after_each_change(docs: Documents) -> None:
    found = await docs.open("scratch.tnet", MAIN.replace("Drop(p)", "Dorp(p)"))
    assert sorted(d.code for d in found) == ["TN201", "TN306"]  # `Dorp` undeclared, listed `Drop` unused
    undefined = next(d for d in found if d.code == "TN201")
    assert undefined.severity == lsp.DiagnosticSeverity.Error and undefined.source == "tnetc"
    assert undefined.range.start == at(MAIN.replace("Drop(p)", "Dorp(p)"), "Dorp(p)")
    assert "did you mean `Drop`" in undefined.message
    # an incremental edit that fixes the typo clears the diagnostics
    fixed = await docs.change("scratch.tnet", "Drop", lsp.Range(at(MAIN, "Drop(p)"), at(MAIN, "Drop(p)", 4)))
    assert fixed == []
    broken = await docs.change("scratch.tnet", MAIN.replace("sequence Pick(p)", "sequence Pick(p"))
    assert broken and broken[0].code == "TN101"
    assert broken[0].range.start.line == MAIN.count("\n", 0, MAIN.index("sequence"))


async def test_errors_in_an_import_show_at_the_import_line(docs: Documents, folder: Path) -> None:
    (folder / "bad_lib.tnet").write_text("type part\naction Pick(p: prat) { }\n", encoding="utf-8")
    found = await docs.open("uses_bad.tnet", 'import "bad_lib.tnet"\n\n' + MAIN.split("\n", 1)[1])
    summary = [d for d in found if d.range.start.line == 0]
    assert len(summary) == 1 and "bad_lib.tnet" in summary[0].message
    assert summary[0].related_information[0].location.uri == docs.uri("bad_lib.tnet")
    assert summary[0].related_information[0].location.range.start == lsp.Position(1, 15)


async def test_hover_shows_a_task_words_signature_doc_and_subtasks(client: LanguageClient, docs: Documents) -> None:
    await docs.open("main.tnet", MAIN)
    on_use = await client.text_document_hover_async(
        lsp.HoverParams(doc(client, docs, "main.tnet"), at(MAIN, "Move(", 2))
    )
    text = on_use.contents.value
    assert "task Move(p: part)" in text
    assert "Move one part: take it, then put it down." in text
    assert "`Pick`: take it 😀" in text  # the parent's own description of its subtask
    assert "`Drop`: Put the held part down." in text  # the subtask's doc, from the imported file


async def test_hover_on_a_parameter_and_after_wide_characters(client: LanguageClient, docs: Documents) -> None:
    await docs.open("main.tnet", MAIN)
    param = await client.text_document_hover_async(
        lsp.HoverParams(doc(client, docs, "main.tnet"), at(MAIN, "Pick(p)", 5))
    )
    assert "p: part" in param.contents.value and "the part to move" in param.contents.value
    # `Drop` follows an emoji (two UTF-16 units) on its line: the position must still find it
    drop = await client.text_document_hover_async(
        lsp.HoverParams(doc(client, docs, "main.tnet"), at(MAIN, "Drop\n", 1))
    )
    assert "action Drop(p: part)" in drop.contents.value
    assert drop.range.start == at(MAIN, "Drop\n")


async def test_definition_across_an_import(client: LanguageClient, docs: Documents) -> None:
    await docs.open("main.tnet", MAIN)
    found = await client.text_document_definition_async(
        lsp.DefinitionParams(doc(client, docs, "main.tnet"), at(MAIN, "Pick(p)", 1))
    )
    assert found.uri == docs.uri("lib.tnet")
    assert found.range == lsp.Range(at(LIB, "Pick("), at(LIB, "Pick(", 4))
    type_def = await client.text_document_definition_async(
        lsp.DefinitionParams(doc(client, docs, "main.tnet"), at(MAIN, "p: part", 4))
    )
    assert type_def.uri == docs.uri("lib.tnet") and type_def.range.start == at(LIB, "part")


async def test_references_in_every_file(client: LanguageClient, docs: Documents) -> None:
    await docs.open("main.tnet", MAIN)
    found = await client.text_document_references_async(
        lsp.ReferenceParams(
            text_document=doc(client, docs, "main.tnet"),
            position=at(MAIN, "Drop(p)"),
            context=lsp.ReferenceContext(include_declaration=True),
        )
    )
    places = {(Path(lsp_uri_path(r.uri)).name, r.range.start.line) for r in found}
    assert ("lib.tnet", LIB.count("\n", 0, LIB.index("action Drop"))) in places
    assert ("main.tnet", 4) in places and ("main.tnet", 5) in places


def lsp_uri_path(uri: str) -> str:
    from urllib.parse import unquote, urlparse

    return unquote(urlparse(uri).path)


def labels(result: lsp.CompletionList | list[lsp.CompletionItem] | None) -> list[str]:
    items = result.items if isinstance(result, lsp.CompletionList) else result or []
    return [item.label for item in items]


async def complete(client: LanguageClient, docs: Documents, text: str, position: lsp.Position) -> list[str]:
    await docs.open("complete.tnet", text)
    return labels(
        await client.text_document_completion_async(lsp.CompletionParams(doc(client, docs, "complete.tnet"), position))
    )


async def test_completion_where_task_words_types_and_predicates_stand(client: LanguageClient, docs: Documents) -> None:
    in_sequence = MAIN.replace("sequence Pick(p) Drop(p)", "sequence Pick(p) ")
    found = await complete(client, docs, in_sequence, at(in_sequence, "sequence Pick(p) ", 17))
    assert found[:2] == ["Pick", "Drop"]  # the task's own subtasks, not every word
    assert "Move" not in found
    in_args = MAIN.replace("Drop(p)\n", "Drop()\n")
    found = await complete(client, docs, in_args, at(in_args, "Drop()", 5))
    assert "p =" in found and "p" in found and "_" in found
    in_subtasks = MAIN.replace(", Drop\n", ", \n")
    found = await complete(client, docs, in_subtasks, at(in_subtasks, '😀", ', 4))
    assert {"Pick", "Drop"} <= set(found) and "hand_empty" not in found
    in_type = MAIN.replace('Move(p: part "the part to move")', "Move(p: pa)")
    found = await complete(client, docs, in_type, at(in_type, "p: pa", 5))
    assert {"part", "text", "int", "list"} <= set(found) and "Pick" not in found
    in_requires = LIB.replace("requires holding(p)", "requires ")
    found = await complete(client, docs, in_requires, at(in_requires, "requires \n", 9))
    assert set(found) == {"holding", "hand_empty"}


async def test_no_completion_inside_a_string(client: LanguageClient, docs: Documents) -> None:
    assert await complete(client, docs, MAIN, at(MAIN, "the part to move", 4)) == []


async def test_document_symbols(client: LanguageClient, docs: Documents) -> None:
    await docs.open("lib.tnet", LIB)
    found = await client.text_document_document_symbol_async(lsp.DocumentSymbolParams(doc(client, docs, "lib.tnet")))
    assert [(s.name, s.kind) for s in found] == [
        ("part", lsp.SymbolKind.Class),
        ("holding", lsp.SymbolKind.Interface),
        ("hand_empty", lsp.SymbolKind.Interface),
        ("Pick", lsp.SymbolKind.Function),
        ("Drop", lsp.SymbolKind.Function),
    ]
    pick = found[3]
    assert pick.selection_range == lsp.Range(at(LIB, "Pick("), at(LIB, "Pick(", 4))
    assert pick.range.start.line == LIB.count("\n", 0, LIB.index("action Pick"))
    assert pick.range.end.line == LIB.count("\n", 0, LIB.index("}\n\n/// Put"))
    assert [c.name for c in pick.children] == ["p"]


async def test_formatting_replaces_the_document_with_its_canonical_layout(
    client: LanguageClient, docs: Documents
) -> None:
    untidy = MAIN.replace("sequence Pick(p) Drop(p)", "sequence    Pick( p )Drop(p)")
    await docs.open("format.tnet", untidy)
    options = lsp.FormattingOptions(tab_size=2, insert_spaces=True)
    edits = await client.text_document_formatting_async(
        lsp.DocumentFormattingParams(doc(client, docs, "format.tnet"), options)
    )
    assert len(edits) == 1 and edits[0].range.start == lsp.Position(0, 0)
    assert edits[0].range.end == lsp.Position(untidy.count("\n"), 0)
    assert edits[0].new_text == format_source(untidy)
    assert "sequence Pick(p) Drop(p)" in edits[0].new_text
    await docs.change("format.tnet", format_source(untidy))
    again = await client.text_document_formatting_async(
        lsp.DocumentFormattingParams(doc(client, docs, "format.tnet"), options)
    )
    assert list(again or []) == []
    await docs.change("format.tnet", untidy.replace("Pick( p )", "Pick( p"))
    broken = await client.text_document_formatting_async(
        lsp.DocumentFormattingParams(doc(client, docs, "format.tnet"), options)
    )
    assert list(broken or []) == []


async def test_rename_a_task_word_in_every_file(client: LanguageClient, docs: Documents) -> None:
    await docs.open("main.tnet", MAIN)
    where = lsp.TextDocumentPositionParams(doc(client, docs, "main.tnet"), at(MAIN, "Pick(p)", 2))
    ready = await client.text_document_prepare_rename_async(
        lsp.PrepareRenameParams(where.text_document, where.position)
    )
    assert ready == lsp.Range(at(MAIN, "Pick(p)"), at(MAIN, "Pick(p)", 4))
    edit = await client.text_document_rename_async(lsp.RenameParams(where.text_document, where.position, "Grab"))
    assert {docs.uri("main.tnet"), docs.uri("lib.tnet")} <= set(edit.changes)
    assert docs.uri("uses_bad.tnet") not in edit.changes  # its `Pick` is bad_lib.tnet's, another word
    assert {e.range.start.line for e in edit.changes[docs.uri("main.tnet")]} == {4, 5}
    lib_edits = edit.changes[docs.uri("lib.tnet")]
    assert [(e.range, e.new_text) for e in lib_edits] == [(lsp.Range(at(LIB, "Pick("), at(LIB, "Pick(", 4)), "Grab")]
    # a parameter is not renamed, nor a word to a name already declared
    param = lsp.PrepareRenameParams(where.text_document, at(MAIN, "Pick(p)", 5))
    assert await client.text_document_prepare_rename_async(param) is None
    with pytest.raises(Exception, match="already declared"):
        await client.text_document_rename_async(lsp.RenameParams(where.text_document, where.position, "Drop"))


PAINT = """\
type thing
type colour

/// The red paint.
constant red: colour
predicate painted(t: thing, c: colour)

/// Paint a thing red.
action PaintRed(t: thing "what to paint") {
  effect painted(t, red)
}

problem one {
  objects {
    x: thing
  }
  goal {
    painted(x, red)
  }
}
"""


async def test_a_constant_hovers_goes_to_its_declaration_and_renames(client: LanguageClient, docs: Documents) -> None:
    assert [d.code for d in await docs.open("paint.tnet", PAINT)] == ["TN307"]  # no manager: a warning only
    here = doc(client, docs, "paint.tnet")
    hover = await client.text_document_hover_async(lsp.HoverParams(here, at(PAINT, "red)\n}", 1)))
    assert "constant red: colour" in hover.contents.value and "The red paint." in hover.contents.value
    found = await client.text_document_definition_async(lsp.DefinitionParams(here, at(PAINT, "red)\n  }")))
    assert found.range.start == at(PAINT, "red: colour")
    where = at(PAINT, "red)\n}")
    assert await client.text_document_prepare_rename_async(lsp.PrepareRenameParams(here, where)) == lsp.Range(
        where, at(PAINT, "red)\n}", 3)
    )
    edit = await client.text_document_rename_async(lsp.RenameParams(here, where, "crimson"))
    starts = sorted((e.range.start.line, e.range.start.character) for e in edit.changes[docs.uri("paint.tnet")])
    assert starts == sorted((p.line, p.character) for p in (at(PAINT, "red:"), where, at(PAINT, "red)\n  }")))


async def test_a_change_in_an_open_import_rechecks_its_importer(docs: Documents) -> None:
    await docs.open("main.tnet", MAIN)
    since = len(docs.published.log)
    await docs.open("lib.tnet", LIB)
    assert await docs.diagnostics(docs.uri("main.tnet"), since) == []
    since = len(docs.published.log)
    await docs.change("lib.tnet", LIB.replace("action Drop", "action Release"))
    found = await docs.diagnostics(docs.uri("main.tnet"), since)
    assert {d.code for d in found} == {"TN201"}
    since = len(docs.published.log)
    await docs.change("lib.tnet", LIB)
    assert await docs.diagnostics(docs.uri("main.tnet"), since) == []


async def test_requests_outside_the_text_answer_empty(client: LanguageClient, docs: Documents) -> None:
    await docs.open("main.tnet", MAIN)
    far = lsp.Position(500, 3)
    assert await client.text_document_hover_async(lsp.HoverParams(doc(client, docs, "main.tnet"), far)) is None
    assert (
        await client.text_document_definition_async(lsp.DefinitionParams(doc(client, docs, "main.tnet"), far)) is None
    )
    # a document the client never opened (here, whose file does not exist): an invalid-params error
    missing = lsp.TextDocumentIdentifier((docs.folder / "missing" / "gone.tnet").as_uri())
    with pytest.raises(JsonRpcInvalidParams, match=r"gone\.tnet` is not open"):
        await client.text_document_hover_async(lsp.HoverParams(missing, lsp.Position(0, 0)))
    with pytest.raises(JsonRpcInvalidParams, match=r"gone\.tnet` is not open"):
        await client.text_document_completion_async(lsp.CompletionParams(missing, lsp.Position(0, 0)))
    hover = await client.text_document_hover_async(lsp.HoverParams(doc(client, docs, "main.tnet"), at(MAIN, "Move(")))
    assert hover is not None  # still serving
