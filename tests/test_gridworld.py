"""Tests for keepaway_lite.gridworld: the map, noisy moves, goal tasks, validation, pictures."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from keepaway_lite.gridworld import (  # noqa: E402
    LIBRARY_GOALS, NEW_GOALS, GoalTask, GridParams, GridWorld, draw_map, draw_policy, draw_values,
    noise_offset_probabilities,
)
from keepaway_lite.learners import TabularPolicy  # noqa: E402

WORLD = GridWorld()


def test_map_shape_and_border():
    assert (WORLD.width, WORLD.height) == (24, 21)
    assert WORLD.domain.n_states == 24 * 21 and WORLD.domain.action_names == ("N", "E", "S", "W")
    assert WORLD.walls[0].all() and WORLD.walls[-1].all() and WORLD.walls[:, 0].all() and WORLD.walls[:, -1].all()
    for g in LIBRARY_GOALS + NEW_GOALS:
        assert WORLD.is_free(*g)


@pytest.mark.parametrize("goal, why", [((0, 0), "a wall"), ((24, 3), "off the grid"), ((3, -1), "off the grid")])
def test_bad_goal_raises_naming_goal(goal, why):
    with pytest.raises(ValueError) as e:
        GoalTask(WORLD, goal)
    msg = str(e.value)
    assert msg.startswith("goal must be") and "x in [0, 23], y in [0, 20]" in msg and str(goal) in msg and why in msg


def test_bad_noise_raises():
    with pytest.raises(ValueError, match=r"noise must be in \[0, 1\], got 1.5"):
        GridParams(noise=1.5)


def test_noise_offsets():
    assert noise_offset_probabilities(0.2) == pytest.approx((0.05, 0.9, 0.05), abs=1e-12)


def test_reset_is_free_and_not_goal():
    task = GoalTask(WORLD, (18, 1))
    rng = np.random.default_rng(0)
    starts = {task.reset(rng) for _ in range(3000)}
    assert task.goal_state not in starts
    assert all(WORLD.is_free(*WORLD.xy(s)) for s in starts)
    assert len(starts) == len(WORLD.free_states) - 1  # every free cell appears (3000 draws over 300 cells)


def test_moves_match_transition_matrix():
    """Empirical next-cell frequencies from (13, 2) (open room), action E, vs P: within 4 binomial sigmas."""
    s = WORLD.state(13, 2)
    rng = np.random.default_rng(1)
    n = 20000
    counts = np.bincount([WORLD.sample_next(s, 1, rng) for _ in range(n)], minlength=WORLD.domain.n_states)
    p = WORLD.transition_matrix()[1, s]
    assert p[WORLD.state(14, 2)] == pytest.approx(0.81, abs=1e-12)
    sigma = np.sqrt(p * (1 - p) / n)
    assert np.all(np.abs(counts / n - p) <= 4 * sigma + 1e-12)


def test_walls_block_and_rows_sum_to_one():
    P = WORLD.transition_matrix()
    assert np.allclose(P.sum(axis=2), 1.0)
    walls = WORLD.walls.ravel()
    free = WORLD.free_states
    assert P[:, free][:, :, walls].sum() == 0.0  # never into a wall
    # (1, 1) is a corner: N and W are blocked, the agent stays (or drifts along the wall)
    s = WORLD.state(1, 1)
    assert P[0, s, s] > 0.8 and P[3, s, s] > 0.8


def test_noise_zero_is_deterministic():
    w = GridWorld(params=GridParams(noise=0.0))
    rng = np.random.default_rng(0)
    assert {w.sample_next(w.state(9, 14), 1, rng) for _ in range(100)} == {w.state(10, 14)}


def test_same_seed_same_trajectory():
    task = GoalTask(WORLD, (3, 2))

    def trajectory(seed):
        rng = np.random.default_rng(seed)
        s = task.reset(rng)
        out = [s]
        for k in range(200):
            s, r, d = task.step(s, k % 4, rng)
            out.append((s, r, d))
        return out

    assert trajectory(7) == trajectory(7)
    assert trajectory(7) != trajectory(8)


def test_optimal_gain_and_policy_gain_agree():
    task = GoalTask(WORLD, (18, 1))
    q = task.optimal_q()
    pol = TabularPolicy(WORLD.domain, q.argmax(axis=1))
    assert task.policy_gain(pol) == pytest.approx(task.optimal_gain(), abs=1e-8)
    assert 0.2 < task.optimal_gain() < 0.6


def test_pictures_draw():
    task = GoalTask(WORLD, (18, 1))
    q = task.optimal_q()
    fig, axes = plt.subplots(1, 3)
    draw_map(axes[0], WORLD, goals=LIBRARY_GOALS, labels=["1", "2", "3", "4"])
    draw_policy(axes[1], WORLD, TabularPolicy(WORLD.domain, q.argmax(axis=1)), goal=(18, 1))
    draw_values(axes[2], WORLD, q.max(axis=1), goal=(18, 1))
    plt.close(fig)


def test_sparse_optimal_q_equals_dense_value_iteration():
    from keepaway_lite.mdp import value_iteration

    task = GoalTask(WORLD, (3, 18))
    P, R, terminal = task.model()
    dense = value_iteration(P, R, task.gamma, terminal=terminal, tol=1e-12)
    keep = np.arange(WORLD.domain.n_states) != task.goal_state  # Q at the terminal goal is not defined
    assert np.max(np.abs(dense[keep] - task.optimal_q()[keep])) < 1e-9
