"""Propeller physics against independent truth: momentum theory, similarity, symmetry."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ccpp_cosim.model import ModelError
from ccpp_cosim.propeller import geometry, inflow, loads
from ccpp_cosim.propeller.airfoil import QpropAirfoil, symmetric_naca0009
from ccpp_cosim.propeller.medium import sea_water

RPM = math.pi / 30.0


def drag_free_airfoil() -> QpropAirfoil:
    """Linear lift, no drag, no stall within the test's angles."""
    return QpropAirfoil("ideal", cl0=0.0, cla=2 * math.pi, clmin=-5.0, clmax=5.0, cd0=0.0,
                        cd2u=0.0, cd2l=0.0, clcd0=0.0, re_ref=1e5, re_exp=0.0)


def ideally_twisted_rotor(omega: float, v_design: float) -> geometry.Rotor:
    """Constant chord, twist chosen so that momentum theory gives a uniform induced velocity
    v_design in hover: per annulus 4πρ r v² = N_b ½ρ c W C_l Ωr (no drag, no tip loss)."""
    radius, hub, chord, n_blades = 0.125, 0.03, 0.03, 3
    r = np.linspace(hub, radius, 400)
    w = np.hypot(omega * r, v_design)
    cl = 8 * math.pi * r * v_design ** 2 / (n_blades * chord * w * omega * r)
    mach = w / sea_water().speed_of_sound
    theta = np.arctan2(v_design, omega * r) + cl * np.sqrt(1 - mach ** 2) / (2 * math.pi)
    table = tuple(zip(r / radius, theta))
    return geometry.Rotor("ideal twist", n_blades=n_blades, radius=radius, hub_radius=hub,
                          chord=chord, twist=table, pitch_ref_station=0.75,
                          airfoil=drag_free_airfoil(), medium=sea_water(), n_stations=40,
                          tip_loss=False)


def test_hover_power_matches_actuator_disc_with_ideal_twist() -> None:
    omega, v_design = 60.0, 0.8
    rotor = ideally_twisted_rotor(omega, v_design)
    theta_ref = float(np.interp(0.75, *np.array(rotor.twist).T))
    result = loads.revolution_averaged(rotor, omega, 0.0, math.degrees(theta_ref), 0.0, 0.0)
    rho, area = rotor.medium.density, rotor.annulus_area
    momentum_power = result.thrust ** 1.5 / math.sqrt(2 * rho * area)
    assert result.thrust > 0
    assert result.power == pytest.approx(momentum_power, rel=0.01)
    assert result.thrust == pytest.approx(2 * rho * area * v_design ** 2, rel=0.01)


def test_untwisted_hover_needs_more_than_ideal_power() -> None:
    """Non-uniform inflow always costs induced power (no drag, no tip loss)."""
    rotor = geometry.underwater_ccpp().with_changes(airfoil=drag_free_airfoil(), tip_loss=False)
    result = loads.revolution_averaged(rotor, 50.0, 0.0, 12.0, 0.0, 0.0)
    ideal = result.thrust ** 1.5 / math.sqrt(2 * rotor.medium.density * rotor.annulus_area)
    assert result.power > ideal
    assert result.power < 1.5 * ideal


def test_hover_thrust_and_torque_scale_with_omega_squared() -> None:
    """With Reynolds-independent coefficients and negligible Mach number the flow is
    self-similar in Ω: T and Q ∝ Ω², P ∝ Ω³."""
    rotor = geometry.underwater_ccpp().with_changes(
        airfoil=dataclasses.replace(symmetric_naca0009(), re_exp=0.0))
    low = loads.revolution_averaged(rotor, 30.0, 0.0, 15.0, 0.0, 0.0)
    high = loads.revolution_averaged(rotor, 60.0, 0.0, 15.0, 0.0, 0.0)
    assert high.thrust / low.thrust == pytest.approx(4.0, rel=1e-5)
    assert high.torque / low.torque == pytest.approx(4.0, rel=1e-5)
    assert high.power / low.power == pytest.approx(8.0, rel=1e-5)


