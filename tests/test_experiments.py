"""The Table 5 protocol end to end: dependencies, libraries per keeper (and --reuse folders), resume,
profiles in their own folders, provenance in metrics.json, load_results' checks, determinism, bad input.
(The runner itself: test_runner.py; a real Dask cluster: test_dask_cluster.py; the metrics table: test_metrics.py.)"""
from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from keepaway_lite.lab import experiments as ex
from keepaway_lite.reuse import LearningAgent, PRQAgent

TINY = replace(ex.PROFILES["smoke"], hours=(("3v2", 0.02), ("4v3", 0.02), ("5v4", 0.02)))


def test_table5_trials_and_dependencies():
    trials = ex.table5_trials(TINY, [0, 1])
    keys = [t.key for t in trials]
    assert len(keys) == 10 and len(set(keys)) == 10
    by = {t.key: t for t in trials}
    assert by["4v3-reuse-s1"].dependencies == ("3v2-scratch-s1",)
    assert by["5v4-reuse-s0"].dependencies == ("3v2-scratch-s0", "4v3-reuse-s0")
    assert by["5v4-scratch-s0"].dependencies == ()
    # every dependency comes earlier in the list
    for i, t in enumerate(trials):
        assert all(keys.index(d) < i for d in t.dependencies)
    with pytest.raises(ValueError, match="arm 'reuse'"):
        ex.TrialSpec("3v2", "reuse", 0, 1.0)


def test_libraries_per_keeper_follow_table5(tmp_path):
    t32 = ex.learn("3v2", 0.01, 0)
    ex.save_outcome(t32, tmp_path / "a", "3v2", 0)
    t43 = ex.learn("4v3", 0.01, 0, library_sources=[tmp_path / "a"])
    kinds = [type(a) for a in t43.agents]
    assert kinds == [PRQAgent, PRQAgent, PRQAgent, LearningAgent]
    assert [len(a.library) for a in t43.agents[:3]] == [1, 1, 1]
    ex.save_outcome(t43, tmp_path / "b", "4v3", 0)
    t54 = ex.learn("5v4", 0.01, 0, library_sources=[tmp_path / "a", tmp_path / "b"])
    sizes = [len(a.library) if isinstance(a, PRQAgent) else 0 for a in t54.agents]
    assert sizes == [2, 2, 2, 1, 0]
    # the library policies run in the new domain: rho maps them
    assert all(p.domain == t54.env.domain for a in t54.agents[:4] for p in a.library)


def test_same_seed_same_curve_bit_for_bit():
    a = ex.learn("3v2", 0.02, 3)
    b = ex.learn("3v2", 0.02, 3)
    c = ex.learn("3v2", 0.02, 4)
    np.testing.assert_array_equal(a.curve.duration_s, b.curve.duration_s)
    assert not np.array_equal(a.curve.duration_s[:10], c.curve.duration_s[:10])


