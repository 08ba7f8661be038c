"""The registry of LLM schemes: what `--llm SCHEME:TARGET` can name, and how each behaves.

A scheme registers itself once (`register`) with its name, the form and a summary for help, its
factory and its properties: whether its replies may be cached, whether a planner group's own model
is routed to it, whether it needs the knowledge base and the problem, whether it wraps another spec.
Callers ask the scheme (`spec.scheme.cacheable`), never a list of names of their own.

The factory is a callable or, so that a backend's imports (httpx) load only when it is used, a
`"module:attribute"` string imported on first use. `make_llm` calls it with the spec's target (the
text after the colon; for a wrapper, the backend made from the spec it wraps), the caller's options
its keyword-only parameters accept, and those of `spec` (the parsed `LLMSpec`) and of the context's
entries (the runtime's `kb`, `problem`, `templates`) that it declares. The library registers
`openai`, `replay` and `local` here; the runtime registers `offline` and `noisy` when it is imported.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass

from thinknet_dsl.llm.base import LLM


@dataclass(frozen=True)
class Scheme:
    """One kind of backend `--llm` can name."""

    #: The name before the colon (lower case).
    name: str
    #: The spec's form for help and messages, e.g. `openai:MODEL`.
    form: str
    #: What it is, for help (`tnetc plan --help`).
    summary: str
    #: Makes the backend: a callable, or a `"module:attribute"` naming one, imported on first use.
    factory: str | Callable[..., LLM]
    #: What the text after the colon names (`model`, `recorded run`); empty: nothing follows the name.
    target: str = ""
    #: The options a spec may carry after its last `?` (`noisy:offline?rate=0.3`); none: `?` is part of the target.
    query: tuple[str, ...] = ()
    #: Identical requests may be answered from the cache (the replies depend on the request alone).
    cacheable: bool = False
    #: The target is a model name: a planner group or manager naming its own model gets this scheme with that model.
    routed: bool = False
    #: The factory needs the knowledge base and the problem (the runtime's context).
    needs_problem: bool = False
    #: The target is another spec, whose backend the factory wraps (the caller's options go to that backend).
    wraps: bool = False
    #: Said on stderr when a run uses the scheme (e.g. that it is not an LLM).
    notice: str = ""

    def load(self) -> Callable[..., LLM]:
        """The factory, imported if it is named by a string."""
        if callable(self.factory):
            return self.factory
        module, _, attribute = self.factory.partition(":")
        return getattr(importlib.import_module(module), attribute)


#: The registered schemes by name, in the order they were registered (the order help lists them in).
SCHEMES: dict[str, Scheme] = {}


def register(scheme: Scheme) -> Scheme:
    """Add `scheme` to the registry; a second scheme of the same name is a `ValueError`."""
    if scheme.name in SCHEMES:
        raise ValueError(f"an LLM scheme `{scheme.name}` is already registered")
    SCHEMES[scheme.name] = scheme
    return scheme


def listing() -> str:
    """The forms of the registered schemes, for messages: `openai:MODEL, replay:RUN.json, ...`."""
    return ", ".join(s.form for s in SCHEMES.values())


def described() -> str:
    """Every registered scheme's form and summary, for help."""
    return "; ".join(f"`{s.form}` ({s.summary})" for s in SCHEMES.values())


register(
    Scheme(
        "openai",
        "openai:MODEL",
        "any OpenAI-compatible server",
        "thinknet_dsl.llm.openai:OpenAIChat",
        target="model",
        cacheable=True,
        routed=True,
    )
)
register(
    Scheme(
        "replay",
        "replay:RUN.json",
        "the replies recorded in a run file",
        "thinknet_dsl.llm.replay:Replay",
        target="recorded run",
    )
)
register(
    Scheme(
        "local",
        "local:PATH.gguf",
        "a GGUF model run in-process by llama-cpp-python, e.g. `local:gemma-3-270m`",
        "thinknet_dsl.llm.local:LocalModel",
        target="model file",
        cacheable=True,
    )
)
