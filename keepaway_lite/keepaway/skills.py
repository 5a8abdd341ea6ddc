"""The players' skills (keepaway-0.6 BasicPlayer / KeepawayPlayer), on a :class:`World`.

Everything that several players need is computed once per cycle by
:meth:`Skills.analyse` into a :class:`CycleInfo`: the distances to the ball,
who can kick it, the fastest keeper, ``posFrom`` (where the ball will be when
the fastest keeper gets it) and every keeper's GetOpen point (the pass-cone
eligibility and congestion of the 5 x 5 grid in one numpy pass). The
noise-free ball path (``intercept_max_cycles`` = 30 cycles ahead) and a
player's intercept cycles are computed on demand, at most once per cycle.
The skills then only issue commands (``World.dash / turn / kick``).

Intercept (WorldModel::predictCommandToInterceptBall, simplified to a reach
model): the first cycle k whose predicted ball position the player can reach.
Seen from its rolled-out position (``p + v / (1 - decay)``), the player turns
when the point lies more than 0.9 / 2 / 3 x kickable_distance off its body
line (point within 10 / 20 / beyond 20 m) or behind it beyond
``dash_back_distance``; the turns needed follow ``180 / (1 + 5 |v|)`` per
turn with the speed decaying between turns; then it dashes at full power from
rest (a precomputed distance table) until within ``kickable_distance``. It
moves with the same turn-or-dash rule and ``getPowerForDash``'s power.

Simplifications against the framework (all players see the true state):
the close intercept (interceptClose) turns toward the ball when it will be
kickable next cycle anyway, else dashes onto its next position when one dash
gets it kickable; a taker goes straight for the ball while a keeper can kick
it (the free-flight prediction of a ball being dribbled around the holder
sends it zig-zagging: with the framework's prediction and HoldBall's
shielding side taken from the taker's heading, takers and holder locked into
a turn-for-turn loop); the framework's memory of the previous intercept
point is not modelled; kickTo ignores the ball-hits-the-kicker correction;
freezeBall does not check that the frozen ball stays kickable;
HoldBall's "ball already at the spot" test uses the spot itself (the
framework compares with a point 0.7 m away at the relative angle).

Marking (the takers beyond the two closest to the ball) follows
markMostOpenOpponent as written, quirks included: its candidates are all the
keepers, the ball's keeper among them (its own pass cone is empty), so with
``mark_rule = "framework"`` a taker often marks the keeper on the ball;
``"most-open"`` is the reading that skips it (the kit's default before 0.2).
"""
from __future__ import annotations

import math

import numpy as np

from keepaway_lite.keepaway.config import KeepawayConfig
from keepaway_lite.keepaway.physics import World, normalize_angle

_DEG = math.pi / 180.0
_RAD = 180.0 / math.pi


def kick_speed_to_travel(distance: float, end_speed: float, decay: float) -> float:
    """Initial ball speed (m/cycle) that covers ``distance`` (m) and arrives with ``end_speed``.

    ``e * (1/decay)^n`` with ``n`` the rounded length of the geometric series
    ``e + e/decay + ...`` that sums to ``distance`` (WorldModel::getKickSpeedToTravel).
    """
    if end_speed < 1e-4:
        return distance * (1.0 - decay)
    r = 1.0 / decay
    temp = distance * (r - 1.0) / end_speed + 1.0
    if temp <= 0.0:
        return end_speed
    n = math.log(temp) / math.log(r)
    return end_speed * r ** round(n)


def dash_distance_table(cfg: KeepawayConfig, n: int) -> np.ndarray:
    """Distance (m) covered after k = 0..n full-power dashes from rest (no noise)."""
    acc = min(cfg.max_power * cfg.dash_power_rate, cfg.player_accel_max)
    v = 0.0
    d = [0.0]
    for _ in range(n):
        v = min(v + acc, cfg.player_speed_max)
        d.append(d[-1] + v)
        v *= cfg.player_decay
    return np.asarray(d)


