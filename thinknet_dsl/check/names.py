"""Rules TN2xx and TN405: every name is declared, every argument fits its parameter."""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping

from thinknet_dsl.check.context import (
    SCALARS,
    AtomSite,
    Context,
    object_scope,
    rule,
    show_literal,
    span_of,
)
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.model import ir
from thinknet_dsl.model.types import literal_fits, literal_kind


@rule("TN201")
def undefined_task_word(ctx: Context) -> Iterator[Diagnostic]:
    """A task word is used but never declared.

    ## What it does
    Checks every name that must be a task word: `subtasks` entries, words in `sequence`
    patterns, the manager's and planners' `tasks`, a robot's `can`, the `task` line of a
    problem and the task of an `example`.

    ## Why is this bad?
    Nothing can generate, expand or execute a word without a declaration; the name is
    usually misspelt.

    ## Example
    ```tnet
    task Tidy(p: part) { subtasks Pikc; sequence Pikc(p) }
    ```

    ## Use instead
    ```tnet
    task Tidy(p: part) { subtasks Pick; sequence Pick(p) }
    ```
    """
    for ref in ctx.word_refs:
        if ctx.undefined(ref.name, ctx.words):
            kind = {"word": "task or action", "task": "task", "action": "action"}[ref.want]
            declare = f"declare it with `task {ref.name}` or `action {ref.name}`"
            if ref.want != "word":
                declare = f"declare it with `{ref.want} {ref.name}`"
            yield Diagnostic(
                "TN201",
                f"{ref.owner} uses `{ref.name}`, but no {kind} is called `{ref.name}`",
                ref.span,
                help=ctx.suggest(ref.name, ctx.candidates(ref.want), declare),
            )


def _type_problem(ctx: Context, ref: ir.TypeRef) -> tuple[str, str | None] | None:
    """What is wrong with one type reference (its item aside): message and help."""
    kb = ctx.kb
    if ref.name == "list":
        return None if ref.item else ("`list` needs an item type", "write the item type, e.g. `list[text]`")
    if ref.name in SCALARS or ref.name in kb.types:
        return (f"`{ref.name}` takes no item type", f"write `{ref.name}` alone") if ref.item else None
    if ref.name in ctx.broken:
        return None
    candidates = [*kb.types, *ir.BUILTIN_TYPES]
    return f"type `{ref.name}` is not declared", ctx.suggest(ref.name, candidates, f"declare it with `type {ref.name}`")


@rule("TN202")
def undefined_type(ctx: Context) -> Iterator[Diagnostic]:
    """A type is used but never declared, or is written wrongly.

    ## What it does
    Checks that every parameter type is `text`, `int`, `float`, `bool`, `list[T]` or a
    declared object type (only `list` takes an item type), that every parent type is a
    declared object type, and that every constant, every variable a `forall` binds and every
    object of a problem has a declared object type.

    ## Why is this bad?
    An unknown type cannot be exported to PDDL, shown to the LLM or checked against
    arguments; it is usually a typo or a missing `type` line.

    ## Example
    ```tnet
    action Hold(p: prat) { requires not holding(p); effect holding(p) }
    ```

    ## Use instead
    ```tnet
    action Hold(p: part) { requires not holding(p); effect holding(p) }
    ```
    """
    kb = ctx.kb
    owners = [*kb.predicates.values(), *kb.actions.values(), *kb.tasks.values()]
    for param in (p for owner in owners for p in owner.params):
        ref: ir.TypeRef | None = param.type
        while ref is not None:
            if found := _type_problem(ctx, ref):
                yield Diagnostic("TN202", found[0], span_of(ref, param), help=found[1])
            ref = ref.item
    named = [(f"`{t.name}`", t.parent) for t in kb.types.values() if t.parent]
    named += [
        (f"`forall` variable `{v.name}`", v.type)
        for action in kb.actions.values()
        for forall in action.foralls
        for v in forall.variables
    ]
    named += [(f"constant `{c.name}`", c.type) for c in kb.constants.values()]
    named += [(f"object `{o.name}`", o.type) for p in kb.problems.values() for o in p.objects if not o.constant]
    for what, ref in named:
        if ref.name in ir.BUILTIN_TYPES:
            yield Diagnostic(
                "TN202",
                f"{what} needs an object type, but `{ref.name}` is built in",
                ref.span,
                help="use a type declared with `type`",
            )
        elif ctx.undefined(ref.name, kb.types):
            help_ = ctx.suggest(ref.name, kb.types, f"declare it with `type {ref.name}`")
            yield Diagnostic("TN202", f"type `{ref.name}` is not declared", ref.span, help=help_)


