"""Running a flat plan against a problem with STRIPS semantics, reporting at the `.tnet` source.

The initial state is the problem's `init`, closed-world (what it does not say is false). A step
runs when every atom of its action's `requires` holds (a `not` atom when it is false), each of
its `a = b` and `a != b` holds for the objects the step binds, and each `forall` holds for every
object of the problem of each bound variable's type (subtypes and constants included); then the
action's negative effects are removed and its positive effects added, in that order. After the
last step every `goal` atom must hold. The first step that cannot run ends the run: the report
names it (1-based, with its call), each failing precondition grounded with the step's objects,
the true atoms of the same predicate, and what would have made it hold.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from itertools import product

from thinknet_dsl.base.suggest import did_you_mean
from thinknet_dsl.model import ir
from thinknet_dsl.verify.findings import Finding, Where
from thinknet_dsl.verify.objects import Bound, Objects, bind_call
from thinknet_dsl.verify.plan import JSON, Step
from thinknet_dsl.verify.problem import ProblemContext

VALIDATOR = "tnetc STRIPS simulation (closed-world init, delete-then-add effects)"
_SHOWN = 12  # true atoms shown in a help line

GroundAtom = tuple[str, tuple[str, ...]]


def show_atom(atom: GroundAtom) -> str:
    predicate, args = atom
    return f"{predicate}({', '.join(args)})" if args else predicate


def ground(atom: ir.Atom, values: Mapping[str, JSON]) -> GroundAtom:
    """An atom with its arguments replaced by `values` (parameters to objects); others stay as written."""
    return atom.predicate, tuple(str(values.get(arg.name, arg.name)) for arg in atom.args)


def _sides(equality: ir.Equality, values: Mapping[str, JSON]) -> tuple[str, str]:
    """The objects `values` bind the two sides of an (in)equality to; constants stand for themselves."""
    left, right = (str(values.get(side.name, side.name)) for side in equality.sides)
    return left, right


def holds_equality(equality: ir.Equality, values: Mapping[str, JSON]) -> bool:
    """Whether `a = b` (or `a != b`) holds for the objects `values` bind."""
    left, right = _sides(equality, values)
    return (left == right) != equality.negated


def show_equality(equality: ir.Equality, values: Mapping[str, JSON]) -> tuple[str, str]:
    """An (in)equality grounded with `values`, and a help line naming what its sides are bound to."""
    left, right = _sides(equality, values)
    names = f"`{equality.left.name}` and `{equality.right.name}`"
    help = f"{names} are both `{left}`" if left == right else f"{names} are `{left}` and `{right}`"
    return f"{left} {'!=' if equality.negated else '='} {right}", help


def show_forall(forall: ir.Forall, values: Mapping[str, JSON]) -> str:
    """A `forall` with the step's objects for the names it does not bind."""
    bound = {v.name for v in forall.variables}
    outer = {name: value for name, value in values.items() if name not in bound}
    body = forall.body
    if isinstance(body, ir.Atom):
        shown = f"{'not ' if body.negated else ''}{show_atom(ground(body, outer))}"
    else:
        shown = show_equality(body, outer)[0]
    return f"forall({', '.join(f'{v.name}: {v.type}' for v in forall.variables)}) {shown}"


def _counterexample(forall: ir.Forall, values: Mapping[str, JSON], objects: Objects, state: _State) -> dict[str, str]:
    """The first objects (in the problem's order) for a `forall`'s variables under which its body
    does not hold, or `{}` when it holds for all of them."""
    names = [v.name for v in forall.variables]
    body = forall.body
    for chosen in product(*(objects.of_type(v.type.name) for v in forall.variables)):
        binding = dict(zip(names, chosen, strict=True))
        inner = {**values, **binding}
        if isinstance(body, ir.Atom):
            holds = state.holds(ground(body, inner), body.negated)
        else:
            holds = holds_equality(body, inner)
        if not holds:
            return binding
    return {}


@dataclass(frozen=True)
class Grounded:
    """One step checked against its action's signature; `action` is None when it names no action."""

    index: int
    step: Step
    action: ir.Action | None
    bound: Bound

    @property
    def ok(self) -> bool:
        return self.action is not None and self.bound.ok

    @property
    def where(self) -> Where:
        return step_where(self.index, self.step)


def step_where(index: int, step: Step) -> Where:
    return Where(f"step {index} `{step}`", step=index)


def _not_an_action(kb: ir.KnowledgeBase, step: Step, where: Where) -> Finding:
    task = kb.tasks.get(step.action)
    if task is not None:
        message = f"`{step.action}` is a task, not an executable action"
        return where.finding("TN702", message, task.span, "a plan's steps are actions: decompose the task into them")
    names = list(kb.actions)
    more = f" and {len(names) - _SHOWN} more" if len(names) > _SHOWN else ""
    help = did_you_mean(step.action, names) or f"the actions are {', '.join(f'`{a}`' for a in names[:_SHOWN])}{more}"
    return where.finding("TN702", f"`{step.action}` names no action", None, help)


def ground_steps(objects: Objects, steps: Sequence[Step]) -> tuple[list[Grounded], list[Finding]]:
    """Every step checked against its action's signature, and the findings (all steps, not just the first)."""
    kb = objects.kb
    grounded: list[Grounded] = []
    findings: list[Finding] = []
    for index, step in enumerate(steps, 1):
        where = step_where(index, step)
        action = kb.actions.get(step.action)
        if action is None:
            findings.append(_not_an_action(kb, step, where))
            grounded.append(Grounded(index, step, None, Bound()))
            continue
        bound = bind_call(objects, action, step.parameters, where)
        findings += bound.findings
        grounded.append(Grounded(index, step, action, bound))
    return grounded, findings


