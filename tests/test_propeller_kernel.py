"""The propeller's faster section arithmetic is the literal model to rounding.

The compiled sections compute the Reynolds factor for REexp = −0.5 as a square root and skip the
reversed-flow wrap where it is the identity. Each is checked here against the literal formula
(the power, the wrap), and whole
sections against a plain-Python transcription of the thesis' eqs. 2.20–2.23 with QPROP's
coefficients, over stalled, reversed, still and backwards-turning sections.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from ccpp_cosim.propeller import airfoil as af
from ccpp_cosim.propeller.geometry import PRESETS
from ccpp_cosim.propeller.sections import section_forces

ULP = 2.0 ** -52


@njit(cache=False)
def _factors(reynolds: np.ndarray, params: np.ndarray) -> np.ndarray:
    out = np.empty(reynolds.size)
    for k in range(reynolds.size):
        out[k] = af.reynolds_factor(reynolds[k], params)
    return out


@pytest.mark.parametrize("exponent", [-0.5, -0.2, 0.0, 0.3])
def test_reynolds_factor_is_the_power_law(exponent: float) -> None:
    params = af.symmetric_naca0009().params
    params[af.RE_EXP] = exponent
    reynolds = np.concatenate([10.0 ** np.random.default_rng(22).uniform(-3, 9, 20_000),
                               [0.0, 1e3, math.inf, math.nan]])
    expected = (np.maximum(reynolds, af.REYNOLDS_FLOOR) / params[af.RE_REF]) ** exponent
    got = _factors(reynolds, params)
    np.testing.assert_array_equal(np.isnan(got), np.isnan(expected))
    finite = np.isfinite(expected)
    np.testing.assert_array_equal(got[~finite], expected[~finite])
    # −0.5: the square root; other exponents: the C library's power (numpy's may differ by 1 ulp).
    tolerance = 2.0 * ULP if exponent == -0.5 else ULP
    assert np.all(np.abs(got[finite] - expected[finite]) <= tolerance * np.abs(expected[finite]))


def _literal_coefficients(alpha: float, reynolds: float, mach: float,
                          p: np.ndarray) -> tuple[float, float]:
    """QPROP's coefficients exactly as the module docstring writes them."""
    alpha = alpha - math.pi * math.floor(alpha / math.pi + 0.5)
    mach_sq = min(mach * mach, af.MACH_SQUARED_CAP)
    cl = (p[af.CL0] + p[af.CLA] * alpha) / math.sqrt(1.0 - mach_sq)
    stalled = cl > p[af.CLMAX] or cl < p[af.CLMIN]
    if stalled:
        limit = p[af.CLMAX] if cl > p[af.CLMAX] else p[af.CLMIN]
        cl = limit * math.cos(alpha - p[af.CL0] / p[af.CLA])
    cd2 = p[af.CD2U] if cl > p[af.CLCD0] else p[af.CD2L]
    cd = ((p[af.CD0] + cd2 * (cl - p[af.CLCD0]) ** 2)
          * (max(reynolds, af.REYNOLDS_FLOOR) / p[af.RE_REF]) ** p[af.RE_EXP])
    if mach > p[af.MACH_CRIT]:
        cd += 10.0 * (mach - p[af.MACH_CRIT]) ** 3
    if stalled:
        cd += 2.0 * math.sin(alpha - (p[af.CLCD0] - p[af.CL0]) / p[af.CLA]) ** 2
    return cl, cd


@pytest.mark.parametrize("section", [af.thesis_naca0009, af.symmetric_naca0009])
def test_coefficients_equal_the_literal_formulas(section) -> None:
    foil = section()
    rng = np.random.default_rng(23)
    alpha = np.concatenate([rng.uniform(-8.0, 8.0, 3000), [-1.5, 1.5, -1.4999999999999998,
                                                           1.4999999999999998, math.pi / 2,
                                                           -math.pi / 2, 0.0, -0.0]])
    reynolds = 10.0 ** rng.uniform(1, 7, alpha.size)
    mach = rng.uniform(0.0, 1.2, alpha.size)
    cl, cd = foil.coefficients(alpha, reynolds, mach)
    for k in range(alpha.size):
        lift, drag = _literal_coefficients(alpha[k], reynolds[k], mach[k], foil.params)
        assert cl[k] == lift, alpha[k]           # the lift has no changed arithmetic
        assert abs(cd[k] - drag) <= 4.0 * ULP * drag, alpha[k]


def _literal_section(omega: float, r: float, chord: float, v_through: float, pitch: float,
                     density: float, viscosity: float, speed_of_sound: float,
                     params: np.ndarray) -> tuple[float, float]:
    """Eqs. 2.20–2.23 as the sections' docstring writes them (math.atan2, ρWc/μ, W/a)."""
    speed_t = abs(omega) * r
    w = math.sqrt(speed_t ** 2 + v_through ** 2)
    alpha = (pitch if omega >= 0.0 else -pitch) - math.atan2(v_through, speed_t)
    cl, cd = _literal_coefficients(alpha, density * w * chord / viscosity,
                                   w / speed_of_sound, params)
    half_rho_c_w = 0.5 * density * chord * w
    f_x = half_rho_c_w * (cl * speed_t - cd * v_through)
    f_q = half_rho_c_w * (cl * v_through + cd * speed_t)
    return f_x, (-f_q if omega >= 0.0 else f_q)


def test_section_forces_equal_the_literal_formulas() -> None:
    """Rounding differences of a few ulps in φ, Re, M and the Reynolds factor: relative to the
    section's force scale ½ρcW²(|CL| + CD) the forces agree to 1e-13 (stall included)."""
    rotor = PRESETS[0]()
    medium = rotor.medium
    rng = np.random.default_rng(24)
    for name in ("thesis", "symmetric"):
        params = (af.thesis_naca0009() if name == "thesis" else af.symmetric_naca0009()).params
        for _ in range(4000):
            omega = float(rng.choice([rng.uniform(-80, 80), 0.0, rng.uniform(-1e-3, 1e-3)]))
            r, chord = float(rng.uniform(0.01, 0.2)), float(rng.uniform(0.01, 0.05))
            v = float(rng.choice([rng.uniform(-6, 6), 0.0, rng.uniform(-1e-4, 1e-4)]))
            pitch = float(rng.uniform(-7, 7))
            fluid = (medium.density, medium.viscosity, medium.speed_of_sound, params)
            got = section_forces(omega, r, chord, v, pitch, *fluid)
            expected = _literal_section(omega, r, chord, v, pitch, *fluid)
            w2 = (omega * r) ** 2 + v * v
            scale = 0.5 * medium.density * chord * w2 * 3.0
            for a, b in zip(got, expected):
                assert abs(a - b) <= 1e-13 * scale, (omega, r, chord, v, pitch)
