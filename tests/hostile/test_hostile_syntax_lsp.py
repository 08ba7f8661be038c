"""The language server on hostile `.tnet` text (issue 11): CR-only documents, deep nesting.

LSP counts lines as CR, LF and CRLF end them; positions of diagnostics and the range of a
formatting edit must agree with that, and formatting a file past the nesting bound answers no edit.
"""

from __future__ import annotations

import asyncio
import re
import sys

import pytest
from conftest import need_extra

need_extra("lsp", "dev")  # pygls, and pytest-lsp of the test tools

import pytest_lsp  # noqa: E402
from lsprotocol import types as lsp  # noqa: E402
from pytest_lsp import ClientServerConfig, LanguageClient, client_capabilities  # noqa: E402

from thinknet_dsl.syntax.format import format_source  # noqa: E402

pytestmark = pytest.mark.asyncio(loop_scope="module")

#: Nested lists x5,000 and `((A)*)*` x2,000: they passed check, then crashed formatting.
LISTS, PATTERN = "[" * 5_000 + "]" * 5_000, "(" * 2_000 + "A" + ")*" * 2_000
DEEP = {
    "lists": "domain d\ntype part\nproblem kit {\n  objects { screw: part { sizes = " + LISTS + " } }\n}\n",
    "pattern": "action A {}\ntask T {\n  subtasks A\n  sequence " + PATTERN + "\n}\n",
}


@pytest_lsp.fixture(
    config=ClientServerConfig(server_command=[sys.executable, "-m", "thinknet_dsl.cli", "lsp"]), scope="module"
)
async def client(lsp_client: LanguageClient, tmp_path_factory: pytest.TempPathFactory):
    folder = tmp_path_factory.mktemp("lsp")
    await lsp_client.initialize_session(
        lsp.InitializeParams(
            capabilities=client_capabilities("visual-studio-code"),
            workspace_folders=[lsp.WorkspaceFolder(uri=folder.as_uri(), name="kb")],
        )
    )
    lsp_client.folder = folder
    lsp_client.published = {}
    lsp_client.diagnostics = lsp_client.published
    yield
    await lsp_client.shutdown_session()


async def _open(client: LanguageClient, name: str, text: str) -> tuple[str, list[lsp.Diagnostic]]:
    uri = (client.folder / name).as_uri()
    client.text_document_did_open(lsp.DidOpenTextDocumentParams(lsp.TextDocumentItem(uri, "tnet", 1, text)))
    for _ in range(3000):
        if uri in client.published:
            return uri, client.published[uri]
        await asyncio.sleep(0.01)
    raise TimeoutError(f"no diagnostics for {uri}")


def _lsp_lines(text: str) -> list[str]:
    """The document's lines as the protocol defines them: ended by CR, LF or CRLF."""
    return re.split(r"\r\n|\r|\n", text)


async def test_lsp_positions_and_formatting_of_a_cr_only_document(client: LanguageClient) -> None:
    text = "domain d\r\rtask T {\r  subtasks  Nope\r}\r"
    uri, found = await _open(client, "cr.tnet", text)
    (undefined,) = [d for d in found if d.code == "TN201"]
    start, end = undefined.range.start, undefined.range.end
    assert _lsp_lines(text)[start.line][start.character : end.character] == "Nope"
    edits = await client.text_document_formatting_async(
        lsp.DocumentFormattingParams(lsp.TextDocumentIdentifier(uri), lsp.FormattingOptions(2, True))
    )
    (edit,) = edits
    lines = _lsp_lines(text)
    assert edit.range.start == lsp.Position(0, 0) and edit.range.end == lsp.Position(len(lines) - 1, len(lines[-1]))
    assert edit.new_text == format_source(text) and "\r" not in edit.new_text


@pytest.mark.parametrize("kind", sorted(DEEP))
async def test_lsp_formatting_of_deep_nesting_answers_no_edit(client: LanguageClient, kind: str) -> None:
    uri, found = await _open(client, f"deep-{kind}.tnet", DEEP[kind])
    assert [d.code for d in found if d.code.startswith("TN1")] == ["TN107"]
    edits = await client.text_document_formatting_async(
        lsp.DocumentFormattingParams(lsp.TextDocumentIdentifier(uri), lsp.FormattingOptions(2, True))
    )
    assert list(edits or []) == []