@rule("TN209")
def type_cycle(ctx: Context) -> Iterator[Diagnostic]:
    """Types inherit from each other in a cycle.

    ## What it does
    Follows each type's parent and reports a chain that returns to where it started,
    once per cycle.

    ## Why is this bad?
    A cycle gives no root type, so subtyping and the PDDL type hierarchy are undefined.

    ## Example
    ```tnet
    type tool : gadget
    type gadget : tool
    ```

    ## Use instead
    ```tnet
    type gadget
    type tool : gadget
    ```
    """
    types = ctx.kb.types
    order = {name: i for i, name in enumerate(types)}
    done: set[str] = set()
    for start in types:
        path: dict[str, int] = {}
        current: str | None = start
        while current in types and current not in done and current not in path:
            path[current] = len(path)
            parent = types[current].parent
            current = parent.name if parent else None
        if current in path:
            cycle = list(path)[path[current] :]
            first = min(cycle, key=order.__getitem__)
            turn = cycle.index(first)
            shown = " -> ".join(f"`{n}`" for n in [*cycle[turn:], *cycle[:turn], first])
            yield Diagnostic(
                "TN209",
                f"types inherit from each other in a cycle: {shown}",
                span_of(types[first].parent, types[first]),
                help="remove the parent of one of these types",
            )
        done.update(path)


@rule("TN405")
def scalar_in_state(ctx: Context) -> Iterator[Diagnostic]:
    """A predicate parameter has a built-in type.

    ## What it does
    Checks that every parameter of a `predicate` has an object type declared with `type`.

    ## Why is this bad?
    State atoms relate objects; PDDL has no text or number arguments, so such a predicate
    cannot be exported or grounded.

    ## Example
    ```tnet
    predicate labelled(p: part, label: text)
    ```

    ## Use instead
    ```tnet
    type label
    predicate labelled(p: part, l: label)
    ```
    """
    for predicate in ctx.kb.predicates.values():
        for param in predicate.params:
            if param.type.name in ir.BUILTIN_TYPES:
                yield Diagnostic(
                    "TN405",
                    f"parameter `{param.name}` of predicate `{predicate.name}` has the built-in type `{param.type}`",
                    span_of(param.type, param),
                    help="state atoms take objects: give it a type declared with `type`",
                )


@rule("TN203")
def undefined_predicate(ctx: Context) -> Iterator[Diagnostic]:
    """A predicate is used but never declared.

    ## What it does
    Checks the atoms of every action's `requires` and `effect` and every problem's `init`
    and `goal`.

    ## Why is this bad?
    An undeclared predicate has no parameter types to check against and cannot be
    exported to PDDL.

    ## Example
    ```tnet
    action Drop(p: part) { requires holdng(p); effect not holding(p) }
    ```

    ## Use instead
    ```tnet
    action Drop(p: part) { requires holding(p); effect not holding(p) }
    ```
    """
    predicates = ctx.kb.predicates
    for site in ctx.atom_sites:
        name = site.atom.predicate
        if ctx.undefined(name, predicates):
            yield Diagnostic(
                "TN203",
                f"{site.owner} uses predicate `{name}`, which is not declared",
                site.atom.span,
                help=ctx.suggest(name, predicates, f"declare it with `predicate {name}(...)`"),
            )


def _listing(names: list[str]) -> str:
    return ", ".join(f"`{n}`" for n in names) or "no parameters"


def _plural(count: int, noun: str) -> str:
    return f"{count} {noun}{'' if count == 1 else 's'}"


@rule("TN206")
def wrong_arity(ctx: Context) -> Iterator[Diagnostic]:
    """A call or atom has the wrong number of arguments.

    ## What it does
    Checks that a state atom has exactly as many arguments as its predicate has
    parameters, and that a call in a pattern or a problem's `task` line passes no more
    positional arguments than the task word has parameters.

    ## Why is this bad?
    Extra arguments have no parameter to bind to; an atom with missing arguments means
    nothing in PDDL.

    ## Example
    ```tnet
    action Place(p: part, l: place) { requires holding(p); effect at(p) }
    ```

    ## Use instead
    ```tnet
    action Place(p: part, l: place) { requires holding(p); effect at(p, l) }
    ```
    """
    for site in ctx.atom_sites:
        predicate = ctx.kb.predicates.get(site.atom.predicate)
        if predicate and len(site.atom.args) != len(predicate.params):
            wanted = ", ".join(p.name for p in predicate.params)
            yield Diagnostic(
                "TN206",
                f"predicate `{predicate.name}` takes {_plural(len(predicate.params), 'argument')}, "
                f"but {len(site.atom.args)} {'is' if len(site.atom.args) == 1 else 'are'} given",
                site.atom.span,
                help=f"write `{predicate.name}({wanted})`" if wanted else f"write `{predicate.name}` alone",
            )
    for site in ctx.call_sites:
        for code, message, arg in site.binding.problems:
            if code == "TN206":
                yield Diagnostic(code, message, span_of(arg, site.call), help="remove the extra arguments")


