"""Where the paper's Policy Reuse result comes from: the pre-registered study (data/study/PLAN.md).

Each *reading* of the paper is a named variant of the Table 5 protocol at the paper's hours
(3v2 30 h, 4v3 50 h, 5v4 30 h; 5 seeds): a few :class:`~keepaway_lite.lab.protocol.LearnParams`
fields, the hours of a task, or the arms, with everything else the paper's. The readings,
their metrics and their predictions are data here (:data:`READINGS`), committed with the plan
before any of them ran, so the summary can judge every prediction mechanically:

- ``python -m keepaway_lite study run READING [--workers 2] [--out DIR]`` runs one reading
  (``reproduce`` with the reading's settings, then its figures) into ``DIR``
  (default ``results/study/<reading>``; the stored copy is ``data/study/<reading>``);
- ``python -m keepaway_lite study summary [--study data/study] [--baseline data/paper]
  [--value data/value-transfer]`` writes ``results.md`` and ``figure_readings_<task>.png`` into
  the study folder: every reading's paired differences against its own scratch arm, each
  prediction marked held or failed, and the criterion of reproducing the paper.

The metrics are the kit's (:mod:`keepaway_lite.lab.metrics`): jump-start (mean of the first
hour), asymptote (mean of the last 5 h), time to threshold censored at the trial's end
(4v3 9 s, 5v4 8 s), each reuse minus scratch paired by seed (the arms of one seed share their
random streams), with 95% t intervals over the 5 seeds.
"""
from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping, Sequence

#: The plan the readings below belong to (committed before any result of the study).
PLAN_FILE = "PLAN.md"
#: What counts as reproducing the paper's reuse curve, per task: the paired reuse - scratch
#: jump-start at least ``jump`` s with its 95% interval above 0, and the paired asymptote
#: difference at least ``asymptote`` s (point estimate).
PAPER_CRITERION: dict[str, dict[str, float]] = {
    "4v3": {"jump": 1.0, "asymptote": -0.5},
    "5v4": {"jump": 0.5, "asymptote": -0.5},
}


@dataclass(frozen=True)
class Prediction:
    """A prediction about one paired metric of one task: ``low <= mean <= high`` (None: unbounded)."""

    task: str
    metric: str
    """``jump_start_s``, ``asymptote_s`` or ``time_to_threshold_censored_h`` of ``metrics["paired"]``,
    or ``value - scratch:<metric>`` for ``metrics["paired_arms"]``."""
    low: float | None = None
    high: float | None = None
    text: str = ""

    def holds(self, mean: float) -> bool:
        return (self.low is None or mean >= self.low) and (self.high is None or mean <= self.high)


@dataclass(frozen=True)
class Reading:
    """One reading of the paper: what differs from the paper profile, and what the plan predicts."""

    name: str
    question: str
    params: Mapping[str, Any] = field(default_factory=dict)
    """LearnParams fields that differ from the paper's defaults."""
    hours: Mapping[str, float] = field(default_factory=dict)
    """Tasks whose training hours differ from the paper profile's."""
    arms: tuple[str, ...] = ("scratch", "reuse")
    predictions: tuple[Prediction, ...] = ()
    round: int = 1
    """The plan's round that added the reading (each round has its dated section of the plan and its figure)."""


