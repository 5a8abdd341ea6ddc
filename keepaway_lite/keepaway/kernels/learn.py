"""The keepers' learning decisions as kernels: CMAC tiles, Q, exploration, Sarsa(lambda), PRQ.

The twins, line for line where they can be, of the readable reference:

- :func:`active_tiles`: :meth:`keepaway_lite.tiles.TileCoder.active_tiles`;
- :func:`gather_sum`, :func:`q_values`: the sums of :class:`keepaway_lite.sarsa.SarsaLambda`
  and :class:`~keepaway_lite.sarsa.SarsaPolicy`, in numpy's own (pairwise) order, so Q is
  the same to the last bit;
- :func:`argmax`, :func:`epsilon_greedy`: :func:`keepaway_lite.learners.argmax`,
  :class:`keepaway_lite.reuse.EpsilonGreedy`;
- :func:`pi_reuse`, :func:`past_action`: :class:`keepaway_lite.reuse.PiReuse` with a
  :class:`keepaway_lite.mapping.MappedPolicy` of a :class:`~keepaway_lite.sarsa.SarsaPolicy`;
- :func:`selection_probabilities`, :func:`prq_choice`: PRQ-Learning's softmax
  (:func:`keepaway_lite.reuse.selection_probabilities`) and its draw (``PRQAgent.start``);
- :func:`sarsa_backup`: :func:`keepaway_lite.sarsa.replace_traces` and the weight change of
  ``SarsaLambda.update`` in one pass over a fixed-capacity sparse trace set;
- :func:`decide`, :func:`end`: a whole team of keepers (``LearningAgent`` / ``PRQAgent``)
  at one cycle's decisions and at the end of an episode; :func:`team_decide`, :func:`team_end`
  the same over the team's arrays packed into two (a call with fewer arguments is cheaper).

Random numbers. A kernel never draws: every uniform comes from ``uniforms[s]``, a buffer
the caller filled from stream ``s``'s numpy Generator, read at ``cursor[s, U_POS]``
(:func:`draw`). Each draw is the one ``rng.random()`` the Python agent makes at the same
point, in the same order (``mdp.uniform_index`` turns a uniform into an integer), so both
consume the same stream. :func:`decide` first checks that every buffer it may read holds
enough (4 uniforms per deciding keeper, 1 per library stream) and that every keeper has
room for one more source; if not it changes nothing and returns :data:`NEED_UNIFORMS` /
:data:`NEED_SOURCES` (the caller refills or grows, then calls again).

The team's arrays (:class:`keepaway_lite.keepaway.team.CompiledTeam` builds them):

- ``keepers_i`` (n_keepers, KI_COUNT) int64 and ``keepers_f`` (n_keepers, KF_COUNT) float64:
  each keeper's parameters and episode state, one column per ``KI_*`` / ``KF_*`` name;
- ``weights`` float64: every weight table, flat: keeper i's (n_actions, n_tiles) table at
  ``keepers_i[i, KI_WEIGHTS]``, then the library policies' tables;
- ``traces`` (n_keepers, 2, capacity) int64 (``T_INDEX``: flat weight index
  a * n_tiles + tile; ``T_TILE``: the tile) and ``trace_values`` (n_keepers, capacity):
  keeper i's first ``keepers_i[i, KI_N_TRACES]`` eligibility traces;
- ``last_tiles`` (n_keepers + 2, max n_active) int64 and ``last_state`` (n_keepers, n_vars):
  the active tiles and the state of each keeper's previous decision (the last two rows of
  ``last_tiles`` are scratch: the decider's tiles now, a library policy's);
- ``coders_f`` (n_coders, 4, width) (rows ``C_SCALE`` = 1/width, ``C_LOW`` = low/width,
  ``C_TOP`` = (high-low)/width per variable, ``C_SHIFT`` = 1 - j/n_tilings per tiling),
  ``coders_n`` (n_coders, 2) (n_vars, n_tilings), ``coders_base`` (n_coders, max n_vars,
  max n_tilings): the tile coders, as :class:`~keepaway_lite.tiles.TileCoder` holds them;
- ``library`` (n_entries, L_STATE_MAP + ...) int64: one row per library entry (a past
  policy through a mapping): its coder, weights, sizes, tie stream (-1: first maximum),
  rho_S from column ``L_STATE_MAP`` and rho_A from column ``library[e, L_ACTION_MAP]``;
- ``prq`` (n_keepers, 3, max choices): PRQ's gains W (``P_W``), the probabilities of the
  episode's choice (``P_PROBS``) and the use counts U (``P_COUNTS``, whole numbers);
- ``uniforms`` (n_streams, B) and ``cursor`` (n_streams, 3) int64 (``U_POS``, ``U_LEN``,
  ``U_NEED``): the buffers of uniforms;
- ``sources`` (n_keepers, capacity) int64: who chose each decision of the episode
  (``SOURCE_PAST``, ``SOURCE_GREEDY``, ``SOURCE_RANDOM``: the order of ``reuse.SOURCES``);
- ``mark`` (max n_tiles,) bool, all False between calls: scratch of :func:`sarsa_backup`;
  ``scratch`` (3, width) float64: the decider's Q, a library policy's Q and its state.

Why one module: one keeper decision, from the CMAC tiles to Sarsa's update and PRQ's
bookkeeping, is one chain of kernels over the same arrays (the layout above); numpy's pairwise
summation spelt out in loops (Numba's cache refuses recursive kernels) adds length, not ideas.
"""
from __future__ import annotations

import math

import numpy as np

from keepaway_lite._jit import kernel

# -- codes ---------------------------------------------------------------------------------

