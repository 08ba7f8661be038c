"""`tnetc plan`: expand a problem's task into a task tree with an LLM, verify it, repair it, allocate it.

Output: the tree (or the sequence, or the run file) on stdout; progress, findings and the
verdict on stderr. Exit 0 on a verified plan, 1 on a plan that failed verification or a node that
could not be expanded, 2 on usage or configuration errors.
"""

from __future__ import annotations

import asyncio
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import click

from thinknet_dsl.compiler.command import usable
from thinknet_dsl.llm.dialects import AUTO, DIALECTS
from thinknet_dsl.llm.schemes import SCHEMES, described, listing
from thinknet_dsl.llm.spec import LLMSpec, LLMSpecError, parse_spec
from thinknet_dsl.runtime.tree import MAX_TREE_DEPTH
from thinknet_dsl.shell import (
    EXIT_FINDINGS,
    EXIT_OK,
    PLANNERS_MISSING,
    cache_folder,
    check_outputs,
    echo_diagnostics,
    fail,
    with_cache_options,
)

if TYPE_CHECKING:
    from thinknet_dsl.runtime.expand import Status
    from thinknet_dsl.runtime.remarks import Remark
    from thinknet_dsl.runtime.runfile import RunFile
    from thinknet_dsl.runtime.tree import Run
    from thinknet_dsl.verify.report import Report


class SchemesOption(click.Option):
    """An option whose help names the registered LLM schemes when it is shown (`{described}`: each
    one's form and summary; `{forms}`; `{cacheable}`: those whose replies are cached), so a scheme
    registered after this module was imported is listed too."""

    def get_help_record(self, ctx: click.Context) -> tuple[str, str] | None:
        template = self.help or ""
        cacheable = ", ".join(f"`{s.name}:`" for s in SCHEMES.values() if s.cacheable) or "none"
        self.help = template.format(described=described(), forms=listing(), cacheable=cacheable)
        try:
            return super().get_help_record(ctx)
        finally:
            self.help = template


def llm_spec(text: str) -> LLMSpec:
    """`--llm TEXT` parsed; a bad spec is a usage error saying where and listing the schemes."""
    try:
        return parse_spec(text)
    except LLMSpecError as error:
        fail(str(error))


def show_tree(run: Run) -> str:
    lines = []
    for node, _, depth in run.walk():
        args = ", ".join(f"{k}={v}" for k, v in node.parameters.items() if not isinstance(v, str) or len(v) < 40)
        mark = {"leaf": "", "expanded": "", "failed": "  [failed]", "pending": "  [pending]"}[node.status]
        lines.append(f"{'  ' * depth}{node.task}({args}){mark}")
    return "\n".join(lines) + "\n"


def show_sequence(run: Run) -> str:
    steps = run.allocation or [{**s, "robot": None} for s in run.leaves()]
    return "".join(
        f"{i:>3}. {s['action']}({', '.join(f'{k}={v}' for k, v in s['parameters'].items())})"
        + (f"  [{s['robot']}]" if s["robot"] else "")
        + "\n"
        for i, s in enumerate(steps, 1)
    )


def status_line(status: Status) -> str:
    """One line of live progress: nodes done and waiting, calls in flight, calls, tokens, time."""
    return (
        f"{status.expanded} expanded, {status.leaves} actions, {status.pending} to expand, "
        f"{status.failed} failed | {status.in_flight} call(s) in flight, {status.calls} made | "
        f"{status.tokens:,} tokens | {status.elapsed_s:.1f} s"
    )


def save(run: Run, out: Path | RunFile) -> None:
    """Write the run file whole (a `RunFile`'s with its journal compacted into it); a failure is a
    usage error naming it."""
    from thinknet_dsl.runtime import RunFileError

    try:
        if isinstance(out, Path):
            run.save(out)
        else:
            out.close(run)
    except RunFileError as error:
        fail(str(error))


class _Display:
    """Saves the run after every exchange to its journal (a failure, a `RunFileError`, ends the
    run) and, on a terminal, keeps one status line up to date."""

    def __init__(self, run_file: RunFile, live: bool) -> None:
        self.run_file, self.live, self.shown = run_file, live, 0.0

    def __call__(self, run: Run, status: Status) -> None:
        self.run_file.sync(run)
        if self.live and (status.in_flight == 0 or time.monotonic() - self.shown > 0.1):
            self.shown = time.monotonic()
            click.echo("\r\033[K" + status_line(status), err=True, nl=False)

    def close(self) -> None:
        """End the status line, if one is shown."""
        if self.live and self.shown:
            click.echo("", err=True)
            self.shown = 0.0


