"""The players' skills (keepaway-0.6 BasicPlayer / KeepawayPlayer) as kernels.

The same behaviours as :mod:`keepaway_lite.keepaway.skills` describes (its module
docstring gives the model and its simplifications), over arrays. What every player
needs is computed once per cycle by :func:`analyse` into the cycle's *info* arrays:

- ``bdist`` (N,) each player's centre distance to the ball, m; ``kickable`` (N,) bool;
- ``path`` (H + 1, 2) the ball's noise-free positions 0..H cycles ahead, m;
- ``cyc`` (N,) each player's predicted cycles to reach the ball (-1: not computed yet;
  H + 1: not within H), filled on demand by :func:`cycles`;
- ``targets`` (N_keepers, 2) every keeper's GetOpen point (the fastest keeper's unused);
- ``S[S_FASTEST]``, ``S[S_KEEPER_HAS_BALL]``, ``S[S_CLOSEST]``, ``S[S_MARK]``;
  ``tsort`` (M,) the takers by distance to the ball (physical indices).

The skills then only issue commands (:mod:`~keepaway_lite.keepaway.kernels.physics`'s
``dash``, ``turn``, ``kick``) into ``cmd_kind``, ``cmd_val`` and ``kick_acc``.
``dash_table`` is the distance after k full-power dashes from rest
(:func:`~keepaway_lite.keepaway.kernels.layout.dash_distance_table`); ``gx, gy`` the
GetOpen grid. Units: metres, m/cycle, degrees.

Why one module: the players' behaviours (keepaway-0.6's skills: intercept, hold, pass, get
open, go to the ball, mark) call one another and share the motion-model helpers, as the
original's BasicPlayer keeps them together; cut apart, every piece would import every other.
"""
from __future__ import annotations

import math

import numpy as np

from keepaway_lite._jit import kernel, local_array
from keepaway_lite.keepaway.kernels.layout import (
    P_BALL_ACCEL_MAX,
    P_BALL_DECAY,
    P_BALL_SIZE,
    P_BALL_SPEED_MAX,
    P_CONE_HALF,
    P_DASH_BACK_DISTANCE,
    P_DASH_POWER_RATE,
    P_DASH_STEP,
    P_GETOPEN_BUFFER,
    P_HOLD_OPP_DISTANCE,
    P_HOLD_SHIELD_ANGLE,
    P_HOLD_SPOT_TOLERANCE,
    P_INERTIA_MOMENT,
    P_INTERCEPT_CLOSE_CYCLES,
    P_KICK_POWER_RATE,
    P_KICKABLE_DISTANCE,
    P_KICKABLE_MARGIN,
    P_MARK_DISTANCE,
    P_MARK_FACE_ANGLE,
    P_MARK_MOST_OPEN,
    P_MARK_NEAR_DISTANCE,
    P_MARK_TURN_ANGLE,
    P_MARK_X_SHIFT,
    P_MAX_MOMENT,
    P_MAX_POWER,
    P_N_KEEPERS,
    P_N_TAKERS,
    P_PASS_END_SPEED,
    P_PASS_OPP_DISTANCE,
    P_PASS_POWER_LIMIT,
    P_PASS_POWER_LIMIT_OPP,
    P_PLAYER_ACCEL_MAX,
    P_PLAYER_DECAY,
    P_PLAYER_SIZE,
    P_PLAYER_SPEED_MAX,
    P_ROLL,
    P_TAKER_HOLD_RATIO,
    P_WHEN_TO_KICK,
    P_WHEN_TO_TURN_ANGLE,
    S_CLOSEST,
    S_FASTEST,
    S_KEEPER_HAS_BALL,
    S_MARK,
)
from keepaway_lite.keepaway.kernels.physics import (
    DEG,
    RAD,
    dash,
    hyp,
    kick,
    kick_rate,
    mod_two_pi,
    normalize_angle,
    stable_order,
    turn,
)


@kernel
def kick_speed_to_travel(distance: float, end_speed: float, decay: float) -> float:
    """Initial ball speed (m/cycle) that covers ``distance`` (m) and arrives with ``end_speed``:
    ``e (1/decay)^n``, n the rounded length of the geometric series (getKickSpeedToTravel)."""
    if end_speed < 1e-4:
        return distance * (1.0 - decay)
    r = 1.0 / decay
    temp = distance * (r - 1.0) / end_speed + 1.0
    if temp <= 0.0:
        return end_speed
    n = math.log(temp) / math.log(r)
    k = float(math.floor(n + 0.5))  # Python's round(): halves to even
    if k - n == 0.5 and k % 2.0 != 0.0:
        k -= 1.0
    return end_speed * math.pow(r, k)


