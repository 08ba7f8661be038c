"""Validating one reply for a node: shape, subtasks, patterns, signatures, objects, bindings; the paper's facts."""

from __future__ import annotations

import asyncio

import pytest
from conftest import knowledge_base
from openai_stub import OpenAIStub, reply
from test_runtime_stub import MOUNT_CHILDREN, SHOP, seq

from thinknet_dsl.model import ir
from thinknet_dsl.runtime import Limits, ReplyValidator, Run, create_llm, expand, start_run
from thinknet_dsl.verify.problem import ProblemContext


@pytest.fixture(scope="module")
def shop(tmp_path_factory: pytest.TempPathFactory) -> ir.KnowledgeBase:
    return knowledge_base(tmp_path_factory, "shop", SHOP)


@pytest.fixture(scope="module")
def validator(shop: ir.KnowledgeBase) -> ReplyValidator:
    return ReplyValidator(ProblemContext(shop, shop.problems["bench"]))


def steps(*items: tuple[str, dict]) -> dict:
    return {"subtask_sequence": [{"action": a, "parameters": p} for a, p in items]}


MOUNT = {"p": "shade", "onto": "base"}


def test_a_valid_reply_gives_its_children(validator: ReplyValidator) -> None:
    found = validator.validate("Mount", MOUNT, steps(("Pick", {"p": "shade"}), ("Place", MOUNT)))
    assert found.ok and found.format_ok and found.parameters_ok and (found.steps, found.steps_ok) == (2, 2)
    assert [(c.task, c.parameters) for c in found.children] == [
        ("Pick", {"p": "shade"}),
        ("Place", {"p": "shade", "onto": "base", "turns": 3}),
    ]


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ([], 'the reply must be a JSON object with a "subtask_sequence" list'),
        ({"subtask_sequence": {"a": 1}}, '"subtask_sequence" must be a list of {"action", "parameters"} objects'),
        ({"subtask_sequence": ["Pick"]}, 'step 1: expected an object with an "action" name and "parameters"'),
    ],
)
def test_a_wrong_shape_is_a_format_error(validator: ReplyValidator, value: object, message: str) -> None:
    found = validator.validate("Mount", MOUNT, value)
    assert [str(f) for f in found.findings] == [message] and not found.format_ok and not found.children


def test_a_sequence_outside_the_patterns_quotes_the_automaton(validator: ReplyValidator) -> None:
    found = validator.validate("Mount", MOUNT, steps(("Place", MOUNT), ("Pick", {"p": "shade"})))
    assert [str(f) for f in found.findings] == [
        "the sequence does not fit a pattern of `Mount`: step 1 `Place` cannot start the sequence; expected `Pick`"
    ]
    assert not found.format_ok and found.parameters_ok


def test_parameter_errors_are_named_per_step(validator: ReplyValidator) -> None:
    reply = steps(("Pick", {"p": "shade", "q": 1}), ("Place", {"p": "shade", "onto": None, "turns": "three"}))
    found = validator.validate("Mount", MOUNT, reply)
    assert found.format_ok and not found.parameters_ok
    assert [str(f) for f in found.findings] == [
        "step 1 `Pick`: `Pick` has no parameter `q` (its parameters: `p`)",
        "step 2 `Place`: `onto` is null, but it has no default: give a value",
        "step 2 `Place`: `turns` expects `int`, found three",
    ]
    assert (found.steps, found.steps_ok) == (2, 0)
    missing = validator.validate("Mount", MOUNT, steps(("Pick", {}), ("Place", MOUNT)))
    assert [str(f) for f in missing.findings] == ["step 1 `Pick`: required parameter `p` is missing"]
    assert (missing.steps, missing.steps_ok) == (2, 1)


def test_an_object_of_another_node_breaks_the_parents_binding(validator: ReplyValidator) -> None:
    found = validator.validate(
        "Mount", MOUNT, steps(("Pick", {"p": "shade"}), ("Place", {"p": "shade", "onto": "arm"}))
    )
    assert [str(f) for f in found.findings] == [
        "step 2 `Place`: `onto` is `arm`, but the pattern of `Mount` binds it to the parent's `onto`: use `base`"
    ]
    assert (found.steps, found.steps_ok) == (2, 1)  # a binding broken is a parameter error of its step


def test_garbage_and_wrong_types_from_the_server_fail_the_node(shop: ir.KnowledgeBase) -> None:
    script = [reply("I cannot help with that."), reply(seq(("Mount", {"p": 7, "onto": "base"})))]
    with OpenAIStub(script) as stub:

        async def go() -> Run:
            context = ProblemContext.named(shop, "bench")
            llm = create_llm("openai:m", context=context, base_url=stub.base_url, retries=0)
            try:
                return await expand(context, start_run(context, llm.name), llm, limits=Limits(retries=1))
            finally:
                await llm.aclose()

        run = asyncio.run(go())
    first, second = run.exchanges
    assert [str(f) for f in first.findings] == ["the reply holds no JSON object or array: 'I cannot help with that.'"]
    assert any(
        str(f).startswith("step 1 `Mount`: `p` expects an object of type `part`, found 7") for f in second.findings
    )
    assert run.tree[0].status == "failed" and run.tree[0].format_ok is False


