"""A killed run keeps what it finished: a real ``python -m keepaway_lite reproduce`` process, stopped by
SIGTERM (to the parent alone) or Ctrl-C (SIGINT to its whole process group, as a terminal sends it)
once k trials are on disk, inline (``--workers 1``) and on the spawn pool (``--workers 2``).

Each case checks that the k trials seen on disk before the signal are still there, whole; that the
process said in one line what it kept and how to resume, with no traceback; that no process of its
group outlives it (pool workers, the progress Manager, the resource tracker) and no temporary folder
of a trial is left behind; and that a rerun of the same command skips every kept trial (their files
untouched) and finishes the run.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

K = 2
"""Trials that must be on disk before the signal is sent."""
SEEDS = 1
"""Seeds of the smoke profile: 5 trials of 0.05 simulated h (about a second each when the machine is idle)."""
START_SECONDS = 90.0
"""How long the first K trials may take on a loaded 2-core machine."""
STOP_SECONDS = 30.0
"""How long the process (and every process of its group) may take to end after the signal."""
RERUN_SECONDS = 240.0
"""How long the rerun that finishes the run may take."""


_DEFAULT_SIGINT = ("import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); "
                   "os.execv(sys.executable, [sys.executable, *sys.argv[1:]])")
"""Run the rest of the command line with SIGINT at its default: a process inherits an ignored SIGINT
(a shell starts its background jobs so, e.g. ``make test &``), and Python then leaves Ctrl-C ignored."""


def _command(out: Path, workers: int) -> list[str]:
    """The run as a terminal starts it in the foreground, whatever this test's own SIGINT is."""
    return [sys.executable, "-c", _DEFAULT_SIGINT, "-m", "keepaway_lite", "reproduce", "--profile", "smoke",
            "--seeds", str(SEEDS), "--workers", str(workers), "--out", str(out), "--baseline-episodes", "2",
            "--no-progress"]


def _environment(tmp: Path) -> dict[str, str]:
    return {**os.environ, "MPLBACKEND": "Agg", "TMPDIR": str(tmp), "PYTHONUNBUFFERED": "1"}


def _finished(out: Path) -> dict[str, bytes]:
    """The finished trials in ``out`` (key: the bytes of its done.json); not the temporary folder of a
    trial being written (``.tmp-<key>-...``, renamed into place once whole)."""
    return {p.parent.name: p.read_bytes() for p in sorted((out / "trials").glob("*/done.json"))
            if not p.parent.name.startswith(".")}


def _group(pgid: int) -> list[int]:
    """The processes of the process group ``pgid`` that are still running (not zombies)."""
    pids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            pids.append(int(stat.parent.name))
    return pids


@pytest.mark.parametrize("workers", [1, 2], ids=["inline", "pool"])
@pytest.mark.parametrize("how", ["SIGTERM", "SIGINT"])
def test_a_killed_run_keeps_its_finished_trials_and_a_rerun_skips_them(tmp_path, workers, how):
    out, tmp = tmp_path / "run", tmp_path / "tmp"
    tmp.mkdir()
    proc = subprocess.Popen(_command(out, workers), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=_environment(tmp), start_new_session=True)
    try:
        deadline = time.monotonic() + START_SECONDS
        while len(_finished(out)) < K:
            assert proc.poll() is None, f"the run ended before {K} trials: {proc.communicate()[1].decode()}"
            assert time.monotonic() < deadline, f"{K} trials did not finish within {START_SECONDS:g} s"
            time.sleep(0.05)
        seen = _finished(out)
        if how == "SIGINT":  # Ctrl-C: the terminal signals the whole foreground process group
            os.killpg(proc.pid, signal.SIGINT)
        else:
            os.kill(proc.pid, signal.SIGTERM)
        _, err = proc.communicate(timeout=STOP_SECONDS)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    text = err.decode()
    assert proc.returncode == (143 if how == "SIGTERM" else 130), text
    lines = [line for line in text.splitlines() if line.strip()]
    kept = _finished(out)
    assert len(lines) == 1 and "Traceback" not in text, text
    cause = "stopped by SIGTERM" if how == "SIGTERM" else "interrupted (Ctrl-C)"
    assert lines[0].startswith(f"{cause}: {len(kept)} of {5 * SEEDS} trial(s) finished and kept in {out / 'trials'}")
    assert lines[0].endswith("run the same command again to resume (finished trials are skipped)")
    # every trial seen finished is still there, unchanged, and nothing half-written is
    assert set(seen) <= set(kept) and all(kept[k] == v for k, v in seen.items())
    assert len(kept) < 5 * SEEDS  # the run was cut short: some trials were left to the rerun
    assert sorted(p.name for p in (out / "trials").iterdir()) == sorted(kept)
    # nothing of the run outlives it: workers, the Manager, the resource tracker, temporary folders
    deadline = time.monotonic() + STOP_SECONDS
    while _group(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _group(proc.pid) == []
    assert [p.name for p in tmp.glob("keepaway-*")] == []
    stamps = {k: (out / "trials" / k / "curve.csv").stat().st_mtime_ns for k in kept}
    # the same command again: the kept trials are skipped, the others run, the run completes
    rerun = subprocess.run(_command(out, workers), capture_output=True, env=_environment(tmp),
                           timeout=RERUN_SECONDS)
    assert rerun.returncode == 0, rerun.stderr.decode()
    done = _finished(out)
    assert len(done) == 5 * SEEDS and all(done[k] == v for k, v in kept.items())
    assert all((out / "trials" / k / "curve.csv").stat().st_mtime_ns == ns for k, ns in stamps.items())
    assert (out / "metrics.json").is_file()


def test_a_trials_temporary_folder_is_registered_before_it_exists(tmp_path, monkeypatch):
    """A worker told to stop deletes its trials' temporary folders (executors._leave_worker). A stop
    that came between a folder's creation and its registration once left one behind (a killed pool
    run, on a clean clone): the name is now registered first, then the folder made."""
    import tempfile

    from keepaway_lite.lab import executors

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    real_mkdir = os.mkdir
    registered_first: list[bool] = []

    def mkdir(path, *args):
        registered_first.append(str(path) in executors._WORKER_TEMP)
        return real_mkdir(path, *args)

    monkeypatch.setattr(executors.os, "mkdir", mkdir)
    with executors.worker_temp_dir("keepaway-test-") as folder:
        assert Path(folder).is_dir() and Path(folder).parent == tmp_path and folder in executors._WORKER_TEMP
        (Path(folder) / "f").write_text("x")
    assert registered_first == [True]
    assert not Path(folder).exists() and folder not in executors._WORKER_TEMP
