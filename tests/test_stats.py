from __future__ import annotations

import math

import numpy as np
import pytest

from keepaway_lite.stats import mean_ci, t975


def test_t_quantiles_known_values():
    assert t975(1) == pytest.approx(12.706)
    assert t975(4) == pytest.approx(2.776)
    assert t975(1000) == pytest.approx(1.96)
    with pytest.raises(ValueError, match="dof"):
        t975(0)


def test_mean_ci_matches_formula():
    x = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    ci = mean_ci(x)
    h = 2.776 * x.std(ddof=1) / math.sqrt(5)
    assert ci.mean == pytest.approx(3.0)
    assert ci.low == pytest.approx(3.0 - h)
    assert ci.high == pytest.approx(3.0 + h)
    assert ci.n == 5


def test_mean_ci_ignores_nan_and_handles_small_samples():
    assert mean_ci([np.nan, 2.0]).mean == 2.0
    assert mean_ci([2.0]).half_width == 0.0
    assert mean_ci([]).n == 0 and math.isnan(mean_ci([]).mean)


def test_coverage_of_the_interval_is_about_95_percent():
    # 2000 seeded samples of size 5 from N(0, 1): the t interval covers 0 in 95% of them.
    rng = np.random.default_rng(0)

    samples = rng.normal(size=(2000, 5))
    cover = np.mean([(c := mean_ci(s)).low <= 0.0 <= c.high for s in samples])
    # binomial sd at p = 0.95, n = 2000 is 0.0049: allow 4 sd
    assert abs(cover - 0.95) < 0.02
