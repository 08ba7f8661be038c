"""The task hierarchy as HTN tasks and methods, read structurally from the sequence patterns.

Pure Python over the IR (no unified-planning here), so the structure is plain data:

- every `task` is an abstract task over its object-typed parameters (`text`, numbers, `bool` and
  lists are for the LLM only);
- each `sequence` statement gives its task one method per alternative: one per option of a
  top-level choice, one per count of a small top-level repetition (`AssembleParts{1,6}`: six
  methods of 1 to 6 subtasks), else one method whose ordered subtasks are the pattern's items;
- a choice or repetition nested in a concatenation becomes a call of an auxiliary task
  (`ClearTable__rep1`, `PutAwayUtensil__alt1`) over the parent's object parameters it uses;
  a choice's auxiliary task has one method per option, a repetition's one of the forms below;
- `body{m,n}` while small (at most `SMALL_REPEAT` subtasks over all counts) has one method per
  count m..n: few methods, and no extra depth for a depth-bounded planner. A larger one is a chain
  `body^m R(n-m)` with `R(k) = () | body R(k-1)` down to a small `R`: linear in n, methods and size;
- `body{m,}` (`*` is m = 0, `+` is m = 1) is recursive: `R = body^m | body R`;
- a word's argument bound to a parent's parameter passes that method parameter; `_` or an omitted
  object argument becomes a free method parameter, chosen by the planner.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field

from thinknet_dsl.backends.errors import BackendError
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.model import ir
from thinknet_dsl.model.calls import bind_arguments

SMALL_REPEAT = 36
"""The most subtasks a repetition's one-method-per-count form may have over all its methods."""


@dataclass(frozen=True)
class Var:
    """A parameter of a task or method: its name and object type."""

    name: str
    type: str


@dataclass(frozen=True)
class Step:
    """One subtask of a method: an action, a task or an auxiliary task over method parameters and
    domain constants (by name)."""

    word: str
    args: tuple[str, ...]
    span: ir.Span | None


@dataclass(frozen=True)
class TaskSpec:
    """An abstract task; `word` is the IR task it stands for (itself unless `auxiliary`)."""

    name: str
    word: str
    params: tuple[Var, ...]
    span: ir.Span | None
    auxiliary: bool = False


@dataclass(frozen=True)
class MethodSpec:
    """A method of `task`: its parameters (the task's, then the free ones) and ordered steps."""

    name: str
    task: str
    params: tuple[Var, ...]
    steps: tuple[Step, ...]
    span: ir.Span | None


@dataclass
class Hierarchy:
    tasks: dict[str, TaskSpec] = field(default_factory=dict)
    methods: list[MethodSpec] = field(default_factory=list)
    diagnostics: list[Diagnostic] = field(default_factory=list)


def object_params(params: Iterable[ir.Param]) -> tuple[ir.Param, ...]:
    """The parameters a planner sees: those of an object type."""
    return tuple(p for p in params if p.type.name not in ir.BUILTIN_TYPES)


def _items(pattern: ir.Pattern) -> list[ir.Pattern]:
    """A pattern as the sequence of its top-level items (nested concatenations flattened)."""
    if isinstance(pattern, ir.Concat):
        return [item for part in pattern.items for item in _items(part)]
    return [pattern]


def _small(node: ir.Repeat) -> bool:
    """Whether a bounded repetition gets one method per count (see `SMALL_REPEAT`)."""
    if node.high is None:
        return False
    counts = (node.low + node.high) * (node.high - node.low + 1) // 2
    return counts * len(_items(node.body)) <= SMALL_REPEAT


_Alternative = tuple[list[ir.Pattern], ir.Span | None]


def _alternatives(pattern: ir.Pattern) -> Iterator[_Alternative]:
    """The methods a pattern stands for, each as its items and the span it comes from."""
    if isinstance(pattern, ir.Choice):
        for option in pattern.options:
            yield from _alternatives(option)
    elif isinstance(pattern, ir.Repeat) and _small(pattern):
        assert pattern.high is not None
        for count in range(pattern.low, pattern.high + 1):
            yield _items(pattern.body) * count, pattern.span
    else:
        yield _items(pattern), pattern.span


def _repeat_alternatives(node: ir.Repeat) -> Iterator[_Alternative]:
    """The methods of a repetition's auxiliary task (see the module docstring)."""
    body = _items(node.body)
    if node.high is None:
        yield body * node.low, node.span
        yield [*body, node], node.span
    elif _small(node):
        yield from _alternatives(node)
    elif node.low:
        yield [*(body * node.low), node.model_copy(update={"low": 0, "high": node.high - node.low})], node.span
    else:
        yield [], node.span
        yield [*body, node.model_copy(update={"high": node.high - 1})], node.span