SOURCE_PAST, SOURCE_GREEDY, SOURCE_RANDOM = 0, 1, 2
"""Who chose an action, as indices into ``reuse.SOURCES``."""
GREEDY, EPSILON_GREEDY, PI_REUSE, PRQ = 0, 1, 2, 3
"""A keeper's strategy (``KI_STRATEGY``); the first three are also an episode's mode (``KI_MODE``)."""
CONSTANT, LINEAR = 0, 1
"""An epsilon-greedy keeper's schedule (``KI_SCHEDULE``): p = start, or start + slope k clipped to [0, 1]."""
CLOCK_DECISION, CLOCK_CYCLE, CLOCK_EPISODE = 0, 1, 2
"""pi-reuse's step h (``KI_CLOCK``): the keeper's decisions, its time in step_seconds, its episodes."""
GAIN_MEAN, GAIN_LAST = 0, 1
"""PRQ's W_j (``KI_GAIN``): the running mean of its returns, or the last one (``reuse.GAINS``)."""
TAU_EPISODE, TAU_DECISION = 0, 1
"""When PRQ's tau grows (``KI_TAU_CLOCK``): after each episode, or after each decision (``reuse.TAU_CLOCKS``)."""

OK = 0
NEED_UNIFORMS = 1
"""Returned by :func:`decide` (a bit): some buffer lacks ``cursor[s, U_NEED]`` uniforms; nothing was done."""
NEED_SOURCES = 2
"""Returned by :func:`decide` (a bit): some keeper has no room for another source; nothing was done."""
ERR_STATE, ERR_REWARD, ERR_NOT_STARTED, ERR_TRACES, ERR_GAINS, ERR_SHAPE = 1, 2, 3, 4, 5, 6
"""Errors, returned as ``-(code + ERROR_STRIDE * keeper)``: a NaN state variable, a reward that
is not finite, a step or end outside an episode, a full trace set, a non-finite tau W, bad inputs."""
ERROR_STRIDE = 16

# keepers_i columns
KI_STRATEGY, KI_MODE, KI_ENTRY, KI_LIB_START, KI_LIB_COUNT, KI_CHOSEN, KI_STREAM = 0, 1, 2, 3, 4, 5, 6
KI_CODER, KI_WEIGHTS, KI_N_TILES, KI_N_ACTIVE, KI_N_ACTIONS = 7, 8, 9, 10, 11
KI_H, KI_ACTION, KI_N_TRACES, KI_TRACE_CAP, KI_EPISODE, KI_ACTIVE, KI_CLOCK, KI_SCHEDULE = (
    12, 13, 14, 15, 16, 17, 18, 19)
KI_WARMUP, KI_GAIN, KI_TAU_CLOCK, KI_FORCED = 20, 21, 22, 23
KI_COUNT = 24
# keepers_f columns
KF_STEP, KF_GAMMA, KF_DECAY, KF_TRACE_MIN, KF_AGENT_GAMMA = 0, 1, 2, 3, 4
KF_RETURN, KF_UNDISCOUNTED, KF_DISCOUNT, KF_P_GREEDY, KF_START, KF_SLOPE = 5, 6, 7, 8, 9, 10
KF_PSI, KF_V, KF_TAU, KF_TAU_STEP, KF_P_MIN, KF_STEP_SECONDS, KF_TAU_CHOICE = 11, 12, 13, 14, 15, 16, 17
KF_COUNT = 18
# library columns
L_CODER, L_WEIGHTS, L_N_TILES, L_N_ACTIONS, L_N_VARS, L_STREAM, L_ACTION_MAP, L_STATE_MAP = 0, 1, 2, 3, 4, 5, 6, 7
# coders_f rows, prq rows, trace rows, cursor columns
C_SCALE, C_LOW, C_TOP, C_SHIFT = 0, 1, 2, 3
P_W, P_PROBS, P_COUNTS = 0, 1, 2
T_INDEX, T_TILE = 0, 1
U_POS, U_LEN, U_NEED = 0, 1, 2

# the team's state as two flat arrays (float64 ``reals``, int64 ``ints``) cut by ``layout``
# (one row per view: offset, then up to three dimensions): one argument each instead of fifteen
VIEWS = ("keepers_i", "keepers_f", "weights", "traces", "trace_values", "last_tiles", "coders_f", "coders_n",
         "coders_base", "library", "prq", "uniforms", "cursor", "last_state", "scratch")
"""The arrays of a team, in the order of ``layout``'s rows (``V_*``)."""
(V_KEEPERS_I, V_KEEPERS_F, V_WEIGHTS, V_TRACES, V_TRACE_VALUES, V_LAST_TILES, V_CODERS_F, V_CODERS_N, V_CODERS_BASE,
 V_LIBRARY, V_PRQ, V_UNIFORMS, V_CURSOR, V_LAST_STATE, V_SCRATCH) = range(15)

UNIFORMS_PER_DECISION = 4
"""The most uniforms one decision takes from its keeper's stream (PRQ's choice, then pi-reuse's three)."""


@kernel
def error(code: int, keeper: int) -> int:
    """The status of error ``code`` at ``keeper``: ``-(code + ERROR_STRIDE * keeper)``."""
    return -(code + ERROR_STRIDE * keeper)


# -- random numbers -------------------------------------------------------------------------

@kernel
def draw(uniforms: np.ndarray, cursor: np.ndarray, s: int) -> float:
    """The next uniform of stream ``s`` (one ``rng.random()`` of its Generator)."""
    k = cursor[s, U_POS]
    cursor[s, U_POS] = k + 1
    return uniforms[s, k]


@kernel
def uniform_index(u: float, n: int) -> int:
    """``mdp.uniform_index``: a uniform integer in [0, n) from one uniform ``u``."""
    return min(int(u * n), n - 1)


# -- the CMAC ---------------------------------------------------------------------------------

