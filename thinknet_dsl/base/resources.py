"""Where the data folders are: the grammar (`grammar/`) and the shipped prompt templates (`templates/`).

Their only copies are at the repository's top level. A wheel carries them inside the package
(`thinknet_dsl/grammar/`, `thinknet_dsl/templates/`: the `sources` of pyproject.toml's wheel
target); an editable install, or a checkout on `PYTHONPATH`, reads them in place."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

_PACKAGE = Path(__file__).parent.parent  # thinknet_dsl/, above this base/ folder


def data_folder(name: Literal["grammar", "templates"]) -> Path:
    """The folder `name`: inside the installed package if a wheel put it there, else the checkout's."""
    inside = _PACKAGE / name
    return inside if inside.is_dir() else _PACKAGE.parent / name
