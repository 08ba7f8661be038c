"""Completion: which names may stand at the cursor, read from the text before it.

The text is often broken while it is typed, so the place is found by scanning tokens from the
start of the enclosing declaration (a keyword at the start of a line), not from the parse: the
statement the cursor is in (`subtasks`, `sequence`, `requires`, `init`, ...), the innermost
bracket and the call it belongs to, and the token before the cursor. The names themselves come
from the symbol index of the document and its imports.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Literal

from thinknet_dsl.lsp.describe import describe, signature
from thinknet_dsl.lsp.index import Kind, Symbol, SymbolIndex, problem_scope
from thinknet_dsl.model import ir
from thinknet_dsl.syntax.keywords import DECLARATION_LINE, DECLARATIONS

CandidateKind = Kind | Literal["keyword"]

STATEMENT_KEYWORDS: dict[str, tuple[str, ...]] = {
    "task": ("subtasks", "sequence", "until", "rule", "clarify"),
    "action": ("requires", "effect", "skill"),
    "problem": ("describe", "objects", "init", "goal", "task"),
    "manager": ("model", "template"),
    "planner": ("tasks", "model", "template"),
    "robot": ("can", "limit"),
    "example": ("input", "output"),
    "test": ("problem", "replay", "assert", "check"),
}
#: Words after which a test's expectation takes names: `plan contains A B`, `expands T`.
_EXPECTATION_WORDS = ("contains", "equals", "expands")

_TOKEN = re.compile(
    r'(?P<string>"""[^"\\]*(?:(?:\\.|"(?!""))[^"\\]*)*(?:"""|\Z)|"[^"\\\n]*(?:\\.[^"\\\n]*)*(?:"|$))'
    r"|(?P<comment>//[^\n]*)"
    r"|(?P<name>[A-Za-z_][A-Za-z0-9_]*)"
    r"|(?P<number>[0-9][0-9.eE+-]*)"
    r"|(?P<punct>[^\sA-Za-z0-9_\"])",
    re.MULTILINE,
)
_PARTIAL = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_OPENING = {")": "(", "]": "[", "}": "{"}


@dataclass(frozen=True)
class Candidate:
    label: str
    kind: CandidateKind
    detail: str = ""
    documentation: str = ""
    #: The text to insert when it differs from the label (`p = ` for a keyword argument).
    insert: str | None = None


@dataclass
class _Bracket:
    char: str
    #: The name written right before an opening `(`: the word or predicate called.
    callee: str | None


@dataclass
class _Place:
    """Where the cursor is, as the token scan found it."""

    decl: str | None = None
    statement: str | None = None
    stack: list[_Bracket] = field(default_factory=list)
    body_opened: bool = False
    closed: bool = False
    previous: tuple[str, ...] = ("", "")
    params: list[str] = field(default_factory=list)
    subtasks: list[str] = field(default_factory=list)
    objects: list[str] = field(default_factory=list)
    #: The task of an example, the problem of a test.
    target: str | None = None
    #: The variables of the `forall` of `requires` the cursor is in (its binder or its condition).
    bound: list[str] = field(default_factory=list)
    #: Whether the last token closed a `forall`'s variables: its condition comes next.
    after_binder: bool = False

    @property
    def braces(self) -> int:
        return sum(1 for b in self.stack if b.char == "{")

    @property
    def call(self) -> _Bracket | None:
        """The innermost bracket when it is a call's `(`."""
        return self.stack[-1] if self.stack and self.stack[-1].char == "(" else None


def _unfinished(match: re.Match[str]) -> bool:
    """Whether this token, the last of the text, leaves the text inside a string or a comment."""
    token = match.group()
    if match.lastgroup == "comment":
        return True
    if match.lastgroup != "string":
        return False
    if token.startswith('"""'):
        return len(token) < 6 or not token.endswith('"""')
    return len(token) < 2 or not token.endswith('"')


def _scan(text: str) -> _Place | None:
    """The place at the end of `text`; None inside a string or a comment."""
    starts = list(DECLARATION_LINE.finditer(text))
    place = _Place()
    begin = starts[-1].start() if starts else len(text)
    tokens = list(_TOKEN.finditer(text, begin))
    if tokens and tokens[-1].end() == len(text) and _unfinished(tokens[-1]):
        return None
    end_of_previous = -1
    for match in tokens:
        kind, token = match.lastgroup, match.group()
        if kind == "comment":
            continue
        adjacent = match.start() == end_of_previous
        end_of_previous = match.end()
        _step(place, kind or "", token, adjacent)
        place.previous = (place.previous[1], token if kind != "string" else '"')
    return place


