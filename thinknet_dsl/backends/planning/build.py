"""IR -> unified-planning: a flat `Problem` or a `HierarchicalProblem` for a knowledge base's problem.

- types (with single inheritance) -> `UserType(name, father)`; every declared type is in every
  problem, so that all problems of a knowledge base share one domain;
- predicates -> boolean fluents, false unless the problem's `init` says otherwise (closed world);
- actions -> `InstantaneousAction`s over their object-typed parameters (the others are the
  LLM's); `not` gives a negative precondition or a delete effect; `a = b` an `Equals(a, b)`
  precondition and `a != b` its `Not` (the export's `:equality`); `forall(x: t) c` a `Forall`
  over `Variable`s of the bound types (`:universal-preconditions`); no `requires` is an action that
  can always run, no `effect` one that changes nothing;
- constants -> objects of the domain, which actions and methods name and every problem has (the
  export writes them all as the domain's `:constants`);
- problems -> objects from `Problem.instances()` (`screw: part[4]` gives `screw_1` ... `screw_4`),
  the initial state and the goals;
- hierarchical: the tasks and methods of `hierarchy.compile_hierarchy`, and as initial task network
  the problem's `task` call, else the first manager task word, over its object arguments (missing
  ones become variables of the network, chosen by the planner).

unified-planning is imported inside the functions only: `tnetc check` must not load it.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from thinknet_dsl.backends.errors import BackendError
from thinknet_dsl.backends.planning.hierarchy import Hierarchy, compile_hierarchy, object_params
from thinknet_dsl.backends.planning.names import Names, Origin
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.model import ir
from thinknet_dsl.model.calls import bind_arguments
from thinknet_dsl.model.lookup import find_problem, initial_tasks

if TYPE_CHECKING:
    from unified_planning.model import Problem


@dataclass
class Planning:
    """A unified-planning problem built from the IR, with the origin of each of its names.

    `diagnostics` are those of the problem; `Domain.diagnostics` those of the domain."""

    problem: Problem
    names: Names
    diagnostics: list[Diagnostic]
    hierarchy: Hierarchy | None


class Domain:
    """The domain part of a knowledge base in unified-planning objects, shared by all its problems."""

    def __init__(self, kb: ir.KnowledgeBase, hierarchical: bool) -> None:
        from unified_planning.model import Object
        from unified_planning.shortcuts import BoolType, Fluent, InstantaneousAction, Not

        self.kb = kb
        self.names = Names()
        self.diagnostics: list[Diagnostic] = []
        self.types: dict[str, Any] = {}
        for name in kb.types:
            self._type(name, set())
        self.fluents = {
            p.name: Fluent(
                self.names.claim(p.name, Origin("predicate", p.name, p.span)),
                BoolType(),
                OrderedDict((param.name, self._param_type(param, p.name)) for param in p.params),
            )
            for p in kb.predicates.values()
        }
        self.constants = {
            c.name: Object(self.names.claim(c.name, Origin("object", c.name, c.span)), self._type(c.type.name, set()))
            for c in kb.constants.values()
        }
        self.actions: dict[str, Any] = {}
        for action in kb.actions.values():
            up_action = InstantaneousAction(
                self.names.claim(action.name, Origin("action", action.name, action.span)),
                OrderedDict((p.name, self._param_type(p, action.name)) for p in object_params(action.params)),
            )
            params = {**self.constants, **{p.name: p for p in up_action.parameters}}
            for atom in action.requires:
                fact = self._fact(atom, params, action.name)
                up_action.add_precondition(Not(fact) if atom.negated else fact)
            for equality in action.equalities:
                same = self._equals(equality, params, action.name)
                up_action.add_precondition(Not(same) if equality.negated else same)
            for forall in action.foralls:
                up_action.add_precondition(self._forall(forall, params, action.name))
            for atom in action.effect:
                up_action.add_effect(self._fact(atom, params, action.name), not atom.negated)
            self.actions[action.name] = up_action
        self.tasks: dict[str, Any] = {}
        self.methods: list[Any] = []
        self.hierarchy = self._hierarchy() if hierarchical else None

    def _type(self, name: str, visiting: set[str]) -> Any:
        from unified_planning.shortcuts import UserType

        if name not in self.types:
            decl = self.kb.types.get(name)
            if decl is None or name in visiting:
                raise BackendError(f"type `{name}` is undeclared or inherits from itself; run `tnetc check`")
            visiting.add(name)
            father = self._type(decl.parent.name, visiting) if decl.parent else None
            self.types[name] = UserType(self.names.claim(name, Origin("type", name, decl.span)), father)
        return self.types[name]

    def _param_type(self, param: ir.Param, owner: str) -> Any:
        if param.type.name not in self.types:
            raise BackendError(f"{param.span}: parameter `{param.name}` of `{owner}` needs an object type")
        return self.types[param.type.name]

    def _fact(self, atom: ir.Atom, values: dict[str, Any], owner: str) -> Any:
        """The fluent expression of an atom, `not` aside; `values` are the parameters or objects by name."""
        fluent = self.fluents.get(atom.predicate)
        if fluent is None:
            raise BackendError(f"{atom.span}: `{atom.predicate}` is not a declared predicate; run `tnetc check`")
        try:
            return fluent(*(values[arg.name] for arg in atom.args))
        except KeyError as missing:
            raise BackendError(f"{atom.span}: `{owner}` has no object parameter or object {missing}") from None

    def _equals(self, equality: ir.Equality, values: dict[str, Any], owner: str) -> Any:
        """`Equals` of an (in)equality's two sides, `!=` aside."""
        from unified_planning.shortcuts import Equals

        try:
            return Equals(*(values[side.name] for side in equality.sides))
        except KeyError as missing:
            raise BackendError(f"{equality.span}: `{owner}` has no object parameter or constant {missing}") from None

    def _forall(self, forall: ir.Forall, values: dict[str, Any], owner: str) -> Any:
        """`Forall` over the bound variables of the condition its body states."""
        from unified_planning.shortcuts import Forall, Not, Variable

        variables = [Variable(v.name, self._param_type(v, owner)) for v in forall.variables]
        inner = {**values, **{v.name: v for v in variables}}
        body = forall.body
        condition = self._fact(body, inner, owner) if isinstance(body, ir.Atom) else self._equals(body, inner, owner)
        return Forall(Not(condition) if body.negated else condition, *variables)

    def _hierarchy(self) -> Hierarchy:
        from unified_planning.model.htn import Method, Task

        hierarchy = compile_hierarchy(self.kb)
        self.diagnostics += hierarchy.diagnostics
        for spec in hierarchy.tasks.values():
            name = self.names.claim(spec.name, Origin("task", spec.word, spec.span, spec.auxiliary))
            self.tasks[spec.name] = Task(name, OrderedDict((var.name, self.types[var.type]) for var in spec.params))
        for spec in hierarchy.methods:
            owner = hierarchy.tasks[spec.task]
            origin = Origin("method", owner.word, spec.span, owner.auxiliary)
            method = Method(
                self.names.claim(spec.name, origin),
                OrderedDict((var.name, self.types[var.type]) for var in spec.params),
            )
            method.set_task(self.tasks[spec.task], *(method.parameter(var.name) for var in owner.params))
            steps = [
                method.add_subtask(
                    self.tasks.get(step.word) or self.actions[step.word],
                    *(self.constants.get(arg) or method.parameter(arg) for arg in step.args),
                    ident=f"t{index}",
                )
                for index, step in enumerate(spec.steps, 1)
            ]
            method.set_ordered(*steps)
            self.methods.append(method)
        return hierarchy

    def problem(self, problem: ir.Problem | None) -> Planning:
        """The flat or hierarchical problem of `problem`, or of the domain alone for None."""
        from unified_planning.model import Object, Problem
        from unified_planning.model.htn import HierarchicalProblem
        from unified_planning.shortcuts import Not

        up_problem = (HierarchicalProblem if self.hierarchy else Problem)(self.kb.domain.name)
        names = self.names.copy()
        for up_type in self.types.values():
            up_problem._add_user_type(up_type)  # as its own reader does: types no object or fluent uses
        for fluent in self.fluents.values():
            up_problem.add_fluent(fluent, default_initial_value=False)
        up_problem.add_actions(self.actions.values())
        if problem is None:
            up_problem.add_objects(self.constants.values())
        else:
            objects = {
                name: self.constants[name]
                if decl.constant
                else Object(names.claim(name, Origin("object", name, decl.span)), self.types[decl.type.name])
                for name, decl in problem.instances().items()
            }
            up_problem.add_objects(objects.values())
            for atom in problem.init:
                up_problem.set_initial_value(self._fact(atom, objects, problem.name), not atom.negated)
            for atom in problem.goal:
                fact = self._fact(atom, objects, problem.name)
                up_problem.add_goal(Not(fact) if atom.negated else fact)
        if self.hierarchy:
            for task in self.tasks.values():
                up_problem.add_task(task)
            for method in self.methods:
                up_problem.add_method(method)
            if problem is not None:
                self._initial_network(up_problem, problem, objects)
        return Planning(up_problem, names, [], self.hierarchy)

    def _initial_network(self, up_problem: Any, problem: ir.Problem, objects: dict[str, Any]) -> None:
        """Fill the initial task network, totally ordered: the problem's `task` calls in order, or
        the first manager task word."""
        network = up_problem.task_network
        subtasks = [
            self._initial_task(network, problem, objects, call, index)
            for index, call in enumerate(initial_tasks(self.kb, problem), 1)
        ]
        if len(subtasks) > 1:
            network.set_ordered(*subtasks)

    def _initial_task(self, network: Any, problem: ir.Problem, objects: dict[str, Any], call: ir.Call, index: int):
        """The `index`-th subtask of the initial network, `call` bound to the problem's objects; an
        argument left out (or `_`) is a variable of the network, for the planner to choose."""
        target = self.tasks.get(call.name) or self.actions.get(call.name)
        word = self.kb.task_word(call.name)
        if target is None or word is None:
            raise BackendError(f"{call.span or problem.span}: `{call.name}` is not declared; run `tnetc check`")
        binding = bind_arguments(word.name, word.params, call.args)
        args = []
        for param in object_params(word.params):
            value = binding.values.get(param.name)
            if isinstance(value, ir.ObjectValue) and value.name in objects:
                args.append(objects[value.name])
            elif value is None or (isinstance(value, ir.ObjectValue) and value.name == ir.UNBOUND):
                name = param.name if index == 1 else f"{param.name}_t{index}"
                args.append(network.add_variable(name, self.types[param.type.name]))
            else:
                raise BackendError(
                    f"{value.span}: `{param.name}` of `{word.name}` needs an object of problem `{problem.name}`"
                )
        return network.add_subtask(target, *args, ident=f"t{index}")


def planning_problems(
    kb: ir.KnowledgeBase, *, hierarchical: bool, problems: list[str] | None = None
) -> tuple[Domain, dict[str, Planning]]:
    """The domain and a unified-planning problem for each of `problems` (default: all of the knowledge base's)."""
    domain = Domain(kb, hierarchical)
    chosen = list(kb.problems) if problems is None else problems
    return domain, {name: domain.problem(find_problem(kb, name)) for name in chosen}


def planning_problem(kb: ir.KnowledgeBase, problem: str, *, hierarchical: bool) -> Planning:
    """The unified-planning problem (flat or hierarchical) of the knowledge base's problem `problem`,
    with the domain's diagnostics and the problem's."""
    domain = Domain(kb, hierarchical)
    planning = domain.problem(find_problem(kb, problem))
    planning.diagnostics[:0] = domain.diagnostics
    return planning
