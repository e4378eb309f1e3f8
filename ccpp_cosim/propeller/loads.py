"""Propeller loads: at one shaft angle (instantaneous) and averaged over a revolution.

Blade pitch follows the paper's eq. (1), blade i at azimuth ψ_i = shaft_angle + (i − 1)·2π/N_b:

    θ(ψ) = θColl + θCyc1 · sin(ψ + 90°) + θCyc2 · sin(ψ)

so θCyc1 is the pitch excess of a blade pointing along +y and θCyc2 along +z (axes in
:mod:`ccpp_cosim.propeller.geometry`). The revolution average puts ``rotor.n_azimuth`` equally
spaced blade positions round the disc (exact for loads with harmonics below that order).
Steady inflow: blade-element–momentum with tip loss for the mean, steady Pitt–Peters harmonics.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ccpp_cosim.model import ModelError
from ccpp_cosim.propeller import pitt_peters
from ccpp_cosim.propeller.elements import Loads, revolution_loads, summed_loads
from ccpp_cosim.propeller.geometry import Rotor
from ccpp_cosim.propeller.inflow import InflowState

__all__ = ["Loads", "InflowState", "blade_azimuths", "blade_pitch_from_settings",
           "settings_from_blade_pitch", "steady_solution", "steady_inflow", "instantaneous",
           "revolution_averaged", "revolution_averaged_rad", "averaged_with_inflow",
           "harmonic_warm_start"]


def _require_finite(**values: float) -> None:
    for name, value in values.items():
        if not math.isfinite(value):
            raise ModelError(f"{name} = {value!r} is not finite")


def blade_azimuths(n_blades: int, shaft_angle: float) -> np.ndarray:
    """ψ_i [rad] of blades 1..N_b at ``shaft_angle`` [rad]."""
    return shaft_angle + (2.0 * math.pi / n_blades) * np.arange(n_blades)


def blade_pitch_from_settings(azimuth: np.ndarray, collective: float, cyclic1: float,
                              cyclic2: float) -> np.ndarray:
    """Eq. (1): pitch [rad] of blades at ``azimuth`` [rad] (1-D) for settings in rad."""
    azimuth = np.ascontiguousarray(azimuth, dtype=float)
    pitch = np.empty(azimuth.size)
    _blade_pitch_into(azimuth, float(collective), float(cyclic1), float(cyclic2), pitch)
    return pitch


@njit(cache=True)
def _blade_pitch_into(azimuth: np.ndarray, collective: float, cyclic1: float, cyclic2: float,
                      pitch: np.ndarray) -> None:
    for i in range(azimuth.size):
        pitch[i] = collective + cyclic1 * math.cos(azimuth[i]) + cyclic2 * math.sin(azimuth[i])


def settings_from_blade_pitch(azimuth: np.ndarray,
                              blade_pitch: np.ndarray) -> tuple[float, float, float]:
    """(collective, cyclic1, cyclic2) [rad] that eq. (1) maps to ``blade_pitch`` [rad] at
    ``azimuth`` [rad]: the discrete Fourier coefficients, exact for N_b ≥ 3 equally spaced
    blades. Two blades determine only the cyclic component along the blade axis: the
    minimum-norm choice is returned. One blade: collective only."""
    return _settings_from_pitch(np.ascontiguousarray(azimuth, dtype=float),
                                np.ascontiguousarray(blade_pitch, dtype=float))


@njit(cache=True)
def _settings_from_pitch(azimuth: np.ndarray, blade_pitch: np.ndarray) -> tuple:
    n = blade_pitch.size
    total = cosine = sine = 0.0
    for i in range(n):
        total += blade_pitch[i]
        cosine += blade_pitch[i] * math.cos(azimuth[i])
        sine += blade_pitch[i] * math.sin(azimuth[i])
    collective = total / n
    if n == 1:
        return collective, 0.0, 0.0
    if n == 2:
        half_difference = 0.5 * (blade_pitch[0] - blade_pitch[1])
        return (collective, half_difference * math.cos(azimuth[0]),
                half_difference * math.sin(azimuth[0]))
    return collective, 2.0 / n * cosine, 2.0 / n * sine


def averaged_with_inflow(rotor: Rotor, omega: float, v_axial: float, collective: float,
                         cyclic1: float, cyclic2: float, inflow: InflowState) -> Loads:
    """Revolution-averaged loads for settings in rad and a given inflow field."""
    return revolution_loads(rotor, omega, v_axial, collective, cyclic1, cyclic2, inflow)


def steady_solution(rotor: Rotor, omega: float, v_axial: float, collective: float,
                   cyclic1: float, cyclic2: float,
                   previous: pitt_peters.HarmonicSolution | None = None,
                   previous_equilibrium: pitt_peters.Equilibrium | None = None,
                   previous_omega: float | None = None
                   ) -> tuple[InflowState, Loads, pitt_peters.Equilibrium,
                              pitt_peters.HarmonicSolution | None]:
    """Steady inflow and the revolution-averaged loads in it, for settings in rad: the
    axisymmetric momentum solution at the collective plus the steady Pitt–Peters first
    harmonics that the cyclic's hub moments sustain. ``previous`` (an earlier harmonic
    solution, at shaft speed ``previous_omega`` [rad/s]) and ``previous_equilibrium`` warm-start
    the solves; the new harmonic solution is returned (None without cyclic)."""
    _require_finite(omega=omega, v_axial=v_axial, collective=collective, cyclic1=cyclic1,
                    cyclic2=cyclic2)
    eq = pitt_peters.equilibrium(rotor, omega, v_axial, collective, previous_equilibrium)
    if cyclic1 == 0.0 and cyclic2 == 0.0:
        inflow = InflowState(eq.v_b)
        return (inflow, averaged_with_inflow(rotor, omega, v_axial, collective, 0.0, 0.0, inflow),
                eq, None)

    guess = jacobian = None
    if previous is not None:
        guess, jacobian = harmonic_warm_start(previous, previous_omega, omega)
    solution = pitt_peters.steady_harmonics_revolution(
        rotor, omega, v_axial, collective, cyclic1, cyclic2, eq, guess, jacobian)
    inflow = InflowState(eq.v_b, solution.x[0], solution.x[1])
    return inflow, solution.loads, eq, solution


def harmonic_warm_start(previous: pitt_peters.HarmonicSolution, previous_omega: float | None,
                        omega: float) -> tuple[tuple[float, float], tuple]:
    """The previous harmonic solution, solved at shaft speed ``previous_omega`` [rad/s], as the
    starting point of the solve at ``omega`` [rad/s]: at fixed settings and advance speed the
    harmonic inflow goes with the blade speed Ωr and so does the slope of the hub-moment forcing
    with respect to it, so both are scaled by ω/ω_previous. Replaying the default closed loop,
    that took the quasi-Newton solve 1.9 evaluations per solve against 2.5 from the unscaled
    point (scaling by the change of the mean inflow instead is worse than not scaling, when the
    collective moves); the Newton solve of QPROP sections, which computes its own Jacobian, starts
    from the scaled x and needs 1.24 evaluations per step there. The result is the same to the
    solver's tolerance."""
    k = 1.0
    if previous_omega is not None and previous_omega * omega > 0.0:
        k = omega / previous_omega
    x, jacobian = previous.x, previous.jacobian
    return (x[0] * k, x[1] * k), tuple(k * value for value in jacobian)


