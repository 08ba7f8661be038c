"""Style rules TN601-TN606 of `tnetc lint`: naming, descriptions the LLM needs, overlong patterns.

Each rule is one function registered with `@style_rule(CODE)`; its docstring documents the code,
in the sections of the check rules. `tnetc check` does not run them.
"""

from __future__ import annotations

import re
from collections.abc import Iterator

from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.diagnostics.rules import Rules
from thinknet_dsl.model import ir, patterns

#: Every style rule, in registration order (`@style_rule(CODE)` adds one).
STYLE: Rules[ir.KnowledgeBase] = Rules()
style_rule = STYLE.rule

#: The most task words a sequence pattern may allow before TN606 calls it overlong.
MAX_PATTERN_WORDS = 12

_TASK_WORD = re.compile(r"[A-Z](?:[A-Za-z0-9]*|[A-Z0-9_]*)")
_SNAKE = re.compile(r"[a-z][a-z0-9]*(?:_[a-z0-9]+)*")


def style(kb: ir.KnowledgeBase) -> list[Diagnostic]:
    """Every style rule's findings for `kb`, sorted."""
    return STYLE.findings(kb)


def _words(kb: ir.KnowledgeBase) -> list[ir.TaskWord]:
    return [*kb.actions.values(), *kb.tasks.values()]


def pascal_case(name: str) -> str:
    """`pick_part` -> `PickPart`, `pickPart` -> `PickPart`."""
    return "".join(part[:1].upper() + part[1:] for part in name.split("_") if part)


def snake_case(name: str) -> str:
    """`PickPart` -> `pick_part`, `Part2` -> `part2`, `__x` -> `x`."""
    spaced = re.sub(r"(?<=[a-z0-9])(?=[A-Z])|(?<=[A-Z])(?=[A-Z][a-z])", "_", name)
    return "_".join(part for part in spaced.lower().split("_") if part)


@style_rule("TN601")
def task_word_naming(kb: ir.KnowledgeBase) -> Iterator[Diagnostic]:
    """A task word's name is neither PascalCase nor ALL-CAPS.

    ## What it does
    Checks that every action and task is named in PascalCase (`PickPart`) or, like the paper's
    top-level `LOAD`, in capitals (digits and, in capitals, underscores allowed).

    ## Why is this bad?
    Task words are what the LLM writes in its replies; one convention sets them apart from the
    snake_case parameters, objects and predicates around them in a prompt and in a plan.

    ## Example
    ```tnet
    action pick_part(p: part "the part to take") { skill arm.pick(p) }
    ```

    ## Use instead
    ```tnet
    action PickPart(p: part "the part to take") { skill arm.pick(p) }
    ```
    """
    for word in _words(kb):
        if not _TASK_WORD.fullmatch(word.name):
            yield Diagnostic(
                "TN601",
                f"{word.kind} `{word.name}` is named neither in PascalCase nor in capitals",
                word.span,
                help=f"rename it `{pascal_case(word.name)}`, and its uses",
            )


def _snake_names(kb: ir.KnowledgeBase) -> Iterator[tuple[str, str, ir.Span | None]]:
    """What must be snake_case: its name, what it is (`parameter `p` of `Pick``), its span."""
    named: list[tuple[str, ir.Node]] = [
        ("domain", kb.domain),
        *(("type", node) for node in kb.types.values()),
        *(("predicate", node) for node in kb.predicates.values()),
        *(("constant", node) for node in kb.constants.values()),
        *(("planner", node) for node in kb.planners.values()),
        *(("robot", node) for node in kb.robots.values()),
        *(("problem", node) for node in kb.problems.values()),
        *(("example", node) for node in kb.examples),
        *(("test", node) for node in kb.tests.values()),
    ]
    for kind, node in named:
        yield node.name, f"{kind} `{node.name}`", node.span
    for owner in [*kb.predicates.values(), *_words(kb)]:
        yield from ((p.name, f"parameter `{p.name}` of `{owner.name}`", p.span) for p in owner.params)
    for problem in kb.problems.values():
        own = (o for o in problem.objects if not o.constant)
        yield from ((o.name, f"object `{o.name}` of `{problem.name}`", o.span) for o in own)


@style_rule("TN602")
def snake_case_naming(kb: ir.KnowledgeBase) -> Iterator[Diagnostic]:
    """A type, predicate, parameter, object or entity name is not snake_case.

    ## What it does
    Checks that the domain, types, predicates, constants, parameters, planners, robots, problems,
    their objects, examples and tests are named in snake_case: lower-case words joined by `_`.

    ## Why is this bad?
    snake_case names read as the things and facts of the world, PascalCase ones as the task
    words the LLM may write; mixing the two makes prompts and plans harder to read.

    ## Example
    ```tnet
    type Part
    predicate HandEmpty
    ```

    ## Use instead
    ```tnet
    type part
    predicate hand_empty
    ```
    """
    for name, what, span in _snake_names(kb):
        if name and not _SNAKE.fullmatch(name):
            yield Diagnostic(
                "TN602",
                f"{what} is not snake_case",
                span,
                help=f"rename it `{snake_case(name)}`, and its uses",
            )


