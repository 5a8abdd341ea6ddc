"""The resumable trial runner: each trial in its own directory under
``OUT/trials/<task>-<arm>-s<seed>/``, run on a ``concurrent.futures`` executor
(in this process, a local spawn process pool, or a Dask distributed cluster).

One code path for every executor, and no shared filesystem needed: the client
(this process) sends a worker the trial's spec, its full identity and the policy
files of the trials it reuses, as bytes; the worker runs the trial in a temporary
folder of its own and returns every file of it (``{relative name: bytes}``) with
its summary; the client writes them into ``OUT/trials/<key>/`` atomically (a
temporary sibling renamed into place), so a trial directory either holds a
finished trial or does not exist.

A trial writes ``curve.csv`` (one row per episode), ``keeper<i>.npz`` / ``.json``
(the learned policies), ``prq_keeper<i>.npz`` (the reuse arms' choice histories),
whatever else :func:`~keepaway_lite.lab.training.learn_trial` writes, and ``done.json``:
the summary, the trial's full spec (:func:`~keepaway_lite.lab.provenance.trial_identity`)
and its provenance (:func:`~keepaway_lite.lab.provenance.environment` of the machine
that ran it, and the wall time).

Each trial is written the moment it finishes, whatever the executor (the inline
one included), with SIGINT and SIGTERM held back during the write; Ctrl-C or a
SIGTERM stops the run at once (:class:`RunInterrupted`: what was kept, how to
resume), the pool's workers with it. A worker process ignores SIGINT (the parent
decides) and ends itself if its parent disappears.

A rerun skips every finished trial whose recorded spec equals the one asked for
(the spec includes the fingerprint of the code that decides outcomes,
:func:`~keepaway_lite.lab.provenance.code_fingerprint`, so a trial made by other code is
not reused).
A finished trial whose spec differs is never reused: the run stops with
:class:`SpecMismatchError` naming the trials and fields, unless
``replace_mismatched`` (then those trials run afresh). A dependency finished on
disk is ready whether or not it is in the run's plan.

Where trials run: :mod:`keepaway_lite.lab.executors`; the progress bar (moved from inside the
trials): :mod:`keepaway_lite.lab.progress`; atomic writes and interruptions:
:mod:`keepaway_lite.lab.safe_io`.
"""
from __future__ import annotations

import concurrent.futures as cf
import contextlib
import io
import json
import os
import shutil
import time
import uuid
import zipfile
from pathlib import Path, PurePosixPath
from typing import Any, Callable, Sequence
from typing import Mapping as TMapping

from keepaway_lite.lab import provenance
from keepaway_lite.lab.executors import _InlineExecutor, worker_temp_dir
from keepaway_lite.lab.progress import Progress, _Channel
from keepaway_lite.lab.protocol import ADDED_PARAMS, TrialSpec, reuse_folder_keepers
from keepaway_lite.lab.provenance import (
    CODE_FIELD,
    environment,
    spec_differences,
    trial_identity,
)
from keepaway_lite.lab.safe_io import (
    RunInterrupted,
    interrupt_cause,
    signals_deferred,
)
from keepaway_lite.lab.training import learn_trial

#: Seconds between two looks at the progress channel while trials run.
POLL_SECONDS = 0.5
#: How many differing fields a mismatch error lists per trial.
MAX_LISTED_DIFFERENCES = 8


#: The key under which :class:`SpecMismatchError` lists the cached baselines' differences.
BASELINES_FILE = "baselines.json"


class SpecMismatchError(ValueError):
    """Finished trials on disk whose recorded spec differs from the one asked for (and, under the key
    :data:`BASELINES_FILE`, cached baselines made otherwise)."""

    def __init__(self, out_dir: str | Path, mismatched: TMapping[str, Sequence[str]]) -> None:
        self.mismatched = {k: list(v) for k, v in mismatched.items()}
        n_trials = sum(k != BASELINES_FILE for k in mismatched)
        what = [f"{n_trials} finished trial(s) whose spec differs"] if n_trials else []
        what += ["baselines whose identity differs"] if BASELINES_FILE in mismatched else []
        lines = [f"{Path(out_dir)} holds {' and '.join(what)} from this run's (recorded -> asked for):"]
        for key, diffs in mismatched.items():
            own = [d for d in diffs if not d.startswith("reuses.")]
            reused = sorted({d.split(".")[1] for d in diffs if d.startswith("reuses.")})
            shown = own[:MAX_LISTED_DIFFERENCES]
            more = len(own) - len(shown)
            parts = shown + ([f"and {more} more"] if more > 0 else [])
            parts += [f"the trials it reuses differ ({', '.join(reused)})"] if reused else []
            lines.append(f"  {key}: " + "; ".join(parts))
        lines.append("Use another output folder, or pass --replace-mismatched (replace_mismatched=True) "
                     "to run those afresh.")
        super().__init__("\n".join(lines))


