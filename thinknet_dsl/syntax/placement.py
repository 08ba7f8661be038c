"""Put a source's `//` comments and blank lines into its formatted text.

The printer works from the IR, which has no comments, so `place(source, formatted)` merges them
back: it lines up the code tokens of both texts (the top-level declarations first, then the tokens
of each; strings compared by value, so a string may change its spelling) and keeps every comment
next to the token it was next to in the source.

- A comment on its own line goes on its own line before the line of the token that followed it,
  above that line's `///` doc comments (indented like that line, one level more before a closing
  bracket); at the end of the file it stays at the end.
- A comment after code goes at the end of the line of the token before it, two blanks after it; a
  second comment for the same line goes on its own line below.
- Neither ever goes inside a multi-line string or after a `///` doc comment.
- A blank line before or after an own-line comment, and a blank line before a line that starts with
  a token that started a line after a blank line in the source, are kept (runs of them become one),
  except at the start of a file or body and before a closing bracket.

Every comment comes out exactly once, and placing the comments of already placed text changes nothing.
"""

from __future__ import annotations

import bisect
import re
from difflib import SequenceMatcher
from typing import NamedTuple

from thinknet_dsl.syntax.keywords import DECLARATIONS
from thinknet_dsl.syntax.parse import string_value

INDENT = "  "
_CLOSERS = ("}", ")", "]")
_DEPTH = {"{": 1, "(": 1, "[": 1, "}": -1, ")": -1, "]": -1}
_DECLARATIONS = frozenset(DECLARATIONS)
#: The most pairs of items `_aligned` gives `SequenceMatcher` (about 200 tokens a side).
_MATCHER_WORK = 40_000
_TOKENS = re.compile(
    r'(?P<string>"""[^"\\]*(?:(?:\\.|"(?!""))[^"\\]*)*(?:"""|\Z)|"[^"\\\n]*(?:\\.[^"\\\n]*)*(?:"|$))'
    r"|(?P<doc>///(?!/)[^\n]*)"
    r"|(?P<comment>//[^\n]*)"
    r"|(?P<word>[A-Za-z0-9_.\-]+)"
    r"|(?P<blank>\s+)"
    r"|(?P<other>.)",
    re.DOTALL | re.MULTILINE,
)


class _Token(NamedTuple):
    kind: str
    #: What must be equal for two tokens to be the same: a string's value, a doc comment's text.
    key: tuple[str, str]
    start: int
    end: int


def _key(kind: str, text: str) -> tuple[str, str]:
    if kind == "string":
        try:
            return kind, string_value(text)
        except (ValueError, IndexError):  # an unterminated string in a broken file
            return kind, text
    if kind == "doc":  # a one-line doc comment is the same as the doc string it may have been
        return "string", text[3:].strip()
    return kind, text


def _tokens(text: str) -> list[_Token]:
    """Code tokens and comments of `text`, blanks left out."""
    return [
        _Token(m.lastgroup, _key(m.lastgroup, m.group()), m.start(), m.end())
        for m in _TOKENS.finditer(text)
        if m.lastgroup != "blank"
    ]


class _Lines:
    """Line arithmetic over one text: 0-based line numbers of offsets, blank and first-on-line tests."""

    def __init__(self, text: str) -> None:
        self.text = text
        self.starts = [0] + [m.end() for m in re.finditer("\n", text)]
        self.lines = text.split("\n")

    def of(self, offset: int) -> int:
        return bisect.bisect_right(self.starts, offset) - 1

    def blank(self, line: int) -> bool:
        return 0 <= line < len(self.lines) and not self.lines[line].strip()

    def first_on_line(self, offset: int) -> bool:
        return not self.text[self.starts[self.of(offset)] : offset].strip()


