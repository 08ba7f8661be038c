"""Domain constants (`constant red: colour`) through every stage: parse, check, fmt, the language
server's index, prompts, reply schemas and grammars, the PDDL/HDDL export (`:constants`) read back and
solved by the real planners, `solve`, `verify` and `plan --llm offline`."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from construct import export, fast_downward, invoke, where

from thinknet_dsl.backends.planning.solve import solve
from thinknet_dsl.backends.schema import ReplySchemas
from thinknet_dsl.compiler import compile_file
from thinknet_dsl.lsp.complete import complete
from thinknet_dsl.lsp.describe import describe
from thinknet_dsl.lsp.index import Symbol, SymbolIndex, index_module
from thinknet_dsl.model import ir
from thinknet_dsl.syntax.format import format_source
from thinknet_dsl.syntax.parse import parse_text
from thinknet_dsl.verify.plan import PlanFile, Step
from thinknet_dsl.verify.problem import ProblemContext
from thinknet_dsl.verify.report import verify

# `PaintRed` names the constant `red` in its effect; `PaintAll`'s sequence passes the constant `blue`.
PAINT = """\
domain paint "Paint things."

type thing
type colour

constant red: colour "The red paint."
constant blue: colour "the blue paint"

predicate painted(t: thing, c: colour)
predicate dry(t: thing)

manager PaintAll

/// Paint a thing in any colour.
action Paint(
  t: thing "what to paint",
  c: colour "which paint",
) {
  requires dry(t)
  effect   painted(t, c), not dry(t)
}

/// Paint a thing red.
action PaintRed(t: thing "what to paint") {
  requires dry(t)
  effect   painted(t, red), not dry(t)
}

/// Paint the first thing red and the second blue.
task PaintAll(
  a: thing "painted red",
  b: thing "painted blue",
) {
  subtasks PaintRed, Paint
  sequence PaintRed(a) Paint(b, blue)
}

