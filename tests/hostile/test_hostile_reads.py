"""Confined reads: a knowledge base cannot make tnetc read, quote or send a file outside its project.

Each test plants a secret file outside the project root (a unique marker in it) and reaches for it
as an attacker's repository would: an absolute import, `../`, a symbolic link, a linked root file,
a template name, an `{% include %}`. The marker must appear in no output, message or written
file. Devices, FIFOs and huge files are refused at once, with the located message."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import jinja2
import pytest
from click.testing import CliRunner
from conftest import MEASURED

from thinknet_dsl.backends.prompt import PackageTemplates, PromptEmitter, TemplateProblem
from thinknet_dsl.base.resources import data_folder
from thinknet_dsl.cli import main
from thinknet_dsl.compiler import compile_file
from thinknet_dsl.diagnostics import Diagnostic, render
from thinknet_dsl.lsp.incremental import IncrementalParser
from thinknet_dsl.lsp.workspace import Parses, check_buffer
from thinknet_dsl.model.ir import Span
from thinknet_dsl.syntax.load import load

MARKER = "TNETC-SECRET-5b1e0c9d"
PACKAGE = Path(__file__).resolve().parents[2]

KIT = """\
domain kit "a kit of parts"

type part "a part"
predicate stowed(p: part) "the part is put away"

/// Put a part away.
task Tidy(p: part "the part") {
  subtasks Stow "put it away"
  sequence Stow(p)
}

/// Put the part on the shelf.
action Stow(p: part "the part to stow") {
  requires not stowed(p)
  effect stowed(p)
}

