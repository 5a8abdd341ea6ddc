"""The paper's experiments: Table 5's protocol, its runner, figures and metrics.

Table 5 of the paper, as trials (one trial = one arm of one task for one seed):

- ``3v2/scratch``: 3 keepers learn from scratch;
- ``4v3/scratch`` and ``4v3/reuse``: in the reuse arm keepers 1-3 reuse their
  own 3v2 policies (mapped by rho) and keeper 4 learns from scratch;
- ``5v4/scratch`` and ``5v4/reuse``: keepers 1-3 reuse their 3v2 and 4v3
  (reuse arm) policies, keeper 4 its 4v3 policy, keeper 5 learns from scratch.

A trial writes its directory under ``OUT/trials/<task>-<arm>-s<seed>/``:
``curve.csv`` (one row per episode), ``keeper<i>.npz`` / ``.json`` (the
learned policies), ``prq.json`` (the reuse arms' choice histories) and, last,
``done.json``. A rerun skips every trial whose ``done.json`` exists, so an
interrupted run loses only the trials in flight. Trials run on a
``concurrent.futures`` executor: a local process pool, or with ``scheduler``
a Dask distributed cluster's executor (the same code path).
"""
from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import math
import os
import shutil
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping as TMapping, Sequence

import numpy as np

from keepaway_lite._validate import check_choice, check_int, check_range
from keepaway_lite.curves import Curve, MetricWindows, read_curve_csv, transfer_metrics, write_curve_csv
from keepaway_lite.reuse import PRQParams
from keepaway_lite.sarsa import SarsaParams
from keepaway_lite.stats import mean_ci

#: The tasks of the paper, in the order they are learned.
TASKS: tuple[str, ...] = ("3v2", "4v3", "5v4")
ARMS: tuple[str, ...] = ("scratch", "reuse")

#: Which earlier trials each reuse arm draws its per-keeper libraries from (Table 5).
REUSE_SOURCES: dict[str, tuple[tuple[str, str], ...]] = {
    "4v3": (("3v2", "scratch"),),
    "5v4": (("3v2", "scratch"), ("4v3", "reuse")),
}


# --------------------------------------------------------------------------- parameters


PSI_CLOCKS = ("decision", "cycle")
"""Choices of :attr:`LearnParams.psi_clock`."""

P_MIN_MAX = 1.0 / (1 + max(len(v) for v in REUSE_SOURCES.values()))
"""Largest :attr:`LearnParams.p_min`: 1 / (choices of Table 5's largest library, 5v4: two past + the new)."""


@dataclass(frozen=True)
class LearnParams:
    """How each keeper learns (the paper's section 4.3 values as defaults).

    The learner's and PRQ's values default to, and are validated by,
    :class:`~keepaway_lite.sarsa.SarsaParams` and :class:`~keepaway_lite.reuse.PRQParams`:
    this flat view only gathers them for the command line.
    """

    alpha: float = field(default=SarsaParams.alpha, metadata={"help": "Sarsa step size, divided by the active tiles"})
    lam: float = field(default=SarsaParams.lam, metadata={"help": "eligibility-trace decay lambda in [0, 1]"})
    gamma: float = field(default=SarsaParams.gamma, metadata={"help": "discount per decision (the paper: 1)"})
    exploration: str = field(
        default="paper",
        metadata={"help": "'paper': P(greedy) rises from 0 by greedy_step per episode; 'epsilon': fixed epsilon"},
    )
    greedy_step: float = field(default=0.0001, metadata={"help": "paper schedule: P(greedy) added per episode"})
    epsilon: float = field(default=0.01, metadata={"help": "'epsilon' exploration: P(random action)"})
    psi: float = field(default=PRQParams.psi, metadata={"help": "pi-reuse: P(past policy) at an episode's first decision"})
    v: float = field(default=PRQParams.v, metadata={"help": "pi-reuse: psi decays by this factor per step h (see psi_clock)"})
    tau_step: float = field(default=PRQParams.tau_step, metadata={"help": "PRQ: softmax temperature added per episode"})
    p_min: float = field(
        default=PRQParams.p_min,
        metadata={"help": "PRQ: floor on each choice's probability, in [0, 1/3] (not in the paper: 0)"},
    )
    psi_clock: str = field(
        default="decision",
        metadata={"help": "pi-reuse's step h: 'decision' (the keeper's decisions, Table 1 as written) or "
                          "'cycle' (simulator cycles since the keeper's first decision)"},
    )
    field_size: float = field(default=25.0, metadata={"help": "side of the square play region, metres"})

    def __post_init__(self) -> None:
        self.sarsa()
        PRQParams(psi=self.psi, v=self.v, tau_step=self.tau_step, p_min=self.p_min)
        check_choice("exploration", self.exploration, ("paper", "epsilon"))
        check_choice("psi_clock", self.psi_clock, PSI_CLOCKS)
        check_range("p_min", self.p_min, 0.0, P_MIN_MAX)  # checked before any trial runs
        check_range("greedy_step", self.greedy_step, 0.0, 1.0)
        check_range("epsilon", self.epsilon, 0.0, 1.0)
        check_range("field_size", self.field_size, 5.0, None)

    def sarsa(self) -> SarsaParams:
        """The learner's parameters."""
        return SarsaParams(alpha=self.alpha, gamma=self.gamma, lam=self.lam)


