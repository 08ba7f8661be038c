"""Print a `Module` back to canonical `.tnet` source, and format source text keeping its comments.

`parse_text(format_module(m))` gives `m` back (spans aside) and formatting is idempotent;
`format_source` also keeps the text's `//` comments and blank lines (see `placement`).
The canonical form (docs/format.md shows it):

- declarations are separated by a blank line, except runs of `import`s, `type`s and `predicate`s,
  which stay together unless a parameter list is broken; bodies are indented two spaces, one
  statement a line, the values aligned after the body's longest keyword (not in `problem` and
  `example` bodies, whose statements are blocks);
- docs: `///` lines wrapped to `WIDTH` before `domain`, `action`, `task`, `example` and `test`; a
  leading string statement in `manager`, `planner`, `robot` and `problem`; a trailing string on
  `type` and `predicate` (on the next line when the predicate has parameters; `///` lines when
  the doc has several lines); a doc that `///` cannot carry exactly becomes a string;
- lines are at most `WIDTH` columns wide (East Asian wide characters count two) where a break
  can help: text that does not fit its line becomes a `\"\"\"` string wrapped to `WIDTH` (when
  the parser gives it back exactly, else a one-line string with escapes); a parameter list too
  wide for its header line, or of an action or task with two parameters or more and a parameter
  description, becomes one parameter a line; a too wide statement list (atoms, names, subtasks, the calls of `plan`,
  the arguments of a skill, and the alternatives of a `sequence`) becomes one item a line
  aligned under the first, `|` leading each alternative; `subtasks` with any description are
  always one a line, their descriptions in a column;
- `objects`, `init`, `goal`, `input` and `output` are blocks: objects one a line in columns
  (aliases and properties continue under the description when too wide), atoms filled to the
  width, inputs one a line ending with a comma, output calls one a line; a call too wide for
  its line has one argument a line (a single string argument stays in the parentheses);
- keyword arguments are written `name = value`; a skill always has its parentheses;
- patterns carry the fewest parentheses that keep their tree (alternation binds loosest,
  then concatenation, then repetition);
- counted objects are written `screw[2]` where a problem of the module counts them (their IR
  name, `screw_2`, means the same).

The IR a parser produces always fits; hand-built IR must keep to what the grammar can say
(for instance a `Concat` or `Choice` of at least two patterns, a `manager` with a task).
"""

from __future__ import annotations

import math
import unicodedata
from collections.abc import Callable, Iterable
from typing import Any, NamedTuple

from thinknet_dsl.base.lines import normalize, split_lines
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.model import ir
from thinknet_dsl.syntax.parse import fold, parse_text, string_value
from thinknet_dsl.syntax.placement import place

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


class _Text(NamedTuple):
    """Text after `lead`: a one-line string when it fits its line, else a wrapped long string."""

    text: str
    lead: str = ""


_Value = str | _List | _Text
#: An object's source spelling from its IR name (`screw_2` -> `screw[2]` for a counted `screw`).
_Spell = Callable[[str], str]
_Statements = list[tuple[str, _Value]]
#: Kinds whose declarations are not separated by blank lines.
_GROUPED = (ir.Import, ir.TypeDecl, ir.PredicateDecl, ir.Constant)


class FormatError(ValueError):
    """The text cannot be formatted: it has syntax errors, given as located `diagnostics`."""

    def __init__(self, diagnostics: list[Diagnostic]) -> None:
        super().__init__("; ".join(f"{d.span or '<string>'}: {d.code} {d.message}" for d in diagnostics))
        self.diagnostics = diagnostics


def format_source(text: str, path: str = "<string>") -> str:
    """`text` in canonical layout with its comments, every line ending with LF; raises
    `FormatError` when it has syntax errors."""
    text = normalize(text)
    parsed = parse_text(text, path)
    errors = [d for d in parsed.diagnostics if d.is_error]
    if errors:
        raise FormatError(errors)
    return place(text, format_module(parsed.module))


