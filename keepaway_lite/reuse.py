"""Policy Reuse: exploration strategies, the learning agent, PRQ-Learning, the policy library (PLPR).

Everything here is generic: it knows neither the learner (tabular Q-learning,
Sarsa(lambda) over CMAC) nor the domain (grid, Keepaway). States are opaque; a
learner supplies ``q_values(state)`` and ``update(...)``; a policy is a callable
with a ``domain``.

**The exploration convention.** In the paper "epsilon" is the probability of acting
*greedily*; the code calls it ``p_greedy``. Inside pi-reuse (Table 1) a decision h
(h = 1, 2, ... counts this agent's own decisions in the episode) takes the past
policy with probability psi_h = psi v^(h-1); otherwise it is greedy with
probability p_greedy = 1 - psi_h and uniformly random with probability psi_h.

PRQ-Learning (Table 2) chooses at each episode, by a softmax over the gains W_j,
either the new policy (index 0, a fully greedy episode of the learner) or pi-reuse
with past policy j (index j = 1 .. n).

Why one module: pi-reuse (Table 1), the agent that runs a strategy over a learner and
PRQ-Learning over it (Table 2) are the paper's algorithm read side by side, each calling the
one before; PLPR is a loop of PRQ; their readings (psi's clock, the gains, tau's clock) cut
across all three.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator, Protocol, Sequence, runtime_checkable

import numpy as np

from keepaway_lite._validate import check_int, check_range
from keepaway_lite.learners import ConstantSchedule, argmax, boltzmann, uniform_index
from keepaway_lite.mdp import Domain, Learner, Policy, State, Task, run_episode

SOURCES: tuple[str, ...] = ("past", "greedy", "random")


# ---------------------------------------------------------------------------
# Small pure functions
# ---------------------------------------------------------------------------

def psi_at(h: int, psi: float, v: float) -> float:
    """psi_h = psi * v^(h - 1): the probability of the past policy at decision h (h >= 1)."""
    return psi * v ** (h - 1)


def softmax(x: np.ndarray) -> np.ndarray:
    """exp(x_j) / sum_p exp(x_p), computed stably by subtracting max(x) first."""
    z = np.asarray(x, dtype=float)
    if not np.all(np.isfinite(z)):
        raise ValueError(f"softmax input must be finite, got {z}")
    d = z - z.max()
    # exp(-700) ~ 1e-304: no underflow. One math.exp per term (the C library's exp, as the compiled
    # kernels take it), not numpy's vectorised exp, whose last bit depends on the CPU's SIMD path.
    e = np.array([math.exp(v) if v > -700.0 else 0.0 for v in d.tolist()])
    return e / e.sum()


def selection_probabilities(w: np.ndarray, tau: float, p_min: float = 0.0) -> np.ndarray:
    """PRQ's P(Pi_j) = exp(tau W_j) / sum_p exp(tau W_p) (Table 2), stable for large tau * W.

    With ``p_min`` > 0 (not in the paper) every choice keeps at least that much:
    P = p_min + (1 - n p_min) softmax(tau W), for n choices; ``p_min`` in [0, 1/n].
    """
    w = np.asarray(w, dtype=float)
    p = softmax(tau * w)
    if p_min:
        check_range("p_min", p_min, 0.0, 1.0 / len(w))
        p = p_min + (1.0 - len(w) * p_min) * p
    return p


def draw_choice(probabilities: np.ndarray, u: float) -> int:
    """The choice j that a uniform ``u`` in [0, 1) picks with P(j) = ``probabilities[j]`` (the
    first whose cumulative probability exceeds ``u`` times the total)."""
    cdf = np.cumsum(probabilities)
    return int(min(np.searchsorted(cdf, u * cdf[-1], side="right"), len(cdf) - 1))


def running_mean(mean: float, count: int, value: float) -> float:
    """(mean * count + value) / (count + 1): W_j after one more episode of return ``value``."""
    return (mean * count + value) / (count + 1)


def choose(w: np.ndarray, counts: np.ndarray, tau: float, p_min: float, warmup: int,
           u: float) -> tuple[int, np.ndarray]:
    """PRQ's choice (Table 2) from a uniform ``u``: ``(j, P)`` with P = :func:`selection_probabilities`
    and j drawn from it (:func:`draw_choice`); while some choice has been played fewer than
    ``warmup`` times, the least played one (the first of them) for certain, P one-hot."""
    probs = selection_probabilities(w, tau, p_min)
    chosen = draw_choice(probs, u)
    least = int(np.argmin(counts))
    if counts[least] < warmup:
        chosen = least
        probs = one_hot(len(w), least)
    return chosen, probs


def one_hot(n: int, j: int) -> np.ndarray:
    """P(Pi_j) = 1 among n choices: a choice made for certain."""
    p = np.zeros(n)
    p[j] = 1.0
    return p


def update_gain(w: np.ndarray, counts: np.ndarray, j: int, ret: float, gain: str) -> None:
    """"Recompute W_j using R" (Table 2) in place: the running mean of j's returns (``gain``
    ``"mean"``) or the latest one (``"last"``); U_j += 1."""
    w[j] = ret if gain == "last" else running_mean(w[j], int(counts[j]), ret)
    counts[j] += 1


def choice_history_arrays(history: Sequence[PRQEpisode], n: int) -> dict[str, np.ndarray]:
    """A PRQ history as arrays: ``chosen`` (K,), ``probabilities`` (K, n), ``tau`` (K,), ``ret`` (K,),
    ``w`` (K, n), for n choices."""
    k = len(history)
    return {
        "chosen": np.array([e.chosen for e in history], dtype=int),
        "probabilities": np.array([e.probabilities for e in history]).reshape(k, n),
        "tau": np.array([e.tau for e in history]),
        "ret": np.array([e.ret for e in history]),
        "w": np.array([e.w for e in history]).reshape(k, n),
    }


def plpr_should_add(w_past: Sequence[float], w_new: float, delta: float) -> bool:
    """PLPR: add the new policy when no PAST policy is delta-similar, max_j W_j < delta * W_new.

    ``w_past`` holds the gains of the library's policies only (never the new task's
    own W_Omega); an empty library always adds. ``delta`` in [0, 1].
    """
    check_range("delta", delta, 0.0, 1.0)
    w = np.asarray(w_past, dtype=float)
    if w.size == 0:
        return True
    return bool(w.max() < delta * float(w_new))


def check_policy_domain(policy: Any, domain: Domain, name: str = "past_policy") -> None:
    """Raise ValueError unless ``policy.domain == domain`` (a policy of another domain must be mapped)."""
    pd = getattr(policy, "domain", None)
    if pd != domain:
        got = getattr(pd, "name", repr(pd))
        raise ValueError(
            f"{name} must be a policy of the learner's domain {domain.name!r}, got a policy of domain "
            f"{got!r}; map it first (keepaway_lite.mapping: Mapping.apply) so that it runs in {domain.name!r}"
        )


# ---------------------------------------------------------------------------
# Strategies: exploration within an episode
# ---------------------------------------------------------------------------

@runtime_checkable
class Strategy(Protocol):
    """Exploration within an episode: ``choose`` returns ``(action, source)``, source in SOURCES."""

    def begin_episode(self) -> None: ...

    def choose(self, state: State, q_values: np.ndarray, h: int, rng: np.random.Generator) -> tuple[int, str]: ...


class Greedy:
    """Fully greedy: argmax of the learner's values (ties random). Source ``"greedy"``."""

    def begin_episode(self) -> None:
        pass

    def choose(self, state: State, q_values: np.ndarray, h: int, rng: np.random.Generator) -> tuple[int, str]:
        return argmax(q_values, rng), "greedy"


