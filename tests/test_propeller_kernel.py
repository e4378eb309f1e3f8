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
from ccpp_cosim.propeller.elements import _sum_revolution, _sum_revolution_and_slopes
from ccpp_cosim.propeller.sections import section_forces, section_forces_and_slopes_at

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


@njit(cache=False)
def _section_slopes(speed_t: np.ndarray, v_through: np.ndarray, pitch: np.ndarray,
                    forward: bool, chord: float, fluid: tuple, airfoil: np.ndarray
                    ) -> np.ndarray:
    out = np.empty((speed_t.size, 4))
    for k in range(speed_t.size):
        out[k] = section_forces_and_slopes_at(forward, speed_t[k], chord, v_through[k], pitch[k],
                                              fluid[0], fluid[1], fluid[2], airfoil)
    return out


@pytest.mark.parametrize("forward", [True, False])
@pytest.mark.parametrize("preset", [0, 1])
def test_section_slopes_are_the_derivatives_of_the_section_forces(forward: bool,
                                                                  preset: int) -> None:
    """∂f/∂U of the analytic Newton solve against central differences of the forces themselves
    (section_forces), stalled and unstalled, past the critical Mach number (thesis preset in
    air), reversed flow and rotation; the forces themselves bit for bit. Points with a kink of
    the model (a stall limit, the Mach cap) between the differences are left out: there the
    one-sided and the two-sided differences disagree."""
    rotor = PRESETS[preset]()
    medium = rotor.medium
    rng = np.random.default_rng(31 + preset + 2 * forward)
    count = 3000
    speed_t = rng.uniform(0.5, 1.1 * medium.speed_of_sound if preset else 30.0, count)
    v_through = rng.uniform(-0.6, 0.6, count) * speed_t
    pitch = rng.uniform(-1.2, 1.2, count)
    fluid = (medium.density / medium.viscosity, 1.0 / medium.speed_of_sound,
             0.5 * medium.density)
    chord = 0.03
    slopes = _section_slopes(speed_t, v_through, pitch, forward, chord, fluid,
                             rotor.airfoil_params)
    checked = 0
    for k in range(count):
        def forces(u: float) -> np.ndarray:
            return np.array(section_forces((1.0 if forward else -1.0) * speed_t[k], 1.0, chord,
                                           u, pitch[k], medium.density, medium.viscosity,
                                           medium.speed_of_sound, rotor.airfoil_params))
        at = forces(v_through[k])
        assert tuple(slopes[k, :2]) == tuple(at)
        h = 1e-5 * speed_t[k]
        ahead, behind = (forces(v_through[k] + h) - at) / h, (at - forces(v_through[k] - h)) / h
        if np.any(np.abs(ahead - behind) > 1e-3 * (np.abs(ahead) + np.abs(behind)) + 1e-9):
            continue
        checked += 1
        np.testing.assert_allclose(slopes[k, 2:], 0.5 * (ahead + behind), rtol=1e-5,
                                   atol=1e-9 * np.max(np.abs(at)) / h)
    assert checked > 0.9 * count


def test_revolution_slopes_are_the_derivatives_of_the_revolution_average() -> None:
    """The six revolution-averaged sums and their derivatives with respect to the harmonic
    inflow (the Newton solve's Jacobian) against central differences of _sum_revolution, with
    and without rake; the sums bit for bit."""
    for rake in (0.0, math.radians(12.0)):
        rotor = PRESETS[0]().with_changes(rake=rake)
        medium = rotor.medium
        v_b = np.linspace(0.3, 0.7, rotor.n_stations)

        def args(x_cos: float, x_sin: float) -> tuple:
            return (47.0, 0.2, math.radians(20.0), math.radians(8.0), math.radians(-5.0),
                    rotor.azimuth_grid, rotor.r, rotor.chord_at, rotor.twist_at, rotor.radius,
                    v_b, x_cos, x_sin, medium.density, medium.viscosity, medium.speed_of_sound,
                    rotor.airfoil_params, rotor.rake_factors)

        x, h = (0.12, -0.05), 1e-6
        sums, slopes = _sum_revolution_and_slopes(*args(*x))
        np.testing.assert_array_equal(sums, _sum_revolution(*args(*x)))
        for row, step in ((0, (h, 0.0)), (1, (0.0, h))):
            ahead = _sum_revolution(*args(x[0] + step[0], x[1] + step[1]))
            behind = _sum_revolution(*args(x[0] - step[0], x[1] - step[1]))
            np.testing.assert_allclose(slopes[row], (ahead - behind) / (2 * h), rtol=1e-6,
                                       atol=1e-8 * np.max(np.abs(sums)))
