"""Tests for KeepawayEnv.run_episodes and keepaway_lite.keepaway.kernels.run (runs of episodes in one
kernel call).

The reference is the loop it replaces, as a learning trial played it before: for each seed,
``env.reset(seed=seed)`` then ``env.run_episode(agents)``. Each case plays the same episodes both
ways from twin envs and twin teams and asks for equality with no tolerance: the episodes' logs,
then everything the agents hold (weights, traces, histories, PRQ's W, U, tau and choices, the
strategies' counters, the Generators' states), the env's arrays and its Generator, and the next
episode played one by one after it.
"""
from __future__ import annotations

import numpy as np
import pytest

from keepaway_lite.keepaway import env as env_module
from keepaway_lite.keepaway.config import KeepawayConfig
from keepaway_lite.keepaway.env import KeepawayEnv
from keepaway_lite.keepaway.physics import World
from keepaway_lite.keepaway.policies import make_team
from keepaway_lite.lab.protocol import LearnParams
from keepaway_lite.lab.training import episode_seed, make_keepers
from keepaway_lite.mapping import keepaway_mapping
from keepaway_lite.sarsa import SarsaPolicy
from keepaway_lite.tiles import keepaway_tile_coder

WORLD = ("pos", "vel", "ang", "S", "noise_buffer", "xv", "last_speed", "cmd_kind", "cmd_val", "kick_acc")
ENV = ("E", "first", "rewards", "states", "deciders", "actions", "ball_dist", "kickable", "path",
       "intercept_cycles", "getopen_targets", "takers_by_ball")


def past_policies(env: KeepawayEnv, n: int, m: int) -> list[list]:
    """Per keeper of ``env``, one random nvm policy (ties over a third of the tiles) mapped into it."""
    src = KeepawayEnv(KeepawayConfig.for_task(f"{n}v{m}", 25)).domain
    libs: list[list] = [[] for _ in range(env.config.n_keepers)]
    for i in range(n):
        coder = keepaway_tile_coder(n, m)
        w = np.random.default_rng([n, m, i]).normal(size=(n, coder.n_tiles))
        w[:, ::3] = 0.0
        pol = SarsaPolicy(src, coder, w, name=f"{n}v{m} keeper {i + 1}", rng=np.random.default_rng([7, i]))
        libs[i].append(keepaway_mapping(src, env.domain).apply(pol))
    return libs


def twins(task: str, engine: str = "numba", reuse: bool = False, params: LearnParams | None = None):
    out = []
    for _ in range(2):
        env = KeepawayEnv(KeepawayConfig.for_task(task, 25, engine=engine), seed=3)
        libs = past_policies(env, env.config.n_keepers - 1, env.config.n_takers - 1) if reuse else []
        rngs = [np.random.default_rng([11, i]) for i in range(env.config.n_keepers)]
        out.append((env, make_keepers(env, params or LearnParams(), libs, rngs)))
    return out


def one_by_one(env: KeepawayEnv, agents: list, seeds: list[int], elapsed: float = 0.0,
               stop_at: float = float("inf")) -> list:
    logs, total = [], elapsed
    for seed in seeds:
        env.reset(seed=seed)
        logs.append(env.run_episode(agents))
        total += logs[-1].seconds
        if total >= stop_at:
            break
    return logs


def assert_same(a: tuple, b: tuple) -> None:
    (env1, team1), (env2, team2) = a, b
    for name in WORLD:
        np.testing.assert_array_equal(getattr(env1.world, name), getattr(env2.world, name), err_msg=name)
    for name in ENV:
        np.testing.assert_array_equal(getattr(env1, name), getattr(env2, name), err_msg=name)
    assert env1.rng.bit_generator.state == env2.rng.bit_generator.state
    assert (env1.episode, env1.total_cycles, env1.last_log) == (env2.episode, env2.total_cycles, env2.last_log)
    for x, y in zip(team1, team2):
        np.testing.assert_array_equal(x.learner.weights, y.learner.weights)
        for p, q in zip(x.learner._traces, y.learner._traces):
            np.testing.assert_array_equal(p, q)
        assert x.rng.bit_generator.state == y.rng.bit_generator.state
        inner_x, inner_y = getattr(x, "agent", x), getattr(y, "agent", y)
        assert inner_x.history == inner_y.history
        for att in ("h", "sources", "_ret", "_undiscounted", "_discount", "_action", "active", "episode_h"):
            assert getattr(inner_x, att) == getattr(inner_y, att), att
        np.testing.assert_array_equal(inner_x._state, inner_y._state)
        if hasattr(x, "w"):
            np.testing.assert_array_equal(x.w, y.w)
            np.testing.assert_array_equal(x.counts, y.counts)
            assert (x.tau, x._chosen, x._tau_choice) == (y.tau, y._chosen, y._tau_choice)
            np.testing.assert_array_equal(x.history_arrays()["chosen"], y.history_arrays()["chosen"])
            np.testing.assert_array_equal(x.history_arrays()["w"], y.history_arrays()["w"])
            np.testing.assert_array_equal(x.history_arrays()["probabilities"], y.history_arrays()["probabilities"])
            for p, q in zip(x.library, y.library):
                g, h = p.policy._rng, q.policy._rng
                assert g.bit_generator.state == h.bit_generator.state
    # and they go on alike, one by one
    seed = episode_seed("next", 0, 0)
    env1.reset(seed=seed)
    env2.reset(seed=seed)
    assert env1.run_episode(team1) == env2.run_episode(team2)
    for x, y in zip(team1, team2):
        np.testing.assert_array_equal(x.learner.weights, y.learner.weights)


