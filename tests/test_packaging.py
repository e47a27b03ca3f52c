"""The shipped formulations live in the top-level ``formulations/`` and install as package
data: ``mpctrack run NAME`` works from any directory after an editable install (this
checkout) and after a regular, non-editable install of a built wheel."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import mpctrack
from mpctrack.problem.load import find_formulation, formulation_dir

ROOT = Path(mpctrack.__file__).parent.parent
SHIPPED = sorted(p.name for p in (ROOT / "formulations").glob("*.toml"))


def test_top_level_formulations_are_the_shipped_ones():
    assert len(SHIPPED) >= 19
    assert sorted(p.name for p in formulation_dir().glob("*.toml")) == SHIPPED
    assert find_formulation("ch5-road-simple").is_file()


def test_every_subpackage_is_listed_for_installation():
    """pyproject.toml lists the packages (discovery cannot map formulations/): a new
    subpackage must be added there, or a regular install would leave it out."""
    import tomllib

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
                 ["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts)
             for p in (ROOT / "mpctrack").rglob("__init__.py")}
    assert found | {"mpctrack.formulations"} == listed, sorted(found ^ listed)


def test_no_formulations_left_inside_the_package_tree():
    assert not list((ROOT / "mpctrack").rglob("*.toml"))


@pytest.mark.slow
def test_a_regular_install_finds_formulations_from_another_directory(tmp_path):
    wheels = tmp_path / "wheels"
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
           str(ROOT), "-w", str(wheels)]
    subprocess.run(cmd, check=True, capture_output=True, cwd=tmp_path)
    (wheel,) = wheels.glob("mpctrack-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert sorted(n.rsplit("/", 1)[1] for n in names
                  if n.startswith("mpctrack/formulations/") and n.endswith(".toml")) == SHIPPED
    ep = next(n for n in names if n.endswith("entry_points.txt"))
    text = zipfile.ZipFile(wheel).read(ep).decode()
    assert "[mpctrack.planners]" in text and "[mpctrack.tables]" in text
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target",
                    str(target), str(wheel)], check=True, capture_output=True)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {**os.environ, "PYTHONPATH": str(target)}
    where = subprocess.run([sys.executable, "-c", "import mpctrack; print(mpctrack.__file__)"],
                           cwd=elsewhere, env=env, capture_output=True, text=True, check=True)
    assert where.stdout.strip().startswith(str(target)), where.stdout
    run = subprocess.run([sys.executable, "-m", "mpctrack", "run", "ch5-road-simple",
                          "--duration", "30", "--out", str(elsewhere / "out")],
                         cwd=elsewhere, env=env, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert (elsewhere / "out" / "results.jsonl").is_file()
