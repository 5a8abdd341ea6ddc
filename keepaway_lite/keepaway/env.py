"""Keepaway episodes: the referee, the keepers' decision points, the agent protocol.

``KeepawayEnv`` runs N keepers against M takers at 100 ms cycles on the
:mod:`~keepaway_lite.keepaway.physics` world with the fixed skills of
:mod:`~keepaway_lite.keepaway.skills`. Only the ball holder's choice is
learned: an Agent (``start(state) -> action``, ``step(reward, state) ->
action``, ``end(reward)``; see ARCHITECTURE.md) per keeper, indexed by the
keeper's physical number 0..N-1.

One cycle is the kernels of :mod:`keepaway_lite.keepaway.kernels.cycle` around
pymunk's step: who decides, the deciders' agents, everyone's commands and the
motion model, pymunk, the decay, the next cycle's analysis and the referee.
:meth:`KeepawayEnv.step_cycle` runs one cycle with any Python agents; an
animation calls :meth:`begin_episode`, then :meth:`step_cycle` and :meth:`frame`
in turn. :meth:`KeepawayEnv.run_episode` plays a whole episode the same way, or,
when the agents are learning keepers the compiled team can take over
(:class:`~keepaway_lite.keepaway.team.CompiledTeam`), with their decisions in
kernels too: the same cycles, the same decisions, the same learning.

Why one module: the environment is one object, the episode's loop (reset, the decision
points, the referee's end, the engines' two paths, pickling mid-episode), whose parts share
its state; the physics, the skills, the features and the team it drives each have their own.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol, Sequence

import numpy as np

from keepaway_lite._jit import kernels
from keepaway_lite._seeds import generator_states
from keepaway_lite._validate import check_int
from keepaway_lite.keepaway.config import KeepawayConfig
from keepaway_lite.keepaway.kernels import layout as L
from keepaway_lite.keepaway.kernels import run as R
from keepaway_lite.keepaway.physics import World
from keepaway_lite.mdp import Domain, uniform_index
from keepaway_lite.state_variables import state_variable_names

CYCLE_KERNELS = "keepaway_lite.keepaway.kernels.cycle"
"""The module of the cycle's kernels (:func:`keepaway_lite._jit.kernels` compiles it)."""
RUN_KERNELS = "keepaway_lite.keepaway.kernels.run"
"""The module of the kernel that plays episodes and runs of them (``play_run``)."""
RUN_SOURCES = 16
"""Room for this many steps' sources a keeper and an episode in a run's records at first (it grows)."""

# why kernels.run.play_run hands back (its PLAY_* constants), and what it is given without a team
PLAY_OVER, PLAY_DECIDE, PLAY_TEAM, PLAY_NOISE, PLAY_LIMIT = 0, 1, 2, 3, 4
_NO_TEAM = (np.zeros(1), np.zeros(1, dtype=np.int64), np.zeros((1, 4), dtype=np.int64), np.zeros(1, dtype=np.bool_))
_NO_SOURCES = np.zeros((1, 1), dtype=np.int64)
# what kernels.run.play_run is given for one episode (single): a run at its play phase, no records
_ONE_RUN = np.zeros(R.RUN_COUNT, dtype=np.int64)
_ONE_RUN[[R.RUN_PHASE, R.RUN_N]] = R.RUN_PLAY, 1
_ONE_EPISODE = (np.zeros((1, 1)), np.zeros(R.START_COUNT), _ONE_RUN, np.zeros(R.RUNF_COUNT),
                np.zeros((1, 1), dtype=np.int64), np.zeros((1, 1, 1)), np.zeros((1, 1, 1), dtype=np.int64),
                np.zeros((1, 1, 1)), np.zeros((1, 1, 1)), np.zeros(1, dtype=np.int64))

class _RunGenerators:
    """The Generators of a run's episodes: ``np.random.default_rng(seed)`` of each, after it drew its
    row of ``raw`` (filled here). The rows are drawn by one Generator set to each episode's state
    in turn (:func:`keepaway_lite._seeds.generator_states`: numpy's seeding, bit for bit, for all
    the run's seeds in one kernel call, not a SeedSequence an episode); an episode's own Generator
    is made only when it is needed (a later block of its noise, the env's stream when the run
    ends): ``default_rng(seed)`` advanced past its row, the same object the loop would hold."""

    def __init__(self, seeds: list[int], raw: np.ndarray) -> None:
        self._seeds = seeds
        self._drawn = raw.shape[1]
        self._made: dict[int, np.random.Generator] = {}
        drawer = np.random.Generator(np.random.PCG64(0))
        for e, state in enumerate(generator_states(seeds)):
            drawer.bit_generator.state = state
            drawer.random(out=raw[e])

    def __getitem__(self, e: int) -> np.random.Generator:
        gen = self._made.get(e)
        if gen is None:
            gen = self._made[e] = np.random.default_rng(self._seeds[e])
            gen.bit_generator.advance(self._drawn)
        return gen


