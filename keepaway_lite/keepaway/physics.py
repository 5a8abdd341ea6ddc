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

The arithmetic is in kernels (:mod:`keepaway_lite.keepaway.kernels.physics`): steps
1-3 before pymunk's step, 5-6 after it. pymunk moves the bodies (step 4) and finds
the overlapping pairs (its arbiters; its own contact solver moves no position, and the
velocities it touches are set anew each cycle); the push-apart is one pass over the
pairs, where the server repeats up to 10 times. The state moves in and out of the
pymunk Space through ``pymunk.batch``: every body's position and velocity from one
numpy record array in, every position and every contact out, one call each, not
one property call per body and no Python callback.

The state is numpy arrays: ``pos`` and ``vel`` (N + 1, 2) for the players
(keepers 0..N_k-1, takers after them) and the ball (last row), ``ang`` (N,) the
body directions; ``px, py, vx, vy, angle`` are views of them, ``bx, by, bvx,
bvy`` the ball's. Writing into them moves the body (the next step hands pymunk
the positions). Noise comes from the world's numpy Generator, drawn in blocks.
Units: metres, m/cycle, degrees; +x right, +y up, angles counter-clockwise
from +x in (-180, 180].
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np
import pymunk
import pymunk.batch as pmbatch

from keepaway_lite._jit import check_engine, kernels
from keepaway_lite.keepaway.config import KeepawayConfig
from keepaway_lite.keepaway.kernels import layout as L
from keepaway_lite.keepaway.kernels.physics import normalize_angle

__all__ = ["NOISE_BLOCK", "World", "actual_turn", "kick_power_rate", "normalize_angle"]

_DEG = math.pi / 180.0
NOISE_BLOCK = 2048
"""Uniform noise draws buffered at a time."""



def kick_power_rate(cfg: KeepawayConfig, dist: float, dir_diff: float) -> float:
    """Effective kick power rate for a ball at centre distance ``dist`` (m) and
    absolute angle ``dir_diff`` (degrees, 0..180) from the body direction.

    ``kick_power_rate * (1 - 0.25 dir_diff/180 - 0.25 (dist - 0.385)/0.7)`` with
    the default sizes; 0 when the ball is not kickable.
    """
    return float(kernels("keepaway_lite.keepaway.kernels.physics", "python").kick_power_rate(
        L.params_vector(cfg), dist, dir_diff))


def actual_turn(cfg: KeepawayConfig, moment: float, speed: float, noise: float = 0.0) -> float:
    """Body turn in degrees for a turn ``moment`` at ``speed`` m/cycle; ``noise`` in [-1, 1]."""
    m = max(-cfg.max_moment, min(cfg.max_moment, moment))
    return m * (1.0 + cfg.player_rand * noise) / (1.0 + cfg.inertia_moment * speed)


SPATIAL_HASH_CELL = 4.0
"""The side (m) of a cell of pymunk's spatial hash (a player is 0.6 m wide and moves up to 1 m a cycle)."""
SPATIAL_HASH_CELLS = 50
"""The size of its table of cells (pymunk's ``count``): pymunk clears the table every step, so a small
one; with these two the fastest of five settings tried, and of the tree, in best-of-four runs."""