@kernel
def active_tiles(x: np.ndarray, scale: np.ndarray, low_scaled: np.ndarray, top: np.ndarray,
                 shift: np.ndarray, base: np.ndarray, out: np.ndarray) -> int:
    """``TileCoder.active_tiles(x)`` into ``out`` (n_vars * n_tilings): variable by variable, then
    tiling by tiling, ``int(clip(x scale - low_scaled, 0, top) + shift[j]) + base[v, j]``.
    Returns -1, or the first variable whose value is NaN (``out`` then incomplete)."""
    n_tilings = shift.shape[0]
    for v in range(scale.shape[0]):
        u = x[v] * scale[v] - low_scaled[v]
        if u != u:
            return v
        if u < 0.0:
            u = 0.0
        if u > top[v]:
            u = top[v]
        k = v * n_tilings
        for j in range(n_tilings):
            out[k + j] = int(u + shift[j]) + base[v, j]
    return -1


PAIRWISE_BLOCK = 128
"""numpy's ``PW_BLOCKSIZE``: a sum of more terms is split in two."""


@kernel
def block_sum(values: np.ndarray, offset: int, index: np.ndarray, start: int, n: int) -> float:
    """numpy's sum of at most 128 terms ``values[offset + index[start:start + n]]``: under 8 one by
    one; else 8 running sums over the multiple of 8, combined pairwise, then the rest one by one."""
    if n < 8:
        res = 0.0
        for k in range(start, start + n):
            res += values[offset + index[k]]
        return res
    r0 = values[offset + index[start]]
    r1 = values[offset + index[start + 1]]
    r2 = values[offset + index[start + 2]]
    r3 = values[offset + index[start + 3]]
    r4 = values[offset + index[start + 4]]
    r5 = values[offset + index[start + 5]]
    r6 = values[offset + index[start + 6]]
    r7 = values[offset + index[start + 7]]
    k = start + 8
    stop = start + n - n % 8
    while k < stop:
        r0 += values[offset + index[k]]
        r1 += values[offset + index[k + 1]]
        r2 += values[offset + index[k + 2]]
        r3 += values[offset + index[k + 3]]
        r4 += values[offset + index[k + 4]]
        r5 += values[offset + index[k + 5]]
        r6 += values[offset + index[k + 6]]
        r7 += values[offset + index[k + 7]]
        k += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while k < start + n:
        res += values[offset + index[k]]
        k += 1
    return res


@kernel
def pairwise_half(n: int) -> int:
    """Where numpy splits a sum of n > 128 terms: n // 2 rounded down to a multiple of 8."""
    half = n // 2
    return half - half % 8


@kernel
def gather_sum(values: np.ndarray, offset: int, index: np.ndarray, start: int, n: int) -> float:
    """The sum of ``values[offset + index[start:start + n]]`` added in the order numpy's ``sum``
    adds a float64 array (``pairwise_sum`` of numpy's umath loops), so a kernel's Q is the
    Python learner's bit for bit: up to 128 terms :func:`block_sum`; more, the sum of the first
    :func:`pairwise_half` terms plus the sum of the rest, each split the same way.

    Numba's cache does not keep recursive kernels, so the first two levels of the split are
    the two loops below (left half, then right) and deeper ones :func:`deep_sum`, which needs
    no heap allocation up to about 900 terms (28 variables of 32 tilings)."""
    if n <= PAIRWISE_BLOCK:
        return block_sum(values, offset, index, start, n)
    half = pairwise_half(n)
    total = 0.0
    for side in range(2):
        s1 = start if side == 0 else start + half
        n1 = half if side == 0 else n - half
        if n1 <= PAIRWISE_BLOCK:
            part = block_sum(values, offset, index, s1, n1)
        else:
            half1 = pairwise_half(n1)
            part = 0.0
            for side1 in range(2):
                s2 = s1 if side1 == 0 else s1 + half1
                n2 = half1 if side1 == 0 else n1 - half1
                if n2 <= PAIRWISE_BLOCK:
                    quarter = block_sum(values, offset, index, s2, n2)
                else:
                    half2 = pairwise_half(n2)
                    quarter = (deep_sum(values, offset, index, s2, half2)
                               + deep_sum(values, offset, index, s2 + half2, n2 - half2))
                part = quarter if side1 == 0 else part + quarter
        total = part if side == 0 else total + part
    return total


@kernel
def deep_sum(values: np.ndarray, offset: int, index: np.ndarray, start: int, n: int) -> float:
    """:func:`gather_sum` at any depth (a heap allocation above 128 terms), the split walked with an
    explicit stack: ``frames[d]`` =
    (start, n, step) of the node at depth d, step 0 before its left half, 1 before its right,
    and ``left[d]`` its left half's sum."""
    if n <= PAIRWISE_BLOCK:
        return block_sum(values, offset, index, start, n)
    frames = np.empty((64, 3), dtype=np.int64)
    left = np.empty(64)
    frames[0, 0] = start
    frames[0, 1] = n
    frames[0, 2] = 0
    d = 0
    total = 0.0
    while d >= 0:
        s = frames[d, 0]
        m = frames[d, 1]
        if m <= PAIRWISE_BLOCK:  # a leaf: its sum goes up to the parent
            total = block_sum(values, offset, index, s, m)
            d -= 1
            continue
        half = pairwise_half(m)
        step = frames[d, 2]
        if step == 0:  # first the left half
            frames[d, 2] = 1
            frames[d + 1, 0] = s
            frames[d + 1, 1] = half
            frames[d + 1, 2] = 0
            d += 1
        elif step == 1:  # the left half's sum came back: now the right half
            left[d] = total
            frames[d, 2] = 2
            frames[d + 1, 0] = s + half
            frames[d + 1, 1] = m - half
            frames[d + 1, 2] = 0
            d += 1
        else:  # both halves done
            total = left[d] + total
            d -= 1
    return total