READINGS: dict[str, Reading] = {r.name: r for r in (
    Reading(
        "psi-cycle",
        "Does pi-reuse's psi decaying per simulator cycle (100 ms) instead of per keeper decision "
        "change the jump-start and the late gap?",
        params={"psi_clock": "cycle"},
        predictions=(
            Prediction("4v3", "jump_start_s", 0.0, 0.8, "4v3 jump-start positive but no larger than the "
                       "decision clock's (+0.81 s): the past policy acts over fewer cycles of each episode"),
            Prediction("4v3", "asymptote_s", -2.59, 0.0, "4v3 late gap smaller than the decision clock's "
                       "(-2.59 s) but still below 0"),
            Prediction("5v4", "asymptote_s", -2.07, 0.0, "5v4 late gap smaller than -2.07 s, still below 0"),
        ),
    ),
    Reading(
        "p-min",
        "Does a floor of 0.05 on every PRQ choice's probability (not in the paper) stop the lock-in on "
        "the past policy and close the late gap?",
        params={"p_min": 0.05},
        predictions=(
            Prediction("4v3", "jump_start_s", 0.5, 1.2, "4v3 jump-start about the paper reading's (+0.81 s)"),
            Prediction("4v3", "asymptote_s", -2.59, 0.0, "4v3 late gap smaller than -2.59 s, still below 0"),
            Prediction("5v4", "asymptote_s", -2.07, 0.0, "5v4 late gap smaller than -2.07 s, still below 0"),
        ),
    ),
    Reading(
        "tau-slow",
        "Does a ten times slower softmax temperature (tau + 0.005 per episode instead of 0.05) keep "
        "PRQ choosing among its policies long enough for the new policy to win?",
        params={"tau_step": 0.005},
        predictions=(
            Prediction("4v3", "jump_start_s", 0.5, 1.2, "4v3 jump-start about the paper reading's (+0.81 s)"),
            Prediction("4v3", "asymptote_s", -2.59, 0.0, "4v3 late gap smaller than -2.59 s, still below 0"),
            Prediction("5v4", "asymptote_s", -2.07, 0.0, "5v4 late gap smaller than -2.07 s, still below 0"),
        ),
    ),
    Reading(
        "source-60h",
        "How much of the missing jump-start is the source's weakness? The 3v2 policies trained for "
        "60 h instead of 30 h, everything else the paper's.",
        hours={"3v2": 60.0},
        predictions=(
            Prediction("4v3", "jump_start_s", 0.81, None, "4v3 jump-start above the 30-h source's +0.81 s"),
            Prediction("4v3", "asymptote_s", None, 0.0, "4v3 late gap still below 0"),
        ),
    ),
    Reading(
        "epsilon",
        "Value transfer and Policy Reuse under a fixed epsilon of 0.01 for every keeper (the value-"
        "transfer literature's protocol and the keepaway framework's own), so transferred weights act "
        "from the first episode.",
        params={"exploration": "epsilon"},
        arms=("scratch", "reuse", "value"),
        predictions=(
            Prediction("4v3", "value - scratch:jump_start_s", 0.5, None,
                       "4v3 value transfer starts at least 0.5 s above scratch"),
            Prediction("5v4", "value - scratch:jump_start_s", 0.5, None,
                       "5v4 value transfer starts at least 0.5 s above scratch"),
            Prediction("4v3", "jump_start_s", None, 0.81, "4v3 reuse's lead over scratch at the start no "
                       "larger than under the paper's schedule (+0.81 s): greedy scratch keepers learn fast"),
        ),
    ),
    # -- the second round (data/study/PLAN.md, "Second round", 2026-12-22), planned before its runs --
    Reading(
        "psi-episode",
        "Does psi decaying per episode (the paper's text: v 'decays the value of psi in each episode'; "
        "psi constant within an episode) instead of per decision (Table 1) change the jump-start and "
        "the late gap?",
        params={"psi_clock": "episode"},
        predictions=(
            Prediction("4v3", "jump_start_s", None, 0.81, "4v3 jump-start no larger than the decision "
                       "clock's +0.81 s: psi is below 0.1 after 45 episodes, a few minutes of the first hour"),
            Prediction("4v3", "asymptote_s", -2.59, None, "4v3 late gap smaller than -2.59 s: once psi is "
                       "near 0 a pi-reuse episode plays the new policy greedily, so no keeper is locked on "
                       "the past policy's actions"),
            Prediction("5v4", "asymptote_s", -2.07, None, "5v4 late gap smaller than -2.07 s"),
        ),
        round=2,
    ),
    Reading(
        "warmup",
        "Does trying every choice 5 times (least played first) before PRQ's softmax decides change the "
        "lock-in? (Table 2 starts every W at 0, so an untried policy competes with W = 0.)",
        params={"warmup": 5},
        predictions=(
            Prediction("4v3", "jump_start_s", 0.5, 1.2, "4v3 jump-start about the paper reading's (+0.81 s)"),
            Prediction("4v3", "asymptote_s", None, -1.0, "4v3 late gap still below -1 s: after a fair start "
                       "the past policy wins the early comparison and PRQ locks in on it"),
            Prediction("5v4", "asymptote_s", None, -1.0, "5v4 late gap still below -1 s"),
        ),
        round=2,
    ),
    Reading(
        "gain-last",
        "Does reading 'recompute W_k using R' as W_k = R (the last return) instead of the running mean "
        "end the lock-in? A bad episode of the chosen policy then hands the choice to the other.",
        params={"gain": "last"},
        predictions=(
            Prediction("4v3", "jump_start_s", 0.3, 1.2, "4v3 jump-start about the paper reading's"),
            Prediction("4v3", "asymptote_s", -2.59, 0.0, "4v3 late gap smaller than -2.59 s, still below 0"),
            Prediction("5v4", "asymptote_s", -2.07, 0.0, "5v4 late gap smaller than -2.07 s, still below 0"),
        ),
        round=2,
    ),
    Reading(
        "tau-decision",
        "Does tau counted per keeper decision (+0.05 after each of 4-9 decisions an episode) instead of "
        "per episode make the lock-in sooner and the late gap wider?",
        params={"tau_clock": "decision"},
        predictions=(
            Prediction("4v3", "jump_start_s", 0.3, 1.2, "4v3 jump-start about the paper reading's"),
            Prediction("4v3", "asymptote_s", None, -2.0, "4v3 late gap at or below -2 s: as locked in as "
                       "the paper reading (-2.59 s), or more"),
        ),
        round=2,
    ),
    Reading(
        "tau-start",
        "Does a softmax that starts at tau = 1 instead of 0 (then + 0.05 per episode) lock each keeper in "
        "on its first choice, and what does that do to both ends of the curve?",
        params={"tau0": 1.0},
        predictions=(
            Prediction("4v3", "jump_start_s", None, 0.81, "4v3 jump-start below the paper reading's +0.81 s: "
                       "about half the keepers lock in on the untrained new policy within a few episodes"),
            Prediction("4v3", "asymptote_s", None, 0.0, "4v3 late gap below 0"),
        ),
        round=2,
    ),
    # -- the third round (data/study/PLAN.md, "Third round", 2026-12-22), planned before its runs --
    Reading(
        "gain-source",
        "Does each past policy's W starting at its gain in its source task (counted as one return) "
        "instead of 0 (Table 2) change the lock-in? The 3v2 policies start near 16 s, the untried new "
        "policy at 0.",
        params={"gain_start": "source"},
        predictions=(
            Prediction("4v3", "jump_start_s", 0.5, 1.2, "4v3 jump-start about the paper reading's (+0.81 s): "
                       "the past policy is already the early favourite"),
            Prediction("4v3", "asymptote_s", None, -2.0, "4v3 late gap at or below -2 s: as locked in on the "
                       "past policy as the paper reading (-2.59 s), or more"),
            Prediction("5v4", "asymptote_s", None, -1.0, "5v4 late gap still below -1 s"),
        ),
        round=3,
    ),
    Reading(
        "team-choice",
        "Does one choice of policy for the whole team each episode (shared gains, R the mean return of "
        "the keepers that played it) instead of one per keeper change either end of the curve?",
        params={"prq_choice": "team"},
        predictions=(
            Prediction("4v3", "jump_start_s", 0.3, 1.2, "4v3 jump-start about the paper reading's: in the "
                       "first hour the team mostly reuses, as the keepers did one by one"),
            Prediction("4v3", "asymptote_s", None, -1.0, "4v3 late gap still below -1 s: the team locks in on "
                       "the past policy as its keepers did"),
            Prediction("5v4", "asymptote_s", None, -1.0, "5v4 late gap still below -1 s"),
        ),
        round=3,
    ),
)}


