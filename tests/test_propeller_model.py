"""The Propeller model in process: pitch inputs, dynamic inflow, parameters and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccpp_cosim.model import ModelError
from ccpp_cosim.propeller import loads, pitt_peters
from ccpp_cosim.propeller.model import (AZIMUTH_POINTS_RANGE, LOAD_NAMES, MAX_SUBSTEPS,
                                        STATIONS_RANGE, Propeller)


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


@pytest.mark.parametrize("values", [{"stations": 201}, {"stations": 10 ** 7}, {"stations": 19},
                                    {"azimuth_points": 260}, {"azimuth_points": 4}])
def test_discretisation_outside_its_bounded_range_is_one_line_naming_it(values: dict) -> None:
    """The step's cost grows with stations × azimuth points: beyond the stated range the
    parameter is refused at initialisation, in one line naming it and the range."""
    name, value = next(iter(values.items()))
    with pytest.raises(ModelError) as caught:
        started(**values)
    message = str(caught.value)
    assert name in message and str(value) in message and "\n" not in message
    low, high = {"stations": STATIONS_RANGE, "azimuth_points": AZIMUTH_POINTS_RANGE}[name]
    assert f"[{low}, {high}]" in message


def test_the_largest_discretisation_steps() -> None:
    model = started(omega=45.0, collective=15.0, cyclic1=5.0, stations=STATIONS_RANGE[1],
                    azimuth_points=AZIMUTH_POINTS_RANGE[1])
    coarse = started(omega=45.0, collective=15.0, cyclic1=5.0)
    model.omega = coarse.omega = 45.5
    model.step(0.0, 1e-3)
    coarse.step(0.0, 1e-3)
    assert model.thrust_mean == pytest.approx(coarse.thrust_mean, rel=1e-2)  # 0.5 %: 24 stations


def test_rpm_zero_and_negative_give_finite_outputs() -> None:
    for omega in (0.0, -40.0):
        for inflow_model in (0, 1):
            model = started(omega=omega, v_axial=1.0, collective=20.0, cyclic1=5.0,
                            inflow_model=inflow_model)
            model.step(0.0, 0.01)
            assert np.all(np.isfinite(outputs(model)))


class _PittPetersReference:
    """The dynamic inflow stepped by the public functions of pitt_peters and loads (what the
    model did before its step was compiled): the equilibrium at the collective, the mean state's
    exact lag, explicit Euler sub-steps of the harmonics driven by the averaged hub moments."""

    def __init__(self, rotor, omega: float, settings: tuple[float, float, float]) -> None:
        self.rotor = rotor
        inflow, _, self.eq, _ = loads.steady_solution(rotor, omega, 0.0, *settings)
        self.key = (omega, settings[0])
        self.state = (inflow.mean(rotor), inflow.v_cos, inflow.v_sin)

    def step(self, omega: float, settings: tuple[float, float, float], dt: float):
        rotor = self.rotor
        if (omega, settings[0]) != self.key:
            self.eq = pitt_peters.equilibrium(rotor, omega, 0.0, settings[0], self.eq)
            self.key = (omega, settings[0])
        n_sub = max(1, math.ceil(2.0 * pitt_peters.harmonic_rate(rotor, omega, 0.0, self.state)
                                 * dt))
        assert n_sub <= MAX_SUBSTEPS
        h = dt / n_sub
        inflow = pitt_peters.applied_inflow(self.eq, self.state)
        averaged = loads.averaged_with_inflow(rotor, omega, 0.0, *settings, inflow)
        for _ in range(n_sub):
            v0 = pitt_peters.advance_mean(rotor, omega, 0.0, self.state[0], self.eq, h)
            rates = pitt_peters.harmonic_derivatives(rotor, 0.0, self.state, averaged)
            self.state = (v0, self.state[1] + h * rates[0], self.state[2] + h * rates[1])
            inflow = pitt_peters.applied_inflow(self.eq, self.state)
            averaged = loads.averaged_with_inflow(rotor, omega, 0.0, *settings, inflow)
        return inflow, averaged


def test_compiled_dynamic_step_equals_the_public_pitt_peters_functions() -> None:
    """The model's compiled dynamic-inflow step against the same physics stepped through the
    public functions: spin-up, a collective step, cyclic turned by 90°, every 2 ms."""
    dt, settings_deg = 2e-3, (0.0, 0.0, 0.0)
    model = started(omega=5.0, inflow_model=1)
    reference = _PittPetersReference(model.rotor_geometry, 5.0, (0.0, 0.0, 0.0))
    for k in range(400):
        t = k * dt
        omega = min(45.0, 5.0 + 150.0 * t)
        settings_deg = (20.0 if t >= 0.2 else 0.0, 5.0 if 0.4 <= t < 0.6 else 0.0,
                        5.0 if t >= 0.6 else 0.0)
        model.omega, model.shaft_angle = omega, 45.0 * t
        model.collective, model.cyclic1, model.cyclic2 = settings_deg
        model.step(t, dt)
        settings = tuple(math.radians(s) for s in settings_deg)
        inflow, averaged = reference.step(omega, settings, dt)
        pitch = loads.blade_pitch_from_settings(loads.blade_azimuths(4, 45.0 * t), *settings)
        now = loads.instantaneous(model.rotor_geometry, omega, 0.0, 45.0 * t, pitch, inflow)
        for name in LOAD_NAMES:
            assert getattr(model, name) == getattr(now, name), (k, name)
            assert getattr(model, f"{name}_mean") == getattr(averaged, name), (k, name)
        assert (model.v_induced_mean, model.v_induced_cos, model.v_induced_sin) == (
            inflow.mean(model.rotor_geometry), inflow.v_cos, inflow.v_sin)
    assert abs(model.force_y_mean) > 1.0          # the cyclic acted
