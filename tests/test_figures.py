"""Tests of the notebooks' helpers in keepaway_lite.viz (cmac, mapping_tables, prq_choices, run_results,
live_runs): each helper draws on small inputs and makes the expected artists; the PRQ-choice summaries
compute the right numbers on hand-made histories (exact, no tolerance beyond float rounding). The figures
of notebooks 05 and 06 keep their text at 9 pt or more and their legends and labels off the data; and the
self-checks of notebooks 04-06 (their check cells, run here on right and wrong answers) catch the mistakes
they are meant to catch."""
from __future__ import annotations

import json

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest

from keepaway_lite.keepaway.config import KeepawayConfig
from keepaway_lite.keepaway.env import KeepawayEnv
from keepaway_lite.keepaway.policies import PolicyAgent
from keepaway_lite.lab.curves import Curve
from keepaway_lite.mapping import keepaway_mapping
from keepaway_lite.tiles import TileCoder, keepaway_tile_coder
from keepaway_lite.viz import cmac, live_runs, mapping_tables, prq_choices, run_results


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def gids(ax, gid):
    arts = list(ax.patches) + list(ax.lines) + list(ax.texts) + list(ax.collections)
    return [a for a in arts if a.get_gid() == gid]


@pytest.fixture(scope="module")
def policies_dir(tmp_path_factory):
    """A tiny reproduce-like directory: one 3v2 trial of seed 0 with saved policies, metrics.json."""
    from keepaway_lite.lab.experiments import learn, save_outcome, trial_dir

    out = tmp_path_factory.mktemp("paper")
    outcome = learn("3v2", 0.003, 0)
    save_outcome(outcome, trial_dir(out, "3v2-scratch-s0"), "3v2", 0)
    (out / "metrics.json").write_text(json.dumps(
        {"profile": "smoke", "seeds": [0], "baselines": {"3v2": {"random": 7.0, "pass-k2": 6.0}}}))
    return out


def small_coder():
    return TileCoder(widths=(2.0, 10.0), lows=(0.0, 0.0), highs=(10.0, 180.0), n_tilings=4,
                     names=("d(K1,C)", "min_j ang(K2,K1,Tj)"))


# --------------------------------------------------------------------------- CMAC (viz.cmac)


def test_tiling_intervals_contain_the_point_and_step_by_the_offset():
    c = small_coder()
    iv = cmac.tiling_intervals(c, "d(K1,C)", 3.3)
    assert iv.shape == (4, 2)
    assert np.all(iv[:, 0] <= 3.3) and np.all(3.3 < iv[:, 1])
    np.testing.assert_allclose(iv[:, 1] - iv[:, 0], 2.0)
    # tile boundaries of tiling j sit at low + (k + j/n) w
    np.testing.assert_allclose(((iv[:, 0] / 2.0) - np.arange(4) / 4) % 1.0, 0.0, atol=1e-12)


def test_draw_tilings_one_active_tile_per_tiling():
    c = keepaway_tile_coder(3, 2)
    fig, ax = plt.subplots()
    cmac.draw_tilings(ax, c, 0, 5.3, tilings=8)
    assert len(gids(ax, "active-tile")) == 8
    assert len(gids(ax, "tile")) > 8
    assert len(gids(ax, "point")) == 1
    with pytest.raises(ValueError, match="var must be one of"):
        cmac.draw_tilings(ax, c, "nope", 1.0)


def test_shared_tiles_follow_the_rule():
    c = small_coder()
    d = np.array([0.0, 0.5, 1.0, 2.0, 3.0])
    np.testing.assert_array_equal(cmac.shared_tiles(c, 0, 3.0, d), [4, 3, 2, 0, 0])
    fig, ax = plt.subplots()
    cmac.draw_shared_tiles(ax, c, 0, 3.0)
    assert len(gids(ax, "measured")) == 1 and len(gids(ax, "rule")) == 1


def test_tile_widths_bars_and_table():
    c = keepaway_tile_coder(3, 2)
    fig, ax = plt.subplots()
    cmac.draw_tile_widths(ax, c)
    bars = gids(ax, "width-bar")
    assert [b.get_height() for b in bars] == list(c.widths)
    text = cmac.tile_table(c)
    assert text.count("\n") == c.n_vars + 1
    assert "416 active tiles" in text and "5280 tiles per action" in text


