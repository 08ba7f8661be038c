"""`tnetc compile -t prompt --templates DIR` with templates that try to eat memory or time: each
ends in seconds, under RLIMIT_AS, with exit code 1 and an error at the template's file and line."""

from __future__ import annotations

import resource
import subprocess
import sys
import time
from pathlib import Path

import pytest

from thinknet_dsl.backends.prompt import TemplateProblem, render_prompt
from thinknet_dsl.backends.sandbox import MAX_PROMPT_CHARS
from thinknet_dsl.compiler import compile_file

MEMORY = 1_500_000_000  # bytes of address space `tnetc compile` may take

KB = """\
type part
predicate held(p: part)
action Pick(p: part) { requires not held(p) effect held(p) }
task Move(p: part) {
  subtasks Pick
  sequence Pick(p)
}
manager Move
"""

TOO_LARGE = "would make a value of about"
STEPS = "steps (loop iterations, lookups, calls, operators)"

PROBES = {
    "string-times": ("{{ 'x' * 10**9 }}", "`*` would make a value of about 1,000,000,000 characters"),
    "list-times": ("{{ ([1] * 100000000)|length }}", "`*` would make a value of about 400,000,000"),
    "ljust": ("{{ 'x'.ljust(10**9) }}", "calling `ljust` would make a value of about 1,000,000,000"),
    "zfill": ("{{ 'x'.zfill(10**9) }}", "calling `zfill` " + TOO_LARGE),
    "center": ("{{ 'x'|center(1000000000) }}", "the filter `center` " + TOO_LARGE),
    "indent": ("{{ ('\\n' * 900000)|indent(900000) }}", "the filter `indent` " + TOO_LARGE),
    "wordwrap": ("{{ ('x ' * 400000)|wordwrap(1, wrapstring='y' * 1000) }}", "the filter `wordwrap` " + TOO_LARGE),
    "percent-width": ("{{ '%999999999d' % 1 }}", "`%` " + TOO_LARGE),
    "percent-star": ("{{ '%*d' % (999999999, 1) }}", "`%` " + TOO_LARGE),
    "format-width": ("{{ '{:>999999999}'.format('x') }}", "calling `format` " + TOO_LARGE),
    "format-nested-width": ("{{ '{:>{w}}'.format('x', w=999999999) }}", "calling `format` " + TOO_LARGE),
    "format-filter": ("{{ '%999999999s'|format('x') }}", "the filter `format` " + TOO_LARGE),
    "join-range": ("{{ range(100000)|join('y' * 100000) }}", "the filter `join` " + TOO_LARGE),
    "replace": ("{{ ('x' * 900000)|replace('x', 'x' * 900000) }}", "the filter `replace` " + TOO_LARGE),
    "expandtabs": ("{{ ('\\t' * 100000).expandtabs(100000) }}", "calling `expandtabs` " + TOO_LARGE),
    "translate": ("{{ ('x' * 100000).translate({120: 'y' * 100000}) }}", "calling `translate` " + TOO_LARGE),
    "power": ("{{ 10 ** 100000 }}", "`**` would make an integer of about 100,001 digits, over the limit of 4,300"),
    "squaring": (
        "{% set ns = namespace(x=10**4000) %}{% for i in range(30) %}{% set ns.x = ns.x * ns.x %}{% endfor %}",
        "`*` would make an integer of about 8,002 digits",
    ),
    "doubling-concat": (
        "{% set ns = namespace(s='x') %}{% for i in range(40) %}{% set ns.s = ns.s ~ ns.s %}{% endfor %}",
        "`~` would make a value of about 1,048,576",
    ),
    "doubling-extend": ("{% set l = [1] %}{% for i in range(40) %}{{ l.extend(l) }}{% endfor %}", "calling `extend`"),
    "nested-loops": ("{% for a in range(100000) %}{% for b in range(100000) %}{% endfor %}{% endfor %}", STEPS),
    "output": (
        "{% for a in range(100000) %}{% for b in range(100000) %}0123456789{% endfor %}{% endfor %}",
        f"the prompt is longer than {MAX_PROMPT_CHARS:,} characters",
    ),
    "captured-output": (
        "{% set x %}{% for a in range(1000) %}{% for b in range(100) %}" + "0123456789" * 20 + "{% endfor %}"
        "{% endfor %}{% endset %}",
        "the text rendered here " + TOO_LARGE,
    ),
    "macro-fork": ("{% macro f(n) %}{% if n %}{{ f(n-1) }}{{ f(n-1) }}{% endif %}{% endmacro %}{{ f(60) }}", STEPS),
    "recursive-loop": (
        "{% for x in [[1, 2]] recursive %}{% if loop.depth < 7 %}{{ loop([x] * 60) }}{% endif %}{% endfor %}",
        STEPS,
    ),
    "many-large-values": (
        "{% set s = 'x' * 900000 %}{% set l = [" + ", ".join(f"s ~ '{i}'" for i in range(100)) + "] %}",
        "the template makes more than 20,000,000 characters and items in all",
    ),
    "shared-references": (
        "{% set s = 'x' * 900000 %}{% set a = [s, s, s, s] %}{% set b = [a, a, a, a] %}{{ [b, b, b, b] }}",
        "writing it would make a value of about",
    ),
    "lipsum": ("{{ lipsum(1000000) }}", "calling `generate_lorem_ipsum` " + TOO_LARGE),
    "batch": ("{{ [1]|batch(1000000000, 'x')|list|length }}", "the filter `batch` " + TOO_LARGE),
    "to-bytes": ("{{ (1).to_bytes(10**9, 'big')|length }}", "calling `to_bytes` " + TOO_LARGE),
    "tojson-indent": ("{{ range(1000)|list|tojson(indent=999999) }}", "the filter `tojson` " + TOO_LARGE),
    "self-include": ("{% include 'manager.j2' %}", "RecursionError"),
}


