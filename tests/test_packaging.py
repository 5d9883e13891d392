"""oceanlab installs like a package: the declared dependencies agree with the requirements files,
the wheel carries every module plus the shipped bundle and stored results, and ``oceanlab.paths``
finds the bundle from any working folder, installed from the wheel or run from the checkout.

The wheel is built with setuptools' build backend from a copy of the build inputs (about a
second); ``.ci/run`` does the full ``pip install .`` into a fresh venv.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parent.parent
BUILD_INPUTS = ("pyproject.toml", "setup.py", "README.md", "oceanlab", "assets")
SHIPPED = [ROOT / "assets" / "bundle-cpu" / "manifest.json",
           *sorted((ROOT / "assets" / "bundle-cpu").glob("*.safetensors")),
           *sorted((ROOT / "assets" / "results").glob("*.json"))]

# Run in a fresh interpreter: where the package and its bundle are, as JSON.
REPORT_PATHS = """
import json, oceanlab
from oceanlab.paths import ASSETS, DEFAULT_BUNDLE
from oceanlab.registry import load_bundle
print(json.dumps({"package": oceanlab.__file__, "bundle": str(DEFAULT_BUNDLE),
                  "results": sorted(p.name for p in (ASSETS / "results").glob("*.json")),
                  "components": sorted(load_bundle(DEFAULT_BUNDLE).manifest["components"])}))
"""


def requirements(lines) -> dict[str, Requirement]:
    """The requirements of a requirements file's lines (comments and ``-r`` includes left out)."""
    stripped = (raw.split("#")[0].strip() for raw in lines)
    reqs = [Requirement(line) for line in stripped if line and not line.startswith("-")]
    return {canonicalize_name(r.name): r for r in reqs}


def assert_pins_agree(pinned: dict[str, Requirement], declared: dict[str, Requirement]) -> None:
    assert sorted(pinned) == sorted(declared)
    for name, pin in pinned.items():
        want = declared[name]
        assert pin.extras == want.extras, name
        if pin.specifier != want.specifier:  # an exact pin inside the declared range
            (only,) = pin.specifier
            assert only.operator == "==" and want.specifier.contains(only.version), (pin, want)


def test_requirements_files_agree_with_pyproject():
    """requirements.txt is what the app needs (the dependencies), requirements-test.txt adds
    the `test` extra to it, and neither pulls in the other's packages."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    app = (ROOT / "requirements.txt").read_text().splitlines()
    test = (ROOT / "requirements-test.txt").read_text().splitlines()
    assert_pins_agree(requirements(app), requirements(project["dependencies"]))
    assert_pins_agree(requirements(test),
                      requirements(project["optional-dependencies"]["test"]))
    assert "-r requirements.txt" in (line.strip() for line in test)


def copy_build_inputs(src: Path) -> Path:
    """A clean copy of the build inputs in ``src`` (no stale build/ folder)."""
    skip = shutil.ignore_patterns("__pycache__", "*.pyc", "*.partial")
    for name in BUILD_INPUTS:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, src / name, ignore=skip)
        else:
            shutil.copy2(ROOT / name, src / name)
    return src


def build_wheel(src: Path, out: Path) -> Path:
    """The wheel built from the build inputs in ``src``, written to ``out``."""
    build = subprocess.run(
        [sys.executable, "-c",
         f"from setuptools import build_meta; print(build_meta.build_wheel({str(out)!r}))"],
        cwd=src, capture_output=True, text=True, timeout=120)
    assert build.returncode == 0, build.stderr[-4000:]
    return out / build.stdout.strip().splitlines()[-1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """A wheel built from a clean copy of the build inputs."""
    return build_wheel(copy_build_inputs(tmp_path_factory.mktemp("src")),
                       tmp_path_factory.mktemp("dist"))


def test_wheel_holds_every_module_and_the_shipped_assets(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    modules = {p.relative_to(ROOT).as_posix() for p in (ROOT / "oceanlab").rglob("*.py")
               if "__pycache__" not in p.parts}
    assert modules - names == set()
    shipped = {"oceanlab/" + p.relative_to(ROOT).as_posix() for p in SHIPPED}
    assert "oceanlab/assets/bundle-cpu/manifest.json" in shipped
    assert shipped - names == set()
    assert not [n for n in names if n.startswith("oceanlab/assets/screenshots/")]


def test_wheel_ships_every_bundle_folder_of_the_assets(tmp_path):
    """A second shipped bundle (``assets/bundle-*``) goes into the wheel beside bundle-cpu."""
    for folder in ("src", "dist"):
        (tmp_path / folder).mkdir()
    src = copy_build_inputs(tmp_path / "src")
    (src / "assets" / "bundle-second").mkdir()
    (src / "assets" / "bundle-second" / "manifest.json").write_text("{}")
    names = set(zipfile.ZipFile(build_wheel(src, tmp_path / "dist")).namelist())
    assert {"oceanlab/assets/bundle-cpu/manifest.json",
            "oceanlab/assets/bundle-second/manifest.json"} <= names


def report_paths(pythonpath: Path, cwd: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(pythonpath)}
    run = subprocess.run([sys.executable, "-c", REPORT_PATHS], cwd=cwd, env=env,
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-4000:]
    return json.loads(run.stdout)


def test_installed_wheel_finds_its_own_bundle_from_another_folder(wheel, tmp_path):
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    found = report_paths(site, elsewhere)
    assert Path(found["package"]).is_relative_to(site)
    assert Path(found["bundle"]) == site / "oceanlab" / "assets" / "bundle-cpu"
    assert found["results"] == sorted(p.name for p in SHIPPED if p.parent.name == "results")
    assert found["components"]


def test_checkout_finds_the_top_level_assets_from_another_folder(tmp_path):
    found = report_paths(ROOT, tmp_path)
    assert Path(found["package"]).is_relative_to(ROOT / "oceanlab")
    assert Path(found["bundle"]) == ROOT / "assets" / "bundle-cpu"