def test_draw_learning_run():
    curve = Curve.from_durations(np.full(100, 7.2))
    fig, ax = plt.subplots()
    live_runs.draw_learning_run(ax, curve, 0.05, {"random": 7.0, "pass-k2": 6.0}, greedy=[9.0, 10.0, 11.0])
    assert len(gids(ax, "episodes")) == 1 and len(gids(ax, "binned")) == 1
    assert len([ln for ln in ax.lines if ln.get_linestyle() in (":", "--")]) == 2
    (g,) = gids(ax, "greedy")
    np.testing.assert_allclose(g.get_xydata(), [[curve.hours, 10.0]])


# --------------------------------------------------------------------------- mapping (viz.mapping_tables)


def domains():
    return (KeepawayEnv(KeepawayConfig.for_task("3v2"), seed=0).domain,
            KeepawayEnv(KeepawayConfig.for_task("4v3"), seed=0).domain)


def test_format_and_draw_mapping():
    d3, d4 = domains()
    m = keepaway_mapping(d3, d4)
    text = mapping_tables.format_mapping(m)
    assert "min_j d(K2,Tj)       <- min_j d(K2,Tj) (13)" in text
    assert "dropped (6): d(K1,K4), d(K1,T3), d(K4,C), d(T3,C), min_j d(K4,Tj), min_j ang(K4,K1,Tj)" in text
    fig, ax = plt.subplots()
    mapping_tables.draw_mapping(ax, m)
    assert len(gids(ax, "rho-line")) == 13
    assert len(gids(ax, "dropped")) == 6


def test_policy_comparison_bars_with_cis():
    durations = {"mapped past policies": [5.0, 6.0, 7.0], "random": [4.0, 5.0, 6.0], "pass-k2": [5.5, 5.5, 5.5]}
    stats = mapping_tables.duration_stats(durations)
    assert stats["random"].mean == pytest.approx(5.0)
    assert stats["random"].high - stats["random"].mean == pytest.approx(4.302652729911275 / np.sqrt(3), rel=1e-9)
    fig, ax = plt.subplots()
    mapping_tables.draw_policy_comparison(ax, durations, {"random": 5.56}, title="t")
    bars = gids(ax, "bar")
    assert [b.get_height() for b in bars] == pytest.approx([6.0, 5.0, 5.5])
    assert len(gids(ax, "published")) == 1
    # each value is written inside its bar, below any reference line; the paper's tick is labelled beside it
    labels = gids(ax, "bar-label")
    assert [t.get_text() for t in labels] == ["6.00 s", "5.00 s", "5.50 s"]
    assert all(t.get_position()[1] < b.get_height() for t, b in zip(labels, bars))
    assert [t.get_text() for t in gids(ax, "published-label")] == ["paper 5.56"]


def test_mapped_team_and_compare(policies_dir):
    from keepaway_lite.lab.experiments import trial_dir

    src = trial_dir(policies_dir, "3v2-scratch-s0")
    team, names = mapping_tables.mapped_team(src, "4v3", np.random.default_rng(0))
    assert len(team) == 4
    assert [isinstance(a, PolicyAgent) for a in team] == [True, True, True, False]
    assert "random" in names[3]
    res = mapping_tables.compare_policies(src, "4v3", 3, seed=1)
    assert list(res) == ["mapped past policies", "random", "pass-k2"]
    assert all(len(v) == 3 and np.all(v > 0) for v in res.values())
    again = mapping_tables.compare_policies(src, "4v3", 3, seed=1)
    for k in res:
        np.testing.assert_array_equal(res[k], again[k])


# --------------------------------------------------------------------------- results and PRQ (viz.run_results, viz.prq_choices)


def test_load_results(policies_dir, tmp_path):
    # the directory holds one saved trial and no run's done.json: each of seed 0's five trials is
    # named as not finished, in the warning and in the result
    with pytest.warns(UserWarning, match=r"5 trial\(s\) disagree with profile 'smoke'"):
        r = run_results.load_results(policies_dir)
    assert r.seeds == [0] and r.profile.name == "smoke"
    assert sorted(d.split(":")[0] for d in r.disagreements) == sorted(t.key for t in r.trials)
    assert all("not finished" in d for d in r.disagreements)
    assert r.baselines["3v2"]["random"] == 7.0
    assert r.trial_dir("3v2", "scratch", 0).is_dir()
    assert {t.key for t in r.trials} >= {"3v2-scratch-s0", "4v3-reuse-s0", "5v4-reuse-s0"}
    with pytest.raises(FileNotFoundError, match="metrics.json"):
        run_results.load_results(tmp_path)