class EpsilonGreedy:
    """The paper's epsilon-greedy with ``p_greedy = schedule(k)``, k = 0, 1, ... the episode index.

    ``schedule`` maps an episode index to the probability of acting greedily, in [0, 1]
    (e.g. :class:`keepaway_lite.learners.LinearSchedule`, or
    :func:`keepaway_lite.learners.navigation_p_greedy`); a number is a
    :class:`~keepaway_lite.learners.ConstantSchedule`. The compiled keepers
    (:mod:`keepaway_lite.keepaway.team`) run the two schedule classes, not an arbitrary callable.
    """

    def __init__(self, schedule: Callable[[int], float] | float) -> None:
        if not callable(schedule):
            schedule = ConstantSchedule(float(check_range("p_greedy", schedule, 0.0, 1.0)))
        self.schedule = schedule
        self.episode = -1
        self.p_greedy = 0.0

    def begin_episode(self) -> None:
        self.episode += 1
        self.p_greedy = float(check_range("p_greedy", self.schedule(self.episode), 0.0, 1.0))

    def choose(self, state: State, q_values: np.ndarray, h: int, rng: np.random.Generator) -> tuple[int, str]:
        if rng.random() < self.p_greedy:
            return argmax(q_values, rng), "greedy"
        return uniform_index(rng.random(), len(q_values)), "random"


