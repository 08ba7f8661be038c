"""`tnetc lint`: the check rules and the style rules over files and folders, for people and CI.

`discover` finds the files, `config` reads `[tool.tnetc]`, `engine` runs the rules and applies
`suppress`ion comments; `sarif` and `github` render for CI; `reference` renders every code's
documentation; `command` holds the click commands.
"""

from __future__ import annotations

from thinknet_dsl.diagnostics.codes import DOCS as _ALL_DOCS
from thinknet_dsl.lint.style import STYLE
from thinknet_dsl.lint.suppress import UNUSED

#: The reference text of the lint codes (TN6xx).
DOCS: dict[str, str] = {code: _ALL_DOCS[code] for code in (UNUSED, *STYLE.codes)}