problem two {
  describe "Paint x red and y blue."
  objects {
    x: thing
    y: thing
  }
  init {
    dry(x), dry(y)
  }
  goal {
    painted(x, red), painted(y, blue)
  }
  task PaintAll(x, y)
}
"""
PLAN = [("PaintRed", {"t": "x"}), ("Paint", {"t": "y", "c": "blue"})]


@pytest.fixture()
def paint(tmp_path: Path) -> Path:
    path = tmp_path / "paint.tnet"
    path.write_text(PAINT, encoding="utf-8")
    return path


@pytest.fixture()
def kb(paint: Path) -> ir.KnowledgeBase:
    return compile_file(paint).kb


def codes(source: str, tmp_path: Path) -> list[tuple[str, int, int]]:
    path = tmp_path / "kb.tnet"
    path.write_text(source, encoding="utf-8")
    return [(d.code, d.span.line, d.span.column) for d in compile_file(path).diagnostics if d.is_error]


# ----------------------------------------------------------------------------- the language


def test_constants_check_clean_and_are_objects_of_every_problem(paint: Path, kb: ir.KnowledgeBase) -> None:
    assert invoke("check", str(paint)) == (0, "All clear: 1 file(s) checked, no problems.\n")
    assert {n: (c.type.name, c.doc) for n, c in kb.constants.items()} == {
        "red": ("colour", "The red paint."),
        "blue": ("colour", "the blue paint"),
    }
    objects = kb.problems["two"].instances()
    assert list(objects) == ["red", "blue", "x", "y"] and objects["red"].constant and not objects["x"].constant


def test_a_list_of_constants_with_a_doc_comment_formats_one_a_line() -> None:
    loose = PAINT.replace(
        'constant red: colour "The red paint."\nconstant blue: colour "the blue paint"\n',
        "/// a paint\nconstant red, blue: colour\n",
    )
    module = parse_text(loose, "<string>").module
    assert [(d.name, d.doc) for d in module.declarations if isinstance(d, ir.Constant)] == [
        ("red", "a paint"),
        ("blue", "a paint"),
    ]
    assert 'constant red: colour "a paint"\nconstant blue: colour "a paint"\n' in format_source(loose)
    assert format_source(PAINT) == PAINT


@pytest.mark.parametrize(
    ("old", "new", "code", "marker"),
    [
        # an undeclared name in an effect is neither a parameter nor a constant
        ("painted(t, red), not", "painted(t, green), not", "TN204", "green"),
        # a constant's type is checked where it is used
        ("painted(t, red), not", "painted(red, red), not", "TN207", "red, red"),
        # a parameter, or a problem's object, named like a constant
        ('PaintRed(t: thing "what', 'PaintRed(red: thing "what', "TN212", "red: thing"),
        ("    x: thing\n", "    x: thing\n    blue: colour\n", "TN212", "blue: colour\n"),
        # a constant of an undeclared type
        ('constant blue: colour "the', 'constant blue: color "the', "TN202", "color"),
        # two constants of one name
        ('constant blue: colour "the', 'constant red: colour "the', "TN205", 'red: colour "the'),
    ],
)
def test_misused_constants_are_located_errors(tmp_path: Path, old: str, new: str, code: str, marker: str) -> None:
    assert old in PAINT
    changed = PAINT.replace(old, new)
    assert (code, *where(changed, marker)) in codes(changed, tmp_path)


# ----------------------------------------------------------------------------- the language server


def test_the_index_resolves_constants_across_an_import() -> None:
    lib_text = PAINT[: PAINT.index("predicate painted")]
    main_text = 'import "lib.tnet"\n\n' + PAINT[PAINT.index("predicate painted") :]
    lib = parse_text(lib_text, "lib.tnet").module
    root = parse_text(main_text, "main.tnet").module
    symbols = SymbolIndex([lib, root], [index_module(lib), index_module(root)])
    red = Symbol("constant", "red")
    assert symbols.definition(red).span.file == "lib.tnet"
    uses = [(o.span.file, o.span.line) for o in symbols.occurrences(red) if not o.definition]
    line = main_text[: main_text.index("painted(t, red)")].count("\n") + 1
    goal = main_text[: main_text.index("painted(x, red)")].count("\n") + 1
    assert uses == [("main.tnet", line), ("main.tnet", goal)]
    use = symbols.at("main.tnet", line, main_text.split("\n")[line - 1].index("red") + 1)
    assert use.symbol == red
    assert describe(red, symbols.node(red), symbols).startswith("```tnet\nconstant red: colour\n```")
    # the parameters of a word stay its own
    assert symbols.at("main.tnet", line, main_text.split("\n")[line - 1].index("(t,") + 2).symbol.kind == "param"
    # completion offers the constants where an action's atoms, a pattern's call and a problem take values
    for before in ("painted(t, red), not", "PaintRed(a) Paint(b, blue", "painted(x, red), painted(y, blue"):
        offset = main_text.index(before) + len(before) - 3 - (before.endswith("not") * 8)
        labels = [c.label for c in complete(main_text, offset, symbols)]
        assert {"red", "blue"} <= set(labels), (before, labels)


# ----------------------------------------------------------------------------- prompts, schemas, grammars


def test_prompt_lists_constants_among_the_objects_and_fixes_a_pattern_constant(paint: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    code, output = invoke("compile", str(paint), "-t", "prompt", "-t", "gbnf", "--problem", "two", "-o", str(out))
    assert code == 0 and "warning" not in output, output
    prompt = (out / "PaintAll.prompt.txt").read_text(encoding="utf-8")
    assert '- "blue" for `Paint.c`' in prompt  # the pattern's constant, a fixed value
    assert "- `blue` (colour): the blue paint" in prompt
    grammar = (out / "PaintAll.gbnf").read_text(encoding="utf-8")
    assert '\\"c\\": \\"blue\\"' in grammar


def test_reply_schemas_count_constants_among_the_objects_of_their_type(kb: ir.KnowledgeBase) -> None:
    schemas = ReplySchemas(kb, "two")
    assert schemas.choices("colour") == ["red", "blue"] and schemas.choices("thing") == ["x", "y"]
    (word,) = (w for w in ir_words(kb.tasks["PaintAll"]) if w.call.name == "Paint")
    assert schemas.fixed(word, {"a": "x", "b": "y"}) == {"t": "y", "c": "blue"}


def ir_words(task: ir.Task) -> list[ir.Word]:
    from thinknet_dsl.model.patterns import walk

    return [n for p in task.sequences for n in walk(p) if isinstance(n, ir.Word)]


# ----------------------------------------------------------------------------- PDDL and HDDL


@pytest.fixture()
def exported(paint: Path, tmp_path: Path) -> Path:
    return export(paint, tmp_path / "planning", "two")


@pytest.mark.extra("planners")
@pytest.mark.parametrize("ext", ["pddl", "hddl"])
def test_the_export_declares_constants_in_the_domain_only(exported: Path, ext: str) -> None:
    from unified_planning.io import PDDLReader

    domain = (exported / f"paint.domain.{ext}").read_text(encoding="utf-8")
    problem = (exported / f"two.problem.{ext}").read_text(encoding="utf-8")
    constants = domain.split("(:constants", 1)[1].split(")", 1)[0].split()
    assert sorted(constants) == ["-", "blue", "colour", "red"] and "(painted ?t red)" in domain
    assert problem.split("(:objects", 1)[1].split(")", 1)[0].split() == ["x", "y", "-", "thing"]
    read = PDDLReader().parse_problem(str(exported / f"paint.domain.{ext}"), str(exported / f"two.problem.{ext}"))
    assert sorted(o.name for o in read.all_objects) == ["blue", "red", "x", "y"]
    if ext == "hddl":
        (method,) = read.methods
        assert [str(s.parameters[-1]) for s in method.subtasks][-1] == "blue"


@pytest.mark.extra("planners")
def test_fast_downward_solves_the_exported_files(exported: Path, tmp_path: Path) -> None:
    steps = fast_downward(exported, "paint", "two")
    steps = sorted(steps)
    assert steps in (["(paint x red)", "(paint y blue)"], ["(paint y blue)", "(paintred x)"])


# ----------------------------------------------------------------------------- solve, verify, plan


@pytest.mark.extra("planners")
def test_solve_flat_and_hierarchical_and_verify(kb: ir.KnowledgeBase) -> None:
    flat, _ = solve(kb, "two")  # Fast Downward
    assert sorted(json.dumps(s["parameters"], sort_keys=True) for s in flat["subtask_sequence"])[0] in (
        '{"c": "blue", "t": "y"}',
        '{"c": "red", "t": "x"}',
    )
    htn, _ = solve(kb, "two", hierarchical=True)  # Aries, through the method that passes `blue`
    assert [(s["action"], s["parameters"]) for s in htn["subtask_sequence"]] == PLAN
    context = ProblemContext(kb, kb.problems["two"])
    for plan in (flat, htn):
        steps = tuple(Step(s["action"], s["parameters"]) for s in plan["subtask_sequence"])
        report = verify(context, PlanFile("plan.json", steps))
        assert report.execution.stopped is None and report.cross.valid is True


@pytest.mark.extra("planners")
def test_verify_holds_a_pattern_constant_fixed(kb: ir.KnowledgeBase) -> None:
    context = ProblemContext(kb, kb.problems["two"])
    good = verify(context, PlanFile("plan.json", tuple(Step(a, p) for a, p in PLAN)))
    assert good.valid
    red = [PLAN[0], ("Paint", {"t": "y", "c": "red"})]  # runs, but the sequence fixes `blue`
    bad = verify(context, PlanFile("plan.json", tuple(Step(a, p) for a, p in red)))
    assert not bad.valid and "TN707" in {f.diagnostic.code for f in bad.findings}


@pytest.mark.extra("planners")
def test_solve_and_plan_offline_on_the_command_line(paint: Path, tmp_path: Path) -> None:
    for mode in ("--flat", "--hierarchical"):
        code, output = invoke("solve", str(paint), "--problem", "two", mode, "-o", str(tmp_path / "plan.json"))
        assert code == 0 and "verified" in output, output
    run = tmp_path / "run.json"
    code, output = invoke("plan", str(paint), "--problem", "two", "--llm", "offline", "-o", str(run))
    assert code == 0, output
    tree = json.loads(run.read_text(encoding="utf-8"))["tree"]
    root = tree[0] if isinstance(tree, list) else tree
    assert [(c["task"], c["parameters"]) for c in root["children"]] == PLAN
    code, output = invoke("verify", str(paint), str(run), "--problem", "two")
    assert code == 0 and "is valid" in output, output


def test_the_reply_validator_holds_a_pattern_constant(kb: ir.KnowledgeBase) -> None:
    from thinknet_dsl.runtime import ReplyValidator

    validator = ReplyValidator(ProblemContext(kb, kb.problems["two"]))
    values = {"a": "x", "b": "y"}
    good = validator.validate(
        "PaintAll", values, {"subtask_sequence": [{"action": a, "parameters": p} for a, p in PLAN]}
    )
    assert good.ok and [(c.task, c.parameters) for c in good.children] == PLAN
    red = [PLAN[0], ("Paint", {"t": "y", "c": "red"})]
    bad = validator.validate("PaintAll", values, {"subtask_sequence": [{"action": a, "parameters": p} for a, p in red]})
    assert [str(f) for f in bad.findings] == [
        "step 2 `Paint`: `c` is `red`, but the pattern of `PaintAll` binds it to the constant `blue`: use `blue`"
    ]
