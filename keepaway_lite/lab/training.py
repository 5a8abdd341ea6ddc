"""One trial of the protocol: a team of keepers learning one task, from scratch,
reusing per-keeper libraries of earlier policies mapped by rho (PRQ-Learning), or
(the transfer arms of :mod:`keepaway_lite.lab.protocol`) starting from weights mapped by
value-function transfer, with or without such a library, or with a library of
each past policy under several candidate mappings."""
from __future__ import annotations

import math
import time
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence
from typing import Mapping as TMapping

import numpy as np

from keepaway_lite._seeds import spawned_seeds
from keepaway_lite._validate import check_choice, check_int, check_range
from keepaway_lite.lab.curves import (
    Checkpoints,
    Curve,
    write_checkpoints_csv,
    write_curve_csv,
)
from keepaway_lite.lab.protocol import (
    ALL_ARMS,
    TASKS,
    LearnParams,
    TransferParams,
    TrialSpec,
)

PROGRESS_SECONDS = 1.0
"""Least wall time between two calls of a ``progress`` callback, seconds."""


def trial_seed_sequence(task: str, arm: str, seed: int) -> np.random.SeedSequence:
    """The root of every random draw of one trial (environment and keepers); ``arm`` is numbered by
    its place in :data:`~keepaway_lite.lab.protocol.ALL_ARMS` (scratch 0 and reuse 1, as before the
    transfer arms were appended)."""
    return np.random.SeedSequence([seed, TASKS.index(task), ALL_ARMS.index(arm)])


_EPISODE_STREAMS = {"train": 1, "eval": 2}


#: Training episodes :func:`learn` hands :meth:`~keepaway_lite.keepaway.env.KeepawayEnv.run_episodes` at
#: a time (fewer when a checkpoint or the end comes first); the same curve for any number.
RUN_EPISODES = 32


def episode_seed(task: str, seed: int, episode: int, stream: str = "train") -> int:
    """The seed the environment is reset from before episode ``episode`` (0, 1, ...) of a trial.

    It depends on the trial's ``seed``, the ``task`` and the episode index only, not
    on the arm: episode k of every arm of (task, seed) starts from the same state
    and draws the same simulator noise until the keepers' choices differ (common
    random numbers), so a difference between arms paired by seed is not blurred
    by different start states. ``stream``: ``"train"`` (the learning episodes) or
    ``"eval"`` (the greedy checkpoints' episodes, another stream: evaluation never
    moves the learning stream). The keepers' own streams stay per arm
    (:func:`trial_seed_sequence`).
    """
    check_int("episode", episode, 0)
    ss = np.random.SeedSequence([seed, zlib.crc32(task.encode())], spawn_key=(_EPISODE_STREAMS[stream], episode))
    return int(ss.generate_state(1, dtype=np.uint64)[0])


def episode_seeds(task: str, seed: int, first: int, count: int, stream: str = "train") -> list[int]:
    """``[episode_seed(task, seed, k, stream) for k in range(first, first + count)]``, the same ints,
    hashed together in one kernel call (:func:`keepaway_lite._seeds.spawned_seeds`) instead of a
    numpy SeedSequence each (about 9 microseconds an episode)."""
    check_int("seed", seed, 0)
    check_int("first", first, 0)
    check_int("count", count, 0)
    check_choice("stream", stream, _EPISODE_STREAMS)
    return spawned_seeds([seed, zlib.crc32(task.encode())], [_EPISODE_STREAMS[stream]], range(first, first + count))


def greedy_team(agents: Sequence[Any]) -> list[Any]:
    """The keepers' greedy policies frozen now (``learner.greedy_policy()``), as agents that only play
    them: no exploration, no learning. For a PRQ keeper that is its new policy."""
    from keepaway_lite.keepaway.policies import PolicyAgent

    return [PolicyAgent(a.learner.greedy_policy()) for a in agents]


