"""Tests for keepaway_lite.reuse: pi-reuse, the learning agent, PRQ-Learning, PLPR."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from keepaway_lite.gridworld import GoalTask, GridWorld
from keepaway_lite.learners import QLearner, TabularPolicy, greedy_actions
from keepaway_lite.mdp import Domain, run_episode
from keepaway_lite.reuse import (
    EpsilonGreedy,
    Greedy,
    LearningAgent,
    PiReuse,
    PiReuseParams,
    PolicyLibrary,
    PRQAgent,
    PRQParams,
    TeamChoice,
    build_library,
    plpr_should_add,
    psi_at,
    running_mean,
    selection_probabilities,
    softmax,
)

DOMAIN = Domain("ring", 3, n_states=8)
OTHER = Domain("ring", 2, n_states=8)


class RingTask:
    """8 states on a ring; action 0 steps forward, 1 back, 2 stays. Reward 1 at state 5 (terminal)
    when ``terminal`` else reward 0 forever: episodes then last exactly H steps."""

    domain = DOMAIN

    def __init__(self, horizon=10, gamma=0.9, terminal=True):
        self.horizon, self.gamma, self.terminal = horizon, gamma, terminal

    def reset(self, rng):
        return int(rng.integers(8))

    def step(self, s, a, rng):
        t = (s + (1, -1, 0)[a]) % 8
        if self.terminal and t == 5:
            return t, 1.0, True
        return t, 0.0, False


def const_policy(action, domain=DOMAIN):
    return TabularPolicy(domain, np.full(8, action))


# -- pi-reuse ------------------------------------------------------------------

def test_psi_decays_per_decision():
    assert psi_at(1, 0.8, 0.9) == 0.8 and psi_at(3, 0.8, 0.9) == pytest.approx(0.8 * 0.81)


@pytest.mark.parametrize("psi, v", [(1.0, 0.95), (0.8, 0.8)])
def test_past_fraction_matches_psi_v_power(psi, v):
    """Fraction of past-policy actions at decision h = psi v^(h-1), within 4 binomial sigmas
    (N = 3000 episodes per h; a wrong exponent, e.g. v^h, is off by >= 10 sigmas at h = 1)."""
    task = RingTask(horizon=12, terminal=False)
    learner = QLearner.for_task(task)
    rng = np.random.default_rng(11)
    agent = LearningAgent(learner, PiReuse(const_policy(2), psi, v), rng)
    n = 3000
    for _ in range(n):
        run_episode(task, agent, rng)
    sources = np.array([r.sources for r in agent.history])  # (n, 12)
    assert sources.shape == (n, 12)
    for h in range(1, 13):
        p = psi * v ** (h - 1)
        frac = np.mean(sources[:, h - 1] == "past")
        tol = 4 * np.sqrt(max(p * (1 - p), 1e-12) / n) + 1e-12
        assert abs(frac - p) <= tol, (h, frac, p)
        # inside pi-reuse p_greedy = 1 - psi_h: among the other decisions, greedy w.p. 1 - psi_h
        rest = sources[:, h - 1][sources[:, h - 1] != "past"]
        if rest.size > 200:
            g = np.mean(rest == "greedy")
            assert abs(g - (1 - p)) <= 4 * np.sqrt(max(p * (1 - p), 1e-12) / rest.size) + 1e-12


def test_past_actions_come_from_the_past_policy():
    task = RingTask(horizon=5, terminal=False)
    rng = np.random.default_rng(0)
    agent = LearningAgent(QLearner.for_task(task), PiReuse(const_policy(2), 1.0, 1.0), rng)
    acts = []
    s = task.reset(rng)
    acts.append(agent.start(s))
    for _ in range(4):
        acts.append(agent.step(0.0, s))
    agent.end(0.0, s)
    assert acts == [2] * 5 and agent.history[-1].sources == ("past",) * 5


@pytest.mark.parametrize("kwargs, msg", [
    ({"psi": 1.2}, r"psi must be in \[0, 1\], got 1.2"),
    ({"psi": -0.1}, r"psi must be in \[0, 1\], got -0.1"),
    ({"v": 0.0}, r"v must be in \(0, 1\], got 0"),
    ({"v": 1.5}, r"v must be in \(0, 1\], got 1.5"),
])
def test_bad_psi_v(kwargs, msg):
    with pytest.raises(ValueError, match=msg):
        PiReuseParams(**kwargs)
    with pytest.raises(ValueError, match=msg):
        PiReuse(const_policy(0), **kwargs)
    with pytest.raises(ValueError, match=msg):
        PRQAgent(QLearner(DOMAIN, 0.9), [], np.random.default_rng(0), **kwargs)


def test_bad_delta_and_tau_step():
    with pytest.raises(ValueError, match=r"delta must be in \[0, 1\], got 1.1"):
        plpr_should_add([0.1], 0.2, 1.1)
    with pytest.raises(ValueError, match=r"delta must be in \[0, 1\], got -0.5"):
        build_library([RingTask()], QLearner.for_task, 1, np.random.default_rng(0), delta=-0.5)
    with pytest.raises(ValueError, match=r"tau_step must be in \[0, inf\), got -1"):
        PRQParams(tau_step=-1)


def test_policy_of_another_domain_is_refused():
    foreign = const_policy(0, OTHER)
    learner = QLearner(DOMAIN, 0.9)
    rng = np.random.default_rng(0)
    for make in (
        lambda: PiReuse(foreign, domain=DOMAIN),
        lambda: LearningAgent(learner, PiReuse(foreign), rng),
        lambda: PRQAgent(learner, [foreign], rng),
    ):
        with pytest.raises(ValueError) as e:
            make()
        msg = str(e.value)
        assert "must be a policy of the learner's domain 'ring'" in msg and "map it first" in msg


# -- the learning agent ----------------------------------------------------------

class FakeLearner:
    """Records the order of calls; on_policy configurable."""

    def __init__(self, on_policy):
        self.domain = DOMAIN
        self.n_actions = 3
        self.on_policy = on_policy
        self.gamma = 1.0
        self.log = []

    def q_values(self, s):
        self.log.append(("q", s))
        return np.array([0.0, 1.0, 0.0])

    def begin_episode(self):
        self.log.append(("begin",))

    def update(self, s, a, r, s2, a2):
        self.log.append(("update", s, a, r, s2, a2))

    def greedy_policy(self):
        return const_policy(1)


def test_off_policy_updates_then_chooses():
    learner = FakeLearner(False)
    agent = LearningAgent(learner, Greedy(), np.random.default_rng(0))
    agent.start(0)
    agent.step(2.0, 3)
    assert learner.log == [("begin",), ("q", 0), ("update", 0, 1, 2.0, 3, None), ("q", 3)]


def test_on_policy_chooses_then_updates_with_the_next_action():
    learner = FakeLearner(True)
    agent = LearningAgent(learner, Greedy(), np.random.default_rng(0))
    agent.start(0)
    a = agent.step(2.0, 3)
    agent.end(1.5, 4)  # cut at the horizon: bootstrap state given
    agent.start(0)
    agent.end(0.5)  # terminal
    assert learner.log[:4] == [("begin",), ("q", 0), ("q", 3), ("update", 0, 1, 2.0, 3, a)]
    assert learner.log[4] == ("update", 3, a, 1.5, 4, None)
    assert learner.log[-1] == ("update", 0, 1, 0.5, None, None)


def test_step_or_end_outside_an_episode_raises():
    agent = LearningAgent(FakeLearner(False), Greedy(), np.random.default_rng(0))
    with pytest.raises(RuntimeError, match="start"):
        agent.end(0.0)
    agent.start(0)
    agent.end(1.0)
    with pytest.raises(RuntimeError, match="start"):
        agent.end(1.0)  # a second end would count the episode twice
    with pytest.raises(RuntimeError, match="start"):
        agent.step(1.0, 2)
    assert len(agent.history) == 1


def test_smdp_return_counts_own_decisions():
    """Keepaway-like: rewards are seconds between this agent's decisions; gamma = 1 -> the sum."""
    agent = LearningAgent(FakeLearner(True), Greedy(), np.random.default_rng(0), gamma=0.5)
    agent.start(0)
    agent.step(2.0, 1)
    agent.end(4.0)
    rec = agent.history[-1]
    assert rec.decisions == 2 and rec.undiscounted_return == 6.0
    assert rec.discounted_return == pytest.approx(2.0 + 0.5 * 4.0)