@kernel
def ball_path(P: np.ndarray, pos: np.ndarray, vel: np.ndarray, path: np.ndarray) -> None:
    """The ball's noise-free positions 0..H cycles ahead (p += v; v *= decay) into ``path``."""
    n = pos.shape[0] - 1
    d = P[P_BALL_DECAY]
    x = pos[n, 0]
    y = pos[n, 1]
    vx = vel[n, 0]
    vy = vel[n, 1]
    path[0, 0] = x
    path[0, 1] = y
    for k in range(1, path.shape[0]):
        x += vx
        y += vy
        vx *= d
        vy *= d
        path[k, 0] = x
        path[k, 1] = y


@kernel
def turn_capacity(P: np.ndarray, speed: float, cap: np.ndarray) -> None:
    """Cumulative turn (degrees) available before the k-th turn, k = 0..4, from ``speed``."""
    cum = 0.0
    s = speed
    for k in range(5):
        cap[k] = cum
        cum += P[P_MAX_MOMENT] / (1.0 + P[P_INERTIA_MOMENT] * s)
        s *= P[P_PLAYER_DECAY]


@kernel
def reach_cycles(P: np.ndarray, dash_table: np.ndarray, pos: np.ndarray, vel: np.ndarray, ang: np.ndarray,
                 path: np.ndarray, i: int, kmax: int) -> int:
    """First k in 1..H at which player ``i`` can be within kickable distance of ``path[k]``
    (turn-then-dash reach model); H + 1 when none is, or none by ``kmax`` (the search stops there)."""
    h = path.shape[0] - 1
    kd = P[P_KICKABLE_DISTANCE]
    n = pos.shape[0] - 1
    px = pos[i, 0]
    py = pos[i, 1]
    vx = vel[i, 0]
    vy = vel[i, 1]
    roll = P[P_ROLL]
    sx = px + vx * roll
    sy = py + vy * roll
    a = ang[i] * DEG
    c = math.cos(a)
    s = math.sin(a)
    back = P[P_DASH_BACK_DISTANCE]
    cap = local_array(5, np.float64)
    have_cap = False
    last = min(kmax, h)
    # the gap need - dash[k] shrinks by at most (ball speed + dash step) per cycle
    rate = hyp(vel[n, 0], vel[n, 1]) + P[P_DASH_STEP]
    k = 0
    while k < last:
        k += 1
        bx = path[k, 0]
        by = path[k, 1]
        dx = bx - sx
        dy = by - sy
        dist = hyp(dx, dy)
        need = dist - kd
        if need <= 0.0:
            return k
        gap = need - dash_table[k]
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
            err = math.atan2(perp, along) * RAD
            if along >= 0.0:
                err -= math.asin(min(1.0, tol / dist)) * RAD
            if not have_cap:
                turn_capacity(P, hyp(vx, vy), cap)
                have_cap = True
            n_turn = 1
            while n_turn < 5 and err > cap[n_turn]:
                n_turn += 1
            if n_turn >= k or need > dash_table[k - n_turn]:
                continue
        return k
    return h + 1


@kernel
def cycles(P: np.ndarray, dash_table: np.ndarray, pos: np.ndarray, vel: np.ndarray, ang: np.ndarray,
           path: np.ndarray, kickable: np.ndarray, cyc: np.ndarray, i: int) -> int:
    """Predicted cycles for player ``i`` to reach the ball (0 when kickable), computed once a cycle."""
    c = cyc[i]
    if c < 0:
        c = 0 if kickable[i] else reach_cycles(P, dash_table, pos, vel, ang, path, i, path.shape[0] - 1)
        cyc[i] = c
    return c