def test_thesis_rotor_thrust_exponent_is_near_two() -> None:
    """In air the Prandtl–Glauert factor (M ≤ 0.22) raises lift slightly with speed and the
    Reynolds factor lowers drag: the rpm exponent lies just above 2, never near the 1.6–1.75
    the thesis' measured table shows."""
    rotor = geometry.thesis_bench()
    rpm = np.array([1500.0, 3000.0, 8000.0])
    thrust = [loads.revolution_averaged(rotor, n * RPM, 0.0, 10.0, 0.0, 0.0).thrust for n in rpm]
    exponent = np.polyfit(np.log(rpm), np.log(thrust), 1)[0]
    assert 2.0 < exponent < 2.05


def test_zero_pitch_on_symmetric_section_gives_zero_thrust() -> None:
    rotor = geometry.underwater_ccpp()
    result = loads.revolution_averaged(rotor, 50.0, 0.0, 0.0, 0.0, 0.0)
    for value in (result.thrust, result.force_y, result.force_z, result.moment_y,
                  result.moment_z):
        assert abs(value) < 1e-12
    assert result.torque > 0          # profile drag still loads the motor
    assert result.power == pytest.approx(result.torque * 50.0)


def test_reversing_collective_reverses_thrust() -> None:
    rotor = geometry.underwater_ccpp()
    forward = loads.revolution_averaged(rotor, 50.0, 0.0, 18.0, 0.0, 0.0)
    reverse = loads.revolution_averaged(rotor, 50.0, 0.0, -18.0, 0.0, 0.0)
    assert forward.thrust > 0
    assert reverse.thrust == pytest.approx(-forward.thrust, rel=1e-9)
    assert reverse.torque == pytest.approx(forward.torque, rel=1e-9)
    advancing_fwd = loads.revolution_averaged(rotor, 50.0, 1.0, 20.0, 0.0, 0.0)
    advancing_rev = loads.revolution_averaged(rotor, 50.0, 1.0, -20.0, 0.0, 0.0)
    assert advancing_fwd.thrust > 0 > advancing_rev.thrust


def test_thesis_section_with_clmin_zero_cannot_reverse() -> None:
    """Table 3.3's CLmin = 0 removes all lift at negative α: negative pitch gives only drag."""
    rotor = geometry.thesis_bench()
    forward = loads.revolution_averaged(rotor, 5000 * RPM, 0.0, 10.0, 0.0, 0.0)
    reverse = loads.revolution_averaged(rotor, 5000 * RPM, 0.0, -10.0, 0.0, 0.0)
    assert abs(reverse.thrust) < 0.05 * forward.thrust


def _side(result: loads.Loads) -> tuple[np.ndarray, np.ndarray]:
    return (np.array([result.force_y, result.force_z]),
            np.array([result.moment_y, result.moment_z]))


def test_cyclic_phase_turns_side_force_and_moment() -> None:
    rotor = geometry.underwater_ccpp()
    force_1, moment_1 = _side(loads.revolution_averaged(rotor, 50.0, 0.0, 15.0, 6.0, 0.0))
    force_2, moment_2 = _side(loads.revolution_averaged(rotor, 50.0, 0.0, 15.0, 0.0, 6.0))
    quarter_turn = np.array([[0.0, -1.0], [1.0, 0.0]])
    assert np.linalg.norm(force_1) > 0.1 and np.linalg.norm(moment_1) > 0.01
    np.testing.assert_allclose(force_2, quarter_turn @ force_1, atol=1e-9 * np.linalg.norm(force_1))
    np.testing.assert_allclose(moment_2, quarter_turn @ moment_1,
                               atol=1e-9 * np.linalg.norm(moment_1))
    # Cyclic 1 raises the pitch of the blade on +y: more thrust on the +y side, whose moment
    # r e_y × T e_x points along −z.
    assert moment_1[1] < 0 and abs(moment_1[0]) < 1e-6 * abs(moment_1[1])


def test_cyclic_phase_at_45_degrees() -> None:
    rotor = geometry.underwater_ccpp().with_changes(n_azimuth=64)
    force_1, moment_1 = _side(loads.revolution_averaged(rotor, 50.0, 0.0, 15.0, 6.0, 0.0))
    amp = 6.0 / math.sqrt(2)
    force_45, moment_45 = _side(loads.revolution_averaged(rotor, 50.0, 0.0, 15.0, amp, amp))
    c = s = math.sqrt(0.5)
    rotation = np.array([[c, -s], [s, c]])
    np.testing.assert_allclose(force_45, rotation @ force_1, atol=1e-3 * np.linalg.norm(force_1))
    np.testing.assert_allclose(moment_45, rotation @ moment_1,
                               atol=1e-3 * np.linalg.norm(moment_1))