class RecordingStrategy:
    """Greedy, and records the step index h it is given."""

    def __init__(self):
        self.hs = []

    def begin_episode(self):
        pass

    def choose(self, state, q_values, h, rng):
        self.hs.append(h)
        return int(np.argmax(q_values)), "greedy"


@pytest.mark.parametrize("step_seconds,expected", [(None, [1, 2, 3, 1, 2]), (0.1, [1, 4, 6, 1, 11])])
def test_step_index_counts_decisions_or_time(step_seconds, expected):
    """h counts decisions by default; with step_seconds it is 1 + the time since the agent's first
    decision in those units (Keepaway: rewards are seconds, 0.1 s a cycle), reset each episode."""
    strategy = RecordingStrategy()
    agent = LearningAgent(FakeLearner(True), strategy, np.random.default_rng(0), step_seconds=step_seconds)
    agent.start(0)
    agent.step(0.3, 1)
    agent.step(0.2, 2)
    agent.end(0.1)
    agent.start(0)
    agent.step(1.0, 1)
    agent.end(0.4)
    assert strategy.hs == expected
    assert [r.decisions for r in agent.history] == [3, 2]  # decisions are still decisions


def test_bad_step_seconds():
    with pytest.raises(ValueError, match="step_seconds"):
        LearningAgent(FakeLearner(True), Greedy(), np.random.default_rng(0), step_seconds=0.0)


