"""The fault-injecting model (`noisy:SPEC?rate=R&seed=S&faults=...`): wraps any backend and perturbs
its replies with the failure types the Think_Net paper observed, so that evaluation can measure what
validation and repair recover.

At the given rate a reply gets one fault, drawn from the enabled ones that apply to it:

- `count`: a step that names an object of a counted declaration (`bracket_2`), or a subtask the
  reply repeats, is dropped or duplicated (a wrong part count);
- `alias`: an object is named by one of its aliases or another spelling (`bracket_2` -> "Bracket 2");
- `arity`: a parameter of a step is dropped, or an unknown one is added;
- `extra`: a possible subtask of the node's task is inserted; `missing`: a step is dropped;
- `json`: the JSON is broken: cut off, a trailing comma, prose around it, or single quotes;
- `recursion`: a recursive task refuses to recurse: its recursive steps are left out (an action-only
  reply), or the reply returns the task itself.

The draw depends only on the seed and the request's content hash (`request_key`), so a run, its
cache and its replay are reproducible. Each reply's `meta["injected"]` lists what was injected
(empty when nothing was), e.g. `["alias: bracket_2 -> 'Bracket 2'"]`.
"""

from __future__ import annotations

import copy
import json
import random
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

from thinknet_dsl.base.suggest import did_you_mean
from thinknet_dsl.llm.base import LLM, Reply, Request, request_key
from thinknet_dsl.llm.parse import ReplyParseError, parse_reply
from thinknet_dsl.llm.spec import LLMSpec
from thinknet_dsl.model import ir
from thinknet_dsl.verify.plan import show_call
from thinknet_dsl.verify.problem import ProblemContext

FAULTS = ("count", "alias", "arity", "extra", "missing", "json", "recursion")
DEFAULT_RATE = 0.3
_UNKNOWN_PARAMETERS = ("quantity", "position_hint", "tool")


@dataclass(frozen=True)
class Settings:
    """What a `noisy:` spec asks for: the share of replies perturbed, the seed, the faults."""

    rate: float = DEFAULT_RATE
    seed: int = 0
    faults: tuple[str, ...] = FAULTS


def _number(spec: LLMSpec, key: str, text: str, kind: Callable[[str], Any]) -> Any:
    try:
        return kind(text)
    except ValueError:
        raise spec.error(f"`noisy:` option `{key}` must be a number, not `{text}`", key) from None


def settings(spec: LLMSpec) -> Settings:
    """The settings of a parsed `noisy:INNER[?rate=R&seed=S&faults=F,...]` (the parser has checked the
    option names); a bad value is an `LLMSpecError` located at its option."""
    found = Settings()
    for key, value in spec.query:
        if key == "rate":
            rate = _number(spec, key, value, float)
            if not 0 <= rate <= 1:
                raise spec.error(f"`noisy:` rate must lie between 0 and 1, not {value}", key)
            found = replace(found, rate=rate)
        elif key == "seed":
            found = replace(found, seed=_number(spec, key, value, int))
        else:
            names = tuple(name.strip() for name in value.split(",") if name.strip())
            for name in names:
                if name not in FAULTS:
                    hint = did_you_mean(name, FAULTS) or f"the faults are {', '.join(FAULTS)}"
                    raise spec.error(f"`noisy:` has no fault `{name}`; {hint}", key)
            if not names:
                raise spec.error(f"`noisy:` faults= names no fault (the faults are {', '.join(FAULTS)})", key)
            found = replace(found, faults=names)
    return found


def recursive_tasks(kb: ir.KnowledgeBase) -> frozenset[str]:
    """The tasks that can reach themselves through their subtasks."""
    found = set()
    for start in kb.tasks:
        stack, seen = [s.name for s in kb.tasks[start].subtasks], set()
        while stack:
            name = stack.pop()
            if name == start:
                found.add(start)
                break
            if name in seen or name not in kb.tasks:
                continue
            seen.add(name)
            stack.extend(s.name for s in kb.tasks[name].subtasks)
    return frozenset(found)


Steps = list[dict[str, Any]]


