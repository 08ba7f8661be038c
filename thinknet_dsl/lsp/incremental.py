"""Parsing a file again after an edit: only the top-level declarations whose text changed.

A file is cut where the parser's own error recovery cuts it (at a declaration keyword, with its
doc comment, at the start of a line) and each piece is parsed alone, shifted to its lines, as the
recovery does. When every piece parses, their declarations are exactly the whole file's (no token
but a triple-quoted string spans lines, and each piece ends the way a whole declaration does);
when one fails, the whole-file parse returns the same pieces through its recovery. The exception,
a triple-quoted string that hides a line starting with a keyword, fails a piece that holds triple
quotes: then the whole file is parsed as one, as it is when the pieces together reach a bound of a
whole file (`MAX_TOKENS`, `MAX_SYNTAX_ERRORS`). Pieces are kept by their text: a piece that an edit
above it only moved is not parsed again, its spans are moved.
"""

from __future__ import annotations

from dataclasses import replace

from thinknet_dsl.base import limits
from thinknet_dsl.base.lines import normalize
from thinknet_dsl.model import ir
from thinknet_dsl.syntax.parse import PARSE_FAILURES, ParseResult, parse_text, split_declarations

#: Values inside IR nodes that hold no span: names, literals, limits and properties.
_PLAIN = frozenset({str, int, float, bool, type(None), list, dict})


def _moved(value: object, lines: int) -> object:
    """`value` with every span in it `lines` lines further down (nodes are rebuilt without
    validating again)."""
    if type(value) in _PLAIN:
        return value
    if isinstance(value, ir.Span):
        return value._replace(line=value.line + lines, end_line=value.end_line + lines)
    if isinstance(value, tuple):
        return tuple([_moved(v, lines) for v in value])
    return ir.rebuild(type(value), [_moved(v, lines) for v in value.__dict__.values()])


def _moved_result(result: ParseResult, lines: int) -> ParseResult:
    module = _moved(result.module, lines)
    assert isinstance(module, ir.Module)
    diagnostics = [replace(d, span=d.span and _moved(d.span, lines)) for d in result.diagnostics]
    return ParseResult(module, diagnostics, result.broken_names, result.tokens)


class IncrementalParser:
    """`parse_text` with a memory of the pieces of each file it parsed last."""

    def __init__(self) -> None:
        self._pieces: dict[str, dict[str, tuple[int, ParseResult]]] = {}

    def parse(self, text: str, path: str = "<string>") -> ParseResult:
        """What `parse_text(text, path)` returns, parsing only the pieces not seen last time (a
        piece that only moved up or down has its spans moved)."""
        text = normalize(text)
        known = self._pieces.get(path, {})
        kept: dict[str, tuple[int, ParseResult]] = {}
        results: list[ParseResult] = []
        line, tokens, failed = 1, 0, 0
        for piece in split_declarations(text):
            first, result = kept.get(piece) or known.get(piece) or (0, None)
            if result is None:
                result = parse_text(piece, path, first_line=line)
            elif first != line:
                result = _moved_result(result, line - first)
            broken = any(d.code in PARSE_FAILURES for d in result.diagnostics)
            tokens, failed = tokens + result.tokens, failed + broken
            # a triple-quoted string hid a keyword line, or a bound of the whole file is reached
            if (broken and '"""' in piece) or tokens > limits.MAX_TOKENS or failed >= limits.MAX_SYNTAX_ERRORS:
                self._pieces[path] = {}
                return parse_text(text, path)
            kept[piece] = (line, result)
            results.append(result)
            line += piece.count("\n")
        self._pieces[path] = kept
        return ParseResult(
            ir.Module(path=path, declarations=tuple(d for r in results for d in r.module.declarations)),
            [d for r in results for d in r.diagnostics],
            {name for r in results for name in r.broken_names},
            tokens,
        )
