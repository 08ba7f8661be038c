"""The task-word graph as Mermaid or Graphviz DOT.

Edges: *may generate* (a task's patterns use the word: solid), *may follow* (the word may come
right after another in one of a task's sequences: dotted) and recursion (a may-generate edge
inside a cycle: thick, labelled). Manager tasks, tasks and actions have distinct shapes.
"""

from __future__ import annotations

from dataclasses import dataclass

from thinknet_dsl.check.context import Context
from thinknet_dsl.model import ir


@dataclass(frozen=True)
class Edge:
    source: str
    target: str
    kind: str  # "generates", "recurses" or "follows"


def edges(kb: ir.KnowledgeBase) -> list[Edge]:
    """Every edge of the graph, in a deterministic order."""
    context = Context(kb)
    found: list[Edge] = []
    for name in kb.tasks:
        cycle = set(context.cycles.get(name, ()))
        for child in dict.fromkeys(w.call.name for w in context.pattern_words[name]):
            found.append(Edge(name, child, "recurses" if child in cycle else "generates"))
        automaton = context.automaton(name)
        if automaton is not None:
            found += [Edge(a, b, "follows") for a, b in sorted(automaton.follows)]
    return list(dict.fromkeys(found))


def _nodes(kb: ir.KnowledgeBase) -> list[tuple[str, str]]:
    managers = set(kb.manager_tasks)
    kinds = [(name, "manager" if name in managers else "task") for name in kb.tasks]
    return kinds + [(name, "action") for name in kb.actions]


def mermaid(kb: ir.KnowledgeBase) -> str:
    shapes = {"manager": '(["{}"])', "task": '("{}")', "action": '["{}"]'}
    arrows = {"generates": "-->", "recurses": "==>|recurses|", "follows": "-.->|then|"}
    lines = [
        "flowchart TD",
        f"  %% {kb.domain.name}: solid = may generate, dotted = may follow, thick = recursion",
    ]
    lines += [f"  {name}{shapes[kind].format(name)}:::{kind}" for name, kind in _nodes(kb)]
    lines += [f"  {e.source} {arrows[e.kind]} {e.target}" for e in edges(kb)]
    lines += [
        "  classDef manager fill:#fde68a,stroke:#b45309",
        "  classDef task fill:#dbeafe,stroke:#1d4ed8",
        "  classDef action fill:#dcfce7,stroke:#15803d",
    ]
    return "\n".join(lines) + "\n"


def dot(kb: ir.KnowledgeBase) -> str:
    shapes = {
        "manager": 'shape=doubleoctagon, style=filled, fillcolor="#fde68a"',
        "task": 'shape=box, style="rounded,filled", fillcolor="#dbeafe"',
        "action": 'shape=box, style=filled, fillcolor="#dcfce7"',
    }
    styles = {
        "generates": "",
        "recurses": ' [penwidth=2.5, color="#b91c1c", label="recurses"]',
        "follows": ' [style=dotted, color="#6b7280", constraint=false, label="then"]',
    }
    lines = [f'digraph "{kb.domain.name}" {{', "  rankdir=TB;", '  node [fontname="Helvetica"];']
    lines += [f'  "{name}" [{shapes[kind]}];' for name, kind in _nodes(kb)]
    lines += [f'  "{e.source}" -> "{e.target}"{styles[e.kind]};' for e in edges(kb)]
    return "\n".join([*lines, "}"]) + "\n"