def format_module(module: ir.Module) -> str:
    """The canonical source text of `module`, ending with a newline (empty if it has nothing)."""
    out: list[str] = []
    previous: tuple[type, str] | None = None
    spell = _spelling(module)
    for declaration in module.declarations:
        text = _FORMATTERS[type(declaration)](declaration, spell)
        if previous is not None:
            same = previous[0] is type(declaration) and isinstance(declaration, _GROUPED)
            out.append("\n" if same and "(\n" not in previous[1] + text else "\n\n")
        out.append(text)
        previous = (type(declaration), text)
    return "".join(out) + "\n" if out else ""


def format_pattern(pattern: ir.Pattern) -> str:
    """A sequence pattern with the fewest parentheses that keep its tree."""
    return _pattern(pattern, 0, str)


def _spelling(module: ir.Module) -> _Spell:
    """Counted objects of the module's problems by their source spelling, `screw[2]`; other names as they are."""
    counts: dict[str, int] = {}
    for problem in (d for d in module.declarations if isinstance(d, ir.Problem)):
        for decl in problem.objects:
            counts[decl.name] = max(counts.get(decl.name, 0), decl.count or 0)

    def spell(name: str) -> str:
        base, _, index = name.rpartition("_")
        counted = index.isascii() and index.isdigit() and index == str(int(index))
        return f"{base}[{index}]" if counted and 1 <= int(index) <= counts.get(base, 0) else name

    return spell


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


def _width(line: str) -> int:
    """The columns `line` takes, wide and full-width characters counting two."""
    return sum(2 if unicodedata.east_asian_width(char) in {"W", "F"} else 1 for char in line)


def _wrap(line: str, width: int) -> list[str]:
    """`line` broken at blanks into pieces of at most `width` columns where it can be, each break
    one that joining wrapped lines (`fold`) undoes; an indented line stays whole."""
    if line[:1].isspace():
        return [line]
    first, *words = line.split(" ")
    pieces = [first]
    for word in words:
        joined = f"{pieces[-1]} {word}"
        # `fold` joins the next line back unless it starts a list item (`2. `, `- `) once more words follow
        if word and _width(joined) > width and fold(f"{pieces[-1]}\n{word} x") == f"{joined} x":
            pieces.append(word)
        else:
            pieces[-1] = joined
    return pieces


def _text(text: str, indent: str, used: int) -> str:
    """A string literal after `used` columns of a line at `indent`: one line when it fits, else a
    long string wrapped to `WIDTH`, its lines one level in, when the parser gives it back exactly."""
    one_line = _quote(text)
    if "\n" not in text and used + _width(one_line) <= WIDTH:
        return one_line
    inner = indent + INDENT
    lines = [piece for line in text.split("\n") for piece in _wrap(line, WIDTH - _width(inner))]
    body = "\n".join(inner + line if line else "" for line in _escape("\n".join(lines), long=True).split("\n"))
    literal = f'"""\n{body}\n{indent}"""'
    return literal if string_value(literal) == text else one_line


def _flat(value: _Value) -> str:
    """`value` on one line."""
    if isinstance(value, _Text):
        return value.lead + _quote(value.text)
    if isinstance(value, str):
        return value
    return value.open + _JOINERS[value.separator].join(value.items) + value.close


def _fit(prefix: str, value: _Value) -> str:
    """`prefix` and `value` on one line, or `value` broken as its kind breaks when that line is too wide."""
    if isinstance(value, _Text):
        start = prefix + value.lead
        return start + _text(value.text, prefix[: len(prefix) - len(prefix.lstrip())], _width(start))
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


def _doc_comment(doc: str) -> str | None:
    """`doc` as `///` lines wrapped to `WIDTH`, or None when reading them back would not give `doc`."""
    lines = [piece for line in split_lines(doc) for piece in _wrap(line, WIDTH - 4)]
    if fold("\n".join(lines).strip()) != doc:
        return None
    return "".join(f"///{' ' + line if line else ''}\n" for line in lines) if doc else ""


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


