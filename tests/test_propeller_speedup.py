"""The propeller's warm-started solves (narrow φ brackets, quasi-Newton harmonics with the exact
gain Jacobian) land on the same solution as cold solves, within the solver tolerances.

Truth here is a cold solve: the full CCBlade-style bracket for every station (no previous φ) and
a finite-difference start for the harmonics (no previous solution), which the warm paths must
reproduce to PHI_TOLERANCE and HARMONIC_TOLERANCE, and the steady harmonic residual
M/(ρπR³) − K_h v, which must vanish at the solution.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np
import pytest

from ccpp_cosim import systems
from ccpp_cosim.master import Simulation, load_system
from ccpp_cosim.propeller import loads, pitt_peters
from ccpp_cosim.propeller.elements import revolution_loads
from ccpp_cosim.propeller.geometry import PRESETS
from ccpp_cosim.propeller.inflow import PHI_TOLERANCE, InflowState, solve_phi
from ccpp_cosim.propeller.model import LOAD_NAMES, Propeller

OUTPUT_TOLERANCE = 1e-8     # relative, the brief's bound for warm against cold solves
INPUT_NAMES = ("omega", "shaft_angle", "v_axial", "blade_pitch_1", "blade_pitch_2",
               "blade_pitch_3", "blade_pitch_4")


@pytest.mark.parametrize("v_axial", [0.0, 0.6, -0.4])
@pytest.mark.parametrize("relative_change", [0.0, 1e-12, 1e-9, 1e-6, 3e-3])
def test_warm_phi_equals_the_cold_bracketed_root(v_axial: float,
                                                 relative_change: float) -> None:
    """A previous φ that is exact, slightly or clearly off (speed creeping by
    ``relative_change`` per step): the warm solve finds the cold solve's root."""
    rotor = PRESETS[0]()
    for collective_deg in (1e-2, 8.0, 25.0, -12.0):
        pitch = math.radians(collective_deg) + rotor.twist_at
        previous = solve_phi(rotor, 47.0, v_axial, pitch)
        omega = 47.0 * (1.0 + relative_change)
        warm = solve_phi(rotor, omega, v_axial, pitch, previous)
        cold = solve_phi(rotor, omega, v_axial, pitch)
        assert np.max(np.abs(warm - cold)) <= 2.0 * PHI_TOLERANCE, collective_deg


def _harmonic_residual(rotor, omega, v_axial, settings, eq, x) -> float:
    """|M/(ρπR³) − K_h v| at x, relative to K_h |x| (0 at the steady harmonics)."""
    averaged = revolution_loads(rotor, omega, v_axial, *settings, InflowState(eq.v_b, *x))
    forcing = pitt_peters.harmonic_forcing(rotor, averaged)
    gain = pitt_peters.harmonic_gain(rotor, v_axial, eq.v_mean, x)
    return (max(abs(forcing[0] - gain * x[0]), abs(forcing[1] - gain * x[1]))
            / (gain * max(abs(x[0]), abs(x[1]))))


def test_warm_harmonics_equal_cold_ones_along_a_creeping_operating_point() -> None:
    rotor = PRESETS[0]()
    previous_eq = previous = None
    for k in range(120):
        omega = 30.0 + 0.15 * k                       # spin-up: 0.5 % per step
        settings = tuple(math.radians(v) for v in (10.0 + 0.05 * k, 6.0 - 0.03 * k, 4.0))
        eq = pitt_peters.equilibrium(rotor, omega, 0.2, settings[0], previous_eq)
        warm = pitt_peters.steady_harmonics_revolution(
            rotor, omega, 0.2, *settings, eq, None if previous is None else previous.x,
            None if previous is None else previous.jacobian)
        cold = pitt_peters.steady_harmonics_revolution(rotor, omega, 0.2, *settings, eq)
        size = max(map(abs, cold.x))
        difference = max(abs(a - b) for a, b in zip(warm.x, cold.x))
        assert difference <= 10.0 * pitt_peters.HARMONIC_TOLERANCE * size, k
        assert _harmonic_residual(rotor, omega, 0.2, settings, eq, warm.x) < 1e-7
        previous_eq, previous = eq, warm


