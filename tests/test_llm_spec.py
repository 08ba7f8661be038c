"""`make_llm`: backends from their `--llm` spec, with clear errors for bad specs and options."""

from __future__ import annotations

import json

import pytest

import thinknet_dsl.runtime  # noqa: F401  (registers the runtime's schemes: `offline`, `noisy`)
from thinknet_dsl.llm import LLMConfigError, OpenAIChat, Replay, make_llm


def test_openai_spec_with_options():
    llm = make_llm("openai:llama3.1", base_url="http://localhost:11434/v1", timeout=5.0, concurrency=None)
    assert isinstance(llm, OpenAIChat) and llm.name == "openai:llama3.1" and llm.model == "llama3.1"
    assert llm.endpoint == "http://localhost:11434/v1/chat/completions"
    assert (llm.timeout, llm.concurrency) == (5.0, 8)


def test_replay_spec(tmp_path):
    path = tmp_path / "run.json"
    path.write_text(json.dumps({"exchanges": []}), encoding="utf-8")
    llm = make_llm(f" Replay:{path}", base_url=None)
    assert isinstance(llm, Replay) and llm.path == path and llm.name == f"replay:{path}"


@pytest.mark.parametrize(
    ("spec", "options", "says"),
    [
        ("offline", {}, "`offline` needs the knowledge base and the problem, which the runtime provides"),
        (
            "opnai:gpt-4o",
            {},
            "column 1: unknown LLM backend `opnai`; did you mean `openai`? (the schemes: openai:MODEL,",
        ),
        (
            "http:foo",
            {},
            "unknown LLM backend `http` (the schemes: openai:MODEL, replay:RUN.json, local:PATH.gguf, offline, noisy:",
        ),
        (
            "gpt-4o",
            {},
            "`gpt-4o` names no scheme: write SCHEME:TARGET, e.g. openai:gpt-4o (the schemes: openai:MODEL, replay:",
        ),
        ("openai:", {}, "LLM spec `openai:`, column 8: no model after `openai:`: write openai:MODEL"),
        ("replay: ", {}, "no recorded run after `replay:`: write replay:RUN.json"),
        ("replay:run.json", {"base_url": "http://x"}, "`replay` takes no option base_url (it takes: none)"),
        ("openai:m", {"colour": "red", "base_url": "http://x"}, "`openai` takes no option colour (it takes: api_key,"),
    ],
)
def test_bad_specs_and_options(spec, options, says):
    with pytest.raises(LLMConfigError) as info:
        make_llm(spec, **options)
    assert says in str(info.value)
