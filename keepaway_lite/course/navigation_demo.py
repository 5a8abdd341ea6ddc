"""The navigation experiment of Fernandez & Veloso (2006): a library, PRQ on a new goal, baselines.

``run_navigation_demo(out_dir, fast, seed)`` learns a library of 4 goal policies
(Q-learning from scratch), then on a new goal compares, over several runs:
learning from scratch (epsilon-greedy, p_greedy rising per episode), pi-reuse of the
most similar past policy alone, and PRQ-Learning with the whole library. It writes
``navigation.png`` under ``out_dir`` and returns a summary. The command line:
``python -m keepaway_lite navigation --out DIR --seed N [--fast] [--json]``.

The helpers (``learn_from_scratch``, ``learn_with_pi_reuse``, ``learn_with_prq``,
``learn_library``, ``learn_plpr``, ``compare_methods``) are what the notebooks call.

**Engines.** A learning run is described by the kit's objects (a
:class:`~keepaway_lite.learners.QLearner`, a :class:`~keepaway_lite.reuse.LearningAgent`
with its strategy, or a :class:`~keepaway_lite.reuse.PRQAgent`) and run by
:func:`train` with one of :data:`ENGINES`: ``"reference"`` drives the objects episode by
episode (:func:`keepaway_lite.mdp.run_episode`), the readable reference;
``"numba"`` runs the same episodes as compiled kernels
(:mod:`keepaway_lite.gridworld_kernels`) and ``"python"`` the same kernels uncompiled.
The kernels read the caller's generator through a :class:`UniformStream` in the order the
objects draw, so for one seed all three give the same returns, greedy gains and Q table,
and leave the generator in the same state (``tests/test_gridworld_kernels.py``); after a
kernel run the objects are filled in (``learner.q``, ``agent.history``, PRQ's ``w``,
``counts``, ``tau``) as if they had run. The helpers use :data:`ENGINE` (``"numba"``).
"""
from __future__ import annotations

import argparse
import json
import os
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from keepaway_lite import reuse
from keepaway_lite._jit import kernels
from keepaway_lite._validate import check_choice, check_int, check_range
from keepaway_lite.gridworld import LIBRARY_GOALS, GoalTask, GridWorld
from keepaway_lite.learners import QLearner, QLearningParams, linear_schedule
from keepaway_lite.mdp import Task, run_episode
from keepaway_lite.reuse import (
    SOURCES,
    EpisodeRecord,
    EpsilonGreedy,
    Greedy,
    LearningAgent,
    PiReuse,
    PLPRStep,
    PolicyLibrary,
    PRQAgent,
    PRQEpisode,
    PRQParams,
    psi_at,
)

ENGINES: tuple[str, ...] = ("numba", "python", "reference")
"""How :func:`train` runs: compiled kernels, the same kernels uncompiled, or the kit's objects."""
ENGINE: str = "numba"
"""The helpers' default engine."""
KERNELS = "keepaway_lite.gridworld_kernels"
"""The module of the navigation kernels (:func:`keepaway_lite._jit.kernels`)."""


@dataclass(frozen=True)
class NavigationParams:
    """Parameters of the navigation experiment (defaults: the earlier paper's values)."""

    episodes: int = field(default=2000, metadata={"help": "episodes per learning run (K)"})
    """Episodes per learning run on the new goal, K."""
    library_episodes: int = field(default=2000, metadata={"help": "episodes to learn each library policy"})
    """Episodes of Q-learning from scratch for each library policy."""
    runs: int = field(default=5, metadata={"help": "independent runs per method"})
    """Independent runs per method (for the mean and the 95% band)."""
    alpha: float = field(default=QLearningParams.alpha, metadata={"help": "Q-learning rate"})
    """Q-learning learning rate."""
    psi: float = field(default=PRQParams.psi, metadata={"help": "pi-reuse psi"})
    """pi-reuse psi_1, in [0, 1]."""
    v: float = field(default=PRQParams.v, metadata={"help": "pi-reuse decay v"})
    """pi-reuse decay per step, in (0, 1]."""
    tau_step: float = field(default=PRQParams.tau_step, metadata={"help": "PRQ tau increase per episode"})
    """PRQ tau increase per episode."""
    new_goal: tuple[int, ...] = field(default=(18, 1), metadata={"help": "the new goal x y"})
    """The new task's goal cell (x, y), near the library goal (15, 2)."""

    def __post_init__(self) -> None:
        check_int("episodes", self.episodes, 1)
        check_int("library_episodes", self.library_episodes, 1)
        check_int("runs", self.runs, 1)
        QLearningParams(alpha=self.alpha)
        PRQParams(psi=self.psi, v=self.v, tau_step=self.tau_step)