class _SpaceLink:
    """The pymunk Space of a World and the batch records that move its state in one call.

    ``push()`` sets every body's position and velocity from the record array ``xv`` (N + 1,
    4: x, y, vx, vy), ``step()`` advances pymunk one cycle, ``pull()`` returns the bodies'
    positions (N + 1, 2) and the space's contacts (body A's id, body B's id, contact points
    per arbiter, as uint64; their number goes into ``S[S_N_PAIRS]``), views valid until the
    next ``pull``. The calls go straight to the C functions ``pymunk.batch`` wraps, with its
    records made once. pymunk finds the overlapping pairs; its own contact solver only
    touches the bodies' velocities (``collision_bias`` 1: no push of the positions), which
    the next cycle sets anew, so the push-apart of step 6 is the kernels'.
    """

    def __init__(self, cfg: KeepawayConfig, record: np.ndarray, S: np.ndarray) -> None:
        n = cfg.n_keepers + cfg.n_takers
        self.space = pymunk.Space()
        self.space.iterations = 1
        # pymunk's spatial hash, not its default tree: the bodies move about a metre a cycle, more
        # than the tree's margin, so the tree took every body out and back in each step (a fifth of
        # a 5v4 run went to pymunk); with the hash 4v3 and 5v4 run 4-9% faster, 3v2 as fast. The same
        # episodes: the index only finds the overlapping pairs, which the kernels sort before use.
        self.space.use_spatial_hash(SPATIAL_HASH_CELL, SPATIAL_HASH_CELLS)
        self.space.collision_bias = 1.0  # pow(bias, dt) = 1: the solver never moves a position
        self.bodies: list[pymunk.Body] = []
        for i in range(n + 1):  # the ball is the last body; batch records follow this order
            body = pymunk.Body(1.0, float("inf"))
            shape = pymunk.Circle(body, cfg.ball_size if i == n else cfg.player_size)
            shape.friction = 0.0
            shape.elasticity = 0.0
            self.space.add(body, shape)
            self.bodies.append(body)
        self.body_ids = np.array([b.id for b in self.bodies], dtype=np.uint64)
        self.n = n
        self.S = S
        self._record = record  # (N + 1, 4) x, y, vx, vy: pymunk reads it in place
        flags = pmbatch.BodyFields.POSITION | pmbatch.BodyFields.VELOCITY
        if pmbatch.get_body_layout(flags).float_stride != 4:  # pragma: no cover - another pymunk layout
            raise RuntimeError("pymunk.batch's POSITION | VELOCITY record is not (x, y, vx, vy)")
        self._contact_fields = (pmbatch.ArbiterFields.BODY_A_ID | pmbatch.ArbiterFields.BODY_B_ID
                                | pmbatch.ArbiterFields.CONTACT_COUNT)
        if pmbatch.get_arbiter_layout(self._contact_fields).int_stride != 3:  # pragma: no cover
            raise RuntimeError("pymunk.batch's arbiter record is not (body A, body B, contacts)")
        self._set_fields = flags
        self._set_buffer = pmbatch.Buffer()
        self._set_buffer.set_float_buf(self._record)
        self._get_buffer = pmbatch.Buffer()
        self._arb_buffer = pmbatch.Buffer()
        self._fast = self._bind()
        self._views: list[Any] = [None, -1, None, -1]  # positions view, its capacity; contacts view, capacity

    def _bind(self) -> tuple[Any, ...] | None:
        """The C-level handles of pymunk.batch's set and gets (None: use its Python functions)."""
        try:
            from pymunk._chipmunk import ffi, lib

            def data(fields: Any, buf: pmbatch.Buffer) -> Any:
                d = ffi.new("pmBatchedData *")
                d.fields = fields.value
                d.floatArray = buf._float_arr
                d.intArray = buf._int_arr
                return d

            self._step = lib.cpSpaceStep
            return (ffi, lib.cpSpaceEachBody, self.space._space,
                    ffi.addressof(lib, "pmSpaceBodySetIteratorFuncBatched"), data(self._set_fields, self._set_buffer),
                    ffi.addressof(lib, "pmSpaceBodyGetIteratorFuncBatched"),
                    data(pmbatch.BodyFields.POSITION, self._get_buffer),
                    lib.cpSpaceEachCachedArbiter, ffi.addressof(lib, "pmSpaceArbiterIteratorFuncBatched"),
                    data(self._contact_fields, self._arb_buffer))
        except (ImportError, AttributeError):  # pragma: no cover - pymunk without these internals
            return None

    def native(self) -> tuple[Any, ...] | None:
        """What :func:`keepaway_lite.keepaway.kernels.run.play_run` needs to call pymunk's C functions
        itself: the positions and contacts views, the (num, max) views of the batch arrays, the space,
        ctypes handles of ``cpSpaceEachBody``, ``cpSpaceEachCachedArbiter`` and ``cpSpaceStep``, and the
        batch iterators with their records (as addresses). The get and contact arrays are grown first
        so that pymunk never reallocates them under the views (every pair of bodies fits). None
        where pymunk's internals differ (the Python loop is used then)."""
        if self._fast is None:
            return None
        if getattr(self, "_native", None) is not None:
            return self._native
        import ctypes

        ffi, each, space, set_fn, set_data, get_fn, get_data, each_arb, arb_fn, arb_data = self._fast
        from pymunk._chipmunk import lib

        fa, ia = self._get_buffer._float_arr, self._arb_buffer._int_arr
        pairs = (self.n + 1) * self.n // 2
        while fa.max < 2 * (self.n + 1) + 8:
            lib.pmFloatArrayPush(fa, 0.0)
        while ia.max < 6 * pairs + 16:
            lib.pmIntArrayPush(ia, 0)
        fa.num = ia.num = 0

        def addr(x: Any) -> int:
            return int(ffi.cast("uintptr_t", x))

        def nm(arr: Any) -> np.ndarray:  # the struct's first two fields: int num, int max
            return np.frombuffer(ffi.buffer(arr, 8), dtype=np.int32)

        moved = np.frombuffer(ffi.buffer(fa.arr, 8 * 2 * (self.n + 1)), dtype=np.float64).reshape(self.n + 1, 2)
        contacts = np.frombuffer(ffi.buffer(ia.arr, 8 * ia.max), dtype=np.uint64)
        i64 = ctypes.c_int64
        each_body = ctypes.CFUNCTYPE(None, i64, i64, i64)(addr(ffi.addressof(lib, "cpSpaceEachBody")))
        each_arbiter = ctypes.CFUNCTYPE(None, i64, i64, i64)(addr(ffi.addressof(lib, "cpSpaceEachCachedArbiter")))
        space_step = ctypes.CFUNCTYPE(None, i64, ctypes.c_double)(addr(ffi.addressof(lib, "cpSpaceStep")))
        self._native = (moved, contacts, nm(self._set_buffer._float_arr), nm(fa), nm(ia), addr(space), each_body,
                        each_arbiter, space_step, addr(set_fn), addr(set_data), addr(get_fn), addr(get_data),
                        addr(arb_fn), addr(arb_data))
        return self._native

    def push(self) -> None:
        """Every body's position and velocity from the record array, in one call."""
        if self._fast is not None:
            _, each, space, set_fn, set_data = self._fast[:5]
            self._set_buffer._float_arr.num = 0
            each(space, set_fn, set_data)
        else:  # pragma: no cover
            pmbatch.set_space_bodies(self.space, self._set_fields, self._set_buffer)

    def step(self) -> None:
        """pymunk's step of one cycle (``cpSpaceStep`` itself: nothing is added or removed
        during a step here, so Space.step's bookkeeping has nothing to do)."""
        if self._fast is not None:
            space = self.space
            space._locked = True
            try:
                self._step(self._fast[2], 1.0)
            finally:
                space._locked = False
        else:  # pragma: no cover
            self.space.step(1.0)

    def pull(self) -> tuple[np.ndarray, np.ndarray]:
        """The bodies' positions (N + 1, 2) and the contact records (see the class docstring)."""
        views = self._views
        if self._fast is None:  # pragma: no cover
            self._get_buffer.clear()
            pmbatch.get_space_bodies(self.space, pmbatch.BodyFields.POSITION, self._get_buffer)
            self._arb_buffer.clear()
            pmbatch.get_space_arbiters(self.space, self._contact_fields, self._arb_buffer)
            ints = np.frombuffer(self._arb_buffer.int_buf(), dtype=np.uint64)
            self.S[L.S_N_PAIRS] = ints.size // 3
            return (np.frombuffer(self._get_buffer.float_buf(), dtype=np.float64).reshape(self.n + 1, 2),
                    ints.copy() if ints.size else np.zeros(3, dtype=np.uint64))
        ffi, each, space, _, _, get_fn, get_data, each_arb, arb_fn, arb_data = self._fast
        fa = self._get_buffer._float_arr
        fa.num = 0
        each(space, get_fn, get_data)
        if fa.max != views[1] or views[0] is None:  # (re)allocated by pymunk
            views[1] = fa.max
            views[0] = np.frombuffer(ffi.buffer(fa.arr, 8 * 2 * (self.n + 1)),
                                     dtype=np.float64).reshape(self.n + 1, 2)
        ia = self._arb_buffer._int_arr
        ia.num = 0
        each_arb(space, arb_fn, arb_data)
        self.S[L.S_N_PAIRS] = ia.num // 3
        if ia.max != views[3] or views[2] is None:
            views[3] = ia.max
            views[2] = (np.frombuffer(ffi.buffer(ia.arr, 8 * ia.max), dtype=np.uint64) if ia.max >= 3
                        else np.zeros(3, dtype=np.uint64))
        return views[0], views[2]


