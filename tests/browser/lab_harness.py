"""Drive a real JupyterLab in Debian's Chromium with Playwright: the helpers the browser tests use.

What is done here, and why (facts checked on the project's machines):

- JupyterLab listens on 127.0.0.1 on a free port with a fixed token; ``--allow-root``
  is added when running as root (CI does), or it exits at once.
- The tracked notebooks must stay byte-identical: autosave is off, checkpoints,
  config, data, runtime, workspaces and settings live in a temporary folder, the
  notebook signature database is in memory, and nothing is ever saved.
- There is no internet: the news and update checks are off.
- The kernel inherits the server's environment: ``KEEPAWAY_FAST=1`` (smoke size),
  ``MPLBACKEND`` unset, so figures come out through the inline backend, and
  ``KEEPAWAY_SOLUTIONS`` unset (``make test``'s run sets it for the solutions build), so
  a check of an exercise left unsolved says so instead of raising.
- The browser is ``/usr/bin/chromium`` (Debian's package), launched by
  Playwright for Python with ``--no-sandbox``; ``playwright install`` is never used.
- Every cell is attached to the page (``windowingMode`` "none"), so the i-th
  ``.jp-Cell`` of the page is the i-th cell of the file.
- A run of notebooks shares one page (:class:`LabPage`): the first opens by its
  address, the next ones from the file browser once the previous tab is closed
  with its changes discarded, so JupyterLab loads once, not once per notebook.

:func:`page_console_errors` is the hook for any other page (an HTML report, a
course-site page): it opens a ``file://`` or ``http://`` address and returns what
the page logged as errors.
"""
from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Sequence

CHROMIUM = Path("/usr/bin/chromium")
#: The course's notebooks (the repository's notebooks/ folder).
NOTEBOOK_DIR = Path(__file__).resolve().parents[2] / "notebooks"
#: The fixed token of the test server (it listens on loopback only).
TOKEN = "keepaway-lite-browser-test"
STDERR_MIME = "application/vnd.jupyter.stderr"
#: Text that shows a widget did not render as controls (``Box(children=`` catches VBox, HBox, GridBox).
WIDGET_FAILURES = ("Box(children=", "Error displaying widget", "Loading widget...")

_SETTINGS = {
    "@jupyterlab/docmanager-extension/plugin.jupyterlab-settings": {"autosave": False},
    "@jupyterlab/apputils-extension/notification.jupyterlab-settings":
        {"fetchNews": "false", "checkForUpdates": False},
    "@jupyterlab/notebook-extension/tracker.jupyterlab-settings": {"windowingMode": "none"},
}


@dataclass(frozen=True)
class LabServer:
    """A running JupyterLab: its base address (``http://127.0.0.1:PORT``), token and root folder."""

    base_url: str
    token: str
    root: Path
    log: Path
    process: Any = field(repr=False, compare=False)

    def lab_url(self, notebook: str) -> str:
        """The address that opens ``notebook`` (a path relative to the root) alone in a reset workspace."""
        return f"{self.base_url}/lab/tree/{notebook}?reset&token={self.token}"

    def api(self, path: str, method: str = "GET") -> Any:
        """Call the server's REST API (``path`` such as ``/api/sessions``); returns the decoded JSON or None."""
        req = urllib.request.Request(f"{self.base_url}{path}", method=method,
                                     headers={"Authorization": f"token {self.token}"})
        with urllib.request.urlopen(req, timeout=10) as resp:
            body = resp.read()
        return json.loads(body) if body else None

    def kernel_state(self, notebook: str) -> str | None:
        """The execution state ("idle", "busy", "starting") of ``notebook``'s kernel, None without a session."""
        for s in self.api("/api/sessions"):
            if s.get("path") == notebook and s.get("kernel"):
                return s["kernel"].get("execution_state")
        return None

    def shutdown_sessions(self) -> None:
        """Stop every kernel the lab started (one per opened notebook)."""
        for s in self.api("/api/sessions"):
            with contextlib.suppress(OSError):
                self.api(f"/api/sessions/{s['id']}", method="DELETE")


