"""Issue 25 items 4-5: the README is a user's page, the docs' tutorial runs as written, and the
generated references (formulation keys, thesis equations) are not stale."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from mpctrack.thesis_map import equations_in, markdown, thesis_map

ROOT = Path(__file__).resolve().parents[1]
FENCE = re.compile(r'^```(\w+)(?: title="([^"]+)")?\n(.*?)^```', re.S | re.M)


def blocks(path: Path) -> list[tuple[str, str | None, str]]:
    """``(language, title, code)`` of every fenced block of a Markdown file, in order."""
    return [(m.group(1), m.group(2), m.group(3)) for m in FENCE.finditer(path.read_text())]


def test_readme_is_a_short_users_page():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 150
    for must in ("pip install -e .", "mpctrack reproduce all --quick", "python -m pytest",
                 "mpctrack compare", "docs/"):
        assert must in text, must
    assert "mutmut" not in text  # the testing notes live in docs/explanation/testing.md


def test_the_tutorial_runs_as_written(tmp_path):
    """Titled Python blocks are files to save, other Python blocks and sh blocks run in
    order in one fresh directory, with this interpreter's ``mpctrack`` first on PATH."""
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    env["MPLBACKEND"] = "Agg"
    ran = 0
    for lang, title, code in blocks(ROOT / "docs" / "tutorial.md"):
        if title:
            (tmp_path / title).write_text(code)
            continue
        if lang == "python":
            cmd = [sys.executable, "-c", code]
        elif lang == "sh":
            cmd = ["bash", "-euo", "pipefail", "-c", code]
        else:
            continue  # console: set-up commands shown, not run (the suite is installed)
        done = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True,
                              timeout=600)
        assert done.returncode == 0, f"{code}\n--- stdout\n{done.stdout}\n--- stderr\n" \
                                     f"{done.stderr}"
        ran += 1
    assert ran >= 6
    assert (tmp_path / "runs" / "tutorial-compare" / "report.md").exists()


def test_docs_thesis_map_is_generated_from_the_docstrings():
    assert (ROOT / "docs" / "thesis-map.md").read_text() == markdown(), (
        "docs/thesis-map.md is stale: run `mpctrack thesis --markdown > docs/thesis-map.md`")


@pytest.mark.parametrize(("text", "eqs"), [
    ("eq. (5.2)", ["5.2"]), ("Eq. 4.1", ["4.1"]), ("eqs. 5.14–5.16", ["5.14", "5.15", "5.16"]),
    ("Eq. (5.7, 5.11)", ["5.7", "5.11"]), ("see 5.2 and 3.1", []),
])
def test_equation_citations_are_read_as_written(text, eqs):
    assert equations_in(text) == eqs


def test_the_thesis_costs_are_found_by_their_equation_numbers():
    found = thesis_map()
    where = {eq: {s.where for s in sites} for eq, sites in found.items()}
    assert "mpctrack.costs.thesis:range_cost" in where["5.2"]
    assert any("guidance" in w for w in where["4.1"])
    assert any(w.startswith("mpctrack.games") for w in where["6.1"])