def test_epsilon_greedy_schedule_per_episode():
    strat = EpsilonGreedy(lambda k: min(1.0, 0.25 * k))
    agent = LearningAgent(FakeLearner(False), strat, np.random.default_rng(0))
    seen = []
    for _ in range(6):
        agent.start(0)
        seen.append(strat.p_greedy)
        agent.end(0.0)
    assert seen == [0.0, 0.25, 0.5, 0.75, 1.0, 1.0]
    with pytest.raises(ValueError, match=r"p_greedy must be in \[0, 1\], got 2"):
        EpsilonGreedy(2.0)


# -- PRQ-Learning ---------------------------------------------------------------------

def test_softmax_stable_at_large_tau_w():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an overflow warning would fail the test
        with np.errstate(all="raise"):
            p = selection_probabilities(np.array([0.0, 900.0, 899.0]), 1e6)  # tau W = 9e8
            assert np.all(np.isfinite(p)) and p.sum() == pytest.approx(1.0) and p[1] == pytest.approx(1.0)
            p = softmax(np.array([1000.0, 1000.0]))
            assert p == pytest.approx([0.5, 0.5])
    with pytest.raises(ValueError, match="finite"):
        softmax(np.array([np.nan, 0.0]))


def test_probability_floor():
    """p_min (not in the paper): P = p_min + (1 - n p_min) softmax, so no choice falls below p_min."""
    p = selection_probabilities(np.array([0.0, 10.0, 3.0]), 100.0, p_min=0.05)
    assert p.sum() == pytest.approx(1.0) and p.min() == pytest.approx(0.05) and p[1] == pytest.approx(0.9)
    assert np.array_equal(selection_probabilities(np.array([0.0, 1.0]), 2.0, 0.0),
                          selection_probabilities(np.array([0.0, 1.0]), 2.0))
    with pytest.raises(ValueError, match=r"p_min must be in \[0, 0.333"):
        selection_probabilities(np.array([0.0, 1.0, 2.0]), 1.0, p_min=0.4)
    with pytest.raises(ValueError, match=r"p_min must be in \[0, 0.333"):
        PRQAgent(QLearner.for_task(RingTask(horizon=10)), [const_policy(0), const_policy(1)],
                 np.random.default_rng(0), p_min=0.4)


def test_floor_keeps_every_policy_in_play():
    """Without a floor PRQ locks in on this ring; with p_min = 0.1 each of the 3 choices keeps being
    picked: over the last 500 of 1500 episodes each takes at least 10% - 3 binomial sd (about 6%)."""
    for p_min, locked in ((0.0, True), (0.1, False)):
        agent, _ = run_prq(1, episodes=1500, p_min=p_min)
        tail = agent.history_arrays()["chosen"][-500:]
        shares = np.bincount(tail, minlength=3) / tail.size
        if locked:
            assert shares.max() > 0.99
        else:
            assert shares.min() >= 0.1 - 3 * np.sqrt(0.1 * 0.9 / tail.size)


