"""Pitt–Peters 3-state dynamic inflow in axial flow, about the blade-element–momentum state.

States (dimensional, so that rpm 0 and reversed rotation need no special case), all [m/s]:
v0 the mean induced velocity, v_cos and v_sin its first harmonics at the tip,
v(r, ψ) = v_b(r) + (v0 − v̄_b) + (r/R)(v_cos cos ψ + v_sin sin ψ).

Pitt & Peters (1981) in axial flow (wake skew χ = 0), with M = diag(8/(3π), 16/(45π), 16/(45π))
and L = diag(1/(2V_T), 2/V_m, 2/V_m), written in time rather than in rotor revolutions:

    M11 R dv0/dt = T/(ρ A) − 2 V_T v0
    M22 R dv_cos/dt = M_c/(ρ π R³) − K_h v_cos,     M_c = Σ r f_x cos ψ dr  (= −moment_z)
    M33 R dv_sin/dt = M_s/(ρ π R³) − K_h v_sin,     M_s = Σ r f_x sin ψ dr  (=  moment_y)

A is the swept annulus, V_T = |V + v0| the through-flow, V_m = |V + v0| + |v0| the mass-flow
parameter (V + 2v0 in hover and climb) and

    K_h = (V_m/2)(1 − (R_h/R)⁴) + 16/(15π) (1 − (R_h/R)⁵) √(v_cos² + v_sin²)

The first term is Pitt–Peters' 2/V gain for a full disc, reduced to the swept annulus by local
momentum theory (which gives the same gain). It vanishes at zero mean thrust, where the linear
model would let a cyclic moment drive an unbounded harmonic inflow; the second term is the gain
local momentum theory gives a purely first-harmonic inflow (dT ∝ |v| v) and keeps it finite
there. Their sum is a blend of the two limits, not a derived law.

The mean row is linearised about the blade-element–momentum solution v_b(r) of :mod:`inflow`
(mean v̄_b, where momentum and blade thrust balance annulus by annulus, tip loss included), with
the blade-element thrust slope of linear theory, −∂T/∂v0 ≈ ½ρ N_b a Σ c |Ωr| dr = ρ A k_T:

    M11 R dv0/dt = −(2 V_T + k_T)(v0 − v̄_b)

so the mean inflow lags the momentum solution with time constant τ0 = M11 R/(2V_T + k_T)
(integrated exactly) and settles on it: the dynamic model's equilibrium is the steady model's.
The harmonic rows keep the actual (nonlinear) hub-moment forcing; their equilibrium is the steady
harmonic solution of :func:`steady_harmonics`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import njit

from ccpp_cosim.propeller.airfoil import TABLE_START
from ccpp_cosim.propeller.elements import Loads, _sum_revolution, _sum_revolution_and_slopes
from ccpp_cosim.propeller.geometry import (K_ANNULUS_AREA, K_CHORD_MOMENT, K_DISC_AREA, K_DR,
                                           K_HALF_LIFT_SLOPE, K_HUB_FACTOR_4, K_HUB_FACTOR_5,
                                           K_MOMENT_SCALE, K_RADIUS, Rotor)
from ccpp_cosim.propeller.inflow import InflowState, area_mean, induced_from_phi, solve_phi

APPARENT_MASS = (8.0 / (3.0 * math.pi), 16.0 / (45.0 * math.pi), 16.0 / (45.0 * math.pi))
HARMONIC_TOLERANCE = 1e-9     # relative change of the harmonic inflow at convergence
MAX_NEWTON = 12
#: Newton steps up to this fraction of |x| (v_cos, v_sin) are taken without evaluating again
#: (:func:`_steady_harmonics_newton`).
LINEAR_STEP = 3e-5


@dataclass(frozen=True)
class Equilibrium:
    """The blade-element–momentum solution for the azimuth-mean (collective) pitch.

    ``v_b`` induced velocity per station [m/s]; ``v_mean`` its area mean [m/s]; ``phi`` the
    inflow angles [rad] (a warm start for the next solve)."""

    v_b: np.ndarray
    v_mean: float
    phi: np.ndarray


def equilibrium(rotor: Rotor, omega: float, v_axial: float, collective: float,
                previous: Equilibrium | None = None) -> Equilibrium:
    """Solve the axisymmetric inflow at collective pitch ``collective`` [rad], starting near
    a ``previous`` solution if one is given."""
    phi = solve_phi(rotor, omega, v_axial, collective + rotor.twist_at,
                    None if previous is None else previous.phi)
    v_b = induced_from_phi(rotor, omega, v_axial, phi)
    return Equilibrium(v_b, area_mean(rotor, v_b), phi)


Pair = tuple[float, float]
#: A 2×2 matrix as (a11, a12, a21, a22).
Matrix2 = tuple[float, float, float, float]


def gain_coefficients(rotor: Rotor, v_axial: float, v0: float) -> Pair:
    """(mass-flow term [m/s], amplitude factor [1]) of K_h = term + factor·√(v_cos² + v_sin²)
    for mean inflow ``v0`` [m/s] (see the module docstring)."""
    return _gain_coefficients(rotor.kernel_constants, float(v_axial), float(v0))


@njit(cache=True)
def _gain_coefficients(constants: np.ndarray, v_axial: float, v0: float) -> Pair:
    """:func:`gain_coefficients` on the rotor's ``kernel_constants``."""
    mass_flow = abs(v_axial + v0) + abs(v0)
    return (0.5 * mass_flow * constants[K_HUB_FACTOR_4],
            16.0 / (15.0 * math.pi) * constants[K_HUB_FACTOR_5])


