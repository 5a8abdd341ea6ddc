"""Tests for keepaway_lite.keepaway.team (the compiled team) and keepaway_lite.keepaway.kernels.learn.

The Python agents are the reference. Each case builds one team of agents twice from the same
seeds, lowers the second copy to a CompiledTeam, and drives both with the same sequence of
decisions (random plausible states in the coders' ranges, some out of range, some repeated;
rewards of 0.1 to 3 s in whole cycles; episodes of 1 to 40 cycles with deciders; some keepers
sitting episodes out). Every action must be the same at every decision, and after every
episode everything the agents hold must be equal: histories, PRQ's W, U, tau and choices, the
strategies' counters, the traces, the Generators' states.

Tolerance: none. Weights and Q are compared bit for bit (``array_equal``), not to 1e-12: the
kernels add Q over the active tiles in numpy's own pairwise order (``kernels.learn.gather_sum``,
pinned against ``np.sum`` below) and make every other floating-point operation in the order
the Python agents make it, so the two paths give the same numbers to the last bit (a summation
in another order would differ in the last bits, about 1e-16 of Q, and could then turn a
near-tie into another action).
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from keepaway_lite._jit import kernels
from keepaway_lite.keepaway.kernels import learn as L
from keepaway_lite.keepaway.team import CompiledTeam, lowering_problem
from keepaway_lite.lab.protocol import LearnParams
from keepaway_lite.lab.training import (
    make_keepers,
    scratch_strategy,
    transferred_strategy,
)
from keepaway_lite.learners import ConstantSchedule, argmax
from keepaway_lite.mapping import candidate_library, keepaway_mapping
from keepaway_lite.mdp import Domain
from keepaway_lite.reuse import (
    SOURCES,
    Boltzmann,
    EpsilonGreedy,
    Greedy,
    LearningAgent,
    PiReuse,
    PRQAgent,
    psi_at,
    selection_probabilities,
)
from keepaway_lite.sarsa import SarsaLambda, SarsaParams, SarsaPolicy, replace_traces
from keepaway_lite.state_variables import state_variable_names
from keepaway_lite.tiles import keepaway_tile_coder

ENGINES = ("python", "numba")


# --------------------------------------------------------------------------- building teams


def domain(n: int, m: int) -> Domain:
    return Domain(f"keepaway {n}v{m} 25x25", n, ("hold",) + tuple(f"pass K{k}" for k in range(2, n + 1)),
                  state_names=state_variable_names(n, m))


def fake_env(n: int, m: int) -> SimpleNamespace:
    """What make_keepers reads of an env: its domain and configuration."""
    return SimpleNamespace(domain=domain(n, m), config=SimpleNamespace(
        n_keepers=n, n_takers=m, field_length=25.0, field_width=25.0, cycle_seconds=0.1))


def past_policy(n: int, m: int, keeper: int, rng: np.random.Generator | None) -> SarsaPolicy:
    """A "learned" NvM policy: random weights, zero over a third of the tiles (ties of all actions
    there), and the last two actions' tables equal (ties between them everywhere)."""
    coder = keepaway_tile_coder(n, m)
    w = np.random.default_rng([n, m, keeper]).normal(size=(n, coder.n_tiles))
    w[:, ::3] = 0.0
    w[-1] = w[-2]
    return SarsaPolicy(domain(n, m), coder, w, name=f"{n}v{m} keeper {keeper}", rng=rng)


def libraries(n: int, m: int, sources: list[tuple[int, int]], rng: np.random.Generator,
              kinds: list[str] | None = None) -> list[list]:
    """Per keeper, its policies of the smaller tasks mapped into NvM (training.load_libraries)."""
    target = domain(n, m)
    libs: list[list] = [[] for _ in range(n)]
    for sn, sm in sources:
        for i in range(sn):
            pol = past_policy(sn, sm, i + 1, rng)
            libs[i].extend(candidate_library([pol], target, kinds) if kinds else
                           [keepaway_mapping(pol.domain, target).apply(pol)])
    return libs


def keepers(n: int, m: int, params: LearnParams, sources: list[tuple[int, int]] = (), seed: int = 0,
            kinds: list[str] | None = None) -> list:
    rngs = [np.random.default_rng([seed, i]) for i in range(n)]
    return make_keepers(fake_env(n, m), params, libraries(n, m, list(sources), np.random.default_rng([seed, 99]), kinds),
                        rngs)


# --------------------------------------------------------------------------- driving both