def in_pass_cone(sx: float, sy: float, ex: float, ey: float, ox: float, oy: float,
                 width: float) -> bool:
    """Whether point o lies in the pass cone from s to e (WorldModel::getNrInSetInCone).

    The foot of the perpendicular from o lies between s and e, the perpendicular
    distance is below ``width`` times the foot's distance from s, and o is nearer
    s than e is.
    """
    ux, uy = ex - sx, ey - sy
    length = math.hypot(ux, uy)
    if length <= 0.0:
        return False
    tx, ty = ox - sx, oy - sy
    proj = (tx * ux + ty * uy) / length
    perp = abs(tx * uy - ty * ux) / length
    return (0.0 <= proj <= length and perp < width * proj
            and math.hypot(tx, ty) < length)


class CycleInfo:
    """What all players share in one cycle (made by :meth:`Skills.analyse`).

    ``ball_dist`` (m) and ``kickable`` per player, ``fastest_keeper`` (physical
    index), ``getopen_target`` per keeper (None for the fastest keeper) are
    computed at once; the ball path and intercept cycles of a player on demand
    (:meth:`path`, :meth:`cycles`), once per cycle.
    """

    __slots__ = ("skills", "ball_dist", "kickable", "keeper_has_ball", "fastest_keeper",
                 "getopen_target", "_path", "_cycles", "pos_from", "taker_shared")

    def __init__(self, skills: "Skills", ball_dist: list[float], kickable: list[bool]) -> None:
        self.skills = skills
        self.ball_dist = ball_dist
        self.kickable = kickable
        self.keeper_has_ball = any(kickable[:skills.n_k])
        self._path: tuple[list[float], list[float]] | None = None
        self._cycles: list[int | None] = [None] * len(ball_dist)
        self.fastest_keeper = -1
        self.getopen_target: list[tuple[float, float] | None] = []
        self.pos_from = (0.0, 0.0)
        self.taker_shared: tuple[list[int], int, int] | None = None

    def path(self) -> tuple[list[float], list[float]]:
        """Predicted (noise-free) ball positions 0..H cycles ahead: (xs, ys), m."""
        if self._path is None:
            self._path = self.skills.ball_path()
        return self._path

    def cycles(self, i: int) -> int:
        """Predicted cycles for player ``i`` to reach the ball (H + 1 when not within H)."""
        c = self._cycles[i]
        if c is None:
            c = 0 if self.kickable[i] else self.skills.reach_cycles(i, self.path())
            self._cycles[i] = c
        return c

    @property
    def icycles(self) -> list[int]:
        """Intercept cycles of every player (computes all of them)."""
        return [self.cycles(i) for i in range(len(self.ball_dist))]


