"""The motor's communication step, compiled: input checks, the mode's kernel and the outputs in
one call (:class:`ccpp_cosim.bldc.motor.BldcMotor` publishes the output arrays it fills)."""

from __future__ import annotations

import math

from ccpp_cosim.bldc import layout as ix
from ccpp_cosim.bldc.average import advance_average
from ccpp_cosim.bldc.first_order import advance_first_order
from ccpp_cosim.bldc.jit import kernel
from ccpp_cosim.bldc.parameters import V_REF_MAX, V_REF_MIN
from ccpp_cosim.bldc.switching import advance_switching

RAD_S_TO_RPM = 60.0 / (2.0 * math.pi)

#: Outputs in the order of the arrays :func:`gather_outputs` fills (Reals, then Integers).
REAL_OUTPUTS = ("T_e", "v_a", "v_b", "v_c", "e_a", "e_b", "e_c", "i_a", "i_b", "i_c", "i_dc",
                "P_elec", "theta_e", "duty", "omega_m", "speed_rpm", "hall_speed_rpm", "theta_m")
INTEGER_OUTPUTS = ("hall_a", "hall_b", "hall_c")
OUTPUT_NAMES = REAL_OUTPUTS + INTEGER_OUTPUTS

#: What :func:`bldc_step` returns.
STEPPED, BAD_INPUT, RUNAWAY = 0, 1, 2


@kernel
def gather_outputs(x, y, reals, integers) -> None:
    """The outputs of state ``x`` and kernel outputs ``y`` into ``reals`` and ``integers``."""
    slots = (ix.Y_TE, ix.Y_VA, ix.Y_VB, ix.Y_VC, ix.Y_EA, ix.Y_EB, ix.Y_EC, ix.Y_IA, ix.Y_IB,
             ix.Y_IC, ix.Y_IDC, ix.Y_PELEC, ix.Y_THETA_E, ix.Y_DUTY)
    for k in range(len(slots)):
        reals[k] = y[slots[k]]
    omega = x[ix.X_OMEGA]
    reals[14] = omega
    reals[15] = omega * RAD_S_TO_RPM
    reals[16] = y[ix.Y_HALL_SPEED] * RAD_S_TO_RPM
    reals[17] = x[ix.X_THETA]
    integers[0] = int(y[ix.Y_HA])
    integers[1] = int(y[ix.Y_HB])
    integers[2] = int(y[ix.Y_HC])


@kernel
def bldc_step(mode: int, x, p, u, t: float, dt: float, h_average: float, y, reals,
              integers) -> int:
    """One communication step from ``t`` over ``dt`` [s] in ``mode`` (0 switching, 1 average,
    2 first-order; ``h_average`` [s] the internal step of the last two); nothing is changed on
    a bad step or input (BAD_INPUT: the model names it)."""
    v_ref, direction = u[ix.U_VREF], u[ix.U_DIR]
    if not (math.isfinite(dt) and dt > 0.0 and V_REF_MIN <= v_ref <= V_REF_MAX
            and math.isfinite(u[ix.U_TLOAD]) and (direction == 1.0 or direction == -1.0)):
        return BAD_INPUT
    if mode == 0:
        if not advance_switching(x, p, u, t, dt, y):
            return RUNAWAY
    elif mode == 1:
        advance_average(x, p, u, t, dt, h_average, y)
    else:
        advance_first_order(x, p, u, t, dt, h_average, y)
    gather_outputs(x, y, reals, integers)
    return STEPPED