def reading_profile(reading: Reading, base: Any = "paper") -> Any:
    """The profile ``base`` (the paper's by default; a smaller one for tests) with the reading's hours,
    each scaled as the base profile scales the paper's (60 h of 3v2 at the paper's 30 h is twice the base's)."""
    from keepaway_lite.lab.protocol import PROFILES

    prof = PROFILES[base] if isinstance(base, str) else base
    paper = dict(PROFILES["paper"].hours)
    hours = tuple((task, float(h * reading.hours[task] / paper[task]) if task in reading.hours else h)
                  for task, h in prof.hours)
    return replace(prof, name=f"{prof.name}/{reading.name}", hours=hours)


def reading_params(reading: Reading) -> Any:
    from keepaway_lite.lab.protocol import LearnParams

    return LearnParams(**dict(reading.params))


def run_reading(name: str, out: str | Path, workers: int = 1, progress: bool = True,
                baseline_episodes: int = 1000, base: Any = "paper", seeds: int | None = None) -> dict[str, Any]:
    """Run the reading ``name`` into ``out`` (resumable, like ``reproduce``) and draw its figures; ``base``
    and ``seeds`` shrink it for tests (the study itself: the paper profile, its 5 seeds)."""
    from keepaway_lite._validate import check_choice
    from keepaway_lite.lab.experiments import reproduce
    from keepaway_lite.viz.run_figures import write_run_figures

    reading = READINGS[check_choice("reading", name, tuple(READINGS))]
    metrics = reproduce(reading_profile(reading, base), seeds=seeds, workers=workers, out_dir=out,
                        params=reading_params(reading),
                        baseline_episodes=baseline_episodes, progress=progress, keep_policies="reused",
                        arms=reading.arms)
    write_run_figures(out, metrics)
    return metrics


