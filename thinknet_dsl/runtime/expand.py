"""The engine: each task of the problem's initial network (its `task` lines, in order, else the
first manager task) is a root of the run's forest, and every task node is expanded by the LLM, level
by level, each reply checked and repaired as it comes in. A root is expanded by whoever owns its
word, as any node is: the Manager for a manager task (it turns the task into the first sequence),
else the planner of the word's group; with several roots the Manager expands each of its own.

Sibling nodes are independent and expanded concurrently, and a node's children are asked for as
soon as its own reply is accepted, without waiting for the rest of its level: wall time grows
with the tree's depth (its longest chain of calls), not its size. Bounds on depth, calls and
tokens stop a runaway run with a message in `Run.stopped`; the nodes they leave are failed with
the same message. An invalid reply gets a repair prompt quoting its findings (the bad reply stays
in the conversation as the assistant's turn; `feedback.repair_prompt`), up to `Limits.retries`
times; then the node fails with its findings, codes and spans kept (`Remark`). Everything about
the problem comes from one `ProblemContext`, built once per run.
Nodes already expanded are never asked again, so `expand` resumes a loaded run where it stopped.
"""

from __future__ import annotations

import asyncio
import time
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

from thinknet_dsl.backends.grammars import ReplyGrammars
from thinknet_dsl.llm.base import LLM, LLMError, Message, Reply, Request, request_key
from thinknet_dsl.llm.parse import ReplyParseError, parse_reply
from thinknet_dsl.model.lookup import call_values, initial_tasks
from thinknet_dsl.runtime.feedback import feedback_prompt, repair_prompt
from thinknet_dsl.runtime.remarks import Remark
from thinknet_dsl.runtime.tree import Exchange, Failure, Run, RunFileError, TaskNode, child_path, kb_hash
from thinknet_dsl.runtime.validate import ReplyValidator, Validation
from thinknet_dsl.verify.problem import ProblemContext


@dataclass(frozen=True)
class Limits:
    """Bounds of one run: the deepest level expanded, calls and tokens in all, repairs per node."""

    max_depth: int = 16
    max_calls: int = 1000
    max_tokens: int | None = None
    retries: int = 2


@dataclass(frozen=True)
class Status:
    """A snapshot of a run in progress, for displays: nodes by state, calls, tokens, time."""

    expanded: int
    leaves: int
    pending: int
    failed: int
    in_flight: int
    calls: int
    tokens: int
    elapsed_s: float


Progress = Callable[[Run, Status], None]


def start_run(context: ProblemContext, llm: str) -> Run:
    """A new run for the problem: one root per task of its initial network (its `task` lines in
    order, else the first manager task), each pending."""
    kb, problem = context.kb, context.problem
    network = initial_tasks(kb, problem)
    if not network:
        raise RunFileError(f"problem `{problem.name}` has no `task` line and the knowledge base no manager task")
    roots = [TaskNode(task=call.name, parameters=call_values(kb, call)) for call in network]
    return Run(kb_hash=kb_hash(kb), problem=problem.name, llm=llm, tree=roots)


def _messages(request: Request) -> list[dict[str, str]]:
    return [{"role": m.role, "content": m.content} for m in request.messages]