class Skills:
    """Shared per-cycle analysis and the keepers' and takers' skills for one World."""

    def __init__(self, cfg: KeepawayConfig, world: World) -> None:
        self.cfg = cfg
        self.world = world
        self.n_k = cfg.n_keepers
        self.n_t = cfg.n_takers
        self.h = cfg.intercept_max_cycles
        self._dash = dash_distance_table(cfg, 4 * self.h + 60).tolist()
        self._dash_step = max(b - a for a, b in zip(self._dash, self._dash[1:])) + 1e-9
        self.kick_dist = cfg.kickable_distance
        # GetOpen grid (over the middle of the region)
        g = cfg.getopen_grid
        m = cfg.getopen_margin
        xs = np.linspace(-cfg.field_length / 2 * (1 - 2 * m), cfg.field_length / 2 * (1 - 2 * m), g)
        ys = np.linspace(-cfg.field_width / 2 * (1 - 2 * m), cfg.field_width / 2 * (1 - 2 * m), g)
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        self.grid_x = gx.ravel()
        self.grid_y = gy.ravel()
        self._grid_xl = self.grid_x.tolist()
        self._grid_yl = self.grid_y.tolist()
        self._cone_half = math.atan(cfg.pass_cone_width)
        self._roll = 1.0 / (1.0 - cfg.player_decay) if cfg.player_decay < 1.0 else 1e6

    # -- geometry helpers -------------------------------------------------------
    def _turn_capacity(self, speed: float) -> list[float]:
        """Cumulative turn (degrees) before the k-th turn, k = 0..4, from ``speed``."""
        cfg = self.cfg
        out = []
        cum = 0.0
        s = speed
        for _ in range(5):
            out.append(cum)
            cum += cfg.max_moment / (1.0 + cfg.inertia_moment * s)
            s *= cfg.player_decay
        return out

    def ball_path(self) -> tuple[list[float], list[float]]:
        """The ball's noise-free positions 0..H cycles ahead (p += v; v *= decay), m."""
        w = self.world
        d = self.cfg.ball_decay
        x, y, vx, vy = w.bx, w.by, w.bvx, w.bvy
        xs = [x]
        ys = [y]
        for _ in range(self.h):
            x += vx
            y += vy
            vx *= d
            vy *= d
            xs.append(x)
            ys.append(y)
        return xs, ys

    def reach_cycles(self, i: int, path: tuple[list[float], list[float]], kmax: int | None = None) -> int:
        """First k in 1..H at which player ``i`` can be within kickable distance of path[k].

        Turn-then-dash model (module docstring); H + 1 when no point is reachable
        (or none by ``kmax``, when given: the search stops there).
        """
        w = self.world
        cfg = self.cfg
        kd = self.kick_dist
        dash = self._dash
        xs, ys = path
        px, py = w.px[i], w.py[i]
        vx, vy = w.vx[i], w.vy[i]
        roll = self._roll
        sx = px + vx * roll
        sy = py + vy * roll
        a = w.angle[i] * _DEG
        c = math.cos(a)
        s = math.sin(a)
        hyp = math.hypot
        back = cfg.dash_back_distance
        cap: list[float] | None = None
        last = self.h if kmax is None else min(kmax, self.h)
        # the gap need - dash[k] shrinks by at most (ball speed + dash step) per cycle
        rate = hyp(w.bvx, w.bvy) + self._dash_step
        k = 0
        while k < last:
            k += 1
            bx = xs[k]
            by = ys[k]
            dx = bx - sx
            dy = by - sy
            dist = hyp(dx, dy)
            need = dist - kd
            if need <= 0.0:
                return k
            gap = need - dash[k]
            if gap > 0.0:  # out of reach even dashing straight away; so are the next few
                skip = math.ceil(gap / rate) - 1
                if skip > 0:
                    k += skip
                continue
            along = dx * c + dy * s
            cross = dy * c - dx * s
            perp = cross if cross >= 0.0 else -cross
            d0 = hyp(bx - px, by - py)
            tol = (3.0 if d0 > 20.0 else 2.0 if d0 > 10.0 else 0.9) * kd
            if perp > tol or (along < 0.0 and dist > back):
                err = math.atan2(perp, along) * _RAD
                if along >= 0.0:
                    err -= math.asin(min(1.0, tol / dist)) * _RAD
                if cap is None:
                    cap = self._turn_capacity(hyp(vx, vy))
                n_turn = 1
                while n_turn < 5 and err > cap[n_turn]:
                    n_turn += 1
                if n_turn >= k or need > dash[k - n_turn]:
                    continue
            return k
        return self.h + 1

    # -- the shared analysis ----------------------------------------------------
    def analyse(self) -> CycleInfo:
        """Compute what all players share this cycle (see :class:`CycleInfo`)."""
        w = self.world
        n = w.n_players
        nk = self.n_k
        bx, by = w.bx, w.by
        kd = self.kick_dist
        hyp = math.hypot
        px, py = w.px, w.py
        ball_dist = [hyp(bx - px[i], by - py[i]) for i in range(n)]
        kickable = [d <= kd for d in ball_dist]
        info = CycleInfo(self, ball_dist, kickable)
        # the fastest keeper, and where the ball will be when it gets there
        if info.keeper_has_ball:
            fastest = min((i for i in range(nk) if kickable[i]), key=lambda i: ball_dist[i])
            fx, fy = bx, by
        else:
            # keepers by distance to the ball; each search stops at the best so far
            path = info.path()
            fastest, best = -1, self.h + 2
            for i in sorted(range(nk), key=lambda i: (ball_dist[i], i)):
                c = self.reach_cycles(i, path, best - 1)
                if c < best:
                    fastest, best = i, c
            info._cycles[fastest] = best
            xs, ys = path
            c = min(best, self.h)
            fx, fy = xs[c], ys[c]
        info.fastest_keeper = fastest
        info.pos_from = (fx, fy)
        info.getopen_target = self._getopen_targets(fastest, fx, fy)
        return info

    def _getopen_targets(self, fastest: int, fx: float, fy: float) -> list[tuple[float, float] | None]:
        """GetOpen points of the keepers other than ``fastest``.

        A grid point is eligible when no taker is in the pass cone from (fx, fy) to
        it; each keeper takes the eligible point of least congestion (sum of 1 / d
        over all other players; ties to the first in grid order); with none
        eligible, the centre of the region. The congestion of all points for all
        keepers is one numpy pass; eligibility is tested lazily, in Python, only
        for the points a keeper would take, and shared between keepers.
        """
        w = self.world
        nk = self.n_k
        gx, gy = self.grid_x, self.grid_y
        px = np.array(w.px)
        py = np.array(w.py)
        inv = 1.0 / np.maximum(np.hypot(gx - px[:, None], gy - py[:, None]), 1e-9)
        cong = inv.sum(axis=0) - inv[:nk]
        order = np.argsort(cong, axis=1, kind="stable").tolist()
        # the takers seen from posFrom
        tks = []
        for t in range(nk, nk + self.n_t):
            tx = w.px[t] - fx
            ty = w.py[t] - fy
            r = math.hypot(tx, ty)
            if r > 0.0:
                tks.append((math.atan2(ty, tx), r))
        half = self._cone_half
        two_pi = 2.0 * math.pi
        pi = math.pi
        gxl, gyl = self._grid_xl, self._grid_yl
        eligible: dict[int, bool] = {}
        targets: list[tuple[float, float] | None] = [None] * nk
        for i in range(nk):
            if i == fastest:
                continue
            target = (0.0, 0.0)
            for g in order[i]:
                ok = eligible.get(g)
                if ok is None:
                    ux = gxl[g] - fx
                    uy = gyl[g] - fy
                    length = math.hypot(ux, uy)
                    phi = math.atan2(uy, ux)
                    ok = True
                    for theta, r in tks:
                        if r < length and abs((phi - theta + pi) % two_pi - pi) < half:
                            ok = False
                            break
                    eligible[g] = ok
                if ok:
                    target = (gxl[g], gyl[g])
                    break
            targets[i] = target
        return targets

    # -- movement primitives ----------------------------------------------------
    def turn_to_point(self, i: int, x: float, y: float) -> None:
        """Turn player ``i`` to face (x, y) seen from its next position."""
        w = self.world
        nx, ny = w.px[i] + w.vx[i], w.py[i] + w.vy[i]
        ang = normalize_angle(math.atan2(y - ny, x - nx) * _RAD - w.angle[i])
        speed = math.hypot(w.vx[i], w.vy[i])
        w.turn(i, ang * (1.0 + self.cfg.inertia_moment * speed))

    def dash_to_point(self, i: int, x: float, y: float, cycles: int = 1) -> None:
        """getPowerForDash: the power that covers the along-body distance to (x, y) in ``cycles``."""
        w = self.world
        cfg = self.cfg
        a = w.angle[i] * _DEG
        c, s = math.cos(a), math.sin(a)
        along = (x - w.px[i]) * c + (y - w.py[i]) * s
        n = max(1, cycles)
        d = cfg.player_decay
        speed = along * (1.0 - d) / (1.0 - d ** n) if d < 1.0 else along / n
        if speed > cfg.player_speed_max:
            speed = cfg.player_speed_max
        speed -= w.vx[i] * c + w.vy[i] * s
        w.dash(i, speed / cfg.dash_power_rate)

    def turn_or_dash_to(self, i: int, x: float, y: float, cycles: int) -> None:
        """predictCommandToMoveToPos: turn when (x, y) is off the body line, else dash.

        Turn when the point's distance from the body line (seen from the rolled-out
        position) exceeds 0.9 / 2 / 3 x kickable_distance (point within 10 m / 20 m /
        farther) or it lies behind beyond dash_back_distance.
        """
        w = self.world
        cfg = self.cfg
        rx = w.px[i] + w.vx[i] * self._roll
        ry = w.py[i] + w.vy[i] * self._roll
        a = w.angle[i] * _DEG
        c, s = math.cos(a), math.sin(a)
        dx, dy = x - rx, y - ry
        along = dx * c + dy * s
        perp = abs(dy * c - dx * s)
        d0 = math.hypot(x - w.px[i], y - w.py[i])
        tol = (3.0 if d0 > 20.0 else 2.0 if d0 > 10.0 else 0.9) * self.kick_dist
        if perp > tol or (along < 0.0 and math.hypot(dx, dy) > cfg.dash_back_distance):
            self.turn_to_point(i, x, y)
        else:
            self.dash_to_point(i, x, y, cycles)

    def move_to(self, i: int, x: float, y: float, turn_angle: float, back_dist: float = 0.0) -> None:
        """moveToPos: dash when (x, y) is within ``turn_angle`` ahead (or close behind), else turn."""
        w = self.world
        rx = w.px[i] + w.vx[i] * self._roll
        ry = w.py[i] + w.vy[i] * self._roll
        ang = normalize_angle(math.atan2(y - ry, x - rx) * _RAD - w.angle[i])
        if abs(ang) < turn_angle:
            self.dash_to_point(i, x, y)
        elif (abs(normalize_angle(ang + 180.0)) < turn_angle
              and math.hypot(x - w.px[i], y - w.py[i]) < back_dist):
            self.dash_to_point(i, x, y)
        else:
            self.turn_to_point(i, x, y)

    def intercept(self, i: int, info: CycleInfo) -> None:
        """GoToBall: intercept the ball at the earliest reachable point of its path."""
        w = self.world
        cfg = self.cfg
        if i >= self.n_k and info.keeper_has_ball:
            # a keeper controls the ball: its free-flight path means nothing, go for the ball
            self.turn_or_dash_to(i, w.bx, w.by, 1)
            return
        c = info.cycles(i)
        xs, ys = info.path()
        if c <= cfg.intercept_close_cycles:
            # close intercept: will the ball be kickable next cycle anyway?
            nbx, nby = xs[1], ys[1]
            nx, ny = w.px[i] + w.vx[i], w.py[i] + w.vy[i]
            if math.hypot(nbx - nx, nby - ny) < 0.8 * self.kick_dist:
                self.turn_to_point(i, nbx, nby)
                return
            a = w.angle[i] * _DEG
            cs, sn = math.cos(a), math.sin(a)
            along = (nbx - w.px[i]) * cs + (nby - w.py[i]) * sn
            v_along = w.vx[i] * cs + w.vy[i] * sn
            power = max(-cfg.max_power, min(cfg.max_power, (along - v_along) / cfg.dash_power_rate))
            acc = max(-cfg.player_accel_max, min(cfg.player_accel_max, power * cfg.dash_power_rate))
            dx = nx + acc * cs - nbx
            dy = ny + acc * sn - nby
            if math.hypot(dx, dy) < 0.95 * self.kick_dist:
                w.dash(i, power)
                return
        k = min(c, self.h)
        self.turn_or_dash_to(i, xs[k], ys[k], k)

    def get_open(self, i: int, info: CycleInfo) -> None:
        """GetOpen: go to the least congested eligible grid point; near it, face the ball."""
        w = self.world
        t = info.getopen_target[i]
        if t is None:
            return
        x, y = t
        if math.hypot(w.px[i] - x, w.py[i] - y) < self.cfg.getopen_buffer:
            self.turn_to_point(i, w.bx, w.by)
        else:
            self.move_to(i, x, y, self.cfg.when_to_turn_angle)

    # -- kicking primitives -----------------------------------------------------
    def _kick_vector(self, i: int, ax: float, ay: float, rate: float) -> None:
        """Kick so that the ball's velocity changes by (ax, ay), power capped."""
        w = self.world
        power = math.hypot(ax, ay) / rate
        w.kick(i, power, math.atan2(ay, ax) * _RAD - w.angle[i])

    def freeze_ball(self, i: int) -> None:
        """Stop the ball dead (kick against its velocity)."""
        w = self.world
        rate = w.kick_rate(i)
        if rate > 0.0:
            self._kick_vector(i, -w.bvx, -w.bvy, rate)

    def kick_close_to_body(self, i: int, ang: float, ratio: float) -> None:
        """Kick the ball to ``ang`` degrees (relative to the body) close to the body next cycle."""
        w = self.world
        cfg = self.cfg
        rate = w.kick_rate(i)
        if rate <= 0.0:
            return
        dist = cfg.player_size + cfg.ball_size + cfg.kickable_margin * ratio
        a = (w.angle[i] + ang) * _DEG
        tx = w.px[i] + w.vx[i] + dist * math.cos(a)
        ty = w.py[i] + w.vy[i] + dist * math.sin(a)
        sx = tx - w.bx - w.bvx
        sy = ty - w.by - w.bvy
        power = math.hypot(sx, sy) / rate
        if power > cfg.max_power and math.hypot(w.bvx, w.bvy) > 0.1:
            self._kick_vector(i, -w.bvx, -w.bvy, rate)
            return
        w.kick(i, min(power, cfg.max_power), math.atan2(sy, sx) * _RAD - w.angle[i])

    def accelerate_ball_to(self, i: int, vdx: float, vdy: float, rate: float) -> None:
        """accelerateBallToVelocity: reach (vdx, vdy), or full power along its direction."""
        w = self.world
        cfg = self.cfg
        ax, ay = vdx - w.bvx, vdy - w.bvy
        amag = math.hypot(ax, ay)
        if amag < cfg.ball_accel_max and amag / rate <= cfg.max_power:
            w.kick(i, amag / rate, math.atan2(ay, ax) * _RAD - w.angle[i])
            return
        speed = rate * cfg.max_power
        d = math.atan2(vdy, vdx)
        # component of the ball velocity perpendicular to the desired direction
        perp = -w.bvx * math.sin(d) + w.bvy * math.cos(d)
        q = max(-1.0, min(1.0, perp / speed)) if speed > 0 else 0.0
        ang = d * _RAD - math.asin(q) * _RAD
        w.kick(i, cfg.max_power, ang - w.angle[i])

    def kick_to(self, i: int, x: float, y: float, end_speed: float, opp_dist: float) -> None:
        """kickTo: pass the ball to (x, y) so that it arrives with ``end_speed`` m/cycle."""
        w = self.world
        cfg = self.cfg
        rate = w.kick_rate(i)
        if rate <= 0.0:
            return
        tx, ty = x - w.bx, y - w.by
        dist = math.hypot(tx, ty)
        d = math.atan2(ty, tx)
        v0 = kick_speed_to_travel(dist, end_speed, cfg.ball_decay)
        vdx, vdy = v0 * math.cos(d), v0 * math.sin(d)
        if v0 > cfg.ball_speed_max:
            speed = rate * cfg.max_power
            perp = -w.bvx * math.sin(d) + w.bvy * math.cos(d)
            q = max(-1.0, min(1.0, perp / speed))
            a = d - math.asin(q)
            pred = math.hypot(w.bvx + speed * math.cos(a), w.bvy + speed * math.sin(a))
            if pred > cfg.when_to_kick * cfg.ball_accel_max:
                self.accelerate_ball_to(i, vdx, vdy, rate)
            elif rate > cfg.when_to_kick * cfg.kick_power_rate:
                self.freeze_ball(i)
            else:
                self.kick_close_to_body(i, 0.0, 0.0)
            return
        power = math.hypot(vdx - w.bvx, vdy - w.bvy) / rate
        if (power <= cfg.pass_power_limit * cfg.max_power
                or (opp_dist < cfg.pass_opp_distance
                    and power <= cfg.pass_power_limit_opp * cfg.max_power)):
            self.accelerate_ball_to(i, vdx, vdy, rate)
        else:
            self.kick_close_to_body(i, 0.0, 0.0)

    # -- keeper / taker skills --------------------------------------------------
    def closest_taker_to_ball(self, info: CycleInfo) -> int:
        """Physical index of the taker nearest the ball."""
        nk = self.n_k
        return min(range(nk, nk + self.n_t), key=lambda j: info.ball_dist[j])

    def hold_ball(self, i: int, info: CycleInfo, ratio: float) -> None:
        """HoldBall: keep the ball close, shielded from the closest taker within 5 m."""
        w = self.world
        cfg = self.cfg
        opps = range(self.n_k, self.n_k + self.n_t) if i < self.n_k else range(0, self.n_k)
        j = min(opps, key=lambda o: info.ball_dist[o])
        ang = 0.0  # relative to the body
        if info.ball_dist[j] < cfg.hold_opp_distance:
            g = math.atan2(w.py[i] - w.py[j], w.px[i] - w.px[j]) * _RAD
            side = normalize_angle(w.angle[j] - g)
            sign = -1.0 if side > 0 else 1.0  # -sign(side), with UvA's sign(0) = -1
            ang = normalize_angle(g + sign * cfg.hold_shield_angle - w.angle[i])
        dist = cfg.player_size + cfg.ball_size + cfg.kickable_margin * ratio
        a = (w.angle[i] + ang) * _DEG
        if math.hypot(w.bx - (w.px[i] + dist * math.cos(a)),
                      w.by - (w.py[i] + dist * math.sin(a))) < cfg.hold_spot_tolerance:
            nbx, nby = w.bx + w.bvx, w.by + w.bvy
            nx, ny = w.px[i] + w.vx[i], w.py[i] + w.vy[i]
            if math.hypot(nbx - nx, nby - ny) < 0.85 * self.kick_dist:
                # the ball stays: turn toward the shielding direction, keep it still
                self.turn_to_point(i, w.px[i] + math.cos(a), w.py[i] + math.sin(a))
                return
        self.kick_close_to_body(i, ang, ratio)

    def pass_ball(self, i: int, target: int, info: CycleInfo) -> None:
        """PassBall: kick toward keeper ``target``'s position (pass_end_speed on arrival)."""
        w = self.world
        j = self.closest_taker_to_ball(info)
        self.kick_to(i, w.px[target], w.py[target], self.cfg.pass_end_speed, info.ball_dist[j])

    def keeper_without_ball(self, i: int, info: CycleInfo) -> None:
        """A keeper that does not hold the ball: the fastest intercepts, the others get open."""
        if i == info.fastest_keeper:
            self.intercept(i, info)
        else:
            self.get_open(i, info)

    def pass_lane_counts(self, info: CycleInfo) -> list[int]:
        """Takers in the pass cone from the fastest keeper to each keeper (0 for itself).

        WorldModel::getNrInSetInCone from ``posFrom`` = the fastest keeper's position:
        a taker counts when its distance to the line is under ``pass_cone_width`` times
        the distance of its foot from the start, the foot lies between the two ends and
        the taker is nearer the start than the keeper. The degenerate cone to the fastest
        keeper itself holds nobody.
        """
        w = self.world
        nk, nt = self.n_k, self.n_t
        holder = info.fastest_keeper
        fx, fy = w.px[holder], w.py[holder]
        half = self._cone_half
        tks = []
        for t in range(nk, nk + nt):
            tx, ty = w.px[t] - fx, w.py[t] - fy
            tks.append((math.atan2(ty, tx), math.hypot(tx, ty)))
        counts = []
        for k in range(nk):
            cnt = 0
            if k != holder:
                kx, ky = w.px[k] - fx, w.py[k] - fy
                length = math.hypot(kx, ky)
                phi = math.atan2(ky, kx)
                for theta, r in tks:
                    d = abs((phi - theta + math.pi) % (2.0 * math.pi) - math.pi)
                    if 0.0 < r < length and d < half:
                        cnt += 1
            counts.append(cnt)
        return counts

    def most_open_keeper(self, info: CycleInfo) -> int:
        """The keeper the marking takers mark (``mark_rule``).

        ``"framework"`` (BasicPlayer::markMostOpenOpponent): over all keepers in number
        order, the ball's keeper included, the first with the fewest takers in its pass
        cone (:meth:`pass_lane_counts`). The ball's keeper always counts 0, so it is
        marked unless a keeper with a lower number has an open lane.
        ``"most-open"``: the same count over the other keepers only, ties to the lowest number.
        """
        counts = self.pass_lane_counts(info)
        holder = info.fastest_keeper
        if self.cfg.mark_rule == "most-open":
            others = [k for k in range(self.n_k) if k != holder]
            return min(others, key=lambda k: (counts[k], k))
        return min(range(self.n_k), key=lambda k: (counts[k], k))

    def marking_point(self, keeper: int) -> tuple[float, float]:
        """getMarkingPosition(MARK_BALL): ``mark_distance`` from the keeper, moved by
        ``mark_x_shift`` along x, toward the ball (beyond the ball when it is nearer)."""
        w = self.world
        cfg = self.cfg
        kx, ky = w.px[keeper] + cfg.mark_x_shift, w.py[keeper]
        dx, dy = w.bx - kx, w.by - ky
        d = math.hypot(dx, dy)
        if d == 0.0:
            return kx, ky
        return kx + dx / d * cfg.mark_distance, ky + dy / d * cfg.mark_distance

    def mark(self, i: int, keeper: int) -> None:
        """BasicPlayer::mark(keeper, mark_distance, MARK_BALL) for taker ``i``.

        The marking point is ``mark_distance`` from the keeper's position (moved by
        ``mark_x_shift`` along x first, getMarkingPosition's "assume he moves to the goal
        line") toward the ball. Within ``mark_near_distance`` of it the taker turns to face
        ``mark_face_angle`` off the direction to the keeper, on the ball's side; else it
        moves there (moveToPos with ``mark_turn_angle``, dashing back within 3 m).
        """
        w = self.world
        cfg = self.cfg
        mx, my = self.marking_point(keeper)
        px, py = w.px[i], w.py[i]
        if math.hypot(mx - px, my - py) < cfg.mark_near_distance:
            ang_opp = math.atan2(w.py[keeper] - py, w.px[keeper] - px) * _RAD
            ang_ball = math.atan2(w.by - py, w.bx - px) * _RAD
            # isAngInInterval(angBall, angOpp, angOpp + 180): the ball lies counter-clockwise of the keeper
            ball_ccw = 0.0 < normalize_angle(ang_ball - ang_opp) < 180.0
            a = (ang_opp + (cfg.mark_face_angle if ball_ccw else -cfg.mark_face_angle)) * _DEG
            self.turn_to_point(i, w.px[i] + w.vx[i] + math.cos(a), w.py[i] + w.vy[i] + math.sin(a))
        else:
            self.move_to(i, mx, my, cfg.mark_turn_angle, 3.0)

    def _taker_shared(self, info: CycleInfo) -> tuple[list[int], int, int]:
        """(takers by ball distance, the closest player to the ball, the keeper to mark)."""
        shared = info.taker_shared
        if shared is None:
            nk, nt = self.n_k, self.n_t
            bd = info.ball_dist
            takers = sorted(range(nk, nk + nt), key=lambda j: (bd[j], j))
            closest = min(range(nk + nt), key=lambda j: bd[j])
            mark = self.most_open_keeper(info) if nt > 2 else -1
            shared = info.taker_shared = (takers, closest, mark)
        return shared

    def taker(self, i: int, info: CycleInfo) -> None:
        """The takers' fixed policy (KeepawayPlayer::taker)."""
        w = self.world
        cfg = self.cfg
        nk = self.n_k
        takers, closest, mark = self._taker_shared(info)
        if info.kickable[i] and takers[0] == i:
            self.hold_ball(i, info, cfg.taker_hold_ratio)
            return
        if self.n_t > 2 and i != takers[0] and i != takers[1]:
            self.mark(i, mark)
            return
        # a taker-mate has the ball (the closest player to it is another taker, in range)
        if closest >= nk and closest != i and info.kickable[closest]:
            self.turn_to_point(i, w.bx, w.by)
            return
        self.intercept(i, info)