def test_the_inline_executor_writes_each_trial_before_the_next_and_lets_ctrl_c_through(tmp_path, monkeypatch):
    from keepaway_lite.lab import runner as R

    trials = ex.table5_trials(TINY, [0])
    seen_on_disk: list[list[str]] = []
    real = R.learn_trial

    def learn_trial(spec, directory, libraries, **kw):
        seen_on_disk.append(sorted(p.parent.name for p in (tmp_path / "cut" / "trials").glob("*/done.json")))
        if len(seen_on_disk) == 4:
            raise KeyboardInterrupt  # Ctrl-C during the 4th trial
        return real(spec, directory, libraries, **kw)

    monkeypatch.setattr(R, "learn_trial", learn_trial)
    with pytest.raises(ex.RunInterrupted) as err:
        ex.run_trials(trials, tmp_path / "cut", ex._InlineExecutor(), progress=False)
    # each trial was on disk before the next one started; nothing ran after the interruption
    assert [len(s) for s in seen_on_disk] == [0, 1, 2, 3]
    done = sorted(p.parent.name for p in (tmp_path / "cut" / "trials").glob("*/done.json"))
    assert done == seen_on_disk[-1] and err.value.kept == 3 and err.value.total == 5
    assert err.value.message == (f"interrupted (Ctrl-C): 3 of 5 trial(s) finished and kept in "
                                 f"{tmp_path / 'cut' / 'trials'}, 2 not run; run the same command again to resume "
                                 "(finished trials are skipped)")
    assert isinstance(err.value, KeyboardInterrupt) and err.value.exit_code == 130
    stamps = {k: (tmp_path / "cut" / "trials" / k / "curve.csv").stat().st_mtime_ns for k in done}
    monkeypatch.setattr(R, "learn_trial", real)
    calls = []

    class Counting(ex._InlineExecutor):
        def submit(self, fn, /, *args, **kwargs):
            calls.append(args[0].key)
            return super().submit(fn, *args, **kwargs)

    ex.run_trials(trials, tmp_path / "cut", Counting(), progress=False)
    assert sorted(calls) == sorted(set(t.key for t in trials) - set(done))  # finished ones skipped
    for k, ns in stamps.items():
        assert (tmp_path / "cut" / "trials" / k / "curve.csv").stat().st_mtime_ns == ns
    ex.run_trials(trials, tmp_path / "whole", ex._InlineExecutor(), progress=False)
    cut = ex.summarise(tmp_path / "cut", TINY, trials)
    whole = ex.summarise(tmp_path / "whole", TINY, trials)
    assert json.dumps(cut["trials"], sort_keys=True) == json.dumps(whole["trials"], sort_keys=True)


def test_a_trial_that_fails_keeps_the_others_and_raises_after(tmp_path, monkeypatch):
    from keepaway_lite.lab import runner as R

    trials = ex.table5_trials(TINY, [0])
    real = R.learn_trial

    def learn_trial(spec, directory, libraries, **kw):
        if spec.key == "4v3-scratch-s0":
            raise RuntimeError("a bug in one trial")
        return real(spec, directory, libraries, **kw)

    monkeypatch.setattr(R, "learn_trial", learn_trial)
    with pytest.raises(RuntimeError, match="a bug in one trial"):
        ex.run_trials(trials, tmp_path, ex._InlineExecutor(), progress=False)
    assert sorted(p.parent.name for p in (tmp_path / "trials").glob("*/done.json")) == ["3v2-scratch-s0"]


def test_reproduce_writes_metrics_and_strict_json_and_the_figures_are_drawn_from_the_folder(tmp_path):
    from keepaway_lite.viz.run_figures import write_run_figures

    m = ex.reproduce(TINY, seeds=1, workers=1, out_dir=tmp_path, baseline_episodes=5, progress=False)
    assert not list(tmp_path.glob("figure_*.png"))  # the lab never draws
    paths = write_run_figures(tmp_path)  # from metrics.json alone
    assert sorted(p.name for p in paths) == sorted(f"figure_{task}.png" for task in ex.TASKS)
    for task in ex.TASKS:
        assert (tmp_path / f"figure_{task}.png").stat().st_size > 1000
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert set(doc["arms"]) == {"3v2/scratch", "4v3/scratch", "4v3/reuse", "5v4/scratch", "5v4/reuse"}
    assert set(doc["baselines"]["4v3"]) == {"random", "pass-k2"}
    assert ex.Profile.from_dict(doc["profile_spec"]) == TINY
    assert "| 4v3 | reuse |" in ex.metrics_table(m)


def test_psi_clock_reaches_the_reusing_keepers(tmp_path):
    """--psi-clock cycle: the PRQ keepers' pi-reuse counts 0.1 s cycles; the scratch keeper is untouched."""
    t32 = ex.learn("3v2", 0.01, 0)
    ex.save_outcome(t32, tmp_path / "a", "3v2", 0)
    for clock, expected in (("decision", None), ("cycle", 0.1)):
        out = ex.learn("4v3", 0.01, 0, params=ex.LearnParams(psi_clock=clock), library_sources=[tmp_path / "a"])
        assert [a.agent.step_seconds for a in out.agents[:3]] == [expected] * 3
        assert out.agents[3].step_seconds is None


