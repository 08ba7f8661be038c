"""One problem's context: what every component that grounds calls in a problem shares, built once.

A planning run (or a verification) makes one `ProblemContext` and hands it to each component —
the reply validator, the verifier, the decomposition search, the `offline` stand-in, plan repair —
instead of a knowledge base and a problem for each to index again. Each part is made on first use
and kept: the problem's object index (`Objects`), the knowledge base's task grammar (`Grammar`),
the actions that make each predicate true or false (`makers`), the reply schemas (`ReplySchemas`,
for the problem's objects) and the prompt emitter of each templates folder (`PromptEmitter`, whose
rendering caches the engine and the `offline` stand-in then share).
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

from thinknet_dsl.backends.schema import ReplySchemas
from thinknet_dsl.model import ir
from thinknet_dsl.model.lookup import find_problem
from thinknet_dsl.verify.grammar import Grammar
from thinknet_dsl.verify.objects import Objects

if TYPE_CHECKING:
    from thinknet_dsl.backends.prompt import PromptEmitter


class ProblemContext:
    """A knowledge base and one of its problems, with the indexes built from them."""

    def __init__(self, kb: ir.KnowledgeBase, problem: ir.Problem) -> None:
        self.kb, self.problem = kb, problem
        self._prompts: dict[Path | None, PromptEmitter] = {}

    @classmethod
    def named(cls, kb: ir.KnowledgeBase, problem: str) -> ProblemContext:
        """The context of `kb`'s problem `problem`; an unknown name is an `UnknownName` with a suggestion."""
        found = find_problem(kb, problem)
        assert found is not None
        return cls(kb, found)

    def __repr__(self) -> str:
        return f"ProblemContext({self.kb.domain.name!r}, {self.problem.name!r})"

    @cached_property
    def objects(self) -> Objects:
        """The problem's objects by name, alias and loose spelling."""
        return Objects(self.kb, self.problem)

    @cached_property
    def grammar(self) -> Grammar:
        """The knowledge base's tasks as productions."""
        return Grammar(self.kb)

    @cached_property
    def schemas(self) -> ReplySchemas:
        """The JSON Schemas of replies, object parameters limited to the problem's objects."""
        return ReplySchemas(self.kb, self.problem.name)

    @cached_property
    def _makers(self) -> dict[tuple[str, bool], list[str]]:
        found: dict[tuple[str, bool], list[str]] = {}
        for action in self.kb.actions.values():
            for effect in action.effect:
                names = found.setdefault((effect.predicate, effect.negated), [])
                if action.name not in names:
                    names.append(action.name)
        return found

    def makers(self, predicate: str, negated: bool) -> list[str]:
        """The actions whose effects make `predicate` true (or, for `negated`, false), in declaration order."""
        return list(self._makers.get((predicate, negated), ()))

    def prompts(self, templates: Path | None = None) -> PromptEmitter:
        """The problem's prompts, from the templates of `templates` (else the shipped ones): one emitter per folder."""
        if templates not in self._prompts:
            from thinknet_dsl.backends.prompt import PromptEmitter  # jinja2: imported only where prompts are made

            self._prompts[templates] = PromptEmitter(self.kb, self.problem.name, templates)
        return self._prompts[templates]