def test_table5_text():
    text = run_results.table5_text()
    lines = text.splitlines()
    assert len(lines) == 2 + 5
    assert "learn Pi_4v3^k4 from scratch" in lines[5]
    assert "reusing {Pi_4v3^k4}" in lines[5]
    assert "reusing {Pi_3v2^k1, Pi_4v3^k1}" in lines[2]
    assert lines[6].count("not playing") == 2


def test_choice_fractions_on_a_hand_made_history():
    frac = prq_choices.choice_fractions([0, 1, 1, 0, 2], 3, window=2)
    np.testing.assert_allclose(frac, [[1, 0, 0], [0.5, 0.5, 0], [0, 1, 0], [0.5, 0.5, 0], [0.5, 0, 0.5]])
    np.testing.assert_allclose(prq_choices.choice_fractions([1, 1, 0, 0], 2, window=10)[-1], [0.5, 0.5])
    with pytest.raises(ValueError, match="chosen entries"):
        prq_choices.choice_fractions([0, 3], 2, 2)


def test_choice_summary_on_a_hand_made_history():
    s = prq_choices.choice_summary([1, 1, 0, 2, 0, 0, 0], 3, first=3)
    assert s["episodes"] == 7
    assert s["counts"] == [4, 2, 1]
    assert s["shares"] == pytest.approx([4 / 7, 2 / 7, 1 / 7])
    assert s["first_counts"] == [1, 2, 0]
    assert s["last_reuse"] == 4
    assert prq_choices.choice_summary([0, 0], 2)["last_reuse"] == 0  # locked on the new policy from the start


def hand_history():
    return {"chosen": np.array([1, 1, 0, 0]), "names": ["new", "rho(keepaway 3v2 25x25)"],
            "probabilities": np.array([[0.5, 0.5], [0.4, 0.6], [0.5, 0.5], [0.7, 0.3]]),
            "w": np.zeros((4, 2))}


def test_prq_table_and_load_prq(tmp_path):
    h = hand_history()
    np.savez_compressed(tmp_path / "prq_keeper2.npz", chosen=h["chosen"].astype(np.int8),
                        probabilities=h["probabilities"].astype(np.float32), w=h["w"].astype(np.float32),
                        names=np.array(h["names"]))
    loaded = prq_choices.load_prq(tmp_path)
    assert list(loaded) == [2]
    assert loaded[2]["names"] == h["names"]
    np.testing.assert_array_equal(loaded[2]["chosen"], h["chosen"])
    text = prq_choices.prq_table({"4v3-reuse-s0": loaded}, first=2, lock_after=2)
    row = text.splitlines()[1].split()
    # trial, keeper, episodes, shares new / past, first-2 counts, last reuse, P(new), W, locked on
    assert row == ["4v3-reuse-s0", "2", "4", "0.50", "/", "0.50", "0", "/", "2", "2", "0.70",
                   "0.0", "/", "0.0", "new", "(Pi_Omega)"]


def test_locked_on_and_counts():
    assert prq_choices.locked_on([1, 0, 0, 0], 1) == 0
    assert prq_choices.locked_on([0, 1, 1], 1) == 1
    assert prq_choices.locked_on([0, 1, 0], 1) == -1
    assert prq_choices.locked_on([0, 1], 5) is None
    h = hand_history()
    counts = prq_choices.lock_in_counts({"a": {1: h, 2: {**h, "chosen": np.array([0, 1, 0, 1])}}, "b": {1: h}}, 2)
    assert counts == {"locked on new (Pi_Omega)": 2, "mixed": 1}
    assert prq_choices.lock_in_counts({"a": {1: h}}, 10) == {"too short": 1}


def test_paired_differences_and_text():
    metrics = {"trials": {
        "4v3-reuse-s0": {"jump_start_s": 7.0}, "4v3-scratch-s0": {"jump_start_s": 5.0},
        "4v3-reuse-s1": {"jump_start_s": 6.0}, "4v3-scratch-s1": {"jump_start_s": 5.0},
        "4v3-reuse-s2": {"jump_start_s": None}, "4v3-scratch-s2": {"jump_start_s": 5.0},
    }}
    d = run_results.paired_differences(metrics, "4v3", "jump_start_s", [0, 1, 2, 3])
    assert d.n == 2 and d.mean == pytest.approx(1.5)
    assert d.high - d.mean == pytest.approx(12.706204736174698 * np.std([2.0, 1.0], ddof=1) / np.sqrt(2), rel=1e-9)
    text = run_results.transfer_effects_text(metrics, [0, 1], tasks=("4v3",), names=("jump_start_s",))
    assert text.splitlines()[1].split() == ["4v3", "jump_start_s", "+1.50", "[-4.85,", "+7.85]", "2"]