def _declarations(tokens: list[_Token]) -> list[int]:
    """Where the top-level declarations (with their doc comments) start in `tokens`, 0 first."""
    starts, depth = [0], 0
    for index, token in enumerate(tokens):
        if token.kind == "other":
            depth += _DEPTH.get(token.key[1], 0)
        elif depth == 0 and token.kind == "word" and token.key[1] in _DECLARATIONS:
            start = index
            while start > 0 and tokens[start - 1].kind == "doc":
                start -= 1
            if start > starts[-1]:
                starts.append(start)
    return starts


def _aligned(a: list[tuple[str, str]], b: list[tuple[str, str]]) -> list[tuple[int, int]]:
    """Index pairs of the items `a` and `b` share in order. `SequenceMatcher` takes time that
    grows with the cube of the length of repetitive lists (a thousand tokens of `A | A | ...`
    take seconds), so longer lists are aligned by their common ends and `_walk` between them."""
    if a == b:
        return [(i, i) for i in range(len(a))]
    if len(a) * len(b) <= _MATCHER_WORK:
        blocks = SequenceMatcher(None, a, b, autojunk=False).get_matching_blocks()
        return [(block.a + k, block.b + k) for block in blocks for k in range(block.size)]
    head = _common_start(a, b)
    tail = _common_start(a[head:][::-1], b[head:][::-1])
    if not head and not tail:
        return _walk(a, b)
    inner = _aligned(a[head : len(a) - tail], b[head : len(b) - tail])
    ends = [(len(a) - tail + k, len(b) - tail + k) for k in range(tail)]
    return [(i, i) for i in range(head)] + [(head + i, head + j) for i, j in inner] + ends


def _common_start(a: list[tuple[str, str]], b: list[tuple[str, str]]) -> int:
    return next((i for i, (x, y) in enumerate(zip(a, b, strict=False)) if x != y), min(len(a), len(b)))


def _walk(a: list[tuple[str, str]], b: list[tuple[str, str]], reach: int = 16) -> list[tuple[int, int]]:
    """Index pairs of equal items found by walking `a` and `b` together, skipping at most `reach`
    items of either to find the next pair: linear time, for lists too long for `SequenceMatcher`."""
    pairs: list[tuple[int, int]] = []
    i = j = 0
    while i < len(a) and j < len(b):
        if a[i] == b[j]:
            pairs.append((i, j))
            i, j = i + 1, j + 1
            continue
        in_b = next((k for k in range(j + 1, min(j + reach, len(b))) if b[k] == a[i]), None)
        in_a = next((k for k in range(i + 1, min(i + reach, len(a))) if a[k] == b[j]), None)
        if in_b is not None and (in_a is None or in_b - j <= in_a - i):
            j = in_b
        elif in_a is not None:
            i = in_a
        else:
            i, j = i + 1, j + 1
    return pairs


def _matches(source: list[_Token], output: list[_Token]) -> dict[int, int]:
    """Source code token index -> output token index, for the tokens the two texts share in order:
    declarations are lined up first (by keyword and name), then the tokens of each pair."""
    chunks = []
    for tokens in (source, output):
        starts = _declarations(tokens)
        chunks.append(list(zip(starts, [*starts[1:], len(tokens)], strict=True)))
    keys = [
        [tuple(t.key for t in tokens[a:b] if t.kind != "doc")[:2] for a, b in spans]
        for tokens, spans in zip((source, output), chunks, strict=True)
    ]
    matched: dict[int, int] = {}
    for i, j in _aligned(*keys):
        (a, a_end), (b, b_end) = chunks[0][i], chunks[1][j]
        pairs = _aligned([t.key for t in source[a:a_end]], [t.key for t in output[b:b_end]])
        matched.update((a + x, b + y) for x, y in pairs)
    return matched


