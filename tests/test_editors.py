"""The editor files: the TextMate grammar under VS Code's tokenizer, the Vim syntax, the Pygments lexer.

What each token of a file is comes from the language's own grammar: the lark parser (with every
token kept) tells keywords from names, and a name's place in the tree tells its role (task word,
predicate, parameter, type). The highlighters must agree with it on every example.
"""

from __future__ import annotations

import functools
import json
import os
import re
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import NamedTuple

import pygments.lexers
import pytest
from conftest import need
from lark import Lark, Token, Tree
from lark.lexer import PatternStr
from pygments.token import Comment, Error, Keyword, Name, Number, String

from thinknet_dsl.syntax.comments import comments
from thinknet_dsl.syntax.format import format_source
from thinknet_dsl.syntax.keywords import DECLARATIONS
from thinknet_dsl.syntax.parse import parse_text

ROOT = Path(__file__).parent.parent
LARK_GRAMMAR = ROOT / "grammar" / "tnet.lark"
VSCODE = ROOT / "editors" / "vscode"
VIM = ROOT / "editors" / "vim"
EXAMPLES = sorted((ROOT / "examples").glob("*.tnet"))

# What the examples leave out: the remaining keywords, names spelled like keywords, escapes,
# floats, booleans, open repetition ranges and a four-slash comment.
SAMPLE = """\
//// four slashes make a plain comment
import "other.tnet"

/// Types named like keywords that stand elsewhere.
type model, input : thing "names that are keywords elsewhere"
predicate ready(plan: thing)
constant spare, task_a: thing "constants, one named like a keyword"

task Plan(plan: text "a parameter called plan", goal: bool = false "a flag", rate: float = -1.5e-3) {
  subtasks Step "one \\"step\\" \\u00e9", Other
  sequence Step{2,} (Other | Step)+ Step(goal = true) Other{3}
  clarify  plan "say \\\\ what"
}

/// Wait until every other thing is ready.
action Wait(item: thing "what waits") {
  requires ready(item), forall(other: thing, more: thing) not ready(other)
}

manager Plan {
  model    "gpt-4o"
  template "prompts/manager.j2"
}

test replayed {
  replay "runs/one.json"
  check  plan equals { Step Step(goal = true, plan = "x") }
  assert steps >= 2
}
"""


@functools.cache
def _lark() -> Lark:
    return Lark(LARK_GRAMMAR.read_text(encoding="utf-8"), parser="lalr", keep_all_tokens=True)


@functools.cache
def keywords() -> frozenset[str]:
    """The quoted word literals of the lark grammar."""
    return frozenset(
        t.pattern.value
        for t in _lark().terminals
        if isinstance(t.pattern, PatternStr) and re.fullmatch(r"[A-Za-z_]\w*", t.pattern.value)
    )


class Piece(NamedTuple):
    """A token of a file as the language's grammar sees it, with the role a highlighter must show."""

    role: str
    start: int
    end: int
    text: str


_TASK_WORD_PLACES = {
    "task_decl",
    "action_decl",
    "bare_call",
    "subtask",
    "tasks_stmt",
    "can_stmt",
    "manager_decl",
    "literal_call",
    "expect_expands",
    "example_decl/ref",
}
_NAME_ROLES = {
    **dict.fromkeys(_TASK_WORD_PLACES, "task word"),
    **dict.fromkeys(["predicate_decl", "atom"], "predicate"),
    **dict.fromkeys(["param", "bound", "clarify_stmt", "keyword_arg", "input_stmt/property"], "parameter"),
    **dict.fromkeys(["type_decl/ref", "type_decl/list", "type_ref", "object_decl/ref", "constant_decl/ref"], "type"),
}
_TOKEN_ROLES = {
    "STRING": "string",
    "LONG_STRING": "string",
    "INT": "number",
    "FLOAT": "number",
    "DOC_COMMENT": "doc comment",
}


def _name_place(parents: list[str]) -> str:
    """Where a NAME stands: its rule, with `/ref` or `/list` when it stands in a name reference."""
    rule, *above = reversed(parents)
    if rule == "property":
        return f"{above[0]}/property"
    if rule != "name_ref":
        return rule
    if above[0] == "name_list":
        return f"{above[1]}/list" if above[1] in {"type_decl", "object_decl"} else above[1]
    return f"{above[0]}/ref"


