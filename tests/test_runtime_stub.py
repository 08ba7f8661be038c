"""The runtime against a real OpenAI-compatible server on loopback: repairs, failures, concurrency, the run file."""

from __future__ import annotations

import asyncio
import json
import time
from pathlib import Path

import pytest
from conftest import knowledge_base
from openai_stub import OpenAIStub, fault, reply

from thinknet_dsl.llm import OpenAIChat
from thinknet_dsl.model import ir
from thinknet_dsl.runtime import Limits, Remark, Run, RunFileError, create_llm, expand, start_run
from thinknet_dsl.verify.problem import ProblemContext

KEY = "sk-runtime-test-SECRET-42"

SHOP = """
domain shop "A workbench."
type part
action Pick(p: part "the part to pick") {}
action Place(p: part "the part", onto: part "where it goes", turns: int = 3 "turns to fasten it") {}
action Look {}
task Mount(p: part "the part to mount", onto: part "where it goes") {
  subtasks Pick "take the part", Place "put it in place"
  sequence Pick(p) Place(p, onto)
}
task Check(p: part "the part to check") {
  subtasks Look "look at it"
  sequence Look
}
task Either(a: part "one part", b: part "another part") {
  subtasks Pick "take one of them"
  sequence Pick(a)
  sequence Pick(b)
}
task Build(guide: text "what to build") {
  subtasks Mount "mount one part", Check "check one part", Build "build one piece"
  sequence Mount{1,4}
  sequence Check{1,6}
  sequence Build{1,2}
}
problem bench {
  objects { shade: part aka "lamp shade"; base: part; arm: part; bulb: part; }
  task Build(guide = "put the shade on the base")
}
"""


def seq(*steps: tuple[str, dict]) -> str:
    return json.dumps({"subtask_sequence": [{"action": a, "parameters": p} for a, p in steps]})


MOUNT_ALIAS = seq(("Mount", {"p": "lamp shade", "onto": "base"}))
MOUNT_CHILDREN = seq(("Pick", {"p": "shade"}), ("Place", {"p": "shade", "onto": "base", "turns": None}))


@pytest.fixture(scope="module")
def shop(tmp_path_factory: pytest.TempPathFactory) -> ir.KnowledgeBase:
    return knowledge_base(tmp_path_factory, "shop", SHOP)


def run_with(kb: ir.KnowledgeBase, stub: OpenAIStub, limits: Limits | None = None, run: Run | None = None) -> Run:
    async def go() -> Run:
        context = ProblemContext.named(kb, "bench")
        llm = create_llm("openai:stub-model", context=context, base_url=stub.base_url, api_key=KEY, retries=0)
        try:
            return await expand(context, run or start_run(context, llm.name), llm, limits=limits or Limits())
        finally:
            await llm.aclose()

    return asyncio.run(go())


def test_an_unknown_task_word_is_repaired_on_retry(shop: ir.KnowledgeBase) -> None:
    bad = seq(("Mountt", {"p": "shade", "onto": "base"}))
    with OpenAIStub([reply(bad), reply(MOUNT_ALIAS), reply(MOUNT_CHILDREN)]) as stub:
        run = run_with(shop, stub)
    assert run.complete and not run.stopped
    first, second = run.exchanges[0], run.exchanges[1]
    assert not first.accepted and any("`Mountt` is not a possible subtask of `Build`" in str(f) for f in first.findings)
    assert "Mount" in str(first.findings[0])  # the suggestion
    # The repair conversation: the prompt, the bad reply as the assistant's turn, the findings quoted.
    assert [m["role"] for m in second.messages] == ["user", "assistant", "user"]
    assert second.messages[1]["content"] == bad
    assert str(first.findings[0]) in second.messages[2]["content"]
    assert second.accepted
    build = run.tree[0]
    assert build.status == "expanded" and build.exchanges == [0, 1]
    assert build.format_ok is False  # the paper's fact is about the first reply
    mount = build.children[0]
    assert mount.parameters == {"p": "shade", "onto": "base"}  # the alias resolved to its object
    assert any('"lamp shade" is taken as object `shade`' in str(note) for note in build.findings)
    assert run.leaves() == [
        {"action": "Pick", "parameters": {"p": "shade"}},
        {"action": "Place", "parameters": {"p": "shade", "onto": "base", "turns": 3}},  # null means the default
    ]
    # The stub saw the schema of the node's task word.
    assert stub.requests[0].body["response_format"]["type"] == "json_schema"


