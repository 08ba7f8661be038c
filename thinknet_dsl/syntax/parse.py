"""Parse `.tnet` source text into a `Module` of IR declarations, with spans.

The LALR parser runs the transformer inline (no parse tree is built). Parsing never
raises on bad input: syntax errors become diagnostics, and after an error the parser
restarts at the next top-level declaration so that one mistake does not hide the rest.
CR, LF and CRLF all end a line. The lexer bounds nesting, string and number sizes
(`thinknet_dsl.base.limits`), so no input makes later stages recurse or allocate without bound.
"""

from __future__ import annotations

import copy
import itertools
import re
import textwrap
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field

from lark import Lark, Token, Transformer, v_args
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken
from lark.parsers.lalr_parser_state import ParserState

from thinknet_dsl.base import gcpause, limits
from thinknet_dsl.base.lines import normalize
from thinknet_dsl.base.project import printable, template_name_problem
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.model import ir
from thinknet_dsl.syntax.grammar import grammar_text
from thinknet_dsl.syntax.keywords import DECLARATION_LINE, NAMING

_DECLARING = re.compile(rf"\b(?:{'|'.join(NAMING)})\s+(\w+)")
_ESCAPE = re.compile(r"\\(u[0-9a-fA-F]{4}|.)", re.DOTALL)
_ESCAPES = {"n": "\n", "t": "\t", "r": "\r", '"': '"', "\\": "\\", "0": "\0", "/": "/"}


@dataclass
class ParseResult:
    module: ir.Module
    diagnostics: list[Diagnostic] = field(default_factory=list)
    #: Names declared by declarations that failed to parse: no "undefined" cascades.
    broken_names: set[str] = field(default_factory=set)
    #: The tokens read, at most `MAX_TOKENS` (and one more when the text has more).
    tokens: int = 0


def _start(item: object, shift: int) -> tuple[int, int] | None:
    """Where a token, node, statement or sequence of them begins; a token's line is `shift`
    lines further down (a piece parsed alone counts its lines from its own start)."""
    if isinstance(item, Token):
        return (item.line + shift, item.column) if item.line is not None else None
    if isinstance(item, ir.Node):
        span = item.span
        return (span.line, span.column) if span else None
    if isinstance(item, _Statement):
        item = item.span_items
    if isinstance(item, (list, tuple)):
        for child in item:
            if (found := _start(child, shift)) is not None:
                return found
    return None


def _end(item: object, shift: int) -> tuple[int, int] | None:
    """Where a token, node, statement or sequence of them ends (a token `shift` lines down)."""
    if isinstance(item, Token):
        return (item.end_line + shift, item.end_column) if item.end_line is not None else None
    if isinstance(item, ir.Node):
        span = item.span
        return (span.end_line, span.end_column) if span else None
    if isinstance(item, _Statement):
        item = item.span_items
    if isinstance(item, (list, tuple)):
        for child in reversed(item):
            if (found := _end(child, shift)) is not None:
                return found
    return None


@dataclass
class _Statement:
    """A body statement before its declaration assembles it."""

    keyword: str
    value: object
    span_items: tuple


_LIST_ITEM = re.compile(r"\s*(?:[-*•]|\d+[.)])\s")


def fold(text: str) -> str:
    """Join wrapped lines as Markdown does: a blank line ends a paragraph, and a line that
    starts a list item (`- `, `* `, `1. `, `2) `) or is indented starts a new line."""
    out: list[str] = []
    for line in text.split("\n"):
        if out and line.strip() and out[-1].strip() and not line[:1].isspace() and not _LIST_ITEM.match(line):
            out[-1] = f"{out[-1].rstrip()} {line.strip()}"
        else:
            out.append(line.rstrip())
    return "\n".join(out)


def string_value(literal: str) -> str:
    """The text a string literal (one-line or triple-quoted) stands for."""
    return _unquote(Token("STRING", literal), [], ir.Span("<string>", 1, 1, 1, 1))


def _unquote(token: Token, diagnostics: list[Diagnostic], span: ir.Span) -> str:
    text = str(token)
    if text.startswith('"""'):
        body = text[3:-3]
        first, _, rest = body.partition("\n")
        body = fold((first.strip() + "\n" + textwrap.dedent(rest)).strip() if rest else first.strip())
    else:
        body = text[1:-1]
    if "\\" not in body:
        return body

    def replace(match: re.Match[str]) -> str:
        escape = match.group(1)
        code = int(escape[1:], 16) if escape.startswith("u") and len(escape) == 5 else None
        if code is not None and not 0xD800 <= code <= 0xDFFF:
            return chr(code)
        if escape in _ESCAPES:
            return _ESCAPES[escape]
        if code is None:
            message, advice = f"unknown escape `\\{escape}` in a string", "write `\\\\` for a backslash"
        else:  # a lone surrogate, which no UTF-8 output (prompt, JSON, run file) can hold
            message, advice = (
                f"`\\{escape}` in a string is half of a surrogate pair, not a character",
                "write the character",
            )
        diagnostics.append(Diagnostic("TN106", message, span, help=advice))
        return "\\" + escape

    return _ESCAPE.sub(replace, body)