def test_draw_prq_choices_and_figure():
    fig, axes = plt.subplots(1, 2)
    prq_choices.draw_prq_choices(axes, hand_history(), window=2, log_x=False)
    assert len(gids(axes[0], "fraction")) == 2 and len(gids(axes[1], "probability")) == 2
    np.testing.assert_allclose(gids(axes[0], "fraction")[1].get_ydata(), [1, 1, 0.5, 0])
    assert prq_choices.choice_label("rho(keepaway 4v3 25x25)") == "Pi_4v3 (mapped)"
    fig, axes = plt.subplots(1, 2)
    prq_choices.draw_prq_choices(axes, hand_history())
    assert axes[0].get_xscale() == "log" and axes[1].get_xscale() == "log"
    (switch,) = gids(axes[0], "last-switch")
    assert np.allclose(switch.get_xdata(), 3)  # episodes 3 and 4 chose "new"
    fig = prq_choices.prq_choices_figure({1: hand_history(), 3: hand_history()}, window=2, title="x")
    assert len(fig.axes) == 4
    with pytest.raises(ValueError, match="at least one keeper"):
        prq_choices.prq_choices_figure({})


def test_log_bin_shares_and_last_switch():
    chosen = np.array([1] * 9 + [0] * 91)  # 100 episodes: the past policy for 9, then the new one
    edges, shares = prq_choices.log_bin_shares(chosen, 2, per_decade=2)
    assert edges[0] == 1 and edges[-1] == 101 and np.all(np.diff(edges) > 0)
    np.testing.assert_allclose(shares.sum(axis=1), 1.0)
    counts = np.round(shares * np.diff(edges)[:, None]).sum(axis=0)
    assert counts.tolist() == [91, 9]  # every episode in exactly one bin
    assert shares[0].tolist() == [0.0, 1.0] and shares[-1].tolist() == [1.0, 0.0]
    assert prq_choices.last_switch(chosen) == 10 and prq_choices.last_switch([2, 2, 2]) == 1
    with pytest.raises(ValueError, match="chosen entries must be in \\[0, 1\\]"):
        prq_choices.log_bin_shares([0, 2], 2)


