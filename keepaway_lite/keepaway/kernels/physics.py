"""The rcssserver 9.x motion model as kernels (see :mod:`keepaway_lite.keepaway.physics`).

Arrays: ``pos`` and ``vel`` are (N + 1, 2), players 0..N-1 then the ball, m and
m/cycle (``vel`` after the decay of the last cycle); ``ang`` (N,) the body
directions, degrees in (-180, 180]; a player's command of the cycle is
``cmd_kind[i]`` (CMD_NONE / CMD_DASH / CMD_TURN) with ``cmd_val[i]`` its power or
moment; ``kick`` (2,) the ball acceleration the cycle's kicks add up to. ``noise``
is a buffer of uniforms in [-1, 1) drawn by the caller's Generator, read from
``S[S_NOISE_POS]`` on.

One cycle: :func:`velocities_before_step` (steps 1-3: accelerate, clip, noise;
turns), then pymunk moves every body by its velocity and reports the overlaps,
then :func:`after_step` (step 5, the decay, and step 6, the push-apart).
"""
from __future__ import annotations

import math

import numpy as np

from keepaway_lite._jit import kernel, local_array
from keepaway_lite.keepaway.kernels.layout import (
    CMD_DASH,
    CMD_NONE,
    CMD_TURN,
    P_BALL_ACCEL_MAX,
    P_BALL_DECAY,
    P_BALL_RAND,
    P_BALL_SIZE,
    P_BALL_SPEED_MAX,
    P_COLLISION_FACTOR,
    P_DASH_POWER_RATE,
    P_INERTIA_MOMENT,
    P_KICK_POWER_RATE,
    P_KICKABLE_DISTANCE,
    P_KICKABLE_MARGIN,
    P_MAX_MOMENT,
    P_MAX_POWER,
    P_PLAYER_ACCEL_MAX,
    P_PLAYER_DECAY,
    P_PLAYER_RAND,
    P_PLAYER_SIZE,
    P_PLAYER_SPEED_MAX,
    S_COLLISIONS,
    S_N_PAIRS,
    S_NOISE_POS,
)

DEG = math.pi / 180.0
RAD = 180.0 / math.pi


@kernel
def stable_order(values: np.ndarray, first: int, n: int, out: np.ndarray) -> None:
    """The indices ``first`` to ``first + n - 1`` of ``values`` in increasing order of their
    values, equal values in index order, into ``out[:n]``: ``first + np.argsort(values[first:first
    + n], kind="stable")``, by insertion (a handful of players; no NaN)."""
    for m in range(n):
        v = values[first + m]
        k = m
        while k > 0 and values[out[k - 1]] > v:
            out[k] = out[k - 1]
            k -= 1
        out[k] = first + m


@kernel
def hyp(x: float, y: float) -> float:
    """sqrt(x^2 + y^2): the length of (x, y), rounded the same way in both engines (Python's
    math.hypot and the C library's can differ in the last bit)."""
    return math.sqrt(x * x + y * y)


@kernel
def mod_two_pi(x: float) -> float:
    """Python's ``x % (2 pi)``, bit for bit, without a call of the C library's ``fmod`` for
    ``-2 pi <= x < 4 pi`` (the differences of two angles from atan2, shifted by pi, lie there).

    For a divisor y > 0 Python computes ``fmod(x, y)`` (exact), adds y to a negative result and
    gives +0.0 for a zero one. In that range ``fmod`` is x itself (0 < x < y), x - y (y <= x < 2y,
    exact by Sterbenz's lemma, as fmod is), or x before y is added (-y <= x < 0): the same numbers.
    Anything else (zeros, nan, other ranges) goes to ``%``."""
    two_pi = 2.0 * math.pi
    if 0.0 < x < two_pi:
        return x
    if two_pi <= x < 2.0 * two_pi:
        return x - two_pi
    if -two_pi <= x < 0.0:
        return x + two_pi
    return x % two_pi


@kernel
def normalize_angle(a: float) -> float:
    """An angle in degrees mapped to (-180, 180]."""
    while a > 180.0:
        a -= 360.0
    while a <= -180.0:
        a += 360.0
    return a


@kernel
def kick_power_rate(P: np.ndarray, dist: float, dir_diff: float) -> float:
    """Effective kick power rate for a ball at centre distance ``dist`` (m) and absolute angle
    ``dir_diff`` (degrees) from the body: ``kick_power_rate * (1 - 0.25 dir_diff/180 - 0.25
    gap/kickable_margin)``, gap = dist - player_size - ball_size; 0 when not kickable."""
    if dist > P[P_KICKABLE_DISTANCE]:
        return 0.0
    gap = max(0.0, dist - P[P_PLAYER_SIZE] - P[P_BALL_SIZE])
    return P[P_KICK_POWER_RATE] * (1.0 - 0.25 * abs(dir_diff) / 180.0 - 0.25 * gap / P[P_KICKABLE_MARGIN])


