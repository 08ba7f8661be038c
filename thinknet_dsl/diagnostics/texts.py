"""The reference texts of the codes no rule function documents: those the parser, the loader and
the importer emit (TN0xx, TN1xx, two TN2xx), plan verification's (TN7xx) and the runtime's (TN8xx).

Each is recorded in `codes.DOCS` when this module is imported, in the sections of the rules' docs.
"""

from __future__ import annotations

import textwrap

from thinknet_dsl.diagnostics.codes import document

_TEXTS: dict[str, str] = {
    "TN001": """
        ## What it does
        Reports a file that cannot be read, holds binary data (a NUL byte) or is not UTF-8; and a
        root file tnetc will not read: not a regular file (a FIFO, a device), larger than the size
        limit (`TNETC_MAX_FILE_BYTES`, 8 MiB by default), or, by its real path, outside the project
        root or not a `.tnet` file (see TN004).

        ## Why is this bad?
        Nothing in it can be checked or compiled.

        ## Use instead
        Save `.tnet` files as UTF-8 text (a byte-order mark is accepted).
    """,
    "TN002": """
        ## What it does
        Reports an `import` whose file does not exist or cannot be read: a path no file can have
        (a NUL character), a folder, a FIFO or a device (refused at once, never waited on), or a
        file larger than the size limit (`TNETC_MAX_FILE_BYTES`, 8 MiB by default).

        ## Example
        ```tnet
        import "lib/comon.tnet"
        ```

        ## Use instead
        ```tnet
        import "lib/common.tnet"   // relative to the importing file
        ```
    """,
    "TN004": """
        ## What it does
        Reports an `import` of a file outside the project root, or of a file that is not a `.tnet`
        file; the file is not read. Symbolic links are followed first: a link inside the project to
        a file outside it is refused too. The project root is the nearest folder, from the root
        file's own folder upward, that holds `tnet.toml`, `pyproject.toml` or `.git`, else the root
        file's folder; `--root DIR` sets it instead.

        ## Why is this bad?
        A knowledge base is often someone else's input (`tnetc lint` on a pull request): an import
        of `/etc/passwd` or `../../.git-credentials` would put that file's text into messages,
        logs and prompts.

        ## Example
        ```tnet
        import "../../shared/common.tnet"
        ```

        ## Use instead
        ```tnet
        import "shared/common.tnet"   // inside the project (or run with --root ../..)
        ```
    """,
    "TN005": """
        ## What it does
        Reports a `template` name of a `manager` or `planner` that could name a file outside the
        templates folders: one with a `..` part, a leading `/`, a backslash or a drive letter.
        `tnetc compile` and `tnetc plan` refuse such a name too.

        ## Why is this bad?
        The template's text goes into the prompts, the run files and the model's input: a name
        such as `../../secret` would send any file there.

        ## Example
        ```tnet
        manager Build { template "../../prompts/boss.j2" }
        ```

        ## Use instead
        ```tnet
        manager Build { template "prompts/boss.j2" }   // inside the --templates folder
        ```
    """,
    "TN003": """
        ## What it does
        Reports files that import each other, directly or through others, naming the chain.

        ## Why is this bad?
        The declarations of a cycle have no order in which each file sees what it uses.

        ## Use instead
        Move what both files need into a third file that both import.
    """,
    "TN006": """
        ## What it does
        `tnetc import` met a parameter type of the paper's format with no `.tnet` equivalent
        (the format knows `str`, `int`, `float`, `bool` and `List[...]`).

        ## Use instead
        The parameter is imported as `text`; give it the right type in the `.tnet` file.
    """,
    "TN007": """
        ## What it does
        `tnetc import` read JSON that is invalid or not in the knowledge-base shape; the
        message names the JSON path (e.g. `$.PlanAssembly.rules.possible_subtasks[2]`).

        ## Use instead
        Fix the named value; the paper's own example inputs often need their JSON repaired.
    """,
    "TN101": """
        ## What it does
        The parser met a token it did not expect; the help line lists what it expected there.
        After an error the parser resumes at the next top-level declaration, so every broken
        declaration is reported once.

        ## Example
        ```tnet
        action PickPart(p: part {
        ```

        ## Use instead
        ```tnet
        action PickPart(p: part) {
        ```
    """,
    "TN102": """
        ## What it does
        Reports a character that cannot start any token, such as `$` or a stray control character.
    """,
    "TN103": """
        ## What it does
        Reports a `"` string that is not closed on its line.

        ## Use instead
        Close it, or write text over several lines as a `\"\"\"` string.
    """,
    "TN104": """
        ## What it does
        Reports a statement that may appear once in its block, such as `until`, `skill`,
        `describe`, `model`, `template` or `input`, written twice.
    """,
    "TN105": """
        ## What it does
        Reports a statement in a block it does not belong to, such as `can` in a planner or
        `model` in a robot; the help line lists what the block takes.
    """,
    "TN106": """
        ## What it does
        Warns about an unknown escape sequence in a string, such as `\\q`, or a `\\uXXXX` escape
        of half a surrogate pair (`\\ud83d`), which is no character; either is kept as written.

        ## Use instead
        Write `\\\\` for a backslash; the escapes are `\\" \\\\ \\n \\t \\r \\0 \\/ \\uXXXX`;
        write a character beyond `\\uFFFF` itself (`🙂`), not as two escapes.
    """,
    "TN107": """
        ## What it does
        Reports brackets nested deeper than 64 levels (`MAX_NESTING` in `thinknet_dsl/base/limits.py`):
        `(` of patterns, calls and parameters, `[` of lists and list types, `{` of bodies, all
        counted together. The error is at the first bracket past the limit; the declaration that
        holds it is left out.

        ## Why is this bad?
        No knowledge base needs it, and the checks, the formatter and the JSON output walk nested
        values recursively: 5,000 nested lists would exhaust the stack.

        ## Example
        ```tnet
        task Tidy { subtasks Pick; sequence ((((Pick)*)*)*)* }   // and so on, 65 levels deep
        ```

        ## Use instead
        ```tnet
        task Tidy { subtasks Pick; sequence Pick* }   // give a deep part a task of its own
        ```
    """,
    "TN108": """
        ## What it does
        Reports a string literal longer than 1,000,000 characters, its quotes included
        (`MAX_STRING_CHARS` in `thinknet_dsl/base/limits.py`). The declaration that holds it is left out.

        ## Why is this bad?
        Strings are descriptions, rules and prompts: each is copied into prompts, reply schemas
        and run files, so a 10 MB string costs gigabytes of memory. No model reads that much.

        ## Example
        ```tnet
        domain kitchen "Put the dishes away. ..."   // a million characters more
        ```

        ## Use instead
        ```tnet
        domain kitchen "Put the dishes away."
        ```
    """,
    "TN109": """
        ## What it does
        Reports a number literal with more than 100 digits (`MAX_NUMBER_DIGITS` in
        `thinknet_dsl/base/limits.py`). The declaration that holds it is left out.

        ## Why is this bad?
        No count, bound or property needs it, and Python refuses to read an integer of more than
        4,300 digits.

        ## Example
        ```tnet
        robot arm { limit payload 1200000000000000000000000000000000000000 }   // and 70 digits more
        ```

        ## Use instead
        ```tnet
        robot arm { limit payload 12 }   // kilograms
        ```
    """,
    "TN110": """
        ## What it does
        After 100 syntax errors in a file (`MAX_SYNTAX_ERRORS` in `thinknet_dsl/base/limits.py`),
        reports where the parser stopped: the rest of the file is not read, and the names it
        seems to declare are not reported as undefined where they are used.

        ## Why is this bad?
        A file with that many errors is seldom `.tnet` text at all (an import of the wrong
        file); reporting every error would bury the first ones, which matter.

        ## Use instead
        Fix the first errors, or `import` the right file.
    """,
    "TN111": """
        ## What it does
        Reports the first token past 100,000 in a file, comments included (`MAX_TOKENS` in
        `thinknet_dsl/base/limits.py`, about 30 times the largest example knowledge base). Nothing the
        file declares is used, its names are not reported as undefined where they are used, and
        `tnetc lint` reads no suppression comment from it.

        ## Why is this bad?
        Parsing takes time and the declarations take memory in proportion to the tokens: a file
        of the size tnetc reads (8 MiB) could otherwise take minutes and gigabytes.

        ## Use instead
        Split the knowledge base into files that `import` each other.
    """,
    "TN205": """
        ## What it does
        Reports a name declared twice in one namespace (types, predicates, task words — actions
        and tasks share one —, planners, robots, problems, examples, tests), also across imported
        files. The first declaration wins; the message says where it is. A variable of an
        action's `forall` is reported so too when the action has a parameter of its name or the
        `forall` binds it twice.
    """,
    "TN211": """
        ## What it does
        Reports a `type` named like a built-in type: `text`, `int`, `float`, `bool` or `list`.
    """,
    "TN801": """
        ## What it does
        The Allocator of `tnetc plan` found a step that no declared robot lists in its `can`
        statement. (A knowledge base without any `robot` is not allocated.)

        ## Example
        ```tnet
        robot arm { can PickPart }
        ```

        ## Use instead
        ```tnet
        robot arm { can PickPart, PlacePart }
        ```
    """,
    "TN701": """
        ## What it does
        Runs the plan from the problem's `init` (closed world) and reports the first step whose
        action has a `requires` atom that does not hold, grounded with the step's objects, at
        the atom in the action. The help line shows the true atoms of the same predicate and
        the actions that add them (for a `not` atom: since which step it has been true). An
        `a = b` or `a != b` that the step's objects break is reported so too, with the objects
        its two sides are bound to, and a `forall` with the first objects of the problem for
        which its condition does not hold (and why, as for an atom).

        ## Why is this bad?
        The robot would try an action whose preconditions are not met; later steps are not run.

        ## Use instead
        Add the missing step before it (often a dropped one), or restore the order of two steps.
    """,
    "TN702": """
        ## What it does
        Reports a plan step that names no action, or names a task (tasks are decomposed, never
        executed), and a tree node that names no task word. An unknown name gets a suggestion.

        ## Use instead
        Write the actions the task decomposes into, or fix the spelling.
    """,
    "TN703": """
        ## What it does
        Reports an object parameter whose value is no object of the problem: neither an object's
        name (`bowl_2` for `bowl: bowl[3]`) nor an alias of one, nor another spelling of either
        (case, blanks, `_`, `-` and `[n]` do not matter: `"Bowl 2"` is `bowl_2`). Counts are
        enforced: the name, a plural or an alias of a counted declaration stands for several
        objects and is refused, and so is a copy beyond the count (`bowl 4`), with the copies
        there are.

        ## Use instead
        Name one object of the problem; the help line suggests the closest one.
    """,
    "TN704": """
        ## What it does
        Reports a step or node that gives a parameter its word does not have, leaves out an
        object parameter without a default, or gives a value of the wrong type (an object whose
        type does not fit, a number for `text`). Text, number and list parameters may be left
        out: a planner's plan never carries them.
    """,
    "TN705": """
        ## What it does
        Reports each `goal` atom of the problem that does not hold once every step has run, at
        the atom in the problem, with the true atoms of its predicate and the actions that add it.
    """,
    "TN706": """
        ## What it does
        Reports a tree node whose children's words fit none of its task's `sequence` patterns
        (saying where they stop fitting and what was expected), an action with children, a
        task without children whose patterns do not allow the empty sequence, and, for a problem
        of several `task` lines, roots that do not spell its lines word by word, in order.
    """,
    "TN707": """
        ## What it does
        For a plan without a tree, parses the flat sequence with the knowledge base as a grammar
        (tasks as nonterminals, their patterns as productions, actions as terminals, object
        parameters unified along the tree) and reports the first step no decomposition of the
        top task (or of a problem's several `task` lines, in order) can continue with, and which
        actions, in which tasks, could come there.

        ## Why is this bad?
        The plan may run, but no planner following the task hierarchy would produce it.
    """,
    "TN708": """
        ## What it does
        Reports a plan or run file that cannot be read, is not JSON (at its line and column) or
        does not have the shape of a plan or run file (at the JSON path of the wrong value).

        ## Use instead
        `{"subtask_sequence": [{"action": ..., "parameters": {...}}]}`, or a `tree` of
        `{"task": ..., "parameters": {...}, "children": [...]}` nodes (see docs/verify.md).
    """,
    "TN709": """
        ## What it does
        Reports a tree node whose argument differs from the value its parent's pattern binds it
        to: under `sequence IdentifyPart(part) PickPart(part)`, the child `PickPart`'s `part`
        must be its parent's `part`. A root that is one of the problem's `task` lines (the
        one root of one line, the i-th root of several) must carry its object arguments.
    """,
    "TN710": """
        ## What it does
        Notes that a plan names an object other than by its own name: by an alias (`"lead wire"`
        for `wire`) or another spelling (`"Bowl 2"` or `bowl[2]` for `bowl_2`); the object is
        used, and nothing is wrong.
    """,
    "TN711": """
        ## What it does
        Reports a run file whose `subtask_sequence` differs from the leaves of its `tree`: the
        first step where they part, or the difference in length.
    """,
    "TN712": """
        ## What it does
        tnetc's own STRIPS run and unified-planning's `SequentialPlanValidator` disagree about a
        plan (valid or not, or the first step that cannot run). This is an internal error of
        tnetc or of its planning backend, never of the plan: please report it with the plan.
    """,
    "TN713": """
        ## What it does
        Reports a parameter value of an LLM's reply that is a placeholder or marker copied from
        the prompt instead of a value: a compile-time placeholder (`"<text>"`, `"<part> the part
        to take"`) or a marker of the prompt's filled example (`"«text»"`, or anything written
        wholly in `«...»`), also as an item of a list. The reply is refused and the repair prompt
        says which value was copied.

        ## Why is this bad?
        A small model copies the output format's example verbatim; a placeholder is well-formed
        JSON of the right type, so without this check it would become a child node's parameter.

        ## Use instead
        Write the value itself: your own words for a `text`, one object's name for an object.
    """,
}

for _code, _text in _TEXTS.items():
    document(_code, textwrap.dedent(_text))
