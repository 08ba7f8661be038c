"""Hostile `.tnet` text (issue 11, the language side): bounded work, and CR, LF and CRLF line ends.

Each command probe runs `tnetc` in a subprocess limited to 1 GiB of address space, so that a
regression fails instead of eating the machine, and asserts the exit code, the located message,
the time taken and the peak memory.
"""

from __future__ import annotations

import functools
import json
import os
import re
import subprocess
import sys
import time
import tomllib
from pathlib import Path
from typing import NamedTuple

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from thinknet_dsl.base import limits
from thinknet_dsl.base.lines import lines_with_ends, split_lines
from thinknet_dsl.compiler import compile_file
from thinknet_dsl.diagnostics.render import text as render_text
from thinknet_dsl.lint.config import _beyond_bounds
from thinknet_dsl.lint.reference import explain
from thinknet_dsl.lsp.incremental import IncrementalParser
from thinknet_dsl.lsp.workspace import check_buffer
from thinknet_dsl.model import ir
from thinknet_dsl.syntax.comments import comments
from thinknet_dsl.syntax.format import FormatError, format_source
from thinknet_dsl.syntax.parse import parse_text

MEMORY = 1 << 30
MARK = "»"
_RUNNER = """
import resource, sys
resource.setrlimit(resource.RLIMIT_AS, ({memory}, {memory}))
from thinknet_dsl.cli import main
try:
    main(sys.argv[1:], prog_name="tnetc")
finally:
    # VmHWM: this process's own peak; ru_maxrss would include the forking pytest's (Linux keeps
    # the pre-exec peak in it).
    with open("/proc/self/status") as status:
        peak = next(line.split()[1] for line in status if line.startswith("VmHWM:"))
    sys.stderr.write(f"\\npeak-rss-kb {{peak}}\\n")
"""
#: A knowledge base of the examples, with comments, doc comments and long strings.
KB = (Path(__file__).parents[2] / "examples" / "clear_table.tnet").read_text(encoding="utf-8")
BASE = "domain kitchen\ntype part\npredicate holding(p: part)\naction Pick(p: part) { requires holding(p) }\n"


class Run(NamedTuple):
    code: int
    #: Standard output, then standard error.
    out: str
    seconds: float
    peak_mb: float


def tnetc(cwd: Path, *args: str, env: dict[str, str] | None = None, timeout: float = 120) -> Run:
    """`tnetc ARGS` run in `cwd` under the memory limit: its exit code, output, time and peak memory."""
    started = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-c", _RUNNER.format(memory=MEMORY), *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, **(env or {})},
    )
    seconds = time.perf_counter() - started
    peak = re.search(r"peak-rss-kb (\d+)\s*\Z", done.stderr)
    assert peak, done.stderr[-2000:]  # it ran to the end: no crash of the interpreter
    assert "Traceback" not in done.stderr, done.stderr[-4000:]
    return Run(done.returncode, done.stdout + done.stderr[: peak.start()], seconds, int(peak[1]) / 1024)


def marked(text: str) -> tuple[str, str]:
    """`text` without its `»` mark, and the mark's `line:column`."""
    at = text.index(MARK)
    line = text.count("\n", 0, at) + 1
    return text.replace(MARK, "", 1), f"{line}:{at - text.rfind(chr(10), 0, at)}"


def offset(text: str, line: int, column: int) -> int:
    """The offset in `text` of a 1-based line and column."""
    return sum(len(row) + 1 for row in text.split("\n")[: line - 1]) + column - 1


def write(path: Path, text: str) -> Path:
    path.write_bytes(text.encode("utf-8"))
    return path


# ----------------------------------------------------------------------------- linear error recovery


@pytest.mark.parametrize("lines", [16_000, 100_000])
def test_doc_comment_lines_without_a_declaration_end_quickly(tmp_path: Path, lines: int) -> None:
    """16,000 `///` lines took 20 s (a quadratic `DECLARATION_START` regex, and lark's `accepts()`
    deep-copying the parser's value stack for every terminal it tries)."""
    write(tmp_path / "docs.tnet", "///\n" * lines)
    run = tnetc(tmp_path, "check", "--no-cache", "docs.tnet")
    assert run.code == 1
    assert f"docs.tnet:{lines}:4: TN101 [error] unexpected end of file" in run.out
    assert run.seconds < (10 if lines == 16_000 else 30), run.seconds
    assert run.peak_mb < 300