class World:
    """Players (keepers ``0..N-1``, takers ``N..N+M-1``) and the ball on a pymunk Space.

    Arrays (numpy, read by the kernels): ``pos``, ``vel`` (N + 1, 2), ``ang`` (N,);
    ``last_speed`` (N,) each player's speed for the last move (m/cycle, after the limit
    and noise); ``collisions`` the number of overlapping pairs resolved in the last step.
    ``engine``: ``"numba"`` (compiled kernels) or ``"python"`` (the same kernels uncompiled).
    A World can be pickled and deep-copied (its pymunk Space is rebuilt from the arrays).
    """

    def __init__(self, cfg: KeepawayConfig, rng: np.random.Generator, engine: str | None = None) -> None:
        self.cfg = cfg
        self.rng = rng
        self.engine = check_engine(engine or cfg.engine)
        n = cfg.n_keepers + cfg.n_takers
        self.n_players = n
        self.P = L.params_vector(cfg)
        self.S = np.zeros(L.N_STATE, dtype=np.int64)
        self.pos = np.zeros((n + 1, 2))
        self.vel = np.zeros((n + 1, 2))
        self.ang = np.zeros(n)
        self.last_speed = np.zeros(n)
        self.cmd_kind = np.zeros(n, dtype=np.int64)
        self.cmd_val = np.zeros(n)
        self.kick_acc = np.zeros(2)
        self.xv = np.zeros((n + 1, 4))
        self.noise_buffer = np.zeros(NOISE_BLOCK)
        # a cycle reads at most 3 draws a player, 2 for the ball and 1 a pair of bodies pushed apart
        self.S[L.S_NOISE_END] = NOISE_BLOCK - (3 * n + 2 + n * (n + 1) // 2)
        self.reset_noise()
        self._link()

    def _link(self) -> None:
        self._phys = kernels("keepaway_lite.keepaway.kernels.physics", self.engine)
        self.space_link = _SpaceLink(self.cfg, self.xv, self.S)
        self.space = self.space_link.space
        self.bodies = self.space_link.bodies

    # -- pickling: the arrays travel, the pymunk Space is made anew ------------------
    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        for k in ("_phys", "space_link", "space", "bodies"):
            state.pop(k, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._link()

    # -- views ---------------------------------------------------------------------------
    @property
    def px(self) -> np.ndarray:
        """Players' x positions, m (a view: writing moves the player)."""
        return self.pos[:-1, 0]

    @property
    def py(self) -> np.ndarray:
        """Players' y positions, m (a view)."""
        return self.pos[:-1, 1]

    @property
    def vx(self) -> np.ndarray:
        """Players' x velocities after the last decay, m/cycle (a view)."""
        return self.vel[:-1, 0]

    @property
    def vy(self) -> np.ndarray:
        """Players' y velocities after the last decay, m/cycle (a view)."""
        return self.vel[:-1, 1]

    @property
    def angle(self) -> np.ndarray:
        """Players' body directions, degrees in (-180, 180] (a view)."""
        return self.ang

    def _ball(i: int, j: int, doc: str) -> property:  # type: ignore[misc]
        def get(self: "World") -> float:
            return float((self.pos if i == 0 else self.vel)[-1, j])

        def put(self: "World", value: float) -> None:
            (self.pos if i == 0 else self.vel)[-1, j] = value
        return property(get, put, doc=doc)

    bx = _ball(0, 0, "The ball's x position, m.")
    by = _ball(0, 1, "The ball's y position, m.")
    bvx = _ball(1, 0, "The ball's x velocity after the last decay, m/cycle.")
    bvy = _ball(1, 1, "The ball's y velocity after the last decay, m/cycle.")
    del _ball

    @property
    def last_ball_speed(self) -> float:
        """The ball's speed for the last move (after the limit and noise), m/cycle."""
        return math.hypot(self.xv[-1, 2], self.xv[-1, 3])

    @property
    def collisions(self) -> int:
        """Overlapping pairs pymunk reported in the last step."""
        return int(self.S[L.S_COLLISIONS])

    # -- randomness -------------------------------------------------------------
    def reset_noise(self) -> None:
        """Drop buffered noise (after the generator is reseeded): the next cycle draws anew."""
        self.S[L.S_NOISE_POS] = NOISE_BLOCK

    def refill_noise(self) -> None:
        """Refill the noise buffer from the world's Generator, the unused draws first."""
        buf = self.noise_buffer
        i = int(self.S[L.S_NOISE_POS])
        tail = NOISE_BLOCK - i
        if tail > 0:
            buf[:tail] = buf[i:].copy()
        buf[tail:] = self.rng.uniform(-1.0, 1.0, NOISE_BLOCK - tail)
        self.S[L.S_NOISE_POS] = 0

    def ensure_noise(self) -> None:
        """Refill the noise buffer if a cycle might run out of draws."""
        if self.S[L.S_NOISE_POS] > self.S[L.S_NOISE_END]:
            self.refill_noise()

    def noise(self) -> float:
        """One draw of U[-1, 1) from the world's noise stream."""
        self.ensure_noise()
        i = int(self.S[L.S_NOISE_POS])
        self.S[L.S_NOISE_POS] = i + 1
        return float(self.noise_buffer[i])

    # -- placing ----------------------------------------------------------------
    def place(self, players: list[tuple[float, float]], ball: tuple[float, float]) -> None:
        """Move the players and the ball there with zero velocity (angles kept)."""
        for i, (x, y) in enumerate(players):
            self.pos[i] = (float(x), float(y))
        self.pos[-1] = (float(ball[0]), float(ball[1]))
        self.vel[...] = 0.0
        self.sync_space()
        self.clear_commands()

    def sync_space(self, velocities: bool = True) -> None:
        """Hand pymunk the arrays' positions (and velocities) now."""
        self.xv[:, :2] = self.pos
        if velocities:
            self.xv[:, 2:] = self.vel
        self.space_link.push()

    # -- commands ---------------------------------------------------------------
    def clear_commands(self) -> None:
        """Forget the commands of the cycle."""
        self._phys.clear_commands(self.cmd_kind, self.cmd_val, self.kick_acc)

    def dash(self, i: int, power: float) -> None:
        """Player ``i`` dashes with ``power`` in [-max_power, max_power] along its body."""
        self._phys.dash(self.P, self.cmd_kind, self.cmd_val, i, float(power))

    def turn(self, i: int, moment: float) -> None:
        """Player ``i`` turns by ``moment`` degrees (before inertia and noise)."""
        self._phys.turn(self.cmd_kind, self.cmd_val, i, float(moment))

    def ball_distance(self, i: int) -> float:
        """Centre distance from player ``i`` to the ball, m."""
        return math.hypot(self.bx - self.px[i], self.by - self.py[i])

    def kick_rate(self, i: int) -> float:
        """Effective kick power rate of player ``i`` now (0 when not kickable)."""
        return float(self._phys.kick_rate(self.P, self.pos, self.ang, i))

    def kick(self, i: int, power: float, direction: float) -> bool:
        """Player ``i`` kicks with ``power`` toward ``direction`` degrees relative to its body.

        Returns False (and does nothing) when the ball is not kickable.
        """
        return bool(self._phys.kick(self.P, self.pos, self.ang, self.kick_acc, i, float(power), float(direction)))

    # -- the cycle --------------------------------------------------------------
    def before_step(self) -> None:
        """Steps 1-3: the velocities pymunk moves the bodies by, into ``xv``."""
        self.ensure_noise()
        vnew = np.empty((self.n_players + 1, 2))
        self._phys.velocities_before_step(self.P, self.S, self.vel, self.ang, self.cmd_kind, self.cmd_val,
                                          self.kick_acc, self.noise_buffer, vnew, self.last_speed)
        self.xv[:, :2] = self.pos
        self.xv[:, 2:] = vnew
        self.S[L.S_N_PAIRS] = 0

    def pymunk_step(self) -> tuple[np.ndarray, np.ndarray]:
        """Step 4 by pymunk: positions and velocities in, one step, the moved positions and the
        contacts out (:meth:`_SpaceLink.pull`)."""
        link = self.space_link
        link.push()
        link.step()
        return link.pull()

    def after_step(self, moved: np.ndarray, contacts: np.ndarray) -> None:
        """Steps 5-6: decay and push-apart (the next step hands pymunk the pushed positions)."""
        self._phys.after_step(self.P, self.S, moved, self.pos, self.vel, self.xv[:, 2:].copy(),
                              contacts, self.space_link.body_ids, self.noise_buffer)

    def step(self) -> None:
        """Advance one cycle (see the module docstring for the order)."""
        self.before_step()
        self.after_step(*self.pymunk_step())
        self.clear_commands()
