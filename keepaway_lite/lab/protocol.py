"""The paper's Table 5 protocol as data: tasks, arms, what each reuse arm draws on,
the learners' parameters, the profiles (hours per task) and the trial specs.

Table 5 of the paper, as trials (one trial = one arm of one task for one seed):

- ``3v2/scratch``: 3 keepers learn from scratch;
- ``4v3/scratch`` and ``4v3/reuse``: in the reuse arm keepers 1-3 reuse their
  own 3v2 policies (mapped by rho) and keeper 4 learns from scratch;
- ``5v4/scratch`` and ``5v4/reuse``: keepers 1-3 reuse their 3v2 and 4v3
  (reuse arm) policies, keeper 4 its 4v3 policy, keeper 5 learns from scratch.

Beyond the paper (issue 11), three arms of the same protocol, same seeds, hours and
metrics (:data:`TRANSFER_ARMS`, settings in :class:`TransferParams`):

- ``value``: value-function transfer (Taylor, Stone & Liu's TVITM,
  :mod:`keepaway_lite.value_transfer`): each keeper's CMAC weights start as its
  source policy's weights mapped by chi, then Sarsa(lambda) learns as in the scratch
  arm; no library;
- ``combined``: the same initial weights *and* PRQ-Learning over the Policy Reuse
  arm's library of mapped past policies;
- ``candidates``: PRQ-Learning whose library holds each past policy under several
  candidate mappings (:func:`keepaway_lite.mapping.candidate_library`), so PRQ
  chooses the mapping too.

Each of them draws on its own arm's earlier trial, as the reuse arm does
(:data:`ARM_SOURCES`): the chain 3v2 -> 4v3 -> 5v4 of Taylor et al. and of the
paper, where what a method produced on 4v3 is what it carries to 5v4 (5v4
``value`` starts from the 4v3 ``value`` trial's weights, not from 4v3 scratch's).
All start from the one 3v2 scratch trial of their seed.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence
from typing import Mapping as TMapping

from keepaway_lite._validate import check_choice, check_int, check_range
from keepaway_lite.lab.curves import MetricWindows
from keepaway_lite.mapping import CANDIDATE_KINDS, DEFAULT_CANDIDATES
from keepaway_lite.reuse import PRQParams
from keepaway_lite.sarsa import SarsaParams
from keepaway_lite.value_transfer import ValueTransferParams

#: The tasks of the paper, in the order they are learned.
TASKS: tuple[str, ...] = ("3v2", "4v3", "5v4")
ARMS: tuple[str, ...] = ("scratch", "reuse")

#: Which earlier trials each reuse arm draws its per-keeper libraries from (Table 5).
REUSE_SOURCES: dict[str, tuple[tuple[str, str], ...]] = {
    "4v3": (("3v2", "scratch"),),
    "5v4": (("3v2", "scratch"), ("4v3", "reuse")),
}

#: The arms beyond the paper's (issue 11): value transfer, value transfer + PRQ, PRQ over candidate mappings.
TRANSFER_ARMS: tuple[str, ...] = ("value", "combined", "candidates")
#: Every arm, in the order :func:`table5_trials` lists them (the paper's two first).
ALL_ARMS: tuple[str, ...] = ARMS + TRANSFER_ARMS

#: Per arm and task, the earlier trials (task, arm) of the same seed the arm draws on.
#: ``value``: keeper i's weights come from the last source that has a keeper i
#: (:func:`keepaway_lite.value_transfer.keeper_sources`); ``combined``: the weights
#: from the last source, the library from all; ``candidates``: the library from all.
ARM_SOURCES: dict[str, dict[str, tuple[tuple[str, str], ...]]] = {
    "reuse": REUSE_SOURCES,
    "value": {"4v3": (("3v2", "scratch"),), "5v4": (("4v3", "value"),)},
    "combined": {"4v3": (("3v2", "scratch"),), "5v4": (("3v2", "scratch"), ("4v3", "combined"))},
    "candidates": {"4v3": (("3v2", "scratch"),), "5v4": (("3v2", "scratch"), ("4v3", "candidates"))},
}

TRANSFERRED_EXPLORATION: tuple[str, ...] = ("schedule", "epsilon")
"""Choices of :attr:`TransferParams.exploration`."""


# --------------------------------------------------------------------------- parameters


PSI_CLOCKS = ("decision", "cycle", "episode")
"""Choices of :attr:`LearnParams.psi_clock`."""
GAIN_STARTS = ("zero", "source")
"""Choices of :attr:`LearnParams.gain_start`."""
PRQ_CHOICES = ("keeper", "team")
"""Choices of :attr:`LearnParams.prq_choice`."""

P_MIN_MAX = 1.0 / (1 + max(len(v) for v in REUSE_SOURCES.values()))
"""Largest :attr:`LearnParams.p_min`: 1 / (choices of Table 5's largest library, 5v4: two past + the new)."""


ADDED_PARAMS: dict[str, Any] = {"tau0": 0.0, "tau_clock": "episode", "warmup": 0, "gain": "mean",
                                 "gain_start": "zero", "prq_choice": "keeper"}
""":class:`LearnParams` fields added after trials were stored (0.4's PRQ readings), with the value
every trial made before them had: a stored spec without the field means that value
(:func:`~keepaway_lite.lab.provenance.spec_differences`)."""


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
    tau0: float = field(default=PRQParams.tau0, metadata={"help": "PRQ: tau at the first episode (the paper: 0)"})
    tau_clock: str = field(
        default=PRQParams.tau_clock,
        metadata={"help": "PRQ: tau grows by tau_step per 'episode' (the paper) or per keeper 'decision'"},
    )
    warmup: int = field(
        default=PRQParams.warmup,
        metadata={"help": "PRQ: episodes each choice is played (least played first) before the softmax (the paper: 0)"},
    )
    gain: str = field(
        default=PRQParams.gain,
        metadata={"help": "PRQ: W_j as the 'mean' of its returns (the kit's reading) or its 'last' return"},
    )
    gain_start: str = field(
        default="zero",
        metadata={"help": "PRQ: every W starts at 0 ('zero', Table 2) or each past policy's at its gain in its "
                          "source task ('source': the source team's greedy play, counted as one return)"},
    )
    prq_choice: str = field(
        default="keeper",
        metadata={"help": "PRQ: each 'keeper' chooses its policy (the kit's reading) or the 'team' makes one "
                          "choice per episode with shared gains"},
    )
    p_min: float = field(
        default=PRQParams.p_min,
        metadata={"help": "PRQ: floor on each choice's probability, in [0, 1/3] (not in the paper: 0)"},
    )
    psi_clock: str = field(
        default="decision",
        metadata={"help": "pi-reuse's step h: 'decision' (the keeper's decisions, Table 1 as written), "
                          "'cycle' (simulator cycles since the keeper's first decision) or 'episode' (the "
                          "keeper's episodes, psi constant within one: the paper's text)"},
    )
    field_size: float = field(default=25.0, metadata={"help": "side of the square play region, metres"})

    def __post_init__(self) -> None:
        self.sarsa()
        PRQParams(psi=self.psi, v=self.v, tau0=self.tau0, tau_step=self.tau_step, p_min=self.p_min,
                  warmup=self.warmup, gain=self.gain, tau_clock=self.tau_clock)
        check_choice("exploration", self.exploration, ("paper", "epsilon"))
        check_choice("psi_clock", self.psi_clock, PSI_CLOCKS)
        check_choice("gain_start", self.gain_start, GAIN_STARTS)
        check_choice("prq_choice", self.prq_choice, PRQ_CHOICES)
        if self.prq_choice == "team" and self.tau_clock != "episode":
            raise ValueError("prq_choice 'team' grows tau once per team episode: give tau_clock 'episode', "
                             f"got {self.tau_clock!r}")
        if self.prq_choice == "team" and self.gain_start != "zero":
            raise ValueError("gain_start 'source' starts each keeper's own gains; with prq_choice 'team' give "
                             f"gain_start 'zero', got {self.gain_start!r}")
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
    eval_every_hours: float = 0.0
    """Greedy checkpoints: every this many simulated training hours (and at 0) the keepers'
    greedy policies are frozen and played for ``eval_episodes`` episodes (0: none)."""
    eval_episodes: int = 0
    """Episodes per greedy checkpoint."""

    def __post_init__(self) -> None:
        if not self.hours:
            raise ValueError("hours must give the training hours of at least one task, got none")
        for task, h in self.hours:
            check_range(f"hours of {task}", h, 0.0, None, low_open=True, finite=True)
        check_int("seeds", self.seeds, 1)
        for name in ("bin_hours", "jump_hours", "final_hours"):
            check_range(name, getattr(self, name), 0.0, None, low_open=True, finite=True)
        shortest = min(h for _, h in self.hours)
        # a window must fit in every curve: time to threshold is a mean over the preceding bin
        check_range("bin_hours", self.bin_hours, 0.0, shortest, low_open=True)
        check_range("eval_every_hours", self.eval_every_hours, 0.0, None, finite=True)
        check_int("eval_episodes", self.eval_episodes, 0)

    @classmethod
    def from_dict(cls, d: TMapping[str, Any]) -> "Profile":
        """The profile recorded in a ``metrics.json`` (``metrics["profile_spec"]``)."""
        tup = lambda pairs: tuple((str(k), float(v)) for k, v in pairs)  # noqa: E731
        return cls(name=str(d["name"]), hours=tup(d["hours"]), seeds=int(d["seeds"]),
                   bin_hours=float(d["bin_hours"]), jump_hours=float(d["jump_hours"]),
                   final_hours=float(d["final_hours"]), thresholds=tup(d["thresholds"]),
                   eval_every_hours=float(d.get("eval_every_hours", 0.0)),
                   eval_episodes=int(d.get("eval_episodes", 0)))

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
        eval_every_hours=1.0, eval_episodes=20,
    ),
    # The paper's hours (3v2 30 h, 4v3 50 h, 5v4 30 h) with 5 seeds per arm.
    "paper": Profile(
        name="paper", hours=(("3v2", 30.0), ("4v3", 50.0), ("5v4", 30.0)), seeds=5,
        bin_hours=1.0, jump_hours=1.0, final_hours=5.0,
        thresholds=(("3v2", 15.0), ("4v3", 9.0), ("5v4", 8.0)),
        eval_every_hours=2.0, eval_episodes=25,
    ),
    # A few minutes of simulated play per trial: for tests and CI.
    "smoke": Profile(
        name="smoke", hours=(("3v2", 0.05), ("4v3", 0.05), ("5v4", 0.05)), seeds=2,
        bin_hours=0.01, jump_hours=0.01, final_hours=0.02,
        thresholds=(("3v2", 8.0), ("4v3", 6.0), ("5v4", 6.0)),
        eval_every_hours=0.02, eval_episodes=3,
    ),
}


