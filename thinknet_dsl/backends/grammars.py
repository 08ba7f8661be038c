"""Grammars of a task's whole reply, exactly the regular language of its patterns: GBNF and Lark.

A reply is `{"subtask_sequence": [STEP, ...]}` written as `json.dumps` writes it by default: `", "`
between items, `": "` after keys, no other whitespace, keys in this order — each step
`{"action": WORD, "parameters": {...}}`, every parameter of the word given (defaults too, no
`null`), in declaration order.
The steps spell the task's `sequence` patterns: one rule per automaton state (right-linear), so
order, choices and lengths are those of the patterns, nothing more and nothing less. Values follow
their types (JSON strings with escapes, integers, numbers, booleans, lists); a parameter a pattern
word binds to a literal, or to the parent's value when the node is known, is that JSON text
exactly; with a problem, an object is one of its names and aliases.

`ReplyGrammars` builds one internal grammar and writes it as GBNF (llama.cpp, `Request.grammar`)
or Lark (lark, OpenAI's custom-tool grammars, llguidance); `--target gbnf|lark` writes each task
word's grammar to `<Task>.gbnf` / `<Task>.lark`.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from thinknet_dsl.backends.errors import BackendError
from thinknet_dsl.backends.schema import ReplySchemas, subtask_params
from thinknet_dsl.backends.targets import Emitted, Job, target
from thinknet_dsl.base.output import make_folder, write_file
from thinknet_dsl.model import ir

# ----------------------------------------------------------------------------- the internal grammar


@dataclass(frozen=True)
class Lit:
    """Exactly this text."""

    text: str


@dataclass(frozen=True)
class Chars:
    """One character of a class, written as the inside of a regex `[...]` both syntaxes read alike."""

    body: str


@dataclass(frozen=True)
class Ref:
    rule: str


@dataclass(frozen=True)
class Seq:
    items: tuple[Expr, ...]


@dataclass(frozen=True)
class Alt:
    options: tuple[Expr, ...]


@dataclass(frozen=True)
class Rep:
    """`item` repeated: `op` is `?`, `*` or `+`."""

    item: Expr
    op: str


Expr = Lit | Chars | Ref | Seq | Alt | Rep
Rules = dict[str, Expr]
"""Rules by name (lowercase letters, digits and `-`), `root` first."""

_HEX = Chars("0-9a-fA-F")
_STRING_CHAR = Alt(
    (
        Chars('^"\\\\\\x00-\\x1f'),
        Seq((Lit("\\"), Alt((Chars('"\\\\/bfnrt'), Seq((Lit("u"),) + (_HEX,) * 4))))),
    )
)
#: A free text's first character: anything but `«` and `<` (also as `\u00ab`, `\u003c`), which begin
#: the prompt's placeholders (`«text»`, `<text>`), so that a copied placeholder cannot be decoded (TN713).
_TEXT_FIRST = Alt(
    (
        Chars('^"\\\\\\x00-\\x1f«<'),
        Seq((Lit("\\"), Chars('"\\\\/bfnrt'))),
        Seq((Lit("\\u"), Chars("1-9a-fA-F"), _HEX, _HEX, _HEX)),
        Seq((Lit("\\u0"), Chars("1-9a-fA-F"), _HEX, _HEX)),
        Seq(
            (
                Lit("\\u00"),
                Alt(
                    (
                        Seq((Chars("0-24-9b-fB-F"), _HEX)),
                        Seq((Lit("3"), Chars("0-9abd-fABD-F"))),
                        Seq((Chars("aA"), Chars("0-9ac-fAC-F"))),
                    )
                ),
            )
        ),
    )
)
_INTEGER = Seq((Rep(Lit("-"), "?"), Alt((Lit("0"), Seq((Chars("1-9"), Rep(Chars("0-9"), "*")))))))
_BASE: Rules = {
    "string": Seq((Lit('"'), Rep(Ref("char"), "*"), Lit('"'))),
    "text": Seq((Lit('"'), Rep(Seq((Ref("text-first"), Rep(Ref("char"), "*"))), "?"), Lit('"'))),
    "text-first": _TEXT_FIRST,
    "char": _STRING_CHAR,
    "integer": _INTEGER,
    "number": Seq(
        (
            Ref("integer"),
            Rep(Seq((Lit("."), Rep(Chars("0-9"), "+"))), "?"),
            Rep(Seq((Chars("eE"), Rep(Chars("-+"), "?"), Rep(Chars("0-9"), "+"))), "?"),
        )
    ),
    "boolean": Alt((Lit("true"), Lit("false"))),
}
_TYPES = {"text": "text", "int": "integer", "float": "number", "bool": "boolean"}


def _json(value: Any) -> str:
    return json.dumps(value, ensure_ascii=False)


def _seq(*items: Expr) -> Expr:
    """A sequence with adjacent literals merged."""
    merged: list[Expr] = []
    for part in (inner for item in items for inner in (item.items if isinstance(item, Seq) else (item,))):
        if isinstance(part, Lit) and merged and isinstance(merged[-1], Lit):
            merged[-1] = Lit(merged[-1].text + part.text)
        else:
            merged.append(part)
    return merged[0] if len(merged) == 1 else Seq(tuple(merged))


def _used(rules: Rules) -> Rules:
    """The rules reachable from `root`, in the order first met."""
    seen: dict[str, None] = {}
    todo = ["root"]
    while todo:
        name = todo.pop(0)
        if name in seen:
            continue
        seen[name] = None
        stack = [rules[name]]
        while stack:
            expr = stack.pop()
            if isinstance(expr, Ref):
                todo.append(expr.rule)
            elif isinstance(expr, Seq | Alt):
                stack.extend(expr.items if isinstance(expr, Seq) else expr.options)
            elif isinstance(expr, Rep):
                stack.append(expr.item)
    return {name: rules[name] for name in seen}


# ----------------------------------------------------------------------------- writing it


def _gbnf_literal(text: str) -> str:
    out = []
    for char in text:
        if char in '"\\':
            out.append("\\" + char)
        elif ord(char) < 0x20 or char == "\x7f":
            out.append(f"\\x{ord(char):02x}")
        else:
            out.append(char)
    return '"' + "".join(out) + '"'


Spell = Callable[[str], str]


def _write(expr: Expr, literal: Spell, chars: Spell, name: Spell, top: bool = True) -> str:
    """`expr` in either syntax (they differ only in how literals, classes and names are spelled)."""
    if isinstance(expr, Lit):
        return literal(expr.text)
    if isinstance(expr, Chars):
        return chars(expr.body)
    if isinstance(expr, Ref):
        return name(expr.rule)
    if isinstance(expr, Rep):
        inner = _write(expr.item, literal, chars, name, False)
        simple = isinstance(expr.item, Lit | Chars | Ref)
        return (inner if simple else f"({inner})") + expr.op
    if isinstance(expr, Seq):
        text = " ".join(_write(item, literal, chars, name, False) for item in expr.items)
    else:
        text = " | ".join(_write(option, literal, chars, name, True) for option in expr.options)
    return text if top or isinstance(expr, Seq) else f"({text})"


def to_gbnf(rules: Rules) -> str:
    """GBNF (llama.cpp's grammar format), `root` the start rule."""
    lines = [f"{rule} ::= {_write(expr, _gbnf_literal, lambda b: f'[{b}]', str)}" for rule, expr in rules.items()]
    return "\n".join(lines) + "\n"


def to_lark(rules: Rules) -> str:
    """A Lark grammar (Earley; no whitespace ignored), `start` the start rule."""

    def name(rule: str) -> str:
        return "start" if rule == "root" else rule.replace("-", "_")

    def chars(body: str) -> str:
        return "/[" + body.replace("/", "\\/") + "]/"

    # Lark reads the same escapes as GBNF in its string literals.
    lines = [f"{name(rule)}: {_write(expr, _gbnf_literal, chars, name)}" for rule, expr in rules.items()]
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- building it


class ReplyGrammars:
    """Reply grammars of one knowledge base (and problem), sharing a `ReplySchemas`' objects and automata."""

    def __init__(self, schemas: ReplySchemas) -> None:
        self.schemas, self.kb = schemas, schemas.kb
        self._objects: dict[str, Expr | None] = {}

    def objects(self, type_name: str) -> Expr | None:
        """One of the names and aliases of the problem's objects of a type (None: it has none), built once."""
        if type_name not in self._objects:
            names = self.schemas.choices(type_name)
            options = tuple(Lit(_json(n)) for n in names)
            self._objects[type_name] = (Alt(options) if len(options) > 1 else options[0]) if options else None
        return self._objects[type_name]

    def value(self, type_ref: ir.TypeRef, rules: Rules) -> Expr | None:
        """A value of `type_ref` (adding the rules it needs); None if no value fits (no such object)."""
        if type_ref.name == "list":
            if type_ref.item is None:  # an untyped list: of scalars
                rules.setdefault("scalar", Alt((Ref("string"), Ref("number"), Ref("boolean"))))
            item = self.value(type_ref.item, rules) if type_ref.item else Ref("scalar")
            if item is None:
                return Lit("[]")
            return _seq(Lit("["), Rep(_seq(item, Rep(_seq(Lit(", "), item), "*")), "?"), Lit("]"))
        if type_ref.name in _TYPES:
            return Ref(_TYPES[type_ref.name])
        if self.schemas.problem is None:
            return Ref("string")
        options = self.objects(type_ref.name)
        if options is None:
            return None
        known = [rule for rule in rules if rule.startswith("objects-")]
        rule = next((r for r in known if rules[r] == options), f"objects-{len(known) + 1}")
        rules[rule] = options
        return Ref(rule)

    def step(self, word: ir.Word, values: Mapping[str, Any] | None, rules: Rules) -> Expr | None:
        """One step standing for pattern word `word`; None if no step can."""
        fixed = self.schemas.fixed(word, values)
        items: list[Expr] = [Lit(f'{{"action": {_json(word.call.name)}, "parameters": {{')]
        for index, param in enumerate(subtask_params(self.kb, word.call.name)):
            value = Lit(_json(fixed[param.name])) if param.name in fixed else self.value(param.type, rules)
            if value is None:
                return None
            items += [Lit((", " if index else "") + f"{_json(param.name)}: "), value]
        return _seq(*items, Lit("}}"))

    def rules(self, task: str, values: Mapping[str, Any] | None = None) -> Rules | None:
        """The rules of a reply expanding `task` (with `values`, the node's); None if no reply fits."""
        automaton = self.schemas.automaton(task)
        rules: Rules = {"root": Lit("")}
        steps: dict[int, str | None] = {}  # position -> its step rule, None: impossible
        shared: dict[Expr, str] = {}
        for q, position in enumerate(automaton.positions):
            expr = self.step(position.word, values, rules)
            if expr is not None:
                steps[q] = shared.setdefault(expr, f"step-{len(shared) + 1}")
                rules[steps[q]] = expr
        moves = [
            [q for targets in row.values() for q in targets if steps.get(q) is not None]
            for row in automaton.transitions
        ]
        live = _live(moves, automaton.accepting)
        if automaton.start not in live:
            return None
        for p in sorted(live):
            nexts = [q for q in moves[p] if q in live]
            if not nexts:
                continue
            options = tuple(
                _seq(*([] if p == automaton.start else [Lit(", ")]), Ref(steps[q]), *_tail(q, moves, live))
                for q in nexts
            )
            body: Expr = options[0] if len(options) == 1 else Alt(options)
            rules[f"after-{p}"] = Rep(body, "?") if p in automaton.accepting else body
        head = Lit('{"subtask_sequence": [')
        rules["root"] = _seq(head, *_tail(automaton.start, moves, live), Lit("]}"))
        return _used({**rules, **_BASE})

    def gbnf(self, task: str, values: Mapping[str, Any] | None = None) -> str | None:
        """The GBNF of a reply expanding `task` (a node's with `values`); None if no reply fits."""
        rules = self.rules(task, values)
        return to_gbnf(rules) if rules is not None else None

    def lark(self, task: str, values: Mapping[str, Any] | None = None) -> str | None:
        """The Lark grammar of a reply expanding `task`; None if no reply fits."""
        rules = self.rules(task, values)
        return to_lark(rules) if rules is not None else None


def _tail(p: int, moves: Sequence[Sequence[int]], live: set[int]) -> list[Expr]:
    """What may follow state `p`: its rule, or nothing when the sequence must end there."""
    return [Ref(f"after-{p}")] if any(q in live for q in moves[p]) else []


def _live(moves: Sequence[Sequence[int]], accepting: frozenset[int]) -> set[int]:
    """The states from which some possible steps reach an accepting state."""
    live = set(accepting)
    changed = True
    while changed:
        changed = False
        for p, targets in enumerate(moves):
            if p not in live and any(q in live for q in targets):
                live.add(p)
                changed = True
    return live


# ----------------------------------------------------------------------------- the targets


def _emit(job: Job, suffix: str, write) -> Emitted:
    grammars = ReplyGrammars(ReplySchemas(job.kb, job.problem))
    make_folder(job.out)
    paths = []
    for task in job.kb.tasks:
        rules = grammars.rules(task)
        if rules is None:
            where = f" with the objects of problem `{job.problem}`" if job.problem else ""
            raise BackendError(f"no reply fits the patterns of task `{task}`{where}: no grammar can be written")
        path = job.out / f"{task}.{suffix}"
        write_file(path, write(rules))
        paths.append(path)
    return Emitted(paths)


@target("gbnf", "the GBNF grammar of each task's whole reply (llama.cpp), exactly its patterns")
def gbnf_target(job: Job) -> Emitted:
    return _emit(job, "gbnf", to_gbnf)


@target("lark", "the Lark grammar of each task's whole reply (lark, llguidance, OpenAI), exactly its patterns")
def lark_target(job: Job) -> Emitted:
    return _emit(job, "lark", to_lark)