def play_episodes(env: Any, agents: Sequence[Any], task: str, seed: int, episodes: int,
                  stream: str = "eval") -> list[float]:
    """Durations (s) of ``episodes`` episodes of ``agents`` on ``env``, episode j reset from
    :func:`episode_seed` ``(task, seed, j, stream)``: any two teams played this way with one
    ``(task, seed)`` meet the same start states and simulator noise (common random numbers)."""
    check_int("episodes", episodes, 0)
    out = []
    for j in range(episodes):
        env.reset(seed=episode_seed(task, seed, j, stream))
        out.append(env.run_episode(agents).seconds)
    return out


def play_greedy(env: Any, agents: Sequence[Any], task: str, seed: int, episodes: int) -> list[float]:
    """Durations (s) of ``episodes`` episodes of the keepers' greedy policies frozen now
    (:func:`greedy_team`) on ``env``, on the ``"eval"`` stream of :func:`play_episodes`: the same
    start states at every checkpoint and in every arm of (task, seed)."""
    return play_episodes(env, greedy_team(agents), task, seed, episodes, "eval")


SOURCE_GAIN_EPISODES = 100
"""Episodes of the source team's greedy play that measure each keeper's source gain (:func:`source_gains`)."""


class _ReturnMeter:
    """A frozen policy as a keeper that adds up its return: the sum over its decisions of each
    reward discounted by gamma per decision (as :class:`~keepaway_lite.reuse.LearningAgent`)."""

    def __init__(self, policy: Any, gamma: float) -> None:
        self.policy, self.gamma = policy, gamma
        self.returns: list[float] = []
        self._ret = self._discount = 0.0

    def start(self, state: np.ndarray) -> int:
        self._ret, self._discount = 0.0, 1.0
        return int(self.policy(state))

    def step(self, reward: float, state: np.ndarray) -> int:
        self._ret += self._discount * float(reward)
        self._discount *= self.gamma
        return int(self.policy(state))

    def end(self, reward: float, state: np.ndarray | None = None) -> None:
        self._ret += self._discount * float(reward)
        self.returns.append(self._ret)


def source_gains(source: str | Path, seed: int, gamma: float = 1.0, field_size: float = 25.0,
                 episodes: int = SOURCE_GAIN_EPISODES) -> list[float]:
    """Each keeper's gain in the task the policies of folder ``source`` were learned on: keeper i's
    mean return per episode (over its own decisions, as PRQ's W counts it) when the whole source team
    plays its saved greedy policies for ``episodes`` episodes, on the ``"eval"`` stream of
    (source task, ``seed``) (:func:`play_episodes`: the start states of that trial's greedy
    checkpoints). A keeper that never decided scores 0. Index i - 1 holds keeper i's."""
    from keepaway_lite.keepaway.config import KeepawayConfig
    from keepaway_lite.keepaway.env import KeepawayEnv
    from keepaway_lite.lab.protocol import reuse_folder_keepers
    from keepaway_lite.policy_files import (
        keeper_policy_path,
        load_policy,
        read_policy_metadata,
    )

    check_int("episodes", episodes, 1)
    keepers = reuse_folder_keepers(source, 64)
    task = read_policy_metadata(keeper_policy_path(source, 1)).get("task")
    if task not in TASKS:
        raise ValueError(f"source folder {source}: keeper 1's policy names task {task!r}, not one of {', '.join(TASKS)}")
    cfg = KeepawayConfig.for_task(task, field_size)
    if len(keepers) != cfg.n_keepers:
        raise ValueError(f"source folder {source} holds {len(keepers)} keepers' policies; its task {task} "
                         f"has {cfg.n_keepers}")
    team = [_ReturnMeter(load_policy(keeper_policy_path(source, k), keeper=k), gamma) for k in keepers]
    play_episodes(KeepawayEnv(cfg), team, task, seed, episodes, "eval")
    return [float(np.mean(m.returns)) if m.returns else 0.0 for m in team]


