"""Running a knowledge base's `test` blocks: each expectation checked against a plan, pass or not.

A test runs against one *subject*:

- with `replay "RUN.json"` (a path relative to the test's file): the recorded run of `tnetc plan`,
  replayed through the runtime (`replay:` answers every node, every reply is validated again), its
  tree and its leaves;
- otherwise: a reference plan from the symbolic planner (flat by default, hierarchical on request),
  and for `expands`, a task tree: the hierarchical plan's, or else the `offline` runtime's.
  The planner's plan is verified first: an invalid one is the test's error, naming the first bad step.

Expectations:

- `solvable`: a plan was found (the replayed run is complete: every node expanded);
- `goal reached`: the plan runs from the problem's `init` (STRIPS semantics) and reaches its goal;
- `plan contains C1 C2 ...`: the calls occur in the plan in this order, not necessarily adjacent;
- `plan equals { C1 C2 ... }`: the plan is exactly these calls;
- `steps OP N`: the plan's length compares so with N;
- `expands TASK`: the task tree has a node of TASK.

A call matches a step of its action whose parameters agree on every argument the call gives
(positional or by keyword; objects by name, alias or loose spelling, see `verify.objects`);
arguments it leaves out are not compared, and a step's missing argument counts as its default.
A failed `assert` fails its test; a failed `check` asks for a human look (needs review).
"""

from __future__ import annotations

import asyncio
import fnmatch
import operator
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from thinknet_dsl.llm.base import excerpt
from thinknet_dsl.model import ir
from thinknet_dsl.model.calls import bind_arguments, plain_value
from thinknet_dsl.verify.execute import execute
from thinknet_dsl.verify.plan import JSON, Node, Step, show_call, walk
from thinknet_dsl.verify.problem import ProblemContext
from thinknet_dsl.verify.solution import plan_fault

Outcome = Literal["pass", "fail", "review"]

_COMPARE: dict[str, tuple[Callable[[int, int], bool], str]] = {
    "<=": (operator.le, "at most"),
    "<": (operator.lt, "fewer than"),
    ">=": (operator.ge, "at least"),
    ">": (operator.gt, "more than"),
    "==": (operator.eq, "exactly"),
}
_SHOWN = 3  # steps named in a help line


@dataclass(frozen=True)
class Subject:
    """What a test's expectations are checked against."""

    source: str
    """Where the plan comes from, for people: `reference plan by fast-downward (flat)`, `replayed run ...`."""
    steps: tuple[Step, ...] | None
    """The plan's executable steps; None when no plan was found."""
    reason: str = ""
    """Why there is no plan (or why the replayed run is incomplete)."""
    tree: Callable[[], tuple[tuple[Node, ...] | None, str]] | None = None
    """The task tree, made on first use (the `offline` runtime takes a planner call): roots, or None and why."""
    error: str = ""
    """Why the test cannot run on this subject at all (the planner returned an invalid plan)."""


@dataclass(frozen=True)
class ExpectationResult:
    """One expectation's verdict; `detail` says why it failed, or what was seen when it passed."""

    expectation: ir.Expectation
    passed: bool
    detail: str

    @property
    def outcome(self) -> Outcome:
        if self.passed:
            return "pass"
        return "fail" if self.expectation.severity == "assert" else "review"


@dataclass(frozen=True)
class TestResult:
    """A test's verdict: every expectation's, or the `error` that kept it from running (a failure)."""

    __test__ = False  # not a pytest class

    test: ir.Test
    source: str
    results: tuple[ExpectationResult, ...] = ()
    error: str | None = None
    seconds: float = 0.0

    @property
    def outcome(self) -> Outcome:
        outcomes = {r.outcome for r in self.results}
        if self.error is not None or "fail" in outcomes:
            return "fail"
        return "review" if "review" in outcomes else "pass"


@dataclass
class Options:
    """How tests are run: planner settings for reference plans."""

    hierarchical: bool = False
    timeout: float = 60.0
    planner: str | None = None
    _plans: dict[str, Subject] = field(default_factory=dict, repr=False)


# ----------------------------------------------------------------------------- showing


def call_values(kb: ir.KnowledgeBase, call: ir.Call) -> dict[str, JSON]:
    """The arguments a call of a test gives, by parameter name."""
    word = kb.task_word(call.name)
    params = word.params if word is not None else ()
    return {name: plain_value(value) for name, value in bind_arguments(call.name, params, call.args).values.items()}


