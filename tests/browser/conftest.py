"""Fixtures of the real-browser tests: one JupyterLab on the notebooks, one headless Chromium.

These tests run only where Debian's Chromium is installed (/usr/bin/chromium,
``apt-get install -y chromium``; .ci/run installs it). Elsewhere every test here
is skipped with the reason "browser test skipped: no Chromium at /usr/bin/chromium"
(``pytest -rs`` prints it).
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Iterator

import lab_harness
import pytest

SKIP_REASON = f"browser test skipped: no Chromium at {lab_harness.CHROMIUM}"
#: Seconds each notebook took in the browser (open, Run All, widgets), for the summary.
TIMINGS: dict[str, float] = {}


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    here = Path(__file__).resolve().parent
    if lab_harness.chromium_available():
        return
    for item in items:
        if here in Path(str(item.fspath)).resolve().parents:
            item.add_marker(pytest.mark.skip(reason=SKIP_REASON))


def pytest_terminal_summary(terminalreporter: Any) -> None:
    if TIMINGS:
        terminalreporter.write_sep("-", "notebooks in JupyterLab + Chromium (seconds: open, Run All, widgets)")
        for name, secs in TIMINGS.items():
            terminalreporter.write_line(f"{name:45s} {secs:6.1f}")
        terminalreporter.write_line(f"{'total':45s} {sum(TIMINGS.values()):6.1f}")


@pytest.fixture(scope="session")
def browser() -> Iterator[Any]:
    """Debian's Chromium, headless, driven by Playwright (never a browser Playwright downloads)."""
    sync_api = pytest.importorskip("playwright.sync_api", reason="Playwright for Python is not installed")
    with sync_api.sync_playwright() as p:
        b = lab_harness.launch_chromium(p)
        try:
            yield b
        finally:
            b.close()


@pytest.fixture(scope="session")
def lab() -> Iterator[lab_harness.LabServer]:
    """JupyterLab on notebooks/ (loopback, fixed token, autosave off, KEEPAWAY_FAST=1)."""
    with lab_harness.run_jupyterlab(lab_harness.NOTEBOOK_DIR) as server:
        yield server


@pytest.fixture(scope="module")
def lab_page(lab: lab_harness.LabServer, browser: Any) -> Iterator[lab_harness.LabPage]:
    """One page on the lab for a module's notebooks, opened one after the other (lab_harness.LabPage)."""
    session = lab_harness.LabPage(browser, lab)
    try:
        yield session
    finally:
        session.reset()


@pytest.fixture()
def stopwatch(request: pytest.FixtureRequest) -> Iterator[None]:
    t0 = time.monotonic()
    yield
    TIMINGS[request.node.callspec.id if hasattr(request.node, "callspec") else request.node.name] = (
        time.monotonic() - t0)
