"""Grounding object names as a model writes them: loose spellings, counted copies, groups."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import knowledge_base

from thinknet_dsl.compiler import compile_file
from thinknet_dsl.model import ir
from thinknet_dsl.verify.objects import Objects, spelling

KIT = """
domain kit
type part
predicate placed(p: part)
action Place(p: part) { requires not placed(p) effect placed(p) }
problem bench {
  objects {
    chassis: part aka "green chassis"
    bracket: part[4] aka "metal bracket"
    cup: part
    Cup: part
    solar_panel: part
  }
}
"""


@pytest.fixture(scope="module")
def objects(tmp_path_factory: pytest.TempPathFactory) -> Objects:
    kb: ir.KnowledgeBase = knowledge_base(tmp_path_factory, "kit", KIT)
    return Objects(kb, kb.problems["bench"])


def test_spelling_ignores_case_separators_and_brackets() -> None:
    assert spelling("Metal_Bracket[3]") == spelling("metal  bracket 3") == spelling("metal-bracket_3")


@pytest.mark.parametrize(
    ("name", "found"),
    [
        ("bracket[2]", "bracket_2"),
        ("Bracket 2", "bracket_2"),
        ("metal bracket 3", "bracket_3"),  # an alias of the group, then a copy number
        ("bracket #4", "bracket_4"),
        ("Green-Chassis", "chassis"),
        ("solar panel", "solar_panel"),
    ],
)
def test_other_spellings_name_one_object_as_an_alias(objects: Objects, name: str, found: str) -> None:
    lookup = objects.lookup(name)
    assert lookup.objects == (found,) and lookup.alias and lookup.beyond is None


def test_an_own_name_is_no_alias(objects: Objects) -> None:
    assert objects.lookup("bracket_2").objects == ("bracket_2",) and not objects.lookup("bracket_2").alias


@pytest.mark.parametrize("name", ["bracket", "brackets", "metal bracket", "Metal Brackets"])
def test_a_counted_group_stands_for_every_copy(objects: Objects, name: str) -> None:
    lookup = objects.lookup(name)
    assert lookup.objects == tuple(f"bracket_{i}" for i in range(1, 5)) and lookup.beyond is None


@pytest.mark.parametrize(("name", "copy"), [("bracket 5", 5), ("metal bracket 0", 0), ("bracket_9", 9)])
def test_a_copy_beyond_the_count_is_marked(objects: Objects, name: str, copy: int) -> None:
    lookup = objects.lookup(name)
    assert lookup.beyond == copy and len(lookup.objects) == 4


def test_a_spelling_two_objects_share_stands_for_both(objects: Objects) -> None:
    assert set(objects.lookup("CUP").objects) == {"cup", "Cup"}


def test_unknown_names_stay_unknown(objects: Objects) -> None:
    assert objects.lookup("screw 2").objects == () and objects.lookup("chassis 2").objects == ()


def test_the_validator_quotes_the_count_and_notes_the_spelling() -> None:
    from thinknet_dsl.runtime.validate import ReplyValidator
    from thinknet_dsl.verify.problem import ProblemContext

    kb = compile_file(Path(__file__).parent.parent / "examples" / "assembly.tnet").kb
    validator = ReplyValidator(ProblemContext(kb, kb.problems["solar_car"]))

    def check(part: str):
        reply = {
            "subtask_sequence": [
                {"action": "AssembleParts", "parameters": {"part": part, "onto": "chassis", "plan": "fix it"}}
            ]
        }
        return validator.validate("PlanAssembly", {"guide": "mount it"}, reply)

    beyond = check("bracket 5")
    assert (
        not beyond.ok and "has only 4 of them" in str(beyond.findings[0]) and "`bracket_4`" in str(beyond.findings[0])
    )
    group = check("brackets")
    assert not group.ok and "stands for 4 objects" in str(group.findings[0])
    loose = check("Bracket 2")
    assert loose.ok and loose.children[0].parameters["part"] == "bracket_2"
    assert [str(n) for n in loose.notes] == ['step 1 `AssembleParts`: "Bracket 2" is taken as object `bracket_2`']