def harmonic_gain(rotor: Rotor, v_axial: float, v0: float, harmonics: Pair) -> float:
    """K_h [m/s]: the first-harmonic momentum gain (see the module docstring) for mean inflow
    ``v0`` [m/s] and harmonic amplitudes ``harmonics`` = (v_cos, v_sin) [m/s]."""
    return _harmonic_gain(rotor.kernel_constants, float(v_axial), float(v0),
                          float(harmonics[0]), float(harmonics[1]))


@njit(cache=True)
def _harmonic_gain(constants: np.ndarray, v_axial: float, v0: float, v_cos: float,
                   v_sin: float) -> float:
    mass_flow_gain, amplitude_gain = _gain_coefficients(constants, v_axial, v0)
    # √(a² + b²) rather than math.hypot: the compiled solve (_newton_step) repeats it.
    return mass_flow_gain + amplitude_gain * math.sqrt(v_cos * v_cos + v_sin * v_sin)


def harmonic_forcing(rotor: Rotor, loads: Loads) -> Pair:
    """(M_c, M_s)/(ρπR³) [m²/s²]: the first-harmonic thrust moments, normalised."""
    return _harmonic_forcing(rotor.kernel_constants, float(loads.moment_y),
                             float(loads.moment_z))


@njit(cache=True)
def _harmonic_forcing(constants: np.ndarray, moment_y: float, moment_z: float) -> Pair:
    scale = constants[K_MOMENT_SCALE]
    return -moment_z / scale, moment_y / scale


@dataclass(frozen=True)
class HarmonicSolution:
    """Steady first-harmonic inflow: ``x`` = (v_cos, v_sin) [m/s], the revolution-averaged
    ``loads`` at that inflow, and the Jacobian of the normalised forcing (M_c, M_s)/(ρπR³)
    with respect to x [m/s] (reusable as the next solve's starting Jacobian)."""

    x: Pair
    loads: Loads
    jacobian: Matrix2


_NO_PAIR = (0.0, 0.0)
#: No forcing Jacobian known (the first solve's, when its guess solves exactly).
_NO_MATRIX = (0.0, 0.0, 0.0, 0.0)

# Status of a quasi-Newton step (_newton_step).
_STEP, _CONVERGED, _SINGULAR, _SOLVED = range(4)