def run_prq(seed, episodes=300, tau0=0.0, tau_step=0.05, library=None, p_min=0.0, **readings):
    task = RingTask(horizon=10)
    learner = QLearner.for_task(task)
    rng = np.random.default_rng(seed)
    lib = library if library is not None else PolicyLibrary([const_policy(0), const_policy(1)], ["fwd", "back"])
    agent = PRQAgent(learner, lib, rng, tau0=tau0, tau_step=tau_step, p_min=p_min, **readings)
    for _ in range(episodes):
        run_episode(task, agent, rng)
    return agent, learner


def test_prq_w_is_running_mean_of_returns_per_policy():
    agent, _ = run_prq(0)
    h = agent.history_arrays()
    assert len(agent.history) == 300 and h["probabilities"].shape == (300, 3)
    assert np.allclose(h["probabilities"].sum(axis=1), 1.0)
    for j in range(3):
        used = h["chosen"] == j
        assert agent.counts[j] == used.sum()
        expected = h["ret"][used].mean() if used.any() else 0.0
        assert agent.w[j] == pytest.approx(expected, abs=1e-12)
        # and step by step: the recorded W_j after each of its episodes is the mean so far
        rets = h["ret"][used]
        assert np.allclose(h["w"][used, j], np.cumsum(rets) / np.arange(1, rets.size + 1))
    assert running_mean(0.5, 3, 1.0) == pytest.approx(0.625)


def test_prq_tau_grows_as_configured_and_first_choice_uniform():
    agent, _ = run_prq(1, episodes=50, tau0=0.5, tau_step=0.2)
    h = agent.history_arrays()
    assert h["tau"] == pytest.approx(0.5 + 0.2 * np.arange(50))
    assert agent.tau == pytest.approx(0.5 + 0.2 * 50)
    assert h["probabilities"][0] == pytest.approx([1 / 3] * 3)  # all W = 0


def test_prq_readings_of_table_2():
    """The study's readings: a warm-up plays the least played choice first (0, 1, 2, 0, 1, 2 ...);
    gain 'last' keeps W_j = the latest return of j; tau per decision grows with every decision."""
    agent, _ = run_prq(4, episodes=60, warmup=2, tau_step=0.5)
    h = agent.history_arrays()
    assert list(h["chosen"][:6]) == [0, 1, 2, 0, 1, 2]
    assert np.all(h["probabilities"][:6].max(axis=1) == 1.0)
    assert h["probabilities"][6].max() < 1.0  # then the softmax decides
    agent, _ = run_prq(5, episodes=80, gain="last")
    for e in agent.history:
        assert e.w[e.chosen] == e.ret
    agent, _ = run_prq(6, episodes=20, tau_step=0.01, tau_clock="decision")
    decisions = np.array([r.decisions for r in agent.agent.history])
    assert agent.tau == pytest.approx(0.01 * decisions.sum())
    assert agent.history_arrays()["tau"] == pytest.approx(0.01 * np.concatenate([[0], np.cumsum(decisions)[:-1]]))


@pytest.mark.parametrize("kwargs, msg", [
    ({"warmup": -1}, r"warmup must be in \[0, inf\), got -1"),
    ({"gain": "median"}, r"gain must be one of 'mean', 'last', got 'median'"),
    ({"tau_clock": "cycle"}, r"tau_clock must be one of 'episode', 'decision', got 'cycle'"),
])
def test_bad_prq_readings_are_refused(kwargs, msg):
    with pytest.raises(ValueError, match=msg):
        PRQParams(**kwargs)


def test_psi_per_episode_and_a_cycle_clock_are_refused_together():
    with pytest.raises(ValueError, match="two clocks"):
        PRQAgent(QLearner(DOMAIN, 0.9), [const_policy(0)], np.random.default_rng(0), psi_episode=True,
                 step_seconds=0.1)


