"""LLM access: one small async interface (`LLM`) with OpenAI-compatible, replay and cached backends."""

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
from thinknet_dsl.llm.cache import CachedLLM
from thinknet_dsl.llm.openai import OpenAIChat, strict_schema
from thinknet_dsl.llm.parse import ReplyParseError, parse_reply
from thinknet_dsl.llm.replay import Replay, record
from thinknet_dsl.llm.spec import make_llm

__all__ = [
    "LLM",
    "CachedLLM",
    "LLMBadResponse",
    "LLMConfigError",
    "LLMError",
    "LLMRateLimited",
    "LLMRejected",
    "LLMTimeout",
    "LLMUnavailable",
    "Message",
    "OpenAIChat",
    "Replay",
    "Reply",
    "ReplyParseError",
    "Request",
    "Usage",
    "make_llm",
    "parse_reply",
    "record",
    "request_key",
    "strict_schema",
]