@njit(cache=True)
def _newton_step(forcing_jacobian: Matrix2, f0: float, f1: float, x0: float, x1: float,
                 mass_flow_gain: float, amplitude_gain: float) -> tuple:
    """(d1, d2, status): the quasi-Newton step on the harmonic residual g(x) = F(x) − K_h(x)·x
    at x = (x0, x1) with forcing F = (f0, f1). The Jacobian is the (approximate)
    ``forcing_jacobian`` minus that of K_h(x)·x, which is known in closed form:
    K_h δ_ij + amplitude_gain·x_i x_j/|x|. Status _SOLVED: g is exactly 0; _CONVERGED: the step
    is within HARMONIC_TOLERANCE of x + step; _SINGULAR: nothing to improve."""
    amplitude = math.sqrt(x0 * x0 + x1 * x1)
    gain = mass_flow_gain + amplitude_gain * amplitude
    g0, g1 = f0 - gain * x0, f1 - gain * x1
    if g0 == 0.0 and g1 == 0.0:
        return 0.0, 0.0, _SOLVED
    if amplitude > 0.0:
        slope = amplitude_gain / amplitude
        k11, k12, k22 = gain + slope * x0 * x0, slope * x0 * x1, gain + slope * x1 * x1
    else:
        k11, k12, k22 = gain, 0.0, gain
    j11, j12 = forcing_jacobian[0] - k11, forcing_jacobian[1] - k12
    j21, j22 = forcing_jacobian[2] - k12, forcing_jacobian[3] - k22
    det = j11 * j22 - j12 * j21
    if det == 0.0 or not math.isfinite(det):
        return 0.0, 0.0, _SINGULAR
    d1 = (-j22 * g0 + j12 * g1) / det
    d2 = (-j11 * g1 + j21 * g0) / det
    size = max(abs(x0 + d1), abs(x1 + d2), 1e-12)
    if max(abs(d1), abs(d2)) <= HARMONIC_TOLERANCE * size:
        return d1, d2, _CONVERGED
    return d1, d2, _STEP


@njit(cache=True)
def _broyden_update(jacobian: Matrix2, d1: float, d2: float, f0: float, f1: float,
                    n0: float, n1: float) -> Matrix2:
    """Broyden's rank-one update of the forcing Jacobian: the secant slope along the step
    (d1, d2) that took the forcing from (f0, f1) to (n0, n1)."""
    j11, j12, j21, j22 = jacobian
    e1 = n0 - f0 - (j11 * d1 + j12 * d2)
    e2 = n1 - f1 - (j21 * d1 + j22 * d2)
    norm = d1 * d1 + d2 * d2
    return (j11 + e1 * d1 / norm, j12 + e1 * d2 / norm,
            j21 + e2 * d1 / norm, j22 + e2 * d2 / norm)


def steady_harmonics(rotor: Rotor, v_axial: float, eq: Equilibrium,
                     averaged: Callable[[Pair], Loads], guess: Pair | None = None,
                     jacobian: Matrix2 | None = None) -> HarmonicSolution:
    """Solve M_c/(ρπR³) = K_h v_cos, M_s/(ρπR³) = K_h v_sin for x = (v_cos, v_sin) [m/s].

    ``averaged(x)`` returns the revolution-averaged loads for harmonic inflow x. Quasi-Newton:
    the forcing's Jacobian by finite differences (or the ``jacobian`` of a previous solve,
    started from its ``guess``), improved by Broyden updates, and the gain term's Jacobian
    exactly (:func:`_newton_step`); the dependence is nearly linear, so a warm start converges
    in a few evaluations. The returned loads belong to the returned x. (Plain floats: at 2×2,
    numpy's call overhead would cost more than the arithmetic.)
    """
    mass_flow_gain, amplitude_gain = gain_coefficients(rotor, v_axial, eq.v_mean)
    x = (0.0, 0.0) if guess is None else (float(guess[0]), float(guess[1]))
    loads = averaged(x)
    f = harmonic_forcing(rotor, loads)
    if jacobian is None:
        if _newton_step(_NO_MATRIX, *f, *x, mass_flow_gain, amplitude_gain)[2] == _SOLVED:
            return HarmonicSolution(x, loads, _NO_MATRIX)
        jacobian = _finite_difference_jacobian(rotor, averaged, x, f)
    for attempt in range(2):
        for _ in range(MAX_NEWTON):
            d1, d2, status = _newton_step(jacobian, *f, *x, mass_flow_gain, amplitude_gain)
            if status != _STEP:
                break
            x = (x[0] + d1, x[1] + d2)
            loads = averaged(x)
            f_new = harmonic_forcing(rotor, loads)
            jacobian = _broyden_update(jacobian, d1, d2, *f, *f_new)
            f = f_new
        if status != _STEP or attempt:
            break
        # Not converged in MAX_NEWTON steps: the carried-over Jacobian misleads (the forcing has
        # kinks where sections stall); once more from a fresh one at the point reached.
        jacobian = _finite_difference_jacobian(rotor, averaged, x, f)
    return HarmonicSolution(x, loads, jacobian)