# --------------------------------------------------------------------------- the summary


def _paired(metrics: Mapping[str, Any], task: str, metric: str) -> dict[str, Any] | None:
    if ":" in metric:
        pair, name = metric.split(":", 1)
        return (metrics.get("paired_arms", {}).get(pair, {}).get(task) or {}).get(name)
    return (metrics.get("paired", {}).get(task) or {}).get(metric)


def _fmt(stat: Mapping[str, Any] | None, unit: str) -> str:
    if not stat or stat.get("mean") is None:
        return "n/a"
    lo, hi = stat.get("ci_low"), stat.get("ci_high")
    ci = f" [{lo:+.2f}, {hi:+.2f}]" if lo is not None and hi is not None and math.isfinite(lo) else ""
    return f"{stat['mean']:+.2f}{ci} {unit}"


def meets_paper(metrics: Mapping[str, Any], task: str) -> bool | None:
    """Whether a run's reuse arm meets :data:`PAPER_CRITERION` in ``task`` (None: not measured)."""
    jump, asym = _paired(metrics, task, "jump_start_s"), _paired(metrics, task, "asymptote_s")
    if not jump or not asym or jump.get("mean") is None or asym.get("mean") is None:
        return None
    c = PAPER_CRITERION[task]
    low = jump.get("ci_low")
    return bool(jump["mean"] >= c["jump"] and low is not None and low > 0 and asym["mean"] >= c["asymptote"])


def summary_rows(runs: Mapping[str, Mapping[str, Any]]) -> list[dict[str, str]]:
    """One row per run and task: the paired differences and the paper criterion."""
    rows = []
    for name, m in runs.items():
        for task in ("4v3", "5v4"):
            verdict = meets_paper(m, task)
            rows.append({
                "reading": name, "task": task,
                "jump": _fmt(_paired(m, task, "jump_start_s"), "s"),
                "asymptote": _fmt(_paired(m, task, "asymptote_s"), "s"),
                "threshold": _fmt(_paired(m, task, "time_to_threshold_censored_h"), "h"),
                "value": _fmt(_paired(m, task, "value - scratch:jump_start_s"), "s"),
                "paper": {None: "not measured", True: "yes", False: "no"}[verdict],
            })
    return rows


def judged_predictions(runs: Mapping[str, Mapping[str, Any]]) -> list[dict[str, str]]:
    """Every prediction of every reading that ran, with the measured mean and held / failed."""
    out = []
    for name, reading in READINGS.items():
        m = runs.get(name)
        for p in reading.predictions:
            stat = _paired(m, p.task, p.metric) if m is not None else None
            mean = None if not stat else stat.get("mean")
            verdict = "not run" if m is None else ("not measured" if mean is None else
                                                   ("held" if p.holds(mean) else "FAILED"))
            out.append({"reading": name, "prediction": p.text, "measured": "n/a" if mean is None else f"{mean:+.2f}",
                        "verdict": verdict})
    return out


PAPER_JUMP_4V3 = 1.5
"""The paper's 4v3 jump-start of reuse over scratch (s): reuse near 7 s from the start against
scratch's 5.5 s (section 4.4.2, Figure 2), the yardstick of :func:`source_share`."""


