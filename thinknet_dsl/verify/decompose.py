"""The knowledge base read as a grammar (`grammar.Grammar`, shared through the problem's context):
checking task trees, and explaining flat plans by parsing.

Tasks are nonterminals, each task's `sequence` patterns its productions — regular right-hand
sides, one position automaton per task (`compile_patterns`) — and actions the terminals. Object
parameters are attributes: a pattern word `PickPart(part)` says that the child's `part` equals
its parent's `part`.

- `check_tree` checks a task tree node by node: the children's words fit the task's patterns,
  the arguments bound in the pattern equal the parent's values, signatures and objects are
  right, leaves are actions and inner nodes tasks.
- `explain_sequence` decides whether some decomposition of a task yields exactly a flat action
  sequence, and returns one: an Earley parser for regular-right-part grammars whose items are
  (task, automaton state, origin, bindings of the task's object parameters). Bindings are
  unified bottom-up as items complete (an equality binds a child's parameter to its parent's,
  so a parameter no leaf determines is free and never conflicts); text parameters are unknown
  in a flat plan and unify with anything. Nullable tasks are advanced over at prediction time
  (Aycock and Horspool), so empty and unit cycles terminate; the moves tried are counted against a cap.
  Right recursion (`task Chain { sequence A Chain? }`) takes linear time and space, not quadratic:
  where only one item waits on a task and moving over it ends that item, a completion jumps to the
  top of the chain of such items (Leo's deterministic reductions), and the items passed over are
  made again only for the tree that is read back.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace

from thinknet_dsl.base.suggest import did_you_mean
from thinknet_dsl.model import ir
from thinknet_dsl.model.calls import PatternBinding, bind_arguments, pattern_bindings
from thinknet_dsl.model.lookup import call_values, default_top, start_values
from thinknet_dsl.verify.findings import Finding, Where
from thinknet_dsl.verify.grammar import DecompositionLimit, Env, Grammar, Move, Table
from thinknet_dsl.verify.objects import Bound, Objects, bind_call
from thinknet_dsl.verify.plan import JSON, Node, Step, quote, show_value
from thinknet_dsl.verify.problem import ProblemContext
from thinknet_dsl.verify.trail import Trail

MAX_WORK = 20_000_000
"""The most parser moves `parse_sequence` tries (some seconds) before giving up with `DecompositionLimit`."""


# ----------------------------------------------------------------------------- unifying bindings


def _agree(env: Env, other: Env) -> bool:
    return all(a is None or b is None or a == b for a, b in zip(env, other, strict=True))


def merge(env: Env, child: Env, links: Sequence[tuple[int, int]], literals: Sequence[tuple[int, JSON]]) -> Env | None:
    """`env` with what a completed child determines, or None if the two disagree."""
    for slot, value in literals:
        if child[slot] is not None and child[slot] != value:
            return None
    out: list[JSON] | None = None
    for slot, target in links:
        value = child[slot]
        if value is None:
            continue
        current = env[target] if out is None else out[target]
        if current is None:
            out = out or list(env)
            out[target] = value
        elif current != value:
            return None
    return env if out is None else tuple(out)


# ----------------------------------------------------------------------------- checking a tree


def _same(a: JSON, b: JSON) -> bool:
    """Equal values; texts compare with their whitespace collapsed (an LLM re-wraps lines)."""
    if isinstance(a, str) and isinstance(b, str):
        return a.split() == b.split()
    return a == b


def node_where(path: str) -> Where:
    return Where(f"node `{path}`", node=path)


def pattern_span(task: ir.Task) -> ir.Span | None:
    """Where a finding about a task's patterns points: its one `sequence`, else the task."""
    return task.sequences[0].span if len(task.sequences) == 1 else task.span