@njit(cache=True)
def _revolution_forcing(x0: float, x1: float, omega: float, v_axial: float, collective: float,
                        cyclic1: float, cyclic2: float, azimuth: np.ndarray, r: np.ndarray,
                        chord: np.ndarray, twist: np.ndarray, radius: float, v_b: np.ndarray,
                        density: float, viscosity: float, speed_of_sound: float,
                        airfoil: np.ndarray, load_scale: float, moment_scale: float,
                        rake: np.ndarray) -> tuple:
    """Revolution-averaged loads (thrust … moment_z) at harmonic inflow (x0, x1) and the
    normalised forcing there: the arithmetic of :func:`steady_harmonics` with
    :func:`ccpp_cosim.propeller.elements.revolution_loads`, operation for operation."""
    loads = load_scale * _sum_revolution(omega, v_axial, collective, cyclic1, cyclic2, azimuth,
                                         r, chord, twist, radius, v_b, x0, x1, density,
                                         viscosity, speed_of_sound, airfoil, rake)
    return loads, -loads[5] / moment_scale, loads[4] / moment_scale


@njit(cache=True)
def _steady_harmonics_revolution(omega: float, v_axial: float, collective: float,
                                 cyclic1: float, cyclic2: float, azimuth: np.ndarray,
                                 r: np.ndarray, chord: np.ndarray, twist: np.ndarray,
                                 radius: float, v_b: np.ndarray, density: float,
                                 viscosity: float, speed_of_sound: float, airfoil: np.ndarray,
                                 load_scale: float, moment_scale: float, mass_flow_gain: float,
                                 amplitude_gain: float, has_guess: bool, guess: Pair,
                                 has_jacobian: bool, jacobian: Matrix2,
                                 fd_floor: float, rake: np.ndarray) -> tuple:
    """:func:`steady_harmonics` for the revolution average, compiled. ``guess`` (v_cos, v_sin)
    and ``jacobian`` (a11, a12, a21, a22) are used when their flags say so. Returns
    (v_cos, v_sin, loads (6), forcing jacobian (4), revolution evaluations)."""
    args = (omega, v_axial, collective, cyclic1, cyclic2, azimuth, r, chord, twist, radius,
            v_b, density, viscosity, speed_of_sound, airfoil, load_scale, moment_scale, rake)
    x0, x1 = (guess[0], guess[1]) if has_guess else (0.0, 0.0)
    loads, f0, f1 = _revolution_forcing(x0, x1, *args)
    evaluations = 1
    jac = jacobian
    if not has_jacobian:
        if _newton_step(jac, f0, f1, x0, x1, mass_flow_gain, amplitude_gain)[2] == _SOLVED:
            return x0, x1, loads, jac, evaluations
        jac = _fd_forcing_jacobian(x0, x1, f0, f1, fd_floor, args)
        evaluations += 2
    status = _STEP
    for attempt in range(2):
        for _ in range(MAX_NEWTON):
            d1, d2, status = _newton_step(jac, f0, f1, x0, x1, mass_flow_gain, amplitude_gain)
            if status != _STEP:
                break
            x0, x1 = x0 + d1, x1 + d2
            loads, n0, n1 = _revolution_forcing(x0, x1, *args)
            evaluations += 1
            jac = _broyden_update(jac, d1, d2, f0, f1, n0, n1)
            f0, f1 = n0, n1
        if status != _STEP or attempt:
            break
        jac = _fd_forcing_jacobian(x0, x1, f0, f1, fd_floor, args)   # as steady_harmonics
        evaluations += 2
    return x0, x1, loads, jac, evaluations