def test_pure_cyclic_gives_hub_moment_but_no_thrust_or_side_force() -> None:
    """Zero collective on a symmetric section: the blades at ψ and ψ + 180° see opposite angles
    of attack, so their thrusts cancel and their in-plane forces (even in α) cancel as vectors;
    only the hub moment remains, and it turns with the cyclic phase."""
    rotor = geometry.underwater_ccpp()
    first = loads.revolution_averaged(rotor, 50.0, 0.0, 0.0, 8.0, 0.0)
    second = loads.revolution_averaged(rotor, 50.0, 0.0, 0.0, 0.0, 8.0)
    for result in (first, second):
        assert abs(result.thrust) < 1e-9
        assert math.hypot(result.force_y, result.force_z) < 1e-9
    assert first.moment_z < -0.01 and abs(first.moment_y) < 1e-6 * abs(first.moment_z)
    assert second.moment_y == pytest.approx(-first.moment_z, rel=1e-9)
    assert abs(second.moment_z) < 1e-6 * abs(first.moment_z)


def test_settings_recovered_from_four_blade_pitches() -> None:
    azimuth = loads.blade_azimuths(4, 0.7)
    settings = (math.radians(12.0), math.radians(-7.0), math.radians(4.0))
    pitch = loads.blade_pitch_from_settings(azimuth, *settings)
    np.testing.assert_allclose(loads.settings_from_blade_pitch(azimuth, pitch), settings,
                               atol=1e-15)
    # eq. (1) literally: θ = θColl + θCyc1 sin(ψ + 90°) + θCyc2 sin ψ
    expected = settings[0] + settings[1] * np.sin(azimuth + math.pi / 2) \
        + settings[2] * np.sin(azimuth)
    np.testing.assert_allclose(pitch, expected, atol=1e-15)


def test_instantaneous_loads_average_to_revolution_average() -> None:
    rotor = geometry.underwater_ccpp()
    settings = (math.radians(15.0), math.radians(5.0), math.radians(-3.0))
    state = loads.steady_inflow(rotor, 50.0, 0.5, *settings)
    n = rotor.n_azimuth // rotor.n_blades
    shaft_angles = (2 * math.pi / rotor.n_azimuth) * np.arange(n)
    total = np.zeros(7)
    for angle in shaft_angles:
        pitch = loads.blade_pitch_from_settings(loads.blade_azimuths(4, angle), *settings)
        total += np.array(list(loads.instantaneous(rotor, 50.0, 0.5, angle, pitch,
                                                   state).__dict__.values()))
    mean = loads.revolution_averaged_rad(rotor, 50.0, 0.5, *settings)
    np.testing.assert_allclose(total / n, list(mean.__dict__.values()), rtol=1e-9, atol=1e-12)


CONDITIONS = {
    "hover": (50.0, 0.0, 20.0),
    "climb": (50.0, 1.5, 25.0),
    "windmilling": (42.0, 3.0, 30.0),
    "negative pitch": (50.0, 0.0, -15.0),
    "reverse thrust while advancing": (50.0, 1.0, -20.0),
    "flow from behind": (50.0, -1.0, 20.0),
    "reverse rotation": (-50.0, 0.5, 20.0),
    "deep stall": (50.0, 0.0, 40.0),
}


@pytest.mark.parametrize("name", CONDITIONS)
def test_inflow_balances_momentum_and_blade_elements(name: str) -> None:
    """At the solved φ each annulus's momentum thrust equals its blade-element thrust,
    recomputed here from the section coefficients with the thesis' eqs. 2.20–2.27; or, where
    QPROP's stall drag jumps (its CD gains 2 sin²α at stall onset, so the balance has no root),
    the mismatch changes sign within 1e-9 rad of the solution."""
    omega, v_axial, pitch_deg = CONDITIONS[name]
    rotor = geometry.underwater_ccpp()
    pitch = np.full(rotor.n_stations, math.radians(pitch_deg))
    phi = inflow.solve_phi(rotor, omega, v_axial, pitch)
    mismatch, scale = _momentum_minus_blade(rotor, omega, v_axial, pitch, phi)
    balanced = np.abs(mismatch) < 1e-8 * scale
    below, _ = _momentum_minus_blade(rotor, omega, v_axial, pitch, phi - 1e-9)
    above, _ = _momentum_minus_blade(rotor, omega, v_axial, pitch, phi + 1e-9)
    assert np.all(balanced | (below * above < 0))
    assert np.count_nonzero(balanced) >= rotor.n_stations - 2
    result = loads.revolution_averaged(rotor, omega, v_axial, pitch_deg, 3.0, 0.0)
    assert all(math.isfinite(x) for x in result.__dict__.values())


