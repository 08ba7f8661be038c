"""The knowledge base as a grammar: tree checks, and Earley parsing of flat plans with bindings.

A small knowledge base has what makes parsing hard: recursion (`Job` splits into two `Job`s),
repetition, an optional choice, a task that can expand to nothing (`Pause`), a unit cycle
(`Pause` -> `Pause`), arguments bound to the parent's and free ones. Random decompositions are
generated from its patterns with hypothesis; their leaves must parse back into a valid tree.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from thinknet_dsl.compiler import compile_file
from thinknet_dsl.model import ir
from thinknet_dsl.model.calls import bind_arguments
from thinknet_dsl.verify.decompose import DecompositionLimit, check_tree, explain_sequence, parse_sequence
from thinknet_dsl.verify.plan import Node, Step, leaves
from thinknet_dsl.verify.problem import ProblemContext

TOY = """\
domain toy "Moving things between places."

type thing
type place
predicate awake
predicate held(t: thing)
predicate put(t: thing, p: place)

action Look { requires awake effect awake }
action Take(t: thing) { requires not held(t) effect held(t) }
action Drop(t: thing, p: place) { requires held(t) effect put(t, p), not held(t) }
action Note(t: thing, what: text = "") { requires awake effect awake }

task Job(p: place, why: text = "") {
  subtasks Look, Move, Job
  sequence Look? Move(_, p)+
  sequence Job(p) Job(p)
  until "one place is left"
}

task Move(t: thing, p: place) {
  subtasks Take, Drop, Note, Pause
  sequence Take(t) (Note(t) | Pause)? Drop(t, p)
}

task Pause {
  subtasks Look, Pause
  sequence Look*
  sequence Pause
  until "never"
}

manager Job

problem tidy {
  objects {
    box: thing[3]
    home: place
    away: place aka "far"
  }
  init { awake }
  goal { put(box[1], home) }
  task Job(p = home)
}

problem anywhere {
  objects { box: thing[2]; home: place; away: place }
  goal { put(box[1], home) }
}
"""

AMBIGUOUS = """\
type thing
predicate seen(t: thing)
action X(t: thing) { requires seen(t) effect seen(t) }
task S(t: thing) {
  subtasks S, X
  sequence S(t) S(t)
  sequence S(t) S(t) S(t)
  sequence X(t)
  until "done"
}
manager S
problem many { objects { a: thing } goal { seen(a) } task S(t = a) }
"""


CHAIN = """\
type thing
predicate seen(t: thing)
action A(t: thing) { requires seen(t) effect seen(t) }
action B(t: thing) { requires seen(t) effect seen(t) }
action C(t: thing) { requires seen(t) effect seen(t) }
action D(t: thing) { requires seen(t) effect seen(t) }
task Chain(t: thing) {
  subtasks A, B, C, D, Chain
  sequence A(t) B(t) C(t) D(t) Chain(t)?
  until "done"
}
manager Chain
problem long { objects { a: thing } init { seen(a) } goal { seen(a) } task Chain(t = a) }
"""


def load(tmp_path: Path, text: str) -> ir.KnowledgeBase:
    path = tmp_path / "kb.tnet"
    path.write_text(text, encoding="utf-8")
    compilation = compile_file(path)
    assert compilation.ok, [str(d.message) for d in compilation.diagnostics]
    return compilation.kb


@pytest.fixture(scope="module")
def toy(tmp_path_factory: pytest.TempPathFactory) -> ir.KnowledgeBase:
    return load(tmp_path_factory.mktemp("toy"), TOY)


def steps(text: str) -> list[Step]:
    """`Take:box_1 Drop:box_1,home Look` -> steps, arguments by position of the action's parameters."""
    params = {"Take": ["t"], "Drop": ["t", "p"], "Note": ["t"], "Look": []}
    out = []
    for item in text.split():
        name, _, args = item.partition(":")
        out.append(Step(name, dict(zip(params[name], args.split(","), strict=False)) if args else {}))
    return out


def tidy(kb: ir.KnowledgeBase) -> ir.Problem:
    return kb.problems["tidy"]


# ----------------------------------------------------------------------------- explaining sequences