#: Templates nested past what jinja2's parser or Python's compiler takes: no line to name.
TOO_DEEP = {
    "deep-parentheses": ("{{ " + "(" * 5000 + "1" + ")" * 5000 + " }}", "maximum recursion depth exceeded"),
    "deep-loops": ("{% for a in [1] %}" * 30 + "x" + "{% endfor %}" * 30, "too many statically nested blocks"),
    "deep-conditions": ("{% if 1 %}" * 200 + "x" + "{% endif %}" * 200, "too many levels of indentation"),
    "long-sum": ("{{ " + " + ".join(["1"] * 20000) + " }}", "maximum recursion depth exceeded"),
}

#: The probes also run through `tnetc compile` itself (the others in one process, to save starting one each).
THROUGH_THE_CLI = ("string-times", "format-width", "nested-loops", "output", "macro-fork")

#: Renders each `--templates` folder given, in one process: `name<TAB>seconds<TAB>error` per line.
DRIVER = """
import sys, time
from pathlib import Path
from thinknet_dsl.backends.prompt import TemplateProblem, render_prompt
from thinknet_dsl.compiler import compile_file
kb = compile_file(Path(sys.argv[1])).kb
for folder in sys.argv[2:]:
    started = time.monotonic()
    try:
        render_prompt(kb, "Move", templates=Path(folder))
        said = "rendered"
    except TemplateProblem as problem:
        said = str(problem)
    print(Path(folder).name, round(time.monotonic() - started, 2), said.replace("\\n", " "), sep="\\t", flush=True)
"""


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY, MEMORY))