@kernel
def q_values(weights: np.ndarray, offset: int, n_tiles: int, tiles: np.ndarray, n_active: int,
             n_actions: int, q: np.ndarray) -> None:
    """Q(s, a) = the sum of w[a, tile] over the ``n_active`` active tiles, for a < n_actions, into
    ``q``; the table (n_actions, n_tiles) starts at ``weights[offset]``."""
    for a in range(n_actions):
        q[a] = gather_sum(weights, offset + a * n_tiles, tiles, 0, n_active)


# -- choosing ---------------------------------------------------------------------------------

@kernel
def argmax(q: np.ndarray, n: int, uniforms: np.ndarray, cursor: np.ndarray, s: int) -> int:
    """``learners.argmax(q[:n], rng)``: the largest; a tie takes one uniform of stream ``s`` and
    the tied index ``uniform_index(u, count)`` in ascending order. ``s < 0``: the first largest
    (``np.argmax``, a :class:`~keepaway_lite.sarsa.SarsaPolicy` without a Generator)."""
    best = q[0]
    for a in range(1, n):
        if q[a] > best:
            best = q[a]
    count = 0
    first = -1
    for a in range(n):
        if q[a] == best:
            if first < 0:
                first = a
            count += 1
    if count == 1 or s < 0:
        return first
    k = uniform_index(draw(uniforms, cursor, s), count)
    for a in range(n):
        if q[a] == best:
            if k == 0:
                return a
            k -= 1
    return first


@kernel
def epsilon_greedy(q: np.ndarray, n: int, p_greedy: float, uniforms: np.ndarray, cursor: np.ndarray,
                   s: int) -> tuple[int, int]:
    """``EpsilonGreedy.choose``: greedy when a uniform < ``p_greedy``, else a uniform action.
    Returns (action, source)."""
    if draw(uniforms, cursor, s) < p_greedy:
        return argmax(q, n, uniforms, cursor, s), SOURCE_GREEDY
    return uniform_index(draw(uniforms, cursor, s), n), SOURCE_RANDOM


@kernel
def psi_at(h: int, psi: float, v: float) -> float:
    """``reuse.psi_at``: psi_h = psi v^(h - 1) (h >= 1)."""
    return psi * v ** float(h - 1)


@kernel
def past_action(x: np.ndarray, e: int, library: np.ndarray, weights: np.ndarray, coders_f: np.ndarray,
                coders_n: np.ndarray, coders_base: np.ndarray, uniforms: np.ndarray, cursor: np.ndarray,
                past_x: np.ndarray, past_tiles: np.ndarray, past_q: np.ndarray) -> int:
    """Library entry ``e``'s action in state ``x`` of the new task: rho_A(Pi_past(rho_S(x)))
    (``MappedPolicy.__call__`` of a ``SarsaPolicy``); its ties draw from the entry's stream.
    ``past_x``, ``past_tiles``, ``past_q``: scratch. Returns -1 when rho_S(x) has a NaN."""
    n_vars = library[e, L_N_VARS]
    for k in range(n_vars):
        past_x[k] = x[library[e, L_STATE_MAP + k]]
    c = library[e, L_CODER]
    nv = coders_n[c, 0]
    nt = coders_n[c, 1]
    if active_tiles(past_x, coders_f[c, C_SCALE, :nv], coders_f[c, C_LOW, :nv], coders_f[c, C_TOP, :nv],
                    coders_f[c, C_SHIFT, :nt], coders_base[c, :nv, :nt], past_tiles) >= 0:
        return -1
    n_actions = library[e, L_N_ACTIONS]
    q_values(weights, library[e, L_WEIGHTS], library[e, L_N_TILES], past_tiles, nv * nt, n_actions, past_q)
    a = argmax(past_q, n_actions, uniforms, cursor, library[e, L_STREAM])
    return library[e, library[e, L_ACTION_MAP] + a]


@kernel
def pi_reuse(q: np.ndarray, n: int, psi_h: float, x: np.ndarray, e: int, library: np.ndarray,
             weights: np.ndarray, coders_f: np.ndarray, coders_n: np.ndarray, coders_base: np.ndarray,
             uniforms: np.ndarray, cursor: np.ndarray, s: int, past_x: np.ndarray, past_tiles: np.ndarray,
             past_q: np.ndarray) -> tuple[int, int]:
    """``PiReuse.choose``: library entry ``e``'s action when a uniform < psi_h; else greedy when a
    second uniform < 1 - psi_h, else a uniform action (a third). Returns (action, source)."""
    if draw(uniforms, cursor, s) < psi_h:
        return past_action(x, e, library, weights, coders_f, coders_n, coders_base, uniforms, cursor,
                           past_x, past_tiles, past_q), SOURCE_PAST
    return epsilon_greedy(q, n, 1.0 - psi_h, uniforms, cursor, s)


@kernel
def selection_probabilities(w: np.ndarray, n: int, tau: float, p_min: float, p: np.ndarray) -> bool:
    """``reuse.selection_probabilities(w[:n], tau, p_min)`` into ``p``: softmax(tau W) less max(tau W),
    terms under exp(-700) set to 0, then ``p_min + (1 - n p_min) p`` when p_min > 0.
    Returns False (``p`` unset) when some tau W_j is not finite."""
    top = tau * w[0]
    for j in range(n):
        z = tau * w[j]
        if not math.isfinite(z):
            return False
        if z > top:
            top = z
    for j in range(n):
        d = tau * w[j] - top
        p[j] = math.exp(d) if d > -700.0 else 0.0
    total = gather_sum(p, 0, np.arange(n), 0, n)
    for j in range(n):
        p[j] = p[j] / total
    if p_min != 0.0:
        rest = 1.0 - n * p_min
        for j in range(n):
            p[j] = p_min + rest * p[j]
    return True