class _Faults:
    """The fault makers: each takes the reply's steps (a copy it may change) and returns a description
    of what it did, or None when it does not apply to this reply."""

    def __init__(
        self, kb: ir.KnowledgeBase, problem: ir.Problem, rng: random.Random, task: str, recursive: frozenset[str]
    ) -> None:
        self.kb, self.problem, self.rng, self.task, self.recursive = kb, problem, rng, task, recursive
        self.instances = problem.instances()

    def _show(self, index: int, step: dict[str, Any]) -> str:
        return f"step {index + 1} `{show_call(step['action'], step['parameters'])}`"

    def count(self, steps: Steps) -> str | None:
        names = [s["action"] for s in steps]
        counted = [
            i
            for i, step in enumerate(steps)
            if names.count(step["action"]) > 1
            or any(
                isinstance(v, str) and v in self.instances and self.instances[v].count
                for v in step["parameters"].values()
            )
        ]
        if not counted:
            return None
        index = self.rng.choice(counted)
        shown = self._show(index, steps[index])
        if self.rng.random() < 0.5 and len(steps) > 1:
            del steps[index]
            return f"count: dropped {shown}"
        steps.insert(index, copy.deepcopy(steps[index]))
        return f"count: duplicated {shown}"

    def _spellings(self, name: str) -> list[str]:
        decl = self.instances[name]
        words = name.replace("_", " ")
        others = [words.title(), words.upper()]
        if decl.count is None:
            others += list(decl.aliases)
        else:
            number = name.rsplit("_", 1)[1]
            others += [f"{alias} {number}" for alias in decl.aliases] + [f"{decl.name}[{number}]"]
        return [o for o in dict.fromkeys(others) if o != name]

    def alias(self, steps: Steps) -> str | None:
        places = [
            (i, key)
            for i, step in enumerate(steps)
            for key, value in step["parameters"].items()
            if isinstance(value, str) and value in self.instances
        ]
        if not places:
            return None
        index, key = self.rng.choice(places)
        name = steps[index]["parameters"][key]
        other = self.rng.choice(self._spellings(name))
        steps[index]["parameters"][key] = other
        return f"alias: {name} -> {other!r}"

    def arity(self, steps: Steps) -> str | None:
        if not steps:
            return None
        index = self.rng.randrange(len(steps))
        step = steps[index]
        shown = self._show(index, step)
        word = self.kb.task_word(step["action"])
        required = [p.name for p in (word.params if word else ()) if p.default is None and p.name in step["parameters"]]
        if required and self.rng.random() < 0.5:
            key = self.rng.choice(required)
            del step["parameters"][key]
            return f"arity: dropped `{key}` of {shown}"
        key = next((k for k in _UNKNOWN_PARAMETERS if k not in step["parameters"]), "extra_parameter")
        step["parameters"][key] = "as the guide says"
        return f"arity: added the unknown parameter `{key}` to {shown}"

    def extra(self, steps: Steps) -> str | None:
        possible = [s.name for s in self.kb.tasks[self.task].subtasks] if self.task in self.kb.tasks else []
        if not possible:
            return None
        action = self.rng.choice(possible)
        like = [s for s in steps if s["action"] == action]
        step = copy.deepcopy(self.rng.choice(like)) if like else {"action": action, "parameters": {}}
        index = self.rng.randint(0, len(steps))
        steps.insert(index, step)
        return f"extra: inserted {self._show(index, step)}"

    def missing(self, steps: Steps) -> str | None:
        if not steps:
            return None
        index = self.rng.randrange(len(steps))
        shown = self._show(index, steps[index])
        del steps[index]
        return f"missing: dropped {shown}"

    def recursion(self, steps: Steps) -> str | None:
        if self.task not in self.recursive:
            return None
        own = [s for s in steps if s["action"] == self.task]
        kept = [s for s in steps if s["action"] != self.task and s["action"] in self.kb.actions]
        if kept and len(kept) < len(steps) and self.rng.random() < 0.5:
            steps[:] = kept
            return f"recursion: kept only the actions of the reply, {len(kept)} step(s)"
        parameters = dict(own[0]["parameters"]) if own else {}
        steps[:] = [{"action": self.task, "parameters": parameters}]
        return f"recursion: replied with the task `{self.task}` itself"


