"""Energy conservation of every BLDC mode over random operating points, and the average-value
mode's bus power against the switching model (issue #18: average-value motor energy).

Balance over a run of two random segments (a start or a change of reference, load, enable):

    electrical input = copper loss + work on the load + friction + Δ(½Jω² + magnetic energy)

Table 2's kt and ke differ by 0.17 %, so the conversion itself is that far from conservative:
the issue's 0.5 % there. With kt = ke what is left is each mode's integration error:
:data:`CONSERVATIVE_TOLERANCE`.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from ccpp_cosim.bldc import DEFAULTS, BldcMotor

from property_settings import bounded

KE = DEFAULTS.ke
STEP = 1e-3  # communication step [s]

segment = st.fixed_dictionaries({
    "v_ref": st.floats(0.0, 10.0),              # V
    "T_load": st.floats(-2.0, 6.0),             # N.m, negative: assisting (regenerating)
    "enable": st.booleans(),
    "duration": st.floats(0.005, 0.05),         # s
})
operating_point = st.fixed_dictionaries({
    "amp_mode": st.sampled_from([0, 1]),
    "direction": st.sampled_from([1, -1]),
    "kt": st.sampled_from([DEFAULTS.kt, KE]),  # Table 2, and the conservative kt = ke
    "B": st.floats(0.0, 0.05),                  # N.m.s/rad
    "T_coulomb": st.floats(0.0, 0.2),           # N.m
    "omega_0": st.floats(-20.0, 130.0),         # rad/s, above V_bus/ke = 99.8 rectifies
    "theta_m_0": st.floats(0.0, 6.28),          # rad
})

#: With kt = ke, per mode: switching (RK4, substeps ending on Hall edges, diode turn-off and
#: Coulomb stop; worst seen 1e-6); average-value (RK4 at 100 us on the amplifier's 1 kHz
#: current loop, whose start transients lose up to 4e-4 of a small run's energy, shrinking as
#: h^4: 2e-5 at 50 us); first-order (Simpson on the exact trajectory; 1e-12).
CONSERVATIVE_TOLERANCE = {0: 1e-4, 1: 1e-3, 2: 1e-9}

#: The issue's point: 7 V reference, 1.36 N.m load, 1.7 A, the average mode 7 % off.
ISSUE_POINT = ({"amp_mode": 0, "direction": 1, "kt": DEFAULTS.kt, "B": 0.0, "T_coulomb": 0.0,
                "omega_0": 62.0, "theta_m_0": 0.0},
               [{"v_ref": 7.0, "T_load": 1.36, "enable": True, "duration": 0.05},
                {"v_ref": 7.0, "T_load": 1.36, "enable": True, "duration": 0.05}])


def run_segments(mode: int, values: dict, segments: list[dict]) -> BldcMotor:
    motor = BldcMotor(mode=mode, **values)
    motor.v_ref, motor.T_load, motor.enable = (segments[0][k] for k in ("v_ref", "T_load",
                                                                         "enable"))
    motor.initialize(0.0)
    t = 0.0
    for part in segments:
        motor.v_ref, motor.T_load, motor.enable = part["v_ref"], part["T_load"], part["enable"]
        for _ in range(max(1, round(part["duration"] / STEP))):
            motor.step(t, STEP)
            t += STEP
    return motor


@pytest.mark.parametrize("mode", [0, 1, 2], ids=["switching", "average", "first-order"])
@bounded(200)
@given(values=operating_point, segments=st.lists(segment, min_size=2, max_size=2))
@example(*ISSUE_POINT)
def test_energy_balance_of_every_mode(mode: int, values: dict, segments: list[dict]) -> None:
    e = run_segments(mode, values, segments).energies()
    used = e["copper"] + e["load"] + e["friction"] + e["stored_change"]
    flows = e["copper"] + abs(e["load"]) + e["friction"] + abs(e["stored_change"])
    scale = max(abs(e["electrical_in"]), flows)
    if scale < 1e-3:  # J: a motor that neither ran nor was driven
        return
    tolerance = 5e-3 if values["kt"] != KE else CONSERVATIVE_TOLERANCE[mode]
    assert abs(e["electrical_in"] - used) <= tolerance * scale, e


# Operating points inside the average-value mode's range (up to about 2.5 A, where its speed is
# within 1 % of the switching model's, fmus/bldc/README.md): voltage mode (v_ref [V], T_load
# [N.m]) and torque mode against a viscous load (v_ref [V], B [N.m.s/rad]).
WITHIN_RANGE = [({"v_ref": 5.0, "T_load": 0.5}), ({"v_ref": 7.0, "T_load": 1.36}),
                ({"v_ref": 9.0, "T_load": 1.0}), ({"v_ref": 6.0, "T_load": 2.0}),
                ({"amp_mode": 1, "v_ref": 0.4, "B": 0.06}), ({"amp_mode": 1, "v_ref": 1.0,
                                                              "B": 0.04})]


def steady_bus(mode: int, values: dict, settle: float = 0.3, window: float = 0.1):
    """(mean bus power [W] from the energy integral, mean of the i_dc output [A], efficiency
    (load + friction) / bus input [1], mean speed [rad/s]) over ``window`` after ``settle``."""
    motor = BldcMotor(mode=mode, **values)
    motor.initialize(0.0)
    t = 0.0
    for _ in range(round(settle / STEP)):
        motor.step(t, STEP)
        t += STEP
    before = motor.energies()
    bus_current, speed = [], []
    for _ in range(round(window / STEP)):
        motor.step(t, STEP)
        t += STEP
        bus_current.append(motor.i_dc)
        speed.append(motor.omega_m)
    after = motor.energies()
    change = {k: after[k] - before[k] for k in before}
    efficiency = (change["load"] + change["friction"]) / change["electrical_in"]
    return (change["electrical_in"] / window, float(np.mean(bus_current)), efficiency,
            float(np.mean(speed)))


@pytest.mark.parametrize("values", WITHIN_RANGE, ids=lambda v: ",".join(f"{k}={v[k]:g}" for k in v))
def test_average_mode_bus_power_and_efficiency_match_the_switching_model(values: dict) -> None:
    """The switching model is the truth: the commutation energy the average mode takes out of
    its current goes back to the bus (through the off-going phase's diode), so its bus power
    is u_line·i less that. Booked at u_line·i, the efficiency was 2.5–8.4 points low at these
    points and the bus power up to 10 % high."""
    p_sw, _, eta_sw, speed_sw = steady_bus(0, values)
    p_av, i_dc_av, eta_av, speed_av = steady_bus(1, values)
    assert speed_av == pytest.approx(speed_sw, rel=1.5e-2)  # the range the comparison is for
    assert abs(eta_av - eta_sw) < 5e-3
    assert p_av == pytest.approx(p_sw, rel=2e-2)
    assert i_dc_av * DEFAULTS.V_bus == pytest.approx(p_av, rel=1e-3)  # the output is the booked power