@njit(cache=True)
def _fd_forcing_jacobian(x0: float, x1: float, f0: float, f1: float, fd_floor: float,
                         args: tuple) -> Matrix2:
    """The forcing's Jacobian by forward differences from (f0, f1), the forcing at (x0, x1):
    :func:`_finite_difference_jacobian`'s arithmetic."""
    step = 1e-6 * max(abs(x0), abs(x1), fd_floor)
    _, a0, a1 = _revolution_forcing(x0 + step, x1, *args)
    _, b0, b1 = _revolution_forcing(x0, x1 + step, *args)
    return ((a0 - f0) / step, (b0 - f0) / step, (a1 - f1) / step, (b1 - f1) / step)


@njit(cache=True)
def _steady_harmonics_newton(omega: float, v_axial: float, collective: float, cyclic1: float,
                             cyclic2: float, azimuth: np.ndarray, r: np.ndarray,
                             chord: np.ndarray, twist: np.ndarray, radius: float,
                             v_b: np.ndarray, density: float, viscosity: float,
                             speed_of_sound: float, airfoil: np.ndarray, load_scale: float,
                             moment_scale: float, mass_flow_gain: float,
                             amplitude_gain: float, guess: Pair, rake: np.ndarray,
                             linear_step: float) -> tuple:
    """The steady harmonics by Newton's method with the analytic Jacobian (QPROP sections):
    each evaluation gives the revolution-averaged loads and their derivatives with respect to
    (v_cos, v_sin) (:func:`ccpp_cosim.propeller.elements._sum_revolution_and_slopes`), the gain
    term's Jacobian is exact (:func:`_newton_step`). A step no larger than ``linear_step``
    times |x| is taken without another evaluation: x + step, and the loads moved along their
    derivatives, are then within the square of the step (relative) of the loads at x + step
    (README of fmus/propeller, "Speed"). Returns (v_cos, v_sin, loads (6), forcing
    Jacobian (4), evaluations) like :func:`_steady_harmonics_revolution`."""
    x0, x1 = guess
    scale = load_scale / moment_scale
    loads, jacobian, iteration = np.zeros(6), _NO_MATRIX, 0
    for iteration in range(2 * MAX_NEWTON):
        sums, slopes = _sum_revolution_and_slopes(omega, v_axial, collective, cyclic1, cyclic2,
                                                  azimuth, r, chord, twist, radius, v_b, x0,
                                                  x1, density, viscosity, speed_of_sound,
                                                  airfoil, rake)
        loads = load_scale * sums
        f0, f1 = -loads[5] / moment_scale, loads[4] / moment_scale
        jacobian = (-scale * slopes[0, 5], -scale * slopes[1, 5], scale * slopes[0, 4],
                    scale * slopes[1, 4])
        d1, d2, status = _newton_step(jacobian, f0, f1, x0, x1, mass_flow_gain,
                                      amplitude_gain)
        if status == _SOLVED or status == _SINGULAR or iteration == 2 * MAX_NEWTON - 1:
            break
        if max(abs(d1), abs(d2)) <= linear_step * max(abs(x0 + d1), abs(x1 + d2), 1e-12):
            for i in range(6):
                loads[i] += load_scale * (slopes[0, i] * d1 + slopes[1, i] * d2)
            return x0 + d1, x1 + d2, loads, jacobian, iteration + 1
        x0, x1 = x0 + d1, x1 + d2
    return x0, x1, loads, jacobian, iteration + 1


