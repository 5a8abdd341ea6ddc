"""The runner: a trial is its full spec (mismatches refused or replaced), provenance in done.json,
artefacts returned by the worker and written by the client, unplanned finished dependencies,
the spawn process pool and the progress channels."""
from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from keepaway_lite.lab import executors as EX
from keepaway_lite.lab import progress as PG
from keepaway_lite.lab import runner as R
from keepaway_lite.lab import training
from keepaway_lite.lab.metrics import load_curve
from keepaway_lite.lab.protocol import PROFILES, LearnParams, TrialSpec, table5_trials
from keepaway_lite.lab.provenance import git_state, spec_differences, trial_identity

H = 0.01  # simulated hours per trial: 36 s of play, a fraction of a second of compute
S32 = TrialSpec("3v2", "scratch", 0, H)
R43 = TrialSpec("4v3", "reuse", 0, H)


def inline(trials, out, **kw):
    return R.run_trials(trials, out, EX._InlineExecutor(), progress=False, **kw)


def test_identity_holds_every_field_and_the_reused_trials_recursively():
    a = trial_identity(S32)
    for name in ("task", "arm", "seed", "hours", "eval_every_hours", "eval_episodes", "kit_version"):
        assert name in a
    assert set(a["params"]) == set(LearnParams.__dataclass_fields__)  # field_size, p_min, psi_clock, ...
    b = trial_identity(R43, {"3v2-scratch-s0": a})
    assert b["reuses"]["3v2-scratch-s0"] == a
    with pytest.raises(ValueError, match="reuses must name the dependencies of 4v3-reuse-s0"):
        trial_identity(R43)
    other = trial_identity(R43, {"3v2-scratch-s0": trial_identity(replace(S32, hours=2 * H))})
    assert spec_differences(b, other) == [f"reuses.3v2-scratch-s0.hours: {H} -> {2 * H}"]
    assert spec_differences(None, b) == ["no recorded spec (made before trials recorded their spec)"]
    assert spec_differences({"x": 1, "kit_version": "0"}, {"x": 1, "kit_version": "1"}, ignore=("kit_version",)) == []


def test_a_field_added_later_at_the_value_earlier_trials_had_is_no_difference():
    """0.4 added PRQ readings to LearnParams; a trial stored before has no such field and meant the
    value ADDED_PARAMS names, at any depth; another value, or another field, is a difference."""
    from keepaway_lite.lab.protocol import ADDED_PARAMS

    new = trial_identity(R43, {"3v2-scratch-s0": trial_identity(S32)})
    old = json.loads(json.dumps(new))
    for ident in (old, old["reuses"]["3v2-scratch-s0"]):
        for name in ADDED_PARAMS:
            del ident["params"][name]
    assert spec_differences(old, new, implied=ADDED_PARAMS) == []
    assert spec_differences(old, new) != []  # without the rule: every added field differs
    asked = trial_identity(replace(R43, params=replace(R43.params, warmup=5)), {"3v2-scratch-s0": new["reuses"]["3v2-scratch-s0"]})
    assert spec_differences(old, asked, implied=ADDED_PARAMS) == ["params.warmup: (missing) -> 5"]
    del old["params"]["p_min"]  # not a field added later: its absence is a difference
    assert "params.p_min: (missing) -> 0.0" in spec_differences(old, new, implied=ADDED_PARAMS)


def test_done_json_records_the_spec_and_the_provenance(tmp_path):
    import platform

    import numpy
    import pymunk

    done = inline([S32], tmp_path)["3v2-scratch-s0"]
    on_disk = json.loads((R.trial_dir(tmp_path, "3v2-scratch-s0") / "done.json").read_text())
    assert on_disk == json.loads(json.dumps(done))
    assert on_disk["spec"]["task"] == "3v2" and on_disk["spec"]["hours"] == H and on_disk["spec"]["reuses"] == {}
    prov = on_disk["provenance"]
    # each field against its source, not against the function that made it
    assert prov["kit_version"] == "0.4.0" and prov["numpy"] == numpy.__version__ and prov["pymunk"] == pymunk.version
    assert prov["python"] == platform.python_version() and prov["cores"] == os.cpu_count()
    assert prov["host"] == socket.gethostname() and prov["wall_seconds"] > 0
    assert re.fullmatch(r"[0-9a-f]{64}", prov["code"]) and prov["code"] == on_disk["spec"]["code"]
    try:
        import numba
    except ImportError:
        assert "numba" not in prov
    else:
        assert prov["numba"] == numba.__version__
    assert on_disk["reused"] == {"keeper1": [], "keeper2": [], "keeper3": []}