def test_a_reply_cut_off_at_the_token_cap_is_refused_though_json_repair_would_close_it(shop: ir.KnowledgeBase) -> None:
    two = seq(("Mount", {"p": "shade", "onto": "base"}), ("Mount", {"p": "arm", "onto": "base"}))
    cut = two[: two.index('{"action": "Mount"', 25)]  # one whole step, then the cap: closed, it would be valid
    script = [reply(cut, finish_reason="length"), reply(two), reply(MOUNT_CHILDREN), reply(MOUNT_CHILDREN)]
    with OpenAIStub(script) as stub:
        run = run_with(shop, stub)
    first, second = run.exchanges[0], run.exchanges[1]
    assert not first.accepted and "cut off at the token cap" in str(first.findings[0])
    assert str(first.findings[0]) in second.messages[2]["content"]  # the repair prompt says why
    assert second.accepted and [c.parameters["p"] for c in run.tree[0].children] == ["shade", "arm"]


def test_an_ungrounded_object_fails_after_the_retries_with_located_findings(shop: ir.KnowledgeBase) -> None:
    bad = seq(("Mount", {"p": "lampshade_2", "onto": "base"}))
    with OpenAIStub(default=reply(bad)) as stub:
        run = run_with(shop, stub, Limits(retries=2))
    assert len(stub.requests) == 3 and len(run.exchanges) == 3
    build = run.tree[0]
    assert build.status == "failed" and not run.complete
    assert build.format_ok is True and build.parameters_ok is False
    assert build.findings and all(
        str(f).startswith("node `Build` (after 3 attempts): step 1 `Mount`:") for f in build.findings
    )
    assert any("`lampshade_2`, which is no object of problem `bench`" in str(f) for f in build.findings)
    assert all(not e.accepted for e in run.exchanges)


def test_a_binding_that_disagrees_with_the_parent_is_refused(shop: ir.KnowledgeBase) -> None:
    wrong = seq(("Pick", {"p": "base"}), ("Place", {"p": "shade", "onto": "base"}))
    with OpenAIStub([reply(MOUNT_ALIAS), reply(wrong)], default=reply(MOUNT_CHILDREN)) as stub:
        run = run_with(shop, stub)
    assert run.complete
    finding = [str(f) for f in run.exchanges[1].findings]
    assert finding == [
        "step 1 `Pick`: `p` is `base`, but the pattern of `Mount` binds it to the parent's `p`: use `shade`"
    ]


def test_fenced_json_is_accepted_with_a_warning(shop: ir.KnowledgeBase) -> None:
    with OpenAIStub([reply(f"Here it is:\n```json\n{MOUNT_ALIAS}\n```"), reply(MOUNT_CHILDREN)]) as stub:
        run = run_with(shop, stub)
    assert run.complete
    assert run.exchanges[0].accepted
    assert "removed a ```json fence" in run.exchanges[0].warnings


def test_a_level_of_nodes_is_expanded_concurrently(shop: ir.KnowledgeBase) -> None:
    delay, width = 0.4, 5
    checks = seq(*[("Check", {"p": p}) for p in ("shade", "base", "arm", "bulb", "shade")])
    look = reply(seq(("Look", {})), delay=delay)
    with OpenAIStub([reply(checks, delay=delay)], default=look) as stub:
        began = time.perf_counter()
        run = run_with(shop, stub)
        elapsed = time.perf_counter() - began
    assert run.complete and len(run.exchanges) == 1 + width
    assert stub.max_in_flight == width
    # Two levels: about two delays; one after the other it would take six.
    assert elapsed < 2 * delay + 0.5, elapsed
    starts = [e.started_s for e in run.exchanges[1:]]
    assert max(starts) - min(starts) < delay / 2


