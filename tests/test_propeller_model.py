"""The Propeller model in process: pitch inputs, dynamic inflow, parameters and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccpp_cosim.model import ModelError
from ccpp_cosim.propeller import loads
from ccpp_cosim.propeller.model import LOAD_NAMES, Propeller


def started(**values: object) -> Propeller:
    model = Propeller(**values)
    model.initialize(0.0)
    return model


def outputs(model: Propeller) -> np.ndarray:
    return np.array([getattr(model, n) for n in LOAD_NAMES]
                    + [getattr(model, f"{n}_mean") for n in LOAD_NAMES])


def test_blade_pitch_inputs_match_settings_inputs() -> None:
    """Four blade angles from eq. (1) at the shaft angle carry the same information as the
    settings: the model estimates the settings back for the revolution averages."""
    shaft_angle, settings_deg = 0.9, (14.0, -6.0, 3.0)
    azimuth = loads.blade_azimuths(4, shaft_angle)
    pitch = loads.blade_pitch_from_settings(azimuth, *np.radians(settings_deg))
    by_settings = started(omega=45.0, shaft_angle=shaft_angle, collective=settings_deg[0],
                          cyclic1=settings_deg[1], cyclic2=settings_deg[2])
    by_blades = started(omega=45.0, shaft_angle=shaft_angle, pitch_input=0,
                        **{f"blade_pitch_{i + 1}": p for i, p in enumerate(pitch)})
    np.testing.assert_allclose(outputs(by_blades), outputs(by_settings), rtol=1e-9, atol=1e-12)
    assert by_blades.cyclic1_used == pytest.approx(-6.0)


def test_outputs_agree_with_the_load_functions() -> None:
    model = started(omega=45.0, v_axial=0.5, collective=18.0, cyclic2=4.0, shaft_angle=0.3)
    mean = loads.revolution_averaged(model.rotor_geometry, 45.0, 0.5, 18.0, 0.0, 4.0)
    assert model.thrust_mean == pytest.approx(mean.thrust, rel=1e-9)
    assert model.force_y_mean == pytest.approx(mean.force_y, rel=1e-9)
    assert model.power == pytest.approx(model.torque * 45.0, rel=1e-12)


def test_dynamic_inflow_lags_and_settles_on_the_steady_solution() -> None:
    """After a collective step the inflow needs time to build up: the thrust overshoots its
    final value, and the dynamic model then settles on the steady model's solution."""
    dynamic = started(omega=50.0, collective=10.0, inflow_model=1)
    steady = started(omega=50.0, collective=20.0, cyclic1=5.0)
    dynamic.collective, dynamic.cyclic1 = 20.0, 5.0
    dt, thrust, inflow = 0.005, [], []
    for k in range(400):
        dynamic.step(k * dt, dt)
        thrust.append(dynamic.thrust_mean)
        inflow.append(dynamic.v_induced_mean)
    assert thrust[0] > 1.05 * steady.thrust_mean
    assert np.all(np.diff(inflow) >= 0)
    assert dynamic.v_induced_mean == pytest.approx(steady.v_induced_mean, rel=1e-6)
    assert dynamic.v_induced_cos == pytest.approx(steady.v_induced_cos, rel=1e-4)
    np.testing.assert_allclose(outputs(dynamic), outputs(steady), rtol=1e-4,
                               atol=1e-6 * steady.thrust_mean)


def test_thesis_preset_runs_in_air() -> None:
    model = started(rotor=1, omega=5000 * math.pi / 30, collective=15.0)
    assert model.rotor_geometry.medium.density == pytest.approx(1.225)
    assert model.rotor_geometry.n_blades == 2
    assert 0.1 < model.thrust_mean < 5.0
    heavier = started(rotor=1, omega=5000 * math.pi / 30, collective=15.0, density=2.45)
    assert heavier.thrust_mean > 1.9 * model.thrust_mean


@pytest.mark.parametrize("name", ["omega", "v_axial", "shaft_angle", "collective",
                                  "blade_pitch_3"])
@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_non_finite_inputs_are_refused(name: str, bad: float) -> None:
    model = started(omega=40.0, collective=10.0, pitch_input=0 if "blade" in name else 1)
    setattr(model, name, bad)
    with pytest.raises(ModelError, match=name):
        model.step(0.0, 1e-3)


@pytest.mark.parametrize("values", [
    {"rotor": 2, "radius": 0.0}, {"rotor": 2, "radius": -0.2}, {"rotor": 2, "chord": 0.0},
    {"rotor": 2, "hub_radius": 0.2}, {"rotor": 2, "hub_radius": 0.125}, {"stations": 12},
    {"azimuth_points": 6}, {"inflow_model": 3}, {"pitch_input": 2}, {"rotor": 7},
    {"density": -1.0}, {"viscosity": float("nan")}, {"rotor": 2, "n_blades": 6, "pitch_input": 0},
])
def test_bad_parameters_are_refused(values: dict) -> None:
    with pytest.raises(ModelError):
        started(**values)


def test_rpm_zero_and_negative_give_finite_outputs() -> None:
    for omega in (0.0, -40.0):
        for inflow_model in (0, 1):
            model = started(omega=omega, v_axial=1.0, collective=20.0, cyclic1=5.0,
                            inflow_model=inflow_model)
            model.step(0.0, 0.01)
            assert np.all(np.isfinite(outputs(model)))
