"""A ``reproduce`` run read back from its folder, and what its numbers say about transfer.

:func:`load_results` reads ``metrics.json`` (and the baselines) into :class:`Results`, checking
each trial's recorded spec against the profile and parameters; :func:`table5_text` is the
protocol the run follows (the paper's Table 5); :func:`paired_differences` and
:func:`transfer_effects_text` give reuse minus scratch paired by seed with 95% t-intervals;
:func:`readable_metrics_table` is ``metrics_table`` without a negative bound for a quantity
that cannot be negative; :func:`draw_variant_metrics` compares one metric across runs of
PRQ's variants, each against its own scratch arm; :func:`decisions_per_episode` counts a
keeper's decisions per episode (the h of psi_h); :func:`overtake_hour` and
:func:`transfer_findings` say in words what the run shows.
Units: seconds for episode durations, simulated hours for training time.
"""
from __future__ import annotations

import json
import re
from collections.abc import Mapping as TMapping
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from keepaway_lite.viz.prq_choices import CHOICE_COLOURS, lock_in_counts


@dataclass(frozen=True)
class Results:
    """A ``python -m keepaway_lite reproduce`` output directory, read back."""

    out_dir: Path
    metrics: dict[str, Any]
    """The content of ``metrics.json``."""
    profile: Any
    """The :class:`~keepaway_lite.lab.experiments.Profile` it was run with."""
    trials: list[Any]
    """The :class:`~keepaway_lite.lab.experiments.TrialSpec` of every trial, for the seeds it holds."""
    baselines: dict[str, dict[str, float]]
    """Mean episode durations (s) of the baseline policies, by task then policy."""
    disagreements: tuple[str, ...] = ()
    """Where the trials on disk disagree with the profile and parameters checked against
    (``"<trial>: <field>: recorded -> expected"``, or that a trial has not finished); empty: none."""

    @property
    def seeds(self) -> list[int]:
        return list(self.metrics["seeds"])

    def key(self, task: str, arm: str, seed: int) -> str:
        return f"{task}-{arm}-s{seed}"

    def trial_dir(self, task: str, arm: str, seed: int) -> Path:
        from keepaway_lite.lab.experiments import trial_dir

        return trial_dir(self.out_dir, self.key(task, arm, seed))


def load_results(out_dir: str | Path, profile: Any = None, params: Any = None, warn: bool = True) -> Results:
    """Read ``metrics.json`` (and ``baselines.json`` if the metrics lack them) of a reproduce run.

    The profile is the one recorded in the metrics (or looked up by its name); the trials are
    Table 5's for the recorded seeds. FileNotFoundError names the missing file.

    Each trial's recorded spec (its ``done.json``) is checked against ``profile`` (a
    :class:`~keepaway_lite.lab.experiments.Profile` or its name) and ``params`` (a
    :class:`~keepaway_lite.lab.experiments.LearnParams`), by default those recorded in the
    metrics; the kit version is not compared. The disagreements are in
    ``Results.disagreements`` and, if ``warn``, in a UserWarning.
    """
    import warnings
    from dataclasses import fields as dc_fields

    from keepaway_lite.lab.experiments import (
        PROFILES,
        LearnParams,
        Profile,
        table5_trials,
        verify_run,
    )

    out = Path(out_dir)
    path = out / "metrics.json"
    if not path.is_file():
        raise FileNotFoundError(
            f"{path} not found: run `python -m keepaway_lite reproduce --profile paper --out {out}` first"
        )
    metrics = json.loads(path.read_text())
    name = metrics.get("profile")
    if "profile_spec" in metrics:
        recorded_profile = Profile.from_dict(metrics["profile_spec"])
    elif name in PROFILES:
        recorded_profile = PROFILES[name]
    else:
        raise ValueError(f"{path}: profile must be one of {', '.join(PROFILES)}, got {name!r}")
    baselines = metrics.get("baselines")
    if not baselines and (out / "baselines.json").is_file():
        baselines = json.loads((out / "baselines.json").read_text())["means"]
    if isinstance(profile, str):
        from keepaway_lite._validate import check_choice

        profile = PROFILES[check_choice("profile", profile, tuple(PROFILES))]
    expected = profile or recorded_profile
    if params is None:
        known = {f.name for f in dc_fields(LearnParams)}
        params = LearnParams(**{k: v for k, v in (metrics.get("params") or {}).items() if k in known})
    checks = verify_run(out, table5_trials(expected, metrics["seeds"], params))
    disagreements = tuple(f"{key}: {d}" for key, diffs in checks.items() for d in diffs)
    if disagreements and warn:
        shown = "; ".join(disagreements[:4]) + (f"; and {len(disagreements) - 4} more" if len(disagreements) > 4 else "")
        warnings.warn(f"{out}: {len(checks)} trial(s) disagree with profile {expected.name!r} and the "
                      f"parameters checked: {shown}", UserWarning, stacklevel=2)
    trials = table5_trials(recorded_profile, metrics["seeds"], params)
    return Results(out, metrics, recorded_profile, trials, baselines or {}, disagreements)