def test_the_language_server_checks_100000_doc_comment_lines_quickly(tmp_path: Path) -> None:
    """The language server stalled 18 s on each check of 16,000 `///` lines; it checks 100,000,
    and again after a change, in seconds."""
    text = "///\n" * 100_000
    path = write(tmp_path / "docs.tnet", text)
    parser = IncrementalParser()
    for edit, line in (("", 100_000), ("x", 100_001)):  # the first check, then one after typing
        started = time.perf_counter()
        checked = check_buffer(path, {path: text + edit}, parser)
        assert time.perf_counter() - started < 10
        assert [(d.code, d.span.line) for d in checked.diagnostics if d.is_error] == [("TN101", line)]


def _best_of_two(text: str) -> float:
    times = []
    for _ in range(2):
        started = time.perf_counter()
        parse_text(text)
        times.append(time.perf_counter() - started)
    return min(times)


@pytest.mark.parametrize(
    "unit, end",
    [("///\n", ""), ("/// doc\n", "type"), ("type part\n", "type"), ("// a comment\n", "task")],
    ids=["doc-lines", "docs-then-an-error", "declarations-then-an-error", "comments-then-an-error"],
)
def test_error_recovery_takes_linear_time(unit: str, end: str) -> None:
    """Four times the lines take about four times as long, not sixteen."""
    small, large = (_best_of_two(unit * lines + end) for lines in (2_000, 8_000))
    assert large < 8 * small + 0.5, (small, large)


JUNK = {
    "tokens": ("}} ) @ foo bar\n", "junk.tnet:1:1: TN101 [error] unexpected `}`"),
    "declarations": ("task ( {\n", "junk.tnet:1:6: TN101 [error] unexpected `(`"),
    "strings": ('task "abc\n', "junk.tnet:1:6: TN103 [error] this string has no closing quote"),
}


@pytest.mark.parametrize("kind", sorted(JUNK))
def test_a_hundred_thousand_lines_of_junk_end_quickly_with_bounded_output(tmp_path: Path, kind: str) -> None:
    """Each broken declaration was parsed again behind a prefix of newlines as long as the lines
    above it (quadratic); now a piece is parsed alone, and after 100 errors the rest is not read."""
    line, first = JUNK[kind]
    write(tmp_path / "junk.tnet", line * 100_000)
    run = tnetc(tmp_path, "check", "--no-cache", "junk.tnet")
    assert run.code == 1 and first in run.out
    errors = re.findall(r"^junk\.tnet:\d+:\d+: TN1\d\d", run.out, re.MULTILINE)
    if kind == "tokens":  # no declaration keyword starts a line: one piece, one error
        assert len(errors) == 1
    else:
        assert len(errors) == limits.MAX_SYNTAX_ERRORS + 1
        assert "junk.tnet:101:1: TN110 [error] over 100 syntax errors: the rest of the file is not read" in run.out
    assert run.seconds < 20 and run.peak_mb < 300


def test_too_many_tokens_is_one_located_error_and_the_file_is_not_used(tmp_path: Path) -> None:
    """200,000 words in one sequence took 30 s and 500 MB; an 8 MiB file would take gigabytes."""
    source = BASE + "task Tidy(p: part) {\n  subtasks Pick\n  sequence " + " ".join(["Pick(p)"] * 60_000) + " }\n"
    write(tmp_path / "big.tnet", source)
    write(tmp_path / "main.tnet", 'import "big.tnet"\nmanager Tidy\n')
    run = tnetc(tmp_path, "check", "--no-cache", "main.tnet")
    assert run.code == 1
    found = re.search(r"big\.tnet:(\d+):(\d+): TN111 \[error\] this file has over 100,000 tokens", run.out)
    assert found and int(found[1]) == source.count("\n", 0, source.index("sequence")) + 1
    assert "TN201" not in run.out  # `Tidy` is a broken name, not an undefined one
    assert run.seconds < 30 and run.peak_mb < 400