def test_draw_variant_metrics():
    def run(reuse, scratch=(9.0, 8.0, 10.0)):
        m = lambda v: {"mean": v[0], "ci_low": v[1], "ci_high": v[2], "n": 5}
        return {"arms": {"4v3/scratch": {"asymptote_s": m(scratch)}, "4v3/reuse": {"asymptote_s": m(reuse)}}}

    fig, ax = plt.subplots()
    paper = {**run((7.0, 6.0, 8.0)), "provenance": {"kit_version": "0.4.0"}}
    old = run((9.5, 9.0, 10.0), scratch=(10.5, 10.0, 11.0))  # made by 0.2: no provenance, its own scratch arm
    run_results.draw_variant_metrics(ax, {"paper": paper, "p-min": old}, "4v3")
    points = gids(ax, "variant")
    assert [p.get_ydata()[0] for p in points] == [7.0, 9.5]
    # each run beside its own scratch arm, not the first run's: one band per run, at its own height
    bands = gids(ax, "scratch-band")
    assert len(bands) == 2
    fig.canvas.draw()
    spans = [sorted(ax.transData.inverted().transform(b.get_window_extent().get_points())[:, 1]) for b in bands]
    np.testing.assert_allclose(spans, [[8.0, 10.0], [10.0, 11.0]], atol=1e-6)
    assert [t.get_text() for t in ax.get_xticklabels()] == [
        "PRQ as in the paper\n(kit 0.4.0; scratch 9.00)", "variant:\np_min = 0.05\n(not in the paper)\n(kit 0.2; scratch 10.50)"]
    assert ax.get_legend() is None  # no legend over the points: the figure's legend names band and points
    labels = ax.get_legend_handles_labels()[1]
    assert labels == ["its own learning-from-scratch arm: 95% CI (band), mean (line)", "reuse arm: mean and 95% CI"]
    assert run_results.run_version(paper) == "0.4.0" and run_results.run_version(old) == "0.2"
    with pytest.raises(ValueError, match="at least one metrics.json"):
        run_results.draw_variant_metrics(ax, {}, "4v3")
    # many runs of one version (the study): short names, no version, each its own scratch mean
    fig, ax = plt.subplots()
    same = {name: {**run((7.0 + k, 6.0 + k, 8.0 + k)), "provenance": {"kit_version": "0.4.0"}}
            for k, name in enumerate(("paper", "psi-cycle", "p-min", "tau-slow"))}
    run_results.draw_variant_metrics(ax, same, "4v3")
    assert [t.get_text() for t in ax.get_xticklabels()] == [
        "paper\nscratch 9.00", "psi-cycle\nscratch 9.00", "p-min\nscratch 9.00", "tau-slow\nscratch 9.00"]
    assert len(ax.texts) == 4  # a few runs: each point's mean written beside it
    # the whole study (thirteen runs): names alone, slanted, no two labels overlap, no numbers by the points
    names = ["paper", "psi-cycle", "p-min", "tau-slow", "source-60h", "epsilon", "psi-episode", "warmup",
             "gain-last", "tau-decision", "tau-start", "gain-source", "team-choice"]
    fig, ax = plt.subplots(figsize=(5, 4))
    many = {name: {**run((7.0, 6.0, 8.0)), "provenance": {"kit_version": "0.4.0"}} for name in names}
    run_results.draw_variant_metrics(ax, many, "4v3")
    ticks = ax.get_xticklabels()
    assert [t.get_text() for t in ticks] == names
    assert not ax.texts
    fig.canvas.draw()
    # slanted labels are parallel strips: apart when the ticks' spacing across the slant exceeds a line
    import math

    spacing = np.diff(ax.transData.transform([(k, 0) for k in range(len(names))])[:, 0])
    angle = ticks[0].get_rotation()
    line = ticks[0].get_fontsize() * fig.dpi / 72.0
    assert angle > 0 and spacing.min() * math.sin(math.radians(angle)) > line
    plt.close("all")


def test_readable_metrics_table_never_prints_a_negative_duration():
    from keepaway_lite.lab.metrics import metrics_table

    def arm(task, name, js):
        ci = lambda m, lo, hi, n=2: {"mean": m, "ci_low": lo, "ci_high": hi, "std": 1.0, "n": n}  # noqa: E731
        return {"task": task, "arm": name, "seeds": 2, "jump_start_s": ci(*js), "asymptote_s": ci(4.54, 4.42, 4.67),
                "auc_s_h": ci(0.2, -0.1, 0.5), "time_to_threshold_h": {"statistic": "restricted mean", "mean": 0.03,
                "ci_low": -0.22, "ci_high": 0.28, "n": 2, "reached": 1, "horizon_h": 0.05, "median_h": 0.03}}

    m = {"arms": {"4v3/scratch": arm("4v3", "scratch", (6.56, -8.71, 21.82)),
                  "4v3/reuse": arm("4v3", "reuse", (4.80, 3.25, 6.35))},
         "paired": {"4v3": {"jump_start_s": {"mean": -1.76, "ci_low": -9.0, "ci_high": 5.5, "std": 1.0, "n": 2}}}}
    raw = metrics_table(m)
    assert "6.56 [-8.71, 21.82]" in raw  # what the lab's table prints
    text = run_results.readable_metrics_table(m)
    assert "6.56 [< 0, 21.82]†" in text and "-8.71" not in text
    assert "0.03 [< 0, 0.28]† (horizon 0.05 h)" in text and "0.2 [< 0, 0.5]†" in text
    assert "4.80 [3.25, 6.35] |" in text  # an interval above 0 is left as it is
    assert "-1.76 [-9.00, +5.50]" in text  # a difference keeps its negative bound
    assert text.count(run_results.NEGATIVE_BOUND_NOTE) == 1
    fine = arm("4v3", "reuse", (4.8, 3.2, 6.3))
    fine["auc_s_h"]["ci_low"] = fine["time_to_threshold_h"]["ci_low"] = 0.01
    assert "†" not in run_results.readable_metrics_table({"arms": {"4v3/reuse": fine}})