@dataclass(frozen=True)
class Profile:
    """How much of Table 5 to run: hours per task, seeds, and the metric windows."""

    name: str
    hours: tuple[tuple[str, float], ...]
    """Simulated training hours per task."""
    seeds: int
    """Default number of seeds per arm."""
    bin_hours: float
    """Width of the bins the curves are averaged over, hours."""
    jump_hours: float
    final_hours: float
    thresholds: tuple[tuple[str, float], ...]
    """Time-to-threshold level per task, seconds."""

    @classmethod
    def from_dict(cls, d: TMapping[str, Any]) -> "Profile":
        """The profile recorded in a ``metrics.json`` (``metrics["profile_spec"]``)."""
        tup = lambda pairs: tuple((str(k), float(v)) for k, v in pairs)  # noqa: E731
        return cls(name=str(d["name"]), hours=tup(d["hours"]), seeds=int(d["seeds"]),
                   bin_hours=float(d["bin_hours"]), jump_hours=float(d["jump_hours"]),
                   final_hours=float(d["final_hours"]), thresholds=tup(d["thresholds"]))

    def hours_for(self, task: str) -> float:
        return dict(self.hours)[task]

    def windows(self, task: str) -> MetricWindows:
        return MetricWindows(
            jump_hours=self.jump_hours, final_hours=self.final_hours,
            bin_hours=self.bin_hours, threshold_s=dict(self.thresholds)[task],
        )


PROFILES: dict[str, Profile] = {
    # Enough to see the shape of every figure in a few minutes on a laptop.
    "quick": Profile(
        name="quick", hours=(("3v2", 8.0), ("4v3", 4.0), ("5v4", 4.0)), seeds=3,
        bin_hours=0.25, jump_hours=0.5, final_hours=1.0,
        thresholds=(("3v2", 7.0), ("4v3", 5.0), ("5v4", 5.0)),
    ),
    # The paper's hours (3v2 30 h, 4v3 50 h, 5v4 30 h) with 5 seeds per arm.
    "paper": Profile(
        name="paper", hours=(("3v2", 30.0), ("4v3", 50.0), ("5v4", 30.0)), seeds=5,
        bin_hours=1.0, jump_hours=1.0, final_hours=5.0,
        thresholds=(("3v2", 15.0), ("4v3", 9.0), ("5v4", 8.0)),
    ),
    # A few minutes of simulated play per trial: for tests and CI.
    "smoke": Profile(
        name="smoke", hours=(("3v2", 0.05), ("4v3", 0.05), ("5v4", 0.05)), seeds=2,
        bin_hours=0.01, jump_hours=0.01, final_hours=0.02,
        thresholds=(("3v2", 8.0), ("4v3", 6.0), ("5v4", 6.0)),
    ),
}


@dataclass(frozen=True)
class TrialSpec:
    """One arm of one task for one seed."""

    task: str
    arm: str
    seed: int
    hours: float
    params: LearnParams = LearnParams()

    def __post_init__(self) -> None:
        check_choice("task", self.task, TASKS)
        check_choice("arm", self.arm, ARMS)
        check_int("seed", self.seed, 0)
        check_range("hours", self.hours, 0.0, None, low_open=True)
        if self.arm == "reuse" and self.task not in REUSE_SOURCES:
            raise ValueError(f"arm 'reuse' needs earlier tasks to reuse; task {self.task!r} has none")

    @property
    def key(self) -> str:
        return f"{self.task}-{self.arm}-s{self.seed}"

    @property
    def dependencies(self) -> tuple[str, ...]:
        if self.arm != "reuse":
            return ()
        return tuple(f"{t}-{a}-s{self.seed}" for t, a in REUSE_SOURCES[self.task])


