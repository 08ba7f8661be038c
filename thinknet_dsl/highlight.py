"""A Pygments lexer for `.tnet` files, registered as the entry point `tnet` (Sphinx, MkDocs, pygmentize).

Keywords are reserved only where the grammar expects them, so the lexer keeps one state per kind
of block (a task body, an action body, a problem's objects, ...) and reads names by their place:
task words are `Name.Function`, predicates `Name.Attribute`, parameters `Name.Variable`, types
`Name.Class`, constants `Name.Constant`, robots and planners `Name.Entity`, problems, examples and
tests `Name.Label`.
"""

from __future__ import annotations

from typing import ClassVar

from pygments.lexer import RegexLexer, bygroups, default, include, words
from pygments.token import (
    Comment,
    Keyword,
    Name,
    Number,
    Operator,
    Punctuation,
    String,
    Whitespace,
)

from thinknet_dsl.syntax.keywords import DECLARATIONS

__all__ = ["TnetLexer"]

_ID = r"[A-Za-z_][A-Za-z0-9_]*"
_EXPECTATIONS = ("replay", "assert", "check", "solvable", "goal", "reached", "plan", "contains", "steps")
_NOT_A_DECLARATION = rf"(?!(?:{'|'.join(DECLARATIONS)})\b)"
_CALL = rf"({_ID})(\s*)(\()"
_NUMBER = (Whitespace, Number.Integer, Whitespace)


def _block(body: str) -> list:
    """What stands between a declaration's name and its `{ ... }`: parameters, comments."""
    return [include("blank"), (r"\(", Punctuation, "parameters"), (r"\{", Punctuation, ("#pop", body)), default("#pop")]


