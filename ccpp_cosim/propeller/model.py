"""The propeller as a co-simulation model: blade-element loads at the shaft's speed and angle.

Inputs: ``omega`` shaft speed [rad/s], ``shaft_angle`` [rad] (azimuth of blade 1 from +y),
``v_axial`` advance speed [m/s], ``blade_pitch_1..4`` [rad] (used when ``pitch_input`` = 0, e.g.
from the linkage FMU), ``collective``, ``cyclic1``, ``cyclic2`` [deg] (eq. 1; used when
``pitch_input`` = 1).

Outputs (hull axes of :mod:`ccpp_cosim.propeller.geometry`): ``thrust``, ``force_y``,
``force_z`` [N], ``torque`` [N.m] (the motor's load, positive opposing positive rotation),
``moment_y``, ``moment_z`` [N.m], ``power`` [W] = torque·omega, for the blades where they are
now; the same with ``_mean`` averaged over a revolution; the inflow ``v_induced_mean``,
``v_induced_cos``, ``v_induced_sin`` [m/s]; the settings the averages use ``collective_used``,
``cyclic1_used``, ``cyclic2_used`` [deg] (estimated from the blade pitches when
``pitch_input`` = 0: exact for eq. 1 with three or more blades).

Parameters: ``rotor`` preset (0 underwater CCPP, 1 thesis bench, 2 custom from ``n_blades``,
``radius``, ``hub_radius``, ``chord``, ``washout``, ``pitch_ref_station``), ``airfoil``
(0 the preset's, 1 thesis NACA 0009, 2 symmetric NACA 0009), ``density`` [kg/m3],
``viscosity`` [Pa.s], ``speed_of_sound`` [m/s] (0: the preset's medium), ``stations``,
``azimuth_points``, ``tip_loss``, ``inflow_model`` (0 steady, 1 dynamic Pitt–Peters),
``pitch_input``, ``resolve_tolerance`` (opt-in reuse of the steady solution, below).

Speed. The steady inflow and the revolution averages are re-solved whenever omega, v_axial or
the settings change at all (exact; in a closed loop the speed creeps every step, so that is every
step, and it is most of the step's cost). ``resolve_tolerance`` > 0 reuses the last solution while omega and v_axial stay
within that fraction of the tip-plus-advance speed |ω|R + |V| and the settings within that many
radians of the inputs it was solved for; the instantaneous loads still follow the current speed,
angle and pitch in that inflow. It changes results (by about the tolerance, relatively) and is
off by default.

Dynamic inflow (:mod:`pitt_peters`): the mean state lags the momentum solution exactly; the two
harmonic states are driven by the revolution-averaged hub moments (a disc model: it carries the
inflow lag after speed and pitch changes, not the blade-passage ripple) and integrated by
explicit Euler sub-steps no longer than half their fastest time constant; a communication step
longer than 100 such sub-steps sets the inflow to its steady state, which it has reached by then.
"""

from __future__ import annotations

import math

import numpy as np

from ccpp_cosim.model import Model, ModelError, boolean, integer, real
from ccpp_cosim.propeller import loads as propeller_loads
from ccpp_cosim.propeller import pitt_peters
from ccpp_cosim.propeller.airfoil import (neuralfoil_naca0009, symmetric_naca0009,
                                          thesis_naca0009)
from ccpp_cosim.propeller.elements import Loads, summed_loads
from ccpp_cosim.propeller.geometry import PRESETS, Rotor
from ccpp_cosim.propeller.inflow import InflowState
from ccpp_cosim.propeller.medium import Medium

LOAD_NAMES = ("thrust", "force_y", "force_z", "torque", "moment_y", "moment_z", "power")
MAX_PITCH_INPUTS = 4
MAX_SUBSTEPS = 100
_LOAD_UNITS = {"thrust": "N", "force_y": "N", "force_z": "N", "torque": "N.m",
               "moment_y": "N.m", "moment_z": "N.m", "power": "W"}
_LOAD_TEXT = {"thrust": "axial thrust, positive forward", "force_y": "side force along +y",
              "force_z": "side force along +z",
              "torque": "shaft load torque, positive opposing positive rotation",
              "moment_y": "hub moment about +y", "moment_z": "hub moment about +z",
              "power": "shaft power absorbed, torque*omega"}


def _load_outputs() -> tuple:
    now = tuple(real(n, "output", 0.0, _LOAD_UNITS[n], f"{_LOAD_TEXT[n]}, at this shaft angle")
                for n in LOAD_NAMES)
    mean = tuple(real(f"{n}_mean", "output", 0.0, _LOAD_UNITS[n],
                      f"{_LOAD_TEXT[n]}, revolution average") for n in LOAD_NAMES)
    return now + mean