@njit(cache=True)
def _solve_harmonics(omega: float, v_axial: float, collective: float, cyclic1: float,
                     cyclic2: float, azimuth: np.ndarray, r: np.ndarray, chord: np.ndarray,
                     twist: np.ndarray, radius: float, v_b: np.ndarray, density: float,
                     viscosity: float, speed_of_sound: float, airfoil: np.ndarray,
                     load_scale: float, moment_scale: float, mass_flow_gain: float,
                     amplitude_gain: float, has_guess: bool, guess: Pair, has_jacobian: bool,
                     jacobian: Matrix2, fd_floor: float, rake: np.ndarray) -> tuple:
    """The steady harmonics of a revolution average: Newton with the analytic Jacobian for
    QPROP's section (:func:`_steady_harmonics_newton`), the quasi-Newton solve for a
    tabulated polar (:func:`_steady_harmonics_revolution`, whose bilinear table has no
    derivative coded). Arguments and result as the latter's."""
    if airfoil.size <= TABLE_START:
        return _steady_harmonics_newton(omega, v_axial, collective, cyclic1, cyclic2, azimuth,
                                        r, chord, twist, radius, v_b, density, viscosity,
                                        speed_of_sound, airfoil, load_scale, moment_scale,
                                        mass_flow_gain, amplitude_gain,
                                        guess if has_guess else (0.0, 0.0), rake, LINEAR_STEP)
    return _steady_harmonics_revolution(omega, v_axial, collective, cyclic1, cyclic2, azimuth,
                                        r, chord, twist, radius, v_b, density, viscosity,
                                        speed_of_sound, airfoil, load_scale, moment_scale,
                                        mass_flow_gain, amplitude_gain, has_guess, guess,
                                        has_jacobian, jacobian, fd_floor, rake)


def steady_harmonics_revolution(rotor: Rotor, omega: float, v_axial: float, collective: float,
                                cyclic1: float, cyclic2: float, eq: Equilibrium,
                                guess: Pair | None = None,
                                jacobian: Matrix2 | None = None) -> HarmonicSolution:
    """:func:`steady_harmonics` with ``averaged`` the revolution average of
    :func:`ccpp_cosim.propeller.elements.revolution_loads` at settings [rad], in one compiled
    call (the same arithmetic, so the same result: the per-step solve of the co-simulation)."""
    medium = rotor.medium
    mass_flow_gain, amplitude_gain = gain_coefficients(rotor, v_axial, eq.v_mean)
    x0, x1, loads, jac, _ = _solve_harmonics(
        float(omega), float(v_axial), float(collective), float(cyclic1), float(cyclic2),
        rotor.azimuth_grid, rotor.r, rotor.chord_at, rotor.twist_at, rotor.radius, eq.v_b,
        medium.density, medium.viscosity, medium.speed_of_sound, rotor.airfoil_params,
        rotor.n_blades / rotor.n_azimuth * rotor.dr,
        rotor.medium.density * math.pi * rotor.radius ** 3, mass_flow_gain, amplitude_gain,
        guess is not None, _NO_PAIR if guess is None else (float(guess[0]), float(guess[1])),
        jacobian is not None, _NO_MATRIX if jacobian is None else tuple(map(float, jacobian)),
        1e-3 * rotor.radius, rotor.rake_factors)
    thrust, force_y, force_z, torque, moment_y, moment_z = loads.tolist()
    return HarmonicSolution((x0, x1), Loads(thrust, force_y, force_z, torque, moment_y,
                                            moment_z, torque * float(omega)), jac)




def _finite_difference_jacobian(rotor: Rotor, averaged: Callable[[Pair], Loads], x: Pair,
                                f: Pair) -> Matrix2:
    """The forcing's Jacobian by forward differences from ``f``, the forcing at ``x``."""
    step = 1e-6 * max(abs(x[0]), abs(x[1]), 1e-3 * rotor.radius)
    f1 = harmonic_forcing(rotor, averaged((x[0] + step, x[1])))
    f2 = harmonic_forcing(rotor, averaged((x[0], x[1] + step)))
    return ((f1[0] - f[0]) / step, (f2[0] - f[0]) / step,
            (f1[1] - f[1]) / step, (f2[1] - f[1]) / step)


def thrust_slope(rotor: Rotor, omega: float) -> float:
    """k_T = −∂T/∂v0/(ρA) [m/s] of linear blade-element theory."""
    return _thrust_slope(rotor.kernel_constants, float(omega))