class TnetLexer(RegexLexer):
    """The `.tnet` task-knowledge language of thinknet-dsl."""

    name = "ThinkNet"
    aliases: ClassVar[list[str]] = ["tnet"]
    filenames: ClassVar[list[str]] = ["*.tnet"]
    mimetypes: ClassVar[list[str]] = ["text/x-tnet"]

    tokens: ClassVar[dict[str, list]] = {
        "blank": [
            (r"\s+", Whitespace),
            (r"///(?!/).*?$", String.Doc),
            (r"//.*?$", Comment.Single),
        ],
        "line-blank": [
            (r"[ \t\f\r]+", Whitespace),
            (r"///(?!/).*?$", String.Doc),
            (r"//.*?$", Comment.Single),
        ],
        "strings": [
            (r'"""', String.Delimiter, "long-string"),
            (r'"', String.Double, "string"),
        ],
        "escapes": [
            (r'\\(?:["\\/nrt0]|u[0-9A-Fa-f]{4})', String.Escape),
            (r"\\.", String.Double),
        ],
        "long-string": [
            (r'"""', String.Delimiter, "#pop"),
            include("escapes"),
            (r'[^"\\]+|"', String.Double),
        ],
        "string": [
            (r'"', String.Double, "#pop"),
            include("escapes"),
            (r'[^"\\\n]+', String.Double),
            (r"\n", Whitespace, "#pop"),
        ],
        "literals": [
            include("strings"),
            (r"-?(?:[0-9]+\.[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?|-?[0-9]+[eE][-+]?[0-9]+", Number.Float),
            (r"-?[0-9]+", Number.Integer),
            (words(("true", "false"), suffix=r"\b"), Keyword.Constant),
        ],
        "punctuation": [
            (r"[,;:.\[\]]", Punctuation),
            (r"=", Operator),
        ],
        "root": [
            include("blank"),
            include("strings"),
            (rf"(domain)(\s+)({_ID})", bygroups(Keyword.Declaration, Whitespace, Name.Namespace)),
            (r"import\b", Keyword.Namespace),
            (r"type\b", Keyword.Declaration, "type-names"),
            (rf"(predicate)(\s+)({_ID})", bygroups(Keyword.Declaration, Whitespace, Name.Attribute)),
            (r"constant\b", Keyword.Declaration, "constant-names"),
            (rf"(task)(\s+)({_ID})", bygroups(Keyword.Declaration, Whitespace, Name.Function), "task-head"),
            (rf"(action)(\s+)({_ID})", bygroups(Keyword.Declaration, Whitespace, Name.Function), "action-head"),
            (r"manager\b", Keyword.Declaration, "manager-head"),
            (rf"(planner|robot)(\s+)({_ID})", bygroups(Keyword.Declaration, Whitespace, Name.Entity), "entity-head"),
            (rf"(problem)(\s+)({_ID})", bygroups(Keyword.Declaration, Whitespace, Name.Label), "problem-head"),
            (r"example\b", Keyword.Declaration, "example-head"),
            (rf"(test)(\s+)({_ID})", bygroups(Keyword.Declaration, Whitespace, Name.Label), "test-head"),
            (r"\(", Punctuation, "parameters"),
            include("punctuation"),
        ],
        "type-names": [
            include("line-blank"),
            include("strings"),
            (_ID, Name.Class),
            (r"[,:]", Punctuation),
            default("#pop"),
        ],
        "constant-names": [
            include("line-blank"),
            include("strings"),
            (rf"(:)(\s*)({_ID})", bygroups(Punctuation, Whitespace, Name.Class)),
            (_ID, Name.Constant),
            (r",", Punctuation),
            default("#pop"),
        ],
        "parameters": [
            include("blank"),
            include("literals"),
            (rf"({_ID})(\s*)(:)", bygroups(Name.Variable, Whitespace, Punctuation)),
            (words(("text", "int", "float", "bool", "list"), suffix=r"\b"), Keyword.Type),
            (_ID, Name.Class),
            (r"\)", Punctuation, "#pop"),
            include("punctuation"),
        ],
        "task-head": _block("task-body"),
        "action-head": _block("action-body"),
        "entity-head": _block("entity-body"),
        "problem-head": _block("problem-body"),
        "test-head": _block("test-body"),
        "manager-head": [
            include("blank"),
            (r",", Punctuation),
            (r"\{", Punctuation, ("#pop", "entity-body")),
            (_NOT_A_DECLARATION + _ID, Name.Function),
            default("#pop"),
        ],
        "example-head": [
            include("blank"),
            (rf"(for)(\s+)({_ID})", bygroups(Keyword, Whitespace, Name.Function)),
            (_NOT_A_DECLARATION + _ID, Name.Label),
            (r"\{", Punctuation, ("#pop", "example-body")),
            default("#pop"),
        ],
        "end": [(r"\}", Punctuation, "#pop")],
        "task-body": [
            include("blank"),
            include("strings"),
            (rf"(clarify)(\s+)({_ID})", bygroups(Keyword, Whitespace, Name.Variable)),
            (words(("subtasks", "sequence", "until", "rule", "clarify"), suffix=r"\b"), Keyword),
            (
                r"(\{)(\s*)([0-9]+)(\s*)(?:(,)(\s*)([0-9]*)(\s*))?(\})",
                bygroups(
                    Operator,
                    Whitespace,
                    Number.Integer,
                    Whitespace,
                    Operator,
                    Whitespace,
                    Number.Integer,
                    Whitespace,
                    Operator,
                ),
            ),
            (r"[|?*+]", Operator),
            include("end"),
            (rf"({_ID})(\()", bygroups(Name.Function, Punctuation), "arguments"),
            (_ID, Name.Function),
            (r"[()]", Punctuation),
            include("punctuation"),
        ],
        "calls": [
            (_CALL, bygroups(Name.Function, Whitespace, Punctuation), "arguments"),
            (_ID, Name.Function),
        ],
        "arguments": [
            include("blank"),
            (rf"({_ID})(\s*)(=)(?!=)", bygroups(Name.Variable, Whitespace, Operator)),
            include("literals"),
            include("objects"),
        ],
        "objects": [
            (r"-?[0-9]+", Number.Integer),
            (r"_\b", Name.Builtin.Pseudo),
            (_ID, Name),
            (r"\)", Punctuation, "#pop"),
            include("punctuation"),
        ],
        "action-body": [
            include("blank"),
            include("strings"),
            (words(("requires", "effect"), suffix=r"\b"), Keyword),
            (r"skill\b", Keyword, "skill"),
            include("end"),
            include("atoms"),
        ],
        "skill": [
            include("blank"),
            (rf"{_ID}(?=\s*\.)", Name.Entity),
            (r"\.", Punctuation),
            (_ID, Name.Builtin),
            (r"\(", Punctuation, ("#pop", "arguments")),
            default("#pop"),
        ],
        "atoms": [
            (r"not\b", Keyword),
            # `forall(x: t, ...)`: the variables it binds, like parameters
            (r"(forall)(\s*)(\()", bygroups(Keyword, Whitespace, Punctuation), "parameters"),
            (_CALL, bygroups(Name.Attribute, Whitespace, Punctuation), "atom-arguments"),
            # `a = b`, `a != b`: two parameters or constants, not predicates
            (rf"({_ID})(\s*)(!?=)(\s*)({_ID})", bygroups(Name, Whitespace, Operator, Whitespace, Name)),
            (_ID, Name.Attribute),
            include("punctuation"),
        ],
        "atom-arguments": [include("blank"), include("objects")],
        "entity-body": [
            include("blank"),
            include("strings"),
            (rf"(limit)(\s+)({_ID})", bygroups(Keyword, Whitespace, Name.Property)),
            (words(("tasks", "can", "model", "template"), suffix=r"\b"), Keyword),
            include("literals"),
            include("end"),
            (_ID, Name.Function),
            include("punctuation"),
        ],
        "problem-body": [
            include("blank"),
            include("strings"),
            (r"describe\b", Keyword),
            (r"(objects)(\s*)(\{)", bygroups(Keyword, Whitespace, Punctuation), "object-declarations"),
            (r"(init|goal)(\s*)(\{)", bygroups(Keyword, Whitespace, Punctuation), "state"),
            (r"task\b", Keyword),
            include("end"),
            include("calls"),
            include("punctuation"),
        ],
        "state": [include("blank"), include("end"), include("atoms")],
        "object-declarations": [
            include("blank"),
            include("strings"),
            (r"aka\b", Keyword),
            (rf"(:)(\s*)({_ID})", bygroups(Punctuation, Whitespace, Name.Class)),
            (r"\{", Punctuation, "properties"),
            (r"[0-9]+", Number.Integer),
            include("end"),
            (_ID, Name),
            include("punctuation"),
        ],
        "properties": [
            include("blank"),
            (rf"({_ID})(\s*)(=)", bygroups(Name.Property, Whitespace, Operator)),
            include("literals"),
            include("end"),
            include("punctuation"),
        ],
        "example-body": [
            include("blank"),
            include("strings"),
            (r"(input)(\s*)(\{)", bygroups(Keyword, Whitespace, Punctuation), "input"),
            (r"(output)(\s*)(\{)", bygroups(Keyword, Whitespace, Punctuation), "output"),
            include("end"),
            include("punctuation"),
        ],
        "input": [
            include("blank"),
            (rf"({_ID})(\s*)(=)", bygroups(Name.Variable, Whitespace, Operator)),
            include("literals"),
            include("end"),
            include("punctuation"),
        ],
        "output": [include("blank"), include("end"), include("calls")],
        "test-body": [
            include("blank"),
            include("strings"),
            (rf"(problem)(\s+)({_ID})", bygroups(Keyword, Whitespace, Name.Label)),
            (rf"(expands)(\s+)({_ID})", bygroups(Keyword, Whitespace, Name.Function)),
            (
                words(
                    ("replay", "assert", "check", "solvable", "goal", "reached", "plan", "contains", "steps"),
                    suffix=r"\b",
                ),
                Keyword,
            ),
            (r"(equals)(\s*)(\{)", bygroups(Keyword, Whitespace, Punctuation), "output"),
            (r"<=|>=|==|<|>", Operator),
            (r"[0-9]+", Number.Integer),
            include("end"),
            include("calls"),
            include("punctuation"),
        ],
    }
