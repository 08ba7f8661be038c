"""Parse `.tnet` source text into a `Module` of IR declarations, with spans.

The LALR parser runs the transformer inline (no parse tree is built). Parsing never
raises on bad input: syntax errors become diagnostics, and after an error the parser
restarts at the next top-level declaration so that one mistake does not hide the rest.
"""

from __future__ import annotations

import itertools
import re
import textwrap
import threading
from dataclasses import dataclass, field
from importlib import resources

from lark import Lark, Token, Transformer, v_args
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from thinknet_dsl import collector
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.model import ir
from thinknet_dsl.project import printable, template_name_problem

DECLARATION_START = re.compile(
    r"^(?:///[^\n]*\n)*(?:domain|import|type|predicate|action|task|manager|planner|robot"
    r"|problem|example|test)\b",
    re.MULTILINE,
)
_DECLARING = re.compile(r"\b(?:type|predicate|action|task|planner|robot|problem|example|test)\s+(\w+)")
_ESCAPE = re.compile(r"\\(u[0-9a-fA-F]{4}|.)", re.DOTALL)
_ESCAPES = {"n": "\n", "t": "\t", "r": "\r", '"': '"', "\\": "\\", "0": "\0", "/": "/"}
_MAX_NESTING = 200


@dataclass
class ParseResult:
    module: ir.Module
    diagnostics: list[Diagnostic] = field(default_factory=list)
    #: Names declared by declarations that failed to parse: no "undefined" cascades.
    broken_names: set[str] = field(default_factory=set)


def _start(item: object) -> tuple[int, int] | None:
    """Where a token, node, statement or sequence of them begins."""
    if isinstance(item, Token):
        return (item.line, item.column) if item.line is not None else None
    if isinstance(item, ir.Node):
        span = item.span
        return (span.line, span.column) if span else None
    if isinstance(item, _Statement):
        item = item.span_items
    if isinstance(item, (list, tuple)):
        for child in item:
            if (found := _start(child)) is not None:
                return found
    return None


def _end(item: object) -> tuple[int, int] | None:
    """Where a token, node, statement or sequence of them ends."""
    if isinstance(item, Token):
        return (item.end_line, item.end_column) if item.end_line is not None else None
    if isinstance(item, ir.Node):
        span = item.span
        return (span.end_line, span.end_column) if span else None
    if isinstance(item, _Statement):
        item = item.span_items
    if isinstance(item, (list, tuple)):
        for child in reversed(item):
            if (found := _end(child)) is not None:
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
        if escape.startswith("u") and len(escape) == 5:
            return chr(int(escape[1:], 16))
        if escape in _ESCAPES:
            return _ESCAPES[escape]
        diagnostics.append(
            Diagnostic("TN106", f"unknown escape `\\{escape}` in a string", span, help="write `\\\\` for a backslash")
        )
        return "\\" + escape

    return _ESCAPE.sub(replace, body)