def test_a_forced_choice_is_played_and_a_team_choice_hands_each_member_its_own():
    """PRQAgent.forced overrides the softmax for an episode (the draw is still made); TeamChoice draws
    once per episode and maps its past policy j to each member's own entry (0: it lacks it)."""
    agent, _ = run_prq(7, episodes=0)
    task = RingTask(horizon=10)
    for forced in (2, 1, 2, 0):
        agent.forced = forced
        run_episode(task, agent, np.random.default_rng(1))
        assert agent.history[-1].chosen == forced and agent.history[-1].probabilities.max() == 1.0
    agent.forced = 3
    with pytest.raises(ValueError, match=r"forced must be in \[0, 2\], got 3"):
        agent.start(0)
    members = [run_prq(8, episodes=0)[0], run_prq(9, episodes=0)[0]]
    entries = [[1, 2], [0, 1]]  # member 2 lacks the team's first past policy
    team = TeamChoice(members, entries, np.random.default_rng(3), tau_step=0.5, p_min=0.2, names=["a", "b"])
    seen = set()
    for _ in range(40):
        j = team.before_episode()
        own = [0 if j == 0 else row[j - 1] for row in entries]
        assert [m.forced for m in members] == own
        for m in members:
            run_episode(task, m, np.random.default_rng(5))
        r = team.after_episode()
        played = [m.history[-1].ret for m, e in zip(members, own) if j == 0 or e > 0]
        assert r == pytest.approx(np.mean(played))
        seen.add(j)
    assert seen == {0, 1, 2} and team.tau == pytest.approx(20.0) and team.names == ["new", "a", "b"]
    assert team.counts.sum() == 40


@pytest.mark.parametrize("entries, msg", [
    ([[1, 2]], r"entries must have one row per member \(2\), got 1"),
    ([[1, 2], [1]], r"entries\[1\] must name a choice for each of the team's 2 past policies, got 1"),
    ([[1, 3], [0, 1]], r"entries\[0\]\[1\] must be in \[0, 2\], got 3"),
])
def test_bad_team_choices_are_refused(entries, msg):
    members = [run_prq(8, episodes=0)[0], run_prq(9, episodes=0)[0]]
    with pytest.raises(ValueError, match=msg):
        TeamChoice(members, entries, np.random.default_rng(0))


def test_prq_no_overflow_with_huge_tau():
    with np.errstate(over="raise", invalid="raise"):
        agent, _ = run_prq(2, episodes=100, tau0=1e8, tau_step=1e8)
    assert np.all(np.isfinite(agent.history_arrays()["probabilities"]))


def test_prq_finds_the_useful_policy():
    """On the ring, 'forward' reaches the goal from anywhere; 'back' too but 'stay' never does."""
    lib = PolicyLibrary([const_policy(2), const_policy(0)], ["stay", "fwd"])
    agent, _ = run_prq(3, episodes=200, library=lib)
    assert agent.w[2] > agent.w[1] and agent.counts[2] > agent.counts[1]


def test_prq_is_generic_over_on_policy_learners():
    learner = FakeLearner(True)
    agent = PRQAgent(learner, [const_policy(0)], np.random.default_rng(0))
    task = RingTask(horizon=3)
    for _ in range(5):
        run_episode(task, agent, np.random.default_rng(1))
    assert len(agent.history) == 5


def test_same_seed_same_curves_bit_for_bit():
    a1, l1 = run_prq(5)
    a2, l2 = run_prq(5)
    assert np.array_equal(a1.returns, a2.returns) and np.array_equal(l1.q, l2.q)
    assert np.array_equal(a1.history_arrays()["probabilities"], a2.history_arrays()["probabilities"])
    a3, _ = run_prq(6)
    assert not np.array_equal(a1.returns, a3.returns)


# -- PLPR ----------------------------------------------------------------------------------

def buggy_should_add(w_past, w_new, delta):
    """The known bug: the new task's own W in the max, so nothing is ever added."""
    return max(list(w_past) + [w_new]) < delta * w_new


def test_plpr_rule():
    assert plpr_should_add([], 0.3, 0.9)  # empty library: add
    assert plpr_should_add([0.1, 0.2], 0.5, 0.9)  # 0.2 < 0.45: no past policy is 0.9-similar
    assert not plpr_should_add([0.1, 0.46], 0.5, 0.9)  # 0.46 >= 0.45: one is similar
    assert not plpr_should_add([0.1], 0.5, 0.0)  # delta = 0 never adds
    # a version including W_new in the max would never add:
    assert not buggy_should_add([0.1, 0.2], 0.5, 0.9)


def test_build_library_follows_plpr():
    tasks = [RingTask(horizon=10), RingTask(horizon=10), RingTask(horizon=10)]
    lib, steps = build_library(tasks, QLearner.for_task, 60, np.random.default_rng(0), delta=0.9)
    assert steps[0].added and steps[0].library_size == 1  # the buggy rule would fail here
    for st in steps:
        assert st.added == plpr_should_add(st.w[1:], st.w[0], 0.9)
    assert len(lib) == sum(st.added for st in steps) == steps[-1].library_size
    lib0, steps0 = build_library(tasks, QLearner.for_task, 60, np.random.default_rng(0), delta=0.0)
    assert len(lib0) == 1  # only the first task (empty library) with delta = 0


