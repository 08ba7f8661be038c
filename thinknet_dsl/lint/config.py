"""The linter's configuration: `[tool.tnetc]` of a `pyproject.toml`, or the top level of a `tnet.toml`.

Keys: `select` and `ignore` (codes or prefixes such as `TN6`), `per-file-ignores` (a glob to
codes) and `fail-on` (the least severity that fails: error, warning, info or none). Selection
never hides an error. The nearest `tnet.toml`, or `pyproject.toml` with a `[tool.tnetc]` table,
in the folder of the linted paths or above is used; a `tnet.toml` wins in the same folder.
A bad key is reported at its line.
"""

from __future__ import annotations

import fnmatch
import os
import re
import tomllib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from thinknet_dsl.base.fileio import read_text
from thinknet_dsl.base.limits import MAX_NESTING, MAX_NUMBER_DIGITS
from thinknet_dsl.base.suggest import did_you_mean
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.diagnostics.codes import CODES, Severity
from thinknet_dsl.syntax.load import display_path

LEVELS = ("error", "warning", "info", "none")
KEYS = ("select", "ignore", "per-file-ignores", "fail-on")
_OURS = re.compile(r"^\s*\[\s*tool\s*\.\s*tnetc\s*[\].]", re.MULTILINE)
_KEY_PART = re.compile(r'"[^"]*"|\'[^\']*\'|[A-Za-z0-9_-]+')
_HEADER = re.compile(r"^\s*\[\s*([^\[\]]+?)\s*\]")
_ASSIGNMENT = re.compile(r"""^\s*((?:"[^"]*"|'[^']*'|[A-Za-z0-9_.\s-])+?)\s*=""")
_PREFIX = re.compile(r"TN[0-9]{0,3}")
#: What `_beyond_bounds` looks at in TOML: brackets, dots, separators and digit runs; strings and
#: comments are passed over whole.
_TOML_TOKEN = re.compile(
    r'"""(?:\\.|[^\\])*?"""'
    r"|'''.*?'''"
    r'|"(?:\\.|[^"\\\n])*"'
    r"|'[^'\n]*'"
    r"|#[^\n]*"
    r"|[\[\]{}.=,\n]|[0-9][0-9_]*",
    re.DOTALL,
)


class ConfigError(ValueError):
    """A configuration that cannot be used; the message starts with `file:line:`."""


@dataclass(frozen=True)
class Config:
    """What to report and what fails; `root` is the configuration file's folder (None: defaults)."""

    select: tuple[str, ...] = ()
    ignore: tuple[str, ...] = ()
    per_file_ignores: tuple[tuple[str, tuple[str, ...]], ...] = ()
    fail_on: str = "error"
    root: Path | None = None

    def enabled(self, code: str, file: str | None) -> bool:
        """Whether findings of (non-error) `code` in `file` are reported."""
        if self.select and not code.startswith(self.select):
            return False
        ignored = list(self.ignore)
        if file is not None:
            ignored += [code for glob, codes in self.per_file_ignores if self._matches(glob, file) for code in codes]
        return not code.startswith(tuple(ignored))

    def reports(self, finding: Diagnostic) -> bool:
        return finding.is_error or self.enabled(finding.code, finding.span.file if finding.span else None)

    def fails(self, findings: Iterable[Diagnostic]) -> bool:
        """Whether any finding is at or above `fail_on`."""
        if self.fail_on == "none":
            return False
        least = Severity(self.fail_on).rank
        return any(finding.level.rank >= least for finding in findings)

    def _matches(self, glob: str, file: str) -> bool:
        absolute = Path(os.path.abspath(file))
        if "/" not in glob:
            return fnmatch.fnmatchcase(absolute.name, glob)
        try:
            relative = absolute.relative_to(self.root or Path.cwd()).as_posix()
        except ValueError:
            relative = absolute.as_posix()
        return fnmatch.fnmatchcase(relative, glob)


def find_config(paths: Sequence[Path]) -> Path | None:
    """The configuration file for `paths`: the nearest in their common folder or above."""
    folders = [os.path.abspath(p if p.is_dir() else p.parent) for p in paths] or [os.getcwd()]
    start = Path(os.path.commonpath(folders))
    for folder in [start, *start.parents]:
        if (folder / "tnet.toml").is_file():
            return folder / "tnet.toml"
        pyproject = folder / "pyproject.toml"
        if pyproject.is_file() and _OURS.search(_read(pyproject)):
            return pyproject
    return None


def _read(path: Path) -> str:
    try:
        return read_text(path)
    except (OSError, UnicodeDecodeError) as error:
        reason = getattr(error, "strerror", None) or error
        raise ConfigError(f"{display_path(path)}: cannot read the configuration: {reason}") from None


