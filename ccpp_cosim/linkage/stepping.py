"""The linkage's communication step, compiled: one call per step.

:class:`ccpp_cosim.linkage.model.SwashPlateLinkage` keeps the actuators, the solver's guesses,
the settings and the inputs and Real outputs in one float64 workspace laid out here;
:func:`linkage_step` moves the actuators (:mod:`.actuator`'s compiled moves), solves the
kinematics where a position or a reading changed (:mod:`.kinematics`), reads the pots through
the DAQ (:mod:`.feedback`) and evaluates eq. 1 (:mod:`.blades`). What is rare stays in Python:
new auto-mode targets (the inverse kinematics), warnings' texts, and the stall of a move the
linkage cannot take (the step returns :data:`STALLED`; the model sorts it out and calls
:func:`publish`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ccpp_cosim import numba_cache  # noqa: F401  (kernel cache that survives FMU unpacking)
from ccpp_cosim.linkage.actuator import INCH_PER_PULSE, PULSES_PER_INCH, drive, seek
from ccpp_cosim.linkage.blades import N_BLADES, blade_azimuth, blade_pitch
from ccpp_cosim.linkage.feedback import displacement_from_voltage, pot_voltage, quantised
from ccpp_cosim.linkage.kinematics import (_COEFFICIENTS, _EXPONENTS, _LINEAR, _OFFSETS,
                                           _solve_kernel)
from ccpp_cosim.linkage.settings import range_excess_deg, settings_from_normalised

#: The model's inputs, in the order of the input part of the workspace.
INPUT_NAMES = ("pulse_rate_1", "pulse_rate_2", "pulse_rate_3", "direction_1", "direction_2",
               "direction_3", "shaft_angle", "manual", "collective_cmd", "cyclic1_cmd",
               "cyclic2_cmd")
U_RATES, U_DIRECTIONS, U_SHAFT, U_MANUAL = 0, 3, 6, 7
N_INPUTS = len(INPUT_NAMES)

#: Outputs of a step: Reals (in the workspace), Integers and Booleans (arrays of their own).
REAL_OUTPUTS = ("L_1", "L_2", "L_3", "V_pot_1", "V_pot_2", "V_pot_3", "collective_meas",
                "cyclic1_meas", "cyclic2_meas", "collective", "cyclic1", "cyclic2",
                "blade_pitch_1", "blade_pitch_2", "blade_pitch_3", "blade_pitch_4")
INTEGER_OUTPUTS = ("pulses_1", "pulses_2", "pulses_3")
BOOLEAN_OUTPUTS = ("in_position", "at_limit", "meas_valid")
OUTPUT_NAMES = REAL_OUTPUTS + INTEGER_OUTPUTS + BOOLEAN_OUTPUTS
B_IN_POSITION, B_AT_LIMIT, B_MEAS_VALID = 0, 1, 2
#: The outputs that can change in a step that moves no actuator and reads no noise: the blade
#: angles (REAL_OUTPUTS[R_BLADES:]) and the first two flags.
R_BLADES = 12
STEADY_OUTPUT_NAMES = REAL_OUTPUTS[R_BLADES:] + BOOLEAN_OUTPUTS[:2]

# The workspace (three entries per triple; a guess or reading is followed by its "known" flag).
W_POSITIONS = 0        # actuator positions [pulse]
W_FRACTIONS = 3        # fractions of a pulse carried [pulse]
W_BEFORE = 6           # positions before the last move [pulse]
W_TARGETS = 9          # auto-mode targets [pulse]
W_GUESS = 12           # (a, b, c) of the last reached setting, then its flag
W_MEAS_GUESS = 16      # (a, b, c) of the last measured setting, then its flag
W_REACHED = 20         # settings the actuators reached [deg]
W_MEASURED = 23        # settings computed back from the pots [deg]
W_READINGS = 26        # pot readings of the last measured solve [V], then its flag
W_NOISE = 30           # this step's pot noise [V] (drawn by the model)
W_MIN, W_MAX, W_MAX_RATE, W_OVERTRAVEL = 33, 34, 35, 36   # [pulse], [pulse], [pulse/s], [deg]
W_NOISY, W_DAQ_BITS, W_DAQ_RANGE, W_NEUTRAL = 37, 38, 39, 40  # 1 with noise, [1], [V], [in]
W_INPUTS = 41
W_REALS = W_INPUTS + N_INPUTS
N_WORK = W_REALS + len(REAL_OUTPUTS)

#: Flags of :func:`linkage_step`: bit j − 1 set when pulse_rate_j was saturated.
BAD_INPUT = 1 << 3     # a negative pulse rate or a direction other than −1, 0, +1: nothing done
STALLED = 1 << 4       # the move leaves the linkage's reach: the positions are moved, not published
MOVED = 1 << 5         # an actuator moved or the pots are noisy: more than STEADY_OUTPUT_NAMES changed


@njit(cache=True)
def solve_settings(work: np.ndarray, displacements: np.ndarray, measured: bool) -> bool:
    """Settings [deg] for ``displacements`` [in] into the reached (or measured) slots, from the
    last solution as the guess; False, nothing changed, if there is no root or (reached only)
    the settings lie beyond the overtravel."""
    slot = W_MEAS_GUESS if measured else W_GUESS
    guess = work[slot:slot + 3]
    ok, abc = _solve_kernel(displacements, guess, work[slot + 3] != 0.0, _OFFSETS, _LINEAR,
                            _COEFFICIENTS, _EXPONENTS)
    if not ok:
        return False
    settings = settings_from_normalised(abc[0], abc[1], abc[2])
    if not measured and range_excess_deg(settings[0], settings[1], settings[2]) > \
            work[W_OVERTRAVEL]:
        return False
    guess[:] = abc
    work[slot + 3] = 1.0
    out = W_MEASURED if measured else W_REACHED
    for j in range(3):
        work[out + j] = settings[j]
    return True


@njit(cache=True)
def solve_positions(work: np.ndarray, positions: np.ndarray) -> bool:
    """:func:`solve_settings` of actuator positions [pulse] (the reached setting)."""
    displacements = np.empty(3)
    for j in range(3):
        displacements[j] = positions[j] / PULSES_PER_INCH
    return solve_settings(work, displacements, False)


@njit(cache=True)
def _move(work: np.ndarray, dt: float) -> tuple[int, bool]:
    """The actuators over ``dt`` [s]: the saturation flags and whether a limit stopped one."""
    u = work[W_INPUTS:W_INPUTS + N_INPUTS]
    low, high, max_rate = work[W_MIN], work[W_MAX], work[W_MAX_RATE]
    flags = 0
    stopped = False
    if u[U_MANUAL] != 0.0:
        for j in range(3):
            rate = u[U_RATES + j]
            if rate > max_rate:
                flags |= 1 << j
                rate = max_rate
            work[W_POSITIONS + j], work[W_FRACTIONS + j], stop = drive(
                work[W_POSITIONS + j], work[W_FRACTIONS + j], rate, u[U_DIRECTIONS + j], dt,
                low, high)
            stopped |= stop
        return flags, stopped
    longest = 0.0
    for j in range(3):
        longest = max(longest, abs(work[W_TARGETS + j] - work[W_POSITIONS + j]))
    for j in range(3):
        way = abs(work[W_TARGETS + j] - work[W_POSITIONS + j])
        rate = max_rate * way / longest if longest else max_rate
        work[W_POSITIONS + j], work[W_FRACTIONS + j], stop = seek(
            work[W_POSITIONS + j], work[W_FRACTIONS + j], work[W_TARGETS + j], rate, dt, low,
            high)
        stopped |= stop
    return flags, stopped


@njit(cache=True)
def linkage_step(dt: float, work: np.ndarray, integers: np.ndarray,
                 booleans: np.ndarray) -> int:
    """One step of ``dt`` [s] on the inputs in the workspace; the flags above."""
    u = work[W_INPUTS:W_INPUTS + N_INPUTS]
    for j in range(3):
        direction = u[U_DIRECTIONS + j]
        if u[U_RATES + j] < 0.0 or not (direction == 0.0 or direction == 1.0
                                         or direction == -1.0):
            return BAD_INPUT
    positions = work[W_POSITIONS:W_POSITIONS + 3]
    before = work[W_BEFORE:W_BEFORE + 3]
    before[:] = positions
    flags, stopped = _move(work, dt)
    moved = False
    for j in range(3):
        moved |= positions[j] != before[j]
    if moved and not solve_positions(work, positions):
        return flags | STALLED | MOVED
    booleans[B_AT_LIMIT] = stopped
    publish(work, integers, booleans)
    return flags | MOVED if (moved or work[W_NOISY] != 0.0) else flags


@njit(cache=True)
def publish(work: np.ndarray, integers: np.ndarray, booleans: np.ndarray) -> None:
    """The outputs of the positions and settings in the workspace: displacements, readings
    (and the measured setting where a reading changed), settings, blade angles."""
    reals = work[W_REALS:W_REALS + len(REAL_OUTPUTS)]
    readings = work[W_READINGS:W_READINGS + 3]
    bits, range_v = int(work[W_DAQ_BITS]), work[W_DAQ_RANGE]
    changed = work[W_READINGS + 3] == 0.0
    in_position = True
    for j in range(3):
        position = work[W_POSITIONS + j]
        integers[j] = int(position)
        in_position = in_position and position == work[W_TARGETS + j]
        reals[j] = position * INCH_PER_PULSE
        voltage = pot_voltage(reals[j], work[W_NEUTRAL])
        if work[W_NOISY] != 0.0:
            voltage += work[W_NOISE + j]
        reals[3 + j] = quantised(voltage, bits, range_v)
        changed |= reals[3 + j] != readings[j]
    if changed:                         # the solve only when a reading changed
        readings[:] = reals[3:6]
        work[W_READINGS + 3] = 1.0
        displacements = np.empty(3)
        for j in range(3):
            displacements[j] = displacement_from_voltage(readings[j], work[W_NEUTRAL])
        booleans[B_MEAS_VALID] = solve_settings(work, displacements, True)
    booleans[B_IN_POSITION] = in_position
    shaft = work[W_INPUTS + U_SHAFT]
    collective = math.radians(work[W_REACHED])
    cyclic1 = math.radians(work[W_REACHED + 1])
    cyclic2 = math.radians(work[W_REACHED + 2])
    for j in range(3):
        reals[6 + j] = work[W_MEASURED + j]
        reals[9 + j] = work[W_REACHED + j]
    for i in range(N_BLADES):
        reals[R_BLADES + i] = blade_pitch(collective, cyclic1, cyclic2,
                                    blade_azimuth(shaft, i, N_BLADES))
