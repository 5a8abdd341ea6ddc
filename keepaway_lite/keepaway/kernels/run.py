"""Runs of episodes in one kernel call: the field laid out, the episode played, its end.

:meth:`KeepawayEnv.run_episodes <keepaway_lite.keepaway.env.KeepawayEnv.run_episodes>` plays
episodes that a learning trial plays one by one (``env.reset(seed=s)``, then
``env.run_episode(agents)``) with the compiled team deciding, and without coming back to Python
between them. The same episodes, to the last bit, because each part is the one-by-one path's:

- the field (:func:`start_field`): what ``reset(seed)`` and the start of ``run_episode`` do, from
  the first uniforms of the episode's Generator, drawn by the caller into a row of ``raw``: the
  players' body angles (``n`` draws, ``uniform(-180, 180)``), the start positions (``1 + 2 n``
  draws, ``KeepawayEnv.reset_positions``) and the first block of motion noise
  (``NOISE_BLOCK`` draws, ``uniform(-1, 1)``). ``uniform(a, b)`` is ``a + (b - a) u`` in numpy, so
  these are its numbers. A later block of noise is drawn by the caller from the same Generator;
- the cycles: the loop of :func:`play_run`, which also plays single episodes (``KeepawayEnv.run_episode``);
- the end: the terminal backups and PRQ's gains (:func:`~keepaway_lite.keepaway.kernels.learn.team_end`),
  then each keeper's episode record (:func:`~keepaway_lite.keepaway.kernels.learn.team_record`),
  which the caller turns into the agents' histories when the run is over.

The keepers' buffers of uniforms are not rewound between the episodes of a run (nobody else draws
from their Generators in between, so reading on is reading the same numbers); the caller rewinds
them once, at the end.

``run`` holds where the run stands (``RUN_*``), ``runf`` the seconds played so far and the stop:
the run ends after the first episode at which they reach ``runf[RUNF_STOP]``, or after
``run[RUN_N]`` episodes. ``ep_out`` (episodes, 2 + 2 N_keepers) gets each episode's cycles, how it
ended, every keeper's decisions and whether it started (decided at least once).
"""
from __future__ import annotations

import inspect
import types
from typing import Any

import numpy as np

from keepaway_lite._jit import borrowed, kernel
from keepaway_lite.keepaway.kernels.cycle import (
    PLAY_DECIDE,
    PLAY_FULL,
    PLAY_LIMIT,
    PLAY_NOISE,
    PLAY_OVER,
    PLAY_TEAM,
    act,
    after_and_observe,
    observe,
)
from keepaway_lite.keepaway.kernels.layout import (
    E_DECISIONS,
    E_LAST_ACTION,
    E_LAST_DECISION,
    E_STARTED,
    P_N_KEEPERS,
    P_N_TAKERS,
    P_PER_SECOND,
    S_ATTENTION,
    S_CYCLE,
    S_DONE,
    S_ENDED_BY,
    S_N_DECIDERS,
    S_N_PAIRS,
    S_NOISE_POS,
    S_PASS_FROM,
    S_PASS_TARGET,
    S_PLAYED,
    S_TAKE_TIME,
)
from keepaway_lite.keepaway.kernels.learn import team_decide, team_end, team_record, uniform_index
from keepaway_lite.keepaway.kernels.physics import clear_commands
from keepaway_lite.keepaway.kernels.skills import analyse

# run[...]: where a run stands
RUN_EPISODE = 0   # the episode under way (a row of raw, ep_out, the records)
RUN_PHASE = 1     # what it does next: RUN_SETUP, RUN_PLAY, RUN_RECORD
RUN_N = 2         # the most episodes the run plays (rows of raw)
RUN_SRC = 3       # entries of rec_src used
RUN_COUNT = 4
RUN_SETUP, RUN_PLAY, RUN_RECORD = 0, 1, 2
# runf[...]
RUNF_ELAPSED = 0  # seconds played: the caller's count, then each episode's added in turn
RUNF_STOP = 1     # the run ends once RUNF_ELAPSED reaches this
RUNF_COUNT = 2
# start[...]: the referee's start slots, m (KeepawayEnv.reset_positions)
START_HALF_LENGTH, START_HALF_WIDTH, START_JITTER, START_CENTRE, START_BALL_X, START_BALL_Y = 0, 1, 2, 3, 4, 5
START_COUNT = 6