class Boltzmann:
    """Boltzmann exploration with ``temperature = schedule(k)`` (> 0) per episode. Source ``"random"``
    unless the drawn action is a greedy one."""

    def __init__(self, schedule: Callable[[int], float] | float) -> None:
        if not callable(schedule):
            t = float(check_range("temperature", schedule, 0.0, None, low_open=True))
            schedule = lambda k: t  # noqa: E731
        self.schedule = schedule
        self.episode = -1
        self.temperature = 1.0

    def begin_episode(self) -> None:
        self.episode += 1
        self.temperature = float(check_range("temperature", self.schedule(self.episode), 0.0, None, low_open=True))

    def choose(self, state: State, q_values: np.ndarray, h: int, rng: np.random.Generator) -> tuple[int, str]:
        a = boltzmann(q_values, self.temperature, rng)
        return a, ("greedy" if q_values[a] == np.max(q_values) else "random")


@dataclass(frozen=True)
class PiReuseParams:
    """Parameters of the pi-reuse strategy (Table 1)."""

    psi: float = field(default=1.0, metadata={"help": "probability of the past policy at the first decision, in [0, 1]"})
    """psi_1: probability of following the past policy at decision 1, in [0, 1]."""
    v: float = field(default=0.95, metadata={"help": "decay of psi per decision, in (0, 1]"})
    """Decay per decision: psi_{h+1} = psi_h * v, in (0, 1]."""

    def __post_init__(self) -> None:
        check_range("psi", self.psi, 0.0, 1.0)
        check_range("v", self.v, 0.0, 1.0, low_open=True)


class PiReuse:
    """The pi-reuse strategy (Table 1) with a past policy.

    At decision h: the past policy with probability psi_h = psi v^(h-1) (source
    ``"past"``); otherwise epsilon-greedy on the learner with p_greedy = 1 - psi_h
    (``"greedy"``), else a uniformly random action (``"random"``).
    ``past_policy`` is callable ``state -> action`` with a ``.domain``; pass
    ``domain`` to have it checked here (the agents check it too).
    """

    def __init__(self, past_policy: Policy, psi: float = 1.0, v: float = 0.95, domain: Domain | None = None) -> None:
        self.params = PiReuseParams(psi, v)
        if domain is not None:
            check_policy_domain(past_policy, domain)
        self.past_policy = past_policy

    @property
    def domain(self) -> Domain:
        """The domain the past policy runs in (must be the learner's)."""
        return self.past_policy.domain

    def begin_episode(self) -> None:
        """psi_1 = psi: nothing to carry over between episodes."""

    def choose(self, state: State, q_values: np.ndarray, h: int, rng: np.random.Generator) -> tuple[int, str]:
        psi_h = psi_at(h, self.params.psi, self.params.v)
        if rng.random() < psi_h:
            return int(self.past_policy(state)), "past"
        if rng.random() < 1.0 - psi_h:
            return argmax(q_values, rng), "greedy"
        return uniform_index(rng.random(), len(q_values)), "random"


# ---------------------------------------------------------------------------
# The agent that joins a learner and a strategy
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class EpisodeRecord:
    """One finished episode of a :class:`LearningAgent`."""

    discounted_return: float
    """sum_h gamma^(h-1) r_h over this agent's decisions h = 1 .. n (the term of W)."""
    undiscounted_return: float
    """sum_h r_h (Keepaway: the seconds this agent's episode lasted after its first decision)."""
    decisions: int
    """Number of decisions n this agent made."""
    sources: tuple[str, ...]
    """Who chose each action: "past", "greedy" or "random"."""


