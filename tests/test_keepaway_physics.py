"""The rcssserver motion model: limits, decay, kicks, kickable distance, collisions."""
from __future__ import annotations

import math

import numpy as np
import pytest

from keepaway_lite.keepaway.config import KeepawayConfig
from keepaway_lite.keepaway.physics import World, actual_turn, kick_power_rate

FAR = [(-10.0, -10.0), (10.0, -10.0), (10.0, 10.0), (-10.0, 10.0), (0.0, 10.0)]


def world(seed: int = 0, **kw: float) -> World:
    return World(KeepawayConfig(**kw), np.random.default_rng(seed))


def test_speeds_never_exceed_limits() -> None:
    """Random dashes and full kicks for 3000 cycles; noise is added after the clip.

    Tolerance: the move speed may exceed the limit by the noise, at most
    rand * sqrt(2) relative; without noise it never exceeds it (1e-12).
    """
    for rand in (0.0, None):
        kw = {} if rand is None else {"ball_rand": 0.0, "player_rand": 0.0}
        w = world(1, **kw)
        cfg = w.cfg
        rng = np.random.default_rng(2)
        w.place(FAR, (0.0, 0.0))
        slack_p = 1 + cfg.player_rand * math.sqrt(2) + 1e-12
        slack_b = 1 + cfg.ball_rand * math.sqrt(2) + 1e-12
        for _ in range(3000):
            for i in range(5):
                if rng.random() < 0.5:
                    w.dash(i, rng.uniform(-100, 100))
                else:
                    w.turn(i, rng.uniform(-180, 180))
            w.px[0], w.py[0] = w.bx - 0.5, w.by  # keep the ball kickable for player 0
            w.bodies[0].position = (w.px[0], w.py[0])
            w.kick(0, 100.0, rng.uniform(-180, 180))
            w.step()
            if abs(w.bx) > 40 or abs(w.by) > 40:
                w.place(FAR, (0.0, 0.0))
            assert max(w.last_speed) <= cfg.player_speed_max * slack_p
            assert w.last_ball_speed <= cfg.ball_speed_max * slack_b
            for i in range(5):
                assert math.hypot(w.vx[i], w.vy[i]) <= cfg.player_speed_max * slack_p * cfg.player_decay + 1e-12


def test_free_ball_decays_by_094() -> None:
    """Without noise the free ball's speed is exactly x0.94 per cycle (rel 1e-12);
    with noise the ratio stays within 0.94 * (1 +- 0.05 sqrt 2)."""
    w = world(0, ball_rand=0.0)
    w.place(FAR, (0.0, 0.0))
    w.bvx, w.bvy = 1.5, 0.5
    prev = math.hypot(w.bvx, w.bvy)
    for _ in range(30):
        w.step()
        s = math.hypot(w.bvx, w.bvy)
        assert s == pytest.approx(0.94 * prev, rel=1e-12)
        prev = s
    w = world(3)
    w.place(FAR, (0.0, 0.0))
    w.bvx, w.bvy = 2.0, 0.0
    prev = 2.0
    for _ in range(30):
        w.step()
        s = math.hypot(w.bvx, w.bvy)
        assert 0.94 * (1 - 0.05 * math.sqrt(2)) - 1e-12 <= s / prev <= 0.94 * (1 + 0.05 * math.sqrt(2)) + 1e-12
        prev = s


@pytest.mark.parametrize("dist,ang", [(0.4, 0.0), (0.7, 30.0), (1.0, 90.0), (1.08, 180.0), (0.385, -45.0)])
def test_kick_effective_power_formula(dist: float, ang: float) -> None:
    """Ball speed after a kick of power 60 on a still ball = 60 * 0.027 * (1 - 0.25|dir|/180
    - 0.25 (dist - 0.385)/0.7) (noise off; abs 1e-12)."""
    w = world(0, ball_rand=0.0, player_rand=0.0)
    players = list(FAR)
    players[0] = (0.0, 0.0)
    a = math.radians(ang)
    w.place(players, (dist * math.cos(a), dist * math.sin(a)))
    w.angle[0] = 0.0
    assert w.kick(0, 60.0, 0.0)
    w.step()
    expected = 60 * 0.027 * (1 - 0.25 * abs(ang) / 180 - 0.25 * (dist - 0.385) / 0.7)
    assert w.last_ball_speed == pytest.approx(expected, abs=1e-12)
    assert kick_power_rate(w.cfg, dist, ang) * 60 == pytest.approx(expected, abs=1e-12)


