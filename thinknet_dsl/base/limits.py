"""The bounds on what one `.tnet` file may ask of tnetc, in one place.

`tnetc lint` runs on knowledge bases from pull requests, so a small hostile file must not cost
unbounded time or memory nor crash a command: each bound below is reported as a located error
(its code in brackets), never a traceback, and is far above what a real knowledge base needs. To
change one, edit it here; the compile cache keys on tnetc's own files, so cached results follow.
The size of a file read from disk is bounded separately (`TNETC_MAX_FILE_BYTES`, see `fileio`).
"""

from __future__ import annotations

#: The deepest nesting of brackets `(` `[` `{` (patterns, lists, parameter types, bodies) [TN107].
MAX_NESTING = 64
#: The longest string literal, in characters, its quotes included [TN108].
MAX_STRING_CHARS = 1_000_000
#: The most digits a number literal may have [TN109].
MAX_NUMBER_DIGITS = 100
#: The most objects one counted declaration (`screw: part[N]`) may declare [TN406].
MAX_COUNTED_OBJECTS = 10_000
#: The most objects one problem may declare, the counted ones included [TN406].
MAX_PROBLEM_OBJECTS = 50_000
#: The most tokens (comments included) one file may have, about 30 times the largest example [TN111].
MAX_TOKENS = 100_000
#: The most syntax errors reported in one file; the parser stops after them [TN110].
MAX_SYNTAX_ERRORS = 100
