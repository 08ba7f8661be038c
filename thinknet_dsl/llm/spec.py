"""The `--llm` spec, parsed once (`parse_spec`) into an `LLMSpec`, and the backend it names (`make_llm`).

A spec is `SCHEME`, `SCHEME:TARGET` or, for a scheme that takes options, `SCHEME:TARGET?KEY=VALUE&...`
(the options after the last `?`); a wrapping scheme's target is another spec (`noisy:openai:gpt-4o?rate=0.2`).
The schemes and what they take come from the registry (`thinknet_dsl.llm.schemes`). A bad spec is an
`LLMSpecError` naming the spec and the column where it goes wrong.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import unquote_plus

from thinknet_dsl.base.suggest import did_you_mean
from thinknet_dsl.llm.base import LLM, LLMConfigError
from thinknet_dsl.llm.schemes import SCHEMES, Scheme, listing


class LLMSpecError(LLMConfigError):
    """A spec that names no backend: `spec` as written, the 1-based `column` where it goes wrong, `reason`."""

    def __init__(self, spec: str, column: int, reason: str) -> None:
        super().__init__(f"LLM spec `{spec}`, column {column}: {reason}")
        self.spec, self.column, self.reason = spec, column, reason


@dataclass(frozen=True)
class LLMSpec:
    """A parsed spec: its `scheme`, the `target` after the colon (a model, a file; for a wrapper, the
    wrapped spec's text, parsed in `inner`), the `query` options and the `text` as written (the
    backend's name, and what messages quote)."""

    text: str
    scheme: Scheme
    target: str = ""
    query: tuple[tuple[str, str], ...] = ()
    inner: LLMSpec | None = None
    #: The spec as the user wrote it (this one, or the wrapper it is part of) and where this one starts in it.
    source: str = field(default="", compare=False, repr=False)
    column: int = field(default=1, compare=False, repr=False)

    def __str__(self) -> str:
        return self.text

    @property
    def innermost(self) -> LLMSpec:
        """The spec that names the backend answering in the end (a wrapper's wrapped spec, all the way down)."""
        return self.inner.innermost if self.inner is not None else self

    def routed_to(self, model: str) -> LLMSpec:
        """This spec's scheme with `model` as its target (the model a planner group names)."""
        text = f"{self.scheme.name}:{model}"
        return LLMSpec(text, self.scheme, model, source=text)

    def error(self, reason: str, key: str | None = None) -> LLMSpecError:
        """An `LLMSpecError` about this spec, located at its query option `key` (else at its start)."""
        column = self.column
        if key is not None and self.scheme.query and "?" in self.text:
            start = self.text.rindex("?") + 1
            column += next((at for name, _, at in _pairs(self.text[start:], start) if name == key), 0)
        return LLMSpecError(self.source or self.text, column, reason)


def _pairs(query: str, start: int) -> list[tuple[str, str, int]]:
    """The `key=value` options of `query` (URL-decoded, as `parse_qsl` reads them) and each one's
    offset in the spec, `query` starting at offset `start`."""
    found = []
    for part in query.split("&"):
        if part:
            key, _, value = part.partition("=")
            found.append((unquote_plus(key), unquote_plus(value), start))
        start += len(part) + 1
    return found


def parse_spec(text: str) -> LLMSpec:
    """The spec `text` parsed against the registered schemes; a bad one is an `LLMSpecError`."""
    text = text.strip()
    return _parse(text, text, 0)


def _parse(text: str, source: str, offset: int) -> LLMSpec:
    """`text`, which starts at `offset` of `source` (the whole spec as written)."""
    name, colon, rest = text.partition(":")

    def fail(reason: str, at: int = 0) -> LLMSpecError:
        return LLMSpecError(source, offset + at + 1, reason)

    scheme = SCHEMES.get(name.strip().lower())
    if scheme is None:
        schemes = f"(the schemes: {listing()})"
        if not text:
            raise fail(f"the spec is empty: write SCHEME:TARGET {schemes}")
        if not colon:
            example = next((f", e.g. {s.name}:{text}" for s in SCHEMES.values() if s.routed), "")
            raise fail(f"`{text}` names no scheme: write SCHEME:TARGET{example} {schemes}")
        hint = did_you_mean(name.strip(), SCHEMES)
        raise fail(f"unknown LLM backend `{name.strip()}`{'; ' + hint if hint else ''} {schemes}")
    if not scheme.target:
        if colon:
            raise fail(f"nothing may follow `{scheme.name}`: write {scheme.form}", len(name))
        return LLMSpec(text, scheme, source=source, column=offset + 1)
    target, query = rest, ""
    if scheme.query and "?" in rest:
        target, _, query = rest.rpartition("?")
    if not target.strip():
        raise fail(f"no {scheme.target} after `{scheme.name}:`: write {scheme.form}", len(name) + 1)
    pairs = _pairs(query, len(name) + 1 + len(target) + 1)
    for key, _, at in pairs:
        if key not in scheme.query:
            hint = did_you_mean(key, scheme.query) or f"it takes {', '.join(scheme.query)}"
            raise fail(f"`{scheme.name}:` takes no option `{key}`; {hint}", at)
    start = len(name) + 1 + len(target) - len(target.lstrip())
    inner = _parse(target.strip(), source, offset + start) if scheme.wraps else None
    query_pairs = tuple((key, value) for key, value, _ in pairs)
    return LLMSpec(text, scheme, target.strip(), query_pairs, inner, source=source, column=offset + 1)


def make_llm(spec: LLMSpec | str, *, context: Mapping[str, Any] | None = None, **options: Any) -> LLM:
    """The backend `spec` names, configured by `options` (those that are None are left to defaults).

    A scheme that needs the knowledge base and the problem gets them from `context` (the runtime's
    `create_llm` gives it). A wrapper's options go to the backend it wraps. An option the backend does
    not take is an `LLMConfigError`.
    """
    spec = parse_spec(spec) if isinstance(spec, str) else spec
    scheme = spec.scheme
    if scheme.needs_problem and context is None:
        raise LLMConfigError(
            f"`{scheme.name}` needs the knowledge base and the problem, which the runtime provides: "
            "make it with thinknet_dsl.runtime.create_llm"
        )
    factory = scheme.load()
    parameters = inspect.signature(factory).parameters
    supplied = {"spec": spec, **(context or {})}
    declared = {name: value for name, value in supplied.items() if name in parameters}
    if scheme.wraps:
        assert spec.inner is not None
        return factory(make_llm(spec.inner, context=context, **options), **declared)
    given = {name: value for name, value in options.items() if value is not None}
    accepted = {p.name for p in parameters.values() if p.kind is inspect.Parameter.KEYWORD_ONLY} - set(supplied)
    unknown = sorted(set(given) - accepted)
    if unknown:
        takes = ", ".join(sorted(accepted)) or "none"
        raise LLMConfigError(f"`{scheme.name}` takes no option {', '.join(unknown)} (it takes: {takes})")
    return factory(*((spec.target,) if scheme.target else ()), **declared, **given)