def table5_text() -> str:
    """Table 5 of the paper, derived from :data:`keepaway_lite.lab.experiments.REUSE_SOURCES`: what each
    keeper does in each task (learn from scratch, reuse its own earlier policies, or not play)."""
    from keepaway_lite.keepaway.config import parse_task as task_sizes
    from keepaway_lite.lab.experiments import REUSE_SOURCES, TASKS

    n_max = max(task_sizes(t)[0] for t in TASKS)
    cells: list[list[str]] = []
    for i in range(1, n_max + 1):
        row = []
        for task in TASKS:
            n = task_sizes(task)[0]
            if i > n:
                row.append("not playing")
                continue
            lib = [f"Pi_{src}^k{i}" for src, _ in REUSE_SOURCES.get(task, ()) if task_sizes(src)[0] >= i]
            row.append(f"learn Pi_{task}^k{i} " + (f"reusing {{{', '.join(lib)}}}" if lib else "from scratch"))
        cells.append(row)
    width = [max(len(r[c]) for r in cells + [[t for t in TASKS]]) for c in range(len(TASKS))]
    head = "| keeper   | " + " | ".join(f"{t:<{w}}" for t, w in zip(TASKS, width)) + " |"
    rule = "|----------|" + "|".join("-" * (w + 2) for w in width) + "|"
    body = [f"| keeper {i + 1} | " + " | ".join(f"{c:<{w}}" for c, w in zip(r, width)) + " |"
            for i, r in enumerate(cells)]
    return "\n".join([head, rule] + body)



def paired_differences(metrics: TMapping[str, Any], task: str, metric: str, seeds: Sequence[int]) -> Any:
    """Mean and 95% t-interval across seeds of (reuse - scratch) of one transfer metric on ``task``,
    pairing the two arms of each seed (``metrics`` as in ``metrics.json``; seeds lacking either arm
    or with a non-finite value are left out)."""
    from keepaway_lite.lab.stats import mean_ci

    per = metrics["trials"]
    diffs = []
    for s in seeds:
        a, b = per.get(f"{task}-reuse-s{s}"), per.get(f"{task}-scratch-s{s}")
        if a is None or b is None or a.get(metric) is None or b.get(metric) is None:
            continue
        diffs.append(float(a[metric]) - float(b[metric]))
    return mean_ci(diffs)


def transfer_effects_text(
    metrics: TMapping[str, Any], seeds: Sequence[int], tasks: Sequence[str] = ("4v3", "5v4"),
    names: Sequence[str] = ("jump_start_s", "asymptote_s", "auc_s_h"),
) -> str:
    """Reuse minus scratch, paired by seed, for each task and metric: mean [95% CI] (n seeds)."""
    lines = [f"{'task':<6}{'metric':<16}{'reuse - scratch':>18}{'95% CI':>22}{'seeds':>7}"]
    for task in tasks:
        for name in names:
            d = paired_differences(metrics, task, name, seeds)
            ci = f"[{d.low:+.2f}, {d.high:+.2f}]" if d.n > 1 else "-"
            mean = f"{d.mean:+.2f}" if d.n else "-"
            lines.append(f"{task:<6}{name:<16}{mean:>18}{ci:>22}{d.n:>7}")
    return "\n".join(lines)



# --------------------------------------------------------------------------- readable tables


#: Headers (first cells) of the tables of ``metrics_table`` whose value columns hold quantities
#: that cannot be negative (durations, hours, areas, ratios); the paired tables hold differences.
POSITIVE_TABLES = ("| task | arm | seeds | jump-start", "| task | arm | seeds | source training")
NEGATIVE_BOUND_NOTE = (
    "† The 95% t-interval reaches below 0, which this quantity (a duration, a time, an area or a ratio) "
    "cannot: too few seeds for the interval to mean much (the t factor is 12.7 with 2 seeds, 4.3 with 3). "
    "The lower bound is shown as < 0; read the mean and the upper bound only."
)
"""The footnote :func:`readable_metrics_table` puts under a table where it cut a lower bound."""

