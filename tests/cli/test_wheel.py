"""A plain `pip install .` runs anywhere: every file the package reads ships inside it (package data), and an
installed copy, run from a directory outside the repository, writes its report."""

import fnmatch
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _shipped_globs() -> list[str]:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["binpick"]


def _ships(rel: str, globs: list[str]) -> bool:
    return any(fnmatch.fnmatch(rel, g) or fnmatch.fnmatch(rel, g.replace("**/", "")) for g in globs)


def test_every_file_the_package_holds_ships_with_it():
    globs = _shipped_globs()
    tracked = subprocess.run(["git", "ls-files", "binpick"], cwd=ROOT, capture_output=True, text=True).stdout.split()
    left = [f for f in tracked if not f.endswith(".py") and not _ships(str(Path(f).relative_to("binpick")), globs)]
    assert left == [], f"files under binpick/ that a wheel would leave out: {left[:5]}"


def test_the_assets_are_found_inside_the_package():
    from binpick.config import config_file, load_config
    from binpick.core.paths import PACKAGE

    cfg = load_config()
    assert PACKAGE in cfg.robot.stock_urdf.parents and cfg.robot.stock_urdf.exists()
    assert PACKAGE in config_file("configs/cell_30obj_reperceive.yaml").parents  # the documented name, from anywhere
    assert config_file("cell_30obj_reperceive") == config_file("configs/cell_30obj_reperceive.yaml")


@pytest.mark.slow
def test_an_installed_copy_runs_outside_the_repository(tmp_path):
    wheels, site, work = tmp_path / "wheels", tmp_path / "site", tmp_path / "work"
    work.mkdir()
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run([*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", str(wheels), str(ROOT)], check=True)
    wheel = next(wheels.glob("binpick-*.whl"))
    subprocess.run([*pip, "install", "--no-deps", "--target", str(site), str(wheel)], check=True)
    env = os.environ | {"PYTHONPATH": str(site)}
    run = [
        sys.executable,
        "-c",
        "from binpick.cli import main; raise SystemExit(main())",
        "run",
        "--objects",
        "3",
        "--no-record",
    ]
    out = subprocess.run([*run, "--quiet"], cwd=work, env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    reports = list((work / "logs").glob("*/report.json"))
    assert len(reports) == 1
    import binpick

    assert str(site) in subprocess.run([sys.executable, "-c", "import binpick; print(binpick.__file__)"], cwd=work,
                                       env=env, capture_output=True, text=True).stdout  # fmt: skip
    assert Path(binpick.__file__).resolve().parents[1] == ROOT  # the suite itself runs the repository's copy
