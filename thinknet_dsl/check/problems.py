"""Rules TN4xx and TN5xx: problems, examples and tests."""

from __future__ import annotations

from collections.abc import Iterator

from thinknet_dsl.base import limits
from thinknet_dsl.check.context import Context, Scope, object_scope, rule, span_of
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.model import ir
from thinknet_dsl.model.calls import bind_arguments
from thinknet_dsl.model.types import literal_fits, literal_kind


def _object_help(ctx: Context, name: str, scope: Scope) -> str | None:
    if name in scope.counted:
        count = scope.counted[name][0]
        return f"`{name}` declares {count} objects: name one of them, `{name}[1]` to `{name}[{count}]`"
    return ctx.suggest(name, scope.names(), "declare it in the problem's `objects`")


@rule("TN401")
def undefined_object(ctx: Context) -> Iterator[Diagnostic]:
    """A state atom or call names an object the problem does not declare.

    ## What it does
    Checks that every argument of a problem's `init` and `goal` atoms and every name
    passed in its `task` line is one of its objects. A counted object `screw: part[4]`
    declares `screw[1]` to `screw[4]` (also written `screw_1` to `screw_4`).

    ## Why is this bad?
    The planner can only ground declared objects; an unknown name is usually a typo or
    an object counted but named without its index.

    ## Example
    ```tnet
    problem lunch { objects { cup: part }; goal { holding(cups) } }
    ```

    ## Use instead
    ```tnet
    problem lunch { objects { cup: part }; goal { holding(cup) } }
    ```
    """
    uses: list[tuple[ir.ObjectValue, Scope, str]] = []
    for site in ctx.atom_sites:
        if site.in_problem:
            uses += [(arg, site.scope, site.owner) for arg in site.atom.args]
    for site in ctx.call_sites:
        if site.in_problem:
            uses += [(a.value, site.scope, site.owner) for a in site.call.args if isinstance(a.value, ir.ObjectValue)]
    for value, scope, owner in uses:
        if scope.type_of(value.name) is None:
            yield Diagnostic(
                "TN401",
                f"`{value.name}` is not an object of {owner}",
                value.span,
                help=_object_help(ctx, value.name, scope),
            )


@rule("TN402")
def duplicate_object(ctx: Context) -> Iterator[Diagnostic]:
    """An object name or alias is declared twice.

    ## What it does
    Checks that within a problem every object name (counted ones included: `screw_2` of
    `screw: part[4]`) and every alias is given once, and that no alias is another
    object's name.

    ## Why is this bad?
    Grounding maps each name and alias to one object; a name that stands for two objects
    makes the LLM's references ambiguous.

    ## Example
    ```tnet
    problem kit { objects { rod: part aka "shaft"; shaft: part }; goal { holding(rod) } }
    ```

    ## Use instead
    ```tnet
    problem kit { objects { rod: part aka "drive shaft"; shaft: part }; goal { holding(rod) } }
    ```
    """
    for problem in ctx.kb.problems.values():
        scope = object_scope(problem)
        owner = f"problem `{problem.name}`"
        taken: dict[str, ir.ObjectDecl] = {}
        for decl in problem.objects:
            base = scope.counted_base(decl.name) if decl.count is None else None
            if decl.constant or taken.get(decl.name, decl).constant:
                taken.setdefault(decl.name, decl)
                continue  # a clash with a constant is TN212's
            if decl.name in taken:
                message = f"object `{decl.name}` is declared twice in {owner}"
            elif base is not None:
                message = f"object `{decl.name}` is also one of the counted objects `{base}` in {owner}"
            else:
                taken[decl.name] = decl
                continue
            yield Diagnostic("TN402", message, decl.span, help="rename one of them")
        for decl in problem.objects:
            own: set[str] = set()
            for alias in decl.aliases:
                first = taken.setdefault(alias, decl)
                if alias in own:
                    what = f"given twice to `{decl.name}`"
                elif first is not decl:
                    kind = "the name of object" if alias == first.name else "an alias of"
                    what = f"already {kind} `{first.name}`"
                else:
                    own.add(alias)
                    continue
                yield Diagnostic(
                    "TN402",
                    f'alias "{alias}" of object `{decl.name}` is {what}',
                    decl.span,
                    help="give each alias to one object, once",
                )