def table5_trials(profile: Profile, seeds: Sequence[int], params: LearnParams = LearnParams()) -> list[TrialSpec]:
    """Every trial of the protocol, in an order that respects the dependencies."""
    trials = []
    for seed in seeds:
        trials.append(TrialSpec("3v2", "scratch", seed, profile.hours_for("3v2"), params))
        for task in ("4v3", "5v4"):
            for arm in ARMS:
                trials.append(TrialSpec(task, arm, seed, profile.hours_for(task), params))
    return trials


# --------------------------------------------------------------------------- one trial


def trial_seed_sequence(task: str, arm: str, seed: int) -> np.random.SeedSequence:
    """The root of every random draw of one trial (environment and keepers)."""
    return np.random.SeedSequence([seed, TASKS.index(task), ARMS.index(arm)])


def scratch_strategy(params: LearnParams) -> Any:
    """Exploration when learning from scratch.

    ``"paper"``: the probability of acting greedily (the paper's epsilon) is
    ``min(1, greedy_step * k)`` in the keeper's k-th episode (k = 0, 1, ...);
    ``"epsilon"``: the framework's fixed epsilon-greedy, P(greedy) = 1 - epsilon.
    """
    from keepaway_lite.reuse import EpsilonGreedy

    if params.exploration == "paper":
        step = params.greedy_step
        return EpsilonGreedy(lambda k: min(1.0, step * k))
    return EpsilonGreedy(1.0 - params.epsilon)


def make_keepers(
    env: Any, params: LearnParams, libraries: Sequence[Sequence[Any]], rngs: Sequence[np.random.Generator]
) -> list[Any]:
    """One learning agent per keeper: PRQ-Learning over its library, or from scratch if it has none."""
    from keepaway_lite.reuse import LearningAgent, PRQAgent
    from keepaway_lite.sarsa import SarsaLambda

    sarsa = params.sarsa()
    step_seconds = env.config.cycle_seconds if params.psi_clock == "cycle" else None
    agents = []
    for i, rng in enumerate(rngs):
        learner = SarsaLambda.for_env(env, sarsa)
        lib = list(libraries[i]) if i < len(libraries) else []
        if lib:
            agents.append(PRQAgent(learner, lib, rng, psi=params.psi, v=params.v, tau0=0.0,
                                   tau_step=params.tau_step, step_seconds=step_seconds, p_min=params.p_min))
        else:
            agents.append(LearningAgent(learner, scratch_strategy(params), rng))
    return agents


def load_libraries(
    target_domain: Any, n_keepers: int, sources: Sequence[str | Path], rng: np.random.Generator,
) -> list[list[Any]]:
    """Per-keeper libraries: keeper i gets, from each source directory that has a policy for
    keeper i, that policy mapped into ``target_domain`` by rho (:func:`keepaway_mapping`)."""
    from keepaway_lite.mapping import keepaway_mapping
    from keepaway_lite.sarsa import keeper_policy_path, load_policy, policy_paths

    libraries: list[list[Any]] = [[] for _ in range(n_keepers)]
    for src in sources:
        for i in range(n_keepers):
            path = keeper_policy_path(src, i + 1)
            if not policy_paths(path)[1].exists():
                continue
            policy = load_policy(path, keeper=i + 1, rng=rng)
            libraries[i].append(keepaway_mapping(policy.domain, target_domain).apply(policy))
    return libraries


@dataclass
class LearnOutcome:
    """What :func:`learn` returns: the curve, the environment and the keepers' agents."""

    curve: Curve
    env: Any
    agents: list[Any]
    cycles: int
    turnovers: int


def learn(
    task: str, hours: float, seed: int, params: LearnParams = LearnParams(),
    library_sources: Sequence[str | Path] = (), arm: str | None = None,
) -> LearnOutcome:
    """Train one team of keepers on ``task`` for ``hours`` simulated hours.

    Keepers whose library (from ``library_sources``) is not empty learn with
    PRQ-Learning; the others learn from scratch. Training time is the sum of
    the episode durations; the last episode may run past ``hours``.
    """
    from keepaway_lite.keepaway.config import KeepawayConfig
    from keepaway_lite.keepaway.env import KeepawayEnv

    check_range("hours", hours, 0.0, None, low_open=True)
    arm = arm or ("reuse" if library_sources else "scratch")
    cfg = KeepawayConfig.for_task(task, params.field_size)
    root = trial_seed_sequence(task, arm, seed) if task in TASKS and arm in ARMS else np.random.SeedSequence(seed)
    env_ss, lib_ss, *keeper_ss = root.spawn(2 + cfg.n_keepers)
    env = KeepawayEnv(cfg, seed=int(env_ss.generate_state(1)[0]))
    libraries = load_libraries(env.domain, cfg.n_keepers, library_sources, np.random.default_rng(lib_ss))
    agents = make_keepers(env, params, libraries, [np.random.default_rng(s) for s in keeper_ss])
    limit = hours * 3600.0
    durations: list[float] = []
    total = 0.0
    cycles = turnovers = 0
    while total < limit:
        log = env.run_episode(agents)
        durations.append(log.seconds)
        total += log.seconds
        cycles += log.cycles
        turnovers += log.ended_by == "turnover"
    return LearnOutcome(Curve.from_durations(durations), env, agents, cycles, turnovers)