#: The modules the code fingerprint leaves out, as the issue names them (presentation and the course).
NOT_FINGERPRINTED = {"cli", "__main__", "draw", "animate"}


def _hand_fingerprint(package: Path) -> str:
    """sha256 over the sorted (relative path, bytes) of the package's .py files but the presentation ones,
    computed here without the kit's own helpers."""
    import hashlib

    files = sorted(p.relative_to(package).as_posix() for p in package.rglob("*.py")
                   if "__pycache__" not in p.parts and p.stem not in NOT_FINGERPRINTED
                   and not {"viz", "course"} & set(p.relative_to(package).parts[:-1]))
    h = hashlib.sha256()
    for rel in files:
        data = (package / rel).read_bytes()
        h.update(f"{rel}\0{len(data)}\0".encode())
        h.update(data)
    return h.hexdigest()


def test_the_fingerprint_hashes_the_whole_package_from_its_root():
    """The fingerprint is taken over the package folder (not over the wing its module lives in)."""
    from keepaway_lite.lab.provenance import fingerprint_files, package_root

    root = package_root()
    assert (root / "__init__.py").is_file() and (root / "lab" / "provenance.py").is_file()
    files = {str(f) for f in fingerprint_files(root)}
    assert {"keepaway/physics.py", "lab/training.py", "sarsa.py", "keepaway/kernels/learn.py"} <= files
    assert not any(f.startswith(("viz/", "course/")) for f in files)


def test_the_stored_result_is_found_beside_the_package():
    from keepaway_lite.lab.provenance import package_root
    from keepaway_lite.viz.report import default_stored_dir

    stored = package_root().parent / "data" / "paper"
    assert default_stored_dir() == (stored if (stored / "metrics.json").is_file() else None)
    if (package_root().parent / ".git").exists():  # in this checkout data/paper is there
        assert default_stored_dir() == stored


def test_the_fingerprint_counts_what_decides_outcomes():
    from keepaway_lite.lab.provenance import decides_outcomes

    for rel in ("keepaway/physics.py", "sarsa.py", "lab/training.py", "lab/runner.py", "keepaway/kernels/learn.py",
                "state_variables.py", "envs/drive.py"):
        assert decides_outcomes(rel), rel
    for rel in ("viz/report.py", "course/widgets.py", "course/exercises/__init__.py", "cli.py", "__main__.py",
                "keepaway/draw.py", "keepaway/animate.py",
                "viz/anything_new.py", "course/anything_new.py", "notes.txt"):
        assert not decides_outcomes(rel), rel


@pytest.fixture()
def clone(tmp_path):
    """A clone of this checkout's HEAD (skipped when the kit does not run from a git checkout)."""
    root = Path(R.__file__).resolve().parents[2]
    if not (root / ".git").exists():
        pytest.skip("the kit does not run from a git checkout")
    assert git_state()[0] is not None, f"{root} is a git checkout, but git_state() cannot tell its commit"
    path = tmp_path / "clone"
    subprocess.run(["git", "clone", "--quiet", str(root), str(path)], check=True, timeout=120)
    return path


PROBE = ("import json, keepaway_lite, keepaway_lite.lab.provenance as p; "
         "print(json.dumps({'file': keepaway_lite.__file__, **p.environment()}))")