@njit(cache=True)
def _thrust_slope(constants: np.ndarray, omega: float) -> float:
    return (constants[K_HALF_LIFT_SLOPE] * abs(omega) * constants[K_CHORD_MOMENT]
            * constants[K_DR] / constants[K_ANNULUS_AREA])


def mean_time_constant(rotor: Rotor, omega: float, v_axial: float, v0: float) -> float:
    """τ0 [s] of the mean inflow (inf when nothing moves)."""
    return _mean_time_constant(rotor.kernel_constants, float(omega), float(v_axial), float(v0))


@njit(cache=True)
def _mean_time_constant(constants: np.ndarray, omega: float, v_axial: float,
                        v0: float) -> float:
    rate = 2.0 * abs(v_axial + v0) + _thrust_slope(constants, omega)
    return math.inf if rate == 0.0 else APPARENT_MASS[0] * constants[K_RADIUS] / rate


def advance_mean(rotor: Rotor, omega: float, v_axial: float, v0: float, eq: Equilibrium,
                 dt: float) -> float:
    """v0 [m/s] after ``dt`` [s] of the mean-inflow lag toward v̄_b (exact for frozen τ0)."""
    return _advance_mean(rotor.kernel_constants, float(omega), float(v_axial), float(v0),
                         float(eq.v_mean), float(dt))


@njit(cache=True)
def _advance_mean(constants: np.ndarray, omega: float, v_axial: float, v0: float,
                  v_mean: float, dt: float) -> float:
    tau = _mean_time_constant(constants, omega, v_axial, v0)
    return v_mean + (v0 - v_mean) * math.exp(-dt / tau)


def harmonic_derivatives(rotor: Rotor, v_axial: float, state: tuple[float, float, float],
                         loads: Loads) -> Pair:
    """d(v_cos, v_sin)/dt [m/s²] for the revolution-averaged ``loads`` at inflow ``state``
    = (v0, v_cos, v_sin) [m/s]."""
    return _harmonic_derivatives(rotor.kernel_constants, float(v_axial), *map(float, state),
                                 float(loads.moment_y), float(loads.moment_z))


@njit(cache=True)
def _harmonic_derivatives(constants: np.ndarray, v_axial: float, v0: float, v_cos: float,
                          v_sin: float, moment_y: float, moment_z: float) -> Pair:
    gain = _harmonic_gain(constants, v_axial, v0, v_cos, v_sin)
    forcing_cos, forcing_sin = _harmonic_forcing(constants, moment_y, moment_z)
    inertia = APPARENT_MASS[1] * constants[K_RADIUS]
    return (forcing_cos - gain * v_cos) / inertia, (forcing_sin - gain * v_sin) / inertia


def harmonic_rate(rotor: Rotor, omega: float, v_axial: float,
                  state: tuple[float, float, float]) -> float:
    """An upper estimate of the harmonic states' decay rate [1/s] at ``state`` = (v0, v_cos,
    v_sin) [m/s], blade-element feedback of linear theory included (explicit sub-steps are kept
    below 0.5/rate; the amplitude-dependent part of K_h counts twice, as its slope does)."""
    return _harmonic_rate(rotor.kernel_constants, float(omega), float(v_axial),
                          *map(float, state))


@njit(cache=True)
def _harmonic_rate(constants: np.ndarray, omega: float, v_axial: float, v0: float,
                   v_cos: float, v_sin: float) -> float:
    feedback = (_thrust_slope(constants, omega) * constants[K_ANNULUS_AREA]
                / constants[K_DISC_AREA])
    gain = _harmonic_gain(constants, v_axial, v0, 2.0 * v_cos, 2.0 * v_sin)
    return (gain + feedback) / (APPARENT_MASS[1] * constants[K_RADIUS])


def applied_inflow(eq: Equilibrium, state: tuple[float, float, float]) -> InflowState:
    """The induced-velocity field for dynamic state (v0, v_cos, v_sin)."""
    return InflowState(eq.v_b + (state[0] - eq.v_mean), float(state[1]), float(state[2]))
