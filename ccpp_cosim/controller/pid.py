"""Discrete PID controller with the features a real speed loop needs.

Parallel form of the paper's eq. (24), u = Kp e + Ki ∫e dt + Kd de/dt, computed once per sample
period h (Åström & Hägglund's standard digital implementation):

    P_k = Kp (b r_k − y_k)                                       setpoint weight b on P
    D_k = a_d D_{k−1} + (Kd / (Tf + h)) [(c r_k − y_k) − (c r_{k−1} − y_{k−1})]
          a_d = Tf / (Tf + h)                                    first-order filter Tf, backward
                                                                 difference; c = 0 is derivative
                                                                 on measurement
    v_k = P_k + I_k + D_k,   u_k = clip(v_k, u_min, u_max)
    I_{k+1} = I_k + Ki h e_k + anti-windup term,  e_k = r_k − y_k

Anti-windup:
- back-calculation: the term is (1 − exp(−h/Tt)) (u_k − v_k), the exact discretisation of
  dI/dt = (u − v)/Tt over one sample, so a large h/Tt cannot make the tracking loop unstable;
  in saturation the integral settles at v − u = Ki h e / (1 − exp(−h/Tt)) ≈ Ki Tt e;
- clamping (conditional integration): the integral is frozen while the output is saturated and the
  error would drive it further into saturation;
- none: plain integration (for comparison).

Reset clears the history and sets the integral (to 0 by default, so the first output is P).

Manual mode: the output is the manual value (clipped) and the integral tracks it,
I = u_manual − P − D, so the first automatic sample starts from the manual output: bumpless
manual → auto transfer. Auto → manual is bumpless when the manual value is initialised from the
last automatic output (the caller's choice: a knob has its own position).

Units are the caller's: the gains carry [output unit / input unit] (Kp), [... / s] (Ki) and
[... · s] (Kd). All gains are non-negative (a reverse-acting loop negates its error upstream).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numba import njit

from ccpp_cosim import numba_cache  # noqa: F401  (kernel cache that survives FMU unpacking)
from ccpp_cosim.model import ModelError


class AntiWindup(IntEnum):
    """Anti-windup scheme; the integer codes are the FMU parameter values."""

    NONE = 0
    BACK_CALCULATION = 1
    CLAMPING = 2


@dataclass(frozen=True)
class PidGains:
    """Parallel PID gains: ``kp`` [u/y], ``ki`` [u/(y·s)], ``kd`` [u·s/y]."""

    kp: float
    ki: float = 0.0
    kd: float = 0.0


@dataclass(frozen=True)
class PidSettings:
    """Everything fixed about one PID.

    ``sample_time`` h [s]; ``u_min``, ``u_max`` output limits [u]; ``b``, ``c`` setpoint weights on
    P and D [1]; ``t_filter`` derivative filter time constant Tf [s] (0 = unfiltered);
    ``t_track`` back-calculation tracking time constant Tt [s]; ``anti_windup`` the scheme.
    ``name`` prefixes the variable names in error messages (``speed_`` → ``speed_kp``).
    """

    gains: PidGains
    sample_time: float
    u_min: float
    u_max: float
    b: float = 1.0
    c: float = 0.0
    t_filter: float = 0.0
    t_track: float = 1.0
    anti_windup: AntiWindup = AntiWindup.BACK_CALCULATION
    name: str = ""

    def validate(self) -> None:
        """Raise ModelError naming the first bad setting and its value."""
        p = self.name
        for label, value in (("kp", self.gains.kp), ("ki", self.gains.ki), ("kd", self.gains.kd)):
            if not (math.isfinite(value) and value >= 0):
                raise ModelError(f"{p}{label} = {value!r} must be non-negative and finite")
        if not (math.isfinite(self.sample_time) and self.sample_time > 0):
            raise ModelError(f"{p}sample_time = {self.sample_time!r} s must be positive and finite")
        if not (math.isfinite(self.u_min) and math.isfinite(self.u_max)):
            raise ModelError(f"{p}u_min = {self.u_min!r}, {p}u_max = {self.u_max!r} must be finite")
        if not self.u_min < self.u_max:
            raise ModelError(f"{p}u_min = {self.u_min!r} is not below {p}u_max = {self.u_max!r} "
                             "(inverted output limits)")
        for label, value in (("b", self.b), ("c", self.c)):
            if not (math.isfinite(value) and 0 <= value <= 1):
                raise ModelError(f"{p}{label} = {value!r} is outside [0, 1]")
        if not (math.isfinite(self.t_filter) and self.t_filter >= 0):
            raise ModelError(f"{p}t_filter = {self.t_filter!r} s must be non-negative and finite")
        if not (math.isfinite(self.t_track) and self.t_track > 0):
            raise ModelError(f"{p}t_track = {self.t_track!r} s must be positive and finite")
        try:
            AntiWindup(self.anti_windup)
        except ValueError:
            raise ModelError(f"{p}anti_windup = {self.anti_windup!r} is not one of "
                             f"{[int(m) for m in AntiWindup]}") from None


# The state and coefficients of one PID in float64 arrays, so that compiled loops (the controller's
# and the vehicle's steps) advance it with :func:`pid_update` in place, as :class:`DiscretePid` does.
S_INTEGRAL = 0      # I_k [u]
S_DERIVATIVE = 1    # D_k [u]
S_OUTPUT = 2        # u_k [u]
S_UNSATURATED = 3   # v_k [u], the output before the limits
S_PREVIOUS = 4      # the previous weighted derivative signal c r − y [y]
S_HAS_PREVIOUS = 5  # 1 once there is a previous sample (0 after a reset)
N_STATE = 6

C_KP = 0            # [u/y]
C_KI_H = 1          # Ki·h [u/y]
C_B = 2             # setpoint weights [1]
C_C = 3
C_U_MIN = 4         # output limits [u]
C_U_MAX = 5
C_A_D = 6           # Tf/(Tf + h) [1]
C_B_D = 7           # Kd/(Tf + h) [u/y]
C_TRACK = 8         # 1 − exp(−h/Tt) [1]
C_ANTI_WINDUP = 9   # AntiWindup code
N_COEFFICIENTS = 10


@njit(cache=True)
def pid_reset(state: np.ndarray, integral: float) -> None:
    """Forget the history; the integral set to ``integral`` [u]."""
    state[S_DERIVATIVE] = 0.0
    state[S_HAS_PREVIOUS] = 0.0
    state[S_INTEGRAL] = integral


@njit(cache=True)
def pid_update(state: np.ndarray, coefficients: np.ndarray, setpoint: float, measurement: float,
               manual: bool, manual_output: float) -> float:
    """One sample in place on ``state``: the output u_k [u] for setpoint r_k and measurement y_k
    (finite; the caller checks)."""
    k = coefficients
    u_min, u_max = k[C_U_MIN], k[C_U_MAX]
    error = setpoint - measurement
    proportional = k[C_KP] * (k[C_B] * setpoint - measurement)
    weighted = k[C_C] * setpoint - measurement
    if state[S_HAS_PREVIOUS] != 0.0:
        state[S_DERIVATIVE] = (k[C_A_D] * state[S_DERIVATIVE]
                               + k[C_B_D] * (weighted - state[S_PREVIOUS]))
    state[S_PREVIOUS] = weighted
    state[S_HAS_PREVIOUS] = 1.0
    if manual:
        output = min(max(manual_output, u_min), u_max)
        state[S_OUTPUT] = output
        state[S_UNSATURATED] = output
        state[S_INTEGRAL] = output - proportional - state[S_DERIVATIVE]
        return output
    v = proportional + state[S_INTEGRAL] + state[S_DERIVATIVE]
    u = min(max(v, u_min), u_max)
    increment = k[C_KI_H] * error
    scheme = k[C_ANTI_WINDUP]
    if scheme == 1.0:        # AntiWindup.BACK_CALCULATION
        state[S_INTEGRAL] += increment + k[C_TRACK] * (u - v)
    elif scheme == 2.0:      # AntiWindup.CLAMPING
        pushing_up = v > u_max and increment > 0
        pushing_down = v < u_min and increment < 0
        if not (pushing_up or pushing_down):
            state[S_INTEGRAL] += increment
    else:
        state[S_INTEGRAL] += increment
    state[S_UNSATURATED] = v
    state[S_OUTPUT] = u
    return u


def _state_entry(slot: int, doc: str) -> property:
    """A read-only float view of ``state[slot]``."""
    return property(lambda pid: float(pid.state[slot]), doc=doc)


class DiscretePid:
    """One PID evaluated at its sample instants; call :meth:`update` once per sample.

    State: integral I [u], filtered derivative D [u], previous weighted derivative signal, kept
    in :attr:`state` (layout ``S_*``) with the coefficients in :attr:`coefficients` (``C_*``).
    """

    def __init__(self, settings: PidSettings) -> None:
        self.state = np.zeros(N_STATE)
        self.coefficients = np.zeros(N_COEFFICIENTS)
        self.retune(settings)

    def retune(self, settings: PidSettings) -> None:
        """New settings (gains, limits, ...) between samples; integral and filter state are kept."""
        settings.validate()
        self.settings = settings
        h, tf = settings.sample_time, settings.t_filter
        k = self.coefficients
        k[C_KP] = settings.gains.kp
        k[C_KI_H] = settings.gains.ki * h
        k[C_B], k[C_C] = settings.b, settings.c
        k[C_U_MIN], k[C_U_MAX] = settings.u_min, settings.u_max
        k[C_A_D] = tf / (tf + h)
        k[C_B_D] = settings.gains.kd / (tf + h)
        k[C_TRACK] = 1.0 - math.exp(-h / settings.t_track)
        k[C_ANTI_WINDUP] = float(settings.anti_windup)

    integral = _state_entry(S_INTEGRAL, "I_k [u]")
    derivative = _state_entry(S_DERIVATIVE, "D_k [u]")
    output = _state_entry(S_OUTPUT, "u_k [u]")
    unsaturated = _state_entry(S_UNSATURATED, "v_k, the output before the limits [u]")

    def reset(self, integral: float = 0.0) -> None:
        """Forget the history: filtered derivative and previous sample cleared, the integral set
        to ``integral`` [u] (0: a plain restart, whose first output is P alone)."""
        if not math.isfinite(integral):
            raise ModelError(f"{self.settings.name}integral = {integral!r} is not finite")
        pid_reset(self.state, float(integral))

    def update(self, setpoint: float, measurement: float, manual: bool = False,
               manual_output: float = 0.0) -> float:
        """One sample: the output u_k [u] for setpoint r_k and measurement y_k."""
        s = self.settings
        for label, value in (("setpoint", setpoint), ("measurement", measurement),
                             ("manual output", manual_output)):
            if not math.isfinite(value):
                raise ModelError(f"{s.name}{label} = {value!r} is not finite")
        return pid_update(self.state, self.coefficients, float(setpoint), float(measurement),
                          bool(manual), float(manual_output))
