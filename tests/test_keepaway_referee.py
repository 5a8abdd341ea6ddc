"""The referee: turnover counter, ball out of the region, reset slots and rotation."""
from __future__ import annotations

import pytest

from keepaway_lite.keepaway.config import KeepawayConfig
from keepaway_lite.keepaway.env import KeepawayEnv, ball_in_region, update_take_time
from keepaway_lite.keepaway.policies import make_team


def test_take_time_three_cases() -> None:
    assert update_take_time(2, keeper_in_range=False, taker_in_range=True) == 3
    assert update_take_time(2, keeper_in_range=True, taker_in_range=True) == 3  # even with a keeper
    assert update_take_time(3, keeper_in_range=True, taker_in_range=False) == 0
    assert update_take_time(3, keeper_in_range=False, taker_in_range=False) == 3


def test_ball_in_region_is_strict() -> None:
    assert ball_in_region(12.4, 0.0, 25, 25)
    assert not ball_in_region(12.5, 0.0, 25, 25)
    assert not ball_in_region(0.0, -12.6, 25, 25)


def _env() -> tuple[KeepawayEnv, list]:
    cfg = KeepawayConfig()
    env = KeepawayEnv(cfg, seed=0)
    return env, make_team("hold", cfg)


def test_turnover_after_four_cycles_of_taker_possession() -> None:
    """A taker on the ball, keepers 10+ m away: take_time 1, 2, 3, 4, then 'turnover' declared
    in the next cycle (rcssserver checks the counter before updating it)."""
    env, team = _env()
    env.begin_episode(team)
    env.place([(-10, -10), (10, -10), (10, 10), (0.0, 0.0), (8, 8)], (0.5, 0.0))
    counts = []
    done = False
    while not done:
        done = env.step_cycle()
        counts.append(env.take_time)
    assert counts == [1, 2, 3, 4, 4]
    assert env.last_log.ended_by == "turnover" and env.last_log.cycles == 5


def test_keeper_possession_resets_and_nobody_keeps_the_counter() -> None:
    env, team = _env()
    env.begin_episode(team)
    env.place([(-10, -10), (10, -10), (10, 10), (0.0, 0.0), (8, 8)], (0.5, 0.0))
    env.step_cycle()
    env.step_cycle()
    assert env.take_time == 2
    # nobody near a ball standing still far from everyone: unchanged
    env.place([(-10, -10), (10, -10), (10, 10), (-10, 10), (8, 8)], (0.0, 0.0))
    env.step_cycle()
    assert env.take_time == 2
    # only a keeper: back to 0
    env.place([(0.0, 0.0), (10, -10), (10, 10), (-10, 10), (8, 8)], (0.5, 0.0))
    env.step_cycle()
    assert env.take_time == 0


def test_ball_out_of_region_ends_the_episode() -> None:
    env, team = _env()
    env.begin_episode(team)
    env.place([(-10, -10), (10, -10), (10, 10), (-10, 10), (-8, 8)], (12.0, 0.0), ball_velocity=(1.0, 0.0))
    assert env.step_cycle()
    assert env.last_log.ended_by == "out" and env.last_log.cycles == 1


def _slot_of(x: float, y: float, hl: float, hw: float) -> int:
    if -hl <= x <= -hl + 3 and -hw <= y <= -hw + 3:
        return 0
    if hl - 3 <= x <= hl and -hw <= y <= -hw + 3:
        return 1
    if hl - 3 <= x <= hl and hw - 3 <= y <= hw:
        return 2
    if -1 <= x <= 1 and -1 <= y <= 1:
        return 3
    raise AssertionError(f"({x}, {y}) is in no slot")


@pytest.mark.parametrize("task,field", [("3v2", 25.0), ("4v3", 20.0), ("5v4", 25.0)])
def test_reset_positions_slots_and_rotation(task: str, field: float) -> None:
    """Every reset: keeper i on slot (r + i) mod N for one r (slots 3+ share the centre box),
    all r seen; takers in the fourth corner's 3 m box; the ball 4 m in from slot 0's corner."""
    cfg = KeepawayConfig.for_task(task, field)
    env = KeepawayEnv(cfg, seed=11)
    hl, hw = field / 2, field / 2
    n = cfg.n_keepers
    starts = set()
    for _ in range(200):
        players, ball = env.reset_positions()
        slots = [_slot_of(x, y, hl, hw) for x, y in players[:n]]
        r = [r for r in range(n) if all(min((r + i) % n, 3) == slots[i] for i in range(n))]
        assert r, slots
        starts.add(r[0])
        for x, y in players[n:]:
            assert -hl <= x <= -hl + 3 and hw - 3 <= y <= hw
        assert ball == (-hl + 4, -hw + 4)
    assert starts == set(range(n))
