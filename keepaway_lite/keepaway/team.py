"""A compiled team: the learning keepers' decisions in kernels, the Python agents kept up to date.

:meth:`CompiledTeam.lower` takes the keepers' agents as :func:`keepaway_lite.lab.training.make_keepers`
builds them (:class:`~keepaway_lite.reuse.LearningAgent` and :class:`~keepaway_lite.reuse.PRQAgent`
over :class:`~keepaway_lite.sarsa.SarsaLambda` and a :class:`~keepaway_lite.tiles.TileCoder`) and
makes arrays of everything they hold; :meth:`~CompiledTeam.decide` then plays one cycle's
decisions and :meth:`~CompiledTeam.end` the end of an episode, each in one call of the kernels of
:mod:`keepaway_lite.keepaway.kernels.learn`. The agents stay the reference: the kernels make the
same choices from the same random streams (numpy's Generators, read through buffers of
uniforms) and the same weights to the last bit (Q is summed in numpy's order), and at each
episode's end everything an agent would hold after the same episode is written back into it.

Why one module: lowering (agents to arrays) and writing back (arrays to agents) are the two
directions of one mapping between the Python agents and the kernels' layout; apart, each half
would have to restate every column the other reads.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from keepaway_lite._jit import check_engine, kernels
from keepaway_lite._validate import check_int
from keepaway_lite.keepaway.kernels import learn as L
from keepaway_lite.reuse import SOURCES, EpisodeRecord, PRQEpisode

KERNELS = "keepaway_lite.keepaway.kernels.learn"
"""The kernel module a team runs."""
REWINDABLE = ("PCG64", "PCG64DXSM")
"""Bit generators a team can read ahead of and rewind (``advance``: one step per ``random()``)."""


class CannotLower(ValueError):
    """Agents a compiled team cannot play (:func:`lowering_problem` says why)."""


@dataclass
class _Keeper:
    """What the team keeps of one keeper's Python objects, to write back into them."""

    agent: Any  # the agent the caller holds (LearningAgent or PRQAgent)
    inner: Any  # the LearningAgent that holds the episode (the agent itself, or the PRQ's)
    learner: Any
    prq: bool
    stream: int  # the index of its Generator among the team's


