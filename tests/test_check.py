"""The static checker: one fixture per code that triggers it, and a near-identical one that does not.

Fixtures mark the position a diagnostic must point at with `»`; `BASE` (imported by every
fixture) declares a few types, predicates and actions that the fixtures use.
"""

from __future__ import annotations

import re
import textwrap
import time
from pathlib import Path
from typing import NamedTuple

import pytest

from thinknet_dsl.base.suggest import did_you_mean
from thinknet_dsl.check import RULES, check
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.diagnostics.codes import CODES
from thinknet_dsl.model import ir
from thinknet_dsl.syntax.load import load

EXAMPLES = sorted(Path(__file__).parent.parent.joinpath("examples").glob("*.tnet"))
MARK = "»"
BASE = """\
type part
type place
type screw : part
predicate holding(p: part)
predicate at(p: part, l: place)
action Pick(p: part) { requires not holding(p); effect holding(p) }
action Put(p: part, l: place) { requires holding(p); effect at(p, l), not holding(p) }
"""
TIDY = "task Tidy(p: part) { subtasks Pick, Put; sequence (Pick(p) Put(p, _))+ }\n"


def diagnose(tmp_path: Path, source: str) -> tuple[list[Diagnostic], tuple[int, int] | None]:
    """Load + check `source` (importing BASE); also the (line, column) of its `»` mark, if any."""
    text = textwrap.dedent(source)
    at = text.find(MARK)
    mark = (text.count("\n", 0, at) + 1, at - text.rfind("\n", 0, at)) if at >= 0 else None
    (tmp_path / "base.tnet").write_text(BASE, encoding="utf-8")
    root = tmp_path / "main.tnet"
    root.write_text(text.replace(MARK, "") + '\nimport "base.tnet"\n', encoding="utf-8")
    resolution = load(root)
    return resolution.diagnostics + check(resolution.kb, resolution.broken_names), mark


class Case(NamedTuple):
    id: str
    bad: str
    good: str
    message: str

    @property
    def code(self) -> str:
        return self.id.split("-")[0]


PROBLEM = """\
problem lunch {{
  objects {{ cup: part; shelf: place }}
  init {{ {init} }}
  goal {{ holding(cup) }}
  {start}
}}
"""

