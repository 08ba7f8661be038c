"""The registry of LLM schemes and the one parsed spec: a scheme registered here, by this test, is
planned with, routed to and cached (iff it says so) by `tnetc plan`; a bad spec is one located error."""

from __future__ import annotations

import dataclasses
import json
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from click.testing import CliRunner
from snippets import ROUTED

import thinknet_dsl.runtime  # noqa: F401  (registers the runtime's schemes: `offline`, `noisy`)
from thinknet_dsl.cli import main
from thinknet_dsl.llm import LLMSpecError, Reply, Request, Scheme, make_llm, parse_spec, register
from thinknet_dsl.llm.schemes import SCHEMES

ROOT = Path(__file__).parent.parent

ANSWERS = {
    "Top": json.dumps({"subtask_sequence": [{"action": "Sub", "parameters": {}}]}),
    "Sub": json.dumps({"subtask_sequence": [{"action": "Act", "parameters": {}}]}),
}

#: The model of every call an `Echo` answered, in order.
CALLS: list[str] = []


class Echo:
    """A backend of this test: answers a node by its task word, and notes the model asked."""

    def __init__(self, model: str, *, tone: str = "plain") -> None:
        self.model, self.tone, self.name = model, tone, f"echo:{model}"

    async def complete(self, request: Request) -> Reply:
        CALLS.append(self.model)
        return Reply(text=ANSWERS[request.schema_name.removeprefix("expand_")], model=self.model)

    async def aclose(self) -> None:
        return None


@pytest.fixture(params=[True, False], ids=["cacheable", "not-cacheable"])
def echo(request: pytest.FixtureRequest) -> Iterator[Scheme]:
    """The `echo:MODEL` scheme, registered for one test (cacheable or not), then removed."""
    scheme = register(
        Scheme("echo", "echo:MODEL", "a test's echo", Echo, target="model", cacheable=request.param, routed=True)
    )
    CALLS.clear()
    yield scheme
    del SCHEMES["echo"]


@pytest.fixture
def plan(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "kb.tnet").write_text(ROUTED, encoding="utf-8")
    runner = CliRunner()
    base = ["plan", "kb.tnet", "--problem", "p", "--cache-dir", str(tmp_path / "cache")]
    return lambda *args: runner.invoke(main, [*base, *args], catch_exceptions=False)


def _cached(tmp_path: Path) -> list[bool]:
    return [e["reply"]["cached"] for e in json.loads((tmp_path / "run.json").read_text(encoding="utf-8"))["exchanges"]]


def test_a_registered_scheme_is_planned_with_routed_and_cached_iff_it_says_so(echo: Scheme, plan, tmp_path: Path):
    first = plan("--llm", "echo:big-model")
    assert first.exit_code == 0, first.output
    assert CALLS == ["big-model", "small-model"]  # the planner group's own model, under the same scheme
    assert json.loads((tmp_path / "run.json").read_text(encoding="utf-8"))["llm"] == "echo:big-model"
    again = plan("--llm", "echo:big-model")
    assert again.exit_code == 0, again.output
    entries = sorted((tmp_path / "cache" / "llm").rglob("*.json")) if echo.cacheable else []
    if echo.cacheable:
        assert CALLS == ["big-model", "small-model"] and _cached(tmp_path) == [True, True] and len(entries) == 2
    else:
        assert CALLS == ["big-model", "small-model"] * 2 and _cached(tmp_path) == [False, False]
        assert not (tmp_path / "cache" / "llm").exists()


def test_routing_and_caching_follow_the_outer_scheme_of_a_wrapped_spec(echo: Scheme, plan, tmp_path: Path):
    result = plan("--llm", "noisy:echo:big-model?rate=0")
    assert result.exit_code == 0, result.output
    assert CALLS == ["big-model", "big-model"]  # `noisy:` is not routed: its backend answers every node
    assert not (tmp_path / "cache" / "llm").exists()  # nor cached (its seed moves per sample)


def test_the_help_lists_the_registered_schemes(echo: Scheme) -> None:
    shown = " ".join(CliRunner().invoke(main, ["plan", "--help"], terminal_width=1000).output.split())
    for scheme in SCHEMES.values():
        assert f"`{scheme.form}` ({scheme.summary})" in shown
    cached = re.search(r"when the backend allows it \(([^)]*)\)", shown)
    cacheable = "`openai:`, `local:`" + (", `echo:`" if echo.cacheable else "")
    assert cached is not None and cached.group(1) == cacheable
    shown = " ".join(CliRunner().invoke(main, ["eval", "--help"], terminal_width=1000).output.split())
    assert "echo:MODEL" in shown and "noisy:SPEC?rate=R&seed=S&faults=F,..." in shown