def _role(token: Token, parents: list[str]) -> str:
    if token.type in _TOKEN_ROLES:
        return _TOKEN_ROLES[token.type]
    if token.type == "CALL_OPEN":
        return "task word"
    if token.value in keywords() and token.type != "NAME":
        return "boolean" if token.value in {"true", "false"} else "keyword"
    if token.type == "NAME":
        return _NAME_ROLES.get(_name_place(parents), "name")
    return "punctuation"


def _tokens(tree: Tree, parents: list[str]) -> Iterator[tuple[Token, list[str]]]:
    for child in tree.children:
        if isinstance(child, Tree):
            yield from _tokens(child, [*parents, child.data])
        elif child is not None:
            yield child, parents


@functools.cache
def pieces(text: str) -> tuple[Piece, ...]:
    """Every token of `text` and every `//` comment, with its role."""
    found = [
        Piece(_role(token, parents), token.start_pos, token.end_pos - (token.type == "CALL_OPEN"), token.value)
        for token, parents in _tokens(_lark().parse(text), ["start"])
    ]
    offsets = [0, *(m.end() for m in re.finditer("\n", text))]
    for c in comments(text):
        start = offsets[c.line - 1] + c.column - 1
        found.append(Piece("comment", start, start + len(c.text), c.text))
    return tuple(found)


def _where(text: str, offset: int) -> str:
    """`line:column` of an offset, 1-based."""
    line, column = text.count("\n", 0, offset) + 1, offset - text.rfind("\n", 0, offset)
    return f"{line}:{column}"


SOURCES = [(p.name, p.read_text(encoding="utf-8")) for p in EXAMPLES] + [("sample", SAMPLE)]
#: files that do not parse but must not throw the highlighting of what follows
BROKEN = {"broken": 'domain d "a string left open\ntask Next {\n}\n'}
SOURCE_IDS = [name for name, _ in SOURCES]


def test_the_sample_is_valid_and_with_the_examples_uses_every_keyword() -> None:
    assert parse_text(SAMPLE, "sample.tnet").diagnostics == []
    used = {p.text for _, text in SOURCES for p in pieces(text) if p.role in {"keyword", "boolean"}}
    assert used == keywords()
    assert {p.role for _, text in SOURCES for p in pieces(text)} >= set(TEXTMATE_SCOPES)
    assert {"model", "plan", "goal"} <= {p.text for p in pieces(SAMPLE) if p.role != "keyword"}


def test_the_declaration_keywords_are_the_grammars_and_the_editors() -> None:
    """`syntax.keywords.DECLARATIONS` (which the parser, formatter, lexer and completion use) is the
    keyword that starts each alternative of the grammar's `_decl`, and the Vim and TextMate files
    list the same."""
    grammar = _lark()
    first: dict[str, set[str]] = {}
    for rule in grammar.rules:
        terminal = next((s.name for s in rule.expansion if s.is_term), None)
        if terminal is not None:
            first.setdefault(rule.origin.name, set()).add(grammar.get_terminal(terminal).pattern.value)
    declarations = [rule.expansion[0].name for rule in grammar.rules if rule.origin.name == "_decl"]
    assert [first[name] for name in declarations] == [{keyword} for keyword in DECLARATIONS]
    vim = re.search(r"^syn keyword tnetDeclaration (.*)$", (VIM / "syntax" / "tnet.vim").read_text("utf-8"), re.M)
    assert vim is not None and tuple(vim[1].split()) == DECLARATIONS
    textmate = (VSCODE / "syntaxes" / "tnet.tmLanguage.json").read_text(encoding="utf-8")
    alternations = re.findall(r"\(\?:((?:\w+\|)+\w+)\)", textmate)
    listing = [words for words in alternations if "domain" in words.split("|")]
    assert listing and set(listing) == {"|".join(DECLARATIONS)}


# ---------------------------------------------------------------- TextMate grammar (VS Code)

