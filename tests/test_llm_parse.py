"""Tolerant reply parsing: what each messy reply parses to and the warnings it leaves."""

from __future__ import annotations

import pytest

from thinknet_dsl.llm import ReplyParseError, parse_reply

STEP = {"action": "Pick", "parameters": {"p": "shade"}}
REPLY = {"subtask_sequence": [STEP]}
CLEAN = '{"subtask_sequence": [{"action": "Pick", "parameters": {"p": "shade"}}]}'


@pytest.mark.parametrize(
    ("text", "value", "warnings"),
    [
        (CLEAN, REPLY, []),
        (f"  \n{CLEAN}\n", REPLY, []),
        ("[1, 2]", [1, 2], []),
        (f"```json\n{CLEAN}\n```", REPLY, ["removed a ```json fence"]),
        (f"```\n{CLEAN}```", REPLY, ["removed a ``` fence"]),
        (
            f"Here is the plan:\n```json\n{CLEAN}\n```\nLet me know!",
            REPLY,
            ["removed a ```json fence", "ignored text before the JSON: 'Here is the plan:'", "ignored text after"],
        ),
        (f"Sure! {CLEAN} Hope this helps.", REPLY, ["ignored text before the JSON: 'Sure!'", "ignored text after"]),
        (f"Plan [v2]: {CLEAN}", REPLY, ["ignored text before the JSON: 'Plan [v2]:'"]),
        (
            '{"subtask_sequence": [{"action": "Pick", "parameters": {"p": "shade",},},],}',
            REPLY,
            ["repaired invalid JSON (trailing comma)"],
        ),
        (
            "{'subtask_sequence': [{'action': 'Pick', 'parameters': {'p': 'shade'}}]}",
            REPLY,
            ["repaired invalid JSON (single quotes)"],
        ),
        ('{"done": True, "left": None}', {"done": True, "left": None}, ["repaired invalid JSON (Python literals)"]),
        ('{subtask_sequence: [], "n": 1}', {"subtask_sequence": [], "n": 1}, ["repaired invalid JSON (unquoted keys)"]),
        (
            '{"subtask_sequence": [{"action": "Pick", "parameters": {"p": "sha',
            {"subtask_sequence": [{"action": "Pick", "parameters": {"p": "sha"}}]},
            ["the reply was cut off; the JSON was closed"],
        ),
        (
            '```json\n{"subtask_sequence": [{"action": "Pick", "parameters": {"p": "shade"}},',
            REPLY,
            ["removed a ```json fence", "the reply was cut off; the JSON was closed"],
        ),
        (
            'Plan [v2]: {"a": 1,}',
            {"a": 1},
            ["ignored text before the JSON: 'Plan [v2]:'", "repaired invalid JSON (trailing comma)"],
        ),
        (
            '{"a": [1,],} note [x]',
            {"a": [1]},
            ["repaired invalid JSON (trailing comma)", "ignored text after the JSON: 'note [x]'"],
        ),
        ('{"a": 1, "b": }', {"a": 1, "b": ""}, ["repaired invalid JSON (Expecting value at line 1 column 15)"]),
    ],
)
def test_replies_parse_with_a_warning_per_repair(text, value, warnings):
    parsed, found = parse_reply(text)
    assert parsed == value
    assert len(found) == len(warnings)
    for got, expected in zip(found, warnings, strict=True):
        assert got.startswith(expected)


def test_an_apostrophe_inside_a_string_is_not_a_repair():
    parsed, warnings = parse_reply('{"guide": "the robot\'s arm: it\'s {fine} [ok]"}')
    assert parsed == {"guide": "the robot's arm: it's {fine} [ok]"} and warnings == []


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("", "the reply is empty"),
        ("   \n", "the reply is empty"),
        ("I cannot plan this task, sorry.", "holds no JSON object or array: 'I cannot plan this task, sorry.'"),
    ],
)
def test_nothing_parseable_is_an_error_quoting_the_reply(text, says):
    with pytest.raises(ReplyParseError, match=None) as info:
        parse_reply(text)
    assert says in str(info.value)


def test_a_long_unparseable_reply_is_quoted_in_short():
    with pytest.raises(ReplyParseError) as info:
        parse_reply("no json here " * 50)
    assert len(str(info.value)) < 150 and "…" in str(info.value)