KWY_HEADER_FIELDS = (
    "# Description of Fields:\n"
    "# 1) Episode number\n"
    "# 2) Start time in simulator steps (100ms)\n"
    "# 3) End time in simulator steps (100ms)\n"
    "# 4) Duration in simulator steps (100ms)\n"
    "# 5) (o)ut of bounds / (t)aken away\n"
    "#\n"
)


def update_take_time(take_time: int, keeper_in_range: bool, taker_in_range: bool) -> int:
    """The referee's turnover counter after one cycle (rcssserver KeepawayRef).

    +1 when any taker is within kickable distance of the ball (even with a keeper
    there too), 0 when only keepers are, unchanged when nobody is.
    """
    return int(kernels(CYCLE_KERNELS, "python").update_take_time(take_time, keeper_in_range, taker_in_range))


def ball_in_region(x: float, y: float, length: float, width: float) -> bool:
    """Whether the ball's centre (x, y) is strictly inside the |x| < L/2, |y| < W/2 region."""
    return bool(kernels(CYCLE_KERNELS, "python").ball_in_region(x, y, length, width))


class Agent(Protocol):
    """What the environment drives (one per keeper); see ARCHITECTURE.md."""

    def start(self, state: np.ndarray) -> int: ...

    def step(self, reward: float, state: np.ndarray) -> int: ...

    def end(self, reward: float, state: np.ndarray | None = None) -> None: ...


@dataclass(frozen=True)
class Frame:
    """A snapshot of one cycle for drawing (positions in m, angles in degrees)."""

    keepers: np.ndarray
    """Keeper positions, shape (N, 2), m."""
    takers: np.ndarray
    """Taker positions, shape (M, 2), m."""
    ball: np.ndarray
    """Ball position, shape (2,), m."""
    ball_vel: np.ndarray
    """Ball velocity, shape (2,), m/cycle."""
    keeper_angles: np.ndarray
    """Keeper body directions, shape (N,), degrees."""
    taker_angles: np.ndarray
    """Taker body directions, shape (M,), degrees."""
    holder: int | None
    """Physical index of the keeper holding (kickable, closest) the ball, or None."""
    pass_target: int | None
    """Physical index of the receiver while a pass is in flight, else None."""
    field_length: float
    """Length L of the play region, m."""
    field_width: float
    """Width W of the play region, m."""
    cycle: int
    """Cycles since the start of the episode."""
    episode: int
    """Episode number since the last reset (0, 1, ...)."""


@dataclass(frozen=True)
class EpisodeLog:
    """What happened in one episode."""

    episode: int
    """Episode number since the last reset."""
    cycles: int
    """Duration in cycles."""
    seconds: float
    """Duration in seconds (cycles x cycle_seconds)."""
    ended_by: str
    """``"turnover"`` or ``"out"``."""
    decisions: tuple[int, ...]
    """Decisions (SMDP steps, follow-through kicks excluded) per physical keeper."""
    start_cycle: int
    """Simulator cycle at which the episode started (since the last reset)."""

    def kwy_line(self) -> str:
        """The episode as a line of the framework's .kwy log (tab separated)."""
        end = self.start_cycle + self.cycles
        return (f"{self.episode + 1}\t{self.start_cycle}\t{end}\t{self.cycles}\t"
                f"{'t' if self.ended_by == 'turnover' else 'o'}")


def kwy_header(config: KeepawayConfig) -> str:
    """The header of a .kwy log for this configuration."""
    return (f"# Keepers: {config.n_keepers}\n# Takers:  {config.n_takers}\n"
            f"# Region:  {config.field_length:g} x {config.field_width:g}\n#\n" + KWY_HEADER_FIELDS)