def chromium_available() -> bool:
    """Whether Debian's Chromium is installed where the tests look for it."""
    return CHROMIUM.is_file() and os.access(CHROMIUM, os.X_OK)


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def write_lab_settings(settings_dir: Path) -> None:
    """Write the user settings (autosave off, no news or update checks, every cell attached)."""
    for rel, value in _SETTINGS.items():
        path = settings_dir / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(value))


def lab_environment(tmp: Path, base: dict[str, str] | None = None) -> dict[str, str]:
    """The server's (and so the kernel's) environment: smoke size, inline figures, every Jupyter dir in ``tmp``."""
    env = dict(os.environ if base is None else base)
    env.pop("MPLBACKEND", None)
    env.pop("KEEPAWAY_SOLUTIONS", None)  # the student's copies: an unsolved exercise's check only says so
    env["KEEPAWAY_FAST"] = "1"
    env["PYTHONUNBUFFERED"] = "1"
    for var, sub in (("JUPYTER_CONFIG_DIR", "config"), ("JUPYTER_RUNTIME_DIR", "runtime"),
                     ("JUPYTER_DATA_DIR", "data"), ("JUPYTERLAB_WORKSPACES_DIR", "workspaces"),
                     ("JUPYTERLAB_SETTINGS_DIR", "settings"), ("IPYTHONDIR", "ipython")):
        (tmp / sub).mkdir(parents=True, exist_ok=True)
        env[var] = str(tmp / sub)
    return env


def lab_command(root: Path, port: int, checkpoints: Path, token: str = TOKEN) -> list[str]:
    """The ``jupyter lab`` command line (the venv's Python, loopback, no browser, checkpoints elsewhere)."""
    cmd = [sys.executable, "-m", "jupyterlab", "--no-browser", "--ip=127.0.0.1", f"--port={port}",
           "--ServerApp.port_retries=0", f"--IdentityProvider.token={token}",
           f"--ServerApp.root_dir={root}", f"--FileCheckpoints.root_dir={checkpoints}",
           "--NotebookNotary.db_file=:memory:", "--LabApp.news_url=None",
           "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
           "--ServerApp.open_browser=False"]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        cmd.append("--allow-root")
    return cmd


@contextlib.contextmanager
def run_jupyterlab(root: Path, startup_timeout: float = 60.0) -> Iterator[LabServer]:
    """Start JupyterLab on ``root`` (see the module docstring), yield it, stop it and remove its temp dirs.

    ``startup_timeout`` is in seconds. Raises RuntimeError (with the server log) if
    the lab does not answer in time.
    """
    tmp = Path(tempfile.mkdtemp(prefix="kl-lab-"))
    try:
        env = lab_environment(tmp)
        write_lab_settings(Path(env["JUPYTERLAB_SETTINGS_DIR"]))
        (tmp / "checkpoints").mkdir()
        port = free_port()
        log = tmp / "jupyterlab.log"
        with log.open("wb") as fh:
            proc = subprocess.Popen(lab_command(root, port, tmp / "checkpoints"), env=env, cwd=root,
                                    stdout=fh, stderr=subprocess.STDOUT, start_new_session=True)
        server = LabServer(f"http://127.0.0.1:{port}", TOKEN, root, log, proc)
        try:
            deadline = time.monotonic() + startup_timeout
            while True:
                if proc.poll() is not None:
                    raise RuntimeError(f"jupyter lab exited with code {proc.returncode}:\n{log.read_text()[-3000:]}")
                try:
                    server.api("/api/status")
                    break
                except OSError:
                    if time.monotonic() > deadline:
                        raise RuntimeError(f"jupyter lab did not answer within {startup_timeout} s:\n"
                                           f"{log.read_text()[-3000:]}") from None
                    time.sleep(0.3)
            yield server
        finally:
            with contextlib.suppress(Exception):
                server.shutdown_sessions()
            proc.terminate()
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def launch_chromium(playwright: Any) -> Any:
    """Launch Debian's Chromium headless through Playwright (never a browser of Playwright's own)."""
    return playwright.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=["--no-sandbox"])


# --------------------------------------------------------------------------- any page: console errors