@kernel(entry=True)
def kick_rate(P: np.ndarray, pos: np.ndarray, ang: np.ndarray, i: int) -> float:
    """Effective kick power rate of player ``i`` now (0 when the ball is not kickable)."""
    n = ang.shape[0]
    dx = pos[n, 0] - pos[i, 0]
    dy = pos[n, 1] - pos[i, 1]
    d = hyp(dx, dy)
    if d > P[P_KICKABLE_DISTANCE]:
        return 0.0
    diff = normalize_angle(math.atan2(dy, dx) / DEG - ang[i]) if d > 0 else 0.0
    return kick_power_rate(P, d, diff)


@kernel(entry=True)
def dash(P: np.ndarray, cmd_kind: np.ndarray, cmd_val: np.ndarray, i: int, power: float) -> None:
    """Player ``i`` dashes with ``power`` (clipped to +-max_power) along its body this cycle."""
    p = P[P_MAX_POWER]
    cmd_kind[i] = CMD_DASH
    cmd_val[i] = p if power > p else (-p if power < -p else power)


@kernel(entry=True)
def turn(cmd_kind: np.ndarray, cmd_val: np.ndarray, i: int, moment: float) -> None:
    """Player ``i`` turns by ``moment`` degrees (before inertia and noise) this cycle."""
    cmd_kind[i] = CMD_TURN
    cmd_val[i] = moment


@kernel(entry=True)
def kick(P: np.ndarray, pos: np.ndarray, ang: np.ndarray, kick_acc: np.ndarray, i: int,
         power: float, direction: float) -> bool:
    """Player ``i`` kicks with ``power`` toward ``direction`` degrees relative to its body;
    False (and nothing) when the ball is not kickable. Kicks of one cycle add up."""
    rate = kick_rate(P, pos, ang, i)
    if rate <= 0.0:
        return False
    p = P[P_MAX_POWER]
    power = p if power > p else (-p if power < -p else power)
    a = (ang[i] + direction) * DEG
    acc = power * rate
    kick_acc[0] += acc * math.cos(a)
    kick_acc[1] += acc * math.sin(a)
    return True


@kernel(entry=True)
def clear_commands(cmd_kind: np.ndarray, cmd_val: np.ndarray, kick_acc: np.ndarray) -> None:
    """Forget the commands of the cycle."""
    for i in range(cmd_kind.shape[0]):
        cmd_kind[i] = CMD_NONE
        cmd_val[i] = 0.0
    kick_acc[0] = 0.0
    kick_acc[1] = 0.0


@kernel(entry=True)
def velocities_before_step(P: np.ndarray, S: np.ndarray, vel: np.ndarray, ang: np.ndarray,
                           cmd_kind: np.ndarray, cmd_val: np.ndarray, kick_acc: np.ndarray,
                           noise: np.ndarray, vnew: np.ndarray, last_speed: np.ndarray) -> None:
    """Steps 1-3 of the cycle: every body's velocity for pymunk to move it by, into ``vnew``.

    Players: a turn changes the body direction at once (``moment (1 + rand u) / (1 + inertia
    |v|)``, one noise draw); a dash adds ``power * dash_power_rate`` (clipped to the accel
    limit) along the body; the speed is clipped; noise ``rand |v| u`` on each axis (two
    draws, when moving). The ball: the kicks (clipped to ball_accel_max), the speed limit,
    its noise. ``last_speed`` gets each player's speed after the noise, m/cycle.
    """
    n = ang.shape[0]
    j = S[S_NOISE_POS]
    rate = P[P_DASH_POWER_RATE]
    amax = P[P_PLAYER_ACCEL_MAX]
    smax = P[P_PLAYER_SPEED_MAX]
    prand = P[P_PLAYER_RAND]
    inertia = P[P_INERTIA_MOMENT]
    mmax = P[P_MAX_MOMENT]
    for i in range(n):
        x = vel[i, 0]
        y = vel[i, 1]
        if cmd_kind[i] == CMD_TURN:
            t = cmd_val[i]
            m = mmax if t > mmax else (-mmax if t < -mmax else t)
            a = ang[i] + m * (1.0 + prand * noise[j]) / (1.0 + inertia * hyp(x, y))
            j += 1
            ang[i] = normalize_angle(a)
        elif cmd_kind[i] == CMD_DASH and cmd_val[i] != 0.0:
            acc = cmd_val[i] * rate
            if acc > amax:
                acc = amax
            elif acc < -amax:
                acc = -amax
            a = ang[i] * DEG
            x += acc * math.cos(a)
            y += acc * math.sin(a)
        s = hyp(x, y)
        if s > smax:
            x *= smax / s
            y *= smax / s
            s = smax
        if s > 0.0:
            r = prand * s
            x += r * noise[j]
            y += r * noise[j + 1]
            j += 2
            s = hyp(x, y)
        last_speed[i] = s
        vnew[i, 0] = x
        vnew[i, 1] = y
    x = vel[n, 0]
    y = vel[n, 1]
    kx = kick_acc[0]
    ky = kick_acc[1]
    bam = P[P_BALL_ACCEL_MAX]
    if kx != 0.0 or ky != 0.0:
        k = hyp(kx, ky)
        if k > bam:
            kx *= bam / k
            ky *= bam / k
        x += kx
        y += ky
    s = hyp(x, y)
    bsm = P[P_BALL_SPEED_MAX]
    if s > bsm:
        x *= bsm / s
        y *= bsm / s
        s = bsm
    if s > 0.0:
        r = P[P_BALL_RAND] * s
        x += r * noise[j]
        y += r * noise[j + 1]
        j += 2
    vnew[n, 0] = x
    vnew[n, 1] = y
    S[S_NOISE_POS] = j