CASES = [
    # ------------------------------------------------------------------ TN2xx names and types
    Case(
        "TN201-sequence",
        "task Tidy(p: part) {\n  subtasks Pick\n  sequence »Pikc(p)\n}",
        "task Tidy(p: part) {\n  subtasks Pick\n  sequence Pick(p)\n}",
        "no task or action is called `Pikc`",
    ),
    Case("TN201-manager", TIDY + "manager »Tidyy", TIDY + "manager Tidy", "no task is called `Tidyy`"),
    Case(
        "TN202-param",
        "action Hold(p: »prat) { requires not holding(p); effect holding(p) }",
        "action Hold(p: part) { requires not holding(p); effect holding(p) }",
        "type `prat` is not declared",
    ),
    Case(
        "TN202-list",
        "task Tidy(ps: »list) { subtasks Pick; sequence Pick(_)+ }",
        "task Tidy(ps: list[part]) { subtasks Pick; sequence Pick(_)+ }",
        "`list` needs an item type",
    ),
    Case(
        "TN202-item",
        "task Tidy(n: »int[part]) { subtasks Pick; sequence Pick(_)+ }",
        "task Tidy(n: int) { subtasks Pick; sequence Pick(_)+ }",
        "`int` takes no item type",
    ),
    Case("TN202-parent", "type cup : »dish", "type cup : part", "type `dish` is not declared"),
    Case(
        "TN202-object",
        PROBLEM.format(init="", start="").replace("cup: part", "cup: »mug"),
        PROBLEM.format(init="", start=""),
        "type `mug` is not declared",
    ),
    Case(
        "TN202-constant",
        "constant spare: »prat",
        "constant spare: part",
        "type `prat` is not declared",
    ),
    Case(
        "TN202-builtin-object",
        PROBLEM.format(init="", start="").replace("shelf: place", "shelf: »text"),
        PROBLEM.format(init="", start=""),
        "object `shelf` needs an object type, but `text` is built in",
    ),
    Case(
        "TN203",
        "action Hold(p: part) { requires »holdng(p); effect holding(p) }",
        "action Hold(p: part) { requires not holding(p); effect holding(p) }",
        "predicate `holdng`, which is not declared",
    ),
    Case(
        "TN204-atom",
        "action Hold(p: part) { requires not holding(»q); effect holding(p) }",
        "action Hold(p: part) { requires not holding(p); effect holding(p) }",
        "`q` is not a parameter of action `Hold`",
    ),
    Case(
        "TN204-pattern",
        "task Tidy(p: part) { subtasks Pick; sequence Pick(»q) }",
        "task Tidy(p: part) { subtasks Pick; sequence Pick(_) }",
        "`q` is not a parameter of task `Tidy`",
    ),
    Case(
        "TN204-skill",
        'action Hold(p: part) { requires not holding(p); effect holding(p); skill arm.hold(»q, "firm") }',
        'action Hold(p: part) { requires not holding(p); effect holding(p); skill arm.hold(p, "firm") }',
        "`q` is not a parameter of action `Hold`",
    ),
    Case(
        "TN204-constant",
        "type colour\nconstant red: colour\naction Hold(p: part) { requires not holding(p); effect holding(»blue) }",
        "type colour\nconstant red: colour\naction Hold(p: part) { requires not holding(p); effect holding(p) }",
        "`blue` is not a parameter of action `Hold`",
    ),
    Case(
        "TN212-param",
        "constant spare: part\naction Hold(»spare: part) { requires not holding(spare); effect holding(spare) }",
        "constant spare: part\naction Hold(p: part) { requires not holding(p); effect holding(spare) }",
        "parameter `spare` of `Hold` has the name of a constant",
    ),
    Case(
        "TN212-object",
        "constant spare: part\nproblem kit { objects { »spare: part }; goal { holding(spare) } }",
        "constant spare: part\nproblem kit { objects { other: part }; goal { holding(spare) } }",
        "object `spare` of problem `kit` has the name of a constant",
    ),
    Case(
        "TN212-counted",
        "constant screw_2: part\nproblem kit { objects { »screw: part[3] }; goal { holding(screw_2) } }",
        "constant screw_4: part\nproblem kit { objects { screw: part[3] }; goal { holding(screw_4) } }",
        "object `screw_2` of problem `kit` has the name of a constant",
    ),
    Case(
        "TN206-atom",
        "action Hold(p: part, l: place) { requires »at(p); effect at(p, l) }",
        "action Hold(p: part, l: place) { requires not at(p, l); effect at(p, l) }",
        "predicate `at` takes 2 arguments, but 1 is given",
    ),
    Case(
        "TN206-call",
        "task Tidy(p: part) { subtasks Pick; sequence Pick(p, »p) }",
        "task Tidy(p: part) { subtasks Pick; sequence Pick(p) }",
        "`Pick` takes 1 argument",
    ),
    Case(
        "TN206-start",
        TIDY + PROBLEM.format(init="", start="task Tidy(cup, »shelf)"),
        TIDY + PROBLEM.format(init="", start="task Tidy(cup)"),
        "`Tidy` takes 1 argument",
    ),
    Case(
        "TN207-atom",
        "action Hold(p: part, l: place) { requires not holding(»l); effect holding(p), at(p, l) }",
        "action Hold(p: part, l: place) { requires not holding(p); effect holding(p), at(p, l) }",
        "parameter `p` of predicate `holding` takes `part`",
    ),
    Case(
        "TN207-subtype",
        "action Hold(s: place) { requires not holding(»s); effect holding(s) }",
        "action Hold(s: screw) { requires not holding(s); effect holding(s) }",
        "`s` is a parameter of type `place`",
    ),
    Case(
        "TN207-literal",
        'task Tidy(p: part) { subtasks Pick; sequence Pick(»"cup") }',
        "task Tidy(p: part) { subtasks Pick; sequence Pick(p) }",
        '"cup" is text, but parameter `p` of `Pick` takes `part`',
    ),
    Case(
        "TN207-number",
        "task Count(n: float) { subtasks Pick; sequence Pick(_) }\n"
        "task Tidy(k: text) { subtasks Count; sequence Count(»k) }",
        "task Count(n: float) { subtasks Pick; sequence Pick(_) }\n"
        "task Tidy(k: int) { subtasks Count; sequence Count(k) }",
        "`k` has type `text`, but parameter `n` of `Count` takes `float`",
    ),
    Case(
        "TN207-list",
        "task Many(ps: list[part]) { subtasks Pick; sequence Pick(_)+ }\n"
        "task Tidy(ls: list[place]) { subtasks Many; sequence Many(»ls) }",
        "task Many(ps: list[part]) { subtasks Pick; sequence Pick(_)+ }\n"
        "task Tidy(ls: list[screw]) { subtasks Many; sequence Many(ls) }",
        "`ls` has type `list[place]`, but parameter `ps` of `Many` takes `list[part]`",
    ),
    Case(
        "TN207-start",
        TIDY + PROBLEM.format(init="", start="task Tidy(»3)"),
        TIDY + PROBLEM.format(init="", start="task Tidy(cup)"),
        "3 is int, but parameter `p` of `Tidy` takes `part`",
    ),
    Case(
        "TN208",
        "task Tidy(p: part) { subtasks Pick; sequence Pick(»q=p) }",
        "task Tidy(p: part) { subtasks Pick; sequence Pick(p=p) }",
        "`Pick` has no parameter `q`",
    ),
    Case(
        "TN208-start",
        TIDY + PROBLEM.format(init="", start="task Tidy(»part=cup)"),
        TIDY + PROBLEM.format(init="", start="task Tidy(p=cup)"),
        "`Tidy` has no parameter `part`",
    ),
    Case("TN209", "type a : »b\ntype b : a", "type a\ntype b : a", "cycle: `a` -> `b` -> `a`"),
    Case(
        "TN405",
        "predicate labelled(p: part, l: »text)",
        "predicate labelled(p: part, l: place)",
        "parameter `l` of predicate `labelled` has the built-in type `text`",
    ),
    # ------------------------------------------------------------------ TN3xx structure
    Case(
        "TN301",
        "task Tidy(p: part) { subtasks Pick; sequence Pick(p) »Put(p, _) }",
        "task Tidy(p: part) { subtasks Pick, Put; sequence Pick(p) Put(p, _) }",
        "uses `Put`, which is not in its `subtasks`",
    ),
    Case(
        "TN302",
        'task »Plan(g: text) {\n  subtasks Plan, Pick\n  sequence Plan{2,4}\n  until "one step is left"\n}',
        'task Plan(g: text) {\n  subtasks Plan, Pick\n  sequence Pick(_) | Plan{2,4}\n  until "one step is left"\n}',
        "every sequence of `Plan` contains `Plan` again",
    ),
    Case(
        "TN303",
        "task »Plan(g: text) {\n  subtasks Plan, Pick\n  sequence Pick(_) | Plan{2,4}\n}",
        'task Plan(g: text) {\n  subtasks Plan, Pick\n  sequence Pick(_) | Plan{2,4}\n  until "one step is left"\n}',
        "task `Plan` can expand into itself but has no `until`",
    ),
    Case(
        "TN304",
        "manager Tidy\n"
        "task Tidy(p: part) { subtasks Pick, Put; sequence Pick(p) Put(p, _) }\n"
        "task »Spare(p: part) { subtasks Pick; sequence Pick(p) }",
        "manager Tidy\n"
        "task Tidy(p: part) { subtasks Pick, Put, Spare; sequence Pick(p) Put(p, _) Spare(p)? }\n"
        "task Spare(p: part) { subtasks Pick; sequence Pick(p) }",
        "task `Spare` cannot be reached from the manager",
    ),
    Case(
        "TN305",
        "task »Tidy(p: part) { subtasks Pick }",
        "task Tidy(p: part) { subtasks Pick; sequence Pick(p) }",
        "task `Tidy` has no `sequence`",
    ),
    Case(
        "TN306",
        "task Tidy(p: part) { subtasks Pick, »Put; sequence Pick(p) }",
        "task Tidy(p: part) { subtasks Pick, Put; sequence Pick(p) Put(p, _)? }",
        "`Put` is a subtask of `Tidy` but appears in none of its sequences",
    ),
    Case(
        "TN307",
        "domain »kit\ntask Tidy(p: part) { subtasks Pick; sequence Pick(p) }",
        "domain kit\nmanager Tidy\ntask Tidy(p: part) { subtasks Pick; sequence Pick(p) }",
        "knowledge base `kit` declares no `manager`",
    ),
    Case(
        "TN308-action",
        "action Hold(p: part, »l: place) { requires not holding(p); effect holding(p) }",
        "action Hold(p: part, l: place) { requires not holding(p); effect holding(p), at(p, l) }",
        "parameter `l` of `Hold` is used by no condition, effect or skill",
    ),
    Case(
        "TN308-task",
        "task Tidy(p: part, »q: part) { subtasks Pick; sequence Pick(p) }",
        "task Tidy(p: part, q: text) { subtasks Pick; sequence Pick(p) }",
        "parameter `q` of `Tidy` is used by no call in its sequences",
    ),
    Case(
        "TN309",
        "predicate »clean(p: part)\naction Wash(p: part) { requires not holding(p); effect holding(p) }",
        "predicate clean(p: part)\naction Wash(p: part) { requires not clean(p); effect clean(p) }",
        "predicate `clean` is used in no condition, effect or state",
    ),
    Case(
        "TN310",
        "action »Wave(p: part) { requires holding(p) }",
        "action Wave(p: part) { requires holding(p) }\ntask Greet(p: part) { subtasks Wave; sequence Wave(p) }",
        "action `Wave` changes nothing and no task uses it, so no plan needs it",
    ),
    Case(
        "TN310-neither",
        "action »Report {}",
        "action Report {}\ntask Close { subtasks Report; sequence Report }",
        "action `Report` changes nothing and no task uses it, so no plan needs it",
    ),
    Case(
        "TN311-reversed",
        "task Tidy(p: part) { subtasks Pick; sequence »Pick(p){3,1} }",
        "task Tidy(p: part) { subtasks Pick; sequence Pick(p){1,3} }",
        "repetition `{3,1}` in task `Tidy` fits no count",
    ),
    Case(
        "TN311-zero",
        "task Tidy(p: part) { subtasks Pick, Put; sequence Pick(p) »Put(p, _){0} }",
        "task Tidy(p: part) { subtasks Pick, Put; sequence Pick(p) Put(p, _){0,1} }",
        "repetition `{0}` in task `Tidy` repeats zero times",
    ),
    Case(
        "TN311-too-large",
        "task Tidy(p: part) { subtasks Pick; sequence »Pick(p){1,99999999} }",
        "task Tidy(p: part) { subtasks Pick; sequence Pick(p){1,99} }",
        "a sequence of task `Tidy` is too large to check",
    ),
    Case("TN312", TIDY + "robot arm { can Pick, »Tidy }", TIDY + "robot arm { can Pick, Put }", "which is a task"),
    Case("TN313-manager", TIDY + "manager »Pick", TIDY + "manager Tidy", "names `Pick`, which is an action"),
    Case(
        "TN313-start",
        TIDY + PROBLEM.format(init="", start="task »Pick(cup)"),
        TIDY + PROBLEM.format(init="", start="task Tidy(cup)"),
        "problem `lunch` names `Pick`, which is an action",
    ),
    Case(
        "TN314",
        TIDY + "task Stow(p: part) { subtasks Put; sequence Put(p, _) }\n"
        "planner a { tasks Tidy }\nplanner b { tasks »Tidy }",
        TIDY + "task Stow(p: part) { subtasks Put; sequence Put(p, _) }\n"
        "planner a { tasks Tidy }\nplanner b { tasks Stow }",
        "`Tidy` belongs to planner `a` and to planner `b`",
    ),
    Case(
        "TN315",
        'task Tidy(g: text) { subtasks Pick; sequence Pick(_); clarify »gg "Restate it." }',
        'task Tidy(g: text) { subtasks Pick; sequence Pick(_); clarify g "Restate it." }',
        "`clarify gg` names no parameter of task `Tidy`",
    ),
    Case(
        "TN316",
        "task Tidy(p: part) { subtasks Pick; sequence Pick(p); sequence »Pick(p){0} }",
        "task Tidy(p: part) { subtasks Pick; sequence Pick(p); sequence Pick(p){0,1} }",
        "can only match the empty sequence",
    ),
    # ------------------------------------------------------------------ TN4xx problems
    Case(
        "TN401",
        PROBLEM.format(init="at(cup, »shelff)", start=""),
        PROBLEM.format(init="at(cup, shelf)", start=""),
        "`shelff` is not an object of problem `lunch`",
    ),
    Case(
        "TN401-counted",
        "problem p { objects { cup: part[2] }; goal { holding(»cup[3]) } }",
        "problem p { objects { cup: part[2] }; goal { holding(cup[2]) } }",
        "`cup_3` is not an object of problem `p`",
    ),
    Case(
        "TN401-start",
        TIDY + PROBLEM.format(init="", start="task Tidy(»mug)"),
        TIDY + PROBLEM.format(init="", start="task Tidy(cup)"),
        "`mug` is not an object of problem `lunch`",
    ),
    Case(
        "TN402-alias",
        'problem p { objects { »rod: part aka "shaft"; shaft: part }; goal { holding(rod) } }',
        'problem p { objects { rod: part aka "drive shaft"; shaft: part }; goal { holding(rod) } }',
        'alias "shaft" of object `rod` is already the name of object `shaft`',
    ),
    Case(
        "TN402-alias-twice",
        'problem p { objects { »rod: part aka "shaft", "shaft" }; goal { holding(rod) } }',
        'problem p { objects { rod: part aka "shaft", "drive shaft" }; goal { holding(rod) } }',
        'alias "shaft" of object `rod` is given twice',
    ),
    Case(
        "TN402-name",
        "problem p { objects { cup: part; »cup: part }; goal { holding(cup) } }",
        "problem p { objects { cup: part; mug: part }; goal { holding(cup) } }",
        "object `cup` is declared twice",
    ),
    Case(
        "TN402-counted",
        "problem p { objects { screw: part[2]; »screw_1: part }; goal { holding(screw_1) } }",
        "problem p { objects { screw: part[2]; screw_3: part }; goal { holding(screw_1) } }",
        "object `screw_1` is also one of the counted objects `screw`",
    ),
    Case(
        "TN403",
        "problem p { objects { »screw: part[0] }; goal { holding(screw_1) } }",
        "problem p { objects { screw: part[1] }; goal { holding(screw_1) } }",
        "object `screw` has count 0",
    ),
    Case(
        "TN406",
        "problem p { objects { »screw: part[100000000] }; goal { holding(screw_1) } }",
        "problem p { objects { screw: part[10000] }; goal { holding(screw_1) } }",
        "object `screw` counts 100,000,000 objects, over the limit of 10,000",
    ),
    Case(
        "TN406-problem",
        "problem »p { objects { a, b, c, d, e, f: part[9000] }; goal { holding(a_1) } }",
        "problem p { objects { a, b, c, d, e: part[9000] }; goal { holding(a_1) } }",
        "problem `p` has 54,000 objects, over the limit of 50,000",
    ),
    Case(
        "TN404",
        "problem »p { objects { cup: part }; init { holding(cup) } }",
        "problem p { objects { cup: part }; init { holding(cup) }; goal { not holding(cup) } }",
        "problem `p` declares no goal",
    ),
    # ------------------------------------------------------------------ TN5xx examples and tests
    Case(
        "TN501",
        TIDY + 'example e for Tidy { input { p = "cup" }; output { Pick(cup) »Pick(cup) Put(cup, shelf) } }',
        TIDY + 'example e for Tidy { input { p = "cup" }; output { Pick(cup) Put(cup, shelf) } }',
        "step 2 `Pick` cannot follow `Pick`; expected `Put`",
    ),
    Case(
        "TN502-key",
        TIDY + 'example »e for Tidy { input { p = "cup", q = 1 }; output { Pick(cup) Put(cup, shelf) } }',
        TIDY + 'example e for Tidy { input { p = "cup" }; output { Pick(cup) Put(cup, shelf) } }',
        "example `e` gives `q`, which is not a parameter of task `Tidy`",
    ),
    Case(
        "TN502-missing",
        TIDY + "example »e for Tidy { output { Pick(cup) Put(cup, shelf) } }",
        TIDY + 'example e for Tidy { input { p = "cup" }; output { Pick(cup) Put(cup, shelf) } }',
        "example `e` gives no `p`, and the parameter has no default",
    ),
    Case(
        "TN502-type",
        TIDY + "example »e for Tidy { input { p = 3 }; output { Pick(cup) Put(cup, shelf) } }",
        TIDY + 'example e for Tidy { input { p = "cup" }; output { Pick(cup) Put(cup, shelf) } }',
        "input `p` of example `e` is int, but the parameter takes `part`",
    ),
    Case(
        "TN503-subtask",
        TIDY + 'example e for Tidy { input { p = "cup" }; output { Pick(cup) Put(cup, shelf) »Wipe } }',
        TIDY + 'example e for Tidy { input { p = "cup" }; output { Pick(cup) Put(cup, shelf) } }',
        "step `Wipe` is not a subtask of `Tidy`",
    ),
    Case(
        "TN503-arity",
        TIDY + 'example e for Tidy { input { p = "cup" }; output { Pick(cup, »cup) Put(cup, shelf) } }',
        TIDY + 'example e for Tidy { input { p = "cup" }; output { Pick(cup) Put(cup, shelf) } }',
        "`Pick` takes 1 argument",
    ),
    Case(
        "TN503-keyword",
        TIDY + 'example e for Tidy { input { p = "cup" }; output { Pick(»part=cup) Put(cup, shelf) } }',
        TIDY + 'example e for Tidy { input { p = "cup" }; output { Pick(p=cup) Put(cup, shelf) } }',
        "`Pick` has no parameter `part`",
    ),
    Case(
        "TN503-literal",
        TIDY + 'example e for Tidy { input { p = "cup" }; output { Pick(cup) Put(cup, »3) } }',
        TIDY + 'example e for Tidy { input { p = "cup" }; output { Pick(cup) Put(cup, "shelf") } }',
        "int is passed to `l` of `Put`, which takes `place`",
    ),
    Case(
        "TN504-problem",
        PROBLEM.format(init="", start="") + "test t { problem »lnch }",
        PROBLEM.format(init="", start="") + "test t { problem lunch }",
        "test `t` uses problem `lnch`, which is not declared",
    ),
    Case(
        "TN504-plan",
        TIDY + "test t { assert plan contains Pick(cup) »Tidy(cup) }",
        TIDY + "test t { assert plan contains Pick(cup) Put(cup, shelf) }",
        "expects `Tidy` in a plan, but it is a task",
    ),
    Case(
        "TN504-expands",
        TIDY + "test t { assert expands »Pick }",
        TIDY + "test t { assert expands Tidy }",
        "expects `Pick` to expand, but it is an action",
    ),
]


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_fixture_is_reported_at_the_mark(tmp_path: Path, case: Case) -> None:
    diagnostics, mark = diagnose(tmp_path, case.bad)
    found = [d for d in diagnostics if d.code == case.code and d.span and d.span.file.endswith("main.tnet")]
    assert found, f"no {case.code} in {[(d.code, d.message) for d in diagnostics]}"
    assert mark is not None and (found[0].span.line, found[0].span.column) == mark
    assert any(case.message in d.message for d in found), [d.message for d in found]
    assert all(d.level is CODES[case.code].severity and d.help for d in found)


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_near_identical_good_fixture_is_not(tmp_path: Path, case: Case) -> None:
    diagnostics, _ = diagnose(tmp_path, case.good)
    assert case.code not in {d.code for d in diagnostics}
    assert [d for d in diagnostics if d.is_error] == []


