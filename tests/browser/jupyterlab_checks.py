"""What the real-browser notebook tests check, shared by their two modules (test_jupyterlab_first
and test_jupyterlab_second, each half of the notebooks, so pytest-xdist's ``--dist loadscope``
runs the halves on two workers, each with its own JupyterLab).

For each notebook in notebooks/ (a glob, so new ones are picked up), in order in one page (the
first by its address, the next from the file browser once the previous tab is closed): open it,
Run > Run All Cells at smoke size (KEEPAWAY_FAST=1), wait for an idle kernel,
then require

- every code cell ran (a number in its prompt);
- no error output (stderr or a traceback) except in a cell tagged ``raises-exception``;
- every widget drew as controls (no text repr such as ``VBox(children=``, no
  "Error displaying widget");
- moving each slider of a widget changes its output (pressing its Run button
  right after the move, if it has one); a widget with a Run button and no slider
  changes its output when Run is pressed.

Each module ends by checking that the tracked notebooks are byte-identical afterwards.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

import lab_harness
from lab_harness import NOTEBOOK_DIR

NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
#: Seconds Run All may take for one notebook at smoke size.
RUN_ALL_TIMEOUT = 240.0


def half(k: int) -> list[Path]:
    """The first (k = 0) or the second (k = 1) half of the notebooks, in order."""
    cut = (len(NOTEBOOKS) + 1) // 2
    return NOTEBOOKS[:cut] if k == 0 else NOTEBOOKS[cut:]


def digests() -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(NOTEBOOK_DIR.glob("*.ipynb"))}


def notebook_problems(path: Path, cells: list[dict], interactions: list[lab_harness.Interaction]) -> list[str]:
    source = lab_harness.notebook_cells(path)
    problems: list[str] = []
    if len(cells) != len(source):
        problems.append(f"the page shows {len(cells)} cells, the file has {len(source)}")
    for shown, cell in zip(cells, source):
        i = shown["index"]
        if cell["cell_type"] == "code":
            if not shown["prompt"].strip("[]: ").isdigit():
                problems.append(f"cell {i} did not run (prompt {shown['prompt']!r})")
            if shown["errors"] and "raises-exception" not in lab_harness.tags(cell):
                problems.append(f"cell {i} shows an error output: {shown['errors'][0][:400]!r}")
        for text in shown["failed"]:
            problems.append(f"cell {i}: a widget did not render as controls ({text!r} shown)")
    for k in sorted({a.widget for a in interactions}):
        acts = [a for a in interactions if a.widget == k]
        moves = [a for a in acts if a.action.startswith("move")]
        for a in moves or acts:
            if not a.changed:
                problems.append(f"widget {k + 1}: '{a.action}' did not change its output")
    return problems


def run_notebook(path: Path, lab_page: lab_harness.LabPage) -> None:
    """Open ``path`` on ``lab_page`` (after the notebook before it, in the module's one page), Run All,
    exercise its widgets; AssertionError listing every problem. After any failure the page is
    dropped, so the next notebook starts on a fresh one."""
    lab = lab_page.server
    try:
        page = lab_page.open(path.name)
        lab_harness.run_all_cells(page)
        page.wait_for_timeout(500)
        lab_harness.wait_kernel_idle(page, lab, path.name, RUN_ALL_TIMEOUT)
        cells = lab_harness.cell_outcomes(page)
        interactions = lab_harness.exercise_widgets(page, lab, path.name)
        found = notebook_problems(path, cells, interactions)
        assert not found, f"{path.name} in JupyterLab:\n  " + "\n  ".join(found)
    except BaseException:
        lab_page.reset()
        raise


def assert_untouched(before: dict[str, str], checkpoints_before: bool) -> None:
    after = digests()
    changed = sorted(n for n in before.keys() | after.keys() if before.get(n) != after.get(n))
    assert not changed, f"the browser tests changed (or added) notebooks: {changed}"
    appeared = (NOTEBOOK_DIR / ".ipynb_checkpoints").exists() and not checkpoints_before
    assert not appeared, "a checkpoint folder appeared in notebooks/"
