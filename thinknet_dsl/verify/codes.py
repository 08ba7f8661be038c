"""The reference text of the plan-verification codes (TN7xx), in the sections of the check rules' docs."""

from __future__ import annotations

DOCS: dict[str, str] = {
    "TN701": """
        ## What it does
        Runs the plan from the problem's `init` (closed world) and reports the first step whose
        action has a `requires` atom that does not hold, grounded with the step's objects, at
        the atom in the action. The help line shows the true atoms of the same predicate and
        the actions that add them (for a `not` atom: since which step it has been true).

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
        (saying where they stop fitting and what was expected), an action with children, and a
        task without children whose patterns do not allow the empty sequence.
    """,
    "TN707": """
        ## What it does
        For a plan without a tree, parses the flat sequence with the knowledge base as a grammar
        (tasks as nonterminals, their patterns as productions, actions as terminals, object
        parameters unified along the tree) and reports the first step no decomposition of the
        top task can continue with, and which actions, in which tasks, could come there.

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
        must be its parent's `part`. A root that is the problem's `task` line must carry its
        object arguments.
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
}