#: role -> the scope every character of such a token must carry (a prefix of one of its scopes)
TEXTMATE_SCOPES = {
    "keyword": "keyword.",
    "boolean": "constant.language.boolean.tnet",
    "task word": "entity.name.function.task-word.tnet",
    "predicate": "entity.name.function.predicate.tnet",
    "parameter": "variable.parameter.tnet",
    "type": ("entity.name.type.tnet", "support.type.builtin.tnet"),
    "string": "string.quoted.",
    "number": "constant.numeric.",
    "comment": "comment.line.double-slash.tnet",
    "doc comment": "comment.line.documentation.tnet",
}


@pytest.fixture(scope="session")
def textmate(node_modules: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, list[list[str]]]:
    """Source name -> the scopes of each character, from vscode-textmate (newlines get `[]`)."""
    folder = tmp_path_factory.mktemp("tnet")
    paths = {}
    for name, text in [*SOURCES, *BROKEN.items()]:
        paths[name] = folder / f"{name}.tnet"
        paths[name].write_text(text, encoding="utf-8")
    run = subprocess.run(
        ["node", str(node_modules.parent / "tokenize.mjs"), str(VSCODE / "syntaxes" / "tnet.tmLanguage.json")]
        + [str(p) for p in paths.values()],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    lines_by_path = json.loads(run.stdout)
    result = {}
    for name, path in paths.items():
        scopes: list[list[str]] = []
        for line in lines_by_path[str(path)]:
            for start, end, names in line:
                scopes.extend([names] * (end - start))
            scopes.append([])
        result[name] = scopes
    return result


def _wrong(text: str, scopes: list[list[str]], piece: Piece, wanted: str | tuple[str, ...]) -> str | None:
    for offset in range(piece.start, piece.end):
        if not text[offset].isspace() and not any(s.startswith(wanted) for s in scopes[offset]):
            return f"{_where(text, offset)} {piece.text!r} ({piece.role}): {scopes[offset]}"
    return None


@pytest.mark.parametrize(("name", "text"), SOURCES, ids=SOURCE_IDS)
@pytest.mark.parametrize("role", sorted(TEXTMATE_SCOPES))
def test_textmate_scopes_each_kind_of_token(
    textmate: dict[str, list[list[str]]], name: str, text: str, role: str
) -> None:
    wanted = TEXTMATE_SCOPES[role]
    assert len(textmate[name]) == len(text) + 1
    wrong = [w for p in pieces(text) if p.role == role and (w := _wrong(text, textmate[name], p, wanted))]
    assert not wrong, "\n".join(wrong)


@pytest.mark.parametrize(("name", "text"), SOURCES, ids=SOURCE_IDS)
def test_textmate_names_spelled_like_keywords_are_not_keywords(
    textmate: dict[str, list[list[str]]], name: str, text: str
) -> None:
    names = [p for p in pieces(text) if p.role not in {"keyword", "comment", "doc comment", "string"}]
    wrong = [
        f"{_where(text, p.start)} {p.text!r} ({p.role}): {textmate[name][p.start]}"
        for p in names
        if any(s.startswith("keyword.") and not s.startswith("keyword.operator.") for s in textmate[name][p.start])
    ]
    assert not wrong, "\n".join(wrong)


@pytest.mark.parametrize(("name", "text"), SOURCES, ids=SOURCE_IDS)
def test_textmate_leaves_nothing_unscoped(textmate: dict[str, list[list[str]]], name: str, text: str) -> None:
    """Every character but blanks carries a scope beyond `source.tnet` and the `meta.*` ones."""
    wrong = [
        f"{_where(text, offset)} {text[offset]!r}: {scopes}"
        for offset, scopes in enumerate(textmate[name][: len(text)])
        if not text[offset].isspace() and not any(s != "source.tnet" and not s.startswith("meta.") for s in scopes)
    ]
    assert not wrong, "\n".join(wrong[:20])


def test_textmate_marks_escapes_inside_strings(textmate: dict[str, list[list[str]]]) -> None:
    escapes = [
        range(p.start + m.start(), p.start + m.end())
        for p in pieces(SAMPLE)
        if p.role == "string"
        for m in re.finditer(r"\\(u....|.)", p.text)
    ]
    assert len(escapes) == 4
    wrong = [
        _where(SAMPLE, o)
        for span in escapes
        for o in span
        if "constant.character.escape.tnet" not in textmate["sample"][o]
    ]
    assert not wrong


def test_textmate_ends_a_broken_string_with_its_line(textmate: dict[str, list[list[str]]]) -> None:
    text = BROKEN["broken"]
    start = text.index("task")
    assert "keyword.declaration.tnet" in textmate["broken"][start]
    assert "entity.name.function.task-word.tnet" in textmate["broken"][start + len("task ")]


# ---------------------------------------------------------------- Pygments lexer

#: role -> the token type every character of such a token must have (or a subtype of it)
PYGMENTS_TYPES = {
    "keyword": (Keyword,),
    "boolean": (Keyword.Constant,),
    "task word": (Name.Function,),
    "predicate": (Name.Attribute,),
    "parameter": (Name.Variable,),
    "type": (Name.Class, Keyword.Type),
    "string": (String,),
    "number": (Number,),
    "comment": (Comment.Single,),
    "doc comment": (String.Doc,),
}
TokenType = type(Keyword)


@functools.cache
def pygments_types(text: str) -> tuple[TokenType, ...]:
    """The token type of each character of `text`, from the lexer found by its registered name."""
    types: list[TokenType] = []
    for _, ttype, value in pygments.lexers.get_lexer_by_name("tnet").get_tokens_unprocessed(text):
        types.extend([ttype] * len(value))
    assert len(types) == len(text)
    return tuple(types)


def test_pygments_finds_the_lexer_by_name_and_file_name() -> None:
    by_name = pygments.lexers.get_lexer_by_name("tnet")
    assert type(by_name).__module__ == "thinknet_dsl.highlight"
    assert type(pygments.lexers.get_lexer_for_filename("kb/x.tnet")) is type(by_name)


@pytest.mark.parametrize(("name", "text"), SOURCES, ids=SOURCE_IDS)
def test_pygments_reads_every_example_without_errors(name: str, text: str) -> None:
    types = pygments_types(text)
    wrong = [f"{_where(text, i)} {text[i]!r}" for i, t in enumerate(types) if t in Error]
    assert not wrong, "\n".join(wrong[:20])


@pytest.mark.parametrize(("name", "text"), SOURCES, ids=SOURCE_IDS)
@pytest.mark.parametrize("role", sorted(PYGMENTS_TYPES))
def test_pygments_types_each_kind_of_token(name: str, text: str, role: str) -> None:
    wanted = PYGMENTS_TYPES[role]
    types = pygments_types(text)
    wrong = [
        f"{_where(text, o)} {p.text!r} ({p.role}): {types[o]}"
        for p in pieces(text)
        if p.role == role
        for o in range(p.start, p.end)
        if not text[o].isspace() and not any(types[o] in w for w in wanted)
    ]
    assert not wrong, "\n".join(wrong[:20])


@pytest.mark.parametrize(("name", "text"), SOURCES, ids=SOURCE_IDS)
def test_pygments_names_spelled_like_keywords_are_not_keywords(name: str, text: str) -> None:
    types = pygments_types(text)
    wrong = [
        f"{_where(text, p.start)} {p.text!r} ({p.role}): {types[p.start]}"
        for p in pieces(text)
        if p.role not in {"keyword", "boolean", "comment", "doc comment", "string"} and p.text in keywords()
        if types[p.start] in Keyword
    ]
    assert not wrong, "\n".join(wrong)


# ---------------------------------------------------------------- Vim

VIM_DUMP = """\
let s:found = {}
for s:file in argv()
  execute 'edit ' . fnameescape(s:file)
  let s:lines = []
  for s:l in range(1, line('$'))
    call add(s:lines, map(range(1, col([s:l, '$']) - 1), {_, c -> synIDattr(synID(s:l, c, 1), 'name')}))
  endfor
  let s:found[s:file] = {'filetype': &filetype, 'commentstring': &commentstring, 'groups': s:lines}
endfor
let s:found['errmsg'] = v:errmsg
call writefile([json_encode(s:found)], $TNET_VIM_OUT)
qa!
"""

#: role -> the syntax groups of editors/vim/syntax/tnet.vim that show it
VIM_GROUPS = {
    "keyword": {"tnetDeclaration", "tnetStatement", "tnetExpectation", "tnetOperatorWord"},
    "boolean": {"tnetBoolean"},
    "task word": {"tnetTaskWord", "tnetCall"},
    "parameter": {"tnetParam"},
    "type": {"tnetType", "tnetBuiltinType"},
    "string": {"tnetString", "tnetLongString", "tnetEscape"},
    "number": {"tnetNumber", "tnetFloat"},
    "comment": {"tnetComment"},
    "doc comment": {"tnetDocComment"},
}


def _vim(tmp: Path, *args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    """Run Vim headless with editors/vim on its runtime path and no user configuration."""
    command = ["vim", "-Nu", "NONE", "-i", "NONE", "-es", "-c", f"set rtp^={VIM}", "-c", "filetype plugin on"]
    return subprocess.run(
        [*command, "-c", "syntax on", *args],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=tmp,
        env={**os.environ, **(env or {})},
        check=False,
    )


@pytest.fixture(scope="session")
def vim(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """Source name -> the filetype, commentstring and syntax group of each character, from Vim itself."""
    need("vim")
    folder = tmp_path_factory.mktemp("vim")
    (folder / "dump.vim").write_text(VIM_DUMP, encoding="utf-8")
    for name, text in SOURCES:
        (folder / f"{name}.tnet").write_text(text, encoding="utf-8")
    run = _vim(folder, "-c", "source dump.vim", *(f"{n}.tnet" for n in SOURCE_IDS), env={"TNET_VIM_OUT": "out.json"})
    assert run.returncode == 0, run.stdout + run.stderr
    found = json.loads((folder / "out.json").read_text(encoding="utf-8"))
    assert found.pop("errmsg") == ""
    for name, text in SOURCES:
        lines, per_line = text.split("\n"), found[f"{name}.tnet"]["groups"]
        assert text.isascii() and len(per_line) == len(lines) - 1  # columns are bytes; no line after the last
        groups = [group for names in [*per_line, []] for group in [*names, ""]]
        found[name] = {**found.pop(f"{name}.tnet"), "groups": groups}
    return found


def _vim_keywords() -> set[str]:
    """The words the Vim syntax highlights as keywords: its `syn keyword` lists and `\\<word\\>` matches."""
    words = set()
    for line in (VIM / "syntax" / "tnet.vim").read_text(encoding="utf-8").splitlines():
        if m := re.match(r"syn keyword (tnet\w+) (.*)", line):
            if m[1] in VIM_GROUPS["keyword"] | VIM_GROUPS["boolean"]:
                words.update(w for w in m[2].split() if w != "contained")
        elif (m := re.match(r"syn match (tnet\w+) contained /\\<(\w+)\\>/$", line)) and m[1] in VIM_GROUPS["keyword"]:
            words.add(m[2])
    return words


def test_vim_highlights_the_keywords_of_the_grammar() -> None:
    assert _vim_keywords() == keywords()


def test_vim_detects_the_filetype_and_sets_the_comment_string(vim: dict) -> None:
    assert {vim[name]["filetype"] for name in SOURCE_IDS} == {"tnet"}
    assert vim["sample"]["commentstring"] == "// %s"


@pytest.mark.parametrize(("name", "text"), SOURCES, ids=SOURCE_IDS)
@pytest.mark.parametrize("role", sorted(VIM_GROUPS))
def test_vim_groups_each_kind_of_token(vim: dict, name: str, text: str, role: str) -> None:
    groups = vim[name]["groups"]
    assert len(groups) == len(text) + 1
    wrong = [
        f"{_where(text, o)} {p.text!r} ({p.role}): {groups[o]!r}"
        for p in pieces(text)
        if p.role == role
        for o in range(p.start, p.end)
        if not text[o].isspace() and groups[o] not in VIM_GROUPS[role]
    ]
    assert not wrong, "\n".join(wrong[:20])


@pytest.mark.parametrize(("name", "text"), SOURCES, ids=SOURCE_IDS)
def test_vim_names_spelled_like_keywords_are_not_keywords(vim: dict, name: str, text: str) -> None:
    groups = vim[name]["groups"]
    wrong = [
        f"{_where(text, p.start)} {p.text!r}: {groups[p.start]}"
        for p in pieces(text)
        if p.role not in {"keyword", "boolean", "comment", "doc comment", "string"}
        if groups[p.start] in VIM_GROUPS["keyword"]
    ]
    assert not wrong, "\n".join(wrong)


def test_vim_make_puts_tnetc_findings_in_the_quickfix_list(tmp_path: Path) -> None:
    need("vim", "tnetc")
    (tmp_path / "kb.tnet").write_text("task Top {\n  subtasks Missing\n}\n", encoding="utf-8")
    script = "silent make | call writefile([json_encode(getqflist())], 'qf.json') | qa!"
    run = _vim(tmp_path, "-c", "edit kb.tnet", "-c", script)
    assert run.returncode == 0, run.stdout + run.stderr
    entries = [e for e in json.loads((tmp_path / "qf.json").read_text()) if e["valid"]]
    assert {(e["lnum"], e["col"], e["text"].split()[0]) for e in entries} >= {(2, 12, "TN201")}


def test_vim_gq_formats_with_tnetc_and_keeps_a_broken_file(tmp_path: Path) -> None:
    need("vim", "tnetc")
    messy = "task   Top {\n subtasks Step\n    sequence Step+ }\naction Step {}\n"
    broken = "task Top {\n  subtasks Step\n"
    (tmp_path / "messy.tnet").write_text(messy, encoding="utf-8")
    (tmp_path / "broken.tnet").write_text(broken, encoding="utf-8")
    for name in ["messy", "broken"]:
        run = _vim(tmp_path, "-c", f"edit {name}.tnet", "-c", "normal! gggqG", "-c", "wq")
        assert run.returncode == 0, run.stdout + run.stderr
    assert (tmp_path / "messy.tnet").read_text(encoding="utf-8") == format_source(messy, "messy.tnet") != messy
    assert (tmp_path / "broken.tnet").read_text(encoding="utf-8") == broken


# ---------------------------------------------------------------- the VS Code extension


def _json(path: Path) -> dict:
    return json.loads(path.read_text(encoding="utf-8"))


def test_vscode_package_contributes_the_language_grammar_and_settings() -> None:
    manifest = _json(VSCODE / "package.json")
    (language,) = manifest["contributes"]["languages"]
    (grammar,) = manifest["contributes"]["grammars"]
    assert language["extensions"] == [".tnet"]
    assert grammar["language"] == language["id"]
    assert _json(VSCODE / grammar["path"])["scopeName"] == grammar["scopeName"] == "source.tnet"
    assert (VSCODE / manifest["main"]).is_file()
    assert "vscode-languageclient" in manifest["dependencies"]
    assert manifest["contributes"]["configuration"]["properties"]["tnetc.path"]["default"] == "tnetc"
    configuration = _json(VSCODE / language["configuration"])
    assert configuration["comments"] == {"lineComment": "//"}
    assert {"open": '"""', "close": '"""', "notIn": ["comment"]} in configuration["autoClosingPairs"]


def test_vscode_extension_starts_tnetc_lsp_and_restarts_it_when_the_path_changes(node_modules: Path) -> None:
    run = subprocess.run(
        ["node", str(node_modules.parent / "activate.cjs"), str(VSCODE), ".venv/bin/tnetc", "/opt/tnetc"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    log = json.loads(run.stdout)
    events = ["new", "start", "unrelated change done", "stop", "new", "start", "stop", "subscriptions"]
    assert [e["event"] for e in log] == events
    first, second = log[0], log[4]
    language = _json(VSCODE / "package.json")["contributes"]["languages"][0]["id"]
    assert first["clientOptions"]["documentSelector"] == [{"scheme": "file", "language": language}]
    assert first["serverOptions"] == {
        "command": "/workspace/.venv/bin/tnetc",
        "args": ["lsp"],
        "transport": 0,
        "options": {"cwd": "/workspace"},
    }
    assert second["serverOptions"]["command"] == "/opt/tnetc"
