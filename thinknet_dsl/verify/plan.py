"""Plan files and run files: what `tnetc verify` reads.

A *plan file* is the paper's output format, over executable actions (further keys are allowed)::

    {"subtask_sequence": [{"action": "PickPart", "parameters": {"part": "wire"}}, ...]}

A *run file* (written by the runtime) holds the task tree the planners built::

    {"tree": NODE}  or  {"tree": [NODE, ...]}     (one root, or a forest of roots)
    NODE = {"task": "AssembleParts", "parameters": {...}, "children": [NODE, ...]}

A leaf may be written `{"action": name, "parameters": {...}}`; `parameters` and `children` may
be left out. A file may hold both keys: the sequence is then what runs, and the tree's leaves
must spell it. Reading never raises: malformed JSON is reported at `file:line:col`, a wrong
shape at its JSON path (`$.tree.children[2].parameters`), both as TN708. Files are read the
bounded way (`jsonfile`): a tree may nest `MAX_PLAN_DEPTH` levels, a parameter value
`MAX_JSON_DEPTH` (so that every walker of values, recursive ones included, is safe).
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Collection, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import BaseModel, Field

from thinknet_dsl.base import journal, jsonfile
from thinknet_dsl.base.fileio import MAX_JSON_DEPTH
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.model.ir import Span
from thinknet_dsl.verify.trail import Trail

JSON = Any
#: How deeply a plan or run file may nest (a deep recursive tree nests deeply: two levels a node).
MAX_PLAN_DEPTH = 20_000


@contextmanager
def deep_json() -> Iterator[None]:
    """Let `json` read and write documents nested `MAX_PLAN_DEPTH` deep, deeper than Python's
    default recursion limit allows (well within what the C stack takes)."""
    old = sys.getrecursionlimit()
    sys.setrecursionlimit(max(old, MAX_PLAN_DEPTH + 1000))
    try:
        yield
    finally:
        sys.setrecursionlimit(old)


def show_value(value: JSON) -> str:
    """A parameter value, short: object names bare, other values as JSON (long ones cut)."""
    if isinstance(value, str) and value.isidentifier():
        return value
    shown = json.dumps(value, ensure_ascii=False)
    return shown if len(shown) <= 40 else shown[:37] + "..."


def quote(value: JSON) -> str:
    """A value in a message: an object name in backticks, other values as JSON."""
    shown = show_value(value)
    return f"`{shown}`" if shown == value else shown


def show_call(name: str, parameters: Mapping[str, JSON]) -> str:
    """`PickPart(part=wire)`; a call without parameters is its bare name."""
    args = ", ".join(f"{key}={show_value(value)}" for key, value in parameters.items())
    return f"{name}({args})" if args else name


@dataclass(frozen=True)
class Step:
    """One step of a flat plan; `path` is its JSON path in the file (steps that call the same
    action alike are equal wherever they are written)."""

    action: str
    parameters: Mapping[str, JSON]
    path: str = field(default="$", compare=False)

    def __str__(self) -> str:
        return show_call(self.action, self.parameters)

    def as_json(self) -> dict[str, JSON]:
        return {"action": self.action, "parameters": dict(self.parameters)}


class Node(BaseModel):
    """A node of a task tree: a task word (an action, for a leaf) with its parameters and children.

    The one tree model: plan and run files are read into it, the decomposition search builds it,
    and the runtime's `TaskNode` extends it with what a run records of each node."""

    task: str
    parameters: dict[str, JSON] = Field(default_factory=dict)
    children: list[Node] = Field(default_factory=list)

    def __str__(self) -> str:
        return show_call(self.task, self.parameters)


def walk(roots: Sequence[Node]) -> Iterator[Node]:
    """Every node in pre-order (left to right), without recursion."""
    stack = list(reversed(roots))
    while stack:
        node = stack.pop()
        yield node
        stack.extend(reversed(node.children))


