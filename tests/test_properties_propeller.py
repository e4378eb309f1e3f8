"""Symmetries of the blade-element propeller for all operating points (steady, axial inflow).

Reversed rotation. A section at (−Ω, −θ) sees the same |u_t| = |Ω|r, the same through-flow U and,
met trailing edge first (the model's reflection t → −t), the same angle of attack θ − φ as at
(Ω, θ): the same f_x and the opposite f_t (sections.py). The inflow is built from f_x alone (the
annulus momentum balance, and the Pitt–Peters harmonics driven by the hub moments), so it is the
same too. Reflecting the hull frame in the x–y plane (z → −z) maps azimuth ψ to −ψ, so eq. (1)'s
θ(ψ) = θc + θ1 cos ψ + θ2 sin ψ becomes, negated for the reversed rotation, the settings
(−θc, −θ1, +θ2). Forces are polar vectors, moments axial ones (M → −(reflected M)):

    loads(−Ω, V, −θc, −θ1, θ2) = (T, F_y, −F_z, −Q, −M_y, M_z, P)     any section, any V

(Q = the load torque, positive opposing the rotation, so −Q opposes −Ω; P = Q·Ω unchanged).
In hover with a symmetric section, turning the pitch over as well reverses U and the lift:
f_x → −f_x, f_t unchanged, so

    loads(−Ω, 0, θc, θ1, θ2) = (−T, −F_y, −F_z, −Q, −M_y, −M_z, P)

every load reverses but the power: the thrust is mirrored.

Cyclic phase. Turning the cyclic phase by 90°, (θ1, θ2) → (−θ2, θ1), turns θ(ψ) by 90° round
the shaft; with axial inflow the disc is axisymmetric, so the side force and the hub moment turn
by 90° ((F_y, F_z) → (−F_z, F_y)) and thrust, torque and power stay. Exact on the revolution
average's azimuth grid (a multiple of 4 points). The instantaneous loads obey the same for any
angle: turning the shaft angle and the inflow harmonics by δ turns the loads by δ.

Where the laws failed (a finding, now held by the test at the end): an annulus whose momentum
balance has no root because QPROP's stall drag jumps there is parked on the jump by the
axisymmetric solve; a blade position of the revolution average where the cyclic adds nothing to
the collective (phases at multiples of 360°/n_azimuth: pure cyclic 1 or 2, equal cyclics) then
sits exactly on the jump, the averaged hub moment is discontinuous at zero harmonic inflow, and
the quasi-Newton harmonic solve, whose finite differences straddled the jump, settled on one of
two mirror-image asymmetric states; the Newton solve with the analytic (one-sided) Jacobian does
not, at the point found. The symmetry properties are still asserted away from such operating
points (:func:`parked_on_stall_jump`).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from ccpp_cosim.propeller import geometry, loads, pitt_peters
from ccpp_cosim.propeller.airfoil import symmetric_naca0009
from ccpp_cosim.propeller.inflow import InflowState

from property_settings import bounded

#: Rotors and their nominal shaft speed [rad/s] (underwater CCPP ~430 rpm, thesis bench 8000 rpm).
ROTORS = {"underwater": (geometry.underwater_ccpp(), 45.0),
          "thesis": (geometry.thesis_bench(), 838.0)}
SYMMETRIC = {"underwater": ROTORS["underwater"],
             "thesis-symmetric": (geometry.thesis_bench().with_changes(
                 airfoil=symmetric_naca0009()), 838.0)}
REL_TOL = 1e-8  # the harmonic inflow is solved to 1e-9 of its size; the mirror is its own solve

settings_deg = st.tuples(st.floats(-29.0, 29.0), st.floats(-20.0, 20.0), st.floats(-20.0, 20.0))
speed_fraction = st.floats(0.1, 1.5).flatmap(lambda f: st.sampled_from([f, -f]))
advance_ratio = st.floats(-0.1, 0.5)  # V / (|Ω| R)


def as_array(result: loads.Loads) -> np.ndarray:
    return np.array([result.thrust, result.force_y, result.force_z, result.torque,
                     result.moment_y, result.moment_z, result.power])


def assert_loads_equal(actual: np.ndarray, expected: np.ndarray, radius: float,
                       omega: float) -> None:
    """Equal to REL_TOL of the load's size: forces against the largest force (moments over R
    counted as forces), moments against that times R, power against that times R·|Ω|."""
    forces = max(np.max(np.abs(expected[:3])), np.max(np.abs(expected[3:6])) / radius, 1e-12)
    scale = np.array([1, 1, 1, radius, radius, radius, radius * abs(omega)]) * forces
    assert np.all(np.abs(actual - expected) <= REL_TOL * scale), (actual, expected)


def parked_on_stall_jump(rotor: geometry.Rotor, omega: float, v_axial: float,
                         collective_deg: float) -> bool:
    """True if the axisymmetric inflow at the collective leaves a station's angle of attack
    on a jump of the section drag (within 1e-7 rad of it: a stall onset the momentum balance
    could not cross)."""
    collective = math.radians(collective_deg)
    phi = pitt_peters.equilibrium(rotor, omega, v_axial, collective).phi
    u_t = abs(omega) * rotor.r
    w = np.hypot(u_t, u_t * np.tan(phi))
    alpha = np.sign(omega) * (collective + rotor.twist_at) - phi
    reynolds = rotor.medium.density * w * rotor.chord_at / rotor.medium.viscosity
    mach = w / rotor.medium.speed_of_sound
    _, below = rotor.airfoil.coefficients(alpha - 1e-7, reynolds, mach)
    _, above = rotor.airfoil.coefficients(alpha + 1e-7, reynolds, mach)
    return bool(np.any(np.abs(above - below) > 1e-3))


def operating_point(name: str, fraction: float, advance: float) -> tuple:
    rotor, nominal = (ROTORS | SYMMETRIC)[name]
    omega = nominal * fraction
    return rotor, omega, advance * abs(omega) * rotor.radius


@pytest.mark.parametrize("name", list(ROTORS))
@bounded(200)
@given(fraction=speed_fraction, advance=advance_ratio, setting=settings_deg)
def test_reversed_rotation_is_the_mirror_image(name: str, fraction: float, advance: float,
                                               setting: tuple[float, float, float]) -> None:
    rotor, omega, v_axial = operating_point(name, fraction, advance)
    collective, cyclic1, cyclic2 = setting
    assume(not parked_on_stall_jump(rotor, omega, v_axial, collective))
    forward = as_array(loads.revolution_averaged(rotor, omega, v_axial, *setting))
    mirrored = as_array(loads.revolution_averaged(rotor, -omega, v_axial, -collective,
                                                  -cyclic1, cyclic2))
    expected = forward * np.array([1, 1, -1, -1, -1, 1, 1])
    assert_loads_equal(mirrored, expected, rotor.radius, omega)


@pytest.mark.parametrize("name", list(SYMMETRIC))
@bounded(100)
@given(fraction=speed_fraction, setting=settings_deg)
def test_reversed_rotation_in_hover_reverses_every_load_but_the_power(
        name: str, fraction: float, setting: tuple[float, float, float]) -> None:
    rotor, omega, _ = operating_point(name, fraction, 0.0)
    assume(not parked_on_stall_jump(rotor, omega, 0.0, setting[0]))
    forward = as_array(loads.revolution_averaged(rotor, omega, 0.0, *setting))
    backward = as_array(loads.revolution_averaged(rotor, -omega, 0.0, *setting))
    expected = forward * np.array([-1, -1, -1, -1, -1, -1, 1])
    assert_loads_equal(backward, expected, rotor.radius, omega)


@pytest.mark.parametrize("name", list(ROTORS))
@bounded(200)
@given(fraction=speed_fraction, advance=advance_ratio, setting=settings_deg)
def test_cyclic_phase_turned_by_90_degrees_turns_side_force_and_moment(
        name: str, fraction: float, advance: float, setting: tuple[float, float, float]) -> None:
    rotor, omega, v_axial = operating_point(name, fraction, advance)
    collective, cyclic1, cyclic2 = setting
    assume(not parked_on_stall_jump(rotor, omega, v_axial, collective))
    first = as_array(loads.revolution_averaged(rotor, omega, v_axial, *setting))
    turned = as_array(loads.revolution_averaged(rotor, omega, v_axial, collective, -cyclic2,
                                                cyclic1))
    thrust, force_y, force_z, torque, moment_y, moment_z, power = first
    expected = np.array([thrust, -force_z, force_y, torque, -moment_z, moment_y, power])
    assert_loads_equal(turned, expected, rotor.radius, omega)
    inflow = loads.steady_inflow(rotor, omega, v_axial, *np.radians(setting))
    inflow_turned = loads.steady_inflow(rotor, omega, v_axial,
                                        *np.radians((collective, -cyclic2, cyclic1)))
    # to the solve's tolerance, and to rounding in the tip speed where there is no inflow
    bound = 1e-7 * max(abs(inflow.v_cos), abs(inflow.v_sin)) + 1e-12 * abs(omega) * rotor.radius
    assert abs(inflow_turned.v_cos + inflow.v_sin) <= bound
    assert abs(inflow_turned.v_sin - inflow.v_cos) <= bound


@pytest.mark.parametrize("name", list(ROTORS))
@bounded(200)
@given(fraction=speed_fraction, advance=advance_ratio, setting=settings_deg,
       shaft_angle=st.floats(0.0, 2 * math.pi), turn=st.floats(-math.pi, math.pi),
       pitch_error=st.lists(st.floats(-0.05, 0.05), min_size=4, max_size=4))
def test_instantaneous_loads_turn_with_shaft_and_inflow(
        name: str, fraction: float, advance: float, setting: tuple[float, float, float],
        shaft_angle: float, turn: float, pitch_error: list[float]) -> None:
    """Any blade pitches (eq. 1 plus a per-blade error [rad]) in the steady inflow of the
    settings: turning the shaft angle and the inflow harmonics by ``turn`` turns every
    in-plane load by ``turn``."""
    rotor, omega, v_axial = operating_point(name, fraction, advance)
    settings_rad = np.radians(setting)
    inflow = loads.steady_inflow(rotor, omega, v_axial, *settings_rad)
    azimuth = loads.blade_azimuths(rotor.n_blades, shaft_angle)
    pitch = (loads.blade_pitch_from_settings(azimuth, *settings_rad)
             + np.array(pitch_error[:rotor.n_blades]))
    c, s = math.cos(turn), math.sin(turn)
    turned_inflow = InflowState(inflow.axisymmetric, c * inflow.v_cos - s * inflow.v_sin,
                                s * inflow.v_cos + c * inflow.v_sin)
    first = as_array(loads.instantaneous(rotor, omega, v_axial, shaft_angle, pitch, inflow))
    turned = as_array(loads.instantaneous(rotor, omega, v_axial, shaft_angle + turn, pitch,
                                          turned_inflow))
    thrust, force_y, force_z, torque, moment_y, moment_z, power = first
    expected = np.array([thrust, c * force_y - s * force_z, s * force_y + c * force_z, torque,
                         c * moment_y - s * moment_z, s * moment_y + c * moment_z, power])
    assert_loads_equal(turned, expected, rotor.radius, omega)


def test_pure_cyclic_1_gives_no_odd_loads_where_a_station_sits_on_the_stall_jump() -> None:
    """θ(ψ) = θc + θ1 cos ψ is even in ψ, so with axial inflow F_y and M_y (odd in ψ) vanish.
    Found by the mirror property with the quasi-Newton solve (its finite differences straddled
    the jump): underwater preset, 0.125 of its nominal speed, advance ratio 0.254, settings
    (5°, 3°, 0°) gave F_y = −1.7e-4 N and M_y = +1.4e-6 N.m (F_z = −2.1e-3 N, M_z = −7.7e-3 N.m),
    v_sin = −3.4e-7 m/s instead of 0. The Newton solve's analytic Jacobian keeps v_sin at 0."""
    rotor, omega, v_axial = operating_point("underwater", 0.125, 0.2537989850714245)
    assert parked_on_stall_jump(rotor, omega, v_axial, 5.0)
    result = loads.revolution_averaged(rotor, omega, v_axial, 5.0, 3.0, 0.0)
    assert abs(result.force_y) <= 1e-9 * abs(result.force_z)
    assert abs(result.moment_y) <= 1e-9 * abs(result.moment_z)