@v_args(inline=True)
class _Builder(Transformer):
    """Turns grammar rules into IR nodes; collects statement-level diagnostics."""

    def __init__(self) -> None:
        super().__init__()
        self.path = "<string>"
        #: Lines above the text being parsed: its tokens' lines are this many lines further down.
        self.shift = 0
        self.diagnostics: list[Diagnostic] = []

    # --------------------------------------------------------------- helpers
    def _span(self, *items: object) -> ir.Span | None:
        start = _start(items, self.shift)
        if start is None:
            return None
        end = _end(items, self.shift) or start
        return ir.Span(self.path, start[0], start[1], end[0], end[1])

    def _once(self, statements: tuple[_Statement, ...], allowed: set[str], what: str) -> dict[str, _Statement]:
        """Index statements by keyword, reporting repeats of single ones and misplaced ones."""
        found: dict[str, _Statement] = {}
        for statement in statements:
            if statement.keyword not in allowed:
                self.diagnostics.append(
                    Diagnostic(
                        "TN105",
                        f"`{statement.keyword}` does not belong in {what}",
                        self._span(statement),
                        help=f"{what} takes: {', '.join(sorted(allowed))}",
                    )
                )
            elif statement.keyword in found and statement.keyword not in _REPEATABLE:
                self.diagnostics.append(
                    Diagnostic(
                        "TN104",
                        f"`{statement.keyword}` appears twice in {what}",
                        self._span(statement),
                        help="merge the two statements into one",
                    )
                )
            else:
                found.setdefault(statement.keyword, statement)
        return found

    @staticmethod
    def _all(statements: tuple[_Statement, ...], keyword: str) -> list[_Statement]:
        return [s for s in statements if s.keyword == keyword]

    def _doc(self, docs: str | None, statements: tuple[_Statement, ...]) -> str:
        parts = ([docs] if docs else []) + [s.value for s in self._all(statements, "doc")]
        return "\n".join(parts)

    # --------------------------------------------------------------- leaves
    def string(self, token: Token) -> ir.ConstValue:
        span = self._span(token)
        return ir.ConstValue(value=_unquote(token, self.diagnostics, span), span=span)

    def int_lit(self, token: Token) -> ir.ConstValue:
        return ir.ConstValue(value=int(token), span=self._span(token))

    def float_lit(self, token: Token) -> ir.ConstValue:
        return ir.ConstValue(value=float(token), span=self._span(token))

    def true(self) -> ir.ConstValue:
        return ir.ConstValue(value=True)

    def false(self) -> ir.ConstValue:
        return ir.ConstValue(value=False)

    def list_literal(self, *items: ir.ConstValue | None) -> ir.ConstValue:
        values = [i.value for i in items if i is not None]
        return ir.ConstValue(value=values, span=self._span(*items))

    def docs(self, *tokens: Token) -> str:
        lines = [t[3:][1:] if t[3:].startswith(" ") else t[3:] for t in tokens]
        return fold("\n".join(lines).strip())

    def name_ref(self, token: Token) -> ir.NameRef:
        return ir.NameRef(name=str(token), span=self._span(token))

    def name_list(self, *refs: ir.NameRef) -> tuple[ir.NameRef, ...]:
        return refs

    def dotted_name(self, *tokens: Token) -> Token:
        return Token.new_borrow_pos("NAME", ".".join(tokens), tokens[0]) if len(tokens) > 1 else tokens[0]

    def object_ref(self, token: Token, index: Token | None) -> ir.ObjectValue:
        name = ir.counted_name(str(token), int(index)) if index is not None else str(token)
        return ir.ObjectValue(name=name, span=self._span(token, index))

    # --------------------------------------------------------------- calls
    def positional_arg(self, value: ir.ObjectValue | ir.ConstValue) -> ir.Arg:
        return ir.Arg(value=value, span=value.span)

    def keyword_arg(self, name: Token, value: ir.ObjectValue | ir.ConstValue) -> ir.Arg:
        return ir.Arg(name=str(name), value=value, span=self._span(name, value))

    def call_args(self, *args: ir.Arg | None) -> tuple[ir.Arg, ...]:
        return tuple(a for a in args if a is not None)

    def literal_call(self, name: Token, args: tuple[ir.Arg, ...] | None) -> ir.Call:
        return ir.Call(name=str(name), args=args or (), span=self._span(name, args))

    # --------------------------------------------------------------- patterns
    def bare_call(self, name: Token) -> ir.Word:
        span = self._span(name)
        return ir.Word(call=ir.Call(name=str(name), span=span), span=span)

    def word_call(self, opener: Token, *args: ir.Arg | None) -> ir.Word:
        name = Token.new_borrow_pos("NAME", opener[:-1], opener)
        name.end_column = opener.end_column - 1
        real = tuple(a for a in args if a is not None)
        span = self._span(name, real)
        return ir.Word(call=ir.Call(name=str(name), args=real, span=span), span=span)

    def concatenation(self, *items: ir.Pattern) -> ir.Concat:
        return ir.Concat(items=items, span=self._span(*items))

    def alternation(self, *options: ir.Pattern) -> ir.Choice:
        return ir.Choice(options=options, span=self._span(*options))

    def _repeat(self, body: ir.Pattern, low: int, high: int | None, *tokens: object) -> ir.Repeat:
        return ir.Repeat(body=body, low=low, high=high, span=self._span(body, *tokens))

    def optional(self, body: ir.Pattern) -> ir.Repeat:
        return self._repeat(body, 0, 1)

    def star(self, body: ir.Pattern) -> ir.Repeat:
        return self._repeat(body, 0, None)

    def plus(self, body: ir.Pattern) -> ir.Repeat:
        return self._repeat(body, 1, None)

    def repeat_exact(self, body: ir.Pattern, count: Token) -> ir.Repeat:
        return self._repeat(body, int(count), int(count), count)

    def repeat_range(self, body: ir.Pattern, low: Token, high: Token | None) -> ir.Repeat:
        return self._repeat(body, int(low), int(high) if high is not None else None, low, high)

    # --------------------------------------------------------------- atoms
    def atom(self, name: Token, args: tuple[ir.ObjectValue, ...] | None) -> ir.Atom:
        return ir.Atom(predicate=str(name), args=args or (), span=self._span(name, args))

    def atom_args(self, *refs: ir.ObjectValue | None) -> tuple[ir.ObjectValue, ...]:
        return tuple(r for r in refs if r is not None)

    def negated(self, atom: ir.Atom) -> ir.Atom:
        return atom.model_copy(update={"negated": True})

    def literals(self, *atoms: ir.Atom | None) -> tuple[ir.Atom, ...]:
        return tuple(a for a in atoms if a is not None)

    def equal(self, left: ir.ObjectValue, right: ir.ObjectValue) -> ir.Equality:
        return ir.Equality(left=left, right=right, span=self._span(left, right))

    def not_equal(self, left: ir.ObjectValue, right: ir.ObjectValue) -> ir.Equality:
        return ir.Equality(left=left, right=right, negated=True, span=self._span(left, right))

    def bound(self, name: Token, type_: ir.TypeRef) -> ir.Param:
        return ir.Param(name=str(name), type=type_, span=self._span(name, type_))

    def forall(self, keyword: Token, *items: ir.Param | ir.Atom | ir.Equality | None) -> ir.Forall:
        *variables, body = (item for item in items if item is not None)
        assert isinstance(body, ir.Atom | ir.Equality)
        bound = tuple(v for v in variables if isinstance(v, ir.Param))
        return ir.Forall(variables=bound, body=body, span=self._span(keyword, body))

    def conditions(self, *items: ir.Condition | None) -> tuple[ir.Condition, ...]:
        return tuple(c for c in items if c is not None)

    # --------------------------------------------------------------- parameters
    def type_ref(self, name: Token, item: ir.TypeRef | None) -> ir.TypeRef:
        return ir.TypeRef(name=str(name), item=item, span=self._span(name, item))

    def param(
        self, name: Token, type_: ir.TypeRef, default: ir.ConstValue | None, text: ir.ConstValue | None
    ) -> ir.Param:
        return ir.Param(
            name=str(name),
            type=type_,
            default=default.value if default is not None else None,
            description=text.value if text is not None else "",
            span=self._span(name, type_),
        )

    def params(self, *items: ir.Param | None) -> tuple[ir.Param, ...]:
        return tuple(p for p in items if p is not None)

    # --------------------------------------------------------------- statements
    def _statement(keyword: str):  # type: ignore[misc]
        def build(self: _Builder, *children: object) -> _Statement:
            value = children[0] if len(children) == 1 else children
            return _Statement(keyword, value, children)

        return build

    def doc_stmt(self, text: ir.ConstValue) -> _Statement:
        return _Statement("doc", text.value, (text,))

    def empty_stmt(self) -> _Statement:
        return _Statement("empty", None, ())

    requires_stmt = _statement("requires")
    effect_stmt = _statement("effect")
    sequence_stmt = _statement("sequence")
    tasks_stmt = _statement("tasks")
    can_stmt = _statement("can")
    output_stmt = _statement("output")
    start_stmt = _statement("task")
    test_problem_stmt = _statement("problem")

    def _text_statement(keyword: str):  # type: ignore[misc]
        def build(self: _Builder, text: ir.ConstValue) -> _Statement:
            return _Statement(keyword, text.value, (text,))

        return build

    until_stmt = _text_statement("until")
    rule_stmt = _text_statement("rule")
    model_stmt = _text_statement("model")
    template_stmt = _text_statement("template")
    describe_stmt = _text_statement("describe")
    replay_stmt = _text_statement("replay")

    def subtasks_stmt(self, *subtasks: ir.Subtask) -> _Statement:
        return _Statement("subtasks", subtasks, subtasks)

    def objects_stmt(self, *groups: tuple[ir.ObjectDecl, ...]) -> _Statement:
        return _Statement("objects", groups, groups)

    def skill_stmt(self, name: Token, args: tuple[ir.Arg, ...] | None) -> _Statement:
        binding = ir.SkillBinding(name=str(name), args=args or (), span=self._span(name, args))
        return _Statement("skill", binding, (binding,))

    def clarify_stmt(self, param: ir.NameRef, text: ir.ConstValue) -> _Statement:
        node = ir.Clarify(param=param.name, text=text.value, span=self._span(param, text))
        return _Statement("clarify", node, (node,))

    def limit_stmt(self, name: Token, number: ir.ConstValue) -> _Statement:
        return _Statement("limit", (str(name), float(number.value)), (name, number))

    def init_stmt(self, atoms: tuple[ir.Atom, ...] | None) -> _Statement:
        return _Statement("init", atoms or (), atoms or ())

    def goal_stmt(self, atoms: tuple[ir.Atom, ...] | None) -> _Statement:
        return _Statement("goal", atoms or (), atoms or ())

    def input_stmt(self, *properties: tuple[str, object] | None) -> _Statement:
        items = tuple(p for p in properties if p is not None)
        return _Statement("input", items, tuple(p[2] for p in items))

    def subtask(self, ref: ir.NameRef, text: ir.ConstValue | None) -> ir.Subtask:
        return ir.Subtask(
            name=ref.name, description=text.value if text is not None else None, span=self._span(ref, text)
        )

    def property(self, name: Token, value: ir.ConstValue) -> tuple[str, object, Token]:
        return (str(name), value.value, name)

    def properties(self, *items: tuple[str, object, Token] | None) -> dict[str, object]:
        return {p[0]: p[1] for p in items if p is not None}

    def aliases(self, *texts: ir.ConstValue) -> tuple[str, ...]:
        return tuple(t.value for t in texts)

    # --------------------------------------------------------------- expectations
    def assert_stmt(self, keyword: Token, expectation: ir.Expectation) -> _Statement:
        node = expectation.model_copy(update={"span": self._span(keyword, expectation)})
        return _Statement("expect", node, (keyword, node))

    def check_stmt(self, keyword: Token, expectation: ir.Expectation) -> _Statement:
        node = expectation.model_copy(update={"severity": "check", "span": self._span(keyword, expectation)})
        return _Statement("expect", node, (keyword, node))

    def _expect(self, what: str, *items: object, **fields: object) -> ir.Expectation:
        return ir.Expectation(severity="assert", what=what, span=self._span(*items), **fields)

    def expect_solvable(self) -> ir.Expectation:
        return self._expect("solvable")

    def expect_goal(self) -> ir.Expectation:
        return self._expect("goal")

    def expect_contains(self, *calls: ir.Call) -> ir.Expectation:
        return self._expect("contains", *calls, calls=calls)

    def expect_equals(self, *calls: ir.Call) -> ir.Expectation:
        return self._expect("equals", *calls, calls=calls)

    def expect_steps(self, compare: Token, count: Token) -> ir.Expectation:
        return self._expect("steps", compare, count, compare=str(compare), count=int(count))

    def expect_expands(self, task: ir.NameRef) -> ir.Expectation:
        return self._expect("expands", task, task=task)

    # --------------------------------------------------------------- declarations
    def domain_decl(self, docs: str | None, name: Token, text: ir.ConstValue | None) -> ir.Domain:
        return ir.Domain(
            name=str(name), description=text.value if text else "", doc=docs or "", span=self._span(name, text)
        )

    def import_decl(self, path: ir.ConstValue) -> ir.Import:
        return ir.Import(path=path.value, span=path.span)

    def type_decl(
        self, docs: str | None, names: tuple[ir.NameRef, ...], parent: ir.NameRef | None, text: ir.ConstValue | None
    ) -> tuple[ir.TypeDecl, ...]:
        doc = "\n".join(p for p in (docs, text.value if text else None) if p)
        return tuple(ir.TypeDecl(name=n.name, parent=parent, doc=doc, span=n.span) for n in names)

    def predicate_decl(
        self, docs: str | None, name: Token, params: tuple[ir.Param, ...] | None, text: ir.ConstValue | None
    ) -> ir.PredicateDecl:
        doc = "\n".join(p for p in (docs, text.value if text else None) if p)
        return ir.PredicateDecl(name=str(name), params=params or (), doc=doc, span=self._span(name))

    def constant_decl(
        self, docs: str | None, names: tuple[ir.NameRef, ...], type_: ir.NameRef, text: ir.ConstValue | None
    ) -> tuple[ir.Constant, ...]:
        doc = "\n".join(p for p in (docs, text.value if text else None) if p)
        return tuple(ir.Constant(name=n.name, type=type_, doc=doc, span=n.span) for n in names)

    def action_decl(
        self, docs: str | None, name: Token, params: tuple[ir.Param, ...] | None, *body: _Statement
    ) -> ir.Action:
        found = self._once(body, {"doc", "requires", "effect", "skill", "empty"}, "an action")
        conditions = [c for s in self._all(body, "requires") for c in s.value]
        effect = [a for s in self._all(body, "effect") for a in s.value]
        skill = found.get("skill")
        for forall in (c for c in conditions if isinstance(c, ir.Forall)):
            self._bound_once(forall, params or ())
        return ir.Action(
            name=str(name),
            params=params or (),
            doc=self._doc(docs, body),
            requires=tuple(c for c in conditions if isinstance(c, ir.Atom)),
            equalities=tuple(c for c in conditions if isinstance(c, ir.Equality)),
            foralls=tuple(c for c in conditions if isinstance(c, ir.Forall)),
            effect=tuple(effect),
            skill=skill.value if skill else None,
            span=self._span(name),
        )

    def _bound_once(self, forall: ir.Forall, params: tuple[ir.Param, ...]) -> None:
        """TN205 for a `forall` variable named like a parameter or an earlier variable of it."""
        seen = {p.name: ("parameter", p) for p in params}
        for variable in forall.variables:
            if variable.name in seen:
                what, first = seen[variable.name]
                self.diagnostics.append(
                    Diagnostic(
                        "TN205",
                        f"`forall` variable `{variable.name}` is declared twice (the {what} at {first.span})",
                        variable.span,
                        help="give the variable a name of its own",
                    )
                )
            seen.setdefault(variable.name, ("variable", variable))

    def task_decl(
        self, docs: str | None, name: Token, params: tuple[ir.Param, ...] | None, *body: _Statement
    ) -> ir.Task:
        allowed = {"doc", "subtasks", "sequence", "until", "rule", "clarify", "empty"}
        found = self._once(body, allowed, "a task")
        until = found.get("until")
        return ir.Task(
            name=str(name),
            params=params or (),
            doc=self._doc(docs, body),
            subtasks=tuple(t for s in self._all(body, "subtasks") for t in s.value),
            sequences=tuple(s.value for s in self._all(body, "sequence")),
            until=until.value if until else None,
            rules=tuple(s.value for s in self._all(body, "rule")),
            clarify=tuple(s.value for s in self._all(body, "clarify")),
            span=self._span(name),
        )

    def entity_body(self, *body: _Statement) -> tuple[_Statement, ...]:
        return body

    def _entity(self, body: tuple[_Statement, ...], allowed: set[str], what: str) -> dict[str, object]:
        found = self._once(body, allowed | {"doc", "empty"}, what)
        fields: dict[str, object] = {}
        for keyword in ("model", "template"):
            if keyword in found:
                fields[keyword] = found[keyword].value
        if "template" in found:
            self._check_template(found["template"])
        if "tasks" in allowed:
            fields["tasks"] = tuple(r for s in self._all(body, "tasks") for r in s.value)
        if "can" in allowed:
            fields["can"] = tuple(r for s in self._all(body, "can") for r in s.value)
        if "limit" in allowed:
            fields["limits"] = dict(s.value for s in self._all(body, "limit"))
        return fields

    def _check_template(self, statement: _Statement) -> None:
        """Report a template name that could reach outside the templates folder (TN005)."""
        name = str(statement.value)
        if (problem := template_name_problem(name)) is not None:
            self.diagnostics.append(
                Diagnostic(
                    "TN005",
                    f"template `{printable(name)}` {problem}",
                    self._span(*statement.span_items),
                    help="name a file inside the templates folder, e.g. `manager.j2` or `prompts/manager.j2`",
                )
            )

    def manager_decl(
        self, docs: str | None, tasks: tuple[ir.NameRef, ...], body: tuple[_Statement, ...] | None
    ) -> ir.Manager:
        body = body or ()
        fields = self._entity(body, {"model", "template"}, "a manager")
        return ir.Manager(tasks=tasks, doc=self._doc(docs, body), span=self._span(tasks), **fields)

    def planner_decl(self, docs: str | None, name: Token, *body: _Statement) -> ir.Planner:
        fields = self._entity(body, {"tasks", "model", "template"}, "a planner")
        return ir.Planner(name=str(name), doc=self._doc(docs, body), span=self._span(name), **fields)

    def robot_decl(self, docs: str | None, name: Token, *body: _Statement) -> ir.Robot:
        fields = self._entity(body, {"can", "limit"}, "a robot")
        return ir.Robot(name=str(name), doc=self._doc(docs, body), span=self._span(name), **fields)

    def object_decl(
        self,
        names: tuple[ir.NameRef, ...],
        type_: ir.NameRef,
        count: Token | None,
        text: ir.ConstValue | None,
        aliases: tuple[str, ...] | None,
        properties: dict[str, object] | None,
    ) -> tuple[ir.ObjectDecl, ...]:
        return tuple(
            ir.ObjectDecl(
                name=n.name,
                type=type_,
                description=text.value if text else "",
                aliases=aliases or (),
                count=int(count) if count is not None else None,
                properties=properties or {},
                span=n.span,
            )
            for n in names
        )

    def problem_decl(self, docs: str | None, name: Token, *body: _Statement) -> ir.Problem:
        allowed = {"doc", "describe", "objects", "init", "goal", "task", "empty"}
        found = self._once(body, allowed, "a problem")
        objects = [o for s in self._all(body, "objects") for group in s.value for o in group]
        describe = found.get("describe")
        return ir.Problem(
            name=str(name),
            description=describe.value if describe else "",
            doc=self._doc(docs, body),
            objects=tuple(objects),
            init=tuple(a for s in self._all(body, "init") for a in s.value),
            goal=tuple(a for s in self._all(body, "goal") for a in s.value),
            tasks=tuple(s.value for s in self._all(body, "task")),
            span=self._span(name),
        )

    def example_decl(self, docs: str | None, name: Token, task: ir.NameRef, *body: _Statement) -> ir.Example:
        found = self._once(body, {"doc", "input", "output", "empty"}, "an example")
        inputs = found.get("input")
        output = found.get("output")
        calls = output.span_items if output else ()
        return ir.Example(
            name=str(name),
            task=task,
            doc=self._doc(docs, body),
            input={k: v for k, v, _ in inputs.value} if inputs else {},
            output=tuple(c for c in calls if c is not None),
            span=self._span(name),
        )

    def test_decl(self, docs: str | None, name: Token, *body: _Statement) -> ir.Test:
        found = self._once(body, {"doc", "problem", "replay", "expect", "empty"}, "a test")
        problem = found.get("problem")
        replay = found.get("replay")
        return ir.Test(
            name=str(name),
            doc=self._doc(docs, body),
            problem=problem.value if problem else None,
            replay=replay.value if replay else None,
            expectations=tuple(s.value for s in self._all(body, "expect")),
            span=self._span(name),
        )

    def start(self, *declarations: object) -> list[ir.Declaration]:
        flat: list[ir.Declaration] = []
        for declaration in declarations:
            if isinstance(declaration, tuple):
                flat.extend(declaration)
            else:
                flat.append(declaration)
        return flat