def place(source: str, formatted: str) -> str:
    """`formatted` (the printer's text for `source`) with the comments and kept blank lines of `source`."""
    tokens = _tokens(source)
    code = [t for t in tokens if t.kind != "comment"]
    output = _tokens(formatted)
    matched = _matches(code, output)
    src, out = _Lines(source), _Lines(formatted)
    lines = formatted.split("\n")[:-1] if formatted else []
    count = len(lines)
    first = [out.of(t.start) for t in output]
    last = [out.of(t.end - 1) for t in output]
    # continues[n]: a token (a multi-line string) runs on from line n into line n + 1.
    continues = [False] * (count + 1)
    for start, end in zip(first, last, strict=True):
        for n in range(start, end):
            continues[n] = True
    ends_with_doc = {last[k] for k, t in enumerate(output) if t.kind == "doc"}
    # head[n]: the first of the `///` lines right above line n, or n; nothing comes between them.
    head = list(range(count + 1))
    for n in range(1, count + 1):
        if n - 1 in ends_with_doc and lines[n - 1].lstrip().startswith("///"):
            head[n] = head[n - 1]
    # output line -> the source token its first token came from
    starters = {first[k]: i for i, k in matched.items() if out.first_on_line(output[k].start)}

    def before(line: int) -> int:
        while line > 0 and line < count and continues[line - 1]:
            line -= 1
        return head[line]

    positions = [t.start for t in code]
    # the output token of the nearest matched code token from index i on, and up to index i
    onward: list[int | None] = [None] * (len(code) + 1)
    for i in range(len(code) - 1, -1, -1):
        onward[i] = matched.get(i, onward[i + 1])
    upto: list[int | None] = [None] * (len(code) + 1)  # shifted by one: upto[i + 1] is up to i
    for i in range(len(code)):
        upto[i + 1] = matched.get(i, upto[i])

    def next_code(offset: int) -> int | None:
        return onward[bisect.bisect_left(positions, offset)]

    slots: dict[tuple[int, int], list[_Token]] = {}  # (line, 0 before it | 1 at its end) -> comments
    for comment in (t for t in tokens if t.kind == "comment"):
        own_line = src.first_on_line(comment.start)
        previous = upto[bisect.bisect_left(positions, comment.start)]
        if not own_line and previous is not None:
            line = last[previous]
            while continues[line]:
                line += 1
            slot = (before(line + 1), 0) if line in ends_with_doc else (line, 1)
        else:
            following = next_code(comment.end)
            slot = (before(first[following]) if following is not None else count, 0)
        slots.setdefault(slot, []).append(comment)

    result: list[str] = []

    def blank_line() -> None:
        previous = result[-1].rstrip() if result else ""
        if result and previous and not previous.endswith(("{", "(")):
            result.append("")

    def comment_block(line: int, comments: list[_Token]) -> None:
        target = lines[line] if line < count else ""
        indent = target[: len(target) - len(target.lstrip())]
        if target.lstrip().startswith(_CLOSERS):
            indent += INDENT
        for comment in comments:
            n = src.of(comment.start)
            if src.first_on_line(comment.start) and src.blank(n - 1):
                blank_line()
            result.append(indent + source[comment.start : comment.end].rstrip())
        n = src.of(comments[-1].start)
        closing = target.lstrip().startswith(_CLOSERS)
        if src.first_on_line(comments[-1].start) and src.blank(n + 1) and line < count and not closing:
            blank_line()

    spaced = set()  # output lines that get a blank line before them
    for n, origin in starters.items():
        token = code[origin]
        opens = not lines[n].lstrip().startswith(_CLOSERS) and (n == 0 or not continues[n - 1])
        if opens and src.first_on_line(token.start) and src.blank(src.of(token.start) - 1):
            spaced.add(head[n])

    for n in range(count + 1):
        leading = slots.get((n, 0), [])
        trailing = slots.get((n, 1), [])
        if len(trailing) > 1:
            slots.setdefault((n + 1, 0), []).extend(trailing[1:])
            slots[(n + 1, 0)].sort(key=lambda t: t.start)
        if leading:
            comment_block(n, leading)
        if n == count:
            break
        if n in spaced:
            blank_line()
        text = lines[n]
        if trailing:
            text += "  " + source[trailing[0].start : trailing[0].end].rstrip()
        inside = n > 0 and continues[n - 1]
        if inside or not (text == "" and result and result[-1] == ""):
            result.append(text)
    return "\n".join(result) + "\n" if result else ""