def random_state(coder, rng: np.random.Generator) -> np.ndarray:
    """A plausible state: each variable uniform in its range, one in twenty up to 20% beyond a bound
    (clipped by the coder to the bound's tiles)."""
    lo, hi = np.array(coder.lows), np.array(coder.highs)
    span = hi - lo
    x = lo + span * rng.random(coder.n_vars)
    out = rng.random(coder.n_vars) < 0.05
    beyond = 0.2 * span * rng.random(coder.n_vars)
    x[out] = np.where(rng.random(coder.n_vars) < 0.5, lo - beyond, hi + beyond)[out]
    return x


def library_generators(agents: list) -> list[np.random.Generator]:
    gens = []
    for a in agents:
        for pol in getattr(a, "library", ()):
            g = getattr(pol, "policy", pol)._rng
            if g is not None and all(g is not h for h in gens):
                gens.append(g)
    return gens


def play(python_agents: list, team: CompiledTeam, episodes: int, seed: int = 0,
         choices: tuple | None = None) -> list[np.ndarray]:
    """Drive the Python agents and the team with the same decisions; check every action and,
    after every episode, every agent. Returns the actions of each cycle. ``choices``: a
    TeamChoice over each (the Python agents', the team's), called around every episode."""
    n = len(python_agents)
    coder = python_agents[0].learner.features
    drv = np.random.default_rng(seed)
    first = np.zeros(n, dtype=bool)
    reward = np.zeros(n)
    actions = np.full(n, -1, dtype=np.int64)
    last: list[np.ndarray | None] = [None] * n
    record = []
    for ep in range(episodes):
        players = [i for i in range(n) if drv.random() < 0.85] or [int(drv.integers(n))]
        started = np.zeros(n, dtype=bool)
        if choices is not None:
            assert choices[0].before_episode() == choices[1].before_episode()
        team.prepare()
        for _ in range(int(drv.integers(1, 41))):
            k = int(drv.integers(1, min(3, len(players)) + 1))
            deciders = np.sort(drv.choice(players, size=k, replace=False)).astype(np.int64)
            svec = np.full((n, coder.n_vars), np.nan)  # non-deciders' rows are never read
            for i in deciders:
                repeat = last[i] is not None and drv.random() < 0.15
                svec[i] = last[i] if repeat else random_state(coder, drv)
                last[i] = svec[i].copy()
                first[i] = not started[i]
                reward[i] = drv.integers(1, 31) / 10.0
            team.decide(first, reward, svec, deciders, actions)
            for i in deciders:
                a = python_agents[i]
                expected = a.start(svec[i].copy()) if first[i] else a.step(float(reward[i]), svec[i].copy())
                assert actions[i] == expected, f"episode {ep}, keeper {i + 1}"
                started[i] = True
            record.append(actions[deciders].copy())
        ends = drv.integers(1, 31, size=n) / 10.0
        for i in np.flatnonzero(started):
            python_agents[i].end(float(ends[i]))
        team.end(started, ends)
        assert_same_agents(python_agents, team.agents)
        if choices is not None:
            np.testing.assert_equal(choices[0].after_episode(), choices[1].after_episode())
    return record


def _inner(agent):
    return agent.agent if isinstance(agent, PRQAgent) else agent


def assert_same_agents(expected: list, got: list) -> None:
    for i, (a, b) in enumerate(zip(expected, got)):
        la, lb = _inner(a), _inner(b)
        assert la.history == lb.history, f"keeper {i + 1}"
        assert (la.active, la.h, la.sources, la._ret, la._undiscounted, la._discount, la._action, la.episode_h) == \
               (lb.active, lb.h, lb.sources, lb._ret, lb._undiscounted, lb._discount, lb._action, lb.episode_h)
        if la._state is not None:
            np.testing.assert_array_equal(lb._state, la._state)
        np.testing.assert_array_equal(b.learner.weights, a.learner.weights)
        for x, y in zip(a.learner._traces, b.learner._traces):
            np.testing.assert_array_equal(y, x)
        if isinstance(la.strategy, EpsilonGreedy):
            assert (la.strategy.episode, la.strategy.p_greedy) == (lb.strategy.episode, lb.strategy.p_greedy)
        assert a.rng.bit_generator.state == b.rng.bit_generator.state
        if isinstance(a, PRQAgent):
            np.testing.assert_array_equal(b.w, a.w)
            np.testing.assert_array_equal(b.counts, a.counts)
            assert b.counts.dtype == a.counts.dtype
            assert (a.tau, a._chosen) == (b.tau, b._chosen)
            np.testing.assert_array_equal(b._probs, a._probs)
            assert (la.strategy is a._greedy) == (lb.strategy is b._greedy)
            assert [r.past_policy.name for r in a._reuse if r is la.strategy] == \
                   [r.past_policy.name for r in b._reuse if r is lb.strategy]
            assert len(a.history) == len(b.history)
            for e, f in zip(a.history, b.history):
                assert (e.chosen, e.tau, e.ret) == (f.chosen, f.tau, f.ret)
                np.testing.assert_array_equal(f.probabilities, e.probabilities)
                np.testing.assert_array_equal(f.w, e.w)
    for g, h in zip(library_generators(expected), library_generators(got)):
        assert g.bit_generator.state == h.bit_generator.state


