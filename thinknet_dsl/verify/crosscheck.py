"""A second opinion on a flat plan: unified-planning's `SequentialPlanValidator`.

The knowledge base's problem is built with the planning backend (a flat `Problem`, and the map
from its names back to the IR), the grounded steps become a `SequentialPlan`, and the validator's
verdict — valid, or the first inapplicable step, or unmet goals — is compared with tnetc's own
run. unified-planning is imported here, inside the function, only when a plan is verified.
"""

from __future__ import annotations

from dataclasses import dataclass

from thinknet_dsl.verify.execute import Execution
from thinknet_dsl.verify.problem import ProblemContext

UP_VALIDATOR = "unified-planning SequentialPlanValidator"


@dataclass(frozen=True)
class CrossCheck:
    """unified-planning's verdict on the first `judged` steps; `valid` is None when it did not run (`detail` says why).

    A step that names no action or object of the problem cannot be put to unified-planning: it
    then judges the steps before it, and agrees when tnetc stops at the same step or at that one."""

    valid: bool | None
    failed_step: int | None = None
    """The 1-based step it found inapplicable, if any."""
    judged: int = 0
    detail: str = ""
    validator: str = UP_VALIDATOR

    def agrees(self, execution: Execution) -> bool:
        """Whether both validators give the same verdict (and, for an inapplicable step, the same step)."""
        if self.valid is None:
            return True
        if self.judged < execution.steps and self.failed_step is None:
            return execution.stopped == self.judged + 1
        return self.valid == execution.valid and self.failed_step == execution.stopped


def cross_check(context: ProblemContext, execution: Execution) -> CrossCheck:
    """Validate the run's grounded steps with unified-planning, if it is installed and can express them."""
    judged = next((g.index - 1 for g in execution.grounded if not g.ok), execution.steps)
    try:
        from unified_planning.engines.plan_validator import SequentialPlanValidator
        from unified_planning.engines.results import FailedValidationReason, ValidationResultStatus
        from unified_planning.plans import ActionInstance, SequentialPlan

        from thinknet_dsl.backends.planning.build import planning_problem
    except ImportError as error:
        return CrossCheck(None, detail=f"not run: {error.name or 'unified-planning'} is not installed")
    try:
        planning = planning_problem(context.kb, context.problem.name, hierarchical=False)
        up_problem = planning.problem
        up_problem.environment.credits_stream = None  # no banner on standard output
        names = {(o.kind, o.name): up_name for up_name, o in planning.names.origins.items()}
        instances = []
        for g in execution.grounded[:judged]:
            assert g.action is not None
            up_action = up_problem.action(names["action", g.action.name])
            args = [up_problem.object(names["object", g.bound.values[p.name]]) for p in up_action.parameters]
            instances.append(ActionInstance(up_action, args))
        result = SequentialPlanValidator(environment=up_problem.environment).validate(
            up_problem, SequentialPlan(instances, up_problem.environment)
        )
    except Exception as error:  # the second opinion must never take the first one down with it
        return CrossCheck(None, detail=f"not run: unified-planning failed: {type(error).__name__}: {error}")
    inapplicable = result.reason == FailedValidationReason.INAPPLICABLE_ACTION
    failed = len(result.trace or ()) if inapplicable else None
    valid = result.status == ValidationResultStatus.VALID and judged == execution.steps
    detail = "; ".join(m.message for m in result.log_messages or ()) or ("valid" if valid else "invalid")
    if judged < execution.steps and not inapplicable:
        detail = f"the {judged} step(s) before step {judged + 1} run; step {judged + 1} is not in the problem's terms"
    return CrossCheck(valid, failed, judged, detail)