def _step(place: _Place, kind: str, token: str, adjacent: bool) -> None:
    previous = place.previous[1]
    place.after_binder = False
    if place.decl is None:
        place.decl = token
        return
    if token in "({[" and kind == "punct":
        callee = previous if adjacent and re.fullmatch(r"[A-Za-z_]\w*", previous or "") else None
        place.stack.append(_Bracket(token, callee))
        if token == "{" and place.braces == 1:
            place.body_opened = True
        return
    if token in _OPENING and kind == "punct":
        if place.stack and place.stack[-1].char == _OPENING[token]:
            place.after_binder = place.stack.pop().callee == "forall" and place.statement == "requires"
        place.closed = place.body_opened and not place.stack
        return
    if kind != "name":
        if token == ":" and place.statement == "objects" and place.braces == 2 and previous:
            place.objects.append(previous)
        if token == "," and place.braces == 1 and place.call is None:  # the next condition binds none
            place.bound.clear()
        return
    if place.call and place.call.callee == "forall" and place.statement == "requires" and previous in ("(", ","):
        place.bound.append(token)
    if place.decl in ("task", "action", "predicate") and _in_params(place) and previous in ("(", ","):
        place.params.append(token)
    in_body_statement = place.braces == 1 and place.call is None
    if in_body_statement and token in (*STATEMENT_KEYWORDS.get(place.decl, ()), *_EXPECTATION_WORDS):
        place.statement = token
    elif place.statement == "subtasks" and previous in ("subtasks", ","):
        place.subtasks.append(token)
    elif (place.decl == "example" and previous == "for") or (place.decl == "test" and place.statement == "problem"):
        place.target = place.target or token


def _in_params(place: _Place) -> bool:
    """Whether the cursor is in the parameter list of a declaration's head."""
    return not place.body_opened and bool(place.stack) and place.stack[0].char == "("


def _named(symbols: SymbolIndex, kind: Kind, keep: type | tuple[type, ...] = ir.Node) -> list[Candidate]:
    return [
        Candidate(name, kind, signature(node), describe(Symbol(kind, name), node, symbols))
        for name, node in symbols.declared(kind).items()
        if isinstance(node, keep)
    ]


def _plain(names: list[str], kind: CandidateKind, detail: str = "") -> list[Candidate]:
    return [Candidate(n, kind, detail) for n in dict.fromkeys(names)]


def _types(symbols: SymbolIndex, builtins: bool) -> list[Candidate]:
    found = _named(symbols, "type")
    if builtins:
        found += _plain(sorted(ir.BUILTIN_TYPES), "type", "built-in type")
    return found


def _keyword_args(symbols: SymbolIndex, callee: str | None) -> list[Candidate]:
    word = symbols.node(Symbol("word", callee)) if callee else None
    params = word.params if isinstance(word, (ir.Action, ir.Task)) else ()
    return [Candidate(f"{p.name} =", "param", signature(p), p.description, insert=f"{p.name} = ") for p in params]


def _objects(symbols: SymbolIndex, problem: str | None) -> list[Candidate]:
    if problem is None:
        return []
    declared = symbols.declared("object", problem_scope(problem))
    objects = [Candidate(name, "object", signature(n), getattr(n, "description", "")) for name, n in declared.items()]
    return objects + _named(symbols, "constant")


def _word_list(symbols: SymbolIndex, names: list[str]) -> list[Candidate]:
    """The named task words (a task's subtasks), or every task word when none is listed."""
    words = _named(symbols, "word")
    if not names:
        return words
    by_name = {c.label: c for c in words}
    return [by_name.get(n, Candidate(n, "word")) for n in dict.fromkeys(names)]


def _call_arguments(symbols: SymbolIndex, place: _Place, values: list[Candidate]) -> list[Candidate]:
    """Inside `Word(...)`: after `=` a value, else a keyword of the callee or a value."""
    if place.previous[1] == "=":
        return values
    if place.previous[1] in ("(", ","):
        return _keyword_args(symbols, place.call.callee if place.call else None) + values
    return []


def _in_task(symbols: SymbolIndex, place: _Place) -> list[Candidate]:
    previous = place.previous[1]
    params = _plain([*place.params, ir.UNBOUND], "param") + _named(symbols, "constant")
    if place.statement == "subtasks" and place.call is None and previous in ("subtasks", ","):
        return _named(symbols, "word")
    if place.statement == "sequence":
        if place.call and place.call.callee:
            return _call_arguments(symbols, place, params)
        return _word_list(symbols, place.subtasks)
    if place.statement == "clarify" and previous == "clarify":
        return _plain(place.params, "param")
    return []


