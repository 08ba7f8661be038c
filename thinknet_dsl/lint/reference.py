"""The reference of every diagnostic code, as Markdown (`docs/diagnostics.md` is generated from it).

The texts live in `diagnostics.codes.DOCS`: check and style rules register their docstrings when
their modules are imported (which this module does), the other codes' texts are in
`diagnostics.texts`.
"""

from __future__ import annotations

import re

import thinknet_dsl.check
import thinknet_dsl.diagnostics.texts
import thinknet_dsl.lint  # noqa: F401  (registers the style rules' and the suppressions' docs)
from thinknet_dsl.diagnostics.codes import CODES, DOCS


def explain(code: str) -> str:
    """One code's reference: heading, summary and its sections (headings one level down)."""
    meta = CODES[code]
    body = re.sub(r"^## ", "#### ", DOCS.get(code, ""), flags=re.MULTILINE)
    return f"### {code} `{meta.name}` ({meta.severity.value})\n\n{meta.summary}\n\n{body}".rstrip() + "\n"


_FAMILIES = {
    "TN0": "Input files and imports",
    "TN1": "Syntax",
    "TN2": "Names and types",
    "TN3": "Structure and recursion",
    "TN4": "Problems",
    "TN5": "Examples and tests",
    "TN6": "Style and suppressions (`tnetc lint`)",
    "TN7": "Plan verification (`tnetc verify`)",
    "TN8": "The planning runtime (`tnetc plan`)",
}


def markdown() -> str:
    """The whole reference, grouped by family, in code order."""
    out = [
        "# Diagnostic codes",
        "",
        "Every finding of `tnetc check` has a stable code, a severity, a location and a message;",
        "the help line says how to fix it. This page is generated from the rules' own documentation",
        "(`python -m thinknet_dsl.lint.reference > docs/diagnostics.md`); a test keeps it current.",
        "",
    ]
    for prefix, title in _FAMILIES.items():
        codes = [c for c in sorted(CODES) if c.startswith(prefix)]
        if codes:
            out += [f"## {title}", ""] + [explain(c) for c in codes]
    return "\n".join(out)


if __name__ == "__main__":
    print(markdown(), end="")