def page_console_errors(browser: Any, url: str, settle_ms: int = 500, timeout_ms: int = 30_000) -> list[str]:
    """Open ``url`` (``file://...`` or ``http://...``) in a new page and return its console errors.

    Collected: console messages of type "error" and uncaught page exceptions,
    from loading until ``settle_ms`` milliseconds after the load event. Failed
    requests count too (a missing figure shows up as an error). The hook for
    checking an HTML report or a course-site page.
    """
    page = browser.new_page()
    errors: list[str] = []
    page.on("console", lambda m: errors.append(f"console.{m.type}: {m.text}") if m.type == "error" else None)
    page.on("pageerror", lambda exc: errors.append(f"uncaught: {exc}"))
    page.on("requestfailed", lambda r: errors.append(f"request failed: {r.url} ({r.failure})"))
    try:
        page.goto(url, wait_until="load", timeout=timeout_ms)
        page.wait_for_timeout(settle_ms)
    finally:
        page.close()
    return errors


# --------------------------------------------------------------------------- notebooks


@dataclass(frozen=True)
class CellOutcome:
    """What one code cell showed after Run All: its index in the file, prompt and error texts."""

    index: int
    prompt: str
    errors: tuple[str, ...]
    failed_widgets: tuple[str, ...]


_CELLS_JS = """
({stderr, failures}) => {
  const cells = Array.from(document.querySelectorAll('.jp-NotebookPanel:not(.lm-mod-hidden) .jp-Notebook .jp-Cell'));
  return cells.map((cell, index) => {
    const isCode = cell.classList.contains('jp-CodeCell');
    const prompt = isCode ? (cell.querySelector('.jp-InputArea-prompt')?.innerText || '').trim() : '';
    const errors = [];
    for (const o of cell.querySelectorAll('.jp-OutputArea-output')) {
      const t = o.innerText || '';
      if (o.getAttribute('data-mime-type') === stderr || t.includes('Traceback')) errors.push(t.slice(0, 600));
    }
    const failed = [];
    const text = cell.querySelector('.jp-Cell-outputArea')?.innerText || '';
    for (const f of failures) if (text.includes(f)) failed.push(f);
    return {index, isCode, prompt, errors, failed};
  });
}
"""


def cell_outcomes(page: Any) -> list[dict]:
    """Every cell of the open notebook: ``index``, ``isCode``, ``prompt``, ``errors``, ``failed`` (widget texts)."""
    return page.evaluate(_CELLS_JS, {"stderr": STDERR_MIME, "failures": list(WIDGET_FAILURES)})


def wait_kernel_idle(page: Any, server: LabServer, notebook: str, timeout: float, settle: float = 1.0) -> None:
    """Wait until ``notebook``'s kernel is idle and no cell shows ``[*]`` for ``settle`` seconds in a row.

    ``timeout`` and ``settle`` are in seconds. Raises TimeoutError naming the notebook.
    """
    deadline = time.monotonic() + timeout
    quiet_since: float | None = None
    while True:
        busy_prompt = page.evaluate(
            "() => Array.from(document.querySelectorAll('.jp-NotebookPanel:not(.lm-mod-hidden) "
            ".jp-InputArea-prompt')).some(p => p.innerText.includes('*'))")
        idle = server.kernel_state(notebook) == "idle" and not busy_prompt
        now = time.monotonic()
        if idle:
            quiet_since = quiet_since if quiet_since is not None else now
            if now - quiet_since >= settle:
                return
        else:
            quiet_since = None
        if now > deadline:
            raise TimeoutError(f"{notebook}: the kernel was not idle within {timeout:.0f} s "
                               f"(state {server.kernel_state(notebook)!r}, a cell still running: {busy_prompt})")
        time.sleep(0.25)


def open_notebook(page: Any, server: LabServer, notebook: str, timeout: float = 90.0) -> None:
    """Open ``notebook`` in the lab and wait until its kernel has started and is idle (``timeout`` in s)."""
    page.goto(server.lab_url(notebook), wait_until="domcontentloaded", timeout=int(timeout * 1000))
    _wait_opened(page, server, notebook, timeout)