@rule("TN403")
def invalid_count(ctx: Context) -> Iterator[Diagnostic]:
    """An object count is below 1.

    ## What it does
    Checks that every counted object (`screw: part[4]`) has a count of at least 1.

    ## Why is this bad?
    `screw: part[0]` declares no object at all, so every reference to it fails.

    ## Example
    ```tnet
    problem kit { objects { screw: part[0] }; goal { holding(screw[1]) } }
    ```

    ## Use instead
    ```tnet
    problem kit { objects { screw: part[4] }; goal { holding(screw[1]) } }
    ```
    """
    for problem in ctx.kb.problems.values():
        for decl in problem.objects:
            if decl.count is not None and decl.count < 1:
                yield Diagnostic(
                    "TN403",
                    f"object `{decl.name}` has count {decl.count}, but a count must be at least 1",
                    decl.span,
                    help=f"write `{decl.type.name}[1]` or more, or drop the count for a single object",
                )


@rule("TN404")
def empty_goal(ctx: Context) -> Iterator[Diagnostic]:
    """A problem declares no goal.

    ## What it does
    Reports problems without any `goal` atom.

    ## Why is this bad?
    Without a goal a symbolic planner has nothing to achieve and a run's success cannot be
    checked.

    ## Example
    ```tnet
    problem lunch { objects { cup: part }; init { holding(cup) } }
    ```

    ## Use instead
    ```tnet
    problem lunch { objects { cup: part }; init { holding(cup) }; goal { not holding(cup) } }
    ```
    """
    for problem in ctx.kb.problems.values():
        if not problem.goal:
            yield Diagnostic(
                "TN404",
                f"problem `{problem.name}` declares no goal",
                problem.span,
                help="add `goal { ... }` with the atoms that must hold at the end",
            )


@rule("TN406")
def too_many_objects(ctx: Context) -> Iterator[Diagnostic]:
    """A counted object or a problem declares more objects than tnetc handles.

    ## What it does
    Checks that a counted object (`screw: part[N]`) declares at most 10,000 objects and a
    problem at most 50,000, its counted ones included (`MAX_COUNTED_OBJECTS` and
    `MAX_PROBLEM_OBJECTS` in `thinknet_dsl/base/limits.py`). The check counts without listing them.

    ## Why is this bad?
    Prompts, reply schemas, PDDL, plans and the simulator list a problem's objects one by one:
    `part[100000000]` would take minutes and gigabytes to compile, and no LLM or planner could
    use it. A command that needs the knowledge base stops at this error instead.

    ## Example
    ```tnet
    problem kit { objects { screw: part[20000] }; goal { holding(screw[1]) } }
    ```

    ## Use instead
    ```tnet
    problem kit { objects { screw: part[200] }; goal { holding(screw[1]) } }
    ```
    """
    for problem in ctx.kb.problems.values():
        total, over = 0, False
        for decl in problem.objects:
            count = 1 if decl.count is None else max(decl.count, 0)
            total += count
            if count > limits.MAX_COUNTED_OBJECTS:
                over = True
                yield Diagnostic(
                    "TN406",
                    f"object `{decl.name}` counts {count:,} objects, over the limit of {limits.MAX_COUNTED_OBJECTS:,}",
                    decl.span,
                    help=f"count at most {limits.MAX_COUNTED_OBJECTS:,}: a problem needs only the objects it uses",
                )
        if total > limits.MAX_PROBLEM_OBJECTS and not over:
            yield Diagnostic(
                "TN406",
                f"problem `{problem.name}` has {total:,} objects, over the limit of {limits.MAX_PROBLEM_OBJECTS:,}",
                problem.span,
                help="split it into smaller problems with only the objects each uses",
            )


def _example_task(ctx: Context, example: ir.Example) -> ir.Task | None:
    return ctx.kb.tasks.get(example.task.name)


