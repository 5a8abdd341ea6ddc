"""Benchmark policies: names, the hand-coded rule, and the robust orderings."""
from __future__ import annotations

import numpy as np
import pytest

from keepaway_lite.keepaway.policies import POLICY_NAMES, hand_coded_action, make_policy
from keepaway_lite.lab.calibration import run_baseline
from keepaway_lite.state_variables import state_variable_names


def test_make_policy_names() -> None:
    rng = np.random.default_rng(0)
    for name in POLICY_NAMES:
        p = make_policy(name, 3, rng)
        assert 0 <= p.start(np.zeros(13)) < 3
    assert make_policy("Pass K2", 3).start(np.zeros(13)) == 1
    with pytest.raises(ValueError, match="random, hold, pass-k2, hand-coded"):
        make_policy("greedy", 3, rng)
    with pytest.raises(ValueError, match="rng"):
        make_policy("random", 3)


def test_random_policy_is_uniform_and_seeded() -> None:
    a = make_policy("random", 4, np.random.default_rng(1))
    b = make_policy("random", 4, np.random.default_rng(1))
    xs = [a.step(0.1, np.zeros(19)) for _ in range(4000)]
    assert xs == [b.step(0.1, np.zeros(19)) for _ in range(4000)]
    counts = np.bincount(xs, minlength=4) / 4000
    assert np.all(np.abs(counts - 0.25) < 0.03)  # 4000 draws: sd 0.007


def _state(d_t1: float, min_d: list[float], min_ang: list[float]) -> np.ndarray:
    names = state_variable_names(3, 2)
    s = np.full(len(names), 5.0)
    s[names.index("d(K1,T1)")] = d_t1
    for i, v in enumerate(min_d):
        s[names.index(f"min_j d(K{i + 2},Tj)")] = v
    for i, v in enumerate(min_ang):
        s[names.index(f"min_j ang(K{i + 2},K1,Tj)")] = v
    return s


def test_hand_coded_rule() -> None:
    """Scores: hold 90, pass k = 4 min_j d(Kk,Tj) + min_j ang(Kk,K1,Tj)."""
    assert hand_coded_action(_state(5.1, [0, 0], [0, 0]), 3, 2) == 0  # taker farther than 5 m: hold
    assert hand_coded_action(_state(3.0, [10, 12], [30, 10]), 3, 2) == 0  # 70, 58 < 90: hold
    assert hand_coded_action(_state(3.0, [25, 20], [5, 15]), 3, 2) == 1  # 105 > 95 > 90
    assert hand_coded_action(_state(3.0, [20, 25], [5, 15]), 3, 2) == 2  # 85 < 90 < 115
    assert hand_coded_action(_state(3.0, [20, 20], [15, 15]), 3, 2) == 1  # 95 = 95: the lower k
    assert hand_coded_action(_state(3.0, [15, 0], [30, 0]), 3, 2) == 0  # 90 = 90: hold


def test_orderings_on_3v2() -> None:
    """hold < random < hand-coded, hand-coded more than twice random (60 episodes each)."""
    hold = run_baseline("3v2", 25, "hold", 60, seed=1).mean_s
    rnd = run_baseline("3v2", 25, "random", 60, seed=1).mean_s
    hc = run_baseline("3v2", 25, "hand-coded", 60, seed=1).mean_s
    assert hold < rnd < hc
    assert hc > 2 * rnd


def test_policy_agent_plays_any_policy_and_ignores_rewards():
    from keepaway_lite.keepaway.env import KeepawayEnv
    from keepaway_lite.keepaway.policies import PolicyAgent

    seen = []

    def always_pass_k3(state):
        seen.append(len(state))
        return 2

    agent = PolicyAgent(always_pass_k3, name="pass K3")
    assert agent.name == "pass K3"
    assert agent.start([0.0] * 13) == 2 and agent.step(1.5, [0.0] * 13) == 2 and agent.end(0.3) is None
    env = KeepawayEnv(seed=0)
    log = env.run_episode([agent] * 3)
    assert sum(log.decisions) >= 1 and set(seen) == {13}


def test_a_calibration_file_records_the_code_that_made_it(tmp_path):
    import json

    from keepaway_lite.lab.calibration import calibrate, read_json

    out = tmp_path / "calibration.json"
    rows = calibrate(episodes=3, seed=2, out=out, tasks=(("3v2", 25.0),), policies=("random",))
    meta = json.loads(out.read_text())["meta"]
    assert meta["episodes"] == 3 and meta["seed"] == 2
    prov = meta["provenance"]
    assert {"kit_version", "git_commit", "git_clean", "numpy", "pymunk"} <= prov.keys()
    assert read_json(out) == rows