@v_args(inline=True)
class _Builder(Transformer):
    """Turns grammar rules into IR nodes; collects statement-level diagnostics."""

    def __init__(self) -> None:
        super().__init__()
        self.path = "<string>"
        self.diagnostics: list[Diagnostic] = []

    # --------------------------------------------------------------- helpers
    def _span(self, *items: object) -> ir.Span | None:
        start = _start(items)
        if start is None:
            return None
        end = _end(items) or start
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
        span = ir.Span(self.path, token.line, token.column, token.end_line, token.end_column)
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

    def action_decl(
        self, docs: str | None, name: Token, params: tuple[ir.Param, ...] | None, *body: _Statement
    ) -> ir.Action:
        found = self._once(body, {"doc", "requires", "effect", "skill", "empty"}, "an action")
        requires = [a for s in self._all(body, "requires") for a in s.value]
        effect = [a for s in self._all(body, "effect") for a in s.value]
        skill = found.get("skill")
        return ir.Action(
            name=str(name),
            params=params or (),
            doc=self._doc(docs, body),
            requires=tuple(requires),
            effect=tuple(effect),
            has_requires="requires" in found,
            has_effect="effect" in found,
            skill=skill.value if skill else None,
            span=self._span(name),
        )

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
        start = found.get("task")
        describe = found.get("describe")
        return ir.Problem(
            name=str(name),
            description=describe.value if describe else "",
            doc=self._doc(docs, body),
            objects=tuple(objects),
            init=tuple(a for s in self._all(body, "init") for a in s.value),
            goal=tuple(a for s in self._all(body, "goal") for a in s.value),
            start=start.value if start else None,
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
_REPEATABLE |= {"objects", "init", "goal", "expect", "empty"}

_builder = _Builder()
_lock = threading.Lock()
_parser: Lark | None = None


def grammar_text() -> str:
    return resources.files("thinknet_dsl").joinpath("grammar/tnet.lark").read_text(encoding="utf-8")


def _lark() -> Lark:
    global _parser
    if _parser is None:
        _parser = Lark(
            grammar_text(),
            parser="lalr",
            lexer="contextual",
            maybe_placeholders=True,
            transformer=_builder,
            cache=True,
        )
    return _parser


def parse_text(text: str, path: str = "<string>") -> ParseResult:
    """Parse one file's text. Never raises: problems come back as diagnostics."""
    with _lock, collector.paused():
        _builder.path = path
        _builder.diagnostics = []
        try:
            declarations = _lark().parse(text)
            return ParseResult(ir.Module(path=path, declarations=tuple(declarations)), _builder.diagnostics)
        except UnexpectedInput as error:
            first = _syntax_diagnostic(error, text, path)
        except RecursionError:
            first = _nesting_diagnostic(text, path)
        return _recover(text, path, first)


def _recover(text: str, path: str, first: Diagnostic) -> ParseResult:
    """Parse each top-level declaration alone, so that every broken one is reported."""
    starts = [m.start() for m in DECLARATION_START.finditer(text)]
    if not starts or starts[0] != 0:
        starts.insert(0, 0)
    starts.append(len(text))
    declarations: list[ir.Declaration] = []
    diagnostics: list[Diagnostic] = []
    broken: set[str] = set()
    line = 1
    for begin, end in itertools.pairwise(starts):
        chunk = text[begin:end]
        _builder.diagnostics = []
        shifted = "\n" * (line - 1) + chunk
        try:
            declarations.extend(_lark().parse(shifted))
            diagnostics.extend(_builder.diagnostics)
        except UnexpectedInput as error:
            diagnostics.append(_syntax_diagnostic(error, shifted, path))
            broken.update(_DECLARING.findall(chunk[:200]))
        except RecursionError:
            diagnostics.append(_nesting_diagnostic(text, path))
        line += chunk.count("\n")
    if not any(d.code.startswith("TN1") for d in diagnostics):
        diagnostics.insert(0, first)
    return ParseResult(ir.Module(path=path, declarations=tuple(declarations)), diagnostics, broken)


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
    if interactive is not None:
        kept = len(_builder.diagnostics)
        try:
            return set(interactive.accepts())
        except Exception:  # a trial feed failed inside lark: fall back to its plain list
            pass
        finally:
            del _builder.diagnostics[kept:]  # trial reductions must leave no findings behind
    return set(getattr(error, "expected", None) or getattr(error, "allowed", None) or ())


def _syntax_diagnostic(error: UnexpectedInput, text: str, path: str) -> Diagnostic:
    lines = text.count("\n") + 1
    line = error.line if isinstance(error.line, int) and error.line > 0 else lines
    column = error.column if isinstance(error.column, int) and error.column > 0 else 1
    if isinstance(error, UnexpectedEOF) or (isinstance(error, UnexpectedToken) and error.token.type == "$END"):
        last = text.rstrip().rsplit("\n", 1)[-1]
        line, column = len(text.rstrip().split("\n")), len(last) + 1
    span = ir.Span(path, line, column, line, column + 1)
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


def _nesting_diagnostic(text: str, path: str) -> Diagnostic:
    span = ir.Span(path, 1, 1, 1, 2)
    return Diagnostic(
        "TN101", f"nesting too deep to parse (over {_MAX_NESTING} levels)", span, help="flatten the pattern"
    )