def _momentum_minus_blade(rotor: geometry.Rotor, omega: float, v_axial: float,
                          pitch: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, float]:
    rho, r = rotor.medium.density, rotor.r
    u_t = abs(omega) * r
    through = u_t * np.tan(phi)
    w = np.hypot(u_t, through)
    alpha = np.sign(omega) * pitch - phi
    cl, cd = rotor.airfoil.coefficients(alpha, rho * w * rotor.chord_at / rotor.medium.viscosity,
                                        w / rotor.medium.speed_of_sound)
    blade = rotor.n_blades * 0.5 * rho * w ** 2 * rotor.chord_at * (cl * np.cos(phi)
                                                                     - cd * np.sin(phi))
    f = (2 / math.pi) * np.arccos(np.exp(-rotor.n_blades * (rotor.radius - r)
                                         / (2 * r * np.abs(np.sin(phi)))))
    momentum = 4 * math.pi * rho * r * f * np.abs(through) * (through - v_axial)
    return momentum - blade, float(np.max(np.abs(blade)) + np.max(np.abs(momentum)))


def test_windmilling_extracts_power() -> None:
    result = loads.revolution_averaged(geometry.underwater_ccpp(), 42.0, 3.0, 30.0, 0.0, 0.0)
    assert result.thrust < 0 and result.torque < 0 and result.power < 0


def test_reverse_rotation_mirrors_the_symmetric_rotor() -> None:
    """Turning backwards at pitch θ is the mirror image of turning forwards at −θ."""
    rotor = geometry.underwater_ccpp()
    forward = loads.revolution_averaged(rotor, 50.0, 0.0, 20.0, 0.0, 0.0)
    backward = loads.revolution_averaged(rotor, -50.0, 0.0, 20.0, 0.0, 0.0)
    assert backward.thrust == pytest.approx(-forward.thrust, rel=1e-9)
    assert backward.torque == pytest.approx(-forward.torque, rel=1e-9)
    assert backward.power == pytest.approx(forward.power, rel=1e-9)


def test_rpm_zero_is_finite_and_physical() -> None:
    rotor = geometry.underwater_ccpp()
    still = loads.revolution_averaged(rotor, 0.0, 0.0, 20.0, 5.0, 0.0)
    assert all(value == 0.0 for value in still.__dict__.values())
    towed = loads.revolution_averaged(rotor, 0.0, 2.0, 20.0, 5.0, 0.0)
    assert all(math.isfinite(value) for value in towed.__dict__.values())
    assert towed.thrust < 0          # a parked propeller towed forward is a drag
    assert towed.power == 0.0


@pytest.mark.parametrize("changes", [
    {"radius": 0.0}, {"radius": -0.1}, {"chord": 0.0}, {"chord": -0.01},
    {"chord": ((0.0, 0.02), (1.0, 0.0))}, {"hub_radius": 0.125}, {"hub_radius": 0.2},
    {"radius": float("nan")}, {"n_stations": 10}, {"n_azimuth": 10}, {"n_blades": 0},
])
def test_bad_geometry_is_refused(changes: dict) -> None:
    with pytest.raises(ModelError):
        geometry.underwater_ccpp().with_changes(**changes)


def test_bad_load_inputs_are_refused() -> None:
    rotor = geometry.underwater_ccpp()
    with pytest.raises(ModelError, match="omega"):
        loads.revolution_averaged(rotor, float("nan"), 0.0, 10.0, 0.0, 0.0)
    with pytest.raises(ModelError, match="v_axial"):
        loads.revolution_averaged(rotor, 10.0, float("inf"), 10.0, 0.0, 0.0)
    with pytest.raises(ModelError, match="blade_pitch"):
        loads.instantaneous(rotor, 10.0, 0.0, 0.0, np.array([0.1, 0.1, float("nan"), 0.1]),
                            inflow.InflowState(np.zeros(rotor.n_stations)))