def _wait_opened(page: Any, server: LabServer, notebook: str, timeout: float) -> None:
    page.wait_for_selector(".jp-NotebookPanel:not(.lm-mod-hidden) .jp-Notebook .jp-Cell",
                           timeout=int(timeout * 1000))
    deadline = time.monotonic() + timeout
    while server.kernel_state(notebook) is None:
        if time.monotonic() > deadline:
            raise TimeoutError(f"{notebook}: no kernel started within {timeout:.0f} s")
        time.sleep(0.25)
    wait_kernel_idle(page, server, notebook, max(1.0, deadline - time.monotonic()))


def close_notebook(page: Any, timeout: float = 30.0) -> None:
    """File > Close Tab on the open notebook, pressing Discard when JupyterLab asks whether to save it
    (it does after Run All: the outputs changed). Nothing is written to the file. ``timeout`` in s."""
    panels = page.locator(".jp-NotebookPanel")
    count = panels.count()
    page.locator(".lm-MenuBar-item", has_text="File").first.click()
    page.locator('.lm-Menu-item[data-command="application:close"]').first.click()
    dialog = page.locator(".jp-Dialog")
    deadline = time.monotonic() + timeout
    discarded = False
    while panels.count() >= count:
        if not discarded and dialog.count():
            dialog.locator("button", has_text="Discard").first.click()
            discarded = True
        if time.monotonic() > deadline:
            raise TimeoutError(f"the notebook tab did not close within {timeout:.0f} s")
        page.wait_for_timeout(100)


def open_from_file_browser(page: Any, server: LabServer, notebook: str, timeout: float = 90.0) -> None:
    """Open ``notebook`` in the lab already shown on ``page`` as a student does, by double-clicking it
    in the file browser, and wait until its kernel has started and is idle (``timeout`` in s)."""
    name = page.locator(".jp-DirListing-itemText", has_text=re.compile(f"^{re.escape(notebook)}$"))
    item = page.locator(".jp-DirListing-item", has=name).first
    item.wait_for(state="visible", timeout=int(timeout * 1000))
    item.dblclick()
    _wait_opened(page, server, notebook, timeout)


class LabPage:
    """One browser page on a lab, opening notebooks one after the other: the first by its address
    (JupyterLab loads, about 5 s), each next one from the file browser after the previous tab is
    closed (:func:`close_notebook`), as a student goes through the course. After a failure
    (:meth:`reset`) the next notebook is opened by its address again, on a page loaded afresh."""

    def __init__(self, browser: Any, server: LabServer) -> None:
        self.browser, self.server = browser, server
        self.page: Any = None
        self.current: str | None = None

    def open(self, notebook: str, timeout: float = 90.0) -> Any:
        """Open ``notebook`` (the previous one closed, its kernel shut down); returns the page."""
        if self.page is not None and self.current is not None:
            close_notebook(self.page)
            self.server.shutdown_sessions()
            open_from_file_browser(self.page, self.server, notebook, timeout)
        else:
            self.reset()
            self.page = self.browser.new_page(viewport={"width": 1400, "height": 2200})
            open_notebook(self.page, self.server, notebook, timeout)
        self.current = notebook
        return self.page

    def reset(self) -> None:
        """Close the page and stop every kernel: the next :meth:`open` starts from a new page."""
        if self.page is not None:
            with contextlib.suppress(Exception):
                self.page.close()
        self.page, self.current = None, None
        with contextlib.suppress(OSError):
            self.server.shutdown_sessions()


def run_all_cells(page: Any) -> None:
    """Run > Run All Cells, through the menu as a student does."""
    page.locator(".lm-MenuBar-item", has_text="Run").first.click()
    page.locator('.lm-Menu-item[data-command="runmenu:run-all"]').first.click()


# --------------------------------------------------------------------------- widgets

#: Top-level widget views of the open notebook (an Output widget holds output areas of its own), each
#: marked with ``data-kl-widget=K`` so Playwright can find it again.
_WIDGETS_JS = """
() => {
  const outs = Array.from(document.querySelectorAll(
    '.jp-NotebookPanel:not(.lm-mod-hidden) .jp-Cell-outputArea > .jp-OutputArea-child > .jp-OutputArea-output'))
    .filter(o => o.querySelector(':scope > .jupyter-widgets'));
  document.querySelectorAll('[data-kl-widget]').forEach(o => o.removeAttribute('data-kl-widget'));
  outs.forEach((o, k) => o.setAttribute('data-kl-widget', String(k)));
  return outs.length;
}
"""