def test_psi_after_a_few_decisions():
    last, mean = run_results.psi_after(np.array([1, 8, 14]))
    np.testing.assert_allclose(last, [1.0, 0.95 ** 7, 0.95 ** 13])
    np.testing.assert_allclose(mean, [1.0, (1 - 0.95 ** 8) / (8 * 0.05), (1 - 0.95 ** 14) / (14 * 0.05)])
    assert run_results.psi_after(3, v=1.0)[1] == pytest.approx(1.0)


def test_decisions_per_episode(policies_dir):
    from keepaway_lite.lab.experiments import trial_dir

    src = trial_dir(policies_dir, "3v2-scratch-s0")
    counts = run_results.decisions_per_episode(src, "4v3", episodes=20, seed=0)
    assert sorted(counts) == [1, 2, 3, 4]
    assert all(c.dtype.kind == "i" and np.all(c >= 1) and len(c) <= 20 for c in counts.values())
    assert sum(len(c) for c in counts.values()) >= 20  # every episode has at least one decision
    again = run_results.decisions_per_episode(src, "4v3", episodes=20, seed=0)
    assert all(np.array_equal(counts[k], again[k]) for k in counts)  # the eval stream: reproducible


def test_prq_choices_figure_text_is_readable():
    import matplotlib.text

    fig = prq_choices.prq_choices_figure({1: hand_history(), 3: hand_history()}, title="x")
    fig.canvas.draw()
    sizes = [t.get_fontsize() for t in fig.findobj(matplotlib.text.Text) if t.get_text() and t.get_visible()]
    assert min(sizes) >= 9 and fig.get_size_inches()[0] <= 10.0


# --------------------------------------------------------------------------- the transfer run and widget (viz.live_runs)


def test_transfer_run_and_drawing(policies_dir):
    reuse = live_runs.transfer_run(policies_dir, psi=0.8, v=0.9, tau_step=0.1, minutes=0.5)
    scratch = live_runs.transfer_run(policies_dir, minutes=0.5, reuse=False)
    assert sum(hasattr(a, "history_arrays") for a in reuse.agents) == 3
    assert not any(hasattr(a, "history_arrays") for a in scratch.agents)
    assert reuse.agents[0].params.psi == 0.8 and reuse.agents[0].params.tau_step == 0.1
    fig, axes = plt.subplots(1, 3)
    live_runs.draw_transfer_run(axes, reuse, scratch, window=3)
    assert len(gids(axes[0], "curve")) == 2
    n_hist = sum(1 for a in reuse.agents if hasattr(a, "history_arrays") and len(a.history))
    assert len(gids(axes[1], "fraction")) == n_hist and len(gids(axes[2], "probability")) == n_hist
    with pytest.raises(FileNotFoundError, match="no 3v2 policies"):
        live_runs.transfer_run(policies_dir / "missing", minutes=0.5)


def test_transfer_widget_builds_and_runs(policies_dir):
    pytest.importorskip("ipywidgets")
    box = live_runs.transfer_widget(policies_dir, minutes=2.0)
    sliders = [w for row in box.children[:2] for w in row.children if hasattr(w, "value")]
    assert {w.description for w in sliders} >= {"psi", "v", "tau_step", "minutes"}
    box.run()  # draws into the Output widget without error


# --------------------------------------------------------------------------- projector-sized text, legends off the data


def _min_font(fig):
    """The smallest font size (points) of any visible, non-empty text of ``fig``."""
    from matplotlib.text import Text

    fig.canvas.draw()
    sizes = [t.get_fontsize() for t in fig.findobj(Text) if t.get_visible() and t.get_text().strip()]
    return min(sizes)


def _extent(artist, fig):
    fig.canvas.draw()
    return artist.get_window_extent(fig.canvas.get_renderer())


def test_learning_run_labels_close_baselines_apart_and_keeps_the_legend_off_the_axes():
    curve = Curve.from_durations(np.random.default_rng(0).normal(4.6, 1.0, 200).clip(1.0))
    fig, ax = plt.subplots(figsize=(8, 4.6))
    live_runs.draw_learning_run(ax, curve, curve.hours / 4, {"random": 4.59, "pass-k2": 4.55}, greedy=[5.0, 6.0, 7.0])
    labels = gids(ax, "baseline-label")
    assert sorted(t.get_text() for t in labels) == ["Pass K2 4.55 s", "random 4.59 s"]
    a, b = (_extent(t, fig) for t in labels)
    assert not a.overlaps(b)  # 0.04 s apart: one label above its line, one below
    axes_box = _extent(ax, fig)
    assert all(_extent(t, fig).x0 >= axes_box.x1 for t in labels)  # written beside the axes, not over the data
    assert _extent(ax.get_legend(), fig).y1 <= axes_box.y0  # the legend under the axes
    assert _min_font(fig) >= 9