def test_kicks_add() -> None:
    """Two players kicking the same way add their accelerations (abs 1e-12)."""
    w = world(0, ball_rand=0.0)
    players = list(FAR)
    players[0] = (-0.5, 0.0)
    players[3] = (0.5, 0.0)
    w.place(players, (0.0, 0.0))
    w.angle[0] = 0.0
    w.angle[3] = 180.0
    r0, r3 = w.kick_rate(0), w.kick_rate(3)
    w.kick(0, 30.0, 0.0)
    w.kick(3, 20.0, 180.0)  # both push toward +x
    w.step()
    assert w.last_ball_speed == pytest.approx(30 * r0 + 20 * r3, abs=1e-12)


def test_kickable_distance_is_1085() -> None:
    cfg = KeepawayConfig()
    assert cfg.kickable_distance == pytest.approx(1.085, abs=1e-12)
    w = world(0)
    players = list(FAR)
    players[0] = (0.0, 0.0)
    w.place(players, (1.084, 0.0))
    assert w.kick(0, 10.0, 0.0)
    w.place(players, (1.086, 0.0))
    assert not w.kick(0, 10.0, 0.0)


def test_overlapping_bodies_are_separated() -> None:
    """Two players 0.2 m apart end at least 0.6 m apart (the sum of radii, abs 1e-9),
    and their velocities are multiplied by -0.1."""
    w = world(0, player_rand=0.0, ball_rand=0.0)
    players = list(FAR)
    players[0] = (0.0, 0.0)
    players[1] = (0.2, 0.0)
    w.place(players, (5.0, 5.0))
    w.vx[0] = 0.3
    w.step()
    d = math.hypot(w.px[1] - w.px[0], w.py[1] - w.py[0])
    assert d >= 0.6 - 1e-9
    assert w.vx[0] == pytest.approx(0.3 * 0.4 * -0.1, abs=1e-12)
    # a ball on a player is pushed out to the sum of the radii
    players[1] = FAR[1]
    w.place(players, (0.1, 0.0))
    w.step()
    assert math.hypot(w.bx - w.px[0], w.by - w.py[0]) >= 0.385 - 1e-9


def test_full_dash_settles_near_one_metre_per_cycle() -> None:
    w = world(0, player_rand=0.0)
    w.place(FAR, (0.0, 0.0))
    w.angle[0] = 0.0
    for _ in range(20):
        w.dash(0, 100.0)
        w.step()
    assert w.last_speed[0] == pytest.approx(1.0, abs=1e-6)


def test_turn_inertia_and_noise() -> None:
    """turn = moment / (1 + 5|v|) exactly without noise; within +-10% with it."""
    cfg = KeepawayConfig()
    assert actual_turn(cfg, 90.0, 0.5) == pytest.approx(90.0 / 3.5)
    assert actual_turn(cfg, 300.0, 0.0) == pytest.approx(180.0)
    w = world(4)
    w.place(FAR, (0.0, 0.0))
    for _ in range(200):
        before = w.angle[0]
        w.turn(0, 60.0)
        w.step()
        d = (w.angle[0] - before + 180) % 360 - 180
        assert 54.0 - 1e-9 <= d <= 66.0 + 1e-9


