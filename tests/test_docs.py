"""The documentation stays true: generated pages are current, code blocks parse."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from thinknet_dsl.diagnostics.codes import CODES
from thinknet_dsl.lint.reference import explain, markdown
from thinknet_dsl.syntax.parse import parse_text

ROOT = Path(__file__).parent.parent
TNET_BLOCK = re.compile(r"```tnet\n(.*?)```", re.DOTALL)


def test_diagnostics_page_is_generated_from_the_rules() -> None:
    page = (ROOT / "docs" / "diagnostics.md").read_text(encoding="utf-8")
    assert page == markdown(), "regenerate: python -m thinknet_dsl.lint.reference > docs/diagnostics.md"


def test_cli_reference_is_generated_from_the_commands() -> None:
    from thinknet_dsl.clidoc import reference

    page = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    assert page == reference(), "regenerate it: python -m thinknet_dsl.clidoc > docs/cli.md"
    assert page.count("\n## `tnetc ") >= 12  # every command, the lazily imported ones included


@pytest.mark.parametrize("code", sorted(CODES))
def test_every_code_is_explained(code: str) -> None:
    assert f"### {code} " in markdown(), "a code outside the families of the reference page"
    text = explain(code)
    assert text.startswith(f"### {code} `{CODES[code].name}`")
    assert "#### What it does" in text


@pytest.mark.parametrize("page", ["README.md", "docs/language.md"])
def test_tnet_blocks_in_the_docs_parse(page: str) -> None:
    blocks = TNET_BLOCK.findall((ROOT / page).read_text(encoding="utf-8"))
    assert blocks, f"{page} has no tnet blocks"
    for block in blocks:
        assert parse_text(block, page).diagnostics == [], block


@pytest.mark.extra("planners", "sim")
def test_the_tutorials_knowledge_base_plans_and_simulates(tmp_path: Path) -> None:
    """The tutorial's `tnet` blocks, put together, are its `shelf.tnet`: it checks clean, is
    formatted, plans offline to a verified plan and simulates with every goal holding."""
    from click.testing import CliRunner

    from thinknet_dsl.cli import main

    blocks = TNET_BLOCK.findall((ROOT / "docs" / "tutorial.md").read_text(encoding="utf-8"))
    kb = tmp_path / "shelf.tnet"
    kb.write_text("\n\n".join(block.rstrip() for block in blocks) + "\n", encoding="utf-8")
    runner = CliRunner()

    def run(*args: str) -> int:
        return runner.invoke(main, [*args], catch_exceptions=False).exit_code

    assert run("check", "--no-cache", str(kb)) == 0
    assert run("fmt", "--check", str(kb)) == 0
    plan = tmp_path / "run.json"
    assert run("plan", "--no-cache", str(kb), "--problem", "two_brackets", "-o", str(plan)) == 0
    assert run("simulate", "--no-cache", str(kb), "--problem", "two_brackets", str(plan)) == 0
