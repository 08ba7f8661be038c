"""The task forest a run builds and the run file that records it, every exchange included.

A run file is JSON (`Run.save` / `Run.load`). Its `tree` holds the roots in the shape `tnetc
verify` reads (`task`, `parameters`, `children`, with further keys); `exchanges` every answered
call: the messages sent, the raw reply with its timing and token usage, parse warnings and
validation findings, in the form `replay:RUN.json` answers from; `failures` the calls that got no
reply. Every finding is a `Remark` (code, message, span, help). No API key is ever part of it:
only the LLM's spec is recorded. While `tnetc plan` runs, the file is written once and its changes
appended to a journal beside it (`runtime.runfile`); `Run.load` applies the journal a killed run left.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, Field, ValidationError
from pydantic_core import PydanticSerializationError

from thinknet_dsl.base import journal, jsonfile
from thinknet_dsl.base.fileio import MAX_JSON_DEPTH
from thinknet_dsl.base.output import cannot_write, write_file
from thinknet_dsl.llm.base import Reply
from thinknet_dsl.model import ir
from thinknet_dsl.runtime.remarks import Remark
from thinknet_dsl.verify.plan import Node

Status = Literal["pending", "expanded", "failed", "leaf"]
RUN_VERSION = 1
#: The deepest tree level a run may expand (`--max-depth`): its run file stays within `jsonfile.RUN_DEPTH`.
MAX_TREE_DEPTH = 64


class RunFileError(ValueError):
    """A run file that cannot be read, or that belongs to another knowledge base or problem."""


@contextmanager
def writing(path: str | Path) -> Iterator[None]:
    """What prevents writing the run to `path` (the write fails, the run nests too deeply for JSON),
    raised inside, becomes a `RunFileError` naming `path`."""
    try:
        yield
    except OSError as error:
        raise RunFileError(cannot_write(path, error)) from None
    except PydanticSerializationError as error:
        raise RunFileError(f"cannot write `{path}`: the run cannot be written as JSON: {error}") from None


def child_path(path: str, index: int, child: TaskNode) -> str:
    """The tree path of the `index`-th (1-based) child of the node at `path`: `LOAD/4:PlanAssembly`."""
    return f"{path}/{index}:{child.task}"


class TaskNode(Node):
    """One node of the run's tree (a verify `Node`, so the verifier reads the tree as it is): a task
    word with its bound parameters, its children once expanded, and what the run did with it."""

    children: list[TaskNode] = Field(default_factory=list)
    status: Status = "pending"
    exchanges: list[int] = Field(default_factory=list)
    """The ids of the exchanges that tried to expand it (the last one produced its children)."""
    findings: list[Remark] = Field(default_factory=list)
    """Why it failed, or what its accepted reply left to note (aliases resolved, defaults used)."""
    format_ok: bool | None = None
    parameters_ok: bool | None = None
    feedback: list[Remark] = Field(default_factory=list)
    """What the plan's verification found in the node's last subtree (`--repair-plan`): quoted in its prompt."""


class Exchange(BaseModel):
    """One answered LLM call: what was sent, what came back and what checking it found.

    `key` is the request's content hash (`request_key`), by which `replay:` finds the reply."""

    id: int
    node: str
    attempt: int
    key: str
    messages: list[dict[str, str]]
    reply: Reply  # the LLM layer's own record, stored as `Reply.to_dict()` writes it (replay reads it back)
    warnings: list[str] = Field(default_factory=list)
    findings: list[Remark] = Field(default_factory=list)
    notes: list[Remark] = Field(default_factory=list)
    accepted: bool = False
    steps: int = 0
    """The subtasks the reply generated; `steps_ok` those whose parameters were all valid."""
    steps_ok: int = 0
    started_s: float = 0.0
    """When the call started, in seconds since the engine started."""


class Failure(BaseModel):
    """A call that got no reply (the server failed after the backend's retries)."""

    node: str
    attempt: int
    messages: list[dict[str, str]]
    error: str
    started_s: float = 0.0