@dataclass(frozen=True)
class Execution:
    """The outcome of a run: findings, and how far it got."""

    findings: tuple[Finding, ...]
    steps: int
    executed: int
    """How many steps ran."""
    stopped: int | None
    """The 1-based index of the first step that could not run, if any."""
    unmet: tuple[str, ...]
    """The goals that do not hold after the last step (empty when the run stopped early)."""
    grounded: tuple[Grounded, ...]
    validator: str = VALIDATOR

    @property
    def valid(self) -> bool:
        return self.stopped is None and not self.unmet and not any(f.is_error for f in self.findings)


class _State:
    """The true atoms, each with the step that made it true (0: the initial state)."""

    def __init__(self, init: Iterable[GroundAtom]) -> None:
        self.since = {atom: 0 for atom in init}

    def holds(self, atom: GroundAtom, negated: bool) -> bool:
        return (atom in self.since) != negated

    def apply(self, effects: Iterable[tuple[GroundAtom, bool]], step: int) -> None:
        effects = list(effects)
        for atom, negated in effects:
            if negated:
                self.since.pop(atom, None)
        for atom, negated in effects:
            if not negated:
                self.since.setdefault(atom, step)

    def like(self, predicate: str) -> list[str]:
        return [show_atom(atom) for atom in self.since if atom[0] == predicate]


def _why(
    context: ProblemContext, state: _State, atom: GroundAtom, negated: bool, when: str, steps: Sequence[Step]
) -> tuple[str, list[str]]:
    """A help line on why `atom` (or, when `negated`, its negation) does not hold, and the true atoms like it."""
    predicate = atom[0]
    true = state.like(predicate)
    actions = context.makers(predicate, negated)
    verb = ("remove" if negated else "add") + ("s" if len(actions) == 1 else "")
    fix = f"; {', '.join(f'`{m}`' for m in actions)} {verb} `{predicate}` atoms" if actions else ""
    if negated:
        step = state.since[atom]
        origin = "the initial state" if step == 0 else f"step {step} `{steps[step - 1]}`"
        return f"`{show_atom(atom)}` is true {when}, since {origin}{fix}", true
    if not true:
        return f"no `{predicate}` atom is true {when}{fix}", true
    shown = ", ".join(f"`{a}`" for a in true[:_SHOWN]) + (
        f" and {len(true) - _SHOWN} more" if len(true) > _SHOWN else ""
    )
    return f"true {when}: {shown}{fix}", true


def execute(context: ProblemContext, steps: Sequence[Step]) -> Execution:
    """Run `steps` in the problem: report bad steps, the first step that cannot run, or the goals left unmet."""
    problem = context.problem
    grounded, findings = ground_steps(context.objects, steps)
    state = _State(ground(a, {}) for a in problem.init if not a.negated)
    stopped: int | None = None
    for g in grounded:
        if not g.ok:
            stopped = g.index
            break
        assert g.action is not None
        values = g.bound.values
        failing = [a for a in g.action.requires if not state.holds(ground(a, values), a.negated)]
        for atom in failing:
            grounded_atom = ground(atom, values)
            shown = f"{'not ' if atom.negated else ''}{show_atom(grounded_atom)}"
            help, true = _why(context, state, grounded_atom, atom.negated, f"before step {g.index}", steps)
            message = f"cannot run: precondition `{shown}` of `{g.action.name}` does not hold"
            findings.append(g.where.finding("TN701", message, atom.span, help, precondition=shown, state=true))
        unequal = [e for e in g.action.equalities if not holds_equality(e, values)]
        for equality in unequal:
            shown, help = show_equality(equality, values)
            message = f"cannot run: precondition `{shown}` of `{g.action.name}` does not hold"
            findings.append(g.where.finding("TN701", message, equality.span, help, precondition=shown, state=[]))
        broken = 0
        for forall in g.action.foralls:
            if not (binding := _counterexample(forall, values, context.objects, state)):
                continue
            broken += 1
            shown = show_forall(forall, values)
            inner = {**values, **binding}
            chosen = ", ".join(f"`{name}` = `{value}`" for name, value in binding.items())
            body, true = forall.body, []
            if isinstance(body, ir.Atom):
                atom = ground(body, inner)
                help, true = _why(context, state, atom, body.negated, f"before step {g.index}", steps)
            else:
                help = show_equality(body, inner)[1]
            message = f"cannot run: precondition `{shown}` of `{g.action.name}` does not hold for {chosen}"
            findings.append(
                g.where.finding("TN701", message, forall.span, help, precondition=shown, state=true, objects=binding)
            )
        if failing or unequal or broken:
            stopped = g.index
            break
        state.apply(((ground(e, values), e.negated) for e in g.action.effect), g.index)
    unmet: list[str] = []
    if stopped is None:
        where = Where(f"after the last step ({len(steps)})" if steps else "with no steps")
        for goal in problem.goal:
            atom = ground(goal, {})
            if not state.holds(atom, goal.negated):
                shown = f"{'not ' if goal.negated else ''}{show_atom(atom)}"
                help, true = _why(context, state, atom, goal.negated, "at the end", steps)
                message = f"goal `{shown}` of problem `{problem.name}` is not reached"
                findings.append(where.finding("TN705", message, goal.span, help, goal=shown, state=true))
                unmet.append(shown)
    findings.sort(key=lambda f: len(steps) + 1 if f.step is None else f.step)  # stable: by step, goals last
    executed = len(steps) if stopped is None else stopped - 1
    return Execution(tuple(findings), len(steps), executed, stopped, tuple(unmet), tuple(grounded))
