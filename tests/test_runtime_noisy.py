"""The fault-injecting model `noisy:`: its spec, each fault, determinism, and a noisy offline run repaired."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest
from conftest import knowledge_base

from thinknet_dsl.compiler import compile_file
from thinknet_dsl.llm import LLMConfigError, Reply, Request, make_llm, parse_reply, parse_spec
from thinknet_dsl.model import ir
from thinknet_dsl.runtime import Run, create_llm, expand, start_run
from thinknet_dsl.runtime.noisy import FAULTS, Noisy, Settings, settings
from thinknet_dsl.verify.objects import Objects
from thinknet_dsl.verify.problem import ProblemContext

ROOT = Path(__file__).parent.parent
ASSEMBLY = ROOT / "examples" / "assembly.tnet"

STACK = """
domain stack "Stacking blocks."
type block
action Take(b: block "the block") {}
action Put(b: block "the block", on: block "where it goes") {}
task Move(b: block "the block", on: block "where it goes") {
  subtasks Take "take it", Put "put it down"
  sequence Take(b) Put(b, on)
}
task Unstack(rest: text "the stack still to clear", top: block "the block on top") {
  subtasks Take "take the top", Put "put it down", Unstack "clear the rest", Move "move one block"
  sequence Take(top) Put(top, _)
  sequence Take(top) Put(top, _) Unstack
  sequence Move
  until "one block is left"
}
manager Unstack
problem tower {
  objects { plate: block "the plate" aka "dish"; cube: block[3] "a cube" aka "block" }
  task Unstack(rest = "cube 3 on cube 2 on cube 1", top = cube[3])
}
"""

STEPS = [
    {"action": "Take", "parameters": {"b": "cube_3"}},
    {"action": "Put", "parameters": {"b": "cube_3", "on": "plate"}},
    {"action": "Unstack", "parameters": {"rest": "cube 2 on cube 1", "top": "cube_2"}},
]
REPLY = json.dumps({"subtask_sequence": STEPS})


class Fixed:
    """A backend that always answers `text`."""

    name = "fixed"

    def __init__(self, text: str) -> None:
        self.text = text

    async def complete(self, request: Request) -> Reply:
        return Reply(text=self.text, model="fixed", meta={"id": "r1"})

    async def aclose(self) -> None:
        return None


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> ir.KnowledgeBase:
    return knowledge_base(tmp_path_factory, "stack", STACK)


def ask(kb: ir.KnowledgeBase, settings: Settings, prompt: str = "expand", task: str = "Unstack") -> Reply:
    llm = Noisy(Fixed(REPLY), kb, kb.problems["tower"], settings, "noisy:fixed")
    request = Request(({"role": "user", "content": prompt},), schema_name=f"expand_{task}", node=task)
    return asyncio.run(llm.complete(request))


def faulted(kb: ir.KnowledgeBase, fault: str, seeds: range = range(12)) -> list[tuple[list[dict], str]]:
    """The steps and the description of the reply with `fault` injected, for each seed."""
    out = []
    for seed in seeds:
        reply = ask(kb, Settings(rate=1.0, seed=seed, faults=(fault,)))
        (description,) = reply.meta["injected"]
        assert description.startswith(f"{fault}: ") and reply.meta["id"] == "r1"
        out.append((json.loads(reply.text)["subtask_sequence"], description))
    return out


def test_the_spec_has_defaults_and_refuses_what_it_does_not_know() -> None:
    plain = parse_spec("noisy:offline")
    assert settings(plain) == Settings(0.3, 0, FAULTS) and plain.inner == parse_spec("offline")
    tuned = parse_spec("noisy:openai:gpt-4o?rate=0.5&seed=7&faults=alias,json")
    assert settings(tuned) == Settings(0.5, 7, ("alias", "json")) and tuned.inner == parse_spec("openai:gpt-4o")
    for spec, message in [
        ("noisy:offline?rate=2", "column 15: `noisy:` rate must lie between 0 and 1, not 2"),
        ("noisy:offline?rate=often", "column 15: `noisy:` option `rate` must be a number, not `often`"),
        ("noisy:offline?seed=1&faults=alais", "column 22: `noisy:` has no fault `alais`; did you mean `alias`?"),
        ("noisy:offline?faults=", "faults= names no fault"),
        ("noisy:offline?sead=1", "column 15: `noisy:` takes no option `sead`; did you mean `seed`?"),
        ("noisy:?rate=0.1", "column 7: no model to wrap after `noisy:`"),
    ]:
        with pytest.raises(LLMConfigError, match=message.replace("?", r"\?")):
            settings(parse_spec(spec))
    with pytest.raises(LLMConfigError, match="`noisy` needs the knowledge base and the problem, which the runtime"):
        make_llm("noisy:offline")


def test_count_drops_or_duplicates_a_step_on_a_counted_object(stack: ir.KnowledgeBase) -> None:
    kinds = set()
    for steps, description in faulted(stack, "count"):
        assert abs(len(steps) - len(STEPS)) == 1 and "cube_" in description
        kinds.add(description.split()[1])
    assert kinds == {"dropped", "duplicated"}


def test_alias_names_the_same_object_otherwise(stack: ir.KnowledgeBase) -> None:
    objects = Objects(stack, stack.problems["tower"])
    for steps, description in faulted(stack, "alias"):
        changed = [
            (old, new)
            for step, original in zip(steps, STEPS, strict=True)
            for (key, old), new in zip(original["parameters"].items(), step["parameters"].values(), strict=True)
            if old != new
        ]
        assert len(changed) == 1
        old, new = changed[0]
        assert objects.lookup(new).objects == (old,) and description == f"alias: {old} -> {new!r}"


def test_arity_drops_a_required_parameter_or_adds_an_unknown_one(stack: ir.KnowledgeBase) -> None:
    kinds = set()
    for steps, description in faulted(stack, "arity"):
        differ = [(s, o) for s, o in zip(steps, STEPS, strict=True) if s != o]
        assert len(differ) == 1
        step, original = differ[0]
        word = stack.task_word(step["action"])
        assert word is not None
        known = {p.name for p in word.params}
        dropped, added = set(original["parameters"]) - set(step["parameters"]), set(step["parameters"]) - known
        assert len(dropped) + len(added) == 1
        kind = "dropped" if dropped else "added"
        assert description.startswith(f"arity: {kind} ")
        kinds.add(kind)
    assert kinds == {"dropped", "added"}


def test_extra_and_missing_steps(stack: ir.KnowledgeBase) -> None:
    possible = {s.name for s in stack.tasks["Unstack"].subtasks}
    for steps, _ in faulted(stack, "extra"):
        assert len(steps) == len(STEPS) + 1 and {s["action"] for s in steps} <= possible
    for steps, _ in faulted(stack, "missing"):
        assert len(steps) == len(STEPS) - 1 and all(s in STEPS for s in steps)


def test_broken_json_fails_strict_parsing(stack: ir.KnowledgeBase) -> None:
    ways = set()
    for seed in range(12):
        reply = ask(stack, Settings(rate=1.0, seed=seed, faults=("json",)))
        with pytest.raises(json.JSONDecodeError):
            json.loads(reply.text)
        (description,) = reply.meta["injected"]
        ways.add(description)
        if description != "json: truncated":  # the tolerant parser recovers the rest
            assert parse_reply(reply.text)[0] == {"subtask_sequence": STEPS}
    assert ways == {"json: truncated", "json: trailing comma", "json: prose around it", "json: single quotes"}


def test_recursion_refused_only_by_recursive_tasks(stack: ir.KnowledgeBase) -> None:
    for steps, description in faulted(stack, "recursion"):
        if description.startswith("recursion: replied with the task"):
            assert steps == [{"action": "Unstack", "parameters": STEPS[2]["parameters"]}]
        else:
            assert steps == STEPS[:2]  # the actions alone: the recursive step is left out
    unchanged = ask(stack, Settings(rate=1.0, faults=("recursion",)), task="Move")
    assert unchanged.text == REPLY and unchanged.meta["injected"] == []


def test_the_rate_and_the_seed_decide_deterministically(stack: ir.KnowledgeBase) -> None:
    assert ask(stack, Settings(rate=0.0)).text == REPLY
    first = [ask(stack, Settings(rate=0.3, seed=1), prompt=f"node {i}") for i in range(200)]
    again = [ask(stack, Settings(rate=0.3, seed=1), prompt=f"node {i}") for i in range(200)]
    other = [ask(stack, Settings(rate=0.3, seed=2), prompt=f"node {i}") for i in range(200)]
    assert [r.text for r in first] == [r.text for r in again]
    assert [r.text for r in first] != [r.text for r in other]
    llm = Noisy(Fixed(REPLY), stack, stack.problems["tower"], Settings(rate=0.3, seed=1), "noisy:fixed")
    assert llm.for_sample(1).settings.seed == 2 and llm.for_sample(1).inner is llm.inner
    share = sum(bool(r.meta["injected"]) for r in first) / len(first)
    assert 0.2 < share < 0.4
    assert all((r.text != REPLY) == bool(r.meta["injected"]) for r in first)


def lamp_run(kb: ir.KnowledgeBase, spec: str) -> Run:
    async def go() -> Run:
        context = ProblemContext.named(kb, "desk_lamp")
        llm = create_llm(spec, context=context)
        return await expand(context, start_run(context, spec), llm)

    return asyncio.run(go())


@pytest.mark.extra("planners")
def test_a_noisy_offline_run_is_repaired_and_reproducible(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # Fast Downward writes its scratch files into the working directory
    kb = compile_file(ASSEMBLY).kb
    # the draws follow the requests (prompt, schema, grammar), so which seed repairs changes with them:
    # over a few seeds, only injected replies are refused, and some run is repaired to completion
    repaired_spec = None
    for seed in range(1, 11):
        spec = f"noisy:offline?rate=0.5&seed={seed}"
        run = lamp_run(kb, spec)
        refused = [e for e in run.exchanges if not e.accepted]
        assert all(e.reply.meta["injected"] for e in refused), spec  # offline is right: only faults are refused
        repaired = {e.node for e in refused} & {e.node for e in run.exchanges if e.accepted and e.attempt > 1}
        if repaired and run.complete and repaired_spec is None:
            repaired_spec, repaired_run = spec, run  # validation refused the faults, the repair prompts recovered
    assert repaired_spec is not None
    assert lamp_run(kb, repaired_spec).model_dump(exclude={"exchanges": {"__all__": {"started_s"}}}) == (
        repaired_run.model_dump(exclude={"exchanges": {"__all__": {"started_s"}}})
    )
