from __future__ import annotations

import argparse
from dataclasses import dataclass, field

import pytest

from keepaway_lite._config import add_dataclass_arguments, dataclass_from_args
from keepaway_lite._validate import check_choice, check_int, check_range


def test_messages_name_parameter_range_and_value():
    with pytest.raises(ValueError, match=r"^psi must be in \[0, 1\], got 1.2$"):
        check_range("psi", 1.2, 0.0, 1.0)
    with pytest.raises(ValueError, match=r"^v must be in \(0, 1\], got 0$"):
        check_range("v", 0.0, 0.0, 1.0, low_open=True)
    with pytest.raises(ValueError, match=r"alpha must be in \(0, inf\)"):
        check_range("alpha", -1, 0.0, None, low_open=True)
    with pytest.raises(ValueError, match="nan"):
        check_range("x", float("nan"), 0.0, 1.0)
    assert check_range("psi", 1.0, 0.0, 1.0) == 1.0


def test_int_and_choice():
    with pytest.raises(ValueError, match="n must be an integer"):
        check_int("n", 2.5)
    with pytest.raises(ValueError, match=r"n must be in \[2, inf\), got 1"):
        check_int("n", 1, 2)
    with pytest.raises(ValueError, match="policy must be one of 'a', 'b', got 'c'"):
        check_choice("policy", "c", ("a", "b"))


@dataclass(frozen=True)
class _P:
    alpha: float = field(default=0.5, metadata={"help": "step size"})
    name: str = "x"
    fast: bool = False
    widths: tuple[float, ...] = (1.0, 2.0)


def test_dataclass_command_line_round_trip():
    parser = argparse.ArgumentParser()
    add_dataclass_arguments(parser, _P)
    args = parser.parse_args(["--alpha", "0.25", "--fast", "--widths", "3", "4"])
    p = dataclass_from_args(_P, args)
    assert p == _P(alpha=0.25, name="x", fast=True, widths=(3.0, 4.0))
    assert dataclass_from_args(_P, parser.parse_args([])) == _P()