problem desk {
  describe "A cup is on the desk."
  objects { cup: part "a cup" }
  goal { stowed(cup) }
  task Tidy(p = cup)
}
"""


@pytest.fixture
def project(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """`tmp_path/project` (marked by a `tnet.toml`, the working directory) holding `kit.tnet`, and
    secrets beside it in `tmp_path/outside`: `secret` and `secret.tnet`, each holding `MARKER`."""
    outside = tmp_path / "outside"
    outside.mkdir()
    for name in ("secret", "secret.tnet"):
        (outside / name).write_text(f"{MARKER} the first line\n{MARKER} password=hunter2\n", encoding="utf-8")
    root = tmp_path / "project"
    root.mkdir()
    (root / "tnet.toml").write_text("", encoding="utf-8")
    (root / "kit.tnet").write_text(KIT, encoding="utf-8")
    monkeypatch.chdir(root)
    return root


def kb(root: Path, line: str, *, manager: str = "manager Tidy") -> Path:
    """`kb.tnet` in `root`: `line` on line 2 (after the domain), the kit imported, `manager`."""
    path = root / "kb.tnet"
    path.write_text(f'domain shop "a shop"\n{line}\nimport "kit.tnet"\n{manager}\n', encoding="utf-8")
    return path


def cli(*args: str, env: dict[str, str] | None = None):
    return CliRunner(env=env).invoke(main, list(args), catch_exceptions=False)


def written_text(tmp_path: Path) -> str:
    """Every regular file under `tmp_path` but the planted secrets (named `secret*`), as one text."""
    texts = []
    for folder, _, names in os.walk(tmp_path):
        for name in names:
            path = Path(folder, name)
            if not name.startswith("secret") and not path.is_symlink() and path.is_file():
                texts.append(path.read_bytes().decode("utf-8", "replace"))
    return "\n".join(texts)


def secret_path(tmp_path: Path, name: str = "secret") -> str:
    return str(tmp_path / "outside" / name)


# The ways an import can reach the secret: (import line, setup of the project folder).
REACHES = {
    "absolute path": lambda tmp: f'import "{secret_path(tmp)}"',
    "absolute .tnet path": lambda tmp: f'import "{secret_path(tmp, "secret.tnet")}"',
    "dot-dot": lambda tmp: 'import "../outside/secret.tnet"',
    "symbolic link": lambda tmp: (
        (tmp / "project" / "lib.tnet").symlink_to(secret_path(tmp)),
        'import "lib.tnet"',
    )[1],
    "link to a .tnet file": lambda tmp: (
        (tmp / "project" / "lib.tnet").symlink_to(secret_path(tmp, "secret.tnet")),
        'import "lib.tnet"',
    )[1],
    "linked folder": lambda tmp: (
        (tmp / "project" / "shared").symlink_to(tmp / "outside"),
        'import "shared/secret.tnet"',
    )[1],
    "not a .tnet file inside": lambda tmp: (
        (tmp / "project" / "secret.txt").write_text(MARKER, encoding="utf-8"),
        'import "secret.txt"',
    )[1],
}

COMMANDS = {
    "check": ["check", "kb.tnet"],
    "lint text": ["lint", "kb.tnet"],
    "lint json": ["lint", "--format", "json", "kb.tnet"],
    "lint sarif": ["lint", "--format", "sarif", "kb.tnet", "-o", "lint.sarif"],
    "lint github": ["lint", "--format", "github", "kb.tnet"],
    "compile prompt": ["compile", "-t", "prompt", "-o", "out", "kb.tnet"],
    "graph": ["graph", "kb.tnet", "-o", "graph.mmd"],
    "plan offline": ["plan", "kb.tnet", "--problem", "desk", "--llm", "offline", "-o", "run.json"],
}


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("reach", REACHES)
def test_an_import_outside_the_project_is_refused_in_every_command(
    project: Path, tmp_path: Path, reach: str, command: str
) -> None:
    kb(project, REACHES[reach](tmp_path))
    result = cli(*COMMANDS[command])
    assert result.exit_code == 1, result.output
    assert MARKER not in result.stdout + result.stderr
    assert MARKER not in written_text(tmp_path)
    shown = result.stdout + result.stderr
    if command == "lint json":
        found = [(row["code"], row["span"]["line"], row["span"]["column"]) for row in json.loads(result.stdout)]
        assert ("TN004", 2, 8) in found
    elif command == "lint sarif":
        shown = Path("lint.sarif").read_text(encoding="utf-8")
        results = json.loads(shown)["runs"][0]["results"]
        regions = [(r["ruleId"], r["locations"][0]["physicalLocation"]["region"]) for r in results]
        assert ("TN004", 2, 8) in [(rule, region["startLine"], region["startColumn"]) for rule, region in regions]
    elif command == "lint github":
        assert "::error file=kb.tnet,line=2,endLine=2,col=8," in shown and "title=TN004::cannot import" in shown
    else:
        assert "kb.tnet:2:8: TN004 [error] cannot import" in shown
    assert "outside the project root" in shown or "not a `.tnet` file" in shown


def test_a_refused_import_is_never_read(project: Path, tmp_path: Path) -> None:
    """The resolver does not hand a refused path to its reader at all."""
    (project / "lib.tnet").symlink_to(secret_path(tmp_path, "secret.tnet"))
    lines = [f'import "{secret_path(tmp_path)}"', 'import "../outside/secret.tnet"', 'import "lib.tnet"']
    path = kb(project, "\n".join(lines))
    asked: list[Path] = []

    def reader(file: Path) -> bytes:
        asked.append(file)
        return file.read_bytes()

    resolution = load(path, reader)
    assert [d.code for d in resolution.diagnostics if d.is_error] == ["TN004"] * 3
    assert sorted(p.name for p in asked) == ["kb.tnet", "kit.tnet"]


def test_a_linked_root_file_outside_the_project_is_not_read(project: Path, tmp_path: Path) -> None:
    """`tnetc lint .` finds `evil.tnet`, a link to the secret: a usage error, no line of it shown."""
    (project / "evil.tnet").symlink_to(secret_path(tmp_path, "secret.tnet"))
    for args in (["lint", "."], ["lint", "--format", "sarif", "."], ["check", "evil.tnet"], ["fmt", "--diff", "."]):
        result = cli(*args)
        shown = result.stdout + result.stderr
        assert result.exit_code == 2, (args, shown)
        assert "cannot read `evil.tnet`: it links to a file outside the project root" in shown.replace(
            "cannot read evil.tnet", "cannot read `evil.tnet`"
        )
        assert MARKER not in shown


def test_root_widens_the_project(project: Path, tmp_path: Path) -> None:
    """`--root DIR` makes a file outside the automatic root importable, and a linked file readable."""
    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / "tools.tnet").write_text('/// Hold the part.\naction Hold(p: part "the part") {}\n', encoding="utf-8")
    kb(project, 'import "../lib/tools.tnet"')
    assert "TN004" in cli("check", "kb.tnet").stdout
    result = cli("check", "--root", str(tmp_path), "kb.tnet")
    assert result.exit_code == 0, result.output
    assert "TN004" not in result.stdout
    assert cli("compile", "--root", str(tmp_path), "-t", "json", "-o", "out", "kb.tnet").exit_code == 0
    assert "Hold" in json.loads(Path("out/shop.ir.json").read_text())["actions"]
    (project / "tools.tnet").symlink_to(lib / "tools.tnet")
    assert cli("fmt", "--check", "tools.tnet").exit_code == 2
    assert cli("fmt", "--check", "--root", str(tmp_path), "tools.tnet").exit_code == 0


def test_the_project_root_is_the_nearest_marked_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """From the root file's folder up, the first with tnet.toml, pyproject.toml or .git; else its own folder."""
    deep = tmp_path / "repo" / "kb" / "deep"
    deep.mkdir(parents=True)
    (tmp_path / "repo" / "kb" / "common.tnet").write_text("type part\n", encoding="utf-8")
    (deep / "kb.tnet").write_text('import "../common.tnet"\n', encoding="utf-8")
    monkeypatch.chdir(tmp_path)

    def codes() -> list[str]:
        return [d.code for d in compile_file(deep / "kb.tnet").diagnostics if d.is_error]

    assert codes() == ["TN004"]  # no marker: the root file's folder
    (tmp_path / "repo" / ".git").mkdir()
    assert codes() == []
    (tmp_path / "repo" / ".git").rmdir()
    (tmp_path / "repo" / "pyproject.toml").write_text("", encoding="utf-8")
    assert codes() == []
    (deep / "tnet.toml").write_text("", encoding="utf-8")  # the nearest marker wins
    assert codes() == ["TN004"]