@kernel
def getopen_targets(P: np.ndarray, pos: np.ndarray, gx: np.ndarray, gy: np.ndarray, fastest: int,
                    fx: float, fy: float, targets: np.ndarray) -> None:
    """GetOpen points of the keepers other than ``fastest`` into ``targets``.

    A grid point is eligible when no taker is in the pass cone from (fx, fy) to it (angle
    within atan(pass_cone_width) and nearer (fx, fy)); each keeper takes the eligible point
    of least congestion (sum of 1 / d over every other player; ties to the first in grid
    order); with none eligible, the centre of the region.
    """
    nk = int(P[P_N_KEEPERS])
    nt = int(P[P_N_TAKERS])
    n = nk + nt
    g = gx.shape[0]
    inv = local_array((n, g), np.float64)
    total = local_array(g, np.float64)
    total[:] = 0.0
    for i in range(n):
        for q in range(g):
            d = hyp(gx[q] - pos[i, 0], gy[q] - pos[i, 1])
            inv[i, q] = 1.0 / max(d, 1e-9)
            total[q] += inv[i, q]
    # the takers seen from posFrom
    theta = local_array(nt, np.float64)
    radius = local_array(nt, np.float64)
    m = 0
    for t in range(nk, n):
        tx = pos[t, 0] - fx
        ty = pos[t, 1] - fy
        r = hyp(tx, ty)
        if r > 0.0:
            theta[m] = math.atan2(ty, tx)
            radius[m] = r
            m += 1
    half = P[P_CONE_HALF]
    eligible = local_array(g, np.int64)  # -1 not tested yet, 0 no, 1 yes (shared by the keepers)
    eligible[:] = -1
    for i in range(nk):
        if i == fastest:
            continue
        # the least congested point not known to be blocked (ties to the first in grid order),
        # tested when first needed; a blocked one is dropped and the next least congested taken
        tx = 0.0
        ty = 0.0
        while True:
            best = -1
            for q in range(g):
                if eligible[q] != 0 and (best < 0 or total[q] - inv[i, q] < total[best] - inv[i, best]):
                    best = q
            if best < 0:
                break  # every point is blocked: the centre
            if eligible[best] < 0:
                ux = gx[best] - fx
                uy = gy[best] - fy
                length = hyp(ux, uy)
                phi = math.atan2(uy, ux)
                ok = 1
                for k in range(m):
                    if radius[k] < length and abs(mod_two_pi(phi - theta[k] + math.pi) - math.pi) < half:
                        ok = 0
                        break
                eligible[best] = ok
            if eligible[best] == 1:
                tx = gx[best]
                ty = gy[best]
                break
        targets[i, 0] = tx
        targets[i, 1] = ty


@kernel(entry=True)
def analyse(P: np.ndarray, S: np.ndarray, dash_table: np.ndarray, gx: np.ndarray, gy: np.ndarray,
            pos: np.ndarray, vel: np.ndarray, ang: np.ndarray, bdist: np.ndarray, kickable: np.ndarray,
            path: np.ndarray, cyc: np.ndarray, targets: np.ndarray, tsort: np.ndarray) -> None:
    """What every player shares this cycle: distances, who can kick, the ball's path, the
    fastest keeper and where it gets the ball (posFrom), every GetOpen point, the takers by
    ball distance and the closest player (see the module docstring)."""
    nk = int(P[P_N_KEEPERS])
    nt = int(P[P_N_TAKERS])
    n = nk + nt
    bx = pos[n, 0]
    by = pos[n, 1]
    kd = P[P_KICKABLE_DISTANCE]
    has = 0
    for i in range(n):
        bdist[i] = hyp(bx - pos[i, 0], by - pos[i, 1])
        kickable[i] = bdist[i] <= kd
        cyc[i] = -1
        if i < nk and kickable[i]:
            has = 1
    ball_path(P, pos, vel, path)
    h = path.shape[0] - 1
    if has == 1:
        fastest = -1
        for i in range(nk):
            if kickable[i] and (fastest < 0 or bdist[i] < bdist[fastest]):
                fastest = i
        fx = bx
        fy = by
    else:
        # keepers by distance to the ball (ties to the lower number); each search stops at the best so far
        order = local_array(nk, np.int64)
        stable_order(bdist, 0, nk, order)
        fastest = -1
        best = h + 2
        for o in range(nk):
            i = order[o]
            c = reach_cycles(P, dash_table, pos, vel, ang, path, i, best - 1)
            if c < best:
                fastest = i
                best = c
        cyc[fastest] = best
        c = min(best, h)
        fx = path[c, 0]
        fy = path[c, 1]
    S[S_FASTEST] = fastest
    S[S_KEEPER_HAS_BALL] = has
    getopen_targets(P, pos, gx, gy, fastest, fx, fy, targets)
    # the takers by ball distance (ties to the lower number); the player closest to the ball
    stable_order(bdist, nk, nt, tsort)
    closest = 0
    for j in range(1, n):
        if bdist[j] < bdist[closest]:
            closest = j
    S[S_CLOSEST] = closest
    S[S_MARK] = most_open_keeper(P, pos, fastest) if nt > 2 else -1


# -- movement primitives --------------------------------------------------------------