@pytest.mark.parametrize("command", [["check", "--no-cache"], ["lint", "--no-cache"], ["fmt", "--check"]])
def test_a_flood_of_comments_counts_towards_the_token_bound(tmp_path: Path, command: list[str]) -> None:
    """A million comment lines (3 MB) took 36 s to check, 50 s and 500 MB to lint."""
    write(tmp_path / "kb.tnet", "domain kitchen\n" + "//\n" * 1_000_000)
    run = tnetc(tmp_path, *command, "kb.tnet")
    assert run.code == 1
    assert "kb.tnet:100000:1: TN111 [error] this file has over 100,000 tokens" in run.out
    assert run.seconds < 30 and run.peak_mb < 300


def test_many_suppression_comments_lint_in_linear_time(tmp_path: Path) -> None:
    """40,000 comment lines took minutes to lint (each looked for the next code line from scratch),
    and thousands of suppressed findings each were compared with every suppression."""
    lines = "// tnet: ignore[TN603]\n" * 40_000
    tasks = "".join(f"// tnet: ignore[TN603]\ntask T{i} {{ subtasks Pick; sequence Pick(_) }}\n" for i in range(4_000))
    write(tmp_path / "kb.tnet", BASE + lines + tasks + "manager T0\n")
    run = tnetc(tmp_path, "lint", "--no-cache", "--format", "concise", "kb.tnet")
    assert run.code == 0 and run.seconds < 30, (run.seconds, run.out[-500:])
    assert "TN603" not in run.out and "TN600" not in run.out  # every task's finding is suppressed, once or more
    assert len(re.findall(r"TN304", run.out)) == 3_999  # the other findings stay


# ----------------------------------------------------------------------------- object counts


COUNTED = BASE + "problem kit {\n  objects {\n    »screw: part[100000000]\n  }\n  goal { holding(screw[1]) }\n}\n"


def test_a_huge_object_count_is_reported_by_check_without_being_expanded(tmp_path: Path) -> None:
    source, at = marked(COUNTED)
    write(tmp_path / "kit.tnet", source)
    run = tnetc(tmp_path, "check", "--no-cache", "kit.tnet")
    assert run.code == 1
    assert (
        f"kit.tnet:{at}: TN406 [error] object `screw` counts 100,000,000 objects, over the limit of 10,000" in run.out
    )
    assert run.seconds < 10 and run.peak_mb < 200


@pytest.mark.parametrize(
    "command",
    [
        ["compile", "-t", "prompt", "-o", "out"],
        ["compile", "-t", "schema", "-o", "out"],
        ["solve", "--problem", "kit"],
        ["plan", "--problem", "kit", "-o", "out/run.json"],
    ],
    ids=["prompt", "schema", "solve", "plan"],
)
def test_no_backend_expands_a_count_over_the_limit(tmp_path: Path, command: list[str]) -> None:
    """`part[100000000]` compiled for minutes at 2.9 GB: now the error stops every command first."""
    write(tmp_path / "kit.tnet", marked(COUNTED)[0])
    run = tnetc(tmp_path, *command, "--no-cache", "kit.tnet")
    assert run.code == 1 and "TN406" in run.out
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
    assert run.seconds < 20 and run.peak_mb < 300


# ----------------------------------------------------------------------------- literal sizes


def test_a_ten_megabyte_string_is_one_error_in_bounded_memory_and_output(tmp_path: Path) -> None:
    """It cost 2.4 GB (the string regex kept state for every character) and printed 20 MB."""
    source, at = marked(BASE + 'task Tidy {\n  rule »"' + "x" * 10_000_000 + '"\n}\n')
    write(tmp_path / "long.tnet", source)
    run = tnetc(tmp_path, "check", "--no-cache", "long.tnet", env={"TNETC_MAX_FILE_BYTES": str(64 << 20)})
    assert run.code == 1
    assert f"long.tnet:{at}: TN108 [error] this string is 10,000,002 characters long, over the limit" in run.out
    assert len(run.out) < 10_000  # the excerpt is cut around the string's start
    assert run.seconds < 20 and run.peak_mb < 400


