"""The notebooks as committed: one template, a smoke flag, and only the outputs nbval compares."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("[0-9][0-9]_*.ipynb"))
SECTIONS = ("aim", "theory", "practice", "discussion", "exercises")


def test_the_notebooks_are_there():
    assert len(NOTEBOOKS) >= 3


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_follows_the_template(path):
    nb = json.loads(path.read_text())
    # a section is a heading ("## Theory") or a bold lead-in ("**Aim.**")
    headings = " ".join(
        line.lower() for c in nb["cells"] if c["cell_type"] == "markdown"
        for line in "".join(c["source"]).splitlines() if line.startswith(("#", "**"))
    )
    missing = [s for s in SECTIONS if s not in headings]
    assert not missing, f"{path.name} lacks the template sections {missing}"
    code = ["".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "code"]
    assert any("KEEPAWAY_FAST" in src for src in code[:3]), f"{path.name} reads no smoke flag early"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_only_checked_cells_keep_small_text_outputs(path):
    nb = json.loads(path.read_text())
    for i, c in enumerate(nb["cells"]):
        if c["cell_type"] != "code":
            continue
        checked = "# NBVAL_CHECK_OUTPUT" in "".join(c["source"])
        if not checked:
            assert c["outputs"] == [], f"{path.name} cell {i} keeps outputs: run `make notebook-outputs`"
        for out in c["outputs"]:
            data = out.get("data", {})
            assert set(data) <= {"text/plain"}, f"{path.name} cell {i} keeps {set(data)}"
    assert path.stat().st_size < 200_000, f"{path.name} is {path.stat().st_size} bytes"
