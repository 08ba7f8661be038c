"""Print a `Module` back to canonical `.tnet` source.

`parse_text(format_module(m))` gives `m` back (spans aside) and formatting is idempotent.
The canonical form:

- declarations are separated by a blank line, except runs of one-line declarations of one
  kind (`import`, `type`, `predicate`) which stay together; bodies are indented two spaces,
  one statement a line, the values aligned after the body's longest keyword;
- lines are at most `WIDTH` columns wide (East Asian wide characters count two) where a break
  can help, and a string is never split: a parameter list too wide for its header line becomes
  one parameter a line; a too wide statement list (atoms, names, subtasks, call arguments, the
  calls of `output` and `plan`, `input` values, and the alternatives of a `sequence`) becomes one
  item a line aligned under the first, `|` leading each alternative; `subtasks` with any
  description are always one a line, their descriptions in a column; a too wide object
  continues with its `aka` and its properties on lines of their own, broken again when needed;
- a declaration's `doc` is a leading string statement in declarations with a body and
  `///` comments on `domain`, `type` and `predicate` (a `type` or `predicate` doc that
  `///` cannot carry exactly, such as one with surrounding blanks, becomes its trailing
  string instead);
- statement-level text with line breaks is a `\"\"\"` string when the parser's dedenting
  gives it back exactly, otherwise (and in every inline position) a one-line string with
  escapes;
- patterns carry the fewest parentheses that keep their tree (alternation binds loosest,
  then concatenation, then repetition);
- counted objects (`screw[2]` in source) are referred to by their IR name, `screw_2`.

The IR a parser produces always fits; hand-built IR must keep to what the grammar can say
(for instance a `Concat` or `Choice` of at least two patterns, a `manager` with a task).
"""

from __future__ import annotations

import math
import unicodedata
from collections.abc import Callable, Iterable
from typing import Any, NamedTuple

from thinknet_dsl.model import ir
from thinknet_dsl.syntax.parse import fold, string_value

INDENT = "  "
#: The widest line the layout aims for.
WIDTH = 100

_ESCAPES = {"\\": "\\\\", '"': '\\"', "\n": "\\n", "\t": "\\t", "\r": "\\r", "\0": "\\0"}
_JOINERS = {",": ", ", "|": " | ", "": " "}
_PRECEDENCE = {ir.Choice: 0, ir.Concat: 1, ir.Repeat: 2, ir.Word: 3}


class _List(NamedTuple):
    """Items between `open` and `close`: one a line, aligned under the first, when their line is too wide."""

    items: list[str]
    open: str = ""
    close: str = ""
    #: `,` ends each broken line but the last, `|` leads each but the first, `` (blanks alone) neither.
    separator: str = ","
    #: Break even when the line fits.
    always: bool = False


_Statements = list[tuple[str, str | _List]]
#: Kinds whose one-line declarations are not separated by blank lines.
_GROUPED = (ir.Import, ir.TypeDecl, ir.PredicateDecl)


def format_module(module: ir.Module) -> str:
    """The canonical source text of `module`, ending with a newline (empty if it has nothing)."""
    out: list[str] = []
    previous: tuple[type, str] | None = None
    for declaration in module.declarations:
        text = _FORMATTERS[type(declaration)](declaration)
        if previous is not None:
            same = previous[0] is type(declaration) and isinstance(declaration, _GROUPED)
            grouped = same and "\n" not in previous[1] + text
            out.append("\n" if grouped else "\n\n")
        out.append(text)
        previous = (type(declaration), text)
    return "".join(out) + "\n" if out else ""


def format_pattern(pattern: ir.Pattern) -> str:
    """A sequence pattern with the fewest parentheses that keep its tree."""
    return _pattern(pattern, 0)


# ----------------------------------------------------------------------------- text


def _escape(text: str, long: bool) -> str:
    """String contents; in a long string, line breaks stay and only a `"` opening `\"\"\"` is escaped."""
    out = []
    for index, char in enumerate(text):
        if long and char == "\n":
            out.append(char)
        elif long and char == '"':
            out.append('\\"' if text.startswith('""', index + 1) else char)
        elif char in _ESCAPES:
            out.append(_ESCAPES[char])
        elif not char.isprintable() and ord(char) < 0x10000:
            out.append(f"\\u{ord(char):04x}")
        else:
            out.append(char)
    return "".join(out)