class Repair(BaseModel):
    """One node reopened by `--repair-plan`: the round, the node's path and the findings charged to it."""

    round: int
    node: str
    findings: list[Remark]


class Run(BaseModel):
    """A planning run: the forest, every exchange, and why it stopped early (if it did)."""

    version: int = RUN_VERSION
    kb_hash: str
    problem: str
    llm: str
    tree: list[TaskNode] = Field(default_factory=list)
    exchanges: list[Exchange] = Field(default_factory=list)
    failures: list[Failure] = Field(default_factory=list)
    stopped: list[str] = Field(default_factory=list)
    repairs: list[Repair] = Field(default_factory=list)
    """Bounds hit (depth, calls, tokens), each with a message."""
    allocation: list[dict[str, Any]] = Field(default_factory=list)
    """The executable steps with the robot each is bound to (`{"step", "action", "parameters", "robot"}`)."""

    def walk(self) -> Iterator[tuple[TaskNode, str, int]]:
        """Every node in pre-order with its path (`LOAD/4:PlanAssembly`) and its depth (roots: 0)."""
        stack = [
            (root, root.task if len(self.tree) == 1 else f"{i}:{root.task}", 0) for i, root in enumerate(self.tree, 1)
        ]
        stack.reverse()
        while stack:
            node, path, depth = stack.pop()
            yield node, path, depth
            kids = [(c, child_path(path, i, c), depth + 1) for i, c in enumerate(node.children, 1)]
            stack.extend(reversed(kids))

    def leaves(self) -> list[dict[str, Any]]:
        """The executable sequence so far: the leaves in order, in the paper's output format."""
        return [{"action": n.task, "parameters": dict(n.parameters)} for n, _, _ in self.walk() if n.status == "leaf"]

    def reopen(self) -> int:
        """Make failed nodes pending again (to resume with other bounds or another model); how many."""
        failed = [node for node, _, _ in self.walk() if node.status == "failed"]
        for node in failed:
            node.status, node.findings = "pending", []
        self.stopped = []
        return len(failed)

    @property
    def complete(self) -> bool:
        """Every node is expanded or an action."""
        return bool(self.tree) and all(n.status in ("expanded", "leaf") for n, _, _ in self.walk())

    @property
    def tokens(self) -> int:
        return sum(e.reply.usage.prompt_tokens + e.reply.usage.completion_tokens for e in self.exchanges)

    def text(self) -> str:
        """The run file's text."""
        return self.model_dump_json(indent=1) + "\n"

    def save(self, path: str | Path) -> bytes:
        """Write the run file whole (`output.write_file`: a unique temporary file, then a rename) and
        return the bytes written; what prevents it is a `RunFileError` (see `writing`)."""
        with writing(path):
            data = self.text().encode("utf-8")
            write_file(path, data)
        return data

    @classmethod
    def load(cls, path: str | Path) -> Run:
        """Read a run file, with the journal a killed run left beside it applied (`journal.read`); a
        missing, malformed, too deeply nested or foreign file is a `RunFileError` naming it."""
        try:
            data = journal.read(path, max_depth=jsonfile.RUN_DEPTH)
        except jsonfile.JSONFileError as error:
            raise RunFileError(error.message(path, "run file")) from None
        try:
            run = cls.model_validate(data)
        except ValidationError as error:
            first = error.errors()[0]
            where = ".".join(str(p) for p in first["loc"])
            raise RunFileError(f"{path}: not a run file: at `{where}`: {first['msg']}") from None
        for node, where, _ in run.walk():  # as a plan file's are (`verify.plan`), so the run verifies
            deep = [key for key, value in node.parameters.items() if jsonfile.nesting(value) > MAX_JSON_DEPTH]
            if deep:
                raise RunFileError(
                    f"{path}: node `{where}`: the value of `{deep[0]}` nests deeper than {MAX_JSON_DEPTH} levels"
                )
        return run


def kb_hash(kb: ir.KnowledgeBase) -> str:
    """The sha256 of the knowledge base's IR: a run resumes only against the same knowledge base."""
    return hashlib.sha256(kb.model_dump_json().encode("utf-8")).hexdigest()
