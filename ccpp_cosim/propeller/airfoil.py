"""Section lift and drag: M. Drela's QPROP airfoil model (a numba-compiled kernel).

The model, as ``/work/shared/reference/ccpp-models.md`` §4 transcribes QPROP's Fortran::

    CL = (CL0 + CLa·α) / sqrt(1 − M²)                  (M² capped at 0.9)
    CL > CLmax:  CL = CLmax · cos(α − CL0/CLa)          (stalled)
    CL < CLmin:  CL = CLmin · cos(α − CL0/CLa)          (stalled)
    CD = [CD0 + CD2·(CL − CLCD0)²] · (Re/REref)^REexp,  CD2 = CD2u if CL > CLCD0 else CD2l
    M > Mcrit:   CD += 10 (M − Mcrit)³
    stalled:     CD += 2 sin²(α − (CLCD0 − CL0)/CLa)

Two additions, both outside the range QPROP's formulas were written for, both documented here:

* Reversed flow (|α| > 90°, e.g. negative rpm or a parked blade): the section is evaluated at
  α ∓ 180°, i.e. as the same section met trailing edge first. Both sides of ±90° give CL → 0,
  CD → CD(0) + 2, so the coefficients stay continuous.
* The Reynolds factor is evaluated at max(Re, ``REYNOLDS_FLOOR``): at rpm 0 in still water Re → 0
  and (Re/REref)^−0.5 would be infinite (0 · ∞ force). The power law is a fit near REref; below
  the floor it is meaningless anyway and the dynamic pressure there is negligible.

A tabulated polar (:class:`TableAirfoil`, e.g. :func:`neuralfoil_naca0009`) takes the place of
the formulas when the section's parameter array carries a table (its length says so): CL and CD
interpolated bilinearly in α and log10 Re (Re held at the table's ends), Prandtl–Glauert on CL as
above; beyond the table's α range towards a flat plate, CL·sin 2α/sin 2α_edge and CD rising to
2 at 90°; reversed flow as above, so both sides of ±90° give CL → 0, CD → 2 again.

Arithmetic (the same model, cheaper, within an ulp or two of the literal formulas): for
REexp = −0.5 (both presets) the power is √(REref/Re), a square root instead of a ``pow`` call; the
wrap α − π·floor(α/π + ½) is skipped for |α| < 1.5 rad, where it is exactly the identity.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from numba import njit

from ccpp_cosim.model import ModelError

REYNOLDS_FLOOR = 1.0e3
MACH_SQUARED_CAP = 0.9

# Index of each coefficient in QpropAirfoil.params (the compiled kernels take one array).
CL0, CLA, CLMIN, CLMAX, CD0, CD2U, CD2L, CLCD0, RE_REF, RE_EXP, MACH_CRIT = range(11)


# A table's layout after the QPROP slots: marker, n_alpha, n_re, alpha_0 [rad], d_alpha [rad],
# log10 Re_0, d log10 Re, then CL and CD, each n_re rows of n_alpha.
TABLE_START = 11
_TABLE_HEADER = 7
#: Drag coefficient of a flat plate broadside to the flow, where the table's extension ends.
FLAT_PLATE_CD = 2.0

# |α| below this [rad] (< π/2): α/π + ½ lies in (0, 1), the wrap's floor is 0 and α is kept as is.
_UNWRAPPED_ALPHA = 1.5


@njit(cache=True, inline="always")
def reynolds_factor(reynolds: float, params: np.ndarray) -> float:
    """(max(Re, REYNOLDS_FLOOR)/REref)^REexp [1]; for REexp = −0.5 as √(REref/max(Re, floor)),
    the same power without a ``pow`` call (nan and inf Re give what the power gives)."""
    if params[RE_EXP] == -0.5:
        return math.sqrt(params[RE_REF] / max(reynolds, REYNOLDS_FLOOR))
    return (max(reynolds, REYNOLDS_FLOOR) / params[RE_REF]) ** params[RE_EXP]


@njit(cache=True)
def qprop_coefficients(alpha: float, reynolds: float, mach: float,
                       params: np.ndarray) -> tuple[float, float]:
    """(CL, CD) [1] at angle of attack ``alpha`` [rad], Reynolds and Mach numbers [1]."""
    return qprop_coefficients_inline(alpha, reynolds, mach, params)


@njit(cache=True, inline="always")
def qprop_coefficients_inline(alpha: float, reynolds: float, mach: float,
                              params: np.ndarray) -> tuple[float, float]:
    """:func:`qprop_coefficients`, inlined into the compiled loops that call it (a call there
    would cost more than the arithmetic); a tabulated polar when ``params`` carries one."""
    if params.size > TABLE_START:
        return table_coefficients_inline(alpha, reynolds, mach, params)
    if not -_UNWRAPPED_ALPHA < alpha < _UNWRAPPED_ALPHA:      # also a nan α
        alpha = alpha - math.pi * math.floor(alpha / math.pi + 0.5)
    mach_sq = min(mach * mach, MACH_SQUARED_CAP)
    cl = (params[CL0] + params[CLA] * alpha) / math.sqrt(1.0 - mach_sq)
    stalled = False
    if cl > params[CLMAX]:
        cl = params[CLMAX] * math.cos(alpha - params[CL0] / params[CLA])
        stalled = True
    elif cl < params[CLMIN]:
        cl = params[CLMIN] * math.cos(alpha - params[CL0] / params[CLA])
        stalled = True
    cd2 = params[CD2U] if cl > params[CLCD0] else params[CD2L]
    excess = cl - params[CLCD0]
    cd = (params[CD0] + cd2 * excess * excess) * reynolds_factor(reynolds, params)
    if mach > params[MACH_CRIT]:
        cd += 10.0 * (mach - params[MACH_CRIT]) ** 3
    if stalled:
        stall_sin = math.sin(alpha - (params[CLCD0] - params[CL0]) / params[CLA])
        cd += 2.0 * stall_sin * stall_sin
    return cl, cd


@njit(cache=True, inline="always")
def qprop_coefficients_and_slopes(alpha: float, reynolds: float, mach: float,
                                  params: np.ndarray) -> tuple:
    """(CL, CD, ∂CL/∂α, ∂CL/∂ln W, ∂CD/∂α, ∂CD/∂ln W) of QPROP's model (the formulas of
    :func:`qprop_coefficients_inline`, not a table), α in rad, W the section's speed: Re and M
    both grow in proportion to W, so ∂/∂ln W = Re ∂/∂Re + M ∂/∂M at fixed α. One-sided where
    the model has kinks (the stall limits, the Mach cap, the Reynolds floor): the side
    :func:`qprop_coefficients_inline` evaluates."""
    if not -_UNWRAPPED_ALPHA < alpha < _UNWRAPPED_ALPHA:
        alpha = alpha - math.pi * math.floor(alpha / math.pi + 0.5)
    mach_sq = min(mach * mach, MACH_SQUARED_CAP)
    beta = math.sqrt(1.0 - mach_sq)
    cl = (params[CL0] + params[CLA] * alpha) / beta
    dcl_dalpha = params[CLA] / beta
    dcl_dlog_w = cl * mach_sq / (1.0 - mach_sq) if mach_sq < MACH_SQUARED_CAP else 0.0
    stalled = False
    if cl > params[CLMAX] or cl < params[CLMIN]:
        limit = params[CLMAX] if cl > params[CLMAX] else params[CLMIN]
        offset = alpha - params[CL0] / params[CLA]
        cl = limit * math.cos(offset)
        dcl_dalpha, dcl_dlog_w = -limit * math.sin(offset), 0.0
        stalled = True
    cd2 = params[CD2U] if cl > params[CLCD0] else params[CD2L]
    excess = cl - params[CLCD0]
    factor = reynolds_factor(reynolds, params)
    polar = params[CD0] + cd2 * excess * excess
    cd = polar * factor
    dcd_dcl = 2.0 * cd2 * excess * factor
    dcd_dalpha = dcd_dcl * dcl_dalpha
    dcd_dlog_w = dcd_dcl * dcl_dlog_w
    if reynolds > REYNOLDS_FLOOR:
        dcd_dlog_w += params[RE_EXP] * cd
    if mach > params[MACH_CRIT]:
        cd += 10.0 * (mach - params[MACH_CRIT]) ** 3
        dcd_dlog_w += 30.0 * (mach - params[MACH_CRIT]) ** 2 * mach
    if stalled:
        stall_angle = alpha - (params[CLCD0] - params[CL0]) / params[CLA]
        stall_sin = math.sin(stall_angle)
        cd += 2.0 * stall_sin * stall_sin
        dcd_dalpha += 4.0 * stall_sin * math.cos(stall_angle)
    return cl, cd, dcl_dalpha, dcl_dlog_w, dcd_dalpha, dcd_dlog_w


@njit(cache=True, inline="always")
def table_coefficients_inline(alpha: float, reynolds: float, mach: float,
                              params: np.ndarray) -> tuple[float, float]:
    """(CL, CD) [1] of the tabulated polar in ``params`` (layout: ``TABLE_START``) at ``alpha``
    [rad], Reynolds and Mach numbers [1] (module docstring)."""
    if not -_UNWRAPPED_ALPHA < alpha < _UNWRAPPED_ALPHA:      # also a nan α
        alpha = alpha - math.pi * math.floor(alpha / math.pi + 0.5)
    head = TABLE_START
    n_alpha, n_re = int(params[head + 1]), int(params[head + 2])
    alpha_0, d_alpha = params[head + 3], params[head + 4]
    log_re_0, d_log_re = params[head + 5], params[head + 6]
    x = (math.log10(max(reynolds, REYNOLDS_FLOOR)) - log_re_0) / d_log_re
    x = min(max(x, 0.0), n_re - 1.0)
    i = min(int(x), n_re - 2)
    fx = x - i
    alpha_end = alpha_0 + d_alpha * (n_alpha - 1)
    inside = min(max(alpha, alpha_0), alpha_end)
    y = (inside - alpha_0) / d_alpha
    j = min(int(y), n_alpha - 2)
    fy = y - j
    cl_base = head + _TABLE_HEADER
    cd_base = cl_base + n_alpha * n_re
    k00, k01 = i * n_alpha + j, i * n_alpha + j + 1
    k10, k11 = k00 + n_alpha, k01 + n_alpha
    w00, w01, w10, w11 = (1 - fx) * (1 - fy), (1 - fx) * fy, fx * (1 - fy), fx * fy
    cl = (w00 * params[cl_base + k00] + w01 * params[cl_base + k01]
          + w10 * params[cl_base + k10] + w11 * params[cl_base + k11])
    cd = (w00 * params[cd_base + k00] + w01 * params[cd_base + k01]
          + w10 * params[cd_base + k10] + w11 * params[cd_base + k11])
    if alpha != inside:                       # beyond the table: towards a flat plate
        cl *= math.sin(2.0 * alpha) / math.sin(2.0 * inside)
        edge_sq, alpha_sq = math.sin(inside) ** 2, math.sin(alpha) ** 2
        cd += (FLAT_PLATE_CD - cd) * (alpha_sq - edge_sq) / (1.0 - edge_sq)
    return cl / math.sqrt(1.0 - min(mach * mach, MACH_SQUARED_CAP)), cd


@njit(cache=True)
def _coefficients_array(alpha: np.ndarray, reynolds: np.ndarray, mach: np.ndarray,
                        params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    cl = np.empty(alpha.size)
    cd = np.empty(alpha.size)
    for k in range(alpha.size):
        cl[k], cd[k] = qprop_coefficients(alpha[k], reynolds[k], mach[k], params)
    return cl, cd


@dataclass(frozen=True)
class QpropAirfoil:
    """QPROP airfoil coefficients (QPROP's own names, SI: angles in rad).

    ``cl0`` [1] lift at α = 0, ``cla`` [1/rad] lift slope, ``clmin``/``clmax`` [1] stall limits,
    ``cd0`` [1] minimum drag, ``cd2u``/``cd2l`` [1] drag-polar curvature above/below ``clcd0`` [1],
    ``re_ref`` [1] reference Reynolds number, ``re_exp`` [1] Reynolds exponent,
    ``mach_crit`` [1] drag-rise Mach number.
    """

    name: str
    cl0: float
    cla: float
    clmin: float
    clmax: float
    cd0: float
    cd2u: float
    cd2l: float
    clcd0: float
    re_ref: float
    re_exp: float
    mach_crit: float = 0.7

    def __post_init__(self) -> None:
        for field_name in ("cl0", "cla", "clmin", "clmax", "cd0", "cd2u", "cd2l", "clcd0",
                           "re_ref", "re_exp", "mach_crit"):
            value = getattr(self, field_name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ModelError(f"airfoil {self.name}: {field_name} = {value!r} is not finite")
        if not self.cla > 0:
            raise ModelError(f"airfoil {self.name}: cla = {self.cla!r} must be positive")
        if not self.re_ref > 0:
            raise ModelError(f"airfoil {self.name}: re_ref = {self.re_ref!r} must be positive")
        if self.clmin > self.clmax:
            raise ModelError(f"airfoil {self.name}: clmin = {self.clmin!r} exceeds "
                             f"clmax = {self.clmax!r}")
        if min(self.cd0, self.cd2u, self.cd2l) < 0:
            raise ModelError(f"airfoil {self.name}: drag coefficients must be non-negative")

    @property
    def params(self) -> np.ndarray:
        """The coefficients as the compiled kernels take them (order: CL0 … MACH_CRIT)."""
        return np.array([self.cl0, self.cla, self.clmin, self.clmax, self.cd0, self.cd2u,
                         self.cd2l, self.clcd0, self.re_ref, self.re_exp, self.mach_crit])

    def coefficients(self, alpha: np.ndarray, reynolds: np.ndarray,
                     mach: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lift and drag coefficients [1] at angle of attack ``alpha`` [rad] (any value),
        Reynolds number ``reynolds`` [1] and Mach number ``mach`` [1]; arrays broadcast."""
        alpha, reynolds, mach = np.broadcast_arrays(*(np.asarray(x, dtype=float)
                                                      for x in (alpha, reynolds, mach)))
        cl, cd = _coefficients_array(alpha.ravel().copy(), reynolds.ravel().copy(),
                                     mach.ravel().copy(), self.params)
        return cl.reshape(alpha.shape), cd.reshape(alpha.shape)


def thesis_naca0009() -> QpropAirfoil:
    """Thesis Table 3.3 exactly (NACA 0009 at Re ≈ 1e5), including its CLmin = 0, which zeroes
    lift at every negative α (a stall-drag-only section below α = 0)."""
    return QpropAirfoil("thesis NACA 0009", cl0=0.0, cla=2.87, clmin=0.0, clmax=0.7, cd0=0.01,
                        cd2u=0.0408, cd2l=0.0408, clcd0=0.0, re_ref=1.0e5, re_exp=-0.5)


def symmetric_naca0009() -> QpropAirfoil:
    """Thesis Table 3.3 with CLmin = −CLmax: the symmetric section a cyclic propeller needs
    (it runs at negative α on part of each revolution and in reverse thrust)."""
    return QpropAirfoil("symmetric NACA 0009", cl0=0.0, cla=2.87, clmin=-0.7, clmax=0.7, cd0=0.01,
                        cd2u=0.0408, cd2l=0.0408, clcd0=0.0, re_ref=1.0e5, re_exp=-0.5)


@dataclass(frozen=True)
class TableAirfoil:
    """A tabulated polar: ``cl``, ``cd`` [1] of shape (len(``log10_re``), len(``alpha_deg``)) on
    uniform grids of angle of attack ``alpha_deg`` [deg] and log10 of the Reynolds number;
    ``cla`` [1/rad] its small-angle lift slope (the Pitt–Peters gain uses it); ``source`` where
    the numbers come from."""

    name: str
    alpha_deg: np.ndarray
    log10_re: np.ndarray
    cl: np.ndarray
    cd: np.ndarray
    cla: float
    source: str = ""

    def __post_init__(self) -> None:
        shape = (len(self.log10_re), len(self.alpha_deg))
        for label, grid in (("alpha_deg", self.alpha_deg), ("log10_re", self.log10_re)):
            steps = np.diff(np.asarray(grid, dtype=float))
            if len(grid) < 2 or not np.allclose(steps, steps[0], rtol=1e-9) or steps[0] <= 0:
                raise ModelError(f"airfoil {self.name}: {label} must be a uniform increasing grid")
        for label, table in (("cl", self.cl), ("cd", self.cd)):
            if np.shape(table) != shape or not np.all(np.isfinite(table)):
                raise ModelError(f"airfoil {self.name}: {label} must be finite, shape {shape}")
        if abs(self.alpha_deg[0]) >= 90 or abs(self.alpha_deg[-1]) >= 90:
            raise ModelError(f"airfoil {self.name}: the table must lie within ±90 deg")

    @property
    def params(self) -> np.ndarray:
        """QPROP's slots (the symmetric NACA 0009's, unused), then the table (``TABLE_START``)."""
        alpha = np.radians(np.asarray(self.alpha_deg, dtype=float))
        log_re = np.asarray(self.log10_re, dtype=float)
        header = [1.0, len(alpha), len(log_re), alpha[0], alpha[1] - alpha[0], log_re[0],
                  log_re[1] - log_re[0]]
        return np.concatenate([symmetric_naca0009().params, header,
                               np.asarray(self.cl, dtype=float).ravel(),
                               np.asarray(self.cd, dtype=float).ravel()])

    def coefficients(self, alpha: np.ndarray, reynolds: np.ndarray,
                     mach: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """As :meth:`QpropAirfoil.coefficients`."""
        alpha, reynolds, mach = np.broadcast_arrays(*(np.asarray(x, dtype=float)
                                                      for x in (alpha, reynolds, mach)))
        cl, cd = _coefficients_array(alpha.ravel().copy(), reynolds.ravel().copy(),
                                     mach.ravel().copy(), self.params)
        return cl.reshape(alpha.shape), cd.reshape(alpha.shape)


NEURALFOIL_TABLE = Path(__file__).resolve().parent / "data" / "naca0009_neuralfoil.csv"


def _read_now(path: Path) -> str | None:
    try:
        return path.read_text(encoding="utf-8")
    except OSError:
        return None


# Read at import: FMUs bundling the same code share one imported copy of it, whose folder (the
# first FMU's unpacked resources) may be gone by the time a later FMU first asks for the table.
_SHIPPED_TABLES = {NEURALFOIL_TABLE: _read_now(NEURALFOIL_TABLE)}


def read_polar_table(path: Path, name: str) -> TableAirfoil:
    """A :class:`TableAirfoil` from a CSV of ``log10_re,alpha_deg,cl,cd,…`` rows (``#`` lines:
    its source), Re-major as scripts/naca0009_polar.py writes it. The lift slope: least squares
    through the origin over |α| ≤ 5° at Re = 1e5 (or the nearest row)."""
    text = _SHIPPED_TABLES.get(path)
    if text is None:
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as error:
            raise ModelError(f"airfoil {name}: cannot read {path}: {error.strerror}") from None
    source = " ".join(line.lstrip("# ") for line in text.splitlines() if line.startswith("#"))
    data = np.loadtxt(io.StringIO(text), delimiter=",", comments="#", skiprows=2,
                      usecols=(0, 1, 2, 3))
    log_re, alpha = np.unique(data[:, 0]), np.unique(data[:, 1])
    if data.shape[0] != log_re.size * alpha.size:
        raise ModelError(f"airfoil {name}: {path} is not a full grid of Re x alpha")
    cl = data[:, 2].reshape(log_re.size, alpha.size)
    cd = data[:, 3].reshape(log_re.size, alpha.size)
    row = int(np.argmin(np.abs(log_re - 5.0)))
    small = np.abs(alpha) <= 5.0
    a = np.radians(alpha[small])
    cla = float(a @ cl[row, small] / (a @ a))
    return TableAirfoil(name, alpha, log_re, cl, cd, cla, source)


@lru_cache(maxsize=1)
def neuralfoil_naca0009() -> TableAirfoil:
    """NACA 0009 from NeuralFoil (n_crit 9): Reynolds-dependent lift and drag, stall included,
    shipped as ``data/naca0009_neuralfoil.csv`` (made by ``scripts/naca0009_polar.py``)."""
    return read_polar_table(NEURALFOIL_TABLE, "NACA 0009 NeuralFoil")
