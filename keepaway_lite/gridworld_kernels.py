"""The navigation experiment's learning runs as kernels: Q-learning episodes on the grid.

The readable reference is the object-oriented kit: :func:`keepaway_lite.mdp.run_episode`
driving a :class:`~keepaway_lite.reuse.LearningAgent` (a
:class:`~keepaway_lite.learners.QLearner` with an epsilon-greedy, greedy or pi-reuse
strategy) or a :class:`~keepaway_lite.reuse.PRQAgent` on a
:class:`~keepaway_lite.gridworld.GoalTask`. The kernels here do the same, line for line
where they can, over plain arrays; :mod:`keepaway_lite._jit` runs them compiled by Numba
(``kernels("keepaway_lite.gridworld_kernels", "numba")``) or as they are (``"python"``).
``keepaway_lite.course.navigation_demo`` builds their inputs from the objects and fills the
objects in from their outputs; ``tests/test_gridworld_kernels.py`` holds the two together.

**Random numbers.** No kernel draws: ``u`` is a buffer of uniforms in [0, 1) that the
caller's numpy Generator drew (``rng.random(size=...)``, the same doubles as that many
``rng.random()`` calls), read from position ``pos`` on, one value wherever the reference
calls ``rng.random()`` and in the same order: per episode the start cell
(``GoalTask.reset``), PRQ's choice, then per decision the strategy's draws and per move
the two offsets (``GridWorld.sample_next``). A random integer is
:func:`uniform_index` of one uniform, as :func:`keepaway_lite.mdp.uniform_index`. A
driver runs episodes while the buffer holds enough for a whole one (:func:`episode_need`)
and returns where it stopped; the caller refills (unused tail first) and calls again.

**Arrays.** ``q`` (S, A) float64, updated in place; ``outcomes`` (S, A, 3, 3) int64, the
cell reached for along offsets (0, 1, 2) and across offsets (-1, 0, +1)
(``GridWorld.outcomes``); ``starts`` the start cells; ``library`` (n, S) int64, one past
policy's action per state per row; ``psi_h`` (H,) float64, pi-reuse's psi_h for
decisions h = 1 .. H. ``sources`` (K, H) int8 records who chose each action
(:data:`PAST`, :data:`GREEDY`, :data:`RANDOM`: the order of ``reuse.SOURCES``).

**Choices** (the strategy of an episode): :data:`EPSILON_GREEDY` (-1) uses
``p_greedy[k]``, the paper's epsilon, the probability of acting greedily; :data:`GREEDY_ONLY`
(0) is fully greedy (PRQ's new policy); j >= 1 is pi-reuse of ``library[j - 1]``.
"""
from __future__ import annotations

import math

import numpy as np

from keepaway_lite._jit import kernel

PAST, GREEDY, RANDOM = 0, 1, 2
"""Codes of ``sources``: the indices of ``keepaway_lite.reuse.SOURCES``."""
EPSILON_GREEDY, GREEDY_ONLY = -1, 0
"""Choices: epsilon-greedy with ``p_greedy[k]``; fully greedy. j >= 1: pi-reuse of policy j."""


@kernel
def uniform_index(u, n):
    """``floor(u n)`` capped at n - 1: :func:`keepaway_lite.mdp.uniform_index`."""
    i = int(u * n)
    return i if i < n - 1 else n - 1


@kernel
def argmax(q_row, u, pos):
    """:func:`keepaway_lite.learners.argmax`: the largest entry's index, a tie broken by
    one uniform (drawn only when there is a tie). Returns ``(action, pos)``."""
    best = q_row[0]
    for a in range(1, q_row.shape[0]):
        if q_row[a] > best:
            best = q_row[a]
    n_best = 0
    for a in range(q_row.shape[0]):
        if q_row[a] == best:
            n_best += 1
    if n_best == 1:
        pick = 0
    else:
        pick = uniform_index(u[pos], n_best)
        pos += 1
    for a in range(q_row.shape[0]):
        if q_row[a] == best:
            if pick == 0:
                return a, pos
            pick -= 1
    return -1, pos  # not reached


@kernel
def offset_index(u, cut_lo, cut_hi):
    """Index of one axis' offset (0, 1, 2 for -1, 0, +1 off the nominal) from one uniform."""
    if u < cut_lo:
        return 0
    if u < cut_hi:
        return 1
    return 2


