"""Tests that killed survivors of the mutation runs of the linkage's compiled step
(ccpp_cosim/linkage/stepping.py, issue #19; docs/mutation.md)."""

import pytest

from ccpp_cosim.linkage import SwashPlateLinkage

MAX_RATE = 2000.0      # pulse/s
DT = 0.01              # s


@pytest.mark.parametrize("saturated", [1, 2, 3])
def test_a_saturated_pulse_rate_is_named_for_its_own_actuator_alone(saturated: int) -> None:
    """Each actuator's saturation is its own: the actuator commanded above the maximum moves at
    the maximum and is the only one the warning names; the others move at their own rates."""
    rates = {j: (1e6 if j == saturated else 500.0) for j in (1, 2, 3)}
    model = SwashPlateLinkage(manual=True, max_pulse_rate=MAX_RATE, overtravel=90.0,
                              **{f"pulse_rate_{j}": rates[j] for j in rates},
                              **{f"direction_{j}": 1 for j in rates})
    model.initialize(0.0)
    start = {j: getattr(model, f"pulses_{j}") for j in rates}
    model.step(0.0, DT)
    for j in rates:
        expected = MAX_RATE * DT if j == saturated else rates[j] * DT
        assert getattr(model, f"pulses_{j}") - start[j] == expected
    named = [j for j in rates if any(f"pulse_rate_{j} =" in w and "saturated" in w
                                     for w in model.warnings)]
    assert named == [saturated]