def save_outcome(outcome: LearnOutcome, directory: Path, task: str, seed: int, overwrite: bool = False) -> None:
    """Write ``curve.csv``, each keeper's greedy policy and the PRQ choice histories into ``directory``."""
    from keepaway_lite.sarsa import keeper_policy_path, save_policy

    directory.mkdir(parents=True, exist_ok=True)
    write_curve_csv(outcome.curve, directory / "curve.csv")
    for i, agent in enumerate(outcome.agents):
        save_policy(agent.learner.greedy_policy(), keeper_policy_path(directory, i + 1), task=task,
                    keeper=i + 1, seed=seed, training_hours=outcome.curve.hours, overwrite=overwrite)
        if hasattr(agent, "history_arrays"):
            h = agent.history_arrays()
            np.savez_compressed(directory / f"prq_keeper{i + 1}.npz", chosen=h["chosen"].astype(np.int8),
                                probabilities=h["probabilities"].astype(np.float32),
                                w=h["w"].astype(np.float32), names=np.array(agent.names))


def learn_trial(spec: TrialSpec, directory: Path, libraries: TMapping[str, Path]) -> dict[str, Any]:
    """Run one trial of the protocol into ``directory``; return its summary numbers."""
    outcome = learn(spec.task, spec.hours, spec.seed, spec.params,
                    library_sources=[libraries[d] for d in spec.dependencies], arm=spec.arm)
    save_outcome(outcome, directory, spec.task, spec.seed)
    reusers = [i + 1 for i, a in enumerate(outcome.agents) if hasattr(a, "history_arrays")]
    return {"episodes": len(outcome.curve), "hours": outcome.curve.hours, "cycles": outcome.cycles,
            "turnover_fraction": outcome.turnovers / max(1, len(outcome.curve)),
            "reusing_keepers": reusers}


def trial_dir(out_dir: str | Path, key: str) -> Path:
    """Where the trial ``key`` keeps its files."""
    return Path(out_dir) / "trials" / key


def is_done(out_dir: str | Path, key: str) -> bool:
    """Whether the trial finished (its ``done.json`` exists)."""
    return (trial_dir(out_dir, key) / "done.json").is_file()


def run_trial(spec: TrialSpec, out_dir: str) -> dict[str, Any]:
    """Run one trial and write its directory atomically; return its summary.

    The files are written into a temporary sibling directory that is renamed
    into place when complete, so a trial directory either holds a finished
    trial or does not exist. Safe to call in a worker process.
    """
    final = trial_dir(out_dir, spec.key)
    if (final / "done.json").is_file():
        return json.loads((final / "done.json").read_text())
    libraries = {dep: trial_dir(out_dir, dep) for dep in spec.dependencies}
    for dep, path in libraries.items():
        if not (path / "done.json").is_file():
            raise RuntimeError(f"trial {spec.key} needs {dep}, which has not finished")
    tmp = final.parent / f".tmp-{spec.key}-{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    t0 = time.perf_counter()
    summary = learn_trial(spec, tmp, libraries)
    summary = {"trial": spec.key, "task": spec.task, "arm": spec.arm, "seed": spec.seed,
               "hours_target": spec.hours, "params": asdict(spec.params),
               "wall_seconds": time.perf_counter() - t0, **summary}
    (tmp / "done.json").write_text(json.dumps(summary, indent=1))
    if final.exists():  # an unfinished leftover (no done.json): replace it
        shutil.rmtree(final)
    os.replace(tmp, final)
    return summary


