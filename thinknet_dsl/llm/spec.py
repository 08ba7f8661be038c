"""`make_llm`: an LLM backend from its `--llm SPEC` (`openai:MODEL`, `replay:RUN.json`; the runtime adds `offline`
and `noisy:`)."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

from thinknet_dsl.llm.base import LLM, LLMConfigError
from thinknet_dsl.llm.openai import OpenAIChat
from thinknet_dsl.llm.replay import Replay
from thinknet_dsl.suggest import did_you_mean

#: scheme -> (factory, what follows the colon, the spec's form)
_BACKENDS: dict[str, tuple[Callable[..., LLM], str, str]] = {
    "openai": (OpenAIChat, "model", "openai:MODEL"),
    "replay": (Replay, "recorded run", "replay:RUN.json"),
}
_SCHEMES = (*_BACKENDS, "offline", "noisy")
_FORMS = "openai:MODEL, replay:RUN.json or offline"


def _options(factory: Callable[..., LLM]) -> set[str]:
    parameters = inspect.signature(factory).parameters.values()
    return {p.name for p in parameters if p.kind is inspect.Parameter.KEYWORD_ONLY}


def make_llm(spec: str, **options: Any) -> LLM:
    """The backend `spec` names, configured by `options` (those that are None are left to defaults).

    `offline` is reserved: the runtime provides it. Unknown schemes and options are `LLMConfigError`s.
    """
    scheme, colon, rest = spec.strip().partition(":")
    scheme = scheme.lower()
    if scheme in ("offline", "noisy"):
        raise LLMConfigError(f"`{scheme}` is provided by the runtime, not by make_llm")
    if scheme not in _BACKENDS:
        if not colon:
            raise LLMConfigError(f"`{spec}` is not an LLM spec: write {_FORMS} (e.g. openai:{spec.strip()})")
        hint = did_you_mean(scheme, _SCHEMES)
        raise LLMConfigError(f"unknown LLM backend `{scheme}`; {hint or f'write {_FORMS}'}")
    factory, what, form = _BACKENDS[scheme]
    if not rest.strip():
        raise LLMConfigError(f"`{spec}` names no {what}: write {form}")
    given = {name: value for name, value in options.items() if value is not None}
    unknown = sorted(set(given) - _options(factory))
    if unknown:
        accepted = ", ".join(sorted(_options(factory))) or "none"
        raise LLMConfigError(f"`{scheme}` takes no option {', '.join(unknown)} (it takes: {accepted})")
    return factory(rest.strip(), **given)