def _environment_of(clone: Path) -> dict:
    res = subprocess.run([sys.executable, "-c", PROBE], cwd=clone, capture_output=True, text=True, timeout=120,
                         env={**os.environ, "PYTHONPATH": str(clone)})
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def test_an_edit_in_a_clone_dirties_the_tree_and_changes_the_fingerprint(clone):
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=clone, capture_output=True, text=True).stdout.strip()
    before = _environment_of(clone)
    assert Path(before["file"]).resolve().is_relative_to(clone.resolve())  # the clone's code, not this checkout's
    assert before["git_commit"] == head and before["git_clean"] is True
    assert before["code"] == _hand_fingerprint(clone / "keepaway_lite")
    physics = clone / "keepaway_lite" / "keepaway" / "physics.py"
    physics.write_text(physics.read_text() + "\n# an edit of the simulator, no version bump\n")
    edited = _environment_of(clone)
    assert edited["git_commit"] == head and edited["git_clean"] is False
    assert edited["code"] != before["code"] and edited["code"] == _hand_fingerprint(clone / "keepaway_lite")
    assert edited["kit_version"] == before["kit_version"]  # what the old identity held, unchanged
    subprocess.run(["git", "checkout", "--", "keepaway_lite/keepaway/physics.py"], cwd=clone, check=True)
    report = clone / "keepaway_lite" / "viz" / "report.py"
    report.write_text(report.read_text() + "\n# a presentation edit\n")
    presented = _environment_of(clone)
    assert presented["git_clean"] is False and presented["code"] == before["code"]  # decides no outcome


MARK_DONE = ("import json, sys; from keepaway_lite.lab import runner as R; from keepaway_lite.lab.protocol import TrialSpec; "
             f"spec = TrialSpec('3v2', 'scratch', 0, {H}); "
             "R.write_trial(sys.argv[1], spec.key, "
             "{'done.json': json.dumps({'spec': R.trial_identity(spec)}).encode()})")
MISMATCHES = ("import json, sys; from keepaway_lite.lab import runner as R; from keepaway_lite.lab.protocol import TrialSpec; "
              f"print(json.dumps(R.mismatched_trials([TrialSpec('3v2', 'scratch', 0, {H})], sys.argv[1])))")


def test_an_edit_of_the_simulator_makes_a_rerun_refuse_the_old_trials(clone, tmp_path):
    """The clone's own code records a finished trial's identity, then, after an edit of the simulator
    (no version bump, no commit), judges it as a rerun would: made by other code. (Running the trial
    itself would only add minutes of compiling the clone's kernels; test_a_trial_made_by_other_code_is_
    refused_naming_the_field runs real trials.)"""
    out = tmp_path / "out"

    def run(code: str) -> str:
        res = subprocess.run([sys.executable, "-c", code, str(out)], cwd=clone, capture_output=True, text=True,
                             timeout=120, env={**os.environ, "PYTHONPATH": str(clone)})
        assert res.returncode == 0, res.stderr
        return res.stdout

    run(MARK_DONE)
    made = R.read_done(out, S32.key)["spec"]["code"]
    assert made == _hand_fingerprint(clone / "keepaway_lite")
    assert json.loads(run(MISMATCHES)) == {}  # the same code: the trial is kept
    physics = clone / "keepaway_lite" / "keepaway" / "physics.py"
    physics.write_text(physics.read_text() + "\n# an edit of the simulator, no version bump\n")
    now = _hand_fingerprint(clone / "keepaway_lite")
    assert json.loads(run(MISMATCHES)) == {
        S32.key: [f"code: made by other code (code fingerprint {made[:12]} -> {now[:12]})"]}


