"""Linkage kinematics both ways: blade settings [deg] ↔ actuator displacements [in].

``inverse`` is the paper's chain (eq. 2–13): settings → (a, b, c) → polynomials. ``forward`` is
what the rig has to compute from its potentiometers: the 3×3 nonlinear solve of the polynomials for
(a, b, c), then the closed-form inverse of eq. 6–10. The solve is Newton's method with the analytic
Jacobian, started from the inverse of the linear part (p_j1…p_j3), with a backtracking line
search; if that fails it falls back to a continuation from the linear to the full polynomial
(the nonlinear terms switched on in steps, Newton-corrected at each), which follows the one root
connected to the linear solution. A displacement triple whose settings lie outside the paper's
ranges (±29°, ±20°, ±20°) by more than ``tolerance_deg``, or for which no root is found, is outside
what the linkage can reach: :class:`UnreachableError`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ccpp_cosim.linkage import polynomial
from ccpp_cosim.linkage.settings import (clamp_settings, normalised_inputs, range_excess_deg,
                                         settings_from_normalised)
from ccpp_cosim.model import ModelError

#: Residual [in] below which the polynomial solve has converged (≈ 1000 × machine precision).
RESIDUAL_TOL_IN = 1e-13
_MAX_NEWTON = 40
_CONTINUATION_STEPS = 20

_OFFSETS, _LINEAR = polynomial.linear_part()
_OFFSETS_T = tuple(float(v) for v in _OFFSETS)
_LINEAR_T = tuple(tuple(float(v) for v in row) for row in _LINEAR)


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


def _solve3(m: list, r: tuple) -> tuple[float, float, float] | None:
    """x with m·x = r for a 3×3 matrix (Cramer's rule; None if singular)."""
    (a, b, c), (d, e, f), (g, h, i) = m
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if det == 0.0 or not math.isfinite(det):
        return None
    x = r[0] * (e * i - f * h) - b * (r[1] * i - f * r[2]) + c * (r[1] * h - e * r[2])
    y = a * (r[1] * i - f * r[2]) - r[0] * (d * i - f * g) + c * (d * r[2] - r[1] * g)
    z = a * (e * r[2] - r[1] * h) - b * (d * r[2] - r[1] * g) + r[0] * (d * h - e * g)
    return x / det, y / det, z / det


def _newton(target: tuple, x: tuple, blend: float = 1.0) -> tuple | None:
    """Damped Newton on p0 + M·x + blend·(P(x) − p0 − M·x) = target; None if it fails.

    Plain floats: the 3×3 solve is called every step of a moving linkage.
    """

    def residual(z: tuple) -> tuple:
        full = polynomial.displacement_values(*z)
        out = []
        for j in range(3):
            linear = _OFFSETS_T[j] + sum(_LINEAR_T[j][k] * z[k] for k in range(3))
            out.append(linear + blend * (full[j] - linear) - target[j])
        return tuple(out)

    def jacobian(z: tuple) -> list:
        rows = polynomial.jacobian_rows(*z)
        return [tuple(_LINEAR_T[j][k] + blend * (rows[j][k] - _LINEAR_T[j][k]) for k in range(3))
                for j in range(3)]

    r = residual(x)
    norm = max(abs(v) for v in r)
    polish = 0
    for _ in range(_MAX_NEWTON):
        if norm < RESIDUAL_TOL_IN:
            # Two more full steps take (a, b, c) to rounding level: near a cyclic axis the
            # settings go as the square root of b or c, so 1e-13 in b would be 1e-5 deg.
            if polish == 2:
                return x
            polish += 1
        dx = _solve3(jacobian(x), tuple(-v for v in r))
        if dx is None:
            return None
        step = 1.0
        while True:
            x_new = tuple(xi + step * di for xi, di in zip(x, dx))
            r_new = residual(x_new)
            norm_new = max(abs(v) for v in r_new)
            if norm_new < norm or norm_new < RESIDUAL_TOL_IN or polish:
                break
            step *= 0.5
            if step < 1e-6:
                # Line search stalled: accept if already at rounding level, else give up.
                return x if norm < 100 * RESIDUAL_TOL_IN else None
        x, r, norm = x_new, r_new, norm_new
        if not all(abs(v) < 10.0 for v in x):
            return None
    return x if norm < RESIDUAL_TOL_IN else None


def solve_normalised(displacements_in: Sequence[float],
                     guess: Sequence[float] | None = None) -> np.ndarray:
    """Displacements [in] → normalised inputs (a, b, c) [1] by the polynomial solve.

    ``guess`` (a, b, c), e.g. the previous solution of a moving linkage, is tried first. Raises
    UnreachableError if no root connected to the linear solution is found.
    """
    target = tuple(float(v) for v in displacements_in)
    start = _solve3([list(row) for row in _LINEAR_T],
                    tuple(t - o for t, o in zip(target, _OFFSETS_T)))
    x = None
    if guess is not None:
        x = _newton(target, tuple(float(v) for v in guess))
    if x is None:
        x = _newton(target, start)
    if x is None:
        x = start
        for k in range(1, _CONTINUATION_STEPS + 1):
            x = _newton(target, x, k / _CONTINUATION_STEPS)
            if x is None:
                raise UnreachableError(
                    f"displacements {list(target)} in: the polynomial solve found no root")
    return np.array(x)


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
