"""The comment scanner: comments found where the lexer ignores them, never inside strings."""

from __future__ import annotations

from pathlib import Path

from thinknet_dsl.syntax.comments import Comment, comments
from thinknet_dsl.syntax.parse import parse_text

EXAMPLES = Path(__file__).parent.parent / "examples"


def test_comments_on_their_own_line_and_after_code():
    text = '// head\ntype part "a part"  // trailing\n  // indented\n'
    assert comments(text) == [
        Comment(1, 1, "// head", True),
        Comment(2, 21, "// trailing", False),
        Comment(3, 3, "// indented", True),
    ]


def test_slashes_inside_strings_are_not_comments():
    text = 'type part "http://x" // real\ntask T { rule """ a // b\n still "" // inside """ }\n'
    assert [c.text for c in comments(text)] == ["// real"]


def test_doc_comments_are_not_listed_but_four_slashes_are_a_comment():
    text = "/// the doc\n//// a rule line\ntype part\n"
    assert comments(text) == [Comment(2, 1, "//// a rule line", True)]


def test_an_unterminated_string_runs_to_the_end_of_its_line():
    text = 'type part "open // not a comment\n// a comment\n'
    assert [c.line for c in comments(text)] == [2]


def test_removing_the_comments_found_leaves_what_the_parser_reads():
    """Blanking every comment found changes nothing the parser sees (spans aside)."""
    for path in EXAMPLES.glob("*.tnet"):
        text = path.read_text(encoding="utf-8")
        found = comments(text)
        assert found, path
        lines = text.split("\n")
        for comment in found:
            row = lines[comment.line - 1]
            start = comment.column - 1
            assert row[start:].rstrip() == comment.text
            lines[comment.line - 1] = row[:start] + " " * len(row[start:])
        blanked = parse_text("\n".join(lines), str(path))
        original = parse_text(text, str(path))
        assert not blanked.diagnostics
        assert blanked.module.model_dump(exclude={"span"}) == original.module.model_dump(exclude={"span"})