def _broken_json(value: Any, rng: random.Random) -> tuple[str, str]:
    """`value` as JSON text broken in one of four ways, and which."""
    text = json.dumps(value, ensure_ascii=False)
    way = rng.choice(("truncated", "trailing comma", "prose around it", "single quotes"))
    if way == "truncated":
        text = text[: rng.randint(len(text) // 2, len(text) - 2)]
    elif way == "trailing comma":
        text = text[:-1] + ",}"
    elif way == "prose around it":
        text = f"Here is the plan for this task:\n{text}\nI hope this helps; tell me if a step is unclear."
    else:
        text = json.dumps(value, ensure_ascii=True).replace("'", "\\u0027").replace('"', "'")
    return text, f"json: {way}"


def perturb(
    text: str,
    kb: ir.KnowledgeBase,
    problem: ir.Problem,
    task: str,
    rng: random.Random,
    faults: tuple[str, ...],
    recursive: frozenset[str],
) -> tuple[str, list[str]]:
    """`text`, a reply expanding a node of `task`, with one fault of `faults` that applies (tried in a
    random order), and its description; the text unchanged and no description if none applies.
    `recursive` holds the tasks that can reach themselves (`recursive_tasks`)."""
    try:
        value, _ = parse_reply(text)
    except ReplyParseError:
        return text, []
    sequence = value.get("subtask_sequence") if isinstance(value, dict) else None
    if not isinstance(sequence, list) or not all(
        isinstance(s, dict) and isinstance(s.get("parameters", {}), dict) for s in sequence
    ):
        return text, []
    makers = _Faults(kb, problem, rng, task, recursive)
    for fault in rng.sample(faults, len(faults)):
        if fault == "json":
            broken, description = _broken_json(value, rng)
            return broken, [description]
        steps = [{**s, "parameters": dict(s.get("parameters", {}))} for s in sequence]
        description = getattr(makers, fault)(steps)
        if description is not None:
            return json.dumps({**value, "subtask_sequence": steps}, ensure_ascii=False), [description]
    return text, []


def _task_of(request: Request) -> str:
    """The task word the request expands: from its schema name (`expand_WORD`), else its node path."""
    if request.schema_name.startswith("expand_"):
        return request.schema_name.removeprefix("expand_")
    return request.node.rsplit("/", 1)[-1].rpartition(":")[2]


class Noisy:
    """Wraps `inner` and perturbs its replies (see the module docstring); `problem` names the objects."""

    def __init__(self, inner: LLM, kb: ir.KnowledgeBase, problem: ir.Problem, settings: Settings, name: str) -> None:
        self.inner, self.kb, self.problem, self.settings = inner, kb, problem, settings
        self.name = name
        self.recursive = recursive_tasks(kb)

    def __repr__(self) -> str:
        return f"Noisy({self.inner!r}, rate={self.settings.rate}, seed={self.settings.seed})"

    def for_sample(self, sample: int) -> Noisy:
        """The same wrapper around the same backend with the seed moved by `sample`: repeated samples of
        one problem then get different faults (with one seed, identical requests get identical faults)."""
        settings = replace(self.settings, seed=self.settings.seed + sample)
        return Noisy(self.inner, self.kb, self.problem, settings, self.name)

    async def complete(self, request: Request) -> Reply:
        reply = await self.inner.complete(request)
        rng = random.Random(f"{self.settings.seed}/{request_key(request)}")
        injected: list[str] = []
        text = reply.text
        if rng.random() < self.settings.rate:
            task, faults = _task_of(request), self.settings.faults
            text, injected = perturb(text, self.kb, self.problem, task, rng, faults, self.recursive)
        return replace(reply, text=text, meta={**reply.meta, "injected": injected})

    async def aclose(self) -> None:
        await self.inner.aclose()


def wrap(inner: LLM, *, spec: LLMSpec, context: ProblemContext) -> Noisy:
    """The `noisy:` scheme's factory: `inner` (the backend it wraps) perturbed for the problem of `context`."""
    return Noisy(inner, context.kb, context.problem, settings(spec), spec.text)
