"""The thesis's multirotor in heave with its altitude controller (thesis §4, Table 4.2).

A 205 g vehicle with four identical rotors (thesis §3.4: it hovers at 5000 rpm and 15° on the
bench's measured 4 × 0.505 N). Only the vertical motion is modelled, so the four rotors act
alike: the co-simulation runs one motor and one propeller and this model multiplies their thrust
by ``n_rotors``.

The on-board altitude loop is the thesis's PID (eq. 4.13, gains of Table 4.2) on the altitude
error. Its output is the total thrust correction [N] on top of the hover feed-forward m·g; the
allocation turns the thrust demand per rotor into a rotor command in one of two ways
(``actuation``):

- 0, fixed pitch: the blades stay at ``fixed_pitch`` and the thrust comes from the motor speed,
  ω_cmd = √(F/k_n) (thesis eq. 4.2, k_n from the propeller model at the nominal speed), sent to
  the drive as ``v_ref`` = 10 V · ω_cmd / ``omega_full_scale``; the thesis's first-order motor
  (the BLDC FMU's mode 2, k_g = 20 1/s) delays it.
- 1, variable pitch: the motor holds ``rpm_nominal`` and the thrust comes from the collective,
  found in a table of the propeller model's thrust over pitch at that speed; a fast pitch servo
  (first-order, ``servo_time_constant``) moves the blades.

The reference passes a climb-rate limit (``climb_rate_limit``, as a flight controller's
trajectory generator): the loop follows the ramp ``z_cmd``, and ``iae`` integrates the error
against it.

Inputs: ``z_ref`` [m] altitude reference; ``thrust`` [N] thrust of one rotor (the propeller's
revolution average). Outputs: ``z_cmd`` [m] trajectory, ``z`` [m], ``v_z`` [m/s], ``a_z``
[m/s2], ``on_ground``,
``altitude_error`` [m], ``iae`` [m.s] integral of |z_ref − z| since the start, ``thrust_total``
[N] (n_rotors · thrust), ``thrust_demand`` [N] total thrust the PID asks for, ``v_ref`` [V]
drive reference, ``omega_cmd`` [rad/s] commanded speed, ``pitch_cmd`` [deg] pitch the allocation
asks for, ``collective`` [deg] pitch the servo reached (to the propeller).
Parameters: see :attr:`AltitudeVehicle.variables`.
"""

from __future__ import annotations

import math
from dataclasses import replace
from enum import IntEnum

import numpy as np

from ccpp_cosim.controller.pid import AntiWindup, DiscretePid, PidGains, PidSettings
from ccpp_cosim.controller.samples import K_DONE, K_T0, K_TS, N_CLOCK
from ccpp_cosim.model import Model, ModelError, boolean, integer, real, values_setter
from ccpp_cosim.vehicle import stepping
from ccpp_cosim.vehicle.thrust_map import RotorThrustMap

RPM = math.pi / 30.0  # rad/s per rpm


class Actuation(IntEnum):
    """How the vehicle varies its rotors' thrust; the integer codes are the parameter values."""

    FIXED_PITCH = 0
    VARIABLE_PITCH = 1


