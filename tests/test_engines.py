"""The two engines: the simulator's kernels compiled by Numba and the same kernels run as Python.

One source, two ways to run it (keepaway_lite._jit). From the same seeds both engines must
play the same episodes: the same decisions, and the same positions, velocities and body
angles cycle by cycle (equal to 1e-9; in practice bit for bit, since both round every
operation the same way). Random streams are the numpy Generators', drawn outside the kernels.
"""
from __future__ import annotations

import numpy as np
import pytest

from keepaway_lite.keepaway.config import KeepawayConfig
from keepaway_lite.keepaway.env import KeepawayEnv
from keepaway_lite.keepaway.policies import make_team

CYCLES = 2000
"""Cycles compared per task and field (the issue's bar: at least 2,000)."""


class Recorder:
    """A keeper agent that plays a benchmark policy and records every decision it saw."""

    def __init__(self, policy, log):
        self.policy = policy
        self.log = log

    def start(self, state):
        return self._act("start", state)

    def step(self, reward, state):
        self.log.append(("reward", reward))
        return self._act("step", state)

    def end(self, reward, state=None):
        self.log.append(("end", reward))

    def _act(self, kind, state):
        a = self.policy.act(state)
        self.log.append((kind, tuple(np.round(state, 9)), a))
        return a


def play(engine: str, task: str, field: float, cycles: int):
    cfg = KeepawayConfig.for_task(task, field, engine=engine)
    env = KeepawayEnv(cfg, seed=11)
    log: list = []
    rng = np.random.default_rng(12)
    team = [Recorder(p, log) for p in make_team("random", cfg, rng)]
    trace = []
    n = 0
    while n < cycles:
        env.begin_episode(team)
        while True:
            done = env.step_cycle()
            n += 1
            w = env.world
            trace.append(np.concatenate([w.pos.ravel(), w.vel.ravel(), w.ang]))
            if done:
                break
    return log, np.array(trace)


