"""`tnetc lint` and `tnetc rule`: style rules, suppression comments, configuration, discovery, exit codes."""

from __future__ import annotations

import re
import textwrap
from pathlib import Path

import pytest
from click.testing import CliRunner

from thinknet_dsl.cli import main
from thinknet_dsl.lint import DOCS
from thinknet_dsl.lint.config import Config
from thinknet_dsl.lint.discover import DiscoveryError, discover
from thinknet_dsl.lint.engine import lint
from thinknet_dsl.lint.style import pascal_case, snake_case

ROOT = Path(__file__).parent.parent
TNET_BLOCK = re.compile(r"```tnet\n(.*?)```", re.DOTALL)

#: Declarations every snippet may use, clean of every finding.
BASE = """\
type part "a piece"
predicate hand_empty "the gripper holds nothing"
/// Put a part into its drawer.
action Stow(p: part "the part to stow") { requires hand_empty; effect not hand_empty; skill arm.stow(p) }
"""


@pytest.fixture
def run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """`tnetc ARGS` in `tmp_path` (without a cache), with `base.tnet` there."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "base.tnet").write_text(BASE, encoding="utf-8")
    runner = CliRunner()

    def invoke(*args: str):
        return runner.invoke(main, [args[0], "--no-cache", *args[1:]] if args[0] == "lint" else list(args))

    return invoke


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def findings(result) -> list[tuple[str, int, str]]:
    """(code, line, message) of each line of `--format concise` output."""
    rows = [re.match(r"(.+?):(\d+):\d+: (TN\d+) \[\w+\] (.*)", line) for line in result.stdout.splitlines()]
    return [(row[3], int(row[2]), row[4]) for row in rows if row]


def codes(result) -> list[str]:
    return [code for code, _, _ in findings(result)]


def style_findings(result) -> list[tuple[str, int]]:
    """(code, line) of the style and suppression findings (TN6xx)."""
    return [(code, line) for code, line, _ in findings(result) if code.startswith("TN6")]


def kb(body: str) -> str:
    return 'domain kit "a kit"\nimport "base.tnet"\n' + textwrap.dedent(body) + "manager Tidy\n"


TIDY = """\
/// Put parts away.
task Tidy(p: part "the part") {
  subtasks Stow "put it away"
  sequence Stow(p)
}
"""

# ----------------------------------------------------------------------------- style rules


@pytest.mark.parametrize("code", sorted(DOCS))
def test_documented_example_shows_the_code_and_its_fix_does_not(run, tmp_path: Path, code: str) -> None:
    example, fix = TNET_BLOCK.findall(DOCS[code])
    write(tmp_path / "bad.tnet", 'import "base.tnet"\n' + example)
    write(tmp_path / "good.tnet", 'import "base.tnet"\n' + fix)
    assert code in codes(run("lint", "bad.tnet", "--format", "concise"))
    assert code not in codes(run("lint", "good.tnet", "--format", "concise"))


@pytest.mark.parametrize(
    "source, expected",
    [
        ("action pickPart {}", ("TN601", "action `pickPart` is named neither in PascalCase nor in capitals")),
        ("action Pick_Part {}", ("TN601", "action `Pick_Part` is named neither in PascalCase nor in capitals")),
        ("predicate HandFull", ("TN602", "predicate `HandFull` is not snake_case")),
        ("action Hold(Part: part) {}", ("TN602", "parameter `Part` of `Hold` is not snake_case")),
        ("problem Lunch { objects { cup: part } }", ("TN602", "problem `Lunch` is not snake_case")),
        ("problem lunch { objects { bigCup: part } }", ("TN602", "object `bigCup` of `lunch` is not snake_case")),
        ("constant RedCup: part", ("TN602", "constant `RedCup` is not snake_case")),
    ],
)
def test_naming_rules_name_the_offender(run, tmp_path: Path, source: str, expected: tuple[str, str]) -> None:
    write(tmp_path / "kb.tnet", 'import "base.tnet"\n' + source + "\n")
    assert expected in [(code, message) for code, _, message in findings(run("lint", "kb.tnet", "--format", "concise"))]


def test_a_constant_is_named_once_not_as_every_problems_object(run, tmp_path: Path) -> None:
    write(tmp_path / "kb.tnet", 'import "base.tnet"\nconstant RedCup: part\nproblem a {}\nproblem b {}\n')
    found = [m for code, _, m in findings(run("lint", "kb.tnet", "--format", "concise")) if "RedCup" in m]
    assert found == ["constant `RedCup` is not snake_case"]


@pytest.mark.parametrize("name", ["LOAD", "LOAD_KIT", "PickPart", "IOCheck", "Pick2"])
def test_pascal_case_and_capitals_are_task_word_names(run, tmp_path: Path, name: str) -> None:
    write(tmp_path / "kb.tnet", f'import "base.tnet"\n/// A word.\naction {name} {{}}\n')
    assert "TN601" not in codes(run("lint", "kb.tnet", "--format", "concise"))


@pytest.mark.parametrize(
    "name, pascal, snake",
    [
        ("pick_part", "PickPart", "pick_part"),
        ("pickPart", "PickPart", "pick_part"),
        ("HTTPServer", "HTTPServer", "http_server"),
    ],
)
def test_suggested_names(name: str, pascal: str, snake: str) -> None:
    assert (pascal_case(name), snake_case(name)) == (pascal, snake)


def test_a_subtask_described_by_its_own_doc_needs_no_description(run, tmp_path: Path) -> None:
    write(
        tmp_path / "kb.tnet",
        kb('/// Put parts away.\ntask Tidy(p: part "the part") { subtasks Stow; sequence Stow(p) }\n'),
    )
    assert codes(run("lint", "kb.tnet", "--format", "concise")) == []


def test_an_unbounded_pattern_is_not_overlong_but_twelve_and_thirteen_words_are_told_apart(run, tmp_path: Path) -> None:
    source = '/// Put parts away.\ntask Tidy(p: part "the part") {{ subtasks Stow; sequence Stow(p){range} }}\n'
    for range_, expected in [("+", []), ("{1,12}", []), ("{1,13}", ["TN606"])]:
        write(tmp_path / "kb.tnet", kb(source.format(range=range_)))
        assert codes(run("lint", "kb.tnet", "--format", "concise")) == expected, range_


def test_style_rules_stay_out_of_check(run, tmp_path: Path) -> None:
    write(tmp_path / "kb.tnet", kb("task Tidy(p: part) { subtasks Stow; sequence Stow(p) }\n"))
    assert {"TN603", "TN604"} <= set(codes(run("lint", "kb.tnet", "--format", "concise")))
    checked = run("check", "--no-cache", "--format", "concise", "kb.tnet")
    assert checked.exit_code == 0 and checked.stdout == ""


def test_the_examples_lint_clean() -> None:
    result = CliRunner().invoke(main, ["lint", "--no-cache", str(ROOT / "examples")])
    assert (result.exit_code, result.stdout) == (0, ""), result.output
    assert result.stderr == "All clear: 2 file(s) checked, no problems.\n"


# ----------------------------------------------------------------------------- suppression


def test_a_trailing_comment_covers_its_own_line_only(run, tmp_path: Path) -> None:
    write(
        tmp_path / "kb.tnet",
        kb(
            """\
            /// Put parts away.
            task Tidy(p: part) {  // tnet: ignore[TN604]
              subtasks Stow
              sequence Stow(p)
            }
            action PickA(a: part) {}  // tnet: ignore[TN604]
            action PickB(b: part) {}
            """
        ),
    )
    assert style_findings(run("lint", "kb.tnet", "--format", "concise")) == [("TN604", 9)]


def test_an_own_line_comment_covers_the_whole_next_declaration(run, tmp_path: Path) -> None:
    write(
        tmp_path / "kb.tnet",
        kb(
            """\
            // tnet: ignore[TN604, TN601]
            /// Two parameters without descriptions, on separate lines.
            action pick_two(
              a: part,
              b: part,
            ) {}
            action PickOne(c: part) {}
            """
        )
        + TIDY,
    )
    found = [row for row in findings(run("lint", "kb.tnet", "--format", "concise")) if row[0].startswith("TN6")]
    assert found == [("TN604", 9, "parameter `c` of `PickOne` has no description: the LLM sees only `<part>`")]


def test_an_own_line_comment_inside_a_block_covers_the_next_line_only(run, tmp_path: Path) -> None:
    write(
        tmp_path / "kb.tnet",
        kb(
            """\
            /// Put parts away.
            task Tidy(p: part "the part") {
              // tnet: ignore[TN606]
              sequence Stow(p){1,20}
              sequence Stow(p){1,30}
              subtasks Stow
            }
            """
        ),
    )
    assert style_findings(run("lint", "kb.tnet", "--format", "concise")) == [("TN606", 7)]


def test_unused_codes_errors_unknown_codes_and_malformed_comments_are_reported(run, tmp_path: Path) -> None:
    write(
        tmp_path / "kb.tnet",
        kb(
            """\
            /// Put parts away.
            task Tidy(p: part) {  // tnet: ignore[TN604, TN306]
              subtasks Stow, Stwo  // tnet: ignore[TN201]
              sequence Stow(p)  // tnet: ignore[TN60]
            }
            // tnet: ignore TN604
            """
        ),
    )
    result = run("lint", "kb.tnet", "--format", "concise")
    assert findings(result) == [
        ("TN600", 4, "unused suppression: no TN306 finding on the lines it covers"),
        ("TN201", 5, "task `Tidy` uses `Stwo`, but no task or action is called `Stwo`"),
        ("TN600", 5, "`TN201` cannot be suppressed"),
        ("TN600", 6, "`TN60` is not a diagnostic code"),
        ("TN600", 8, "malformed suppression comment"),
    ]
    assert result.exit_code == 1


def test_unused_suppressions_of_an_imported_file_are_reported_only_when_it_is_linted(run, tmp_path: Path) -> None:
    write(tmp_path / "lib.tnet", '// tnet: ignore[TN604]\naction Hold(p: part "the part") {}\nimport "base.tnet"\n')
    write(tmp_path / "kb.tnet", kb(TIDY) + 'import "lib.tnet"\n')
    assert "TN600" not in codes(run("lint", "kb.tnet", "--format", "concise"))
    assert ("TN600", 1) in [
        (c, line) for c, line, _ in findings(run("lint", "kb.tnet", "lib.tnet", "--format", "concise"))
    ]


# ----------------------------------------------------------------------------- configuration

#: TN603 and TN604 for `Tidy`, TN304 for `Extra`.
UNTIDY = kb(
    "task Tidy(p: part) { subtasks Stow; sequence Stow(p) }\n"
    "action Extra { requires hand_empty; effect not hand_empty }\n"
)


@pytest.mark.parametrize(
    "config, expected",
    [
        ("", ["TN603", "TN604", "TN304"]),
        ('select = ["TN6"]', ["TN603", "TN604"]),
        ('ignore = ["TN603", "TN3"]', ["TN604"]),
        ('select = ["TN60"]\nignore = ["TN604"]', ["TN603"]),
        ('[per-file-ignores]\n"*.tnet" = ["TN304"]', ["TN603", "TN604"]),
        ('[per-file-ignores]\n"sub/*.tnet" = ["TN6"]', ["TN304"]),
        ('[per-file-ignores]\n"other/*.tnet" = ["TN6"]', ["TN603", "TN604", "TN304"]),
    ],
)
def test_select_ignore_and_per_file_ignores(run, tmp_path: Path, config: str, expected: list[str]) -> None:
    write(tmp_path / "tnet.toml", config + "\n")
    write(tmp_path / "sub" / "kb.tnet", UNTIDY.replace('"base.tnet"', '"../base.tnet"'))
    assert sorted(codes(run("lint", "sub", "--format", "concise"))) == sorted(expected)


@pytest.mark.parametrize(
    "config, options, expected",
    [
        ("", ["--select", "TN6"], ["TN603", "TN604"]),
        ("", ["--select", "TN603,TN304"], ["TN603", "TN304"]),
        ('select = ["TN3"]', ["--select", "TN6"], ["TN603", "TN604"]),  # replaces the file's
        ('ignore = ["TN603"]', ["--ignore", "TN304"], ["TN604"]),  # adds to the file's
        ("", ["--ignore", "TN603", "--ignore", "TN604"], ["TN304"]),
    ],
)
def test_select_and_ignore_on_the_command_line(
    run, tmp_path: Path, config: str, options: list[str], expected: list[str]
) -> None:
    write(tmp_path / "tnet.toml", config + "\n")
    write(tmp_path / "sub" / "kb.tnet", UNTIDY.replace('"base.tnet"', '"../base.tnet"'))
    assert sorted(codes(run("lint", "sub", "--format", "concise", *options))) == sorted(expected)


@pytest.mark.parametrize(
    "options, message",
    [
        (["--select", "TN9x"], "--select `TN9x` is no code or prefix of codes"),
        (["--ignore", "TN201"], "--ignore `TN201` is an error, and errors cannot be ignored"),
    ],
)
def test_a_bad_code_on_the_command_line_is_a_usage_error(run, tmp_path: Path, options: list[str], message: str) -> None:
    write(tmp_path / "kb.tnet", UNTIDY)
    result = run("lint", "kb.tnet", *options)
    assert result.exit_code == 2 and message in result.stderr


def test_selection_never_hides_an_error(run, tmp_path: Path) -> None:
    write(tmp_path / "tnet.toml", 'select = ["TN6"]\nignore = ["TN2"]\n')
    write(
        tmp_path / "kb.tnet",
        kb('/// Put parts away.\ntask Tidy(p: part "the part") { subtasks Stwo; sequence Stwo(p) }\n'),
    )
    result = run("lint", "kb.tnet", "--format", "concise")
    assert (result.exit_code, sorted(set(codes(result)))) == (1, ["TN201"])


def test_pyproject_is_found_upward_and_tnet_toml_wins_beside_it(run, tmp_path: Path) -> None:
    write(tmp_path / "pyproject.toml", '[project]\nname = "kb"\n\n[tool.tnetc]\nignore = ["TN604"]\n')
    write(tmp_path / "deep" / "er" / "kb.tnet", UNTIDY.replace('"base.tnet"', '"../../base.tnet"'))
    assert sorted(codes(run("lint", "deep/er/kb.tnet", "--format", "concise"))) == ["TN304", "TN603"]
    write(tmp_path / "tnet.toml", 'ignore = ["TN603"]\n')
    assert sorted(codes(run("lint", "deep", "--format", "concise"))) == ["TN304", "TN604"]


@pytest.mark.parametrize(
    "config, fail_on, exit_code",
    [
        ("", None, 0),
        ('fail-on = "warning"', None, 1),
        ('fail-on = "warning"', "error", 0),
        ("", "info", 1),
        ('fail-on = "none"', None, 0),
    ],
)
def test_fail_on(run, tmp_path: Path, config: str, fail_on: str | None, exit_code: int) -> None:
    write(tmp_path / "tnet.toml", config + "\n")
    write(tmp_path / "kb.tnet", UNTIDY)
    result = run("lint", "kb.tnet", *(["--fail-on", fail_on] if fail_on else []))
    assert result.exit_code == exit_code, result.output


def test_fail_on_none_passes_even_errors(run, tmp_path: Path) -> None:
    write(tmp_path / "kb.tnet", kb("task Tidy { subtasks Stwo; sequence Stwo }\n"))
    assert [run("lint", "kb.tnet", *more).exit_code for more in [(), ("--fail-on", "none")]] == [1, 0]


@pytest.mark.parametrize(
    "name, config, message",
    [
        (
            "tnet.toml",
            '# settings\nselect = ["TN6"]\nselct = ["TN3"]\n',
            "tnet.toml:3: unknown key `selct`; did you mean `select`?",
        ),
        (
            "tnet.toml",
            'ignore = [\n  "TN306",\n  "TN9",\n]\n',
            "tnet.toml:1: `TN9` in `ignore` is no code or prefix of codes",
        ),
        (
            "tnet.toml",
            '\n\nignore = ["TN201"]\n',
            "tnet.toml:3: `TN201` in `ignore` is an error, and errors cannot be ignored",
        ),
        (
            "tnet.toml",
            '[per-file-ignores]\n"a.tnet" = ["TN306"]\n"b.tnet" = "TN306"\n',
            "tnet.toml:3: `per-file-ignores.b.tnet` must be a list of codes",
        ),
        ("tnet.toml", 'fail-on = "warnings"\n', "tnet.toml:1: `fail-on` must be one of error, warning, info, none"),
        ("tnet.toml", 'select = ["TN6"]\nignore = ["TN3" "TN4"]\n', "tnet.toml:2:17: invalid TOML: Unclosed array\n"),
        ("tnet.toml", '# the end\nselect = ["TN6"\n', "tnet.toml:2: invalid TOML: Unclosed array\n"),
        (
            "pyproject.toml",
            '[project]\nname = "x"\n[tool.tnetc]\nfail_on = "error"\n',
            "pyproject.toml:4: unknown key `fail_on`",
        ),
    ],
)
def test_a_bad_configuration_is_a_usage_error_at_its_line(
    run, tmp_path: Path, name: str, config: str, message: str
) -> None:
    write(tmp_path / name, config)
    write(tmp_path / "kb.tnet", kb(TIDY))
    result = run("lint", "kb.tnet")
    assert result.exit_code == 2
    assert result.stderr.startswith(f"error: {message}"), result.stderr


def test_other_commands_tables_in_the_configuration_are_left_alone(run, tmp_path: Path) -> None:
    write(tmp_path / "tnet.toml", 'ignore = ["TN304"]\n\n[fmt]\nwhatever = 1\n')
    write(tmp_path / "kb.tnet", UNTIDY)
    assert sorted(codes(run("lint", "kb.tnet", "--format", "concise"))) == ["TN603", "TN604"]


def test_an_explicit_configuration_file(run, tmp_path: Path) -> None:
    write(tmp_path / "ci.toml", 'select = ["TN603"]\n')
    write(tmp_path / "kb.tnet", UNTIDY)
    assert codes(run("lint", "kb.tnet", "--config", "ci.toml", "--format", "concise")) == ["TN603"]
    missing = run("lint", "kb.tnet", "--config", "nope.toml")
    assert missing.exit_code == 2 and "nope.toml: cannot read the configuration" in missing.stderr


# ----------------------------------------------------------------------------- discovery and exit codes


def test_folders_are_searched_recursively_sorted_skipping_hidden_folders(tmp_path: Path) -> None:
    for name in ["b/z.tnet", "b/a/y.tnet", "a.tnet", ".git/x.tnet", "b/notes.txt", "c/.hidden/w.tnet"]:
        write(tmp_path / name, "")
    write(tmp_path / "odd.kb", "")
    found = discover([tmp_path / "b", tmp_path, tmp_path / "odd.kb", tmp_path / "a.tnet"])
    relative = [p.relative_to(tmp_path).as_posix() for p in found]
    assert relative == ["b/a/y.tnet", "b/z.tnet", "a.tnet", "odd.kb"]
    with pytest.raises(DiscoveryError, match=r"`.*nope` does not exist"):
        discover([tmp_path / "nope"])


def test_exit_codes(run, tmp_path: Path) -> None:
    write(tmp_path / "clean.tnet", kb(TIDY))
    write(tmp_path / "broken.tnet", kb("task Tidy { subtasks Stwo; sequence Stwo }\n"))
    clean, broken, missing = run("lint", "clean.tnet"), run("lint", "broken.tnet"), run("lint", "clean.tnet", "nope")
    assert (clean.exit_code, broken.exit_code, missing.exit_code) == (0, 1, 2)
    assert clean.stderr == "All clear: 1 file(s) checked, no problems.\n"
    assert missing.stderr == "error: `nope` does not exist\n" and missing.stdout == ""
    assert run("lint").exit_code == 2  # no paths: a usage error


def test_a_file_imported_by_two_linted_files_is_reported_once(run, tmp_path: Path) -> None:
    write(tmp_path / "shared.tnet", 'import "base.tnet"\naction Hold(p: part) {}\n')
    for name in ("one", "two"):
        write(tmp_path / f"{name}.tnet", kb(TIDY) + 'import "shared.tnet"\n')
    result = run("lint", "one.tnet", "two.tnet", "--format", "concise")
    assert sorted(codes(result)) == ["TN304", "TN308"]  # check's findings there; style ones only in linted files


def test_a_linted_file_that_cannot_be_read_is_told_apart(tmp_path: Path) -> None:
    report = lint([tmp_path / "gone.tnet"], Config())  # removed after discovery, say
    assert len(report.unreadable) == 1 and "cannot read" in report.unreadable[0]


def test_a_finding_about_the_whole_knowledge_base_is_placed_at_its_first_line(tmp_path: Path) -> None:
    root = write(tmp_path / "kb.tnet", "// no manager here\n" + BASE)
    report = lint([root], Config())
    assert [(d.code, d.span.file.endswith("kb.tnet"), d.span.line) for d in report.findings] == [("TN307", True, 1)]


# ----------------------------------------------------------------------------- tnetc rule


def test_rule_explains_a_code_with_its_example_and_fix(run) -> None:
    result = run("rule", "tn604")
    assert result.exit_code == 0
    assert result.stdout.startswith("# TN604 `missing-parameter-description` (warning)\n")
    assert "## Example\n```tnet\naction PlacePart(p: part, plan: text)" in result.stdout
    assert "## Use instead\n" in result.stdout
    assert run("rule", "unused-subtask").stdout.startswith("# TN306 `unused-subtask` (warning)\n")


def test_rule_with_an_unknown_code_suggests_one(run) -> None:
    result = run("rule", "unused-subtsk")
    assert result.exit_code == 2
    assert result.stderr == "error: unknown rule `unused-subtsk`; did you mean `unused-subtask`?\n"


# ----------------------------------------------------------------------------- docs/lint.md

LINT_PAGE = (ROOT / "docs" / "lint.md").read_text(encoding="utf-8")


def _blocks(language: str) -> list[str]:
    """The fenced blocks of docs/lint.md in `language`, indented ones (in lists) too."""
    fence = re.compile(rf"^( *)```{language}\n(.*?)^\1```", re.MULTILINE | re.DOTALL)
    return [textwrap.dedent(indent + body) for indent, body in fence.findall(LINT_PAGE)]


def test_the_pages_console_sessions_are_true(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Each `$ command` runs (in a folder with the page's first example as kb.tnet) and prints what follows
    it: its standard output, or its standard error for an `error:`."""
    import subprocess

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("TNETC_NO_CACHE", "1")
    (tmp_path / "kb.tnet").write_text(_blocks("tnet")[0], encoding="utf-8")
    sessions = _blocks("console")
    assert len(sessions) == 3
    for session in sessions:
        for command in re.split(r"^\$ ", session, flags=re.MULTILINE)[1:]:
            line, _, expected = command.partition("\n")
            done = subprocess.run(line, shell=True, capture_output=True, text=True, timeout=60)
            assert (done.stderr if expected.startswith("error:") else done.stdout) == expected, line


