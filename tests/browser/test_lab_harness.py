"""The browser harness itself, on pages and a notebook made for the purpose: it must see what it claims to.

A tiny notebook (in a temporary folder, its own JupyterLab) holds a slider wired
to an Output, a Run button that changes nothing, a slider read by a Run button, an error on purpose in a cell
tagged ``raises-exception``, one untagged error and a widget shown only as text;
the checks must find each; a second notebook is then opened in the same page, from the file
browser. Two tiny HTML pages test :func:`page_console_errors`,
the hook for the main job's report page.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Iterator

import lab_harness
import pytest


def _code(src: str, tags: list[str] | None = None) -> dict:
    return {"cell_type": "code", "execution_count": None, "metadata": {"tags": tags or []},
            "outputs": [], "source": src}


TINY = {
    "nbformat": 4, "nbformat_minor": 5,
    "metadata": {"kernelspec": {"name": "python3", "display_name": "Python 3", "language": "python"}},
    "cells": [
        {"cell_type": "markdown", "metadata": {}, "source": "# tiny"},
        _code("import os\nimport ipywidgets as w\nprint(os.environ.get('KEEPAWAY_FAST'), os.environ.get('MPLBACKEND'), "
              "os.environ.get('KEEPAWAY_SOLUTIONS'))"),
        _code("s = w.IntSlider(value=3, min=0, max=10)\nout = w.Output()\n"
              "s.observe(lambda ch: (out.clear_output(), out.append_stdout(f'value {ch.new}')), names='value')\n"
              "w.VBox([s, out])"),
        _code("b = w.Button(description='Run')\nstill = w.Output()\nwith still: print('never changes')\n"
              "b.on_click(lambda _: None)\nw.VBox([b, still])"),
        _code("t = w.IntSlider(value=1, min=0, max=5)\ngo = w.Button(description='Run')\nshown = w.Output()\n"
              "go.on_click(lambda _: (shown.clear_output(), shown.append_stdout(f'ran with {t.value}')))\n"
              "w.VBox([t, go, shown])"),
        _code("raise ValueError('on purpose')", ["raises-exception"]),
        _code("print(repr(w.VBox([w.Label('x')])))"),
        _code("1 / 0"),
        _code("print('after the error')"),
    ],
}


#: A second notebook, opened after the first in the same page (from the file browser).
NEXT = {**TINY, "cells": [_code("print('second notebook')")]}


@pytest.fixture(scope="module")
def tiny_lab(tmp_path_factory: pytest.TempPathFactory) -> Iterator[lab_harness.LabServer]:
    root = tmp_path_factory.mktemp("tiny-notebooks")
    (root / "tiny.ipynb").write_text(json.dumps(TINY))
    (root / "tiny_next.ipynb").write_text(json.dumps(NEXT))
    with lab_harness.run_jupyterlab(root) as server:
        yield server


def test_the_harness_sees_errors_widgets_and_changes(tiny_lab: lab_harness.LabServer, browser) -> None:
    before = {name: (tiny_lab.root / name).read_bytes() for name in ("tiny.ipynb", "tiny_next.ipynb")}
    session = lab_harness.LabPage(browser, tiny_lab)
    try:
        page = session.open("tiny.ipynb")
        lab_harness.run_all_cells(page)
        page.wait_for_timeout(500)
        lab_harness.wait_kernel_idle(page, tiny_lab, "tiny.ipynb", 120)
        cells = lab_harness.cell_outcomes(page)
        env_text = page.locator(".jp-Cell").nth(1).locator(".jp-OutputArea-output").inner_text()
        interactions = lab_harness.exercise_widgets(page, tiny_lab, "tiny.ipynb")
        # the next notebook, in the same page: the first tab closed (changes discarded), its kernel
        # shut down, the second opened from the file browser
        page = session.open("tiny_next.ipynb")
        assert page is session.page
        kernels = [s["path"] for s in tiny_lab.api("/api/sessions")]
        lab_harness.run_all_cells(page)
        page.wait_for_timeout(500)
        lab_harness.wait_kernel_idle(page, tiny_lab, "tiny_next.ipynb", 120)
        next_cells = lab_harness.cell_outcomes(page)
        next_text = page.locator(".jp-Cell").nth(0).locator(".jp-OutputArea-output").inner_text()
        panels = page.locator(".jp-NotebookPanel").count()
    finally:
        session.reset()
    assert kernels == ["tiny_next.ipynb"], f"only the open notebook has a kernel, found {kernels}"
    assert panels == 1, "the first notebook's tab was closed"
    assert len(next_cells) == 1 and next_cells[0]["prompt"].strip("[]: ").isdigit()
    assert next_text.strip() == "second notebook"
    assert len(cells) == len(TINY["cells"])
    fast, backend, solutions = env_text.split()
    assert solutions == "None", "the notebooks run as the student's copies (no KEEPAWAY_SOLUTIONS)"
    assert fast == "1", "the kernel must run at smoke size (KEEPAWAY_FAST=1)"
    assert backend == "None" or "inline" in backend, f"figures must come out inline, MPLBACKEND={backend}"
    assert [c["prompt"].strip("[]: ").isdigit() for c in cells[1:6]] == [True] * 5
    assert cells[5]["errors"] and "on purpose" in cells[5]["errors"][0], "the tagged error is shown"
    assert cells[6]["failed"] == ["Box(children="], "a widget shown as text is caught"
    assert cells[7]["errors"] and "ZeroDivisionError" in cells[7]["errors"][0]
    assert not cells[8]["prompt"].strip("[]: ").isdigit(), "Run All stops at an untagged error"
    assert [(a.widget, a.action, a.changed) for a in interactions] == [
        (0, "move slider 1", True), (1, "press Run", False),
        (2, "press Run", True), (2, "move slider 1, then press Run", True)]
    after = {name: (tiny_lab.root / name).read_bytes() for name in before}
    assert after == before, "the notebook files were left as they were"


def test_page_console_errors_on_tiny_pages(tmp_path: Path, browser) -> None:
    clean = tmp_path / "clean.html"
    clean.write_text("<!doctype html><title>ok</title><p>fine</p><script>console.log('hello')</script>")
    broken = tmp_path / "broken.html"
    broken.write_text("<!doctype html><title>bad</title><img src='missing.png'>"
                      "<script>console.error('boom'); undefinedFunction();</script>")
    assert lab_harness.page_console_errors(browser, clean.as_uri()) == []
    errors = lab_harness.page_console_errors(browser, broken.as_uri())
    assert any("boom" in e for e in errors), errors
    assert any(e.startswith("uncaught:") and "undefinedFunction" in e for e in errors), errors
    assert any("missing.png" in e for e in errors), errors
