"""The language server's incremental parser returns what the parser returns for the whole text;
other commands never import the server."""

from __future__ import annotations

import random
import subprocess
import sys
from pathlib import Path

import pytest

from thinknet_dsl.lsp.incremental import IncrementalParser
from thinknet_dsl.syntax.load import load
from thinknet_dsl.syntax.parse import parse_text

EXAMPLES = Path(__file__).parent.parent / "examples"


def same(text: str, parser: IncrementalParser) -> None:
    expected = parse_text(text, "kb.tnet")
    found = parser.parse(text, "kb.tnet")
    assert found.module == expected.module
    assert found.diagnostics == expected.diagnostics
    assert found.broken_names == expected.broken_names


@pytest.mark.parametrize("name", ["clear_table.tnet", "assembly.tnet"])
def test_edits_anywhere_parse_as_the_whole_text_does(name: str) -> None:
    base = (EXAMPLES / name).read_text(encoding="utf-8")
    parser = IncrementalParser()
    same(base, parser)
    chance = random.Random(6)
    for _ in range(12):  # deletions and insertions of characters that break or move declarations
        at = chance.randrange(len(base))
        inserted = chance.choice(['"', "(", "}", "{", ",", "\n", "\n\n", "x", ""])
        edited = base[:at] + inserted + base[at + (inserted == "") :]
        same(edited, parser)


def test_a_moved_declaration_keeps_its_parse_with_moved_spans() -> None:
    text = "type part\n\naction Hold(p: part) { requires holding(p) }\n\npredicate holding(p: part)\n"
    parser = IncrementalParser()
    parser.parse(text, "kb.tnet")
    moved = parser.parse("\n\n" + text, "kb.tnet")
    assert moved.module == parse_text("\n\n" + text, "kb.tnet").module
    action = moved.module.declarations[1]
    assert (action.span.line, action.requires[0].span.line) == (5, 5)


def test_a_triple_quoted_string_that_hides_a_declaration_keyword() -> None:
    text = 'task A {\n  rule """\ntask B is not a declaration here\n"""\n}\n'
    assert not parse_text(text, "kb.tnet").diagnostics
    same(text, IncrementalParser())


def test_load_parses_through_the_given_parser(tmp_path: Path) -> None:
    (tmp_path / "kb.tnet").write_text("type part\n", encoding="utf-8")
    seen: list[str] = []

    def spy(text: str, path: str):
        seen.append(path)
        return parse_text(text, path)

    load(tmp_path / "kb.tnet", parse=spy)
    load(tmp_path / "kb.tnet")
    assert len(seen) == 1 and seen[0].endswith("kb.tnet")


def test_other_commands_do_not_import_the_server() -> None:
    code = (
        "import sys; from click.testing import CliRunner; from thinknet_dsl.cli import main; "
        "CliRunner().invoke(main, ['--help']); CliRunner().invoke(main, ['lsp', '--help']); "
        "CliRunner().invoke(main, ['check', '--no-cache', 'examples/clear_table.tnet']); "
        "print(sorted({m.split('.')[0] for m in sys.modules} & {'pygls', 'lsprotocol'}))"
    )
    root = Path(__file__).parent.parent
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=root, check=True)
    assert result.stdout.strip() == "[]"