class _TreeChecker:
    def __init__(self, grammar: Grammar, objects: Objects) -> None:
        self.grammar, self.objects = grammar, objects
        self.findings: list[Finding] = []

    def bind(self, node: Node, path: str, report: bool) -> Bound:
        """The node's parameters checked against its word; its findings kept when `report`."""
        word = self.grammar.kb.task_word(node.task)
        if word is None:
            if report:
                help = did_you_mean(node.task, [*self.grammar.kb.tasks, *self.grammar.kb.actions])
                self.findings.append(node_where(path).finding("TN702", f"`{node.task}` names no task word", None, help))
            return Bound()
        bound = bind_call(self.objects, word, node.parameters, node_where(path))
        if report:
            self.findings += bound.findings
        return bound

    def conflicts(
        self, parent: Bound, child: Bound, found: Sequence[PatternBinding]
    ) -> list[tuple[PatternBinding, JSON, JSON]]:
        """The bindings a child breaks: (binding, the value it requires, the child's value)."""
        out = []
        for b in found:
            if b.param not in child.values:
                continue
            wanted = b.literal if b.parent is None else parent.values.get(b.parent)
            if (b.parent is None or b.parent in parent.values) and not _same(wanted, child.values[b.param]):
                out.append((b, wanted, child.values[b.param]))
        return out

    def children(self, node: Node, path: str, bound: Bound, kids: Sequence[tuple[str, Bound]]) -> None:
        kb, where = self.grammar.kb, node_where(path)
        word = kb.task_word(node.task)
        if isinstance(word, ir.Action):
            if node.children:
                message = f"`{node.task}` is an action: it has no subtasks, but the node has {len(node.children)}"
                self.findings.append(where.finding("TN706", message, word.span, "only a task is decomposed"))
            return
        if word is None:
            return
        table = self.grammar.table(word.name)
        names = [child.task for child in node.children]
        mismatch = table.automaton.explain(names)
        if mismatch is not None:
            help = "the children must spell one of the task's `sequence` patterns"
            self.findings.append(
                where.finding("TN706", f"children do not fit `{word.name}`: {mismatch}", pattern_span(word), help)
            )
            return

        def agree(index: int, position: int) -> bool:
            return not self.conflicts(bound, kids[index][1], table.bindings[position])

        if _align(table, names, agree):
            return
        match = table.automaton.match(names)
        assert match is not None
        for (child_path, child), pattern_word in zip(kids, match.words, strict=True):
            for b, wanted, value in self.conflicts(bound, child, pattern_bindings(kb, pattern_word)):
                source = f"the parent's `{b.parent}`" if b.parent else "the literal"
                message = (
                    f"`{b.param}` is {quote(value)}, but the pattern word `{pattern_word.call.name}(...)` of "
                    f"`{word.name}` binds it to {source} ({quote(wanted)})"
                )
                help = f"use {quote(wanted)}, or write `_` in the pattern to let the planner choose"
                self.findings.append(node_where(child_path).finding("TN709", message, pattern_word.span, help))

    def root(self, node: Node, path: str, bound: Bound, call: ir.Call) -> None:
        """A root that is the problem's `task` line `call` must carry its object arguments."""
        problem = self.objects.problem
        given = call_values(self.grammar.kb, call) if call.name == node.task else {}
        for name in self.grammar.slots(node.task):
            if name in given and name in bound.values and not _same(given[name], bound.values[name]):
                wanted, value = quote(given[name]), quote(bound.values[name])
                message = f"`{name}` is {value}, but the `task` line of problem `{problem.name}` gives {wanted}"
                self.findings.append(node_where(path).finding("TN709", message, call.span, f"use {wanted}"))

    def network(self, roots: Sequence[Node]) -> bool:
        """Whether the roots spell the problem's `task` lines, word by word; a finding if not."""
        problem = self.objects.problem
        wanted, given = [c.name for c in problem.tasks], [root.task for root in roots]
        if wanted == given:
            return True
        message = (
            f"the roots are {', '.join(f'`{g}`' for g in given) or 'none'}, but the `task` lines of problem "
            f"`{problem.name}` are {', '.join(f'`{w}`' for w in wanted)}"
        )
        help = "a plan's tree has one root per `task` line of the problem, in order"
        self.findings.append(Where("the tree").finding("TN706", message, problem.span, help))
        return False


