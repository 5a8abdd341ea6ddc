"""Every notebook in a real JupyterLab, in Debian's Chromium (first half of notebooks/): Run All,
no error, widgets that answer (what is checked: jupyterlab_checks)."""
from __future__ import annotations

from pathlib import Path

import jupyterlab_checks as checks
import lab_harness
import pytest

#: Taken at collection, before any notebook is opened.
BEFORE = checks.digests()
CHECKPOINTS_BEFORE = (lab_harness.NOTEBOOK_DIR / ".ipynb_checkpoints").exists()


def test_there_are_notebooks() -> None:
    assert len(checks.NOTEBOOKS) >= 7, (f"expected the course's notebooks in {lab_harness.NOTEBOOK_DIR.name}/, "
                                        f"found {len(checks.NOTEBOOKS)}")


@pytest.mark.parametrize("path", checks.half(0), ids=lambda p: p.stem)
def test_notebook_runs_and_its_widgets_answer(path: Path, lab_page: lab_harness.LabPage, stopwatch) -> None:
    checks.run_notebook(path, lab_page)


def test_tracked_notebooks_untouched() -> None:
    checks.assert_untouched(BEFORE, CHECKPOINTS_BEFORE)