# ----------------------------------------------------------------------------- devices, FIFOs, sizes


def timed(*args: str, cwd: Path) -> tuple[subprocess.CompletedProcess, float, float]:
    """`tnetc ARGS` in a fresh process: its result, the seconds it took and its peak memory in MB."""
    env = {**os.environ, "TNETC_NO_CACHE": "1", "PYTHONPATH": str(PACKAGE)}
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        start = time.monotonic()
        # Through a small parent that reports its child's peak: this process's own wait4 would
        # count the forking pytest's memory too (Linux keeps the pre-exec peak).
        command = [sys.executable, "-c", MEASURED, sys.executable, "-m", "thinknet_dsl.cli", *args]
        child = subprocess.Popen(command, cwd=cwd, env=env, stdout=out, stderr=err)
        while (waited := os.wait4(child.pid, os.WNOHANG))[0] == 0:
            if time.monotonic() - start > 60:
                child.kill()
                os.wait4(child.pid, 0)
                pytest.fail(f"tnetc {' '.join(args)} still ran after 60 s")
            time.sleep(0.01)
        elapsed = time.monotonic() - start
        child.returncode = os.waitstatus_to_exitcode(waited[1])
        out.seek(0)
        err.seek(0)
        stdout, stderr = (stream.read().decode("utf-8", "replace") for stream in (out, err))
    stderr, _, peak = stderr.rstrip("\n").rpartition("\n")
    return subprocess.CompletedProcess(args, child.returncode, stdout, stderr), elapsed, int(peak) / 1024


