"""Small statistics used across the kit: means with Student-t confidence intervals.

Pure functions on numpy arrays; no SciPy needed. The t quantiles are the
two-sided 95% values (0.975 quantile) for 1..30 degrees of freedom, and the
normal value beyond.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

_T975 = (
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
    2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
    2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
)


def t975(dof: int) -> float:
    """The 0.975 quantile of Student's t with ``dof`` degrees of freedom (>= 1)."""
    if dof < 1:
        raise ValueError(f"dof must be >= 1, got {dof}")
    return _T975[dof - 1] if dof <= len(_T975) else 1.96


@dataclass(frozen=True)
class MeanCI:
    """A sample mean with its 95% confidence interval (Student t) and spread."""

    mean: float
    low: float
    high: float
    std: float
    n: int

    @property
    def half_width(self) -> float:
        """Half the width of the interval (same unit as the mean)."""
        return (self.high - self.low) / 2.0

    def as_dict(self) -> dict[str, float | int]:
        return {"mean": self.mean, "ci_low": self.low, "ci_high": self.high, "std": self.std, "n": self.n}

    def overlaps(self, other: "MeanCI") -> bool:
        """Whether the two 95% intervals overlap."""
        return not (self.high < other.low or other.high < self.low)


def mean_ci(values: np.ndarray | list[float]) -> MeanCI:
    """Mean and 95% t-interval of the finite entries of ``values``.

    With one value the interval is degenerate (low = high = mean, std 0); with
    none everything is NaN.
    """
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    n = int(x.size)
    if n == 0:
        nan = float("nan")
        return MeanCI(nan, nan, nan, nan, 0)
    m = float(x.mean())
    if n == 1:
        return MeanCI(m, m, m, 0.0, 1)
    sd = float(x.std(ddof=1))
    h = t975(n - 1) * sd / math.sqrt(n)
    return MeanCI(m, m - h, m + h, sd, n)