def twin_teams(build, engine: str = "numba") -> tuple[list, CompiledTeam]:
    python_agents, lowered = build(), build()
    assert lowering_problem(lowered) is None
    team = CompiledTeam.lower(lowered, engine)
    assert team is not None
    return python_agents, team


# --------------------------------------------------------------------------- the team against the agents


@pytest.mark.parametrize("params", [
    LearnParams(greedy_step=0.02), LearnParams(exploration="epsilon", epsilon=0.3),
    LearnParams(greedy_step=0.05, gamma=0.9, lam=0.9), LearnParams(greedy_step=0.05, lam=1.0),
], ids=["paper-schedule", "fixed-epsilon", "discounted", "traces-never-decay"])
def test_scratch_team_plays_like_the_agents(params):
    python_agents, team = twin_teams(lambda: keepers(3, 2, params))
    play(python_agents, team, 60)
    assert sum(len(a.history) for a in python_agents) > 100


def test_value_transfer_weights_and_a_mixed_layout():
    """Keepers 1-3 start from rho_CMAC of 3v2 policies (value_transfer.transferred_learner: another
    tile layout), keeper 4 from scratch on the reference coder: tables of two sizes in one team."""
    from keepaway_lite.value_transfer import transferred_learner

    params = LearnParams(greedy_step=0.05)

    def build():
        target = domain(4, 3)
        learners = [transferred_learner(past_policy(3, 2, i + 1, None), target, params.sarsa()) for i in range(3)]
        learners.append(SarsaLambda(target, keepaway_tile_coder(4, 3), params.sarsa()))
        strategies = [transferred_strategy(params, "epsilon") for _ in range(3)] + [None]
        rngs = [np.random.default_rng([5, i]) for i in range(4)]
        return make_keepers(fake_env(4, 3), params, [], rngs, learners, strategies)

    python_agents, team = twin_teams(build)
    assert python_agents[0].learner.n_tiles != python_agents[3].learner.n_tiles
    assert np.abs(python_agents[0].learner.weights).sum() > 0
    with pytest.raises(ValueError, match="differ in shape"):
        team.weights
    play(python_agents, team, 40)


def test_prq_with_a_3v2_policy_mapped_into_4v3():
    python_agents, team = twin_teams(lambda: keepers(4, 3, LearnParams(tau_step=0.2), [(3, 2)]))
    assert [type(a) for a in python_agents] == [PRQAgent] * 3 + [LearningAgent]
    play(python_agents, team, 80)
    chosen = [e.chosen for a in python_agents[:3] for e in a.history]
    assert 0 in chosen and 1 in chosen  # both the new policy and the past one were run
    sources = {s for a in python_agents[:3] for r in a.agent.history for s in r.sources}
    assert sources == {"past", "greedy", "random"}


def test_prq_with_two_library_entries_in_5v4():
    """Table 5's 5v4: keepers 1-3 reuse their 3v2 and 4v3 policies, keeper 4 its 4v3 one, keeper 5 none."""
    params = LearnParams(tau_step=0.1, p_min=0.25)  # a floor: no lock-in, every choice is run
    python_agents, team = twin_teams(lambda: keepers(5, 4, params, [(3, 2), (4, 3)]))
    assert [len(getattr(a, "library", ())) for a in python_agents] == [2, 2, 2, 1, 0]
    play(python_agents, team, 60)
    assert {e.chosen for a in python_agents[:3] for e in a.history} == {0, 1, 2}


def test_prq_over_candidate_mappings():
    kinds = ["names", "farthest", "swap-T2-T3", "all-to-last"]
    python_agents, team = twin_teams(lambda: keepers(4, 3, LearnParams(tau_step=0.05), [(3, 2)], kinds=kinds))
    assert len(python_agents[0].library) == 4
    play(python_agents, team, 60)