def test_bad_input_is_refused_and_nothing_is_overwritten(tmp_path):
    with pytest.raises(ValueError, match=r"lam must be in \[0, 1\], got 1.5"):
        ex.LearnParams(lam=1.5)
    with pytest.raises(ValueError, match=r"alpha must be in \(0, inf\)"):
        ex.LearnParams(alpha=0.0)
    with pytest.raises(ValueError, match=r"psi_clock must be one of 'decision', 'cycle', 'episode', got 'hour'"):
        ex.LearnParams(psi_clock="hour")
    with pytest.raises(ValueError, match=r"p_min must be in \[0, 0.333"):
        ex.LearnParams(p_min=0.4)  # 5v4's keepers choose among 3: a floor above 1/3 cannot hold
    out = ex.learn("3v2", 0.01, 0)
    ex.save_outcome(out, tmp_path, "3v2", 0)
    before = (tmp_path / "keeper1.npz").read_bytes()
    with pytest.raises(FileExistsError):
        ex.save_outcome(ex.learn("3v2", 0.01, 1), tmp_path, "3v2", 1)
    assert (tmp_path / "keeper1.npz").read_bytes() == before
    # a 4v3 library cannot be reused by 3v2 keepers (more keepers in the old task than the new)
    big = ex.learn("4v3", 0.01, 0)
    ex.save_outcome(big, tmp_path / "big", "4v3", 0)
    with pytest.raises(ValueError):
        ex.learn("3v2", 0.01, 0, library_sources=[tmp_path / "big"])