@kernel
def prq_choice(p: np.ndarray, n: int, u: float) -> int:
    """``PRQAgent.start``'s draw: the first j whose cumulative probability exceeds u times the
    total (``searchsorted(cumsum(p), u * cdf[-1], side="right")``), at most n - 1."""
    total = 0.0
    for j in range(n):
        total += p[j]
    x = u * total
    cdf = 0.0
    for j in range(n):
        cdf += p[j]
        if cdf > x:
            return j
    return n - 1


# -- learning -----------------------------------------------------------------------------------

@kernel
def sarsa_backup(weights: np.ndarray, offset: int, n_tiles: int, traces: np.ndarray, values: np.ndarray,
                 n_traces: int, capacity: int, tiles: np.ndarray, n_active: int, action: int, decay: float,
                 trace_min: float, mark: np.ndarray, step_delta: float) -> int:
    """One backup with replacing traces: ``replace_traces`` then ``w += step_delta * e``.

    Every trace is multiplied by ``decay`` (gamma lambda); those under ``trace_min`` are dropped,
    and so are the traces of ``tiles`` for every action; the rest keep their order, then the
    tiles get trace 1 for ``action``. Each kept or new trace adds ``step_delta`` (alpha / n_active
    times delta) times its value to its weight (the traces hold distinct weights, so doing it
    in the same pass changes nothing). ``traces`` (2, capacity), ``values`` (capacity,): the
    first ``n_traces`` are the set. Returns the new count, or -1 when over ``capacity``.
    """
    for k in range(n_active):
        mark[tiles[k]] = True
    kept = 0
    for j in range(n_traces):
        value = values[j] * decay
        tile = traces[T_TILE, j]
        if value >= trace_min and not mark[tile]:
            index = traces[T_INDEX, j]
            traces[T_INDEX, kept] = index
            traces[T_TILE, kept] = tile
            values[kept] = value
            weights[offset + index] += step_delta * value
            kept += 1
    for k in range(n_active):
        mark[tiles[k]] = False
    if kept + n_active > capacity:
        return -1
    first = action * n_tiles
    for k in range(n_active):
        tile = tiles[k]
        traces[T_INDEX, kept + k] = first + tile
        traces[T_TILE, kept + k] = tile
        values[kept + k] = 1.0
        weights[offset + first + tile] += step_delta  # times the new trace, 1
    return kept + n_active


@kernel
def trace_capacity(n_active: int, n_actions: int, n_tiles: int, decay: float, trace_min: float) -> int:
    """Room for every trace a keeper can hold: a visit's n_active traces last while
    decay^m >= trace_min, so n_active (1 + ceil(log(trace_min) / log(decay))) for decay < 1
    (n_active for decay 0), every weight for decay 1; never more than n_actions n_tiles."""
    total = n_actions * n_tiles
    if decay >= 1.0:
        return total
    if decay <= 0.0:
        return min(n_active, total)
    visits = 1 + int(math.ceil(math.log(trace_min) / math.log(decay)))
    return min(n_active * visits, total)


@kernel
def backup(i: int, reward: float, q_next: float, terminal: bool, keepers_i: np.ndarray, keepers_f: np.ndarray,
           weights: np.ndarray, traces: np.ndarray, trace_values: np.ndarray, last_tiles: np.ndarray,
           mark: np.ndarray) -> int:
    """``SarsaLambda.update`` of keeper i's previous decision (its tiles and action) with ``reward``
    and Q(s', a') = ``q_next`` (read before the weights change), or the end (``terminal``).
    Returns 0, or an error status."""
    n_tiles = keepers_i[i, KI_N_TILES]
    n_active = keepers_i[i, KI_N_ACTIVE]
    offset = keepers_i[i, KI_WEIGHTS]
    action = keepers_i[i, KI_ACTION]
    q_sa = gather_sum(weights, offset + action * n_tiles, last_tiles[i], 0, n_active)
    if terminal:
        delta = reward - q_sa
    else:
        delta = reward + keepers_f[i, KF_GAMMA] * q_next - q_sa
    n = sarsa_backup(weights, offset, n_tiles, traces[i], trace_values[i], keepers_i[i, KI_N_TRACES],
                     keepers_i[i, KI_TRACE_CAP], last_tiles[i], n_active, action, keepers_f[i, KF_DECAY],
                     keepers_f[i, KF_TRACE_MIN], mark, keepers_f[i, KF_STEP] * delta)
    if n < 0:
        return error(ERR_TRACES, i)
    keepers_i[i, KI_N_TRACES] = n
    return 0


@kernel
def accrue(i: int, reward: float, keepers_f: np.ndarray) -> None:
    """``LearningAgent._accrue``: the episode's discounted and undiscounted returns."""
    keepers_f[i, KF_RETURN] += keepers_f[i, KF_DISCOUNT] * reward
    keepers_f[i, KF_UNDISCOUNTED] += reward
    keepers_f[i, KF_DISCOUNT] *= keepers_f[i, KF_AGENT_GAMMA]


# -- a team -----------------------------------------------------------------------------------------

