"""The controller's samples over one communication step, compiled: one call per step.

:class:`ccpp_cosim.controller.model.CcppController` keeps its inputs, sample clock and outputs in
the float64 arrays laid out here and the loops' state in theirs (:mod:`.pid`,
:mod:`.speed_loop`, :mod:`.pitch_loop`); :func:`run_samples` runs every sample t_k in the step
with the loops' own compiled sample functions, the same ones :class:`SpeedLoop` and
:class:`PitchLoop` call. Inputs are checked by the model before the call.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ccpp_cosim import numba_cache  # noqa: F401  (kernel cache that survives FMU unpacking)
from ccpp_cosim.controller.pid import C_U_MIN, N_COEFFICIENTS, N_STATE, pid_reset
from ccpp_cosim.controller.pitch_loop import (N_ACTUATORS, N_OUTPUTS, N_PARAMETERS,
                                              O_DIRECTIONS, O_IN_POSITION, O_POSITIONS, O_RATES,
                                              PitchLoop, pitch_sample)
from ccpp_cosim.controller.speed_loop import (L_DIRECTION, L_ENABLE, L_ERROR, L_REFERENCE,
                                              L_V_REF, N_LOOP, SpeedLoop, speed_sample)

#: The model's inputs, in the order of the input part of the workspace: those the samples use,
#: then the rest of its Real inputs (so one fetch serves the finite check too).
INPUT_NAMES = ("hall_speed_rpm", "speed_setpoint_rpm", "V_pot_1", "V_pot_2", "V_pot_3",
               "speed_manual", "speed_knob_V", "speed_reset", "pitch_manual",
               "manual_pulse_rate_1", "manual_pulse_rate_2", "manual_pulse_rate_3",
               "manual_direction_1", "manual_direction_2", "manual_direction_3",
               "collective_cmd", "cyclic1_cmd", "cyclic2_cmd",
               "thrust_cmd", "force_y_cmd", "force_z_cmd")
U_HALL, U_SETPOINT, U_POTS, U_SPEED_MANUAL, U_KNOB, U_RESET, U_PITCH_MANUAL = 0, 1, 2, 5, 6, 7, 8
U_MANUAL_RATES, U_MANUAL_DIRECTIONS, U_SETTINGS = 9, 12, 15
N_INPUTS = len(INPUT_NAMES)

# The sample clock: t_k = t0 + k·Ts, k samples done; the speed reset input at the last sample.
K_T0, K_TS, K_DONE, K_RESET_WAS = 0, 1, 2, 3
N_CLOCK = 4

#: Outputs after the last sample of a step: Reals (in the workspace), then Integers and
#: Booleans (arrays of their own), in the order of ``OUTPUT_NAMES``.
REAL_OUTPUTS = ("v_ref", "pulse_rate_1", "pulse_rate_2", "pulse_rate_3", "speed_reference_rpm",
                "speed_error_rpm", "L_target_1", "L_target_2", "L_target_3", "L_measured_1",
                "L_measured_2", "L_measured_3")
INTEGER_OUTPUTS = ("direction", "direction_1", "direction_2", "direction_3")
BOOLEAN_OUTPUTS = ("enable", "pitch_in_position")
OUTPUT_NAMES = REAL_OUTPUTS + INTEGER_OUTPUTS + BOOLEAN_OUTPUTS

# The workspace: one float64 array holding the clock, the inputs, the loops' arrays (as views
# into it, see :func:`workspace`) and the Real outputs, so one array crosses into the kernel.
W_CLOCK = 0
W_INPUTS = W_CLOCK + N_CLOCK
W_LOOP = W_INPUTS + N_INPUTS
W_PID_STATE = W_LOOP + N_LOOP
W_PID_COEFFICIENTS = W_PID_STATE + N_STATE
W_PITCH_PARAMETERS = W_PID_COEFFICIENTS + N_COEFFICIENTS
W_TARGETS = W_PITCH_PARAMETERS + N_PARAMETERS
W_MOVING = W_TARGETS + N_ACTUATORS
W_PITCH_OUT = W_MOVING + N_ACTUATORS
W_REALS = W_PITCH_OUT + N_OUTPUTS
N_WORK = W_REALS + len(REAL_OUTPUTS)


def workspace(speed_loop: SpeedLoop, pitch_loop: PitchLoop) -> np.ndarray:
    """One array holding the loops' state, coefficients and parameters: their arrays are
    copied in and replaced by views of it (the loops keep working on them as before)."""
    work = np.zeros(N_WORK)
    pid = speed_loop.pid
    for owner, name, start, size in (
            (speed_loop, "state", W_LOOP, N_LOOP), (pid, "state", W_PID_STATE, N_STATE),
            (pid, "coefficients", W_PID_COEFFICIENTS, N_COEFFICIENTS),
            (pitch_loop, "parameters", W_PITCH_PARAMETERS, N_PARAMETERS),
            (pitch_loop, "targets", W_TARGETS, N_ACTUATORS),
            (pitch_loop, "moving_state", W_MOVING, N_ACTUATORS),
            (pitch_loop, "out", W_PITCH_OUT, N_OUTPUTS)):
        view = work[start:start + size]
        view[:] = getattr(owner, name)
        setattr(owner, name, view)
    return work


@njit(cache=True)
def pending_sample(t: float, dt: float, clock: np.ndarray) -> float:
    """The next sample instant t_k [s] in [t, t + dt), or NaN if the step holds no more; a
    master that skipped time skips the samples before t."""
    ts = clock[K_TS]
    tolerance = 1e-9 * ts
    first = float(math.ceil((t - clock[K_T0] - tolerance) / ts))
    clock[K_DONE] = max(clock[K_DONE], first)
    t_k = clock[K_T0] + clock[K_DONE] * ts
    return t_k if t_k < t + dt - tolerance else math.nan


@njit(cache=True)
def run_samples(t: float, dt: float, limit: int, work: np.ndarray, integers: np.ndarray,
                booleans: np.ndarray) -> int:
    """Up to ``limit`` samples of the step from ``t`` over ``dt`` [s] on the inputs in the
    workspace; the outputs of the last into it, ``integers`` and ``booleans``. Returns the
    number of samples run."""
    clock = work[W_CLOCK:W_CLOCK + N_CLOCK]
    u = work[W_INPUTS:W_INPUTS + N_INPUTS]
    loop = work[W_LOOP:W_LOOP + N_LOOP]
    pid_state = work[W_PID_STATE:W_PID_STATE + N_STATE]
    pid_coefficients = work[W_PID_COEFFICIENTS:W_PID_COEFFICIENTS + N_COEFFICIENTS]
    pitch_parameters = work[W_PITCH_PARAMETERS:W_PITCH_PARAMETERS + N_PARAMETERS]
    targets = work[W_TARGETS:W_TARGETS + N_ACTUATORS]
    moving = work[W_MOVING:W_MOVING + N_ACTUATORS]
    pitch_out = work[W_PITCH_OUT:W_PITCH_OUT + N_OUTPUTS]
    reals = work[W_REALS:W_REALS + len(REAL_OUTPUTS)]
    n = 0
    while n < limit and not math.isnan(pending_sample(t, dt, clock)):
        reset = u[U_RESET] != 0.0
        if reset and clock[K_RESET_WAS] == 0.0:
            pid_reset(pid_state, 0.0)
        clock[K_RESET_WAS] = 1.0 if reset else 0.0
        if reset:
            speed_sample(loop, pid_state, pid_coefficients, u[U_SETPOINT], u[U_HALL], True,
                         pid_coefficients[C_U_MIN])
        else:
            speed_sample(loop, pid_state, pid_coefficients, u[U_SETPOINT], u[U_HALL],
                         u[U_SPEED_MANUAL] != 0.0, u[U_KNOB])
        pitch_sample(pitch_parameters, targets, moving, u[U_POTS:U_POTS + 3],
                     u[U_PITCH_MANUAL] != 0.0, u[U_MANUAL_RATES:U_MANUAL_RATES + 3],
                     u[U_MANUAL_DIRECTIONS:U_MANUAL_DIRECTIONS + 3], pitch_out)
        clock[K_DONE] += 1.0
        n += 1
    if n:
        reals[0] = loop[L_V_REF]
        reals[4] = loop[L_REFERENCE]
        reals[5] = loop[L_ERROR]
        integers[0] = int(loop[L_DIRECTION])
        booleans[0] = loop[L_ENABLE] != 0.0
        booleans[1] = pitch_out[O_IN_POSITION] != 0.0
        for j in range(3):
            reals[1 + j] = pitch_out[O_RATES + j]
            reals[6 + j] = targets[j]
            reals[9 + j] = pitch_out[O_POSITIONS + j]
            integers[1 + j] = int(pitch_out[O_DIRECTIONS + j])
    return n


def output_arrays() -> tuple[np.ndarray, np.ndarray]:
    """Empty Integer and Boolean output arrays for :func:`run_samples`."""
    return (np.zeros(len(INTEGER_OUTPUTS), dtype=np.int64),
            np.zeros(len(BOOLEAN_OUTPUTS), dtype=np.bool_))