@pytest.mark.parametrize("task", ["3v2", "4v3", "5v4"])
@pytest.mark.parametrize("field", [25.0, 20.0])
def test_the_engines_play_the_same_episodes(task, field):
    log_py, trace_py = play("python", task, field, CYCLES)
    log_nb, trace_nb = play("numba", task, field, CYCLES)
    assert len(trace_py) == len(trace_nb) >= CYCLES
    assert [e for e in log_py if e[0] != "reward"] == [e for e in log_nb if e[0] != "reward"]
    np.testing.assert_allclose([e[1] for e in log_py if e[0] == "reward"],
                               [e[1] for e in log_nb if e[0] == "reward"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(trace_py, trace_nb, rtol=0, atol=1e-9)


def test_an_unknown_engine_is_refused():
    with pytest.raises(ValueError, match=r"engine must be one of 'numba', 'python', got 'cuda'"):
        KeepawayConfig(engine="cuda")


def test_a_trial_learns_the_same_with_the_compiled_team_and_the_python_agents(monkeypatch, tmp_path):
    """training.learn plays a learning team's decisions in kernels (CompiledTeam) when it can;
    with the team switched off the same trial, played by the Python agents, gives the same curve,
    the same weights and the same PRQ choices: 3v2 from scratch, then 4v3 reusing it."""
    from keepaway_lite.lab import training
    from keepaway_lite.lab.protocol import LearnParams

    runs = []
    for compiled in (True, False):
        if not compiled:
            monkeypatch.setattr(KeepawayEnv, "compiled_team", lambda self, agents: None)
        s = training.learn("3v2", 0.05, 0, LearnParams())
        training.save_outcome(s, tmp_path / f"3v2-{compiled}", "3v2", 0)
        r = training.learn("4v3", 0.05, 0, LearnParams(), library_sources=[tmp_path / f"3v2-{compiled}"],
                           arm="reuse")
        runs.append((s, r))
    (s1, r1), (s2, r2) = runs
    np.testing.assert_array_equal(s1.curve.duration_s, s2.curve.duration_s)
    np.testing.assert_array_equal(r1.curve.duration_s, r2.curve.duration_s)
    for a, b in zip(r1.agents, r2.agents):
        np.testing.assert_array_equal(a.learner.weights, b.learner.weights)
    prq1 = [a.history_arrays()["chosen"] for a in r1.agents if hasattr(a, "history_arrays")]
    prq2 = [a.history_arrays()["chosen"] for a in r2.agents if hasattr(a, "history_arrays")]
    assert len(prq1) == 3 and all(np.array_equal(x, y) for x, y in zip(prq1, prq2))


def test_stepping_by_hand_after_a_compiled_episode_plays_the_python_agents():
    """run_episode lets the compiled team play; step_cycle afterwards calls the agents themselves
    (and ends the episode through them), and the next run_episode lowers them afresh."""
    from keepaway_lite.lab.protocol import LearnParams
    from keepaway_lite.lab.training import make_keepers

    cfg = KeepawayConfig.for_task("3v2", 25)
    env = KeepawayEnv(cfg, seed=0)
    team = make_keepers(env, LearnParams(), [], [np.random.default_rng(i) for i in range(3)])
    env.run_episode(team)
    assert env.compiled_team(team) is not None
    env.begin_episode(team)
    while not env.step_cycle():
        pass
    env.run_episode(team)
    assert len(team[0].history) == 3


@pytest.mark.parametrize("task", ["3v2", "5v4"])
def test_whole_episodes_in_kernels_are_the_same_in_both_engines(task):
    """run_episode plays whole episodes in kernels.run.play_run (pymunk's C functions called from the
    kernel, the compiled team deciding): the python engine, which runs the same loop uncompiled,
    gives the same episodes and the same learned weights."""
    from keepaway_lite.lab.protocol import LearnParams
    from keepaway_lite.lab.training import make_keepers

    runs = []
    for engine in ("python", "numba"):
        cfg = KeepawayConfig.for_task(task, 25, engine=engine)
        env = KeepawayEnv(cfg, seed=4)
        team = make_keepers(env, LearnParams(), [], [np.random.default_rng(10 + i) for i in range(cfg.n_keepers)])
        logs = [env.run_episode(team) for _ in range(12)]
        assert env.compiled_team(team) is not None
        runs.append((logs, [a.learner.weights.copy() for a in team], env.world.pos.copy()))
    assert runs[0][0] == runs[1][0]
    for a, b in zip(runs[0][1], runs[1][1]):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(runs[0][2], runs[1][2], rtol=0, atol=1e-9)


@pytest.mark.parametrize("reading", ["gain_start=source", "prq_choice=team"])
def test_the_third_rounds_readings_learn_the_same_in_both_ways(reading, monkeypatch, tmp_path):
    """The study's third round (W started at the source gains; one choice for the team each
    episode) on Table 5's chain 3v2 -> 4v3 -> 5v4: the compiled team and the Python agents give
    the same 5v4 curve, weights, keepers' choices and team choices."""
    from keepaway_lite.lab import training
    from keepaway_lite.lab.protocol import LearnParams

    key, value = reading.split("=")
    params = LearnParams(**{key: value})
    runs = []
    for compiled in (True, False):
        if not compiled:
            monkeypatch.setattr(KeepawayEnv, "compiled_team", lambda self, agents: None)
        d = tmp_path / str(compiled)
        training.save_outcome(training.learn("3v2", 0.05, 0, LearnParams()), d / "3v2", "3v2", 0)
        r4 = training.learn("4v3", 0.05, 0, params, library_sources=[d / "3v2"], arm="reuse")
        training.save_outcome(r4, d / "4v3", "4v3", 0)
        runs.append((r4, training.learn("5v4", 0.05, 0, params, library_sources=[d / "3v2", d / "4v3"],
                                        arm="reuse")))
    for one, other in zip(*runs):
        np.testing.assert_array_equal(one.curve.duration_s, other.curve.duration_s)
        for a, b in zip(one.agents, other.agents):
            np.testing.assert_array_equal(a.learner.weights, b.learner.weights)
            if hasattr(a, "history_arrays"):
                np.testing.assert_array_equal(a.history_arrays()["chosen"], b.history_arrays()["chosen"])
                np.testing.assert_array_equal(a.w, b.w)
        if one.team is not None:
            np.testing.assert_array_equal(one.team.history_arrays()["chosen"], other.team.history_arrays()["chosen"])
            np.testing.assert_array_equal(one.team.w, other.team.w)
    assert (runs[0][1].team is not None) == (key == "prq_choice")
    assert all(getattr(a, "forced", None) is None for a in runs[0][1].agents)  # released after training
    assert (runs[0][1].source_gains is not None) == (key == "gain_start")