def test_every_checker_code_has_a_fixture_and_documentation() -> None:
    by_resolver = {"TN205", "TN211"}
    checker_codes = {c for c in CODES if c[2] in "2345"} - by_resolver
    assert {case.code for case in CASES} == checker_codes
    assert set(RULES.docs()) == checker_codes
    for code, doc in RULES.docs().items():
        sections = [line for line in doc.splitlines() if line.startswith("## ")]
        assert sections == ["## What it does", "## Why is this bad?", "## Example", "## Use instead"], code


@pytest.mark.parametrize("code", sorted(RULES.docs()))
def test_documented_example_shows_the_code_and_its_fix_does_not(tmp_path: Path, code: str) -> None:
    example, fix = re.findall(r"```tnet\n(.*?)```", RULES.docs()[code], re.DOTALL)
    assert code in {d.code for d in diagnose(tmp_path, example)[0]}
    fixed = {d.code for d in diagnose(tmp_path, fix)[0]}
    assert code not in fixed and not any(c.startswith("TN1") for c in fixed)


@pytest.mark.parametrize(
    ("source", "hint"),
    [
        ("task Tidy(p: part) { subtasks Pikc; sequence Pick(p) }", "`Pick`"),
        ("task Tidy(p: part) { subtasks Pick; sequence pick(p) }", "`Pick`"),
        ("action Hold(p: part) { requires Holding(p); effect holding(p) }", "`holding`"),
        ("action Hold(part: part) { requires not holding(prat); effect holding(part) }", "`part`"),
        ("task Tidy(p: part) { subtasks Pick; sequence Pick(pp=p) }", "`p`"),
        ("task Tidy(p: Part) { subtasks Pick; sequence Pick(p) }", "`part`"),
        ("problem p { objects { cup: part }; goal { holding(Cup) } }", "`cup`"),
        ("problem p { objects { cup: part[2] }; goal { holding(cup) } }", "`cup[1]` to `cup[2]`"),
    ],
)
def test_misspelt_names_get_a_suggestion(tmp_path: Path, source: str, hint: str) -> None:
    diagnostics, _ = diagnose(tmp_path, source)
    errors = [d for d in diagnostics if d.is_error]
    assert errors and hint in (errors[0].help or ""), [(d.code, d.help) for d in errors]