FAST = NavigationParams(episodes=300, library_episodes=600, runs=2)
"""A smoke-sized experiment (seconds)."""


def scratch_strategy(n_episodes: int) -> EpsilonGreedy:
    """Epsilon-greedy whose greedy probability rises linearly from 0 to 1 over ``n_episodes``
    (the paper's 0.0005 per episode for K = 2000)."""
    slope = 1.0 / n_episodes
    return EpsilonGreedy(lambda k: linear_schedule(k, 0.0, slope))


@dataclass
class RunResult:
    """One learning run: the learner, the agent, per-episode returns and greedy-policy gains."""

    learner: QLearner
    agent: Any
    returns: np.ndarray
    """Discounted return of every learning episode (its mean is the gain W of the run)."""
    eval_episodes: np.ndarray
    """Episodes after which the greedy policy was evaluated (empty when ``eval_every`` = 0)."""
    eval_gain: np.ndarray
    """Exact gain W of the greedy snapshot at those episodes (:meth:`GoalTask.policy_gain`)."""


def train(task: Task, learner: QLearner, agent: Any, n_episodes: int, rng: np.random.Generator,
          eval_every: int = 0, engine: str = "reference") -> RunResult:
    """Run ``n_episodes`` episodes; every ``eval_every`` episodes (0: never) evaluate the greedy
    policy exactly, when the task offers ``policy_gain`` (the grid does).

    ``engine`` (:data:`ENGINES`): ``"reference"`` runs any task, learner and agent of the kit
    episode by episode; ``"numba"`` and ``"python"`` run a :class:`GoalTask` with a
    :class:`QLearner` and a ``LearningAgent`` (epsilon-greedy, greedy or pi-reuse) or a
    ``PRQAgent`` as kernels, with the same results, and fill the objects in afterwards."""
    check_int("n_episodes", n_episodes, 1)
    check_int("eval_every", eval_every, 0)
    check_choice("engine", engine, ENGINES)
    if engine != "reference":
        return _train_kernels(task, learner, agent, n_episodes, rng, eval_every, engine)
    evaluate = getattr(task, "policy_gain", None) if eval_every else None
    xs: list[int] = []
    ys: list[float] = []
    if evaluate is not None:
        xs.append(0)
        ys.append(evaluate(learner.greedy_policy()))
    for k in range(1, n_episodes + 1):
        run_episode(task, agent, rng)
        if evaluate is not None and (k % eval_every == 0 or k == n_episodes):
            xs.append(k)
            ys.append(evaluate(learner.greedy_policy()))
    return RunResult(learner, agent, np.asarray(agent.returns), np.array(xs, dtype=int), np.array(ys))


# ---------------------------------------------------------------------------
# Running on the kernels
# ---------------------------------------------------------------------------

