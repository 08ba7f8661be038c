"""PDDL and HDDL files written by unified-planning's `PDDLWriter`, with the map of their names.

One domain file for the knowledge base (`assembly.domain.pddl`), one problem file per problem
(`solar_car.problem.pddl`), and `assembly.names.pddl.json` (`.hddl` and `assembly.names.hddl.json`
for the hierarchical export): every PDDL identifier, found through the writer's own `get_pddl_name`, with
the IR name and `.tnet` span it stands for. The writer names every problem after its domain; the
problem files are renamed after their problem (`(define (problem solar_car) ...`). An action
without `requires` or `effect` is written with `:precondition ()` or `:effect ()`, as the IPC
domains write it: the writer leaves the field out, which the PDDL grammar allows but Fast
Downward's translator (no `:effect`) and the `pddl` package (no `:precondition`) refuse. Every
`constant` is in the domain's `:constants` (the writer by itself lists only those an action or a
method names) and in no problem's `:objects`.
"""

from __future__ import annotations

import functools
import json
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from thinknet_dsl.backends.planning.build import Planning, planning_problems
from thinknet_dsl.backends.targets import Emitted, Job, target
from thinknet_dsl.base.output import make_folder, write_file
from thinknet_dsl.diagnostics import Diagnostic
from thinknet_dsl.model import ir


@functools.cache
def _writer_class() -> type:
    """unified-planning's `PDDLWriter`, writing `:precondition ()` and `:effect ()` for an action without them
    and the given constants in the domain's `:constants` even where no action or method names them."""
    from unified_planning.io import PDDLWriter

    class Writer(PDDLWriter):
        def __init__(self, problem: Any, constants: Iterable[Any] = ()) -> None:
            super().__init__(problem)
            self.constants = tuple(constants)

        def _populate_domain_objects(self, obe: Any) -> None:
            """The objects the domain names, and every declared constant: all are `:constants`."""
            super()._populate_domain_objects(obe)
            for constant in self.constants:
                self.domain_objects.setdefault(constant.type, set()).add(constant)

        def _write_untimed_preconditions(self, item: Any, converter: Any, out: Any) -> None:
            super()._write_untimed_preconditions(item, converter, out)
            if not item.preconditions:
                out.write("\n  :precondition ()")

        def _write_untimed_effects(self, item: Any, converter: Any, out: Any, costs: Any) -> None:
            super()._write_untimed_effects(item, converter, out, costs)
            if not item.effects and item not in costs:
                out.write("\n  :effect ()")

    return Writer


def _entry(writer: Any, planning: Planning, item: Any, params: list[Any] | None = None) -> tuple[str, dict]:
    found = planning.names.origins[item.name].to_json()
    if params is not None:
        found["parameters"] = {writer.get_pddl_name(p): p.name for p in params}
    return writer.get_pddl_name(item), found


def domain_names(writer: Any, planning: Planning) -> dict[str, dict]:
    """Each PDDL name of the written domain: its kind, IR name and span (and parameters)."""
    problem = planning.problem
    entries = [_entry(writer, planning, t) for t in problem.user_types]
    entries += [_entry(writer, planning, f, f.signature) for f in problem.fluents]
    entries += [_entry(writer, planning, a, a.parameters) for a in problem.actions]
    if planning.hierarchy:
        entries += [_entry(writer, planning, t, t.parameters) for t in problem.tasks]
        entries += [_entry(writer, planning, m, m.parameters) for m in problem.methods]
    return dict(entries)


_PROBLEM_HEADER = re.compile(r"\(define \(problem [^)\s]+\)")
_DOMAIN_HEADER = re.compile(r"\(define \(domain ([^)\s]+)\)")


@target("pddl", "PDDL domain and problem files of the actions, for classical planners", extra="planners")
def pddl_target(job: Job) -> Emitted:
    return Emitted(*export(job.kb, job.out, hierarchical=False, problem=job.problem))


@target("hddl", "HDDL domain and problem files of the task hierarchy, for HTN planners", extra="planners")
def hddl_target(job: Job) -> Emitted:
    return Emitted(*export(job.kb, job.out, hierarchical=True, problem=job.problem))


def export(
    kb: ir.KnowledgeBase, out: Path, *, hierarchical: bool, problem: str | None = None
) -> tuple[list[Path], list[Diagnostic]]:
    """Write the domain, the problem files (all, or only `problem`) and the name map to `out`."""
    writer_class = _writer_class()
    ext = "hddl" if hierarchical else "pddl"
    domain, plannings = planning_problems(
        kb, hierarchical=hierarchical, problems=None if problem is None else [problem]
    )
    diagnostics = list(domain.diagnostics)
    make_folder(out)
    domain_file = out / f"{kb.domain.name}.domain.{ext}"
    written = [domain_file]
    problems: dict[str, dict] = {}
    first = next(iter(plannings.values()), None) or domain.problem(None)
    constants = domain.constants.values()
    first_writer = writer_class(first.problem, constants)
    domain_text = first_writer.get_domain()
    write_file(domain_file, domain_text)
    for name, planning in plannings.items():
        writer = first_writer if planning is first else writer_class(planning.problem, constants)
        path = out / f"{name}.problem.{ext}"
        text = _PROBLEM_HEADER.sub(f"(define (problem {name.lower()})", writer.get_problem(), count=1)
        write_file(path, text)
        written.append(path)
        diagnostics += planning.diagnostics
        problems[name] = {
            "pddl": name.lower(),
            "file": path.name,
            "span": str(kb.problems[name].span) if kb.problems[name].span else None,
            "objects": dict(_entry(writer, planning, o) for o in planning.problem.all_objects),
        }
    names = {
        "target": ext,
        "domain": {"pddl": _DOMAIN_HEADER.match(domain_text)[1], "name": kb.domain.name},
        "domain_file": domain_file.name,
        "names": domain_names(first_writer, first),
        "problems": problems,
    }
    names_file = out / f"{kb.domain.name}.names.{ext}.json"
    write_file(names_file, json.dumps(names, indent=2, ensure_ascii=False) + "\n")
    return [*written, names_file], diagnostics