def _value(value: Any, indent: str, used: int) -> str:
    """A literal after `used` columns of a line at `indent`; a string may become a long one."""
    return _text(value, indent, used) if isinstance(value, str) else _literal(value)


# ----------------------------------------------------------------------------- pieces


def _names(refs: Iterable[ir.NameRef]) -> str:
    return ", ".join(ref.name for ref in refs)


def _name_list(refs: Iterable[ir.NameRef]) -> _List:
    return _List([ref.name for ref in refs])


def _arg_value(arg: ir.Arg) -> ir.LiteralValue | None:
    """The literal an argument passes, None for an object."""
    return None if isinstance(arg.value, ir.ObjectValue) else arg.value.value


def _arg(arg: ir.Arg, spell: _Spell, indent: str = "", used: int | None = None) -> str:
    """An argument; after `used` columns of a line at `indent`, a string argument may become a long string."""
    name = f"{arg.name} = " if arg.name else ""
    if isinstance(arg.value, ir.ObjectValue):
        return name + spell(arg.value.name)
    if used is None:
        return name + _literal(arg.value.value)
    return name + _value(arg.value.value, indent, used + len(name))


def _call(call: ir.Call, spell: _Spell) -> str:
    return call.name + (f"({', '.join(_arg(arg, spell) for arg in call.args)})" if call.args else "")


def _block_call(call: ir.Call, spell: _Spell, indent: str, lead: str = "") -> str:
    """A call on its own line at `indent` after `lead`; when too wide, one argument a line, or a
    single string argument as a long string inside the parentheses."""
    line = indent + lead + _call(call, spell)
    if _width(line) <= WIDTH or not call.args:
        return line
    opening = f"{indent}{lead}{call.name}("
    if len(call.args) == 1 and isinstance(_arg_value(call.args[0]), str):
        return opening + _arg(call.args[0], spell, indent, _width(opening) + 1) + ")"
    inner = indent + INDENT
    args = [f"{inner}{_arg(arg, spell, inner, _width(inner) + 1)}," for arg in call.args]
    return "\n".join([opening, *args, f"{indent})"])


def _atoms(atoms: Iterable[ir.Atom], spell: _Spell) -> list[str]:
    out = []
    for atom in atoms:
        args = f"({', '.join(spell(arg.name) for arg in atom.args)})" if atom.args else ""
        out.append(f"{'not ' if atom.negated else ''}{atom.predicate}{args}")
    return out


def _equalities(equalities: Iterable[ir.Equality], spell: _Spell) -> list[str]:
    return [f"{spell(e.left.name)} {'!=' if e.negated else '='} {spell(e.right.name)}" for e in equalities]


def _foralls(foralls: Iterable[ir.Forall], spell: _Spell) -> list[str]:
    out = []
    for forall in foralls:
        body = forall.body
        (shown,) = _atoms([body], spell) if isinstance(body, ir.Atom) else _equalities([body], spell)
        out.append(f"forall({', '.join(map(_param, forall.variables))}) {shown}")
    return out


def _braced(items: list[str], separator: str = ",", before: str = "") -> str | _List:
    """`before{ items }`, or `before{}` without items."""
    return _List(items, f"{before}{{ ", " }", separator) if items else f"{before}{{}}"


def _assignments(values: dict[str, Any]) -> list[str]:
    return [f"{key} = {_literal(value)}" for key, value in values.items()]


def _block(lines: list[str]) -> str:
    """`{`, `lines` (already indented), and `}` at the statement's indentation."""
    return "{\n" + "".join(f"{line}\n" for line in lines) + INDENT + "}"


def _filled(items: list[str], indent: str) -> list[str]:
    """`items` separated by `, ` and filled into lines at `indent` of at most `WIDTH` columns."""
    lines: list[str] = []
    for item in items:
        if lines and _width(f"{lines[-1]}, {item},") <= WIDTH:
            lines[-1] = f"{lines[-1]}, {item}"
        else:
            if lines:
                lines[-1] += ","
            lines.append(indent + item)
    return lines