_REPEATABLE = {"doc", "requires", "effect", "subtasks", "sequence", "rule", "clarify", "tasks", "can", "limit"}
_REPEATABLE |= {"objects", "init", "goal", "task", "expect", "empty"}

#: The codes of a declaration that failed to parse (and so is left out of the module).
PARSE_FAILURES = frozenset({"TN101", "TN102", "TN103", "TN107", "TN108", "TN109", "TN110", "TN111"})
_OPENERS = frozenset({"LPAR", "LSQB", "LBRACE", "CALL_OPEN"})
_CLOSERS = frozenset({"RPAR", "RSQB", "RBRACE"})
_STRINGS = frozenset({"STRING", "LONG_STRING"})
_NUMBERS = frozenset({"INT", "FLOAT"})


class _Limit(Exception):
    """A bound of `thinknet_dsl.base.limits` is exceeded: the piece being parsed fails with `diagnostic`."""

    def __init__(self, code: str, message: str, token: Token, help: str) -> None:
        super().__init__(message)
        self.diagnostic = Diagnostic(code, message, _builder._span(token), help=help)


class _Bounds:
    """A postlexer that stops the parse at the first token past a bound: nesting deeper than
    `MAX_NESTING` brackets, a string longer than `MAX_STRING_CHARS`, a number of more than
    `MAX_NUMBER_DIGITS` digits, more than `MAX_TOKENS` tokens (comments included) in one text. Later stages
    (checks, printers, JSON) then never see input deep enough to exhaust the stack or big
    enough to exhaust memory."""

    always_accept = ()

    def __init__(self) -> None:
        #: The tokens read since `parse_text` began, comments included.
        self.tokens = 0

    def count(self, token: Token) -> Token:
        """Count `token`; the lexer hands comments here (they never reach `process`)."""
        self.tokens += 1
        if self.tokens > limits.MAX_TOKENS:
            raise _Limit(
                "TN111",
                f"this file has over {limits.MAX_TOKENS:,} tokens, more than tnetc reads in one file",
                token,
                "split the knowledge base into files that import each other",
            )
        return token

    def process(self, stream: Iterator[Token]) -> Iterator[Token]:
        depth = 0
        for token in stream:
            self.count(token)
            if token.type in _OPENERS:
                depth += 1
                if depth > limits.MAX_NESTING:
                    raise _Limit(
                        "TN107",
                        f"brackets nest deeper than {limits.MAX_NESTING} levels",
                        token,
                        "nest less deeply: give part of a pattern a task of its own, write a list flat",
                    )
            elif token.type in _CLOSERS:
                depth -= 1
            elif token.type in _STRINGS and len(token) > limits.MAX_STRING_CHARS:
                raise _Limit(
                    "TN108",
                    f"this string is {len(token):,} characters long, over the limit of {limits.MAX_STRING_CHARS:,}",
                    token,
                    "shorten it: strings are descriptions, rules and prompts, not data",
                )
            elif token.type in _NUMBERS and len(token) > limits.MAX_NUMBER_DIGITS:
                digits = sum(char.isdigit() for char in token)
                if digits > limits.MAX_NUMBER_DIGITS:
                    raise _Limit(
                        "TN109",
                        f"this number has {digits:,} digits, over the limit of {limits.MAX_NUMBER_DIGITS}",
                        token,
                        "write a smaller number (a float may use an exponent: `1e300`)",
                    )
            yield token