@rule("TN502")
def example_bad_input(ctx: Context) -> Iterator[Diagnostic]:
    """An example's input does not fit the task's parameters.

    ## What it does
    Checks that every `input` key of an example is a parameter of its task, that every
    parameter without a default is given, and that each value fits the parameter's type
    (a string may name an object).

    ## Why is this bad?
    Examples are shown to the LLM as few-shot prompts; one whose input does not fit the
    task's signature teaches it the wrong format.

    ## Example
    ```tnet
    task Assemble(guide: text) { subtasks Pick; sequence Pick(_)+ }
    example one for Assemble { input { guides = "two screws" }; output { Pick Pick } }
    ```

    ## Use instead
    ```tnet
    task Assemble(guide: text) { subtasks Pick; sequence Pick(_)+ }
    example one for Assemble { input { guide = "two screws" }; output { Pick Pick } }
    ```
    """
    kb = ctx.kb
    for example in kb.examples:
        task = _example_task(ctx, example)
        if task is None:
            continue
        params = {p.name: p for p in task.params}
        where = f"example `{example.name}`"
        for key, value in example.input.items():
            if key not in params:
                help_ = ctx.suggest(
                    key, params, f"task `{task.name}` takes: {', '.join(f'`{p}`' for p in params) or 'none'}"
                )
                message = f"{where} gives `{key}`, which is not a parameter of task `{task.name}`"
                yield Diagnostic("TN502", message, example.span, help=help_)
            elif not literal_fits(kb, value, params[key].type, names_objects=True):
                expected = params[key].type
                message = f"input `{key}` of {where} is {literal_kind(value)}, but the parameter takes `{expected}`"
                yield Diagnostic("TN502", message, example.span, help=f"give `{key}` a `{expected}` value")
        for param in task.params:
            if param.default is None and param.name not in example.input:
                yield Diagnostic(
                    "TN502",
                    f"{where} gives no `{param.name}`, and the parameter has no default",
                    example.span,
                    help=f"add `{param.name} = ...` to the example's `input`",
                )


def _step_problems(ctx: Context, task: ir.Task, step: ir.Call) -> Iterator[tuple[str, str | None, ir.Node]]:
    """What is wrong with one output step: message, help and the node to point at."""
    subtasks = [s.name for s in task.subtasks]
    if step.name not in subtasks:
        otherwise = f"use one of the subtasks of `{task.name}`: {', '.join(f'`{s}`' for s in subtasks) or 'none'}"
        help_ = ctx.suggest(step.name, subtasks, otherwise)
        yield f"step `{step.name}` is not a subtask of `{task.name}`", help_, step
        return
    callee = ctx.words.get(step.name)
    if callee is None:
        return
    binding = bind_arguments(step.name, callee.params, step.args)
    for _, message, arg in binding.problems:
        yield message, "pass each parameter of the subtask at most once, by position or by name", arg
    params = ctx.params[step.name]
    for name, value in binding.values.items():
        expected = params[name].type
        if isinstance(value, ir.ConstValue) and not literal_fits(ctx.kb, value.value, expected, names_objects=True):
            kind = literal_kind(value.value)
            yield (
                f"{kind} is passed to `{name}` of `{step.name}`, which takes `{expected}`",
                f"pass a `{expected}`",
                value,
            )


@rule("TN503")
def example_bad_argument(ctx: Context) -> Iterator[Diagnostic]:
    """An example's output step is not a subtask or has a bad argument.

    ## What it does
    Checks every step of an example's `output`: its word must be a subtask of the
    example's task, and its arguments must fit the word's parameters (no more positional
    arguments than parameters, keywords that are parameters, literals of the right type).
    Plain names stand for objects and are accepted as they are.

    ## Why is this bad?
    The LLM copies its examples; a step it may not generate, or with arguments the word
    does not take, teaches it replies that are then rejected.

    ## Example
    ```tnet
    task Tidy { subtasks Pick; sequence Pick+ }
    example one for Tidy { output { Pick(part=cup) Wipe } }
    ```

    ## Use instead
    ```tnet
    task Tidy { subtasks Pick; sequence Pick+ }
    example one for Tidy { output { Pick(p=cup) } }
    ```
    """
    for example in ctx.kb.examples:
        task = _example_task(ctx, example)
        for step in example.output if task else ():
            for message, help_, node in _step_problems(ctx, task, step):
                yield Diagnostic(
                    "TN503", f"in example `{example.name}`: {message}", span_of(node, step, example), help=help_
                )


