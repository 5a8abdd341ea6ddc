"""Learning curves with bands: smoothing, mean and 95% band across runs, a common x grid.

Generic: the navigation notebooks (x = episodes) and the Keepaway experiments
(x = hours of simulated training, irregular per run) both use it. Pure functions
on arrays, plus :func:`plot_curves` drawing on a matplotlib ``Axes`` passed in.
"""
from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from keepaway_lite._validate import check_int, check_range

#: Two-sided 95% quantile of the standard normal (the band is mean +- Z95 * standard error).
Z95: float = 1.959963984540054


def moving_average(y: Sequence[float] | np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over the last ``window`` points (fewer at the start); same length as ``y``.

    Along the last axis, so a (runs, N) array is smoothed run by run. ``window`` >= 1.
    """
    check_int("window", window, 1)
    a = np.asarray(y, dtype=float)
    if window == 1 or a.shape[-1] == 0:
        return a.copy()
    c = np.cumsum(a, axis=-1)
    out = c.copy()
    out[..., window:] = c[..., window:] - c[..., :-window]
    counts = np.minimum(np.arange(1, a.shape[-1] + 1), window)
    return out / counts


def mean_and_band(runs: Sequence[Sequence[float]] | np.ndarray, level: float = 0.95) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean over runs (axis 0) and the band mean +- q * std / sqrt(n) of the mean.

    ``runs`` has shape (n_runs, N); with one run the band has zero width. For
    ``level`` = 0.95, q is Student's t quantile with n - 1 degrees of freedom
    (:func:`keepaway_lite.stats.t975`: few seeds give honest, wide bands); other
    levels in (0, 1) use the normal quantile.
    """
    from keepaway_lite.stats import t975

    check_range("level", level, 0.0, 1.0, low_open=True, high_open=True)
    a = np.atleast_2d(np.asarray(runs, dtype=float))
    mean = a.mean(axis=0)
    if a.shape[0] < 2:
        return mean, mean.copy(), mean.copy()
    q = t975(a.shape[0] - 1) if level == 0.95 else _normal_quantile(0.5 + level / 2)
    half = q * a.std(axis=0, ddof=1) / np.sqrt(a.shape[0])
    return mean, mean - half, mean + half


BASELINE_STYLES: dict[str, Any] = {"random": ":", "pass-k2": "--", "hold": "-.", "hand-coded": (0, (5, 1, 1, 1))}
"""Line style of each benchmark policy drawn by :func:`draw_baselines`."""


def draw_baselines(ax: Any, baselines: Mapping[str, float] | None) -> Any:
    """Horizontal grey lines at the mean episode duration (s) of each benchmark policy."""
    for name, value in (baselines or {}).items():
        ax.axhline(value, color="grey", linestyle=BASELINE_STYLES.get(name, "-."), linewidth=1,
                   label=f"{name} ({value:.2f} s)")
    return ax


def _normal_quantile(p: float) -> float:
    """Inverse standard normal CDF by bisection on erf (no SciPy)."""
    from math import erf, sqrt

    lo, hi = -10.0, 10.0
    for _ in range(100):
        mid = (lo + hi) / 2
        if 0.5 * (1 + erf(mid / sqrt(2))) < p:
            lo = mid
        else:
            hi = mid
    return (lo + hi) / 2


def common_grid(xs: Sequence[np.ndarray], ys: Sequence[np.ndarray], n_points: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """Put runs with their own x (increasing) on one grid over the x range all runs cover.

    Returns ``(grid, values)`` with values of shape (n_runs, n_points), linear interpolation.
    """
    check_int("n_points", n_points, 2)
    if len(xs) != len(ys) or not xs:
        raise ValueError(f"xs and ys must be non-empty and of one length, got {len(xs)} and {len(ys)}")
    lo = max(float(np.min(x)) for x in xs)
    hi = min(float(np.max(x)) for x in xs)
    if not hi > lo:
        raise ValueError(f"runs must share an x range, got [{lo}, {hi}]")
    grid = np.linspace(lo, hi, n_points)
    return grid, np.array([np.interp(grid, np.asarray(x, float), np.asarray(y, float)) for x, y in zip(xs, ys)])


def plot_curves(
    ax: Any,
    x: Sequence[float] | np.ndarray,
    runs_by_label: Mapping[str, Sequence[Sequence[float]] | np.ndarray],
    window: int = 1,
    band: bool = True,
    colors: Mapping[str, str] | None = None,
    xlabel: str = "",
    ylabel: str = "",
    title: str = "",
    legend: bool = True,
) -> Any:
    """One mean curve (and 95% band across runs) per label on ``ax``.

    Each value of ``runs_by_label`` has shape (n_runs, len(x)) (or (len(x),) for one
    run); runs are smoothed with :func:`moving_average` (``window``) before averaging.
    """
    x = np.asarray(x, dtype=float)
    for i, (label, runs) in enumerate(runs_by_label.items()):
        a = np.atleast_2d(np.asarray(runs, dtype=float))
        if a.shape[1] != x.size:
            raise ValueError(f"runs for {label!r} must have {x.size} points per run, got {a.shape[1]}")
        mean, lo, hi = mean_and_band(moving_average(a, window))
        color = (colors or {}).get(label, f"C{i}")
        ax.plot(x, mean, color=color, label=f"{label}" + (f" ({a.shape[0]} runs)" if a.shape[0] > 1 and band else ""))
        if band and a.shape[0] > 1:
            ax.fill_between(x, lo, hi, color=color, alpha=0.2, linewidth=0)
    if xlabel:
        ax.set_xlabel(xlabel)
    if ylabel:
        ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    if legend:
        ax.legend(loc="best", fontsize=8)
    return ax