def test_endless_recursion_stops_at_the_depth_bound(shop: ir.KnowledgeBase) -> None:
    with OpenAIStub(default=reply(seq(("Build", {"guide": "again"})))) as stub:
        run = run_with(shop, stub, Limits(max_depth=3))
    assert len(stub.requests) == 3  # depths 0, 1 and 2
    assert run.stopped == ["the tree reached its depth bound of 3 (runaway recursion? raise it)"]
    deepest = [(n, path) for n, path, depth in run.walk() if depth == 3]
    assert [(n.status, path) for n, path in deepest] == [("failed", "Build/1:Build/1:Build/1:Build")]
    assert str(deepest[0][0].findings[0]).startswith("node `Build/1:Build/1:Build/1:Build` was not expanded: the tree")
    assert not run.complete


def test_the_call_bound_stops_the_run_and_a_resumed_run_repeats_no_call(shop: ir.KnowledgeBase, tmp_path: Path) -> None:
    with OpenAIStub([reply(MOUNT_ALIAS)]) as stub:
        run = run_with(shop, stub, Limits(max_calls=1))
    assert run.stopped == ["the run reached its bound of 1 LLM calls (raise the call limit)"]
    assert [str(f) for f in run.tree[0].children[0].findings] == [
        "node `Build/1:Mount` was not expanded: the run reached its bound of 1 LLM calls (raise the call limit)"
    ]
    assert run.reopen() == 1 and run.tree[0].children[0].status == "pending" and not run.stopped
    path = tmp_path / "run.json"
    run.save(path)
    with OpenAIStub([reply(MOUNT_CHILDREN)]) as stub:
        resumed = run_with(shop, stub, Limits(max_calls=5), Run.load(path))
    assert len(stub.requests) == 1  # only the Mount node was asked
    assert resumed.complete and len(resumed.exchanges) == 2


def test_the_run_file_round_trips_every_exchange_and_never_holds_the_key(
    shop: ir.KnowledgeBase, tmp_path: Path
) -> None:
    bad = seq(("Mountt", {"p": "shade", "onto": "base"}))
    with OpenAIStub([reply(bad), reply(MOUNT_ALIAS), reply(MOUNT_CHILDREN)]) as stub:
        run = run_with(shop, stub)
    assert stub.requests[0].headers["authorization"] == f"Bearer {KEY}"
    path = tmp_path / "run.json"
    run.save(path)
    text = path.read_text(encoding="utf-8")
    assert KEY not in text
    loaded = Run.load(path)
    assert loaded == run
    assert [e.reply.text for e in loaded.exchanges] == [bad, MOUNT_ALIAS, MOUNT_CHILDREN]
    assert loaded.llm == "openai:stub-model" and loaded.exchanges[0].reply.usage.prompt_tokens == 11
    assert loaded.exchanges[0].reply.model == "stub-model" and loaded.tokens == 3 * 18


def test_a_run_file_replays_to_the_same_tree_without_a_server(shop: ir.KnowledgeBase, tmp_path: Path) -> None:
    bad = seq(("Mountt", {"p": "shade", "onto": "base"}))
    with OpenAIStub([reply(bad), reply(MOUNT_ALIAS), reply(MOUNT_CHILDREN)]) as stub:
        recorded = run_with(shop, stub)
    path = tmp_path / "run.json"
    recorded.save(path)

    async def go() -> Run:
        context = ProblemContext.named(shop, "bench")
        llm = create_llm(f"replay:{path}", context=context)
        return await expand(context, start_run(context, llm.name), llm)

    replayed = asyncio.run(go())
    assert replayed.tree == recorded.tree
    assert [e.reply.text for e in replayed.exchanges] == [bad, MOUNT_ALIAS, MOUNT_CHILDREN]