SURROGATES = (
    'domain d "a\\ud83d b"\ntype part "x\\udc00"\naction A(p: part "\\ud800") { }\n'
    'task T {\n  subtasks A "\\ud83d"\n  sequence A(_)\n}\nmanager T\n'
)


def test_a_surrogate_escape_is_a_warning_and_kept_as_written(tmp_path: Path) -> None:
    """`"\\ud83d"` in a string put a lone surrogate into the knowledge base: `compile -t prompt`,
    `-t json`, `-t schema` and `plan` ended in UnicodeEncodeError tracebacks."""
    write(tmp_path / "kb.tnet", SURROGATES)
    checked = tnetc(tmp_path, "check", "--no-cache", "kb.tnet")
    found = re.findall(
        r"kb\.tnet:(\d+:\d+): TN106 \[warning\] `\\(u\w+)` in a string is half of a surrogate", checked.out
    )
    assert checked.code == 0 and found == [("1:10", "ud83d"), ("2:11", "udc00"), ("3:18", "ud800"), ("5:14", "ud83d")]
    command = ["compile", "--no-cache", "-t", "prompt", "-t", "json", "-t", "schema", "-o", "out", "kb.tnet"]
    assert tnetc(tmp_path, *command).code == 0
    written = {p.name: p.read_bytes().decode("utf-8") for p in (tmp_path / "out").iterdir()}  # strict UTF-8
    assert json.loads(written["d.ir.json"])["domain"]["description"] == "a\\ud83d b"
    assert {"T.prompt.txt", "T.schema.json"} <= set(written)


DIGITS = BASE + "problem kit {\n  objects { screw: part { size = »" + "9" * 5_000 + " } }\n}\n"
FLOAT = BASE + "robot arm { limit payload »" + "1" * 4_400 + ".5 }\n"


@pytest.mark.parametrize("source", [DIGITS, FLOAT], ids=["integer", "float"])
@pytest.mark.parametrize(
    "command",
    [["check"], ["lint"], ["fmt", "--check"], ["compile", "-t", "json", "-o", "out"]],
    ids=["check", "lint", "fmt", "json"],
)
def test_a_number_over_python_digit_limit_is_a_located_error(tmp_path: Path, source: str, command: list[str]) -> None:
    text, at = marked(source)
    write(tmp_path / "kit.tnet", text)
    run = tnetc(tmp_path, *command, *(["--no-cache"] if command[0] != "fmt" else []), "kit.tnet")
    assert run.code == 1
    assert re.search(rf"kit\.tnet:{at}: TN109 \[error\] this number has [\d,]+ digits, over the limit of 100", run.out)
    assert (tmp_path / "kit.tnet").read_text(encoding="utf-8") == text and not (tmp_path / "out").exists()
    assert run.seconds < 10


# ----------------------------------------------------------------------------- nesting depth


def _nested_lists(depth: int) -> str:
    return BASE + "problem kit {\n  objects { screw: part { sizes = " + "[" * depth + "]" * depth + " } }\n}\n"


def _nested_pattern(depth: int) -> str:
    return BASE + "task Tidy {\n  subtasks Pick\n  sequence " + "(" * depth + "Pick(_)" + ")*" * depth + "\n}\n"


DEEP = {"lists": _nested_lists(5_000), "pattern": _nested_pattern(2_000)}