@pytest.fixture
def hostile(project: Path) -> Path:
    """The project with a FIFO `pipe.tnet`, a 100 MB sparse `big.tnet` and a link `zero.tnet` to /dev/zero."""
    os.mkfifo(project / "pipe.tnet")
    with open(project / "big.tnet", "wb") as big:
        big.truncate(100 * 1024 * 1024)
    (project / "zero.tnet").symlink_to("/dev/zero")
    return project


@pytest.mark.parametrize(
    "line, root, message",
    [
        ('import "/dev/zero"', None, "TN004 [error] cannot import `/dev/zero`: it is outside the project root"),
        ('import "/dev/zero"', "/", "TN004 [error] cannot import `/dev/zero`: it is not a `.tnet` file"),
        ('import "zero.tnet"', None, "TN004 [error] cannot import `zero.tnet`: it links to a file outside"),
        ('import "pipe.tnet"', None, "TN002 [error] cannot import `pipe.tnet`: it is a FIFO, not a regular file"),
        ('import "big.tnet"', None, "TN002 [error] cannot import `big.tnet`: it is larger than the limit of 8,388,608"),
    ],
)
def test_devices_fifos_and_huge_imports_end_at_once(hostile: Path, line: str, root: str | None, message: str) -> None:
    kb(hostile, line)
    result, elapsed, peak = timed("check", *(["--root", root] if root else []), "kb.tnet", cwd=hostile)
    assert result.returncode == 1, result.stderr
    assert f"kb.tnet:2:8: {message}" in result.stdout
    assert "Traceback" not in result.stderr
    assert elapsed < 15 and peak < 400, (elapsed, peak)


@pytest.mark.parametrize(
    "args, message",
    [
        (["check", "/dev/zero"], "cannot read `/dev/zero`: it is not a `.tnet` file"),
        (["check", "pipe.tnet"], "cannot read `pipe.tnet`: it is a FIFO, not a regular file"),
        (["check", "big.tnet"], "cannot read `big.tnet`: it is larger than the limit"),
        (["lint", "pipe.tnet"], "cannot read `pipe.tnet`: it is a FIFO, not a regular file"),
        (["fmt", "--check", "pipe.tnet"], "cannot read pipe.tnet: it is a FIFO, not a regular file"),
        (["fmt", "--check", "big.tnet"], "cannot read big.tnet: it is larger than the limit"),
        (["lint", "--config", "/dev/zero", "kit.tnet"], "cannot read the configuration: it is a character device"),
    ],
)
def test_devices_fifos_and_huge_root_files_are_refused_at_once(hostile: Path, args: list[str], message: str) -> None:
    result, elapsed, peak = timed(*args, cwd=hostile)
    assert result.returncode == 2, result.stdout + result.stderr
    assert message in result.stdout + result.stderr
    assert "Traceback" not in result.stderr
    assert elapsed < 15 and peak < 400, (elapsed, peak)


def test_the_size_limit_is_configurable(project: Path) -> None:
    kb(project, "")
    assert cli("check", "kb.tnet").exit_code == 0
    result = cli("check", "kb.tnet", env={"TNETC_MAX_FILE_BYTES": "100"})
    assert result.exit_code == 1
    assert "kb.tnet:3:8: TN002 [error] cannot import `kit.tnet`: it is larger than the limit of 100 bytes" in (
        result.stdout
    )


@pytest.mark.parametrize("name", ["a\\0b", "a\\0b.tnet"])
def test_an_import_no_file_can_have_is_located(project: Path, name: str) -> None:
    kb(project, f'import "{name}"')
    result = cli("check", "kb.tnet")
    assert result.exit_code == 1
    shown = name.replace("\\0", "\\x00")
    assert f"kb.tnet:2:8: TN002 [error] cannot import `{shown}`: no file can have this name" in result.stdout


def test_an_import_of_a_surrogate_escape_names_the_file_as_written(project: Path) -> None:
    """`\\ud800` is no character (TN106): the import names the file `\\ud800.tnet`, as written."""
    kb(project, 'import "\\ud800.tnet"')
    result = cli("check", "kb.tnet")
    assert result.exit_code == 1
    assert "kb.tnet:2:8: TN106 [warning] `\\ud800` in a string is half of a surrogate pair" in result.stdout
    assert "kb.tnet:2:8: TN002 [error] cannot import `\\ud800.tnet`: No such file or directory" in result.stdout
    (project / "\\ud800.tnet").write_text("type bolt\n", encoding="utf-8")
    assert "TN002" not in cli("check", "kb.tnet").stdout


