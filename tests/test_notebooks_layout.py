"""The notebooks as committed: one template, a smoke flag, and only the outputs nbval compares."""
from __future__ import annotations

import ast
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


# -- the course: links between neighbours, exercises with solutions and checks -------------------------


#: Numbers of the lessons still being converted to the course layout (prev/next links, exercise triples):
#: their checks below are expected failures until then. Remove a number when its notebook is done.
PENDING: set[str] = set()


def _pending(path):
    return pytest.mark.xfail(path.name[:2] in PENDING, reason=f"{path.name} is being converted", strict=False)


def _cells(path):
    return json.loads(path.read_text())["cells"]


def _src(cell):
    return "".join(cell["source"]) if isinstance(cell["source"], list) else cell["source"]


def _tags(cell):
    return cell.get("metadata", {}).get("tags", [])


def test_there_is_a_start_here_notebook():
    assert NOTEBOOKS and NOTEBOOKS[0].name == "00_start_here.ipynb"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_links_to_its_neighbours(path, request):
    """Notebook NN links to NN-1 and NN+1 (markdown links to the .ipynb files), where those exist."""
    request.applymarker(_pending(path))
    by_number = {int(p.name[:2]): p for p in NOTEBOOKS}
    n = int(path.name[:2])
    text = " ".join(_src(c) for c in _cells(path) if c["cell_type"] == "markdown")
    for m in (n - 1, n + 1):
        if m in by_number:
            assert f"]({by_number[m].name})" in text, f"{path.name} has no markdown link to {by_number[m].name}"


def test_start_here_links_to_every_notebook():
    text = " ".join(_src(c) for c in _cells(NOTEBOOKS[0]) if c["cell_type"] == "markdown")
    missing = [p.name for p in NOTEBOOKS[1:] if f"]({p.name})" not in text]
    assert not missing, f"00_start_here.ipynb does not link to {missing}"


def _defined_names(code):
    return {n.name for n in ast.parse(code).body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}


def _triples(cells):
    """(exercise, solution, check) cells in that order; markdown cells may sit between them."""
    out = []
    for k, c in enumerate(cells):
        if "exercise" not in _tags(c):
            continue
        rest = [d for d in cells[k + 1:]]
        sol = next((d for d in rest if {"solution", "exercise"} & set(_tags(d))), None)
        if sol is None or "solution" not in _tags(sol):
            continue
        after = rest[rest.index(sol) + 1:]
        chk = next((d for d in after if {"check", "exercise"} & set(_tags(d))), None)
        if chk is not None and "check" in _tags(chk):
            out.append((c, sol, chk))
    return out


CLOSING = {"10_course_summary.ipynb"}
"""The course's closing page: its exercises are projects (no code to fill in, no self-check)."""


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_exercises_have_a_solution_and_a_check(path, request):
    from keepaway_lite.course.exercises import solution_code

    request.applymarker(_pending(path))
    cells = _cells(path)
    triples = _triples(cells)
    if path.name in CLOSING:
        assert not triples and "## Exercises" in " ".join(_src(c) for c in cells), \
            f"{path.name}, the closing page, sets projects under '## Exercises', not checked exercises"
        return
    assert triples, f"{path.name} has no exercise -> solution -> check triple (cell tags)"
    assert len(triples) == sum("exercise" in _tags(c) for c in cells), f"{path.name}: an exercise lacks its solution or check"
    for ex, sol, chk in triples:
        assert ex["cell_type"] == "code" and "raise NotImplementedError" in _src(ex)
        assert sol["cell_type"] == "markdown" and "<details><summary>Solution</summary>" in _src(sol)
        code = solution_code(sol)
        compile(code, f"{path.name}:solution", "exec")
        assert _defined_names(_src(ex)) and _defined_names(_src(ex)) <= _defined_names(code), \
            f"{path.name}: the solution must define what the exercise asks for ({_defined_names(_src(ex))})"
        assert chk["cell_type"] == "code" and ("check_function(" in _src(chk) or "check_value(" in _src(chk))
        # a checked output would differ between the exercise and the solutions version
        assert "# NBVAL_CHECK_OUTPUT" not in _src(chk)


def test_a_notebook_kernel_that_does_not_start_is_started_once_more():
    """The repository's conftest.py retries nbval's kernel start once (two xdist workers can race
    for a kernel's ports); a second failure is raised, not hidden."""
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "conftest.py"
    spec = importlib.util.spec_from_file_location("repo_conftest", path)
    conftest = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(conftest)
    calls = []

    def flaky(*args, **kwargs):
        calls.append(kwargs)
        if len(calls) == 1:
            raise RuntimeError("Kernel didn't respond in 60 seconds")
        return "kernel"

    assert conftest.retrying(flaky)(kernel_name="k") == "kernel" and calls == [{"kernel_name": "k"}] * 2

    def dead(*args, **kwargs):
        calls.append(1)
        raise RuntimeError("Kernel didn't respond in 60 seconds")

    calls.clear()
    with pytest.raises(RuntimeError, match="didn't respond"):
        conftest.retrying(dead)()
    assert len(calls) == conftest.KERNEL_START_TRIES
    from nbval import kernel

    assert getattr(kernel.start_new_kernel, "retried", False)  # this run's nbval is the retrying one