@rule("TN208")
def unknown_argument(ctx: Context) -> Iterator[Diagnostic]:
    """A keyword argument names no parameter, or a parameter is given twice.

    ## What it does
    Checks the keyword arguments of calls in patterns and of a problem's `task` line
    against the called word's parameters.

    ## Why is this bad?
    The value would be bound to nothing (or overwritten), so the subtask gets other
    arguments than the author meant.

    ## Example
    ```tnet
    task Tidy(x: part) { subtasks Pick; sequence Pick(part=x) }
    ```

    ## Use instead
    ```tnet
    task Tidy(x: part) { subtasks Pick; sequence Pick(p=x) }
    ```
    """
    for site in ctx.call_sites:
        names = [p.name for p in site.callee.params]
        for code, message, arg in site.binding.problems:
            if code == "TN208":
                if arg.name and arg.name not in names:
                    hint = ctx.suggest(arg.name, names, f"`{site.callee.name}` takes: {_listing(names)}")
                else:
                    hint = "pass each parameter once"
                yield Diagnostic(code, message, span_of(arg, site.call), help=hint)


def _atom_arg_scope(ctx: Context, site: AtomSite, name: str) -> str:
    if site.in_problem:
        return "an object of"
    return _scope_noun(ctx, name)


@rule("TN204")
def undefined_parameter(ctx: Context) -> Iterator[Diagnostic]:
    """A name is not a parameter of the enclosing task word.

    ## What it does
    Checks that every argument of an action's `requires` and `effect` atoms, each side of its
    `a = b` and `a != b`, and every argument of its `skill` is one of the action's parameters
    or a domain `constant`, and that every name passed in a task's
    pattern is one of the task's parameters, a domain `constant` or `_` (chosen by the planner).

    ## Why is this bad?
    The name is bound to nothing, so the condition or the subtask's argument is
    meaningless; it is usually a typo or a missing parameter.

    ## Example
    ```tnet
    action Hold(p: part) { requires not holding(q); effect holding(p) }
    ```

    ## Use instead
    ```tnet
    action Hold(p: part) { requires not holding(p); effect holding(p) }
    ```
    """
    add_param = "add it to the action's parameters, or declare it with `constant`"
    uses: list[tuple[Iterable[ir.ObjectValue], Mapping[str, object], str, str]] = []
    for site in ctx.atom_sites:
        if not site.in_problem:
            uses.append((site.atom.args, site.scope.types, site.owner, add_param))
    for eq_site in ctx.equality_sites:
        uses.append((eq_site.equality.sides, eq_site.scope.types, eq_site.owner, add_param))
    for action in ctx.kb.actions.values():
        if action.skill:
            values = (a.value for a in action.skill.args if isinstance(a.value, ir.ObjectValue))
            uses.append((values, {**ctx.constants, **ctx.params[action.name]}, f"action `{action.name}`", add_param))
    add_or_unbind = (
        "add it to the task's parameters, declare it with `constant`, or write `_` to let the planner choose"
    )
    for name, words in ctx.pattern_words.items():
        for word in words:
            values = (a.value for a in word.call.args if isinstance(a.value, ir.ObjectValue))
            uses.append((values, {**ctx.constants, **ctx.params[name]}, f"task `{name}`", add_or_unbind))
    for values, names, owner, otherwise in uses:
        for value in values:
            if value.name not in names and value.name != ir.UNBOUND:
                yield Diagnostic(
                    "TN204",
                    f"`{value.name}` is not a parameter of {owner}",
                    value.span,
                    help=ctx.suggest(value.name, names, otherwise),
                )