def test_the_two_engines_give_the_same_world() -> None:
    """The motion model's kernels compiled by Numba and run as Python agree bit for bit
    (300 cycles of random dashes, turns and kicks, collisions included)."""
    runs = []
    for engine in ("python", "numba"):
        cfg = KeepawayConfig(engine=engine)
        w = World(cfg, np.random.default_rng(5))
        w.place(FAR, (-9.5, -9.5))
        rng = np.random.default_rng(6)
        pairs = 0
        for _ in range(300):
            for i in range(5):
                if rng.random() < 0.7:
                    w.dash(i, rng.uniform(-100, 100))
                else:
                    w.turn(i, rng.uniform(-180, 180))
            w.kick(0, 50.0, rng.uniform(-180, 180))
            w.step()
            pairs += w.collisions
        runs.append((w.pos.copy(), w.vel.copy(), w.ang.copy(), pairs))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    np.testing.assert_array_equal(runs[0][2], runs[1][2])
    assert runs[0][3] == runs[1][3]


def test_pymunk_reports_the_overlaps_and_moves_no_position() -> None:
    """pymunk finds the overlapping pairs (its contacts); its solver moves no position, so an
    overlap is resolved by the kernels' push-apart alone: the two bodies end just apart (the
    sum of their radii x 1.0001, 1e-8 m) about their midpoint, their velocities x -0.1; a pair
    that no longer touches is not counted."""
    cfg = KeepawayConfig(player_rand=0.0, ball_rand=0.0)
    w = World(cfg, np.random.default_rng(0))
    far = [(-10.0, -10.0), (10.0, -10.0), (10.0, 10.0), (-10.0, 10.0), (0.0, 10.0)]
    far[0], far[1] = (0.0, 0.0), (0.5, 0.0)  # 0.1 m of overlap
    w.place(far, (5.0, 5.0))
    w.vx[0], w.vx[1] = 0.05, -0.05
    w.step()
    assert w.collisions == 1
    assert math.hypot(w.px[1] - w.px[0], w.py[1] - w.py[0]) == pytest.approx(2 * cfg.player_size * 1.0001, abs=1e-8)
    assert (w.px[0] + w.px[1]) / 2 == pytest.approx(0.25, abs=1e-12)
    assert w.vx[0] == pytest.approx(0.05 * cfg.player_decay * -0.1, abs=1e-12)
    w.vx[0], w.vx[1] = -0.3, 0.3
    w.step()
    assert w.collisions == 0


def test_pymunk_moves_the_bodies_by_their_velocity() -> None:
    """Step 4 is pymunk's: after a step the positions pymunk reports are p + v of the velocities
    handed to it (1e-12 m), and a World pickled mid-run continues identically."""
    import pickle

    w = world(3, ball_rand=0.0, player_rand=0.0)
    w.place(FAR, (0.0, 0.0))
    w.bvx, w.bvy = 1.0, -0.5
    for i in range(5):
        w.dash(i, 100.0)
    w.before_step()
    expected = w.xv[:, :2] + w.xv[:, 2:]
    moved, contacts = w.pymunk_step()
    np.testing.assert_allclose(moved, expected, atol=1e-12)
    w.after_step(moved.copy(), contacts)
    twin = pickle.loads(pickle.dumps(w))
    for _ in range(20):
        for x in (w, twin):
            x.dash(1, 80.0)
            x.step()
    np.testing.assert_array_equal(w.pos, twin.pos)
    np.testing.assert_array_equal(w.vel, twin.vel)


@pytest.mark.parametrize("engine", ["python", "numba"])
def test_stable_order_is_numpys_stable_argsort(engine):
    """kernels.physics.stable_order (the players by distance, ties to the lower number) gives
    numpy's stable argsort of the slice, offset by its start, on draws with many ties."""
    from keepaway_lite._jit import kernels

    k = kernels("keepaway_lite.keepaway.kernels.physics", engine)
    rng = np.random.default_rng(5)
    for _ in range(200):
        values = rng.integers(0, 4, size=12).astype(float) * 0.5
        first = int(rng.integers(0, 6))
        n = int(rng.integers(0, 12 - first + 1))
        out = np.full(12, -1, dtype=np.int64)
        k.stable_order(values, first, n, out)
        np.testing.assert_array_equal(out[:n], first + np.argsort(values[first:first + n], kind="stable"))
        assert (out[n:] == -1).all()


