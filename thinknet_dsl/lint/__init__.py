"""`tnetc lint`: the check rules and the style rules over files and folders, for people and CI.

`discover` finds the files, `config` reads `[tool.tnetc]`, `engine` runs the rules and applies
`suppress`ion comments; `sarif` and `github` render for CI; `command` holds the click commands.
"""

from __future__ import annotations

import textwrap

from thinknet_dsl.lint.style import STYLE_DOCS
from thinknet_dsl.lint.suppress import DOC, UNUSED

#: The reference text of the lint codes (TN6xx), in the sections of the check rules' docs.
DOCS: dict[str, str] = {
    UNUSED: textwrap.dedent(DOC).strip(),
    **{code: doc.partition("\n")[2].strip() for code, doc in STYLE_DOCS.items()},
}
