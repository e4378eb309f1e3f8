"""Pins of the master that kill mutants which survived ``scripts/mutation_run.py master``
(docs/mutation.md)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from ccpp_cosim.master.runner import RunResult


def result(start: float, end: float, wall: float, init: float) -> RunResult:
    return RunResult(system="s", mode="in-process", algorithm="gauss-seidel", csv=Path("s.csv"),
                     steps=10, end_time=end, wall_time=wall, signals=[], start_time=start,
                     init_time=init)


def test_real_time_factors_are_simulated_seconds_per_wall_second() -> None:
    """What run.json and the README quote: (t_end − t_start) / wall time, with and without the
    initialisation; a run that took no measurable time is infinitely fast, not a division error."""
    run = result(start=0.5, end=3.0, wall=4.5, init=1.5)
    assert run.real_time_factor == pytest.approx(2.5 / 4.5, rel=1e-15)
    assert run.stepping_real_time_factor == pytest.approx(2.5 / 3.0, rel=1e-15)
    assert result(0.0, 1.0, 0.0, 0.0).real_time_factor == math.inf
    assert result(0.0, 1.0, 2.0, 2.0).stepping_real_time_factor == math.inf