def leaves(roots: Sequence[Node], tasks: Collection[str] = (), at: str = "$", forest: bool = False) -> tuple[Step, ...]:
    """The flat sequence a tree yields: its leaves, left to right, each with its JSON path (the roots
    at `at`, a `forest`'s at `at[i]`, a child at `.children[i]` of its parent's).

    A childless node named in `tasks` is a task expanded to nothing (its pattern allows the empty
    sequence, or the tree check says it does not): it yields no step."""
    stack = [(root, Trail(f"{at}[{i}]" if forest else at)) for i, root in reversed(list(enumerate(roots)))]
    steps = []
    while stack:
        node, trail = stack.pop()
        if not node.children and node.task not in tasks:
            steps.append(Step(node.task, node.parameters, str(trail)))
        stack.extend((child, trail.child(f".children[{i}]")) for i, child in reversed(list(enumerate(node.children))))
    return tuple(steps)


@dataclass(frozen=True)
class PlanFile:
    """A read plan or run file: a sequence, a tree (its roots), or both."""

    source: str
    sequence: tuple[Step, ...] | None = None
    roots: tuple[Node, ...] | None = None
    forest: bool = False
    """The tree was given as a list of roots."""

    def flat(self, tasks: Collection[str] = ()) -> tuple[Step, ...]:
        """What runs: the sequence if given, else the tree's leaves (see `leaves` for `tasks`)."""
        return self.sequence if self.sequence is not None else self.leaves(tasks)

    def leaves(self, tasks: Collection[str] = ()) -> tuple[Step, ...]:
        """The tree's leaves (none without a tree), each with its JSON path in the file."""
        return leaves(self.roots or (), tasks, "$.tree", self.forest)