class Propeller(Model):
    """Blade-element CCPP propeller: thrust, side forces, torque and hub moments under cyclic
    pitch, with momentum/tip-loss and Pitt–Peters inflow (see the module docstring)."""

    variables = (
        real("omega", "input", 0.0, "rad/s", "shaft speed, positive right-handed about +x"),
        real("shaft_angle", "input", 0.0, "rad", "azimuth of blade 1, from +y towards +z"),
        real("v_axial", "input", 0.0, "m/s", "advance speed of the propeller through the fluid"),
        *(real(f"blade_pitch_{i}", "input", 0.0, "rad",
               f"pitch of blade {i} at the reference station (pitch_input = 0)")
          for i in range(1, MAX_PITCH_INPUTS + 1)),
        real("collective", "input", 0.0, "deg", "collective pitch, eq. 1 (pitch_input = 1)"),
        real("cyclic1", "input", 0.0, "deg", "cyclic pitch 1, excess at +y (pitch_input = 1)"),
        real("cyclic2", "input", 0.0, "deg", "cyclic pitch 2, excess at +z (pitch_input = 1)"),
        *_load_outputs(),
        real("v_induced_mean", "output", 0.0, "m/s", "mean induced velocity over the disc"),
        real("v_induced_cos", "output", 0.0, "m/s", "cos(psi) harmonic of the induced velocity"),
        real("v_induced_sin", "output", 0.0, "m/s", "sin(psi) harmonic of the induced velocity"),
        real("collective_used", "output", 0.0, "deg", "collective of the averaged loads"),
        real("cyclic1_used", "output", 0.0, "deg", "cyclic 1 of the averaged loads"),
        real("cyclic2_used", "output", 0.0, "deg", "cyclic 2 of the averaged loads"),
        integer("rotor", "parameter", 0, "preset: 0 underwater CCPP, 1 thesis bench, 2 custom"),
        integer("airfoil", "parameter", 0,
                "section: 0 the preset's, 1 thesis NACA 0009 (CLmin 0), 2 symmetric NACA 0009, "
                "3 NACA 0009 NeuralFoil table (Re-dependent, stall)"),
        real("density", "parameter", 0.0, "kg/m3", "fluid density (0: the preset's medium)"),
        real("viscosity", "parameter", 0.0, "Pa.s", "dynamic viscosity (0: the preset's)"),
        real("speed_of_sound", "parameter", 0.0, "m/s", "speed of sound (0: the preset's)"),
        integer("n_blades", "parameter", 4, "number of blades (rotor = 2)"),
        real("radius", "parameter", 0.125, "m", "tip radius (rotor = 2)"),
        real("hub_radius", "parameter", 0.045, "m", "blade root radius (rotor = 2)"),
        real("chord", "parameter", 0.04, "m", "constant chord (rotor = 2)"),
        real("washout", "parameter", 0.0, "deg", "root-to-tip twist decrease, linear (rotor = 2)"),
        real("pitch_ref_station", "parameter", 0.7, "1", "r/R of the blade pitch (rotor = 2)"),
        integer("stations", "parameter", 24, "radial blade elements per blade (>= 20)"),
        integer("azimuth_points", "parameter", 16, "azimuth points of the revolution average "
                "(multiple of 4)"),
        boolean("tip_loss", "parameter", True, "Prandtl tip loss"),
        real("rake", "parameter", 0.0, "deg", "blade rake angle, positive aft (the presets: 0)"),
        integer("inflow_model", "parameter", 0, "inflow: 0 steady, 1 dynamic Pitt-Peters"),
        integer("pitch_input", "parameter", 1,
                "0: blade_pitch_1..N inputs, 1: collective/cyclic1/cyclic2 inputs"),
        real("resolve_tolerance", "parameter", 0.0, "1",
             "steady inflow re-solved only when omega or v_axial moved by more than this fraction "
             "of the tip-plus-advance speed, or a setting by more than this [rad], since the "
             "last solve (0: on any change, exact)"),
    )
    default_step = 1e-3
    default_stop_time = 2.0

    # ---- set-up -------------------------------------------------------------------------

    def _choice(self, name: str, allowed: range) -> int:
        value = getattr(self, name)
        if value not in allowed:
            raise ModelError(f"{name} = {value!r} must be one of {list(allowed)}")
        return value

    def build_rotor(self) -> Rotor:
        """The rotor the parameters describe (ModelError on bad values)."""
        preset = self._choice("rotor", range(3))
        airfoil_choice = self._choice("airfoil", range(4))
        base = PRESETS[0 if preset == 2 else preset]()
        if preset == 2:
            self.require_finite(["washout"])
            base = base.with_changes(
                name="custom", n_blades=self.n_blades, radius=self.radius,
                hub_radius=self.hub_radius, chord=self.chord,
                twist=((0.0, math.radians(self.washout)), (1.0, 0.0)),
                pitch_ref_station=self.pitch_ref_station)
        airfoil = {0: lambda: base.airfoil, 1: thesis_naca0009, 2: symmetric_naca0009,
                   3: neuralfoil_naca0009}[airfoil_choice]()
        medium = base.medium
        overrides = {}
        for name in ("density", "viscosity", "speed_of_sound"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ModelError(f"{name} = {value!r} must be positive (or 0 for the preset's)")
            overrides[name] = value if value > 0 else getattr(medium, name)
        if any(getattr(self, n) > 0 for n in overrides):
            medium = Medium(f"{medium.name} (modified)", **overrides)
        self.require_finite(["rake"])
        return base.with_changes(airfoil=airfoil, medium=medium, n_stations=self.stations,
                                 n_azimuth=self.azimuth_points, tip_loss=self.tip_loss,
                                 rake=math.radians(self.rake))

    def initialize(self, start_time: float) -> None:
        self.require_non_negative("resolve_tolerance")
        self._inflow_model = self._choice("inflow_model", range(2))
        self._pitch_input = self._choice("pitch_input", range(2))
        self.rotor_geometry = self.build_rotor()
        if self._pitch_input == 0 and self.rotor_geometry.n_blades > MAX_PITCH_INPUTS:
            raise ModelError(f"pitch_input = 0 needs n_blades <= {MAX_PITCH_INPUTS}, the rotor "
                             f"has {self.rotor_geometry.n_blades}")
        self._steady_key: tuple | None = None
        self._steady: tuple[InflowState, Loads] | None = None
        self._eq_key: tuple | None = None
        self._eq: pitt_peters.Equilibrium | None = None
        self._harmonics: pitt_peters.HarmonicSolution | None = None
        n_blades = self.rotor_geometry.n_blades
        # blade_azimuths(n_blades, shaft_angle) is shaft_angle + these offsets [rad].
        self._azimuth_offsets = propeller_loads.blade_azimuths(n_blades, 0.0)
        self._pitch_names = tuple(f"blade_pitch_{i + 1}" for i in range(n_blades))
        self._inflow_mean: tuple[InflowState | None, float] = (None, 0.0)
        self.require_finite_inputs()
        pitch, settings = self._pitch_and_settings()
        inflow, averaged = self._steady_solution(settings)
        self._state = (inflow.mean(self.rotor_geometry), inflow.v_cos, inflow.v_sin)
        self._update_outputs(pitch, settings, inflow, averaged)

    # ---- per step -----------------------------------------------------------------------

    def _pitch_and_settings(self) -> tuple[np.ndarray, tuple[float, float, float]]:
        """Blade pitches [rad] and (collective, cyclic1, cyclic2) [rad] from the inputs."""
        azimuth = self.shaft_angle + self._azimuth_offsets
        self._azimuth = azimuth
        if self._pitch_input == 0:
            pitch = np.array([getattr(self, name) for name in self._pitch_names])
            return pitch, propeller_loads.settings_from_blade_pitch(azimuth, pitch)
        settings = (math.radians(self.collective), math.radians(self.cyclic1),
                    math.radians(self.cyclic2))
        return propeller_loads.blade_pitch_from_settings(azimuth, *settings), settings

    def _steady_solution(self, settings: tuple[float, float, float]) -> tuple[InflowState, Loads]:
        """Steady inflow and averaged loads, recomputed only when the inputs change, and
        warm-started from the previous harmonic solution."""
        key = (self.omega, self.v_axial, *settings)
        if (key != self._steady_key or self._steady is None) and not self._close_to_solved(key):
            inflow, averaged, eq, self._harmonics = propeller_loads.steady_solution(
                self.rotor_geometry, self.omega, self.v_axial, *settings,
                previous=self._harmonics, previous_equilibrium=self._eq,
                previous_omega=None if self._steady_key is None else self._steady_key[0])
            self._steady_key, self._steady = key, (inflow, averaged)
            self._eq_key, self._eq = key[:3], eq
            # inflow.mean(rotor) is area_mean of eq.v_b, which the equilibrium holds already.
            self._inflow_mean = (inflow, eq.v_mean)
        return self._steady

    def _close_to_solved(self, key: tuple) -> bool:
        """With ``resolve_tolerance`` > 0: True if the inputs ``key`` (omega, v_axial, settings)
        are within the tolerance of those of the last steady solve (its solution is reused)."""
        tolerance = self.resolve_tolerance
        if tolerance == 0.0 or self._steady_key is None:
            return False
        omega, v_axial, *settings = self._steady_key
        speed = abs(omega) * self.rotor_geometry.radius + abs(v_axial)
        moved = max(abs(key[0] - omega) * self.rotor_geometry.radius, abs(key[1] - v_axial))
        return (moved <= tolerance * speed
                and all(abs(a - b) <= tolerance for a, b in zip(key[2:], settings)))

    def _equilibrium(self, collective: float) -> pitt_peters.Equilibrium:
        key = (self.omega, self.v_axial, collective)
        if key != self._eq_key or self._eq is None:
            self._eq = pitt_peters.equilibrium(self.rotor_geometry, self.omega, self.v_axial,
                                               collective, self._eq)
            self._eq_key = key
        return self._eq

    def _advance_dynamic_inflow(self, settings: tuple[float, float, float],
                                dt: float) -> tuple[InflowState, Loads]:
        """Integrate the Pitt–Peters states over ``dt``; the inflow and averaged loads after."""
        rotor = self.rotor_geometry
        eq = self._equilibrium(settings[0])
        rate = pitt_peters.harmonic_rate(rotor, self.omega, self.v_axial, self._state)
        n_sub = max(1, math.ceil(2.0 * rate * dt))
        if n_sub > MAX_SUBSTEPS:
            inflow, averaged = self._steady_solution(settings)
            self._state = (inflow.mean(rotor), inflow.v_cos, inflow.v_sin)
            return inflow, averaged
        h = dt / n_sub
        averaged = self._averaged(settings, pitt_peters.applied_inflow(eq, self._state))
        for _ in range(n_sub):
            v0 = pitt_peters.advance_mean(rotor, self.omega, self.v_axial, self._state[0], eq, h)
            rate_cos, rate_sin = pitt_peters.harmonic_derivatives(rotor, self.v_axial,
                                                                  self._state, averaged)
            self._state = (v0, self._state[1] + h * rate_cos, self._state[2] + h * rate_sin)
            inflow = pitt_peters.applied_inflow(eq, self._state)
            averaged = self._averaged(settings, inflow)
        return inflow, averaged

    def _averaged(self, settings: tuple[float, float, float], inflow: InflowState) -> Loads:
        return propeller_loads.averaged_with_inflow(self.rotor_geometry, self.omega,
                                                    self.v_axial, *settings, inflow)

    def step(self, t: float, dt: float) -> None:
        self.require_finite_inputs()
        pitch, settings = self._pitch_and_settings()
        if self._inflow_model == 0:
            inflow, averaged = self._steady_solution(settings)
        else:
            inflow, averaged = self._advance_dynamic_inflow(settings, dt)
        self._update_outputs(pitch, settings, inflow, averaged)

    def _update_outputs(self, pitch: np.ndarray, settings: tuple[float, float, float],
                        inflow: InflowState, averaged: Loads) -> None:
        rotor = self.rotor_geometry
        # loads.instantaneous without its argument checks: the inputs were checked above.
        now = summed_loads(rotor, self.omega, self.v_axial, self._azimuth, pitch, inflow, 1.0)
        (self.thrust, self.force_y, self.force_z, self.torque, self.moment_y, self.moment_z,
         self.power) = (now.thrust, now.force_y, now.force_z, now.torque, now.moment_y,
                        now.moment_z, now.power)
        (self.thrust_mean, self.force_y_mean, self.force_z_mean, self.torque_mean,
         self.moment_y_mean, self.moment_z_mean, self.power_mean) = (
            averaged.thrust, averaged.force_y, averaged.force_z, averaged.torque,
            averaged.moment_y, averaged.moment_z, averaged.power)
        if self._inflow_mean[0] is not inflow:       # the same field while the inputs hold
            self._inflow_mean = (inflow, inflow.mean(rotor))
        self.v_induced_mean = self._inflow_mean[1]
        self.v_induced_cos = inflow.v_cos
        self.v_induced_sin = inflow.v_sin
        self.collective_used, self.cyclic1_used, self.cyclic2_used = (math.degrees(s)
                                                                      for s in settings)