def test_did_you_mean_ignores_case_first_then_spelling() -> None:
    assert did_you_mean("pickpart", ["PickParts", "PickPart"]) == "did you mean `PickPart`?"
    assert did_you_mean("PikcPart", ["PickPart", "Place"]) == "did you mean `PickPart`?"
    assert did_you_mean("Zebra", ["PickPart", "Place"]) is None


def test_uses_of_a_declaration_that_failed_to_parse_are_not_undefined(tmp_path: Path) -> None:
    source = """\
    manager Tidy
    task Tidy(p: part) { subtasks Pick, Broken; sequence Pick(p) Broken(p) }
    task Broken(p: part) { subtasks Pick; sequence Pick(p) ) }
    example e for Broken { output { Pick(cup) } }
    """
    diagnostics, _ = diagnose(tmp_path, source)
    assert [d.code for d in diagnostics if d.is_error] == ["TN101"]
    assert not any("Broken" in d.message for d in diagnostics)


def test_arguments_of_an_undeclared_word_are_still_checked(tmp_path: Path) -> None:
    diagnostics, mark = diagnose(tmp_path, "task Tidy(p: part) { subtasks Pick; sequence Pick(p) Pikc(»q) }")
    assert [d.code for d in diagnostics if d.is_error] == ["TN201", "TN204"]
    (unknown,) = [d for d in diagnostics if d.code == "TN204"]
    assert (unknown.span.line, unknown.span.column) == mark


