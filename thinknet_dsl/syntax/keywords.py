"""The words that start a top-level declaration, in the order of the grammar's `_decl` rule.

The parser cuts a file into declarations at them, the formatter keeps comments beside them, the
Pygments lexer and the language server's completion know them. `tests/test_editors.py` holds
this list, the grammar and the Vim and TextMate files to one another.
"""

from __future__ import annotations

import re

DECLARATIONS = (
    "domain",
    "import",
    "type",
    "predicate",
    "constant",
    "action",
    "task",
    "manager",
    "planner",
    "robot",
    "problem",
    "example",
    "test",
)
#: The declarations that give something a name of their own: all but `domain` (a title),
#: `import` (a path) and `manager` (names task words).
NAMING = tuple(word for word in DECLARATIONS if word not in {"domain", "import", "manager"})
#: A declaration's keyword at the start of a line.
DECLARATION_LINE = re.compile(rf"^(?:{'|'.join(DECLARATIONS)})\b", re.MULTILINE)