def test_label_offsets():
    # far apart: each label just above its line; two close lines: one below, one above
    assert live_runs.label_offsets([2.0, 8.0], (0, 10), 200) == [2.0, 2.0]
    assert live_runs.label_offsets([4.59, 4.55], (0, 10), 200) == [2.0, -2.0]
    # three close lines: the lowest below its line, the two others stacked above the highest
    off = live_runs.label_offsets([1.0, 1.1, 1.2], (0, 10), 200, text_pt=9)
    y = [20.0, 22.0, 24.0]
    assert off[0] < 0 and off[1] > 0 and off[2] > 0
    assert (y[2] + off[2]) - (y[1] + off[1]) >= 1.25 * 9 - 1e-9


def test_policy_comparison_has_no_legend_and_labels_the_ticks_above_the_intervals():
    durations = {"mapped past policies": [5.0, 6.0, 7.0], "random": [4.0, 4.5, 5.0], "pass-k2": [4.4, 4.6, 4.8]}
    fig, axes = plt.subplots(1, 2, figsize=(9.6, 4.6), sharey=True)
    mapping_tables.draw_policy_comparison(axes[0], {"home": [15.0, 20.0, 25.0], "random": [6.0, 6.5, 7.0]},
                                          {"random": 7.25})
    mapping_tables.draw_policy_comparison(axes[1], durations, {"random": 5.56, "pass-k2": 5.83})
    assert axes[0].get_legend() is None and axes[1].get_legend() is None
    assert axes[0].get_ylim()[1] > 25.0  # sharey: the tall bar of the left panel is not cut by the right one
    stats = mapping_tables.duration_stats(durations)
    labels = gids(axes[1], "published-label")
    for t, name in zip(labels, ["random", "pass-k2"]):
        k = list(durations).index(name)
        assert t.xy == (k, max({"random": 5.56, "pass-k2": 5.83}[name], stats[name].high))
    a, b = (_extent(t, fig) for t in labels)
    assert not a.overlaps(b)
    assert _min_font(fig) >= 9


def test_cmac_and_mapping_pictures_use_projector_sized_text():
    c = keepaway_tile_coder(3, 2)
    fig = plt.figure(figsize=(9.6, 8))
    grid = fig.add_gridspec(2, 2, height_ratios=[1.1, 1])
    cmac.draw_tilings(fig.add_subplot(grid[0, :]), c, "d(K1,C)", 5.3, span=2.5)
    cmac.draw_shared_tiles(fig.add_subplot(grid[1, 0]), c, "d(K1,C)", 5.3)
    cmac.draw_tile_widths(fig.add_subplot(grid[1, 1]), c)
    assert _min_font(fig) >= 9
    d3, d4 = domains()
    fig, ax = plt.subplots(figsize=(5, 7))
    mapping_tables.draw_mapping(ax, keepaway_mapping(d3, d4))
    assert _min_font(fig) >= 9


# --------------------------------------------------------------------------- the notebooks' self-checks (04, 05, 06)
# The check cells hold the check logic (the exercises' convention): these tests run a notebook's own
# setup and check cells, found by what they contain, with right and wrong answers.

NOTEBOOKS = __import__("pathlib").Path(__file__).resolve().parents[1] / "notebooks"


def _notebook_cells(name):
    return json.loads((NOTEBOOKS / name).read_text())["cells"]


def _cell_source(cells, marker, kind="code"):
    found = [c for c in cells if c["cell_type"] == kind and marker in "".join(c["source"])]
    assert len(found) == 1, f"expected one {kind} cell containing {marker!r}, found {len(found)}"
    return "".join(found[0]["source"])


def _run_check(name, setup_markers, check_marker, student, monkeypatch, capsys, ns=None):
    """Run the setup cells, then ``student`` (source), then the check cell; return what the check printed."""
    monkeypatch.chdir(NOTEBOOKS)
    monkeypatch.delenv("KEEPAWAY_SOLUTIONS", raising=False)
    cells = _notebook_cells(name)
    ns = {} if ns is None else ns
    for marker in setup_markers:
        exec(_cell_source(cells, marker), ns)
    exec(student, ns)
    capsys.readouterr()
    exec(_cell_source(cells, check_marker), ns)
    return capsys.readouterr().out


