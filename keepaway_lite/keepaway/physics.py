"""The rcssserver 9.x motion model on pymunk: one ``World`` of players and a ball.

One call of :meth:`World.step` is one 100 ms cycle. Commands given during a
cycle (:meth:`World.dash`, :meth:`World.turn`, :meth:`World.kick`) take effect
in that step, in the server's order, for every movable object:

1. ``v += a`` with ``|a|`` clipped to the accel limit (dash: ``power *
   dash_power_rate`` along the body; kicks of several players add up);
2. ``|v|`` clipped to the speed limit;
3. noise added on each axis, uniform in ``[-rand |v|, +rand |v|]``;
4. ``p += v`` (pymunk's position integration, fixed step of one cycle);
5. ``v *= decay`` (per body: ball_decay or player_decay);
6. objects that overlap are pushed apart symmetrically about their midpoint
   until they touch, and their velocities multiplied by -0.1
   (``collision_velocity_factor``).

Turns change the body direction at once: ``moment * (1 + U[-rand, rand]) /
(1 + inertia_moment |v|)``. A player turns or dashes in a cycle, not both (the
last command given wins; kicks are separate). A kick is accepted only when the
ball's centre is within ``kickable_distance`` (1.085 m) of the player's centre;
its effective power rate is ``kick_power_rate * (1 - 0.25 dir_diff / 180 -
0.25 (dist - player_size - ball_size) / kickable_margin)``.

Where pymunk does not give rcssserver's semantics we do it ourselves: steps 1-3
are applied to the bodies' velocities before ``Space.step`` (pymunk integrates
velocity after position within a step, the server before), and the collision
response of step 6 replaces pymunk's impulse solver (the pre-solve callback
records overlapping pairs and disables pymunk's impulse; the push-apart is one
pass over the pairs, where the server repeats up to 10 times). pymunk moves the
bodies (step 4, fixed step of one cycle) and finds the overlaps.

Step 5 can run in each body's own pymunk ``velocity_func``
(``World(..., velocity_funcs=True)``, the textbook pymunk way) or, by default,
on the Python mirror of the velocities: the same multiplication, bit for bit,
without a Python callback per body per cycle (a test checks both agree).
Positions and velocities are mirrored in plain Python floats (``px, py, vx,
vy, angle``; ``bx, by, bvx, bvy``) that the skills read: no pymunk call in the
skills; the hot loop talks to pymunk through the cffi functions its properties
wrap (``pymunk._chipmunk.lib``), falling back to the properties.
Units: metres, m/cycle, degrees; +x right, +y up, angles counter-clockwise
from +x in (-180, 180].
"""
from __future__ import annotations

import math

import numpy as np
import pymunk

try:  # the cffi functions pymunk's properties wrap: ~10x cheaper per call in the hot loop
    from pymunk._chipmunk import lib as _cp
except ImportError:  # pragma: no cover - another pymunk layout
    _cp = None

from keepaway_lite.keepaway.config import KeepawayConfig

_DEG = math.pi / 180.0
_NOISE_BLOCK = 8192


def make_velocity_func(decay: float):  # type: ignore[no-untyped-def]
    """A pymunk ``velocity_func`` that multiplies the body's velocity by ``decay`` each step."""
    def velocity_func(body: pymunk.Body, gravity: tuple[float, float], damping: float, dt: float) -> None:
        vx, vy = body.velocity
        body.velocity = (vx * decay, vy * decay)
    return velocity_func


def normalize_angle(a: float) -> float:
    """An angle in degrees mapped to (-180, 180]."""
    while a > 180.0:
        a -= 360.0
    while a <= -180.0:
        a += 360.0
    return a


def kick_power_rate(cfg: KeepawayConfig, dist: float, dir_diff: float) -> float:
    """Effective kick power rate for a ball at centre distance ``dist`` (m) and
    absolute angle ``dir_diff`` (degrees, 0..180) from the body direction.

    ``kick_power_rate * (1 - 0.25 dir_diff/180 - 0.25 (dist - 0.385)/0.7)`` with
    the default sizes; 0 when the ball is not kickable.
    """
    if dist > cfg.kickable_distance:
        return 0.0
    gap = max(0.0, dist - cfg.player_size - cfg.ball_size)
    return cfg.kick_power_rate * (1.0 - 0.25 * abs(dir_diff) / 180.0
                                  - 0.25 * gap / cfg.kickable_margin)