def test_a_trial_made_by_other_code_is_refused_naming_the_field(tmp_path, monkeypatch):
    from keepaway_lite.lab import provenance

    inline([S32, R43], tmp_path)
    made = R.read_done(tmp_path, S32.key)["spec"]["code"]
    monkeypatch.setattr(provenance, "code_fingerprint", lambda: "f" * 64)  # as after an edit of the code
    with pytest.raises(R.SpecMismatchError) as err:
        inline([S32, R43], tmp_path)
    msg = str(err.value)
    assert f"3v2-scratch-s0: code: made by other code (code fingerprint {made[:12]} -> ffffffffffff)" in msg
    assert "4v3-reuse-s0: code: made by other code" in msg and "the trials it reuses differ (3v2-scratch-s0)" in msg
    # a trial from before the fingerprint existed was made by other code too
    path = R.trial_dir(tmp_path, S32.key) / "done.json"
    old = json.loads(path.read_text())
    del old["spec"]["code"]
    path.write_text(json.dumps(old))
    with pytest.raises(R.SpecMismatchError, match=r"3v2-scratch-s0: code: made by other code \(code fingerprint "
                                                  r"none recorded -> ffffffffffff\)"):
        inline([S32], tmp_path)
    out = inline([S32, R43], tmp_path, replace_mismatched=True)
    assert out[S32.key]["spec"]["code"] == "f" * 64 and out[R43.key]["spec"]["reuses"][S32.key]["code"] == "f" * 64
    # verify_run checks the protocol, not the code: a folder of an earlier release still checks
    monkeypatch.setattr(provenance, "code_fingerprint", lambda: "0" * 64)
    assert R.verify_run(tmp_path, [S32, R43]) == {}
    # a worker whose code is not the client's refuses the trial
    with pytest.raises(ValueError, match="this worker's code .* is not the client's"):
        R.execute_trial(S32, {**trial_identity(S32), "code": "1" * 64}, {})


def test_a_corrupted_done_json_is_refused_naming_the_file_then_replaced_on_request(tmp_path):
    inline([S32], tmp_path)
    path = R.trial_dir(tmp_path, S32.key) / "done.json"
    for text, says in (('{"trial": "3v2', "is not valid JSON"), ("[1, 2]", "must hold a JSON object, got a list")):
        path.write_text(text)
        with pytest.raises(R.CorruptTrialError, match=re.escape(f"{path} {says}")):
            inline([S32], tmp_path)
        assert path.read_text() == text
        assert R.verify_run(tmp_path, [S32])[S32.key][0].startswith(f"{path} {says}")
    assert inline([S32], tmp_path, replace_mismatched=True)[S32.key]["spec"] == trial_identity(S32)


def test_a_changed_spec_is_refused_naming_trials_and_fields_then_replaced_on_request(tmp_path):
    inline([S32, R43], tmp_path)
    stamp = (R.trial_dir(tmp_path, "4v3-reuse-s0") / "curve.csv").stat().st_mtime_ns
    assert set(inline([S32, R43], tmp_path)) == {S32.key, R43.key}  # same spec: skipped
    assert (R.trial_dir(tmp_path, "4v3-reuse-s0") / "curve.csv").stat().st_mtime_ns == stamp
    longer = [replace(S32, hours=2 * H), R43]
    with pytest.raises(R.SpecMismatchError) as err:
        inline(longer, tmp_path)
    msg = str(err.value)
    assert f"3v2-scratch-s0: hours: {H} -> {2 * H}" in msg
    assert "4v3-reuse-s0: the trials it reuses differ (3v2-scratch-s0)" in msg  # the dependent too
    assert "--replace-mismatched" in msg
    assert (R.trial_dir(tmp_path, "4v3-reuse-s0") / "curve.csv").stat().st_mtime_ns == stamp  # nothing ran
    ablation = [replace(t, params=LearnParams(p_min=0.05)) for t in (S32, R43)]
    with pytest.raises(R.SpecMismatchError, match=r"params\.p_min: 0\.0 -> 0\.05"):
        inline(ablation, tmp_path)
    out = inline(longer, tmp_path, replace_mismatched=True)
    assert out["3v2-scratch-s0"]["spec"]["hours"] == 2 * H
    assert load_curve(tmp_path, "3v2-scratch-s0").hours >= 2 * H
    assert R.read_done(tmp_path, "4v3-reuse-s0")["spec"]["reuses"]["3v2-scratch-s0"]["hours"] == 2 * H
    assert not list((tmp_path / "trials").glob(".*"))  # no temporary folders left
    assert set(inline(longer, tmp_path)) == {S32.key, R43.key}  # and now it resumes