def test_the_language_server_reads_what_check_reads(hostile: Path, tmp_path: Path) -> None:
    """Its diagnostics refuse the same imports at once; its symbol index leaves them out."""
    (hostile / "lib.tnet").symlink_to(secret_path(tmp_path, "secret.tnet"))
    imports = ["/dev/zero", "zero.tnet", "pipe.tnet", "big.tnet", "lib.tnet", "../outside/secret.tnet", "a\\0b"]
    root = kb(hostile, "\n".join(f'import "{name}"' for name in imports))
    start = time.monotonic()
    checked = check_buffer(root, {}, IncrementalParser())
    symbols = Parses().symbols(root, {})
    assert time.monotonic() - start < 5
    errors = [(d.code, d.span.line) for d in checked.diagnostics if d.is_error]
    assert errors == [("TN004", 2), ("TN004", 3), ("TN002", 4), ("TN002", 5), ("TN004", 6), ("TN004", 7), ("TN002", 8)]
    assert sorted(Path(m).name for m in symbols.modules) == ["kb.tnet", "kit.tnet"]
    assert checked.files == {"kb.tnet", "kit.tnet"}


# ----------------------------------------------------------------------------- templates


@pytest.mark.parametrize("name", ["../../secret", "/etc/passwd", "..\\secret", "C:secret", "prompts/../../secret"])
@pytest.mark.parametrize(
    "block", ["manager Tidy {{ template {} }}", "manager Tidy\nplanner p {{ tasks Tidy template {} }}"]
)
def test_a_template_name_leaving_the_folder_is_located(project: Path, tmp_path: Path, name: str, block: str) -> None:
    declaration = block.format(json.dumps(name))  # a backslash is written `\\` in a string
    kb(project, "", manager=declaration)
    line = 3 + declaration.count("\n") + 1
    column = declaration.splitlines()[-1].index('"') + 1
    for args in (["check", "kb.tnet"], ["compile", "-t", "prompt", "-o", "out", "kb.tnet"]):
        result = cli(*args)
        assert result.exit_code == 1, result.output
        assert f"kb.tnet:{line}:{column}: TN005 [error] template `{name}` " in result.stdout + result.stderr
    assert not Path("out").exists()
    assert MARKER not in written_text(tmp_path)


def test_the_prompt_backend_refuses_a_bad_template_name_itself(project: Path, tmp_path: Path) -> None:
    """Defence in depth: a knowledge base that skipped the check still cannot name `../…`."""
    package = data_folder("templates")
    up = os.path.relpath(secret_path(tmp_path), str(package))
    path = kb(project, "", manager=f'manager Tidy {{ template "{up}" }}')
    compilation = compile_file(path)
    assert [d.code for d in compilation.diagnostics if d.is_error] == ["TN005"]
    with pytest.raises(TemplateProblem, match="goes up out of the templates folder") as raised:
        PromptEmitter(compilation.kb).prompt("Tidy")
    assert MARKER not in str(raised.value)
    with pytest.raises(jinja2.TemplateNotFound, match=r"\.\./") as raised:
        PackageTemplates().get_source(jinja2.Environment(), up)
    assert MARKER not in str(raised.value)


