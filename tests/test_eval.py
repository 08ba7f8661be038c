"""`tnetc eval` end to end with the offline stand-in: rates per problem, the JSON shape, the reports."""

from __future__ import annotations

import json
from html.parser import HTMLParser
from pathlib import Path

import pytest
from click.testing import CliRunner
from conftest import need_extra

from thinknet_dsl.cli import main

ROOT = Path(__file__).parent.parent
ASSEMBLY = ROOT / "examples" / "assembly.tnet"
VOID = {"meta", "img", "br", "hr", "link", "input"}


class Balanced(HTMLParser):
    """Fails on a closing tag that does not close the innermost open one."""

    def __init__(self) -> None:
        super().__init__()
        self.open: list[str] = []
        self.text: list[str] = []

    def handle_starttag(self, tag: str, attrs) -> None:
        if tag not in VOID:
            self.open.append(tag)

    def handle_endtag(self, tag: str) -> None:
        assert self.open and self.open.pop() == tag, f"</{tag}> closes nothing open"

    def handle_data(self, data: str) -> None:
        self.text.append(data)


@pytest.fixture(scope="module")
def evaluated(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    need_extra("planners")
    out = tmp_path_factory.mktemp("eval")
    result = CliRunner().invoke(
        main,
        ["eval", str(ASSEMBLY), "--llm", "offline", "--samples", "2", "--no-cache", "--json", str(out / "out.json"),
         "--report", str(out / "report")],
        catch_exceptions=False,
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    return out, result.stdout


def test_every_problem_is_measured_with_the_papers_rates(evaluated: tuple[Path, str]) -> None:
    out, _ = evaluated
    data = json.loads((out / "out.json").read_text())
    assert data["version"] == 1 and len(data["evaluations"]) == 1
    evaluation = data["evaluations"][0]
    assert evaluation["llm"] == "offline" and set(evaluation["problems"]) == {"solar_car", "desk_lamp"}
    assert [(r["problem"], r["sample"]) for r in evaluation["runs"]] == [
        ("solar_car", 0), ("solar_car", 1), ("desk_lamp", 0), ("desk_lamp", 1)
    ]  # fmt: skip
    for rates in evaluation["problems"].values():
        assert rates["runs"] == 2
        assert rates["format_success_rate"] == {"before_repair": 1.0, "after_repair": 1.0}
        assert rates["parameter_success_rate"] == {"before_repair": 1.0, "after_repair": 1.0}
        assert rates["symbolic_success_rate"] == 1.0 and rates["executability"] == 1.0
        assert rates["goal_recall"] == 1.0
    solar = [r for r in evaluation["runs"] if r["problem"] == "solar_car"]
    assert all(r["goals"] == r["goals_reached"] == 28 and r["plan_steps"] > 100 for r in solar)


def test_the_markdown_table_has_a_row_per_problem_and_overall(evaluated: tuple[Path, str]) -> None:
    out, table = evaluated
    rows = [line for line in table.splitlines() if line.startswith("| `offline`")]
    assert [row.split("|")[2].strip() for row in rows] == ["solar_car", "desk_lamp", "**all**"]
    assert (out / "report" / "report.md").read_text().endswith(table)


def test_each_run_gets_a_well_formed_page_with_its_tree_and_steps(evaluated: tuple[Path, str]) -> None:
    out, _ = evaluated
    pages = sorted((out / "report" / "assembly" / "offline").glob("*.html"))
    assert [p.name for p in pages] == ["desk_lamp-0.html", "desk_lamp-1.html", "solar_car-0.html", "solar_car-1.html"]
    parser = Balanced()
    parser.feed(pages[0].read_text(encoding="utf-8"))
    assert parser.open == []
    text = "".join(parser.text)
    assert "LOAD(" in text and "graph TD" in text and "ReportCompletion(" in text
    assert (out / "report" / "assembly" / "offline" / "desk_lamp-0.run.json").is_file()


def test_an_unknown_problem_is_a_usage_error() -> None:
    result = CliRunner().invoke(main, ["eval", str(ASSEMBLY), "--problem", "desk_lam", "--no-cache"])
    assert result.exit_code == 2 and "no problem `desk_lam`" in result.stderr


@pytest.mark.extra("planners", "eval")  # matplotlib brings pillow
def test_the_plot_draws_the_rates_of_each_model(tmp_path: Path) -> None:
    from PIL import Image

    args = ["eval", str(ASSEMBLY), "--problem", "desk_lamp", "--no-cache", "--no-simulate"]
    args += ["--llm", "offline", "--llm", "noisy:offline?rate=0.5&seed=2", "--plot", str(tmp_path / "rates.png")]
    result = CliRunner().invoke(main, args, catch_exceptions=False)
    assert result.exit_code == 0, result.output
    with Image.open(tmp_path / "rates.png") as image:
        assert image.format == "PNG" and image.width > 500 and len(image.convert("RGB").getcolors(2**16)) > 8


@pytest.mark.extra("planners", "sim")
def test_with_rendering_each_page_shows_the_simulations_last_frame(tmp_path: Path) -> None:
    import os
    import subprocess
    import sys

    from conftest import missing
    from PIL import Image

    command = [sys.executable, "-m", "thinknet_dsl.cli", "eval", str(ASSEMBLY), "--problem", "desk_lamp"]
    command += ["--no-cache", "--report", str(tmp_path)]
    result = subprocess.run(command, capture_output=True, text=True, env={**os.environ, "MUJOCO_GL": "egl"})
    assert result.returncode == 0, result.stderr
    folder = tmp_path / "assembly" / "offline"
    if not (folder / "desk_lamp-0.png").is_file():
        missing("no EGL rendering here")
    with Image.open(folder / "desk_lamp-0.png") as image:
        assert image.format == "PNG" and len(image.convert("RGB").getcolors(2**16)) > 20
    assert '<img src="desk_lamp-0.png"' in (folder / "desk_lamp-0.html").read_text(encoding="utf-8")