def show_expectation(kb: ir.KnowledgeBase, expectation: ir.Expectation) -> str:
    """An expectation as written, on one line: `check plan contains PickPart(part=wire) FinalCheck`."""
    calls = " ".join(show_call(c.name, call_values(kb, c)) for c in expectation.calls)
    text = {
        "solvable": "solvable",
        "goal": "goal reached",
        "contains": f"plan contains {calls}",
        "equals": f"plan equals {{ {calls} }}",
        "steps": f"steps {expectation.compare} {expectation.count}",
        "expands": f"expands {expectation.task.name if expectation.task else '?'}",
    }[expectation.what]
    return f"{expectation.severity} {text}"


def selected(names: Iterable[str], patterns: Sequence[str]) -> list[str]:
    """The names that match one of `patterns` (all when there are none): a glob if it has `*?[`, else a substring."""
    if not patterns:
        return list(names)
    globs = [p for p in patterns if any(c in p for c in "*?[")]
    words = [p for p in patterns if p not in globs]
    return [n for n in names if any(w in n for w in words) or any(fnmatch.fnmatchcase(n, g) for g in globs)]


# ----------------------------------------------------------------------------- matching


class _Matcher:
    """Compares a test's calls with plan steps, objects by any of their names."""

    def __init__(self, context: ProblemContext) -> None:
        self.kb, self.objects = context.kb, context.objects

    def canonical(self, value: JSON) -> JSON:
        if isinstance(value, str):
            found = self.objects.lookup(value)
            if len(found.objects) == 1:
                return found.objects[0]
        return value

    def matches(self, call: ir.Call, step: Step) -> bool:
        if call.name != step.action:
            return False
        word = self.kb.task_word(call.name)
        defaults = {p.name: p.default for p in word.params} if word is not None else {}
        for name, wanted in call_values(self.kb, call).items():
            given = step.parameters.get(name, defaults.get(name))
            if self.canonical(given) != self.canonical(wanted):
                return False
        return True

    def show(self, call: ir.Call) -> str:
        return f"`{show_call(call.name, call_values(self.kb, call))}`"


def _steps_like(steps: Sequence[Step], action: str) -> str:
    found = [f"{i} `{s}`" for i, s in enumerate(steps, 1) if s.action == action]
    if not found:
        return f"the plan has no `{action}` step"
    more = f" and {len(found) - _SHOWN} more" if len(found) > _SHOWN else ""
    return f"its `{action}` steps: {', '.join(found[:_SHOWN])}{more}"


def contains(matcher: _Matcher, calls: Sequence[ir.Call], steps: Sequence[Step]) -> tuple[bool, str]:
    """Whether `calls` occur in `steps` in order (a subsequence), and why not: the first call that
    no step after the previous match fits (matched as early as possible, which finds every subsequence)."""
    position, at = 0, []
    for number, call in enumerate(calls, 1):
        index = next((i for i in range(position, len(steps)) if matcher.matches(call, steps[i])), None)
        if index is None:
            after = f"after step {position} `{steps[position - 1]}`" if position else ""
            earlier = [i for i in range(position) if matcher.matches(call, steps[i])]
            why = f"it occurs only earlier, at step {earlier[0] + 1}" if earlier else _steps_like(steps, call.name)
            where = f"the plan has no {matcher.show(call)} {after}".rstrip()
            return False, f"{where} (call {number} of {len(calls)}; {why})"
        at.append(index + 1)
        position = index + 1
    return True, f"at steps {', '.join(map(str, at))}" if at else "no calls to find"


def equals(matcher: _Matcher, calls: Sequence[ir.Call], steps: Sequence[Step]) -> tuple[bool, str]:
    """Whether `steps` are exactly `calls`, and where they first differ."""
    for index, (call, step) in enumerate(zip(calls, steps, strict=False), 1):
        if not matcher.matches(call, step):
            return False, f"step {index} is `{step}`, the test expects {matcher.show(call)}"
    if len(calls) != len(steps):
        more = "the plan goes on with" if len(steps) > len(calls) else "the plan ends before"
        extra = steps[len(calls)] if len(steps) > len(calls) else None
        shown = f"`{extra}`" if extra is not None else matcher.show(calls[len(steps)])
        return False, f"the plan has {len(steps)} steps, the test lists {len(calls)}: {more} {shown}"
    return True, f"all {len(steps)} steps as listed"


# ----------------------------------------------------------------------------- expectations


def _goal(context: ProblemContext, steps: Sequence[Step]) -> tuple[bool, str]:
    execution = execute(context, steps)
    if execution.valid:
        return True, f"all {execution.steps} steps run and every goal holds"
    errors = [f for f in execution.findings if f.is_error]
    if execution.stopped is not None or not execution.unmet:
        return False, errors[0].diagnostic.message if errors else "the plan does not run"
    listed = ", ".join(f"`{g}`" for g in execution.unmet[:_SHOWN])
    more = f" and {len(execution.unmet) - _SHOWN} more" if len(execution.unmet) > _SHOWN else ""
    return False, f"{len(execution.unmet)} goal(s) not reached after the last step: {listed}{more}"


