"""The typed intermediate representation every backend and the runtime read.

Nodes are frozen pydantic models. Every node carries the `span` of the source text it
came from, so that any later finding (a checker's, a planner's, an LLM reply's) can be
reported at the `.tnet` line that caused it. References to other declarations are by
name (a `NameRef` keeps the span of the reference itself); the resolver guarantees that
names in a `KnowledgeBase` without error diagnostics resolve.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from thinknet_dsl.base.span import Span


class Node(BaseModel):
    """Base of every IR node."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    span: Span | None = Field(default=None, repr=False)

    @property
    def kind(self) -> str:
        return type(self).__name__.lower()


def rebuild(cls: type[Node], values: Iterable[object]) -> Node:
    """A `cls` node with these field values (in field order) without validating them again: for
    values taken from a valid node (the language server moves spans so)."""
    node = cls.__new__(cls)
    object.__setattr__(node, "__dict__", dict(zip(cls.__pydantic_fields__, values, strict=True)))
    object.__setattr__(node, "__pydantic_fields_set__", set())
    object.__setattr__(node, "__pydantic_extra__", None)
    object.__setattr__(node, "__pydantic_private__", None)
    return node


class NameRef(Node):
    """A use of a declared name, with the span of the use."""

    name: str


# ----------------------------------------------------------------------------- values

Scalar = str | int | float | bool
#: A literal value in source: strings, numbers, booleans and (nested) lists of them.
LiteralValue = Scalar | list[Any]


class ObjectValue(Node):
    """A reference to a declared name where a value stands (a parameter or an object)."""

    name: str


class ConstValue(Node):
    """A literal where a value stands."""

    value: LiteralValue


class Arg(Node):
    """An argument of a call: positional when `name` is None, else by keyword."""

    name: str | None = None
    value: ObjectValue | ConstValue


UNBOUND = "_"
"""An argument written `_` in a pattern: the LLM (or the planner) chooses it."""


class Call(Node):
    """A task word applied to arguments, e.g. `PickPart(p)`."""

    name: str
    args: tuple[Arg, ...] = ()


# ----------------------------------------------------------------------------- types


class TypeRef(Node):
    """A parameter type: `text`, `int`, `float`, `bool`, an object type, or `list[T]`."""

    name: str
    item: TypeRef | None = None

    def __str__(self) -> str:
        return f"{self.name}[{self.item}]" if self.item else self.name


BUILTIN_TYPES = frozenset({"text", "int", "float", "bool", "list"})


class TypeDecl(Node):
    name: str
    parent: NameRef | None = None
    doc: str = ""


class Param(Node):
    name: str
    type: TypeRef
    default: LiteralValue | None = None
    description: str = ""


class PredicateDecl(Node):
    name: str
    params: tuple[Param, ...] = ()
    doc: str = ""


class Atom(Node):
    """A state atom such as `attached(p, to)`, possibly negated."""

    predicate: str
    args: tuple[ObjectValue, ...] = ()
    negated: bool = False

    def __str__(self) -> str:
        args = f"({', '.join(a.name for a in self.args)})" if self.args else ""
        return f"{'not ' if self.negated else ''}{self.predicate}{args}"


class Equality(Node):
    """`a = b` (or `a != b` when negated) between two parameters or constants: a condition on
    the objects a step binds, not on the state."""

    left: ObjectValue
    right: ObjectValue
    negated: bool = False

    @property
    def sides(self) -> tuple[ObjectValue, ObjectValue]:
        return self.left, self.right

    def __str__(self) -> str:
        return f"{self.left.name} {'!=' if self.negated else '='} {self.right.name}"


class Forall(Node):
    """`forall(x: t, ...) body`: `body` (an atom, `not` atom or (in)equality) holds for every
    object of each bound variable's type, the other names of `body` bound by the step."""

    variables: tuple[Param, ...]
    body: Atom | Equality

    def __str__(self) -> str:
        bound = ", ".join(f"{v.name}: {v.type}" for v in self.variables)
        return f"forall({bound}) {self.body}"


#: What a precondition may state: an atom of the state, an (in)equality of objects, or a
#: universal condition over the objects of a type.
Condition = Atom | Equality | Forall


# ----------------------------------------------------------------------------- patterns


class Word(Node):
    """One task word in a sequence pattern, with its argument bindings."""

    call: Call


class Concat(Node):
    items: tuple[Pattern, ...]


class Choice(Node):
    options: tuple[Pattern, ...]


class Repeat(Node):
    """`body{low,high}`; `high` is None for an unbounded repetition (`*`, `+`, `{m,}`)."""

    body: Pattern
    low: int
    high: int | None


Pattern = Word | Concat | Choice | Repeat


# ----------------------------------------------------------------------------- task words


class SkillBinding(Node):
    """The robot skill an action maps to, e.g. `arm.pick(p)`."""

    name: str
    args: tuple[Arg, ...] = ()


class Subtask(Node):
    """An entry of a task's `subtasks`; `description` overrides the subtask's own doc."""

    name: str
    description: str | None = None


class Clarify(Node):
    """An instruction to restate a parameter precisely."""

    param: str
    text: str


class Action(Node):
    """An executable (terminal) task word."""

    name: str
    params: tuple[Param, ...] = ()
    doc: str = ""
    requires: tuple[Atom, ...] = ()
    #: the `=` and `!=` of `requires`, in source order
    equalities: tuple[Equality, ...] = ()
    #: the `forall` conditions of `requires`, in source order
    foralls: tuple[Forall, ...] = ()
    effect: tuple[Atom, ...] = ()
    skill: SkillBinding | None = None