def test_unproductive_tasks_say_why(tmp_path: Path) -> None:
    source = """\
    task Ping(p: part) { subtasks Pong; sequence Pong(p); until "never" }
    task Pong(p: part) { subtasks Ping, Pick; sequence Ping(p) Pick(p)?; until "never" }
    task Uses(p: part) { subtasks Ping, Pick; sequence Pick(p) Ping(p) }
    task Typo(p: part) { subtasks Pick; sequence Pikc(p) }
    task Empty(p: part) { subtasks Pick }
    task Parent(p: part) { subtasks Empty, Typo; sequence Empty(p) Typo(p) }
    """
    diagnostics, _ = diagnose(tmp_path, source)
    unproductive = {d.span.line: d.message for d in diagnostics if d.code == "TN302"}
    assert set(unproductive) == {1, 2, 3}
    assert "every sequence of `Ping` leads back to `Ping` through `Pong`" in unproductive[1]
    assert "every sequence of `Pong` leads back to `Pong` through `Ping`" in unproductive[2]
    assert "every sequence of `Uses` needs `Ping`, which never bottoms out" in unproductive[3]


def test_recursion_through_another_task_needs_until(tmp_path: Path) -> None:
    source = """\
    task Ping(p: part) { subtasks Pong, Pick; sequence Pick(p) | Pong(p) }
    task Pong(p: part) { subtasks Ping; sequence Ping(p); until "done" }
    task Flat(p: part) { subtasks Pick; sequence Pick(p)+ }
    """
    diagnostics, _ = diagnose(tmp_path, source)
    (warning,) = [d for d in diagnostics if d.code == "TN303"]
    assert warning.span.line == 1 and "through `Pong`" in warning.message