def _align(table: Table, names: Sequence[str], allowed: Callable[[int, int], bool]) -> bool:
    """Whether `names` fit the table using, for each step, only positions `allowed` for it."""
    current = {table.begin}
    for index, name in enumerate(names):
        current = {q for p in current for q in table.next[p].get(name, ()) if allowed(index, q)}
        if not current:
            return False
    return bool(current & table.final)


def node_paths(roots: Sequence[Node], forest: bool) -> list[tuple[Node, str, int]]:
    """Every node in pre-order with its path (`LOAD/4:PlanAssembly/1:AssembleParts`, see `Trail`
    for deep ones) and its parent's index."""
    out: list[tuple[Node, str, int]] = []
    named = reversed(list(enumerate(roots, 1)))
    stack = [(root, Trail(f"{i}:{root.task}" if forest else root.task), -1) for i, root in named]
    while stack:
        node, trail, parent = stack.pop()
        index = len(out)
        out.append((node, str(trail), parent))
        kids = reversed(list(enumerate(node.children, 1)))
        stack.extend((child, trail.child(f"/{i}:{child.task}"), index) for i, child in kids)
    return out


def check_tree(
    context: ProblemContext, roots: Sequence[Node], forest: bool = False, *, leaves: bool = True
) -> list[Finding]:
    """Every finding about a task tree, each naming its node by path and the `.tnet` span involved.

    `forest` names the roots by number; `leaves=False` leaves the leaves' signatures unchecked
    (for when the same leaves are checked as the steps of the plan)."""
    kb = context.kb
    checker = _TreeChecker(context.grammar, context.objects)
    nodes = node_paths(roots, forest or len(roots) > 1)
    bound = [
        checker.bind(node, path, leaves or bool(node.children) or node.task in kb.tasks) for node, path, _ in nodes
    ]
    kids: dict[int, list[tuple[str, Bound]]] = {}
    for index, (_, path, parent) in enumerate(nodes):
        kids.setdefault(parent, []).append((path, bound[index]))
    tasks = context.problem.tasks
    if (len(tasks) > 1 and checker.network(roots)) or (len(tasks) == len(roots) == 1 and not forest):
        tops = [index for index, (_, _, parent) in enumerate(nodes) if parent < 0]
        for index, call in zip(tops, tasks, strict=True):
            checker.root(nodes[index][0], nodes[index][1], bound[index], call)
    for index, (node, path, _) in enumerate(nodes):
        checker.children(node, path, bound[index], kids.get(index, []))
    return checker.findings


# ----------------------------------------------------------------------------- explaining a sequence

Key = tuple[str, int, int, Env]  # task, state, origin, bindings
# A back pointer: the item before, its set, the position reached, and the child it consumed:
# ("leaf", step index) | ("item", key, set) | ("empty", task) | ("leo", key, set): the item below,
# up a chain of Leo's jumps from the completed item `key`.
Back = tuple[Key, int, int, tuple]
Waiting = tuple[Key, tuple[Move, ...]]  # an item waiting on a word, and the moves that word allows it


@dataclass(frozen=True)
class Parse:
    """What the parser found: a tree, or how far some decomposition of `top` fits."""

    top: str
    steps: int
    tree: Node | None
    fitted: int
    """The longest prefix of the steps that some decomposition of `top` can start with."""
    expected: Mapping[str, tuple[str, ...]]
    """The actions some decomposition allows after that prefix, each with the tasks whose patterns want it."""
    items: int
    """How many items the chart holds."""
    work: int
    """How many moves the parser tried (what `limit` caps)."""
    network: bool = False
    """`top` is the problem's network of several `task` lines (`network_name`): the tree's root
    stands for the problem, its children are the decomposition's roots."""

    @property
    def roots(self) -> tuple[Node, ...] | None:
        """The decomposition as a forest: one root per task of the network (None: none found)."""
        if self.tree is None:
            return None
        return tuple(self.tree.children) if self.network else (self.tree,)