def test_a_simple_sequence_gets_its_tree(toy: ir.KnowledgeBase) -> None:
    plan = steps("Look Take:box_1 Drop:box_1,home Take:box_2 Note:box_2 Drop:box_2,home")
    tree = explain_sequence(ProblemContext(toy, tidy(toy)), None, plan)
    assert tree is not None and tree.task == "Job" and tree.parameters == {"p": "home"}
    assert [c.task for c in tree.children] == ["Look", "Move", "Move"]
    assert tree.children[2].parameters == {"t": "box_2", "p": "home"}
    assert leaves([tree], toy.tasks) == tuple(plan)
    assert not check_tree(ProblemContext(toy, tidy(toy)), [tree])


def test_bindings_are_unified_along_the_tree(toy: ir.KnowledgeBase) -> None:
    wrong_thing = steps("Take:box_1 Drop:box_2,home")  # Move(t, p): Take(t) ... Drop(t, p)
    found = parse_sequence(ProblemContext(toy, tidy(toy)), "Job", wrong_thing)
    assert found.tree is None and found.fitted == 1 and "Drop" in found.expected
    assert found.expected["Drop"] == ("Move",)
    wrong_place = steps("Take:box_1 Drop:box_1,away")  # the problem's task line says Job(p = home)
    assert explain_sequence(ProblemContext(toy, tidy(toy)), None, wrong_place) is None
    assert (
        explain_sequence(ProblemContext(toy, toy.problems["anywhere"]), None, wrong_place) is not None
    )  # p is free there
    split = steps("Take:box_1 Drop:box_1,away Take:box_2 Drop:box_2,home")  # two places: no single Job(p)
    assert explain_sequence(ProblemContext(toy, toy.problems["anywhere"]), None, split) is None


def test_an_alias_unifies_with_its_object(toy: ir.KnowledgeBase) -> None:
    plan = steps("Take:box_1 Drop:box_1,far Take:box_2 Drop:box_2,away")
    tree = explain_sequence(ProblemContext(toy, toy.problems["anywhere"]), "Job", plan)
    assert tree is None  # `anywhere` gives `away` no alias
    problem = tidy(toy).model_copy(update={"tasks": ()})
    tree = explain_sequence(ProblemContext(toy, problem), "Job", plan)
    assert tree is not None and tree.parameters == {"p": "away"}


def test_recursion_splits_the_job(toy: ir.KnowledgeBase) -> None:
    plan = steps("Look Take:box_1 Drop:box_1,home Look Take:box_2 Drop:box_2,home")  # two Looks: two Jobs
    tree = explain_sequence(ProblemContext(toy, tidy(toy)), None, plan)
    assert tree is not None and [c.task for c in tree.children] == ["Job", "Job"]
    assert all(c.parameters == {"p": "home"} for c in tree.children)


def test_nullable_and_unit_cycles_terminate(toy: ir.KnowledgeBase) -> None:
    empty = explain_sequence(ProblemContext(toy, tidy(toy)), "Pause", [])
    assert empty is not None and empty.children == []
    looks = explain_sequence(ProblemContext(toy, tidy(toy)), "Pause", steps("Look Look Look"))
    assert looks is not None and leaves([looks], toy.tasks) == tuple(steps("Look Look Look"))
    assert explain_sequence(ProblemContext(toy, tidy(toy)), "Pause", steps("Take:box_1")) is None
    assert explain_sequence(ProblemContext(toy, tidy(toy)), None, []) is None  # Job needs a Move


def test_an_empty_expansion_appears_as_a_childless_task(toy: ir.KnowledgeBase) -> None:
    move = explain_sequence(ProblemContext(toy, tidy(toy)), "Move", steps("Take:box_1 Drop:box_1,home"))
    assert [c.task for c in move.children] == ["Take", "Drop"]
    found = parse_sequence(ProblemContext(toy, tidy(toy)), "Move", steps("Take:box_1 Drop:box_1,home"))
    assert found.tree == move


def test_the_work_is_capped(tmp_path: Path) -> None:
    kb = load(tmp_path, AMBIGUOUS)
    plan = [Step("X", {"t": "a"})] * 60
    assert explain_sequence(ProblemContext(kb, kb.problems["many"]), None, plan[:9]) is not None
    with pytest.raises(DecompositionLimit, match="more than 2000 parser moves"):
        parse_sequence(ProblemContext(kb, kb.problems["many"]), "S", plan, limit=2000)


