"""Linkage kinematics both ways: blade settings [deg] ↔ actuator displacements [in].

``inverse`` is the paper's chain (eq. 2–13): settings → (a, b, c) → polynomials. ``forward`` is
what the rig has to compute from its potentiometers: the 3×3 nonlinear solve of the polynomials for
(a, b, c), then the closed-form inverse of eq. 6–10. The solve is Newton's method with the analytic
Jacobian, started from the inverse of the linear part (p_j1…p_j3), with a backtracking line
search; if that fails it falls back to a continuation from the linear to the full polynomial
(the nonlinear terms switched on in steps, Newton-corrected at each), which follows the one root
connected to the linear solution (compiled with numba: the solve runs every step of a moving
linkage). A displacement triple whose settings lie outside the paper's
ranges (±29°, ±20°, ±20°) by more than ``tolerance_deg``, or for which no root is found, is outside
what the linkage can reach: :class:`UnreachableError`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from ccpp_cosim import numba_cache  # noqa: F401  (kernel cache that survives FMU unpacking)
from ccpp_cosim.linkage import polynomial
from ccpp_cosim.linkage.settings import (clamp_settings, normalised_inputs, range_excess_deg,
                                         settings_from_normalised)
from ccpp_cosim.model import ModelError

#: Residual [in] below which the polynomial solve has converged (≈ 1000 × machine precision).
RESIDUAL_TOL_IN = 1e-13
_MAX_NEWTON = 40
_CONTINUATION_STEPS = 20

_OFFSETS, _LINEAR = polynomial.linear_part()
_COEFFICIENTS, _EXPONENTS = polynomial.term_arrays()


class UnreachableError(ModelError):
    """A displacement triple that no blade setting within the ranges produces."""


def inverse(collective_deg: float, cyclic1_deg: float, cyclic2_deg: float) -> np.ndarray:
    """Settings [deg] → actuator displacements L_1..3 [in] (paper eq. 2–13).

    Raises ModelError for non-finite settings. Settings outside the ranges are evaluated as given
    (the polynomial extrapolates); callers clamp first if they need to.
    """
    for name, value in zip(("collective_deg", "cyclic1_deg", "cyclic2_deg"),
                           (collective_deg, cyclic1_deg, cyclic2_deg)):
        if not math.isfinite(value):
            raise ModelError(f"{name} = {value!r} is not finite")
    return polynomial.displacements(*normalised_inputs(collective_deg, cyclic1_deg, cyclic2_deg))


@njit(cache=True)
def _solve3(m: np.ndarray, r0: float, r1: float, r2: float) -> tuple[bool, float, float, float]:
    """x with m·x = r for a 3×3 matrix (Cramer's rule); (False, …) if singular."""
    a, b, c = m[0, 0], m[0, 1], m[0, 2]
    d, e, f = m[1, 0], m[1, 1], m[1, 2]
    g, h, i = m[2, 0], m[2, 1], m[2, 2]
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if det == 0.0 or not math.isfinite(det):
        return False, 0.0, 0.0, 0.0
    x = r0 * (e * i - f * h) - b * (r1 * i - f * r2) + c * (r1 * h - e * r2)
    y = a * (r1 * i - f * r2) - r0 * (d * i - f * g) + c * (d * r2 - r1 * g)
    z = a * (e * r2 - r1 * h) - b * (d * r2 - r1 * g) + r0 * (d * h - e * g)
    return True, x / det, y / det, z / det


@njit(cache=True)
def _residual(x: np.ndarray, target: np.ndarray, blend: float, offsets: np.ndarray,
              linear: np.ndarray, coefficients: np.ndarray, exponents: np.ndarray,
              out: np.ndarray) -> float:
    """out = p0 + M·x + blend·(P(x) − p0 − M·x) − target [in]; returns max |out| (NaN kept as
    Python's max keeps it)."""
    polynomial.values_into(x[0], x[1], x[2], coefficients, exponents, out)
    norm = 0.0
    for j in range(3):
        s = 0.0
        for k in range(3):
            s += linear[j, k] * x[k]
        lin = offsets[j] + s
        out[j] = lin + blend * (out[j] - lin) - target[j]
        size = abs(out[j])
        if j == 0 or size > norm:
            norm = size
    return norm


@njit(cache=True)
def _newton(target: np.ndarray, x: np.ndarray, blend: float, offsets: np.ndarray,
            linear: np.ndarray, coefficients: np.ndarray, exponents: np.ndarray) -> bool:
    """Damped Newton on p0 + M·x + blend·(P(x) − p0 − M·x) = target, in place on ``x``;
    False if it fails (``x`` is then undefined)."""
    r = np.empty(3)
    r_new = np.empty(3)
    x_new = np.empty(3)
    jac = np.empty((3, 3))
    norm = _residual(x, target, blend, offsets, linear, coefficients, exponents, r)
    polish = 0
    for _ in range(_MAX_NEWTON):
        if norm < RESIDUAL_TOL_IN:
            # Two more full steps take (a, b, c) to rounding level: near a cyclic axis the
            # settings go as the square root of b or c, so 1e-13 in b would be 1e-5 deg.
            if polish == 2:
                return True
            polish += 1
        polynomial.jacobian_into(x[0], x[1], x[2], coefficients, exponents, jac)
        for j in range(3):
            for k in range(3):
                jac[j, k] = linear[j, k] + blend * (jac[j, k] - linear[j, k])
        ok, d0, d1, d2 = _solve3(jac, -r[0], -r[1], -r[2])
        if not ok:
            return False
        step = 1.0
        while True:
            x_new[0] = x[0] + step * d0
            x_new[1] = x[1] + step * d1
            x_new[2] = x[2] + step * d2
            norm_new = _residual(x_new, target, blend, offsets, linear, coefficients,
                                 exponents, r_new)
            if norm_new < norm or norm_new < RESIDUAL_TOL_IN or polish:
                break
            step *= 0.5
            if step < 1e-6:
                # Line search stalled: accept if already at rounding level, else give up.
                return norm < 100 * RESIDUAL_TOL_IN
        x[:] = x_new
        r[:] = r_new
        norm = norm_new
        if not (abs(x[0]) < 10.0 and abs(x[1]) < 10.0 and abs(x[2]) < 10.0):
            return False
    return norm < RESIDUAL_TOL_IN


@njit(cache=True)
def _solve_kernel(target: np.ndarray, guess: np.ndarray, use_guess: bool, offsets: np.ndarray,
                  linear: np.ndarray, coefficients: np.ndarray,
                  exponents: np.ndarray) -> tuple[bool, np.ndarray]:
    """The solve of :func:`solve_normalised`: guess, then the linear start, then continuation."""
    ok, s0, s1, s2 = _solve3(linear, target[0] - offsets[0], target[1] - offsets[1],
                             target[2] - offsets[2])
    start = np.array([s0, s1, s2])
    x = np.empty(3)
    if use_guess:
        x[:] = guess
        if _newton(target, x, 1.0, offsets, linear, coefficients, exponents):
            return True, x
    x[:] = start
    if _newton(target, x, 1.0, offsets, linear, coefficients, exponents):
        return True, x
    x[:] = start
    for k in range(1, _CONTINUATION_STEPS + 1):
        if not _newton(target, x, k / _CONTINUATION_STEPS, offsets, linear, coefficients,
                       exponents):
            return False, x
    return True, x


def solve_normalised(displacements_in: Sequence[float],
                     guess: Sequence[float] | None = None) -> np.ndarray:
    """Displacements [in] → normalised inputs (a, b, c) [1] by the polynomial solve.

    ``guess`` (a, b, c), e.g. the previous solution of a moving linkage, is tried first. Raises
    UnreachableError if no root connected to the linear solution is found.
    """
    target = np.array([float(v) for v in displacements_in])
    use_guess = guess is not None
    start = np.array([float(v) for v in guess]) if use_guess else target
    ok, x = _solve_kernel(target, start, use_guess, _OFFSETS, _LINEAR, _COEFFICIENTS,
                          _EXPONENTS)
    if not ok:
        raise UnreachableError(
            f"displacements {target.tolist()} in: the polynomial solve found no root")
    return x


def forward(displacements_in: Sequence[float],
            tolerance_deg: float = 1e-6) -> tuple[float, float, float]:
    """Actuator displacements L_1..3 [in] → (collective, cyclic1, cyclic2) [deg].

    Settings up to ``tolerance_deg`` beyond the ranges are clamped onto them; further out, or
    non-finite or not three values, raises UnreachableError (a ModelError) naming the values.
    """
    values = np.asarray(displacements_in, dtype=float)
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        raise UnreachableError(f"displacements_in = {values.tolist()!r} must be three finite "
                               "values [in]")
    settings = settings_from_normalised(*solve_normalised(values))
    excess = range_excess_deg(*settings)
    if excess > tolerance_deg:
        raise UnreachableError(
            f"displacements {values.tolist()} in need settings "
            f"({settings[0]:.4g}, {settings[1]:.4g}, {settings[2]:.4g}) deg, {excess:.3g} deg "
            "outside the linkage's range (±29°, ±20°, ±20°)")
    return clamp_settings(*settings)