# --------------------------------------------------------------------------- the folders


def trial_dir(out_dir: str | Path, key: str) -> Path:
    """Where the trial ``key`` keeps its files."""
    return Path(out_dir) / "trials" / key


def is_done(out_dir: str | Path, key: str) -> bool:
    """Whether the trial finished (its ``done.json`` exists)."""
    return (trial_dir(out_dir, key) / "done.json").is_file()


class CorruptTrialError(ValueError):
    """A trial's ``done.json`` that cannot be read back (truncated, not JSON, not an object)."""


def read_done(out_dir: str | Path, key: str) -> dict[str, Any] | None:
    """The ``done.json`` of a finished trial, or None if it has not finished.

    :class:`CorruptTrialError` (a ValueError) naming the file when it is not a JSON object.
    """
    path = trial_dir(out_dir, key) / "done.json"
    if not path.is_file():
        return None
    try:
        doc = json.loads(path.read_bytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CorruptTrialError(f"{path} is not valid JSON ({exc}): delete that folder or pass "
                                "--replace-mismatched to run the trial again") from None
    if not isinstance(doc, dict):
        raise CorruptTrialError(f"{path} must hold a JSON object, got a {type(doc).__name__}: delete that "
                                "folder or pass --replace-mismatched to run the trial again")
    return doc


def _check_name(name: str) -> PurePosixPath:
    rel = PurePosixPath(name)
    if not name or rel.is_absolute() or ".." in rel.parts or "\\" in name:
        raise ValueError(f"artefact names must be relative paths inside the trial folder, got {name!r}")
    return rel


def read_artefacts(directory: str | Path, pattern: str = "**/*") -> dict[str, bytes]:
    """Every file under ``directory`` matching ``pattern``, as ``{relative posix name: bytes}``."""
    root = Path(directory)
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.glob(pattern)) if p.is_file()}


def write_artefacts(directory: str | Path, files: TMapping[str, bytes]) -> None:
    """Write ``files`` (``{relative posix name: bytes}``) under ``directory``."""
    root = Path(directory)
    for name, data in files.items():
        path = root.joinpath(*_check_name(name).parts)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)


def write_trial(out_dir: str | Path, key: str, files: TMapping[str, bytes]) -> Path:
    """Write a trial's files into ``OUT/trials/<key>/`` atomically; return that folder.

    The files go into a temporary sibling that is renamed into place; a folder
    already there (an unfinished leftover, or a trial being replaced) is moved
    aside first and deleted after. ``files`` must hold ``done.json``.
    """
    if "done.json" not in files:
        raise ValueError(f"the artefacts of trial {key} must hold done.json, got {sorted(files)}")
    final = trial_dir(out_dir, key)
    final.parent.mkdir(parents=True, exist_ok=True)
    tag = f"{os.getpid()}-{uuid.uuid4().hex[:8]}"
    tmp = final.parent / f".tmp-{key}-{tag}"
    try:
        tmp.mkdir()
        write_artefacts(tmp, files)
    except OSError as exc:  # a full disk: name the trial's folder, leave no partial one
        shutil.rmtree(tmp, ignore_errors=True)
        raise OSError(exc.errno, exc.strerror or str(exc), str(final)) from exc
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = final.parent / f".old-{key}-{tag}"
    if final.exists():
        os.replace(final, old)
    os.replace(tmp, final)
    shutil.rmtree(old, ignore_errors=True)
    return final


