"""The study's picture: each reading's reuse curve over the paper reading's scratch band, per task.

One figure per task (``figure_readings_4v3.png``, ``figure_readings_5v4.png``): the scratch arm
of the baseline run (data/paper) as its mean and 95% band over the seeds, its reuse arm as a
dashed line, every reading of the study (:mod:`keepaway_lite.course.study`) that ran as a line
of its own colour (with its own scratch curve dotted in that colour when the reading changes the
scratch arm too), and the paper's reported values for the task as markers.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np

TASKS = ("4v3", "5v4")
COLOURS = ("#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#a6761d", "#e6ab02")


def _arm_band(folder: Path, metrics: Mapping[str, Any], task: str, arm: str) -> Any | None:
    from keepaway_lite.lab.experiments import described_run
    from keepaway_lite.lab.metrics import arm_band

    prof, trials = described_run(metrics)
    if not any(t.task == task and t.arm == arm for t in trials):
        return None
    return arm_band(folder, trials, task, arm, prof.bin_hours)


def reading_figure(task: str, runs: Mapping[str, tuple[Path, Mapping[str, Any]]], baseline: str) -> Any:
    """The figure of ``task``; ``runs`` maps a run's name to (its folder, its metrics); ``baseline`` names
    the run whose scratch band and reuse curve are drawn first."""
    import matplotlib.pyplot as plt

    from keepaway_lite.viz.paper_values import paper_values

    fig, ax = plt.subplots(figsize=(8.0, 4.6), dpi=100)
    base_folder, base_metrics = runs[baseline]
    scratch = _arm_band(base_folder, base_metrics, task, "scratch")
    if scratch is not None:
        ok = np.asarray(scratch.n) == scratch.seeds
        ax.fill_between(scratch.x[ok], scratch.low[ok], scratch.high[ok], color="0.8", label="scratch, 95% band")
        ax.plot(scratch.x[ok], scratch.mean[ok], color="0.35", lw=1.5, label="scratch (paper reading)")
    reuse = _arm_band(base_folder, base_metrics, task, "reuse")
    if reuse is not None:
        ax.plot(reuse.x, reuse.mean, color="black", lw=1.6, ls="--", label="reuse (paper reading)")
    for colour, (name, (folder, metrics)) in zip(COLOURS, ((k, v) for k, v in runs.items() if k != baseline)):
        band = _arm_band(folder, metrics, task, "reuse")
        if band is not None:
            ax.plot(band.x, band.mean, color=colour, lw=1.4, label=f"reuse: {name}")
        own = _arm_band(folder, metrics, task, "scratch")
        if own is not None and scratch is not None and not (
                own.mean.shape == scratch.mean.shape and np.allclose(own.mean, scratch.mean, equal_nan=True)):
            # a reading that changes the scratch arm too (the source's hours, the exploration): its own
            # scratch curve, dotted, so its reuse curve is read against it and not against the band
            ax.plot(own.x, own.mean, color=colour, lw=1.2, ls=":", label=f"scratch: {name}")
    named: set[str] = set()
    for p in paper_values(task, ("scratch", "reuse")):
        h = 0.5 * (p.hours[0] + p.hours[1])
        s = 0.5 * (p.seconds[0] + p.seconds[1])
        ax.errorbar([h], [s], yerr=[[s - p.seconds[0]], [p.seconds[1] - s]], fmt="D" if p.subject == "reuse" else "o",
                    color="crimson", ms=6, capsize=3,
                    label=None if p.subject in named else f"the paper: {p.subject}")
        named.add(p.subject)
    ax.set_xlabel("training time, simulated hours")
    ax.set_ylabel("mean episode duration, s")
    ax.set_title(f"{task}: each reading's reuse curve over the scratch band (5 seeds each)", fontsize=11)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9, frameon=False)
    fig.tight_layout()
    return fig


def write_reading_figures(study: str | Path, metrics_by_run: Mapping[str, Mapping[str, Any]],
                          baseline_dir: str | Path | None, suffix: str = "") -> list[Path]:
    """Write ``figure_readings<suffix>_<task>.png`` into ``study`` for the runs given (the baseline's folder
    is ``baseline_dir``, every other run's is ``study/<name>``); returns the paths written."""
    import matplotlib.pyplot as plt

    from keepaway_lite.lab.safe_io import save_figure

    folder = Path(study)
    runs = {}
    baseline = None
    for name, m in metrics_by_run.items():
        if name.startswith("paper") and baseline_dir is not None:
            runs[name] = (Path(baseline_dir), m)
            baseline = name
        else:
            runs[name] = (folder / name, m)
    if baseline is None:
        return []
    paths = []
    for task in TASKS:
        fig = reading_figure(task, runs, baseline)
        path = folder / f"figure_readings{suffix}_{task}.png"
        save_figure(fig, path, dpi=90, bbox_inches="tight")
        plt.close(fig)
        paths.append(path)
    return paths