@dataclass(frozen=True)
class TransferParams:
    """The settings of the transfer arms (:data:`TRANSFER_ARMS`); a field an arm does not use is None.

    Build the one a trial carries with :meth:`for_arm`: ``value`` and ``combined``
    use ``fill``, ``no_source``, ``donor`` (how rho_CMAC initialises the weights,
    :class:`~keepaway_lite.value_transfer.ValueTransferParams`) and ``exploration``;
    ``candidates`` uses ``candidates``. Each choice is UNCONFIRMED against Taylor et al.
    """

    fill: str | None = field(default="copy", metadata={"help": "value transfer: tiles unvisited in the "
                                                                 "source keep 0 ('copy') or the mean ('mean')"})
    no_source: str | None = field(default="zero", metadata={"help": "value transfer: a keeper with no source "
                                                                      "starts from 0 ('zero') or a donor ('copy')"})
    donor: int | None = field(default=1, metadata={"help": "value transfer: the keeper no_source='copy' copies"})
    exploration: str | None = field(
        default="schedule",
        metadata={"help": "value transfer: how a keeper with transferred weights explores: 'schedule' (the scratch "
                          "arm's, LearnParams.exploration) or 'epsilon' (fixed LearnParams.epsilon, as Taylor et al.)"},
    )
    candidates: tuple[str, ...] | None = field(
        default=DEFAULT_CANDIDATES,
        metadata={"help": "candidates arm: the candidate mappings of each past policy in a library"},
    )

    def __post_init__(self) -> None:
        if self.fill is not None or self.no_source is not None or self.donor is not None:
            self.value_params()  # validates fill, no_source and donor
        if self.exploration is not None:
            check_choice("exploration", self.exploration, TRANSFERRED_EXPLORATION)
        if self.candidates is not None:
            kinds = tuple(self.candidates)
            object.__setattr__(self, "candidates", kinds)
            if not kinds:
                raise ValueError("candidates must name at least one candidate mapping, got none")
            for k in kinds:
                check_choice("candidates", k, CANDIDATE_KINDS)
            if len(set(kinds)) != len(kinds):
                raise ValueError(f"candidates must be distinct, got {list(kinds)}")

    def value_params(self) -> ValueTransferParams:
        """The :class:`~keepaway_lite.value_transfer.ValueTransferParams` of ``fill``, ``no_source``, ``donor``."""
        if self.fill is None or self.no_source is None or self.donor is None:
            raise ValueError("value transfer needs fill, no_source and donor, got "
                             f"{self.fill!r}, {self.no_source!r}, {self.donor!r}")
        return ValueTransferParams(fill=self.fill, no_source=self.no_source, donor=self.donor)

    def for_arm(self, arm: str) -> "TransferParams":
        """The part of these settings ``arm`` uses (the others None): what a trial of that arm records."""
        check_choice("arm", arm, TRANSFER_ARMS)
        if arm == "candidates":
            if self.candidates is None:
                raise ValueError("the candidates arm needs candidates, got None")
            return TransferParams(None, None, None, None, self.candidates)
        self.value_params()
        if self.exploration is None:
            raise ValueError(f"the {arm} arm needs exploration, got None")
        return TransferParams(self.fill, self.no_source, self.donor, self.exploration, None)