@kernel
def body_index(body_ids: np.ndarray, body_id: int) -> int:
    """The index of the body whose pymunk id is ``body_id``."""
    for i in range(body_ids.shape[0]):
        if body_ids[i] == body_id:
            return i
    return -1


@kernel(entry=True)
def after_step(P: np.ndarray, S: np.ndarray, moved: np.ndarray, pos: np.ndarray, vel: np.ndarray,
               vnew: np.ndarray, contacts: np.ndarray, body_ids: np.ndarray, noise: np.ndarray) -> int:
    """Steps 5-6, after pymunk moved the bodies to ``moved`` (N + 1, 2): positions into
    ``pos``, velocities decayed into ``vel``; then the overlapping pairs are pushed apart, in
    sorted order and once each, symmetrically about their midpoint until they touch, and the
    velocities of every body that was pushed are multiplied by ``collision_velocity_factor``.

    The overlaps are pymunk's: ``contacts`` holds ``S[S_N_PAIRS]`` records (body A's id, body
    B's id, contact points) as ``pymunk.batch`` reads them from the space's arbiters, and
    ``body_ids`` each body's id in body order; a record with no contact point is a pair that
    touched in an earlier step and no longer does. ``S[S_COLLISIONS]`` gets the number of
    overlapping pairs. Returns the number of bodies pushed.
    """
    n = pos.shape[0] - 1
    pd = P[P_PLAYER_DECAY]
    for i in range(n + 1):
        pos[i, 0] = moved[i, 0]
        pos[i, 1] = moved[i, 1]
    for i in range(n):
        vel[i, 0] = vnew[i, 0] * pd
        vel[i, 1] = vnew[i, 1] * pd
    vel[n, 0] = vnew[n, 0] * P[P_BALL_DECAY]
    vel[n, 1] = vnew[n, 1] * P[P_BALL_DECAY]
    records = S[S_N_PAIRS]
    keys = local_array(records, np.int64)
    m = 0
    for k in range(records):
        if contacts[3 * k + 2] == 0:
            continue
        a = body_index(body_ids, contacts[3 * k])
        b = body_index(body_ids, contacts[3 * k + 1])
        keys[m] = (a * (n + 1) + b) if a < b else (b * (n + 1) + a)
        m += 1
    S[S_COLLISIONS] = m
    if m == 0:
        return 0
    # the pairs, each as a < b, sorted (by insertion: a few contacts) and without repeats
    for k in range(1, m):
        key = keys[k]
        j = k
        while j > 0 and keys[j - 1] > key:
            keys[j] = keys[j - 1]
            j -= 1
        keys[j] = key
    hit = local_array(n + 1, np.bool_)
    hit[:] = False
    f = P[P_COLLISION_FACTOR]
    j = S[S_NOISE_POS]
    last = -1
    pushed = 0
    for k in range(m):
        if keys[k] == last:
            continue
        last = keys[k]
        a = keys[k] // (n + 1)
        b = keys[k] % (n + 1)
        r = (P[P_BALL_SIZE] if a == n else P[P_PLAYER_SIZE]) + (P[P_BALL_SIZE] if b == n else P[P_PLAYER_SIZE])
        dx = pos[a, 0] - pos[b, 0]
        dy = pos[a, 1] - pos[b, 1]
        d = hyp(dx, dy)
        if d >= r:
            continue  # separated by an earlier push
        mx = (pos[a, 0] + pos[b, 0]) / 2.0
        my = (pos[a, 1] + pos[b, 1]) / 2.0
        if d < 1e-9:
            t = math.pi * noise[j]
            j += 1
            ux = math.cos(t)
            uy = math.sin(t)
        else:
            ux = dx / d
            uy = dy / d
        h = r / 2.0 * 1.0001 + 1e-9
        pos[a, 0] = mx + ux * h
        pos[a, 1] = my + uy * h
        pos[b, 0] = mx - ux * h
        pos[b, 1] = my - uy * h
        hit[a] = True
        hit[b] = True
    S[S_NOISE_POS] = j
    for i in range(n + 1):
        if hit[i]:
            vel[i, 0] *= f
            vel[i, 1] *= f
            pushed += 1
    return pushed