class LearningAgent:
    """An :class:`~keepaway_lite.mdp.Agent` joining a Learner and a Strategy (SMDP, per decision).

    Off-policy learners are updated with the transition first, then the next action
    is chosen on the updated values; on-policy learners (Sarsa) choose first and are
    updated with the action actually taken. The episode's discounted return uses
    ``gamma`` (default: ``learner.gamma``, else 1) with h counting this agent's own
    decisions, so the reward of decision h is discounted by gamma^(h-1).
    ``strategy`` may be replaced between episodes (PRQ does).

    The step index the strategy sees (pi-reuse's h in psi_h = psi v^(h-1)) counts this
    agent's decisions. With ``step_seconds`` set, for an SMDP whose reward is the time a
    decision lasted (Keepaway), it counts time instead: h = 1 + the time since the
    agent's first decision in units of ``step_seconds`` (0.1 s: simulator cycles).
    """

    def __init__(self, learner: Learner, strategy: Strategy, rng: np.random.Generator,
                 gamma: float | None = None, step_seconds: float | None = None) -> None:
        self.learner = learner
        self.rng = rng
        self.gamma = float(getattr(learner, "gamma", 1.0) if gamma is None else gamma)
        check_range("gamma", self.gamma, 0.0, 1.0)
        if step_seconds is not None:
            check_range("step_seconds", step_seconds, 0.0, low_open=True)
        self.step_seconds = step_seconds
        self.episode_h: int | None = None
        """When set (PRQ's ``psi_episode``), the step index every decision of the episode shows the strategy."""
        self.strategy = strategy
        self.history: list[EpisodeRecord] = []
        self._reset_episode()

    @property
    def strategy(self) -> Strategy:
        return self._strategy

    @strategy.setter
    def strategy(self, strategy: Strategy) -> None:
        past = getattr(strategy, "past_policy", None)
        if past is not None:
            check_policy_domain(past, self.learner.domain)
        self._strategy = strategy

    def _reset_episode(self) -> None:
        self.active = False
        self.h = 0
        self.sources: list[str] = []
        self._ret = 0.0
        self._undiscounted = 0.0
        self._discount = 1.0
        self._state: State = None
        self._action = -1

    def _choose(self, state: State) -> int:
        self.h += 1
        h = self.h if self.step_seconds is None else 1 + int(round(self._undiscounted / self.step_seconds))
        if self.episode_h is not None:
            h = self.episode_h
        action, source = self.strategy.choose(state, self.learner.q_values(state), h, self.rng)
        self.sources.append(source)
        self._state, self._action = state, action
        return action

    def _accrue(self, reward: float) -> None:
        self._ret += self._discount * float(reward)
        self._undiscounted += float(reward)
        self._discount *= self.gamma

    def start(self, state: State) -> int:
        self._reset_episode()
        self.active = True
        self.learner.begin_episode()
        self.strategy.begin_episode()
        return self._choose(state)

    def _check_active(self, call: str) -> None:
        if not self.active:
            raise RuntimeError(f"{call}() called outside an episode: call start(state) first")

    def step(self, reward: float, state: State) -> int:
        self._check_active("step")
        self._accrue(reward)
        s, a = self._state, self._action
        if self.learner.on_policy:
            nxt = self._choose(state)
            self.learner.update(s, a, reward, state, nxt)
            return nxt
        self.learner.update(s, a, reward, state, None)
        return self._choose(state)

    def end(self, reward: float, state: State | None = None) -> None:
        self._check_active("end")
        self._accrue(reward)
        self.learner.update(self._state, self._action, reward, state, None)
        self.active = False
        self.history.append(EpisodeRecord(self._ret, self._undiscounted, self.h, tuple(self.sources)))

    @property
    def returns(self) -> np.ndarray:
        """Discounted return of every finished episode."""
        return np.array([r.discounted_return for r in self.history])

    @property
    def last_return(self) -> float:
        return self.history[-1].discounted_return


