"""Wall-clock pacing with a simulated clock: deadlines, overruns, lateness and jitter by hand."""

from __future__ import annotations

import math

import pytest

from ccpp_cosim.hw.pacing import WallClockPacer


TICK = 1e-6      # s per clock reading
TOL = 2e-5       # s: a few readings per step


class FakeClock:
    """A wall clock that moves when the run computes or sleeps (sleep overshoots by
    ``overshoot`` seconds, as an OS sleep does) and by 1 µs per reading (a poll costs time)."""

    def __init__(self, overshoot: float = 0.0) -> None:
        self.now = 100.0
        self.overshoot = overshoot
        self.sleeps = 0

    def __call__(self) -> float:
        self.now += TICK
        return self.now

    def sleep(self, seconds: float) -> None:
        self.sleeps += 1
        self.now += seconds + self.overshoot

    def compute(self, seconds: float) -> None:
        self.now += seconds


def paced_run(compute_times: list[float], dt: float, clock: FakeClock,
              **options) -> WallClockPacer:
    pacer = WallClockPacer(clock=clock, sleep=clock.sleep, **options)
    pacer.start()
    for k, cost in enumerate(compute_times):
        clock.compute(cost)
        pacer.wait((k + 1) * dt)
    return pacer


def test_steps_end_on_the_wall_grid_and_an_overrun_does_not_shift_it() -> None:
    clock = FakeClock()
    pacer = paced_run([0.002, 0.015, 0.001, 0.004, 0.012, 0.012], 0.01, clock)
    # ends: 0.01 | 0.025 (5 ms late) | 0.03 | 0.04 | 0.052 (2 ms) | 0.064 (4 ms, started late)
    report = pacer.report()
    assert report.steps == 6
    assert report.late_steps == 3
    assert report.worst_lateness == pytest.approx(0.005, abs=TOL)
    assert report.worst_late_step == 2
    lateness = [0.0, 0.005, 0.0, 0.0, 0.002, 0.004]
    mean = sum(lateness) / 6
    assert report.mean_lateness == pytest.approx(mean, abs=TOL)
    assert report.jitter_std == pytest.approx(
        math.sqrt(sum((x - mean) ** 2 for x in lateness) / 6), abs=TOL)
    assert report.wall_time == pytest.approx(0.064, abs=TOL)
    assert report.late_fraction == pytest.approx(0.5)
    assert "3 late" in report.summary()


def test_sleep_overshoot_is_absorbed_by_the_final_spin() -> None:
    clock = FakeClock(overshoot=3e-4)
    report = paced_run([0.001] * 10, 0.01, clock).report()
    # each sleep stops 0.2 ms short and overshoots by 0.3 ms: 0.1 ms late, within tolerance
    assert report.late_steps == 0 and report.worst_late_step is None
    assert report.worst_lateness == pytest.approx(1e-4, abs=TOL)
    assert report.jitter_std == pytest.approx(0.0, abs=TOL)


def test_a_sleep_that_wakes_late_makes_a_late_step() -> None:
    # issue #16: only steps already late when the pacer was entered were counted, so a run
    # reported "0 overruns, worst lateness 5.0 ms"
    clock = FakeClock(overshoot=5.2e-3)
    report = paced_run([0.001] * 10, 0.01, clock).report()
    # each sleep stops 0.2 ms short and overshoots by 5.2 ms: every step 5 ms late
    assert report.late_steps == 10 and report.late_fraction == 1.0
    assert report.worst_lateness == pytest.approx(5e-3, abs=TOL)
    assert report.worst_late_step is not None


def test_speed_scales_the_deadlines() -> None:
    clock = FakeClock()
    report = paced_run([0.0] * 4, 0.01, clock, speed=2.0, t_start=0.0).report()
    assert report.wall_time == pytest.approx(0.02, abs=TOL)
    assert report.late_steps == 0


@pytest.mark.parametrize("speed", [0.0, -1.0, math.inf, math.nan])
def test_bad_speed_is_refused(speed: float) -> None:
    with pytest.raises(ValueError, match="speed"):
        WallClockPacer(speed=speed)
