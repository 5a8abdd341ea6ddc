"""The pre-registered study (keepaway_lite.course.study): readings as data, a run of one at smoke size,
the summary's judgement of predictions and of the paper criterion, and the plan committed beside it."""
from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from keepaway_lite.course import study as S
from keepaway_lite.lab.protocol import PROFILES, LearnParams

ROOT = Path(__file__).resolve().parents[1]


def test_every_reading_is_a_valid_variant_of_the_paper_profile():
    for name, r in S.READINGS.items():
        assert r.name == name and r.question and r.predictions
        params = S.reading_params(r)  # LearnParams validates every field
        for key, value in r.params.items():
            assert getattr(params, key) == value and getattr(LearnParams(), key) != value, (name, key)
        prof = S.reading_profile(r)
        assert dict(prof.hours) == {**dict(PROFILES["paper"].hours), **r.hours}
        assert prof.seeds == 5 and prof.bin_hours == PROFILES["paper"].bin_hours
        assert set(r.arms) >= {"scratch", "reuse"}


def test_a_smaller_base_profile_scales_the_readings_hours():
    r = S.READINGS["source-60h"]
    prof = S.reading_profile(r, "smoke")
    smoke = dict(PROFILES["smoke"].hours)
    assert dict(prof.hours) == {**smoke, "3v2": pytest.approx(2 * smoke["3v2"])}


def test_the_predictions_and_the_paper_criterion_are_judged_from_the_numbers():
    def stat(mean, low, high):
        return {"mean": mean, "ci_low": low, "ci_high": high, "n": 5}

    reproduces = {"paired": {"4v3": {"jump_start_s": stat(1.4, 0.9, 1.9), "asymptote_s": stat(-0.2, -0.8, 0.4)}}}
    too_weak = {"paired": {"4v3": {"jump_start_s": stat(0.9, 0.5, 1.3), "asymptote_s": stat(0.1, -0.3, 0.5)}}}
    late_gap = {"paired": {"4v3": {"jump_start_s": stat(1.5, 1.0, 2.0), "asymptote_s": stat(-0.6, -1.0, -0.2)}}}
    noisy = {"paired": {"4v3": {"jump_start_s": stat(1.2, -0.1, 2.5), "asymptote_s": stat(0.0, -1.0, 1.0)}}}
    assert S.meets_paper(reproduces, "4v3") is True
    assert S.meets_paper(too_weak, "4v3") is False
    assert S.meets_paper(late_gap, "4v3") is False
    assert S.meets_paper(noisy, "4v3") is False  # the interval reaches 0
    assert S.meets_paper(reproduces, "5v4") is None
    p = S.Prediction("4v3", "asymptote_s", -2.59, 0.0, "gap smaller, still below 0")
    assert p.holds(-1.0) and not p.holds(0.1) and not p.holds(-3.0)
    judged = {row["reading"]: row for row in S.judged_predictions({"psi-cycle": late_gap})}
    rows = [r for r in S.judged_predictions({"psi-cycle": late_gap}) if r["reading"] == "psi-cycle"]
    assert [r["verdict"] for r in rows] == ["FAILED", "held", "not measured"]  # +1.5 > 0.8; -0.6 in range; no 5v4
    assert judged["p-min"]["verdict"] == "not run"


def test_the_source_share_and_the_two_protocols_come_from_the_numbers():
    def paired(jump):
        return {"paired": {"4v3": {"jump_start_s": {"mean": jump, "ci_low": jump - 0.1, "ci_high": jump + 0.1}}}}

    assert S.source_share(paired(0.8), paired(1.15)) == pytest.approx(0.5)  # half of 1.5 - 0.8
    assert S.source_share(paired(0.8), paired(0.6)) == pytest.approx(-2 / 7)  # reported whatever it is
    assert S.source_share(paired(0.8), None) is None

    def run(value_jump):
        arms = {f"4v3/{arm}": {"jump_start_s": {"mean": j}, "asymptote_s": {"mean": 10.0},
                               "time_to_threshold_censored_h": {"mean": 20.0}, "total_time_to_threshold_h": t}
                for arm, j, t in (("scratch", 5.0, 20.0), ("reuse", 6.0, 50.0), ("value", value_jump, 45.0))}
        pair = {"mean": value_jump - 5.0, "ci_low": value_jump - 5.5, "ci_high": value_jump - 4.5}
        return {"arms": arms, "paired": {"4v3": {"jump_start_s": {"mean": 1.0, "ci_low": 0.5, "ci_high": 1.5}}},
                "paired_arms": {"value - scratch": {"4v3": {"jump_start_s": pair}}}}

    rows = S.protocol_rows({"value": run(5.1), "epsilon": run(7.0)})
    assert [(r["protocol"], r["arm"]) for r in rows] == [
        ("paper's schedule", "scratch"), ("paper's schedule", "reuse"), ("paper's schedule", "value"),
        ("epsilon 0.01", "scratch"), ("epsilon 0.01", "reuse"), ("epsilon 0.01", "value")]
    value = {r["protocol"]: r for r in rows if r["arm"] == "value"}
    assert value["epsilon 0.01"]["jump"] == "7.00" and value["epsilon 0.01"]["paired"].startswith("+2.00 [+1.50, +2.50]")
    assert value["paper's schedule"]["total"] == "45.00" and rows[0]["paired"] == ""
    assert rows[0]["total"] == rows[0]["threshold"] == "20.00"  # scratch: no source hours to add
    assert S.protocol_rows({"epsilon": run(7.0)})[0]["protocol"] == "epsilon 0.01"  # one protocol alone