#: What :func:`play_run` returns besides :mod:`~keepaway_lite.keepaway.kernels.cycle`'s
#: ``PLAY_*`` (and, below 0, an error of :func:`~keepaway_lite.keepaway.kernels.learn.team_end`).
RUN_OVER = 6      # the run is over: run[RUN_EPISODE] + 1 episodes were played
RUN_FLUSH = 7     # rec_src has no room for this episode's sources: the caller grows it and calls again


@kernel
def start_field(P: np.ndarray, S: np.ndarray, E: np.ndarray, start: np.ndarray, u: np.ndarray,
                pos: np.ndarray, vel: np.ndarray, ang: np.ndarray, xv: np.ndarray, noise: np.ndarray,
                cmd_kind: np.ndarray, cmd_val: np.ndarray, kick_acc: np.ndarray) -> None:
    """``reset(seed)`` and the start of ``run_episode`` from the episode's first uniforms ``u``:
    the body angles, the episode's state cleared, the players at their start positions and the
    ball at its corner (velocities zero, into ``xv`` for pymunk), the commands cleared, the noise
    buffer filled. pymunk is handed ``xv`` by the caller; the shared analysis comes after."""
    nk = int(P[P_N_KEEPERS])
    n = nk + int(P[P_N_TAKERS])
    block = noise.shape[0]
    for i in range(n):
        ang[i] = -180.0 + (180.0 - -180.0) * u[i]
    for k in (S_CYCLE, S_TAKE_TIME, S_DONE, S_ENDED_BY, S_N_PAIRS, S_ATTENTION):
        S[k] = 0
    S[S_PASS_FROM] = -1
    S[S_PASS_TARGET] = -1
    for i in range(E.shape[0]):
        for c in range(E.shape[1]):
            E[i, c] = 0
        E[i, E_LAST_ACTION] = -1
    hl, hw = start[START_HALF_LENGTH], start[START_HALF_WIDTH]
    j, c = start[START_JITTER], start[START_CENTRE]
    k = n
    slot = uniform_index(u[k], nk)
    k += 1
    for i in range(nk):
        a, b = u[k], u[k + 1]
        k += 2
        if slot == 0:
            pos[i, 0], pos[i, 1] = -hl + j * a, -hw + j * b
        elif slot == 1:
            pos[i, 0], pos[i, 1] = hl - j * a, -hw + j * b
        elif slot == 2:
            pos[i, 0], pos[i, 1] = hl - j * a, hw - j * b
        else:
            pos[i, 0], pos[i, 1] = -c + (c - -c) * a, -c + (c - -c) * b
        slot = (slot + 1) % nk
    for i in range(nk, n):
        pos[i, 0], pos[i, 1] = -hl + j * u[k], hw - j * u[k + 1]
        k += 2
    pos[n, 0], pos[n, 1] = start[START_BALL_X], start[START_BALL_Y]
    for i in range(n + 1):
        vel[i, 0] = 0.0
        vel[i, 1] = 0.0
        xv[i, 0] = pos[i, 0]
        xv[i, 1] = pos[i, 1]
        xv[i, 2] = 0.0
        xv[i, 3] = 0.0
    clear_commands(cmd_kind, cmd_val, kick_acc)
    for b in range(block):
        noise[b] = -1.0 + (1.0 - -1.0) * u[k + b]
    S[S_NOISE_POS] = 0