@kernel
def choose(q, s, h, choice, p_greedy, library, psi_h, u, pos):
    """One decision: the strategy's ``choose`` (``EpsilonGreedy``, ``Greedy``, ``PiReuse``) at
    decision ``h`` in state ``s``. Returns ``(action, source, pos)``."""
    n_actions = q.shape[1]
    if choice == EPSILON_GREEDY:
        if u[pos] < p_greedy:
            a, pos = argmax(q[s], u, pos + 1)
            return a, GREEDY, pos
        return uniform_index(u[pos + 1], n_actions), RANDOM, pos + 2
    if choice == GREEDY_ONLY:
        a, pos = argmax(q[s], u, pos)
        return a, GREEDY, pos
    p = psi_h[h - 1]
    if u[pos] < p:
        return library[choice - 1, s], PAST, pos + 1
    if u[pos + 1] < 1.0 - p:
        a, pos = argmax(q[s], u, pos + 2)
        return a, GREEDY, pos
    return uniform_index(u[pos + 2], n_actions), RANDOM, pos + 3


@kernel(entry=True)
def episode_need(horizon):
    """The most uniforms one episode can take: start, PRQ's choice, 3 per decision, 2 per move."""
    return 2 + 5 * horizon


@kernel
def episode(q, start, choice, p_greedy, library, psi_h, outcomes, cut_lo, cut_hi, goal, horizon,
            alpha, gamma, return_gamma, u, pos, sources):
    """One episode from ``start`` (``run_episode`` with a ``LearningAgent`` over ``QLearner``):
    choose, move, back up ``q`` (terminal at the goal, bootstrapped otherwise, also at the
    horizon), choose on the updated values. ``return_gamma`` discounts the return (the
    agent's gamma). Returns ``(discounted return, undiscounted return, decisions, pos)``."""
    s = start
    a, src, pos = choose(q, s, 1, choice, p_greedy, library, psi_h, u, pos)
    sources[0] = src
    ret = 0.0
    total = 0.0
    discount = 1.0
    for h in range(1, horizon + 1):
        i = offset_index(u[pos], cut_lo, cut_hi)
        j = offset_index(u[pos + 1], cut_lo, cut_hi)
        pos += 2
        s_next = outcomes[s, a, i, j]
        reward = 1.0 if s_next == goal else 0.0
        ret += discount * reward
        total += reward
        discount *= return_gamma
        if s_next == goal:
            q[s, a] += alpha * (reward - q[s, a])
            return ret, total, h, pos
        best = q[s_next, 0]
        for b in range(1, q.shape[1]):
            if q[s_next, b] > best:
                best = q[s_next, b]
        q[s, a] += alpha * (reward + gamma * best - q[s, a])
        if h == horizon:
            return ret, total, h, pos
        s = s_next
        a, src, pos = choose(q, s, h + 1, choice, p_greedy, library, psi_h, u, pos)
        sources[h] = src
    return ret, total, horizon, pos


@kernel(entry=True)
def learn(q, k, stop, choice, p_greedy, library, psi_h, starts, outcomes, cut_lo, cut_hi, goal, horizon,
          alpha, gamma, return_gamma, u, pos, returns, undiscounted, decisions, sources):
    """Episodes ``k`` .. ``stop - 1`` of one strategy (``choice``; epsilon-greedy reads
    ``p_greedy[k]``), while ``u`` holds a whole episode's uniforms. Writes ``returns[k]``,
    ``undiscounted[k]``, ``decisions[k]``, ``sources[k]``. Returns ``(k, pos)``: the next episode, the next uniform."""
    need = episode_need(horizon)
    while k < stop and pos + need <= u.shape[0]:
        start = starts[uniform_index(u[pos], starts.shape[0])]
        ret, total, n, pos = episode(q, start, choice, p_greedy[k], library, psi_h, outcomes, cut_lo, cut_hi,
                                     goal, horizon, alpha, gamma, return_gamma, u, pos + 1, sources[k])
        returns[k] = ret
        undiscounted[k] = total
        decisions[k] = n
        k += 1
    return k, pos


@kernel
def numpy_sum(x):
    """``np.sum`` of a float64 vector of at most 128 entries in numpy's order (sequential below
    8 entries, else 8 accumulators added pairwise, then the rest), so both engines add alike."""
    n = x.shape[0]
    if n > 128:
        raise ValueError("numpy_sum adds at most 128 entries")
    if n < 8:
        total = 0.0
        for i in range(n):
            total += x[i]
        return total
    r0, r1, r2, r3, r4, r5, r6, r7 = x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7]
    i = 8
    while i < n - n % 8:
        r0 += x[i]
        r1 += x[i + 1]
        r2 += x[i + 2]
        r3 += x[i + 3]
        r4 += x[i + 4]
        r5 += x[i + 5]
        r6 += x[i + 6]
        r7 += x[i + 7]
        i += 8
    total = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        total += x[i]
        i += 1
    return total