class UniformStream:
    """Uniforms in [0, 1) for kernels, drawn by ``rng`` in blocks: ``u[pos:]`` are the values
    the next ``rng.random()`` calls would return, in order.

    A kernel reads ``u`` from ``pos`` and hands back the new ``pos``; :meth:`refill` draws a
    block more behind the unused tail; :meth:`close` leaves ``rng`` exactly where as many
    ``rng.random()`` calls as were used would have left it (it rewinds the generator's
    state to the start of the block the last used value came from and draws up to it), so
    the next user of ``rng`` sees the stream the kit's objects would have left.
    ``block`` (uniforms) must hold at least what a kernel needs before it stops to refill.
    """

    def __init__(self, rng: np.random.Generator, block: int = 1 << 16) -> None:
        self.rng = rng
        self.block = check_int("block", block, 1)
        self._marks: list[tuple[int, dict]] = []  # (stream index of a block's first value, state before it)
        self._base = 0  # stream index of u[0]
        self.u = self._draw(0)
        self.pos = 0

    def _draw(self, at: int) -> np.ndarray:
        self._marks = (self._marks + [(at, self.rng.bit_generator.state)])[-2:]
        return self.rng.random(self.block)

    @property
    def used(self) -> int:
        """Uniforms used so far (the stream index of ``u[pos]``)."""
        return self._base + self.pos

    def refill(self) -> None:
        """``u`` becomes the unused tail followed by a new block; ``pos`` 0."""
        tail = self.u[self.pos:]
        self._base += self.pos
        self.u = np.concatenate([tail, self._draw(self._base + tail.size)])
        self.pos = 0

    def close(self) -> None:
        """Give the unused uniforms back: ``rng`` continues at stream index :attr:`used`."""
        used = self.used
        at, state = next((a, st) for a, st in reversed(self._marks) if a <= used)
        self.rng.bit_generator.state = state
        if used > at:
            self.rng.random(used - at)


def _policy_actions(policy: Any, n_states: int) -> np.ndarray:
    """A deterministic policy as one action per state (int64)."""
    actions = getattr(policy, "actions", None)
    if actions is None:
        actions = [int(policy(s)) for s in range(n_states)]
    return np.ascontiguousarray(actions, dtype=np.int64)


def _kernel_strategy(strategy: Any, n_episodes: int, horizon: int,
                     n_states: int) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """A LearningAgent's strategy as the kernels' ``(choice, p_greedy, library, psi_h)``."""
    p_greedy = np.zeros(n_episodes)
    library = np.zeros((1, n_states), dtype=np.int64)
    psi_h = np.zeros(horizon)
    if type(strategy) is EpsilonGreedy:
        first = strategy.episode + 1
        p_greedy[:] = [_checked_p_greedy(strategy.schedule(first + k)) for k in range(n_episodes)]
        return -1, p_greedy, library, psi_h
    if type(strategy) is Greedy:
        return 0, p_greedy, library, psi_h
    if type(strategy) is PiReuse:
        library[0] = _policy_actions(strategy.past_policy, n_states)
        return 1, p_greedy, library, _psi_table(strategy.params.psi, strategy.params.v, horizon)
    raise ValueError(f"the kernels run the strategies EpsilonGreedy, Greedy and PiReuse, got "
                     f"{type(strategy).__name__}; use engine='reference'")


def _checked_p_greedy(p: float) -> float:
    return float(check_range("p_greedy", p, 0.0, 1.0))


def _psi_table(psi: float, v: float, horizon: int) -> np.ndarray:
    """psi_h = psi v^(h-1) for decisions h = 1 .. H (:func:`keepaway_lite.reuse.psi_at`)."""
    return np.array([psi_at(h, psi, v) for h in range(1, horizon + 1)])


def _check_kernel_run(task: Task, learner: Any, agent: Any, rng: np.random.Generator) -> LearningAgent:
    """The LearningAgent that makes the decisions, or ValueError naming what the kernels do not run."""
    if not isinstance(task, GoalTask):
        raise ValueError(f"the kernels run GoalTask, got {type(task).__name__}; use engine='reference'")
    if type(learner) is not QLearner:
        raise ValueError(f"the kernels run QLearner, got {type(learner).__name__}; use engine='reference'")
    inner = agent.agent if isinstance(agent, PRQAgent) else agent
    if not isinstance(inner, LearningAgent) or inner.learner is not learner:
        raise ValueError(f"the kernels run a LearningAgent or PRQAgent over the learner, got "
                         f"{type(agent).__name__}; use engine='reference'")
    if inner.step_seconds is not None or (isinstance(agent, PRQAgent) and agent.params != PRQParams(
            agent.params.psi, agent.params.v, agent.params.tau0, agent.params.tau_step)):
        raise ValueError("the kernels run agents without step_seconds and PRQ with the paper's choices (no p_min, "
                         "warm-up, gain 'last', tau per decision or psi per episode); use engine='reference'")
    if inner.rng is not rng or getattr(agent, "rng", rng) is not rng:
        raise ValueError("the kernels run agents that draw from the run's generator (one stream for the task "
                         "and the agent), got an agent with a generator of its own; use engine='reference'")
    return inner