@pytest.mark.parametrize("task,reuse,block", [("3v2", False, 2048), ("4v3", True, 2048), ("5v4", False, 256),
                                              ("5v4", True, 2048)])
def test_a_run_is_the_episodes_one_by_one(task, reuse, block, monkeypatch):
    """Learning from scratch and PRQ reusing mapped policies, over every task: the same episodes, the
    same agents, the same env. With blocks of 256 draws of noise (not the 2048 of a trial) episodes
    outrun their first block, and the run goes back for the next."""
    from keepaway_lite.keepaway import physics
    from keepaway_lite.keepaway.kernels import layout as L

    monkeypatch.setattr(physics, "NOISE_BLOCK", block)
    refills = []
    real = World.ensure_noise

    def counting(self):
        refills.append(bool(self.S[L.S_NOISE_POS] > self.S[L.S_NOISE_END]) and self.S[L.S_CYCLE] > 0)
        real(self)
    monkeypatch.setattr(World, "ensure_noise", counting)
    a, b = twins(task, reuse=reuse)
    seeds = [episode_seed(task, 5, k) for k in range(60)]
    expected = one_by_one(*a, seeds)
    refills.clear()
    got = b[0].run_episodes(b[1], seeds[:25]) + b[0].run_episodes(b[1], seeds[25:])
    assert got == expected
    if block < 2048:
        assert sum(refills) > 10
    assert b[0].compiled_team(b[1]) is not None
    assert_same(a, b)


def test_a_run_stops_after_the_episode_that_reaches_the_stop():
    a, b = twins("3v2")
    seeds = [episode_seed("3v2", 1, k) for k in range(40)]
    expected = one_by_one(*a, seeds, elapsed=100.0, stop_at=160.0)
    got = b[0].run_episodes(b[1], seeds, elapsed=100.0, stop_at=160.0)
    assert 1 < len(got) < 40 and got == expected
    assert 100.0 + sum(g.seconds for g in got[:-1]) < 160.0 <= 100.0 + sum(g.seconds for g in got)
    assert_same(a, b)


def test_the_records_grow_when_the_sources_outrun_them(monkeypatch):
    """Room for one step's sources a keeper and an episode: the run grows its records and goes on."""
    monkeypatch.setattr(env_module, "RUN_SOURCES", 1)
    a, b = twins("4v3", reuse=True)
    seeds = [episode_seed("4v3", 2, k) for k in range(12)]
    assert b[0].run_episodes(b[1], seeds) == one_by_one(*a, seeds)
    assert_same(a, b)


def test_the_python_engine_runs_the_same_kernels_uncompiled():
    (env1, team1), _ = twins("3v2", engine="python")
    (env2, team2), _ = twins("3v2", engine="numba")
    seeds = [episode_seed("3v2", 3, k) for k in range(4)]
    assert env1.run_episodes(team1, seeds) == env2.run_episodes(team2, seeds)
    for x, y in zip(team1, team2):
        np.testing.assert_array_equal(x.learner.weights, y.learner.weights)
    np.testing.assert_allclose(env1.world.pos, env2.world.pos, rtol=0, atol=1e-9)


def test_agents_the_team_cannot_play_run_one_by_one():
    cfg = KeepawayConfig.for_task("3v2", 25)
    seeds = [episode_seed("3v2", 4, k) for k in range(5)]
    env1, env2 = KeepawayEnv(cfg, seed=0), KeepawayEnv(cfg, seed=0)
    agents = make_team("hand-coded", cfg)
    assert env2.compiled_team(agents) is None
    assert env1.run_episodes(agents, seeds) == one_by_one(env2, agents, seeds)
    assert env1.rng.bit_generator.state == env2.rng.bit_generator.state


def test_seeds_must_be_non_negative_integers():
    (env, team), _ = twins("3v2")
    with pytest.raises(ValueError, match="seed must be"):
        env.run_episodes(team, [1, -2])
    with pytest.raises(ValueError, match="seed must be an integer"):
        env.run_episodes(team, [1.5])
    assert env.run_episodes(team, []) == []