def library_origins(n_keepers: int, sources: Sequence[str | Path], kinds: Sequence[str] | None = None) -> list[list[int]]:
    """For each keeper, the index in ``sources`` of each entry of the library :func:`load_libraries`
    builds from the same arguments, in its order."""
    from keepaway_lite.lab.protocol import reuse_folder_keepers

    origins: list[list[int]] = [[] for _ in range(n_keepers)]
    for s, src in enumerate(sources):
        for keeper in reuse_folder_keepers(src, n_keepers):
            origins[keeper - 1].extend([s] * (1 if kinds is None else len(kinds)))
    return origins


def team_choice(agents: Sequence[Any], origins: Sequence[Sequence[int]], n_sources: int, params: LearnParams,
                rng: np.random.Generator, names: Sequence[str]) -> Any:
    """The :class:`~keepaway_lite.reuse.TeamChoice` of ``prq_choice = "team"``: the team's past policy j
    is source j's (one per source folder, in order); a keeper's own choice for it is its library
    entry from that source (``origins``, :func:`library_origins`), 0 if it has none."""
    from keepaway_lite.reuse import PRQAgent, TeamChoice

    members, entries = [], []
    for agent, orig in zip(agents, origins):
        if isinstance(agent, PRQAgent):
            if len(orig) != len(set(orig)):
                raise ValueError("prq_choice 'team' needs at most one library entry per source folder for each "
                                 "keeper, and candidate mappings give several: use prq_choice 'keeper' with them")
            members.append(agent)
            entries.append([orig.index(s) + 1 if s in orig else 0 for s in range(n_sources)])
    return TeamChoice(members, entries, rng, tau0=params.tau0, tau_step=params.tau_step, p_min=params.p_min,
                      warmup=params.warmup, gain=params.gain, names=names)


def scratch_strategy(params: LearnParams) -> Any:
    """Exploration when learning from scratch.

    ``"paper"``: the probability of acting greedily (the paper's epsilon) is
    ``min(1, greedy_step * k)`` in the keeper's k-th episode (k = 0, 1, ...);
    ``"epsilon"``: the framework's fixed epsilon-greedy, P(greedy) = 1 - epsilon.
    """
    from keepaway_lite.learners import ConstantSchedule, LinearSchedule
    from keepaway_lite.reuse import EpsilonGreedy

    if params.exploration == "paper":
        return EpsilonGreedy(LinearSchedule(0.0, params.greedy_step))
    return EpsilonGreedy(ConstantSchedule(1.0 - params.epsilon))


def transferred_strategy(params: LearnParams, exploration: str) -> Any:
    """Exploration of a keeper that starts from transferred weights and has no library.

    ``"schedule"``: the scratch arm's (:func:`scratch_strategy`), so value transfer and
    scratch differ only in the initial weights; ``"epsilon"``: a fixed epsilon-greedy with
    P(random action) = ``params.epsilon`` from the first episode (Taylor et al.'s learner),
    which lets the transferred weights act at once.
    """
    from keepaway_lite.lab.protocol import TRANSFERRED_EXPLORATION
    from keepaway_lite.learners import ConstantSchedule
    from keepaway_lite.reuse import EpsilonGreedy

    check_choice("exploration", exploration, TRANSFERRED_EXPLORATION)
    if exploration == "schedule":
        return scratch_strategy(params)
    return EpsilonGreedy(ConstantSchedule(1.0 - params.epsilon))