def _train_kernels(task: GoalTask, learner: QLearner, agent: Any, n_episodes: int, rng: np.random.Generator,
                   eval_every: int, engine: str) -> RunResult:
    """:func:`train` on the kernels: the same episodes, draws and evaluations as the objects,
    which are then filled in (``learner.q`` is updated in place)."""
    inner = _check_kernel_run(task, learner, agent, rng)
    k_ns = kernels(KERNELS, engine)
    world, horizon, n_states = task.world, task.horizon, task.domain.n_states
    task_args = (np.ascontiguousarray(task.starts, dtype=np.int64),
                 np.ascontiguousarray(world.outcomes, dtype=np.int64), *world.offset_cuts, task.goal_state,
                 horizon, learner.params.alpha, learner.gamma, inner.gamma)
    # per episode: discounted and undiscounted return, decisions, who chose each action
    out = (np.zeros(n_episodes), np.zeros(n_episodes), np.zeros(n_episodes, dtype=np.int64),
           np.zeros((n_episodes, horizon), dtype=np.int8))
    if isinstance(agent, PRQAgent):
        library = np.array([_policy_actions(p, n_states) for p in agent.library], dtype=np.int64)
        library = library.reshape(-1, n_states)  # (0, S) for an empty library
        psi_h = _psi_table(agent.params.psi, agent.params.v, horizon)
        counts = agent.counts.astype(np.int64)
        n = len(agent.w)  # per episode: the choice, P(Pi_j), tau, W after the update
        prq_out = (np.zeros(n_episodes, dtype=np.int64), np.zeros((n_episodes, n)), np.zeros(n_episodes),
                   np.zeros((n_episodes, n)))
        tau = agent.tau

        def run(k: int, stop: int, u: np.ndarray, pos: int) -> tuple[int, int]:
            nonlocal tau
            k, pos, tau = k_ns.learn_prq(learner.q, k, stop, library, psi_h, *task_args,
                                         agent.w, counts, tau, agent.params.tau_step, u, pos, *out, *prq_out)
            return k, pos
    else:
        choice, p_greedy, library, psi_h = _kernel_strategy(agent.strategy, n_episodes, horizon, n_states)

        def run(k: int, stop: int, u: np.ndarray, pos: int) -> tuple[int, int]:
            return k_ns.learn(learner.q, k, stop, choice, p_greedy, library, psi_h, *task_args, u, pos, *out)

    stream = UniformStream(rng, max(1 << 16, 2 * k_ns.episode_need(horizon)))
    xs: list[int] = [0] if eval_every else []
    ys: list[float] = [_greedy_gain(task, learner.q, k_ns)] if eval_every else []
    stops = sorted(set(range(eval_every, n_episodes + 1, eval_every)) | {n_episodes}) if eval_every else [n_episodes]
    k = 0
    for stop in stops:
        while k < stop:
            k, stream.pos = run(k, stop, stream.u, stream.pos)
            if k < stop:
                stream.refill()
        if eval_every:
            xs.append(stop)
            ys.append(_greedy_gain(task, learner.q, k_ns))
    stream.close()
    _fill_history(inner, *out)
    if isinstance(agent, PRQAgent):
        agent.counts[:] = counts
        agent.tau = float(tau)
        chosen, probabilities, taus, ws = prq_out
        agent.history.extend(PRQEpisode(j, p, t, r, w) for j, p, t, r, w in
                             zip(chosen.tolist(), probabilities, taus.tolist(), out[0].tolist(), ws))
    elif type(agent.strategy) is EpsilonGreedy:
        agent.strategy.episode += n_episodes
        agent.strategy.p_greedy = float(p_greedy[-1])
    return RunResult(learner, agent, np.asarray(agent.returns), np.array(xs, dtype=int), np.array(ys))


