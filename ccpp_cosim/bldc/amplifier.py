"""The brushless servo amplifier: 0–10 V reference → PWM duty of the driven bridge leg (compiled).

Inputs: the reference ``v_ref`` [V], the amplifier's measured current ``i_meas`` [A] (the current
of the conducting phase pair, positive when motoring in the commanded direction) and the state of
its integrator ``x_int`` [1]. Output: duty ``d`` in [0, 1] and the integrator's rate [1/s].

- Voltage (duty) mode: d = v_ref / v_ref_full. The current limit is an override: outside
  ±I_peak a PI correction (same gains as the current loop) pulls the duty back so the current
  stays at the limit; inside, the correction decays at the current-loop bandwidth, so in steady
  state d is exactly the commanded duty.
- Current (torque) mode: a PI current loop on i_ref = min(k_ref·v_ref, I_peak), with
  conditional-integration anti-windup at the duty limits.

The PI gains place the crossover at ``f_current`` with the zero on the winding pole R/L
(Kp = 2π·f·2L/V_bus per ampere of duty, Ki = Kp·R/L), see :func:`current_loop_gains`.
"""

from __future__ import annotations

import math

from ccpp_cosim.bldc.jit import kernel
from ccpp_cosim.bldc.layout import P_AMP, P_IPEAK, P_KI, P_KP, P_KREF, P_VFULL, P_WC


def current_loop_gains(f_current: float, R: float, L: float, V_bus: float) -> tuple[float, float]:
    """PI gains (Kp [1/A], Ki [1/(A.s)]) of the duty loop on a two-phase winding (2R, 2L)."""
    kp = 2.0 * math.pi * f_current * 2.0 * L / V_bus
    return kp, kp * R / L


@kernel
def _clip(value: float, low: float, high: float) -> float:
    return low if value < low else (high if value > high else value)


@kernel
def amplifier_duty(x_int: float, i_meas: float, v_ref: float, p) -> tuple[float, float]:
    """Duty [1] of the driven leg and the integrator rate [1/s]."""
    kp = p[P_KP]
    ki = p[P_KI]
    i_peak = p[P_IPEAK]
    if p[P_AMP] == 0.0:
        d_cmd = _clip(v_ref / p[P_VFULL], 0.0, 1.0)
        if i_meas > i_peak:
            error = i_peak - i_meas
        elif i_meas < -i_peak:
            error = -i_peak - i_meas
        else:
            return _clip(d_cmd + x_int, 0.0, 1.0), -x_int * p[P_WC]
        raw = d_cmd + x_int + kp * error
    else:
        i_ref = min(max(p[P_KREF] * v_ref, 0.0), i_peak)
        error = i_ref - i_meas
        raw = x_int + kp * error
    duty = _clip(raw, 0.0, 1.0)
    rate = ki * error
    if (raw >= 1.0 and rate > 0.0) or (raw <= 0.0 and rate < 0.0):
        rate = 0.0
    return duty, rate