def _in_action(symbols: SymbolIndex, place: _Place) -> list[Candidate]:
    values = _plain([*place.params, *place.bound], "param") + _named(symbols, "constant")
    previous = place.previous[1]
    if place.call and place.call.callee == "forall" and place.statement == "requires":
        return _types(symbols, builtins=False) if previous == ":" else []  # a variable is a new name
    if place.after_binder:  # a `forall`'s condition: an atom or a comparison
        return _named(symbols, "predicate") + values
    if place.call:
        return values if place.statement in ("requires", "effect", "skill") else []
    if place.statement == "requires" and previous == "=":  # the right side of `a = b` or `a != b`
        return values
    if place.statement in ("requires", "effect") and previous in (place.statement, ",", "not"):
        return _named(symbols, "predicate")
    return []


def _in_problem(symbols: SymbolIndex, place: _Place) -> list[Candidate]:
    previous = place.previous[1]
    objects = _plain(place.objects, "object") + _named(symbols, "constant")
    if place.statement == "objects" and place.braces == 2 and previous == ":":
        return _types(symbols, builtins=False)
    if place.statement in ("init", "goal") and place.braces == 2:
        if place.call:
            return objects
        return _named(symbols, "predicate") if previous in ("{", ",", "not") else []
    if place.statement == "task":
        if place.call:
            return _call_arguments(symbols, place, objects)
        return _named(symbols, "word", ir.Task) if previous == "task" else []
    return []


def _in_example(symbols: SymbolIndex, place: _Place) -> list[Candidate]:
    if place.braces != 2:
        return []
    if place.statement == "input" and place.previous[1] in ("{", ","):
        return _keyword_args(symbols, place.target)
    if place.statement == "output":
        if place.call:
            return _keyword_args(symbols, place.call.callee) if place.previous[1] in ("(", ",") else []
        task = symbols.node(Symbol("word", place.target or ""))
        return _word_list(symbols, [s.name for s in task.subtasks] if isinstance(task, ir.Task) else [])
    return []


def _in_test(symbols: SymbolIndex, place: _Place) -> list[Candidate]:
    previous = place.previous[1]
    if place.statement == "problem" and previous == "problem":
        return _named(symbols, "problem")
    if place.statement == "expands" and previous == "expands":
        return _named(symbols, "word", ir.Task)
    if place.statement in ("contains", "equals"):
        if place.call:
            return _call_arguments(symbols, place, _objects(symbols, place.target))
        return _named(symbols, "word", ir.Action)
    return []


def _in_header(symbols: SymbolIndex, place: _Place) -> list[Candidate]:
    previous = place.previous
    typed = previous[1] == ":" or previous == ("list", "[")
    if place.decl in ("task", "action", "predicate") and _in_params(place) and typed:
        return _types(symbols, builtins=True)
    if place.decl == "type" and previous[1] == ":":
        return _types(symbols, builtins=False)
    if place.decl == "example" and previous[1] == "for":
        return _named(symbols, "word", ir.Task)
    if place.decl == "manager" and not place.body_opened and previous[1] in ("manager", ","):
        return _named(symbols, "word", ir.Task)
    return []


_BODIES = {"task": _in_task, "action": _in_action, "problem": _in_problem, "example": _in_example}
_BODIES |= {"test": _in_test}


def _keywords(place: _Place, line_start: bool) -> list[Candidate]:
    if not line_start or place.call or place.previous[1] in (",", ":", "=", "(", "[", "|", "not", "for"):
        return []
    if place.decl is None or not place.stack:
        return _plain(list(DECLARATIONS), "keyword")
    if place.braces == 1:
        return _plain(list(STATEMENT_KEYWORDS.get(place.decl, ())), "keyword")
    return []


def complete(text: str, offset: int, symbols: SymbolIndex) -> list[Candidate]:
    """What may be written at code-point `offset` of `text`, a document whose names `symbols` holds."""
    before = text[:offset]
    partial = _PARTIAL.search(before)
    if partial:
        before = before[: partial.start()]
    place = _scan(before)
    if place is None:
        return []
    line_start = not before[before.rfind("\n") + 1 :].strip()
    found: list[Candidate] = []
    if place.decl is not None and not place.closed:
        body = _BODIES.get(place.decl)
        found = body(symbols, place) if body and place.body_opened else []
        found = found or _in_header(symbols, place)
        if place.decl == "planner" and place.statement == "tasks" and place.previous[1] in ("tasks", ","):
            found = _named(symbols, "word", ir.Task)
        if place.decl == "robot" and place.statement == "can" and place.previous[1] in ("can", ","):
            found = _named(symbols, "word", ir.Action)
    return found + _keywords(place, line_start)