def _greedy_gain(task: GoalTask, q: np.ndarray, k_ns: Any) -> float:
    """``task.policy_gain(learner.greedy_policy())`` on the kernels (the same number)."""
    world = task.world
    values = k_ns.policy_values(np.argmax(q, axis=1).astype(np.int64), world.free_states.astype(np.int64),
                                np.ascontiguousarray(world.outcomes, dtype=np.int64),
                                world.outcome_probabilities().ravel(), task.goal_state, task.gamma, 1e-12, 100_000)
    return float(values[task.starts].mean())


_SOURCE_NAMES = np.array(SOURCES, dtype=object)


def _fill_history(agent: LearningAgent, returns: np.ndarray, undiscounted: np.ndarray, decisions: np.ndarray,
                  sources: np.ndarray) -> None:
    """Append one EpisodeRecord per kernel episode to ``agent.history``."""
    names = _SOURCE_NAMES[sources].tolist()
    agent.history.extend(EpisodeRecord(r, total, n, tuple(row[:n])) for r, total, n, row in
                         zip(returns.tolist(), undiscounted.tolist(), decisions.tolist(), names))


def learn_from_scratch(task: Task, n_episodes: int, rng: np.random.Generator,
                       params: QLearningParams = QLearningParams(), eval_every: int = 0,
                       engine: str = ENGINE) -> RunResult:
    """Q-learning with :func:`scratch_strategy` (no reuse). ``engine``: see :func:`train`."""
    learner = QLearner.for_task(task, params)
    agent = LearningAgent(learner, scratch_strategy(n_episodes), rng)
    return train(task, learner, agent, n_episodes, rng, eval_every, engine)


def learn_with_pi_reuse(task: Task, past_policy: Any, n_episodes: int, rng: np.random.Generator,
                        psi: float = 1.0, v: float = 0.95, params: QLearningParams = QLearningParams(),
                        eval_every: int = 0, engine: str = ENGINE) -> RunResult:
    """Q-learning with pi-reuse of ``past_policy`` in every episode (Table 1)."""
    learner = QLearner.for_task(task, params)
    agent = LearningAgent(learner, PiReuse(past_policy, psi, v, domain=learner.domain), rng)
    return train(task, learner, agent, n_episodes, rng, eval_every, engine)


def learn_with_prq(task: Task, library: PolicyLibrary, n_episodes: int, rng: np.random.Generator,
                   psi: float = 1.0, v: float = 0.95, tau_step: float = 0.05,
                   params: QLearningParams = QLearningParams(), eval_every: int = 0,
                   engine: str = ENGINE, tau0: float = 0.0) -> RunResult:
    """PRQ-Learning (Table 2) with ``library``; ``result.agent`` is the :class:`PRQAgent` (history)."""
    learner = QLearner.for_task(task, params)
    agent = PRQAgent(learner, library, rng, psi=psi, v=v, tau0=tau0, tau_step=tau_step)
    return train(task, learner, agent, n_episodes, rng, eval_every, engine)


def learn_library(world: GridWorld, goals: Sequence[tuple[int, int]], n_episodes: int,
                  rng: np.random.Generator, params: QLearningParams = QLearningParams(),
                  engine: str = ENGINE) -> PolicyLibrary:
    """One greedy policy per goal, each learned from scratch with Q-learning."""
    library = PolicyLibrary()
    for g in goals:
        learner = learn_from_scratch(GoalTask(world, tuple(g)), n_episodes, rng, params, engine=engine).learner
        library.add(learner.greedy_policy(name=f"goal {tuple(g)}"), f"goal {tuple(g)}")
    return library