def test_a_trial_without_a_recorded_spec_is_not_reused(tmp_path):
    inline([S32], tmp_path)
    path = R.trial_dir(tmp_path, S32.key) / "done.json"
    legacy = json.loads(path.read_text())
    del legacy["spec"]
    path.write_text(json.dumps(legacy))
    with pytest.raises(R.SpecMismatchError, match="3v2-scratch-s0: no recorded spec"):
        inline([S32], tmp_path)


def test_a_dependency_finished_on_disk_but_not_planned_is_ready(tmp_path):
    inline([S32], tmp_path)
    out = inline([R43], tmp_path)  # 3v2-scratch-s0 is not in this plan
    assert out[R43.key]["spec"]["reuses"]["3v2-scratch-s0"] == R.read_done(tmp_path, S32.key)["spec"]
    assert out[R43.key]["reused"] == {"keeper1": [S32.key], "keeper2": [S32.key], "keeper3": [S32.key],
                                      "keeper4": []}
    assert out[R43.key]["reusing_keepers"] == [1, 2, 3]
    with pytest.raises(ValueError, match="needs 3v2-scratch-s1, which is neither finished"):
        inline([replace(R43, seed=1)], tmp_path)


def test_a_dependency_without_policies_is_a_clear_error(tmp_path):
    inline([S32], tmp_path)
    for p in R.trial_dir(tmp_path, S32.key).glob("keeper*.*"):
        p.unlink()
    with pytest.raises(ValueError, match="3v2-scratch-s0 .* kept no policies"):
        inline([R43], tmp_path)


def test_the_worker_returns_every_file_and_keeps_none(tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "worker-tmp"))
    (tmp_path / "worker-tmp").mkdir()
    res = R.execute_trial(S32, trial_identity(S32), {})
    assert list((tmp_path / "worker-tmp").iterdir()) == []  # its temporary folder is gone
    names = set(res["files"])
    assert {"curve.csv", "done.json", "keeper1.npz", "keeper1.json", "keeper3.npz"} <= names
    assert json.loads(res["files"]["done.json"]) == json.loads(json.dumps(res["summary"]))
    folder = R.write_trial(tmp_path / "out", S32.key, res["files"])
    assert R.read_artefacts(folder) == res["files"]
    # the dependent receives the policies as bytes, not as a path
    sources = {S32.key: R.policy_artefacts(tmp_path / "out", S32.key)}
    assert set(sources[S32.key]) == {f"keeper{i}.{e}" for i in (1, 2, 3) for e in ("npz", "json")}
    dep = R.execute_trial(R43, trial_identity(R43, {S32.key: trial_identity(S32)}), sources)
    assert "prq_keeper1.npz" in dep["files"] and "prq_keeper4.npz" not in dep["files"]
    with pytest.raises(ValueError, match="needs the policies of"):
        R.execute_trial(R43, trial_identity(R43, {S32.key: trial_identity(S32)}), {})


def test_write_trial_is_atomic_and_refuses_names_outside_the_folder(tmp_path):
    R.write_trial(tmp_path, "k", {"done.json": b"{}", "a/b.txt": b"1"})
    assert (R.trial_dir(tmp_path, "k") / "a" / "b.txt").read_bytes() == b"1"
    for bad in ("../escape", "/abs", ""):
        with pytest.raises(ValueError, match="artefact names must be relative"):
            R.write_trial(tmp_path, "k", {"done.json": b"{}", bad: b"x"})
    assert (R.trial_dir(tmp_path, "k") / "a" / "b.txt").read_bytes() == b"1"  # the old one stands
    assert not (tmp_path / "escape").exists()
    with pytest.raises(ValueError, match="must hold done.json"):
        R.write_trial(tmp_path, "k", {"x": b""})
    R.write_trial(tmp_path, "k", {"done.json": b"{}"})  # replaces the whole folder
    assert sorted(p.name for p in R.trial_dir(tmp_path, "k").iterdir()) == ["done.json"]
    assert sorted(p.name for p in (tmp_path / "trials").iterdir()) == ["k"]