@kernel
def turn_to_point(P: np.ndarray, pos: np.ndarray, vel: np.ndarray, ang: np.ndarray, cmd_kind: np.ndarray,
                  cmd_val: np.ndarray, i: int, x: float, y: float) -> None:
    """Turn player ``i`` to face (x, y) seen from its next position."""
    nx = pos[i, 0] + vel[i, 0]
    ny = pos[i, 1] + vel[i, 1]
    a = normalize_angle(math.atan2(y - ny, x - nx) * RAD - ang[i])
    speed = hyp(vel[i, 0], vel[i, 1])
    turn(cmd_kind, cmd_val, i, a * (1.0 + P[P_INERTIA_MOMENT] * speed))


@kernel
def dash_to_point(P: np.ndarray, pos: np.ndarray, vel: np.ndarray, ang: np.ndarray, cmd_kind: np.ndarray,
                  cmd_val: np.ndarray, i: int, x: float, y: float, n_cycles: int) -> None:
    """getPowerForDash: the power that covers the along-body distance to (x, y) in ``n_cycles``."""
    a = ang[i] * DEG
    c = math.cos(a)
    s = math.sin(a)
    along = (x - pos[i, 0]) * c + (y - pos[i, 1]) * s
    k = max(1, n_cycles)
    d = P[P_PLAYER_DECAY]
    speed = along * (1.0 - d) / (1.0 - math.pow(d, float(k))) if d < 1.0 else along / k
    if speed > P[P_PLAYER_SPEED_MAX]:
        speed = P[P_PLAYER_SPEED_MAX]
    speed -= vel[i, 0] * c + vel[i, 1] * s
    dash(P, cmd_kind, cmd_val, i, speed / P[P_DASH_POWER_RATE])


@kernel
def turn_or_dash_to(P: np.ndarray, pos: np.ndarray, vel: np.ndarray, ang: np.ndarray, cmd_kind: np.ndarray,
                    cmd_val: np.ndarray, i: int, x: float, y: float, n_cycles: int) -> None:
    """predictCommandToMoveToPos: turn when (x, y) lies off the body line (seen from the
    rolled-out position) by more than 0.9 / 2 / 3 x kickable_distance (point within 10 m /
    20 m / farther) or behind beyond dash_back_distance; else dash."""
    roll = P[P_ROLL]
    rx = pos[i, 0] + vel[i, 0] * roll
    ry = pos[i, 1] + vel[i, 1] * roll
    a = ang[i] * DEG
    c = math.cos(a)
    s = math.sin(a)
    dx = x - rx
    dy = y - ry
    along = dx * c + dy * s
    perp = abs(dy * c - dx * s)
    d0 = hyp(x - pos[i, 0], y - pos[i, 1])
    tol = (3.0 if d0 > 20.0 else 2.0 if d0 > 10.0 else 0.9) * P[P_KICKABLE_DISTANCE]
    if perp > tol or (along < 0.0 and hyp(dx, dy) > P[P_DASH_BACK_DISTANCE]):
        turn_to_point(P, pos, vel, ang, cmd_kind, cmd_val, i, x, y)
    else:
        dash_to_point(P, pos, vel, ang, cmd_kind, cmd_val, i, x, y, n_cycles)


@kernel
def move_to(P: np.ndarray, pos: np.ndarray, vel: np.ndarray, ang: np.ndarray, cmd_kind: np.ndarray,
            cmd_val: np.ndarray, i: int, x: float, y: float, turn_angle: float, back_dist: float) -> None:
    """moveToPos: dash when (x, y) is within ``turn_angle`` ahead (or close behind), else turn."""
    roll = P[P_ROLL]
    rx = pos[i, 0] + vel[i, 0] * roll
    ry = pos[i, 1] + vel[i, 1] * roll
    a = normalize_angle(math.atan2(y - ry, x - rx) * RAD - ang[i])
    if abs(a) < turn_angle:
        dash_to_point(P, pos, vel, ang, cmd_kind, cmd_val, i, x, y, 1)
    elif (abs(normalize_angle(a + 180.0)) < turn_angle
          and hyp(x - pos[i, 0], y - pos[i, 1]) < back_dist):
        dash_to_point(P, pos, vel, ang, cmd_kind, cmd_val, i, x, y, 1)
    else:
        turn_to_point(P, pos, vel, ang, cmd_kind, cmd_val, i, x, y)