_SIGNATURE_JS = """
(k) => {
  const box = document.querySelector(`[data-kl-widget="${k}"]`);
  const parts = [];
  for (const el of box.querySelectorAll('.widget-output')) parts.push(el.innerHTML);
  for (const el of box.querySelectorAll('img')) if (!el.closest('.widget-output')) parts.push(el.src);
  for (const el of box.querySelectorAll('.widget-html-content')) parts.push(el.innerText);
  return parts.join('\\n');
}
"""


def widget_count(page: Any) -> int:
    """How many top-level widget views the open notebook shows."""
    return int(page.evaluate(_WIDGETS_JS))


def widget_output(page: Any, k: int) -> str:
    """A fingerprint of widget ``k``'s output (Output areas, images, HTML labels; not its controls)."""
    return str(page.evaluate(_SIGNATURE_JS, k))


def _widget_box(page: Any, k: int) -> Any:
    return page.locator(f'[data-kl-widget="{k}"]')


def _wait_change(page: Any, server: LabServer, notebook: str, k: int, before: str, timeout: float) -> bool:
    """Wait for widget ``k``'s output to differ from ``before`` and settle; False once the kernel idles unchanged."""
    deadline = time.monotonic() + timeout
    page.wait_for_timeout(300)
    idle_since: float | None = None
    while time.monotonic() < deadline:
        now_sig = widget_output(page, k)
        idle = server.kernel_state(notebook) == "idle"
        if now_sig != before and idle:
            page.wait_for_timeout(300)  # let the last messages land
            return widget_output(page, k) != before
        if idle:
            idle_since = idle_since or time.monotonic()
            if time.monotonic() - idle_since > 1.5:
                return False
        else:
            idle_since = None
        time.sleep(0.2)
    return False


@dataclass(frozen=True)
class Interaction:
    """One action on a widget (press Run, or move a slider) and whether its output changed."""

    widget: int
    action: str
    changed: bool
    seconds: float


def exercise_widgets(page: Any, server: LabServer, notebook: str, timeout: float = 60.0) -> list[Interaction]:
    """Press each widget's Run button, then move each of its sliders one step (pressing Run right after
    the move, if the widget has one).

    A slider moves with the keyboard (one step right, or left at its maximum)
    on its handle. After each action the widget's output must change within
    ``timeout`` seconds; the returned list says, per action, whether it did.
    """
    done: list[Interaction] = []
    for k in range(widget_count(page)):
        box = _widget_box(page, k)
        box.scroll_into_view_if_needed()
        run = box.locator("button.widget-button:not(.widget-output button)", has_text="Run")
        has_run = run.count() > 0
        if has_run:
            before, t0 = widget_output(page, k), time.monotonic()
            run.first.click()
            done.append(Interaction(k, "press Run", _wait_change(page, server, notebook, k, before, timeout),
                                    time.monotonic() - t0))
        sliders = box.locator(".widget-slider .noUi-handle")
        for j in range(sliders.count()):
            handle = sliders.nth(j)
            before, t0 = widget_output(page, k), time.monotonic()
            now, top = handle.get_attribute("aria-valuenow"), handle.get_attribute("aria-valuemax")
            at_max = now is not None and top is not None and float(now) >= float(top)
            handle.focus()
            handle.press("ArrowLeft" if at_max else "ArrowRight")
            label = f"move slider {j + 1}"
            if has_run:
                label += ", then press Run"
                run.first.click()
            changed = _wait_change(page, server, notebook, k, before, timeout)
            done.append(Interaction(k, label, changed, time.monotonic() - t0))
    return done


def notebook_cells(path: Path) -> list[dict]:
    """The cells of a notebook file (its JSON ``cells``)."""
    return json.loads(path.read_text())["cells"]


def tags(cell: dict) -> Sequence[str]:
    """A cell's tags."""
    return cell.get("metadata", {}).get("tags", [])