@pytest.fixture(scope="module")
def closed_loop_inputs() -> list[dict[str, float]]:
    """The propeller's inputs at every step of the first 1.6 s of the default system."""
    return _closed_loop_inputs(1.6)


def _closed_loop_inputs(stop_time: float) -> list[dict[str, float]]:
    """The propeller's inputs at every step of the default CCPP system run in process
    (spin-up, then the pitch step at 1 s)."""
    spec = load_system(systems.available()[systems.DEFAULT_SYSTEM]).with_changes(
        stop_time=stop_time)
    simulation = Simulation(spec, mode="in-process")
    model = simulation.components["propeller"].model
    recorded: list[dict[str, float]] = []
    step = model.step

    def recording_step(t: float, dt: float) -> None:
        recorded.append({name: getattr(model, name) for name in INPUT_NAMES})
        step(t, dt)

    model.step = recording_step
    with tempfile.TemporaryDirectory() as tmp:
        simulation.run(Path(tmp), progress=False)
    return recorded


def _outputs(model: Propeller) -> dict[str, float]:
    names = (*LOAD_NAMES, *(f"{n}_mean" for n in LOAD_NAMES), "v_induced_mean",
             "v_induced_cos", "v_induced_sin")
    return {name: getattr(model, name) for name in names}


def test_closed_loop_outputs_equal_cold_solves_at_the_same_inputs(closed_loop_inputs) -> None:
    """Over the default system's closed loop the warm-started model (stepped through the
    recorded inputs) gives, step by step, what a freshly initialised model gives."""
    inputs = closed_loop_inputs[:650]          # 1.3 s of 2 ms steps
    model = Propeller(rotor=0, pitch_input=0)
    model.initialize(0.0)
    warm, cold = [], []
    for k, values in enumerate(inputs):
        for name, value in values.items():
            setattr(model, name, value)
        model.step(k * 1e-3, 1e-3)
        if k % 13 == 0 or 1000 <= k < 1030:       # spin-up, settled, and the pitch step
            fresh = Propeller(rotor=0, pitch_input=0, **values)
            fresh.initialize(k * 1e-3)
            warm.append(_outputs(model))
            cold.append(_outputs(fresh))
    assert max(abs(v["v_induced_cos"]) for v in cold) > 0.1      # the cyclic did act
    harmonic_scale = max(math.hypot(v["v_induced_cos"], v["v_induced_sin"]) for v in cold)
    for name in cold[0]:
        scale = (harmonic_scale if name in ("v_induced_cos", "v_induced_sin")
                 else max(abs(v[name]) for v in cold))
        difference = max(abs(w[name] - c[name]) for w, c in zip(warm, cold))
        assert difference <= OUTPUT_TOLERANCE * scale, (name, difference / scale)



@pytest.mark.parametrize("jacobian", [(1e3, 0.0, 0.0, 1e3), (-5.0, 40.0, -40.0, -5.0)])
def test_a_misleading_warm_start_still_ends_on_the_steady_harmonics(jacobian) -> None:
    """A carried-over Jacobian that points the wrong way (as after a kink where sections stall)
    must not leave the solve unconverged: the quasi-Newton solve restarts from a fresh one, the
    compiled Newton solve computes its own; both end on the steady harmonics."""
    rotor = PRESETS[0]()
    omega, settings = 47.0, tuple(math.radians(v) for v in (20.0, 10.0, 0.0))
    eq = pitt_peters.equilibrium(rotor, omega, 0.0, settings[0])
    cold = pitt_peters.steady_harmonics_revolution(rotor, omega, 0.0, *settings, eq)
    guess = (3.0 * cold.x[0], -2.0 * cold.x[1])
    warm = pitt_peters.steady_harmonics_revolution(rotor, omega, 0.0, *settings, eq, guess,
                                                   jacobian)
    assert _harmonic_residual(rotor, omega, 0.0, settings, eq, warm.x) < 1e-7
    size = max(map(abs, cold.x))
    assert max(abs(a - b) for a, b in zip(warm.x, cold.x)) <= 10 * pitt_peters.HARMONIC_TOLERANCE * size

    def averaged(x):
        return revolution_loads(rotor, omega, 0.0, *settings, InflowState(eq.v_b, *x))

    generic = pitt_peters.steady_harmonics(rotor, 0.0, eq, averaged, guess, jacobian)
    assert _harmonic_residual(rotor, omega, 0.0, settings, eq, generic.x) < 1e-7
    assert max(abs(a - b) for a, b in zip(generic.x, warm.x)) <= (
        10 * pitt_peters.HARMONIC_TOLERANCE * size)