@kernel
def begin_episode(i: int, keepers_i: np.ndarray, keepers_f: np.ndarray, prq: np.ndarray, uniforms: np.ndarray,
                  cursor: np.ndarray) -> int:
    """``LearningAgent.start`` before the choice (``PRQAgent.start``'s softmax and draw first):
    the episode's returns and traces cleared, the strategy's episode begun. Returns 0 or an error."""
    keepers_i[i, KI_H] = 0
    keepers_i[i, KI_N_TRACES] = 0
    keepers_i[i, KI_ACTIVE] = 1
    keepers_f[i, KF_RETURN] = 0.0
    keepers_f[i, KF_UNDISCOUNTED] = 0.0
    keepers_f[i, KF_DISCOUNT] = 1.0
    strategy = keepers_i[i, KI_STRATEGY]
    if strategy == EPSILON_GREEDY:
        k = keepers_i[i, KI_EPISODE] + 1
        keepers_i[i, KI_EPISODE] = k
        p = keepers_f[i, KF_START]
        if keepers_i[i, KI_SCHEDULE] == LINEAR:  # linear_schedule: min(1, max(0, start + slope k))
            p = p + keepers_f[i, KF_SLOPE] * k
            p = p if p > 0.0 else 0.0
            p = p if p < 1.0 else 1.0
        keepers_f[i, KF_P_GREEDY] = p
    elif strategy == PRQ:
        n = keepers_i[i, KI_LIB_COUNT] + 1
        if not selection_probabilities(prq[i, P_W], n, keepers_f[i, KF_TAU], keepers_f[i, KF_P_MIN],
                                       prq[i, P_PROBS]):
            return error(ERR_GAINS, i)
        keepers_f[i, KF_TAU_CHOICE] = keepers_f[i, KF_TAU]
        keepers_i[i, KI_EPISODE] += 1
        j = prq_choice(prq[i, P_PROBS], n, draw(uniforms, cursor, keepers_i[i, KI_STREAM]))
        least = 0
        for c in range(1, n):
            if prq[i, P_COUNTS, c] < prq[i, P_COUNTS, least]:
                least = c
        if prq[i, P_COUNTS, least] < keepers_i[i, KI_WARMUP]:  # warm-up: the least played choice, for certain
            j = least
            for c in range(n):
                prq[i, P_PROBS, c] = 1.0 if c == least else 0.0
        forced = keepers_i[i, KI_FORCED]
        if forced >= 0:  # the team's choice (PRQAgent.forced), for certain
            j = forced
            for c in range(n):
                prq[i, P_PROBS, c] = 1.0 if c == forced else 0.0
        keepers_i[i, KI_CHOSEN] = j
        if j == 0:
            keepers_i[i, KI_MODE] = GREEDY
        else:
            keepers_i[i, KI_MODE] = PI_REUSE
            keepers_i[i, KI_ENTRY] = keepers_i[i, KI_LIB_START] + j - 1
    return 0


@kernel
def keeper_decision(i: int, first: bool, reward: float, x: np.ndarray, keepers_i: np.ndarray,
                    keepers_f: np.ndarray, weights: np.ndarray, traces: np.ndarray, trace_values: np.ndarray,
                    last_tiles: np.ndarray, coders_f: np.ndarray, coders_n: np.ndarray, coders_base: np.ndarray,
                    library: np.ndarray, prq: np.ndarray, uniforms: np.ndarray, cursor: np.ndarray,
                    sources: np.ndarray, mark: np.ndarray, last_state: np.ndarray, tiles: np.ndarray,
                    q: np.ndarray, past_x: np.ndarray, past_tiles: np.ndarray, past_q: np.ndarray) -> int:
    """Keeper i's decision in state ``x``: ``start(x)`` when ``first``, else ``step(reward, x)``
    (accrue, choose on Q(x, .), then the backup of the previous decision with the action chosen);
    a PRQ keeper whose tau counts decisions then adds tau_step. Returns the action, or an error
    status (< 0)."""
    c = keepers_i[i, KI_CODER]
    nv = coders_n[c, 0]
    nt = coders_n[c, 1]
    if active_tiles(x, coders_f[c, C_SCALE, :nv], coders_f[c, C_LOW, :nv], coders_f[c, C_TOP, :nv],
                    coders_f[c, C_SHIFT, :nt], coders_base[c, :nv, :nt], tiles) >= 0:
        return error(ERR_STATE, i)
    n_actions = keepers_i[i, KI_N_ACTIONS]
    n_active = keepers_i[i, KI_N_ACTIVE]
    q_values(weights, keepers_i[i, KI_WEIGHTS], keepers_i[i, KI_N_TILES], tiles, n_active, n_actions, q)
    if first:
        status = begin_episode(i, keepers_i, keepers_f, prq, uniforms, cursor)
        if status < 0:
            return status
    else:
        if keepers_i[i, KI_ACTIVE] == 0:
            return error(ERR_NOT_STARTED, i)
        if not math.isfinite(reward):
            return error(ERR_REWARD, i)
        accrue(i, reward, keepers_f)
    # LearningAgent._choose: h counts decisions, time in step_seconds, or the episodes (the psi clock)
    h = keepers_i[i, KI_H] + 1
    keepers_i[i, KI_H] = h
    clock = keepers_i[i, KI_CLOCK]
    if clock == CLOCK_CYCLE:
        h = 1 + int(np.rint(keepers_f[i, KF_UNDISCOUNTED] / keepers_f[i, KF_STEP_SECONDS]))
    elif clock == CLOCK_EPISODE:
        h = keepers_i[i, KI_EPISODE]
    s = keepers_i[i, KI_STREAM]
    mode = keepers_i[i, KI_MODE]
    if mode == GREEDY:
        action, source = argmax(q, n_actions, uniforms, cursor, s), SOURCE_GREEDY
    elif mode == EPSILON_GREEDY:
        action, source = epsilon_greedy(q, n_actions, keepers_f[i, KF_P_GREEDY], uniforms, cursor, s)
    else:
        action, source = pi_reuse(q, n_actions, psi_at(h, keepers_f[i, KF_PSI], keepers_f[i, KF_V]), x,
                                  keepers_i[i, KI_ENTRY], library, weights, coders_f, coders_n, coders_base,
                                  uniforms, cursor, s, past_x, past_tiles, past_q)
        if action < 0:
            return error(ERR_STATE, i)
    if not first:
        status = backup(i, reward, q[action], False, keepers_i, keepers_f, weights, traces, trace_values,
                        last_tiles, mark)
        if status < 0:
            return status
    for k in range(n_active):
        last_tiles[i, k] = tiles[k]
    for k in range(x.shape[0]):
        last_state[i, k] = x[k]
    keepers_i[i, KI_ACTION] = action
    sources[i, keepers_i[i, KI_H] - 1] = source
    if keepers_i[i, KI_STRATEGY] == PRQ and keepers_i[i, KI_TAU_CLOCK] == TAU_DECISION:
        keepers_f[i, KF_TAU] += keepers_f[i, KF_TAU_STEP]
    return action


