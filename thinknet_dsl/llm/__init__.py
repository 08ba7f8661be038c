"""LLM access: one small async interface (`LLM`) with OpenAI-compatible, replay and cached backends,
chosen by a parsed spec (`parse_spec`, `make_llm`) from the registry of schemes (`llm.schemes`).

The backends load on first use (`OpenAIChat` imports httpx), so importing this package stays light.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from thinknet_dsl.llm.base import (
    LLM,
    LLMBadResponse,
    LLMConfigError,
    LLMError,
    LLMRateLimited,
    LLMRejected,
    LLMTimeout,
    LLMUnavailable,
    Message,
    Reply,
    Request,
    Usage,
    request_key,
)
from thinknet_dsl.llm.schemes import Scheme, register
from thinknet_dsl.llm.spec import LLMSpec, LLMSpecError, make_llm, parse_spec

if TYPE_CHECKING:
    from thinknet_dsl.llm.cache import CachedLLM
    from thinknet_dsl.llm.dialects import strict_schema
    from thinknet_dsl.llm.openai import OpenAIChat
    from thinknet_dsl.llm.parse import ReplyParseError, parse_reply
    from thinknet_dsl.llm.replay import Replay, record

#: The names loaded on first use, by the module that defines them.
_LAZY = {
    "CachedLLM": "cache",
    "OpenAIChat": "openai",
    "strict_schema": "dialects",
    "ReplyParseError": "parse",
    "parse_reply": "parse",
    "Replay": "replay",
    "record": "replay",
}


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)


__all__ = [
    "LLM",
    "CachedLLM",
    "LLMBadResponse",
    "LLMConfigError",
    "LLMError",
    "LLMRateLimited",
    "LLMRejected",
    "LLMSpec",
    "LLMSpecError",
    "LLMTimeout",
    "LLMUnavailable",
    "Message",
    "OpenAIChat",
    "Replay",
    "Reply",
    "ReplyParseError",
    "Request",
    "Scheme",
    "Usage",
    "make_llm",
    "parse_reply",
    "parse_spec",
    "record",
    "register",
    "request_key",
    "strict_schema",
]
