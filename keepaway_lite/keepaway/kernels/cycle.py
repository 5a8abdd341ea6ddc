"""One Keepaway cycle as kernels: who decides, what everyone does, the referee.

A cycle of :class:`~keepaway_lite.keepaway.env.KeepawayEnv` is

1. :func:`observe`: the keepers that decide this cycle (the ball is kickable for
   them and they are not following through with a multi-kick pass), each one's
   state variables, and whether it is its first decision of the episode or the
   seconds since its previous one (its SMDP reward);
2. the deciders' agents choose (in Python, or in the compiled team's kernels);
3. :func:`act`: the ball holders hold or pass, the other keepers intercept or get
   open, the takers play their fixed policy, and the motion model computes every
   body's velocity (:func:`~keepaway_lite.keepaway.kernels.physics.velocities_before_step`);
4. pymunk moves the bodies;
5. :func:`after`: the decay and the push-apart, the next cycle's shared analysis,
   and the referee (ball out, then the turnover counter as it stood, then its
   update), which may end the episode.

The arrays are those of :mod:`~keepaway_lite.keepaway.kernels.physics` and
:mod:`~keepaway_lite.keepaway.kernels.skills` plus ``E`` (N_keepers, E_COLUMNS),
each keeper's decision bookkeeping, and the deciders' outputs ``deciders``,
``first``, ``reward`` (s) and ``svec`` (N_keepers, n_vars).
"""
from __future__ import annotations

import numpy as np

from keepaway_lite._jit import kernel, local_array
from keepaway_lite.keepaway.kernels.features import keeper_state, teammates_by_distance
from keepaway_lite.keepaway.kernels.layout import (
    E_DECISIONS,
    E_LAST_ACTION,
    E_LAST_CYCLE,
    E_LAST_DECISION,
    E_STARTED,
    ENDED_OUT,
    ENDED_TURNOVER,
    P_KEEPER_HOLD_RATIO,
    P_LENGTH,
    P_N_KEEPERS,
    P_N_TAKERS,
    P_PER_SECOND,
    P_TURNOVER_CYCLES,
    P_WIDTH,
    S_ATTENTION,
    S_CYCLE,
    S_DONE,
    S_ENDED_BY,
    S_FASTEST,
    S_N_PAIRS,
    S_NOISE_END,
    S_NOISE_POS,
    S_PASS_FROM,
    S_PASS_TARGET,
    S_TAKE_TIME,
)
from keepaway_lite.keepaway.kernels.physics import (
    after_step,
    clear_commands,
    velocities_before_step,
)
from keepaway_lite.keepaway.kernels.skills import (
    analyse,
    get_open,
    hold_ball,
    intercept,
    pass_ball,
    taker,
)


@kernel
def update_take_time(take_time: int, keeper_in_range: bool, taker_in_range: bool) -> int:
    """The referee's turnover counter after one cycle (rcssserver KeepawayRef): +1 when any
    taker is within kickable distance of the ball, 0 when only keepers are, else unchanged."""
    if taker_in_range:
        return take_time + 1
    if keeper_in_range:
        return 0
    return take_time


@kernel
def ball_in_region(x: float, y: float, length: float, width: float) -> bool:
    """Whether the ball's centre (x, y) is strictly inside |x| < L/2, |y| < W/2."""
    return abs(x) < length / 2.0 and abs(y) < width / 2.0


@kernel
def following_through(S: np.ndarray, E: np.ndarray, i: int) -> bool:
    """Whether keeper ``i`` repeats last cycle's pass (a pass that takes several kicks)."""
    return E[i, E_LAST_ACTION] > 0 and E[i, E_LAST_CYCLE] == S[S_CYCLE] - 1