class _Earley:
    """The chart parser; `work` counts the moves it tries, against `limit`."""

    def __init__(self, grammar: Grammar, objects: Objects, limit: int) -> None:
        self.grammar, self.objects, self.limit = grammar, objects, limit
        self.kb = grammar.kb
        self.nullable = grammar.nullable
        self.tables: dict[str, Table] = {}
        self.empty: dict[str, Env] = {}
        self.charts: list[dict[Key, Back | None]] = []
        self.waiting: list[dict[str, list[Waiting]]] = []
        self.work = 0
        self.leos: dict[tuple[int, str], Waiting | None] = {}
        self.tops: dict[tuple[int, str, Env], tuple[Key, Key, int, int] | None] = {}

    def count(self, moves: int) -> None:
        self.work += moves
        if self.work > self.limit:
            raise DecompositionLimit(f"explaining the plan needs more than {self.limit} parser moves")

    def table(self, task: str) -> Table:
        if task not in self.tables:
            self.tables[task] = self.grammar.table(task)
            self.empty[task] = (None,) * len(self.grammar.slots(task))
        return self.tables[task]

    def advance(
        self, parents: Sequence[Waiting], at: int, child: Env, back: tuple, chart: int, agenda: list[Key] | None
    ) -> None:
        """Move each parent (in set `at`) over the symbol it waits on, whose bindings are `child`, into set `chart`."""
        self.count(len(parents))
        target = self.charts[chart]
        for key, moves in parents:
            task, _, origin, env = key
            for q, links, literals in moves:
                merged = merge(env, child, links, literals) if links or literals else env
                if merged is not None and (item := (task, q, origin, merged)) not in target:
                    target[item] = (key, at, q, back)
                    if agenda is not None:
                        agenda.append(item)

    def close(self, j: int) -> None:
        """Predict and complete within set `j` until nothing new appears."""
        chart, waiting, tasks = self.charts[j], self.waiting[j], self.kb.tasks
        agenda = list(chart)
        completed: set[tuple[str, int, Env]] = set()
        for key in agenda:  # the agenda grows while it is walked
            task, state, origin, env = key
            table = self.tables[task]
            # A completion depends on the task, origin and bindings only, not on which final state;
            # one with origin j is empty, and the nullable shortcut below has made it already.
            if state in table.final and origin != j and (task, origin, env) not in completed:
                completed.add((task, origin, env))
                if self.leo(origin, task) is None:
                    self.advance(self.waiting[origin].get(task, ()), origin, env, ("item", key, j), j, agenda)
                elif (top := self.top(origin, task, env)) is not None and top[0] not in chart:
                    item, parent, at, position = top
                    chart[item] = (parent, at, position, ("leo", key, j))
                    agenda.append(item)
            for symbol, moves in table.moves[state].items():
                waiting.setdefault(symbol, []).append((key, moves))
                if symbol in tasks:
                    predicted = (symbol, self.table(symbol).begin, j, self.empty[symbol])
                    if predicted not in chart:
                        chart[predicted] = None
                        agenda.append(predicted)
                    if symbol in self.nullable:
                        self.advance([(key, moves)], j, self.empty[symbol], ("empty", symbol), j, agenda)

    def leo(self, at: int, task: str) -> Waiting | None:
        """The one item of (closed) set `at` waiting on `task`, if its one move over it ends that
        item (a final state with no moves on) and it began before `at`; else None."""
        if (at, task) not in self.leos:
            parents = self.waiting[at].get(task, ())
            found = None
            if len(parents) == 1 and len(parents[0][1]) == 1:
                parent, ((position, _, _),) = parents[0]
                table = self.tables[parent[0]]
                if position in table.final and not table.moves[position] and parent[2] < at:
                    found = parents[0]
            self.leos[at, task] = found
        return self.leos[at, task]

    def climb(self, at: int, task: str, child: Env) -> tuple[Key | None, Key, int]:
        """The item made by moving the `leo` parent of a completion of `task` (origin `at`,
        bindings `child`) over it (None if their bindings disagree), the parent and its position."""
        leo = self.leo(at, task)
        assert leo is not None
        parent, ((position, links, literals),) = leo
        merged = merge(parent[3], child, links, literals) if links or literals else parent[3]
        return None if merged is None else (parent[0], position, parent[2], merged), parent, position

    def top(self, at: int, task: str, child: Env) -> tuple[Key, Key, int, int] | None:
        """Where the chain of Leo's jumps from a completion of `task` (origin `at`, bindings
        `child`) ends: the topmost item, its parent, the set the parent waits in and the position
        it reaches; None if bindings disagree on the way. Each step is remembered."""
        path: list[tuple[int, str, Env]] = []
        while (at, task, child) not in self.tops:
            path.append((at, task, child))
            self.count(1)
            item, parent, position = self.climb(at, task, child)
            if item is None or self.leo(item[2], item[0]) is None:
                found = None if item is None else (item, parent, at, position)
                break
            at, task, child = item[2], item[0], item[3]
        else:
            found = self.tops[at, task, child]
        for step in path:
            self.tops[step] = found
        return found

    def unfold(self, item: Key, chart: int, top: Key) -> Key:
        """Store in set `chart` the items the jumps from the completed `item` up to `top` passed
        over, each with its back pointer; return the one just below `top`."""
        while (climbed := self.climb(item[2], item[0], item[3]))[0] != top:
            up, parent, position = climbed
            assert up is not None
            self.charts[chart].setdefault(up, (parent, item[2], position, ("item", item, chart)))
            item = up
        return item

    def step_env(self, step: Step) -> Env:
        values = []
        for name in self.grammar.slots(step.action):
            value = step.parameters.get(name)
            if isinstance(value, str):
                found = self.objects.lookup(value).objects
                value = found[0] if len(found) == 1 else value
            elif value is not None and not isinstance(value, int | float | bool):
                value = show_value(value)  # an unhashable value; it fits no object anyway
            values.append(value)
        return tuple(values)

    def run(self, top: str, start: Env, steps: Sequence[Step]) -> Parse:
        n = len(steps)
        self.charts = [{} for _ in range(n + 1)]
        self.waiting = [{} for _ in range(n + 1)]
        self.charts[0][(top, self.table(top).begin, 0, start)] = None
        fitted = 0
        for j in range(n + 1):
            if not self.charts[j]:
                break
            fitted = j
            self.close(j)
            if j < n and steps[j].action in self.kb.actions:
                parents = self.waiting[j].get(steps[j].action, ())
                self.advance(parents, j, self.step_env(steps[j]), ("leaf", j), j + 1, None)
        # A recursive top task is also predicted inside itself, without the start's bindings: an
        # item of it spans the whole plan only if its bindings agree with the start's.
        final = self.grammar.table(top).final
        roots = (k for k in self.charts[n] if k[0] == top and k[2] == 0 and k[1] in final and _agree(k[3], start))
        done = next(roots, None) if fitted == n else None
        expected = {
            symbol: tuple(dict.fromkeys(key[0] for key, _ in parents))
            for symbol, parents in self.waiting[fitted].items()
            if symbol in self.kb.actions
        }
        items = sum(map(len, self.charts))
        tree = _Builder(self, steps).tree(done, n) if done is not None else None
        return Parse(top, n, tree, fitted, expected, items, self.work)