@pytest.mark.parametrize("kind", sorted(DEEP))
@pytest.mark.parametrize(
    "command", [["check"], ["fmt", "--check"], ["compile", "-t", "json", "-o", "out"]], ids=["check", "fmt", "json"]
)
def test_deep_nesting_is_a_located_error(tmp_path: Path, kind: str, command: list[str]) -> None:
    """Nested lists x5,000 and `((A)*)*` x2,000 passed check, then crashed fmt and `compile -t json`."""
    source = DEEP[kind]
    write(tmp_path / "deep.tnet", source)
    run = tnetc(tmp_path, *command, *(["--no-cache"] if command[0] != "fmt" else []), "deep.tnet")
    assert run.code == 1
    found = re.search(r"deep\.tnet:(\d+):(\d+): TN107 \[error\] brackets nest deeper than 64 levels", run.out)
    assert found, run.out[-2000:]
    at = offset(source, int(found[1]), int(found[2]))
    depth = sum(source.count(o, 0, at) - source.count(c, 0, at) for o, c in ("{}", "()", "[]"))
    assert source[at] == ("[" if kind == "lists" else "(") and depth == limits.MAX_NESTING  # the first one past
    assert not (tmp_path / "out").exists() and run.seconds < 10


#: Lint configurations tomllib choked on, and where each is past a bound (`line:column` after its table).
TOML = {
    "nested arrays": ("a = " + "[" * 100_000 + "]" * 100_000, "1:69: brackets nest deeper than 64 levels"),
    "nested tables": ("a = " + "{b = " * 3_000 + "1" + "}" * 3_000, "1:325: brackets nest deeper than 64 levels"),
    "digits": ("fail-on = " + "9" * 5_000, "1:11: a number has 5,000 digits, over the limit of 100"),
    "dotted key": ("a." * 100_000 + "b = 1", "1:128: a dotted key has more than 64 parts"),
}


@pytest.mark.parametrize("name", ["tnet.toml", "pyproject.toml"])
@pytest.mark.parametrize("kind", TOML)
def test_a_hostile_lint_configuration_is_a_located_error(tmp_path: Path, kind: str, name: str) -> None:
    """tomllib recursed on nesting (RecursionError), handed `int()` 5,000 digits (ValueError) and
    took minutes over a dotted key of 100,000 parts: tracebacks or a hang of `tnetc lint`."""
    text, at = TOML[kind]
    table = "[tool.tnetc]\n" if name == "pyproject.toml" else ""
    write(tmp_path / name, table + text + "\n")
    write(tmp_path / "kb.tnet", BASE)
    run = tnetc(tmp_path, "lint", "--no-cache", "kb.tnet")
    line, _, rest = at.partition(":")
    assert run.code == 2 and f"error: {name}:{int(line) + bool(table)}:{rest}" in run.out, run.out[-500:]
    assert run.seconds < 10


def test_a_lint_configuration_at_the_bounds_is_read() -> None:
    text = "[other]\n" + "a." * 63 + "b = " + "9" * 100 + "\nc = " + "[" * 64 + "]" * 64 + '\nd = "[[[.{{"\n'
    assert tomllib.loads(text) and _beyond_bounds(text) is None
    assert _beyond_bounds(text.replace("a." * 63, "a." * 64)) == "2:128: a dotted key has more than 64 parts"


def _without_spans(value: object) -> object:
    """A JSON `model_dump` without its spans (and the path of the file they name)."""
    if isinstance(value, dict):
        return {k: _without_spans(v) for k, v in value.items() if k not in {"span", "path"}}
    if isinstance(value, list):
        return [_without_spans(v) for v in value]
    return value


def _meaning(text: str) -> object:
    return _without_spans(parse_text(text).module.model_dump(mode="json"))


@pytest.mark.parametrize("kind", ["lists", "pattern"])
def test_nesting_at_the_limit_checks_formats_and_compiles(tmp_path: Path, kind: str) -> None:
    """Whatever the parser accepts, the later stages handle: check, fmt, `compile -t json`."""
    # bodies count: `problem {`, `objects {`, `{` of properties; `task {` and `Pick(`
    source = _nested_lists(limits.MAX_NESTING - 3) if kind == "lists" else _nested_pattern(limits.MAX_NESTING - 2)
    write(tmp_path / "deep.tnet", source)
    checked = tnetc(tmp_path, "check", "--no-cache", "deep.tnet")
    assert "[error]" not in checked.out and checked.peak_mb < 200
    assert tnetc(tmp_path, "fmt", "deep.tnet").code == 0
    formatted = (tmp_path / "deep.tnet").read_text(encoding="utf-8")
    assert format_source(formatted) == formatted
    assert _meaning(source) == _meaning(formatted)
    compiled = tnetc(tmp_path, "compile", "-t", "json", "-o", "out", "--no-cache", "deep.tnet")
    assert compiled.code == 0
    (written,) = (tmp_path / "out").iterdir()
    assert json.loads(written.read_text(encoding="utf-8"))["domain"]["name"] == "kitchen"