# ---------------------------------------------------------------------------
# The policy library and PRQ-Learning
# ---------------------------------------------------------------------------

class PolicyLibrary:
    """A library L = {Pi_1, ..., Pi_n} of past policies of one domain, with names."""

    def __init__(self, policies: Sequence[Policy] = (), names: Sequence[str] = ()) -> None:
        self.policies: list[Policy] = []
        self.names: list[str] = []
        for i, p in enumerate(policies):
            self.add(p, names[i] if i < len(names) else "")

    def add(self, policy: Policy, name: str = "") -> None:
        """Append ``policy``; it must share the domain of the policies already in the library."""
        if self.policies:
            check_policy_domain(policy, self.policies[0].domain, "policy")
        self.policies.append(policy)
        self.names.append(name or getattr(policy, "name", "") or f"Pi_{len(self.policies)}")

    @property
    def domain(self) -> Domain | None:
        return self.policies[0].domain if self.policies else None

    def __len__(self) -> int:
        return len(self.policies)

    def __iter__(self) -> Iterator[Policy]:
        return iter(self.policies)

    def __getitem__(self, i: int) -> Policy:
        return self.policies[i]


GAINS: tuple[str, ...] = ("mean", "last")
"""Choices of :attr:`PRQParams.gain`."""
TAU_CLOCKS: tuple[str, ...] = ("episode", "decision")
"""Choices of :attr:`PRQParams.tau_clock`."""


@dataclass(frozen=True)
class PRQParams:
    """Parameters of PRQ-Learning (Table 2) and of its pi-reuse episodes."""

    psi: float = field(default=1.0, metadata={"help": "pi-reuse psi, in [0, 1]"})
    """pi-reuse psi_1, in [0, 1]."""
    v: float = field(default=0.95, metadata={"help": "pi-reuse decay v, in (0, 1]"})
    """pi-reuse decay per decision, in (0, 1]."""
    tau0: float = field(default=0.0, metadata={"help": "initial softmax temperature parameter tau"})
    """Initial tau (>= 0); P(Pi_j) is proportional to exp(tau W_j)."""
    tau_step: float = field(default=0.05, metadata={"help": "increase of tau per episode, >= 0"})
    """Increase of tau after each episode (>= 0); the paper: 0.05."""
    p_min: float = field(default=0.0, metadata={"help": "floor on every choice's probability (0: the paper)"})
    """Not in the paper: every choice keeps at least this probability, in [0, 1/n] for n choices."""
    warmup: int = field(default=0, metadata={"help": "episodes each choice is played before the softmax decides (0: the paper)"})
    """Not in the paper: while some choice has been played fewer than ``warmup`` times, the episode
    plays the least played one (the first of them), whatever the softmax says."""
    gain: str = field(default="mean", metadata={"help": "'mean': W_j is the mean of its returns; 'last': its last return"})
    """How "recompute W_k using R" (Table 2) is read: ``"mean"``, the running mean over the episodes
    that chose j (the kit's default); ``"last"``, W_j = the return R of its latest episode."""
    tau_clock: str = field(default="episode", metadata={"help": "tau grows by tau_step per 'episode' or per 'decision'"})
    """When tau grows by tau_step: after each ``"episode"`` (the paper) or after each of the agent's
    decisions (``"decision"``)."""
    psi_episode: bool = field(default=False, metadata={"help": "pi-reuse's h counts episodes, not decisions"})
    """The paper's text ("v decays the value of psi in each episode"): psi_k = psi v^(k-1) over
    the agent's episodes k, constant within an episode (default False: psi decays per decision,
    Table 1)."""

    def __post_init__(self) -> None:
        PiReuseParams(self.psi, self.v)
        check_range("tau0", self.tau0, 0.0, None)
        check_range("tau_step", self.tau_step, 0.0, None)
        check_range("p_min", self.p_min, 0.0, 0.5)
        check_int("warmup", self.warmup, 0)
        if self.gain not in GAINS:
            raise ValueError(f"gain must be one of {', '.join(map(repr, GAINS))}, got {self.gain!r}")
        if self.tau_clock not in TAU_CLOCKS:
            raise ValueError(f"tau_clock must be one of {', '.join(map(repr, TAU_CLOCKS))}, got {self.tau_clock!r}")
        if not isinstance(self.psi_episode, bool):
            raise ValueError(f"psi_episode must be True or False, got {self.psi_episode!r}")