def test_recursion_and_ambiguity_stay_polynomial(tmp_path: Path, toy: ir.KnowledgeBase) -> None:
    kb = load(tmp_path, CHAIN)
    chain = [Step(name, {"t": "a"}) for name in "ABCD"]
    small, large = (parse_sequence(ProblemContext(kb, kb.problems["long"]), "Chain", chain * k) for k in (100, 200))
    assert small.tree is not None and large.tree is not None
    assert large.work <= 4.2 * small.work  # each level may end the plan: completions cascade, quadratic
    moves = [s for i in range(1, 4) for s in steps(f"Take:box_{i} Drop:box_{i},home")]
    small, large = (parse_sequence(ProblemContext(toy, tidy(toy)), "Job", moves * k) for k in (10, 20))
    assert large.work <= 8.5 * small.work  # `Job(p) Job(p)` splits a run every way: cubic at worst


# ----------------------------------------------------------------------------- checking trees


def test_tree_findings_name_the_node_path(toy: ir.KnowledgeBase) -> None:
    move = Node(
        task="Move",
        parameters={"t": "box_1", "p": "home"},
        children=(
            Node(task="Take", parameters={"t": "box_1"}),
            Node(task="Drop", parameters={"t": "box_2", "p": "home"}),
        ),
    )
    root = Node(task="Job", parameters={"p": "home"}, children=(Node(task="Look", parameters={}), move))
    (finding,) = check_tree(ProblemContext(toy, tidy(toy)), [root])
    assert finding.diagnostic.code == "TN709" and finding.node == "Job/2:Move/2:Drop"
    assert finding.diagnostic.span == toy.tasks["Move"].sequences[0].items[2].span


def test_tree_kinds_and_signatures(toy: ir.KnowledgeBase) -> None:
    bad = Node(
        task="Job",
        parameters={"p": "home", "q": 1},
        children=(
            Node(task="Look", parameters={}, children=(Node(task="Look", parameters={}),)),  # an action with children
            Node(
                task="Move",
                parameters={"t": "box_9", "p": "home"},
                children=(Node(task="Take", parameters={"t": "box_9"}), Node(task="Drop", parameters={"t": "box_9"})),
            ),
            Node(task="Mvoe", parameters={}),
        ),
    )
    found = {(f.diagnostic.code, f.node) for f in check_tree(ProblemContext(toy, tidy(toy)), [bad])}
    assert ("TN704", "Job") in found  # no parameter `q`
    assert ("TN706", "Job/1:Look") in found
    assert ("TN703", "Job/2:Move") in found and ("TN703", "Job/2:Move/1:Take") in found
    assert ("TN704", "Job/2:Move/2:Drop") in found  # `p` is missing
    assert ("TN702", "Job/3:Mvoe") in found
    assert ("TN706", "Job") in found  # `Mvoe` fits no pattern of Job


def test_a_childless_task_must_allow_the_empty_sequence(toy: ir.KnowledgeBase) -> None:
    move = Node(
        task="Move",
        parameters={"t": "box_1", "p": "home"},
        children=(
            Node(task="Take", parameters={"t": "box_1"}),
            Node(task="Pause", parameters={}),
            Node(task="Drop", parameters={"t": "box_1", "p": "home"}),
        ),
    )
    assert (
        check_tree(ProblemContext(toy, tidy(toy)), [Node(task="Job", parameters={"p": "home"}, children=(move,))]) == []
    )
    (empty,) = check_tree(
        ProblemContext(toy, tidy(toy)),
        [
            Node(
                task="Job",
                parameters={"p": "home"},
                children=(Node(task="Move", parameters={"t": "box_1", "p": "home"}),),
            )
        ],
    )
    assert empty.diagnostic.code == "TN706" and "is empty" in empty.diagnostic.message


def test_forest_roots_are_numbered(toy: ir.KnowledgeBase) -> None:
    roots = [
        Node(task="Look", parameters={}),
        Node(
            task="Move",
            parameters={"t": "box_1", "p": "home"},
            children=(Node(task="Take", parameters={"t": "box_1"}),),
        ),
    ]
    (finding,) = check_tree(ProblemContext(toy, tidy(toy)), roots, forest=True)
    assert finding.node == "2:Move" and finding.diagnostic.code == "TN706"


# ----------------------------------------------------------------------------- generated decompositions

MAX_DEPTH = 4