_builder = _Builder()
_bounds = _Bounds()
_lock = threading.Lock()
_parser: Lark | None = None


def _lark() -> Lark:
    global _parser
    if _parser is None:
        _parser = Lark(
            grammar_text(),
            parser="lalr",
            lexer="contextual",
            maybe_placeholders=True,
            transformer=_builder,
            postlex=_bounds,
            lexer_callbacks={"COMMENT": _bounds.count},
            cache=True,
        )
    return _parser


def split_declarations(text: str) -> list[str]:
    """`text` cut before each top-level declaration (a keyword at the start of a line, with the
    `///` lines right above it); joined, the pieces give `text` back. Linear: each keyword looks
    back only over its own doc lines."""
    cuts = [0]
    for match in DECLARATION_LINE.finditer(text):
        start = match.start()
        while start > cuts[-1]:
            above = text.rfind("\n", 0, start - 1) + 1
            if not text.startswith("///", above):
                break
            start = above
        if start > cuts[-1]:
            cuts.append(start)
    cuts.append(len(text))
    return [text[begin:end] for begin, end in itertools.pairwise(cuts)]


def parse_text(text: str, path: str = "<string>", first_line: int = 1) -> ParseResult:
    """Parse one file's text, or a piece of it that starts on line `first_line`. Never raises:
    problems come back as diagnostics."""
    text = normalize(text)
    with _lock, gcpause.paused():
        _builder.path = path
        _bounds.tokens = 0
        try:
            declarations = _parse(text, first_line)
            module = ir.Module(path=path, declarations=tuple(declarations))
            return ParseResult(module, _builder.diagnostics, tokens=_bounds.tokens)
        except (UnexpectedInput, _Limit) as error:
            first = _failure(error, text, path, first_line)
        return _unread(text, path, [first]) if first.code == "TN111" else _recover(text, path, first, first_line)


