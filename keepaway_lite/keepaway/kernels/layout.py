"""Where each number lives in the arrays the simulator's kernels share (no kernels here).

The kernels take the simulator's parameters as one float64 vector ``P`` built by
:func:`params_vector` from a :class:`~keepaway_lite.keepaway.config.KeepawayConfig`
(the index constants ``P_*`` name its entries), and the few integers they keep
between calls in one int64 vector ``S`` (``S_*``). Numba reads the constants as
compile-time numbers.
"""
from __future__ import annotations

import math

import numpy as np

# -- P: parameters (float64) --------------------------------------------------------
P_N_KEEPERS = 0
P_N_TAKERS = 1
P_LENGTH = 2
P_WIDTH = 3
P_BALL_DECAY = 4
P_BALL_SIZE = 5
P_BALL_SPEED_MAX = 6
P_BALL_ACCEL_MAX = 7
P_BALL_RAND = 8
P_PLAYER_DECAY = 9
P_PLAYER_SIZE = 10
P_PLAYER_SPEED_MAX = 11
P_PLAYER_ACCEL_MAX = 12
P_PLAYER_RAND = 13
P_DASH_POWER_RATE = 14
P_KICK_POWER_RATE = 15
P_KICKABLE_MARGIN = 16
P_INERTIA_MOMENT = 17
P_MAX_POWER = 18
P_MAX_MOMENT = 19
P_COLLISION_FACTOR = 20
P_TURNOVER_CYCLES = 21
P_WHEN_TO_TURN_ANGLE = 22
P_INTERCEPT_MAX_CYCLES = 23
P_INTERCEPT_CLOSE_CYCLES = 24
P_DASH_BACK_DISTANCE = 25
P_PASS_END_SPEED = 26
P_WHEN_TO_KICK = 27
P_PASS_POWER_LIMIT = 28
P_PASS_POWER_LIMIT_OPP = 29
P_PASS_OPP_DISTANCE = 30
P_HOLD_OPP_DISTANCE = 31
P_HOLD_SHIELD_ANGLE = 32
P_KEEPER_HOLD_RATIO = 33
P_TAKER_HOLD_RATIO = 34
P_HOLD_SPOT_TOLERANCE = 35
P_GETOPEN_BUFFER = 36
P_CONE_HALF = 37          # atan(pass_cone_width), radians
P_MARK_MOST_OPEN = 38     # 1.0 for mark_rule "most-open", 0.0 for "framework"
P_MARK_DISTANCE = 39
P_MARK_X_SHIFT = 40
P_MARK_TURN_ANGLE = 41
P_MARK_NEAR_DISTANCE = 42
P_MARK_FACE_ANGLE = 43
P_KICKABLE_DISTANCE = 44  # player_size + ball_size + kickable_margin
P_ROLL = 45               # 1 / (1 - player_decay): a player's rolled-out displacement per m/cycle
P_DASH_STEP = 46          # largest distance gained per cycle of the full-dash table, + 1e-9
P_PER_SECOND = 47         # cycles per second (1 / cycle_seconds)
N_PARAMS = 48

# -- S: integers kept between calls (int64) -----------------------------------------
S_CYCLE = 0          # cycles since the episode began
S_TAKE_TIME = 1      # the referee's turnover counter
S_DONE = 2           # 0 playing, 1 over
S_ENDED_BY = 3       # 0 playing, 1 out, 2 turnover
S_PASS_FROM = 4      # keeper a pass in flight came from (-1: none)
S_PASS_TARGET = 5    # keeper it goes to (-1: none)
S_NOISE_POS = 6      # next unused entry of the noise buffer
S_FASTEST = 7        # the keeper fastest to the ball this cycle
S_KEEPER_HAS_BALL = 8
S_MARK = 9           # the keeper the marking takers mark this cycle (-1: not needed)
S_CLOSEST = 10       # the player closest to the ball
S_N_PAIRS = 11       # overlapping pairs pymunk reported in the last step
S_COLLISIONS = 12    # pairs resolved in the last step
S_NOISE_END = 13     # the noise buffer must be refilled once S_NOISE_POS passes this
S_ATTENTION = 14     # set by the cycle when the noise buffer runs low (the caller refills it)
S_N_DECIDERS = 15    # keepers that decide next cycle (kernels.run.play_run)
S_PLAYED = 16        # cycles play() has run in this episode
N_STATE = 17

# -- E: per keeper, the episode's decision bookkeeping (int64, shape (N, E_COLUMNS)) --
E_DECISIONS = 0      # decisions made (follow-through kicks excluded)
E_LAST_CYCLE = 1     # last cycle the ball was kickable for it
E_LAST_DECISION = 2  # cycle of its last decision
E_LAST_ACTION = 3    # its last action (-1: none yet)
E_STARTED = 4        # 1 once it has decided in this episode
E_COLUMNS = 5

#: Command kinds of a player in one cycle (``cmd_kind``).
CMD_NONE = 0
CMD_DASH = 1
CMD_TURN = 2

#: Values of ``S[S_ENDED_BY]``.
ENDED_OUT = 1
ENDED_TURNOVER = 2