def test_psi_clock_in_cycles_and_a_floor_under_the_choices():
    params = LearnParams(psi_clock="cycle", p_min=0.2, tau_step=0.5, v=0.97)
    python_agents, team = twin_teams(lambda: keepers(4, 3, params, [(3, 2)]))
    assert python_agents[0].agent.step_seconds == 0.1
    play(python_agents, team, 60)
    p = np.array([e.probabilities for e in python_agents[0].history])
    assert p.min() >= 0.2 - 1e-12


@pytest.mark.parametrize("params", [
    LearnParams(psi_clock="episode", v=0.9, tau_step=0.2),
    LearnParams(warmup=3, tau_step=0.5),
    LearnParams(gain="last", tau_step=0.3),
    LearnParams(tau_clock="decision", tau_step=0.02),
    LearnParams(tau0=0.5, tau_step=0.1, warmup=1, gain="last", tau_clock="decision"),
], ids=["psi-per-episode", "warmup", "gain-last", "tau-per-decision", "all-together"])
def test_prq_readings_play_like_the_agents(params):
    """The study's readings of Table 2 (psi per episode, a warm-up, W as the last return, tau per
    decision, tau's start): the compiled team makes the Python agents' choices, gains and tau."""
    python_agents, team = twin_teams(lambda: keepers(5, 4, params, [(3, 2), (4, 3)]))
    play(python_agents, team, 40)
    a = python_agents[0]
    chosen = [e.chosen for e in a.history]
    if params.warmup:
        first = chosen[:3 * params.warmup]  # three choices, least played first: 0, 1, 2, 0, 1, 2, ...
        assert first == [k % 3 for k in range(3 * params.warmup)]
        assert all(e.probabilities.max() == 1.0 for e in a.history[:3 * params.warmup])
    if params.gain == "last":
        assert all(e.w[e.chosen] == e.ret for e in a.history)
    decisions = [r.decisions for r in a.agent.history]
    if params.tau_clock == "decision":
        assert a.tau == pytest.approx(params.tau0 + params.tau_step * sum(decisions))
        assert [e.tau for e in a.history][1] == pytest.approx(params.tau0 + params.tau_step * decisions[0])
    else:
        assert a.tau == pytest.approx(params.tau0 + params.tau_step * len(a.history))


def test_a_team_choice_is_each_keepers_own_policy_and_plays_alike_in_both_engines():
    """prq_choice "team" in 5v4: one draw per episode over (new, the 3v2 source, the 4v3 source);
    keeper 4, without a 3v2 policy, plays its new policy when the team reuses 3v2's, and its own
    entry 1 when the team reuses 4v3's; the compiled team makes the same choices as the agents."""
    from keepaway_lite.lab.training import team_choice

    params = LearnParams(tau_step=0.1, p_min=0.2, prq_choice="team")
    python_agents, team = twin_teams(lambda: keepers(5, 4, params, [(3, 2), (4, 3)]))
    origins = [[0, 1], [0, 1], [0, 1], [1], []]
    twins = [team_choice(agents, origins, 2, params, np.random.default_rng(7), ["3v2", "4v3"])
             for agents in (python_agents, team.agents)]
    assert twins[0].entries == [[1, 2], [1, 2], [1, 2], [0, 1]]
    play(python_agents, team, 50, choices=tuple(twins))
    t = twins[0]
    assert {e.chosen for e in t.history} == {0, 1, 2} and t.counts.sum() <= 50
    for a, row in zip(python_agents[:4], t.entries):  # each keeper played the team's choice, mapped to its own
        own = [e.chosen for e in a.history]
        assert set(own) <= {0} | set(row)
    keeper4 = [e.chosen for e in python_agents[3].history]
    assert 0 in keeper4 and 1 in keeper4
    np.testing.assert_array_equal(twins[1].w, t.w)
    assert [e.chosen for e in twins[1].history] == [e.chosen for e in t.history]
    assert t.tau == pytest.approx(0.1 * 50)
    for k, e in enumerate(t.history):  # W_j is the running mean of the team's returns R when j was played
        assert np.isnan(e.ret) or e.w[e.chosen] == pytest.approx(
            np.mean([f.ret for f in t.history[:k + 1] if f.chosen == e.chosen and not np.isnan(f.ret)]))


