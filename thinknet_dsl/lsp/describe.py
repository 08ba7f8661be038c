"""What hover and completion show about a declaration: a signature and its documentation, in Markdown."""

from __future__ import annotations

import json
from collections.abc import Iterable

from thinknet_dsl.lsp.index import Symbol, SymbolIndex
from thinknet_dsl.model import ir
from thinknet_dsl.syntax.format import format_pattern


def _param(param: ir.Param) -> str:
    default = f" = {_literal(param.default)}" if param.default is not None else ""
    return f"{param.name}: {param.type}{default}"


def _literal(value: object) -> str:
    return json.dumps(value, ensure_ascii=False)


def signature(node: ir.Node) -> str:
    """One line of `.tnet` that declares `node`: `task Pick(p: part)`, `type bowl : dish`, ..."""
    if isinstance(node, (ir.Action, ir.Task, ir.PredicateDecl)):
        keyword = {ir.Action: "action", ir.Task: "task", ir.PredicateDecl: "predicate"}[type(node)]
        params = f"({', '.join(_param(p) for p in node.params)})" if node.params else ""
        return f"{keyword} {node.name}{params}"
    if isinstance(node, ir.Param):
        return _param(node)
    if isinstance(node, ir.Constant):
        return f"constant {node.name}: {node.type.name}"
    if isinstance(node, ir.TypeDecl):
        return f"type {node.name}" + (f" : {node.parent.name}" if node.parent else "")
    if isinstance(node, ir.ObjectDecl):
        count = f"[{node.count}]" if node.count is not None else ""
        return f"{node.name}: {node.type.name}{count}"
    return f"{type(node).__name__.lower()} {getattr(node, 'name', '')}".rstrip()


def _block(lines: list[str]) -> str:
    return "```tnet\n" + "\n".join(lines) + "\n```"


def _first_line(text: str) -> str:
    return text.strip().split("\n", 1)[0]


def _subtasks(task: ir.Task, symbols: SymbolIndex) -> list[str]:
    lines = []
    for subtask in task.subtasks:
        callee = symbols.node(Symbol("word", subtask.name))
        text = subtask.description or _first_line(getattr(callee, "doc", "") or "")
        lines.append(f"- `{subtask.name}`" + (f": {text}" if text else ""))
    return lines


def _atoms(atoms: Iterable[ir.Condition]) -> str:
    return ", ".join(str(a) for a in atoms)


def describe(symbol: Symbol, node: ir.Node, symbols: SymbolIndex) -> str:
    """Markdown for a declaration: its signature in a code block, then what it says about itself."""
    head = [signature(node)]
    parts: list[str] = []
    if isinstance(node, ir.Action):
        requires = (*node.requires, *node.equalities, *node.foralls)
        head += [f"  requires {_atoms(requires)}"] if requires else []
        head += [f"  effect   {_atoms(node.effect)}"] if node.effect else []
    if isinstance(node, ir.Task):
        head += [f"  sequence {format_pattern(p)}" for p in node.sequences]
    if isinstance(node, ir.Param) and symbol.scope.startswith("forall "):
        head[0] = f"(`forall` variable in {symbol.scope.split(' ')[1]}) {head[0]}"
    elif isinstance(node, ir.Param):
        owner = symbol.scope.split(" ", 1)[-1]
        head[0] = f"(parameter of {owner}) {head[0]}"
        parts.append(node.description)
    elif isinstance(node, ir.ObjectDecl):
        head[0] = f"(object of {symbol.scope}) {head[0]}"
        parts.append(node.description)
        if node.aliases:
            parts.append("Also called " + ", ".join(f'"{a}"' for a in node.aliases) + ".")
    else:
        parts.append(getattr(node, "doc", "") or getattr(node, "description", ""))
    if isinstance(node, (ir.Action, ir.Task, ir.PredicateDecl)):
        described = [f"- `{p.name}`: {p.description}" for p in node.params if p.description]
        parts.append("**Parameters**\n" + "\n".join(described) if described else "")
    if isinstance(node, ir.Task) and node.subtasks:
        parts.append("**Subtasks**\n" + "\n".join(_subtasks(node, symbols)))
    if isinstance(node, (ir.Planner, ir.Manager)) and node.tasks:
        parts.append("**Tasks** " + ", ".join(f"`{r.name}`" for r in node.tasks))
    if isinstance(node, ir.Robot) and node.can:
        parts.append("**Can** " + ", ".join(f"`{r.name}`" for r in node.can))
    return "\n\n".join([_block(head), *(p for p in parts if p)])