def actual_turn(cfg: KeepawayConfig, moment: float, speed: float, noise: float = 0.0) -> float:
    """Body turn in degrees for a turn ``moment`` at ``speed`` m/cycle; ``noise`` in [-1, 1]."""
    m = max(-cfg.max_moment, min(cfg.max_moment, moment))
    return m * (1.0 + cfg.player_rand * noise) / (1.0 + cfg.inertia_moment * speed)


class World:
    """Players (keepers ``0..N-1``, takers ``N..N+M-1``) and the ball on a pymunk Space.

    Attributes (plain Python floats / lists, read by the skills):
    ``px, py`` positions (m), ``vx, vy`` velocities after decay (m/cycle),
    ``angle`` body directions (degrees), ``bx, by, bvx, bvy`` for the ball;
    ``last_speed`` the speed of each player used for the last move and
    ``last_ball_speed`` the ball's (m/cycle, after the limit and noise);
    ``collisions`` the number of overlapping pairs resolved in the last step.
    """

    def __init__(self, cfg: KeepawayConfig, rng: np.random.Generator,
                 velocity_funcs: bool = False) -> None:
        self.cfg = cfg
        self.rng = rng
        n = cfg.n_keepers + cfg.n_takers
        self.n_players = n
        self.velocity_funcs = velocity_funcs
        self.space = pymunk.Space()
        self.space.iterations = 1
        self._pairs: list[tuple[int, int]] = []
        self.bodies: list[pymunk.Body] = []
        self._decay = [cfg.player_decay] * n + [cfg.ball_decay]
        for i in range(n + 1):  # the ball is the last body
            is_ball = i == n
            body = pymunk.Body(1.0, float("inf"))
            if velocity_funcs:
                body.velocity_func = make_velocity_func(self._decay[i])
            shape = pymunk.Circle(body, cfg.ball_size if is_ball else cfg.player_size)
            shape.collision_type = 1
            shape.friction = 0.0
            shape.elasticity = 0.0
            shape.kw_index = i  # type: ignore[attr-defined]
            self.space.add(body, shape)
            self.bodies.append(body)
        self._cbodies = [b._body for b in self.bodies] if _cp is not None else None
        if hasattr(self.space, "on_collision"):  # pymunk 7
            self.space.on_collision(1, 1, pre_solve=self._on_overlap)
        else:  # pragma: no cover - pymunk 6: the handler's return value skips the impulse
            handler = self.space.add_collision_handler(1, 1)
            handler.pre_solve = lambda arb, space, data: self._on_overlap(arb, space, data) or False
        self.px = [0.0] * n
        self.py = [0.0] * n
        self.vx = [0.0] * n
        self.vy = [0.0] * n
        self.angle = [0.0] * n
        self.bx = self.by = self.bvx = self.bvy = 0.0
        self.last_speed = [0.0] * n
        self.last_ball_speed = 0.0
        self.collisions = 0
        self._noise: list[float] = []
        self._noise_i = 0
        self.clear_commands()

    # -- pymunk callbacks -------------------------------------------------------
    def _on_overlap(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        a, b = arbiter.shapes
        i, j = a.kw_index, b.kw_index  # type: ignore[attr-defined]
        self._pairs.append((i, j) if i < j else (j, i))
        if hasattr(arbiter, "process_collision"):
            arbiter.process_collision = False

    # -- randomness -------------------------------------------------------------
    def noise(self) -> float:
        """One draw of U[-1, 1) from the world's generator (drawn in blocks for speed)."""
        i = self._noise_i
        if i >= len(self._noise):
            self._noise = self.rng.uniform(-1.0, 1.0, _NOISE_BLOCK).tolist()
            i = 0
        self._noise_i = i + 1
        return self._noise[i]

    def _noise_block(self, need: int) -> tuple[list[float], int]:
        """The noise buffer and a start index with at least ``need`` draws available."""
        i = self._noise_i
        if i + need > len(self._noise):
            self._noise = self.rng.uniform(-1.0, 1.0, max(_NOISE_BLOCK, need)).tolist()
            i = 0
        return self._noise, i

    def reset_noise(self) -> None:
        """Drop buffered noise (after the generator is reseeded)."""
        self._noise = []
        self._noise_i = 0

    # -- placing ----------------------------------------------------------------
    def place(self, players: list[tuple[float, float]], ball: tuple[float, float]) -> None:
        """Move the players and the ball there with zero velocity (angles kept)."""
        for i, (x, y) in enumerate(players):
            self.px[i], self.py[i] = float(x), float(y)
            self.vx[i] = self.vy[i] = 0.0
            body = self.bodies[i]
            body.position = (self.px[i], self.py[i])
            body.velocity = (0.0, 0.0)
        self.bx, self.by = float(ball[0]), float(ball[1])
        self.bvx = self.bvy = 0.0
        self.bodies[-1].position = (self.bx, self.by)
        self.bodies[-1].velocity = (0.0, 0.0)
        self.space.reindex_shapes_for_body(self.bodies[-1])
        for body in self.bodies[:-1]:
            self.space.reindex_shapes_for_body(body)
        self.clear_commands()

    # -- commands ---------------------------------------------------------------
    def clear_commands(self) -> None:
        """Forget the commands of the cycle."""
        n = self.n_players
        self._dash = [0.0] * n
        self._turn: list[float | None] = [None] * n
        self._kax = 0.0
        self._kay = 0.0

    def dash(self, i: int, power: float) -> None:
        """Player ``i`` dashes with ``power`` in [-max_power, max_power] along its body."""
        p = self.cfg.max_power
        self._dash[i] = p if power > p else (-p if power < -p else power)
        self._turn[i] = None

    def turn(self, i: int, moment: float) -> None:
        """Player ``i`` turns by ``moment`` degrees (before inertia and noise)."""
        self._turn[i] = moment
        self._dash[i] = 0.0

    def ball_distance(self, i: int) -> float:
        """Centre distance from player ``i`` to the ball, m."""
        return math.hypot(self.bx - self.px[i], self.by - self.py[i])

    def kick_rate(self, i: int) -> float:
        """Effective kick power rate of player ``i`` now (0 when not kickable)."""
        dx, dy = self.bx - self.px[i], self.by - self.py[i]
        d = math.hypot(dx, dy)
        if d > self.cfg.kickable_distance:
            return 0.0
        diff = normalize_angle(math.atan2(dy, dx) / _DEG - self.angle[i]) if d > 0 else 0.0
        return kick_power_rate(self.cfg, d, diff)

    def kick(self, i: int, power: float, direction: float) -> bool:
        """Player ``i`` kicks with ``power`` toward ``direction`` degrees relative to its body.

        Returns False (and does nothing) when the ball is not kickable.
        """
        rate = self.kick_rate(i)
        if rate <= 0.0:
            return False
        p = self.cfg.max_power
        power = p if power > p else (-p if power < -p else power)
        a = (self.angle[i] + direction) * _DEG
        acc = power * rate
        self._kax += acc * math.cos(a)
        self._kay += acc * math.sin(a)
        return True

    # -- the cycle --------------------------------------------------------------
    def step(self) -> None:
        """Advance one cycle (see the module docstring for the order)."""
        cfg = self.cfg
        n = self.n_players
        buf, j = self._noise_block(3 * n + 2)
        px, py, vx, vy, ang = self.px, self.py, self.vx, self.vy, self.angle
        rate = cfg.dash_power_rate
        amax = cfg.player_accel_max
        smax = cfg.player_speed_max
        prand = cfg.player_rand
        inertia = cfg.inertia_moment
        mmax = cfg.max_moment
        last = self.last_speed
        turns = self._turn
        dashes = self._dash
        hyp = math.hypot
        vnew: list[tuple[float, float]] = [(0.0, 0.0)] * (n + 1)
        for i in range(n):
            x = vx[i]
            y = vy[i]
            t = turns[i]
            if t is not None:
                m = mmax if t > mmax else (-mmax if t < -mmax else t)
                a = ang[i] + m * (1.0 + prand * buf[j]) / (1.0 + inertia * hyp(x, y))
                j += 1
                while a > 180.0:
                    a -= 360.0
                while a <= -180.0:
                    a += 360.0
                ang[i] = a
            else:
                d = dashes[i]
                if d != 0.0:
                    acc = d * rate
                    if acc > amax:
                        acc = amax
                    elif acc < -amax:
                        acc = -amax
                    a = ang[i] * _DEG
                    x += acc * math.cos(a)
                    y += acc * math.sin(a)
            s = hyp(x, y)
            if s > smax:
                x *= smax / s
                y *= smax / s
                s = smax
            if s > 0.0:
                r = prand * s
                x += r * buf[j]
                y += r * buf[j + 1]
                j += 2
                s = hyp(x, y)
            last[i] = s
            vnew[i] = (x, y)
        # the ball
        x, y = self.bvx, self.bvy
        kx, ky = self._kax, self._kay
        if kx != 0.0 or ky != 0.0:
            k = hyp(kx, ky)
            if k > cfg.ball_accel_max:
                kx *= cfg.ball_accel_max / k
                ky *= cfg.ball_accel_max / k
            x += kx
            y += ky
        s = hyp(x, y)
        if s > cfg.ball_speed_max:
            x *= cfg.ball_speed_max / s
            y *= cfg.ball_speed_max / s
            s = cfg.ball_speed_max
        if s > 0.0:
            r = cfg.ball_rand * s
            x += r * buf[j]
            y += r * buf[j + 1]
            j += 2
        self._noise_i = j
        self.last_ball_speed = math.hypot(x, y)
        vnew[n] = (x, y)

        self._pairs.clear()
        bodies = self.bodies
        cb = self._cbodies
        if cb is not None:
            setv = _cp.cpBodySetVelocity
            for i in range(n + 1):
                setv(cb[i], vnew[i])
        else:
            for i in range(n + 1):
                bodies[i].velocity = vnew[i]
        self.space.step(1.0)  # p += v; overlaps recorded (and v *= decay with velocity_funcs)
        if cb is not None:
            getp = _cp.cpBodyGetPosition
            pos = [getp(c) for c in cb]
            for i in range(n):
                p = pos[i]
                px[i] = p.x
                py[i] = p.y
            self.bx = pos[n].x
            self.by = pos[n].y
        else:
            for i in range(n):
                px[i], py[i] = bodies[i].position
            self.bx, self.by = bodies[n].position
        if self.velocity_funcs:
            for i in range(n):
                vx[i], vy[i] = bodies[i].velocity
            self.bvx, self.bvy = bodies[n].velocity
        else:  # step 5 on the mirror: the same product as the velocity_func's
            pd = cfg.player_decay
            for i in range(n):
                x, y = vnew[i]
                vx[i] = x * pd
                vy[i] = y * pd
            x, y = vnew[n]
            self.bvx = x * cfg.ball_decay
            self.bvy = y * cfg.ball_decay
        self.collisions = len(self._pairs)
        if self._pairs:
            self._resolve_collisions()
        self.clear_commands()

    def _get(self, i: int) -> tuple[float, float]:
        if i == self.n_players:
            return self.bx, self.by
        return self.px[i], self.py[i]

    def _set(self, i: int, x: float, y: float) -> None:
        if i == self.n_players:
            self.bx, self.by = x, y
        else:
            self.px[i], self.py[i] = x, y
        self.bodies[i].position = (x, y)

    def _radius(self, i: int) -> float:
        return self.cfg.ball_size if i == self.n_players else self.cfg.player_size

    def _resolve_collisions(self) -> None:
        f = self.cfg.collision_velocity_factor
        hit: set[int] = set()
        for i, j in sorted(set(self._pairs)):
            ax, ay = self._get(i)
            bx, by = self._get(j)
            r = self._radius(i) + self._radius(j)
            dx, dy = ax - bx, ay - by
            d = math.hypot(dx, dy)
            if d >= r:
                continue  # separated by an earlier push
            mx, my = (ax + bx) / 2.0, (ay + by) / 2.0
            if d < 1e-9:
                a = math.pi * self.noise()
                ux, uy = math.cos(a), math.sin(a)
            else:
                ux, uy = dx / d, dy / d
            h = r / 2.0 * 1.0001 + 1e-9
            self._set(i, mx + ux * h, my + uy * h)
            self._set(j, mx - ux * h, my - uy * h)
            hit.add(i)
            hit.add(j)
        n = self.n_players
        for i in hit:
            if i == n:
                self.bvx *= f
                self.bvy *= f
                self.bodies[i].velocity = (self.bvx, self.bvy)
            else:
                self.vx[i] *= f
                self.vy[i] *= f
                self.bodies[i].velocity = (self.vx[i], self.vy[i])
