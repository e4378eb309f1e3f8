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

Speed. A step is one compiled call (:mod:`step_kernel`) on arrays allocated at initialisation;
the outputs are copied to the attributes in one dictionary update. The steady inflow and the
revolution averages are re-solved whenever omega, v_axial or the settings change at all (exact;
in a closed loop the speed creeps every step, so that is every step, and it is most of the
step's cost): the station roots warm-started from the last ones, the harmonics by Newton's method
with the analytic Jacobian, one evaluation of the revolution average (with its derivatives) when
the warm start is close (fmus/propeller/README.md, "Speed"). ``resolve_tolerance`` > 0 reuses
the last solution while omega and v_axial stay within that fraction of the tip-plus-advance
speed |ω|R + |V| and the settings within that many radians of the inputs it was solved for; the
instantaneous loads still follow the current speed, angle and pitch in that inflow. It changes
results (by about the tolerance, relatively) and is off by default. ``stations`` and
``azimuth_points`` are bounded (``STATIONS_RANGE``, ``AZIMUTH_POINTS_RANGE``) so that a step
costs milliseconds at most.

Dynamic inflow (:mod:`pitt_peters`): the mean state lags the momentum solution exactly; the two
harmonic states are driven by the revolution-averaged hub moments (a disc model: it carries the
inflow lag after speed and pitch changes, not the blade-passage ripple) and integrated by
explicit Euler sub-steps no longer than half their fastest time constant; a communication step
longer than 100 such sub-steps sets the inflow to its steady state, which it has reached by then.
"""

from __future__ import annotations

import math

import numpy as np

from ccpp_cosim.model import (FastInterface, Model, ModelError, boolean, integer, real,
                              values_getter)
from ccpp_cosim.propeller import loads as propeller_loads
from ccpp_cosim.propeller import step_kernel
from ccpp_cosim.propeller.airfoil import (neuralfoil_naca0009, symmetric_naca0009,
                                          thesis_naca0009)
from ccpp_cosim.propeller.geometry import PRESETS, Rotor
from ccpp_cosim.propeller.medium import Medium
from ccpp_cosim.propeller.step_kernel import LOAD_NAMES, MAX_SUBSTEPS  # noqa: F401 (public)

MAX_PITCH_INPUTS = 4
#: Radial elements per blade and azimuth points of the revolution average the model accepts:
#: the step's cost grows with their product (about 40 ns per section and evaluation, a few
#: evaluations per step), so the bounds keep a step within milliseconds.
STATIONS_RANGE = (20, 200)
AZIMUTH_POINTS_RANGE = (8, 256)
INPUT_NAMES = ("omega", "shaft_angle", "v_axial", "blade_pitch_1", "blade_pitch_2",
               "blade_pitch_3", "blade_pitch_4", "collective", "cyclic1", "cyclic2")
_INPUTS = values_getter(INPUT_NAMES)
SETTING_NAMES = ("collective", "cyclic1", "cyclic2")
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
        integer("stations", "parameter", 24, "radial blade elements per blade (20 to 200)"),
        integer("azimuth_points", "parameter", 16, "azimuth points of the revolution average "
                "(multiple of 4, 8 to 256)"),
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
        self.require_range("stations", *STATIONS_RANGE)
        self.require_range("azimuth_points", *AZIMUTH_POINTS_RANGE)
        self._inflow_model = self._choice("inflow_model", range(2))
        self._pitch_input = self._choice("pitch_input", range(2))
        self.rotor_geometry = rotor = self.build_rotor()
        if self._pitch_input == 0 and rotor.n_blades > MAX_PITCH_INPUTS:
            raise ModelError(f"pitch_input = 0 needs n_blades <= {MAX_PITCH_INPUTS}, the rotor "
                             f"has {rotor.n_blades}")
        state, stations, blades, self._out = step_kernel.new_state(rotor.n_stations,
                                                                   rotor.n_blades)
        # blade_azimuths(n_blades, shaft_angle) is shaft_angle + these offsets [rad].
        offsets = propeller_loads.blade_azimuths(rotor.n_blades, 0.0)
        self._u = np.zeros(len(INPUT_NAMES))
        self._arrays = (rotor.kernel_constants, rotor.station_table, rotor.azimuth_grid,
                        rotor.airfoil_params, rotor.rake_factors, offsets, state, stations,
                        blades, self._out)
        self._advance(0.0, True)

    def step(self, t: float, dt: float) -> None:
        self._advance(dt, False)

    def fast_interface(self) -> FastInterface:
        return FastInterface(self._u, INPUT_NAMES, ((self._out, step_kernel.OUTPUT_NAMES),))

    def step_fast(self, t: float, dt: float) -> None:
        self._kernel_step(dt, False)

    def _advance(self, dt: float, initial: bool) -> None:
        """The compiled step (:mod:`step_kernel`) on the inputs, then its outputs as
        attributes."""
        self._u[:] = _INPUTS(self)
        self._kernel_step(dt, initial)
        self.__dict__.update(zip(step_kernel.OUTPUT_NAMES, self._out.tolist()))

    def _kernel_step(self, dt: float, initial: bool) -> None:
        """The compiled step on the inputs in ``self._u``, its outputs left in ``self._out``."""
        status = step_kernel.propeller_step(*self._u.tolist(), dt, initial, self._inflow_model,
                                            self._pitch_input, self.resolve_tolerance,
                                            *self._arrays)
        if status == step_kernel.NON_FINITE_INPUT:
            self.publish_fast(outputs=False)
            self.require_finite_inputs()
        if status == step_kernel.NON_FINITE_SETTINGS:
            settings = self._out[step_kernel.OUT_SETTINGS:].tolist()
            name, value = next((n, v) for n, v in zip(SETTING_NAMES, settings)
                               if not math.isfinite(v))
            raise ModelError(f"{name} = {value!r} rad is not finite (from the blade pitches)")