def policy_artefacts(out_dir: str | Path, key: str) -> dict[str, bytes]:
    """The policy files (``keeper<i>.npz`` / ``.json``) of a finished trial, as bytes.

    ValueError names the folder if the trial has not finished or kept no policies.
    """
    folder = trial_dir(out_dir, key)
    if not (folder / "done.json").is_file():
        raise ValueError(f"trial {key} has not finished: no done.json in {folder}")
    files = read_artefacts(folder, "keeper*.*")
    if not files:
        raise ValueError(f"trial {key} in {folder} kept no policies (deleted by keep_policies='reused'?); "
                         "a trial that reuses it cannot run")
    for name, data in files.items():
        check_policy_file(folder / name, data)
    return files


def check_policy_file(path: Path, data: bytes) -> None:
    """ValueError naming ``path`` if its bytes are not a readable policy file (``.json``: a JSON object;
    ``.npz``: a numpy archive whose arrays all load)."""
    problem = None
    if path.suffix == ".json":
        try:
            if not isinstance(json.loads(data.decode("utf-8")), dict):
                problem = "it must hold a JSON object"
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            problem = f"it is not valid JSON ({exc})"
    elif path.suffix == ".npz":
        try:
            import numpy as np

            with np.load(io.BytesIO(data), allow_pickle=False) as archive:
                for name in archive.files:
                    archive[name]
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            problem = f"it is not a readable numpy archive ({exc})"
    if problem:
        raise ValueError(f"the policy file {path} is corrupted: {problem}; delete the folder {path.parent} "
                         "and run again to make that trial afresh")


# --------------------------------------------------------------------------- identities


def plan_identities(trials: Sequence[TrialSpec], out_dir: str | Path) -> dict[str, dict[str, Any]]:
    """The full identity of every planned trial and of every dependency they reach.

    A planned dependency's identity is computed from its spec; an unplanned one is
    the spec recorded in its ``done.json`` (ValueError if it has not finished).
    """
    by_key = {t.key: t for t in trials}
    memo: dict[str, dict[str, Any]] = {}

    def ident(key: str, needed_by: str) -> dict[str, Any]:
        if key in memo:
            return memo[key]
        if key in by_key:
            spec = by_key[key]
            memo[key] = trial_identity(spec, {d: ident(d, key) for d in spec.dependencies})
        else:
            done = read_done(out_dir, key)
            if done is None:
                raise ValueError(f"trial {needed_by} needs {key}, which is neither finished in "
                                 f"{Path(out_dir)} nor planned")
            memo[key] = done.get("spec") or {"trial": key, "spec": None}
        return memo[key]

    for t in trials:
        ident(t.key, t.key)
    return memo


def verify_run(
    out_dir: str | Path, trials: Sequence[TrialSpec], ignore: Sequence[str] = ("kit_version", CODE_FIELD),
) -> dict[str, list[str]]:
    """Check a run folder against the trials it should hold; return the disagreements by trial.

    A trial disagrees if it has not finished (or its ``done.json`` cannot be read) or if its
    recorded spec differs from the one ``trials`` imply (fields in ``ignore`` left out: by
    default the kit version and the code fingerprint, so a folder made by an earlier release
    of the same protocol still checks; a run into that folder would still refuse it). An
    empty dict: every trial is there, as specified.
    """
    try:
        identities = plan_identities(trials, out_dir)
    except ValueError:  # a dependency neither planned nor finished (or unreadable): check trial by trial
        identities = {}
        for t in trials:
            try:
                identities.update(plan_identities([t], out_dir))
            except ValueError:
                pass
    out: dict[str, list[str]] = {}
    for t in trials:
        try:
            done = read_done(out_dir, t.key)
        except CorruptTrialError as exc:
            out[t.key] = [str(exc)]
            continue
        if done is None:
            out[t.key] = ["not finished (no done.json)"]
            continue
        if t.key not in identities:
            out[t.key] = ["a trial it reuses has not finished"]
            continue
        diffs = spec_differences(done.get("spec"), identities[t.key], ignore=ignore, implied=ADDED_PARAMS)
        if diffs:
            out[t.key] = diffs
    return out


# --------------------------------------------------------------------------- one trial


