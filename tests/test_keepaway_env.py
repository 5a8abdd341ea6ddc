"""The environment: determinism, the agent protocol, the domain, frames, logs, config."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from keepaway_lite.keepaway.config import KeepawayConfig, parse_task
from keepaway_lite.keepaway.env import EpisodeLog, Frame, KeepawayEnv, check_env
from keepaway_lite.keepaway.policies import make_team


def _durations(seed: int, n: int = 6, task: str = "3v2") -> list[int]:
    cfg = KeepawayConfig.for_task(task)
    env = KeepawayEnv(cfg, seed=seed)
    team = make_team("random", cfg, np.random.default_rng(seed))
    return [env.run_episode(team).cycles for _ in range(n)]


@pytest.mark.parametrize("task", ["3v2", "5v4"])
def test_same_seed_same_durations_bit_for_bit(task: str) -> None:
    assert _durations(3, task=task) == _durations(3, task=task)
    assert _durations(3, task=task) != _durations(4, task=task)


def test_reset_with_seed_restarts_the_sequence() -> None:
    cfg = KeepawayConfig()
    env = KeepawayEnv(cfg, seed=5)
    team = make_team("hand-coded", cfg)
    a = [env.run_episode(team) for _ in range(3)]
    env.reset(5)
    b = [env.run_episode(team) for _ in range(3)]
    assert a == b


def test_env_checker() -> None:
    cfg = KeepawayConfig.for_task("4v3", 20)
    check_env(KeepawayEnv(cfg), lambda: make_team("random", cfg, np.random.default_rng(0)))


def test_domain() -> None:
    env = KeepawayEnv(KeepawayConfig.for_task("4v3", 25))
    d = env.domain
    assert d.name == "keepaway 4v3 25x25"
    assert d.n_actions == 4
    assert d.action_names == ("hold", "pass K2", "pass K3", "pass K4")
    assert len(d.state_names) == 19


class Recorder:
    """An agent that passes to K2 and records the protocol calls (and the start cycle)."""

    def __init__(self, env: KeepawayEnv | None = None) -> None:
        self.calls: list[tuple[str, float]] = []
        self.env = env
        self.start_cycle = -1

    def start(self, state: np.ndarray) -> int:
        assert state.shape == (13,) and np.all(np.isfinite(state))
        self.calls.append(("start", 0.0))
        if self.env is not None:
            self.start_cycle = self.env.frame().cycle
        return 1

    def step(self, reward: float, state: np.ndarray) -> int:
        self.calls.append(("step", reward))
        return 1

    def end(self, reward: float, state: np.ndarray | None = None) -> None:
        self.calls.append(("end", reward))


def test_agent_protocol_rewards_and_multi_kick_passes() -> None:
    """start first, then steps, one end per episode for each keeper that decided;
    rewards are positive multiples of 0.1 s and add up to the time from the keeper's
    first decision to the end (1e-9). Passes take several kicks without a decision:
    decisions < cycles with a holder."""
    cfg = KeepawayConfig()
    env = KeepawayEnv(cfg, seed=2)
    agents = [Recorder(env) for _ in range(3)]
    held = 0
    decisions = 0
    for _ in range(10):
        for a in agents:
            a.calls.clear()
        env.begin_episode(agents)
        done = False
        while not done:
            done = env.step_cycle()
            if not done and env.frame().holder is not None:
                held += 1
        log = env.last_log
        for i, a in enumerate(agents):
            if log.decisions[i] == 0:
                assert a.calls == []
                continue
            kinds = [c[0] for c in a.calls]
            assert kinds[0] == "start" and kinds[-1] == "end" and kinds.count("end") == 1
            assert kinds.count("start") + kinds.count("step") == log.decisions[i]
            rewards = [r for k, r in a.calls if k != "start"]
            assert all(r > 0 for r in rewards)
            assert all(abs(r * 10 - round(r * 10)) < 1e-9 for r in rewards)
            assert sum(rewards) == pytest.approx(log.seconds - a.start_cycle / 10, abs=1e-9)
        decisions += sum(log.decisions)
    assert 0 < decisions < held


def test_bad_actions_and_agents() -> None:
    cfg = KeepawayConfig()
    env = KeepawayEnv(cfg, seed=0)

    class Bad(Recorder):
        def start(self, state: np.ndarray) -> int:
            return 7

    with pytest.raises(ValueError, match="action"):
        env.run_episode([Bad(), Bad(), Bad()])
    with pytest.raises(ValueError, match="agents"):
        env.run_episode([Recorder()])


def test_frame_and_log() -> None:
    cfg = KeepawayConfig.for_task("4v3", 20)
    env = KeepawayEnv(cfg, seed=1, )
    env.reset(1, record_kwy=True)
    team = make_team("hand-coded", cfg)
    f = env.begin_episode(team)
    assert isinstance(f, Frame)
    assert f.keepers.shape == (4, 2) and f.takers.shape == (3, 2) and f.ball.shape == (2,)
    assert f.keeper_angles.shape == (4,) and f.taker_angles.shape == (3,)
    assert f.field_length == 20 and f.cycle == 0 and f.episode == 0
    with pytest.raises(dataclasses.FrozenInstanceError):
        f.cycle = 3  # type: ignore[misc]
    while not env.step_cycle():
        pass
    log = env.last_log
    assert isinstance(log, EpisodeLog)
    assert log.seconds == pytest.approx(log.cycles / 10)
    assert log.ended_by in ("turnover", "out")
    log2 = env.run_episode(team)
    assert log2.episode == 1 and log2.start_cycle == log.cycles
    lines = env.kwy_lines
    assert lines is not None and lines[0].startswith("# Keepers: 4")
    fields = lines[2].split("\t")
    assert fields[0] == "2" and int(fields[3]) == log2.cycles and fields[4] in ("t", "o")


@pytest.mark.parametrize("kw,name", [
    ({"field_length": 4.0}, "field_length"),
    ({"field_width": 3.0}, "field_width"),
    ({"n_keepers": 1}, "n_keepers"),
    ({"n_takers": 0}, "n_takers"),
    ({"ball_decay": -0.1}, "ball_decay"),
    ({"player_decay": 1.5}, "player_decay"),
    ({"kickable_margin": 0.0}, "kickable_margin"),
    ({"turnover_cycles": 0}, "turnover_cycles"),
    ({"ball_rand": -1.0}, "ball_rand"),
])
def test_bad_configuration_names_the_parameter(kw: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        KeepawayConfig(**kw)


def test_for_task_and_parse() -> None:
    assert parse_task("5v4") == (5, 4) and parse_task("3vs2") == (3, 2)
    c = KeepawayConfig.for_task("4v3", field=20)
    assert (c.n_keepers, c.n_takers, c.field_length, c.field_width) == (4, 3, 20.0, 20.0)
    assert c.task == "4v3" and c.field_name == "20x20"
    with pytest.raises(ValueError, match="task"):
        parse_task("three v two")


def test_cli_baselines_and_bench_json(capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from keepaway_lite.cli import main

    assert main(["baselines", "--task", "3v2", "--policy", "hold", "--episodes", "5", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["episodes"] == 5 and r["policy"] == "hold" and r["mean_s"] > 0 and 0 <= r["turnover_fraction"] <= 1
    assert main(["bench", "--task", "3v2", "--cycles", "300", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["cycles"] >= 300 and r["cycles_per_second"] > 0
    assert main(["baselines", "--policy", "nope", "--episodes", "1"]) == 2
    assert "policy must be one of" in capsys.readouterr().err


def test_bench_with_learning_keepers_reports_speed_and_memory():
    from keepaway_lite.course.commands import bench

    r = bench("3v2", cycles=500, seed=1, learning=True)
    assert r["policy"] == "sarsa-learning" and r["cycles"] >= 500 and r["episodes"] >= 1
    assert r["cycles_per_second"] > 0 and (r["peak_rss_mb"] is None or r["peak_rss_mb"] > 1)


def test_bench_suite_takes_its_ratios_over_the_median_yardstick():
    from keepaway_lite.lab.bench import suite, suite_table

    r = suite(cycles=300, python_cycles=50, tasks=("3v2", "4v3"))
    assert len(r["plain_runs"]) == 3 and r["plain_pymunk_steps_per_second"] == sorted(r["plain_runs"])[1]
    for row in r["rows"]:
        assert row["ratio_numba_to_plain"] == row["numba"]["cycles_per_second"] / r["plain_pymunk_steps_per_second"]
    assert "the median of 3 runs in this one" in suite_table(r)