def test_newton_solve_agrees_with_the_quasi_newton_solve_along_the_closed_loop(
        closed_loop_inputs) -> None:
    """The per-step harmonic solve (Newton with the analytic Jacobian, one evaluation when the
    warm start is close) against the quasi-Newton solve it replaced (the generic
    steady_harmonics, Broyden updates over finite differences), both warm-started along the
    default system's closed loop (spin-up, the pitch step, steady running): the harmonic inflow
    and the averaged loads within the old solve's own tolerance, and the loads the Newton
    solve returns (moved along their derivatives) equal to a fresh revolution average at its
    inflow, to 1e-9."""
    rotor = PRESETS[0]()
    previous_eq = newton = broyden = None
    previous_omega = None
    worst_x = worst_loads = worst_fresh = 0.0
    harmonic_scale = load_scale = 0.0
    for k, values in enumerate(closed_loop_inputs):
        if k % 3:
            continue
        azimuth = loads.blade_azimuths(4, values["shaft_angle"])
        pitch = np.array([values[f"blade_pitch_{i}"] for i in (1, 2, 3, 4)])
        settings = loads.settings_from_blade_pitch(azimuth, pitch)
        omega = values["omega"]
        eq = pitt_peters.equilibrium(rotor, omega, 0.0, settings[0], previous_eq)
        previous_eq = eq
        if settings[1] == 0.0 and settings[2] == 0.0:
            newton = broyden = None
            previous_omega = omega
            continue
        start = [(None, None) if s is None else loads.harmonic_warm_start(s, previous_omega,
                                                                          omega)
                 for s in (newton, broyden)]
        newton = pitt_peters.steady_harmonics_revolution(rotor, omega, 0.0, *settings, eq,
                                                         *start[0])

        def averaged(x, omega=omega, settings=settings, eq=eq):
            return revolution_loads(rotor, omega, 0.0, *settings, InflowState(eq.v_b, *x))

        broyden = pitt_peters.steady_harmonics(rotor, 0.0, eq, averaged, *start[1])
        previous_omega = omega
        fresh = averaged(newton.x)
        new_loads, old_loads = (np.array([getattr(s.loads, n) for n in LOAD_NAMES[:6]])
                                for s in (newton, broyden))
        fresh_loads = np.array([getattr(fresh, n) for n in LOAD_NAMES[:6]])
        harmonic_scale = max(harmonic_scale, *map(abs, broyden.x))
        load_scale = max(load_scale, np.max(np.abs(old_loads)))
        worst_x = max(worst_x, *(abs(a - b) for a, b in zip(newton.x, broyden.x)))
        worst_loads = max(worst_loads, np.max(np.abs(new_loads - old_loads)))
        worst_fresh = max(worst_fresh, np.max(np.abs(new_loads - fresh_loads)))
    assert harmonic_scale > 0.1                 # the cyclic did act
    assert worst_x <= 10 * pitt_peters.HARMONIC_TOLERANCE * harmonic_scale
    assert worst_loads <= 10 * pitt_peters.HARMONIC_TOLERANCE * load_scale
    assert worst_fresh <= 1e-9 * load_scale