@kernel
def room(first: np.ndarray, deciders: np.ndarray, keepers_i: np.ndarray, library: np.ndarray,
         cursor: np.ndarray, sources: np.ndarray) -> int:
    """What :func:`decide` needs before it starts: ``cursor[:, U_NEED]`` set to the most uniforms
    each stream may give; returns OK, or NEED_UNIFORMS | NEED_SOURCES when some buffer or source
    row is short, or an error for a decider out of range."""
    n_keepers = keepers_i.shape[0]
    for s in range(cursor.shape[0]):
        cursor[s, U_NEED] = 0
    status = OK
    for d in range(deciders.shape[0]):
        i = deciders[d]
        if i < 0 or i >= n_keepers:
            return error(ERR_SHAPE, 0)
        cursor[keepers_i[i, KI_STREAM], U_NEED] += UNIFORMS_PER_DECISION
        strategy = keepers_i[i, KI_STRATEGY]
        if strategy == PI_REUSE or (strategy == PRQ and not first[i]):
            if keepers_i[i, KI_MODE] == PI_REUSE and library[keepers_i[i, KI_ENTRY], L_STREAM] >= 0:
                cursor[library[keepers_i[i, KI_ENTRY], L_STREAM], U_NEED] += 1
        elif strategy == PRQ:  # any entry may be chosen: one more of each of their streams
            last = -1
            for e in range(keepers_i[i, KI_LIB_START], keepers_i[i, KI_LIB_START] + keepers_i[i, KI_LIB_COUNT]):
                s = library[e, L_STREAM]
                if s >= 0 and s != last:
                    cursor[s, U_NEED] += 1
                    last = s
        h = 1 if first[i] else keepers_i[i, KI_H] + 1
        if h > sources.shape[1]:
            status |= NEED_SOURCES
    for s in range(cursor.shape[0]):
        if cursor[s, U_LEN] - cursor[s, U_POS] < cursor[s, U_NEED]:
            status |= NEED_UNIFORMS
    return status


@kernel
def decide(first: np.ndarray, reward: np.ndarray, svec: np.ndarray, deciders: np.ndarray, actions: np.ndarray,
           keepers_i: np.ndarray, keepers_f: np.ndarray, weights: np.ndarray, traces: np.ndarray,
           trace_values: np.ndarray, last_tiles: np.ndarray, coders_f: np.ndarray, coders_n: np.ndarray,
           coders_base: np.ndarray, library: np.ndarray, prq: np.ndarray, uniforms: np.ndarray,
           cursor: np.ndarray, sources: np.ndarray, mark: np.ndarray, last_state: np.ndarray,
           scratch: np.ndarray) -> int:
    """One cycle's decisions: for each keeper i of ``deciders`` in that order, ``start(svec[i])``
    when ``first[i]``, else ``step(reward[i], svec[i])``; its action into ``actions[i]``.
    Returns OK, NEED_UNIFORMS / NEED_SOURCES (nothing done: see :func:`room`) or an error."""
    n_keepers = keepers_i.shape[0]
    if (svec.shape[0] < n_keepers or svec.shape[1] != last_state.shape[1] or first.shape[0] < n_keepers
            or reward.shape[0] < n_keepers or actions.shape[0] < n_keepers):
        return error(ERR_SHAPE, 0)
    status = room(first, deciders, keepers_i, library, cursor, sources)
    if status != OK:
        return status
    tiles = last_tiles[n_keepers]  # scratch rows: the decider's tiles now, a library policy's
    past_tiles = last_tiles[n_keepers + 1]
    q = scratch[0]
    past_q = scratch[1]
    past_x = scratch[2]
    for d in range(deciders.shape[0]):
        i = deciders[d]
        a = keeper_decision(i, first[i], reward[i], svec[i], keepers_i, keepers_f, weights, traces, trace_values,
                            last_tiles, coders_f, coders_n, coders_base, library, prq, uniforms, cursor, sources,
                            mark, last_state, tiles, q, past_x, past_tiles, past_q)
        if a < 0:
            return a
        actions[i] = a
    return OK


@kernel
def end(started: np.ndarray, reward: np.ndarray, keepers_i: np.ndarray, keepers_f: np.ndarray,
        weights: np.ndarray, traces: np.ndarray, trace_values: np.ndarray, last_tiles: np.ndarray,
        prq: np.ndarray, mark: np.ndarray) -> int:
    """The episode is over: each keeper i with ``started[i]`` gets ``end(reward[i])`` (the terminal
    backup, delta = r - Q(s, a)); a PRQ keeper then W_j <- (W_j U_j + R) / (U_j + 1) (or R, for
    ``GAIN_LAST``), U_j += 1, and tau += tau_step when tau counts episodes. Returns OK or an error."""
    n_keepers = keepers_i.shape[0]
    if started.shape[0] < n_keepers or reward.shape[0] < n_keepers:
        return error(ERR_SHAPE, 0)
    for i in range(n_keepers):
        if not started[i]:
            continue
        if keepers_i[i, KI_ACTIVE] == 0:
            return error(ERR_NOT_STARTED, i)
        r = reward[i]
        if not math.isfinite(r):
            return error(ERR_REWARD, i)
        accrue(i, r, keepers_f)
        status = backup(i, r, 0.0, True, keepers_i, keepers_f, weights, traces, trace_values, last_tiles, mark)
        if status < 0:
            return status
        keepers_i[i, KI_ACTIVE] = 0
        if keepers_i[i, KI_STRATEGY] == PRQ:
            j = keepers_i[i, KI_CHOSEN]
            count = prq[i, P_COUNTS, j]
            if keepers_i[i, KI_GAIN] == GAIN_LAST:
                prq[i, P_W, j] = keepers_f[i, KF_RETURN]
            else:
                prq[i, P_W, j] = (prq[i, P_W, j] * count + keepers_f[i, KF_RETURN]) / (count + 1.0)
            prq[i, P_COUNTS, j] = count + 1.0
            if keepers_i[i, KI_TAU_CLOCK] == TAU_EPISODE:
                keepers_f[i, KF_TAU] += keepers_f[i, KF_TAU_STEP]
    return OK


