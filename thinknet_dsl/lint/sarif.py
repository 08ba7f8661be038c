"""Findings as a SARIF 2.1.0 log that GitHub code scanning accepts.

Rules carry their reference text (`tnetc rule CODE`); artifact URIs are relative to `root`
(the working directory) under the base id `%SRCROOT%`; each result has a fingerprint of its
rule, file and source line, so it keeps its identity when lines move.
"""

from __future__ import annotations

import hashlib
import os
import re
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from urllib.parse import quote

from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.diagnostics.codes import CODES
from thinknet_dsl.diagnostics.render import SourceLines
from thinknet_dsl.lint.reference import explain

SCHEMA = "https://json.schemastore.org/sarif-2.1.0.json"
ROOT_ID = "%SRCROOT%"
FINGERPRINT = "tnetc/v1"
_LEVELS = {"error": "error", "warning": "warning", "info": "note"}
_WHAT = re.compile(r"^#### What it does\n(.*?)(?=^#### |\Z)", re.MULTILINE | re.DOTALL)


def _sentence(text: str) -> str:
    text = text.strip()
    return text[:1].upper() + text[1:] + ("" if text.endswith((".", "?", "!")) else ".")


def rule_name(code: str) -> str:
    """A code's name in PascalCase, as SARIF wants: `undefined-task-word` -> `UndefinedTaskWord`."""
    return "".join(part.capitalize() for part in CODES[code].name.split("-"))


def rule(code: str) -> dict:
    """The `reportingDescriptor` of a code."""
    meta = CODES[code]
    reference = explain(code)
    section = _WHAT.search(reference)
    what = re.sub(r"\s+", " ", section[1] if section else meta.summary)
    return {
        "id": code,
        "name": rule_name(code),
        "shortDescription": {"text": meta.summary},
        "fullDescription": {"text": _sentence(what)},
        "help": {"text": reference, "markdown": reference},
        "defaultConfiguration": {"level": _LEVELS[meta.severity.value]},
        "properties": {"tags": [meta.name]},
    }


def _location(span, root: Path) -> dict:
    absolute = Path(os.path.abspath(span.file))
    try:
        artifact = {"uri": quote(absolute.relative_to(root).as_posix()), "uriBaseId": ROOT_ID}
    except ValueError:
        artifact = {"uri": absolute.as_uri()}
    region = {
        "startLine": span.line,
        "startColumn": span.column,
        "endLine": span.end_line,
        "endColumn": span.end_column,
    }
    return {"physicalLocation": {"artifactLocation": artifact, "region": region}}


def _fingerprint(finding: Diagnostic, lines: SourceLines) -> str:
    span = finding.span
    source = lines(span.file) if span else None
    text = source[span.line - 1].strip() if span and source and 1 <= span.line <= len(source) else ""
    key = "\0".join([finding.code, span.file if span else "", text])
    return hashlib.sha256(key.encode()).hexdigest()[:32]


def sarif(findings: Sequence[Diagnostic], lines: SourceLines, root: Path, version: str) -> dict:
    """The SARIF log of `findings`; `root` is the folder relative URIs start from."""
    root = Path(os.path.abspath(root))
    codes = sorted({f.code for f in findings})
    index = {code: i for i, code in enumerate(codes)}
    seen: Counter[str] = Counter()
    results = []
    for finding in findings:
        fingerprint = _fingerprint(finding, lines)
        seen[fingerprint] += 1
        text = _sentence(finding.message) + (f" {_sentence(finding.help)}" if finding.help else "")
        result = {
            "ruleId": finding.code,
            "ruleIndex": index[finding.code],
            "level": _LEVELS[finding.level.value],
            "message": {"text": text},
            "locations": [_location(finding.span, root)] if finding.span else [],
            "partialFingerprints": {FINGERPRINT: f"{fingerprint}:{seen[fingerprint]}"},
        }
        results.append(result)
    driver = {
        "name": "tnetc",
        "version": version,
        "semanticVersion": version,
        "rules": [rule(code) for code in codes],
    }
    return {
        "$schema": SCHEMA,
        "version": "2.1.0",
        "runs": [
            {
                "tool": {"driver": driver},
                "originalUriBaseIds": {ROOT_ID: {"uri": root.as_uri().rstrip("/") + "/"}},
                "columnKind": "unicodeCodePoints",
                "results": results,
            }
        ],
    }