def _parse(text: str, first_line: int) -> list[ir.Declaration]:
    """The declarations of `text`, which starts on line `first_line`; raises at the first error."""
    _builder.shift = first_line - 1
    _builder.diagnostics = []
    return _lark().parse(text)


def _failure(error: UnexpectedInput | _Limit, text: str, path: str, first_line: int) -> Diagnostic:
    if isinstance(error, _Limit):
        return error.diagnostic
    return _syntax_diagnostic(error, text, path, first_line - 1)


def _recover(text: str, path: str, first: Diagnostic, first_line: int) -> ParseResult:
    """Parse each top-level declaration alone, so that every broken one is reported; after
    `MAX_SYNTAX_ERRORS` of them the rest of the text is not read, past `MAX_TOKENS` none of it."""
    pieces = split_declarations(text)
    if len(pieces) == 1:  # one declaration: its parse just failed
        return _unread(text, path, [first])
    _bounds.tokens = 0
    declarations: list[ir.Declaration] = []
    diagnostics: list[Diagnostic] = []
    broken: set[str] = set()
    failed = 0
    line = first_line
    for index, piece in enumerate(pieces):
        try:
            declarations.extend(_parse(piece, line))
            diagnostics.extend(_builder.diagnostics)
        except (UnexpectedInput, _Limit) as error:
            diagnostics.append(_failure(error, piece, path, line))
            if diagnostics[-1].code == "TN111":
                return _unread(text, path, diagnostics)
            broken |= _declared([piece])
            failed += 1
            if failed == limits.MAX_SYNTAX_ERRORS and index + 1 < len(pieces):
                diagnostics.append(_given_up(path, line + piece.count("\n")))
                broken |= _declared(pieces[index + 1 :])
                break
        line += piece.count("\n")
    if not any(d.code.startswith("TN1") for d in diagnostics):
        diagnostics.insert(0, first)
    return ParseResult(ir.Module(path=path, declarations=tuple(declarations)), diagnostics, broken, _bounds.tokens)