def source_share(baseline: Mapping[str, Any] | None, source: Mapping[str, Any] | None) -> float | None:
    """The share of the missing 4v3 jump-start that the stronger source explains (the plan's
    formula): (jump(source-60h) - jump(paper)) / (1.5 - jump(paper)); None when either is missing."""
    jumps = [(_paired(m, "4v3", "jump_start_s") or {}).get("mean") if m else None for m in (baseline, source)]
    if None in jumps or PAPER_JUMP_4V3 == jumps[0]:
        return None
    return (jumps[1] - jumps[0]) / (PAPER_JUMP_4V3 - jumps[0])


def checkpoint_rows(folder: str | Path, metrics: Mapping[str, Any]) -> list[dict[str, str]]:
    """Reuse minus scratch of the frozen greedy policies (the greedy checkpoints: no exploration, no
    learning), paired by seed, at the first checkpoint after the start and at the last, per task: the
    curve the paper's figures may have drawn, beside the behaviour curve's jump-start and asymptote."""
    from keepaway_lite.lab.metrics import load_checkpoints
    from keepaway_lite.lab.stats import paired_difference

    rows = []
    for task in ("4v3", "5v4"):
        pairs = {}
        for seed in metrics.get("seeds", ()):
            cps = [load_checkpoints(folder, f"{task}-{arm}-s{seed}") for arm in ("reuse", "scratch")]
            if None not in cps and len(cps[0].hours) >= 2 and len(cps[1].hours) == len(cps[0].hours):
                pairs[seed] = cps
        if not pairs:
            continue
        any_cps = next(iter(pairs.values()))[0]
        for label, index in (("first checkpoint after the start", 1), ("last checkpoint", -1)):
            diff = paired_difference({s: float(c[0].mean_s[index]) for s, c in pairs.items()},
                                     {s: float(c[1].mean_s[index]) for s, c in pairs.items()})
            rows.append({"task": task, "when": f"{label} ({float(any_cps.hours[index]):.0f} h)",
                         "diff": _fmt(diff.as_dict(), "s"),
                         "behaviour": _fmt(_paired(metrics, task, "jump_start_s" if index == 1 else "asymptote_s"),
                                           "s")})
    return rows


PROTOCOLS = (("paper's schedule", "value"), ("epsilon 0.01", "epsilon"))
"""The two exploration protocols of the value-transfer comparison: a label and the run that holds
it in :func:`load_runs` (``value``: data/value-transfer; ``epsilon``: the reading)."""


def _arm_stat(m: Mapping[str, Any], task: str, arm: str, metric: str) -> str:
    stat = (m.get("arms", {}).get(f"{task}/{arm}") or {}).get(metric)
    if isinstance(stat, Mapping):
        stat = stat.get("mean")
    return "n/a" if stat is None or not math.isfinite(float(stat)) else f"{float(stat):.2f}"


def protocol_rows(runs: Mapping[str, Mapping[str, Any]]) -> list[dict[str, str]]:
    """Scratch, reuse and value transfer under both exploration protocols, per task: each arm's
    jump-start, asymptote, time to threshold (censored) and total time (the source's hours added),
    and its paired jump-start over scratch."""
    rows = []
    for label, key in PROTOCOLS:
        m = runs.get(key)
        if not m:
            continue
        for task in ("4v3", "5v4"):
            for arm in ("scratch", "reuse", "value"):
                if f"{task}/{arm}" not in m.get("arms", {}):
                    continue
                pair = None if arm == "scratch" else (_paired(m, task, "jump_start_s") if arm == "reuse" else
                                                      _paired(m, task, "value - scratch:jump_start_s"))
                rows.append({"protocol": label, "task": task, "arm": arm,
                             "jump": _arm_stat(m, task, arm, "jump_start_s"),
                             "asymptote": _arm_stat(m, task, arm, "asymptote_s"),
                             "threshold": _arm_stat(m, task, arm, "time_to_threshold_censored_h"),
                             # a scratch arm stands on no source: its total time is its time to threshold
                             "total": _arm_stat(m, task, arm, "time_to_threshold_censored_h" if arm == "scratch"
                                                else "total_time_to_threshold_h"),
                             "paired": "" if arm == "scratch" else _fmt(pair, "s")})
    return rows