_CELL = re.compile(r"^(?P<mean>\d+(?:\.\d+)?) \[(?P<low>-\d+(?:\.\d+)?), (?P<high>-?\d+(?:\.\d+)?)\](?P<rest>.*)$")


def readable_metrics_table(metrics: TMapping[str, Any]) -> str:
    """:func:`keepaway_lite.lab.metrics.metrics_table` (per task and arm mean [95% CI]; the transfer
    accounting; the paired differences) with one change: in the tables of quantities that cannot be
    negative (:data:`POSITIVE_TABLES`), a 95% interval whose lower bound is below 0 (few seeds: a
    t-interval is symmetric and wide) is printed ``4.48 [< 0, 10.45]†`` with the footnote
    :data:`NEGATIVE_BOUND_NOTE` under that table, never as a negative duration or time. The
    differences paired by seed keep their signs: they can be negative."""
    from keepaway_lite.lab.metrics import metrics_table

    out: list[str] = []
    positive = cut = False
    for line in metrics_table(metrics).splitlines():
        if line.startswith("| task"):
            positive = line.startswith(POSITIVE_TABLES)
        elif not line.startswith("|"):
            if cut:
                out += ["", NEGATIVE_BOUND_NOTE]
            positive = cut = False
        elif positive and not line.startswith("| ---"):
            cells = line.split(" | ")
            for i, cell in enumerate(cells):
                m = _CELL.match(cell.strip(" |"))
                if m:
                    cells[i] = cell.replace(f"[{m['low']}, ", "[< 0, ", 1).replace(f"{m['high']}]", f"{m['high']}]†", 1)
                    cut = True
            line = " | ".join(cells)
        out.append(line)
    if cut:
        out += ["", NEGATIVE_BOUND_NOTE]
    return "\n".join(out)


# --------------------------------------------------------------------------- decisions per episode


def decisions_per_episode(
    source_dir: str | Path, task: str = "4v3", episodes: int = 300, seed: int = 0, field_size: float = 25.0,
) -> dict[int, np.ndarray]:
    """How many decisions each keeper makes per episode when the keepers of ``task`` play their
    past policies in ``source_dir`` mapped by rho (:func:`keepaway_lite.viz.mapping_tables.mapped_team`;
    keeper 4 of 4v3, with no past policy, plays random): by keeper (1-based), the number of its
    decisions in each of ``episodes`` episodes in which it decided at least once (a PRQ episode of
    that keeper). Episode j starts from ``episode_seed(task, seed, j, "eval")``: the same start
    states as the greedy checkpoints. A decision is a call of the keeper's ``start`` or ``step``
    (one per cycle in which it holds the ball and chooses): the h of psi_h = psi v^(h-1)."""
    from keepaway_lite.keepaway.config import KeepawayConfig
    from keepaway_lite.keepaway.env import KeepawayEnv
    from keepaway_lite.lab.training import episode_seed
    from keepaway_lite.viz.mapping_tables import mapped_team

    class Counting:
        def __init__(self, agent: Any) -> None:
            self.agent, self.n = agent, 0

        def start(self, state: np.ndarray) -> int:
            self.n += 1
            return self.agent.start(state)

        def step(self, reward: float, state: np.ndarray) -> int:
            self.n += 1
            return self.agent.step(reward, state)

        def end(self, reward: float, state: np.ndarray | None = None) -> None:
            self.agent.end(reward, state)

    team, _ = mapped_team(source_dir, task, np.random.default_rng(seed), field_size)
    env = KeepawayEnv(KeepawayConfig.for_task(task, field_size))
    counts: dict[int, list[int]] = {i + 1: [] for i in range(len(team))}
    for j in range(episodes):
        agents = [Counting(a) for a in team]
        env.reset(seed=episode_seed(task, seed, j, "eval"))
        env.run_episode(agents)
        for i, a in enumerate(agents):
            if a.n:
                counts[i + 1].append(a.n)
    return {k: np.asarray(v, dtype=int) for k, v in counts.items()}