max_depth_option = click.option(
    "--max-depth",
    type=click.IntRange(min=1, max=MAX_TREE_DEPTH),
    default=16,
    show_default=True,
    help="The deepest tree level expanded.",
)
max_calls_option = click.option(
    "--max-calls", type=click.IntRange(min=1), default=1000, show_default=True, help="LLM calls per run."
)
structured_option = click.option(
    "--structured",
    type=click.Choice([AUTO, *DIALECTS]),
    default=AUTO,
    show_default=True,
    help="How requests ask an `openai:` server for replies of their schema or grammar (docs/llm.md): `auto` "
    f"tries {', '.join(DIALECTS)} in turn, from the one remembered for the server, and remembers the first it "
    "takes; or name the one your server takes. For `local:`, what replies are decoded under (`auto`: the "
    "node's grammar; `json_schema`: its schema's; `json`: any JSON; `none`: free text).",
)


def structured_options(structured: str, json_mode: bool = False) -> dict[str, str]:
    """The backend option `--structured` (and the deprecated `--json-mode`) give: none for `auto`,
    the backends' default, so that a backend without dialects (`offline`) takes it."""
    if json_mode:
        click.echo("--json-mode is deprecated: use --structured json.", err=True)
        if structured not in (AUTO, "json"):
            fail(f"--json-mode contradicts --structured {structured}: choose one")
        structured = "json"
    return {} if structured == AUTO else {"structured": structured}


repair_plan_option = click.option(
    "--repair-plan",
    type=click.IntRange(min=0),
    default=0,
    show_default=True,
    metavar="ROUNDS",
    help="Rounds in which the verifier's findings go back to the subtrees responsible.",
)