def _type(ref: ir.TypeRef) -> str:
    return f"{ref.name}[{_type(ref.item)}]" if ref.item else ref.name


def _param(param: ir.Param) -> str:
    text = f"{param.name}: {_type(param.type)}"
    if param.default is not None:
        text += f" = {_literal(param.default)}"
    return text + (f" {_quote(param.description)}" if param.description else "")


def _signature(head: str, params: tuple[ir.Param, ...], tail: str, split: bool = False) -> str:
    """`head(params)tail` on one line, or one parameter a line when that line is too wide or `split`."""
    line = f"{head}({', '.join(map(_param, params))}){tail}" if params else head + tail
    if not params or (_width(line) <= WIDTH and not split):
        return line
    return "".join([f"{head}(\n", *(f"{INDENT}{_param(param)},\n" for param in params), f"){tail}"])


def _pattern(pattern: ir.Pattern, context: int, spell: _Spell) -> str:
    """`pattern` where the surrounding syntax needs at least precedence `context`."""
    if _PRECEDENCE[type(pattern)] < context:
        return f"({_pattern(pattern, 0, spell)})"
    if isinstance(pattern, ir.Word):
        return _call(pattern.call, spell)
    if isinstance(pattern, ir.Concat):
        return " ".join(_pattern(item, 2, spell) for item in pattern.items)
    if isinstance(pattern, ir.Choice):
        return " | ".join(_pattern(option, 1, spell) for option in pattern.options)
    return _pattern(pattern.body, 3, spell) + _suffix(pattern.low, pattern.high)


def _suffix(low: int, high: int | None) -> str:
    if high is None:
        return {0: "*", 1: "+"}.get(low, f"{{{low},}}")
    if (low, high) == (0, 1):
        return "?"
    return f"{{{low}}}" if low == high else f"{{{low},{high}}}"


def _sequence(pattern: ir.Pattern, spell: _Spell) -> str | _List:
    """A pattern; an alternation breaks before its `|`s when too wide."""
    if isinstance(pattern, ir.Choice):
        return _List([_pattern(option, 1, spell) for option in pattern.options], separator="|")
    return _pattern(pattern, 0, spell)


def _subtasks(subtasks: tuple[ir.Subtask, ...]) -> _List:
    """Subtask entries; with any description, one a line and the descriptions in a column."""
    described = any(subtask.description is not None for subtask in subtasks)
    width = max(len(subtask.name) for subtask in subtasks)
    items = [s.name if s.description is None else f"{s.name.ljust(width)}  {_quote(s.description)}" for s in subtasks]
    return _List(items, always=described)


def _objects(objects: tuple[ir.ObjectDecl, ...]) -> str:
    """An `objects` block: one object a line, names, types and descriptions in columns."""
    indent = INDENT * 2
    names = [f"{o.name}:" for o in objects]
    types = [o.type.name + (f"[{o.count}]" if o.count is not None else "") for o in objects]
    name_width, type_width = max(map(len, names)), max(map(len, types))
    heads = [f"{indent}{n.ljust(name_width)} {t.ljust(type_width)}" for n, t in zip(names, types, strict=True)]
    return _block([_object(o, head) for o, head in zip(objects, heads, strict=True)])


def _object(decl: ir.ObjectDecl, head: str) -> str:
    """An object's line after its columns `head`; when too wide, its aliases and properties continue
    under the description on lines of their own, broken again when needed."""
    parts: list[_Value] = [_quote(decl.description)] if decl.description else []
    if decl.aliases:
        parts.append(_List([_quote(alias) for alias in decl.aliases], "aka "))
    if decl.properties:
        parts.append(_braced(_assignments(decl.properties)))
    line = " ".join([head, *map(_flat, parts)]).rstrip()
    if _width(line) <= WIDTH:
        return line
    under = " " * (_width(head) + 1)
    if decl.description:
        first, rest = f"{head} {parts[0]}", parts[1:]
    else:
        first, rest = head.rstrip(), parts
    tail = " ".join(map(_flat, rest))
    if rest and _width(under + tail) <= WIDTH:
        return f"{first}\n{under}{tail}"
    return "\n".join([first, *(_fit(under, part) for part in rest)])