class Progress:
    """A one-line text progress bar on stderr (a no-op when ``enabled`` is False)."""

    def __init__(self, total: float, unit: str, enabled: bool = True, width: int = 30) -> None:
        self.total, self.unit, self.enabled, self.width = max(total, 1e-9), unit, enabled, width
        self.done = 0.0
        self.t0 = time.perf_counter()

    def advance(self, amount: float, note: str = "") -> None:
        self.done += amount
        if not self.enabled:
            return
        frac = min(1.0, self.done / self.total)
        bar = "#" * int(round(frac * self.width))
        elapsed = time.perf_counter() - self.t0
        line = f"[{bar:<{self.width}}] {self.done:.1f}/{self.total:.1f} {self.unit} {elapsed:6.0f}s {note}"
        if sys.stderr.isatty():
            print(f"\r{line:<90}", end="", file=sys.stderr, flush=True)
        else:
            print(line, file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.enabled:
            print(file=sys.stderr, flush=True)


def run_trials(
    trials: Sequence[TrialSpec],
    out_dir: str | Path,
    executor: cf.Executor,
    progress: bool = True,
) -> dict[str, dict[str, Any]]:
    """Run the trials on ``executor``, each as soon as its dependencies are done.

    Finished trials (``done.json`` on disk) are skipped. Returns the summaries
    by trial key. A trial that fails stops the submission of new trials; the
    finished ones stay on disk and the error is raised once the running ones end.
    """
    out_dir = str(out_dir)
    by_key = {t.key: t for t in trials}
    summaries: dict[str, dict[str, Any]] = {}
    pending = []
    for t in trials:
        if is_done(out_dir, t.key):
            summaries[t.key] = json.loads((trial_dir(out_dir, t.key) / "done.json").read_text())
        else:
            pending.append(t)
    for t in pending:
        for dep in t.dependencies:
            if dep not in by_key and not is_done(out_dir, dep):
                raise ValueError(f"trial {t.key} needs {dep}, which is neither finished nor planned")
    bar = Progress(sum(t.hours for t in pending), "simulated h", enabled=progress)
    running: dict[cf.Future, TrialSpec] = {}
    error: BaseException | None = None
    while pending or running:
        if error is None:
            for t in list(pending):
                if all(dep in summaries for dep in t.dependencies):
                    running[executor.submit(run_trial, t, out_dir)] = t
                    pending.remove(t)
        if not running:
            break
        finished, _ = cf.wait(list(running), return_when=cf.FIRST_COMPLETED)
        for fut in finished:
            t = running.pop(fut)
            try:
                summaries[t.key] = fut.result()
                bar.advance(t.hours, t.key)
            except BaseException as exc:  # keep what finished; stop submitting
                error = error or exc
    bar.close()
    if error is not None:
        raise error
    if pending:
        raise RuntimeError(f"trials never became ready: {[t.key for t in pending]}")
    return summaries


class _InlineExecutor(cf.Executor):
    """Runs each submitted call at once in this process (workers = 1: easy to debug and profile)."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future:
        fut: cf.Future = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:
            fut.set_exception(exc)
        return fut


class make_executor:
    """Context manager giving the executor trials run on.

    ``scheduler`` (a Dask scheduler address such as ``tcp://127.0.0.1:8786``)
    selects a Dask distributed cluster through its concurrent.futures
    executor; otherwise ``workers`` local processes (1: in this process).
    """

    def __init__(self, workers: int = 1, scheduler: str | None = None) -> None:
        self.workers = check_int("workers", workers, 1)
        self.scheduler = scheduler
        self._client: Any = None
        self._executor: cf.Executor | None = None

    def __enter__(self) -> cf.Executor:
        if self.scheduler:
            try:
                from distributed import Client
            except ImportError as exc:  # pragma: no cover - optional dependency
                raise ValueError("scheduler needs dask[distributed]: pip install 'dask[distributed]'") from exc
            self._client = Client(self.scheduler)
            self._executor = self._client.get_executor(pure=False)
        elif self.workers == 1:
            self._executor = _InlineExecutor()
        else:
            import multiprocessing

            self._executor = cf.ProcessPoolExecutor(
                max_workers=self.workers, mp_context=multiprocessing.get_context("spawn")
            )
        return self._executor

    def __exit__(self, *exc: Any) -> None:
        if self._executor is not None:
            self._executor.shutdown(wait=True)
        if self._client is not None:
            self._client.close()


# --------------------------------------------------------------------------- metrics and figures


def load_curve(out_dir: str | Path, key: str) -> Curve:
    """The learning curve of a finished trial."""
    return read_curve_csv(trial_dir(out_dir, key) / "curve.csv")


def summarise(
    out_dir: str | Path, profile: Profile, trials: Sequence[TrialSpec]
) -> dict[str, Any]:
    """Transfer metrics per trial and, per task and arm, their mean and 95% CI across seeds."""
    per_trial: dict[str, dict[str, float]] = {}
    for t in trials:
        per_trial[t.key] = transfer_metrics(load_curve(out_dir, t.key), profile.windows(t.task))
    arms: dict[str, dict[str, Any]] = {}
    for task in TASKS:
        for arm in ARMS:
            keys = [t.key for t in trials if t.task == task and t.arm == arm]
            if not keys:
                continue
            names = per_trial[keys[0]].keys()
            arms[f"{task}/{arm}"] = {
                "task": task, "arm": arm, "seeds": len(keys),
                **{name: mean_ci([per_trial[k][name] for k in keys]).as_dict() for name in names},
                "reached_threshold": sum(math.isfinite(per_trial[k]["time_to_threshold_h"]) for k in keys),
            }
    return {"profile": profile.name, "windows": {t: asdict(profile.windows(t)) for t in TASKS},
            "arms": arms, "trials": per_trial}


def metrics_table(metrics: TMapping[str, Any]) -> str:
    """The metrics as a markdown table (mean [95% CI] across seeds)."""

    def cell(d: TMapping[str, float], digits: int = 2, n: int | None = None) -> str:
        if d["mean"] is None or not math.isfinite(d["mean"]):
            return "never"
        if n is not None and n < 2:  # one seed: a value, no interval
            return f"{d['mean']:.{digits}f}"
        return f"{d['mean']:.{digits}f} [{d['ci_low']:.{digits}f}, {d['ci_high']:.{digits}f}]"

    thresholds = {t: w["threshold_s"] for t, w in metrics.get("windows", {}).items()}
    lines = [
        "| task | arm | seeds | jump-start (s) | asymptote (s) | time to threshold (h) | AUC (s*h) |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, a in metrics["arms"].items():
        reached = a.get("reached_threshold")
        ttt = cell(a["time_to_threshold_h"], n=reached)
        if reached is not None:
            ttt += f" ({reached}/{a['seeds']} reach {thresholds.get(a['task'], float('nan')):g} s)"
        lines.append(
            f"| {a['task']} | {a['arm']} | {a['seeds']} | {cell(a['jump_start_s'])} | "
            f"{cell(a['asymptote_s'])} | {ttt} | {cell(a['auc_s_h'], 1)} |"
        )
    return "\n".join(lines)


def arm_band(
    out_dir: str | Path, trials: Sequence[TrialSpec], task: str, arm: str, bin_hours: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Binned curves of one arm across seeds: (hours, mean, band low, band high), 95% t-band."""
    from keepaway_lite.curves import binned

    keys = [t.key for t in trials if t.task == task and t.arm == arm]
    hours = max(t.hours for t in trials if t.task == task and t.arm == arm)
    rows = []
    for k in keys:
        x, y = binned(load_curve(out_dir, k), bin_hours, hours)
        rows.append(y)
    runs = np.vstack(rows)
    stats = [mean_ci(runs[:, j]) for j in range(runs.shape[1])]
    mean = np.array([s.mean for s in stats])
    low = np.array([s.low for s in stats])
    high = np.array([s.high for s in stats])
    return x, mean, low, high


FIGURE_TITLES = {"3v2": "Figure 1: 3vs2-keepaway", "4v3": "Figure 2: 4vs3-keepaway", "5v4": "Figure 3: 5vs4-keepaway"}


def plot_task(
    ax: Any, out_dir: str | Path, trials: Sequence[TrialSpec], task: str, bin_hours: float,
    baselines: TMapping[str, float] | None = None,
) -> None:
    """One of the paper's figures on ``ax``: each arm's mean curve with its 95% band, baselines as lines."""
    from keepaway_lite.plots import draw_baselines

    colours = {"scratch": "tab:blue", "reuse": "tab:orange"}
    labels = {"scratch": "learning from scratch", "reuse": "Policy Reuse"}
    for arm in ARMS:
        if not any(t.task == task and t.arm == arm for t in trials):
            continue
        n = sum(1 for t in trials if t.task == task and t.arm == arm)
        x, mean, low, high = arm_band(out_dir, trials, task, arm, bin_hours)
        ax.plot(x, mean, color=colours[arm], label=f"{labels[arm]} ({n} seeds)")
        ax.fill_between(x, low, high, color=colours[arm], alpha=0.25, linewidth=0)
    draw_baselines(ax, baselines)
    ax.set_xlabel("training time (simulated hours)")
    ax.set_ylabel("episode duration (s)")
    ax.set_title(FIGURE_TITLES.get(task, task))
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)


# --------------------------------------------------------------------------- the whole protocol


def reproduce(
    profile: str | Profile = "quick",
    seeds: int | Sequence[int] | None = None,
    workers: int = 1,
    out_dir: str | Path = "results",
    scheduler: str | None = None,
    params: LearnParams = LearnParams(),
    baseline_episodes: int = 300,
    progress: bool = True,
    keep_policies: str = "all",
) -> dict[str, Any]:
    """Run Table 5's protocol (resumable), then write the figures and metrics.

    Writes ``OUT/trials/...``, ``OUT/figure_<task>.png``, ``OUT/metrics.json``
    and ``OUT/metrics.md``; returns the metrics dictionary. With
    ``keep_policies="reused"`` the policy files no later trial reuses (4v3
    scratch, 5v4) are deleted at the end, as for the copy kept in ``data/``.
    """
    check_choice("keep_policies", keep_policies, ("all", "reused"))
    prof = PROFILES[check_choice("profile", profile, tuple(PROFILES))] if isinstance(profile, str) else profile
    if seeds is None:
        seeds = prof.seeds
    seed_list = list(range(check_int("seeds", seeds, 1))) if isinstance(seeds, int) else list(seeds)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    trials = table5_trials(prof, seed_list, params)
    t0 = time.perf_counter()
    with make_executor(workers, scheduler) as executor:
        summaries = run_trials(trials, out, executor, progress=progress)
        baselines = task_baselines(executor, out, params.field_size, baseline_episodes)
    metrics = summarise(out, prof, trials)
    metrics["baselines"] = baselines
    metrics["seeds"] = seed_list
    metrics["profile_spec"] = asdict(prof)
    metrics["params"] = asdict(params)
    metrics["wall_seconds_this_run"] = time.perf_counter() - t0
    metrics["trial_wall_seconds"] = {k: s.get("wall_seconds") for k, s in summaries.items()}
    write_figures(out, prof, trials, baselines)
    (out / "metrics.json").write_text(json.dumps(jsonable(metrics), indent=1, allow_nan=False))
    (out / "metrics.md").write_text(metrics_table(metrics) + "\n")
    if keep_policies == "reused":
        prune_policies(out, trials)
    return metrics


def prune_policies(out: str | Path, trials: Sequence[TrialSpec]) -> list[Path]:
    """Delete the policy files of the trials no other trial reuses; return what was deleted."""
    reused = {d for t in trials for d in t.dependencies}
    gone = []
    for t in trials:
        if t.key in reused:
            continue
        for p in sorted(trial_dir(out, t.key).glob("keeper*.*")):
            p.unlink()
            gone.append(p)
    return gone


def write_figures(out: Path, prof: Profile, trials: Sequence[TrialSpec], baselines: TMapping[str, Any]) -> list[Path]:
    """The paper's Figures 1-3 as PNG files under ``out``."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    paths = []
    for task in TASKS:
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        plot_task(ax, out, trials, task, prof.bin_hours, baselines.get(task))
        path = out / f"figure_{task}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


# --------------------------------------------------------------------------- command line


def jsonable(obj: Any) -> Any:
    """``obj`` with numpy scalars as Python numbers and NaN / infinity as None (strict JSON)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return obj


def _print_result(result: TMapping[str, Any], as_json: bool, text: str) -> None:
    if as_json:
        print(json.dumps(jsonable(result), allow_nan=False))
    else:
        print(text)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from keepaway_lite._config import dataclass_from_args

    params = dataclass_from_args(LearnParams, args, field_size=args.field)
    metrics = reproduce(
        profile=args.profile, seeds=args.seeds, workers=args.workers, out_dir=args.out,
        scheduler=args.scheduler, params=params, baseline_episodes=args.baseline_episodes,
        progress=not args.no_progress, keep_policies=args.keep_policies,
    )
    _print_result(metrics, args.json, metrics_table(metrics) + f"\n\nfigures and metrics in {args.out}/")
    return 0


def _add_reproduce(sub: Any) -> None:
    from keepaway_lite._config import add_dataclass_arguments

    p = sub.add_parser("reproduce", help="the paper's Table 5 protocol: curves, Figures 1-3, metrics")
    p.add_argument("--profile", default="quick", choices=tuple(PROFILES), help="how much to run (default: quick)")
    p.add_argument("--seeds", type=int, default=None, help="seeds per arm (default: the profile's)")
    p.add_argument("--workers", type=int, default=max(1, (os.cpu_count() or 1)), help="local worker processes")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address: run the trials on that cluster")
    p.add_argument("--out", default="results", help="output directory (finished trials there are kept and skipped)")
    p.add_argument("--baseline-episodes", type=int, default=300, help="episodes per baseline policy and task")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--keep-policies", default="all", choices=("all", "reused"),
                   help="'reused': at the end delete the policies no later trial reuses (as in data/)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--field", type=float, default=25.0, help="side of the square play region, m")
    add_dataclass_arguments(p, LearnParams, skip=("field_size",))
    p.set_defaults(func=_cmd_reproduce)