def _bound_names(pattern: ir.Pattern) -> set[str]:
    """The names passed as arguments anywhere in a pattern."""
    if isinstance(pattern, ir.Word):
        return {arg.value.name for arg in pattern.call.args if isinstance(arg.value, ir.ObjectValue)}
    if isinstance(pattern, ir.Repeat):
        return _bound_names(pattern.body)
    children = pattern.items if isinstance(pattern, ir.Concat) else pattern.options
    return set().union(*(_bound_names(child) for child in children))


class _TaskCompiler:
    """The methods of one IR task and of the auxiliary tasks its patterns need."""

    def __init__(self, kb: ir.KnowledgeBase, task: ir.Task, out: Hierarchy) -> None:
        self.kb, self.task, self.out = kb, task, out
        self.params = {p.name: Var(p.name, p.type.name) for p in object_params(task.params)}
        # by node identity; the node is kept alive with its task so that its id is never reused
        self.auxiliary: dict[int, tuple[ir.Pattern, TaskSpec]] = {}
        self.methods: dict[str, int] = {}  # methods so far, per (auxiliary) task
        self.kinds = {"alt": 0, "rep": 0}  # auxiliary tasks so far, per kind

    def run(self) -> None:
        spec = self._declare(self.task.name, tuple(self.params.values()), self.task.span, auxiliary=False)
        for pattern in self.task.sequences:
            for items, span in _alternatives(pattern):
                self._method(spec, items, span)

    def _declare(self, name: str, params: tuple[Var, ...], span: ir.Span | None, auxiliary: bool) -> TaskSpec:
        spec = TaskSpec(name, self.task.name, params, span, auxiliary)
        self.out.tasks[name] = spec
        return spec

    def _method(self, owner: TaskSpec, items: Sequence[ir.Pattern], span: ir.Span | None) -> None:
        scope = {var.name: var for var in owner.params}
        steps = [self._step(item, scope) for item in items]
        self.methods[owner.name] = number = self.methods.get(owner.name, 0) + 1
        name = f"{owner.name}__m{number}"
        self.out.methods.append(MethodSpec(name, owner.name, tuple(scope.values()), tuple(steps), span))

    def _step(self, item: ir.Pattern, scope: dict[str, Var]) -> Step:
        if not isinstance(item, ir.Word):
            aux = self._auxiliary(item)
            return Step(aux.name, tuple(var.name for var in aux.params), item.span)
        call = item.call
        word = self.kb.task_word(call.name)
        if word is None:
            raise BackendError(f"{item.span}: `{call.name}` is not declared; run `tnetc check`")
        binding = bind_arguments(word.name, word.params, call.args)
        args = []
        for param in object_params(word.params):
            value = binding.values.get(param.name)
            if value is None or (isinstance(value, ir.ObjectValue) and value.name == ir.UNBOUND):
                args.append(self._free(scope, param))
            elif isinstance(value, ir.ObjectValue) and (value.name in scope or value.name in self.kb.constants):
                args.append(value.name)
            else:
                raise BackendError(
                    f"{value.span or item.span}: parameter `{param.name}` of `{word.name}` needs an object parameter "
                    f"of `{self.task.name}` or `_`; run `tnetc check`"
                )
        return Step(word.name, tuple(args), item.span)

    def _free(self, scope: dict[str, Var], param: ir.Param) -> str:
        name, index = param.name, 1
        while name in scope or name in self.kb.constants:
            index += 1
            name = f"{param.name}_{index}"
        scope[name] = Var(name, param.type.name)
        return name

    def _auxiliary(self, node: ir.Choice | ir.Repeat) -> TaskSpec:
        if id(node) in self.auxiliary:
            return self.auxiliary[id(node)][1]
        used = _bound_names(node)
        params = tuple(var for name, var in self.params.items() if name in used)
        kind = "alt" if isinstance(node, ir.Choice) else "rep"
        name = self.task.name
        while name in self.out.tasks or self.kb.task_word(name):  # never the name of a declared word
            self.kinds[kind] += 1
            name = f"{self.task.name}__{kind}{self.kinds[kind]}"
        spec = self._declare(name, params, node.span, auxiliary=True)
        self.auxiliary[id(node)] = node, spec
        alternatives = _repeat_alternatives(node) if isinstance(node, ir.Repeat) else _alternatives(node)
        for items, span in alternatives:
            self._method(spec, items, span)
        return spec


def compile_hierarchy(kb: ir.KnowledgeBase) -> Hierarchy:
    """The HTN tasks and methods of every task of a checked knowledge base (see the module docstring).

    Raises `BackendError` only for what `tnetc check` reports as an error (an undeclared word, a
    literal passed to an object parameter)."""
    out = Hierarchy()
    for task in kb.tasks.values():
        _TaskCompiler(kb, task, out).run()
    return out