def _steps(expectation: ir.Expectation, steps: Sequence[Step]) -> tuple[bool, str]:
    compare, wanted = expectation.compare or "==", expectation.count or 0
    test, words = _COMPARE[compare]
    shown = f"the plan has {len(steps)} step{'s' if len(steps) != 1 else ''}"
    if test(len(steps), wanted):
        return True, shown
    return False, f"{shown}, the test allows {words} {wanted}"


def _expands(subject: Subject, task: str) -> tuple[bool, str]:
    if subject.tree is None:
        return False, "no task tree to look in"
    roots, why = subject.tree()
    if roots is None:
        return False, f"no task tree: {why}"
    nodes = list(walk(roots))
    count = sum(node.task == task for node in nodes)
    if count:
        return True, f"{count} `{task}` node(s) in the tree ({why})"
    tasks = ", ".join(f"`{n}`" for n in dict.fromkeys(node.task for node in nodes if node.children))
    return False, f"the task tree ({why}) has no `{task}` node; its expanded tasks: {tasks or 'none'}"


def check_expectation(context: ProblemContext, subject: Subject, expectation: ir.Expectation) -> ExpectationResult:
    """The verdict of one expectation on `subject`, in the test's problem."""
    what = expectation.what
    if what == "expands":
        passed, detail = _expands(subject, expectation.task.name if expectation.task else "")
    elif subject.steps is None:
        passed, detail = (
            False,
            subject.reason if what == "solvable" else f"no plan to check ({excerpt(subject.reason)})",
        )
    elif what == "solvable":
        passed, detail = True, f"a plan of {len(subject.steps)} step(s)"
    elif what == "goal":
        passed, detail = _goal(context, subject.steps)
    elif what == "steps":
        passed, detail = _steps(expectation, subject.steps)
    else:
        matcher = _Matcher(context)
        passed, detail = (contains if what == "contains" else equals)(matcher, expectation.calls, subject.steps)
    return ExpectationResult(expectation, passed, detail)


# ----------------------------------------------------------------------------- subjects


def _as_node(value: dict[str, Any]) -> Node:
    """A tree in the solver's shape (`task`, `parameters`, `children`) as a verify `Node`."""
    return Node(
        task=value["task"],
        parameters=value.get("parameters", {}),
        children=tuple(_as_node(c) for c in value.get("children", [])),
    )


def _brief(text: str, width: int = 200) -> str:
    """`text` with the blanks of each line squeezed and each line cut to `width` (engine logs pad lines)."""
    lines = (" ".join(line.split()) for line in text.splitlines())
    return "\n".join(line if len(line) <= width else line[: width - 1] + "…" for line in lines if line)


def _memo(make: Callable[[], Any]) -> Callable[[], Any]:
    """`make`, called once, on first use."""
    made: list[Any] = []

    def get() -> Any:
        if not made:
            made.append(make())
        return made[0]

    return get


def _offline_tree(kb: ir.KnowledgeBase, problem: str) -> tuple[tuple[Node, ...] | None, str]:
    """The task tree the `offline` runtime expands (no model needed), or None and why not."""
    from thinknet_dsl.llm import LLMError
    from thinknet_dsl.runtime import create_llm, expand, start_run

    context = ProblemContext.named(kb, problem)

    async def go() -> Any:
        llm = create_llm("offline", context=context)
        return await expand(context, start_run(context, llm.name), llm)

    try:
        run = asyncio.run(go())
    except LLMError as error:
        return None, str(error)
    if not run.complete:
        return None, "the offline runtime left nodes unexpanded"
    return tuple(run.tree), "the offline runtime's expansion"


def reference(kb: ir.KnowledgeBase, problem: str, options: Options) -> Subject:
    """The planner's plan for `problem` (one per problem and `options`); raises `PlannerChoiceError`
    (and `ImportError` without the planners) for a planner that cannot be used at all."""
    if problem in options._plans:
        return options._plans[problem]
    from thinknet_dsl.backends.planning.solve import PlannerChoiceError, PlanningError, solve

    kind = "hierarchical" if options.hierarchical else "flat"
    try:
        plan, _ = solve(
            kb, problem, hierarchical=options.hierarchical, planner=options.planner, timeout=options.timeout
        )
    except PlannerChoiceError:
        raise
    except PlanningError as error:
        subject = Subject(f"reference plan ({kind})", None, f"the planner found no plan: {_brief(str(error))}")
    else:
        steps = tuple(Step(s["action"], s["parameters"]) for s in plan["subtask_sequence"])
        tree = plan.get("tree")
        fault = plan_fault(ProblemContext.named(kb, problem), plan)
        if fault is not None:
            subject = Subject(f"reference plan by {plan['planner']} ({kind})", None, error=fault)
        elif tree is not None:
            roots = (_as_node(tree),)
            subject = Subject(
                f"reference plan by {plan['planner']} ({kind})", steps, tree=lambda: (roots, "the planner's tree")
            )
        else:
            subject = Subject(
                f"reference plan by {plan['planner']} ({kind})", steps, tree=_memo(lambda: _offline_tree(kb, problem))
            )
    options._plans[problem] = subject
    return subject