def test_a_broken_run_file_is_a_located_error(tmp_path: Path) -> None:
    path = tmp_path / "run.json"
    path.write_text('{"kb_hash": "x",\n "problem": 3', encoding="utf-8")
    with pytest.raises(RunFileError, match=r"run\.json:2:\d+: the run file is not JSON"):
        Run.load(path)
    path.write_text('{"kb_hash": "x", "problem": "p"}', encoding="utf-8")
    with pytest.raises(RunFileError, match="not a run file: at `llm`"):
        Run.load(path)


def test_a_run_of_another_knowledge_base_is_refused(shop: ir.KnowledgeBase) -> None:
    context = ProblemContext.named(shop, "bench")
    run = start_run(context, "openai:x").model_copy(update={"kb_hash": "0" * 64})
    llm = OpenAIChat("x", base_url="http://127.0.0.1:9/v1")
    with pytest.raises(RunFileError, match="another knowledge base"):
        asyncio.run(expand(context, run, llm))


def test_a_server_error_fails_the_node_and_is_recorded(shop: ir.KnowledgeBase) -> None:
    with OpenAIStub([fault(500, '{"error": {"message": "boom"}}')]) as stub:
        run = run_with(shop, stub)
    build = run.tree[0]
    assert build.status == "failed" and str(build.findings[0]).startswith("node `Build`: the LLM call failed:")
    assert not run.exchanges and len(run.failures) == 1
    assert "500" in run.failures[0].error and run.failures[0].node == "Build"
    assert run.failures[0].messages[0]["role"] == "user"


def test_a_failed_nodes_findings_keep_their_code_and_span_through_the_run_file(
    shop: ir.KnowledgeBase, tmp_path: Path
) -> None:
    bad = seq(("Mount", {"p": "lampshade_2", "onto": "base"}))
    with OpenAIStub(default=reply(bad)) as stub:
        run = run_with(shop, stub, Limits(retries=0))
    path = tmp_path / "run.json"
    run.save(path)
    build = Run.load(path).tree[0]
    (unknown,) = build.findings
    param = shop.tasks["Mount"].params[0]  # `p: part`, where the object is checked
    assert unknown.code == "TN703" and unknown.span == param.span and unknown.help == "did you mean `lamp shade`?"
    assert unknown.message == (
        "node `Build` (after 1 attempts): step 1 `Mount`: "
        "`p` names `lampshade_2`, which is no object of problem `bench`"
    )
    saved = json.loads(path.read_text(encoding="utf-8"))["tree"][0]["findings"][0]
    assert (
        saved["code"] == "TN703"
        and saved["span"]["line"] == param.span.line
        and saved["span"]["file"] == param.span.file
    )
    assert (saved["help"], saved["message"]) == (unknown.help, unknown.message)
    exchange = run.exchanges[0]
    assert [(f.code, f.span) for f in exchange.findings] == [("TN703", param.span)]


def test_a_run_file_of_plain_string_findings_still_loads(shop: ir.KnowledgeBase, tmp_path: Path) -> None:
    with OpenAIStub(default=reply(seq(("Mountt", {})))) as stub:
        run = run_with(shop, stub, Limits(retries=0))
    data = json.loads(run.text())
    data["tree"][0]["findings"] = ["node `Build`: an old finding (its help)"]
    data["tree"][0]["feedback"] = ["goal `g` is not reached"]
    data["exchanges"][0]["findings"] = ["step 1: `Mountt` is not a possible subtask"]
    data["repairs"] = [{"round": 1, "node": "Build", "findings": ["goal `g` is not reached"]}]
    path = tmp_path / "old.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    old = Run.load(path)
    assert old.tree[0].findings == [Remark(message="node `Build`: an old finding (its help)")]
    assert old.tree[0].findings[0].code is None and str(old.tree[0].findings[0]) == data["tree"][0]["findings"][0]
    assert (
        [str(f) for f in old.tree[0].feedback]
        == [str(f) for f in old.repairs[0].findings]
        == ["goal `g` is not reached"]
    )
    assert str(old.exchanges[0].findings[0]) == "step 1: `Mountt` is not a possible subtask"
    old.save(path)  # and saves in the new shape
    assert json.loads(path.read_text(encoding="utf-8"))["tree"][0]["findings"][0]["code"] is None
