"""Structured-output dialects: how a request asks a server for a reply of its schema or grammar.

Servers differ in what they take. `DIALECTS`, in the order `auto` tries them:

- `json_schema` — `response_format: {"type": "json_schema", ...}`, strict (OpenAI, vLLM, llama.cpp's
  `llama-server`, LM Studio, Ollama's OpenAI route);
- `json_object+schema` — `response_format: {"type": "json_object", "schema": ...}` (llama-cpp-python);
- `grammar` — a top-level GBNF `grammar`, the request's own (`llama-server`, llama-cpp-python); only
  for a request that has one, else the next dialect answers;
- `guided` — vLLM's top-level `guided_grammar` (with a grammar) or `guided_json` (the schema);
- `json` — `response_format: {"type": "json_object"}`, any JSON, the prompt carries the format;
- `none` — no structured-output field.

`refuses` tells a server's refusal of the field from other failures, and what works per server is
remembered in the user's cache (`usercache`): a signed JSON entry per base URL, never pickled.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from typing import Any

from thinknet_dsl.base.fileio import load_json
from thinknet_dsl.base.usercache import CacheFolder, default_folder
from thinknet_dsl.llm.base import Request

AUTO = "auto"
DIALECTS = ("json_schema", "json_object+schema", "grammar", "guided", "json", "none")

#: What in an error's message shows that the server refused the structured-output field.
_NAMED = re.compile(r"response_format|json_schema|json_object|grammar|guided", re.IGNORECASE)
#: Statuses with a meaning of their own (a refused key, a wrong URL or model, a rate limit).
_NOT_REFUSALS = {401, 403, 404, 429}

#: Keywords OpenAI's strict structured outputs reject (or some compatible servers do); the
#: runtime validates replies against the full schema afterwards, so nothing is lost.
_STRICT_DROPPED = frozenset(
    {
        "$schema",
        "$id",
        "default",
        "minItems",
        "maxItems",
        "uniqueItems",
        "contains",
        "minContains",
        "maxContains",
        "unevaluatedItems",
        "minLength",
        "maxLength",
        "pattern",
        "format",
        "minimum",
        "maximum",
        "exclusiveMinimum",
        "exclusiveMaximum",
        "multipleOf",
        "minProperties",
        "maxProperties",
        "patternProperties",
        "propertyNames",
        "unevaluatedProperties",
    }
)


def _json_type(value: Any) -> str:
    for kind, name in ((bool, "boolean"), (int, "integer"), (float, "number"), (str, "string"), (list, "array")):
        if isinstance(value, kind):
            return name
    return "null" if value is None else "object"


def _nullable(schema: Any) -> Any:
    """`schema` that also accepts null (how strict mode spells an optional property)."""
    if not isinstance(schema, dict):
        return schema
    if "anyOf" in schema:
        return {**schema, "anyOf": [*schema["anyOf"], {"type": "null"}]}
    kind = schema.get("type")
    if kind is None:
        return {"anyOf": [schema, {"type": "null"}]}
    kinds = kind if isinstance(kind, list) else [kind]
    if "null" in kinds:
        return schema
    out = {**schema, "type": [*kinds, "null"]}
    if "const" in out:
        out["enum"] = [out.pop("const")]
    if "enum" in out:
        out["enum"] = [*out["enum"], None]
    return out


def _distinct(schemas: list[Any]) -> list[Any]:
    """`schemas` without repeats (fixed sequences that strict mode turns into the same `items`)."""
    return [schema for i, schema in enumerate(schemas) if schema not in schemas[:i]]


def strict_schema(schema: Any) -> Any:
    """A copy of `schema` that OpenAI's strict mode accepts.

    Every object lists all its properties as `required` (optional ones become nullable) and sets
    `additionalProperties: false`; `oneOf` becomes `anyOf`; `const`/`enum` get an explicit type;
    a fixed sequence (`prefixItems`, which strict mode does not take) becomes `items` that are any
    of its steps, and `anyOf` branches that then read the same become one; keywords strict mode
    rejects are dropped (lengths among them). What strict mode cannot say, the reply's validation
    still checks.
    """
    if not isinstance(schema, dict):
        return schema
    out: dict[str, Any] = {}
    if "prefixItems" in schema:
        out["items"] = {"anyOf": _distinct([strict_schema(sub) for sub in schema["prefixItems"]])}
    for key, value in schema.items():
        if key in _STRICT_DROPPED or key == "prefixItems" or (key == "items" and "prefixItems" in schema):
            continue
        if key in ("properties", "$defs", "definitions"):
            out[key] = {name: strict_schema(sub) for name, sub in value.items()}
        elif key in ("anyOf", "oneOf"):
            out["anyOf"] = _distinct([strict_schema(sub) for sub in value])
        elif key == "items":
            out[key] = [strict_schema(sub) for sub in value] if isinstance(value, list) else strict_schema(value)
        else:
            out[key] = value
    if "type" not in out and ("const" in out or "enum" in out):
        kinds = sorted({_json_type(v) for v in ([out["const"]] if "const" in out else out["enum"])})
        out["type"] = kinds[0] if len(kinds) == 1 else kinds
    if out.get("type") == "object" or "properties" in out:
        required = set(schema.get("required", ()))
        properties = out.get("properties", {})
        out["properties"] = {name: sub if name in required else _nullable(sub) for name, sub in properties.items()}
        out["required"] = list(properties)
        out["additionalProperties"] = False
    return out


def applies(dialect: str, request: Request) -> bool:
    """Whether `dialect` can carry `request` (`grammar` only one with a grammar)."""
    return dialect != "grammar" or request.grammar is not None


def usable(dialect: str, request: Request) -> str:
    """`dialect`, or the first after it in `DIALECTS` that can carry `request`."""
    return next(d for d in DIALECTS[DIALECTS.index(dialect) :] if applies(d, request))


def fields(dialect: str, request: Request, strict: bool = True) -> dict[str, Any]:
    """The top-level fields `dialect` adds to the body of `request` (none for a request without a
    schema, except a grammar's and plain JSON)."""
    schema = request.schema
    if dialect == "grammar" and request.grammar is not None:
        return {"grammar": request.grammar}
    if dialect == "guided" and request.grammar is not None:
        return {"guided_grammar": request.grammar}
    if dialect == "json":
        return {"response_format": {"type": "json_object"}}
    if schema is None:
        return {}
    if dialect == "json_schema":
        name = re.sub(r"[^A-Za-z0-9_-]", "_", request.schema_name)[:64] or "reply"
        spec = {"name": name, "schema": strict_schema(schema) if strict else schema, "strict": strict}
        return {"response_format": {"type": "json_schema", "json_schema": spec}}
    if dialect == "json_object+schema":
        return {"response_format": {"type": "json_object", "schema": schema}}
    if dialect == "guided":
        return {"guided_json": schema}
    return {}


def refuses(status: int, message: str) -> bool:
    """Whether a response of `status` with the server's `message`, to a request carrying a
    structured-output field, refuses that field: a 4xx (other than a refused key, a wrong URL or a
    rate limit) or 5xx whose message names it (response_format, json_schema, json_object, grammar,
    guided). Other 4xx are about something else (llama-cpp-python's too-long prompt is a 400)."""
    return status >= 400 and status not in _NOT_REFUSALS and bool(_NAMED.search(message))


def _entry(base_url: str) -> str:
    return f"dialects/{hashlib.sha256(base_url.encode()).hexdigest()}.json"


def _folder() -> CacheFolder | None:
    """The user's cache, unless `TNETC_NO_CACHE` turns caching off."""
    root = default_folder()
    return None if root is None or os.environ.get("TNETC_NO_CACHE") else CacheFolder(root)


def remembered(base_url: str) -> str | None:
    """The dialect remembered for the server at `base_url`, if one is (and signed by this user)."""
    folder = _folder()
    payload = folder.read(_entry(base_url), base_url) if folder else None
    try:
        entry = load_json(payload) if payload else None
    except ValueError:
        return None
    if isinstance(entry, dict) and entry.get("base_url") == base_url and entry.get("dialect") in DIALECTS:
        return entry["dialect"]
    return None


def remember(base_url: str, dialect: str) -> bool:
    """Remember `dialect` for the server at `base_url`; whether it could be."""
    folder = _folder()
    if folder is None:
        return False
    payload = json.dumps({"base_url": base_url, "dialect": dialect}).encode()
    try:
        folder.write(_entry(base_url), payload, base_url)
    except OSError:
        return False
    return remembered(base_url) == dialect