def _expectation(expectation: ir.Expectation, spell: _Spell) -> _Value:
    calls = [_call(call, spell) for call in expectation.calls]
    return {
        "solvable": "solvable",
        "goal": "goal reached",
        "contains": _List(calls, "plan contains ", separator=""),
        "equals": _braced(calls, "", "plan equals "),
        "steps": f"steps {expectation.compare} {expectation.count}",
        "expands": f"expands {expectation.task.name if expectation.task else ''}",
    }[expectation.what]


def _body(
    head: str, doc: _Text | None, statements: _Statements, params: tuple[ir.Param, ...] = (), align: bool = True
) -> str:
    """`head(params) { ... }` with the doc string first and the statements' values aligned when `align`."""
    lines = [_fit(INDENT, doc)] if doc else []
    width = max((len(keyword) for keyword, _ in statements), default=0) if align else 0
    lines += [_fit(f"{INDENT}{keyword.ljust(width)} ", value) for keyword, value in statements]
    split = len(params) > 1 and head.startswith(("action ", "task ")) and any(p.description for p in params)
    if not lines:
        return _signature(head, params, " {}", split)
    return "\n".join([_signature(head, params, " {", split), *lines, "}"])


def _commented(
    doc: str, head: str, statements: _Statements, params: tuple[ir.Param, ...] = (), align: bool = True
) -> str:
    """A declaration with a body and its doc as `///` lines, or as its first statement when they cannot carry it."""
    comment = _doc_comment(doc)
    if comment is None:
        return _body(head, _Text(doc), statements, params, align)
    return comment + _body(head, None, statements, params, align)


def _leading(doc: str) -> _Text | None:
    return _Text(doc) if doc else None


def _optional(keyword: str, text: str | None) -> _Statements:
    return [(keyword, _Text(text))] if text is not None else []


# ----------------------------------------------------------------------------- declarations


def _domain(decl: ir.Domain, spell: _Spell) -> str:
    head = f"domain {decl.name}"
    description = f" {_text(decl.description, '', len(head) + 1)}" if decl.description else ""
    return f"{_doc_comment(decl.doc) or ''}{head}{description}"


def _import(decl: ir.Import, spell: _Spell) -> str:
    return f"import {_quote(decl.path)}"


def _documented(doc: str, head: str, params: tuple[ir.Param, ...] = ()) -> str:
    """A bodiless declaration with its doc as a trailing string: on the next line after one-line
    parameters or when too wide; as `///` lines when it has several lines and they can carry it."""
    comment = _doc_comment(doc) if "\n" in doc else None
    if not doc or comment is not None:
        return (comment or "") + _signature(head, params, "")
    line = _signature(head, params, f" {_quote(doc)}")
    bare = _signature(head, params, "")
    if (not params and _width(line) <= WIDTH) or "\n" in bare:
        return _signature(head, params, f" {_quote(doc)}", split="\n" in bare)
    return f"{bare}\n{INDENT}{_quote(doc)}"


def _type_decl(decl: ir.TypeDecl, spell: _Spell) -> str:
    parent = f" : {decl.parent.name}" if decl.parent else ""
    return _documented(decl.doc, f"type {decl.name}{parent}")


def _predicate(decl: ir.PredicateDecl, spell: _Spell) -> str:
    return _documented(decl.doc, f"predicate {decl.name}", decl.params)


def _constant(decl: ir.Constant, spell: _Spell) -> str:
    return _documented(decl.doc, f"constant {decl.name}: {decl.type.name}")