@click.command(name="plan")
@click.argument("file", type=click.Path(path_type=Path))
@click.option("--problem", required=True, help="The problem of FILE to plan.")
@click.option(
    "--llm",
    "llm_text",
    cls=SchemesOption,
    metavar="SPEC",
    default="offline",
    show_default=True,
    help="The backend: {described}.",
)
@click.option("--base-url", default=None, help="The server's base URL (default: $TNETC_LLM_BASE_URL or OpenAI).")
@structured_option
@click.option("--json-mode", is_flag=True, help="Deprecated: the same as --structured json.")
@click.option(
    "--timeout",
    type=click.FloatRange(min=0, min_open=True),
    default=None,
    help="Seconds an LLM request may take, connecting to last byte (default 60; a timed-out one is retried).",
)
@max_depth_option
@max_calls_option
@click.option("--max-tokens", type=click.IntRange(min=1), default=None, help="Tokens for the whole run.")
@click.option("--retries", type=click.IntRange(min=0), default=2, show_default=True, help="Repairs per node.")
@repair_plan_option
@click.option(
    "--llm-cache/--no-llm-cache",
    cls=SchemesOption,
    default=True,
    show_default=True,
    help="Answer identical requests from the cache (in the cache folder's `llm/`) when the backend allows it "
    "({cacheable}).",
)
@click.option("--templates", type=click.Path(file_okay=False, exists=True, path_type=Path), default=None)
@click.option(
    "-o",
    "--out",
    type=click.Path(dir_okay=False, path_type=Path),
    default=Path("run.json"),
    show_default=True,
    help="The run file: every prompt, reply, finding and the tree.",
)
@click.option(
    "--resume",
    is_flag=True,
    help="Continue the run in --out without repeating a finished call; its failed nodes are tried again.",
)
@click.option("--show", type=click.Choice(["tree", "sequence", "json"]), default="tree", show_default=True)
@with_cache_options
def plan(
    file: Path,
    problem: str,
    llm_text: str,
    base_url: str | None,
    structured: str,
    json_mode: bool,
    timeout: float | None,
    max_depth: int,
    max_calls: int,
    max_tokens: int | None,
    retries: int,
    repair_plan: int,
    llm_cache: bool,
    templates: Path | None,
    out: Path,
    resume: bool,
    show: str,
    cache_dir: Path | None,
    no_cache: bool,
) -> None:
    """Expand PROBLEM's task into a task tree with an LLM, node by node, then verify the plan."""
    from thinknet_dsl.backends.errors import BackendError
    from thinknet_dsl.base.journal import journal_path
    from thinknet_dsl.llm import CachedLLM, LLMError
    from thinknet_dsl.model.lookup import UnknownName
    from thinknet_dsl.runtime import Limits, Run, RunFileError, create_llm, start_run
    from thinknet_dsl.runtime.allocate import allocate
    from thinknet_dsl.runtime.repair import expand_and_repair
    from thinknet_dsl.runtime.route import planner_llms
    from thinknet_dsl.runtime.runfile import RunFile
    from thinknet_dsl.verify.problem import ProblemContext
    from thinknet_dsl.verify.report import summary

    check_outputs([out, journal_path(out)])
    spec = llm_spec(llm_text)
    kb = usable(file, cache_dir, no_cache, "Nothing was planned.", problem=problem).kb
    context = ProblemContext(kb, kb.problems[problem])  # the run's one index of the problem, for every part
    try:
        run = Run.load(out) if resume else start_run(context, spec.text)
        if resume:
            run.reopen()
        options = {"base_url": base_url, "timeout": timeout, **structured_options(structured, json_mode)}
        llm = create_llm(spec, context=context, templates=templates, **options)
        planners = planner_llms(kb, spec, context=context, templates=templates, **options)
    except (RunFileError, LLMError) as error:
        fail(str(error))
    except ImportError:  # `offline` plans with the planners
        fail(PLANNERS_MISSING)
    folder = cache_folder(cache_dir, no_cache)
    if llm_cache and folder is not None and spec.scheme.cacheable:
        llm = CachedLLM(llm, folder / "llm")
        planners = {word: CachedLLM(routed, folder / "llm") for word, routed in planners.items()}
    answering = spec.innermost.scheme
    if answering.notice:
        click.echo(f"Using `{answering.name}`: {answering.notice}.", err=True)
    run_file = RunFile(out)
    display = _Display(run_file, sys.stderr.isatty())
    limits = Limits(max_depth=max_depth, max_calls=max_calls, max_tokens=max_tokens, retries=retries)

    def announce(round_number: int, charged: dict[str, list[Remark]]) -> None:
        display.close()
        listed = ", ".join(f"`{path}`" for path in charged)
        click.echo(f"repair round {round_number}: the plan failed verification; planning {listed} again", err=True)

    async def session() -> Report | None:
        try:
            return await expand_and_repair(
                context,
                run,
                llm,
                rounds=repair_plan,
                source=str(out),
                on_round=announce,
                limits=limits,
                templates=templates,
                progress=display,
                planners=planners,
            )
        finally:
            display.close()
            for backend in {llm, *planners.values()}:
                await backend.aclose()

    try:
        report = asyncio.run(session())
    except KeyboardInterrupt:
        save(run, run_file)
        fail(f"interrupted; the run is saved in `{out}`: continue with `--resume`", EXIT_FINDINGS)
    except ImportError:  # `offline` and the verification need the planners
        fail(PLANNERS_MISSING)
    except (BackendError, UnknownName, LLMError, RunFileError) as error:
        save(run, run_file)
        fail(f"{error} (the run so far is saved in `{out}`)", EXIT_FINDINGS)
    unallocated = []
    if run.complete:
        assignments, unallocated = allocate(kb, run.leaves())
        run.allocation = [vars(a) for a in assignments]
    save(run, run_file)
    shown = {"tree": show_tree, "sequence": show_sequence}.get(show)
    click.echo(shown(run) if shown else run.text(), nl=False)
    for message in run.stopped:
        click.echo(f"stopped: {message}", err=True)
    failed = [(node, path) for node, path, _ in run.walk() if node.status == "failed"]
    for node, path in failed:
        click.echo(f"node `{path}` failed: " + "; ".join(str(f) for f in node.findings), err=True)
    located = [d for node, _ in failed for f in node.findings if (d := f.diagnostic()) is not None]
    echo_diagnostics(located, err=True, files=kb.files)  # the coded ones at their `.tnet` lines
    if report is None:
        click.echo(f"The plan is incomplete; the run is saved in `{out}` (continue with `--resume`).", err=True)
        sys.exit(EXIT_FINDINGS)
    echo_diagnostics([f.diagnostic for f in report.findings] + unallocated, err=True, files=kb.files)
    click.echo(summary(report), nl=False, err=True)
    sys.exit(EXIT_OK if report.valid and not unallocated else EXIT_FINDINGS)
