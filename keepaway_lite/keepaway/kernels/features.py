"""The keepers' state variables (WorldModelKeepaway.cc keeperStateVars) as kernels.

The same variables, in the same order, as
:func:`keepaway_lite.keepaway.features.state_from_lists` (whose docstring names
them): K1 is the deciding keeper, the other keepers and the takers are each
sorted by distance to K1 (ties to the lower number), C is the centre (0, 0).
Metres; angles at K1 in degrees, [0, 180].
"""
from __future__ import annotations

import math

import numpy as np

from keepaway_lite._jit import kernel, local_array
from keepaway_lite.keepaway.kernels.physics import hyp, mod_two_pi, stable_order


@kernel(entry=True)
def teammates_by_distance(pos: np.ndarray, n_keepers: int, holder: int, out: np.ndarray) -> None:
    """The keepers other than ``holder`` by distance to it (ties to the lower number) into
    ``out`` (n_keepers - 1,): action k passes to ``out[k - 1]``."""
    hx = pos[holder, 0]
    hy = pos[holder, 1]
    m = 0
    dist = local_array(n_keepers - 1, np.float64)
    for i in range(n_keepers):
        if i == holder:
            continue
        d = hyp(pos[i, 0] - hx, pos[i, 1] - hy)
        # insertion into the sorted prefix; equal distances keep the lower number first
        k = m
        while k > 0 and dist[k - 1] > d:
            dist[k] = dist[k - 1]
            out[k] = out[k - 1]
            k -= 1
        dist[k] = d
        out[k] = i
        m += 1


@kernel(entry=True)
def keeper_state(pos: np.ndarray, n_keepers: int, n_takers: int, holder: int, out: np.ndarray) -> None:
    """The 1 + 4(N-1) + 2M state variables of keeper ``holder`` (K1) into ``out``."""
    n = n_keepers + n_takers
    hx = pos[holder, 0]
    hy = pos[holder, 1]
    nk1 = n_keepers - 1
    ks = local_array(nk1, np.int64)
    teammates_by_distance(pos, n_keepers, holder, ks)
    dist = local_array(n, np.float64)
    dirs = local_array(n, np.float64)
    for i in range(n):
        dist[i] = hyp(pos[i, 0] - hx, pos[i, 1] - hy)
        dirs[i] = math.atan2(pos[i, 1] - hy, pos[i, 0] - hx)
    ts = local_array(n_takers, np.int64)
    stable_order(dist, n_keepers, n_takers, ts)
    two_pi = 2.0 * math.pi
    deg = 180.0 / math.pi
    out[0] = hyp(hx, hy)
    j = 1
    for a in range(nk1):
        out[j] = dist[ks[a]]
        j += 1
    for b in range(n_takers):
        out[j] = dist[ts[b]]
        j += 1
    for a in range(nk1):
        out[j] = hyp(pos[ks[a], 0], pos[ks[a], 1])
        j += 1
    for b in range(n_takers):
        out[j] = hyp(pos[ts[b], 0], pos[ts[b], 1])
        j += 1
    for a in range(nk1):
        k = ks[a]
        best = math.inf
        for b in range(n_takers):
            t = ts[b]
            d = hyp(pos[k, 0] - pos[t, 0], pos[k, 1] - pos[t, 1])
            if d < best:
                best = d
        out[j] = best
        j += 1
    for a in range(nk1):
        k = ks[a]
        best = 180.0
        for b in range(n_takers):
            t = ts[b]
            if dist[k] == 0.0 or dist[t] == 0.0:
                ang = 0.0
            else:
                ang = abs(mod_two_pi(dirs[k] - dirs[t]))
                if ang > math.pi:
                    ang = two_pi - ang
                ang *= deg
            if ang < best:
                best = ang
        out[j] = best
        j += 1
