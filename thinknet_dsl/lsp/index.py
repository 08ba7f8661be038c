"""Where each name is declared and used: the table hover, definition, references, rename and
completion share.

`index_module` lists the occurrences of one parsed file; a `SymbolIndex` joins the indexes of a
root file and its imports and, as `merge` does, lets the first declaration of a name win. A symbol's
identity is its kind, its name and, for parameters and objects, the declaration they belong to. A
name used as a parameter or an object that its owner does not declare is a domain constant's use
when a constant of that name is declared in any of the files (the joined index resolves it so).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Literal

from thinknet_dsl.model import ir
from thinknet_dsl.model.patterns import walk

Kind = Literal[
    "word", "type", "predicate", "constant", "param", "object", "problem", "planner", "robot", "example", "test"
]


@dataclass(frozen=True)
class Symbol:
    """A declared name; `scope` names the owner of a parameter (`word Pick`) or an object (`problem p`)."""

    kind: Kind
    name: str
    scope: str = ""


@dataclass(frozen=True)
class Occurrence:
    """One place a symbol's name is written: `span` covers the name alone."""

    symbol: Symbol
    span: ir.Span
    definition: bool = False


@dataclass
class ModuleIndex:
    """The occurrences of one file, and the declaration node of each symbol it declares."""

    path: str
    occurrences: list[Occurrence] = field(default_factory=list)
    nodes: dict[Symbol, ir.Node] = field(default_factory=dict)

    def at(self, line: int, column: int) -> Occurrence | None:
        """The occurrence under a 1-based position; a cursor just after a name still touches it."""
        for occurrence in self.occurrences:
            span = occurrence.span
            if span.line == line and span.column <= column <= span.end_column:
                return occurrence
        return None


def name_span(span: ir.Span, name: str) -> ir.Span:
    """The span of `name` written at the start of `span`."""
    return ir.Span(span.file, span.line, span.column, span.line, span.column + len(name))


def word_scope(name: str) -> str:
    return f"word {name}"


def problem_scope(name: str) -> str:
    return f"problem {name}"


def forall_scope(action: str, index: int) -> str:
    """The scope of the variables of an action's `index`-th (0-based) `forall`."""
    return f"forall {action} {index}"


def object_symbol(value: ir.ObjectValue, problem: str) -> tuple[Symbol, str]:
    """The object a value names and the name as written: `bowl[2]` (read as `bowl_2`) names `bowl`."""
    span = value.span
    written = value.name
    if span is not None and span.end_line == span.line and span.end_column - span.column != len(value.name):
        written = value.name.rpartition("_")[0]
    return Symbol("object", written, problem_scope(problem)), written