def dash_distance_table(cfg, n: int) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Distance (m) covered after k = 0..n full-power dashes from rest (no noise)."""
    acc = min(cfg.max_power * cfg.dash_power_rate, cfg.player_accel_max)
    v = 0.0
    d = [0.0]
    for _ in range(n):
        v = min(v + acc, cfg.player_speed_max)
        d.append(d[-1] + v)
        v *= cfg.player_decay
    return np.asarray(d)


def params_vector(cfg) -> np.ndarray:  # type: ignore[no-untyped-def]
    """The parameter vector ``P`` of a KeepawayConfig (float64, length N_PARAMS)."""
    p = np.zeros(N_PARAMS)
    p[P_N_KEEPERS] = cfg.n_keepers
    p[P_N_TAKERS] = cfg.n_takers
    p[P_LENGTH] = cfg.field_length
    p[P_WIDTH] = cfg.field_width
    p[P_BALL_DECAY] = cfg.ball_decay
    p[P_BALL_SIZE] = cfg.ball_size
    p[P_BALL_SPEED_MAX] = cfg.ball_speed_max
    p[P_BALL_ACCEL_MAX] = cfg.ball_accel_max
    p[P_BALL_RAND] = cfg.ball_rand
    p[P_PLAYER_DECAY] = cfg.player_decay
    p[P_PLAYER_SIZE] = cfg.player_size
    p[P_PLAYER_SPEED_MAX] = cfg.player_speed_max
    p[P_PLAYER_ACCEL_MAX] = cfg.player_accel_max
    p[P_PLAYER_RAND] = cfg.player_rand
    p[P_DASH_POWER_RATE] = cfg.dash_power_rate
    p[P_KICK_POWER_RATE] = cfg.kick_power_rate
    p[P_KICKABLE_MARGIN] = cfg.kickable_margin
    p[P_INERTIA_MOMENT] = cfg.inertia_moment
    p[P_MAX_POWER] = cfg.max_power
    p[P_MAX_MOMENT] = cfg.max_moment
    p[P_COLLISION_FACTOR] = cfg.collision_velocity_factor
    p[P_TURNOVER_CYCLES] = cfg.turnover_cycles
    p[P_WHEN_TO_TURN_ANGLE] = cfg.when_to_turn_angle
    p[P_INTERCEPT_MAX_CYCLES] = cfg.intercept_max_cycles
    p[P_INTERCEPT_CLOSE_CYCLES] = cfg.intercept_close_cycles
    p[P_DASH_BACK_DISTANCE] = cfg.dash_back_distance
    p[P_PASS_END_SPEED] = cfg.pass_end_speed
    p[P_WHEN_TO_KICK] = cfg.when_to_kick
    p[P_PASS_POWER_LIMIT] = cfg.pass_power_limit
    p[P_PASS_POWER_LIMIT_OPP] = cfg.pass_power_limit_opp
    p[P_PASS_OPP_DISTANCE] = cfg.pass_opp_distance
    p[P_HOLD_OPP_DISTANCE] = cfg.hold_opp_distance
    p[P_HOLD_SHIELD_ANGLE] = cfg.hold_shield_angle
    p[P_KEEPER_HOLD_RATIO] = cfg.keeper_hold_ratio
    p[P_TAKER_HOLD_RATIO] = cfg.taker_hold_ratio
    p[P_HOLD_SPOT_TOLERANCE] = cfg.hold_spot_tolerance
    p[P_GETOPEN_BUFFER] = cfg.getopen_buffer
    p[P_CONE_HALF] = math.atan(cfg.pass_cone_width)
    p[P_MARK_MOST_OPEN] = 1.0 if cfg.mark_rule == "most-open" else 0.0
    p[P_MARK_DISTANCE] = cfg.mark_distance
    p[P_MARK_X_SHIFT] = cfg.mark_x_shift
    p[P_MARK_TURN_ANGLE] = cfg.mark_turn_angle
    p[P_MARK_NEAR_DISTANCE] = cfg.mark_near_distance
    p[P_MARK_FACE_ANGLE] = cfg.mark_face_angle
    p[P_KICKABLE_DISTANCE] = cfg.kickable_distance
    p[P_ROLL] = 1.0 / (1.0 - cfg.player_decay) if cfg.player_decay < 1.0 else 1e6
    dash = dash_distance_table(cfg, 4 * cfg.intercept_max_cycles + 60)
    p[P_DASH_STEP] = float(np.max(np.diff(dash))) + 1e-9
    p[P_PER_SECOND] = 1.0 / cfg.cycle_seconds
    return p


def getopen_grid(cfg) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    """The GetOpen grid points (x, y), m: ``getopen_grid`` squared points over the middle
    ``1 - 2 getopen_margin`` of the region, x-major."""
    g, m = cfg.getopen_grid, cfg.getopen_margin
    xs = np.linspace(-cfg.field_length / 2 * (1 - 2 * m), cfg.field_length / 2 * (1 - 2 * m), g)
    ys = np.linspace(-cfg.field_width / 2 * (1 - 2 * m), cfg.field_width / 2 * (1 - 2 * m), g)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    return np.ascontiguousarray(gx.ravel()), np.ascontiguousarray(gy.ravel())