def _table(rows: Sequence[Mapping[str, str]], columns: Sequence[tuple[str, str]]) -> str:
    head = "| " + " | ".join(t for _, t in columns) + " |\n|" + "---|" * len(columns) + "\n"
    return head + "".join("| " + " | ".join(str(r[k]) for k, _ in columns) + " |\n" for r in rows)


def summary_markdown(runs: Mapping[str, Mapping[str, Any]]) -> str:
    """:func:`summary_rows` as a Markdown table (results.md, notebook 07)."""
    return _table(summary_rows(runs), [("reading", "reading"), ("task", "task"), ("jump", "jump-start"),
                                       ("asymptote", "asymptote"), ("threshold", "time to threshold"),
                                       ("value", "value - scratch jump-start"), ("paper", "paper?")])


def predictions_markdown(runs: Mapping[str, Mapping[str, Any]]) -> str:
    """:func:`judged_predictions` as a Markdown table."""
    return _table(judged_predictions(runs), [("reading", "reading"), ("prediction", "prediction"),
                                             ("measured", "measured mean"), ("verdict", "verdict")])


def protocols_markdown(runs: Mapping[str, Mapping[str, Any]]) -> str:
    """:func:`protocol_rows` as a Markdown table (results.md, notebook 08)."""
    return _table(protocol_rows(runs), [("protocol", "protocol"), ("task", "task"), ("arm", "arm"),
                                        ("jump", "jump-start"), ("asymptote", "asymptote"),
                                        ("threshold", "time to threshold (h)"), ("total", "total time (h)"),
                                        ("paired", "jump-start over scratch")])


BASELINE = "paper (data/paper)"
"""The name of the baseline run (the paper as the kit reads it) in :func:`load_runs`."""


def load_runs(study: Path, baseline: Path | None, value: Path | None) -> dict[str, dict[str, Any]]:
    """The metrics of the baseline (:data:`BASELINE`: data/paper with data/value-transfer's value arm),
    of data/value-transfer itself (``"value"``, when ``value`` holds a run) and of every reading that has
    a folder in ``study``; ``baseline`` or ``value`` None leaves that run out."""
    from keepaway_lite.lab.metrics import load_metrics

    runs: dict[str, dict[str, Any]] = {}
    if value is not None and (value / "metrics.json").is_file():
        runs["value"] = load_metrics(value / "metrics.json")
    if baseline is not None and (baseline / "metrics.json").is_file():
        base = load_metrics(baseline / "metrics.json")
        if "value" in runs:
            base = {**base, "paired_arms": runs["value"].get("paired_arms", {})}
        runs[BASELINE] = base
    for name in READINGS:
        path = study / name / "metrics.json"
        if path.is_file():
            runs[name] = load_metrics(path)
    return runs


