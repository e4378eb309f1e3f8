"""Tests that killed survivors of the mutation runs of the propeller's compiled step
(ccpp_cosim/propeller/step_kernel.py, issue #19; docs/mutation.md)."""

from __future__ import annotations

import numpy as np
import pytest

from ccpp_cosim.propeller import step_kernel
from ccpp_cosim.propeller.model import LOAD_NAMES, MAX_SUBSTEPS, Propeller

INFLOW = ("v_induced_mean", "v_induced_cos", "v_induced_sin")


def started(**values: object) -> Propeller:
    model = Propeller(**values)
    model.initialize(0.0)
    return model


def state_of(model: Propeller, names: tuple[str, ...]) -> np.ndarray:
    return np.array([getattr(model, name) for name in names])


def means(model: Propeller) -> np.ndarray:
    return state_of(model, tuple(f"{name}_mean" for name in LOAD_NAMES))


def test_dynamic_inflow_started_on_the_steady_solution_stays_there() -> None:
    """The steady inflow is the Pitt–Peters model's equilibrium: a rotor started in dynamic
    inflow (its states set to the steady solution at initialisation) and held at its inputs
    stays on the steady model's inflow and loads; so does one whose step is long enough to set
    the states to the new steady solution (> MAX_SUBSTEPS sub-steps). A harmonic state started
    from the mean inflow (a wrong slot) survived the tests that start from zero pitch, where
    all three are zero."""
    settings = {"omega": 45.0, "collective": 15.0, "cyclic1": 4.0}
    dynamic = started(inflow_model=1, **settings)
    steady = started(**settings)
    assert steady.v_induced_cos > 0.1 * steady.v_induced_mean > 0.0   # the harmonic is there
    for k in range(20):
        dynamic.step(k * 2e-3, 2e-3)
    np.testing.assert_allclose(state_of(dynamic, INFLOW), state_of(steady, INFLOW), rtol=1e-9,
                               atol=1e-12)
    np.testing.assert_allclose(means(dynamic), means(steady), rtol=1e-9,
                               atol=1e-9 * steady.thrust_mean)

    moved = {"omega": 45.0, "collective": 20.0, "cyclic2": -5.0}
    steady_moved = started(**moved)
    for name, value in {**moved, "cyclic1": 0.0}.items():
        setattr(dynamic, name, value)
    dynamic.step(0.04, 10.0)                        # far beyond MAX_SUBSTEPS sub-steps
    assert MAX_SUBSTEPS < 1000
    for k in range(20):
        dynamic.step(10.04 + k * 2e-3, 2e-3)
    np.testing.assert_allclose(state_of(dynamic, INFLOW), state_of(steady_moved, INFLOW),
                               rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(means(dynamic), means(steady_moved), rtol=1e-9,
                               atol=1e-9 * steady_moved.thrust_mean)


def test_steady_inflow_is_solved_again_only_when_an_input_moves() -> None:
    """Held inputs reuse the last steady solution (the step's cache, what keeps a step cheap):
    no revolution average is evaluated again until an input moves. A cache check that never
    matched survived, as its results equal a fresh solve's."""
    model = started(omega=45.0, collective=15.0, cyclic1=4.0)
    state = model._arrays[6]                     # the step's state array (step_kernel layout)
    first = state[step_kernel.S_EVALUATIONS]
    assert first > 0
    held = means(model)
    for k in range(10):
        model.step(k * 1e-3, 1e-3)
        model.shaft_angle = 0.1 * (k + 1)            # the blades turn: not a steady input
    assert state[step_kernel.S_EVALUATIONS] == first
    assert np.array_equal(means(model), held)
    model.collective = 15.5
    model.step(0.01, 1e-3)
    assert state[step_kernel.S_EVALUATIONS] > first
    assert model.thrust_mean > held[0]



def test_without_cyclic_a_steady_solve_is_one_revolution_average() -> None:
    """An axisymmetric operating point has no inflow harmonics to solve for: its steady
    solution is the momentum balance and one revolution average (the shortcut taken only for
    cyclic2 = -1 rad survived: the harmonic solve finds the zero harmonics too, with more
    evaluations)."""
    model = started(omega=45.0, collective=15.0)
    state = model._arrays[6]
    assert state[step_kernel.S_EVALUATIONS] == 1
    assert (model.v_induced_cos, model.v_induced_sin) == (0.0, 0.0)
    model.cyclic1 = 4.0
    model.step(0.0, 1e-3)
    assert state[step_kernel.S_EVALUATIONS] > 2           # the harmonics' solve
    assert model.v_induced_cos > 0.0


@pytest.mark.parametrize("cyclic", [{"cyclic2": 5.0}, {"cyclic1": 4.0}])
def test_a_negative_cyclic_is_the_positive_one_turned_half_a_revolution(cyclic: dict) -> None:
    """Pitch θ(ψ) = θ0 + θ1c cos ψ + θ1s sin ψ with the cyclic negated is θ(ψ + π): the same
    rotor turned half a revolution. Thrust, torque and power are the same; the in-plane force,
    the hub moment and the inflow harmonics change sign. (The axisymmetric shortcut taken for
    cyclic1 = 0 and any cyclic2 <= 0 survived: it drops a negative cyclic2.)"""
    positive = started(omega=45.0, collective=15.0, **cyclic)
    negative = started(omega=45.0, collective=15.0, **{k: -v for k, v in cyclic.items()})
    scale = positive.thrust_mean
    for name in ("thrust", "torque", "power"):
        assert getattr(negative, f"{name}_mean") == pytest.approx(
            getattr(positive, f"{name}_mean"), rel=1e-9)
    for name in ("force_y", "force_z", "moment_y", "moment_z"):
        assert getattr(negative, f"{name}_mean") == pytest.approx(
            -getattr(positive, f"{name}_mean"), abs=1e-9 * scale)
    assert max(abs(positive.force_y_mean), abs(positive.force_z_mean)) > 0.03 * scale
    for name in ("v_induced_cos", "v_induced_sin"):
        assert getattr(negative, name) == pytest.approx(-getattr(positive, name), abs=1e-12)