def test_the_formatter_refuses_a_file_with_errors_and_names_them() -> None:
    with pytest.raises(FormatError) as raised:
        format_source(DEEP["pattern"], "deep.tnet")
    assert [d.code for d in raised.value.diagnostics] == ["TN107"]


def test_long_alternatives_format_in_bounded_time(tmp_path: Path) -> None:
    """Thousands of alternatives whose parentheses the printer drops made the comment placement's
    `SequenceMatcher` take time cubic in the tokens (ten minutes and more)."""
    pattern = " | ".join(["(Pick(_)) Pick(_)"] * 3_000)
    source = BASE + "task Tidy {\n  subtasks Pick  // the only one\n  sequence " + pattern + "\n}\n"
    write(tmp_path / "wide.tnet", source)
    run = tnetc(tmp_path, "fmt", "wide.tnet")
    assert run.code == 0 and run.seconds < 60, run.seconds
    formatted = (tmp_path / "wide.tnet").read_text(encoding="utf-8")
    assert "(Pick" not in formatted and "subtasks Pick  // the only one\n" in formatted
    assert _meaning(source) == _meaning(formatted)


def test_every_new_code_documents_its_limit() -> None:
    values = {
        "TN107": f"{limits.MAX_NESTING} levels",
        "TN108": f"{limits.MAX_STRING_CHARS:,} characters",
        "TN109": f"{limits.MAX_NUMBER_DIGITS} digits",
        "TN110": f"{limits.MAX_SYNTAX_ERRORS} syntax errors",
        "TN111": f"{limits.MAX_TOKENS:,}",
        "TN406": f"{limits.MAX_COUNTED_OBJECTS:,} objects",
    }
    for code, value in values.items():
        text = explain(code)
        assert value in text and "#### What it does" in text and "#### Use instead" in text, code


# ----------------------------------------------------------------------------- line ends

STOVE = 'action A {}\ntask T {\n  subtasks A\n  sequence A // the only step\r  rule "Never touch the stove."\n}\n'


def test_a_lone_cr_ends_a_comment_so_the_rule_after_it_is_kept() -> None:
    parsed = parse_text(STOVE)
    assert parsed.diagnostics == []
    (task,) = [d for d in parsed.module.declarations if isinstance(d, ir.Task)]
    assert task.rules == ("Never touch the stove.",)
    assert task.span.line == 2 and parsed.module.declarations[0].span.line == 1
    assert [c.line for c in comments(STOVE)] == [4]


def test_a_lone_cr_in_a_one_line_string_ends_it_as_a_line_end_does() -> None:
    (error,) = parse_text('domain d\rtype part "a\rb"\r').diagnostics
    assert (error.code, error.span.line, error.span.column) == ("TN103", 2, 11)


def test_spans_count_cr_lf_and_crlf_lines_alike() -> None:
    lf, at = marked("domain d\n\ntask T {\n  subtasks »Nope\n}\n")
    for end in ("\n", "\r", "\r\n"):
        (task,) = [
            d for d in parse_text(lf.replace("\n", end), "kb.tnet").module.declarations if isinstance(d, ir.Task)
        ]
        assert (task.span.line, f"{task.subtasks[0].span.line}:{task.subtasks[0].span.column}") == (3, at), end


def test_a_cr_only_file_compiles_to_the_knowledge_base_of_its_lf_version(tmp_path: Path) -> None:
    """It compiled to an empty knowledge base with one warning."""
    path = tmp_path / "kb.tnet"
    dumps = []
    for end in ("\n", "\r", "\r\n"):
        write(path, KB.replace("\n", end))
        compilation = compile_file(path, None)
        dumps.append((compilation.kb.model_dump(mode="json"), [d.code for d in compilation.diagnostics]))
    assert dumps[0][0]["tasks"] and dumps[1] == dumps[0] and dumps[2] == dumps[0]