def _action(decl: ir.Action, spell: _Spell) -> str:
    statements: _Statements = []
    conditions = [
        *_atoms(decl.requires, spell),
        *_equalities(decl.equalities, spell),
        *_foralls(decl.foralls, spell),
    ]
    if conditions:
        statements.append(("requires", _List(conditions)))
    if decl.effect:
        statements.append(("effect", _List(_atoms(decl.effect, spell))))
    if decl.skill:
        skill = decl.skill
        statements.append(("skill", _List([_arg(arg, spell) for arg in skill.args], f"{skill.name}(", ")")))
    return _commented(decl.doc, f"action {decl.name}", statements, decl.params)


def _task(decl: ir.Task, spell: _Spell) -> str:
    statements: _Statements = []
    if decl.subtasks:
        statements.append(("subtasks", _subtasks(decl.subtasks)))
    statements += [("sequence", _sequence(pattern, spell)) for pattern in decl.sequences]
    statements += _optional("until", decl.until)
    statements += [("rule", _Text(rule)) for rule in decl.rules]
    statements += [("clarify", _Text(c.text, f"{c.param} ")) for c in decl.clarify]
    return _commented(decl.doc, f"task {decl.name}", statements, decl.params)


def _settings(decl: ir.Manager | ir.Planner) -> _Statements:
    return _optional("model", decl.model) + _optional("template", decl.template)


def _manager(decl: ir.Manager, spell: _Spell) -> str:
    head = f"manager {_names(decl.tasks)}"
    statements = _settings(decl)
    return _body(head, _leading(decl.doc), statements) if decl.doc or statements else head


def _planner(decl: ir.Planner, spell: _Spell) -> str:
    statements: _Statements = [("tasks", _name_list(decl.tasks))] if decl.tasks else []
    return _body(f"planner {decl.name}", _leading(decl.doc), statements + _settings(decl))


def _robot(decl: ir.Robot, spell: _Spell) -> str:
    statements: _Statements = [("can", _name_list(decl.can))] if decl.can else []
    statements += [("limit", f"{name} {_literal(value)}") for name, value in decl.limits.items()]
    return _body(f"robot {decl.name}", _leading(decl.doc), statements)


def _problem(decl: ir.Problem, spell: _Spell) -> str:
    statements: _Statements = _optional("describe", decl.description or None)
    if decl.objects:
        statements.append(("objects", _objects(decl.objects)))
    if decl.init:
        statements.append(("init", _block(_filled(_atoms(decl.init, spell), INDENT * 2))))
    if decl.goal:
        statements.append(("goal", _block(_filled(_atoms(decl.goal, spell), INDENT * 2))))
    statements += [("task", _block_call(call, spell, INDENT, "task ")[len(INDENT + "task ") :]) for call in decl.tasks]
    return _body(f"problem {decl.name}", _leading(decl.doc), statements, align=False)


def _example(decl: ir.Example, spell: _Spell) -> str:
    statements: _Statements = []
    inner = INDENT * 2
    if decl.input:
        lines = [
            f"{inner}{key} = {_value(value, inner, _width(inner + key) + 4)}," for key, value in decl.input.items()
        ]
        statements.append(("input", _block(lines)))
    if decl.output:
        statements.append(("output", _block([_block_call(call, spell, inner) for call in decl.output])))
    return _commented(decl.doc, f"example {decl.name} for {decl.task.name}", statements, align=False)


def _test(decl: ir.Test, spell: _Spell) -> str:
    statements: _Statements = [("problem", decl.problem.name)] if decl.problem else []
    if decl.replay is not None:
        statements.append(("replay", _quote(decl.replay)))
    statements += [(e.severity, _expectation(e, spell)) for e in decl.expectations]
    return _commented(decl.doc, f"test {decl.name}", statements)


_FORMATTERS: dict[type, Callable[[Any, _Spell], str]] = {
    ir.Domain: _domain,
    ir.Import: _import,
    ir.TypeDecl: _type_decl,
    ir.PredicateDecl: _predicate,
    ir.Constant: _constant,
    ir.Action: _action,
    ir.Task: _task,
    ir.Manager: _manager,
    ir.Planner: _planner,
    ir.Robot: _robot,
    ir.Problem: _problem,
    ir.Example: _example,
    ir.Test: _test,
}
