"""Tuning helpers: classic Ziegler–Nichols rules and a relay-feedback (Åström–Hägglund) auto-tune.

Ziegler–Nichols from the ultimate gain Ku (the P gain at which the loop oscillates steadily) and
the ultimate period Tu [s]:

    P    Kp = 0.5 Ku
    PI   Kp = 0.45 Ku, Ti = Tu / 1.2
    PID  Kp = 0.6 Ku,  Ti = Tu / 2,  Td = Tu / 8          Ki = Kp / Ti, Kd = Kp Td

The thesis' Table 4.1 prints the same rule as "Kp = Pu/2, Pu/2.2, Pu/1.7" and puts Tu/1.2, Tu/2,
Tu/8 in its "Ki" and "Kd" columns: those are the time constants Ti and Td, not gains. Using them as
gains (Ki = Tu/1.2) gives an integral gain that grows with a slower plant, the wrong way round;
this module returns gains, Ki = Kp/Ti and Kd = Kp·Td.

Relay feedback: an ideal relay u = bias ± d on the error drives the loop into a limit cycle of
period Tu (≈ the ultimate period) and output amplitude a; the describing function of the relay
gives Ku ≈ 4 d / (π a). With a hysteresis ε against noise, Ku ≈ 4 d / (π √(a² − ε²)).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ccpp_cosim.controller.pid import PidGains
from ccpp_cosim.model import ModelError

#: Ziegler–Nichols ultimate-cycle rule: kind → (Kp/Ku, Ti/Tu, Td/Tu); Ti = inf means no I.
ZIEGLER_NICHOLS: dict[str, tuple[float, float, float]] = {
    "P": (0.5, math.inf, 0.0),
    "PI": (0.45, 1 / 1.2, 0.0),
    "PID": (0.6, 0.5, 0.125),
}


def ziegler_nichols(ku: float, tu: float, kind: str = "PID") -> PidGains:
    """Classic Ziegler–Nichols gains from ultimate gain ``ku`` [u/y] and period ``tu`` [s]."""
    if not (math.isfinite(ku) and ku > 0):
        raise ModelError(f"ku = {ku!r} must be positive and finite")
    if not (math.isfinite(tu) and tu > 0):
        raise ModelError(f"tu = {tu!r} s must be positive and finite")
    try:
        kp_ratio, ti_ratio, td_ratio = ZIEGLER_NICHOLS[kind]
    except KeyError:
        raise ModelError(f"kind = {kind!r} is not one of {sorted(ZIEGLER_NICHOLS)}") from None
    kp = kp_ratio * ku
    return PidGains(kp=kp, ki=kp / (ti_ratio * tu), kd=kp * td_ratio * tu)


@dataclass(frozen=True)
class RelayResult:
    """Outcome of a relay experiment.

    ``ku`` ultimate gain estimate [u/y]; ``tu`` oscillation period [s]; ``amplitude`` half
    peak-to-peak of the output a [y]; ``cycles`` full cycles averaged; ``t``, ``u``, ``y`` the
    record.
    """

    ku: float
    tu: float
    amplitude: float
    cycles: int
    t: np.ndarray
    u: np.ndarray
    y: np.ndarray


def relay_autotune(plant_step: Callable[[float, float], float], *, y0: float, setpoint: float,
                   bias: float, relay_amplitude: float, dt: float, duration: float,
                   hysteresis: float = 0.0, average_cycles: int = 3) -> RelayResult:
    """Run a relay experiment on a simulated plant and estimate Ku and Tu.

    ``plant_step(u, dt) -> y`` advances the plant by ``dt`` [s] with input ``u`` held and returns
    its output. The relay is u = bias + d while r − y > ε, bias − d while r − y < −ε (d =
    ``relay_amplitude``, ε = ``hysteresis``), starting at bias + d if y0 < r. Tu and a are taken
    over the last ``average_cycles`` full cycles, once the start-up transient has died out; at least
    two more cycles than that must fit in ``duration``.
    """
    for label, value in (("relay_amplitude", relay_amplitude), ("dt", dt), ("duration", duration)):
        if not (math.isfinite(value) and value > 0):
            raise ModelError(f"{label} = {value!r} must be positive and finite")
    if not (math.isfinite(hysteresis) and hysteresis >= 0):
        raise ModelError(f"hysteresis = {hysteresis!r} must be non-negative and finite")
    n = int(round(duration / dt))
    t = np.arange(n + 1) * dt
    u = np.empty(n + 1)
    y = np.empty(n + 1)
    y[0] = y0
    high = y0 < setpoint
    rising_switches: list[int] = []
    for k in range(n + 1):
        error = setpoint - y[k]
        if high and error < -hysteresis:
            high = False
        elif not high and error > hysteresis:
            high = True
            rising_switches.append(k)
        u[k] = bias + relay_amplitude if high else bias - relay_amplitude
        if k < n:
            y[k + 1] = plant_step(u[k], dt)
    if average_cycles < 1:
        raise ModelError(f"average_cycles = {average_cycles!r} must be at least 1")
    usable = rising_switches[-(average_cycles + 1):]
    if len(rising_switches) < average_cycles + 3:
        raise ModelError(f"relay experiment of {duration!r} s gave {len(rising_switches)} cycles; "
                         "no steady oscillation (lengthen the run or raise relay_amplitude)")
    # Switching instants interpolated between samples: where y crosses r − ε downwards.
    crossings = []
    for k in usable:
        level = setpoint - hysteresis
        y_a, y_b = y[k - 1], y[k]
        fraction = (y_a - level) / (y_a - y_b) if y_a != y_b else 1.0
        crossings.append(t[k - 1] + min(max(fraction, 0.0), 1.0) * dt)
    periods = np.diff(crossings)
    window = slice(usable[0], usable[-1] + 1)
    amplitude = 0.5 * (y[window].max() - y[window].min())
    if amplitude <= hysteresis:
        raise ModelError(f"relay output amplitude {amplitude!r} does not exceed the hysteresis "
                         f"{hysteresis!r}")
    ku = 4 * relay_amplitude / (math.pi * math.sqrt(amplitude**2 - hysteresis**2))
    return RelayResult(ku=ku, tu=float(periods.mean()), amplitude=float(amplitude),
                       cycles=len(periods), t=t, u=u, y=y)


def relay_tune(plant_step: Callable[[float, float], float], kind: str = "PI",
               **relay_kwargs: float) -> tuple[PidGains, RelayResult]:
    """Relay experiment followed by the Ziegler–Nichols rule ``kind``."""
    result = relay_autotune(plant_step, **relay_kwargs)
    return ziegler_nichols(result.ku, result.tu, kind), result