class _Indexer:
    def __init__(self, path: str) -> None:
        self.index = ModuleIndex(path)

    def use(self, symbol: Symbol, span: ir.Span | None, written: str | None = None) -> None:
        if span is not None:
            self.index.occurrences.append(Occurrence(symbol, name_span(span, written or symbol.name)))

    def declare(self, symbol: Symbol, node: ir.Node) -> None:
        if node.span is not None:
            self.index.occurrences.append(Occurrence(symbol, name_span(node.span, symbol.name), definition=True))
            self.index.nodes.setdefault(symbol, node)

    def params(self, params: Iterable[ir.Param], scope: str) -> None:
        for param in params:
            self.declare(Symbol("param", param.name, scope), param)
            self.type_ref(param.type)

    def type_ref(self, ref: ir.TypeRef | None) -> None:
        while ref is not None:
            if ref.name not in ir.BUILTIN_TYPES:
                self.use(Symbol("type", ref.name), ref.span)
            ref = ref.item

    def words(self, refs: Iterable[ir.NameRef]) -> None:
        for ref in refs:
            self.use(Symbol("word", ref.name), ref.span)

    def call(self, call: ir.Call, values: str | None) -> None:
        """A call of a task word: its keyword names are the callee's parameters; its object
        values belong to `values` (a word's or a problem's scope), if given."""
        self.use(Symbol("word", call.name), call.span)
        for arg in call.args:
            if arg.name is not None:
                self.use(Symbol("param", arg.name, word_scope(call.name)), arg.span)
            if values is not None and isinstance(arg.value, ir.ObjectValue):
                self.value(arg.value, values)

    def value(self, value: ir.ObjectValue, scope: str) -> None:
        if value.name == ir.UNBOUND:
            return
        if scope.startswith("problem "):
            symbol, written = object_symbol(value, scope.removeprefix("problem "))
            self.use(symbol, value.span, written)
        else:
            self.use(Symbol("param", value.name, scope), value.span)

    def atoms(self, atoms: Iterable[ir.Atom], scope: str) -> None:
        for atom in atoms:
            self.use(Symbol("predicate", atom.predicate), atom.span)
            for arg in atom.args:
                self.value(arg, scope)

    # ------------------------------------------------------------- declarations

    def declaration(self, decl: ir.Declaration) -> None:
        handler = getattr(self, f"_{type(decl).__name__.lower()}", None)
        if handler is not None:
            handler(decl)

    def _typedecl(self, decl: ir.TypeDecl) -> None:
        self.declare(Symbol("type", decl.name), decl)
        if decl.parent is not None:
            self.use(Symbol("type", decl.parent.name), decl.parent.span)

    def _predicatedecl(self, decl: ir.PredicateDecl) -> None:
        self.declare(Symbol("predicate", decl.name), decl)
        self.params(decl.params, f"predicate {decl.name}")

    def _constant(self, decl: ir.Constant) -> None:
        self.declare(Symbol("constant", decl.name), decl)
        self.use(Symbol("type", decl.type.name), decl.type.span)

    def _action(self, decl: ir.Action) -> None:
        scope = word_scope(decl.name)
        self.declare(Symbol("word", decl.name), decl)
        self.params(decl.params, scope)
        self.atoms((*decl.requires, *decl.effect), scope)
        for side in (side for equality in decl.equalities for side in equality.sides):
            self.value(side, scope)
        for number, forall in enumerate(decl.foralls):
            bound = forall_scope(decl.name, number)
            self.params(forall.variables, bound)
            body = forall.body
            if isinstance(body, ir.Atom):
                self.use(Symbol("predicate", body.predicate), body.span)
            bound_names = {v.name for v in forall.variables}
            for value in body.args if isinstance(body, ir.Atom) else body.sides:
                self.value(value, bound if value.name in bound_names else scope)
        if decl.skill is not None:
            for arg in decl.skill.args:
                if isinstance(arg.value, ir.ObjectValue):
                    self.value(arg.value, scope)

    def _task(self, decl: ir.Task) -> None:
        scope = word_scope(decl.name)
        self.declare(Symbol("word", decl.name), decl)
        self.params(decl.params, scope)
        for subtask in decl.subtasks:
            self.use(Symbol("word", subtask.name), subtask.span)
        for node in (n for pattern in decl.sequences for n in walk(pattern)):
            if isinstance(node, ir.Word):
                self.call(node.call, scope)
        for clarify in decl.clarify:
            self.use(Symbol("param", clarify.param, scope), clarify.span)

    def _manager(self, decl: ir.Manager) -> None:
        self.words(decl.tasks)

    def _planner(self, decl: ir.Planner) -> None:
        self.declare(Symbol("planner", decl.name), decl)
        self.words(decl.tasks)

    def _robot(self, decl: ir.Robot) -> None:
        self.declare(Symbol("robot", decl.name), decl)
        self.words(decl.can)

    def _problem(self, decl: ir.Problem) -> None:
        scope = problem_scope(decl.name)
        self.declare(Symbol("problem", decl.name), decl)
        for obj in decl.objects:
            self.declare(Symbol("object", obj.name, scope), obj)
            self.use(Symbol("type", obj.type.name), obj.type.span)
        self.atoms((*decl.init, *decl.goal), scope)
        for call in decl.tasks:
            self.call(call, scope)

    def _example(self, decl: ir.Example) -> None:
        self.declare(Symbol("example", decl.name), decl)
        self.use(Symbol("word", decl.task.name), decl.task.span)
        for call in decl.output:
            self.call(call, None)

    def _test(self, decl: ir.Test) -> None:
        self.declare(Symbol("test", decl.name), decl)
        scope = problem_scope(decl.problem.name) if decl.problem else None
        if decl.problem is not None:
            self.use(Symbol("problem", decl.problem.name), decl.problem.span)
        for expectation in decl.expectations:
            for call in expectation.calls:
                self.call(call, scope)
            if expectation.task is not None:
                self.use(Symbol("word", expectation.task.name), expectation.task.span)


def index_module(module: ir.Module) -> ModuleIndex:
    """Every declaration and use of a name in one parsed file, in source order."""
    indexer = _Indexer(module.path)
    for declaration in module.declarations:
        indexer.declaration(declaration)
    indexer.index.occurrences.sort(key=lambda o: (o.span.line, o.span.column))
    return indexer.index


class SymbolIndex:
    """The indexes of a root file and the files it imports (imports first, as `load` merges them)."""

    def __init__(self, modules: list[ir.Module], indexes: list[ModuleIndex]) -> None:
        self.modules = {m.path: m for m in modules}
        self.definitions: dict[Symbol, tuple[Occurrence, ir.Node]] = {}
        for index in indexes:
            for occurrence in index.occurrences:
                if occurrence.definition and occurrence.symbol not in self.definitions:
                    self.definitions[occurrence.symbol] = (occurrence, index.nodes[occurrence.symbol])
        self.indexes = {i.path: self._constants_resolved(i) for i in indexes}

    def _constants_resolved(self, index: ModuleIndex) -> ModuleIndex:
        """`index` with each undeclared parameter or object that names a constant made the constant's use."""
        constants = {s.name for s in self.definitions if s.kind == "constant"}
        if not constants:
            return index

        def resolved(occurrence: Occurrence) -> Occurrence:
            symbol = occurrence.symbol
            if symbol.kind in ("param", "object") and symbol.name in constants and symbol not in self.definitions:
                return Occurrence(Symbol("constant", symbol.name), occurrence.span)
            return occurrence

        return ModuleIndex(index.path, [resolved(o) for o in index.occurrences], index.nodes)

    def at(self, path: str, line: int, column: int) -> Occurrence | None:
        index = self.indexes.get(path)
        return index.at(line, column) if index else None

    def definition(self, symbol: Symbol) -> Occurrence | None:
        found = self.definitions.get(symbol)
        return found[0] if found else None

    def node(self, symbol: Symbol) -> ir.Node | None:
        found = self.definitions.get(symbol)
        return found[1] if found else None

    def occurrences(self, symbol: Symbol) -> Iterator[Occurrence]:
        """Every occurrence of `symbol` in the index's files, its declarations included."""
        for index in self.indexes.values():
            yield from (o for o in index.occurrences if o.symbol == symbol)

    def declared(self, kind: Kind, scope: str = "") -> dict[str, ir.Node]:
        """The declarations of one kind (and scope) by name, in the order they are found."""
        return {s.name: node for s, (_, node) in self.definitions.items() if s.kind == kind and s.scope == scope}