@kernel
def intercept(P: np.ndarray, S: np.ndarray, dash_table: np.ndarray, pos: np.ndarray, vel: np.ndarray,
              ang: np.ndarray, kickable: np.ndarray, path: np.ndarray, cyc: np.ndarray, cmd_kind: np.ndarray,
              cmd_val: np.ndarray, i: int) -> None:
    """GoToBall: intercept the ball at the earliest reachable point of its path."""
    nk = int(P[P_N_KEEPERS])
    n = pos.shape[0] - 1
    if i >= nk and S[S_KEEPER_HAS_BALL] == 1:
        # a keeper controls the ball: its free-flight path means nothing, go for the ball
        turn_or_dash_to(P, pos, vel, ang, cmd_kind, cmd_val, i, pos[n, 0], pos[n, 1], 1)
        return
    c = cycles(P, dash_table, pos, vel, ang, path, kickable, cyc, i)
    h = path.shape[0] - 1
    kd = P[P_KICKABLE_DISTANCE]
    if c <= P[P_INTERCEPT_CLOSE_CYCLES]:
        # close intercept: will the ball be kickable next cycle anyway?
        nbx = path[1, 0]
        nby = path[1, 1]
        nx = pos[i, 0] + vel[i, 0]
        ny = pos[i, 1] + vel[i, 1]
        if hyp(nbx - nx, nby - ny) < 0.8 * kd:
            turn_to_point(P, pos, vel, ang, cmd_kind, cmd_val, i, nbx, nby)
            return
        a = ang[i] * DEG
        cs = math.cos(a)
        sn = math.sin(a)
        along = (nbx - pos[i, 0]) * cs + (nby - pos[i, 1]) * sn
        v_along = vel[i, 0] * cs + vel[i, 1] * sn
        mp = P[P_MAX_POWER]
        rate = P[P_DASH_POWER_RATE]
        power = max(-mp, min(mp, (along - v_along) / rate))
        acc = max(-P[P_PLAYER_ACCEL_MAX], min(P[P_PLAYER_ACCEL_MAX], power * rate))
        dx = nx + acc * cs - nbx
        dy = ny + acc * sn - nby
        if hyp(dx, dy) < 0.95 * kd:
            dash(P, cmd_kind, cmd_val, i, power)
            return
    k = min(c, h)
    turn_or_dash_to(P, pos, vel, ang, cmd_kind, cmd_val, i, path[k, 0], path[k, 1], k)


@kernel
def get_open(P: np.ndarray, pos: np.ndarray, vel: np.ndarray, ang: np.ndarray, targets: np.ndarray,
             cmd_kind: np.ndarray, cmd_val: np.ndarray, i: int) -> None:
    """GetOpen: go to the keeper's GetOpen point; within getopen_buffer of it, face the ball."""
    n = pos.shape[0] - 1
    x = targets[i, 0]
    y = targets[i, 1]
    if hyp(pos[i, 0] - x, pos[i, 1] - y) < P[P_GETOPEN_BUFFER]:
        turn_to_point(P, pos, vel, ang, cmd_kind, cmd_val, i, pos[n, 0], pos[n, 1])
    else:
        move_to(P, pos, vel, ang, cmd_kind, cmd_val, i, x, y, P[P_WHEN_TO_TURN_ANGLE], 0.0)


# -- kicking primitives ---------------------------------------------------------------

@kernel
def kick_vector(P: np.ndarray, pos: np.ndarray, ang: np.ndarray, kick_acc: np.ndarray, i: int,
                ax: float, ay: float, rate: float) -> None:
    """Kick so that the ball's velocity changes by (ax, ay), power capped."""
    power = hyp(ax, ay) / rate
    kick(P, pos, ang, kick_acc, i, power, math.atan2(ay, ax) * RAD - ang[i])


@kernel
def freeze_ball(P: np.ndarray, pos: np.ndarray, vel: np.ndarray, ang: np.ndarray, kick_acc: np.ndarray,
                i: int) -> None:
    """Stop the ball dead (kick against its velocity)."""
    n = pos.shape[0] - 1
    rate = kick_rate(P, pos, ang, i)
    if rate > 0.0:
        kick_vector(P, pos, ang, kick_acc, i, -vel[n, 0], -vel[n, 1], rate)