def _beyond_bounds(text: str) -> str | None:
    """`line:column: what` of the first place in the TOML `text` past tnetc's bounds, which tomllib
    does not keep: brackets nested deeper than `MAX_NESTING` (it recurses), a dotted key of more
    parts (time quadratic in them), a number of more than `MAX_NUMBER_DIGITS` digits (`int()`
    refuses 4,300). None if there is none."""
    depth = dots = 0
    for token in _TOML_TOKEN.finditer(text):
        word, problem = token[0], ""
        if word == ".":
            dots += 1
            if dots >= MAX_NESTING:
                problem = f"a dotted key has more than {MAX_NESTING} parts"
        elif word in "[{]}=,\n":
            dots = 0
            depth += 1 if word in "[{" else -1 if word in "]}" else 0
            if depth > MAX_NESTING:
                problem = f"brackets nest deeper than {MAX_NESTING} levels"
        elif word[0].isdigit() and (digits := len(word.replace("_", ""))) > MAX_NUMBER_DIGITS:
            problem = f"a number has {digits:,} digits, over the limit of {MAX_NUMBER_DIGITS}"
        if problem:
            at = token.start()
            return f"{text.count(chr(10), 0, at) + 1}:{at - text.rfind(chr(10), 0, at)}: {problem}"
    return None


def _parts(key: str) -> tuple[str, ...]:
    return tuple(part.strip("\"'") for part in _KEY_PART.findall(key))


def _key_lines(text: str) -> dict[tuple[str, ...], int]:
    """The line of every table header and key (as its full dotted path); the first wins."""
    lines: dict[tuple[str, ...], int] = {}
    table: tuple[str, ...] = ()
    for number, line in enumerate(text.splitlines(), 1):
        if header := _HEADER.match(line):
            table = _parts(header[1])
            lines.setdefault(table, number)
        elif assignment := _ASSIGNMENT.match(line):
            lines.setdefault(table + _parts(assignment[1]), number)
    return lines


def code_problem(code: str, *, ignoring: bool) -> str | None:
    """What is wrong with `code` as a code or prefix to select (or, `ignoring`, to ignore), or None."""
    if not _PREFIX.fullmatch(code) or not any(c.startswith(code) for c in CODES):
        hint = did_you_mean(code, CODES)
        return "is no code or prefix of codes" + (f"; {hint}" if hint else "")
    if ignoring and code in CODES and CODES[code].severity is Severity.ERROR:
        return "is an error, and errors cannot be ignored"
    return None


class _Reader:
    """Validates the table of one configuration file, failing at the line of a bad key."""

    def __init__(self, path: Path, text: str, table: tuple[str, ...]) -> None:
        self.path, self.table, self.lines = path, table, _key_lines(text)

    def fail(self, keys: tuple[str, ...], message: str) -> ConfigError:
        path = self.table + keys
        while path and path not in self.lines:
            path = path[:-1]
        return ConfigError(f"{display_path(self.path)}:{self.lines.get(path, 1)}: {message}")

    def codes(self, keys: tuple[str, ...], value: object, *, ignoring: bool) -> tuple[str, ...]:
        shown = ".".join(keys)
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise self.fail(keys, f'`{shown}` must be a list of codes, e.g. ["TN306", "TN6"]')
        for code in value:
            if (problem := code_problem(code, ignoring=ignoring)) is not None:
                raise self.fail(keys, f"`{code}` in `{shown}` {problem}")
        return tuple(value)

    def config(self, table: dict) -> Config:
        for key, value in table.items():
            if key not in KEYS and not isinstance(value, dict):  # tables are other commands' settings
                hint = did_you_mean(key, KEYS)
                raise self.fail(
                    (key,), f"unknown key `{key}`" + (f"; {hint}" if hint else f" (keys: {', '.join(KEYS)})")
                )
        fail_on = table.get("fail-on", "error")
        if fail_on not in LEVELS:
            raise self.fail(("fail-on",), f"`fail-on` must be one of {', '.join(LEVELS)}, not {fail_on!r}")
        per_file = table.get("per-file-ignores", {})
        if not isinstance(per_file, dict):
            raise self.fail(("per-file-ignores",), '`per-file-ignores` must be a table: "glob" = ["CODE", ...]')
        return Config(
            select=self.codes(("select",), table.get("select", []), ignoring=False),
            ignore=self.codes(("ignore",), table.get("ignore", []), ignoring=True),
            per_file_ignores=tuple(
                (glob, self.codes(("per-file-ignores", glob), codes, ignoring=True)) for glob, codes in per_file.items()
            ),
            fail_on=fail_on,
            root=self.path.parent.absolute(),
        )


def load_config(path: Path) -> Config:
    """The configuration in `path` (a `tnet.toml`, or a `pyproject.toml` with `[tool.tnetc]`)."""
    text = _read(path)
    if problem := _beyond_bounds(text):
        raise ConfigError(f"{display_path(path)}:{problem}")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        where = re.search(r"\(at line (\d+), column (\d+)\)", str(error))
        place = f"{where[1]}:{where[2]}" if where else str(max(1, len(text.splitlines())))  # at the end
        message = re.sub(r"\s*\(at (line \d+, column \d+|end of document)\)", "", str(error))
        raise ConfigError(f"{display_path(path)}:{place}: invalid TOML: {message}") from None
    table: tuple[str, ...] = ("tool", "tnetc") if path.name == "pyproject.toml" else ()
    found: object = data
    for key in table:
        found = found.get(key, {}) if isinstance(found, dict) else {}
    reader = _Reader(path, text, table)
    if not isinstance(found, dict):
        raise reader.fail((), "`tool.tnetc` must be a table")
    return reader.config(found)