class KeepawayEnv:
    """Keepaway: N keepers keep the ball from M takers in an L x W region.

    ## Action space
    ``Discrete(N)``, asked of the ball holder only: 0 = HoldBall, k = PassBall to
    the k-th closest teammate (k = 1..N-1). A pass that needs several kicks
    repeats its action while the ball stays kickable, without a decision point.

    ## Observation
    The 1 + 4(N-1) + 2M state variables of
    :func:`~keepaway_lite.state_variables.state_variable_names` for the holder
    K1 (metres, degrees); ``env.domain.state_names`` names them. The true state:
    no vision noise. K1 is the deciding keeper (every keeper within kickable
    distance decides, each as its own K1; the framework takes the keeper closest
    to the ball for the variables).

    ## Reward
    Seconds since the same keeper's previous decision (SMDP reward); at episode
    end each keeper that decided gets ``end(seconds since its last decision)``,
    so a keeper's rewards add up to the time from its first decision to the end.
    (The framework restarts this clock at each follow-through kick of a pass too;
    here only decisions count.)

    ## Start state
    The referee's reset: keepers on corner slots from a random slot onward
    (slots 0..2 within 3 m of three corners, slots 3+ within 1 m of the centre),
    all takers within 3 m of the fourth corner, the ball 4 m in from the first
    corner on each axis; velocities zero, body directions kept.

    ## Episode end
    The ball's centre leaves the region (``"out"``), or a turnover: ``take_time``
    (+1 in a cycle with a taker within kickable distance of the ball, reset to 0
    with only keepers within it, unchanged with nobody) has reached
    ``turnover_cycles`` = 4 (``"turnover"``). As in rcssserver's KeepawayRef the
    referee checks, each cycle after the move, first the ball, then the counter
    as it stood, then updates the counter: a turnover is declared in the cycle
    after the counter reaches 4 (so such an episode lasts at least 5 cycles).
    The next episode starts at once.

    Randomness comes only from the env's own ``numpy.random.Generator``, seeded
    by ``reset(seed)``: one seed gives the same episodes bit for bit, in either
    engine (``config.engine``: ``"numba"``, compiled, or ``"python"``, the same
    kernels uncompiled). The env can be pickled and deep-copied, mid-episode too
    (the episode's agents travel with it).
    """


    def __init__(self, config: KeepawayConfig | None = None, seed: int | None = None) -> None:
        self.config = config if config is not None else KeepawayConfig()
        cfg = self.config
        self.rng = np.random.default_rng(seed)
        self._per_second = 1.0 / cfg.cycle_seconds  # 10 cycles/s: cycles / 10.0 is the nearest float
        self.world = World(cfg, self.rng)
        self.domain = Domain(
            name=f"keepaway {cfg.task} {cfg.field_name}",
            n_actions=cfg.n_keepers,
            action_names=("hold",) + tuple(f"pass K{k}" for k in range(2, cfg.n_keepers + 1)),
            state_names=state_variable_names(cfg.n_keepers, cfg.n_takers),
        )
        nk, n = cfg.n_keepers, cfg.n_keepers + cfg.n_takers
        # what the cycle's kernels share (see keepaway_lite.keepaway.kernels.skills and .cycle)
        self.dash_table = L.dash_distance_table(cfg, 4 * cfg.intercept_max_cycles + 60)
        self.grid_x, self.grid_y = L.getopen_grid(cfg)
        self.ball_dist = np.zeros(n)
        self.kickable = np.zeros(n, dtype=np.bool_)
        self.path = np.zeros((cfg.intercept_max_cycles + 1, 2))
        self.intercept_cycles = np.full(n, -1, dtype=np.int64)
        self.getopen_targets = np.zeros((nk, 2))
        self.takers_by_ball = np.zeros(cfg.n_takers, dtype=np.int64)
        self.E = np.zeros((nk, L.E_COLUMNS), dtype=np.int64)
        self.deciders = np.zeros(nk, dtype=np.int64)
        self.first = np.zeros(nk, dtype=np.bool_)
        self.rewards = np.zeros(nk)
        self.states = np.zeros((nk, len(self.domain.state_names)))
        self.actions = np.zeros(nk, dtype=np.int64)
        self.kwy_lines: list[str] | None = None
        self._agents: Sequence[Any] | None = None
        self._episode_team: Any = None
        self._team: Any = None
        self._team_agents: tuple[int, ...] = ()
        self._bind()
        self.reset(seed)

    def _bind(self) -> None:
        """The cycle's kernels for the config's engine, and their argument tuples (the arrays
        are only ever changed in place, so the tuples stay valid)."""
        w = self.world
        self._k = kernels(CYCLE_KERNELS, w.engine)
        info = (self.ball_dist, self.kickable, self.path, self.intercept_cycles, self.getopen_targets,
                self.takers_by_ball)
        self._analyse_args = (w.P, w.S, self.dash_table, self.grid_x, self.grid_y, w.pos, w.vel, w.ang) + info
        self._observe_args = (w.P, w.S, self.E, w.pos, self.kickable, self.deciders, self.first, self.rewards,
                              self.states)
        self._act_args = (w.P, w.S, self.E, self.dash_table, w.pos, w.vel, w.ang, self.ball_dist, self.kickable,
                          self.path, self.intercept_cycles, self.getopen_targets, self.takers_by_ball,
                          self.actions, w.cmd_kind, w.cmd_val, w.kick_acc, w.noise_buffer, w.xv, w.last_speed)
        self._after_head = (w.P, w.S, self.dash_table, self.grid_x, self.grid_y)
        # after(*head, moved, *state, contacts, *rest): pymunk's positions and contacts each cycle
        self._after_state = (w.pos, w.vel, w.ang, w.xv)
        self._after_rest = (w.space_link.body_ids, w.noise_buffer) + info

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        for k in ("_k", "_analyse_args", "_observe_args", "_act_args", "_after_head", "_after_state", "_after_rest", "_team"):
            state.pop(k, None)
        state["_team_agents"] = ()
        state["_episode_team"] = None
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._team = None
        self._bind()

    # -- seeding and the referee's reset ------------------------------------------
    def reset(self, seed: int | None = None, *, record_kwy: bool = False) -> Frame:
        """Reseed (when ``seed`` is given), forget all episodes, lay out a new field.

        With ``record_kwy`` the env collects .kwy lines in ``env.kwy_lines``.
        """
        if seed is not None:
            self.rng = np.random.default_rng(seed)
            self.world.rng = self.rng
        self.world.reset_noise()
        n = self.config.n_keepers + self.config.n_takers
        self.world.ang[:] = self.rng.uniform(-180.0, 180.0, n)
        self.episode = -1
        self.total_cycles = 0
        self._agents = None
        self._start_cycle = 0
        self._done = False
        self._reset_episode_state()
        self.kwy_lines = [kwy_header(self.config)] if record_kwy else None
        self._place()
        return self.frame()

    def reset_positions(self) -> tuple[list[tuple[float, float]], tuple[float, float]]:
        """Draw the referee's start positions (keepers then takers, and the ball), m."""
        cfg = self.config
        hl, hw = cfg.field_length / 2.0, cfg.field_width / 2.0
        j, c = cfg.start_slot_jitter, cfg.centre_slot_jitter
        # one draw of all the uniforms, u[k] the k-th rng.random(); rng.uniform(a, b) is a + (b - a) u
        # to the last bit, so these are the numbers one call per coordinate would give
        u = self.rng.random(1 + 2 * (cfg.n_keepers + cfg.n_takers)).tolist()
        slot = uniform_index(u[0], cfg.n_keepers)
        players: list[tuple[float, float]] = []
        k = 1
        for _ in range(cfg.n_keepers):
            a, b = u[k], u[k + 1]
            k += 2
            if slot == 0:
                p = (-hl + j * a, -hw + j * b)
            elif slot == 1:
                p = (hl - j * a, -hw + j * b)
            elif slot == 2:
                p = (hl - j * a, hw - j * b)
            else:
                p = (-c + (c - -c) * a, -c + (c - -c) * b)
            players.append(p)
            slot = (slot + 1) % cfg.n_keepers
        for _ in range(cfg.n_takers):
            players.append((-hl + j * u[k], hw - j * u[k + 1]))
            k += 2
        ball = (-hl + cfg.ball_start_offset, -hw + cfg.ball_start_offset)
        return players, ball

    def place(self, players: Sequence[tuple[float, float]], ball: tuple[float, float],
              ball_velocity: tuple[float, float] = (0.0, 0.0)) -> Frame:
        """Move the players (keepers then takers) and the ball, velocities zero (for
        tests and demonstrations; call after begin_episode to set up a situation)."""
        n = self.config.n_keepers + self.config.n_takers
        if len(players) != n:
            raise ValueError(f"players must have n_keepers + n_takers = {n} entries, got {len(players)}")
        self.world.place([(float(x), float(y)) for x, y in players], (float(ball[0]), float(ball[1])))
        self.world.bvx, self.world.bvy = float(ball_velocity[0]), float(ball_velocity[1])
        self.world.sync_space()
        self.analyse()
        return self.frame()

    @property
    def take_time(self) -> int:
        """The referee's turnover counter in the current episode (0 before any)."""
        return int(self.world.S[L.S_TAKE_TIME])

    def analyse(self) -> None:
        """Recompute what every player shares this cycle (``ball_dist``, ``kickable``, ``path``,
        ``getopen_targets``, the fastest keeper, ...) from the world as it is."""
        self._k.analyse(*self._analyse_args)

    @property
    def fastest_keeper(self) -> int:
        """The keeper fastest to the ball this cycle (physical index)."""
        return int(self.world.S[L.S_FASTEST])

    @property
    def marked_keeper(self) -> int:
        """The keeper the marking takers mark this cycle (-1 with two takers or fewer)."""
        return int(self.world.S[L.S_MARK])

    def _place(self) -> None:
        players, ball = self.reset_positions()
        self.world.place(players, ball)
        self.analyse()

    def _reset_episode_state(self) -> None:
        S = self.world.S
        for k in (L.S_CYCLE, L.S_TAKE_TIME, L.S_DONE, L.S_ENDED_BY, L.S_N_PAIRS, L.S_ATTENTION):
            S[k] = 0
        S[L.S_PASS_FROM] = S[L.S_PASS_TARGET] = -1
        self.E[...] = 0
        self.E[:, L.E_LAST_ACTION] = -1

    # -- episodes -----------------------------------------------------------------
    def begin_episode(self, agents: Sequence[Any]) -> Frame:
        """Start an episode with one agent per keeper (physical order 0..N-1)."""
        self._begin(agents)
        return self.frame()

    def _begin(self, agents: Sequence[Any]) -> None:
        """:meth:`begin_episode` without its frame."""
        n = self.config.n_keepers
        if len(agents) != n:
            raise ValueError(f"agents must have n_keepers = {n} entries, got {len(agents)}")
        if self._agents is not None:  # the field of a finished (or abandoned) episode is reset
            self._place()
        self.episode += 1
        self._agents = agents
        self._episode_team = None  # the compiled team, when run_episode lets it play this episode
        self._done = False
        self._reset_episode_state()
        self._start_cycle = self.total_cycles
        self.world.ensure_noise()

    @property
    def cycle(self) -> int:
        """Cycles since the start of the episode."""
        return int(self.world.S[L.S_CYCLE])

    def _check_action(self, a: Any) -> int:
        n = self.config.n_keepers
        try:
            a = int(a)
        except (TypeError, ValueError):
            raise ValueError(f"action must be an integer in [0, {n - 1}], got {a!r}") from None
        if not 0 <= a < n:
            raise ValueError(f"action must be in [0, {n - 1}], got {a}")
        return a

    def _decide_python(self, nd: int) -> None:
        """The deciders' actions from their (Python) agents: start(state) or step(reward, state)."""
        agents = self._agents
        assert agents is not None
        for m in range(nd):
            i = int(self.deciders[m])
            s = self.states[i].copy()
            a = agents[i].start(s) if self.first[i] else agents[i].step(float(self.rewards[i]), s)
            self.actions[i] = self._check_action(a)

    def _move(self) -> bool:
        """act, pymunk's step, after: the rest of the cycle; True when the episode ended."""
        k = self._k
        w = self.world
        link = w.space_link
        k.act(*self._act_args)
        link.push()
        link.step()
        moved, contacts = link.pull()
        over = k.after(*self._after_head, moved, *self._after_state, contacts, *self._after_rest)
        if w.S[L.S_ATTENTION]:
            self._attend()
        return bool(over)

    def _attend(self) -> None:
        """What a cycle flagged: the noise buffer runs low. (Bodies pushed apart need nothing:
        the next cycle hands pymunk every position.)"""
        self.world.ensure_noise()

    def step_cycle(self) -> bool:
        """Play one cycle; True when the episode is over (then call begin_episode again)."""
        if self._agents is None:
            raise RuntimeError("call begin_episode(agents) before step_cycle()")
        if self._done:
            return True
        nd = self._k.observe(*self._observe_args)
        if nd:
            self._decide_python(nd)
        over = self._move()
        self.total_cycles += 1
        if over:
            self._finish()
        return over

    def _finish(self) -> None:
        cfg = self.config
        S, E = self.world.S, self.E
        cycle = int(S[L.S_CYCLE])
        self._done = True
        how = "out" if S[L.S_ENDED_BY] == L.ENDED_OUT else "turnover"
        started = E[:, L.E_STARTED] == 1
        rewards = (cycle - E[:, L.E_LAST_DECISION]) / self._per_second
        if self._episode_team is not None:
            self._episode_team.end(started, rewards)
        else:
            for i, agent in enumerate(self._agents or ()):
                if started[i]:
                    agent.end(float(rewards[i]))
            self._team_agents = ()  # the agents moved on without the team: lower them afresh next time
        self.last_log = EpisodeLog(self.episode, cycle, cycle / self._per_second, how,
                                   tuple(int(d) for d in E[:cfg.n_keepers, L.E_DECISIONS]), self._start_cycle)
        if self.kwy_lines is not None:
            self.kwy_lines.append(self.last_log.kwy_line())

    def compiled_team(self, agents: Sequence[Any]) -> Any:
        """The compiled team that plays ``agents`` (the same objects as last time: the same
        team), or None when they are not keepers it can take over."""
        key = tuple(map(id, agents))
        if key != self._team_agents:
            from keepaway_lite.keepaway.team import CompiledTeam

            self._team = CompiledTeam.lower(list(agents), self.world.engine)
            self._team_agents = key
        return self._team

    def run_episode(self, agents: Sequence[Any], max_cycles: int | None = None) -> EpisodeLog:
        """Play one whole episode (``begin_episode``, then cycles until it is over).

        Learning keepers that :class:`~keepaway_lite.keepaway.team.CompiledTeam` can take
        over decide in kernels; any other agents are called as in :meth:`step_cycle`. The
        cycles are the same either way; this loop makes one kernel call for the moves, one
        for the end of the cycle and the next one's deciders, and pymunk's step.
        ``max_cycles`` (None: no limit) raises RuntimeError when exceeded.
        """
        self._begin(agents)
        team = self._episode_team = self.compiled_team(agents)
        try:
            return self._play(team, max_cycles)
        except BaseException:
            self._team_agents = ()  # an episode cut short: the team's state is not the agents' any more
            raise

    def _play_run_head(self, native: tuple[Any, ...]) -> tuple[Any, ...]:
        """The world's and the cycle's arrays and pymunk's handles (``native``) that
        :func:`~keepaway_lite.keepaway.kernels.run.play_run` takes first, for a single episode and a run alike."""
        w = self.world
        return (w.P, w.S, self.E, self.dash_table, self.grid_x, self.grid_y, w.pos, w.vel, w.ang, self.ball_dist,
                self.kickable, self.path, self.intercept_cycles, self.getopen_targets, self.takers_by_ball,
                self.actions, w.cmd_kind, w.cmd_val, w.kick_acc, w.noise_buffer, w.xv, w.last_speed,
                w.space_link.body_ids, self.deciders, self.first, self.rewards, self.states) + native

    def _play(self, team: Any, max_cycles: int | None) -> EpisodeLog:
        """The loop of :meth:`run_episode`: the cycles in :func:`~keepaway_lite.keepaway.kernels.run.play_run`,
        pymunk's C functions called from there, back here only when Python is needed."""
        native = self.world.space_link.native()
        if native is None:  # pragma: no cover - a pymunk without the batch internals
            return self._play_in_python(team, max_cycles)
        k = self._k
        w = self.world
        S = w.S
        head = self._play_run_head(native)
        if team is not None:
            team_arrays: tuple[Any, ...] = (team._reals, team._ints, team._layout, team._mark)
            team.prepare()  # the keepers' buffers full: their first decisions need no call back
        else:
            team_arrays = _NO_TEAM
        limit = -1 if max_cycles is None else max_cycles
        S[L.S_PLAYED] = 0
        S[L.S_N_DECIDERS] = k.observe(*self._observe_args)
        decided = False
        play_run = kernels(RUN_KERNELS, w.engine).play_run
        while True:
            sources = team._sources if team is not None else _NO_SOURCES
            why = play_run(*head, *team_arrays, sources, *_ONE_EPISODE, team is not None, True, decided, limit)
            decided = False
            if why == PLAY_OVER:
                break
            nd = int(S[L.S_N_DECIDERS])
            if why == PLAY_DECIDE:
                self._decide_python(nd)
                decided = True
            elif why == PLAY_TEAM:
                team.decide(self.first, self.rewards, self.states, self.deciders[:nd], self.actions)
                decided = True
            elif why == PLAY_NOISE:
                w.ensure_noise()
            elif why == PLAY_LIMIT:
                self.total_cycles += int(S[L.S_PLAYED])
                raise RuntimeError(f"episode longer than max_cycles = {max_cycles}")
            else:  # pragma: no cover - the contact buffer holds every pair of bodies
                raise RuntimeError("pymunk's contact buffer is full")
        self.total_cycles += int(S[L.S_PLAYED])
        self._finish()
        return self.last_log

    def run_episodes(self, agents: Sequence[Any], seeds: Sequence[int], *, elapsed: float = 0.0,
                     stop_at: float = math.inf) -> list[EpisodeLog]:
        """Episodes reset from ``seeds``: for each seed in turn ``reset(seed=seed)``, then
        :meth:`run_episode` ``(agents)``, until the seeds run out or, checked after each episode,
        ``elapsed`` plus the seconds played (added one episode at a time) reaches ``stop_at``.
        Returns their logs. The env and the agents end as that loop leaves them.

        This is how a learning trial plays (:func:`keepaway_lite.lab.training.learn`). When the
        compiled team plays ``agents``, the episodes run in one kernel call
        (:func:`~keepaway_lite.keepaway.kernels.run.play_run`, which says why they are the same
        episodes, to the last bit) and the agents' histories are written at the end; otherwise the
        loop above runs as written.
        """
        seeds = [check_int("seed", s, 0) for s in seeds]
        team = self.compiled_team(agents) if seeds else None
        native = self.world.space_link.native()
        if team is None or native is None:
            logs: list[EpisodeLog] = []
            total = elapsed
            for seed in seeds:
                self.reset(seed=seed)
                logs.append(self.run_episode(agents))
                total += logs[-1].seconds
                if total >= stop_at:
                    break
            return logs
        try:
            return self._play_run(agents, team, native, seeds, elapsed, stop_at)
        except BaseException:
            self._team_agents = ()  # a run cut short: the team's state is not the agents' any more
            raise

    def _play_run(self, agents: Sequence[Any], team: Any, native: tuple[Any, ...], seeds: list[int],
                  elapsed: float, stop_at: float) -> list[EpisodeLog]:
        """:meth:`run_episodes` in :func:`~keepaway_lite.keepaway.kernels.run.play_run`."""
        from keepaway_lite.keepaway.physics import NOISE_BLOCK

        cfg = self.config
        w = self.world
        S = w.S
        nk, n = cfg.n_keepers, cfg.n_keepers + cfg.n_takers
        raw = np.empty((len(seeds), 3 * n + 1 + NOISE_BLOCK))  # reset's angles and start positions, the noise
        gens = _RunGenerators(seeds, raw)
        hl, hw = cfg.field_length / 2.0, cfg.field_width / 2.0
        start = np.array([hl, hw, cfg.start_slot_jitter, cfg.centre_slot_jitter, -hl + cfg.ball_start_offset,
                          -hw + cfg.ball_start_offset])
        run = np.zeros(R.RUN_COUNT, dtype=np.int64)
        run[[R.RUN_PHASE, R.RUN_N]] = R.RUN_SETUP, len(seeds)
        runf = np.array([elapsed, stop_at])
        m = team._prq.shape[2]
        ep_out = np.zeros((len(seeds), 2 + 2 * nk), dtype=np.int64)
        rec_f, rec_i = np.zeros((len(seeds), nk, 3)), np.zeros((len(seeds), nk, 3), dtype=np.int64)
        rec_p, rec_w = np.zeros((len(seeds), nk, m)), np.zeros((len(seeds), nk, m))
        rec_src = np.zeros(RUN_SOURCES * nk * len(seeds), dtype=np.int64)
        head = self._play_run_head(native)
        team_arrays = (team._reals, team._ints, team._layout, team._mark)
        play_run = kernels(RUN_KERNELS, w.engine).play_run
        self._agents = agents
        self._episode_team = team
        team.prepare()  # the keepers' buffers full (read ahead: rewound when the run is over)
        decided = False
        while True:
            why = play_run(*head, *team_arrays, team._sources, raw, start, run, runf, ep_out, rec_f, rec_i,
                           rec_p, rec_w, rec_src, True, False, decided, -1)
            decided = False
            if why == R.RUN_OVER:
                break
            if why == PLAY_TEAM:
                nd = int(S[L.S_N_DECIDERS])
                team.decide(self.first, self.rewards, self.states, self.deciders[:nd], self.actions)
                decided = True
            elif why == PLAY_NOISE:
                self.rng = w.rng = gens[int(run[R.RUN_EPISODE])]  # the next block of the episode's stream
                w.ensure_noise()
            elif why == R.RUN_FLUSH:
                rec_src = np.concatenate([rec_src, np.zeros(rec_src.size + 64, dtype=np.int64)])
            elif why < 0:  # an error of the episode's end: the episodes before it are kept
                e = int(run[R.RUN_EPISODE])
                self._close_run(team, gens, e, ep_out, rec_f, rec_i, rec_p, rec_w, rec_src)
                cycle = int(S[L.S_CYCLE])
                team._raise(int(why), "end", None, (cycle - self.E[:, L.E_LAST_DECISION]) / self._per_second)
            else:  # pragma: no cover - the contact buffer holds every pair of bodies
                raise RuntimeError("pymunk's contact buffer is full")
        return self._close_run(team, gens, int(run[R.RUN_EPISODE]) + 1, ep_out, rec_f, rec_i, rec_p, rec_w, rec_src)

    def _close_run(self, team: Any, gens: _RunGenerators, played: int, ep_out: np.ndarray,
                   rec_f: np.ndarray, rec_i: np.ndarray, rec_p: np.ndarray, rec_w: np.ndarray,
                   rec_src: np.ndarray) -> list[EpisodeLog]:
        """The env and the team as the loop of :meth:`run_episodes` leaves them after ``played`` episodes
        of a run; their logs."""
        nk = self.config.n_keepers
        team.end_run(played, ep_out, rec_f, rec_i, rec_p, rec_w, rec_src)
        logs = []
        for row in ep_out[:played].tolist():
            c, how = row[0], row[1]
            logs.append(EpisodeLog(0, c, c / self._per_second, "out" if how == L.ENDED_OUT else "turnover",
                                   tuple(row[2:2 + nk]), 0))
        if played:
            self.rng = self.world.rng = gens[played - 1]
            self.episode = 0
            self.total_cycles = logs[-1].cycles
            self._start_cycle = 0
            self._done = True
            self.kwy_lines = None
            self.last_log = logs[-1]
        return logs

    def _play_in_python(self, team: Any, max_cycles: int | None) -> EpisodeLog:
        """The loop of :meth:`run_episode` with pymunk called from Python (one kernel call for the moves,
        one for the end of the cycle and the next one's deciders, pymunk's step between)."""
        k = self._k
        w = self.world
        S = w.S
        link = w.space_link
        act, act_args = k.act, self._act_args
        advance = k.after_and_observe
        head = self._after_head
        state = self._after_state
        rest = self._after_rest + (self.E, self.deciders, self.first, self.rewards, self.states)
        push, step, pull = link.push, link.step, link.pull
        decide = team.decide if team is not None else None
        if team is not None:
            team.prepare()
        first, rewards, states, deciders, actions = self.first, self.rewards, self.states, self.deciders, self.actions
        attention = L.S_ATTENTION
        limit = -1 if max_cycles is None else max_cycles
        nd = k.observe(*self._observe_args)
        n = 0
        while True:
            if nd:
                if decide is not None:
                    decide(first, rewards, states, deciders[:nd], actions)
                else:
                    self._decide_python(nd)
            act(*act_args)
            push()
            step()
            moved, contacts = pull()
            nd = advance(*head, moved, *state, contacts, *rest)
            n += 1
            if S[attention]:
                self._attend()
            if nd < 0:
                break
            if n > limit >= 0:  # as many cycles as max_cycles went by without an end, and one more
                self.total_cycles += n
                raise RuntimeError(f"episode longer than max_cycles = {max_cycles}")
        self.total_cycles += n
        self._finish()
        return self.last_log

    def next_deciders(self) -> tuple[int, ...]:
        """The keepers the next :meth:`step_cycle` will ask for a decision, in that order.

        Physical indices 0..N-1 of the keepers within kickable distance of the ball
        that are not following through with a multi-kick pass; ``()`` before
        :meth:`begin_episode`, when nobody decides, and once the episode is over.
        Each one's state is the one :func:`~keepaway_lite.keepaway.features.state_from_lists`
        gives for it now (skills move nobody before the cycle's physics step). The
        Gymnasium and PettingZoo adapters (:mod:`keepaway_lite.envs`) read it to stop
        between cycles at each decision point.
        """
        if self._agents is None or self._done:
            return ()
        E, cycle = self.E, self.cycle
        return tuple(i for i in range(self.config.n_keepers) if self.kickable[i] and not (
            E[i, L.E_LAST_ACTION] > 0 and E[i, L.E_LAST_CYCLE] == cycle - 1))

    # -- drawing ------------------------------------------------------------------
    def frame(self) -> Frame:
        """The current cycle as a :class:`Frame`."""
        cfg = self.config
        w = self.world
        nk = cfg.n_keepers
        ks = [i for i in range(nk) if self.kickable[i]]
        holder = min(ks, key=lambda i: self.ball_dist[i]) if ks else None
        target = int(w.S[L.S_PASS_TARGET])
        return Frame(
            keepers=w.pos[:nk].copy(), takers=w.pos[nk:-1].copy(),
            ball=w.pos[-1].copy(), ball_vel=w.vel[-1].copy(),
            keeper_angles=w.ang[:nk].copy(), taker_angles=w.ang[nk:].copy(),
            holder=holder, pass_target=None if (self._agents is None or target < 0) else target,
            field_length=cfg.field_length, field_width=cfg.field_width,
            cycle=self.cycle if self._agents is not None else 0, episode=max(self.episode, 0),
        )