def _solution(name, defines):
    from keepaway_lite.course.exercises import solution_code

    return solution_code({"source": _cell_source(_notebook_cells(name), f"def {defines}(", kind="markdown")})


SARSA_SETUP = ["LIVE_HOURS =", "learner = SarsaLambda.for_env(env)", "s2 = s.copy()"]
SARSA_WITHOUT_GAMMA = '''
def my_sarsa_backup(q_sa, r, q_next, alpha, gamma):
    delta = r - q_sa if q_next is None else r + q_next - q_sa
    return delta, q_sa + alpha * delta
'''


def test_notebook_05_sarsa_check_needs_gamma(monkeypatch, capsys):
    nb = "05_sarsa_cmac_3v2.ipynb"
    check = 'check_function("Sarsa backup"'
    out = _run_check(nb, SARSA_SETUP, check, _solution(nb, "my_sarsa_backup"), monkeypatch, capsys)
    assert out.startswith("Sarsa backup: correct")
    out = _run_check(nb, SARSA_SETUP, check, SARSA_WITHOUT_GAMMA, monkeypatch, capsys)
    assert out.startswith("Sarsa backup: not right yet")  # right at gamma = 1: the gamma = 0.9 cases catch it


def test_notebook_05_tile_number_check(monkeypatch, capsys):
    nb = "05_sarsa_cmac_3v2.ipynb"
    setup = ["LIVE_HOURS =", "coder = keepaway_tile_coder(3, 2)"]
    out = _run_check(nb, setup, 'check_function("tile number"', _solution(nb, "my_tile_number"), monkeypatch, capsys)
    assert out.startswith("tile number: correct")
    no_offset = "import math\ndef my_tile_number(x, low, width, j, n_tilings):\n    return math.floor((x - low) / width) + 1\n"
    out = _run_check(nb, setup, 'check_function("tile number"', no_offset, monkeypatch, capsys)
    assert out.startswith("tile number: not right yet")


def test_notebook_06_rho_check_wants_a_value_error_for_a_missing_name(monkeypatch, capsys):
    nb = "06_cross_domain_mapping.ipynb"
    setup, check = ["envs = {task: KeepawayEnv"], 'check_function("rho_S from names"'
    out = _run_check(nb, setup, check, _solution(nb, "my_rho_s"), monkeypatch, capsys)
    assert out.splitlines() == ["rho_S from names: correct", "rho_S with a missing name: correct"]
    silent = '''
def my_rho_s(past_names, new_names):
    where = {name: j for j, name in enumerate(new_names)}
    return np.array([where.get(name, -1) for name in past_names])
'''
    out = _run_check(nb, setup, check, silent, monkeypatch, capsys)
    assert "rho_S with a missing name: not right yet" in out and "expected 'raises ValueError'" in out
    todo = "def my_rho_s(past_names, new_names):\n    raise NotImplementedError\n"
    out = _run_check(nb, setup, check, todo, monkeypatch, capsys)
    assert out.splitlines()[0].startswith("rho_S from names: not attempted yet") and len(out.splitlines()) == 1


def test_notebook_04_checks_its_orderings_on_the_calibration_data(monkeypatch, capsys):
    import dataclasses

    from keepaway_lite.lab.calibration import read_json

    path = NOTEBOOKS.parent / "data" / "calibration.json"
    if not path.exists():
        pytest.skip("no data/calibration.json in this copy")
    check = _notebook_cells("04_keepaway_simulator.ipynb")
    src = _cell_source(check, "claims = {")
    rows = read_json(path)
    exec(src, {"rows": rows, "source": "data/calibration.json"})  # the committed data support the text
    assert "NOT SUPPORTED" not in capsys.readouterr().out
    # a table in which hold beats random in 4v3 contradicts the text: the cell fails
    swapped = [dataclasses.replace(r, mean_s=9.0) if (r.task, r.policy) == ("4v3", "hold") else r for r in rows]
    with pytest.raises(AssertionError, match="does not support"):
        exec(src, {"rows": swapped, "source": "data/calibration.json"})
    # a small recomputed sketch only prints
    exec(src, {"rows": swapped, "source": "recomputed here, 8 episodes per row"})
    assert "NOT SUPPORTED: hold < random < hand-coded" in capsys.readouterr().out