def test_unbound_arguments_and_counted_objects_are_accepted(tmp_path: Path) -> None:
    source = """\
    manager Tidy
    task Tidy(p: part) { subtasks Pick, Put; sequence (Pick(p) Put(p, _))+ }
    problem p {
      objects { screw: part[1000000000000]; shelf: place }
      init { at(screw[999999999999], shelf), at(screw_7, shelf) }
      goal { holding(screw[1]) }
      task Tidy(screw[2])
    }
    """
    started = time.perf_counter()
    diagnostics, _ = diagnose(tmp_path, source)
    assert [d.code for d in diagnostics] == ["TN406"]  # over the limit, but its uses are fine
    assert time.perf_counter() - started < 5  # a count is never expanded


def test_diagnostics_come_sorted_by_position(tmp_path: Path) -> None:
    source = "task B(p: part) { subtasks Pikc; sequence Pick(q) }\ntask A(p: prat) { subtasks Pick; sequence Pick(p) }"
    diagnostics, _ = diagnose(tmp_path, source)
    assert diagnostics == sorted(diagnostics, key=Diagnostic.sort_key) and len(diagnostics) >= 3


def test_a_knowledge_base_built_without_the_parser_is_checked_without_raising() -> None:
    deep: ir.Pattern = ir.Word(call=ir.Call(name="Pick"))
    for _ in range(3000):
        deep = ir.Repeat(body=deep, low=0, high=1)
    kb = ir.KnowledgeBase(
        domain=ir.Domain(name="d"),
        types={"a": ir.TypeDecl(name="a", parent=ir.NameRef(name="a"))},
        actions={"Pick": ir.Action(name="Pick", params=(ir.Param(name="x", type=ir.TypeRef(name="list")),))},
        tasks={"T": ir.Task(name="T", subtasks=(ir.Subtask(name="Pick"),), sequences=(deep,))},
        problems={"p": ir.Problem(name="p", objects=(ir.ObjectDecl(name="o", type=ir.NameRef(name="a"), count=-1),))},
    )
    codes = {d.code for d in check(kb)}
    assert {"TN202", "TN209", "TN403", "TN404", "TN307"} <= codes
    assert [d.code for d in check(ir.KnowledgeBase(domain=ir.Domain(name="empty")))] == ["TN307"]


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_bundled_examples_have_no_errors(path: Path) -> None:
    resolution = load(path)
    diagnostics = resolution.diagnostics + check(resolution.kb, resolution.broken_names)
    assert [str(d.span) + " " + d.message for d in diagnostics if d.is_error] == []


def test_there_are_bundled_examples() -> None:
    assert {p.name for p in EXAMPLES} >= {"assembly.tnet", "clear_table.tnet"}
