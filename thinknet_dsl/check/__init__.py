"""`tnetc check`: every rule over a resolved knowledge base, collected and sorted.

Rules live in `names` (TN2xx: names, arity, types), `tasks` (TN3xx: task structure and
entities) and `problems` (TN4xx, TN5xx: problems, examples, tests); each is one function
registered with `@rule(CODE)`, whose docstring documents the code (`RULES.docs()`).
"""

from __future__ import annotations

from collections.abc import Iterable

from thinknet_dsl.base import gcpause
from thinknet_dsl.check import names, problems, tasks  # noqa: F401  (registers the rules)
from thinknet_dsl.check.context import RULES, Context
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.model import ir

__all__ = ["RULES", "check"]


def check(kb: ir.KnowledgeBase, broken_names: Iterable[str] = frozenset()) -> list[Diagnostic]:
    """Every rule's findings for `kb`; names in `broken_names` failed to parse and count as declared.

    The cycle collector is paused as while parsing: checking makes no cycles, and collections
    over a large knowledge base would otherwise cost more than the checks themselves.
    """
    context = Context(kb, broken_names)
    with gcpause.paused():
        return RULES.findings(context)
