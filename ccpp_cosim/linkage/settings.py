"""Blade settings → percentages (paper eq. 2–5) → normalised linkage inputs (eq. 6–10), and back.

Settings are the paper's three blade settings in degrees: collective θColl ∈ [−29°, 29°], cyclic 1
θCyc1 and cyclic 2 θCyc2 ∈ [−20°, 20°]. The normalised inputs (a, b, c) of the displacement
polynomials are dimensionless: a is the collective fraction, (c, b) the swash-plate tilt.

Quadrant of eq. 7 and 9 (a decision; the paper's text is ambiguous). Read literally with a plain
``atan``, b = θCyc2^P·sin(atan(θCyc2^P/θCyc1^P))/100 = sgn(θCyc1)·θCyc2²/ρ and
c = θCyc1^P·cos(atan(…))/100 = θCyc1·|θCyc1|/ρ (ρ = √(θCyc1² + θCyc2²), in fractions). That b is
even in θCyc2: cyclic 2 could never reverse the tilt, contradicting the 360° thrust-vectoring the
rig is built for, and b jumps by 2|θCyc2| when θCyc1 crosses zero, so eq. 8 (b = θCyc2 when
θCyc1 = 0) would be the limit from one side only. The quadrant-correct form used here,

    b = θCyc2 · |θCyc2| / ρ,     c = θCyc1 · |θCyc1| / ρ      (fractions of full scale),

equals eq. 7/9 in the first quadrant, gives sgn b = sgn θCyc2 and sgn c = sgn θCyc1 in all four,
and is continuous with eq. 8/10 on both axes (eq. 8/10 are its limits). It keeps the paper's
property that equal cyclic inputs C give b = c = C/√2 (tilt magnitude C, not √2·C). Its inverse
is closed-form: ρ = |b| + |c|, |θCyc1| = √(|c|·ρ), |θCyc2| = √(|b|·ρ).
"""

from __future__ import annotations

import math

from numba import njit

from ccpp_cosim import numba_cache  # noqa: F401  (kernel cache that survives FMU unpacking)

COLLECTIVE_MAX_DEG = 29.0
CYCLIC_MAX_DEG = 20.0
#: eq. 3: collective percentage per degree, 200 % / 58° = 3.44828 (the paper prints 3.44838).
K_COLL = 200.0 / 58.0
#: eq. 4 and 5: cyclic percentage per degree, 100 % / 20°.
K_CYC = 100.0 / 20.0

SETTING_NAMES = ("collective", "cyclic1", "cyclic2")
SETTING_LIMITS_DEG = (COLLECTIVE_MAX_DEG, CYCLIC_MAX_DEG, CYCLIC_MAX_DEG)


def percentages(collective_deg: float, cyclic1_deg: float,
                cyclic2_deg: float) -> tuple[float, float, float]:
    """Eq. 2, 4, 5: settings [deg] → percentages of full range [%]."""
    return K_COLL * collective_deg, K_CYC * cyclic1_deg, K_CYC * cyclic2_deg


def normalised_inputs(collective_deg: float, cyclic1_deg: float,
                      cyclic2_deg: float) -> tuple[float, float, float]:
    """Eq. 6–10 (quadrant-correct form, see the module docstring): settings [deg] → (a, b, c) [1]."""
    coll_p, cyc1_p, cyc2_p = percentages(collective_deg, cyclic1_deg, cyclic2_deg)
    a = coll_p / 100.0
    x, y = cyc1_p / 100.0, cyc2_p / 100.0
    if x == 0.0 or y == 0.0:            # eq. 8 and 10
        return a, y, x
    rho = math.hypot(x, y)
    return a, y * abs(y) / rho, x * abs(x) / rho


@njit(cache=True)
def settings_from_normalised(a: float, b: float, c: float) -> tuple[float, float, float]:
    """Inverse of :func:`normalised_inputs`: (a, b, c) [1] → (collective, cyclic1, cyclic2) [deg]."""
    a, b, c = float(a), float(b), float(c)
    rho = abs(b) + abs(c)
    x = math.copysign(math.sqrt(abs(c) * rho), c)
    y = math.copysign(math.sqrt(abs(b) * rho), b)
    return 100.0 * a / K_COLL, 100.0 * x / K_CYC, 100.0 * y / K_CYC


@njit(cache=True)
def range_excess_deg(collective_deg: float, cyclic1_deg: float, cyclic2_deg: float) -> float:
    """How far [deg] the settings lie outside the paper's ranges (0 inside; inf for NaN)."""
    values = (float(collective_deg), float(cyclic1_deg), float(cyclic2_deg))
    excess = 0.0
    for k in range(3):
        if not math.isfinite(values[k]):
            return math.inf
        excess = max(excess, abs(values[k]) - SETTING_LIMITS_DEG[k])
    return excess


def clamp_settings(collective_deg: float, cyclic1_deg: float,
                   cyclic2_deg: float) -> tuple[float, float, float]:
    """Settings [deg] clamped to the paper's ranges (finite inputs only)."""
    return tuple(min(max(value, -limit), limit)  # type: ignore[return-value]
                 for value, limit in zip((collective_deg, cyclic1_deg, cyclic2_deg),
                                         SETTING_LIMITS_DEG))