@kernel(entry=True)
def observe(P: np.ndarray, S: np.ndarray, E: np.ndarray, pos: np.ndarray, kickable: np.ndarray,
            deciders: np.ndarray, first: np.ndarray, reward: np.ndarray, svec: np.ndarray) -> int:
    """The keepers deciding this cycle, in number order, into ``deciders``; returns how many.

    A pass in flight is forgotten once a player other than the passer can kick the ball.
    Each decider's state variables go into ``svec[i]``; ``first[i]`` says whether this is its
    first decision of the episode, else ``reward[i]`` holds the seconds since its previous
    one; its decision count and last decision cycle are updated.
    """
    nk = int(P[P_N_KEEPERS])
    nt = int(P[P_N_TAKERS])
    n = nk + nt
    pf = S[S_PASS_FROM]
    if S[S_PASS_TARGET] >= 0:
        for j in range(n):
            if j != pf and kickable[j]:
                S[S_PASS_TARGET] = -1
                S[S_PASS_FROM] = -1
                break
    cycle = S[S_CYCLE]
    m = 0
    for i in range(nk):
        if not kickable[i] or following_through(S, E, i):
            continue
        keeper_state(pos, nk, nt, i, svec[i])
        first[i] = E[i, E_STARTED] == 0
        reward[i] = (cycle - E[i, E_LAST_DECISION]) / P[P_PER_SECOND]
        E[i, E_STARTED] = 1
        E[i, E_DECISIONS] += 1
        E[i, E_LAST_DECISION] = cycle
        deciders[m] = i
        m += 1
    return m


@kernel(entry=True)
def act(P: np.ndarray, S: np.ndarray, E: np.ndarray, dash_table: np.ndarray, pos: np.ndarray,
        vel: np.ndarray, ang: np.ndarray, bdist: np.ndarray, kickable: np.ndarray, path: np.ndarray,
        cyc: np.ndarray, targets: np.ndarray, tsort: np.ndarray, actions: np.ndarray,
        cmd_kind: np.ndarray, cmd_val: np.ndarray, kick_acc: np.ndarray, noise: np.ndarray,
        xv: np.ndarray, last_speed: np.ndarray) -> None:
    """Everyone's commands for this cycle, then every body's position and new velocity into
    ``xv`` (N + 1, 4: x, y, vx, vy), the record pymunk takes.

    A keeper that can kick the ball plays ``actions[i]`` (0 hold, k pass to its k-th closest
    teammate), or repeats its pass while following through; the fastest other keeper
    intercepts, the rest get open; then the takers.
    """
    nk = int(P[P_N_KEEPERS])
    nt = int(P[P_N_TAKERS])
    n = nk + nt
    clear_commands(cmd_kind, cmd_val, kick_acc)
    order = local_array(nk - 1, np.int64)
    cycle = S[S_CYCLE]
    for i in range(nk):
        if kickable[i]:
            a = E[i, E_LAST_ACTION] if following_through(S, E, i) else actions[i]
            E[i, E_LAST_ACTION] = a
            E[i, E_LAST_CYCLE] = cycle
            if a == 0:
                if S[S_PASS_FROM] == i:
                    S[S_PASS_TARGET] = -1
                    S[S_PASS_FROM] = -1
                hold_ball(P, pos, vel, ang, bdist, cmd_kind, cmd_val, kick_acc, i, P[P_KEEPER_HOLD_RATIO])
            else:
                teammates_by_distance(pos, nk, i, order)
                target = order[a - 1]
                S[S_PASS_FROM] = i
                S[S_PASS_TARGET] = target
                pass_ball(P, S, pos, vel, ang, bdist, tsort, kick_acc, i, target)
        elif i == S[S_FASTEST]:
            intercept(P, S, dash_table, pos, vel, ang, kickable, path, cyc, cmd_kind, cmd_val, i)
        else:
            get_open(P, pos, vel, ang, targets, cmd_kind, cmd_val, i)
    for j in range(nk, n):
        taker(P, S, dash_table, pos, vel, ang, bdist, kickable, path, cyc, tsort, cmd_kind, cmd_val, kick_acc, j)
    vnew = local_array((n + 1, 2), np.float64)
    velocities_before_step(P, S, vel, ang, cmd_kind, cmd_val, kick_acc, noise, vnew, last_speed)
    for i in range(n + 1):
        xv[i, 0] = pos[i, 0]
        xv[i, 1] = pos[i, 1]
        xv[i, 2] = vnew[i, 0]
        xv[i, 3] = vnew[i, 1]
    S[S_N_PAIRS] = 0