def test_the_greedy_checkpoints_are_paired_by_seed_at_the_first_and_the_last(tmp_path):
    import numpy as np

    from keepaway_lite.lab.curves import Checkpoints, write_checkpoints_csv

    def write(key, means):
        folder = tmp_path / "trials" / key
        folder.mkdir(parents=True)
        m = np.asarray(means, dtype=float)
        write_checkpoints_csv(Checkpoints(np.array([0.0, 2.0, 4.0]), m, m - 1, m + 1, np.full(3, 25.0)),
                              folder / "checkpoints.csv")

    for seed, (r, s) in enumerate((([3.4, 7.0, 9.0], [3.4, 6.0, 10.0]), ([3.4, 7.5, 9.5], [3.4, 6.1, 10.1]))):
        write(f"4v3-reuse-s{seed}", r)
        write(f"4v3-scratch-s{seed}", s)
    metrics = {"seeds": [0, 1], "paired": {"4v3": {"jump_start_s": {"mean": 0.8, "ci_low": 0.6, "ci_high": 1.0}}}}
    first, last = S.checkpoint_rows(tmp_path, metrics)
    assert first["task"] == "4v3" and first["when"].endswith("(2 h)") and last["when"].endswith("(4 h)")
    assert first["diff"].startswith("+1.20 [") and last["diff"].startswith("-0.80 [")  # (1.0 + 1.4) / 2, (-1 - 0.6) / 2
    assert first["behaviour"].startswith("+0.80") and last["behaviour"] == "n/a"
    assert S.checkpoint_rows(tmp_path, {"seeds": [5]}) == []  # no such trial: no row


def test_one_reading_runs_at_smoke_size_and_the_summary_reads_it(tmp_path):
    study = tmp_path / "study"
    m = S.run_reading("psi-cycle", study / "psi-cycle", workers=1, progress=False, baseline_episodes=2,
                      base="smoke", seeds=1)
    assert m["params"]["psi_clock"] == "cycle" and m["profile_spec"]["name"] == "smoke/psi-cycle"
    assert (study / "psi-cycle" / "figure_4v3.png").stat().st_size > 1000
    base = tmp_path / "base"
    from keepaway_lite.lab.experiments import reproduce

    reproduce("smoke", seeds=1, workers=1, out_dir=base, baseline_episodes=2, progress=False)
    path = S.write_summary(study, base, None)
    text = path.read_text()
    assert "| psi-cycle | 4v3 |" in text and "| paper (data/paper) | 4v3 |" in text
    assert (study / "figure_readings_4v3.png").stat().st_size > 1000
    from keepaway_lite.viz.study_figures import reading_figure

    runs = S.load_runs(study, base, None)
    fig = reading_figure("4v3", {S.BASELINE: (base, runs[S.BASELINE]), "psi-cycle": (study / "psi-cycle",
                                                                                      runs["psi-cycle"])}, S.BASELINE)
    labels = fig.axes[0].get_legend_handles_labels()[1]
    assert len(labels) == len(set(labels)) and {"the paper: scratch", "the paper: reuse", "reuse: psi-cycle"} <= set(labels)
    # the scratch arm of the reading is the baseline's (PRQ settings do not touch it): common random numbers
    for key in ("3v2-scratch-s0", "4v3-scratch-s0", "5v4-scratch-s0"):
        assert (base / "trials" / key / "curve.csv").read_bytes() == \
            (study / "psi-cycle" / "trials" / key / "curve.csv").read_bytes(), key
    reuse = [(d / "trials" / "4v3-reuse-s0" / "curve.csv").read_bytes() for d in (base, study / "psi-cycle")]
    assert reuse[0] != reuse[1]  # the reading changes the reusing keepers


def test_the_plan_names_every_reading_and_was_committed_before_any_result():
    plan = ROOT / "data" / "study" / S.PLAN_FILE
    assert plan.is_file()
    text = plan.read_text()
    for name in S.READINGS:
        assert f"`{name}`" in text, name
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")

    def first_commit(path: str, adding: str | None = None) -> str | None:
        """The first commit that touched ``path`` (or whose change of it added the string ``adding``)."""
        pick = ["-S", adding] if adding else []
        out = subprocess.run(["git", "log", "--format=%H", "--reverse", *pick, "--", path], cwd=ROOT,
                             capture_output=True, text=True).stdout.split()
        return out[0] if out else None

    def before(a: str, b: str) -> bool:
        return subprocess.run(["git", "merge-base", "--is-ancestor", a, b], cwd=ROOT).returncode == 0

    plan_path = f"data/study/{S.PLAN_FILE}"
    assert first_commit(plan_path) is not None, "the plan is not committed"
    for name in S.READINGS:
        made = first_commit(f"data/study/{name}/metrics.json")
        if made is None:
            continue
        planned = first_commit(plan_path, f"`{name}`")
        assert planned is not None, f"{name} has results but the plan never named it"
        assert before(planned, made), f"{name}'s results were committed before the plan named it"