class Recording(PG.Progress):
    """A Progress that records every report that came from inside a trial (not from finish)."""

    calls: list[tuple[str, float]] = []

    def report(self, key, hours):
        if not getattr(self, "_finishing", False):
            Recording.calls.append((key, hours))
        super().report(key, hours)

    def finish(self, key):
        self._finishing = True
        super().finish(key)
        self._finishing = False


def test_progress_moves_during_an_inline_trial(tmp_path, monkeypatch):
    monkeypatch.setattr(training, "PROGRESS_SECONDS", 0.0)  # report after every run of episodes
    monkeypatch.setattr(training, "RUN_EPISODES", 1)  # runs of one episode
    monkeypatch.setattr(R, "Progress", Recording)
    Recording.calls = []
    R.run_trials([S32], tmp_path, EX._InlineExecutor(), progress=True)
    hours = [h for k, h in Recording.calls if k == S32.key]
    assert len(hours) >= 4 and hours == sorted(hours) and 0 < hours[0] < H <= hours[-1]


def test_the_spawn_process_pool_matches_inline_and_forwards_progress(tmp_path, monkeypatch):
    monkeypatch.setattr(R, "Progress", Recording)
    Recording.calls = []
    trials = [S32, R43, TrialSpec("4v3", "scratch", 0, H)]
    with EX.make_executor(workers=2) as pool:
        assert type(pool).__name__ == "ProcessPoolExecutor" and pool._mp_context.get_start_method() == "spawn"
        R.run_trials(trials, tmp_path / "pool", pool, progress=True)
        # the Manager queue carries a worker's calls to this process
        seen: list[tuple[str, float]] = []
        channel = PG._Channel(pool, lambda k, h: seen.append((k, h)))
        try:
            pool.submit(channel.sink("probe"), 0.25).result(timeout=60)
            for _ in range(40):
                channel.poll()
                if seen:
                    break
                time.sleep(0.05)
        finally:
            channel.close()
        assert seen == [("probe", 0.25)]
    assert {k for k, _ in Recording.calls} == {t.key for t in trials}  # every trial reported from its worker
    inline(trials, tmp_path / "inline")
    for t in trials:
        np.testing.assert_array_equal(load_curve(tmp_path / "pool", t.key).duration_s,
                                      load_curve(tmp_path / "inline", t.key).duration_s)
        assert R.read_done(tmp_path / "pool", t.key)["spec"] == R.read_done(tmp_path / "inline", t.key)["spec"]


def test_verify_run_reports_what_disagrees(tmp_path):
    prof = replace(PROFILES["smoke"], hours=(("3v2", H), ("4v3", H), ("5v4", H)), eval_every_hours=0.0,
                   eval_episodes=0)
    trials = table5_trials(prof, [0])
    inline(trials[:2], tmp_path)
    checks = R.verify_run(tmp_path, trials)
    assert set(checks) == {t.key for t in trials[2:]}
    assert all(v == ["not finished (no done.json)"] for v in checks.values())
    inline(trials, tmp_path)
    assert R.verify_run(tmp_path, trials) == {}
    other = table5_trials(replace(prof, hours=(("3v2", 2 * H), ("4v3", H), ("5v4", H))), [0])
    checks = R.verify_run(tmp_path, other)
    assert checks["3v2-scratch-s0"] == [f"hours: {H} -> {2 * H}"]
    assert set(checks) == {"3v2-scratch-s0", "4v3-reuse-s0", "5v4-reuse-s0"}  # and those reusing it


def test_progress_never_passes_its_total(recwarn):
    from keepaway_lite.lab.progress import Progress

    bar = Progress(0.3, enabled=True)
    for key in ("a", "b", "c"):
        bar.expect(key, 0.1)  # 0.1 + 0.1 + 0.1 > 0.3 in floating point
        bar.finish(key)
    assert bar._bar.n <= bar.total
    bar.close()
    assert not [w for w in recwarn if "clamping frac" in str(w.message)]