@pytest.mark.parametrize("engine", ["python", "numba"])
def test_mod_two_pi_is_pythons_modulo_bit_for_bit(engine):
    """kernels.physics.mod_two_pi (the pass-cone tests' angle differences) is Python's
    ``x % (2 pi)`` to the last bit: on a million draws over its fast range [-2 pi, 4 pi), on the
    neighbours of every boundary of that range, and outside it (zeros, nan, inf, far values)."""
    from keepaway_lite._jit import kernels

    k = kernels("keepaway_lite.keepaway.kernels.physics", engine)
    two_pi = 2.0 * math.pi
    rng = np.random.default_rng(11)
    draws = rng.uniform(-two_pi, 2.0 * two_pi, 1_000_000 if engine == "numba" else 20_000)
    edges = []
    for b in (-2.0 * two_pi, -two_pi, -math.pi, 0.0, math.pi, two_pi, 1.5 * two_pi, 2.0 * two_pi, 3.0 * two_pi):
        x = b
        for _ in range(4):
            x = np.nextafter(x, -math.inf)
        for _ in range(9):
            edges.append(float(x))
            x = np.nextafter(x, math.inf)
    others = [-0.0, 0.0, 5e-324, -5e-324, math.inf, -math.inf, 1e300, -1e300, -40.0, 40.0, 1e-17, -1e-17]
    for x in [*map(float, draws), *edges, *others]:
        want = x % two_pi
        got = k.mod_two_pi(x)
        assert (math.isnan(got) and math.isnan(want)) or (got == want and math.copysign(1.0, got) == math.copysign(1.0, want)), x


def test_pymunks_spatial_index_does_not_change_an_episode(monkeypatch):
    """The space uses pymunk's spatial hash (faster for bodies that move a metre a cycle); its
    default tree gives the same world and episodes, bit for bit: the index only finds the
    overlapping pairs, which the kernels sort. Five players running at the centre for 400 cycles
    (hundreds of collisions), and 300 episodes of 5v4 learning keepers, each index."""
    import pymunk

    from keepaway_lite.keepaway.env import KeepawayEnv
    from keepaway_lite.lab.protocol import LearnParams
    from keepaway_lite.lab.training import RUN_EPISODES, episode_seeds, make_keepers

    def crowd():
        w = World(KeepawayConfig(), np.random.default_rng(5))
        w.place([(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0), (0.0, 1.5)], (0.0, 0.0))
        rng = np.random.default_rng(6)
        pairs = 0
        for _ in range(400):
            for i in range(5):  # each turns to the centre (give or take) and dashes at it
                to_centre = math.degrees(math.atan2(-w.pos[i, 1], -w.pos[i, 0])) - w.ang[i]
                off = (to_centre + 180.0) % 360.0 - 180.0 + rng.uniform(-20, 20)
                if abs(off) > 25.0:
                    w.turn(i, off)
                else:
                    w.dash(i, rng.uniform(30, 100))
            w.step()
            pairs += w.collisions
        return w.pos.copy(), w.vel.copy(), pairs

    def play():
        cfg = KeepawayConfig.for_task("5v4", 25.0)
        env = KeepawayEnv(cfg, seed=0)
        rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(1).spawn(cfg.n_keepers)]
        team = make_keepers(env, LearnParams(field_size=cfg.field_length), [], rngs)
        logs = []
        while len(logs) < 300:
            logs += env.run_episodes(team, episode_seeds(cfg.task, 0, len(logs), RUN_EPISODES))
        return logs, env.world.pos.copy(), env.world.vel.copy()

    hashed = crowd(), play()
    monkeypatch.setattr(pymunk.Space, "use_spatial_hash", lambda self, dim, count: None)  # the tree
    tree = crowd(), play()
    assert hashed[0][2] == tree[0][2] > 200
    for a, b in ((hashed[0][0], tree[0][0]), (hashed[0][1], tree[0][1]), (hashed[1][1], tree[1][1]),
                 (hashed[1][2], tree[1][2])):
        np.testing.assert_array_equal(a, b)
    assert hashed[1][0] == tree[1][0]