@dataclass(frozen=True)
class PRQEpisode:
    """One PRQ episode: what was chosen, with which probabilities, and what it returned."""

    chosen: int
    """0 = the new policy Pi_Omega (greedy episode), j >= 1 = pi-reuse with library policy j."""
    probabilities: np.ndarray
    """P(Pi_j), j = 0 .. n, used for the choice."""
    tau: float
    """tau used for the choice."""
    ret: float
    """The episode's discounted return R."""
    w: np.ndarray
    """W_0 .. W_n after updating W_chosen with R."""


class PRQAgent:
    """PRQ-Learning (Table 2) as an :class:`~keepaway_lite.mdp.Agent` over any Learner.

    At each ``start``: P(Pi_j) = softmax(tau W)_j over j = 0 (the new policy, W_0 = W_Omega)
    and j = 1 .. n (the library); j = 0 runs a fully greedy episode of the learner,
    j >= 1 a pi-reuse episode with library policy j. At ``end``: R = the episode's
    discounted return (over this agent's decisions), W_j <- (W_j U_j + R)/(U_j + 1),
    U_j += 1, tau += tau_step. All W start at 0 and tau at tau0: an untried policy keeps
    W = 0 while tau grows, so early lock-in can happen (watch ``history``).
    ``step_seconds``: pi-reuse's clock (:class:`LearningAgent`); None counts decisions.
    ``p_min`` (not in the paper; 0 by default): a floor under every P(Pi_j), in [0, 1/(n+1)].
    ``warmup``, ``gain``, ``tau_clock``, ``psi_episode``: other readings of Table 2 and of the
    text (:class:`PRQParams`); their defaults are the paper's as the kit reads it.
    ``initial_gains`` (not in the paper; None: Table 2's W = 0): W_1 .. W_n start at these
    values, each counted as one return (U_j = 1), e.g. each past policy's gain in its source task.
    ``forced`` (None, or a choice 0 .. n set before an episode): that episode plays this choice,
    whatever the softmax says (the draw is still made): how :class:`TeamChoice` makes one choice
    for a whole team.
    """

    def __init__(self, learner: Learner, library: PolicyLibrary | Sequence[Policy], rng: np.random.Generator,
                 psi: float = 1.0, v: float = 0.95, tau0: float = 0.0, tau_step: float = 0.05,
                 gamma: float | None = None, step_seconds: float | None = None, p_min: float = 0.0,
                 warmup: int = 0, gain: str = "mean", tau_clock: str = "episode", psi_episode: bool = False,
                 initial_gains: Sequence[float] | None = None) -> None:
        self.params = PRQParams(psi, v, tau0, tau_step, p_min, warmup, gain, tau_clock, psi_episode)
        if psi_episode and step_seconds is not None:
            raise ValueError("psi_episode and step_seconds are two clocks for pi-reuse's h: give one")
        self.library = library if isinstance(library, PolicyLibrary) else PolicyLibrary(library)
        for i, p in enumerate(self.library):
            check_policy_domain(p, learner.domain, f"library policy {i + 1}")
        self.learner = learner
        self.rng = rng
        self._greedy = Greedy()
        self._reuse = [PiReuse(p, psi, v) for p in self.library]
        self.agent = LearningAgent(learner, self._greedy, rng, gamma, step_seconds)
        n = len(self.library) + 1
        check_range("p_min", p_min, 0.0, 1.0 / n)
        self.w = np.zeros(n)
        self.counts = np.zeros(n, dtype=int)
        if initial_gains is not None:
            g = np.asarray(initial_gains, dtype=float)
            if g.shape != (n - 1,) or not np.all(np.isfinite(g)):
                raise ValueError(f"initial_gains must be {n - 1} finite numbers (one per library policy), "
                                 f"got {list(np.atleast_1d(g))}")
            self.w[1:] = g
            self.counts[1:] = 1
        self.forced: int | None = None
        self.tau = float(tau0)
        self.history: list[PRQEpisode] = []
        self._chosen = 0
        self._probs = np.full(n, 1.0 / n)
        self._tau_choice = self.tau

    @property
    def names(self) -> list[str]:
        """Labels of the choices: "new" then the library names."""
        return ["new"] + list(self.library.names)

    def start(self, state: State) -> int:
        p = self.params
        self._tau_choice = self.tau
        self._chosen, self._probs = choose(self.w, self.counts, self.tau, p.p_min, p.warmup, self.rng.random())
        if self.forced is not None:  # the team's choice, for certain
            self._chosen = check_int("forced", self.forced, 0, len(self.w) - 1)
            self._probs = one_hot(len(self.w), self._chosen)
        self.agent.strategy = self._greedy if self._chosen == 0 else self._reuse[self._chosen - 1]
        self.agent.episode_h = len(self.history) + 1 if p.psi_episode else None
        action = self.agent.start(state)
        self._tick("decision")
        return action

    def step(self, reward: float, state: State) -> int:
        action = self.agent.step(reward, state)
        self._tick("decision")
        return action

    def _tick(self, clock: str) -> None:
        """tau += tau_step when tau's clock is ``clock``."""
        if self.params.tau_clock == clock:
            self.tau += self.params.tau_step

    def end(self, reward: float, state: State | None = None) -> None:
        self.agent.end(reward, state)
        j = self._chosen
        ret = self.agent.last_return
        update_gain(self.w, self.counts, j, ret, self.params.gain)
        self.history.append(PRQEpisode(j, self._probs.copy(), self._tau_choice, ret, self.w.copy()))
        self._tick("episode")

    # -- history as arrays, for plots ------------------------------------------
    def history_arrays(self) -> dict[str, np.ndarray]:
        """``chosen`` (K,), ``probabilities`` (K, n+1), ``tau`` (K,), ``ret`` (K,), ``w`` (K, n+1)."""
        return choice_history_arrays(self.history, len(self.w))

    @property
    def returns(self) -> np.ndarray:
        return np.array([e.ret for e in self.history])


