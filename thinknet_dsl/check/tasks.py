"""Rules TN3xx: task structure read as a grammar (productive, reachable, recursive) and entities."""

from __future__ import annotations

from collections.abc import Iterator

from thinknet_dsl.check.context import Context, object_names, rule, span_of
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.model import ir, patterns


def _names(names: list[str], limit: int = 3) -> str:
    shown = ", ".join(f"`{n}`" for n in names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")


@rule("TN301")
def subtask_not_listed(ctx: Context) -> Iterator[Diagnostic]:
    """A sequence uses a word that is not in the task's `subtasks`.

    ## What it does
    Checks that every word of every `sequence` pattern of a task is listed in its
    `subtasks` (undeclared words are reported by TN201 instead).

    ## Why is this bad?
    The prompt lists `subtasks` as the words the LLM may generate, so a sequence it is
    shown would use a word it was told not to use.

    ## Example
    ```tnet
    task Tidy(p: part) { subtasks Pick; sequence Pick(p) Put(p, _) }
    ```

    ## Use instead
    ```tnet
    task Tidy(p: part) { subtasks Pick, Put; sequence Pick(p) Put(p, _) }
    ```
    """
    for name, task in ctx.kb.tasks.items():
        listed = {s.name for s in task.subtasks}
        for word in ctx.pattern_words[name]:
            used = word.call.name
            if used not in listed and ctx.known(used, ctx.words):
                yield Diagnostic(
                    "TN301",
                    f"sequence of task `{name}` uses `{used}`, which is not in its `subtasks`",
                    word.span,
                    help=f"add `{used}` to `subtasks`",
                )


def _productive(ctx: Context) -> set[str]:
    """Words that can bottom out in actions (a fixpoint over a worklist, linear in the patterns).

    Words whose trouble is reported by another rule count as productive, so that one mistake
    gives one diagnostic: undeclared and unparsable names, tasks without sequences, and tasks
    whose sequences do not compile or fit no word sequence at all.
    """
    kb = ctx.kb
    done = set(kb.actions) | ctx.broken
    done.update(kid for kids in ctx.children.values() for kid in kids if kid not in ctx.words)
    for name, task in kb.tasks.items():
        compiled = ctx.compiled[name]
        if not task.sequences or compiled.error or not compiled.fits:
            done.add(name)
    users: dict[str, list[str]] = {}
    for name, kids in ctx.children.items():
        for kid in kids if name not in done else ():
            users.setdefault(kid, []).append(name)
    queue: list[str] = []

    def visit(name: str) -> None:
        if name not in done and patterns.uses_only(kb.tasks[name].sequences, done):
            done.add(name)
            queue.append(name)

    for name in kb.tasks:
        visit(name)
    while queue:
        for user in users.get(queue.pop(), ()):
            visit(user)
    return done


@rule("TN302")
def unproductive_task(ctx: Context) -> Iterator[Diagnostic]:
    """A task can never bottom out in executable actions.

    ## What it does
    Computes, like the productive symbols of a grammar, which task words can expand into
    a sequence of actions: actions can, and a task can if one of its sequences fits a list
    of words that all can. Each task that cannot is reported once, saying whether its own
    recursion or another task is to blame.

    ## Why is this bad?
    Every expansion of such a task needs another expansion of it (or of a task like it),
    so planning never reaches executable steps.

    ## Example
    ```tnet
    task PlanAssembly(guide: text) {
      subtasks PlanAssembly
      sequence PlanAssembly{2,4}
      until "only single steps remain"
    }
    ```

    ## Use instead
    ```tnet
    task PlanAssembly(guide: text) {
      subtasks PlanAssembly, Pick
      sequence Pick(_){1,6}
      sequence PlanAssembly{2,4}
      until "only single steps remain"
    }
    ```
    """
    productive = _productive(ctx)
    fix = "add a sequence that bottoms out in actions"
    for name, task in ctx.kb.tasks.items():
        if name in productive:
            continue
        blockers = [w for w in dict.fromkeys(w.call.name for w in ctx.pattern_words[name]) if w not in productive]
        cycle = ctx.cycles.get(name, [])
        if name in blockers and not patterns.can_avoid(task.sequences, {name}):
            message = f"every sequence of `{name}` contains `{name}` again"
            help_ = f"{fix}, e.g. one made only of actions"
        elif cycle and not patterns.can_avoid(task.sequences, set(cycle)):
            via = [b for b in blockers if b in cycle]
            message = f"every sequence of `{name}` leads back to `{name}` through {_names(via)}"
            help_ = f"{fix}, without {_names(via)}"
        else:
            others = [b for b in blockers if b != name]
            some = _names(others) if len(others) == 1 else f"one of {_names(others)}"
            verb = "bottoms" if len(others) == 1 else "bottom"
            message = f"every sequence of `{name}` needs {some}, which never {verb} out in actions either"
            help_ = f"{fix}, or fix {_names(others, 1)} first"
        yield Diagnostic("TN302", f"{message}, so it never bottoms out in actions", task.span, help=help_)


@rule("TN303")
def recursion_without_until(ctx: Context) -> Iterator[Diagnostic]:
    """A recursive task has no `until` rule.

    ## What it does
    Finds tasks that can generate themselves again, directly or through other tasks'
    sequences, and reports those without an `until` statement.

    ## Why is this bad?
    The LLM decides when to stop recursing; without a stated termination condition it
    tends to recurse too long or stop too early.

    ## Example
    ```tnet
    task PlanAssembly(guide: text) {
      subtasks PlanAssembly, Pick
      sequence Pick(_){1,6} | PlanAssembly{2,4}
    }
    ```

    ## Use instead
    ```tnet
    task PlanAssembly(guide: text) {
      subtasks PlanAssembly, Pick
      sequence Pick(_){1,6} | PlanAssembly{2,4}
      until "only single steps remain"
    }
    ```
    """
    for name, cycle in ctx.cycles.items():
        task = ctx.kb.tasks[name]
        if task.until is None:
            others = [n for n in cycle if n != name]
            via = f" through {_names(others)}" if others else ""
            yield Diagnostic(
                "TN303",
                f"task `{name}` can expand into itself{via} but has no `until`",
                task.span,
                help='add `until "..."` saying when to stop expanding',
            )


@rule("TN304")
def unreachable_task_word(ctx: Context) -> Iterator[Diagnostic]:
    """A task word cannot be reached from the manager.

    ## What it does
    Follows the may-generate relation (the words of each task's sequences) from the
    manager's tasks and reports every task word never reached. Skipped when there is no
    manager (TN307) or when some declaration failed to parse.

    ## Why is this bad?
    No run can ever use the word; it is dead knowledge, or a sequence that should mention
    it is missing.

    ## Example
    ```tnet
    manager Tidy
    task Tidy(p: part) { subtasks Pick; sequence Pick(p) }
    task Stow(p: part) { subtasks Put; sequence Put(p, _) }
    ```

    ## Use instead
    ```tnet
    manager Tidy
    task Tidy(p: part) { subtasks Pick, Stow; sequence Pick(p) Stow(p)? }
    task Stow(p: part) { subtasks Put; sequence Put(p, _) }
    ```
    """
    if not ctx.kb.managers or ctx.broken:
        return
    reached = {name for name in ctx.kb.manager_tasks if name in ctx.words}
    todo = list(reached)
    while todo:
        for kid in ctx.children.get(todo.pop(), ()):
            if kid in ctx.words and kid not in reached:
                reached.add(kid)
                todo.append(kid)
    for name, word in ctx.words.items():
        if name not in reached:
            yield Diagnostic(
                "TN304",
                f"{'action' if isinstance(word, ir.Action) else 'task'} `{name}` cannot be reached from the manager",
                word.span,
                help="use it in a sequence of a reachable task, or delete it",
            )


@rule("TN305")
def task_without_sequence(ctx: Context) -> Iterator[Diagnostic]:
    """A task has no `sequence`.

    ## What it does
    Reports tasks with no `sequence` statement.

    ## Why is this bad?
    A task expands only into sequences its patterns allow; without one it cannot expand,
    and the LLM gets no example of a good reply.

    ## Example
    ```tnet
    task Tidy(p: part) { subtasks Pick, Put }
    ```

    ## Use instead
    ```tnet
    task Tidy(p: part) { subtasks Pick, Put; sequence (Pick(p) Put(p, _))+ }
    ```
    """
    for task in ctx.kb.tasks.values():
        if not task.sequences:
            yield Diagnostic(
                "TN305",
                f"task `{task.name}` has no `sequence`, so it cannot expand",
                task.span,
                help="add `sequence ...` with the subtask orders it may expand to",
            )


@rule("TN306")
def unused_subtask(ctx: Context) -> Iterator[Diagnostic]:
    """A listed subtask appears in no sequence.

    ## What it does
    Reports `subtasks` entries that none of the task's sequences use (tasks without any
    sequence are reported by TN305, undeclared subtasks by TN201 instead).

    ## Why is this bad?
    The LLM is told it may generate the word, but no reply containing it fits the task's
    sequences, so such a reply is always rejected.

    ## Example
    ```tnet
    task Tidy(p: part) { subtasks Pick, Put; sequence Pick(p) }
    ```

    ## Use instead
    ```tnet
    task Tidy(p: part) { subtasks Pick, Put; sequence Pick(p) Put(p, _)? }
    ```
    """
    for name, task in ctx.kb.tasks.items():
        used = ctx.children[name]
        for subtask in task.subtasks if task.sequences else ():
            if subtask.name not in used and ctx.known(subtask.name, ctx.words):
                yield Diagnostic(
                    "TN306",
                    f"`{subtask.name}` is a subtask of `{name}` but appears in none of its sequences",
                    subtask.span,
                    help="use it in a `sequence` or remove it from `subtasks`",
                )


@rule("TN307")
def no_manager(ctx: Context) -> Iterator[Diagnostic]:
    """The knowledge base declares no `manager`.

    ## What it does
    Reports a knowledge base without a `manager` statement, once.

    ## Why is this bad?
    The manager names the task words a run starts from; without one nothing turns a task
    description into a first sequence, and reachability (TN304) cannot be checked.

    ## Example
    ```tnet
    domain kit
    task Assemble { subtasks Pick; sequence Pick+ }
    ```

    ## Use instead
    ```tnet
    domain kit
    manager Assemble
    task Assemble { subtasks Pick; sequence Pick+ }
    ```
    """
    if not ctx.kb.managers:
        yield Diagnostic(
            "TN307",
            f"knowledge base `{ctx.kb.domain.name}` declares no `manager`",
            ctx.kb.domain.span,
            help="add `manager TaskName` naming the task a run starts from",
        )


@rule("TN308")
def unused_parameter(ctx: Context) -> Iterator[Diagnostic]:
    """An object parameter is used nowhere.

    ## What it does
    Reports object-typed parameters of an action that no `requires`, `effect` or `skill`
    argument uses, and of a task that no call in its sequences passes on, and each variable of
    an action's `forall` that its condition does not name. Parameters of
    type `text`, `int`, `float`, `bool` and lists are exempt: the LLM reads them.

    ## Why is this bad?
    The planner must choose an object that changes nothing, and the subtasks never learn
    which object was meant.

    ## Example
    ```tnet
    action Drop(p: part, l: place) { requires holding(p); effect not holding(p) }
    ```

    ## Use instead
    ```tnet
    action Drop(p: part, l: place) { requires holding(p); effect not holding(p), at(p, l) }
    ```
    """
    kb = ctx.kb
    used: dict[str, set[str]] = {}
    for action in kb.actions.values():
        names = used[action.name] = {a.name for atom in (*action.requires, *action.effect) for a in atom.args}
        names.update(side.name for equality in action.equalities for side in equality.sides)
        for forall in action.foralls:
            in_body = {v.name for v in _condition_names(forall.body)}
            names.update(in_body)
            for variable in (v for v in forall.variables if v.name not in in_body):
                yield Diagnostic(
                    "TN308",
                    f"`forall` variable `{variable.name}` of `{action.name}` is used by no name of its condition",
                    variable.span,
                    help="use it in the condition after the `forall(...)`, or remove it",
                )
        skill_args = action.skill.args if action.skill else ()
        names.update(a.value.name for a in skill_args if isinstance(a.value, ir.ObjectValue))
    for name, words in ctx.pattern_words.items():
        used[name] = {a.value.name for w in words for a in w.call.args if isinstance(a.value, ir.ObjectValue)}
    for name, word in ctx.words.items():
        params = ctx.params[name]
        for unused in (p for p in object_names(word.params) if p not in used[name]):
            where = "no condition, effect or skill" if isinstance(word, ir.Action) else "no call in its sequences"
            yield Diagnostic(
                "TN308",
                f"parameter `{unused}` of `{name}` is used by {where}",
                params[unused].span,
                help="use it, or remove it",
            )


def _condition_names(condition: ir.Atom | ir.Equality) -> tuple[ir.ObjectValue, ...]:
    return condition.args if isinstance(condition, ir.Atom) else condition.sides


@rule("TN309")
def unused_predicate(ctx: Context) -> Iterator[Diagnostic]:
    """A predicate is used in no condition, effect or state.

    ## What it does
    Reports predicates that no action's `requires` or `effect` and no problem's `init` or
    `goal` mentions. Skipped when some declaration failed to parse.

    ## Why is this bad?
    Such a predicate never changes and is never tested: it is dead, or an action forgot
    to mention it.

    ## Example
    ```tnet
    predicate clean(p: part)
    action Wipe(p: part) { requires holding(p); effect not holding(p) }
    ```

    ## Use instead
    ```tnet
    predicate clean(p: part)
    action Wipe(p: part) { requires not clean(p); effect clean(p) }
    ```
    """
    if ctx.broken:
        return
    used = {site.atom.predicate for site in ctx.atom_sites}
    for predicate in ctx.kb.predicates.values():
        if predicate.name not in used:
            yield Diagnostic(
                "TN309",
                f"predicate `{predicate.name}` is used in no condition, effect or state",
                predicate.span,
                help="use it in an action or a problem, or delete it",
            )


@rule("TN310")
def inert_action(ctx: Context) -> Iterator[Diagnostic]:
    """An action changes nothing and no task uses it.

    ## What it does
    Reports each action without `effect` that no task's sequence uses. Leaving out `requires`
    (the action can always run) or `effect` (it changes nothing) is fine otherwise: a check, a
    report or a no-op step in a task's sequence is a real step of a plan. Skipped when there is
    a manager (TN304 then reports every word no task reaches) or when some declaration failed
    to parse.

    ## Why is this bad?
    No planner ever needs a step that changes nothing, and no task expands to it, so no plan
    will contain it: its `effect` is missing, or the sequence that should use it.

    ## Example
    ```tnet
    action Wave(p: part) { requires holding(p) }
    ```

    ## Use instead
    ```tnet
    action Wave(p: part) { requires holding(p); effect not holding(p) }
    ```
    """
    if ctx.kb.managers or ctx.broken:
        return
    used = set().union(*ctx.children.values())
    for action in ctx.kb.actions.values():
        if not action.effect and action.name not in used:
            yield Diagnostic(
                "TN310",
                f"action `{action.name}` changes nothing and no task uses it, so no plan needs it",
                action.span,
                help="give it an `effect`, or use it in a task's `sequence`",
            )


def _bounds(node: ir.Repeat) -> str:
    if node.high == node.low:
        return f"{{{node.low}}}"
    return f"{{{node.low},{'' if node.high is None else node.high}}}"


@rule("TN311")
def invalid_repetition(ctx: Context) -> Iterator[Diagnostic]:
    """A repetition's bounds are empty or reversed, or a pattern is too large.

    ## What it does
    Reports repetitions `{m,n}` whose upper bound is below the lower one or is zero, and
    patterns too large or too deeply nested to compile.

    ## Why is this bad?
    `{3,1}` fits no count and `{0}` fits only the empty sequence, so the repetition (and
    often the whole sequence) can never match what the author meant.

    ## Example
    ```tnet
    task Tidy { subtasks Pick; sequence Pick{3,1} }
    ```

    ## Use instead
    ```tnet
    task Tidy { subtasks Pick; sequence Pick{1,3} }
    ```
    """
    for name, task in ctx.kb.tasks.items():
        for node in ctx.repeats[name]:
            if node.high is not None and (node.high < node.low or node.high == 0):
                reason = "fits no count" if node.high < node.low else "repeats zero times, matching nothing"
                yield Diagnostic(
                    "TN311",
                    f"repetition `{_bounds(node)}` in task `{name}` {reason}",
                    node.span,
                    help="write the bounds as `{low,high}` with 1 <= high and low <= high",
                )
        error = ctx.compiled[name].error
        if error is not None:
            pattern = task.sequences[error.index] if 0 <= error.index < len(task.sequences) else None
            yield Diagnostic(
                "TN311",
                f"a sequence of task `{name}` is too large to check: {error}",
                span_of(pattern, task),
                help="use smaller repetition counts, or split the task into subtasks",
            )


@rule("TN312", "TN313")
def wrong_word_kind(ctx: Context) -> Iterator[Diagnostic]:
    """A name that must be an action is a task, or one that must be a task is an action.

    ## What it does
    Checks that a robot's `can` lists actions (TN312), and that the manager's and planners'
    `tasks`, a problem's `task` line and an example's task name tasks (TN313).

    ## Why is this bad?
    Robots execute only actions, and only tasks are expanded by planners or have
    sequences an example could follow.

    ## Example
    ```tnet
    task Tidy(p: part) { subtasks Pick; sequence Pick(p)+ }
    manager Pick
    robot arm { can Tidy }
    ```

    ## Use instead
    ```tnet
    task Tidy(p: part) { subtasks Pick; sequence Pick(p)+ }
    manager Tidy
    robot arm { can Pick }
    ```
    """
    kb = ctx.kb
    for ref in ctx.word_refs:
        if ref.want == "action" and ref.name in kb.tasks:
            yield Diagnostic(
                "TN312",
                f"{ref.owner} lists `{ref.name}`, which is a task, but only actions can be executed",
                ref.span,
                help="list the actions this task expands to instead",
            )
        elif ref.want == "task" and ref.name in kb.actions:
            yield Diagnostic(
                "TN313",
                f"{ref.owner} names `{ref.name}`, which is an action, but a task is needed here",
                ref.span,
                help="name a task; an action needs no expansion",
            )


@rule("TN314")
def planner_overlap(ctx: Context) -> Iterator[Diagnostic]:
    """A task word belongs to two planners.

    ## What it does
    Reports a task listed in the `tasks` of two different planners, at the second.

    ## Why is this bad?
    Each task word is expanded by exactly one planning entity; with two, which model,
    template and context apply is ambiguous.

    ## Example
    ```tnet
    task Tidy(p: part) { subtasks Pick; sequence Pick(p) }
    task Stow(p: part) { subtasks Put; sequence Put(p, _) }
    planner hands { tasks Tidy, Stow }
    planner shelves { tasks Stow }
    ```

    ## Use instead
    ```tnet
    task Tidy(p: part) { subtasks Pick; sequence Pick(p) }
    task Stow(p: part) { subtasks Put; sequence Put(p, _) }
    planner hands { tasks Tidy }
    planner shelves { tasks Stow }
    ```
    """
    owner: dict[str, str] = {}
    for planner in ctx.kb.planners.values():
        for ref in planner.tasks:
            first = owner.setdefault(ref.name, planner.name)
            if first != planner.name:
                yield Diagnostic(
                    "TN314",
                    f"`{ref.name}` belongs to planner `{first}` and to planner `{planner.name}`",
                    ref.span,
                    help="list it in one planner only",
                )


@rule("TN315")
def unused_clarify(ctx: Context) -> Iterator[Diagnostic]:
    """A `clarify` names no parameter of its task.

    ## What it does
    Checks that each `clarify` statement names a parameter of the task it is in.

    ## Why is this bad?
    The instruction asks the LLM to restate a value that does not exist, so it is never
    shown where it was meant to help.

    ## Example
    ```tnet
    task Plan(guide: text) { subtasks Pick; sequence Pick(_); clarify guides "Restate counts." }
    ```

    ## Use instead
    ```tnet
    task Plan(guide: text) { subtasks Pick; sequence Pick(_); clarify guide "Restate counts." }
    ```
    """
    for task in ctx.kb.tasks.values():
        names = [p.name for p in task.params]
        for clarify in task.clarify:
            if clarify.param not in names:
                yield Diagnostic(
                    "TN315",
                    f"`clarify {clarify.param}` names no parameter of task `{task.name}`",
                    clarify.span,
                    help=ctx.suggest(clarify.param, names, "name one of the task's parameters"),
                )


@rule("TN316")
def empty_pattern(ctx: Context) -> Iterator[Diagnostic]:
    """A sequence pattern can only match the empty sequence.

    ## What it does
    Reports `sequence` statements whose only fitting word list is the empty one.

    ## Why is this bad?
    Expanding a task into nothing does no work; the pattern almost always has a zero
    repetition bound by mistake.

    ## Example
    ```tnet
    task Tidy { subtasks Pick; sequence Pick{0} }
    ```

    ## Use instead
    ```tnet
    task Tidy { subtasks Pick; sequence Pick{1,3} }
    ```
    """
    for name, task in ctx.kb.tasks.items():
        for index in ctx.compiled[name].nullable:
            pattern = task.sequences[index]
            if patterns.is_empty_only([pattern]):
                yield Diagnostic(
                    "TN316",
                    f"this sequence of task `{name}` can only match the empty sequence",
                    pattern.span,
                    help="give it at least one word that is always there, or delete it",
                )