# -- a checker in the style of gymnasium.utils.env_checker --------------------------

def _frames_equal(a: Frame, b: Frame) -> bool:
    for name in ("keepers", "takers", "ball", "ball_vel", "keeper_angles", "taker_angles"):
        if not np.array_equal(getattr(a, name), getattr(b, name)):
            return False
    return (a.holder, a.pass_target, a.cycle, a.episode) == (b.holder, b.pass_target, b.cycle, b.episode)


def check_reset_seed(env: KeepawayEnv, seed: int = 123) -> None:
    """reset(seed) twice gives the same start frame."""
    f1 = env.reset(seed)
    f2 = env.reset(seed)
    if not _frames_equal(f1, f2):
        raise AssertionError("reset(seed) twice gave different start states")


def check_determinism(env: KeepawayEnv, make_agents: Any, seed: int = 7, episodes: int = 3) -> None:
    """One seed, the same episodes: durations, endings, decisions and final frames."""
    runs = []
    for _ in range(2):
        env.reset(seed)
        logs = [env.run_episode(make_agents()) for _ in range(episodes)]
        runs.append((logs, env.frame()))
    (l1, f1), (l2, f2) = runs
    if l1 != l2:
        raise AssertionError(f"same seed, different episodes: {l1} vs {l2}")
    if not _frames_equal(f1, f2):
        raise AssertionError("same seed, different final frames")


def check_domain(env: KeepawayEnv) -> None:
    """The domain's names and sizes agree with the configuration and the states."""
    cfg = env.config
    d = env.domain
    if d.n_actions != cfg.n_keepers or len(d.action_names) != cfg.n_keepers:
        raise AssertionError("domain actions do not match n_keepers")
    if len(d.state_names) != 1 + 4 * (cfg.n_keepers - 1) + 2 * cfg.n_takers:
        raise AssertionError("domain state_names have the wrong length")


def check_env(env: KeepawayEnv, make_agents: Any) -> None:
    """Run all checks (raises AssertionError on the first failure)."""
    check_domain(env)
    check_reset_seed(env)
    check_determinism(env, make_agents)