def test_gains_started_at_source_values_count_as_one_return_in_both_engines():
    params = LearnParams(tau_step=0.2)

    def build():
        agents = keepers(4, 3, params, [(3, 2)])
        return [PRQAgent(a.learner, a.library, a.rng, tau_step=0.2, initial_gains=[6.0 + i])
                if isinstance(a, PRQAgent) else a for i, a in enumerate(agents)]

    python_agents, team = twin_teams(build)
    assert python_agents[1].w.tolist() == [0.0, 7.0] and python_agents[1].counts.tolist() == [0, 1]
    play(python_agents, team, 30)
    a = python_agents[0]
    past = [e.ret for e in a.history if e.chosen == 1]
    assert past and a.w[1] == pytest.approx((6.0 + sum(past)) / (1 + len(past)))
    with pytest.raises(ValueError, match="initial_gains must be 1 finite numbers"):
        PRQAgent(a.learner, a.library, a.rng, initial_gains=[1.0, 2.0])


def test_psi_per_episode_is_constant_within_an_episode_and_decays_across():
    """psi_k = psi v^(k-1) over a keeper's episodes: with psi 1, every decision of the first
    episode follows the past policy; by episode k, P(past) is v^(k-1) at every decision."""
    params = LearnParams(psi_clock="episode", v=0.5, tau_step=0.0, warmup=0)
    python_agents, team = twin_teams(lambda: keepers(4, 3, params, [(3, 2)]))
    play(python_agents, team, 30)
    late = []
    for a in python_agents[:3]:
        for k, (e, r) in enumerate(zip(a.history, a.agent.history)):
            if e.chosen == 1 and k == 0:
                assert set(r.sources) == {"past"}  # psi_1 = 1 at every decision of the first episode
            if e.chosen == 1 and k >= 8:
                late.extend(r.sources)  # psi_k <= 0.5^8: the past policy almost never
    assert len(late) >= 20
    assert late.count("past") <= len(late) // 20


def test_both_engines_make_the_same_choices():
    build = lambda: keepers(4, 3, LearnParams(greedy_step=0.1, tau_step=0.3), [(3, 2)], seed=3)  # noqa: E731
    runs = []
    for engine in ENGINES:
        python_agents, team = twin_teams(build, engine)
        runs.append(play(python_agents, team, 4, seed=11))
    assert len(runs[0]) == len(runs[1]) and all(np.array_equal(a, b) for a, b in zip(*runs))


def test_lowering_in_the_middle_of_an_episode_goes_on_from_there():
    params = LearnParams(greedy_step=0.1, tau_step=0.2)
    python_agents, lowered = keepers(4, 3, params, [(3, 2)]), keepers(4, 3, params, [(3, 2)])
    coder = python_agents[0].learner.features
    rng = np.random.default_rng(2)
    for agents in (python_agents, lowered):  # one episode and a half in Python, both alike
        states = np.random.default_rng(8)
        for a in agents:
            a.start(random_state(coder, states))
            a.step(0.5, random_state(coder, states))
            a.end(1.2)
            a.start(random_state(coder, states))
            a.step(0.3, random_state(coder, states))
    team = CompiledTeam.lower(lowered, "numba")
    first = np.zeros(4, dtype=bool)
    reward = np.full(4, 0.4)
    actions = np.zeros(4, dtype=np.int64)
    for _ in range(5):
        svec = np.array([random_state(coder, rng) for _ in range(4)])
        team.decide(first, reward, svec, np.arange(4), actions)
        assert list(actions) == [a.step(0.4, svec[i].copy()) for i, a in enumerate(python_agents)]
    for a in python_agents:
        a.end(0.9)
    team.end(np.ones(4, dtype=bool), np.full(4, 0.9))
    assert_same_agents(python_agents, team.agents)
    play(python_agents, team, 10)


def test_the_weights_are_shared_not_copied():
    python_agents, team = twin_teams(lambda: keepers(3, 2, LearnParams(greedy_step=0.05)))
    lowered = team.agents
    assert team.weights.shape == (3, 3, lowered[0].learner.n_tiles)
    for i, a in enumerate(lowered):
        assert np.shares_memory(a.learner.weights, team.weights[i])
    play(python_agents, team, 20)
    assert np.abs(team.weights).sum() > 0
    for a, b in zip(python_agents, lowered):  # a greedy snapshot after training sees the learned weights
        np.testing.assert_array_equal(b.learner.greedy_policy().weights, a.learner.greedy_policy().weights)
        assert b.learner.q_values(np.zeros(b.learner.features.n_vars)).tolist() == \
               a.learner.q_values(np.zeros(a.learner.features.n_vars)).tolist()


def test_generators_are_where_the_agents_would_leave_them_between_episodes():
    """Drawing from a keeper's Generator between episodes (as a checkpoint might) changes nothing."""
    python_agents, team = twin_teams(lambda: keepers(3, 2, LearnParams(greedy_step=0.05)))
    play(python_agents, team, 5)
    for a, b in zip(python_agents, team.agents):
        assert a.rng.random() == b.rng.random()
    play(python_agents, team, 5, seed=1)