def _unread(text: str, path: str, diagnostics: list[Diagnostic]) -> ParseResult:
    """No declarations from `text`: the names it seems to declare are broken, not undefined."""
    return ParseResult(ir.Module(path=path), diagnostics, _declared(split_declarations(text)), _bounds.tokens)


def _declared(pieces: list[str]) -> set[str]:
    """The names that pieces which are not parsed seem to declare."""
    return {name for piece in pieces for name in _DECLARING.findall(piece[:200])}


def _given_up(path: str, line: int) -> Diagnostic:
    return Diagnostic(
        "TN110",
        f"over {limits.MAX_SYNTAX_ERRORS} syntax errors: the rest of the file is not read",
        ir.Span(path, line, 1, line, 2),
        help="fix the errors above (is this a `.tnet` file?)",
    )


_TERMINAL_WORDS = {
    "NAME": "a name",
    "CALL_OPEN": "a task word with arguments",
    "STRING": "a string",
    "LONG_STRING": "a string",
    "INT": "an integer",
    "FLOAT": "a number",
    "DOC_COMMENT": "a doc comment",
    "COMPARE": "a comparison",
    "$END": "the end of the file",
}


def _describe_expected(names: set[str], parser: Lark) -> str:
    words: set[str] = set()
    by_name = {t.name: t for t in parser.terminals}
    for name in names:
        if name in _TERMINAL_WORDS:
            words.add(_TERMINAL_WORDS[name])
        elif name in by_name and by_name[name].pattern.type == "str":
            words.add(f"`{by_name[name].pattern.value}`")
        else:
            words.add(name.lower())
    return ", ".join(sorted(words))