def make_keepers(
    env: Any, params: LearnParams, libraries: Sequence[Sequence[Any]], rngs: Sequence[np.random.Generator],
    learners: Sequence[Any] | None = None, strategies: Sequence[Any | None] | None = None,
    initial_gains: Sequence[Sequence[float]] | None = None,
) -> list[Any]:
    """One learning agent per keeper: PRQ-Learning over its library, or from scratch if it has none.

    ``learners`` (optional): keeper i learns with ``learners[i]`` (e.g. weights from value
    transfer) instead of a fresh reference learner; ``strategies`` (optional): a keeper
    with no library explores with ``strategies[i]`` when it is not None, else
    :func:`scratch_strategy`; ``initial_gains`` (optional): keeper i's PRQ gains of its
    library policies start at ``initial_gains[i]`` (:class:`~keepaway_lite.reuse.PRQAgent`).
    """
    from keepaway_lite.reuse import LearningAgent, PRQAgent
    from keepaway_lite.sarsa import SarsaLambda

    if learners is not None and len(learners) != len(rngs):
        raise ValueError(f"learners must have one learner per keeper ({len(rngs)}), got {len(learners)}")
    sarsa = params.sarsa()
    step_seconds = env.config.cycle_seconds if params.psi_clock == "cycle" else None
    agents = []
    for i, rng in enumerate(rngs):
        learner = learners[i] if learners is not None else SarsaLambda.for_env(env, sarsa)
        lib = list(libraries[i]) if i < len(libraries) else []
        if lib:
            agents.append(PRQAgent(learner, lib, rng, psi=params.psi, v=params.v, tau0=params.tau0,
                                   tau_step=params.tau_step, step_seconds=step_seconds, p_min=params.p_min,
                                   warmup=params.warmup, gain=params.gain, tau_clock=params.tau_clock,
                                   psi_episode=params.psi_clock == "episode",
                                   initial_gains=None if initial_gains is None else initial_gains[i]))
        else:
            own = strategies[i] if strategies is not None and i < len(strategies) else None
            agents.append(LearningAgent(learner, own if own is not None else scratch_strategy(params), rng))
    return agents


def load_libraries(
    target_domain: Any, n_keepers: int, sources: Sequence[str | Path], rng: np.random.Generator,
    kinds: Sequence[str] | None = None,
) -> list[list[Any]]:
    """Per-keeper libraries: keeper i gets, from each source directory that has a policy for
    keeper i, that policy mapped into ``target_domain`` by rho (:func:`keepaway_mapping`), or,
    when ``kinds`` is given, that policy under each candidate mapping of ``kinds``
    (:func:`~keepaway_lite.mapping.candidate_library`: one entry per mapping, named
    ``rho[<kind>](<source domain>)``).

    Each source must exist and hold keepers 1..m's policies
    (:func:`~keepaway_lite.lab.protocol.reuse_folder_keepers`, else ValueError naming it);
    only keepers above m (who did not play that task) get nothing from it.
    """
    from keepaway_lite.lab.protocol import reuse_folder_keepers
    from keepaway_lite.mapping import candidate_library, keepaway_mapping
    from keepaway_lite.policy_files import keeper_policy_path, load_policy

    libraries: list[list[Any]] = [[] for _ in range(n_keepers)]
    for src in sources:
        for keeper in reuse_folder_keepers(src, n_keepers):
            i = keeper - 1
            path = keeper_policy_path(src, keeper)
            policy = load_policy(path, keeper=keeper, rng=rng)
            if kinds is None:
                libraries[i].append(keepaway_mapping(policy.domain, target_domain).apply(policy))
            else:
                libraries[i].extend(candidate_library([policy], target_domain, kinds))
    return libraries


@dataclass
class LearnOutcome:
    """What :func:`learn` returns: the curve, the environment and the keepers' agents."""

    curve: Curve
    env: Any
    agents: list[Any]
    cycles: int
    turnovers: int
    checkpoints: Checkpoints | None = None
    """Greedy checkpoints (None when none were asked for)."""
    checkpoint_seconds: float = 0.0
    """Wall time spent playing the checkpoints, seconds."""
    checkpoint_cycles: int = 0
    """Simulator cycles of the checkpoint episodes (not counted in ``cycles``)."""
    value_sources: list[Path | None] | None = None
    """Value-transfer arms: per keeper, the policy file its initial weights came from (None: none)."""
    team: Any = None
    """``prq_choice = "team"``: the team's :class:`~keepaway_lite.reuse.TeamChoice` (None: each keeper chose)."""
    source_gains: list[list[float]] | None = None
    """``gain_start = "source"``: per source folder, each of its keepers' gain there (:func:`source_gains`)."""