class _Draft:
    """A node while the tree is read back from the parser's pointers."""

    __slots__ = ("children", "env", "name", "position", "step")

    def __init__(self, name: str, env: list[JSON], position: int, step: Step | None = None) -> None:
        self.name, self.env, self.position, self.step = name, env, position, step
        self.children: list[_Draft] = []


class _Builder:
    def __init__(self, parser: _Earley, steps: Sequence[Step]) -> None:
        self.parser, self.steps = parser, steps
        self.grammar = parser.grammar

    def pointers(self, key: Key, chart: int) -> list[tuple[int, tuple]]:
        """The (position, child) pairs an item consumed, in order, read back along its pointers."""
        specs = []
        back = self.parser.charts[chart][key]
        while back is not None:
            previous, at, position, child = back
            if child[0] == "leo":
                child = ("item", self.parser.unfold(child[1], child[2], key), child[2])
            specs.append((position, child))
            key, back = previous, self.parser.charts[at][previous]
        return specs[::-1]

    def expand(self, draft: _Draft, specs: Sequence[tuple[int, tuple]]) -> list[tuple[_Draft, tuple]]:
        """Give `draft` its children; return the task children still to expand, with how."""
        pending = []
        for position, child in specs:
            if child[0] == "leaf":
                step = self.steps[child[1]]
                draft.children.append(_Draft(step.action, [], position, step))
                continue
            name = child[1][0] if child[0] == "item" else child[1]
            env = list(child[1][3]) if child[0] == "item" else [None] * len(self.grammar.slots(name))
            kid = _Draft(name, env, position)
            draft.children.append(kid)
            pending.append((kid, child))
        return pending

    def tree(self, done: Key, n: int) -> Node:
        top = _Draft(done[0], list(done[3]), -1)
        stack = [(top, ("item", done, n))]
        while stack:
            draft, child = stack.pop()
            if child[0] == "item":
                specs = self.pointers(child[1], child[2])
            else:  # an empty expansion, along the path `Grammar.nullable` found
                specs = [(position, ("empty", name)) for name, position in self.grammar.nullable[draft.name]]
            stack += self.expand(draft, specs)
        return self.nodes(top)

    def nodes(self, top: _Draft) -> Node:
        """Pass bound values down (a child's parameter bound to its parent's), then build the nodes bottom-up."""
        order = [top]
        for draft in order:  # pre-order, grows while walked
            if draft.step is not None:
                continue
            table = self.grammar.table(draft.name)
            for kid in draft.children:
                if kid.step is None:
                    for slot, target in table.links[kid.position]:
                        if kid.env[slot] is None:
                            kid.env[slot] = draft.env[target]
                order.append(kid)
        built: dict[int, Node] = {}
        for draft in reversed(order):
            if draft.step is not None:
                continue
            names = self.grammar.slots(draft.name)
            parameters = {name: value for name, value in zip(names, draft.env, strict=True) if value is not None}
            children = [
                Node(task=k.step.action, parameters=k.step.parameters) if k.step else built[id(k)]
                for k in draft.children
            ]
            built[id(draft)] = Node(task=draft.name, parameters=parameters, children=children)
        return built[id(top)]