def _expected_terminals(error: UnexpectedInput) -> set[str]:
    """What the parser would have accepted. The parser's own answer is exact; the lexer's list
    (all lark has for some errors) may name terminals of other states, and never keywords that
    lex as names."""
    interactive = getattr(error, "interactive_parser", None)
    if interactive is None:
        return set(getattr(error, "expected", None) or getattr(error, "allowed", None) or ())
    # lark's `accepts()` deep-copies the value stack for every terminal it tries: quadratic after
    # a long run of tokens. Its trials run without callbacks, so the values do not matter: try
    # each terminal on a copy of the state stack alone.
    state = interactive.parser_state
    conf = copy.copy(state.parse_conf)
    conf.callbacks = {}
    accepted = set()
    for name in interactive.choices():
        if name.isupper():
            trial = ParserState(conf, state.lexer, list(state.state_stack), [None] * len(state.value_stack))
            try:
                trial.feed_token(Token(name, ""), is_end=name == "$END")
            except UnexpectedToken:
                continue
            accepted.add(name)
    return accepted


def _syntax_diagnostic(error: UnexpectedInput, text: str, path: str, shift: int) -> Diagnostic:
    """The diagnostic of a syntax error in `text`, whose first line is line `shift + 1` of the file."""
    lines = text.count("\n") + 1
    line = error.line if isinstance(error.line, int) and error.line > 0 else lines
    column = error.column if isinstance(error.column, int) and error.column > 0 else 1
    if isinstance(error, UnexpectedEOF) or (isinstance(error, UnexpectedToken) and error.token.type == "$END"):
        last = text.rstrip().rsplit("\n", 1)[-1]
        line, column = len(text.rstrip().split("\n")), len(last) + 1
    span = ir.Span(path, line + shift, column, line + shift, column + 1)
    expected = _describe_expected(_expected_terminals(error), _lark())
    if isinstance(error, UnexpectedCharacters):
        char = text[error.pos_in_stream] if 0 <= error.pos_in_stream < len(text) else "?"
        if char == '"':
            return Diagnostic(
                "TN103",
                "this string has no closing quote",
                span,
                help='end it with `"` on the same line, or use `"""` for text over several lines',
            )
        shown = repr(char) if not char.isprintable() or char.isspace() else f"`{char}`"
        return Diagnostic(
            "TN102", f"unexpected character {shown}", span, help=f"expected {expected}" if expected else None
        )
    if isinstance(error, UnexpectedToken) and error.token.type != "$END":
        found = f"`{error.token}`"
        return Diagnostic("TN101", f"unexpected {found}", span, help=f"expected {expected}" if expected else None)
    return Diagnostic("TN101", "unexpected end of file", span, help=f"expected {expected}" if expected else None)
