"""The speed-ups of the linkage, propeller and controller give what recomputing gives.

The compiled kernels must repeat the plain-Python formulas they replace operation for
operation, and every cached output must equal a fresh computation from the model's inputs and
state at every step — over random input sequences that repeat inputs (cache hits) and change
them (misses).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccpp_cosim.controller.pitch_loop import PitchLoop, PitchSettings, target_displacements
from ccpp_cosim.linkage import kinematics, polynomial
from ccpp_cosim.linkage.actuator import INCH_PER_PULSE
from ccpp_cosim.linkage.blades import blade_pitches
from ccpp_cosim.linkage.feedback import displacement_from_voltage, pot_voltage, quantise
from ccpp_cosim.linkage.model import SwashPlateLinkage
from ccpp_cosim.linkage.settings import settings_from_normalised
from ccpp_cosim.model import ModelError
from ccpp_cosim.propeller import loads as propeller_loads
from ccpp_cosim.propeller import pitt_peters
from ccpp_cosim.propeller.elements import revolution_loads
from ccpp_cosim.propeller.inflow import InflowState
from ccpp_cosim.propeller.model import LOAD_NAMES, Propeller

DT = 1e-3


def test_compiled_polynomials_repeat_eq_11_to_13_bit_for_bit() -> None:
    coefficients, exponents = polynomial.term_arrays()
    values, rows = np.empty(3), np.empty((3, 3))
    rng = np.random.default_rng(11)
    for a, b, c in rng.uniform(-1.5, 1.5, (500, 3)):
        polynomial.values_into(a, b, c, coefficients, exponents, values)
        polynomial.jacobian_into(a, b, c, coefficients, exponents, rows)
        assert tuple(values) == polynomial.displacement_values(a, b, c)
        assert [tuple(row) for row in rows] == polynomial.jacobian_rows(a, b, c)


def test_compiled_solve_finds_roots_of_the_python_polynomials() -> None:
    rng = np.random.default_rng(12)
    for settings in rng.uniform((-29, -20, -20), (29, 20, 20), (200, 3)):
        target = kinematics.inverse(*settings)
        guess = None if rng.random() < 0.5 else rng.uniform(-1.0, 1.0, 3)
        abc = kinematics.solve_normalised(target, guess)
        residual = np.subtract(polynomial.displacement_values(*abc), target)
        assert np.max(np.abs(residual)) < kinematics.RESIDUAL_TOL_IN
        np.testing.assert_allclose(settings_from_normalised(*abc), settings, atol=1e-8)


@pytest.mark.parametrize("manual", [True, False])
def test_linkage_outputs_equal_a_fresh_recompute_every_step(manual: bool) -> None:
    rng = np.random.default_rng(13 + manual)
    model = SwashPlateLinkage(manual=manual)
    model.initialize(0.0)
    for k in range(1500):
        if k % 150 == 0:               # new commands; in between the same ones (cache hits)
            if manual:
                for j in (1, 2, 3):
                    setattr(model, f"pulse_rate_{j}", float(rng.uniform(0.0, 3000.0)))
                    setattr(model, f"direction_{j}", int(rng.integers(-1, 2)))
            else:
                (model.collective_cmd, model.cyclic1_cmd,
                 model.cyclic2_cmd) = rng.uniform((-29, -20, -20), (29, 20, 20))
        if k % 300 > 200:              # the actuators hold still for a while
            for j in (1, 2, 3):
                setattr(model, f"direction_{j}", 0)
        model.shaft_angle = 47.1 * k * DT
        model.step(k * DT, DT)
        pulses = [model.pulses_1, model.pulses_2, model.pulses_3]
        displacements = [p * INCH_PER_PULSE for p in pulses]     # eq. 14
        assert [model.L_1, model.L_2, model.L_3] == displacements
        voltages = [quantise(pot_voltage(x)) for x in displacements]
        assert [model.V_pot_1, model.V_pot_2, model.V_pot_3] == voltages
        reached = settings_from_normalised(*kinematics.solve_normalised(displacements))
        np.testing.assert_allclose((model.collective, model.cyclic1, model.cyclic2), reached,
                                   atol=1e-9)
        measured = settings_from_normalised(*kinematics.solve_normalised(
            [displacement_from_voltage(v) for v in voltages]))
        np.testing.assert_allclose(
            (model.collective_meas, model.cyclic1_meas, model.cyclic2_meas), measured, atol=1e-9)
        pitches = blade_pitches(*(math.radians(s) for s in
                                  (model.collective, model.cyclic1, model.cyclic2)),
                                model.shaft_angle)
        assert [model.blade_pitch_1, model.blade_pitch_2, model.blade_pitch_3,
                model.blade_pitch_4] == pitches


class _SteadyReference:
    """The steady inflow and averaged loads by the public functions (the equilibrium, the
    revolution average, the harmonic solve), warm-started along the same chain as the model."""

    def __init__(self) -> None:
        self.key = None
        self.eq = None
        self.harmonics = None
        self.result = None

    def solve(self, rotor, omega, v_axial, settings):
        key = (omega, v_axial, *settings)
        if key == self.key:
            return self.result
        collective, cyclic1, cyclic2 = settings
        eq = pitt_peters.equilibrium(rotor, omega, v_axial, collective, self.eq)
        if cyclic1 == 0.0 and cyclic2 == 0.0:
            inflow = InflowState(eq.v_b)
            averaged = revolution_loads(rotor, omega, v_axial, collective, 0.0, 0.0, inflow)
            self.harmonics = None
        else:
            guess = jacobian = None
            if self.harmonics is not None:
                guess, jacobian = propeller_loads.harmonic_warm_start(self.harmonics,
                                                                      self.key[0], omega)
            self.harmonics = pitt_peters.steady_harmonics_revolution(
                rotor, omega, v_axial, collective, cyclic1, cyclic2, eq, guess, jacobian)
            inflow = InflowState(eq.v_b, *self.harmonics.x)
            averaged = self.harmonics.loads
        self.key, self.eq, self.result = key, eq, (inflow, averaged)
        return self.result


@pytest.mark.parametrize("pitch_input", [0, 1])
def test_propeller_outputs_equal_the_public_load_functions_bit_for_bit(pitch_input: int) -> None:
    rng = np.random.default_rng(14 + pitch_input)
    model = Propeller(omega=40.0, pitch_input=pitch_input, collective=5.0)
    model.initialize(0.0)
    rotor = model.rotor_geometry
    reference = _SteadyReference()
    reference.solve(rotor, 40.0, 0.0, (math.radians(5.0), 0.0, 0.0))
    omega, angle, settings_deg = 40.0, 0.0, (5.0, 0.0, 0.0)
    for k in range(300):
        if k % 40 == 0:
            settings_deg = (float(rng.uniform(-29, 29)), *(float(v) if rng.random() < 0.7
                                                           else 0.0
                                                           for v in rng.uniform(-20, 20, 2)))
        if k % 7:                      # speed held for some steps: the cache's hits
            omega = float(rng.uniform(-50.0, 60.0)) if k % 50 == 1 else omega * (1 + 1e-4)
        angle += omega * DT
        model.omega, model.shaft_angle = omega, angle
        azimuth = propeller_loads.blade_azimuths(rotor.n_blades, angle)
        if pitch_input == 0:
            pitch = propeller_loads.blade_pitch_from_settings(
                azimuth, *(math.radians(s) for s in settings_deg))
            for i, value in enumerate(pitch, start=1):
                setattr(model, f"blade_pitch_{i}", float(value))
            pitch = np.array([getattr(model, f"blade_pitch_{i}") for i in (1, 2, 3, 4)])
            settings = propeller_loads.settings_from_blade_pitch(azimuth, pitch)
        else:
            model.collective, model.cyclic1, model.cyclic2 = settings_deg
            settings = tuple(math.radians(s) for s in settings_deg)
            pitch = propeller_loads.blade_pitch_from_settings(azimuth, *settings)
        model.step(k * DT, DT)
        inflow, averaged = reference.solve(rotor, omega, 0.0, settings)
        now = propeller_loads.instantaneous(rotor, omega, 0.0, angle, pitch, inflow)
        for name in LOAD_NAMES:
            assert getattr(model, name) == getattr(now, name), (k, name)
            assert getattr(model, f"{name}_mean") == getattr(averaged, name), (k, name)
        assert model.v_induced_mean == inflow.mean(rotor)
        assert (model.v_induced_cos, model.v_induced_sin) == (inflow.v_cos, inflow.v_sin)
        assert (model.collective_used, model.cyclic1_used, model.cyclic2_used) == tuple(
            math.degrees(s) for s in settings)


def test_pitch_loop_cached_targets_equal_the_inverse_kinematics() -> None:
    rng = np.random.default_rng(15)
    loop = PitchLoop(PitchSettings())
    settings = (0.0, 0.0, 0.0)
    for k in range(400):
        if k % 25 == 0:
            settings = tuple(float(v) for v in rng.uniform((-29, -20, -20), (29, 20, 20)))
        pots = tuple(float(v) for v in rng.uniform(4.0, 6.0, 3))
        command = loop.sample(settings, pots)
        assert command.targets == tuple(float(t) for t in target_displacements(*settings))
    with pytest.raises(ModelError, match="collective_cmd"):
        loop.sample((40.0, 0.0, 0.0), pots)
    with pytest.raises(ModelError, match="collective_cmd"):   # the bad command is not cached
        loop.sample((40.0, 0.0, 0.0), pots)


def test_opt_in_resolve_tolerance_reuses_the_solution_within_its_error_bound() -> None:
    """Hover at fixed pitch: momentum/blade-element thrust goes as ω² (Reynolds effects aside), so
    a solution reused from ω_s for the speed ω is off by 1 − (ω_s/ω)² ≈ 2·Δω/ω ≤ 2·tolerance."""
    tolerance = 1e-3
    exact, reused = (Propeller(omega=45.0, collective=20.0, resolve_tolerance=value)
                     for value in (0.0, tolerance))
    for model in (exact, reused):
        model.initialize(0.0)
    repeats = 0
    previous = reused.thrust_mean
    for k in range(400):
        omega = 45.0 * (1.0 + 0.01 * math.sin(0.01 * k))
        for model in (exact, reused):
            model.omega, model.shaft_angle = omega, 45.0 * k * DT
            model.step(k * DT, DT)
        repeats += reused.thrust_mean == previous
        previous = reused.thrust_mean
        error = abs(reused.thrust_mean / exact.thrust_mean - 1.0)
        assert error <= 2.5 * tolerance
        assert abs(reused.torque / exact.torque - 1.0) <= 2.5 * tolerance
    assert repeats > 300                # the solution was reused on most steps
    with pytest.raises(ModelError, match="resolve_tolerance"):
        Propeller(resolve_tolerance=-1.0).initialize(0.0)