class Task(Node):
    """A decomposable (non-terminal) task word."""

    name: str
    params: tuple[Param, ...] = ()
    doc: str = ""
    subtasks: tuple[Subtask, ...] = ()
    sequences: tuple[Pattern, ...] = ()
    until: str | None = None
    rules: tuple[str, ...] = ()
    clarify: tuple[Clarify, ...] = ()


TaskWord = Action | Task


# ----------------------------------------------------------------------------- entities


class Manager(Node):
    tasks: tuple[NameRef, ...]
    doc: str = ""
    model: str | None = None
    template: str | None = None


class Planner(Node):
    name: str
    tasks: tuple[NameRef, ...] = ()
    doc: str = ""
    model: str | None = None
    template: str | None = None


class Robot(Node):
    name: str
    can: tuple[NameRef, ...] = ()
    doc: str = ""
    limits: dict[str, float] = {}


# ----------------------------------------------------------------------------- problems


class ObjectDecl(Node):
    """An object of a problem; `count` is set for counted objects such as `screw: part[4]`."""

    name: str
    type: NameRef
    description: str = ""
    aliases: tuple[str, ...] = ()
    count: int | None = None
    properties: dict[str, LiteralValue] = {}
    #: A domain constant, which the knowledge base adds to every problem's objects.
    constant: bool = False


def counted_name(name: str, index: int) -> str:
    """The name of the `index`-th (1-based) object of a counted declaration."""
    return f"{name}_{index}"


class Constant(Node):
    """A domain constant: an object of every problem, which actions and patterns may name."""

    name: str
    type: NameRef
    doc: str = ""

    def as_object(self) -> ObjectDecl:
        """The constant as an object of a problem."""
        return ObjectDecl(name=self.name, type=self.type, description=self.doc, constant=True, span=self.span)


class Problem(Node):
    """A problem; in a `KnowledgeBase` its `objects` begin with the domain's constants."""

    name: str
    description: str = ""
    doc: str = ""
    objects: tuple[ObjectDecl, ...] = ()
    init: tuple[Atom, ...] = ()
    goal: tuple[Atom, ...] = ()
    tasks: tuple[Call, ...] = ()
    """The initial task network: the `task` lines, in order (none: the first manager task)."""

    def instances(self) -> dict[str, ObjectDecl]:
        """Every distinct object by name; `screw: part[4]` gives `screw_1` ... `screw_4`."""
        found: dict[str, ObjectDecl] = {}
        for decl in self.objects:
            if decl.count is None:
                found[decl.name] = decl
            else:
                for index in range(1, decl.count + 1):
                    found[counted_name(decl.name, index)] = decl
        return found


class Example(Node):
    """An input for a task word and its ideal output sequence."""

    name: str
    task: NameRef
    doc: str = ""
    input: dict[str, LiteralValue | str] = {}
    output: tuple[Call, ...] = ()


class Expectation(Node):
    """One `assert` or `check` of a test; `severity` tells which."""

    severity: Literal["assert", "check"]
    what: Literal["solvable", "goal", "contains", "equals", "steps", "expands"]
    calls: tuple[Call, ...] = ()
    compare: str | None = None
    count: int | None = None
    task: NameRef | None = None


class Test(Node):
    name: str
    doc: str = ""
    problem: NameRef | None = None
    replay: str | None = None
    expectations: tuple[Expectation, ...] = ()


# ----------------------------------------------------------------------------- files


class Domain(Node):
    name: str
    description: str = ""
    doc: str = ""


class Import(Node):
    path: str


Declaration = (
    Domain
    | Import
    | TypeDecl
    | PredicateDecl
    | Constant
    | Action
    | Task
    | Manager
    | Planner
    | Robot
    | Problem
    | Example
    | Test
)


class Module(Node):
    """One parsed `.tnet` file: its declarations in source order."""

    path: str
    declarations: tuple[Declaration, ...] = ()


class KnowledgeBase(Node):
    """A resolved knowledge base: a root file and everything it imports."""

    domain: Domain
    files: tuple[str, ...] = ()
    types: dict[str, TypeDecl] = {}
    predicates: dict[str, PredicateDecl] = {}
    constants: dict[str, Constant] = {}
    actions: dict[str, Action] = {}
    tasks: dict[str, Task] = {}
    managers: tuple[Manager, ...] = ()
    planners: dict[str, Planner] = {}
    robots: dict[str, Robot] = {}
    problems: dict[str, Problem] = {}
    examples: tuple[Example, ...] = ()
    tests: dict[str, Test] = {}

    def task_word(self, name: str) -> TaskWord | None:
        """The action or task called `name`, if any."""
        return self.actions.get(name) or self.tasks.get(name)

    @property
    def manager_tasks(self) -> tuple[str, ...]:
        return tuple(ref.name for manager in self.managers for ref in manager.tasks)

    def is_subtype(self, sub: str, sup: str) -> bool:
        """Whether object type `sub` is `sup` or inherits from it."""
        seen: set[str] = set()
        current: str | None = sub
        while current is not None and current not in seen:
            if current == sup:
                return True
            seen.add(current)
            decl = self.types.get(current)
            current = decl.parent.name if decl and decl.parent else None
        return False


for _model in (Concat, Choice, Repeat, Word, Module, KnowledgeBase):
    _model.model_rebuild()
