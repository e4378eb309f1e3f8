"""Propeller blade-element kernels: µs per call along a creeping operating point.

The underwater CCPP (``geometry.PRESETS[0]()``) at 20° collective and 10° cyclic, the shaft speed
growing by a factor (1 + 1e-5) every call (as in a co-simulation step), timed per kernel:

* ``_sum_revolution``: one revolution average (n_azimuth × n_stations sections);
* ``_sum_revolution_and_slopes``: the same with its derivatives in the harmonic inflow (what
  each evaluation of the Newton solve costs);
* ``_sum_blades``: the instantaneous loads of the N_b blades;
* equilibrium: the warm-started station inflow roots (``_solve_stations``) and v_b;
* warm steady solve: ``_solve_harmonics`` (Newton, analytic Jacobian: the per-step solve) and
  ``_steady_harmonics_revolution`` (the quasi-Newton solve it replaced), warm-started from the
  previous call (also reported: revolution evaluations per solve).

    python bench/propeller_kernel.py [--calls N] [--repeats R]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from ccpp_cosim.propeller import pitt_peters
from ccpp_cosim.propeller.elements import (_sum_blades, _sum_revolution,
                                           _sum_revolution_and_slopes)
from ccpp_cosim.propeller.geometry import PRESETS
from ccpp_cosim.propeller.inflow import _solve_stations
from ccpp_cosim.propeller.loads import blade_azimuths, blade_pitch_from_settings

OMEGA = 45.0
V_AXIAL = 0.0
COLLECTIVE, CYCLIC1, CYCLIC2 = math.radians(20.0), math.radians(10.0), 0.0
CREEP = 1e-5


def _speeds(calls: int, start: int) -> list[float]:
    return [OMEGA * (1.0 + CREEP) ** (start + k) for k in range(calls)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--calls", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=5,
                        help="runs of --calls each; the fastest is reported (shared machine)")
    args = parser.parse_args()
    rotor = PRESETS[0]()
    medium = rotor.medium
    eq = pitt_peters.equilibrium(rotor, OMEGA, V_AXIAL, COLLECTIVE)
    solution = pitt_peters.steady_harmonics_revolution(rotor, OMEGA, V_AXIAL, COLLECTIVE,
                                                       CYCLIC1, CYCLIC2, eq)
    x0, x1 = solution.x
    fluid = (medium.density, medium.viscosity, medium.speed_of_sound, rotor.airfoil_params)
    azimuth = blade_azimuths(rotor.n_blades, 0.3)
    pitch = np.ascontiguousarray(blade_pitch_from_settings(azimuth, COLLECTIVE, CYCLIC1,
                                                           CYCLIC2), dtype=float)
    station_pitch = COLLECTIVE + rotor.twist_at
    load_scale = rotor.n_blades / rotor.n_azimuth * rotor.dr
    moment_scale = medium.density * math.pi * rotor.radius ** 3
    state = {"offset": 0}

    def revolution(speeds):
        for omega in speeds:
            _sum_revolution(omega, V_AXIAL, COLLECTIVE, CYCLIC1, CYCLIC2, rotor.azimuth_grid,
                            rotor.r, rotor.chord_at, rotor.twist_at, rotor.radius, eq.v_b,
                            x0, x1, *fluid, rotor.rake_factors)

    def revolution_and_slopes(speeds):
        for omega in speeds:
            _sum_revolution_and_slopes(omega, V_AXIAL, COLLECTIVE, CYCLIC1, CYCLIC2,
                                       rotor.azimuth_grid, rotor.r, rotor.chord_at,
                                       rotor.twist_at, rotor.radius, eq.v_b, x0, x1, *fluid,
                                       rotor.rake_factors)

    def blades(speeds):
        for omega in speeds:
            _sum_blades(omega, V_AXIAL, azimuth, pitch, rotor.r, rotor.chord_at,
                        rotor.twist_at, rotor.radius, eq.v_b, x0, x1, *fluid,
                        rotor.rake_factors)

    def stations(speeds):
        phi = eq.phi
        for omega in speeds:
            phi = _solve_stations(omega, V_AXIAL, rotor.r, rotor.chord_at, station_pitch,
                                  rotor.n_blades, rotor.radius, rotor.tip_loss, *fluid, phi)

    def equilibrium(speeds):
        previous = eq
        for omega in speeds:
            previous = pitt_peters.equilibrium(rotor, omega, V_AXIAL, COLLECTIVE, previous)

    equilibria = {}
    counts = {}

    def steady_with(solve, label):
        def steady(speeds):
            # Each call at its own speed's equilibrium (solved beforehand, outside the timing).
            chain = [equilibria[omega] for omega in speeds]
            guess, jac = state.get(label, (solution.x, solution.jacobian))
            evaluations = 0
            start = time.perf_counter()
            for omega, (v_b, gains) in zip(speeds, chain):
                x_0, x_1, _, jac, n = solve(
                    omega, V_AXIAL, COLLECTIVE, CYCLIC1, CYCLIC2, rotor.azimuth_grid, rotor.r,
                    rotor.chord_at, rotor.twist_at, rotor.radius, v_b, *fluid, load_scale,
                    moment_scale, *gains, True, guess, True, jac,
                    1e-3 * rotor.radius, rotor.rake_factors)
                guess = (x_0, x_1)
                evaluations += n
            elapsed = time.perf_counter() - start
            state[label] = (guess, jac)      # the next run goes on from here
            counts[label] = evaluations / len(speeds)
            return elapsed
        return steady

    def prepare_equilibria(calls):
        previous = eq
        for omega in _speeds(calls, state["offset"]):
            previous = pitt_peters.equilibrium(rotor, omega, V_AXIAL, COLLECTIVE, previous)
            equilibria[omega] = (previous.v_b,
                                 pitt_peters.gain_coefficients(rotor, V_AXIAL, previous.v_mean))

    def timed(function, prepare=None):
        best = math.inf
        for repeat in range(args.repeats + 1):      # the first run warms up (compile or cache)
            calls = 20 if repeat == 0 else args.calls
            if prepare is not None:
                prepare(calls)
            speeds = _speeds(calls, state["offset"])
            state["offset"] += calls
            start = time.perf_counter()
            elapsed = function(speeds)
            elapsed = time.perf_counter() - start if elapsed is None else elapsed
            if repeat:
                best = min(best, elapsed / calls * 1e6)
        return best

    sections = rotor.n_azimuth * rotor.n_stations
    print(f"µs per call, best of {args.repeats} x {args.calls} calls, {rotor.name}, "
          f"20° collective, 10° cyclic, ω = {OMEGA:g} rad/s creeping ×(1 + {CREEP:g}) per call")
    t_rev = timed(revolution)
    print(f"{'_sum_revolution':<34}{t_rev:9.2f}   ({t_rev / sections * 1e3:.1f} ns per section)")
    t_slopes = timed(revolution_and_slopes)
    print(f"{'_sum_revolution_and_slopes':<34}{t_slopes:9.2f}   ({t_slopes / t_rev:.2f} x)")
    print(f"{'_sum_blades':<34}{timed(blades):9.2f}")
    print(f"{'_solve_stations (warm)':<34}{timed(stations):9.2f}")
    print(f"{'equilibrium (warm, public)':<34}{timed(equilibrium):9.2f}")
    solves = (("_solve_harmonics (Newton)", pitt_peters._solve_harmonics),
              ("_steady_harmonics_revolution", pitt_peters._steady_harmonics_revolution))
    for label, solve in solves:
        t_steady = timed(steady_with(solve, label), prepare_equilibria)
        print(f"{label:<34}{t_steady:9.2f}   ({counts[label]:.2f} revolution evaluations "
              "per warm solve)")

if __name__ == "__main__":
    from ccpp_cosim.master.components import exit_process

    exit_process(main(), force=True)   # past pythonfmu's exit-time finaliser (see there)