def test_errors_are_the_agents_errors():
    team = CompiledTeam.lower(keepers(3, 2, LearnParams()), "numba")
    n_vars = team.agents[0].learner.features.n_vars
    actions = np.zeros(3, dtype=np.int64)
    svec = np.ones((3, n_vars))
    with pytest.raises(RuntimeError, match="outside an episode"):
        team.decide(np.zeros(3, dtype=bool), np.ones(3), svec, np.array([0]), actions)
    bad = svec.copy()
    bad[1, 3] = np.nan
    with pytest.raises(ValueError, match=r"d\(K1,T1\) of keeper 2 is NaN"):
        team.decide(np.ones(3, dtype=bool), np.ones(3), bad, np.array([1]), actions)
    team.decide(np.ones(3, dtype=bool), np.ones(3), svec, np.array([0]), actions)
    with pytest.raises(ValueError, match="finite number of seconds"):
        team.decide(np.zeros(3, dtype=bool), np.full(3, np.inf), svec, np.array([0]), actions)
    with pytest.raises(ValueError, match="one entry per keeper"):
        team.decide(np.ones(3, dtype=bool), np.ones(3), np.ones((3, 4)), np.array([0]), actions)
    with pytest.raises(RuntimeError, match="outside an episode"):
        team.end(np.array([False, False, True]), np.ones(3))


# --------------------------------------------------------------------------- what cannot be lowered


def _scratch_agent(strategy, learner=None, rng=None):
    d = domain(3, 2)
    learner = learner if learner is not None else SarsaLambda(d, keepaway_tile_coder(3, 2))
    return LearningAgent(learner, strategy, rng if rng is not None else np.random.default_rng(0))


def test_lower_refuses_what_it_cannot_play():
    ok = [_scratch_agent(scratch_strategy(LearnParams())) for _ in range(2)]
    assert CompiledTeam.lower(ok, "python") is not None
    cases = {
        "Boltzmann": _scratch_agent(Boltzmann(1.0)),
        "schedule": _scratch_agent(EpsilonGreedy(lambda k: min(1.0, 1e-4 * k))),
        "not a SarsaLambda": _scratch_agent(EpsilonGreedy(0.5), learner=type("Other", (SarsaLambda,), {})(
            domain(3, 2), keepaway_tile_coder(3, 2))),
        "MT19937": _scratch_agent(EpsilonGreedy(0.5), rng=np.random.Generator(np.random.MT19937(0))),
    }
    shared = EpsilonGreedy(0.5)  # one episode counter for two keepers: the team keeps one per keeper
    cases["shares its epsilon-greedy strategy"] = _scratch_agent(shared)
    for why, agent in cases.items():
        agents = [_scratch_agent(shared if "shares" in why else EpsilonGreedy(0.5)), agent]
        assert CompiledTeam.lower(agents, "numba") is None
        assert why in lowering_problem(agents)
    callable_map = keepaway_mapping(domain(3, 2), domain(4, 3))
    from keepaway_lite.mapping import Mapping
    odd = Mapping(domain(3, 2), domain(4, 3), lambda s: np.asarray(s)[callable_map.state_map])
    prq = PRQAgent(SarsaLambda(domain(4, 3), keepaway_tile_coder(4, 3)), [odd.apply(past_policy(3, 2, 1, None))],
                   np.random.default_rng(0))
    assert CompiledTeam.lower([prq], "numba") is None and "callable" in lowering_problem([prq])


def test_greedy_and_fixed_pi_reuse_strategies_lower_too():
    def build():
        d = domain(4, 3)
        past = keepaway_mapping(domain(3, 2), d).apply(past_policy(3, 2, 1, np.random.default_rng(4)))
        return [LearningAgent(SarsaLambda(d, keepaway_tile_coder(4, 3)), s, np.random.default_rng([1, i]))
                for i, s in enumerate([Greedy(), PiReuse(past, 0.8, 0.9), EpsilonGreedy(ConstantSchedule(0.7))])]

    python_agents, team = twin_teams(build)
    play(python_agents, team, 30)


# --------------------------------------------------------------------------- the kernels


@pytest.fixture(scope="module", params=ENGINES)
def K(request):
    return kernels("keepaway_lite.keepaway.kernels.learn", request.param)


def coder_arrays(coder):
    return coder._scale, coder._low_scaled, coder._top, coder._shift, coder._base.astype(np.int64)