def _cmd_learn(args: argparse.Namespace) -> int:
    from keepaway_lite._config import dataclass_from_args

    params = dataclass_from_args(LearnParams, args, field_size=args.field)
    out = Path(args.out)
    if out.exists() and any(out.iterdir()) and not args.overwrite:
        raise ValueError(f"out directory {out} is not empty; pass --overwrite to replace its files")
    t0 = time.perf_counter()
    outcome = learn(args.task, args.hours, args.seed, params, library_sources=args.reuse)
    save_outcome(outcome, out, args.task, args.seed, overwrite=args.overwrite)
    c = outcome.curve
    windows = MetricWindows(jump_hours=min(1.0, c.hours), final_hours=min(5.0, c.hours))
    result = {
        "task": args.task, "field": args.field, "seed": args.seed, "hours": c.hours, "episodes": len(c),
        "cycles": outcome.cycles, "turnover_fraction": outcome.turnovers / max(1, len(c)),
        "reuse": [str(r) for r in args.reuse], "params": asdict(params),
        "metrics": transfer_metrics(c, windows), "wall_seconds": time.perf_counter() - t0,
        "cycles_per_second": outcome.cycles / max(1e-9, time.perf_counter() - t0),
        "out": str(out),
    }
    m = result["metrics"]
    _print_result(result, args.json,
                  f"{args.task}: {len(c)} episodes, {c.hours:.2f} simulated h; first hour {m['jump_start_s']:.2f} s, "
                  f"last hours {m['asymptote_s']:.2f} s; curve and policies in {out}/")
    return 0