def _expand(draw: st.DrawFn, pattern: ir.Pattern, shallow: bool) -> list[ir.Word]:
    if isinstance(pattern, ir.Word):
        return [pattern]
    if isinstance(pattern, ir.Concat):
        return [w for item in pattern.items for w in _expand(draw, item, shallow)]
    if isinstance(pattern, ir.Choice):
        option = pattern.options[0] if shallow else draw(st.sampled_from(pattern.options))
        return _expand(draw, option, shallow)
    assert isinstance(pattern, ir.Repeat)
    high = pattern.high if pattern.high is not None else pattern.low + 2
    count = draw(st.integers(pattern.low, pattern.low if shallow else high))
    return [w for _ in range(count) for w in _expand(draw, pattern.body, shallow)]


def _derive(draw: st.DrawFn, kb: ir.KnowledgeBase, problem: ir.Problem, name: str, values: dict, depth: int) -> Node:
    """A random decomposition of `name`; deep down, the first sequence and option (never recursive here)."""
    word = kb.task_word(name)
    if isinstance(word, ir.Action):
        return Node(task=name, parameters=values)
    shallow = depth >= MAX_DEPTH
    pattern = word.sequences[0] if shallow else draw(st.sampled_from(word.sequences))
    children = []
    for pattern_word in _expand(draw, pattern, shallow):
        callee = kb.task_word(pattern_word.call.name)
        bound = bind_arguments(callee.name, callee.params, pattern_word.call.args).values
        kid: dict[str, str] = {}
        for param in callee.params:
            if param.type.name in kb.types:
                value = bound.get(param.name)
                if isinstance(value, ir.ObjectValue) and value.name != ir.UNBOUND:
                    kid[param.name] = values[value.name]
                else:
                    fitting = [o for o, d in problem.instances().items() if kb.is_subtype(d.type.name, param.type.name)]
                    kid[param.name] = draw(st.sampled_from(fitting))
        children.append(_derive(draw, kb, problem, callee.name, kid, depth + 1))
    return Node(task=name, parameters=values, children=tuple(children))


@st.composite
def decompositions(draw: st.DrawFn, kb: ir.KnowledgeBase) -> Node:
    return _derive(draw, kb, kb.problems["tidy"], "Job", {"p": "home"}, 0)


_TOY: list[ir.KnowledgeBase] = []


def toy_kb(tmp_path_factory: pytest.TempPathFactory) -> ir.KnowledgeBase:
    if not _TOY:
        _TOY.append(load(tmp_path_factory.mktemp("toy-property"), TOY))
    return _TOY[0]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_generated_decompositions_parse_back(tmp_path_factory: pytest.TempPathFactory, data: st.DataObject) -> None:
    kb = toy_kb(tmp_path_factory)
    problem = kb.problems["tidy"]
    tree = data.draw(decompositions(kb))
    assert check_tree(ProblemContext(kb, problem), [tree]) == []  # the generator writes valid trees
    flat = leaves([tree], kb.tasks)
    found = explain_sequence(ProblemContext(kb, problem), None, flat)
    assert found is not None
    assert leaves([found], kb.tasks) == flat
    assert check_tree(ProblemContext(kb, problem), [found]) == []


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_any_tree_returned_for_a_mutated_sequence_is_valid(
    tmp_path_factory: pytest.TempPathFactory, data: st.DataObject
) -> None:
    kb = toy_kb(tmp_path_factory)
    problem = kb.problems["tidy"]
    flat = list(leaves([data.draw(decompositions(kb))], kb.tasks))
    index = data.draw(st.integers(0, len(flat) - 1))
    change = data.draw(st.sampled_from(["drop", "swap", "object"]))
    if change == "drop":
        del flat[index]
    elif change == "swap" and index + 1 < len(flat):
        flat[index], flat[index + 1] = flat[index + 1], flat[index]
    elif flat[index].parameters:
        key = data.draw(st.sampled_from(sorted(flat[index].parameters)))
        flat[index] = Step(
            flat[index].action, {**flat[index].parameters, key: data.draw(st.sampled_from(["box_1", "away"]))}
        )
    found = explain_sequence(ProblemContext(kb, problem), None, flat)
    if found is not None:
        assert leaves([found], kb.tasks) == tuple(flat)
        assert check_tree(ProblemContext(kb, problem), [found]) == []