def write_summary(study: str | Path, baseline: str | Path | None = "data/paper",
                  value: str | Path | None = "data/value-transfer") -> Path:
    """Write ``results.md`` and the readings' figures into ``study``; returns the results file."""
    from keepaway_lite.lab.safe_io import atomic_write

    folder = Path(study)
    runs = load_runs(folder, Path(baseline) if baseline else None, Path(value) if value else None)
    readings = {k: v for k, v in runs.items() if k in READINGS}
    judged = {k: v for k, v in runs.items() if k in READINGS or k == BASELINE}
    lines = ["# The study's results (generated by `python -m keepaway_lite study summary`)", "",
             f"The plan: [{PLAN_FILE}]({PLAN_FILE}), each round's dated section committed before that round's runs "
             "(a test checks it for every reading).", "",
             "Reuse minus scratch (and value transfer minus scratch), paired by seed, mean [95% interval] over "
             "the seeds; 'paper' says whether the reading meets the plan's criterion of reproducing the paper's "
             "reuse curve (jump-start at least 1.0 s in 4v3 / 0.5 s in 5v4 with its interval above 0, and the "
             "asymptote no more than 0.5 s below scratch).", ""]
    lines.append(summary_markdown(judged))
    lines += ["", "## The predictions, judged", ""]
    lines.append(predictions_markdown(readings))
    if baseline and BASELINE in runs:
        cps = checkpoint_rows(Path(baseline), runs[BASELINE])
        if cps:
            lines += ["", "## The greedy policies: the baseline's checkpoints (no new run)", "",
                      "Reuse minus scratch of the frozen greedy policies (25 episodes each, no exploration), paired "
                      "by seed, beside the behaviour curve's jump-start (first hour) and asymptote (last 5 h).", ""]
            lines.append(_table(cps, [("task", "task"), ("when", "checkpoint"), ("diff", "greedy: reuse - scratch"),
                                      ("behaviour", "behaviour curve: reuse - scratch")]))
    share = source_share(runs.get(BASELINE), runs.get("source-60h"))
    if share is not None:
        lines += ["", "## How much of the missing jump-start is the source's", "",
                  f"The plan's share (jump(source-60h) - jump(paper)) / ({PAPER_JUMP_4V3} - jump(paper)) in 4v3, "
                  "the part of the gap between the kit's jump-start and the paper's that training the 3v2 source "
                  f"twice as long closes: **{share:+.0%}** (negative: the jump-start fell). The 3v2 source's "
                  f"asymptote (last 5 h): {_arm_stat(runs['source-60h'], '3v2', 'scratch', 'asymptote_s')} s "
                  f"after 60 h against {_arm_stat(runs[BASELINE], '3v2', 'scratch', 'asymptote_s')} s after 30 h "
                  "(the paper: about 25 s).", ""]
    prot = protocol_rows(runs)
    if prot:
        lines += ["", "## Value transfer and Policy Reuse under both exploration protocols", "",
                  "Each arm's mean over the seeds (s; hours for the times), and its jump-start over scratch "
                  "paired by seed. Total time adds the source's training hours (3v2 30 h for 4v3; 3v2 30 h "
                  "and 4v3 50 h for 5v4) to the time to threshold, censored at the trial's end.", ""]
        lines.append(protocols_markdown(runs))
    provenance = {name: {"commit": m.get("provenance", {}).get("git_commit"),
                         "clean": m.get("provenance", {}).get("git_clean")} for name, m in runs.items()}
    lines += ["", "## Provenance", "", "```json", json.dumps(provenance, indent=1), "```", ""]
    path = folder / "results.md"
    atomic_write(path, "\n".join(lines))
    from keepaway_lite.viz.study_figures import write_reading_figures

    for r in sorted({reading.round for reading in READINGS.values()}):
        runs_r = {k: v for k, v in judged.items() if k not in READINGS or READINGS[k].round == r}
        write_reading_figures(folder, runs_r, baseline, "" if r == 1 else f"_round{r}")
    return path


# --------------------------------------------------------------------------- the command


def _cmd_study(args: argparse.Namespace) -> int:
    if args.action == "run":
        if not args.reading:
            raise ValueError(f"study run needs a reading, one of {', '.join(READINGS)}")
        out = Path(args.out) if args.out else Path("results") / "study" / args.reading
        run_reading(args.reading, out, workers=args.workers, progress=not args.no_progress)
        print(f"reading {args.reading}: trials, metrics and figures in {out}/")
        return 0
    path = write_summary(args.study, args.baseline or None, args.value or None)
    print(f"the study's results: {path}")
    return 0


def register(sub: Any) -> None:
    import os

    p = sub.add_parser("study", help="the pre-registered study of the paper's Policy Reuse result (data/study)")
    p.add_argument("action", choices=("run", "summary"), help="run one reading, or summarise the study")
    p.add_argument("reading", nargs="?", default=None, help=f"with run: one of {', '.join(READINGS)}")
    p.add_argument("--out", default=None, help="run: output folder (default: results/study/<reading>)")
    p.add_argument("--workers", type=int, default=max(1, os.cpu_count() or 1), help="run: local worker processes")
    p.add_argument("--no-progress", action="store_true", help="run: no progress bar")
    p.add_argument("--study", default="data/study", help="summary: the folder of the readings (default: data/study)")
    p.add_argument("--baseline", default="data/paper", help="summary: the paper reading's run (default: data/paper)")
    p.add_argument("--value", default="data/value-transfer",
                   help="summary: the run holding the paper reading's value arm (default: data/value-transfer)")
    p.set_defaults(func=_cmd_study)