def test_cli_learn_refuses_a_non_empty_directory(tmp_path, capsys):
    from keepaway_lite.cli import main

    (tmp_path / "x.txt").write_text("keep me")
    assert main(["learn", "--task", "3v2", "--hours", "0.01", "--out", str(tmp_path)]) == 2
    assert "not empty" in capsys.readouterr().err
    assert main(["learn", "--task", "3v2", "--hours", "0.01", "--out", str(tmp_path), "--overwrite"]) == 2
    assert f"--overwrite replaces an earlier learn run's files, but {tmp_path} also holds x.txt" in \
        capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.txt"] and (tmp_path / "x.txt").read_text() == "keep me"
    assert main(["learn", "--task", "3v2", "--hours", "0.01", "--out", str(tmp_path / "new"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["task"] == "3v2" and doc["episodes"] > 0


def test_cli_learn_refuses_a_missing_or_empty_reuse_folder_and_says_who_reused_what(tmp_path, capsys):
    from keepaway_lite.cli import main

    missing = tmp_path / "does" / "not" / "exist"
    assert main(["learn", "--task", "4v3", "--hours", "0.01", "--out", str(tmp_path / "a"), "--reuse", str(missing)]) == 2
    assert f"reuse folder {missing} does not exist" in capsys.readouterr().err
    assert not (tmp_path / "a").exists()  # nothing was learned
    (tmp_path / "empty").mkdir()
    assert main(["learn", "--task", "4v3", "--hours", "0.01", "--out", str(tmp_path / "a"),
                 "--reuse", str(tmp_path / "empty")]) == 2
    assert f"reuse folder {tmp_path / 'empty'} holds no keeper policies" in capsys.readouterr().err
    with pytest.raises(ValueError, match="holds no keeper policies"):
        ex.learn("4v3", 0.01, 0, library_sources=[tmp_path / "empty"])
    assert main(["learn", "--task", "3v2", "--hours", "0.01", "--out", str(tmp_path / "p32")]) == 0
    capsys.readouterr()
    assert main(["learn", "--task", "4v3", "--hours", "0.01", "--out", str(tmp_path / "p43"),
                 "--reuse", str(tmp_path / "p32")]) == 0
    text = capsys.readouterr().out
    assert f"keeper3: reused {tmp_path / 'p32'}" in text and "keeper4: learned from scratch" in text
    assert main(["learn", "--task", "4v3", "--hours", "0.01", "--out", str(tmp_path / "j43"), "--json",
                 "--reuse", str(tmp_path / "p32")]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["reused"] == {"keeper1": [str(tmp_path / "p32")], "keeper2": [str(tmp_path / "p32")],
                             "keeper3": [str(tmp_path / "p32")], "keeper4": []}
    assert doc["provenance"]["kit_version"] == ex.environment()["kit_version"]
    # a gap in the keepers' numbers is an error too (keeper 2 missing, keeper 3 present)
    for p in (tmp_path / "p32").glob("keeper2.*"):
        p.unlink()
    with pytest.raises(ValueError, match=r"holds the policies of keepers \[1, 3\]"):
        ex.learn("4v3", 0.01, 0, library_sources=[tmp_path / "p32"])


def test_profiles_default_to_their_own_folders_and_never_mix(tmp_path, monkeypatch):
    from keepaway_lite.cli import build_parser

    assert ex.default_out_dir("quick") == Path("results") / "quick"
    assert ex.default_out_dir(ex.PROFILES["paper"]) == Path("results") / "paper"
    parser = build_parser()
    assert parser.parse_args(["main"]).out is None and parser.parse_args(["reproduce"]).out is None
    monkeypatch.chdir(tmp_path)
    ex.reproduce(TINY, seeds=1, baseline_episodes=2, progress=False)
    assert (tmp_path / "results" / "smoke" / "metrics.json").is_file()
    doc = json.loads((tmp_path / "results" / "smoke" / "metrics.json").read_text())
    assert doc["provenance"]["kit_version"] == ex.environment()["kit_version"] and doc["provenance"]["wall_seconds"] > 0
    assert doc["trial_specs"]["5v4-reuse-s0"]["reuses"]["4v3-reuse-s0"]["hours"] == 0.02
    # the same folder at another profile is refused before anything runs, naming the fields
    longer = replace(TINY, hours=(("3v2", 0.03), ("4v3", 0.02), ("5v4", 0.02)))
    with pytest.raises(ex.SpecMismatchError, match=r"3v2-scratch-s0: hours: 0.02 -> 0.03"):
        ex.reproduce(longer, seeds=1, out_dir=tmp_path / "results" / "smoke", baseline_episodes=2, progress=False)
    from keepaway_lite.cli import main

    assert main(["reproduce", "--profile", "smoke", "--seeds", "1", "--out", "results/smoke", "--no-progress",
                 "--baseline-episodes", "2"]) == 2  # smoke's hours are not TINY's


def test_load_results_reports_trials_that_disagree_with_the_profile(tmp_path):
    from keepaway_lite.viz.run_results import load_results

    ex.reproduce(TINY, seeds=1, out_dir=tmp_path, baseline_episodes=2, progress=False)
    assert load_results(tmp_path).disagreements == ()
    with pytest.warns(UserWarning, match=r"5 trial\(s\) disagree with profile 'smoke'"):
        r = load_results(tmp_path, params=ex.LearnParams(p_min=0.05))
    assert "3v2-scratch-s0: params.p_min: 0.0 -> 0.05" in r.disagreements
    r = load_results(tmp_path, profile="smoke", warn=False)  # smoke's hours (0.05) are not TINY's (0.02)
    assert "4v3-scratch-s0: hours: 0.02 -> 0.05" in r.disagreements


# ------------------------------------------------------------------ the transfer arms (issue 11)


def test_default_arms_are_the_papers_and_all_adds_the_transfer_arms():
    paper = ex.table5_trials(TINY, [0, 1])
    assert [t.key for t in paper] == [t.key for t in ex.table5_trials(TINY, [0, 1], arms="paper")]
    assert {t.arm for t in paper} == {"scratch", "reuse"} and all(t.transfer is None for t in paper)
    every = ex.table5_trials(TINY, [0], arms="all")
    by = {t.key: t for t in every}
    assert len(every) == 11 and [t.key for t in paper if t.seed == 0] == [k for k in by if by[k].arm in ex.ARMS]
    assert by["4v3-value-s0"].dependencies == ("3v2-scratch-s0",)
    assert by["5v4-value-s0"].dependencies == ("4v3-value-s0",)  # the arm's own 4v3 trial
    assert by["5v4-combined-s0"].dependencies == ("3v2-scratch-s0", "4v3-combined-s0")
    assert by["5v4-candidates-s0"].dependencies == ("3v2-scratch-s0", "4v3-candidates-s0")
    keys = [t.key for t in every]
    assert all(keys.index(d) < keys.index(t.key) for t in every for d in t.dependencies)
    # each trial records only the settings its arm uses
    assert by["4v3-value-s0"].transfer.candidates is None and by["4v3-value-s0"].transfer.fill == "copy"
    assert by["4v3-candidates-s0"].transfer.fill is None
    assert by["4v3-candidates-s0"].transfer.candidates == ("names", "farthest", "swap-T2-T3")
    assert ex.parse_arms("value,scratch") == ("scratch", "value")
    assert ex.parse_arms("reuse") == ("scratch", "reuse")  # every arm is paired against scratch: it always runs
    with pytest.raises(ValueError, match="arms must be one of"):
        ex.parse_arms("scratch,valu")
    with pytest.raises(ValueError, match="transfer must be None for arm 'reuse'"):
        ex.TrialSpec("4v3", "reuse", 0, 1.0, transfer=ex.TransferParams())
    with pytest.raises(ValueError, match="arm 'value' needs earlier tasks"):
        ex.TrialSpec("3v2", "value", 0, 1.0)
    with pytest.raises(ValueError, match="exploration must be one of"):
        ex.TransferParams(exploration="greedy")
    with pytest.raises(ValueError, match="candidates must be one of"):
        ex.TransferParams(candidates=("names", "nearest"))
    with pytest.raises(ValueError, match=r"p_min must be in \[0, 0.142857"):  # 5v4: 1 + 2 x 3 choices
        ex.TrialSpec("5v4", "candidates", 0, 1.0, ex.LearnParams(p_min=0.2))


def test_reproduce_with_the_transfer_arms_writes_their_metrics_figures_and_specs(tmp_path):
    m = ex.reproduce(TINY, seeds=1, workers=1, out_dir=tmp_path, baseline_episodes=5, progress=False,
                     arms="all", transfer=ex.TransferParams(exploration="epsilon"))
    for task in ("4v3", "5v4"):
        for arm in ex.TRANSFER_ARMS:
            a = m["arms"][f"{task}/{arm}"]
            assert a["seeds"] == 1 and math.isfinite(a["transfer_ratio"]["mean"])
            assert a["source_hours"]["mean"] > 0
            assert a["total_time_to_threshold_h"]["mean"] == pytest.approx(
                a["time_to_threshold_h"]["mean"] + a["source_hours"]["mean"])
    # 5v4 value stands on 4v3 value, which stands on 3v2 scratch
    t = m["trials"]
    assert t["5v4-value-s0"]["source_hours"] == pytest.approx(t["4v3-value-s0"]["hours"] + t["3v2-scratch-s0"]["hours"])
    assert m["arms_run"] == list(ex.ALL_ARMS) and m["transfer"]["exploration"] == "epsilon"
    spec = json.loads((tmp_path / "trials" / "4v3-value-s0" / "done.json").read_text())
    assert spec["spec"]["transfer"] == {"fill": "copy", "no_source": "zero", "donor": 1, "exploration": "epsilon",
                                        "candidates": None}
    assert spec["value_transfer_sources"]["keeper1"] == "3v2-scratch-s0/keeper1"
    assert "transfer" not in json.loads((tmp_path / "trials" / "4v3-reuse-s0" / "done.json").read_text())["spec"]
    from keepaway_lite.viz.run_figures import write_run_figures

    write_run_figures(tmp_path, m)
    for name in ("figure_transfer_4v3.png", "figure_transfer_5v4.png", "figure_candidates.png", "metrics.md"):
        assert (tmp_path / name).stat().st_size > 0
    md = (tmp_path / "metrics.md").read_text()
    assert "| 5v4 | combined |" in md and "transfer ratio" in md and "| 4v3 | reuse - value |" in md
    # another transfer setting is another trial: the runner refuses to mix them
    with pytest.raises(ex.SpecMismatchError, match="4v3-value-s0"):
        ex.reproduce(TINY, seeds=1, workers=1, out_dir=tmp_path, baseline_episodes=5, progress=False,
                     arms="value")


def test_cli_learn_overwrite_clears_the_earlier_run(tmp_path, capsys):
    from keepaway_lite.cli import main

    assert main(["learn", "--task", "3v2", "--hours", "0.01", "--out", str(tmp_path / "p32")]) == 0
    out = tmp_path / "run"
    assert main(["learn", "--task", "4v3", "--hours", "0.01", "--out", str(out), "--reuse", str(tmp_path / "p32")]) == 0
    assert {"prq_keeper1.npz", "keeper4.npz"} <= {p.name for p in out.iterdir()}
    capsys.readouterr()
    # a 3v2 run from scratch over it: nothing of the 4v3 reuse run stays (no prq_keeper*, no keeper4)
    assert main(["learn", "--task", "3v2", "--hours", "0.01", "--out", str(out), "--overwrite"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted([".learn-files.json", "curve.csv"] + [f"keeper{i}.{e}" for i in (1, 2, 3)
                                                                  for e in ("json", "npz")])
    assert json.loads((out / ".learn-files.json").read_text()) == [n for n in names if not n.startswith(".")]


def test_cli_learn_canonicalises_the_task_before_it_seeds_anything(tmp_path, capsys):
    from keepaway_lite.cli import main

    curves = {}
    for spelling in ("3v2", "3vs2", "03v2", "3V2"):
        out = tmp_path / spelling
        assert main(["learn", "--task", spelling, "--hours", "0.01", "--out", str(out), "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["task"] == "3v2"
        curves[spelling] = (out / "curve.csv").read_bytes()
    assert len(set(curves.values())) == 1  # one task, one set of random streams
    assert ex.canonical_task(" 5vs4 ") == "5v4"
    assert ex.TrialSpec("03vs2", "scratch", 0, 1.0) == ex.TrialSpec("3v2", "scratch", 0, 1.0)
    with pytest.raises(ValueError, match="task must look like 'NvM'"):
        ex.canonical_task("three v two")


def test_baselines_are_cached_with_their_identity_and_refused_when_made_otherwise(tmp_path, monkeypatch):
    from keepaway_lite.lab import provenance

    ex.reproduce(TINY, seeds=1, out_dir=tmp_path, baseline_episodes=2, progress=False)
    doc = json.loads((tmp_path / "baselines.json").read_text())
    assert doc["identity"] == {"field_size": 25.0, "episodes": 2, "seed": 0, "policies": ["random", "pass-k2"],
                               "tasks": ["3v2", "4v3", "5v4"], "kit_version": "0.4.0",
                               "code": provenance.code_fingerprint()}
    # other settings: refused before any trial runs, naming the field; replaced on request
    with pytest.raises(ex.SpecMismatchError,
                       match=r"baselines whose identity differs .*\n  baselines.json: episodes: 2 -> 3"):
        ex.reproduce(TINY, seeds=1, out_dir=tmp_path, baseline_episodes=3, progress=False)
    m = ex.reproduce(TINY, seeds=1, out_dir=tmp_path, baseline_episodes=3, progress=False, replace_mismatched=True)
    assert json.loads((tmp_path / "baselines.json").read_text())["identity"]["episodes"] == 3
    assert m["baselines"] == json.loads((tmp_path / "baselines.json").read_text())["means"]
    # other code: the trials and the baselines are refused together
    monkeypatch.setattr(provenance, "code_fingerprint", lambda: "e" * 64)
    with pytest.raises(ex.SpecMismatchError) as err:
        ex.reproduce(TINY, seeds=1, out_dir=tmp_path, baseline_episodes=3, progress=False)
    msg = str(err.value)
    assert "holds 5 finished trial(s) whose spec differs and baselines whose identity differs from this run's" in msg
    assert "  baselines.json: code: made by other code (code fingerprint " in msg and "-> eeeeeeeeeeee)" in msg
    # a cache from before baselines recorded their identity was made by other code
    (tmp_path / "baselines.json").write_text(json.dumps({"key": "25m/3ep/seed0", "means": doc["means"]}))
    monkeypatch.undo()
    with pytest.raises(ex.SpecMismatchError, match="baselines.json: no recorded identity: made by other code"):
        ex.reproduce(TINY, seeds=1, out_dir=tmp_path, baseline_episodes=3, progress=False)