def learn(
    task: str, hours: float, seed: int, params: LearnParams = LearnParams(),
    library_sources: Sequence[str | Path] = (), arm: str | None = None,
    *, eval_every_hours: float = 0.0, eval_episodes: int = 0,
    progress: Callable[[float], None] | None = None, transfer: TransferParams | None = None,
) -> LearnOutcome:
    """Train one team of keepers on ``task`` for ``hours`` simulated hours.

    Keepers whose library (from ``library_sources``) is not empty learn with
    PRQ-Learning; the others learn from scratch. Training time is the sum of
    the episode durations; the last episode may run past ``hours``.

    The transfer arms (``arm`` in :data:`~keepaway_lite.lab.protocol.TRANSFER_ARMS`, settings
    ``transfer``, default :class:`~keepaway_lite.lab.protocol.TransferParams` for that arm):
    ``"value"``: every keeper's learner starts from its source policy's weights mapped by
    rho_CMAC (:func:`keepaway_lite.value_transfer.value_transfer_learners`, the last of
    ``library_sources`` that has the keeper), no library, exploring per
    :func:`transferred_strategy`; ``"combined"``: those learners and PRQ over the libraries of
    ``library_sources``; ``"candidates"``: PRQ over libraries of each past policy under the
    candidate mappings ``transfer.candidates``.

    Random streams: before training episode k the environment is reset from
    :func:`episode_seed` ``(task, seed, k)``, shared by the arms (common random
    numbers); each keeper draws from its own stream, spawned from
    :func:`trial_seed_sequence` (per arm). One seed gives the same curve bit for bit.

    Greedy checkpoints (when ``eval_every_hours`` > 0 and ``eval_episodes`` > 0): at
    0 h and at the end of the first training episode that reaches each multiple of
    ``eval_every_hours`` (up to ``hours``), the keepers' greedy policies are frozen
    and played for ``eval_episodes`` episodes (:func:`play_greedy`) on an
    environment of their own; they do not count as training time and change
    nothing in the training (same curve with or without them).

    PRQ's readings (``params``): ``gain_start = "source"`` starts keeper i's W of each library
    policy at keeper i's gain in that policy's source task (:func:`source_gains`, one greedy
    play of each source team, counted as one return); ``prq_choice = "team"`` makes one choice per
    episode for the whole team (:func:`team_choice`, its own stream spawned after the others).

    ``progress``, if given, is called with the simulated training hours done so
    far, at most about once per second of wall time (:data:`PROGRESS_SECONDS`)
    and once more at the end with the total. It must not touch the random streams.
    """
    from keepaway_lite.keepaway.config import KeepawayConfig
    from keepaway_lite.keepaway.env import KeepawayEnv
    from keepaway_lite.lab.protocol import canonical_task

    task = canonical_task(task)  # "3vs2" is "3v2": the task seeds every stream below
    check_range("hours", hours, 0.0, None, low_open=True, finite=True)
    check_range("eval_every_hours", eval_every_hours, 0.0, None)
    check_int("eval_episodes", eval_episodes, 0)
    arm = arm or ("reuse" if library_sources else "scratch")
    cfg = KeepawayConfig.for_task(task, params.field_size)
    root = trial_seed_sequence(task, arm, seed) if task in TASKS and arm in ALL_ARMS else np.random.SeedSequence(seed)
    env_ss, lib_ss, *keeper_ss = root.spawn(2 + cfg.n_keepers)
    env = KeepawayEnv(cfg, seed=int(env_ss.generate_state(1)[0]))
    rngs = [np.random.default_rng(s) for s in keeper_ss]
    vt_paths: list[Path | None] | None = None
    kinds = (transfer or TransferParams()).for_arm(arm).candidates if arm == "candidates" else None
    gains_of_sources = initial = None
    if params.gain_start == "source" and library_sources and arm != "value":
        gains_of_sources = [source_gains(src, seed, params.gamma, params.field_size) for src in library_sources]
        initial = [[gains_of_sources[s][i] for s in orig]
                   for i, orig in enumerate(library_origins(cfg.n_keepers, library_sources, kinds))]
    if arm in ("value", "combined", "candidates"):
        tp = (transfer or TransferParams()).for_arm(arm)
        lib_rng = np.random.default_rng(lib_ss)
        libraries = load_libraries(env.domain, cfg.n_keepers, library_sources, lib_rng, kinds) \
            if arm != "value" else []
        learners = strategies = None
        if arm != "candidates":
            from keepaway_lite.value_transfer import value_transfer_learners

            vp = tp.value_params()
            learners, vt_paths = value_transfer_learners(env.domain, cfg.n_keepers, library_sources,
                                                         params.sarsa(), vp)
            strategies = [transferred_strategy(params, tp.exploration or "schedule")
                          if p is not None or vp.no_source == "copy" else None for p in vt_paths]
        agents = make_keepers(env, params, libraries, rngs, learners, strategies, initial)
    else:
        libraries = load_libraries(env.domain, cfg.n_keepers, library_sources, np.random.default_rng(lib_ss))
        agents = make_keepers(env, params, libraries, rngs, initial_gains=initial)
    team = None
    if params.prq_choice == "team" and any(libraries):
        (team_ss,) = root.spawn(1)  # a stream of its own, after the others: theirs are unchanged
        team = team_choice(agents, library_origins(cfg.n_keepers, library_sources, kinds), len(library_sources), params,
                           np.random.default_rng(team_ss), [Path(src).name for src in library_sources])
    limit = hours * 3600.0
    durations: list[float] = []
    total = 0.0
    cycles = turnovers = 0
    checkpointing = eval_every_hours > 0 and eval_episodes > 0
    eval_env = KeepawayEnv(cfg) if checkpointing else None
    ck_hours: list[float] = []
    ck_durations: list[list[float]] = []
    ck_wall = 0.0
    ck_cycles = 0
    next_ck = 0  # index of the next checkpoint: at next_ck * eval_every_hours

    def checkpoint() -> None:
        nonlocal ck_wall, ck_cycles, next_ck
        t0 = time.perf_counter()
        ck_hours.append(total / 3600.0)
        ck_durations.append(play_greedy(eval_env, agents, task, seed, eval_episodes))
        ck_cycles += int(round(sum(ck_durations[-1]) / cfg.cycle_seconds))
        ck_wall += time.perf_counter() - t0
        next_ck = int(math.floor(total / 3600.0 / eval_every_hours + 1e-9)) + 1

    if checkpointing:
        checkpoint()
    last_report = time.monotonic()
    k = 0
    while total < limit:
        ck_due = checkpointing and next_ck * eval_every_hours <= hours + 1e-9
        ck_at = next_ck * eval_every_hours * 3600.0 - 1e-6  # the next checkpoint, once training time reaches it
        if team is None:  # a run of episodes, up to the next checkpoint or the end (env.run_episodes)
            stop = min(limit, ck_at) if ck_due else limit
            logs = env.run_episodes(agents, episode_seeds(task, seed, k, RUN_EPISODES),
                                    elapsed=total, stop_at=stop)
        else:  # the team chooses between episodes
            env.reset(seed=episode_seed(task, seed, k))
            team.before_episode()
            logs = [env.run_episode(agents)]
            team.after_episode()
        for log in logs:
            k += 1
            durations.append(log.seconds)
            total += log.seconds
            cycles += log.cycles
            turnovers += log.ended_by == "turnover"
        if ck_due and total >= ck_at:
            checkpoint()
        if progress is not None and time.monotonic() - last_report >= PROGRESS_SECONDS:
            progress(total / 3600.0)
            last_report = time.monotonic()
    if progress is not None:
        progress(total / 3600.0)
    if team is not None:  # the keepers choose for themselves again (their history keeps the team's choices)
        team.release()
    checkpoints = Checkpoints.from_episodes(ck_hours, ck_durations) if checkpointing else None
    return LearnOutcome(Curve.from_durations(durations), env, agents, cycles, turnovers,
                        checkpoints, ck_wall, ck_cycles, vt_paths, team, gains_of_sources)


