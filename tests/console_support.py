"""Helpers of the console's browser tests: a console on a system, its run's time and values."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ccpp_cosim.cli import parser
from ccpp_cosim.cli.console import open_console


def console(out: Path, *options: str, start: bool = True):
    args = parser().parse_args(["console", "--mode", "in-process", "--port", "0",
                                "--out", str(out), *options])
    session, server = open_console(args)
    if start:
        session.start()
    return session, server


def wait_sim(session, seconds: float, timeout: float = 120.0) -> None:
    """Until the run has advanced ``seconds`` of simulated time."""
    end = session.t + seconds
    deadline = time.monotonic() + timeout
    while session.t < end:
        assert session.running(), f"the run ended: {session.error}"
        assert time.monotonic() < deadline, f"the run did not reach t = {end} s"
        time.sleep(0.02)


def latest(session, signal: str) -> float:
    row = session.ring.latest()
    return float(row[2 + session.signals.index(signal)])


def rows_between(session, t_from: float, t_to: float) -> np.ndarray:
    rows, _, _ = session.ring.since(0)
    return rows[(rows[:, 0] >= t_from - 1e-12) & (rows[:, 0] <= t_to + 1e-12)]


def column(session, rows: np.ndarray, signal: str) -> np.ndarray:
    return rows[:, 2 + session.signals.index(signal)]


def applied_step(session, action: str) -> int:
    """The base step at which the last ``action`` was applied."""
    for _ in range(1500):
        steps = [e.step for e in session.log if e.action == action]
        if steps:
            return steps[-1]
        time.sleep(0.02)
    raise AssertionError(f"no {action} reached the controller")