class _Engine:
    def __init__(
        self,
        context: ProblemContext,
        run: Run,
        llm: LLM,
        limits: Limits,
        templates: Path | None,
        progress: Progress | None,
        planners: Mapping[str, LLM],
    ) -> None:
        self.kb, self.run, self.llm, self.limits, self.progress = context.kb, run, llm, limits, progress
        self.planners, self.templates = planners, templates
        self.prompts = context.prompts(templates)
        self.schemas = context.schemas
        self.grammars = ReplyGrammars(context.schemas)
        self.validator = ReplyValidator(context)
        self.calls = len(run.exchanges)
        self.in_flight = 0
        self.began = time.perf_counter()
        # Kept as running totals, so that a report costs the same after the 1,000th call as after the 1st.
        self.tokens = run.tokens
        self.states = Counter(node.status for node, _, _ in run.walk())

    def budget(self) -> str | None:
        """Why no further call may be made, or None."""
        if self.calls >= self.limits.max_calls:
            return f"the run reached its bound of {self.limits.max_calls} LLM calls (raise the call limit)"
        if self.limits.max_tokens is not None and self.tokens >= self.limits.max_tokens:
            return f"the run used {self.tokens} tokens, its bound is {self.limits.max_tokens} (raise the token limit)"
        return None

    def stop(self, node: TaskNode, path: str, reason: str) -> None:
        """Fail `node` because a bound was hit; the run records each bound's `reason` once."""
        self.settle(node, "failed")
        node.findings = [Remark(message=f"node `{path}` was not expanded: {reason}")]
        if reason not in self.run.stopped:
            self.run.stopped.append(reason)

    def record(self, path: str, attempt: int, request: Request, reply: Reply, started: float, **fields) -> Exchange:
        exchange = Exchange(
            id=len(self.run.exchanges),
            node=path,
            attempt=attempt,
            key=request_key(request),
            messages=_messages(request),
            reply=reply,
            started_s=self.since(started),
            **fields,
        )
        self.run.exchanges.append(exchange)
        self.tokens += reply.usage.prompt_tokens + reply.usage.completion_tokens
        return exchange

    def settle(self, node: TaskNode, status: str) -> None:
        """Give `node` its new `status`, keeping the count of nodes by status."""
        self.states[node.status] -= 1
        self.states[status] += 1
        node.status = status

    def since(self, moment: float) -> float:
        return round(moment - self.began, 6)

    def report(self) -> None:
        if self.progress is None:
            return
        states = self.states
        self.progress(
            self.run,
            Status(
                expanded=states["expanded"],
                leaves=states["leaf"],
                pending=states["pending"],
                failed=states["failed"],
                in_flight=self.in_flight,
                calls=self.calls,
                tokens=self.tokens,
                elapsed_s=self.since(time.perf_counter()),
            ),
        )

    def check(self, node: TaskNode, reply: Reply) -> tuple[Validation, list[str]]:
        if reply.meta.get("finish_reason") == "length":  # whatever JSON repair closes, steps may be missing
            message = (
                f"the reply was cut off at the token cap after {reply.usage.completion_tokens} tokens, so it is "
                "incomplete: write the steps with short texts, each said once"
            )
            return Validation(findings=[Remark(message=message)], format_ok=False, parameters_ok=False), []
        try:
            value, warnings = parse_reply(reply.text)
        except ReplyParseError as error:
            return Validation(findings=[Remark(message=str(error))], format_ok=False, parameters_ok=False), []
        return self.validator.validate(node.task, node.parameters, value), warnings

    async def expand_node(self, node: TaskNode, path: str) -> None:
        schema = self.schemas.schema(node.task, node.parameters)
        grammar = self.grammars.gbnf(node.task, node.parameters)
        prompt = self.prompts.prompt(node.task, node.parameters)
        if node.feedback:
            prompt += "\n\n" + feedback_prompt(node.feedback, self.templates)
        messages = [Message("user", prompt)]
        for attempt in range(1, self.limits.retries + 2):
            if (reason := self.budget()) is not None:
                self.stop(node, path, reason)
                return
            self.calls += 1
            started = time.perf_counter()
            request = Request(
                tuple(messages), schema=schema, schema_name=f"expand_{node.task}", grammar=grammar, node=path
            )
            self.in_flight += 1
            try:
                reply = await self.planners.get(node.task, self.llm).complete(request)
            except LLMError as error:
                self.in_flight -= 1
                failure = Failure(
                    node=path,
                    attempt=attempt,
                    messages=_messages(request),
                    error=str(error),
                    started_s=self.since(started),
                )
                self.run.failures.append(failure)
                self.settle(node, "failed")
                node.findings = [Remark(message=f"node `{path}`: the LLM call failed: {error}")]
                self.report()
                return
            self.in_flight -= 1
            validation, warnings = self.check(node, reply)
            exchange = self.record(
                path,
                attempt,
                request,
                reply,
                started,
                warnings=warnings,
                findings=validation.findings,
                notes=validation.notes,
                accepted=validation.ok,
                steps=validation.steps,
                steps_ok=validation.steps_ok,
            )
            node.exchanges.append(exchange.id)
            if attempt == 1:
                node.format_ok, node.parameters_ok = validation.format_ok, validation.parameters_ok
            if validation.ok:
                node.children = [
                    TaskNode(
                        task=c.task, parameters=c.parameters, status="pending" if c.task in self.kb.tasks else "leaf"
                    )
                    for c in validation.children
                ]
                self.states.update(child.status for child in node.children)
                self.settle(node, "expanded")
                node.findings = validation.notes
            elif attempt > self.limits.retries:
                self.settle(node, "failed")
                node.findings = [f.under(f"node `{path}` (after {attempt} attempts): ") for f in validation.findings]
            self.report()  # once the node reflects the exchange, so that a save of the run holds both
            if node.status != "pending":
                return
            messages = [
                *messages[:1],
                Message("assistant", reply.text),
                Message("user", repair_prompt(validation.findings, self.templates)),
            ]

    async def grow(self, node: TaskNode, path: str, depth: int) -> None:
        """Expand `node` if it is pending, then its pending children, concurrently."""
        if node.status == "pending":
            if depth >= self.limits.max_depth:
                reason = f"the tree reached its depth bound of {self.limits.max_depth} (runaway recursion? raise it)"
                self.stop(node, path, reason)
                return
            await self.expand_node(node, path)
        await asyncio.gather(
            *(self.grow(child, child_path(path, i, child), depth + 1) for i, child in enumerate(node.children, 1))
        )

    async def expand(self) -> Run:
        await asyncio.gather(*(self.grow(node, path, depth) for node, path, depth in self.run.walk() if depth == 0))
        return self.run


async def expand(
    context: ProblemContext,
    run: Run,
    llm: LLM,
    *,
    limits: Limits | None = None,
    templates: Path | None = None,
    progress: Progress | None = None,
    planners: Mapping[str, LLM] | None = None,
) -> Run:
    """Expand every pending node of `run` (a new or a loaded one) in place, and return it.

    `progress` is called with the run and a `Status` after each exchange, once the node reflects it
    (to save the file, show progress).
    `planners` maps task words to the LLM of the planner that owns them (default: `llm`); `templates`
    is the folder whose templates override the shipped prompt, repair and feedback templates.
    Raises `RunFileError` if `run` was made with another knowledge base or for another problem."""
    if run.kb_hash != kb_hash(context.kb):
        raise RunFileError("the run was made with another knowledge base (its hash differs): start a new run")
    if run.problem != context.problem.name:
        raise RunFileError(f"the run is for problem `{run.problem}`, not `{context.problem.name}`")
    return await _Engine(context, run, llm, limits or Limits(), templates, progress, planners or {}).expand()