def save_outcome(outcome: LearnOutcome, directory: Path, task: str, seed: int, overwrite: bool = False) -> None:
    """Write ``curve.csv``, each keeper's greedy policy and the PRQ choice histories into ``directory``."""
    from keepaway_lite.policy_files import keeper_policy_path, save_policy

    directory.mkdir(parents=True, exist_ok=True)
    write_curve_csv(outcome.curve, directory / "curve.csv")
    if outcome.checkpoints is not None:
        write_checkpoints_csv(outcome.checkpoints, directory / "checkpoints.csv")
    for i, agent in enumerate(outcome.agents):
        save_policy(agent.learner.greedy_policy(), keeper_policy_path(directory, i + 1), task=task,
                    keeper=i + 1, seed=seed, training_hours=outcome.curve.hours, overwrite=overwrite)
        if hasattr(agent, "history_arrays"):
            h = agent.history_arrays()
            np.savez_compressed(directory / f"prq_keeper{i + 1}.npz", chosen=h["chosen"].astype(np.int8),
                                probabilities=h["probabilities"].astype(np.float32),
                                w=h["w"].astype(np.float32), names=np.array(agent.names))
    if outcome.team is not None:
        h = outcome.team.history_arrays()
        np.savez_compressed(directory / "prq_team.npz", chosen=h["chosen"].astype(np.int8),
                            probabilities=h["probabilities"].astype(np.float32), w=h["w"].astype(np.float32),
                            ret=h["ret"].astype(np.float32), names=np.array(outcome.team.names))


