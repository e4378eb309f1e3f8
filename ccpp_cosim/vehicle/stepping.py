"""The vehicle's communication step, compiled: the altitude loop's samples, the pitch servo and
the heave in one call.

:class:`ccpp_cosim.vehicle.model.AltitudeVehicle` keeps its parameters, state, inputs and Real
outputs in one float64 workspace laid out here, its PID's arrays in the PID
(:class:`ccpp_cosim.controller.pid.DiscretePid`, whose compiled :func:`pid_update` the samples
call) and its thrust table in two arrays (pitch [deg] and thrust [N] at the table speed).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ccpp_cosim import numba_cache  # noqa: F401  (kernel cache that survives FMU unpacking)
from ccpp_cosim.controller.pid import pid_update
from ccpp_cosim.controller.samples import K_DONE, N_CLOCK, pending_sample
from ccpp_cosim.vehicle.heave import heave_step

# parameters
W_MASS, W_GRAVITY, W_DRAG, W_N_ROTORS, W_SAMPLE_TIME, W_CLIMB_RATE = 0, 1, 2, 3, 4, 5
W_VARIABLE_PITCH, W_K_N, W_OMEGA_FULL, W_OMEGA_NOMINAL, W_FIXED_PITCH, W_SERVO_T = \
    6, 7, 8, 9, 10, 11
# inputs, state; the altitude loop's sample clock (the controller's layout: its start time [s],
# sample time [s] and samples done, counted so that t_k = t0 + k ts carries no summed round-off)
W_Z_REF, W_THRUST, W_ON_GROUND, W_CLOCK = 12, 13, 14, 15
#: Real outputs, in this order from W_OUTPUTS on.
REAL_OUTPUTS = ("z_cmd", "z", "v_z", "a_z", "altitude_error", "iae", "thrust_total",
                "thrust_demand", "v_ref", "omega_cmd", "pitch_cmd", "collective")
W_OUTPUTS = W_CLOCK + N_CLOCK
(W_Z_CMD, W_Z, W_V_Z, W_A_Z, W_ALTITUDE_ERROR, W_IAE, W_THRUST_TOTAL, W_THRUST_DEMAND, W_V_REF,
 W_OMEGA_CMD, W_PITCH_CMD, W_COLLECTIVE) = range(W_OUTPUTS, W_OUTPUTS + len(REAL_OUTPUTS))
N_WORK = W_OUTPUTS + len(REAL_OUTPUTS)


@njit(cache=True)
def vehicle_sample(w: np.ndarray, pid_state: np.ndarray, pid_coefficients: np.ndarray,
                   table_pitch: np.ndarray, table_thrust: np.ndarray) -> None:
    """One sample of the altitude loop and the allocation, on the altitude in ``w``."""
    weight = w[W_MASS] * w[W_GRAVITY]
    correction = pid_update(pid_state, pid_coefficients, w[W_Z_CMD], w[W_Z], False, 0.0)
    w[W_THRUST_DEMAND] = weight + correction
    per_rotor = w[W_THRUST_DEMAND] / w[W_N_ROTORS]
    if w[W_VARIABLE_PITCH] == 0.0:
        # F = k_n ω² (thesis eq. 4.2), no speed for no thrust
        w[W_OMEGA_CMD] = min(math.sqrt(max(per_rotor, 0.0) / w[W_K_N]), w[W_OMEGA_FULL])
        w[W_PITCH_CMD] = w[W_FIXED_PITCH]
    else:
        w[W_OMEGA_CMD] = w[W_OMEGA_NOMINAL]
        w[W_PITCH_CMD] = np.interp(per_rotor, table_thrust, table_pitch)
    w[W_V_REF] = min(max(10.0 * w[W_OMEGA_CMD] / w[W_OMEGA_FULL], 0.0), 10.0)


@njit(cache=True)
def vehicle_step(t: float, dt: float, w: np.ndarray, pid_state: np.ndarray,
                 pid_coefficients: np.ndarray, table_pitch: np.ndarray,
                 table_thrust: np.ndarray) -> None:
    """One step from ``t`` over ``dt`` [s] with the inputs in ``w`` held."""
    # Samples in [t, t + dt) act on the altitude at t (the loop is slower than the plant
    # or as fast: with dt = sample_time it is one sample per step).
    clock = w[W_CLOCK:W_CLOCK + N_CLOCK]
    while not math.isnan(pending_sample(t, dt, clock)):
        if w[W_CLIMB_RATE] == 0.0:       # the trajectory: z_ref through the climb-rate limit
            w[W_Z_CMD] = w[W_Z_REF]
        else:
            reach = w[W_CLIMB_RATE] * w[W_SAMPLE_TIME]
            w[W_Z_CMD] += min(max(w[W_Z_REF] - w[W_Z_CMD], -reach), reach)
        vehicle_sample(w, pid_state, pid_coefficients, table_pitch, table_thrust)
        clock[K_DONE] += 1.0
    if w[W_VARIABLE_PITCH] != 0.0:
        w[W_COLLECTIVE] = w[W_PITCH_CMD] + (w[W_COLLECTIVE] - w[W_PITCH_CMD]) * math.exp(
            -dt / w[W_SERVO_T])
    else:
        w[W_COLLECTIVE] = w[W_FIXED_PITCH]
    error_start = abs(w[W_Z_CMD] - w[W_Z])
    w[W_THRUST_TOTAL] = w[W_N_ROTORS] * w[W_THRUST]
    w[W_Z], w[W_V_Z], on_ground, w[W_A_Z] = heave_step(
        w[W_Z], w[W_V_Z], w[W_ON_GROUND] != 0.0, w[W_THRUST_TOTAL], w[W_MASS], w[W_GRAVITY],
        w[W_DRAG], dt)
    w[W_ON_GROUND] = 1.0 if on_ground else 0.0
    w[W_IAE] += 0.5 * (error_start + abs(w[W_Z_CMD] - w[W_Z])) * dt
    w[W_ALTITUDE_ERROR] = w[W_Z_CMD] - w[W_Z]
