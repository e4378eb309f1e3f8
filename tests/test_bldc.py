"""Physics of the BLDC motor model against closed forms and conservation laws (paper §3.2)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccpp_cosim.bldc import DEFAULTS, BldcMotor
from ccpp_cosim.model import ModelError

KT, KE, R, L, J = DEFAULTS.kt, DEFAULTS.ke, DEFAULTS.R, DEFAULTS.L, DEFAULTS.J
V_BUS = DEFAULTS.V_bus
MID_SECTOR_0 = math.radians(60.0) / 6  # θm with θe = 60°: middle of the a+ b− sector


def run(motor: BldcMotor, duration: float, dt: float = 1e-3, record: tuple[str, ...] = ()):
    """Step ``motor`` (already initialised at t = 0 or continuing) and record variables."""
    t = getattr(motor, "_t_test", 0.0)
    rows = []
    for _ in range(int(round(duration / dt))):
        motor.step(t, dt)
        t += dt
        rows.append([getattr(motor, name) for name in record])
    motor._t_test = t
    return np.array(rows)


def started(**values) -> BldcMotor:
    motor = BldcMotor(**values)
    motor.initialize(0.0)
    return motor


def test_defaults_are_the_papers_table_2():
    # Table 2: kt 0.80057 N.m/A, ke 0.80195 V/rad/s, J 0.000465815875 kg.m2, 12 poles,
    # R 0.8 ohm, L 4.65 mH.
    assert (DEFAULTS.kt, DEFAULTS.ke, DEFAULTS.J) == (0.80057, 0.80195, 0.000465815875)
    assert (DEFAULTS.poles, DEFAULTS.pole_pairs, DEFAULTS.R, DEFAULTS.L) == (12, 6, 0.8, 4.65e-3)


@pytest.mark.parametrize("mode", [0, 1])
@pytest.mark.parametrize("direction", [1, -1])
def test_no_load_speed_is_duty_times_bus_over_ke(mode, direction):
    v_ref = 6.0
    motor = started(mode=mode, v_ref=v_ref, direction=direction)
    run(motor, 0.15)
    speed = run(motor, 0.02, record=("omega_m",))[:, 0].mean()
    expected = direction * (v_ref / 10.0) * V_BUS / KE
    # Tighter than kt/ke − 1 = 1.7e-3 (Table 2), so the back-EMF constant is pinned: kt there fails.
    assert speed == pytest.approx(expected, rel=2e-5)


def test_first_order_mode_follows_thesis_eq_4_1():
    v_ref = 5.0
    motor = started(mode=2, v_ref=v_ref)
    omega_des = 0.5 * V_BUS / KE
    omega = run(motor, 0.05, record=("omega_m",))[:, 0]  # 1 / k_g = 50 ms
    assert omega[-1] == pytest.approx(omega_des * (1.0 - math.exp(-1.0)), rel=1e-9)
    run(motor, 0.5)
    assert motor.omega_m == pytest.approx(omega_des, rel=1e-3)


@pytest.mark.parametrize("mode", [0, 1])
def test_locked_rotor_voltage_mode_current_and_torque(mode):
    duty = 0.2
    motor = started(mode=mode, v_ref=10 * duty, lock_rotor=True, theta_m_0=MID_SECTOR_0)
    run(motor, 0.05)  # > 8 L/R
    current = duty * V_BUS / (2 * R)  # two phases in series, no back-EMF at standstill
    # 0.05 s is 8.6 L/R: the current is within exp(−8.6) = 1.8e-4 of its final value, well inside
    # 5e-4 < ke/kt − 1 = 1.7e-3, so ke in place of kt in the torque fails here.
    assert abs(motor.i_a) == pytest.approx(current, rel=5e-4)
    assert motor.T_e == pytest.approx(KT * current, rel=5e-4)
    assert motor.T_e == pytest.approx(KT * abs(motor.i_a), rel=1e-9)


def test_locked_rotor_torque_mode_and_current_limit():
    motor = started(amp_mode=1, v_ref=4.0, lock_rotor=True, theta_m_0=MID_SECTOR_0)
    run(motor, 0.03)
    assert abs(motor.i_a) == pytest.approx(DEFAULTS.k_ref * 4.0, rel=5e-4)
    assert motor.T_e == pytest.approx(KT * DEFAULTS.k_ref * 4.0, rel=5e-4)
    limited = started(v_ref=10.0, lock_rotor=True, theta_m_0=MID_SECTOR_0)
    run(limited, 0.03)  # full duty would drive V/(2R) = 50 A
    assert abs(limited.i_a) == pytest.approx(DEFAULTS.I_peak, rel=1e-2)


@pytest.mark.parametrize("kt", [KT, KE])
def test_energy_balance_over_a_start_under_load(kt):
    motor = started(kt=kt, v_ref=7.0, T_load=1.5, B=2e-3, T_coulomb=0.05)
    run(motor, 0.06)
    e = motor.energies()
    supplied = e["electrical_in"]
    used = e["copper"] + e["load"] + e["friction"] + e["stored_change"]
    assert supplied > 5.0
    # The converter takes ke·ω·i from the circuit and gives kt·i·ω to the shaft, so with kt != ke
    # (Table 2) the books differ by exactly (ke/kt − 1) times the shaft's work; kt = ke balances.
    shaft_work = e["load"] + e["friction"] + 0.5 * J * motor.omega_m**2
    assert supplied - used == pytest.approx((KE / kt - 1.0) * shaft_work, abs=1e-5 * supplied)


# (amp_mode, v_ref [V], T_load [N.m], omega_0 [rad/s]): voltage and current mode, from a fifth of
# the top speed to near it, light and heavy load.
OPERATING_POINTS = [(0, 9.0, 3.0, 85.0), (0, 5.0, 0.5, 40.0), (1, 2.0, 3.0, 47.0),
                    (1, 4.0, 0.5, 20.0)]


@pytest.mark.parametrize("amp_mode, v_ref, t_load, omega_0", OPERATING_POINTS)
def test_mean_torque_of_default_step_within_3e_4_of_a_1_us_run(amp_mode, v_ref, t_load, omega_0):
    """The reference quotes 3e-4 for an RK4 at 10 us that steps over commutation; substeps that
    end on the Hall edges must do at least as well at the default step."""
    def mean_torque(dt_internal: float) -> float:
        motor = started(amp_mode=amp_mode, v_ref=v_ref, T_load=t_load, omega_0=omega_0,
                        dt_internal=dt_internal)
        run(motor, 0.02)
        return run(motor, 0.1, record=("T_e",))[:, 0].mean()

    reference = mean_torque(1e-6)
    error = abs(mean_torque(DEFAULTS.dt_internal) - reference) / abs(reference)
    assert error < 3e-4


def test_phase_currents_sum_to_zero_driven_freewheeling_and_disabled():
    motor = started(v_ref=8.0, T_load=2.0)
    driven = run(motor, 0.03, dt=5e-5, record=("i_a", "i_b", "i_c"))
    motor.enable = False
    coasting = run(motor, 0.01, dt=5e-5, record=("i_a", "i_b", "i_c"))
    for currents in (driven, coasting):
        scale = np.abs(currents).max() + 1e-12
        assert np.abs(currents.sum(axis=1)).max() < 1e-9 * max(scale, 1.0)
    assert np.abs(driven).max() > 1.0
    assert np.abs(coasting[-1]).max() == 0.0  # freewheel currents have died, switches open
    assert motor.T_e == 0.0


def test_average_and_switching_agree_on_mean_speed_in_torque_mode():
    def mean_speed(mode: int) -> float:
        motor = started(mode=mode, amp_mode=1, v_ref=1.0, B=0.04, omega_0=50.0)
        run(motor, 0.2)
        return run(motor, 0.04, record=("omega_m",))[:, 0].mean()

    expected = KT * DEFAULTS.k_ref * 1.0 / 0.04  # steady state against viscous load
    average = mean_speed(1)
    assert average == pytest.approx(expected, rel=1e-5)
    assert mean_speed(0) == pytest.approx(average, rel=1e-2)


@pytest.mark.parametrize("v_ref, t_load", [(5.0, 0.5), (7.0, 1.0)])
def test_average_and_switching_agree_on_mean_speed_in_voltage_mode(v_ref, t_load):
    def mean_speed(mode: int) -> float:
        motor = started(mode=mode, v_ref=v_ref, T_load=t_load, omega_0=v_ref / 10 * V_BUS / KE)
        run(motor, 0.08)
        return run(motor, 0.04, record=("omega_m",))[:, 0].mean()

    average = mean_speed(1)
    no_load = v_ref / 10 * V_BUS / KE
    assert average < no_load - 2 * R * t_load / KT / KE  # copper drop and commutation both slow it
    assert mean_speed(0) == pytest.approx(average, rel=1e-2)


def test_hall_states_and_hall_speed():
    motor = started(v_ref=5.0, omega_0=0.5 * V_BUS / KE)
    rows = run(motor, 0.05, dt=1e-4, record=("hall_a", "hall_b", "hall_c", "hall_speed_rpm",
                                            "speed_rpm"))
    codes = set((4 * rows[:, 0] + 2 * rows[:, 1] + rows[:, 2]).astype(int))
    assert codes == {1, 2, 3, 4, 5, 6}
    assert rows[-1, 3] == pytest.approx(rows[-1, 4], rel=2e-3)
    motor.enable = False  # below V_bus/ke the open bridge carries no current: the rotor coasts
    speed = motor.omega_m
    run(motor, 0.02)
    assert motor.T_e == 0.0
    assert motor.omega_m == pytest.approx(speed, rel=1e-4)  # only the freewheel tail brakes
    assert motor.hall_speed_rpm == pytest.approx(motor.speed_rpm, rel=2e-3)


@pytest.mark.parametrize("name, value", [
    ("R", 0.0), ("L", -1e-3), ("J", 0.0), ("poles", 0), ("poles", 7), ("V_bus", -48.0),
    ("kt", math.nan), ("dt_internal", 0.0), ("mode", 3), ("amp_mode", 2)])
def test_bad_parameters_are_refused_naming_the_value(name, value):
    motor = BldcMotor(**{name: value})
    with pytest.raises(ModelError, match=name):
        motor.initialize(0.0)


@pytest.mark.parametrize("name, value", [
    ("v_ref", 10.5), ("v_ref", -0.1), ("v_ref", math.nan), ("T_load", math.inf),
    ("direction", 0)])
def test_bad_inputs_are_refused_naming_the_value(name, value):
    motor = started()
    setattr(motor, name, value)
    with pytest.raises(ModelError, match=name):
        motor.step(0.0, 1e-3)


def test_non_positive_step_is_refused():
    motor = started()
    with pytest.raises(ModelError, match="dt"):
        motor.step(0.0, 0.0)


@pytest.mark.parametrize("mode", [0, 1])
def test_disabled_above_bus_speed_the_diodes_rectify_and_brake(mode):
    motor = started(mode=mode, enable=False, omega_0=1.3 * V_BUS / KE)
    rows = run(motor, 0.002, dt=1e-4, record=("T_e", "P_elec", "omega_m"))
    assert (rows[:, 0] <= 1e-12).all() and rows[:, 0].min() < -0.5  # torque opposes rotation
    assert rows[:, 1].mean() < 0.0  # power flows back into the bus
    assert rows[-1, 2] < 1.3 * V_BUS / KE
    below = started(mode=mode, enable=False, omega_0=0.9 * V_BUS / KE)
    assert np.abs(run(below, 0.002, dt=1e-4, record=("T_e",))).max() == 0.0


@pytest.mark.parametrize("mode", [0, 1])
def test_the_open_bridge_starts_to_rectify_exactly_where_the_line_back_emf_reaches_the_bus(mode):
    # The diodes conduct once ke·ω (line-to-line back-EMF, flat top) exceeds V_bus: 5e-4 either
    # side of V_bus/ke separates coasting from braking, finer than kt/ke − 1 = 1.7e-3 (Table 2).
    above = started(mode=mode, enable=False, omega_0=(1 + 5e-4) * V_BUS / KE)
    assert run(above, 0.002, dt=1e-4, record=("T_e",))[:, 0].min() < 0.0
    below = started(mode=mode, enable=False, omega_0=(1 - 5e-4) * V_BUS / KE)
    assert np.abs(run(below, 0.002, dt=1e-4, record=("T_e",))).max() == 0.0


def test_coulomb_friction_stops_and_holds_the_shaft_and_hall_speed_times_out():
    t_c = 0.05
    motor = started(enable=False, omega_0=20.0, T_coulomb=t_c)
    rows = run(motor, 0.1, record=("omega_m", "hall_speed_rpm", "speed_rpm"))
    stop_time = 20.0 * J / t_c  # constant deceleration T_c / J
    assert rows[49, 0] == pytest.approx(20.0 - t_c / J * 0.05, rel=1e-6)
    # the Hall estimate is the mean speed over the last edge interval: it lags a falling speed
    omega = rows[49, 0]
    edge_interval = (math.pi / 3) / (DEFAULTS.pole_pairs * omega)
    lagged_bound = (omega + t_c / J * 2 * edge_interval) * 60 / (2 * math.pi)
    assert rows[49, 2] <= rows[49, 1] <= lagged_bound
    run(motor, stop_time + DEFAULTS.hall_timeout)
    assert motor.omega_m == 0.0
    assert motor.hall_speed_rpm == 0.0


def test_hall_decode_gives_the_six_step_sectors():
    from ccpp_cosim.bldc.commutation import hall_sector, sector_of_angle

    for degrees in np.arange(0.0, 720.0, 0.25):
        theta_e = math.radians(degrees)
        expected = int(((degrees - 30.0) % 360.0) // 60.0)  # sector n spans 30° + 60° n ... + 60°
        if abs((degrees - 30.0) % 60.0) < 1e-9:
            continue  # exactly on an edge
        assert hall_sector(theta_e) == expected
        assert sector_of_angle(theta_e) == expected


@pytest.mark.timeout(60)
def test_a_runaway_shaft_stops_the_switching_model_with_an_error_not_a_hang():
    # An overhauling load of 10^4 N.m (what an unstable co-simulation fed back in the 10 ms
    # case) would spin the rotor past 10^5 rad/s within one step, where the 1/40-commutation
    # rule asks for nanosecond substeps.
    motor = started(v_ref=5.0, T_load=-1e4)
    with pytest.raises(ModelError, match="running away"):
        run(motor, 0.05, dt=1e-2)