def _quote(text: str) -> str:
    """A one-line string literal."""
    return f'"{_escape(text, long=False)}"'


def _text(text: str, indent: str) -> str:
    """A string literal for a statement at `indent`: long when it has several lines and survives dedenting."""
    lines = text.split("\n")
    if len(lines) == 1 or text != text.strip() or any(line and not line.strip(" ") for line in lines):
        return _quote(text)
    body = "\n".join(indent + line if line else "" for line in _escape(text, long=True).split("\n"))
    literal = f'"""\n{body}\n{indent}"""'
    return literal if string_value(literal) == text else _quote(text)


def _width(line: str) -> int:
    """The columns `line` takes, wide and full-width characters counting two."""
    return sum(2 if unicodedata.east_asian_width(char) in {"W", "F"} else 1 for char in line)


def _flat(value: str | _List) -> str:
    """`value` on one line."""
    if isinstance(value, str):
        return value
    return value.open + _JOINERS[value.separator].join(value.items) + value.close


def _fit(prefix: str, value: str | _List) -> str:
    """`prefix` and `value` on one line, or `value`'s items a line each when that line is too wide."""
    line = prefix + _flat(value)
    if isinstance(value, str) or len(value.items) < 2 or (not value.always and _width(line) <= WIDTH):
        return line
    items, separator = value.items, value.separator
    if separator == "|":
        lines = [items[0], *(f"| {item}" for item in items[1:])]
    else:
        lines = [item + separator for item in items[:-1]] + [items[-1]]
    head = prefix + value.open
    return head + ("\n" + " " * _width(head)).join(lines) + value.close


def _doc_comment(doc: str) -> str:
    return "".join(f"///{' ' + line if line else ''}\n" for line in doc.split("\n")) if doc else ""