def _start_env(grammar: Grammar, objects: Objects, given: Mapping[str, JSON], top: str) -> Env:
    """The top task's object bindings that the problem's `task` line fixes."""
    env = []
    for name in grammar.slots(top):
        value = given.get(name)
        found = objects.lookup(value).objects if isinstance(value, str) else ()
        env.append(found[0] if len(found) == 1 else value)
    return tuple(env)


def network_name(problem: ir.Problem) -> str:
    """The name the problem's network of `task` lines has as a task of the grammar (no identifier, so
    no word's)."""
    return f"problem {problem.name}"


def network_task(kb: ir.KnowledgeBase, problem: ir.Problem) -> tuple[ir.Task, dict[str, JSON]]:
    """The problem's `task` lines as one task whose one sequence is the calls in order, and the values
    of its parameters: each object argument of a call is a parameter the problem gives, so the parser
    binds it as it binds a top task's; other literals stay in the calls, `_` and omitted ones are free."""
    params: list[ir.Param] = []
    given: dict[str, JSON] = {}
    items: list[ir.Pattern] = []
    for index, call in enumerate(problem.tasks, 1):
        word = kb.task_word(call.name)
        if word is None:
            raise ValueError(f"`{call.name}` is not a task word; run `tnetc check`")
        values = bind_arguments(word.name, word.params, call.args).values
        args = []
        for param in word.params:
            value = values.get(param.name)
            if value is None or (isinstance(value, ir.ObjectValue) and value.name == ir.UNBOUND):
                continue
            if isinstance(value, ir.ObjectValue):
                slot = f"t{index}_{param.name}"
                params.append(ir.Param(name=slot, type=param.type))
                given[slot] = value.name
                value = ir.ObjectValue(name=slot)
            args.append(ir.Arg(name=param.name, value=value))
        items.append(ir.Word(call=ir.Call(name=call.name, args=tuple(args)), span=call.span))
    subtasks = tuple(ir.Subtask(name=name) for name in dict.fromkeys(c.name for c in problem.tasks))
    sequence = ir.Concat(items=tuple(items)) if len(items) > 1 else items[0]
    task = ir.Task(name=network_name(problem), params=tuple(params), subtasks=subtasks, sequences=(sequence,))
    return task, given