class _Reader:
    """Checks the shape of a decoded file, collecting every problem with its JSON path."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.errors: list[Diagnostic] = []

    def fail(self, path: str, message: str) -> None:
        self.errors.append(Diagnostic("TN708", f"`{self.source}` at {path}: {message}", help=_HELP))

    def fields(self, value: JSON, path: str, leaf: bool) -> tuple[str, dict, list] | None:
        """The name, parameters and children of a node or step, or None (reported) if malformed."""
        if not isinstance(value, dict):
            self.fail(
                path, f"expected an object with `{'action' if leaf else 'task'}` and `parameters`, found {_kind(value)}"
            )
            return None
        keys = [key for key in ("task", "action") if key in value]
        if len(keys) != 1:
            wanted = "`action`" if leaf else "`task` (or `action` for a leaf)"
            self.fail(path, f"expected one of {wanted}" + (", not both" if keys else ""))
            return None
        name, parameters, children = value[keys[0]], value.get("parameters", {}), value.get("children", [])
        ok = True
        if not isinstance(name, str) or not name:
            self.fail(f"{path}.{keys[0]}", f"expected a task word's name, found {_kind(name)}")
            ok = False
        if not isinstance(parameters, dict):
            self.fail(f"{path}.parameters", f"expected an object of parameter values, found {_kind(parameters)}")
            ok = False
        else:
            for key, parameter in parameters.items():
                if jsonfile.nesting(parameter) > MAX_JSON_DEPTH:
                    where = jsonfile.member(f"{path}.parameters", key)
                    self.fail(where, f"a parameter value nests lists and objects deeper than {MAX_JSON_DEPTH} levels")
                    ok = False
        if leaf and "children" in value:
            self.fail(f"{path}.children", "a step of `subtask_sequence` has no children; put a tree under `tree`")
            ok = False
        elif not isinstance(children, list):
            self.fail(f"{path}.children", f"expected a list of nodes, found {_kind(children)}")
            ok = False
        return (name, parameters, children) if ok else None

    def sequence(self, value: JSON, path: str) -> tuple[Step, ...]:
        if not isinstance(value, list):
            self.fail(path, f"expected a list of steps, found {_kind(value)}")
            return ()
        steps = []
        for index, item in enumerate(value):
            where = f"{path}[{index}]"
            if found := self.fields(item, where, leaf=True):
                steps.append(Step(found[0], found[1], where))
        return tuple(steps)

    def tree(self, value: JSON, path: str) -> Node:
        """The tree under `value`, built bottom-up without recursion."""
        order: list[tuple[str, dict, int]] = []  # pre-order: name, parameters, child count
        stack = [(value, Trail(path))]
        while stack:
            item, trail = stack.pop()
            where = str(trail)
            found = self.fields(item, where, leaf=False)
            name, parameters, children = found or ("", {}, [])
            order.append((name, parameters, len(children)))
            stack.extend((child, trail.child(f".children[{i}]")) for i, child in reversed(list(enumerate(children))))
        built: list[Node] = []
        for name, parameters, count in reversed(order):
            built.append(Node(task=name, parameters=parameters, children=[built.pop() for _ in range(count)]))
        return built[0]


_HELP = (
    'a plan file is {"subtask_sequence": [{"action": ..., "parameters": {...}}, ...]}; '
    'a run file is {"tree": {"task": ..., "parameters": {...}, "children": [...]}} (see docs/verify.md)'
)


def _kind(value: JSON) -> str:
    if value is None:
        return "null"
    return {dict: "an object", list: "a list", str: "a string", bool: "a boolean"}.get(type(value), "a number")


def _unusable(error: jsonfile.JSONFileError, source: str) -> Diagnostic:
    """TN708 for a file that is not JSON (at its line and column, where known) or cannot be read."""
    if isinstance(error, journal.JournalError):  # the message says where in the journal
        return Diagnostic("TN708", error.message(source, "plan file"))
    if error.kind == "unreadable":
        return Diagnostic("TN708", f"cannot read plan file `{source}`: {error.detail}")
    span = Span(source, error.line, error.column, error.line, error.column + 1) if error.line is not None else None
    reason = f"is not valid JSON: {error.detail}" if error.kind == "syntax" else error.reason
    return Diagnostic("TN708", f"`{source}` {reason}", span, help=_HELP)


def parse_plan(text: str | bytes, source: str) -> tuple[PlanFile | None, list[Diagnostic]]:
    """Read the text of a plan or run file; None with TN708 diagnostics if it is not one."""
    return _plan(lambda: jsonfile.parse(text, MAX_PLAN_DEPTH), source)


def read_plan(path: Path, source: str | None = None) -> tuple[PlanFile | None, list[Diagnostic]]:
    """Read a plan or run file from disk (with the journal a killed run left beside it applied);
    `source` is the name to report it by (default: `path`)."""
    return _plan(lambda: journal.read(path, MAX_PLAN_DEPTH), source or str(path))


def _plan(load: Callable[[], JSON], source: str) -> tuple[PlanFile | None, list[Diagnostic]]:
    """The plan file `load` decodes; None with TN708 diagnostics if it is not one."""
    try:
        with deep_json():
            data = load()
    except jsonfile.JSONFileError as error:
        return None, [_unusable(error, source)]
    reader = _Reader(source)
    if not isinstance(data, dict) or not ({"subtask_sequence", "tree"} & set(data)):
        reader.fail("$", "expected an object with `subtask_sequence` (a plan) or `tree` (a run), or both")
        return None, reader.errors
    sequence = reader.sequence(data["subtask_sequence"], "$.subtask_sequence") if "subtask_sequence" in data else None
    roots, forest = None, isinstance(data.get("tree"), list)
    if "tree" in data:
        items = data["tree"] if forest else [data["tree"]]
        prefix = "$.tree" + ("[{}]" if forest else "")
        roots = tuple(reader.tree(item, prefix.format(i)) for i, item in enumerate(items))
        if forest and not items:
            reader.fail("$.tree", "expected at least one root node")
    if reader.errors:
        return None, reader.errors
    return PlanFile(source, sequence, roots, forest), []