@style_rule("TN603")
def missing_task_doc(kb: ir.KnowledgeBase) -> Iterator[Diagnostic]:
    """A task has no doc text, so its prompt has no introduction.

    ## What it does
    Reports a `task` without a `///` doc comment or a leading string.

    ## Why is this bad?
    A task's doc text is the introduction of its Think_Net prompt: without it the LLM learns
    what the task means from its name alone.

    ## Example
    ```tnet
    task Tidy(p: part "the part to put away") { subtasks Stow; sequence Stow(p) }
    ```

    ## Use instead
    ```tnet
    /// Put one part back where it is kept.
    task Tidy(p: part "the part to put away") { subtasks Stow; sequence Stow(p) }
    ```
    """
    for task in kb.tasks.values():
        if not task.doc.strip():
            yield Diagnostic(
                "TN603",
                f"task `{task.name}` has no doc text, so its prompt has no introduction",
                task.span,
                help="say what the task means in a `///` doc comment above it",
            )


@style_rule("TN604")
def missing_parameter_description(kb: ir.KnowledgeBase) -> Iterator[Diagnostic]:
    """A task word's parameter has no description for the LLM.

    ## What it does
    Reports a parameter of an action or a task without a description string.

    ## Why is this bad?
    The LLM fills in task words' parameters; the prompt shows each parameter's type and
    description, and a type alone (`<text>`) rarely says what value is wanted.

    ## Example
    ```tnet
    action PlacePart(p: part, plan: text) { skill arm.place(p, plan) }
    ```

    ## Use instead
    ```tnet
    action PlacePart(p: part "the part in the gripper", plan: text "where and how to mount it") {
      skill arm.place(p, plan)
    }
    ```
    """
    for word in _words(kb):
        for param in word.params:
            if not param.description.strip():
                yield Diagnostic(
                    "TN604",
                    f"parameter `{param.name}` of `{word.name}` has no description: the LLM sees only `<{param.type}>`",
                    param.span,
                    help=f'describe it after its type: `{param.name}: {param.type} "..."`',
                )


@style_rule("TN605")
def missing_subtask_description(kb: ir.KnowledgeBase) -> Iterator[Diagnostic]:
    """A subtask has no description in its task and no doc of its own.

    ## What it does
    Reports an entry of a task's `subtasks` that has no description string when the word it
    names has no doc text either.

    ## Why is this bad?
    The prompt lists each possible subtask with its description (the entry's, else the word's
    doc text); with neither, the LLM must guess when to choose it.

    ## Example
    ```tnet
    action Shelve(p: part "the part to shelve") { skill arm.shelve(p) }
    /// Put one part back where it is kept.
    task Tidy(p: part "the part to put away") { subtasks Shelve; sequence Shelve(p) }
    ```

    ## Use instead
    ```tnet
    /// Put a part on its shelf.
    action Shelve(p: part "the part to shelve") { skill arm.shelve(p) }
    /// Put one part back where it is kept.
    task Tidy(p: part "the part to put away") { subtasks Shelve "when it has a shelf"; sequence Shelve(p) }
    ```
    """
    for task in kb.tasks.values():
        for subtask in task.subtasks:
            word = kb.task_word(subtask.name)
            if word is not None and not (subtask.description or "").strip() and not word.doc.strip():
                yield Diagnostic(
                    "TN605",
                    f"subtask `{subtask.name}` of `{task.name}` has no description, and `{subtask.name}` no doc text",
                    subtask.span,
                    help=f'describe it after its name (`{subtask.name} "..."`) or give `{subtask.name}` a doc comment',
                )


@style_rule("TN606")
def overlong_pattern(kb: ir.KnowledgeBase) -> Iterator[Diagnostic]:
    """A sequence pattern allows replies of more than 12 task words.

    ## What it does
    Reports a `sequence` pattern whose longest fitting sequence has more than 12 task words
    (unbounded repetitions such as `*` are not counted).

    ## Why is this bad?
    The Think_Net paper found that long outputs degrade the LLM's plans; a task that may expand
    into many steps at once is better split into subtasks, or made recursive with an `until`.

    ## Example
    ```tnet
    task Mount(p: part "the part") { subtasks Turn; sequence Turn(p){1,20} }
    ```

    ## Use instead
    ```tnet
    task Mount(p: part "the part") {
      subtasks Mount, Turn
      sequence Turn(p){1,6} | Mount(p){2,3}
      until    "one turn is left"
    }
    ```
    """
    for task in kb.tasks.values():
        for pattern in task.sequences:
            _, longest = patterns.length_bounds([pattern])
            if longest is not None and longest > MAX_PATTERN_WORDS:
                yield Diagnostic(
                    "TN606",
                    f"a sequence of `{task.name}` allows {longest} task words, more than {MAX_PATTERN_WORDS}",
                    pattern.span,
                    help="split it into subtasks, or make the task recursive with an `until` rule",
                )