def learn_trial(
    spec: TrialSpec, directory: Path, libraries: TMapping[str, Path],
    *, progress: Callable[[float], None] | None = None,
) -> dict[str, Any]:
    """Run one trial of the protocol into ``directory``; return its summary numbers.

    ``progress``: as in :func:`learn` (simulated hours done so far, about once a second).
    """
    sources = [libraries[d] for d in spec.dependencies]
    outcome = learn(spec.task, spec.hours, spec.seed, spec.params,
                    library_sources=sources, arm=spec.arm,
                    eval_every_hours=spec.eval_every_hours, eval_episodes=spec.eval_episodes,
                    progress=progress, transfer=spec.transfer)
    save_outcome(outcome, directory, spec.task, spec.seed)
    reusers = [i + 1 for i, a in enumerate(outcome.agents) if hasattr(a, "history_arrays")]
    summary = {"episodes": len(outcome.curve), "hours": outcome.curve.hours, "cycles": outcome.cycles,
               "turnover_fraction": outcome.turnovers / max(1, len(outcome.curve)),
               "reusing_keepers": reusers,
               "checkpoints": 0 if outcome.checkpoints is None else len(outcome.checkpoints),
               "checkpoint_wall_seconds": outcome.checkpoint_seconds, "checkpoint_cycles": outcome.checkpoint_cycles}
    if outcome.source_gains is not None:  # gain_start "source": where each library policy's W started
        summary["source_gains"] = {dep: g for dep, g in zip(spec.dependencies, outcome.source_gains)}
    if outcome.team is not None:
        summary["team_choices"] = dict(zip(outcome.team.names, map(int, outcome.team.counts)))
    if outcome.value_sources is not None:  # which trial's keeper each keeper's initial weights came from
        where = {Path(src).resolve(): dep for dep, src in zip(spec.dependencies, sources)}
        summary["value_transfer_sources"] = {
            f"keeper{i + 1}": None if p is None else f"{where.get(Path(p).parent.resolve(), Path(p).parent.name)}/{Path(p).name}"
            for i, p in enumerate(outcome.value_sources)}
    return summary