def parse_network(context: ProblemContext, steps: Sequence[Step], limit: int = MAX_WORK) -> Parse:
    """Parse `steps` as a decomposition of the problem's several `task` lines, in order (`Parse.network`);
    raises `DecompositionLimit` past `limit` moves."""
    kb, problem = context.kb, context.problem
    task, given = network_task(kb, problem)
    grammar = Grammar(kb.model_copy(update={"tasks": {**kb.tasks, task.name: task}}))
    objects = context.objects
    found = _Earley(grammar, objects, limit).run(task.name, _start_env(grammar, objects, given, task.name), steps)
    if found.tree is not None:  # each root with all its line gives (texts and numbers too), as a top task
        roots = [
            Node(task=root.task, parameters={**call_values(kb, call), **root.parameters}, children=root.children)
            for root, call in zip(found.tree.children, problem.tasks, strict=True)
        ]
        found = replace(found, tree=Node(task=task.name, parameters=found.tree.parameters, children=roots))
    return replace(found, network=True)


def parse_sequence(context: ProblemContext, top: str, steps: Sequence[Step], limit: int = MAX_WORK) -> Parse:
    """Parse `steps` as a decomposition of task `top`; raises `DecompositionLimit` past `limit` moves."""
    kb, grammar, objects = context.kb, context.grammar, context.objects
    if top not in kb.tasks:
        raise ValueError(f"`{top}` is not a task")
    given = start_values(kb, context.problem, top)
    found = _Earley(grammar, objects, limit).run(top, _start_env(grammar, objects, given, top), steps)
    if found.tree is not None and given:
        tree = found.tree
        found = replace(
            found, tree=Node(task=tree.task, parameters={**given, **tree.parameters}, children=tree.children)
        )
    return found


def decompose(context: ProblemContext, top: str | None, steps: Sequence[Step], limit: int = MAX_WORK) -> Parse:
    """Parse `steps` as a decomposition of task `top`, by default of the problem's initial network (its
    one task, or its several `task` lines in order); raises `DecompositionLimit` past `limit` moves."""
    problem = context.problem
    if top is None and len(problem.tasks) > 1:
        return parse_network(context, steps, limit)
    top = top or default_top(context.kb, problem)
    if top is None:
        raise ValueError(f"problem `{problem.name}` has no `task` line and the knowledge base no manager task")
    return parse_sequence(context, top, steps, limit)


def explain_sequence(context: ProblemContext, top: str | None, steps: Sequence[Step]) -> Node | None:
    """One decomposition of task `top` (default: the problem's one task) yielding exactly `steps`, or
    None; for a problem of several `task` lines `decompose` gives the roots."""
    problem = context.problem
    top = top or default_top(context.kb, problem)
    if top is None:
        raise ValueError(f"problem `{problem.name}` has no single task to decompose (see `decompose`)")
    return parse_sequence(context, top, steps).tree