def learn_plpr(tasks: Sequence[Task], n_episodes: int, rng: np.random.Generator, delta: float = 0.9,
               library: PolicyLibrary | None = None, psi: float = 1.0, v: float = 0.95, tau0: float = 0.0,
               tau_step: float = 0.05, params: QLearningParams = QLearningParams(),
               engine: str = ENGINE) -> tuple[PolicyLibrary, list[PLPRStep]]:
    """PLPR with Q-learners: :func:`keepaway_lite.reuse.build_library` with
    ``make_learner = QLearner.for_task`` (same draws, same library, same steps), each task's
    PRQ run on ``engine``. The rule is ``keepaway_lite.reuse.plpr_should_add``, looked up
    at every task as ``build_library`` does."""
    check_range("delta", delta, 0.0, 1.0)
    check_int("n_episodes", n_episodes, 1)
    library = library if library is not None else PolicyLibrary()
    steps: list[PLPRStep] = []
    for task in tasks:
        run = learn_with_prq(task, library, n_episodes, rng, psi, v, tau_step, params, engine=engine, tau0=tau0)
        prq = run.agent
        name = getattr(task, "name", f"task {len(steps) + 1}")
        added = reuse.plpr_should_add(prq.w[1:], prq.w[0], delta)
        if added:
            library.add(run.learner.greedy_policy(), name)
        steps.append(PLPRStep(name, prq.w.copy(), added, len(library)))
    return library, steps


def compare_methods(task: Task, library: PolicyLibrary, best: int, runs: int, episodes: int,
                    rng: np.random.Generator, psi: float = 1.0, v: float = 0.95, tau_step: float = 0.05,
                    params: QLearningParams = QLearningParams(), eval_every: int = 0,
                    progress: bool = False, engine: str = ENGINE) -> dict[str, list[RunResult]]:
    """``runs`` runs each of: learning from scratch, pi-reuse of ``library[best]`` alone, and
    PRQ-Learning with the whole library (in that order per run, one generator).

    ``progress``: show a tqdm bar (``tqdm.auto``: a widget in a notebook) that moves
    after each of the 3 * ``runs`` learning runs."""
    check_int("runs", runs, 1)
    results: dict[str, list[RunResult]] = {"scratch": [], "pi-reuse best": [], "PRQ": []}
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=3 * runs, desc="learning runs", unit="run")
    for _ in range(runs):
        results["scratch"].append(learn_from_scratch(task, episodes, rng, params, eval_every, engine))
        _tick(bar)
        results["pi-reuse best"].append(
            learn_with_pi_reuse(task, library[best], episodes, rng, psi, v, params, eval_every, engine))
        _tick(bar)
        results["PRQ"].append(learn_with_prq(task, library, episodes, rng, psi, v, tau_step, params, eval_every,
                                             engine))
        _tick(bar)
    if bar is not None:
        bar.close()
    return results


def _tick(bar: Any) -> None:
    if bar is not None:
        bar.update(1)


def summarize(results: dict[str, list[RunResult]], decimals: int = 3) -> dict[str, dict[str, float]]:
    """Per method: the gain W (mean return of the learning episodes, mean over runs) and the
    final greedy policy's exact gain (when evaluated), rounded."""
    out: dict[str, dict[str, float]] = {}
    for k, rs in results.items():
        row = {"W": round(float(np.mean([r.returns.mean() for r in rs])), decimals)}
        if rs[0].eval_gain.size:
            row["final greedy W"] = round(float(np.mean([r.eval_gain[-1] for r in rs])), decimals)
        out[k] = row
    return out