def execute_trial(
    spec: TrialSpec, identity: TMapping[str, Any], sources: TMapping[str, TMapping[str, bytes]],
    progress: Callable[[float], None] | None = None,
) -> dict[str, Any]:
    """Run one trial in a temporary folder of this process; return ``{"key", "summary", "files"}``.

    The worker side of the runner (safe in a spawned process or on a Dask worker
    with no access to the client's disk). ``sources`` maps each of
    ``spec.dependencies`` to that trial's policy files (``{name: bytes}``);
    ``progress`` gets the simulated hours done so far. ``files`` is every file the
    trial wrote, ``done.json`` (the summary) included; nothing stays behind.
    """
    from keepaway_lite.keepaway.config import parse_task

    missing = [d for d in spec.dependencies if d not in sources]
    if missing:
        raise ValueError(f"trial {spec.key} needs the policies of {missing}; sources holds {sorted(sources)}")
    asked, here = identity.get(CODE_FIELD), provenance.code_fingerprint()
    if asked is not None and asked != here:
        raise ValueError(f"trial {spec.key}: this worker's code (fingerprint {here[:12]}) is not the client's "
                         f"({str(asked)[:12]}): the code was edited after the client read it (restart the "
                         "client: a notebook's kernel, a long test session), or the worker runs another copy of "
                         "keepaway_lite; run the same code on both")
    n_keepers = parse_task(spec.task)[0]
    with worker_temp_dir(f"keepaway-{spec.key}-") as tmp:
        libraries: dict[str, Path] = {}
        for dep in spec.dependencies:
            libraries[dep] = Path(tmp) / "sources" / dep
            write_artefacts(libraries[dep], sources[dep])
        work = Path(tmp) / "trial"
        work.mkdir()
        t0 = time.perf_counter()
        try:
            summary = learn_trial(spec, work, libraries, progress=progress)
        except ValueError as exc:  # name the client's trial folders, not this worker's temporary copies
            text = str(exc)
            for dep, folder in libraries.items():
                text = text.replace(str(folder), f"trials/{dep} (as sent to the worker)")
            if text == str(exc):
                raise
            raise ValueError(f"trial {spec.key}: {text}") from exc
        wall = time.perf_counter() - t0
        reused = {f"keeper{i}": [d for d in spec.dependencies if i in reuse_folder_keepers(libraries[d], n_keepers)]
                  for i in range(1, n_keepers + 1)}
        done = {"trial": spec.key, "task": spec.task, "arm": spec.arm, "seed": spec.seed,
                "hours_target": spec.hours, "params": dict(identity.get("params", {})),
                "wall_seconds": wall, **summary, "reused": reused, "spec": dict(identity),
                "provenance": {**environment(), "wall_seconds": wall}}
        (work / "done.json").write_text(json.dumps(done, indent=1))
        files = read_artefacts(work)
    return {"key": spec.key, "summary": done, "files": files}


def run_trial(spec: TrialSpec, out_dir: str | Path, replace_mismatched: bool = False) -> dict[str, Any]:
    """Run one trial in this process into ``OUT/trials/<key>/`` (its dependencies must be on disk).

    A finished trial with the same spec is returned as it is; one with another spec
    raises :class:`SpecMismatchError` unless ``replace_mismatched``.
    """
    return run_trials([spec], out_dir, _InlineExecutor(), progress=False,
                      replace_mismatched=replace_mismatched)[spec.key]


# --------------------------------------------------------------------------- many trials


def _finished(trials: Sequence[TrialSpec], out: Path, identities: TMapping[str, TMapping[str, Any]],
              replace_mismatched: bool = False) -> tuple[dict[str, dict[str, Any]], dict[str, list[str]]]:
    """The trials finished on disk with the spec asked for (their ``done.json`` by key), and the
    differences of those finished otherwise, by key. An unreadable ``done.json`` raises
    :class:`CorruptTrialError` naming it, unless ``replace_mismatched`` (then it counts as a mismatch)."""
    summaries: dict[str, dict[str, Any]] = {}
    mismatched: dict[str, list[str]] = {}
    for t in trials:
        try:
            done = read_done(out, t.key)
        except CorruptTrialError as exc:
            if not replace_mismatched:
                raise
            mismatched[t.key] = [str(exc)]
            continue
        if done is None:
            continue
        diffs = spec_differences(done.get("spec"), identities[t.key], implied=ADDED_PARAMS)
        if diffs:
            mismatched[t.key] = diffs
        else:
            summaries[t.key] = done
    return summaries, mismatched


