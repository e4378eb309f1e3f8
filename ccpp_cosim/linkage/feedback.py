"""Potentiometer feedback (paper eq. 15–17) read by the 16-bit 0–10 V DAQ (eq. 18–19).

Each actuator carries a linear potentiometer: absolute extension x_j = 0.2359 in/V · Va_j. The
displacements L_j of the polynomials are measured from the neutral position (all settings zero,
L ≈ 0, of either sign), so the pot reads x_j = L_j + x_neutral; we place the neutral position at
mid-scale, x_neutral = 5 V · 0.2359 in/V = 1.1795 in (the paper does not give it), which keeps the
needed stroke (about −0.69 … +0.60 in) inside the 0–10 V range.

The DAQ rounds to the nearest of 2¹⁶ codes over 0–10 V (one count = 10 V / 65536 = 0.000152588 V,
eq. 18, i.e. 3.5996·10⁻⁵ in, eq. 19) and saturates at 0 and 65535 counts. Near a cyclic axis the
settings computed back go as the square root of the tilt (see :mod:`.settings`): one count in b
near b = 0 is ≈ 0.2° of cyclic 2 at full cyclic 1, so measured cyclic settings jitter there.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ccpp_cosim import numba_cache  # noqa: F401  (kernel cache that survives FMU unpacking)

INCH_PER_VOLT = 0.2359
DAQ_BITS = 16
DAQ_RANGE_V = 10.0
#: Pot reading at the neutral position [V] and the corresponding extension [in].
NEUTRAL_V = 5.0
NEUTRAL_IN = NEUTRAL_V * INCH_PER_VOLT


@njit(cache=True)
def pot_voltage(displacement_in: float, neutral_in: float = NEUTRAL_IN) -> float:
    """Eq. 15–17: displacement from neutral [in] → potentiometer voltage [V] (not quantised)."""
    return (displacement_in + neutral_in) / INCH_PER_VOLT


@njit(cache=True)
def displacement_from_voltage(voltage: float, neutral_in: float = NEUTRAL_IN) -> float:
    """Eq. 15–17 inverted: potentiometer voltage [V] → displacement from neutral [in]."""
    return INCH_PER_VOLT * voltage - neutral_in


@njit(cache=True)
def daq_step(bits: int = DAQ_BITS, range_v: float = DAQ_RANGE_V) -> float:
    """Eq. 18: one DAQ count [V]."""
    return range_v / 2 ** bits


def quantise(voltage: float, bits: int = DAQ_BITS, range_v: float = DAQ_RANGE_V) -> float:
    """The DAQ's reading [V] of ``voltage`` [V]: nearest code, saturated to 0 … (2^bits − 1)."""
    if not math.isfinite(voltage):
        raise ValueError(f"voltage = {voltage!r} is not finite")
    return quantised(float(voltage), bits, float(range_v))


@njit(cache=True)
def quantised(voltage: float, bits: int, range_v: float) -> float:
    """:func:`quantise` of a finite ``voltage`` [V] (no check)."""
    step = daq_step(bits, range_v)
    top = 2 ** bits - 1
    # Clipped to a code beyond either end before rounding: the same code, and no overflow.
    scaled = min(max(voltage / step, -1.0), top + 1.0)
    code = min(max(round(scaled), 0), top)
    return code * step


class PotentiometerDaq:
    """Three pots through the DAQ, with optional Gaussian noise [V] (seeded, reproducible)."""

    def __init__(self, noise_std_v: float = 0.0, seed: int = 0, bits: int = DAQ_BITS,
                 range_v: float = DAQ_RANGE_V, neutral_in: float = NEUTRAL_IN) -> None:
        self.noise_std_v = noise_std_v
        self.bits = bits
        self.range_v = range_v
        self.neutral_in = neutral_in
        self._rng = np.random.default_rng(seed)

    def noise(self, n: int) -> np.ndarray:
        """The next ``n`` noise samples [V] (zeros without noise, and no draw)."""
        if self.noise_std_v > 0.0:
            return self._rng.normal(0.0, self.noise_std_v, n)
        return np.zeros(n)

    def read(self, displacements_in: list[float]) -> list[float]:
        """Displacements [in] → quantised pot voltages [V]."""
        voltages = [pot_voltage(x, self.neutral_in) for x in displacements_in]
        if self.noise_std_v > 0.0:
            voltages = [v + float(n) for v, n in zip(voltages, self.noise(len(voltages)))]
        return [quantise(v, self.bits, self.range_v) for v in voltages]

    def displacements(self, voltages: list[float]) -> list[float]:
        """Quantised pot voltages [V] → displacements from neutral [in], as the rig computes them."""
        return [displacement_from_voltage(v, self.neutral_in) for v in voltages]