@kernel
def selection_probabilities(w, tau, out):
    """PRQ's softmax(tau W) into ``out``, as :func:`keepaway_lite.reuse.selection_probabilities`
    (``p_min`` = 0): the max subtracted, exp of differences below -700 taken as 0."""
    n = w.shape[0]
    z_max = tau * w[0]
    for j in range(1, n):
        if tau * w[j] > z_max:
            z_max = tau * w[j]
    for j in range(n):
        d = tau * w[j] - z_max
        out[j] = math.exp(d) if d > -700.0 else 0.0
    total = numpy_sum(out)
    for j in range(n):
        out[j] = out[j] / total


@kernel
def draw_choice(p, u):
    """The choice drawn with probabilities ``p`` from one uniform, as ``PRQAgent.start``:
    the first index whose cumulative sum exceeds ``u`` times the total."""
    n = p.shape[0]
    cdf = np.empty(n)
    total = 0.0
    for j in range(n):
        total += p[j]
        cdf[j] = total
    x = u * cdf[n - 1]
    for j in range(n):
        if cdf[j] > x:
            return j
    return n - 1


@kernel(entry=True)
def learn_prq(q, k, stop, library, psi_h, starts, outcomes, cut_lo, cut_hi, goal, horizon, alpha, gamma,
              return_gamma, w, counts, tau, tau_step, u, pos, returns, undiscounted, decisions, sources,
              chosen, probabilities, taus, ws):
    """PRQ-Learning episodes ``k`` .. ``stop - 1`` (``PRQAgent``): per episode the start cell,
    then P(Pi_j) = softmax(tau W) over the new policy (0, fully greedy) and ``library``
    (j >= 1, pi-reuse), the choice, the episode, W_j <- (W_j U_j + R)/(U_j + 1), U_j += 1,
    tau += tau_step. ``w`` and ``counts`` are updated in place; per episode it writes the
    choice, the probabilities, the tau used and W after the update. Returns ``(k, pos, tau)``."""
    need = episode_need(horizon)
    while k < stop and pos + need <= u.shape[0]:
        start = starts[uniform_index(u[pos], starts.shape[0])]
        selection_probabilities(w, tau, probabilities[k])
        j = draw_choice(probabilities[k], u[pos + 1])
        ret, total, n, pos = episode(q, start, j, 0.0, library, psi_h, outcomes, cut_lo, cut_hi, goal, horizon,
                                     alpha, gamma, return_gamma, u, pos + 2, sources[k])
        w[j] = (w[j] * counts[j] + ret) / (counts[j] + 1)
        counts[j] += 1
        returns[k] = ret
        undiscounted[k] = total
        decisions[k] = n
        chosen[k] = j
        taus[k] = tau
        ws[k, :] = w
        tau += tau_step
        k += 1
    return k, pos, tau


@kernel(entry=True)
def policy_values(actions, states, outcomes, weights, goal, gamma, tol, max_iter):
    """V^Pi of a deterministic policy, as :meth:`keepaway_lite.gridworld.GoalTask.policy_values`
    and in its order of operations: V <- R_Pi + gamma P_Pi V (goal terminal), the 9 outcomes
    of a move summed as numpy sums them, until the largest change is below ``tol`` (at most
    ``max_iter`` sweeps). Only ``states`` (the free cells) are swept: a wall cell's value
    stays 0. ``weights`` (9,): the outcomes' probabilities, along-major."""
    n = actions.shape[0]
    nxt = np.empty((n, 9), dtype=np.int64)
    reward = np.zeros(n)
    terms = np.empty(9)
    for s in states:
        for i in range(9):
            nxt[s, i] = outcomes[s, actions[s], i // 3, i % 3]
            terms[i] = weights[i] * (1.0 if nxt[s, i] == goal else 0.0)
        reward[s] = numpy_sum(terms)
    v = np.zeros(n)  # v[goal] stays 0: the goal is terminal
    v_new = np.zeros(n)
    for _ in range(max_iter):
        change = 0.0
        for s in states:
            if s == goal:
                continue
            for i in range(9):
                terms[i] = v[nxt[s, i]] * weights[i]
            v_new[s] = reward[s] + gamma * numpy_sum(terms)
            change = max(change, abs(v_new[s] - v[s]))
        if change < tol:
            return v_new
        v, v_new = v_new, v
    return v
