"""Load a root `.tnet` file and its imports, and merge them into one `KnowledgeBase`.

Imports are resolved relative to the importing file; missing files and import cycles are
reported at the `import` line, and so is an import of a file outside the project root or not a
`.tnet` file, which is never read (`thinknet_dsl.base.project`). Files are read with
`fileio.read_bytes`: regular files only, up to the size limit. Duplicate names are reported at the
second declaration (the first one wins). Name and type checks over the merged base live in `check/`.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

from thinknet_dsl.base.fileio import FileRefused, read_bytes
from thinknet_dsl.base.lines import split_lines
from thinknet_dsl.base.project import printable, project_root, refusal
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.model import ir
from thinknet_dsl.syntax.parse import ParseResult, parse_text

#: Reads a file's bytes; tests and the language server pass their own (unsaved buffers).
Reader = Callable[[Path], bytes]
Parser = Callable[[str, str], ParseResult]


@dataclass
class Resolution:
    kb: ir.KnowledgeBase
    diagnostics: list[Diagnostic] = field(default_factory=list)
    #: Names whose declarations failed to parse: checks report no uses of them as undefined.
    broken_names: set[str] = field(default_factory=set)
    #: Every file read, with the SHA-256 of its bytes (the cache's key).
    hashes: dict[str, str] = field(default_factory=dict)
    #: Whether every import was read: if not, the result also hangs on files `hashes` cannot
    #: follow (made, or let in, later), so it is not cached.
    complete: bool = True


def display_path(path: Path) -> str:
    """A path as diagnostics show it: relative to the working directory where possible."""
    try:
        return str(_absolute(path).relative_to(_absolute(Path.cwd())))
    except ValueError:
        return str(path)


def _absolute(path: Path) -> Path:
    """An absolute, normalised path; links are not followed, so `/dev/fd/N` stays readable."""
    return Path(os.path.abspath(path))


def _whole_file(path: str) -> ir.Span:
    return ir.Span(file=path, line=1, column=1, end_line=1, end_column=1)


def decode(data: bytes, path: str) -> tuple[str | None, Diagnostic | None]:
    """Source text from bytes, or a diagnostic saying why the bytes are not a `.tnet` file."""
    if b"\0" in data:
        return None, Diagnostic("TN001", "this is a binary file, not `.tnet` text", _whole_file(path))
    try:
        return data.decode("utf-8-sig"), None
    except UnicodeDecodeError as error:
        before = split_lines(error.object[: error.start].decode("utf-8"))  # valid up to the error (BOM-less)
        line, column = len(before), len(before[-1]) + 1
        span = ir.Span(file=path, line=line, column=column, end_line=line, end_column=column + 1)
        return None, Diagnostic(
            "TN001", "this file is not valid UTF-8 text", span, help="save the file with UTF-8 encoding"
        )


OUTSIDE_HELP = (
    "tnetc reads only `.tnet` files inside the project root (the nearest folder up from the root file"
    " with tnet.toml, pyproject.toml or .git); `--root DIR` sets another"
)


def _not_read(
    via: ir.Import | None, shown: str, reason: str, code: str = "TN002", help: str | None = None
) -> Diagnostic:
    """Why a file was not read: at the `import` that names it (`code`), or TN001 for the root file."""
    if via is None:
        return Diagnostic("TN001", f"cannot read `{printable(shown)}`: {reason}", None, help=help)
    return Diagnostic(code, f"cannot import `{printable(via.path)}`: {reason}", via.span, help=help)


def load(
    root: str | os.PathLike[str], reader: Reader = read_bytes, parse: Parser = parse_text, project: Path | None = None
) -> Resolution:
    """Parse `root` and every file it imports (reading with `reader`, parsing with `parse`, e.g.
    the language server's incremental parser), then merge them. Only files of the project rooted
    at `project` (default: `project_root(root)`) are read."""
    root = Path(root)
    project = Path(os.path.abspath(project)) if project else project_root(root)
    modules: list[ir.Module] = []
    diagnostics: list[Diagnostic] = []
    broken: set[str] = set()
    hashes: dict[str, str] = {}
    done: set[Path] = set()
    skipped: list[Diagnostic] = []  # the imports not read

    def unread(diagnostic: Diagnostic) -> None:
        skipped.append(diagnostic)
        diagnostics.append(diagnostic)

    def visit(path: Path, via: ir.Import | None, stack: tuple[Path, ...]) -> None:
        shown = display_path(path)
        if path in stack:
            chain = " -> ".join(display_path(p) for p in (*stack[stack.index(path) :], path))
            diagnostics.append(
                Diagnostic(
                    "TN003",
                    f"import cycle: {chain}",
                    via.span if via else None,
                    help="move the shared declarations into a file both can import",
                )
            )
            return
        if path in done:
            return
        try:
            outside = refusal(path, project)
        except ValueError:  # a NUL or a lone surrogate
            unread(_not_read(via, shown, "no file can have this name"))
            return
        if outside is not None:
            unread(_not_read(via, shown, outside, "TN004", help=OUTSIDE_HELP))
            return
        try:
            data = reader(path)
        except OSError as error:
            missing = via is not None and not isinstance(error, FileRefused)
            relative = f"the path is relative to `{display_path(stack[-1].parent)}`" if missing else None
            unread(_not_read(via, shown, error.strerror or type(error).__name__, help=relative))
            return
        done.add(path)
        hashes[shown] = hashlib.sha256(data).hexdigest()
        text, problem = decode(data, shown)
        if problem:
            diagnostics.append(problem)
            return
        result = parse(text, shown)
        diagnostics.extend(result.diagnostics)
        broken.update(result.broken_names)
        for declaration in result.module.declarations:
            if isinstance(declaration, ir.Import):
                visit(_absolute(path.parent / declaration.path), declaration, (*stack, path))
        modules.append(result.module)

    visit(_absolute(root), None, ())
    root_module = next((m for m in modules if m.path == display_path(root)), None)
    kb, merge_diagnostics = merge(modules, root_module, root.stem)
    return Resolution(kb, diagnostics + merge_diagnostics, broken, hashes, complete=not skipped)


def identifier(stem: str) -> str:
    """A file stem made into a valid `.tnet` name (for default domain names)."""
    name = "".join(c if c.isascii() and (c.isalnum() or c == "_") else "_" for c in stem) or "domain"
    return name if not name[0].isdigit() else f"_{name}"


class _Namespace:
    """Declarations of one kind by name; reports the second of two equal names."""

    def __init__(self, what: str, diagnostics: list[Diagnostic]) -> None:
        self.what = what
        self.items: dict[str, ir.Node] = {}
        self.diagnostics = diagnostics

    def add(self, name: str, node: ir.Node, others: Iterable[_Namespace] = ()) -> None:
        first = self.items.get(name) or next((ns.items[name] for ns in others if name in ns.items), None)
        if first is not None:
            where = f" (first declared at {first.span})" if first.span else ""
            self.diagnostics.append(
                Diagnostic(
                    "TN205",
                    f"{self.what} `{name}` is declared twice{where}",
                    node.span,
                    help="rename one of them or delete the duplicate",
                )
            )
            return
        if self.what == "type" and name in ir.BUILTIN_TYPES:
            self.diagnostics.append(
                Diagnostic(
                    "TN211",
                    f"`{name}` is a built-in type and cannot be declared",
                    node.span,
                    help="choose another name for this type",
                )
            )
            return
        self.items[name] = node


def merge(modules: list[ir.Module], root: ir.Module | None, stem: str) -> tuple[ir.KnowledgeBase, list[Diagnostic]]:
    """Merge parsed modules (imports first, root last) into one knowledge base; every problem's objects
    begin with the domain's constants."""
    diagnostics: list[Diagnostic] = []
    spaces = {
        kind: _Namespace(what, diagnostics)
        for kind, what in [
            ("types", "type"),
            ("predicates", "predicate"),
            ("constants", "constant"),
            ("actions", "task word"),
            ("tasks", "task word"),
            ("planners", "planner"),
            ("robots", "robot"),
            ("problems", "problem"),
            ("examples", "example"),
            ("tests", "test"),
        ]
    }
    words = (spaces["actions"], spaces["tasks"])
    kinds: dict[type, str] = {
        ir.TypeDecl: "types",
        ir.PredicateDecl: "predicates",
        ir.Constant: "constants",
        ir.Action: "actions",
        ir.Task: "tasks",
        ir.Planner: "planners",
        ir.Robot: "robots",
        ir.Problem: "problems",
        ir.Example: "examples",
        ir.Test: "tests",
    }
    managers: list[ir.Manager] = []
    domain: ir.Domain | None = None
    for module in modules:
        for declaration in module.declarations:
            if isinstance(declaration, ir.Domain):
                if module is root:
                    domain = domain or declaration
            elif isinstance(declaration, ir.Manager):
                managers.append(declaration)
            elif isinstance(declaration, ir.Import):
                continue
            else:
                kind = kinds[type(declaration)]
                others = [ns for ns in words if ns is not spaces[kind]] if kind in ("actions", "tasks") else []
                spaces[kind].add(declaration.name, declaration, others)
    constants = tuple(c.as_object() for c in spaces["constants"].items.values())
    problems = {
        name: problem.model_copy(update={"objects": (*constants, *problem.objects)}) if constants else problem
        for name, problem in spaces["problems"].items.items()
    }
    kb = ir.KnowledgeBase(
        domain=domain or ir.Domain(name=identifier(stem)),
        files=tuple(m.path for m in modules),
        types=spaces["types"].items,
        predicates=spaces["predicates"].items,
        constants=spaces["constants"].items,
        actions=spaces["actions"].items,
        tasks=spaces["tasks"].items,
        managers=tuple(managers),
        planners=spaces["planners"].items,
        robots=spaces["robots"].items,
        problems=problems,
        examples=tuple(spaces["examples"].items.values()),
        tests=spaces["tests"].items,
    )
    return kb, diagnostics