@kernel
def kick_close_to_body(P: np.ndarray, pos: np.ndarray, vel: np.ndarray, ang: np.ndarray,
                       kick_acc: np.ndarray, i: int, a_rel: float, ratio: float) -> None:
    """Kick the ball to ``a_rel`` degrees (relative to the body) close to the body next cycle."""
    n = pos.shape[0] - 1
    rate = kick_rate(P, pos, ang, i)
    if rate <= 0.0:
        return
    dist = P[P_PLAYER_SIZE] + P[P_BALL_SIZE] + P[P_KICKABLE_MARGIN] * ratio
    a = (ang[i] + a_rel) * DEG
    tx = pos[i, 0] + vel[i, 0] + dist * math.cos(a)
    ty = pos[i, 1] + vel[i, 1] + dist * math.sin(a)
    sx = tx - pos[n, 0] - vel[n, 0]
    sy = ty - pos[n, 1] - vel[n, 1]
    power = hyp(sx, sy) / rate
    if power > P[P_MAX_POWER] and hyp(vel[n, 0], vel[n, 1]) > 0.1:
        kick_vector(P, pos, ang, kick_acc, i, -vel[n, 0], -vel[n, 1], rate)
        return
    kick(P, pos, ang, kick_acc, i, min(power, P[P_MAX_POWER]), math.atan2(sy, sx) * RAD - ang[i])


@kernel
def accelerate_ball_to(P: np.ndarray, pos: np.ndarray, vel: np.ndarray, ang: np.ndarray,
                       kick_acc: np.ndarray, i: int, vdx: float, vdy: float, rate: float) -> None:
    """accelerateBallToVelocity: reach (vdx, vdy), or full power along its direction."""
    n = pos.shape[0] - 1
    ax = vdx - vel[n, 0]
    ay = vdy - vel[n, 1]
    amag = hyp(ax, ay)
    if amag < P[P_BALL_ACCEL_MAX] and amag / rate <= P[P_MAX_POWER]:
        kick(P, pos, ang, kick_acc, i, amag / rate, math.atan2(ay, ax) * RAD - ang[i])
        return
    speed = rate * P[P_MAX_POWER]
    d = math.atan2(vdy, vdx)
    # component of the ball velocity perpendicular to the desired direction
    perp = -vel[n, 0] * math.sin(d) + vel[n, 1] * math.cos(d)
    q = max(-1.0, min(1.0, perp / speed)) if speed > 0 else 0.0
    a = d * RAD - math.asin(q) * RAD
    kick(P, pos, ang, kick_acc, i, P[P_MAX_POWER], a - ang[i])


@kernel
def kick_to(P: np.ndarray, pos: np.ndarray, vel: np.ndarray, ang: np.ndarray, kick_acc: np.ndarray, i: int,
            x: float, y: float, end_speed: float, opp_dist: float) -> None:
    """kickTo: pass the ball to (x, y) so that it arrives with ``end_speed`` m/cycle."""
    n = pos.shape[0] - 1
    rate = kick_rate(P, pos, ang, i)
    if rate <= 0.0:
        return
    tx = x - pos[n, 0]
    ty = y - pos[n, 1]
    dist = hyp(tx, ty)
    d = math.atan2(ty, tx)
    v0 = kick_speed_to_travel(dist, end_speed, P[P_BALL_DECAY])
    vdx = v0 * math.cos(d)
    vdy = v0 * math.sin(d)
    bvx = vel[n, 0]
    bvy = vel[n, 1]
    if v0 > P[P_BALL_SPEED_MAX]:
        speed = rate * P[P_MAX_POWER]
        perp = -bvx * math.sin(d) + bvy * math.cos(d)
        q = max(-1.0, min(1.0, perp / speed))
        a = d - math.asin(q)
        pred = hyp(bvx + speed * math.cos(a), bvy + speed * math.sin(a))
        if pred > P[P_WHEN_TO_KICK] * P[P_BALL_ACCEL_MAX]:
            accelerate_ball_to(P, pos, vel, ang, kick_acc, i, vdx, vdy, rate)
        elif rate > P[P_WHEN_TO_KICK] * P[P_KICK_POWER_RATE]:
            freeze_ball(P, pos, vel, ang, kick_acc, i)
        else:
            kick_close_to_body(P, pos, vel, ang, kick_acc, i, 0.0, 0.0)
        return
    power = hyp(vdx - bvx, vdy - bvy) / rate
    if (power <= P[P_PASS_POWER_LIMIT] * P[P_MAX_POWER]
            or (opp_dist < P[P_PASS_OPP_DISTANCE] and power <= P[P_PASS_POWER_LIMIT_OPP] * P[P_MAX_POWER])):
        accelerate_ball_to(P, pos, vel, ang, kick_acc, i, vdx, vdy, rate)
    else:
        kick_close_to_body(P, pos, vel, ang, kick_acc, i, 0.0, 0.0)