def mismatched_trials(trials: Sequence[TrialSpec], out_dir: str | Path) -> dict[str, list[str]]:
    """The trials of ``trials`` finished in ``out_dir`` with another spec: what :func:`run_trials` would
    refuse, by key, without running anything (:class:`CorruptTrialError` for an unreadable ``done.json``)."""
    out = Path(out_dir)
    return _finished(trials, out, plan_identities(trials, out))[1]


def run_trials(
    trials: Sequence[TrialSpec],
    out_dir: str | Path,
    executor: cf.Executor,
    progress: bool = True,
    replace_mismatched: bool = False,
) -> dict[str, dict[str, Any]]:
    """Run the trials on ``executor``, each as soon as the trials it reuses are finished.

    Finished trials with the same spec are skipped; finished trials with another spec raise
    :class:`SpecMismatchError` (an unreadable ``done.json``: :class:`CorruptTrialError`) before
    anything runs, unless ``replace_mismatched`` (then they run again and replace the old folders). A dependency
    finished on disk is ready whether or not it is planned. Returns the summaries
    (``done.json``) by trial key.

    Each trial is written the moment it finishes (on the inline executor too: before the next
    one starts). A trial that fails stops the submission of new trials; the finished ones stay
    on disk and the error is raised once the running ones end. Ctrl-C (KeyboardInterrupt) or
    SIGTERM (:class:`Terminated`, see :func:`sigterm_as_interrupt`) stops at once: the running
    trials are cancelled and :class:`RunInterrupted` says what was kept.
    """
    out = Path(out_dir)
    identities = plan_identities(trials, out)
    summaries, mismatched = _finished(trials, out, identities, replace_mismatched)
    if mismatched and not replace_mismatched:
        raise SpecMismatchError(out, mismatched)
    pending = [t for t in trials if t.key not in summaries]
    planned = {t.key for t in trials}

    def ready(dep: str) -> bool:
        return dep in summaries or (dep not in planned and is_done(out, dep))

    bar = Progress(sum(t.hours for t in pending), enabled=progress)
    for t in pending:
        bar.expect(t.key, t.hours)
    channel = _Channel(executor, bar.report) if progress else None
    running: dict[cf.Future, TrialSpec] = {}
    error: BaseException | None = None
    interrupted = False

    def finished(fut: cf.Future, t: TrialSpec) -> None:
        """Write a trial that ended (signals held back meanwhile), or keep its error."""
        nonlocal error
        try:
            result = fut.result()
            with signals_deferred():
                write_trial(out, t.key, result["files"])
                summaries[t.key] = result["summary"]
        except Exception as exc:  # keep what finished; stop submitting
            error = error or exc
            return
        bar.finish(t.key)

    try:
        while True:
            submitted = False
            if error is None:
                for t in [t for t in pending if all(ready(d) for d in t.dependencies)]:
                    pending.remove(t)
                    try:
                        sources = {d: policy_artefacts(out, d) for d in t.dependencies}
                    except Exception as exc:
                        error = error or exc
                        break
                    sink = channel.sink(t.key) if channel is not None else None
                    fut = executor.submit(execute_trial, t, identities[t.key], sources, sink)
                    submitted = True
                    if fut.done():  # run at once (inline): write it before anything else runs
                        finished(fut, t)
                    else:
                        running[fut] = t
                    if error is not None:
                        break
            if running:
                done_now, _ = cf.wait(list(running), timeout=POLL_SECONDS, return_when=cf.FIRST_COMPLETED)
                if channel is not None:
                    channel.poll()
                for fut in done_now:
                    finished(fut, running.pop(fut))
            elif not submitted:
                break
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM: stop now, keep what is written
        interrupted = True
        for fut in running:
            fut.cancel()
        raise RunInterrupted(out, len(summaries), len(trials), interrupt_cause(exc)) from None
    finally:
        if channel is not None:
            with contextlib.suppress(Exception):
                channel.close()
        bar.close(keep=not interrupted)
    if error is not None:
        raise error
    if pending:
        raise RuntimeError(f"trials never became ready: {[t.key for t in pending]}")
    return summaries