# -- the team's arrays from two flat ones -----------------------------------------------------

@kernel
def view1(heap: np.ndarray, row: np.ndarray) -> np.ndarray:
    """The view of ``heap`` that a ``layout`` row = (offset, length, 1, 1) cuts out. (A view is named
    by its row, not by its index V_*: a constant argument would make Numba compile a copy per value.)"""
    o = row[0]
    return heap[o:o + row[1]]


@kernel
def view2(heap: np.ndarray, row: np.ndarray) -> np.ndarray:
    """The view of ``heap`` that a ``layout`` row = (offset, rows, columns, 1) cuts out."""
    o = row[0]
    return heap[o:o + row[1] * row[2]].reshape(row[1], row[2])


@kernel
def view3(heap: np.ndarray, row: np.ndarray) -> np.ndarray:
    """The view of ``heap`` that a ``layout`` row = (offset, d0, d1, d2) cuts out."""
    o = row[0]
    return heap[o:o + row[1] * row[2] * row[3]].reshape(row[1], row[2], row[3])


@kernel(entry=True)
def team_decide(first: np.ndarray, reward: np.ndarray, svec: np.ndarray, deciders: np.ndarray, actions: np.ndarray,
                reals: np.ndarray, ints: np.ndarray, layout: np.ndarray, mark: np.ndarray, sources: np.ndarray) -> int:
    """:func:`decide` over the team's arrays cut out of ``reals`` and ``ints`` (:data:`VIEWS`)."""
    return decide(first, reward, svec, deciders, actions, view2(ints, layout[V_KEEPERS_I]),
                  view2(reals, layout[V_KEEPERS_F]), view1(reals, layout[V_WEIGHTS]), view3(ints, layout[V_TRACES]),
                  view2(reals, layout[V_TRACE_VALUES]), view2(ints, layout[V_LAST_TILES]),
                  view3(reals, layout[V_CODERS_F]), view2(ints, layout[V_CODERS_N]), view3(ints, layout[V_CODERS_BASE]),
                  view2(ints, layout[V_LIBRARY]), view3(reals, layout[V_PRQ]), view2(reals, layout[V_UNIFORMS]),
                  view2(ints, layout[V_CURSOR]), sources, mark, view2(reals, layout[V_LAST_STATE]),
                  view2(reals, layout[V_SCRATCH]))


@kernel(entry=True)
def team_end(started: np.ndarray, reward: np.ndarray, reals: np.ndarray, ints: np.ndarray, layout: np.ndarray,
             mark: np.ndarray) -> int:
    """:func:`end` over the team's arrays cut out of ``reals`` and ``ints`` (:data:`VIEWS`)."""
    return end(started, reward, view2(ints, layout[V_KEEPERS_I]), view2(reals, layout[V_KEEPERS_F]),
               view1(reals, layout[V_WEIGHTS]), view3(ints, layout[V_TRACES]), view2(reals, layout[V_TRACE_VALUES]),
               view2(ints, layout[V_LAST_TILES]), view3(reals, layout[V_PRQ]), mark)


@kernel
def team_record(e: int, started: np.ndarray, reals: np.ndarray, ints: np.ndarray, layout: np.ndarray,
                sources: np.ndarray, used: np.ndarray, rec_f: np.ndarray, rec_i: np.ndarray, rec_p: np.ndarray,
                rec_w: np.ndarray, rec_src: np.ndarray) -> bool:
    """After :func:`team_end` of episode ``e`` of a run: what each keeper that ``started`` would
    append to its agents' histories, into row ``e`` of ``rec_f`` (return, undiscounted return,
    PRQ's tau at its choice), ``rec_i`` (steps, PRQ's choice, where its sources begin in
    ``rec_src``), ``rec_p`` and ``rec_w`` (PRQ's probabilities and W); its sources (the policy of
    each step) into ``rec_src`` from ``used[0]`` on. False, and nothing written, when ``rec_src``
    has no room for them."""
    ki = view2(ints, layout[V_KEEPERS_I])
    kf = view2(reals, layout[V_KEEPERS_F])
    prq = view3(reals, layout[V_PRQ])
    need = 0
    for i in range(ki.shape[0]):
        if started[i]:
            need += ki[i, KI_H]
    if used[0] + need > rec_src.shape[0]:
        return False
    for i in range(ki.shape[0]):
        if not started[i]:
            continue
        h = ki[i, KI_H]
        rec_f[e, i, 0] = kf[i, KF_RETURN]
        rec_f[e, i, 1] = kf[i, KF_UNDISCOUNTED]
        rec_f[e, i, 2] = kf[i, KF_TAU_CHOICE]
        rec_i[e, i, 0] = h
        rec_i[e, i, 1] = ki[i, KI_CHOSEN]
        rec_i[e, i, 2] = used[0]
        for j in range(prq.shape[2]):
            rec_p[e, i, j] = prq[i, P_PROBS, j]
            rec_w[e, i, j] = prq[i, P_W, j]
        for t in range(h):
            rec_src[used[0] + t] = sources[i, t]
        used[0] += h
    return True