def steady_inflow(rotor: Rotor, omega: float, v_axial: float, collective: float,
                  cyclic1: float, cyclic2: float) -> InflowState:
    """The steady inflow field for settings in rad (see :func:`steady_solution`)."""
    return steady_solution(rotor, omega, v_axial, collective, cyclic1, cyclic2)[0]


def revolution_averaged_rad(rotor: Rotor, omega: float, v_axial: float, collective: float,
                            cyclic1: float, cyclic2: float) -> Loads:
    """:func:`revolution_averaged` with the settings in rad."""
    return steady_solution(rotor, omega, v_axial, collective, cyclic1, cyclic2)[1]


def revolution_averaged(rotor: Rotor, omega: float, v_axial: float, collective_deg: float,
                        cyclic1_deg: float, cyclic2_deg: float) -> Loads:
    """Loads averaged over a revolution with steady inflow.

    ``omega`` shaft speed [rad/s], ``v_axial`` advance speed [m/s], settings of eq. (1) [deg].
    """
    return revolution_averaged_rad(rotor, omega, v_axial, math.radians(collective_deg),
                                   math.radians(cyclic1_deg), math.radians(cyclic2_deg))


def instantaneous(rotor: Rotor, omega: float, v_axial: float, shaft_angle_rad: float,
                  blade_pitch_rad: np.ndarray, inflow_state: InflowState) -> Loads:
    """Loads of the N_b blades at ``shaft_angle_rad`` [rad] with their pitches
    ``blade_pitch_rad`` [rad] (array of N_b, reference station) in the inflow field
    ``inflow_state`` (e.g. from :func:`steady_inflow`). ``omega`` [rad/s], ``v_axial`` [m/s]."""
    _require_finite(omega=omega, v_axial=v_axial, shaft_angle=shaft_angle_rad)
    blade_pitch = np.asarray(blade_pitch_rad, dtype=float)
    if blade_pitch.shape != (rotor.n_blades,):
        raise ModelError(f"blade_pitch has shape {blade_pitch.shape}; the rotor has "
                         f"{rotor.n_blades} blades")
    if not np.all(np.isfinite(blade_pitch)):
        raise ModelError(f"blade_pitch = {blade_pitch.tolist()!r} is not finite")
    return summed_loads(rotor, omega, v_axial, blade_azimuths(rotor.n_blades, shaft_angle_rad),
                        blade_pitch, inflow_state, 1.0)