def psi_after(h: np.ndarray | float, psi: float = 1.0, v: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
    """For an episode of ``h`` decisions: (psi_h at its last decision, psi v^(h-1); the mean of psi_i
    over its decisions i = 1..h, the expected share of them that follow the past policy)."""
    h = np.asarray(h, dtype=float)
    last = psi * v ** (h - 1)
    mean = psi * (1 - v ** h) / (h * (1 - v)) if v != 1 else np.full_like(h, psi)
    return last, mean


#: What each run of notebook 07's variant comparison is, for legends.
VARIANT_LABELS: dict[str, str] = {
    "paper": "PRQ as in the paper", "psi-cycle": "variant: psi on the cycle clock",
    "p-min": "variant: p_min = 0.05 (not in the paper)",
    "tau-slow": "variant: tau step 0.005 per episode", "source-60h": "variant: 3v2 source 60 h",
    "epsilon": "protocol: epsilon 0.01 for every keeper",
    "psi-episode": "variant: psi decays per episode", "warmup": "variant: each choice played 5 times first",
    "gain-last": "variant: W = the last return", "tau-decision": "variant: tau + 0.05 per decision",
    "tau-start": "variant: tau starts at 1",
    "gain-source": "variant: W starts at the source gain", "team-choice": "variant: one choice per team",
}


def run_version(metrics: TMapping[str, Any]) -> str:
    """Which version of the kit made a run, from its ``metrics.json``: ``provenance.kit_version``
    (recorded since 0.3), else ``"0.2"`` (a run made before trials recorded their provenance)."""
    return str((metrics.get("provenance") or {}).get("kit_version") or "0.2")


SHORT_TICKS_FROM = 3
"""With more runs than this, :func:`draw_variant_metrics` labels each by its short name (``"p-min"``)."""
CROWDED_TICKS_FROM = 6
"""With more runs than this, :func:`draw_variant_metrics` labels each by its name alone, slanted (its
scratch arm's mean is the band's line): two lines a tick would run into the next; and it writes no
number beside a point (each would run into its neighbour's: the runs' table gives them)."""


def draw_variant_metrics(
    ax: Any, runs: TMapping[str, TMapping[str, Any]], task: str, metric: str = "asymptote_s",
) -> Any:
    """One transfer metric of ``task`` for the scratch arm and the reuse arm of each run (``runs``:
    a name such as ``"paper"`` / ``"psi-cycle"`` / ``"p-min"`` -> its ``metrics.json``): the reuse
    arm's mean with its 95% t-interval across seeds as a point with an error bar (gid
    ``"variant"``), over the run's *own* scratch arm, mean and 95% interval, as a shaded band
    behind the point (gid ``"scratch-band"``, one per run): runs made by different versions of the
    kit (:func:`run_version`, in each tick label) used different random streams, so a variant is
    compared with its own scratch arm, not with another run's. Units: seconds (``*_s``) or hours
    (``*_h``). No legend on the axes (it would cover a point): the band and the points carry labels
    for a figure legend, ``fig.legend(*ax.get_legend_handles_labels())``."""
    names = list(runs)
    if not names:
        raise ValueError("runs must hold at least one metrics.json, got none")
    crowded = len(names) > CROWDED_TICKS_FROM
    labelled = False
    for k, name in enumerate(names):
        sc = runs[name]["arms"].get(f"{task}/scratch", {}).get(metric)
        if sc and sc.get("mean") is not None:
            ax.fill_between([k - 0.32, k + 0.32], [sc["ci_low"]] * 2, [sc["ci_high"]] * 2,
                            color=CHOICE_COLOURS["new"], alpha=0.2, linewidth=0, gid="scratch-band",
                            label=None if labelled else "its own learning-from-scratch arm: 95% CI (band), mean (line)")
            ax.plot([k - 0.32, k + 0.32], [sc["mean"]] * 2, color=CHOICE_COLOURS["new"], lw=1.2, gid="scratch-mean")
            labelled = True
        m = runs[name]["arms"].get(f"{task}/reuse", {}).get(metric)
        if not m or m.get("mean") is None:
            continue
        bar = ax.errorbar([k], [m["mean"]], yerr=[[m["mean"] - m["ci_low"]], [m["ci_high"] - m["mean"]]], fmt="o",
                          ms=7, capsize=5, color="tab:orange" if name == "paper" else "tab:red",
                          label=("reuse arm: mean and 95% CI" if k == 0 else None))
        bar.lines[0].set_gid("variant")
        if not crowded:
            ax.annotate(f"{m['mean']:.2f}", (k, m["mean"]), xytext=(8, 0), textcoords="offset points",
                        va="center", fontsize=9)
    versions = {run_version(runs[n]) for n in names}
    short = len(names) > SHORT_TICKS_FROM

    def tick(name: str) -> str:
        if crowded:
            return name + (f" (kit {run_version(runs[name])})" if len(versions) > 1 else "")
        sc = runs[name]["arms"].get(f"{task}/scratch", {}).get(metric) or {}
        own = f"scratch {sc['mean']:.2f}" if sc.get("mean") is not None else ""
        if short:  # many runs side by side: the run's name, and its version only when the versions differ
            kit = f"kit {run_version(runs[name])}" if len(versions) > 1 else ""
            return "\n".join(x for x in (name, "; ".join(x for x in (kit, own) if x)) if x)
        return VARIANT_LABELS.get(name, name).replace(": ", ":\n").replace(" (", "\n(") + \
            f"\n(kit {run_version(runs[name])}{'; ' + own if own else ''})"

    ax.set_xticks(range(len(names)))
    if crowded:
        ax.set_xticklabels([tick(n) for n in names], fontsize=9, rotation=45, ha="right", rotation_mode="anchor")
    else:
        ax.set_xticklabels([tick(n) for n in names], fontsize=9)
    ax.set_xlim(-0.5, len(names) - 0.5)
    unit = "s" if metric.endswith("_s") else ("h" if metric.endswith("_h") else "")
    ax.set_ylabel(f"{metric.removesuffix('_s').removesuffix('_h').replace('_', ' ')} ({unit})")
    ax.set_title(f"{task}: {metric.removesuffix('_s').replace('_', '-')}, mean and 95% CI across seeds", fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    return ax


def overtake_hour(results: Results, task: str) -> float | None:
    """The start (hours) of the first bin from which the scratch arm's mean binned curve stays at or
    above the reuse arm's to the end; None if reuse ends ahead or an arm is missing."""
    from keepaway_lite.viz.paper_plots import arm_band

    arms = {t.arm for t in results.trials if t.task == task}
    if not {"scratch", "reuse"} <= arms:
        return None
    x, scratch, _, _ = arm_band(results.out_dir, results.trials, task, "scratch", results.profile.bin_hours)
    _, reuse, _, _ = arm_band(results.out_dir, results.trials, task, "reuse", results.profile.bin_hours)
    behind = np.flatnonzero(~(scratch >= reuse))
    if behind.size and behind[-1] == x.size - 1:
        return None
    first = int(behind[-1] + 1) if behind.size else 0
    return float(x[first] - results.profile.bin_hours / 2)


def transfer_findings(
    results: Results, histories: TMapping[str, TMapping[int, TMapping[str, Any]]] | None = None,
    lock_after: int = 1000, tasks: Sequence[str] = ("4v3", "5v4"),
) -> str:
    """What a run's data say about transfer, as Markdown bullets with every number read from it:
    the paired jump-start and asymptote differences (reuse - scratch) with their 95% intervals, the
    asymptotes of both arms, the hour scratch overtakes reuse for good, and the PRQ lock-in counts
    (``histories`` as for :func:`~keepaway_lite.viz.prq_choices.prq_table`)."""
    per_seed = results.seeds
    lines = []
    for task in tasks:
        arms = results.metrics["arms"]
        if f"{task}/reuse" not in arms or f"{task}/scratch" not in arms:
            continue
        js = paired_differences(results.metrics, task, "jump_start_s", per_seed)
        asy = paired_differences(results.metrics, task, "asymptote_s", per_seed)
        a_s, a_r = arms[f"{task}/scratch"]["asymptote_s"]["mean"], arms[f"{task}/reuse"]["asymptote_s"]["mean"]

        def verdict(d: Any) -> str:
            if d.n < 2:
                return f"({d.n} seed: no interval)"
            side = "above 0" if d.low > 0 else ("below 0" if d.high < 0 else "includes 0")
            return f"[{d.low:+.2f}, {d.high:+.2f}], {side} ({d.n} seeds)"

        hours = results.profile.hours_for(task)
        over = overtake_hour(results, task)
        lines.append(
            f"- **{task}** ({hours:g} h): jump-start reuse - scratch {js.mean:+.2f} s {verdict(js)}; "
            f"asymptote (last {results.profile.final_hours:g} h) scratch {a_s:.2f} s, reuse {a_r:.2f} s "
            f"({100 * (a_r - a_s) / a_s:+.0f}%), paired {asy.mean:+.2f} s {verdict(asy)}; "
            + ("reuse is still ahead at the end." if over is None else
               f"scratch's mean curve is at or above reuse's from {over:g} h on.")
        )
    if histories:
        counts = lock_in_counts(histories, lock_after)
        total = sum(counts.values())
        lines.append(f"- **PRQ choices** after each reusing keeper's episode {lock_after:,} ({total} keepers): "
                     + ", ".join(f"{k}: {v}" for k, v in counts.items()) + ".")
    return "\n".join(lines)