def _failures(run: Any) -> list[str]:
    """Why the nodes of `run` failed: the findings of the reply refused last, then the node's own."""
    found = []
    for node, path, _ in run.walk():
        if node.status == "failed":
            refused = [run.exchanges[i].findings for i in node.exchanges if run.exchanges[i].findings]
            if refused:
                found.append(f"node `{path}`: its reply was refused: {refused[-1][0]}")
            found += [str(finding) for finding in node.findings]
    return found


def replayed(kb: ir.KnowledgeBase, problem: str | None, path: Path) -> tuple[Subject, str]:
    """The run recorded in `path`, replayed through the runtime, and its problem; raises `RunFileError`
    for a file that is no run file or is for another problem."""
    from thinknet_dsl.runtime import Run, RunFileError, create_llm, expand, start_run

    recorded = Run.load(path)
    if problem is not None and recorded.problem != problem:
        raise RunFileError(f"{path}: the run is for problem `{recorded.problem}`, the test's is `{problem}`")
    if recorded.problem not in kb.problems:
        raise RunFileError(f"{path}: the run is for problem `{recorded.problem}`, which the knowledge base lacks")
    spec = f"replay:{path}"
    context = ProblemContext(kb, kb.problems[recorded.problem])

    async def go() -> Any:
        llm = create_llm(spec, context=context)
        return await expand(context, start_run(context, spec), llm)

    run = asyncio.run(go())
    steps = tuple(Step(s["action"], s["parameters"]) for s in run.leaves())
    failed = _failures(run)
    reason = "; ".join(failed[:_SHOWN]) if failed else ""
    roots = tuple(run.tree)
    subject = Subject(
        f"replayed run `{path}` (recorded with {recorded.llm})",
        steps if run.complete else None,
        reason=f"the replayed run is incomplete: {reason or 'nodes are left unexpanded'}",
        tree=lambda: (roots, "the replayed run"),
    )
    return subject, recorded.problem


def run_test(kb: ir.KnowledgeBase, test: ir.Test, options: Options) -> TestResult:
    """Run one test: its subject, then each expectation; an unreadable replay file is the test's error."""
    from thinknet_dsl.llm import LLMError
    from thinknet_dsl.runtime import RunFileError

    started = time.perf_counter()
    problem = test.problem.name if test.problem else None
    try:
        if test.replay is not None:
            base = Path(test.span.file).parent if test.span else Path()
            subject, problem = replayed(kb, problem, base / test.replay)
        elif problem is None:
            return TestResult(test, "nothing", error="the test names no problem and no run to replay")
        else:
            subject = reference(kb, problem, options)
    except (RunFileError, LLMError) as error:
        return TestResult(test, f"replayed run `{test.replay}`", error=str(error))
    if subject.error:
        return TestResult(test, subject.source, error=subject.error)
    context = ProblemContext(kb, kb.problems[problem])
    results = tuple(check_expectation(context, subject, e) for e in test.expectations)
    return TestResult(test, subject.source, results, seconds=time.perf_counter() - started)


LABELS: dict[Outcome, str] = {"pass": "PASS", "fail": "FAIL", "review": "REVIEW"}


def verdicts(
    kb: ir.KnowledgeBase, result: TestResult, outcomes: Iterable[Outcome] = ("pass", "fail", "review")
) -> list[tuple[str, Outcome, str]]:
    """(location, outcome, message) of each expectation whose outcome is one of `outcomes`, and of the
    error that kept the test from running: `("f.tnet:9:17", "fail", "assert steps <= 12: the plan has 13 ...")`."""
    wanted = set(outcomes)
    found: list[tuple[str, Outcome, str]] = []
    if result.error:
        found.append((location(result.test), "fail", f"the test could not run: {result.error}"))
    for item in result.results:
        if item.outcome in wanted:
            text = f"{show_expectation(kb, item.expectation)}: {item.detail}"
            found.append((location(result.test, item.expectation), item.outcome, text))
    return found


def location(test: ir.Test, expectation: ir.Expectation | None = None) -> str:
    """`file:line:col` of an expectation (of the test when the expectation has no span)."""
    span = (expectation.span if expectation is not None else None) or test.span
    return str(span) if span is not None else "<unknown>"