class TeamChoice:
    """One PRQ choice for a whole team each episode: Table 2 run by the team, not by each keeper
    (a reading of the paper, which does not say who chooses).

    ``members``: the team's PRQ keepers; ``entries[m][j - 1]``: member m's own choice (1 .. its
    library size) for the team's past policy j = 1 .. n, or 0 when m lacks that policy (m plays
    its new policy greedily that episode). The team holds one W_0 .. W_n, U and tau: before
    each episode (:meth:`before_episode`) it draws j from P(Pi_j) = softmax(tau W)_j (``p_min``
    floor, ``warmup`` as :class:`PRQParams`) with its own Generator ``rng`` and sets every
    member's ``forced``; after it (:meth:`after_episode`), R = the mean return of the members
    that decided in the episode and played j itself (none: W and U unchanged, R recorded as
    NaN), W_j recomputed with R per ``gain``, tau += tau_step. The members' own W, U and tau
    go on as bookkeeping; their choice is the team's. Every engine plays this the same way:
    the choice is made in Python between episodes, the compiled team reads ``forced``.
    """

    def __init__(self, members: Sequence[PRQAgent], entries: Sequence[Sequence[int]], rng: np.random.Generator,
                 tau0: float = 0.0, tau_step: float = 0.05, p_min: float = 0.0, warmup: int = 0,
                 gain: str = "mean", names: Sequence[str] | None = None) -> None:
        self.params = PRQParams(tau0=tau0, tau_step=tau_step, p_min=p_min, warmup=warmup, gain=gain)
        if not members:
            raise ValueError("members must hold at least one PRQ keeper, got none")
        if len(entries) != len(members):
            raise ValueError(f"entries must have one row per member ({len(members)}), got {len(entries)}")
        n_past = len(entries[0])
        for m, (agent, row) in enumerate(zip(members, entries)):
            if len(row) != n_past:
                raise ValueError(f"entries[{m}] must name a choice for each of the team's {n_past} past policies, "
                                 f"got {len(row)}")
            for j, e in enumerate(row):
                check_int(f"entries[{m}][{j}]", e, 0, len(agent.library))
        n = n_past + 1
        check_range("p_min", p_min, 0.0, 1.0 / n)
        self.members = list(members)
        self.entries = [list(map(int, row)) for row in entries]
        self.rng = rng
        self.names = ["new"] + (list(names) if names is not None else [f"Pi_{j}" for j in range(1, n)])
        if len(self.names) != n:
            raise ValueError(f"names must name the team's {n_past} past policies, got {len(self.names) - 1}")
        self.w = np.zeros(n)
        self.counts = np.zeros(n, dtype=int)
        self.tau = float(tau0)
        self.history: list[PRQEpisode] = []
        self._chosen = 0
        self._probs = np.full(n, 1.0 / n)
        self._tau_choice = self.tau
        self._lengths = [0] * len(self.members)

    def before_episode(self) -> int:
        """Draw the episode's choice j and hand each member its own; returns j."""
        p = self.params
        self._tau_choice = self.tau
        self._chosen, self._probs = choose(self.w, self.counts, self.tau, p.p_min, p.warmup, self.rng.random())
        j = self._chosen
        for agent, row in zip(self.members, self.entries):
            agent.forced = 0 if j == 0 else row[j - 1]
        self._lengths = [len(a.history) for a in self.members]
        return j

    def after_episode(self) -> float:
        """Update W_j with the episode's R (see the class docstring); returns R (NaN: no member played j)."""
        j = self._chosen
        rets = [a.history[-1].ret for a, n0, row in zip(self.members, self._lengths, self.entries)
                if len(a.history) > n0 and (j == 0 or row[j - 1] > 0)]
        ret = float(np.mean(rets)) if rets else math.nan
        if rets:
            update_gain(self.w, self.counts, j, ret, self.params.gain)
        self.history.append(PRQEpisode(j, self._probs.copy(), self._tau_choice, ret, self.w.copy()))
        self.tau += self.params.tau_step
        return ret

    def release(self) -> None:
        """Hand the choice back to the members (``forced = None``): their next episodes choose by their own W."""
        for agent in self.members:
            agent.forced = None

    def history_arrays(self) -> dict[str, np.ndarray]:
        """As :meth:`PRQAgent.history_arrays`, for the team's choices."""
        return choice_history_arrays(self.history, len(self.w))