@kernel(entry=True, ahead="play_run_calls")
def play_run(P: np.ndarray, S: np.ndarray, E: np.ndarray, dash_table: np.ndarray, gx: np.ndarray, gy: np.ndarray,
             pos: np.ndarray, vel: np.ndarray, ang: np.ndarray, bdist: np.ndarray, kickable: np.ndarray,
             path: np.ndarray, cyc: np.ndarray, targets: np.ndarray, tsort: np.ndarray, actions: np.ndarray,
             cmd_kind: np.ndarray, cmd_val: np.ndarray, kick_acc: np.ndarray, noise: np.ndarray, xv: np.ndarray,
             last_speed: np.ndarray, body_ids: np.ndarray, deciders: np.ndarray, first: np.ndarray,
             reward: np.ndarray, svec: np.ndarray, moved: np.ndarray, contacts: np.ndarray, set_nm: np.ndarray,
             get_nm: np.ndarray, contact_nm: np.ndarray, space: int, each_body, each_arbiter, space_step,
             set_fn: int, set_data: int, get_fn: int, get_data: int, arbiter_fn: int, arbiter_data: int,
             reals: np.ndarray, ints: np.ndarray, layout: np.ndarray, mark: np.ndarray, sources: np.ndarray,
             raw: np.ndarray, start: np.ndarray, run: np.ndarray, runf: np.ndarray, ep_out: np.ndarray,
             rec_f: np.ndarray, rec_i: np.ndarray, rec_p: np.ndarray, rec_w: np.ndarray, rec_src: np.ndarray,
             team: bool, single: bool, decided: bool, max_cycles: int) -> int:
    """Cycles of episodes, pymunk's step included, until the caller is needed (``PLAY_*`` of
    :mod:`~keepaway_lite.keepaway.kernels.cycle`, ``RUN_FLUSH``, an error below 0) or the run is over
    (``RUN_OVER``); the caller does what it asks and calls again (with ``decided`` after a decision).

    A cycle is :func:`~keepaway_lite.keepaway.kernels.cycle.observe`'s deciders, the agents,
    :func:`~keepaway_lite.keepaway.kernels.cycle.act`, pymunk, then
    :func:`~keepaway_lite.keepaway.kernels.cycle.after_and_observe`, with pymunk's C functions
    called from here: ``each_body`` (``cpSpaceEachBody``) with ``pymunk.batch``'s set iterator hands
    pymunk every body's position and velocity from ``xv`` and its get iterator reads the positions
    back into ``moved``; ``each_arbiter`` (``cpSpaceEachCachedArbiter``) reads the contacts into
    ``contacts``; ``space_step`` is ``cpSpaceStep``. ``set_nm``, ``get_nm``, ``contact_nm`` view the
    (num, max) fields of the three batch arrays, which the iterators use as cursors. With ``team``
    the compiled team's kernel decides (:func:`~keepaway_lite.keepaway.kernels.learn.team_decide`);
    without it (``PLAY_DECIDE``), or when the team needs a refill (``PLAY_TEAM``), control goes back
    to the caller. The cycles played in the episode are counted in ``S[S_PLAYED]``; more than
    ``max_cycles`` of them (-1: no limit) return ``PLAY_LIMIT``.

    A run (``single`` False, the compiled team playing): episode ``e`` starts from the uniforms
    ``raw[e]`` and ends in the team's terminal backups and records (see the module docstring).
    ``single``: one episode the caller has laid out (``run[RUN_PHASE]`` is ``RUN_PLAY``; ``raw`` and
    the records are not read), returning ``PLAY_OVER`` at its end: ``KeepawayEnv.run_episode``.
    One kernel called from Python for both (a kernel is compiled with all it calls, each time it is
    called from Python), so the cycle is compiled once.
    """
    # Every array here is the caller's until the call returns, so it is borrowed once (no reference
    # counts below: keepaway_lite._jit.borrowed); the arrays made here own their memory.
    P, S, E, dash_table = borrowed(P), borrowed(S), borrowed(E), borrowed(dash_table)
    gx, gy, pos, vel = borrowed(gx), borrowed(gy), borrowed(pos), borrowed(vel)
    ang, bdist, kickable, path = borrowed(ang), borrowed(bdist), borrowed(kickable), borrowed(path)
    cyc, targets, tsort, actions = borrowed(cyc), borrowed(targets), borrowed(tsort), borrowed(actions)
    cmd_kind, cmd_val, kick_acc, noise = borrowed(cmd_kind), borrowed(cmd_val), borrowed(kick_acc), borrowed(noise)
    xv, last_speed, body_ids, deciders = borrowed(xv), borrowed(last_speed), borrowed(body_ids), borrowed(deciders)
    first, reward, svec, moved = borrowed(first), borrowed(reward), borrowed(svec), borrowed(moved)
    contacts, set_nm, get_nm, contact_nm = borrowed(contacts), borrowed(set_nm), borrowed(get_nm), borrowed(contact_nm)
    reals, ints, layout, mark = borrowed(reals), borrowed(ints), borrowed(layout), borrowed(mark)
    sources, raw, start, run = borrowed(sources), borrowed(raw), borrowed(start), borrowed(run)
    runf, ep_out, rec_f, rec_i = borrowed(runf), borrowed(ep_out), borrowed(rec_f), borrowed(rec_i)
    rec_p, rec_w, rec_src = borrowed(rec_p), borrowed(rec_w), borrowed(rec_src)
    nk = int(P[P_N_KEEPERS])
    started = np.zeros(nk, dtype=np.bool_)
    ends = np.zeros(nk)
    while True:
        e = run[RUN_EPISODE]
        if run[RUN_PHASE] == RUN_SETUP:
            start_field(P, S, E, start, raw[e], pos, vel, ang, xv, noise, cmd_kind, cmd_val, kick_acc)
            set_nm[0] = 0
            each_body(space, set_fn, set_data)
            analyse(P, S, dash_table, gx, gy, pos, vel, ang, bdist, kickable, path, cyc, targets, tsort)
            S[S_PLAYED] = 0
            S[S_N_DECIDERS] = observe(P, S, E, pos, kickable, deciders, first, reward, svec)
            run[RUN_PHASE] = RUN_PLAY
            decided = False
        if run[RUN_PHASE] == RUN_PLAY:
            while True:  # the episode's cycles, pymunk's step included
                nd = S[S_N_DECIDERS]
                if nd > 0 and not decided:
                    if not team:
                        return PLAY_DECIDE
                    if team_decide(first, reward, svec, deciders[:nd], actions, reals, ints, layout, mark,
                                   sources) != 0:
                        return PLAY_TEAM
                decided = False
                act(P, S, E, dash_table, pos, vel, ang, bdist, kickable, path, cyc, targets, tsort, actions,
                    cmd_kind, cmd_val, kick_acc, noise, xv, last_speed)
                set_nm[0] = 0
                each_body(space, set_fn, set_data)
                space_step(space, 1.0)
                get_nm[0] = 0
                each_body(space, get_fn, get_data)
                contact_nm[0] = 0
                each_arbiter(space, arbiter_fn, arbiter_data)
                S[S_N_PAIRS] = contact_nm[0] // 3
                nd = after_and_observe(P, S, dash_table, gx, gy, moved, pos, vel, ang, xv, contacts, body_ids,
                                       noise, bdist, kickable, path, cyc, targets, tsort, E, deciders, first,
                                       reward, svec)
                S[S_PLAYED] += 1
                if nd < 0:
                    S[S_N_DECIDERS] = 0
                    break
                S[S_N_DECIDERS] = nd
                if S[S_ATTENTION]:
                    return PLAY_NOISE
                if contact_nm[1] - contact_nm[0] < 3 * (pos.shape[0] * (pos.shape[0] - 1) // 2) + 3:
                    return PLAY_FULL
                if 0 <= max_cycles < S[S_PLAYED]:
                    return PLAY_LIMIT
            if single:
                return PLAY_OVER
            cycle = S[S_CYCLE]
            for i in range(nk):
                started[i] = E[i, E_STARTED] == 1
                ends[i] = (cycle - E[i, E_LAST_DECISION]) / P[P_PER_SECOND]
            status = team_end(started, ends, reals, ints, layout, mark)
            if status < 0:
                return status
            ep_out[e, 0] = cycle
            ep_out[e, 1] = S[S_ENDED_BY]
            for i in range(nk):
                ep_out[e, 2 + i] = E[i, E_DECISIONS]
                ep_out[e, 2 + nk + i] = 1 if started[i] else 0
            run[RUN_PHASE] = RUN_RECORD
        for i in range(nk):
            started[i] = ep_out[e, 2 + nk + i] == 1
        if not team_record(e, started, reals, ints, layout, sources, run[RUN_SRC:RUN_SRC + 1], rec_f, rec_i, rec_p, rec_w, rec_src):
            return RUN_FLUSH
        runf[RUNF_ELAPSED] += ep_out[e, 0] / P[P_PER_SECOND]
        if runf[RUNF_ELAPSED] >= runf[RUNF_STOP] or e + 1 >= run[RUN_N]:
            return RUN_OVER
        run[RUN_EPISODE] = e + 1
        run[RUN_PHASE] = RUN_SETUP


def play_run_calls(*args: Any) -> tuple[list[tuple[Any, tuple[Any, ...]]], list[tuple[Any, tuple[Any, ...]]]]:
    """The kernels :func:`play_run` calls, each with arguments of the types it passes, given
    ``play_run``'s own arguments: the cycle's (compiled in the calling process) and the team's (in a
    helper process at the same time), for the first compile (:func:`keepaway_lite._jit.compile_ahead`).
    Not a kernel: plain Python, run once, before ``play_run`` is compiled."""
    a = types.SimpleNamespace(**dict(zip(PLAY_RUN_PARAMETERS, args)))
    nk = int(a.P[P_N_KEEPERS])
    started = np.zeros(nk, dtype=np.bool_)
    ends = np.zeros(nk)
    row = np.zeros(a.raw.shape[1])  # raw[e]
    cycle = [
        (start_field, (a.P, a.S, a.E, a.start, row, a.pos, a.vel, a.ang, a.xv, a.noise, a.cmd_kind, a.cmd_val,
                       a.kick_acc)),
        (analyse, (a.P, a.S, a.dash_table, a.gx, a.gy, a.pos, a.vel, a.ang, a.bdist, a.kickable, a.path, a.cyc,
                   a.targets, a.tsort)),
        (observe, (a.P, a.S, a.E, a.pos, a.kickable, a.deciders, a.first, a.reward, a.svec)),
        (act, (a.P, a.S, a.E, a.dash_table, a.pos, a.vel, a.ang, a.bdist, a.kickable, a.path, a.cyc, a.targets,
               a.tsort, a.actions, a.cmd_kind, a.cmd_val, a.kick_acc, a.noise, a.xv, a.last_speed)),
        (after_and_observe, (a.P, a.S, a.dash_table, a.gx, a.gy, a.moved, a.pos, a.vel, a.ang, a.xv, a.contacts,
                             a.body_ids, a.noise, a.bdist, a.kickable, a.path, a.cyc, a.targets, a.tsort, a.E,
                             a.deciders, a.first, a.reward, a.svec)),
    ]
    team = [
        (team_decide, (a.first, a.reward, a.svec, a.deciders, a.actions, a.reals, a.ints, a.layout, a.mark,
                       a.sources)),
        (team_end, (started, ends, a.reals, a.ints, a.layout, a.mark)),
        (team_record, (a.run[RUN_EPISODE], started, a.reals, a.ints, a.layout, a.sources,
                       a.run[RUN_SRC:RUN_SRC + 1], a.rec_f, a.rec_i, a.rec_p, a.rec_w, a.rec_src)),
    ]
    return cycle, team


PLAY_RUN_PARAMETERS = tuple(inspect.signature(play_run).parameters)
"""The names of :func:`play_run`'s parameters, in order (:func:`play_run_calls` reads its arguments by them)."""