def test_active_tiles_are_the_tile_coders(K):
    rng = np.random.default_rng(0)
    for n, m in ((3, 2), (5, 4)):
        coder = keepaway_tile_coder(n, m)
        out = np.zeros(coder.n_active, dtype=np.int64)
        for _ in range(50):
            x = random_state(coder, rng)
            assert K.active_tiles(x, *coder_arrays(coder), out) == -1
            np.testing.assert_array_equal(out, coder.active_tiles(x))
        x[4] = np.nan
        assert K.active_tiles(x, *coder_arrays(coder), out) == 4


def test_gather_sum_adds_in_numpys_order(K):
    """Bit for bit np.sum (pairwise) of the gathered values, for sizes across every level of the split."""
    rng = np.random.default_rng(1)
    values = rng.normal(size=5000) * 10.0 ** rng.uniform(-8, 8, 5000)
    for n in list(range(1, 300, 7)) + [416, 608, 800, 913, 1200, 2000, 4000]:
        index = rng.integers(0, 4000, n)
        assert K.gather_sum(values, 1000, index, 0, n) == values[1000 + index].sum(), n
        assert K.gather_sum(values, 0, index, n // 3, n - n // 3) == values[index[n // 3:]].sum(), n


def test_q_values_are_the_learners(K):
    rng = np.random.default_rng(2)
    coder = keepaway_tile_coder(4, 3)
    learner = SarsaLambda.with_weights(domain(4, 3), coder, rng.normal(size=(4, coder.n_tiles)))
    q = np.zeros(4)
    for _ in range(20):
        x = random_state(coder, rng)
        K.q_values(learner.weights.reshape(-1), 0, coder.n_tiles, coder.active_tiles(x).astype(np.int64),
                   coder.n_active, 4, q)
        np.testing.assert_array_equal(q, learner.q_values(x))


def test_sarsa_backup_is_replace_traces_and_the_update(K):
    """The kernel's trace set and weights after each backup are SarsaLambda.update's, exactly."""
    rng = np.random.default_rng(3)
    coder = keepaway_tile_coder(3, 2)
    params = SarsaParams(lam=0.7)
    learner = SarsaLambda(domain(3, 2), coder, params)
    cap = K.trace_capacity(coder.n_active, 3, coder.n_tiles, learner._decay, params.trace_min)
    assert cap == coder.n_active * (1 + int(np.ceil(np.log(params.trace_min) / np.log(0.7))))
    weights = np.zeros(3 * coder.n_tiles)
    traces = np.zeros((2, cap), dtype=np.int64)
    values = np.zeros(cap)
    mark = np.zeros(coder.n_tiles, dtype=bool)
    n = 0
    states = [random_state(coder, rng) for _ in range(6)]
    s, a = states[0], 0
    for step in range(1, 40):
        s2 = states[int(rng.integers(6))] if step % 3 else random_state(coder, rng)  # revisits: replacing
        a2, r = int(rng.integers(3)), float(rng.integers(1, 30)) / 10
        tiles = coder.active_tiles(s).astype(np.int64)
        q_sa = K.gather_sum(weights, a * coder.n_tiles, tiles, 0, coder.n_active)
        q_next = K.gather_sum(weights, a2 * coder.n_tiles, coder.active_tiles(s2).astype(np.int64), 0, coder.n_active)
        delta = learner.update(s, a, r, s2, a2)
        assert delta == r + params.gamma * q_next - q_sa
        n = K.sarsa_backup(weights, 0, coder.n_tiles, traces, values, n, cap, tiles, coder.n_active, a,
                           learner._decay, params.trace_min, mark, learner._step * delta)
        index, tile, value = learner._traces
        np.testing.assert_array_equal(traces[0, :n], index)
        np.testing.assert_array_equal(traces[1, :n], tile)
        np.testing.assert_array_equal(values[:n], value)
        np.testing.assert_array_equal(weights, learner.weights.reshape(-1))
        assert not mark.any()
        s, a = s2, a2
    # the same trace set through sarsa.replace_traces, for the record
    t = replace_traces((traces[0, :n], traces[1, :n], values[:n]), tiles, 1, coder.n_tiles, 0.7, 0.01)
    m = K.sarsa_backup(np.zeros_like(weights), 0, coder.n_tiles, traces, values, n, cap, tiles, coder.n_active, 1,
                       0.7, 0.01, mark, 0.0)
    np.testing.assert_array_equal(traces[0, :m], t[0])
    np.testing.assert_array_equal(values[:m], t[2])
    assert K.sarsa_backup(weights, 0, coder.n_tiles, traces, values, 0, coder.n_active - 1, tiles, coder.n_active,
                          0, 0.7, 0.01, mark, 0.0) == -1  # no room for one visit: refused


def test_trace_capacity_edges(K):
    assert K.trace_capacity(10, 3, 100, 1.0, 0.01) == 300  # traces never decay: every weight
    assert K.trace_capacity(10, 3, 100, 0.0, 0.01) == 10  # gamma lambda = 0: the last visit only
    assert K.trace_capacity(416, 3, 5280, 0.5, 0.01) == 416 * 8  # the paper: 3,328


def test_selection_probabilities_and_the_choice_are_prqs(K):
    rng = np.random.default_rng(4)
    p = np.zeros(8)
    for _ in range(200):
        n = int(rng.integers(1, 9))
        w = rng.normal(size=n) * 10 ** rng.uniform(-1, 3)
        tau = float(rng.uniform(0, 50))
        p_min = float(rng.choice([0.0, rng.uniform(0, 1 / n)]))
        assert K.selection_probabilities(w, n, tau, p_min, p)
        expected = selection_probabilities(w, tau, p_min)
        np.testing.assert_array_equal(p[:n], expected)
        u = float(rng.random())
        cdf = np.cumsum(expected)
        assert K.prq_choice(p, n, u) == min(np.searchsorted(cdf, u * cdf[-1], side="right"), n - 1)
    assert not K.selection_probabilities(np.array([np.inf, 0.0]), 2, 1.0, 0.0, p)


def test_choices_draw_what_the_strategies_draw(K):
    """argmax, epsilon-greedy and pi-reuse against learners.argmax, EpsilonGreedy and PiReuse: the same
    actions, sources and number of uniforms taken, ties included (the library policy's own stream)."""
    target = domain(4, 3)
    past = keepaway_mapping(domain(3, 2), target).apply(past_policy(3, 2, 1, np.random.default_rng(9)))
    pol = past.policy
    coder = pol.features
    lib = np.zeros((1, L.L_STATE_MAP + 13 + 3), dtype=np.int64)
    lib[0, :L.L_STATE_MAP] = 0, 0, coder.n_tiles, 3, 13, 1, L.L_STATE_MAP + 13
    lib[0, L.L_STATE_MAP:L.L_STATE_MAP + 13] = past.mapping.state_map
    lib[0, L.L_STATE_MAP + 13:] = past.mapping._action_index
    cf = np.zeros((1, 4, 32))
    cf[0, L.C_SCALE, :13], cf[0, L.C_LOW, :13], cf[0, L.C_TOP, :13], cf[0, L.C_SHIFT] = coder_arrays(coder)[:4]
    cn = np.array([[13, 32]])
    cb = coder._base.astype(np.int64)[None]
    scratch = np.zeros(13), np.zeros(coder.n_active, dtype=np.int64), np.zeros(3)
    reference = np.random.default_rng(5)
    pol._rng = np.random.default_rng(6)
    uniforms = np.vstack([np.random.default_rng(5).random(4000), np.random.default_rng(6).random(4000)])
    cursor = np.zeros((2, 3), dtype=np.int64)
    rng = np.random.default_rng(7)
    tcoder = keepaway_tile_coder(4, 3)
    epsilon = EpsilonGreedy(0.6)
    epsilon.begin_episode()
    sources = SOURCES  # the kernels' source codes index it
    for step in range(200):
        q = rng.integers(0, 3, 4).astype(float)  # ties often
        assert K.argmax(q, 4, uniforms, cursor, 0) == argmax(q, reference)
        a, src = K.epsilon_greedy(q, 4, 0.6, uniforms, cursor, 0)
        assert (a, sources[src]) == epsilon.choose(None, q, 1, reference)
        x = random_state(tcoder, rng)
        h = step % 20 + 1
        assert K.psi_at(h, 1.0, 0.9) == psi_at(h, 1.0, 0.9)
        a, src = K.pi_reuse(q, 4, K.psi_at(h, 1.0, 0.9), x, 0, lib, pol.weights.reshape(-1), cf, cn, cb,
                            uniforms, cursor, 0, *scratch)
        assert (a, sources[src]) == PiReuse(past, 1.0, 0.9).choose(x, q, h, reference)
    # every uniform the kernels took is one the Python side took: both streams are at the same place
    assert np.random.default_rng(5).random(int(cursor[0, L.U_POS]) + 1)[-1] == reference.random()
    assert np.random.default_rng(6).random(int(cursor[1, L.U_POS]) + 1)[-1] == pol._rng.random()
    assert cursor[1, L.U_POS] > 0  # the past policy met ties
