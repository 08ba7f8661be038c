"""Print a `Module` back to canonical `.tnet` source.

`parse_text(format_module(m))` gives `m` back (spans aside) and formatting is idempotent.
The canonical form:

- declarations are separated by a blank line, except runs of one-line declarations of one
  kind (`import`, `type`, `predicate`) which stay together; bodies are indented two spaces,
  one statement a line, the values aligned after the body's longest keyword;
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
from collections.abc import Callable, Iterable
from typing import Any

from thinknet_dsl.model import ir

INDENT = "  "

_ESCAPES = {"\\": "\\\\", '"': '\\"', "\n": "\\n", "\t": "\\t", "\r": "\\r", "\0": "\\0"}
_PRECEDENCE = {ir.Choice: 0, ir.Concat: 1, ir.Repeat: 2, ir.Word: 3}
_Statements = list[tuple[str, str]]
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
    return f'"""\n{body}\n{indent}"""'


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


def _arg(arg: ir.Arg) -> str:
    value = arg.value.name if isinstance(arg.value, ir.ObjectValue) else _literal(arg.value.value)
    return f"{arg.name}={value}" if arg.name else value


def _call(call: ir.Call | ir.SkillBinding) -> str:
    return f"{call.name}({', '.join(map(_arg, call.args))})" if call.args else call.name


def _atom(atom: ir.Atom) -> str:
    args = f"({', '.join(arg.name for arg in atom.args)})" if atom.args else ""
    return f"{'not ' if atom.negated else ''}{atom.predicate}{args}"


def _atoms(atoms: Iterable[ir.Atom]) -> str:
    return ", ".join(map(_atom, atoms))


def _braced(items: list[str], separator: str = ", ") -> str:
    return f"{{ {separator.join(items)} }}" if items else "{}"


def _assignments(values: dict[str, Any]) -> list[str]:
    return [f"{key} = {_literal(value)}" for key, value in values.items()]


def _type(ref: ir.TypeRef) -> str:
    return f"{ref.name}[{_type(ref.item)}]" if ref.item else ref.name


def _param(param: ir.Param) -> str:
    text = f"{param.name}: {_type(param.type)}"
    if param.default is not None:
        text += f" = {_literal(param.default)}"
    return text + (f" {_quote(param.description)}" if param.description else "")


def _params(params: tuple[ir.Param, ...]) -> str:
    return f"({', '.join(map(_param, params))})" if params else ""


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


def _subtask(subtask: ir.Subtask) -> str:
    return subtask.name if subtask.description is None else f"{subtask.name} {_quote(subtask.description)}"


def _object(decl: ir.ObjectDecl) -> str:
    text = f"{decl.name}: {decl.type.name}"
    if decl.count is not None:
        text += f"[{decl.count}]"
    if decl.description:
        text += f" {_quote(decl.description)}"
    if decl.aliases:
        text += f" aka {', '.join(map(_quote, decl.aliases))}"
    return text + (f" {_braced(_assignments(decl.properties))}" if decl.properties else "")


def _expectation(expectation: ir.Expectation) -> str:
    calls = [_call(call) for call in expectation.calls]
    return {
        "solvable": "solvable",
        "goal": "goal reached",
        "contains": f"plan contains {' '.join(calls)}",
        "equals": f"plan equals {_braced(calls, ' ')}",
        "steps": f"steps {expectation.compare} {expectation.count}",
        "expands": f"expands {expectation.task.name if expectation.task else ''}",
    }[expectation.what]


def _body(head: str, doc: str, statements: _Statements) -> str:
    """`head { ... }` with the doc string first and the statements' values aligned."""
    lines = [INDENT + _text(doc, INDENT)] if doc else []
    width = max((len(keyword) for keyword, _ in statements), default=0)
    lines += [f"{INDENT}{keyword.ljust(width)} {value}" for keyword, value in statements]
    return "\n".join([f"{head} {{", *lines, "}"]) if lines else f"{head} {{}}"


def _optional(keyword: str, text: str | None) -> _Statements:
    return [(keyword, _text(text, INDENT))] if text is not None else []


# ----------------------------------------------------------------------------- declarations


def _domain(decl: ir.Domain) -> str:
    description = f" {_text(decl.description, '')}" if decl.description else ""
    return f"{_doc_comment(decl.doc)}domain {decl.name}{description}"


def _import(decl: ir.Import) -> str:
    return f"import {_quote(decl.path)}"


def _documented(doc: str, text: str) -> str:
    """A bodiless declaration with its doc as `///` lines, or as a trailing string when they cannot carry it."""
    if doc == doc.strip():
        return _doc_comment(doc) + text
    return f"{text} {_quote(doc)}"


def _type_decl(decl: ir.TypeDecl) -> str:
    parent = f" : {decl.parent.name}" if decl.parent else ""
    return _documented(decl.doc, f"type {decl.name}{parent}")


def _predicate(decl: ir.PredicateDecl) -> str:
    return _documented(decl.doc, f"predicate {decl.name}{_params(decl.params)}")


def _action(decl: ir.Action) -> str:
    statements: _Statements = []
    if decl.requires:
        statements.append(("requires", _atoms(decl.requires)))
    if decl.effect:
        statements.append(("effect", _atoms(decl.effect)))
    if decl.skill:
        statements.append(("skill", _call(decl.skill)))
    return _body(f"action {decl.name}{_params(decl.params)}", decl.doc, statements)


def _task(decl: ir.Task) -> str:
    statements: _Statements = []
    if decl.subtasks:
        statements.append(("subtasks", ", ".join(map(_subtask, decl.subtasks))))
    statements += [("sequence", format_pattern(pattern)) for pattern in decl.sequences]
    statements += _optional("until", decl.until)
    statements += [("rule", _text(rule, INDENT)) for rule in decl.rules]
    statements += [("clarify", f"{c.param} {_text(c.text, INDENT)}") for c in decl.clarify]
    return _body(f"task {decl.name}{_params(decl.params)}", decl.doc, statements)


def _settings(decl: ir.Manager | ir.Planner) -> _Statements:
    return _optional("model", decl.model) + _optional("template", decl.template)


def _manager(decl: ir.Manager) -> str:
    head = f"manager {_names(decl.tasks)}"
    statements = _settings(decl)
    return _body(head, decl.doc, statements) if decl.doc or statements else head


def _planner(decl: ir.Planner) -> str:
    statements = [("tasks", _names(decl.tasks))] if decl.tasks else []
    return _body(f"planner {decl.name}", decl.doc, statements + _settings(decl))


def _robot(decl: ir.Robot) -> str:
    statements = [("can", _names(decl.can))] if decl.can else []
    statements += [("limit", f"{name} {_literal(value)}") for name, value in decl.limits.items()]
    return _body(f"robot {decl.name}", decl.doc, statements)


def _problem(decl: ir.Problem) -> str:
    statements = _optional("describe", decl.description or None)
    if decl.objects:
        lines = "".join(f"{INDENT * 2}{_object(o)}\n" for o in decl.objects)
        statements.append(("objects", f"{{\n{lines}{INDENT}}}"))
    if decl.init:
        statements.append(("init", _braced([_atoms(decl.init)])))
    if decl.goal:
        statements.append(("goal", _braced([_atoms(decl.goal)])))
    if decl.start:
        statements.append(("task", _call(decl.start)))
    return _body(f"problem {decl.name}", decl.doc, statements)


def _example(decl: ir.Example) -> str:
    statements: _Statements = []
    if decl.input:
        statements.append(("input", _braced(_assignments(decl.input))))
    if decl.output:
        statements.append(("output", _braced([_call(call) for call in decl.output], " ")))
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