@kernel(entry=True)
def after(P: np.ndarray, S: np.ndarray, dash_table: np.ndarray, gx: np.ndarray, gy: np.ndarray,
          moved: np.ndarray, pos: np.ndarray, vel: np.ndarray, ang: np.ndarray, xv: np.ndarray,
          contacts: np.ndarray, body_ids: np.ndarray, noise: np.ndarray, bdist: np.ndarray, kickable: np.ndarray, path: np.ndarray,
          cyc: np.ndarray, targets: np.ndarray, tsort: np.ndarray) -> bool:
    """After pymunk moved the bodies to ``moved``: the decay and push-apart, the next cycle's
    analysis, and the referee. Returns True when the episode is over (``S[S_ENDED_BY]`` says
    how). ``S[S_ATTENTION]`` is set when the noise buffer runs low (the caller refills it).
    Bodies pushed apart need nothing more: the next cycle hands pymunk every position."""
    nk = int(P[P_N_KEEPERS])
    n = pos.shape[0] - 1
    vnew = local_array((n + 1, 2), np.float64)
    for i in range(n + 1):
        vnew[i, 0] = xv[i, 2]
        vnew[i, 1] = xv[i, 3]
    after_step(P, S, moved, pos, vel, vnew, contacts, body_ids, noise)
    S[S_CYCLE] += 1
    analyse(P, S, dash_table, gx, gy, pos, vel, ang, bdist, kickable, path, cyc, targets, tsort)
    S[S_ATTENTION] = 1 if S[S_NOISE_POS] > S[S_NOISE_END] else 0
    if not ball_in_region(pos[n, 0], pos[n, 1], P[P_LENGTH], P[P_WIDTH]):
        finish(S, ENDED_OUT)
    elif S[S_TAKE_TIME] >= P[P_TURNOVER_CYCLES]:
        finish(S, ENDED_TURNOVER)
    else:
        keeper = False
        taker_in = False
        for i in range(n):
            if kickable[i]:
                if i < nk:
                    keeper = True
                else:
                    taker_in = True
        S[S_TAKE_TIME] = update_take_time(S[S_TAKE_TIME], keeper, taker_in)
    return S[S_DONE] == 1


@kernel
def finish(S: np.ndarray, how: int) -> None:
    """End the episode (``how``: ENDED_OUT or ENDED_TURNOVER); a pass in flight is forgotten."""
    S[S_DONE] = 1
    S[S_ENDED_BY] = how
    S[S_PASS_FROM] = -1
    S[S_PASS_TARGET] = -1


@kernel(entry=True)
def after_and_observe(P: np.ndarray, S: np.ndarray, dash_table: np.ndarray, gx: np.ndarray, gy: np.ndarray,
                      moved: np.ndarray, pos: np.ndarray, vel: np.ndarray, ang: np.ndarray, xv: np.ndarray,
                      contacts: np.ndarray, body_ids: np.ndarray, noise: np.ndarray, bdist: np.ndarray, kickable: np.ndarray,
                      path: np.ndarray, cyc: np.ndarray, targets: np.ndarray, tsort: np.ndarray, E: np.ndarray,
                      deciders: np.ndarray, first: np.ndarray, reward: np.ndarray, svec: np.ndarray) -> int:
    """:func:`after`, then, if the episode goes on, the next cycle's :func:`observe` (nothing
    moves in between, so it is the same as observing at the start of that cycle): returns -1
    when the episode is over, else the number of next cycle's deciders. One call a cycle."""
    if after(P, S, dash_table, gx, gy, moved, pos, vel, ang, xv, contacts, body_ids, noise, bdist, kickable, path, cyc,
             targets, tsort):
        return -1
    return observe(P, S, E, pos, kickable, deciders, first, reward, svec)


#: What :func:`~keepaway_lite.keepaway.kernels.run.play_run` returns: why it handed back to its caller.
PLAY_OVER = 0        # the episode is over
PLAY_DECIDE = 1      # keepers decide and their agents are Python objects: the caller asks them
PLAY_TEAM = 2        # the compiled team needs its caller (a buffer to refill)
PLAY_NOISE = 3       # the noise buffer runs low
PLAY_LIMIT = 4       # max_cycles went by without an end
PLAY_FULL = 5        # pymunk's contact buffer is nearly full (never, with the capacity it is given)