class CompiledTeam:
    """The keepers of one team, deciding in kernels (engine ``"numba"``: compiled; ``"python"``:
    the same kernels as Python, the readable reference).

    The interface (what the environment calls):

    - ``team = CompiledTeam.lower(agents, engine)``: a team for ``agents`` (one per keeper, in
      physical order), or None when some agent is not one a team can play (the caller then
      drives the Python agents). The learners' weights are shared, not copied: each
      ``SarsaLambda``'s table becomes a view into :attr:`weights`.
    - ``team.decide(first, reward, svec, deciders, actions)``, at a cycle where some keepers
      decide: ``deciders`` (int64, ascending physical indices), ``first`` (bool, n_keepers):
      keeper i's first decision of the episode (``agent.start(svec[i])``), else ``reward``
      (float64, n_keepers) holds the seconds since its previous decision
      (``agent.step(reward[i], svec[i])``); ``svec`` (float64, n_keepers x n_vars): the state
      vectors. Each decider's action is written into ``actions[i]`` (int64). Keepers decide
      in the order of ``deciders``, as the Python agents would be called.
    - ``team.end(started, reward)``, when the episode is over: each keeper with ``started[i]``
      gets ``agent.end(reward[i])``; then every such agent holds what it would hold after the
      same episode in Python (``history``, the strategy's episode counter and ``p_greedy``,
      PRQ's ``w``, ``counts``, ``tau``, ``history``, the traces). Keepers that did not decide
      are untouched.

    Random streams: each keeper's Generator (``agent.rng``) and each library policy's
    (``SarsaPolicy._rng``) is read ahead into a buffer, in blocks; at :meth:`end` every
    Generator is rewound to where the Python agents would have left it, so between episodes
    anyone may draw from them. During an episode the team owns them. Between episodes the
    Python agents are the truth only for what :meth:`end` writes back: change an agent's
    parameters and lower the team again.
    """

    def __init__(self, keepers: list[_Keeper], engine: str, arrays: dict[str, np.ndarray],
                 generators: list[np.random.Generator], block: int) -> None:
        self.engine = engine
        self._keepers = keepers
        self._k = kernels(KERNELS, engine)
        self._gens = generators
        self._block = block
        self._keeper_streams = 1 + max(k.stream for k in keepers)  # keepers' Generators come first
        self._mark = arrays.pop("mark")
        self._sources = arrays.pop("sources")
        self._reals, self._ints, self._layout, views = _pack(arrays)
        for name, view in views.items():
            setattr(self, "_" + name, view)
        self._ki, self._kf = views["keepers_i"], views["keepers_f"]
        # read-only views of the trace sets: a slice of one is read-only too (what write-back hands the learners)
        self._traces_ro, self._trace_values_ro = _frozen(self._traces), _frozen(self._trace_values)
        self._end_args = (self._reals, self._ints, self._layout, self._mark)
        self._prq_keepers = [i for i, k in enumerate(keepers) if k.prq]

    # -- building ------------------------------------------------------------------------------
    @classmethod
    def lower(cls, agents: Sequence[Any], engine: str = "numba") -> "CompiledTeam | None":
        """A compiled team for ``agents``, or None when one of them cannot be lowered
        (:func:`lowering_problem` says which and why)."""
        check_engine(engine)
        try:
            return _build(list(agents), engine)
        except CannotLower:
            return None

    @property
    def n_keepers(self) -> int:
        return len(self._keepers)

    @property
    def agents(self) -> list[Any]:
        """The agents the team plays, in physical order."""
        return [k.agent for k in self._keepers]

    @property
    def weights(self) -> np.ndarray:
        """Every keeper's weights as one (n_keepers, n_actions, n_tiles) array (a view: the
        learners' ``_weights`` are its rows); ValueError when the keepers' tables differ in size."""
        shapes = {k.learner._weights.shape for k in self._keepers}
        if len(shapes) != 1:
            raise ValueError(f"the keepers' weight tables differ in shape ({sorted(shapes)}): read "
                             f"agent.learner.weights one by one")
        (n_actions, n_tiles), = shapes
        return self._weights[:self.n_keepers * n_actions * n_tiles].reshape(self.n_keepers, n_actions, n_tiles)

    # -- playing -------------------------------------------------------------------------------
    def decide(self, first: np.ndarray, reward: np.ndarray, svec: np.ndarray, deciders: np.ndarray,
               actions: np.ndarray) -> None:
        """One cycle's decisions (see the class docstring); the actions into ``actions``."""
        kernel = self._k.team_decide
        status = kernel(first, reward, svec, deciders, actions, self._reals, self._ints, self._layout, self._mark,
                        self._sources)
        while status:
            if status < 0:
                self._raise(status, "decide", svec, reward)
            if status & L.NEED_UNIFORMS:
                self._refill()
            if status & L.NEED_SOURCES:
                self._grow_sources()
            status = kernel(first, reward, svec, deciders, actions, self._reals, self._ints, self._layout,
                            self._mark, self._sources)

    def end(self, started: np.ndarray, reward: np.ndarray) -> None:
        """The episode is over (see the class docstring): terminal backups, PRQ's gains, and the
        Python agents brought up to date; the Generators rewound to where they would be."""
        status = self._k.team_end(started, reward, *self._end_args)
        self._rewind()
        if status < 0:
            self._raise(status, "end", None, reward)
        for i in np.flatnonzero(started[:self.n_keepers]):
            self._write_back(int(i))

    def prepare(self) -> None:
        """Before an episode: fill the keepers' buffers of uniforms (read ahead, rewound at :meth:`end`:
        it changes no draw), so the episode's first decisions need no call back to Python; and each
        PRQ keeper's ``forced`` choice (set between episodes, e.g. by a
        :class:`~keepaway_lite.reuse.TeamChoice`) into the kernels."""
        for i in self._prq_keepers:
            a = self._keepers[i].agent
            f = a.forced
            if f is not None:
                check_int("forced", f, 0, len(a.w) - 1)
            self._ki[i, L.KI_FORCED] = -1 if f is None else f
        self._refill()

    # -- buffers -------------------------------------------------------------------------------
    def _refill(self) -> None:
        """Top up every buffer short of what the next call needs, its unread tail kept first, and
        every empty buffer of a keeper (its first decision of the episode is near: one call less)."""
        cur, buf = self._cursor, self._uniforms
        for s, (pos, n, need) in enumerate(cur.tolist()):
            if n - pos >= need and (n or s >= self._keeper_streams):
                continue
            tail = n - pos
            if tail:
                buf[s, :tail] = buf[s, pos:n]
            self._gens[s].random(out=buf[s, tail:])
            cur[s, L.U_POS] = 0
            cur[s, L.U_LEN] = self._block

    def _rewind(self) -> None:
        """Give back every uniform read ahead and not used: each Generator is where the Python
        agents would have left it; the buffers are empty."""
        for s, (pos, n, _) in enumerate(self._cursor.tolist()):
            if n > pos:
                self._gens[s].bit_generator.advance(pos - n)
        self._cursor.fill(0)

    def _grow_sources(self) -> None:
        old = self._sources
        self._sources = np.zeros((old.shape[0], 2 * old.shape[1]), dtype=np.int64)
        self._sources[:, :old.shape[1]] = old

    def _raise(self, status: int, call: str, svec: np.ndarray | None, reward: np.ndarray) -> None:
        code, keeper = (-status) % L.ERROR_STRIDE, (-status) // L.ERROR_STRIDE
        self._rewind()
        if code == L.ERR_STATE:
            bad = np.flatnonzero(np.isnan(np.asarray(svec)[keeper])) if svec is not None else []
            name = self._keepers[keeper].learner.features.names
            what = (name[bad[0]] if name else str(bad[0])) if len(bad) else "?"
            raise ValueError(f"state variable {what} of keeper {keeper + 1} is NaN")
        if code == L.ERR_REWARD:
            raise ValueError(f"reward must be a finite number of seconds, got {reward[keeper]} (keeper {keeper + 1})")
        if code == L.ERR_NOT_STARTED:
            raise RuntimeError(f"{'step' if call == 'decide' else 'end'}() called outside an episode for keeper "
                               f"{keeper + 1}: its first decision must come with first[i] True")
        if code == L.ERR_GAINS:
            raise ValueError(f"softmax input must be finite: keeper {keeper + 1}'s tau * W is not")
        if code == L.ERR_SHAPE:
            raise ValueError(f"{call}: inputs must have one entry per keeper ({self.n_keepers}) and states "
                             f"{self._last_state.shape[1]} variables; deciders in [0, {self.n_keepers - 1}]")
        raise RuntimeError(f"{call}: keeper {keeper + 1}'s trace set is full (error {code}): a bug")

    # -- writing back --------------------------------------------------------------------------
    def _write_back(self, i: int) -> None:
        """Keeper i's agent as it would be after ``end`` in Python."""
        self._write_state(i)
        k = self._keepers[i]
        la = k.inner
        la.history.append(EpisodeRecord(la._ret, la._undiscounted, la.h, tuple(la.sources)))
        if k.prq:
            a = k.agent
            a.history.append(PRQEpisode(a._chosen, a._probs.copy(), a._tau_choice, la._ret, a.w.copy()))

    def end_run(self, played: int, ep_out: np.ndarray, rec_f: np.ndarray, rec_i: np.ndarray, rec_p: np.ndarray,
                rec_w: np.ndarray, rec_src: np.ndarray) -> None:
        """A run of episodes (:func:`~keepaway_lite.keepaway.kernels.run.play_run`) is over after
        ``played`` of them: the Generators rewound to where they would be, each keeper's episodes
        appended to its agents' histories from the run's records, and every keeper that played
        brought up to date, as :meth:`end` after each episode would have left them."""
        self._rewind()
        nk = self.n_keepers
        started = ep_out[:played, 2 + nk:2 + 2 * nk].tolist()
        ef, ei = rec_f[:played].tolist(), rec_i[:played].tolist()
        used = max([ei[e][i][2] + ei[e][i][0] for e in range(played) for i in range(nk) if started[e][i]], default=0)
        src = list(map(SOURCES.__getitem__, rec_src[:used].tolist()))
        ever = [False] * nk
        for e in range(played):
            for i in range(nk):
                if not started[e][i]:
                    continue
                k = self._keepers[i]
                ret, undiscounted, tau_choice = ef[e][i]
                h, chosen, at = ei[e][i]
                k.inner.history.append(EpisodeRecord(ret, undiscounted, h, tuple(src[at:at + h])))
                if k.prq:
                    m = len(k.agent.w)
                    k.agent.history.append(PRQEpisode(chosen, rec_p[e, i, :m].copy(), tau_choice, ret,
                                                      rec_w[e, i, :m].copy()))
                ever[i] = True
        for i in range(nk):
            if ever[i]:
                self._write_state(i)

    def _write_state(self, i: int) -> None:
        """Keeper i's agent as ``end`` in Python would leave it, its histories aside."""
        k = self._keepers[i]
        ki, kf = self._ki[i].tolist(), self._kf[i].tolist()
        la = k.inner
        h = ki[L.KI_H]
        la.active = False
        la.h = h
        la.sources = list(map(SOURCES.__getitem__, self._sources[i, :h].tolist()))
        la._ret, la._undiscounted, la._discount = kf[L.KF_RETURN], kf[L.KF_UNDISCOUNTED], kf[L.KF_DISCOUNT]
        la._state = self._last_state[i].copy()
        la._action = ki[L.KI_ACTION]
        if ki[L.KI_CLOCK] == L.CLOCK_EPISODE:  # PRQ's psi per episode: the step index of the episode just played
            la.episode_h = ki[L.KI_EPISODE]
        n = ki[L.KI_N_TRACES]
        learner = k.learner
        # the traces after the terminal backup (the learner clears them at its next begin_episode): views,
        # read-only, of the team's, which the next episode of this keeper overwrites
        traces = self._traces_ro
        learner._traces = (traces[i, L.T_INDEX, :n], traces[i, L.T_TILE, :n], self._trace_values_ro[i, :n])
        learner._version += 1
        learner._q_memo = None
        if ki[L.KI_STRATEGY] == L.EPSILON_GREEDY:
            la._strategy.episode = ki[L.KI_EPISODE]
            la._strategy.p_greedy = kf[L.KF_P_GREEDY]
        if k.prq:
            a = k.agent
            m = len(a.w)
            j = ki[L.KI_CHOSEN]
            prq = self._prq[i]
            a.w[:] = prq[L.P_W, :m]
            a.counts[:] = prq[L.P_COUNTS, :m]
            a.tau = kf[L.KF_TAU]
            a._chosen = j
            a._probs = prq[L.P_PROBS, :m].copy()
            a._tau_choice = kf[L.KF_TAU_CHOICE]
            la._strategy = a._greedy if j == 0 else a._reuse[j - 1]