def _run(command: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(command, capture_output=True, text=True, timeout=600, preexec_fn=_limit_memory)


@pytest.fixture(scope="module")
def kb_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("kb") / "kb.tnet"
    path.write_text(KB, encoding="utf-8")
    return path


def templates(folder: Path, body: str) -> Path:
    """A `--templates` folder whose manager and task templates have `body` on their line 2."""
    folder.mkdir(parents=True)
    for name in ("manager.j2", "task.j2"):
        (folder / name).write_text("A first line.\n" + body + "\n", encoding="utf-8")
    return folder


@pytest.fixture(scope="module")
def rendered(kb_file: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[float, str, Path]]:
    """Every probe rendered in one process under RLIMIT_AS: its seconds, its error, its folder."""
    root = tmp_path_factory.mktemp("probes")
    folders = {name: templates(root / name, body) for name, (body, _) in {**PROBES, **TOO_DEEP}.items()}
    done = _run([sys.executable, "-c", DRIVER, str(kb_file), *map(str, folders.values())])
    assert done.returncode == 0, done.stderr
    found = {}
    for line in done.stdout.splitlines():
        name, seconds, said = line.split("\t")
        found[name] = (float(seconds), said, folders[name])
    return found


@pytest.mark.parametrize(("body", "says"), PROBES.values(), ids=PROBES.keys())
def test_a_hostile_template_is_an_error_at_its_line(
    rendered: dict[str, tuple[float, str, Path]], request: pytest.FixtureRequest, body: str, says: str
) -> None:
    seconds, said, folder = rendered[request.node.callspec.id]
    assert said.startswith(f"{folder / 'manager.j2'}:2: ") and says in said
    assert "MemoryError" not in said
    assert seconds < 15


@pytest.mark.parametrize(("body", "says"), TOO_DEEP.values(), ids=TOO_DEEP.keys())
def test_a_template_too_deep_to_compile_is_an_error_naming_it(
    rendered: dict[str, tuple[float, str, Path]], request: pytest.FixtureRequest, body: str, says: str
) -> None:
    seconds, said, _ = rendered[request.node.callspec.id]
    assert said == f"template `manager.j2` nests too deeply to compile: {says}"
    assert seconds < 15


@pytest.mark.parametrize("name", THROUGH_THE_CLI)
def test_tnetc_compile_stops_at_a_hostile_template(kb_file: Path, tmp_path: Path, name: str) -> None:
    body, says = PROBES[name]
    folder, out = templates(tmp_path / "templates", body), tmp_path / "out"
    started = time.monotonic()
    command = ["compile", str(kb_file), "-t", "prompt", "--templates", str(folder), "-o", str(out), "--no-cache"]
    done = _run([sys.executable, "-m", "thinknet_dsl.cli", *command])
    assert time.monotonic() - started < 30
    assert done.returncode == 1
    assert done.stderr.startswith(f"error: {folder / 'manager.j2'}:2: ") and says in done.stderr
    assert "Traceback" not in done.stderr
    assert not list(out.glob("*.prompt.txt"))


def test_work_the_steps_do_not_count_is_bounded_in_time(kb_file: Path, tmp_path: Path) -> None:
    """`s == t` on two long strings is no step: the clock stops it (the bound lowered to 2 s here)."""
    body = "{% set s = 'x' * 999000 %}{% set t = 'x' * 999000 %}{% for a in range(100000) %}{{ s == t }}{% endfor %}"
    folder = templates(tmp_path / "templates", body)
    lowered = "import thinknet_dsl.backends.sandbox as sandbox\nsandbox.MAX_TEMPLATE_SECONDS = 2\n"
    done = _run([sys.executable, "-c", lowered + DRIVER, str(kb_file), str(folder)])
    _, seconds, said = done.stdout.strip().split("\t")
    assert said.startswith(f"{folder / 'manager.j2'}:2: the template takes longer than 2 seconds")
    assert 2 <= float(seconds) < 5


def test_large_legitimate_prompts_still_render(kb_file: Path, tmp_path: Path) -> None:
    kb = compile_file(kb_file).kb
    body = "{% for i in range(20000) %}{{ i }}: {{ task|upper }} {{ '%5d' % i }} {{ 'ab' * 3 }}\n{% endfor %}"
    prompt = render_prompt(kb, "Move", templates=templates(tmp_path / "templates", body))
    assert prompt.count("MOVE") == 20000 and "19999: MOVE 19999 ababab" in prompt
    assert len(prompt) < MAX_PROMPT_CHARS


def test_a_limit_names_the_template_and_line_in_the_problem(kb_file: Path, tmp_path: Path) -> None:
    kb = compile_file(kb_file).kb
    folder = templates(tmp_path / "templates", "{% set s = 'x' * 10 %}\n{{ s.ljust(10**9) }}")
    with pytest.raises(TemplateProblem) as caught:
        render_prompt(kb, "Move", templates=folder)
    assert caught.value.template == str(folder / "manager.j2") and caught.value.line == 3
    assert "calling `ljust` would make a value of about 1,000,000,000 characters" in str(caught.value)