# -- PLPR and PRQ on the navigation grid, outcomes known in advance ------------------------


GOAL_A = (15, 2)  # the library's goal (a library goal of the navigation demo)
GOAL_NEAR = (15, 1)  # one cell north of A
GOAL_FAR = (1, 19)  # the bottom-left room, which the paths to A never enter


@pytest.fixture(scope="module")
def grid():
    """The navigation world, the tasks of goals A, NEAR and FAR, and Pi_A = the optimal policy of A."""
    world = GridWorld()
    tasks = {g: GoalTask(world, g) for g in (GOAL_A, GOAL_NEAR, GOAL_FAR)}
    pi_a = TabularPolicy(world.domain, greedy_actions(tasks[GOAL_A].optimal_q()), name="A")
    return world, tasks, pi_a


def test_plpr_gains_of_the_hand_built_case(grid):
    """The first-principles numbers the PLPR test below rests on, by exact policy evaluation
    (value iteration; no sampling, no PRQ): with psi = 1, v = 1 a pi-reuse episode is Pi_A played
    as is, so the expected reuse gain W_1 is the gain of Pi_A on the new task.

    - goal A again: Pi_A is optimal, its gain is W*_A = 0.434.
    - goal NEAR = (15, 1): Pi_A's gain is 0.413 = 0.995 W*_NEAR (W*_NEAR = 0.415). In the cell A
      (terminal in task A, every Q* = 0, ties to the first action, N) Pi_A steps north into NEAR,
      so on NEAR it is an optimal policy of A plus one step.
    - goal FAR = (1, 19): Pi_A's gain is 8.8e-6 = 2.4e-5 W*_FAR (W*_FAR = 0.369): it heads for
      A, far from the bottom-left room, and almost never enters FAR.
    """
    _, tasks, pi_a = grid
    a, near, far = tasks[GOAL_A], tasks[GOAL_NEAR], tasks[GOAL_FAR]
    assert a.policy_gain(pi_a) == pytest.approx(a.optimal_gain(), rel=1e-9)
    assert a.optimal_gain() == pytest.approx(0.434, abs=1e-3)
    assert near.policy_gain(pi_a) >= 0.99 * near.optimal_gain()
    assert far.policy_gain(pi_a) <= 1e-4 * far.optimal_gain()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_plpr_adds_only_the_far_task(grid, seed):
    """PLPR with the library {Pi_A} on goal A again, NEAR (one cell away) and FAR, delta = 0.8,
    psi = 1, v = 1 (pi-reuse plays Pi_A as is), 400 PRQ episodes per task. The outcome is known
    before running, from the exact gains above, not from the PLPR rule on its own inputs:

    - A again and NEAR must NOT be added. W_1 estimates the gain of Pi_A: 0.434 on A, 0.413 on
      NEAR. W_0 is the mean return of greedy episodes of a policy being learned, whose expected
      return can never beat the optimum: E[W_0] <= W* (0.434, 0.415), so delta W_0 is about
      0.8 W* = 0.347 / 0.332 or less, 0.08 below W_1. That is 3 standard errors of
      W_1 - delta W_0 even if the learner were optimal from its first episode (returns in [0, 1]
      with sd 0.20; ~360 of the 400 episodes reuse: se(W_1) = 0.011; ~40 greedy ones:
      se(delta W_0) <= 0.8 x 0.032); in fact W_0 ends near 0.15, far below W*.
    - FAR must be added: Pi_A's gain there is 8.8e-6, so every reuse episode returns 0 (Pi_A
      reaches FAR within H = 100 steps with probability 8.8e-6 per episode: a non-zero return in
      400 episodes is a 0.35% event) and W_1 = 0, while W_0 > 0 as soon as one
      greedy episode has reached FAR; then max_j W_j = 0 < delta W_0 for any delta > 0.
    Checked over three seeds; the run's own W are printed in the assertion messages.
    """
    _, tasks, pi_a = grid
    lib, steps = build_library([tasks[GOAL_A], tasks[GOAL_NEAR], tasks[GOAL_FAR]], QLearner.for_task, 400,
                               np.random.default_rng(seed), delta=0.8, library=PolicyLibrary([pi_a], ["A"]),
                               psi=1.0, v=1.0)
    same, near, far = steps
    assert not same.added and not near.added, (same.w, near.w)
    assert same.w[1] == pytest.approx(0.434, abs=0.06) and near.w[1] == pytest.approx(0.413, abs=0.06)
    assert far.w[1] == 0.0 and far.w[0] > 0.0 and far.added, far.w
    assert [s.library_size for s in steps] == [1, 1, 2]
    assert lib.names == ["A", "goal (1, 19)"]