class AltitudeVehicle(Model):
    """A 205 g four-rotor vehicle in heave with the thesis's altitude PID (Table 4.2)."""

    default_step = 1e-3
    default_stop_time = 6.0

    variables = (
        real("z_ref", "input", 0.0, "m", "altitude reference"),
        real("thrust", "input", 0.0, "N", "thrust of one rotor (revolution average)"),
        real("z_cmd", "output", 0.0, "m",
             "altitude trajectory: z_ref through the climb-rate limit"),
        real("z", "output", 0.0, "m", "altitude above the ground"),
        real("v_z", "output", 0.0, "m/s", "climb rate"),
        real("a_z", "output", 0.0, "m/s2", "vertical acceleration over the last step"),
        boolean("on_ground", "output", True, "the vehicle rests on the ground"),
        real("altitude_error", "output", 0.0, "m", "z_cmd - z"),
        real("iae", "output", 0.0, "m.s", "integral of |z_cmd - z| since the start"),
        real("thrust_total", "output", 0.0, "N", "total thrust of the rotors"),
        real("thrust_demand", "output", 0.0, "N", "total thrust the altitude loop demands"),
        real("v_ref", "output", 0.0, "V", "drive reference of each motor, 0-10 V"),
        real("omega_cmd", "output", 0.0, "rad/s", "commanded rotor speed"),
        real("pitch_cmd", "output", 0.0, "deg", "collective pitch the allocation demands"),
        real("collective", "output", 0.0, "deg", "collective pitch the servo reached"),
        integer("actuation", "parameter", 0, "0 fixed pitch (thrust by motor speed), "
                "1 variable pitch (thrust by pitch at constant speed)"),
        real("mass", "parameter", 0.205, "kg", "vehicle mass (thesis: 205 g)"),
        integer("n_rotors", "parameter", 4, "number of identical rotors"),
        real("gravity", "parameter", 9.81, "m/s2", "gravitational acceleration"),
        real("drag", "parameter", 0.0, "N.s/m", "linear vertical drag coefficient"),
        real("z_0", "parameter", 0.0, "m", "initial altitude (0: on the ground)"),
        real("climb_rate_limit", "parameter", 0.5, "m/s",
             "rate limit of the altitude trajectory (0: the reference steps through)"),
        real("kp", "parameter", 20.0, "N/m", "altitude PID proportional gain (Table 4.2)",
             tunable=True),
        real("ki", "parameter", 1.0, "N/(m.s)", "altitude PID integral gain (Table 4.2)",
             tunable=True),
        real("kd", "parameter", 0.25, "N.s/m", "altitude PID derivative gain (Table 4.2)",
             tunable=True),
        real("derivative_weight", "parameter", 0.0, "1",
             "setpoint weight on D: 1 derivative of the error (eq. 4.13), 0 of the altitude"),
        real("t_filter", "parameter", 0.01, "s", "derivative filter time constant"),
        real("sample_time", "parameter", 0.001, "s", "sample time of the altitude loop"),
        integer("rotor", "parameter", 1, "propeller preset of the thrust map "
                "(1 thesis bench; as the propeller FMU's rotor)"),
        integer("airfoil", "parameter", 0, "section of the thrust map (as the propeller FMU's)"),
        real("rpm_nominal", "parameter", 5000.0, "rpm",
             "constant speed of variable pitch; k_n reference speed of fixed pitch"),
        real("omega_full_scale", "parameter", 1000.0 * math.pi / 3.0, "rad/s",
             "speed of the drive at 10 V reference (the BLDC's V_bus/ke)"),
        real("fixed_pitch", "parameter", 15.0, "deg", "blade pitch of the fixed-pitch rotor"),
        real("pitch_min", "parameter", 0.0, "deg", "smallest collective of the variable pitch"),
        real("pitch_max", "parameter", 20.0, "deg", "largest collective of the variable pitch"),
        real("servo_time_constant", "parameter", 0.005, "s",
             "time constant of the pitch servo (variable pitch)"),
    )

    def initialize(self, start_time: float) -> None:
        try:
            self._actuation = Actuation(self.actuation)
        except ValueError:
            raise ModelError(f"actuation = {self.actuation!r} is not 0 (fixed pitch) or "
                             "1 (variable pitch)") from None
        if self.n_rotors < 1:
            raise ModelError(f"n_rotors = {self.n_rotors!r} must be at least 1")
        self.require_positive("mass", "gravity", "rpm_nominal", "omega_full_scale",
                              "sample_time", "servo_time_constant")
        self.require_non_negative("drag", "z_0", "t_filter", "climb_rate_limit")
        self.require_range("derivative_weight", 0.0, 1.0)
        self.require_range("fixed_pitch", -90.0, 90.0)
        if not self.pitch_min < self.pitch_max:
            raise ModelError(f"pitch_min = {self.pitch_min!r} is not below "
                             f"pitch_max = {self.pitch_max!r}")
        self.require_finite_inputs()
        self._omega_nominal = self.rpm_nominal * RPM
        if self._omega_nominal > self.omega_full_scale:
            raise ModelError(f"rpm_nominal = {self.rpm_nominal!r} is beyond the drive's full "
                             f"scale omega_full_scale = {self.omega_full_scale!r} rad/s")
        self._map = RotorThrustMap(self.rotor, self.airfoil, self.pitch_min, self.pitch_max,
                                   self._omega_nominal)
        self._k_n = self._map.k_n(self.fixed_pitch)
        if not self._k_n > 0:
            raise ModelError(f"fixed_pitch = {self.fixed_pitch!r} deg gives no thrust")
        if self._actuation == Actuation.FIXED_PITCH:
            rotor_max = self._k_n * self.omega_full_scale ** 2
            rotor_min = 0.0
        else:
            rotor_min, rotor_max = float(self._map.thrust[0]), float(self._map.thrust[-1])
        weight = self.mass * self.gravity
        if not rotor_max * self.n_rotors > weight:
            raise ModelError(f"mass = {self.mass!r} kg is more than the rotors can lift "
                             f"({self.n_rotors} x {rotor_max:.4g} N)")
        self._pid = DiscretePid(PidSettings(
            PidGains(self.kp, self.ki, self.kd), self.sample_time,
            u_min=self.n_rotors * rotor_min - weight, u_max=self.n_rotors * rotor_max - weight,
            b=1.0, c=self.derivative_weight, t_filter=self.t_filter,
            anti_windup=AntiWindup.CLAMPING, name="altitude_"))
        self._gains = (self.kp, self.ki, self.kd)
        w = self._work = np.zeros(stepping.N_WORK)
        w[:stepping.W_SERVO_T + 1] = (
            self.mass, self.gravity, self.drag, self.n_rotors, self.sample_time,
            self.climb_rate_limit, float(self._actuation == Actuation.VARIABLE_PITCH), self._k_n,
            self.omega_full_scale, self._omega_nominal, self.fixed_pitch,
            self.servo_time_constant)
        w[stepping.W_Z] = self.z_0
        w[stepping.W_ON_GROUND] = float(self.z_0 == 0.0)
        w[stepping.W_Z_CMD] = self.z_ref if self.climb_rate_limit == 0.0 else self.z_0
        w[stepping.W_THRUST] = self.thrust
        self._outputs = w[stepping.W_OUTPUTS:]
        self._table = (np.ascontiguousarray(self._map.pitch, dtype=float),
                       np.ascontiguousarray(self._map.thrust, dtype=float))
        stepping.vehicle_sample(w, self._pid.state, self._pid.coefficients, *self._table)
        clock = w[stepping.W_CLOCK:stepping.W_CLOCK + N_CLOCK]
        clock[K_T0], clock[K_TS], clock[K_DONE] = start_time, self.sample_time, 1.0
        w[stepping.W_COLLECTIVE] = w[stepping.W_PITCH_CMD]
        w[stepping.W_ALTITUDE_ERROR] = w[stepping.W_Z_CMD] - w[stepping.W_Z]
        w[stepping.W_THRUST_TOTAL] = self.n_rotors * self.thrust
        self._publish()

    def _retune_if_changed(self) -> None:
        gains = (self.kp, self.ki, self.kd)
        if gains != self._gains:
            self._pid.retune(replace(self._pid.settings, gains=PidGains(*gains)))
            self._gains = gains

    def step(self, t: float, dt: float) -> None:
        self.require_finite_inputs()
        self._retune_if_changed()
        w = self._work
        w[stepping.W_Z_REF], w[stepping.W_THRUST] = self.z_ref, self.thrust
        stepping.vehicle_step(t, dt, w, self._pid.state, self._pid.coefficients, *self._table)
        self._publish()

    def _publish(self) -> None:
        _store_outputs(self, self._outputs.tolist())
        self.on_ground = bool(self._work[stepping.W_ON_GROUND])


_store_outputs = values_setter(stepping.REAL_OUTPUTS)