# ---------------------------------------------------------------------------
# Building a library: PLPR
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class PLPRStep:
    """What PLPR did for one task of the sequence."""

    task: str
    w: np.ndarray
    """W_0 (the new policy) .. W_n (the library at that time) at the end of PRQ."""
    added: bool
    library_size: int
    """Library size after this task."""


def build_library(
    tasks: Sequence[Task],
    make_learner: Callable[[Task], Learner],
    n_episodes: int,
    rng: np.random.Generator,
    delta: float = 0.9,
    library: PolicyLibrary | None = None,
    psi: float = 1.0,
    v: float = 0.95,
    tau0: float = 0.0,
    tau_step: float = 0.05,
) -> tuple[PolicyLibrary, list[PLPRStep]]:
    """PLPR: for each task in turn run PRQ-Learning (``n_episodes``) with the current library,
    then add the learned greedy policy when :func:`plpr_should_add` (max over past W < delta W_Omega).

    ``make_learner(task)`` builds a fresh learner; ``rng`` drives tasks and agents.
    """
    check_range("delta", delta, 0.0, 1.0)
    check_int("n_episodes", n_episodes, 1)
    library = library if library is not None else PolicyLibrary()
    steps: list[PLPRStep] = []
    for task in tasks:
        learner = make_learner(task)
        agent = PRQAgent(learner, library, rng, psi=psi, v=v, tau0=tau0, tau_step=tau_step)
        for _ in range(n_episodes):
            run_episode(task, agent, rng)
        name = getattr(task, "name", f"task {len(steps) + 1}")
        added = plpr_should_add(agent.w[1:], agent.w[0], delta)
        if added:
            policy = learner.greedy_policy()
            library.add(policy, name)
        steps.append(PLPRStep(name, agent.w.copy(), added, len(library)))
    return library, steps