# --------------------------------------------------------------------------- lowering


def lowering_problem(agents: Sequence[Any]) -> str | None:
    """Why :meth:`CompiledTeam.lower` would return None for ``agents`` (None: it would not)."""
    try:
        _Plan(list(agents))
    except CannotLower as exc:
        return str(exc)
    return None


def _exactly(obj: Any, cls: type, what: str) -> None:
    if type(obj) is not cls:
        raise CannotLower(f"{what} is a {type(obj).__name__}, not a {cls.__name__}")


class _Plan:
    """The checks and the bookkeeping of lowering: streams, coders, library entries, weight blocks."""

    def __init__(self, agents: list[Any]) -> None:
        from keepaway_lite.learners import ConstantSchedule, LinearSchedule
        from keepaway_lite.reuse import (
            EpsilonGreedy,
            Greedy,
            LearningAgent,
            PiReuse,
            PRQAgent,
        )

        if not agents:
            raise CannotLower("no agents")
        self.gens: list[np.random.Generator] = []
        self.coders: list[Any] = []
        self.entries: list[tuple[Any, np.ndarray, np.ndarray]] = []  # (SarsaPolicy, rho_S, rho_A)
        self.policies: list[Any] = []  # distinct library SarsaPolicies, their weights after the learners'
        self.keepers: list[_Keeper] = []
        self.rows: list[dict[str, Any]] = []
        learners = set()
        for i, agent in enumerate(agents):  # the keepers' Generators first: streams 0 .. k-1
            if type(agent) in (LearningAgent, PRQAgent):
                self._stream(agent.rng, f"keeper {i + 1}'s Generator")
        for i, agent in enumerate(agents):
            who = f"keeper {i + 1}'s agent"
            row: dict[str, Any] = {}
            if type(agent) is PRQAgent:
                inner = agent.agent
                _exactly(inner, LearningAgent, f"{who}'s inner agent")
                if inner.learner is not agent.learner or inner.rng is not agent.rng:
                    raise CannotLower(f"{who}: its inner agent has another learner or Generator")
                p = agent.params
                if len(agent._reuse) != len(agent.library) or any(
                        r.past_policy is not pol or r.params.psi != p.psi or r.params.v != p.v
                        for r, pol in zip(agent._reuse, agent.library)):
                    raise CannotLower(f"{who}: its pi-reuse strategies are not its library's")
                row.update(strategy=L.PRQ, psi=p.psi, v=p.v, tau=agent.tau, tau_step=p.tau_step, p_min=p.p_min,
                           lib_start=len(self.entries), lib_count=len(agent.library), chosen=agent._chosen,
                           w=agent.w, counts=agent.counts, probs=agent._probs, tau_choice=agent._tau_choice,
                           warmup=p.warmup, gain=L.GAIN_LAST if p.gain == "last" else L.GAIN_MEAN,
                           tau_clock=L.TAU_DECISION if p.tau_clock == "decision" else L.TAU_EPISODE,
                           episode=len(agent.history) + (1 if inner.active else 0), psi_episode=p.psi_episode)
                for pol in agent.library:
                    self.entries.append(self._entry(pol, f"{who}'s library entry"))
                if inner.strategy is agent._greedy:
                    row.update(mode=L.GREEDY, entry=0)
                else:
                    j = next((j for j, r in enumerate(agent._reuse) if r is inner.strategy), None)
                    if j is None:
                        raise CannotLower(f"{who}: its inner agent's strategy is not one of its own")
                    row.update(mode=L.PI_REUSE, entry=row["lib_start"] + j)
                prq = True
            elif type(agent) is LearningAgent:
                inner = agent
                strategy = agent.strategy
                if type(strategy) is EpsilonGreedy:
                    if any(k.inner.strategy is strategy for k in self.keepers):
                        raise CannotLower(f"{who} shares its epsilon-greedy strategy (one episode counter) with "
                                          f"another keeper")
                    sched = strategy.schedule
                    if type(sched) is ConstantSchedule:
                        row.update(schedule=L.CONSTANT, start=sched.value, slope=0.0)
                    elif type(sched) is LinearSchedule:
                        row.update(schedule=L.LINEAR, start=sched.start, slope=sched.slope)
                    else:
                        raise CannotLower(f"{who}'s epsilon-greedy schedule {sched!r} is not a ConstantSchedule "
                                          f"or a LinearSchedule (keepaway_lite.learners)")
                    row.update(strategy=L.EPSILON_GREEDY, mode=L.EPSILON_GREEDY, episode=strategy.episode,
                               p_greedy=strategy.p_greedy)
                elif type(strategy) is Greedy:
                    row.update(strategy=L.GREEDY, mode=L.GREEDY)
                elif type(strategy) is PiReuse:
                    row.update(strategy=L.PI_REUSE, mode=L.PI_REUSE, entry=len(self.entries),
                               psi=strategy.params.psi, v=strategy.params.v)
                    self.entries.append(self._entry(strategy.past_policy, f"{who}'s past policy"))
                else:
                    raise CannotLower(f"{who}'s strategy is a {type(strategy).__name__}, not EpsilonGreedy, "
                                      f"Greedy or PiReuse")
                prq = False
            else:
                raise CannotLower(f"{who} is a {type(agent).__name__}, not a LearningAgent or a PRQAgent")
            learner = agent.learner
            self._check_learner(learner, who)
            if id(learner) in learners:
                raise CannotLower(f"{who} shares its learner with another keeper")
            learners.add(id(learner))
            if learner.domain.n_state_variables != agents[0].learner.domain.n_state_variables:
                raise CannotLower(f"{who} has {learner.domain.n_state_variables} state variables, keeper 1 "
                                  f"{agents[0].learner.domain.n_state_variables}")
            if inner.episode_h is not None and not row.get("psi_episode"):
                raise CannotLower(f"{who}: its step index is fixed by episode_h outside PRQ's psi_episode")
            clock = (L.CLOCK_EPISODE if row.get("psi_episode") else
                     L.CLOCK_CYCLE if inner.step_seconds is not None else L.CLOCK_DECISION)
            row.update(stream=self._stream(agent.rng, f"{who}'s Generator"), coder=self._coder(learner.features),
                       clock=clock, step_seconds=inner.step_seconds or 1.0, agent_gamma=inner.gamma)
            self.keepers.append(_Keeper(agent, inner, learner, prq, row["stream"]))
            self.rows.append(row)

    def _check_learner(self, learner: Any, who: str) -> None:
        from keepaway_lite.sarsa import SarsaLambda
        from keepaway_lite.tiles import TileCoder

        _exactly(learner, SarsaLambda, f"{who}'s learner")
        _exactly(learner.features, TileCoder, f"{who}'s learner's feature map")
        if learner._weights.shape != (learner.n_actions, learner.n_tiles) or learner._weights.dtype != np.float64:
            raise CannotLower(f"{who}'s learner has weights of shape {learner._weights.shape}")

    def _stream(self, gen: Any, what: str) -> int:
        for s, g in enumerate(self.gens):
            if g is gen:
                return s
        if not isinstance(gen, np.random.Generator):
            raise CannotLower(f"{what} is a {type(gen).__name__}, not a numpy Generator")
        bg = gen.bit_generator
        if type(bg).__name__ not in REWINDABLE:
            raise CannotLower(f"{what} runs on {type(bg).__name__}; a team reads ahead and rewinds only "
                              f"{' and '.join(REWINDABLE)}")
        if bg.state.get("has_uint32"):
            raise CannotLower(f"{what} holds a buffered 32-bit draw, which rewinding would lose")
        self.gens.append(gen)
        return len(self.gens) - 1

    def _coder(self, coder: Any) -> int:
        for c, known in enumerate(self.coders):
            if known == coder:
                return c
        self.coders.append(coder)
        return len(self.coders) - 1

    def _entry(self, policy: Any, what: str) -> tuple[Any, np.ndarray, np.ndarray]:
        """(SarsaPolicy, rho_S, rho_A) of a library entry: a MappedPolicy of a SarsaPolicy with index
        maps, or a SarsaPolicy of the learner's own domain (the identity)."""
        from keepaway_lite.mapping import MappedPolicy
        from keepaway_lite.sarsa import SarsaPolicy
        from keepaway_lite.tiles import TileCoder

        if type(policy) is MappedPolicy:
            inner, m = policy.policy, policy.mapping
            if m._state_index is None or not m.source.state_names:
                raise CannotLower(f"{what} maps states with a callable, not an index array")
            state_map, action_map = np.asarray(m._state_index, dtype=np.int64), np.asarray(m._action_index, np.int64)
        else:
            inner = policy
            state_map = np.arange(policy.domain.n_state_variables, dtype=np.int64) if type(policy) is SarsaPolicy else None
            action_map = np.arange(policy.domain.n_actions, dtype=np.int64) if type(policy) is SarsaPolicy else None
        _exactly(inner, SarsaPolicy, what)
        _exactly(inner.features, TileCoder, f"{what}'s feature map")
        if inner._rng is not None:
            self._stream(inner._rng, f"{what}'s Generator")
        self._coder(inner.features)
        if not any(p is inner for p in self.policies):
            self.policies.append(inner)
        return inner, state_map, action_map