class RecordingTask:
    """A task wrapper that records each step's (state, action, reward, next_state, done)."""

    def __init__(self, task):
        self.task = task
        self.domain, self.horizon, self.gamma = task.domain, task.horizon, task.gamma
        self.steps = []

    def reset(self, rng):
        self.steps = []
        return self.task.reset(rng)

    def step(self, s, a, rng):
        s2, r, done = self.task.step(s, a, rng)
        self.steps.append((s, a, r, s2, done))
        return s2, r, done


def replay_q_learning(q, steps, alpha, gamma, horizon):
    """Tabular Q-learning written out again on a copy of ``q``: Q(s,a) += alpha (target - Q(s,a)),
    target r at a terminal step, else r + gamma max_a' Q(s', a') (also at the horizon cut)."""
    q = q.copy()
    for s, a, r, s2, done in steps:
        target = r if done else r + gamma * q[s2].max()
        q[s, a] += alpha * (target - q[s, a])
    return q


def test_prq_one_episode_changes_exactly_w_j_and_u_j(grid):
    """After each PRQ episode exactly W_j and U_j of the policy j that ran change, by the update of
    PRQ-Learning (the paper's Table 2: "Recompute W_k using R"; its exact form, from Fernandez &
    Veloso's PRQ-Learning and as in reuse.PRQAgent: W_j <- (W_j U_j + R) / (U_j + 1), U_j <- U_j + 1),
    with R = sum_h gamma^(h-1) r_h computed here from the rewards the task gave. And the new policy's
    Q learns during pi-reuse episodes from the past policy's actions: Q after the episode equals
    Q-learning replayed by hand on the recorded transitions, and entries of actions chosen by the
    past policy change. Library {Pi_A, Pi_FAR} on goal NEAR, psi = 1, v = 0.95, 80 episodes, seed 7."""
    world, tasks, pi_a = grid
    far = tasks[GOAL_FAR]
    pi_far = TabularPolicy(world.domain, greedy_actions(far.optimal_q()), name="FAR")
    task = RecordingTask(tasks[GOAL_NEAR])
    learner = QLearner.for_task(task)
    rng = np.random.default_rng(7)
    lib = PolicyLibrary([pi_a, pi_far], ["A", "FAR"])
    agent = PRQAgent(learner, lib, rng, psi=1.0, v=0.95)
    chosen, past_changed = [], 0
    for _ in range(80):
        w0, u0, q0 = agent.w.copy(), agent.counts.copy(), learner.q.copy()
        run_episode(task, agent, rng)
        ran = agent.agent.strategy  # what actually played the episode
        j = 0 if isinstance(ran, Greedy) else 1 + [p is ran.past_policy for p in lib].index(True)
        chosen.append(j)
        assert agent.history[-1].chosen == j
        r = sum(task.gamma ** t * step[2] for t, step in enumerate(task.steps))
        assert agent.history[-1].ret == pytest.approx(r, abs=1e-12)
        others = np.arange(3) != j
        assert np.array_equal(agent.w[others], w0[others]) and np.array_equal(agent.counts[others], u0[others])
        assert agent.counts[j] == u0[j] + 1
        assert agent.w[j] == pytest.approx((w0[j] * u0[j] + r) / (u0[j] + 1), rel=1e-12, abs=1e-15)
        # Q: the learner learned from every transition, whoever chose the action
        assert np.allclose(learner.q, replay_q_learning(q0, task.steps, learner.params.alpha, task.gamma,
                                                        task.horizon), rtol=0, atol=1e-15)
        if j > 0:
            sources = agent.agent.history[-1].sources
            assert len(sources) == len(task.steps) and sources[0] == "past"  # psi_1 = 1
            for (s, a, *_), src in zip(task.steps, sources):
                if src == "past":
                    assert a == lib[j - 1](s)
                    past_changed += learner.q[s, a] != q0[s, a]
    assert set(chosen) == {0, 1, 2}, chosen
    assert past_changed > 0