def _literal(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return ("-1e999" if value < 0 else "1e999") if math.isinf(value) else repr(value)
    if isinstance(value, str):
        return _quote(value)
    return f"[{', '.join(_literal(item) for item in value)}]"


# ----------------------------------------------------------------------------- pieces


def _names(refs: Iterable[ir.NameRef]) -> str:
    return ", ".join(ref.name for ref in refs)


def _name_list(refs: Iterable[ir.NameRef]) -> _List:
    return _List([ref.name for ref in refs])


def _arg(arg: ir.Arg) -> str:
    value = arg.value.name if isinstance(arg.value, ir.ObjectValue) else _literal(arg.value.value)
    return f"{arg.name}={value}" if arg.name else value


def _call(call: ir.Call | ir.SkillBinding) -> str:
    return _flat(_call_list(call))


def _call_list(call: ir.Call | ir.SkillBinding) -> str | _List:
    return _List([_arg(arg) for arg in call.args], f"{call.name}(", ")") if call.args else call.name


def _atom(atom: ir.Atom) -> str:
    args = f"({', '.join(arg.name for arg in atom.args)})" if atom.args else ""
    return f"{'not ' if atom.negated else ''}{atom.predicate}{args}"


def _atoms(atoms: Iterable[ir.Atom]) -> list[str]:
    return [_atom(atom) for atom in atoms]


def _braced(items: list[str], separator: str = ",", before: str = "") -> str | _List:
    """`before{ items }`, or `before{}` without items."""
    return _List(items, f"{before}{{ ", " }", separator) if items else f"{before}{{}}"


def _assignments(values: dict[str, Any]) -> list[str]:
    return [f"{key} = {_literal(value)}" for key, value in values.items()]


def _type(ref: ir.TypeRef) -> str:
    return f"{ref.name}[{_type(ref.item)}]" if ref.item else ref.name


def _param(param: ir.Param) -> str:
    text = f"{param.name}: {_type(param.type)}"
    if param.default is not None:
        text += f" = {_literal(param.default)}"
    return text + (f" {_quote(param.description)}" if param.description else "")


def _signature(head: str, params: tuple[ir.Param, ...], tail: str) -> str:
    """`head(params)tail` on one line, or one parameter a line when that line is too wide."""
    line = f"{head}({', '.join(map(_param, params))}){tail}" if params else head + tail
    if not params or _width(line) <= WIDTH:
        return line
    return "".join([f"{head}(\n", *(f"{INDENT}{_param(param)},\n" for param in params), f"){tail}"])


def _pattern(pattern: ir.Pattern, context: int) -> str:
    """`pattern` where the surrounding syntax needs at least precedence `context`."""
    if _PRECEDENCE[type(pattern)] < context:
        return f"({_pattern(pattern, 0)})"
    if isinstance(pattern, ir.Word):
        return _call(pattern.call)
    if isinstance(pattern, ir.Concat):
        return " ".join(_pattern(item, 2) for item in pattern.items)
    if isinstance(pattern, ir.Choice):
        return " | ".join(_pattern(option, 1) for option in pattern.options)
    return _pattern(pattern.body, 3) + _suffix(pattern.low, pattern.high)


def _suffix(low: int, high: int | None) -> str:
    if high is None:
        return {0: "*", 1: "+"}.get(low, f"{{{low},}}")
    if (low, high) == (0, 1):
        return "?"
    return f"{{{low}}}" if low == high else f"{{{low},{high}}}"


def _sequence(pattern: ir.Pattern) -> str | _List:
    """A pattern; an alternation breaks before its `|`s when too wide."""
    if isinstance(pattern, ir.Choice):
        return _List([_pattern(option, 1) for option in pattern.options], separator="|")
    return format_pattern(pattern)


def _subtasks(subtasks: tuple[ir.Subtask, ...]) -> _List:
    """Subtask entries; with any description, one a line and the descriptions in a column."""
    described = any(subtask.description is not None for subtask in subtasks)
    width = max(len(subtask.name) for subtask in subtasks)
    items = [s.name if s.description is None else f"{s.name.ljust(width)} {_quote(s.description)}" for s in subtasks]
    return _List(items, always=described)


def _object(decl: ir.ObjectDecl, indent: str) -> str:
    """An object's line at `indent`; when too wide, its aliases and properties continue on lines of their own."""
    head = f"{indent}{decl.name}: {decl.type.name}"
    if decl.count is not None:
        head += f"[{decl.count}]"
    if decl.description:
        head += f" {_quote(decl.description)}"
    parts: list[str | _List] = [_List([_quote(alias) for alias in decl.aliases], "aka ")] if decl.aliases else []
    if decl.properties:
        parts.append(_braced(_assignments(decl.properties)))
    line = " ".join([head, *map(_flat, parts)])
    if _width(line) <= WIDTH:
        return line
    return "\n".join([head, *(_fit(indent + INDENT, part) for part in parts)])


def _expectation(expectation: ir.Expectation) -> str | _List:
    calls = [_call(call) for call in expectation.calls]
    return {
        "solvable": "solvable",
        "goal": "goal reached",
        "contains": _List(calls, "plan contains ", separator=""),
        "equals": _braced(calls, "", "plan equals "),
        "steps": f"steps {expectation.compare} {expectation.count}",
        "expands": f"expands {expectation.task.name if expectation.task else ''}",
    }[expectation.what]


def _body(head: str, doc: str, statements: _Statements, params: tuple[ir.Param, ...] = ()) -> str:
    """`head(params) { ... }` with the doc string first and the statements' values aligned."""
    lines = [INDENT + _text(doc, INDENT)] if doc else []
    width = max((len(keyword) for keyword, _ in statements), default=0)
    lines += [_fit(f"{INDENT}{keyword.ljust(width)} ", value) for keyword, value in statements]
    if not lines:
        return _signature(head, params, " {}")
    return "\n".join([_signature(head, params, " {"), *lines, "}"])


def _optional(keyword: str, text: str | None) -> _Statements:
    return [(keyword, _text(text, INDENT))] if text is not None else []


# ----------------------------------------------------------------------------- declarations


def _domain(decl: ir.Domain) -> str:
    description = f" {_text(decl.description, '')}" if decl.description else ""
    return f"{_doc_comment(decl.doc)}domain {decl.name}{description}"


def _import(decl: ir.Import) -> str:
    return f"import {_quote(decl.path)}"


def _documented(doc: str, head: str, params: tuple[ir.Param, ...] = ()) -> str:
    """A bodiless declaration with its doc as `///` lines, or as a trailing string when they cannot carry it."""
    if doc == doc.strip() and fold(doc) == doc:
        return _doc_comment(doc) + _signature(head, params, "")
    return _signature(head, params, f" {_quote(doc)}")


def _type_decl(decl: ir.TypeDecl) -> str:
    parent = f" : {decl.parent.name}" if decl.parent else ""
    return _documented(decl.doc, f"type {decl.name}{parent}")


def _predicate(decl: ir.PredicateDecl) -> str:
    return _documented(decl.doc, f"predicate {decl.name}", decl.params)


def _action(decl: ir.Action) -> str:
    statements: _Statements = []
    if decl.requires:
        statements.append(("requires", _List(_atoms(decl.requires))))
    if decl.effect:
        statements.append(("effect", _List(_atoms(decl.effect))))
    if decl.skill:
        statements.append(("skill", _call_list(decl.skill)))
    return _body(f"action {decl.name}", decl.doc, statements, decl.params)


def _task(decl: ir.Task) -> str:
    statements: _Statements = []
    if decl.subtasks:
        statements.append(("subtasks", _subtasks(decl.subtasks)))
    statements += [("sequence", _sequence(pattern)) for pattern in decl.sequences]
    statements += _optional("until", decl.until)
    statements += [("rule", _text(rule, INDENT)) for rule in decl.rules]
    statements += [("clarify", f"{c.param} {_text(c.text, INDENT)}") for c in decl.clarify]
    return _body(f"task {decl.name}", decl.doc, statements, decl.params)


def _settings(decl: ir.Manager | ir.Planner) -> _Statements:
    return _optional("model", decl.model) + _optional("template", decl.template)


def _manager(decl: ir.Manager) -> str:
    head = f"manager {_names(decl.tasks)}"
    statements = _settings(decl)
    return _body(head, decl.doc, statements) if decl.doc or statements else head


def _planner(decl: ir.Planner) -> str:
    statements: _Statements = [("tasks", _name_list(decl.tasks))] if decl.tasks else []
    return _body(f"planner {decl.name}", decl.doc, statements + _settings(decl))


def _robot(decl: ir.Robot) -> str:
    statements: _Statements = [("can", _name_list(decl.can))] if decl.can else []
    statements += [("limit", f"{name} {_literal(value)}") for name, value in decl.limits.items()]
    return _body(f"robot {decl.name}", decl.doc, statements)


def _problem(decl: ir.Problem) -> str:
    statements: _Statements = _optional("describe", decl.description or None)
    if decl.objects:
        lines = "".join(f"{_object(o, INDENT * 2)}\n" for o in decl.objects)
        statements.append(("objects", f"{{\n{lines}{INDENT}}}"))
    if decl.init:
        statements.append(("init", _braced(_atoms(decl.init))))
    if decl.goal:
        statements.append(("goal", _braced(_atoms(decl.goal))))
    if decl.start:
        statements.append(("task", _call_list(decl.start)))
    return _body(f"problem {decl.name}", decl.doc, statements)


def _example(decl: ir.Example) -> str:
    statements: _Statements = []
    if decl.input:
        statements.append(("input", _braced(_assignments(decl.input))))
    if decl.output:
        statements.append(("output", _braced([_call(call) for call in decl.output], "")))
    return _body(f"example {decl.name} for {decl.task.name}", decl.doc, statements)


def _test(decl: ir.Test) -> str:
    statements: _Statements = [("problem", decl.problem.name)] if decl.problem else []
    if decl.replay is not None:
        statements.append(("replay", _quote(decl.replay)))
    statements += [(e.severity, _expectation(e)) for e in decl.expectations]
    return _body(f"test {decl.name}", decl.doc, statements)


_FORMATTERS: dict[type, Callable[[Any], str]] = {
    ir.Domain: _domain,
    ir.Import: _import,
    ir.TypeDecl: _type_decl,
    ir.PredicateDecl: _predicate,
    ir.Action: _action,
    ir.Task: _task,
    ir.Manager: _manager,
    ir.Planner: _planner,
    ir.Robot: _robot,
    ir.Problem: _problem,
    ir.Example: _example,
    ir.Test: _test,
}