# -- keeper and taker skills ----------------------------------------------------------

@kernel
def hold_ball(P: np.ndarray, pos: np.ndarray, vel: np.ndarray, ang: np.ndarray, bdist: np.ndarray,
              cmd_kind: np.ndarray, cmd_val: np.ndarray, kick_acc: np.ndarray, i: int, ratio: float) -> None:
    """HoldBall: keep the ball close, shielded from the closest opponent within hold_opp_distance."""
    nk = int(P[P_N_KEEPERS])
    n = pos.shape[0] - 1
    lo = nk if i < nk else 0
    hi = n if i < nk else nk
    j = lo
    for o in range(lo + 1, hi):
        if bdist[o] < bdist[j]:
            j = o
    a_rel = 0.0  # relative to the body
    if bdist[j] < P[P_HOLD_OPP_DISTANCE]:
        g = math.atan2(pos[i, 1] - pos[j, 1], pos[i, 0] - pos[j, 0]) * RAD
        side = normalize_angle(ang[j] - g)
        sign = -1.0 if side > 0 else 1.0  # -sign(side), with UvA's sign(0) = -1
        a_rel = normalize_angle(g + sign * P[P_HOLD_SHIELD_ANGLE] - ang[i])
    dist = P[P_PLAYER_SIZE] + P[P_BALL_SIZE] + P[P_KICKABLE_MARGIN] * ratio
    a = (ang[i] + a_rel) * DEG
    if hyp(pos[n, 0] - (pos[i, 0] + dist * math.cos(a)),
                  pos[n, 1] - (pos[i, 1] + dist * math.sin(a))) < P[P_HOLD_SPOT_TOLERANCE]:
        nbx = pos[n, 0] + vel[n, 0]
        nby = pos[n, 1] + vel[n, 1]
        nx = pos[i, 0] + vel[i, 0]
        ny = pos[i, 1] + vel[i, 1]
        if hyp(nbx - nx, nby - ny) < 0.85 * P[P_KICKABLE_DISTANCE]:
            # the ball stays: turn toward the shielding direction, keep it still
            turn_to_point(P, pos, vel, ang, cmd_kind, cmd_val, i, pos[i, 0] + math.cos(a), pos[i, 1] + math.sin(a))
            return
    kick_close_to_body(P, pos, vel, ang, kick_acc, i, a_rel, ratio)


@kernel
def pass_ball(P: np.ndarray, S: np.ndarray, pos: np.ndarray, vel: np.ndarray, ang: np.ndarray,
              bdist: np.ndarray, tsort: np.ndarray, kick_acc: np.ndarray, i: int, target: int) -> None:
    """PassBall: kick toward keeper ``target``'s position (pass_end_speed on arrival)."""
    j = tsort[0]  # the taker closest to the ball
    kick_to(P, pos, vel, ang, kick_acc, i, pos[target, 0], pos[target, 1], P[P_PASS_END_SPEED], bdist[j])


@kernel(entry=True)
def pass_lane_counts(P: np.ndarray, pos: np.ndarray, holder: int, counts: np.ndarray) -> None:
    """Takers in the pass cone from keeper ``holder`` to each keeper (0 for itself)
    (WorldModel::getNrInSetInCone from posFrom = the holder's position)."""
    nk = int(P[P_N_KEEPERS])
    nt = int(P[P_N_TAKERS])
    fx = pos[holder, 0]
    fy = pos[holder, 1]
    half = P[P_CONE_HALF]
    seen = local_array((nt, 2), np.float64)  # each taker seen from the holder: its direction and distance
    for t in range(nt):
        tx = pos[nk + t, 0] - fx
        ty = pos[nk + t, 1] - fy
        seen[t, 0] = math.atan2(ty, tx)
        seen[t, 1] = hyp(tx, ty)
    for k in range(nk):
        cnt = 0
        if k != holder:
            kx = pos[k, 0] - fx
            ky = pos[k, 1] - fy
            length = hyp(kx, ky)
            phi = math.atan2(ky, kx)
            for t in range(nt):
                r = seen[t, 1]
                d = abs(mod_two_pi(phi - seen[t, 0] + math.pi) - math.pi)
                if 0.0 < r < length and d < half:
                    cnt += 1
        counts[k] = cnt