@rule("TN501")
def example_breaks_pattern(ctx: Context) -> Iterator[Diagnostic]:
    """An example's output fits none of its task's sequences.

    ## What it does
    Matches the words of each example's `output` against its task's `sequence` patterns
    and says where the first mismatch is. Examples whose steps are not all subtasks are
    reported by TN503 instead.

    ## Why is this bad?
    The example contradicts the task's own rules: the LLM learns from it a reply the
    checker then rejects.

    ## Example
    ```tnet
    task Tidy { subtasks Pick, Put; sequence (Pick Put)+ }
    example one for Tidy { output { Pick Pick Put } }
    ```

    ## Use instead
    ```tnet
    task Tidy { subtasks Pick, Put; sequence (Pick Put)+ }
    example one for Tidy { output { Pick Put Pick Put } }
    ```
    """
    for example in ctx.kb.examples:
        task = _example_task(ctx, example)
        automaton = ctx.automaton(task.name) if task and task.sequences else None
        subtasks = {s.name for s in task.subtasks} if task else set()
        if automaton is None or any(step.name not in subtasks for step in example.output):
            continue
        steps = example.output
        mismatch = automaton.explain([step.name for step in steps])
        if mismatch is not None:
            at = steps[min(mismatch.index, len(steps) - 1)] if steps else None
            yield Diagnostic(
                "TN501",
                f"example `{example.name}` does not fit the sequences of `{task.name}`: {mismatch}",
                span_of(at, example),
                help="change the example's output, or the task's sequences so that they allow it",
            )


@rule("TN504")
def test_bad_reference(ctx: Context) -> Iterator[Diagnostic]:
    """A test refers to something that does not exist.

    ## What it does
    Checks that a test's `problem` is a declared problem, that the steps of `plan contains`
    and `plan equals` are declared actions, and that `expands` names a declared task.

    ## Why is this bad?
    The test can never run as written; it would fail for a reason unrelated to the
    knowledge it is meant to test.

    ## Example
    ```tnet
    problem lunch { objects { cup: part }; goal { holding(cup) } }
    test lunch_ok { problem lnch; assert plan contains Pick(cup) }
    ```

    ## Use instead
    ```tnet
    problem lunch { objects { cup: part }; goal { holding(cup) } }
    test lunch_ok { problem lunch; assert plan contains Pick(cup) }
    ```
    """
    kb = ctx.kb
    for test in kb.tests.values():
        where = f"test `{test.name}`"
        if test.problem and ctx.undefined(test.problem.name, kb.problems):
            name = test.problem.name
            help_ = ctx.suggest(name, kb.problems, "declare the problem, or name one that exists")
            yield Diagnostic(
                "TN504", f"{where} uses problem `{name}`, which is not declared", test.problem.span, help=help_
            )
        for expectation in test.expectations:
            for call in expectation.calls:
                if call.name in kb.tasks:
                    message = f"{where} expects `{call.name}` in a plan, but it is a task and plans hold actions"
                    yield Diagnostic("TN504", message, call.span, help="name the actions it expands to")
                elif ctx.undefined(call.name, kb.actions):
                    message = f"{where} expects action `{call.name}`, which is not declared"
                    help_ = ctx.suggest(call.name, kb.actions, "name a declared action")
                    yield Diagnostic("TN504", message, call.span, help=help_)
            ref = expectation.task
            if ref and ref.name in kb.actions:
                message = f"{where} expects `{ref.name}` to expand, but it is an action"
                yield Diagnostic("TN504", message, ref.span, help="name a task; actions do not expand")
            elif ref and ctx.undefined(ref.name, kb.tasks):
                message = f"{where} expects task `{ref.name}` to expand, but it is not declared"
                yield Diagnostic("TN504", message, ref.span, help=ctx.suggest(ref.name, kb.tasks, "name a task"))
