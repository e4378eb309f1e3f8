"""Axisymmetric inflow: per-annulus momentum balance with Prandtl's tip loss, solved in φ.

For each radial station the unknown is the inflow angle φ' ∈ (−π/2, π/2) between the plane of
rotation and the section's relative flow, with tan φ' = U/|Ωr| and U = V + v the axial flow
through the disc (V the advance speed [m/s], v the induced velocity [m/s], both positive in the
direction the flow crosses a forward-thrusting disc, from front to back). The residual is

    f(φ') = 4πρ r F |U| (U − V) − N_b f_x(φ')              [N/m]

momentum thrust per unit radius minus blade-element thrust per unit radius, with Prandtl's
F = (2/π) acos(exp(−N_b (R − r) / (2 r |sin φ'|))). In hover it reduces to
4F sin²φ − σ′ c_n(θ − φ) = 0. |U|·(U − V) instead of U·(U − V) keeps the balance continuous
when the flow through the disc reverses (vortex-ring and windmill-brake states), where momentum
theory is known to be only a rough model; tangential induction (swirl) is neglected, as in the
thesis' eqs. 2.15–2.16.

Bracket (the CCBlade idea, Ning 2014, reworked for this residual): at φ0 = atan(V/|Ωr|) the
induced velocity is zero, so f(φ0) = −N_b f_x(φ0). If the blade pushes forward there, the root
lies in [φ0, π/2) where f(π/2⁻) > 0; otherwise in (−π/2, φ0] where f(−π/2⁺) < 0. A sign change
is therefore guaranteed, and Brent's method (compiled, station by station) converges at every
operating point: hover, climb, windmilling, negative pitch, reverse thrust. Where QPROP's stall
drag jumps (CD gains 2 sin²α at stall onset) the residual is discontinuous and may have no root;
the bracket then closes on the jump. A previous solution, when given, is tried first in narrow
brackets round it (the co-simulation case: the speed changes a little every step), the first no
wider than the convergence width, so a root that has not moved costs two residual evaluations
instead of a Brent search; a sign change is still required before any root is accepted.

Negative shaft speed is mapped onto positive speed by the reflection t → −t of the section
frame: a section at pitch θ turning backwards is the same section, met trailing edge first, at
pitch −θ (the airfoil model treats reversed flow that way).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ccpp_cosim.propeller.geometry import Rotor
from ccpp_cosim.propeller.sections import fluid_factors, section_forces_at_angle

PHI_EDGE = 1e-6          # distance of the bracket's outer end from ±π/2 [rad]
PHI_TOLERANCE = 1e-12    # bracket width at convergence [rad]
MAX_ITERATIONS = 100
WARM_BRACKET = 2e-4      # half-width of the bracket tried round a previous solution [rad]
PREDICTION_MARGIN = 0.05  # half-width of the bracket round a secant prediction, per step [1]
STILL_SECTION_SPEED = 1e-9   # |Ωr| below this [m/s]: no rotation, no induction


@dataclass(frozen=True)
class InflowState:
    """Induced velocity over the disc [m/s]:

        v(r, ψ) = axisymmetric(r) + (r/R)·(v_cos·cos ψ + v_sin·sin ψ)

    ``axisymmetric`` one value per rotor station [m/s]; ``v_cos``, ``v_sin`` first-harmonic
    amplitudes at the tip [m/s] (Pitt–Peters' λc, λs times ΩR).
    """

    axisymmetric: np.ndarray
    v_cos: float = 0.0
    v_sin: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "axisymmetric",
                           np.ascontiguousarray(self.axisymmetric, dtype=float))

    def mean(self, rotor: Rotor) -> float:
        """Area-weighted mean induced velocity over the swept annulus [m/s]."""
        return area_mean(rotor, self.axisymmetric)


def area_mean(rotor: Rotor, values: np.ndarray) -> float:
    """Area-weighted mean of a per-station quantity over the swept annulus."""
    return _area_mean(np.ascontiguousarray(values, dtype=float), rotor.r, rotor.dr,
                      rotor.annulus_area)


@njit(cache=True)
def _area_mean(values: np.ndarray, r: np.ndarray, dr: float, annulus_area: float) -> float:
    """Σ values·r·2π dr / A: :func:`area_mean` on the arrays (the compiled step's too)."""
    total = 0.0
    for k in range(r.size):
        total += values[k] * r[k]
    return total * 2.0 * math.pi * dr / annulus_area


@njit(cache=True)
def prandtl_tip_factor(n_blades: int, radius: float, r: float, sin_phi: float) -> float:
    """Prandtl's tip-loss factor F [1] at radius ``r`` [m] for inflow angle with ``sin_phi``."""
    if sin_phi == 0.0:
        return 1.0
    return (2.0 / math.pi) * math.acos(math.exp(-n_blades * (radius - r)
                                                / (2.0 * r * abs(sin_phi))))


@njit(cache=True)
def _residual(phi: float, forward: bool, speed_t: float, v_axial: float, r: float,
              chord: float, pitch: float, n_blades: int, radius: float, tip_loss: bool,
              density: float, density_per_viscosity: float, inverse_sound_speed: float,
              half_density: float, airfoil: np.ndarray) -> float:
    """Momentum minus blade-element thrust per unit radius [N/m] at inflow angle ``phi``
    (|φ| < π/2), for ``forward`` = (Ω ≥ 0) and ``speed_t`` = |Ω| r > 0 [m/s]; the fluid as
    :func:`ccpp_cosim.propeller.sections.section_forces_at` takes it. The section's inflow
    angle is φ itself (atan2(|Ω| r tan φ, |Ω| r) without its rounding)."""
    through = speed_t * math.tan(phi)
    tip = prandtl_tip_factor(n_blades, radius, r, math.sin(phi)) if tip_loss else 1.0
    momentum = 4.0 * math.pi * density * r * tip * abs(through) * (through - v_axial)
    f_x, _ = section_forces_at_angle(forward, speed_t, chord, through, pitch, phi,
                                     density_per_viscosity, inverse_sound_speed, half_density,
                                     airfoil)
    return momentum - n_blades * f_x


@njit(cache=True)
def _solve_stations(omega: float, v_axial: float, r: np.ndarray, chord: np.ndarray,
                    pitch: np.ndarray, n_blades: int, radius: float, tip_loss: bool,
                    density: float, viscosity: float, speed_of_sound: float,
                    airfoil: np.ndarray, phi_guess: np.ndarray) -> np.ndarray:
    phi = phi_guess.copy()
    _solve_stations_into(omega, v_axial, r, chord, pitch, n_blades, radius, tip_loss, density,
                         viscosity, speed_of_sound, airfoil, phi)
    return phi


@njit(cache=True)
def _solve_stations_into(omega: float, v_axial: float, r: np.ndarray, chord: np.ndarray,
                         pitch: np.ndarray, n_blades: int, radius: float, tip_loss: bool,
                         density: float, viscosity: float, speed_of_sound: float,
                         airfoil: np.ndarray, phi_out: np.ndarray) -> None:
    """The station roots into ``phi_out`` [rad], which holds the warm start on entry (nan:
    none) and is overwritten station by station."""
    forward, speed = omega >= 0.0, abs(omega)
    density_per_viscosity, inverse_sound_speed, half_density = fluid_factors(
        density, viscosity, speed_of_sound)
    for k in range(r.size):
        guess = phi_out[k]
        speed_t = speed * r[k]
        phi0 = math.atan2(v_axial, speed_t)
        phi_out[k] = phi0
        if speed_t < STILL_SECTION_SPEED:
            continue
        # sections.section_forces(omega, r[k], chord[k], v_axial, pitch[k], …), bit for bit.
        thrust0, _ = section_forces_at_angle(forward, speed_t, chord[k], v_axial, pitch[k],
                                             phi0, density_per_viscosity, inverse_sound_speed,
                                             half_density, airfoil)
        if thrust0 == 0.0:
            continue
        args = (forward, speed_t, v_axial, r[k], chord[k], pitch[k], n_blades, radius, tip_loss,
                density, density_per_viscosity, inverse_sound_speed, half_density, airfoil)
        if thrust0 > 0.0:
            a, b = phi0, 0.5 * math.pi - PHI_EDGE
        else:
            a, b = -0.5 * math.pi + PHI_EDGE, phi0
        root = _warm_root(a, b, guess, args)
        if not math.isnan(root):
            phi_out[k] = root
            continue
        # f(φ0) = −N_b·f_x(φ0): the momentum term vanishes with the induced velocity.
        f_zero = -n_blades * thrust0
        if thrust0 > 0.0:
            fa, fb = f_zero, _residual(b, *args)
        else:
            fa, fb = _residual(a, *args), f_zero
        if fa * fb > 0.0:
            continue
        phi_out[k] = _brent(a, b, fa, fb, args)


@njit(cache=True)
def _warm_root(a: float, b: float, guess: float, args: tuple) -> float:
    """The root in brackets round a previous solution ``guess`` inside (a, b), narrowest first
    (nan if none holds a sign change). The first is no wider than Brent's convergence width,
    so an unchanged root costs two residuals; failing that, the secant through those two points
    predicts the root and brackets round the prediction are tried (as narrow, then a fraction
    PREDICTION_MARGIN of the predicted move wider), then ±WARM_BRACKET round ``guess``. Every
    root returned is bracketed to PHI_TOLERANCE (see :func:`_bracketed_root`)."""
    if not a < guess < b:            # also rejects a nan guess (no previous solution)
        return math.nan
    half = 0.25 * PHI_TOLERANCE
    lo, hi = guess - half, guess + half
    if not (a < lo and hi < b):
        return math.nan
    f_lo, f_hi = _residual(lo, *args), _residual(hi, *args)
    if f_lo * f_hi <= 0.0:
        return _bracketed_root(lo, hi, f_lo, f_hi, args)
    if f_hi != f_lo:
        predicted = guess - 0.5 * (f_lo + f_hi) * (hi - lo) / (f_hi - f_lo)
        for width in (half, PREDICTION_MARGIN * abs(predicted - guess) + half):
            lo, hi = predicted - width, predicted + width
            if a < lo and hi < b:
                f_lo, f_hi = _residual(lo, *args), _residual(hi, *args)
                if f_lo * f_hi <= 0.0:
                    return _bracketed_root(lo, hi, f_lo, f_hi, args)
    lo, hi = guess - WARM_BRACKET, guess + WARM_BRACKET
    if a < lo and hi < b:
        f_lo, f_hi = _residual(lo, *args), _residual(hi, *args)
        if f_lo * f_hi <= 0.0:
            return _bracketed_root(lo, hi, f_lo, f_hi, args)
    return math.nan


@njit(cache=True)
def _bracketed_root(lo: float, hi: float, f_lo: float, f_hi: float, args: tuple) -> float:
    """The root in [lo, hi] (f_lo·f_hi ≤ 0). A bracket already narrower than Brent's convergence
    width would end Brent's method at once on an end point, up to PHI_TOLERANCE/2 from the
    root: the linear interpolation in it is used instead (exact to the residual's rounding,
    as Brent's own last interpolation steps from a wide bracket usually are)."""
    if hi - lo > PHI_TOLERANCE:
        return _brent(lo, hi, f_lo, f_hi, args)
    if f_lo == f_hi:                 # both 0
        return lo
    return min(max(lo - f_lo * (hi - lo) / (f_hi - f_lo), lo), hi)


@njit(cache=True)
def _brent(a: float, b: float, fa: float, fb: float, args: tuple) -> float:
    """Brent's method on [a, b] with f(a)·f(b) ≤ 0 (inverse quadratic interpolation, secant
    and bisection; the bracket is kept at every step)."""
    if fa == 0.0:
        return a
    if fb == 0.0:
        return b
    c, fc = a, fa
    d = e = b - a
    for _ in range(MAX_ITERATIONS):
        if fb * fc > 0.0:
            c, fc = a, fa
            d = e = b - a
        if abs(fc) < abs(fb):
            a, b, c = b, c, b
            fa, fb, fc = fb, fc, fb
        tol = 2.0e-16 * abs(b) + 0.5 * PHI_TOLERANCE
        m = 0.5 * (c - b)
        if abs(m) <= tol or fb == 0.0:
            return b
        if abs(e) >= tol and abs(fa) > abs(fb):
            s = fb / fa
            if a == c:
                p = 2.0 * m * s
                q = 1.0 - s
            else:
                q = fa / fc
                rr = fb / fc
                p = s * (2.0 * m * q * (q - rr) - (b - a) * (rr - 1.0))
                q = (q - 1.0) * (rr - 1.0) * (s - 1.0)
            if p > 0.0:
                q = -q
            else:
                p = -p
            if 2.0 * p < min(3.0 * m * q - abs(tol * q), abs(e * q)):
                e, d = d, p / q
            else:
                d = e = m
        else:
            d = e = m
        a, fa = b, fb
        b += d if abs(d) > tol else (tol if m > 0.0 else -tol)
        fb = _residual(b, *args)
    return b


def solve_phi(rotor: Rotor, omega: float, v_axial: float, pitch: np.ndarray,
              phi_guess: np.ndarray | None = None) -> np.ndarray:
    """Inflow angle φ' [rad] at each station that balances momentum and blade-element thrust.

    ``omega`` shaft speed [rad/s] (any sign), ``v_axial`` advance speed [m/s], ``pitch`` local
    blade pitch at each station [rad] (the same on every blade: the azimuth-mean pitch);
    ``phi_guess`` a previous solution [rad], tried first in a narrow bracket.
    """
    medium = rotor.medium
    if phi_guess is None:
        phi_guess = np.full(rotor.n_stations, np.nan)
    return _solve_stations(float(omega), float(v_axial), rotor.r, rotor.chord_at,
                           np.ascontiguousarray(pitch, dtype=float), rotor.n_blades,
                           rotor.radius, rotor.tip_loss, medium.density, medium.viscosity,
                           medium.speed_of_sound, rotor.airfoil_params,
                           np.ascontiguousarray(phi_guess, dtype=float))


def induced_from_phi(rotor: Rotor, omega: float, v_axial: float, phi: np.ndarray) -> np.ndarray:
    """Induced velocity v = |Ωr| tan φ' − V [m/s] at each station; zero where the section
    does not turn (rpm 0)."""
    return _induced(abs(float(omega)), float(v_axial), rotor.r,
                    np.ascontiguousarray(phi, dtype=float))


@njit(cache=True)
def _induced(speed: float, v_axial: float, r: np.ndarray, phi: np.ndarray) -> np.ndarray:
    out = np.empty(r.size)
    _induced_into(speed, v_axial, r, phi, out)
    return out


@njit(cache=True)
def _induced_into(speed: float, v_axial: float, r: np.ndarray, phi: np.ndarray,
                  out: np.ndarray) -> None:
    for k in range(r.size):
        speed_t = speed * r[k]
        out[k] = 0.0 if speed_t < STILL_SECTION_SPEED else speed_t * math.tan(phi[k]) - v_axial


def axisymmetric_inflow(rotor: Rotor, omega: float, v_axial: float,
                        pitch: np.ndarray) -> np.ndarray:
    """Induced velocity v [m/s] at each station from the momentum/tip-loss balance (see
    :func:`solve_phi`)."""
    return induced_from_phi(rotor, omega, v_axial, solve_phi(rotor, omega, v_axial, pitch))