@pytest.mark.parametrize("tag", ["include", "import", "extends"])
@pytest.mark.parametrize("how", ["dot-dot from the folder", "dot-dot from the package", "absolute", "symbolic link"])
def test_templates_cannot_reach_outside_their_folders(project: Path, tmp_path: Path, tag: str, how: str) -> None:
    folder = project / "templates"
    folder.mkdir()
    package = str(data_folder("templates"))
    target = {
        "dot-dot from the folder": os.path.relpath(secret_path(tmp_path), folder),
        "dot-dot from the package": os.path.relpath(secret_path(tmp_path), package),
        "absolute": secret_path(tmp_path),
        "symbolic link": "evil.j2",
    }[how]
    (folder / "evil.j2").symlink_to(secret_path(tmp_path))
    statement = f'{{% import "{target}" as x %}}' if tag == "import" else f'{{% {tag} "{target}" %}}'
    (folder / "manager.j2").write_text(statement + "\n{{ task }}\n", encoding="utf-8")  # the manager's prompt
    kb(project, "")
    result = cli("compile", "-t", "prompt", "--templates", str(folder), "-o", "out", "kb.tnet")
    assert result.exit_code == 1, result.output
    assert f"template `{target}` not found" in result.stderr
    assert MARKER not in result.stdout + result.stderr
    assert MARKER not in written_text(tmp_path)


def test_template_files_are_read_with_the_size_limit(project: Path, tmp_path: Path) -> None:
    folder = project / "templates"
    folder.mkdir()
    (folder / "manager.j2").write_text("{{ task }}" + " " * 5000, encoding="utf-8")
    kb(project, "")
    args = ["compile", "-t", "prompt", "--templates", str(folder), "-o", "out", "kb.tnet"]
    result = cli(*args, env={"TNETC_MAX_FILE_BYTES": "4000"})
    assert result.exit_code == 1
    assert "manager.j2: cannot read the template: it is larger than the limit of 4,000 bytes" in result.stderr
    (folder / "manager.j2").unlink()
    os.mkfifo(folder / "manager.j2")
    start = time.monotonic()
    result = cli(*args)
    assert time.monotonic() - start < 5
    assert result.exit_code == 1
    assert "manager.j2: cannot read the template: it is a FIFO, not a regular file" in result.stderr


# ----------------------------------------------------------------------------- excerpts


def test_no_excerpt_of_a_file_that_was_not_read_as_source(project: Path, tmp_path: Path) -> None:
    """A diagnostic may name any file; only the lines of the `.tnet` files read are quoted."""
    kb(project, "")
    diagnostics = [
        Diagnostic("TN101", "unexpected", Span(secret_path(tmp_path), 1, 1, 1, 5)),
        Diagnostic("TN101", "unexpected", Span("kb.tnet", 1, 1, 1, 7)),
    ]
    text = render.text(diagnostics, render.disk_lines({"kb.tnet"}))
    assert MARKER not in text and '1 | domain shop "a shop"' in text


@pytest.mark.parametrize("command", ["verify", pytest.param("simulate", marks=pytest.mark.extra("sim")), "import"])
def test_no_excerpt_of_a_plan_or_json_file(project: Path, tmp_path: Path, command: str) -> None:
    """A plan, run or JSON knowledge base that is not JSON is reported at its line, never quoted."""
    secret = Path(secret_path(tmp_path))
    if command == "import":
        result = cli("import", str(secret), "-o", "imported.tnet")
    else:
        kb(project, "")
        result = cli(command, "kb.tnet", str(secret), "--problem", "desk")
    assert result.exit_code in (1, 2), result.output
    assert f"{secret}:1:1" in result.stdout + result.stderr
    assert MARKER not in result.stdout + result.stderr


def test_the_documented_examples_of_the_new_codes(project: Path) -> None:
    """`tnetc rule` shows a bad and a good example; the bad one has the code, the good one not."""
    (project / "shared").mkdir()
    (project / "shared" / "common.tnet").write_text("type part\n", encoding="utf-8")
    for code in ("TN004", "TN005"):
        reference = cli("rule", code).stdout
        assert reference.startswith(f"# {code} ") and "## Example" in reference and "## Use instead" in reference
        bad, good = [block.split("```")[0] for block in reference.split("```tnet\n")[1:]]
        for text, expected in ((bad, True), (good, False)):
            (project / "doc.tnet").write_text(text, encoding="utf-8")
            found = {d.code for d in compile_file(project / "doc.tnet").diagnostics}
            assert (code in found) is expected, (code, text, found)
