"""Validation where values enter: messages name the parameter, the allowed range and the value.

Example: ``check_range("psi", 1.2, 0.0, 1.0)`` raises
``ValueError("psi must be in [0, 1], got 1.2")``.
"""
from __future__ import annotations

import math
from typing import Any, Iterable


def _fmt(x: float) -> str:
    if isinstance(x, float) and x.is_integer() and math.isfinite(x):
        return str(int(x))
    return repr(x) if isinstance(x, str) else str(x)


def check_range(
    name: str,
    value: float,
    low: float | None = None,
    high: float | None = None,
    *,
    low_open: bool = False,
    high_open: bool = False,
    finite: bool = False,
) -> float:
    """Return ``value`` if it lies in the interval, else raise ValueError naming ``name``.

    Bounds are inclusive unless ``low_open`` / ``high_open``; ``None`` means unbounded.
    NaN is always rejected; infinity too when ``finite`` ("hours must be a finite number in
    (0, inf), got inf").
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number in {_interval(low, high, low_open, high_open)}, "
                         f"got {value!r}") from None
    bad = math.isnan(v)
    if low is not None:
        bad = bad or (v <= low if low_open else v < low)
    if high is not None:
        bad = bad or (v >= high if high_open else v > high)
    if bad:
        raise ValueError(f"{name} must be in {_interval(low, high, low_open, high_open)}, got {_fmt(value)}")
    if finite and math.isinf(v):
        raise ValueError(f"{name} must be a finite number in {_interval(low, high, low_open, high_open)}, "
                         f"got {_fmt(value)}")
    return value


def _interval(low: float | None, high: float | None, low_open: bool, high_open: bool) -> str:
    """The interval of a message, "[0, 1]" or "(0, inf)" (made only when a value is refused: a run checks
    every episode's seed, and the accepted values need no sentence)."""
    lo_b = "(" if low_open or low is None else "["
    hi_b = ")" if high_open or high is None else "]"
    lo_s = "-inf" if low is None else _fmt(low)
    hi_s = "inf" if high is None else _fmt(high)
    return f"{lo_b}{lo_s}, {hi_s}{hi_b}"


def check_int(name: str, value: Any, low: int | None = None, high: int | None = None) -> int:
    """Return ``value`` if it is an integer in [low, high] (inclusive), else raise ValueError."""
    if isinstance(value, bool) or not isinstance(value, (int,)) and not (
        hasattr(value, "__index__")
    ):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    v = int(value)
    check_range(name, v, low, high)
    return v


def check_choice(name: str, value: Any, choices: Iterable[Any]) -> Any:
    """Return ``value`` if it is one of ``choices``, else raise ValueError listing them."""
    options = list(choices)
    if value not in options:
        listed = ", ".join(repr(c) for c in options)
        raise ValueError(f"{name} must be one of {listed}, got {value!r}")
    return value