@kernel(entry=True)
def most_open_keeper(P: np.ndarray, pos: np.ndarray, holder: int) -> int:
    """The keeper the marking takers mark (mark_rule): "framework" (markMostOpenOpponent: over
    all keepers in number order, the holder's own empty lane included, the first with the fewest
    takers in its pass cone) or "most-open" (the keeper other than the holder with the fewest,
    ties to the lowest number)."""
    nk = int(P[P_N_KEEPERS])
    counts = local_array(nk, np.int64)
    pass_lane_counts(P, pos, holder, counts)
    skip_holder = P[P_MARK_MOST_OPEN] == 1.0
    best = -1
    for k in range(nk):
        if skip_holder and k == holder:
            continue
        if best < 0 or counts[k] < counts[best]:
            best = k
    return best


@kernel(entry=True)
def marking_point(P: np.ndarray, pos: np.ndarray, keeper: int) -> tuple[float, float]:
    """getMarkingPosition(MARK_BALL): ``mark_distance`` from the keeper, moved by
    ``mark_x_shift`` along x, toward the ball (beyond the ball when it is nearer)."""
    n = pos.shape[0] - 1
    kx = pos[keeper, 0] + P[P_MARK_X_SHIFT]
    ky = pos[keeper, 1]
    dx = pos[n, 0] - kx
    dy = pos[n, 1] - ky
    d = hyp(dx, dy)
    if d == 0.0:
        return kx, ky
    return kx + dx / d * P[P_MARK_DISTANCE], ky + dy / d * P[P_MARK_DISTANCE]


@kernel
def mark(P: np.ndarray, pos: np.ndarray, vel: np.ndarray, ang: np.ndarray, cmd_kind: np.ndarray,
         cmd_val: np.ndarray, i: int, keeper: int) -> None:
    """BasicPlayer::mark(keeper, mark_distance, MARK_BALL) for taker ``i``: stand mark_distance
    from the keeper (moved mark_x_shift along x first) toward the ball; near that point, face
    mark_face_angle off the keeper, on the ball's side."""
    n = pos.shape[0] - 1
    mx, my = marking_point(P, pos, keeper)
    px = pos[i, 0]
    py = pos[i, 1]
    if hyp(mx - px, my - py) < P[P_MARK_NEAR_DISTANCE]:
        ang_opp = math.atan2(pos[keeper, 1] - py, pos[keeper, 0] - px) * RAD
        ang_ball = math.atan2(pos[n, 1] - py, pos[n, 0] - px) * RAD
        # isAngInInterval(angBall, angOpp, angOpp + 180): the ball lies counter-clockwise of the keeper
        rel = normalize_angle(ang_ball - ang_opp)
        face = P[P_MARK_FACE_ANGLE] if 0.0 < rel < 180.0 else -P[P_MARK_FACE_ANGLE]
        a = (ang_opp + face) * DEG
        turn_to_point(P, pos, vel, ang, cmd_kind, cmd_val, i,
                      pos[i, 0] + vel[i, 0] + math.cos(a), pos[i, 1] + vel[i, 1] + math.sin(a))
    else:
        move_to(P, pos, vel, ang, cmd_kind, cmd_val, i, mx, my, P[P_MARK_TURN_ANGLE], 3.0)


@kernel
def taker(P: np.ndarray, S: np.ndarray, dash_table: np.ndarray, pos: np.ndarray, vel: np.ndarray,
          ang: np.ndarray, bdist: np.ndarray, kickable: np.ndarray, path: np.ndarray, cyc: np.ndarray,
          tsort: np.ndarray, cmd_kind: np.ndarray, cmd_val: np.ndarray, kick_acc: np.ndarray, i: int) -> None:
    """The takers' fixed policy (KeepawayPlayer::taker): the closest taker with the ball holds
    it; beyond the two closest to the ball, takers mark; a taker whose mate has the ball turns
    to it; the others intercept."""
    nk = int(P[P_N_KEEPERS])
    nt = int(P[P_N_TAKERS])
    if kickable[i] and tsort[0] == i:
        hold_ball(P, pos, vel, ang, bdist, cmd_kind, cmd_val, kick_acc, i, P[P_TAKER_HOLD_RATIO])
        return
    if nt > 2 and i != tsort[0] and i != tsort[1]:
        mark(P, pos, vel, ang, cmd_kind, cmd_val, i, S[S_MARK])
        return
    closest = S[S_CLOSEST]
    n = pos.shape[0] - 1
    if closest >= nk and closest != i and kickable[closest]:
        turn_to_point(P, pos, vel, ang, cmd_kind, cmd_val, i, pos[n, 0], pos[n, 1])
        return
    intercept(P, S, dash_table, pos, vel, ang, kickable, path, cyc, cmd_kind, cmd_val, i)
