"""No input, however broken, escapes the front end as an exception."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from thinknet_dsl.compiler import compile_file
from thinknet_dsl.diagnostics.codes import CODES

EXAMPLES = sorted(Path(__file__).parent.parent.joinpath("examples").glob("*.tnet"))
SEED_TEXT = "\n".join(p.read_text(encoding="utf-8") for p in EXAMPLES) or "task T { sequence A }"
TOKENS = [
    "{",
    "}",
    "(",
    ")",
    "[",
    "]",
    ",",
    ";",
    "|",
    "?",
    "*",
    "+",
    "{2,",
    '"',
    '"""',
    "///",
    "not",
    "task",
    "action",
    "sequence",
    "_",
    "=",
    ":",
    "[4]",
    "\n",
    "\0",
    "\ufeff",
    "é",
    "{0}",
    "{3,1}",
]


def compile_bytes(tmp_path: Path, data: bytes) -> list:
    path = tmp_path / "fuzz.tnet"
    path.write_bytes(data)
    compilation = compile_file(path, cache_dir=None)
    for diagnostic in compilation.diagnostics:
        assert diagnostic.code in CODES
        assert diagnostic.message
    return compilation.diagnostics


@st.composite
def mutated(draw: st.DrawFn) -> str:
    text = SEED_TEXT
    for _ in range(draw(st.integers(1, 6))):
        at = draw(st.integers(0, len(text)))
        action = draw(st.sampled_from(["delete", "insert", "truncate", "duplicate"]))
        if action == "delete":
            text = text[:at] + text[at + draw(st.integers(1, 40)) :]
        elif action == "insert":
            text = text[:at] + draw(st.sampled_from(TOKENS)) + text[at:]
        elif action == "truncate":
            text = text[:at]
        else:
            text = text[:at] + text[max(0, at - 80) : at] + text[at:]
    return text


settings.register_profile("fuzz", deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@settings(settings.get_profile("fuzz"), max_examples=150)
@given(source=mutated())
def test_mutated_examples_never_raise(tmp_path: Path, source: str) -> None:
    compile_bytes(tmp_path, source.encode("utf-8", "surrogatepass"))


@settings(settings.get_profile("fuzz"), max_examples=100)
@given(data=st.binary(max_size=400))
def test_random_bytes_never_raise(tmp_path: Path, data: bytes) -> None:
    compile_bytes(tmp_path, data)


@settings(settings.get_profile("fuzz"), max_examples=100)
@given(source=st.lists(st.sampled_from([*TOKENS, "A", "B", "x", "1", "2.5", "part"]), max_size=60).map(" ".join))
def test_token_soup_never_raises(tmp_path: Path, source: str) -> None:
    compile_bytes(tmp_path, source.encode())


@pytest.mark.parametrize(
    "source",
    [
        "task T { subtasks A sequence " + "(" * 5000 + "A" + ")" * 5000 + " }\naction A { }",
        "task T { subtasks A sequence " + "A? " * 3000 + "}\naction A { }",
        "task T { subtasks A sequence A{1,99999999} }\naction A { }",
        "task T { subtasks A sequence " + "(" * 3000 + "A",
        "type t : " + "x" * 100_000,
        '"' * 1001,
    ],
    ids=["deep-groups", "many-optionals", "huge-repeat", "unclosed-groups", "long-name", "quotes"],
)
def test_pathological_sources_give_diagnostics(tmp_path: Path, source: str) -> None:
    diagnostics = compile_bytes(tmp_path, source.encode())
    assert all(d.span is None or d.span.line >= 1 for d in diagnostics)


def test_huge_repetition_is_reported_not_expanded(tmp_path: Path) -> None:
    diagnostics = compile_bytes(tmp_path, b"task T { subtasks A sequence A{1,99999999} }\naction A { effect x }")
    assert any(d.code == "TN311" and d.span.line == 1 for d in diagnostics)