def run_navigation_demo(out_dir: str, fast: bool = False, seed: int = 0,
                        params: NavigationParams | None = None, engine: str = ENGINE) -> dict[str, Any]:
    """Library of 4 goals, then scratch / pi-reuse of the best / PRQ on the new goal; a PNG and a summary.

    The summary: the gain W (mean return over all learning episodes) of each method
    (mean over runs), the final PRQ selection probabilities, the figure's path. Every
    ``engine`` (:data:`ENGINES`) gives the same summary.
    """
    import matplotlib

    if "MPLBACKEND" not in os.environ:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from keepaway_lite.viz.plots import plot_curves

    p = params or (FAST if fast else NavigationParams())
    q_params = QLearningParams(alpha=p.alpha)
    rng = np.random.default_rng(seed)
    world = GridWorld()
    library = learn_library(world, LIBRARY_GOALS, p.library_episodes, rng, q_params, engine)
    task = GoalTask(world, tuple(p.new_goal))
    best = 0  # LIBRARY_GOALS[0] = (15, 2) is the goal nearest the new one
    eval_every = max(1, p.episodes // 20)
    results = compare_methods(task, library, best, p.runs, p.episodes, rng, p.psi, p.v, p.tau_step,
                              q_params, eval_every, engine=engine)
    names = ["new"] + library.names
    probs = np.array([r.agent.history_arrays()["probabilities"] for r in results["PRQ"]])  # (runs, K, n+1)

    os.makedirs(out_dir, exist_ok=True)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    x = np.arange(1, p.episodes + 1)
    plot_curves(axes[0], x, {k: np.array([r.returns for r in v]) for k, v in results.items()},
                window=max(1, p.episodes // 20), xlabel="episode",
                ylabel="discounted return of the episode", title="learning episodes (moving average)")
    xe = results["scratch"][0].eval_episodes
    plot_curves(axes[1], xe, {k: np.array([r.eval_gain for r in v]) for k, v in results.items()},
                xlabel="episode", ylabel="exact gain W of the greedy policy", title="policy learned so far")
    axes[1].axhline(task.optimal_gain(), color="k", ls=":", lw=1, label="optimal W*")
    axes[1].legend(loc="lower right")
    plot_curves(axes[2], x, {n: probs[:, :, j] for j, n in enumerate(names)}, band=False,
                xlabel="episode", ylabel="P(Pi_j)", title="PRQ: selection probabilities")
    fig.suptitle(f"navigation, new goal {tuple(p.new_goal)}, {p.runs} runs")
    path = os.path.join(out_dir, "navigation.png")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    final_p = probs[:, -1, :].mean(axis=0)
    past_p = probs[:, -1, 1:].mean(axis=0)
    return {
        "seed": seed,
        "fast": bool(fast),
        "episodes": p.episodes,
        "runs": p.runs,
        "new_goal": list(p.new_goal),
        "gain": {k: round(float(np.mean([r.returns.mean() for r in v])), 4) for k, v in results.items()},
        "final_policy_gain": {k: round(float(np.mean([r.eval_gain[-1] for r in v])), 4) for k, v in results.items()},
        "optimal_gain": round(task.optimal_gain(), 4),
        "prq_final_probabilities": {n: round(float(q), 4) for n, q in zip(names, final_p)},
        "prq_most_selected_past": library.names[int(np.argmax(past_p))],
        "figure": path,
    }


def _command(args: argparse.Namespace) -> int:
    summary = run_navigation_demo(args.out, fast=args.fast, seed=args.seed, engine=args.engine)
    if args.json:
        print(json.dumps(summary))
        return 0
    print(f"navigation: new goal {tuple(summary['new_goal'])}, {summary['runs']} runs x {summary['episodes']} episodes")
    print(f"{'method':<16}{'gain W':>10}{'final greedy W':>16}")
    for k, w in summary["gain"].items():
        print(f"{k:<16}{w:>10.4f}{summary['final_policy_gain'][k]:>16.4f}")
    print(f"optimal W*: {summary['optimal_gain']:.4f}")
    print("PRQ final P(Pi_j): " + ", ".join(f"{n}={q:.3f}" for n, q in summary["prq_final_probabilities"].items()))
    print(f"figure: {summary['figure']}")
    return 0


def register(subparsers: Any) -> None:
    """Add the ``navigation`` command."""
    p = subparsers.add_parser("navigation", help="the grid navigation demo: library, PRQ, baselines")
    p.add_argument("--out", default="results", help="directory for the figure (default: results)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default: 0)")
    p.add_argument("--fast", action="store_true", help="smoke size (seconds)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--engine", choices=ENGINES, default=ENGINE,
                   help=f"how learning runs: compiled kernels, the kernels in Python, or the kit's objects "
                        f"(the same numbers; default: {ENGINE})")
    p.set_defaults(func=_command)


__all__ = [
    "ENGINES", "ENGINE", "NavigationParams", "FAST", "RunResult", "UniformStream", "train", "compare_methods",
    "summarize", "scratch_strategy", "learn_from_scratch", "learn_with_pi_reuse", "learn_with_prq", "learn_library",
    "learn_plpr", "run_navigation_demo", "register",
]
