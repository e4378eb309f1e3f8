"""The propeller's communication step in one compiled call (:class:`model.Propeller` calls it).

:func:`propeller_step` does what the public functions of :mod:`loads`, :mod:`pitt_peters`,
:mod:`inflow` and :mod:`elements` do, with the same compiled pieces and the same arithmetic,
on arrays the model allocates once at initialisation: blade azimuths and pitches (eq. 1, or the
settings estimated from the blade pitches), the steady inflow (re-solved when the inputs move,
warm-started from the previous solution) or the Pitt–Peters states advanced over the step, the
revolution-averaged and the instantaneous loads. Nothing is allocated by Python per step.

Layout of the arrays (slots named below): ``state`` the solver's memory (the inputs of the last
steady solve, its harmonic solution, Jacobian and averaged loads, the equilibrium's key and the
dynamic inflow's three states) and a count of the revolution averages evaluated (benchmarks);
``stations`` rows of per-station values; ``blades`` the blades' azimuth and pitch; ``out`` the
model's outputs in :data:`OUTPUT_NAMES` order.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ccpp_cosim.propeller.elements import _sum_blades, _sum_revolution
from ccpp_cosim.propeller.geometry import (K_ANNULUS_AREA, K_DENSITY, K_DR, K_FD_FLOOR,
                                           K_LOAD_SCALE, K_MOMENT_SCALE, K_N_BLADES, K_RADIUS,
                                           K_SOUND, K_TIP_LOSS, K_VISCOSITY)
from ccpp_cosim.propeller.inflow import _area_mean, _induced_into, _solve_stations_into
from ccpp_cosim.propeller.loads import _blade_pitch_into, _settings_from_pitch
from ccpp_cosim.propeller.pitt_peters import (_advance_mean, _gain_coefficients,
                                              _harmonic_derivatives, _harmonic_rate,
                                              _solve_harmonics)

LOAD_NAMES = ("thrust", "force_y", "force_z", "torque", "moment_y", "moment_z", "power")
OUTPUT_NAMES = (*LOAD_NAMES, *(f"{n}_mean" for n in LOAD_NAMES), "v_induced_mean",
                "v_induced_cos", "v_induced_sin", "collective_used", "cyclic1_used",
                "cyclic2_used")
#: Slot of the first revolution-averaged load, the inflow and the settings used in ``out``.
OUT_MEAN, OUT_INFLOW, OUT_SETTINGS = 7, 14, 17
#: A communication step longer than this many explicit sub-steps of the harmonic states sets
#: the dynamic inflow to its steady state (which it has reached by then).
MAX_SUBSTEPS = 100

# Status of a step.
OK, NON_FINITE_INPUT, NON_FINITE_SETTINGS = range(3)

# Slots of ``state``.
(S_HAS_STEADY, S_KEY_OMEGA, S_KEY_V_AXIAL, S_KEY_COLLECTIVE, S_KEY_CYCLIC1, S_KEY_CYCLIC2,
 S_HAS_HARMONICS, S_X_COS, S_X_SIN, S_JACOBIAN, _J1, _J2, _J3, S_STEADY_COS, S_STEADY_SIN,
 S_STEADY_V_MEAN, S_STEADY_LOADS, _L1, _L2, _L3, _L4, _L5, _L6, S_HAS_EQ, S_EQ_OMEGA,
 S_EQ_V_AXIAL, S_EQ_COLLECTIVE, S_EQ_V_MEAN, S_V0, S_V_COS, S_V_SIN,
 S_EVALUATIONS) = range(32)
STATE_SIZE = 32
# Rows of ``stations``: the equilibrium's φ (the next solve's warm start) and v_b, the steady
# inflow's axisymmetric part, the inflow the loads are computed in, the stations' pitch.
ROW_PHI, ROW_V_B, ROW_STEADY_V_B, ROW_APPLIED, ROW_PITCH = range(5)
STATION_ROWS = 5

DEG_TO_RAD = math.pi / 180.0       # math.radians' own factor
RAD_TO_DEG = 180.0 / math.pi       # math.degrees'


def new_state(n_stations: int, n_blades: int) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                       np.ndarray]:
    """Fresh (state, stations, blades, out) arrays: nothing solved, no warm start (nan φ)."""
    stations = np.zeros((STATION_ROWS, n_stations))
    stations[ROW_PHI] = np.nan
    return (np.zeros(STATE_SIZE), stations, np.zeros((2, n_blades)),
            np.zeros(len(OUTPUT_NAMES)))


@njit(cache=True)
def _solve_equilibrium(omega: float, v_axial: float, collective: float, k: np.ndarray,
                       table: np.ndarray, airfoil: np.ndarray, state: np.ndarray,
                       stations: np.ndarray) -> None:
    """:func:`pitt_peters.equilibrium` at the collective, warm-started from the last one."""
    r, chord, twist = table[0], table[1], table[2]
    pitch = stations[ROW_PITCH]
    for j in range(r.size):
        pitch[j] = collective + twist[j]
    phi, v_b = stations[ROW_PHI], stations[ROW_V_B]
    _solve_stations_into(omega, v_axial, r, chord, pitch, int(k[K_N_BLADES]), k[K_RADIUS],
                         k[K_TIP_LOSS] != 0.0, k[K_DENSITY], k[K_VISCOSITY], k[K_SOUND],
                         airfoil, phi)
    _induced_into(abs(omega), v_axial, r, phi, v_b)
    state[S_EQ_V_MEAN] = _area_mean(v_b, r, k[K_DR], k[K_ANNULUS_AREA])
    state[S_HAS_EQ] = 1.0
    state[S_EQ_OMEGA], state[S_EQ_V_AXIAL], state[S_EQ_COLLECTIVE] = omega, v_axial, collective


@njit(cache=True)
def _close_to_solved(omega: float, v_axial: float, collective: float, cyclic1: float,
                     cyclic2: float, tolerance: float, radius: float,
                     state: np.ndarray) -> bool:
    """With ``tolerance`` > 0: the inputs are within it of those of the last steady solve
    (see the model's ``resolve_tolerance``)."""
    if tolerance == 0.0 or state[S_HAS_STEADY] == 0.0:
        return False
    solved_omega, solved_v = state[S_KEY_OMEGA], state[S_KEY_V_AXIAL]
    speed = abs(solved_omega) * radius + abs(solved_v)
    moved = max(abs(omega - solved_omega) * radius, abs(v_axial - solved_v))
    return (moved <= tolerance * speed
            and abs(collective - state[S_KEY_COLLECTIVE]) <= tolerance
            and abs(cyclic1 - state[S_KEY_CYCLIC1]) <= tolerance
            and abs(cyclic2 - state[S_KEY_CYCLIC2]) <= tolerance)


@njit(cache=True)
def _steady(omega: float, v_axial: float, collective: float, cyclic1: float, cyclic2: float,
            tolerance: float, k: np.ndarray, table: np.ndarray, azimuth_grid: np.ndarray,
            airfoil: np.ndarray, rake: np.ndarray, state: np.ndarray,
            stations: np.ndarray) -> None:
    """:func:`loads.steady_solution` into ``state`` (inflow and averaged loads), unless the
    inputs equal (or, with a tolerance, are close to) those of the last solve."""
    if (state[S_HAS_STEADY] != 0.0 and omega == state[S_KEY_OMEGA]
            and v_axial == state[S_KEY_V_AXIAL] and collective == state[S_KEY_COLLECTIVE]
            and cyclic1 == state[S_KEY_CYCLIC1] and cyclic2 == state[S_KEY_CYCLIC2]):
        return
    if _close_to_solved(omega, v_axial, collective, cyclic1, cyclic2, tolerance, k[K_RADIUS],
                        state):
        return
    r, chord, twist = table[0], table[1], table[2]
    _solve_equilibrium(omega, v_axial, collective, k, table, airfoil, state, stations)
    v_b, v_mean = stations[ROW_V_B], state[S_EQ_V_MEAN]
    stations[ROW_STEADY_V_B, :] = v_b
    loads = state[S_STEADY_LOADS:S_STEADY_LOADS + 7]
    if cyclic1 == 0.0 and cyclic2 == 0.0:
        sums = _sum_revolution(omega, v_axial, collective, 0.0, 0.0, azimuth_grid, r, chord,
                               twist, k[K_RADIUS], v_b, 0.0, 0.0, k[K_DENSITY], k[K_VISCOSITY],
                               k[K_SOUND], airfoil, rake)
        loads[:6] = k[K_LOAD_SCALE] * sums
        state[S_EVALUATIONS] += 1.0
        state[S_HAS_HARMONICS] = 0.0
        state[S_STEADY_COS] = state[S_STEADY_SIN] = 0.0
    else:
        warm = state[S_HAS_HARMONICS] != 0.0
        scale = 1.0                       # loads.harmonic_warm_start: scaled with ω
        if warm and state[S_KEY_OMEGA] * omega > 0.0:
            scale = omega / state[S_KEY_OMEGA]
        guess = (state[S_X_COS] * scale, state[S_X_SIN] * scale) if warm else (0.0, 0.0)
        jacobian = ((scale * state[S_JACOBIAN], scale * state[S_JACOBIAN + 1],
                     scale * state[S_JACOBIAN + 2], scale * state[S_JACOBIAN + 3])
                    if warm else (0.0, 0.0, 0.0, 0.0))
        mass_flow_gain, amplitude_gain = _gain_coefficients(k, v_axial, v_mean)
        x_cos, x_sin, averaged, jacobian, evaluations = _solve_harmonics(
            omega, v_axial, collective, cyclic1, cyclic2, azimuth_grid, r, chord, twist,
            k[K_RADIUS], v_b, k[K_DENSITY], k[K_VISCOSITY], k[K_SOUND], airfoil,
            k[K_LOAD_SCALE], k[K_MOMENT_SCALE], mass_flow_gain, amplitude_gain, warm, guess,
            warm, jacobian, k[K_FD_FLOOR], rake)
        loads[:6] = averaged
        state[S_EVALUATIONS] += evaluations
        state[S_HAS_HARMONICS] = 1.0
        state[S_X_COS], state[S_X_SIN] = x_cos, x_sin
        for i in range(4):
            state[S_JACOBIAN + i] = jacobian[i]
        state[S_STEADY_COS], state[S_STEADY_SIN] = x_cos, x_sin
    loads[6] = loads[3] * omega
    state[S_STEADY_V_MEAN] = v_mean
    state[S_HAS_STEADY] = 1.0
    state[S_KEY_OMEGA], state[S_KEY_V_AXIAL] = omega, v_axial
    state[S_KEY_COLLECTIVE], state[S_KEY_CYCLIC1], state[S_KEY_CYCLIC2] = (collective, cyclic1,
                                                                            cyclic2)


@njit(cache=True)
def _use_steady(state: np.ndarray, stations: np.ndarray, out: np.ndarray) -> None:
    """The steady solution as the inflow of the step's loads and outputs."""
    stations[ROW_APPLIED, :] = stations[ROW_STEADY_V_B]
    out[OUT_MEAN:OUT_MEAN + 7] = state[S_STEADY_LOADS:S_STEADY_LOADS + 7]
    out[OUT_INFLOW] = state[S_STEADY_V_MEAN]
    out[OUT_INFLOW + 1], out[OUT_INFLOW + 2] = state[S_STEADY_COS], state[S_STEADY_SIN]


@njit(cache=True)
def _start_dynamic_at(out: np.ndarray, state: np.ndarray) -> None:
    """The dynamic states set to the inflow in ``out`` (v0, v_cos, v_sin)."""
    state[S_V0] = out[OUT_INFLOW]
    state[S_V_COS] = out[OUT_INFLOW + 1]
    state[S_V_SIN] = out[OUT_INFLOW + 2]


@njit(cache=True)
def _averaged_in_dynamic_inflow(omega: float, v_axial: float, collective: float,
                                cyclic1: float, cyclic2: float, k: np.ndarray,
                                table: np.ndarray, azimuth_grid: np.ndarray,
                                airfoil: np.ndarray, rake: np.ndarray, state: np.ndarray,
                                stations: np.ndarray, out: np.ndarray) -> None:
    """Revolution-averaged loads into ``out`` in the inflow of the dynamic states
    (:func:`pitt_peters.applied_inflow`: v_b shifted to the mean state, the two harmonics)."""
    applied, v_b = stations[ROW_APPLIED], stations[ROW_V_B]
    shift = state[S_V0] - state[S_EQ_V_MEAN]
    for j in range(applied.size):
        applied[j] = v_b[j] + shift
    sums = _sum_revolution(omega, v_axial, collective, cyclic1, cyclic2, azimuth_grid, table[0],
                           table[1], table[2], k[K_RADIUS], applied, state[S_V_COS],
                           state[S_V_SIN], k[K_DENSITY], k[K_VISCOSITY], k[K_SOUND], airfoil,
                           rake)
    for i in range(6):
        out[OUT_MEAN + i] = k[K_LOAD_SCALE] * sums[i]
    out[OUT_MEAN + 6] = out[OUT_MEAN + 3] * omega
    state[S_EVALUATIONS] += 1.0


@njit(cache=True)
def _dynamic(omega: float, v_axial: float, collective: float, cyclic1: float, cyclic2: float,
             dt: float, tolerance: float, k: np.ndarray, table: np.ndarray,
             azimuth_grid: np.ndarray, airfoil: np.ndarray, rake: np.ndarray,
             state: np.ndarray, stations: np.ndarray, out: np.ndarray) -> None:
    """The Pitt–Peters states over ``dt`` [s] (model docstring): the mean lagging the
    equilibrium exactly, the harmonics by explicit Euler sub-steps driven by the averaged hub
    moments; the averaged loads and the inflow after the step into ``out``."""
    if not (state[S_HAS_EQ] != 0.0 and omega == state[S_EQ_OMEGA]
            and v_axial == state[S_EQ_V_AXIAL] and collective == state[S_EQ_COLLECTIVE]):
        _solve_equilibrium(omega, v_axial, collective, k, table, airfoil, state, stations)
    rate = _harmonic_rate(k, omega, v_axial, state[S_V0], state[S_V_COS], state[S_V_SIN])
    n_sub = max(1, math.ceil(2.0 * rate * dt))
    if n_sub > MAX_SUBSTEPS:
        _steady(omega, v_axial, collective, cyclic1, cyclic2, tolerance, k, table,
                azimuth_grid, airfoil, rake, state, stations)
        _use_steady(state, stations, out)
        _start_dynamic_at(out, state)
        return
    h = dt / n_sub
    v_mean = state[S_EQ_V_MEAN]
    _averaged_in_dynamic_inflow(omega, v_axial, collective, cyclic1, cyclic2, k, table,
                                azimuth_grid, airfoil, rake, state, stations, out)
    for _ in range(n_sub):
        v0, v_cos, v_sin = state[S_V0], state[S_V_COS], state[S_V_SIN]
        rate_cos, rate_sin = _harmonic_derivatives(k, v_axial, v0, v_cos, v_sin,
                                                   out[OUT_MEAN + 4], out[OUT_MEAN + 5])
        state[S_V0] = _advance_mean(k, omega, v_axial, v0, v_mean, h)
        state[S_V_COS], state[S_V_SIN] = v_cos + h * rate_cos, v_sin + h * rate_sin
        _averaged_in_dynamic_inflow(omega, v_axial, collective, cyclic1, cyclic2, k, table,
                                    azimuth_grid, airfoil, rake, state, stations, out)
    out[OUT_INFLOW] = _area_mean(stations[ROW_APPLIED], table[0], k[K_DR], k[K_ANNULUS_AREA])
    out[OUT_INFLOW + 1], out[OUT_INFLOW + 2] = state[S_V_COS], state[S_V_SIN]


@njit(cache=True)
def propeller_step(omega: float, shaft_angle: float, v_axial: float, pitch_1: float,
                   pitch_2: float, pitch_3: float, pitch_4: float, collective_deg: float,
                   cyclic1_deg: float, cyclic2_deg: float, dt: float, initial: bool,
                   inflow_model: int, pitch_input: int, tolerance: float, k: np.ndarray,
                   table: np.ndarray, azimuth_grid: np.ndarray, airfoil: np.ndarray,
                   rake: np.ndarray, offsets: np.ndarray, state: np.ndarray,
                   stations: np.ndarray, blades: np.ndarray, out: np.ndarray) -> int:
    """One step of ``dt`` [s] (``initial``: the outputs at initialisation, steady inflow, the
    dynamic states set to it). Inputs as the model's (rad/s, rad, m/s, rad, deg); the rotor
    as ``Rotor.kernel_constants``, ``station_table``, ``azimuth_grid``, ``airfoil_params``,
    ``rake_factors``; ``offsets`` the blades' azimuths at shaft angle 0 [rad]. Returns a
    status; on NON_FINITE_SETTINGS ``out[OUT_SETTINGS:]`` holds the settings [rad]."""
    inputs = (float(omega), float(shaft_angle), float(v_axial), float(pitch_1), float(pitch_2),
              float(pitch_3), float(pitch_4), float(collective_deg), float(cyclic1_deg),
              float(cyclic2_deg))
    for value in inputs:
        if not math.isfinite(value):
            return NON_FINITE_INPUT
    azimuth, pitch = blades[0], blades[1]
    for i in range(offsets.size):
        azimuth[i] = shaft_angle + offsets[i]
    if pitch_input == 0:
        for i in range(offsets.size):
            pitch[i] = inputs[3 + i]
        collective, cyclic1, cyclic2 = _settings_from_pitch(azimuth, pitch)
    else:
        collective = collective_deg * DEG_TO_RAD
        cyclic1, cyclic2 = cyclic1_deg * DEG_TO_RAD, cyclic2_deg * DEG_TO_RAD
        _blade_pitch_into(azimuth, collective, cyclic1, cyclic2, pitch)
    if not (math.isfinite(collective) and math.isfinite(cyclic1) and math.isfinite(cyclic2)):
        out[OUT_SETTINGS], out[OUT_SETTINGS + 1], out[OUT_SETTINGS + 2] = (collective, cyclic1,
                                                                           cyclic2)
        return NON_FINITE_SETTINGS
    if initial or inflow_model == 0:
        _steady(omega, v_axial, collective, cyclic1, cyclic2, tolerance, k, table,
                azimuth_grid, airfoil, rake, state, stations)
        _use_steady(state, stations, out)
        if initial:
            _start_dynamic_at(out, state)
    else:
        _dynamic(omega, v_axial, collective, cyclic1, cyclic2, dt, tolerance, k, table,
                 azimuth_grid, airfoil, rake, state, stations, out)
    sums = _sum_blades(omega, v_axial, azimuth, pitch, table[0], table[1], table[2],
                       k[K_RADIUS], stations[ROW_APPLIED], out[OUT_INFLOW + 1],
                       out[OUT_INFLOW + 2], k[K_DENSITY], k[K_VISCOSITY], k[K_SOUND], airfoil,
                       rake)
    for i in range(6):
        out[i] = k[K_DR] * sums[i]
    out[6] = out[3] * omega
    out[OUT_SETTINGS] = collective * RAD_TO_DEG
    out[OUT_SETTINGS + 1] = cyclic1 * RAD_TO_DEG
    out[OUT_SETTINGS + 2] = cyclic2 * RAD_TO_DEG
    return OK