def _frozen(a: np.ndarray) -> np.ndarray:
    """A read-only view of ``a``."""
    v = a.view()
    v.setflags(write=False)
    return v


def _pack(arrays: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """The arrays of :data:`~keepaway_lite.keepaway.kernels.learn.VIEWS` copied into two flat ones
    (float64 ``reals``, int64 ``ints``) with their ``layout``; and each as a view of its flat array."""
    layout = np.ones((len(L.VIEWS), 4), dtype=np.int64)
    sizes = {np.float64: 0, np.int64: 0}
    for v, name in enumerate(L.VIEWS):
        a = arrays[name]
        kind = np.float64 if a.dtype == np.float64 else np.int64
        layout[v, 0] = sizes[kind]
        layout[v, 1:1 + a.ndim] = a.shape
        sizes[kind] += a.size
    reals, ints = np.zeros(sizes[np.float64]), np.zeros(sizes[np.int64], dtype=np.int64)
    views = {}
    for v, name in enumerate(L.VIEWS):
        a = arrays[name]
        heap = reals if a.dtype == np.float64 else ints
        views[name] = heap[layout[v, 0]:layout[v, 0] + a.size].reshape(a.shape)
        views[name][...] = a
    return reals, ints, layout, views


def _build(agents: list[Any], engine: str) -> CompiledTeam:
    """Check ``agents`` (CannotLower), make the team's arrays, then point the learners at them."""
    from keepaway_lite.keepaway.kernels.learn import trace_capacity

    plan = _Plan(agents)
    n = len(agents)
    # weights: the learners' tables, then the library policies'
    offsets, start = [], 0
    for k in plan.keepers:
        offsets.append(start)
        start += k.learner._weights.size
    policy_offset = {}
    for pol in plan.policies:
        policy_offset[id(pol)] = start
        start += pol.weights.size
    weights = np.zeros(start)
    for k, off in zip(plan.keepers, offsets):
        weights[off:off + k.learner._weights.size] = k.learner._weights.reshape(-1)
    for pol in plan.policies:
        weights[policy_offset[id(pol)]:policy_offset[id(pol)] + pol.weights.size] = pol.weights.reshape(-1)
    # coders
    max_vars = max(c.n_vars for c in plan.coders)
    max_tilings = max(c.n_tilings for c in plan.coders)
    coders_f = np.zeros((len(plan.coders), 4, max(max_vars, max_tilings)))
    coders_n = np.zeros((len(plan.coders), 2), dtype=np.int64)
    coders_base = np.zeros((len(plan.coders), max_vars, max_tilings), dtype=np.int64)
    for c, coder in enumerate(plan.coders):
        nv, nt = coder.n_vars, coder.n_tilings
        coders_f[c, L.C_SCALE, :nv] = coder._scale
        coders_f[c, L.C_LOW, :nv] = coder._low_scaled
        coders_f[c, L.C_TOP, :nv] = coder._top
        coders_f[c, L.C_SHIFT, :nt] = coder._shift
        coders_n[c] = nv, nt
        coders_base[c, :nv, :nt] = coder._base
    # library entries
    src_vars = max([len(e[1]) for e in plan.entries], default=0)
    src_actions = max([len(e[2]) for e in plan.entries], default=0)
    library = np.zeros((len(plan.entries), L.L_STATE_MAP + src_vars + src_actions), dtype=np.int64)
    stream_of = {id(g): s for s, g in enumerate(plan.gens)}
    for e, (pol, smap, amap) in enumerate(plan.entries):
        library[e, :L.L_STATE_MAP] = (plan.coders.index(pol.features), policy_offset[id(pol)], pol.features.n_tiles,
                                      pol.domain.n_actions, len(smap),
                                      -1 if pol._rng is None else stream_of[id(pol._rng)], L.L_STATE_MAP + src_vars)
        library[e, L.L_STATE_MAP:L.L_STATE_MAP + len(smap)] = smap
        library[e, L.L_STATE_MAP + src_vars:L.L_STATE_MAP + src_vars + len(amap)] = amap
    # keepers
    ki = np.zeros((n, L.KI_COUNT), dtype=np.int64)
    ki[:, L.KI_FORCED] = -1
    kf = np.zeros((n, L.KF_COUNT))
    caps = []
    n_choices = max([r["lib_count"] + 1 for r in plan.rows if "lib_count" in r], default=1)
    prq = np.zeros((n, 3, n_choices))
    for i, (k, r) in enumerate(zip(plan.keepers, plan.rows)):
        ln, p = k.learner, k.learner.params
        coder = ln.features
        cap = int(trace_capacity(coder.n_active, ln.n_actions, ln.n_tiles, ln._decay, p.trace_min))
        caps.append(cap)
        ki[i, [L.KI_STRATEGY, L.KI_MODE, L.KI_ENTRY, L.KI_STREAM, L.KI_CODER, L.KI_WEIGHTS, L.KI_N_TILES,
               L.KI_N_ACTIVE, L.KI_N_ACTIONS, L.KI_TRACE_CAP, L.KI_CLOCK]] = (
            r["strategy"], r["mode"], r.get("entry", 0), r["stream"], r["coder"], offsets[i], ln.n_tiles,
            coder.n_active, ln.n_actions, cap, r["clock"])
        kf[i, [L.KF_STEP, L.KF_GAMMA, L.KF_DECAY, L.KF_TRACE_MIN, L.KF_AGENT_GAMMA, L.KF_STEP_SECONDS]] = (
            ln._step, p.gamma, ln._decay, p.trace_min, r["agent_gamma"], r["step_seconds"])
        if r["strategy"] == L.EPSILON_GREEDY:
            ki[i, [L.KI_SCHEDULE, L.KI_EPISODE]] = r["schedule"], r["episode"]
            kf[i, [L.KF_START, L.KF_SLOPE, L.KF_P_GREEDY]] = r["start"], r["slope"], r["p_greedy"]
        if r["strategy"] in (L.PI_REUSE, L.PRQ):
            kf[i, [L.KF_PSI, L.KF_V]] = r["psi"], r["v"]
        if r["strategy"] == L.PRQ:
            m = r["lib_count"] + 1
            ki[i, [L.KI_LIB_START, L.KI_LIB_COUNT, L.KI_CHOSEN, L.KI_WARMUP, L.KI_GAIN, L.KI_TAU_CLOCK,
                   L.KI_EPISODE]] = (r["lib_start"], r["lib_count"], r["chosen"], r["warmup"], r["gain"],
                                     r["tau_clock"], r["episode"])
            kf[i, [L.KF_TAU, L.KF_TAU_STEP, L.KF_P_MIN, L.KF_TAU_CHOICE]] = (r["tau"], r["tau_step"], r["p_min"],
                                                                             r["tau_choice"])
            prq[i, L.P_W, :m] = r["w"]
            prq[i, L.P_COUNTS, :m] = r["counts"]
            prq[i, L.P_PROBS, :m] = r["probs"]
    n_vars = agents[0].learner.domain.n_state_variables
    traces = np.zeros((n, 2, max(caps)), dtype=np.int64)
    trace_values = np.zeros((n, max(caps)))
    last_tiles = np.zeros((n + 2, max(c.n_active for c in plan.coders)), dtype=np.int64)
    last_state = np.zeros((n, n_vars))
    sources = np.zeros((n, 64), dtype=np.int64)
    for i, k in enumerate(plan.keepers):  # an episode under way goes on in the kernels
        la = k.inner
        if not la.active:
            continue
        ki[i, [L.KI_H, L.KI_ACTION, L.KI_ACTIVE]] = la.h, la._action, 1
        kf[i, [L.KF_RETURN, L.KF_UNDISCOUNTED, L.KF_DISCOUNT]] = la._ret, la._undiscounted, la._discount
        if la.h > sources.shape[1]:
            sources = np.zeros((n, 2 * la.h), dtype=np.int64)
        sources[i, :la.h] = [SOURCES.index(s) for s in la.sources]
        x = np.asarray(la._state, dtype=float)
        last_state[i] = x
        last_tiles[i, :k.learner.features.n_active] = k.learner.features.active_tiles(x)
        index, tile, value = k.learner._traces
        if index.size > caps[i]:
            raise CannotLower(f"keeper {i + 1} holds {index.size} traces, more than the {caps[i]} a team keeps")
        ki[i, L.KI_N_TRACES] = index.size
        traces[i, L.T_INDEX, :index.size] = index
        traces[i, L.T_TILE, :index.size] = tile
        trace_values[i, :index.size] = value
    block = max(256, 8 * n + 8)
    arrays = dict(keepers_i=ki, keepers_f=kf, weights=weights, traces=traces, trace_values=trace_values, last_tiles=last_tiles,
                  coders_f=coders_f, coders_n=coders_n, coders_base=coders_base, library=library, prq=prq,
                  uniforms=np.zeros((len(plan.gens), block)), cursor=np.zeros((len(plan.gens), 3), dtype=np.int64),
                  sources=sources, mark=np.zeros(max(c.n_tiles for c in plan.coders), dtype=np.bool_),
                  last_state=last_state,
                  scratch=np.zeros((3, max([n_vars, src_vars] + [k.learner.n_actions for k in plan.keepers]
                                           + [len(e[2]) for e in plan.entries]))))
    team = CompiledTeam(plan.keepers, engine, arrays, plan.gens, block)
    for k, off in zip(plan.keepers, offsets):  # share, not copy: each learner's table is a view of the team's
        ln = k.learner
        ln._weights = team._weights[off:off + ln._weights.size].reshape(ln.n_actions, ln.n_tiles)
        ln._version += 1
        ln._q_memo = None
    return team


__all__ = ["CompiledTeam", "CannotLower", "lowering_problem", "KERNELS", "REWINDABLE"]
