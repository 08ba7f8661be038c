"""The one home of diagnostic codes: the table (`CODES`) and every code's reference text (`DOCS`).

A code has a stable id, a short name, a default severity and a one-line summary; codes are never
reused. `DOCS` holds each code's longer reference, in the sections of docs/diagnostics.md: the
texts of `texts` (input, syntax, verification, runtime), and those rules register with their
docstrings (`rules.Rules`). `thinknet_dsl.lint.reference` renders them.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from thinknet_dsl.base import limits


class Severity(StrEnum):
    ERROR = "error"
    WARNING = "warning"
    INFO = "info"

    @property
    def rank(self) -> int:
        return {"error": 2, "warning": 1, "info": 0}[self.value]


@dataclass(frozen=True)
class Code:
    """A diagnostic code: its stable id, short name, default severity and explanation."""

    id: str
    name: str
    severity: Severity
    summary: str


def _codes(*rows: tuple[str, str, Severity, str]) -> dict[str, Code]:
    return {row[0]: Code(*row) for row in rows}


E, W = Severity.ERROR, Severity.WARNING

#: The one table of codes. Families: TN0 input, TN1 syntax, TN2 names and types,
#: TN3 structure and recursion, TN4 problems, TN5 examples and tests, TN6 style (`tnetc lint`),
#: TN7 plan verification.
CODES: dict[str, Code] = _codes(
    ("TN001", "unreadable-file", E, "A file cannot be read or is not UTF-8 text."),
    ("TN002", "import-not-found", E, "An `import` names a file that does not exist."),
    ("TN003", "import-cycle", E, "Files import each other in a cycle."),
    ("TN004", "import-outside-project", E, "An `import` names a file outside the project root, or not a `.tnet` file."),
    ("TN005", "unsafe-template-name", E, "A `template` name could reach outside the templates folder."),
    ("TN006", "unknown-kb-type", W, "An imported parameter type has no .tnet equivalent; `text` is used."),
    ("TN007", "invalid-kb-json", E, "The imported JSON does not have the knowledge-base shape."),
    ("TN101", "syntax-error", E, "The parser met a token it did not expect."),
    ("TN102", "invalid-character", E, "A character that cannot start any token."),
    ("TN103", "unterminated-string", E, "A string literal has no closing quote."),
    ("TN104", "duplicate-statement", E, "A statement that may appear once appears twice."),
    ("TN105", "misplaced-statement", E, "A statement that does not belong in this block."),
    ("TN106", "invalid-escape", W, "A string contains an unknown or lone-surrogate escape sequence."),
    ("TN107", "nesting-too-deep", E, f"Brackets nest deeper than {limits.MAX_NESTING} levels."),
    ("TN108", "string-too-long", E, f"A string literal is longer than {limits.MAX_STRING_CHARS:,} characters."),
    ("TN109", "number-too-long", E, f"A number literal has more than {limits.MAX_NUMBER_DIGITS} digits."),
    ("TN110", "too-many-errors", E, f"Over {limits.MAX_SYNTAX_ERRORS} syntax errors in a file; the rest is not read."),
    ("TN111", "file-too-long", E, f"A file has over {limits.MAX_TOKENS:,} tokens; it is not read."),
    ("TN201", "undefined-task-word", E, "A name is used as a task word but never declared."),
    ("TN202", "undefined-type", E, "A type is used but never declared, or is malformed."),
    ("TN203", "undefined-predicate", E, "A predicate is used but never declared."),
    ("TN204", "undefined-parameter", E, "A name is not a parameter of the enclosing word."),
    ("TN205", "duplicate-definition", E, "A name is declared twice in the same namespace."),
    ("TN206", "wrong-arity", E, "A call or atom has the wrong number of arguments."),
    ("TN207", "type-mismatch", E, "An argument's type does not fit its parameter's."),
    ("TN208", "unknown-argument", E, "A keyword argument names no parameter, or repeats one."),
    ("TN209", "type-cycle", E, "Types inherit from each other in a cycle."),
    ("TN211", "reserved-name", E, "A declaration uses a built-in type's name."),
    ("TN212", "constant-clash", E, "A parameter or a problem's object has the name of a domain constant."),
    ("TN301", "subtask-not-listed", E, "A sequence uses a word not in the task's `subtasks`."),
    ("TN302", "unproductive-task", E, "A task can never bottom out in executable actions."),
    ("TN303", "recursion-without-until", W, "A recursive task has no `until` rule."),
    ("TN304", "unreachable-task-word", W, "A task word cannot be reached from a manager."),
    ("TN305", "task-without-sequence", E, "A task has no `sequence`, so it cannot expand."),
    ("TN306", "unused-subtask", W, "A listed subtask appears in no sequence."),
    ("TN307", "no-manager", W, "The knowledge base declares no `manager`."),
    ("TN308", "unused-parameter", W, "An object parameter is used nowhere."),
    ("TN309", "unused-predicate", W, "A predicate is used in no condition, effect or state."),
    ("TN310", "inert-action", W, "An action changes nothing and no task uses it."),
    ("TN311", "invalid-repetition", E, "A repetition's bounds are empty or reversed, or a pattern is too large."),
    ("TN312", "action-expected", E, "A name that must be an action is a task."),
    ("TN313", "task-expected", E, "A name that must be a task is an action."),
    ("TN314", "planner-overlap", E, "A task word belongs to two planners."),
    ("TN315", "unused-clarify", E, "A `clarify` names no parameter of its task."),
    ("TN316", "empty-pattern", E, "A sequence pattern can only match the empty sequence."),
    ("TN401", "undefined-object", E, "A state atom or call names an undeclared object."),
    ("TN402", "duplicate-object", E, "An object name or alias is declared twice."),
    ("TN403", "invalid-count", E, "An object count must be at least 1."),
    ("TN404", "empty-goal", W, "A problem declares no goal."),
    ("TN405", "text-in-state", E, "A predicate parameter must have an object type."),
    ("TN406", "too-many-objects", E, "A counted object or a problem declares more objects than tnetc handles."),
    ("TN501", "example-breaks-pattern", E, "An example's output fits none of its task's sequences."),
    ("TN502", "example-bad-input", E, "An example's input does not fit the task's parameters."),
    ("TN503", "example-bad-argument", E, "An example's output step is not a subtask or has a bad argument."),
    ("TN504", "test-bad-reference", E, "A test refers to something that does not exist."),
    ("TN600", "unused-suppression", W, "A `// tnet: ignore[...]` comment suppresses nothing, or is malformed."),
    ("TN601", "task-word-naming", W, "A task word's name is neither PascalCase nor ALL-CAPS."),
    ("TN602", "snake-case-naming", W, "A type, predicate, parameter, object or entity name is not snake_case."),
    ("TN603", "missing-task-doc", W, "A task has no doc text, so its prompt has no introduction."),
    ("TN604", "missing-parameter-description", W, "A task word's parameter has no description for the LLM."),
    ("TN605", "missing-subtask-description", W, "A subtask has no description in its task and no doc of its own."),
    ("TN606", "overlong-pattern", Severity.INFO, "A sequence pattern allows replies of more than 12 task words."),
    ("TN701", "step-not-executable", E, "A plan step's action has a precondition that does not hold."),
    ("TN702", "unknown-action", E, "A plan step names no action (a task is not executable); a node no task word."),
    ("TN703", "unknown-object", E, "A plan names an object the problem does not have, or an ambiguous alias."),
    ("TN704", "bad-step-parameter", E, "A step or node gives an unknown parameter, omits one, or a wrong type."),
    ("TN705", "goal-not-reached", E, "A goal of the problem does not hold after the plan's last step."),
    ("TN706", "tree-breaks-pattern", E, "A tree node's children fit none of its task's sequence patterns."),
    ("TN707", "no-decomposition", E, "No decomposition of the top task yields the plan's flat sequence."),
    ("TN708", "invalid-plan-file", E, "A plan or run file cannot be read, is not JSON, or has a wrong shape."),
    ("TN709", "binding-mismatch", E, "A node's argument differs from the value its parent's pattern binds it to."),
    ("TN710", "alias-resolved", Severity.INFO, "A plan names an object by one of its aliases; the object is meant."),
    ("TN711", "tree-sequence-mismatch", E, "A run file's tree leaves do not spell its `subtask_sequence`."),
    ("TN712", "validators-disagree", E, "tnetc and unified-planning judge a plan differently (an internal error)."),
    ("TN713", "copied-placeholder", E, "A reply gives a placeholder or marker copied from the prompt as a value."),
    ("TN801", "no-capable-robot", E, "No declared robot can perform a step of the plan."),
)


#: Each code's reference text (its sections, without the summary), wherever it is written.
DOCS: dict[str, str] = {}


def document(code: str, text: str) -> None:
    """Record `text` as the reference of `code`, a code of the table."""
    if code not in CODES:
        raise KeyError(f"{code} is not in the table of codes")
    DOCS[code] = text.strip()
