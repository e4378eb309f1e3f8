"""Actuator displacement polynomials (paper eq. 11–13, coefficients of Table 1, after Humphrey 2005).

L_j(a, b, c) [in] is the displacement of actuator j from its neutral position for the normalised
inputs (a, b, c) [1] of :mod:`ccpp_cosim.linkage.settings`. Each term is stored as its exponents
(i, j, k) of a^i b^j c^k next to its Table 1 value, so the value and the analytic Jacobian come from
one table.

Term mapping of actuator 1 (a decision). Eq. 11 as extracted lists 13 terms
(1, a, b, c, a², b², c², ac, bc, c³, a²c, ac², b?c, the last with its square unreadable) but
Table 1 has 12 values p10…p111. We take actuator 1's terms as those of eq. 12/13 that are even in
b, plus the two lowest odd ones b and bc:

    1, a, b, c, a², b², c², ac, bc, c³, a²c, b²c      (p10 … p111 in this order)

i.e. eq. 11 without its ac² term, the last term read as b²c. The argument:

- the order is pinned up to p110 by actuators 2 and 3: rotating their polynomials by ∓120° onto
  actuator 1 (three actuators 120° apart) predicts ac = 0.0328 / 0.0329 and a²c = −0.0382 / −0.0390
  against Table 1's p17 = 0.0328 and p110 = −0.0380;
- actuator 1 sits on the mirror axis (actuators 2 and 3 are mirror images: their terms odd in b flip
  sign), so its odd-in-b terms must be near zero: b and bc get p12 = −0.0012 and p18 = 0.0054. This
  excludes bc² for p111 = −0.1185;
- the 12 terms are exactly eq. 12/13's basis cut by that symmetry; no other polynomial of Table 1
  has any a·(b, c)² term, which the literal ac² would be;
- both independent cross-checks prefer it: over the setting ranges, actuator 1 departs from the
  rigid swash plate (:mod:`ccpp_cosim.linkage.geometry`) by at most 0.088 in with b²c against
  0.206 in with ac², and from the 120°-rotated actuators 2/3 by 0.070 in against 0.176 in.
  (The rotation predicts b²c ≈ +0.09 where Table 1 gives −0.12: the fits disagree there, at the
  level at which actuators 2 and 3 disagree with each other.)
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ccpp_cosim import numba_cache  # noqa: F401  (kernel cache that survives FMU unpacking)

Exponents = tuple[int, int, int]

# Term order of actuator 1 (eq. 11 as decided above) and of eq. 12/13.
TERMS_1: tuple[Exponents, ...] = (
    (0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (2, 0, 0), (0, 2, 0), (0, 0, 2),
    (1, 0, 1), (0, 1, 1), (0, 0, 3), (2, 0, 1), (0, 2, 1),
)
TERMS_23: tuple[Exponents, ...] = (
    (0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (2, 0, 0), (0, 2, 0), (0, 0, 2),
    (1, 1, 0), (1, 0, 1), (0, 1, 1), (0, 3, 0), (0, 0, 3), (2, 1, 0), (2, 0, 1),
    (0, 2, 1), (0, 1, 2),
)

#: Table 1 of the paper, p_j0, p_j1, … [in] for actuators j = 1, 2, 3.
TABLE_1: tuple[tuple[float, ...], ...] = (
    (-0.000059371, -0.268200000, -0.001200000, 0.347129630, -0.005824407, 0.001195201,
     -0.003942054, 0.032803922, 0.005392157, 0.065587464, -0.038000000, -0.118492308),
    (-0.000513070, -0.268044444, -0.300481481, -0.173296296, -0.006598452, -0.006716099,
     0.005323117, -0.028352941, -0.016411765, 0.001509804, -0.056289459, -0.033406268,
     0.032882051, 0.019374359, 0.058512821, 0.101774359),
    (-0.003414267, -0.269644444, 0.300796296, -0.173648148, -0.002267316, -0.005483003,
     -0.011051630, 0.028588235, -0.016254902, -0.005352941, 0.058565242, -0.032764672,
     -0.033989744, 0.019210256, 0.059825641, -0.102635897),
)

#: Per actuator: the (coefficient [in], exponents) pairs.
POLYNOMIALS: tuple[tuple[tuple[float, Exponents], ...], ...] = tuple(
    tuple(zip(coefficients, terms))
    for coefficients, terms in zip(TABLE_1, (TERMS_1, TERMS_23, TERMS_23)))


def _powers(x: float) -> tuple[float, float, float, float]:
    return 1.0, x, x * x, x * x * x


def displacement_values(a: float, b: float, c: float) -> tuple[float, float, float]:
    """Eq. 11–13 as plain floats: (a, b, c) [1] → (L_1, L_2, L_3) [in]."""
    pa, pb, pc = _powers(a), _powers(b), _powers(c)
    return tuple(sum(p * pa[i] * pb[j] * pc[k] for p, (i, j, k) in poly)  # type: ignore[return-value]
                 for poly in POLYNOMIALS)


def jacobian_rows(a: float, b: float, c: float) -> list[tuple[float, float, float]]:
    """∂L_j/∂(a, b, c) [in] as plain floats, one row per actuator."""
    pa, pb, pc = _powers(a), _powers(b), _powers(c)
    rows = []
    for poly in POLYNOMIALS:
        da = db = dc = 0.0
        for p, (i, j, k) in poly:
            if i:
                da += i * p * pa[i - 1] * pb[j] * pc[k]
            if j:
                db += j * p * pa[i] * pb[j - 1] * pc[k]
            if k:
                dc += k * p * pa[i] * pb[j] * pc[k - 1]
        rows.append((da, db, dc))
    return rows


def displacements(a: float, b: float, c: float) -> np.ndarray:
    """Eq. 11–13: normalised inputs (a, b, c) [1] → displacements L_1..3 [in]."""
    return np.array(displacement_values(a, b, c))


def jacobian(a: float, b: float, c: float) -> np.ndarray:
    """∂L_j/∂(a, b, c) [in] at (a, b, c): row j is actuator j."""
    return np.array(jacobian_rows(a, b, c))


def linear_part() -> tuple[np.ndarray, np.ndarray]:
    """Constant terms p_j0 [in] and the matrix of linear terms (p_j1, p_j2, p_j3) [in]."""
    offsets = np.array([table[0] for table in TABLE_1])
    matrix = np.array([table[1:4] for table in TABLE_1])
    return offsets, matrix


def term_arrays() -> tuple[np.ndarray, np.ndarray]:
    """The polynomials as arrays for the compiled kernels: coefficients [in], shape (3, n), and
    exponents (i, j, k), shape (3, n, 3), rows padded with exponent −1 (end of the terms)."""
    n = max(len(poly) for poly in POLYNOMIALS)
    coefficients = np.zeros((3, n))
    exponents = np.full((3, n, 3), -1, dtype=np.int64)
    for row, poly in enumerate(POLYNOMIALS):
        for t, (p, powers) in enumerate(poly):
            coefficients[row, t] = p
            exponents[row, t] = powers
    return coefficients, exponents


@njit(cache=True)
def values_into(a: float, b: float, c: float, coefficients: np.ndarray, exponents: np.ndarray,
                out: np.ndarray) -> None:
    """:func:`displacement_values` compiled, same arithmetic: L_1..3 [in] into ``out``."""
    pa = (1.0, a, a * a, a * a * a)
    pb = (1.0, b, b * b, b * b * b)
    pc = (1.0, c, c * c, c * c * c)
    for row in range(3):
        s = 0.0
        for t in range(coefficients.shape[1]):
            i, j, k = exponents[row, t, 0], exponents[row, t, 1], exponents[row, t, 2]
            if i < 0:
                break
            s += coefficients[row, t] * pa[i] * pb[j] * pc[k]
        out[row] = s


@njit(cache=True)
def jacobian_into(a: float, b: float, c: float, coefficients: np.ndarray,
                  exponents: np.ndarray, out: np.ndarray) -> None:
    """:func:`jacobian_rows` compiled, same arithmetic: ∂L_j/∂(a, b, c) [in] into ``out``."""
    pa = (1.0, a, a * a, a * a * a)
    pb = (1.0, b, b * b, b * b * b)
    pc = (1.0, c, c * c, c * c * c)
    for row in range(3):
        da = db = dc = 0.0
        for t in range(coefficients.shape[1]):
            i, j, k = exponents[row, t, 0], exponents[row, t, 1], exponents[row, t, 2]
            if i < 0:
                break
            p = coefficients[row, t]
            if i:
                da += i * p * pa[i - 1] * pb[j] * pc[k]
            if j:
                db += j * p * pa[i] * pb[j - 1] * pc[k]
            if k:
                dc += k * p * pa[i] * pb[j] * pc[k - 1]
        out[row, 0] = da
        out[row, 1] = db
        out[row, 2] = dc
