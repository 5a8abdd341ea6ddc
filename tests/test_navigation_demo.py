"""Tests for keepaway_lite.navigation_demo (tiny sizes: seconds) and its command line."""
from __future__ import annotations

import json
import os

import numpy as np
import pytest

from keepaway_lite import cli
from keepaway_lite.gridworld import GoalTask, GridWorld
from keepaway_lite.navigation_demo import (
    NavigationParams, learn_from_scratch, learn_with_pi_reuse, learn_with_prq, learn_library, run_navigation_demo,
)

TINY = NavigationParams(episodes=40, library_episodes=60, runs=1)


def test_demo_writes_figure_and_summary(tmp_path):
    s = run_navigation_demo(str(tmp_path), seed=3, params=TINY)
    assert os.path.isfile(s["figure"]) and s["figure"].endswith(".png")
    assert set(s["gain"]) == {"scratch", "pi-reuse best", "PRQ"}
    assert sum(s["prq_final_probabilities"].values()) == pytest.approx(1.0, abs=1e-3)
    assert 0.0 < s["optimal_gain"] < 1.0
    json.dumps(s)  # JSON-serialisable
    assert run_navigation_demo(str(tmp_path), seed=3, params=TINY) == s  # same seed, same summary


def test_helpers_are_deterministic_and_reuse_helps_early():
    world = GridWorld()
    lib = learn_library(world, [(15, 2)], 1000, np.random.default_rng(0))
    task = GoalTask(world, (18, 1))
    a = learn_with_pi_reuse(task, lib[0], 60, np.random.default_rng(1), eval_every=30)
    b = learn_with_pi_reuse(task, lib[0], 60, np.random.default_rng(1), eval_every=30)
    assert np.array_equal(a.returns, b.returns) and np.array_equal(a.learner.q, b.learner.q)
    assert list(a.eval_episodes) == [0, 30, 60]
    s = learn_from_scratch(task, 60, np.random.default_rng(1))
    # 60 episodes: reusing the policy of the neighbouring goal beats a random walk by far
    assert a.returns.mean() > s.returns.mean() + 0.05
    p = learn_with_prq(task, lib, 20, np.random.default_rng(2))
    assert len(p.agent.history) == 20


def test_cli_json(tmp_path, capsys, monkeypatch):
    import keepaway_lite.navigation_demo as nd

    monkeypatch.setattr(nd, "FAST", TINY)
    rc = cli.main(["navigation", "--out", str(tmp_path), "--seed", "1", "--fast", "--json"])
    assert rc == 0
    out = capsys.readouterr().out.strip()
    summary = json.loads(out)  # exactly one JSON object
    assert summary["seed"] == 1 and summary["fast"] is True and summary["episodes"] == TINY.episodes
    rc = cli.main(["navigation", "--out", str(tmp_path), "--seed", "1", "--fast"])
    assert rc == 0 and "PRQ" in capsys.readouterr().out
