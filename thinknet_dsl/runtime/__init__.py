"""The planning runtime: a task forest expanded by an LLM (or the symbolic `offline` stand-in), checked as it grows."""

from thinknet_dsl.runtime.expand import Limits, expand, start_run
from thinknet_dsl.runtime.feedback import feedback_prompt, repair_prompt
from thinknet_dsl.runtime.offline import Offline
from thinknet_dsl.runtime.remarks import Remark
from thinknet_dsl.runtime.schemes import create_llm
from thinknet_dsl.runtime.tree import Exchange, Failure, Run, RunFileError, TaskNode, kb_hash
from thinknet_dsl.runtime.validate import Child, ReplyValidator, Validation

__all__ = [
    "Child",
    "Exchange",
    "Failure",
    "Limits",
    "Offline",
    "Remark",
    "ReplyValidator",
    "Run",
    "RunFileError",
    "TaskNode",
    "Validation",
    "create_llm",
    "expand",
    "feedback_prompt",
    "kb_hash",
    "repair_prompt",
    "start_run",
]