@dataclass(frozen=True)
class TrialSpec:
    """One arm of one task for one seed.

    ``transfer`` holds the settings of a transfer arm (:data:`TRANSFER_ARMS`), reduced to
    what the arm uses (:meth:`TransferParams.for_arm`; None: the defaults), and must be
    None for the paper's arms: the identity of a scratch or reuse trial leaves it out
    (:func:`~keepaway_lite.lab.provenance.trial_identity` drops None fields).
    """

    task: str
    arm: str
    seed: int
    hours: float
    params: LearnParams = LearnParams()
    eval_every_hours: float = 0.0
    """Greedy checkpoints every this many simulated hours (0: none); see :class:`Profile`."""
    eval_episodes: int = 0
    """Episodes per greedy checkpoint."""
    transfer: TransferParams | None = None
    """A transfer arm's settings (None for scratch and reuse; see the class docstring)."""

    def __post_init__(self) -> None:
        try:  # one spelling before anything is seeded from it: "3vs2" is "3v2"
            object.__setattr__(self, "task", canonical_task(self.task))
        except ValueError:
            pass  # not NvM: refused just below, naming the tasks
        check_choice("task", self.task, TASKS)
        check_range("eval_every_hours", self.eval_every_hours, 0.0, None)
        check_int("eval_episodes", self.eval_episodes, 0)
        check_choice("arm", self.arm, ALL_ARMS)
        check_int("seed", self.seed, 0)
        check_range("hours", self.hours, 0.0, None, low_open=True, finite=True)
        if self.arm != "scratch" and self.task not in ARM_SOURCES[self.arm]:
            raise ValueError(f"arm {self.arm!r} needs earlier tasks to reuse; task {self.task!r} has none")
        if self.arm in ARMS:
            if self.transfer is not None:
                raise ValueError(f"transfer must be None for arm {self.arm!r}, got {self.transfer}")
            return
        # only what the arm uses is recorded (and so is part of the trial's identity)
        object.__setattr__(self, "transfer", (self.transfer or TransferParams()).for_arm(self.arm))
        if self.arm == "candidates":  # PRQ's floor must fit the larger library
            n = 1 + len(ARM_SOURCES["candidates"][self.task]) * len(self.transfer.candidates or ())
            check_range("p_min", self.params.p_min, 0.0, 1.0 / n)

    @property
    def key(self) -> str:
        return f"{self.task}-{self.arm}-s{self.seed}"

    @property
    def dependencies(self) -> tuple[str, ...]:
        if self.arm == "scratch":
            return ()
        return tuple(f"{t}-{a}-s{self.seed}" for t, a in ARM_SOURCES[self.arm][self.task])


