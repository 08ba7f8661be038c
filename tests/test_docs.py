"""The documentation stays true: generated pages are current, code blocks parse."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from thinknet_dsl.check.reference import explain, markdown
from thinknet_dsl.diagnostics import CODES
from thinknet_dsl.syntax.parse import parse_text

ROOT = Path(__file__).parent.parent
TNET_BLOCK = re.compile(r"```tnet\n(.*?)```", re.DOTALL)


def test_diagnostics_page_is_generated_from_the_rules() -> None:
    page = (ROOT / "docs" / "diagnostics.md").read_text(encoding="utf-8")
    assert page == markdown(), "regenerate: python -m thinknet_dsl.check.reference > docs/diagnostics.md"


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