def test_the_token_bound_stops_the_run_and_progress_sees_each_exchange(shop: ir.KnowledgeBase) -> None:
    seen: list[int] = []
    mount = seq(("Mount", MOUNT))
    with OpenAIStub([reply(mount)], default=reply(MOUNT_CHILDREN)) as stub:

        async def go() -> Run:
            context = ProblemContext.named(shop, "bench")
            llm = create_llm("openai:m", context=context, base_url=stub.base_url, retries=0)
            try:
                run = start_run(context, llm.name)
                limits = Limits(max_tokens=10)
                return await expand(
                    context, run, llm, limits=limits, progress=lambda r, _: seen.append(len(r.exchanges))
                )
            finally:
                await llm.aclose()

        run = asyncio.run(go())
    assert seen == [1] and run.tokens == 18  # the stub reports 18 tokens a call
    assert run.stopped == ["the run used 18 tokens, its bound is 10 (raise the token limit)"]


def test_a_child_may_fit_any_alignment_that_agrees(validator: ReplyValidator) -> None:
    values = {"a": "shade", "b": "base"}
    assert validator.validate("Either", values, steps(("Pick", {"p": "base"}))).ok  # the second pattern
    found = validator.validate("Either", values, steps(("Pick", {"p": "arm"})))
    assert [str(f) for f in found.findings] == [
        "step 1 `Pick`: `p` is `arm`, but the pattern of `Either` binds it to the parent's `a`: use `shade`"
    ]


def test_steps_keep_their_numbers_past_a_malformed_one(validator: ReplyValidator) -> None:
    reply = {"subtask_sequence": [7, {"action": "Pick", "parameters": {"p": "nobody"}}]}
    found = validator.validate("Mount", MOUNT, reply)
    assert str(found.findings[0]) == 'step 1: expected an object with an "action" name and "parameters"'
    assert str(found.findings[1]).startswith("step 2 `Pick`: `p` names `nobody`, which is no object of problem `bench`")


def test_findings_carry_the_code_and_span_tnetc_verify_gives_the_same_fault(
    shop: ir.KnowledgeBase, validator: ReplyValidator
) -> None:
    mount = shop.tasks["Mount"]
    outside = validator.validate("Mount", MOUNT, steps(("Place", MOUNT), ("Pick", {"p": "shade"})))
    assert [(f.code, f.span) for f in outside.findings] == [("TN706", mount.sequences[0].span)]
    unknown = validator.validate("Mount", MOUNT, steps(("Look", {})))
    assert unknown.findings[0].code == "TN706" and unknown.findings[0].span == mount.span
    missing = validator.validate("Mount", MOUNT, steps(("Pick", {}), ("Place", MOUNT)))
    assert [(f.code, f.span) for f in missing.findings] == [("TN704", shop.actions["Pick"].params[0].span)]
    moved = validator.validate(
        "Mount", MOUNT, steps(("Pick", {"p": "shade"}), ("Place", {"p": "shade", "onto": "arm"}))
    )
    assert [(f.code, f.span) for f in moved.findings] == [("TN709", mount.sequences[0].items[1].span)]
    alias = validator.validate("Mount", MOUNT, steps(("Pick", {"p": "lamp shade"}), ("Place", MOUNT)))
    assert alias.ok and [(n.code, n.span) for n in alias.notes] == [("TN710", shop.actions["Pick"].params[0].span)]
    shape = validator.validate("Mount", MOUNT, [])
    assert [(f.code, f.span, f.help) for f in shape.findings] == [(None, None, None)]  # about the reply's text


@pytest.mark.parametrize(
    ("value", "copied"),
    [("<part>", "<part>"), ("<part> the part to pick", "<part>"), ("«part»", "«part»"), (" «p» ", "«p»")],
)
def test_a_placeholder_copied_from_the_prompt_is_refused(validator: ReplyValidator, value: str, copied: str) -> None:
    found = validator.validate("Mount", MOUNT, steps(("Pick", {"p": value}), ("Place", MOUNT)))
    assert [(f.code, str(f)) for f in found.findings] == [
        (
            "TN713",
            f'step 1 `Pick`: `p` is "{copied}", copied from the prompt\'s placeholders, not a value: '
            "write the part itself (the part to pick)",
        )
    ]
    assert found.format_ok and not found.parameters_ok and not found.children
    assert found.findings[0].span == validator.kb.actions["Pick"].params[0].span


def test_a_copied_placeholder_in_a_list_or_a_text_is_refused_and_real_values_are_not(
    tmp_path_factory: pytest.TempPathFactory,
) -> None:
    kb = knowledge_base(
        tmp_path_factory,
        "notes",
        'action Note(what: text "what to note", tags: list[text] = [] "tags") {}\n'
        'task Log(x: text "x") { subtasks Note; sequence Note }\nproblem p { describe "notes" }\n',
    )
    validator = ReplyValidator(ProblemContext(kb, kb.problems["p"]))
    found = validator.validate("Log", {"x": "a"}, steps(("Note", {"what": "«text»", "tags": ["ok", "<text>"]})))
    assert [f.code for f in found.findings] == ["TN713", "TN713"]
    assert ['"«text»"' in str(found.findings[0]), '"<text>"' in str(found.findings[1])] == [True, True]
    fine = validator.validate("Log", {"x": "a"}, steps(("Note", {"what": "a <b> tag, «quoted» inside", "tags": ["<"]})))
    assert fine.ok