@pytest.mark.extra("dev")  # PyYAML, which pre-commit brings
def test_the_pages_other_examples_are_true(tmp_path: Path) -> None:
    import yaml

    from thinknet_dsl.lint.config import load_config

    suppressing = write(tmp_path / "suppress.tnet", _blocks("tnet")[1])
    assert not [d for d in lint([suppressing], Config()).findings if d.code.startswith("TN6")]
    (toml,) = _blocks("toml")
    config = load_config(write(tmp_path / "tnet.toml", toml))
    assert (config.select, config.ignore, config.fail_on) == (("TN3", "TN6"), ("TN606",), "warning")
    assert config.per_file_ignores == (("lib/*.tnet", ("TN307",)), ("legacy.tnet", ("TN6",)))
    hooks, workflow = (yaml.safe_load(block) for block in _blocks("yaml"))
    assert [hook["id"] for hook in hooks["repos"][0]["hooks"]] == ["tnetc-lint", "tnetc-fmt"]
    steps = workflow["jobs"]["lint"]["steps"]
    upload = next(step for step in steps if step.get("uses", "").startswith("github/codeql-action/upload-sarif@"))
    lints = [step["run"] for step in steps if step.get("run", "").startswith("tnetc lint ")]
    assert f"-o {upload['with']['sarif_file']}" in lints[0]
    runner = CliRunner()
    for command in lints:
        args = command.split()[1:]
        args[1:2] = ["--no-cache", str(ROOT / "examples")]  # the workflow's `kb/`
        result = runner.invoke(main, [*args[:-2], "-o", str(tmp_path / "out")] if "-o" in args else args)
        assert result.exit_code == 0, (command, result.output)


REFERENCE = ROOT.parent / "shared" / "reference" / "think_net_prompt" / "planner_LOAD.json"


@pytest.mark.skipif(not REFERENCE.exists(), reason="the paper's knowledge base is not here")
def test_the_papers_knowledge_base_imported_has_only_its_camel_case_names_as_style_findings(
    run, tmp_path: Path
) -> None:
    assert run("import", str(REFERENCE), "-o", "load.tnet").exit_code == 0
    result = run("lint", "load.tnet", "--format", "concise")
    assert result.exit_code == 0  # warnings only
    style = [message for code, _, message in findings(result) if code.startswith("TN6")]
    assert style and all(m.endswith("is not snake_case") for m in style)
    assert "parameter `partsList` of `LocateParts` is not snake_case" in style