def test_a_bad_spec_is_one_error_naming_it_where_and_the_schemes(echo: Scheme, plan, tmp_path: Path) -> None:
    result = plan("--llm", "noisy:ecoh:big-model?rate=0.2")
    assert result.exit_code == 2 and result.stdout == ""
    assert result.stderr.splitlines() == [
        "error: LLM spec `noisy:ecoh:big-model?rate=0.2`, column 7: unknown LLM backend `ecoh`; did you mean "
        "`echo`? (the schemes: openai:MODEL, replay:RUN.json, local:PATH.gguf, offline, "
        "noisy:SPEC?rate=R&seed=S&faults=F,..., echo:MODEL)"
    ]
    assert not (tmp_path / "run.json").exists() and CALLS == []
    result = plan("--llm", "echo:big-model", "--base-url", "http://127.0.0.1:9/v1")
    assert result.exit_code == 2 and "`echo` takes no option base_url (it takes: tone)" in result.stderr


def test_the_parsed_spec() -> None:
    spec = parse_spec("  noisy:openai:gpt-4o?rate=0.5&seed=7 ")
    assert (spec.text, spec.scheme.name, spec.target) == (
        "noisy:openai:gpt-4o?rate=0.5&seed=7",
        "noisy",
        "openai:gpt-4o",
    )
    assert spec.query == (("rate", "0.5"), ("seed", "7")) and str(spec) == spec.text
    assert spec.inner == spec.innermost == parse_spec("openai:gpt-4o")
    assert (spec.inner.scheme, spec.inner.target, spec.inner.query) == (SCHEMES["openai"], "gpt-4o", ())
    assert parse_spec("openai:llama3.1:8b?x").target == "llama3.1:8b?x"  # no options: `?` belongs to the model
    assert parse_spec("openai:big").routed_to("small") == parse_spec("openai:small")
    assert parse_spec("offline").target == "" and parse_spec("offline").inner is None
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.target = "other"  # type: ignore[misc]


@pytest.mark.parametrize(
    ("text", "column", "says"),
    [
        ("noisy:noisy:opnai:m", 13, "unknown LLM backend `opnai`; did you mean `openai`?"),
        ("noisy:offline?rate=0.1&sede=2", 24, "`noisy:` takes no option `sede`; did you mean `seed`?"),
        ("noisy:offline:x", 14, "nothing may follow `offline`: write offline"),
        ("noisy:replay:", 14, "no recorded run after `replay:`: write replay:RUN.json"),
        ("repaly:run.json", 1, "unknown LLM backend `repaly`; did you mean `replay`?"),
        (
            " ",
            1,
            "the spec is empty: write SCHEME:TARGET "
            "(the schemes: openai:MODEL, replay:RUN.json, local:PATH.gguf, offline, noisy:",
        ),
        ("noisy:", 7, "no model to wrap after `noisy:`"),
    ],
)
def test_a_bad_spec_is_located(text: str, column: int, says: str) -> None:
    with pytest.raises(LLMSpecError) as info:
        parse_spec(text)
    assert (info.value.spec, info.value.column) == (text.strip(), column) and says in info.value.reason
    assert str(info.value).startswith(f"LLM spec `{text.strip()}`, column {column}: ")


def test_a_factory_gets_the_spec_and_context_it_declares_and_the_options_it_takes(echo: Scheme) -> None:
    llm = make_llm("echo:m", context={"kb": "a knowledge base"}, tone="loud", base_url=None)
    assert isinstance(llm, Echo) and (llm.model, llm.tone, llm.name) == ("m", "loud", "echo:m")
    with pytest.raises(ValueError, match="an LLM scheme `echo` is already registered"):
        register(echo)


def test_the_backends_load_when_used() -> None:
    code = (
        "import sys, thinknet_dsl.runtime; from thinknet_dsl.llm import make_llm, parse_spec\n"
        "spec = parse_spec('openai:m'); assert 'httpx' not in sys.modules, 'httpx before use'\n"
        "make_llm(spec, base_url='http://127.0.0.1:9/v1'); assert 'httpx' in sys.modules\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr


def test_docs_list_every_scheme_and_the_recipe_names_files_that_exist() -> None:
    page = (ROOT / "docs" / "llm.md").read_text(encoding="utf-8")
    start = page.index("| Spec")
    table = page[start : page.index("\n\n", start)]
    assert [row.split("`")[1] for row in table.splitlines()[2:]] == [s.form for s in SCHEMES.values()]
    recipe = page[page.index("## Adding an LLM backend") :]
    named = re.findall(r"`((?:thinknet_dsl|tests|docs)/[a-z_/]+\.(?:py|md))`", recipe)
    assert "thinknet_dsl/llm/schemes.py" in named and "thinknet_dsl/runtime/schemes.py" in named
    assert [path for path in named if not (ROOT / path).is_file()] == []
