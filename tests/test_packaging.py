"""Packaging: the grammar and the templates live only at the top level; the wheel built from the
checkout carries them inside the package and compiles prompts where no checkout is; an editable
install copies nothing and reads them in place."""

from __future__ import annotations

import os
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest

import thinknet_dsl
from thinknet_dsl.backends.prompt import emit_prompts
from thinknet_dsl.base.resources import data_folder
from thinknet_dsl.compiler import compile_file

ROOT = Path(__file__).resolve().parent.parent
ASSEMBLY = ROOT / "examples" / "assembly.tnet"
#: Each data file of the checkout (relative to the top level), as it must be in the wheel.
DATA = sorted(
    p.relative_to(ROOT).as_posix()
    for folder in ("grammar", "templates")
    for p in (ROOT / folder).rglob("*")
    if p.is_file()
)

#: The tests that build: hatchling (of the `dev` extra) without build isolation.
builds = pytest.mark.extra("dev")


def run(*args: str | Path, cwd: Path = ROOT, env: dict[str, str] | None = None) -> str:
    """Standard output of `python ARGS...`; its standard error in the failure if it fails."""
    done = subprocess.run(
        [sys.executable, *map(str, args)], cwd=cwd, env=env, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_the_top_level_folders_hold_the_only_copies() -> None:
    assert {"grammar/tnet.lark", "templates/_base.j2", "templates/manager.j2", "templates/task.j2"} <= set(DATA)
    assert not (ROOT / "thinknet_dsl" / "grammar").exists() and not (ROOT / "thinknet_dsl" / "templates").exists()
    assert Path(thinknet_dsl.__file__).resolve().parent == ROOT / "thinknet_dsl"  # these tests run on the checkout
    found = data_folder("grammar").resolve(), data_folder("templates").resolve()
    assert found == (ROOT / "grammar", ROOT / "templates")


@builds
def test_the_editable_wheel_copies_nothing_and_puts_the_checkout_on_the_path(tmp_path: Path) -> None:
    name = run("-c", "import sys, hatchling.build as b; print(b.build_editable(sys.argv[1]))", tmp_path).strip()
    with zipfile.ZipFile(tmp_path / name) as wheel:
        names = wheel.namelist()
        (pth,) = [n for n in names if n.endswith(".pth")]
        assert wheel.read(pth).decode() == str(ROOT)
    assert [n for n in names if not n.startswith("thinknet_dsl-")] == [pth]  # no grammar, no templates, no code


@builds
def test_the_sdist_carries_the_top_level_folders(tmp_path: Path) -> None:
    name = run("-c", "import sys, hatchling.build as b; print(b.build_sdist(sys.argv[1]))", tmp_path).strip()
    with tarfile.open(tmp_path / name) as sdist:
        top = name.removesuffix(".tar.gz")
        assert {f"{top}/{path}" for path in DATA} <= set(sdist.getnames())


@builds
def test_a_wheel_installed_outside_the_checkout_compiles_prompts(tmp_path: Path) -> None:
    dist, site, work, out = (tmp_path / name for name in ("dist", "site", "work", "out"))
    run("-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation", "-w", dist, ROOT)
    (wheel_file,) = dist.glob("thinknet_dsl-*.whl")
    with zipfile.ZipFile(wheel_file) as wheel:
        names = set(wheel.namelist())
        for path in DATA:  # inside the package, byte for byte the checkout's
            assert wheel.read(f"thinknet_dsl/{path}") == (ROOT / path).read_bytes()
    (metadata,) = {n.split("/")[0] for n in names} - {"thinknet_dsl"}  # nothing else at the top
    assert metadata.endswith(".dist-info")

    run("-m", "pip", "install", "--quiet", "--no-deps", "--target", site, wheel_file)
    work.mkdir()
    # The installed copy first; the dependencies (and, behind it, any install of the checkout) from
    # this environment's site-packages.
    env = {**os.environ, "PYTHONPATH": str(site)}
    where = run(
        "-c",
        "import thinknet_dsl, thinknet_dsl.base.resources as r; "
        "print(thinknet_dsl.__file__, r.data_folder('grammar'), r.data_folder('templates'), sep='\\n')",
        cwd=work,
        env=env,
    )
    package = site / "thinknet_dsl"
    assert where.splitlines() == [str(package / "__init__.py"), str(package / "grammar"), str(package / "templates")]

    run("-m", "thinknet_dsl.cli", "compile", ASSEMBLY, "--target", "prompt", "-o", out, cwd=work, env=env)
    expected = emit_prompts(compile_file(ASSEMBLY).kb, tmp_path / "expected")  # the checkout's own rendering
    assert any(p.name.endswith(".prompt.txt") for p in expected)
    for path in expected:
        assert (out / path.name).read_text(encoding="utf-8") == path.read_text(encoding="utf-8"), path.name
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in expected)