def canonical_task(task: str) -> str:
    """The one spelling of a task, ``"<keepers>v<takers>"``: ``"3vs2"`` and ``"03v2"`` are ``"3v2"``.

    Every random stream of a trial is seeded from the task's name, so a task must be made
    canonical before it seeds anything. ValueError naming ``task`` when it is not ``NvM``.
    """
    from keepaway_lite.keepaway.config import parse_task

    n, m = parse_task(str(task).strip())
    return f"{n}v{m}"


def parse_arms(text: str | Sequence[str]) -> tuple[str, ...]:
    """The arms a run asks for, in :data:`ALL_ARMS` order: ``"paper"`` (scratch and reuse, Table 5),
    ``"all"``, or a comma-separated list / sequence of arm names (ValueError naming a bad one).
    ``"scratch"`` is always among them: every other arm is measured against it, paired by seed."""
    names = [str(a).strip() for a in (text.split(",") if isinstance(text, str) else text) if str(a).strip()]
    chosen: set[str] = set()
    for n in names:
        if n == "paper":
            chosen.update(ARMS)
        elif n == "all":
            chosen.update(ALL_ARMS)
        else:
            chosen.add(check_choice("arms", n, ALL_ARMS + ("paper", "all")))
    if not chosen:
        raise ValueError(f"arms must name at least one of {ALL_ARMS}, 'paper' or 'all', got {text!r}")
    chosen.add("scratch")
    return tuple(a for a in ALL_ARMS if a in chosen)