def _add_learn(sub: Any) -> None:
    from keepaway_lite._config import add_dataclass_arguments

    p = sub.add_parser("learn", help="train keepers on one task (from scratch, or reusing policies)")
    p.add_argument("--task", default="3v2", help="NvM: keepers v takers (3v2, 4v3, 5v4)")
    p.add_argument("--field", type=float, default=25.0, help="side of the square play region, m")
    p.add_argument("--hours", type=float, default=30.0, help="simulated training hours")
    p.add_argument("--seed", type=int, default=0, help="seed of every random draw")
    p.add_argument("--out", required=True, help="directory for curve.csv and keeper<i>.npz/.json")
    p.add_argument("--reuse", nargs="*", default=[], metavar="DIR",
                   help="directories of earlier policies (keeper<i>.npz): keeper i reuses its own, mapped by rho")
    p.add_argument("--overwrite", action="store_true", help="replace files already in --out")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    add_dataclass_arguments(p, LearnParams, skip=("field_size",))
    p.set_defaults(func=_cmd_learn)


def register(sub: Any) -> None:
    """Add the ``learn`` and ``reproduce`` commands."""
    _add_learn(sub)
    _add_reproduce(sub)


def _baseline_mean(task: str, field_size: float, policy: str, episodes: int, seed: int) -> float:
    from keepaway_lite.keepaway.calibration import run_baseline

    return run_baseline(task, field_size, policy, episodes, seed).mean_s


def task_baselines(
    executor: cf.Executor, out: Path, field_size: float, episodes: int, seed: int = 0,
    policies: Sequence[str] = ("random", "pass-k2"),
) -> dict[str, dict[str, float]]:
    """Mean episode duration of the baseline policies on each task (cached in ``OUT/baselines.json``)."""
    path = out / "baselines.json"
    key = f"{field_size:g}m/{episodes}ep/seed{seed}"
    cached = json.loads(path.read_text()) if path.is_file() else {}
    if cached.get("key") == key:
        return cached["means"]
    futures = {(t, p): executor.submit(_baseline_mean, t, field_size, p, episodes, seed)
               for t in TASKS for p in policies}
    means = {t: {p: futures[(t, p)].result() for p in policies} for t in TASKS}
    path.write_text(json.dumps({"key": key, "means": means}, indent=1))
    return means
