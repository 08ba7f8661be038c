"""Evaluation reports: JSON (a documented, versioned shape), a Markdown table like the paper's, an
HTML page per run with its task tree (drawn by Mermaid where the browser can load it, and as nested
lists), and a plot of the rates per model.
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from dataclasses import dataclass

from thinknet_dsl.evaluation.metrics import rates
from thinknet_dsl.evaluation.run import Trial
from thinknet_dsl.runtime.tree import Run, TaskNode

SHAPE_VERSION = 1
MERMAID = "https://cdn.jsdelivr.net/npm/mermaid@11/dist/mermaid.esm.min.mjs"
"""Mermaid, which draws the tree in a browser that can load it; offline the nested lists remain."""


@dataclass(frozen=True)
class Evaluation:
    """The trials of one knowledge base file with one LLM spec."""

    file: str
    llm: str
    trials: Sequence[Trial]


def _problems(trials: Sequence[Trial]) -> list[str]:
    return list(dict.fromkeys(t.metrics.problem for t in trials))


def as_json(evaluations: Sequence[Evaluation]) -> dict[str, object]:
    """`{"version", "evaluations": [{"file", "llm", "overall", "problems": {name: rates}, "runs": [...]}]}`."""
    return {
        "version": SHAPE_VERSION,
        "evaluations": [
            {
                "file": e.file,
                "llm": e.llm,
                "overall": rates([t.metrics for t in e.trials]),
                "problems": {
                    p: rates([t.metrics for t in e.trials if t.metrics.problem == p]) for p in _problems(e.trials)
                },
                "runs": [t.metrics.as_json() for t in e.trials],
            }
            for e in evaluations
        ],
    }


def _percent(value: object) -> str:
    return "–" if value is None else f"{100 * float(value):.1f} %"  # type: ignore[arg-type]


def _pair(value: dict) -> str:
    before, after = value["before_repair"], value["after_repair"]
    return _percent(after) if before == after else f"{_percent(before)} → {_percent(after)}"


def markdown(evaluations: Sequence[Evaluation]) -> str:
    """One row per model and problem (and overall): the paper's three rates, then the others."""
    lines = [
        "| model | problem | runs | format success | parameter success | plan success | symbolic | simulation "
        "| executability | goal recall | calls | tokens |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for e in evaluations:
        groups = [(p, [t.metrics for t in e.trials if t.metrics.problem == p]) for p in _problems(e.trials)]
        if len(groups) > 1:
            groups.append(("**all**", [t.metrics for t in e.trials]))
        for problem, runs in groups:
            r = rates(runs)
            lines.append(
                f"| `{e.llm}` | {problem} | {r['runs']} | {_pair(r['format_success_rate'])} "
                f"| {_pair(r['parameter_success_rate'])} | {_percent(r['plan_success_rate'])} "
                f"| {_percent(r['symbolic_success_rate'])} | {_percent(r['simulation_success_rate'])} "
                f"| {_percent(r['executability'])} | {_percent(r['goal_recall'])} | {r['calls']} | {r['tokens']} |"
            )
    return "\n".join(lines) + "\n\nRates before → after repair where they differ; – where nothing was measured.\n"


def _label(node: TaskNode) -> str:
    objects = ", ".join(f"{k}={v}" for k, v in node.parameters.items() if isinstance(v, str) and len(v) <= 30)
    return f"{node.task}({objects})"


def mermaid(run: Run) -> str:
    """The task tree as a Mermaid flowchart; failed nodes marked."""
    lines, ids = ["graph TD"], {}
    for node, path, _ in run.walk():
        ids[path] = f"n{len(ids)}"
        text = _label(node).replace('"', "'") + (" ✗" if node.status == "failed" else "")
        lines.append(f'  {ids[path]}["{text}"]')
        if "/" in path:
            lines.append(f"  {ids[path.rsplit('/', 1)[0]]} --> {ids[path]}")
    return "\n".join(lines) + "\n"


def _tree_html(node: TaskNode) -> str:
    mark = ' class="failed"' if node.status == "failed" else ""
    kids = "".join(_tree_html(child) for child in node.children)
    return f"<li{mark}>{html.escape(_label(node))}" + (f"<ul>{kids}</ul>" if kids else "") + "</li>"


def run_page(trial: Trial, title: str, frame: str | None = None) -> str:
    """An HTML page for one run: its metrics, its tree, its steps and (if given) the simulation's
    final frame, `frame` being the image's file name next to the page."""
    m = trial.metrics.as_json()
    rows = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(str(v))}</td></tr>" for k, v in m.items())
    steps = "".join(
        f"<li>{html.escape(s['action'])}({html.escape(', '.join(f'{k}={v}' for k, v in s['parameters'].items()))})</li>"
        for s in trial.run.leaves()
    )
    image = f'<h2>Simulation, final frame</h2><img src="{html.escape(frame)}" alt="final frame">' if frame else ""
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(title)}</title>"
        "<style>body{font-family:sans-serif;margin:2em}td,th{text-align:left;padding:0 1em 0 0}"
        "li.failed{color:#b00}ul{margin:0}</style></head><body>"
        f"<h1>{html.escape(title)}</h1><table>{rows}</table>"
        f"<h2>Task tree</h2><ul>{''.join(_tree_html(root) for root in trial.run.tree)}</ul>"
        f'<pre class="mermaid">{html.escape(mermaid(trial.run))}</pre>'
        f"<h2>Executable steps</h2><ol>{steps}</ol>{image}"
        f'<script type="module">import mermaid from "{MERMAID}"; mermaid.initialize({{startOnLoad: true}});</script>'
        "</body></html>\n"
    )


PLOTTED = (
    ("format_success_rate", "format"),
    ("parameter_success_rate", "parameters"),
    ("plan_success_rate", "plan"),
)


def plot(evaluations: Sequence[Evaluation], fmt: str = "png") -> bytes:
    """A bar chart of the paper's three rates (after repair), one group per model (a rate not
    measured has no bar), as an image file in format `fmt`: the `eval` extra's matplotlib, drawn
    without a display. An unknown `fmt` is a `ValueError`."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot

    labels = [e.llm for e in evaluations]
    figure, axes = pyplot.subplots(figsize=(max(6.0, 1.6 * len(labels) + 2), 4))
    width = 0.8 / len(PLOTTED)
    for index, (key, name) in enumerate(PLOTTED):
        spots, values = [], []
        for spot, evaluation in enumerate(evaluations):
            value = rates([t.metrics for t in evaluation.trials])[key]
            value = value["after_repair"] if isinstance(value, dict) else value
            if value is not None:  # not measured (a plan not simulated): no bar
                spots.append(spot + (index - 1) * width)
                values.append(100 * value)
        axes.bar(spots, values, width, label=name)
    axes.set_xticks(range(len(labels)), labels, rotation=15, ha="right", fontsize=8)
    axes.set_ylabel("success rate (%)")
    axes.set_ylim(0, 105)
    axes.legend(loc="lower left")
    axes.set_title("Success rates after repair, per model")
    figure.tight_layout()
    image = io.BytesIO()
    try:
        figure.savefig(image, format=fmt, dpi=100)
    finally:
        pyplot.close(figure)
    return image.getvalue()