def table5_trials(
    profile: Profile, seeds: Sequence[int], params: LearnParams = LearnParams(),
    arms: Sequence[str] = ARMS, transfer: TransferParams = TransferParams(),
) -> list[TrialSpec]:
    """Every trial of the protocol for ``arms`` (default the paper's scratch and reuse), in an order
    that respects the dependencies; 3v2 scratch, which every arm stands on, always. A transfer arm's
    trials carry ``transfer.for_arm(arm)``."""
    arms = parse_arms(arms)
    ev = {"eval_every_hours": profile.eval_every_hours, "eval_episodes": profile.eval_episodes}
    trials = []
    for seed in seeds:
        trials.append(TrialSpec("3v2", "scratch", seed, profile.hours_for("3v2"), params, **ev))
        for task in ("4v3", "5v4"):
            for arm in arms:
                extra = {"transfer": transfer.for_arm(arm)} if arm in TRANSFER_ARMS else {}
                trials.append(TrialSpec(task, arm, seed, profile.hours_for(task), params, **ev, **extra))
    return trials


def reuse_folder_keepers(directory: str | os.PathLike[str], n_keepers: int) -> list[int]:
    """Which keepers (1-based) of an ``n_keepers`` team reuse a policy from ``directory``.

    ``directory`` must exist and hold the policies of keepers 1..m (``keeper<i>.npz`` and
    ``.json``, m >= 1) of the task it was learned on. Keepers 1..min(m, n_keepers) reuse
    their own; keepers above m did not play that task and learn without it (keeper 4
    from a 3v2 folder). A missing folder, one without keeper 1's policy, or a gap in the
    keeper numbers is a ValueError naming the folder.
    """
    from keepaway_lite.policy_files import policy_paths

    check_int("n_keepers", n_keepers, 1)
    folder = Path(directory)
    if not folder.is_dir():
        raise ValueError(f"reuse folder {folder} does not exist (or is not a directory)")
    present = sorted(int(p.stem[len("keeper"):]) for p in folder.glob("keeper*.npz")
                     if p.stem[len("keeper"):].isdigit() and policy_paths(p)[1].is_file())
    if not present:
        raise ValueError(f"reuse folder {folder} holds no keeper policies (keeper<i>.npz with keeper<i>.json)")
    if present != list(range(1, len(present) + 1)):
        raise ValueError(f"reuse folder {folder} holds the policies of keepers {present}; expected keepers 1..m")
    return [i for i in present if i <= n_keepers]