@rule("TN207")
def type_mismatch(ctx: Context) -> Iterator[Diagnostic]:
    """An argument's type does not fit its parameter's type.

    ## What it does
    Checks atom arguments against the predicate's parameter types, the two sides of an
    action's `a = b` or `a != b` against each other (objects, one type fitting the other), and
    call arguments in patterns and a problem's `task` line against the called word's parameter
    types. An
    object fits its type's ancestors, `int` fits `float`, lists fit item by item; a literal
    fits `text`, `int`, `float`, `bool` or `list[T]` but never an object type.

    ## Why is this bad?
    The subtask or state atom would receive a value it cannot use: the planner rejects
    it and the LLM is shown contradictory signatures.

    ## Example
    ```tnet
    action Hold(l: place) { requires not holding(l); effect holding(l) }
    ```

    ## Use instead
    ```tnet
    action Hold(p: part) { requires not holding(p); effect holding(p) }
    ```
    """
    kb = ctx.kb
    for site in ctx.atom_sites:
        predicate = kb.predicates.get(site.atom.predicate)
        if predicate is None or len(predicate.params) != len(site.atom.args):
            continue
        for arg, param in zip(site.atom.args, predicate.params, strict=True):
            actual = site.scope.type_of(arg.name)
            if actual is not None and not ctx.fits(actual, param.type):
                yield Diagnostic(
                    "TN207",
                    f"`{arg.name}` is {_atom_arg_scope(ctx, site, arg.name)} type `{actual}`, "
                    f"but parameter `{param.name}` of predicate `{predicate.name}` takes `{param.type}`",
                    arg.span,
                    help=f"pass a `{param.type}` here",
                )
    yield from _equality_mismatches(ctx)
    for site in ctx.call_sites:
        params = ctx.params[site.callee.name]
        for name, value in site.binding.values.items():
            expected = params[name].type
            where = f"parameter `{name}` of `{site.callee.name}` takes `{expected}`"
            span = span_of(value, site.call)
            if isinstance(value, ir.ConstValue):
                if not literal_fits(kb, value.value, expected, names_objects=False):
                    shown = show_literal(value.value)
                    fix = "pass an object name, not a literal" if expected.name in kb.types else f"pass a `{expected}`"
                    yield Diagnostic("TN207", f"{shown} is {literal_kind(value.value)}, but {where}", span, help=fix)
            elif value.name != ir.UNBOUND:
                actual = site.scope.type_of(value.name)
                if actual is not None and not ctx.fits(actual, expected):
                    yield Diagnostic(
                        "TN207", f"`{value.name}` has type `{actual}`, but {where}", span, help=f"pass a `{expected}`"
                    )


def _equality_mismatches(ctx: Context) -> Iterator[Diagnostic]:
    """TN207 for `a = b` and `a != b`: both sides objects, of types one of which fits the other."""
    for site in ctx.equality_sites:
        equality = site.equality
        types = [site.scope.type_of(side.name) for side in equality.sides]
        for side, actual in zip(equality.sides, types, strict=True):
            if actual is not None and actual.name not in ctx.kb.types:
                yield Diagnostic(
                    "TN207",
                    f"`{side.name}` is {_scope_noun(ctx, side.name)} type `{actual}`, "
                    f"but `{'!=' if equality.negated else '='}` compares objects",
                    side.span,
                    help="compare parameters or constants of object types",
                )
                break
        else:
            left, right = types
            if left is not None and right is not None and not (ctx.fits(left, right) or ctx.fits(right, left)):
                yield Diagnostic(
                    "TN207",
                    f"`{equality}` compares a `{left}` with a `{right}`, types no object has both of",
                    equality.span,
                    help="compare objects of one type, or of a type and its subtype",
                )


def _scope_noun(ctx: Context, name: str) -> str:
    return "a constant of" if name in ctx.constants else "a parameter of"


@rule("TN212")
def constant_clash(ctx: Context) -> Iterator[Diagnostic]:
    """A parameter or a problem's object has the name of a domain constant.

    ## What it does
    Checks that no parameter of an action or task, no variable of an action's `forall` and no
    object of a problem (counted ones included: `screw_2` of `screw: part[4]`) is named like a
    `constant`.

    ## Why is this bad?
    A constant is an object of every problem and a name every action and task may use; a
    parameter or an object of the same name would make each use of the name ambiguous.

    ## Example
    ```tnet
    type colour
    constant red: colour
    action Paint(red: colour) {}
    ```

    ## Use instead
    ```tnet
    type colour
    constant red: colour
    action Paint(paint: colour) {}
    ```
    """
    constants = ctx.kb.constants
    if not constants:
        return
    bound = [("parameter", "parameter", param, word.name) for word in ctx.words.values() for param in word.params]
    bound += [
        ("`forall` variable", "variable", variable, action.name)
        for action in ctx.kb.actions.values()
        for variable in (v for f in action.foralls for v in f.variables)
    ]
    for kind, noun, param, owner in bound:
        if param.name in constants:
            yield Diagnostic(
                "TN212",
                f"{kind} `{param.name}` of `{owner}` has the name of a constant",
                param.span,
                help=f"rename the {noun}; the constant is declared at {constants[param.name].span}",
            )
    for problem in ctx.kb.problems.values():
        counted = object_scope(problem)
        for decl in problem.objects:
            if decl.constant:
                continue
            if decl.count is None:
                clashes = [decl.name] if decl.name in constants else []
            else:
                clashes = [name for name in constants if counted.counted_base(name) == decl.name]
            for name in clashes:
                yield Diagnostic(
                    "TN212",
                    f"object `{name}` of problem `{problem.name}` has the name of a constant",
                    decl.span,
                    help=f"the constant is already an object of every problem ({constants[name].span}): "
                    "rename or delete this object",
                )