def test_the_formatter_keeps_the_meaning_and_writes_lf(tmp_path: Path) -> None:
    lf_text = STOVE.replace("\r", "\n")
    assert format_source(STOVE) == format_source(lf_text) and "\r" not in format_source(STOVE)
    assert "Never touch the stove." in format_source(STOVE)
    kb = write(tmp_path / "kb.tnet", format_source(lf_text).replace("\n", "\r\n"))
    check = tnetc(tmp_path, "fmt", "--check", "kb.tnet")
    assert check.code == 1 and "would reformat kb.tnet" in check.out
    assert tnetc(tmp_path, "fmt", "kb.tnet").code == 0
    assert kb.read_bytes() == format_source(lf_text).encode("utf-8")


def test_excerpts_show_the_lines_the_lexer_counts(tmp_path: Path) -> None:
    """`str.splitlines` also splits at form feeds, U+2028, U+0085 and more: excerpts were lines off."""
    source, at = marked('domain d "a\u2028b\x85c" // x\x0cy\x1cz\ntype part\x0c\ntask T { subtasks »Nope }\r')
    write(tmp_path / "kb.tnet", source)
    run = tnetc(tmp_path, "check", "--no-cache", "kb.tnet")
    assert f"kb.tnet:{at}: TN201" in run.out and at.startswith("3:")
    assert "\n3 | task T { subtasks Nope }\n" in run.out
    text = "domain d\x0c\r\x0c  %"  # a form feed is a blank, not a line end; CR is one
    (error,) = parse_text(text, "kb.tnet").diagnostics
    shown = render_text([error], lambda _: split_lines(text))
    assert "kb.tnet:2:4: TN102" in shown and "\n2 | \x0c  %\n" in shown and "\n  |    ^\n" in shown


def test_a_utf8_error_is_located_on_the_lines_the_lexer_counts(tmp_path: Path) -> None:
    """The bytes before it were counted with LF only, and with the byte-order mark's three bytes lost."""
    (tmp_path / "kb.tnet").write_bytes(b"\xef\xbb\xbfdomain d\rtype part\r\n  \xc3\xa9\xff\n")
    run = tnetc(tmp_path, "check", "--no-cache", "kb.tnet")
    assert run.code == 1 and "kb.tnet:3:4: TN001 [error] this file is not valid UTF-8 text" in run.out


def test_lines_with_ends_split_only_at_cr_lf_and_crlf() -> None:
    text = "a\r\nb\rc\nd\x0ce\u2028f\x85g"
    assert lines_with_ends(text) == ["a\r\n", "b\r", "c\n", "d\x0ce\u2028f\x85g"]
    assert split_lines(text) == ["a", "b", "c", "d\x0ce\u2028f\x85g"]
    assert "".join(lines_with_ends(text)) == text


KB_LINES = KB.split("\n")


@functools.cache
def _as_lf() -> tuple[object, list, str]:
    return parse_text(KB, "kb.tnet").module, comments(KB), format_source(KB)


@settings(max_examples=10, deadline=None)
@given(st.lists(st.sampled_from(["\n", "\r", "\r\n"]), min_size=len(KB_LINES) - 1, max_size=len(KB_LINES) - 1))
def test_any_mixture_of_line_ends_parses_formats_and_comments_as_lf(ends: list[str]) -> None:
    pieces = []
    for line, end in zip(KB_LINES, [*ends, ""], strict=True):
        if not line and pieces and pieces[-1].endswith("\r") and end == "\n":
            end = "\r\n"  # CR, then LF, is one line end: the empty line between them would go
        pieces.append(line + end)
    text = "".join(pieces)
    module, found, formatted = _as_lf()
    assert parse_text(text, "kb.tnet").module == module  # spans included
    assert comments(text) == found
    assert format_source(text) == formatted
