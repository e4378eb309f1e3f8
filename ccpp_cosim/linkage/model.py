"""The swash-plate linkage as a model: three stepper actuators, potentiometer feedback, blade pitch.

Inputs: ``collective_cmd``, ``cyclic1_cmd``, ``cyclic2_cmd`` [deg] (auto mode), ``manual``
[Boolean], ``pulse_rate_1..3`` [pulse/s, ≥ 0] and ``direction_1..3`` [+1 extend, −1 retract, 0 hold]
(manual mode), ``shaft_angle`` [rad].
Outputs: ``L_1..3`` actuator displacements from neutral [in], ``pulses_1..3`` positions [pulse],
``V_pot_1..3`` quantised pot voltages [V], ``collective_meas``, ``cyclic1_meas``, ``cyclic2_meas``
settings computed back from the pots [deg], ``collective``, ``cyclic1``, ``cyclic2`` settings the
actuators reached [deg], ``blade_pitch_1..4`` instantaneous pitch by eq. 1 [rad], and the flags
``in_position``, ``at_limit``, ``cmd_clamped``, ``meas_valid``.

Modes. Auto (``manual`` false): the commanded settings, clamped to the ranges (a warning, flag
``cmd_clamped``), go through the paper's inverse kinematics to target pulse counts; the three
actuators move together at ``max_pulse_rate`` for the one with the longest way, the others
proportionally slower, so all arrive at once after max|ΔL|·3200/max_pulse_rate s and the plate
moves along a straight line in displacement space. Manual (``manual`` true, the rig's pulse and
direction interface, the one the controller FMU drives): each actuator steps at its
``pulse_rate_j`` (saturated at ``max_pulse_rate`` with a warning) in ``direction_j``.

Limits. Each screw stops at its travel limits ``L_min``/``L_max``. The linkage itself stops a move
that would take the settings more than ``overtravel`` [deg] beyond the ranges (±29°, ±20°, ±20°) or
out of the polynomials' solvable region: the actuators whose motion does that stall for the step
(``at_limit``); moves back towards the range always go through. Settings between the range and
the overtravel are reported as extrapolated by the polynomials.

Bad input: NaN or infinite inputs, a negative pulse rate or a direction other than −1, 0, +1 raise
ModelError (the FMU answers Discard with the message).
"""

from __future__ import annotations

import math

from ccpp_cosim.linkage import kinematics
from ccpp_cosim.linkage.actuator import PULSES_PER_INCH, StepperActuator, pulses_from_inches
from ccpp_cosim.linkage.blades import N_BLADES, blade_pitches
from ccpp_cosim.linkage.feedback import (DAQ_BITS, DAQ_RANGE_V, NEUTRAL_IN, PotentiometerDaq)
from ccpp_cosim.linkage.settings import (clamp_settings, range_excess_deg,
                                         settings_from_normalised)
from ccpp_cosim.model import Model, ModelError, boolean, integer, real

ACTUATORS = (1, 2, 3)
BLADES = tuple(range(1, N_BLADES + 1))
_MANUAL_INPUTS = tuple((j, f"pulse_rate_{j}", f"direction_{j}") for j in ACTUATORS)


def _variables() -> tuple:
    v = [
        real("collective_cmd", "input", 0.0, "deg", "commanded collective pitch (auto mode)"),
        real("cyclic1_cmd", "input", 0.0, "deg", "commanded cyclic pitch 1 (auto mode)"),
        real("cyclic2_cmd", "input", 0.0, "deg", "commanded cyclic pitch 2 (auto mode)"),
        boolean("manual", "input", False, "manual mode: actuators follow pulse_rate/direction"),
    ]
    for j in ACTUATORS:
        v.append(real(f"pulse_rate_{j}", "input", 0.0, "pulse/s",
                      f"pulse rate of actuator {j} (manual mode, >= 0)"))
        v.append(integer(f"direction_{j}", "input", 0,
                         f"direction of actuator {j}: +1 extend, -1 retract, 0 hold"))
    v.append(real("shaft_angle", "input", 0.0, "rad", "shaft angle: azimuth of blade 1"))
    for j in ACTUATORS:
        v.append(real(f"L_{j}", "output", 0.0, "in", f"displacement of actuator {j} from neutral"))
    for j in ACTUATORS:
        v.append(integer(f"pulses_{j}", "output", 0, f"position of actuator {j} in pulses",
                         unit="pulse"))
    for j in ACTUATORS:
        v.append(real(f"V_pot_{j}", "output", 5.0, "V",
                      f"potentiometer voltage of actuator {j} as the 16-bit DAQ reads it"))
    for name, what in (("collective", "collective pitch"), ("cyclic1", "cyclic pitch 1"),
                       ("cyclic2", "cyclic pitch 2")):
        v.append(real(f"{name}_meas", "output", 0.0, "deg",
                      f"{what} computed back from the potentiometer readings"))
    for name, what in (("collective", "collective pitch"), ("cyclic1", "cyclic pitch 1"),
                       ("cyclic2", "cyclic pitch 2")):
        v.append(real(name, "output", 0.0, "deg", f"{what} the actuators reached"))
    for i in BLADES:
        v.append(real(f"blade_pitch_{i}", "output", 0.0, "rad",
                      f"pitch of blade {i} at azimuth shaft_angle + {90 * (i - 1)} deg (eq. 1)"))
    v += [
        boolean("in_position", "output", True, "auto mode: every actuator is on its target"),
        boolean("at_limit", "output", False, "a travel limit or the linkage's reach stopped a move"),
        boolean("cmd_clamped", "output", False, "the commanded settings were clamped to the ranges"),
        boolean("meas_valid", "output", True, "the pot readings gave a setting (else held)"),
        real("max_pulse_rate", "parameter", 3200.0, "pulse/s",
             "maximum pulse rate of the stepper drives (3200 pulse/s = 1 in/s)"),
        real("L_min", "parameter", -0.75, "in", "retracted travel limit of each actuator"),
        real("L_max", "parameter", 0.65, "in", "extended travel limit of each actuator"),
        real("overtravel", "parameter", 10.0, "deg",
             "how far beyond the setting ranges the linkage can be driven before it stops"),
        real("L_pot_neutral", "parameter", NEUTRAL_IN, "in",
             "potentiometer reading at the neutral position (5 V)"),
        real("noise_std", "parameter", 0.0, "V", "standard deviation of the pot voltage noise"),
        integer("seed", "parameter", 0, "seed of the pot noise"),
        integer("daq_bits", "parameter", DAQ_BITS, "resolution of the DAQ"),
        real("daq_range", "parameter", DAQ_RANGE_V, "V", "input range of the DAQ (0 to this)"),
        real("collective_0", "parameter", 0.0, "deg", "initial collective pitch"),
        real("cyclic1_0", "parameter", 0.0, "deg", "initial cyclic pitch 1"),
        real("cyclic2_0", "parameter", 0.0, "deg", "initial cyclic pitch 2"),
    ]
    return tuple(v)


class SwashPlateLinkage(Model):
    """CCPP swash-plate linkage: stepper actuators, pot feedback, blade pitch (paper §3.1)."""

    variables = _variables()
    default_step = 1e-3
    default_stop_time = 1.0

    def __init__(self, **values) -> None:
        super().__init__(**values)
        #: Warnings of the last step (clamped commands, limits); the FMU wrapper logs them.
        self.warnings: list[str] = []

    # ------------------------------------------------------------------ set-up

    def initialize(self, start_time: float) -> None:
        self.require_positive("max_pulse_rate", "daq_range", "overtravel")
        self.require_finite(["L_min", "L_max", "L_pot_neutral", "collective_0", "cyclic1_0",
                             "cyclic2_0"])
        self.require_non_negative("noise_std")
        if not self.L_min < 0.0 < self.L_max:
            raise ModelError(f"L_min = {self.L_min!r}, L_max = {self.L_max!r}: the travel must "
                             "contain the neutral position 0 in")
        if not 1 <= self.daq_bits <= 32:
            raise ModelError(f"daq_bits = {self.daq_bits!r} is outside [1, 32]")
        if range_excess_deg(self.collective_0, self.cyclic1_0, self.cyclic2_0) > 0.0:
            raise ModelError(f"initial settings ({self.collective_0}, {self.cyclic1_0}, "
                             f"{self.cyclic2_0}) deg are outside (±29, ±20, ±20) deg")
        limits = (math.ceil(self.L_min * PULSES_PER_INCH), math.floor(self.L_max * PULSES_PER_INCH))
        start = kinematics.inverse(self.collective_0, self.cyclic1_0, self.cyclic2_0)
        self._actuators = [StepperActuator(pulses_from_inches(x), *limits, self.max_pulse_rate)
                           for x in start]
        if any(not limits[0] <= act.position <= limits[1] for act in self._actuators):
            raise ModelError(f"initial displacements {start.tolist()} in lie outside the travel "
                             f"[L_min, L_max] = [{self.L_min}, {self.L_max}] in")
        self._daq = PotentiometerDaq(self.noise_std, self.seed, self.daq_bits, self.daq_range,
                                     self.L_pot_neutral)
        self._cmd_key: tuple[float, float, float] | None = None
        self._targets = [act.position for act in self._actuators]
        self._guess = None
        self._meas_guess = None
        self._reached = self._settings_of([act.position for act in self._actuators])
        if self._reached is None:
            raise ModelError("initial actuator positions give no linkage setting")
        self._meas = self._reached
        self._meas_voltages: list[float] | None = None
        self._out_positions: tuple[int, ...] | None = None
        self._reached_key = None
        self.warnings = []
        self._update_outputs()

    # ------------------------------------------------------------------ kinematics helpers

    def _settings_of(self, positions: list[int], measured: bool = False):
        """Settings [deg] for actuator positions [pulse] (extrapolated), or None if the linkage
        cannot be there (no root, or beyond the overtravel)."""
        displacements = [p / PULSES_PER_INCH for p in positions]
        return self._solve(displacements, measured)

    def _solve(self, displacements: list[float], measured: bool = False):
        guess = self._meas_guess if measured else self._guess
        try:
            abc = kinematics.solve_normalised(displacements, guess)
        except kinematics.UnreachableError:
            return None
        settings = settings_from_normalised(*abc)
        if not measured and range_excess_deg(*settings) > self.overtravel:
            return None
        if measured:
            self._meas_guess = abc
        else:
            self._guess = abc
        return settings

    # ------------------------------------------------------------------ stepping

    def _check_inputs(self) -> None:
        self.require_finite_inputs()
        for j, rate_name, direction_name in _MANUAL_INPUTS:
            rate = getattr(self, rate_name)
            if rate < 0.0:
                raise ModelError(f"pulse_rate_{j} = {rate!r} pulse/s must be non-negative")
            direction = getattr(self, direction_name)
            if direction not in (-1, 0, 1):
                raise ModelError(f"direction_{j} = {direction!r} must be -1, 0 or +1")

    def _auto_targets(self) -> None:
        cmd = (self.collective_cmd, self.cyclic1_cmd, self.cyclic2_cmd)
        if cmd == self._cmd_key:
            return
        self._cmd_key = cmd
        clamped = clamp_settings(*cmd)
        self.cmd_clamped = clamped != cmd
        if self.cmd_clamped:
            self.warnings.append(f"commanded settings {cmd} deg clamped to {clamped} deg")
        self._targets = [pulses_from_inches(x) for x in kinematics.inverse(*clamped)]

    def _move(self, dt: float) -> bool:
        """Advance the actuators over dt [s]; True if a travel limit stopped one."""
        if self.manual:
            stopped = False
            for j, act in zip(ACTUATORS, self._actuators):
                rate = getattr(self, f"pulse_rate_{j}")
                if rate > self.max_pulse_rate:
                    self.warnings.append(f"pulse_rate_{j} = {rate!r} pulse/s saturated at "
                                         f"max_pulse_rate = {self.max_pulse_rate!r} pulse/s")
                    rate = self.max_pulse_rate
                stopped |= act.drive(rate, getattr(self, f"direction_{j}"), dt)
            return stopped
        self._auto_targets()
        ways = [abs(t - act.position) for t, act in zip(self._targets, self._actuators)]
        longest = max(ways)
        stopped = False
        for act, target, way in zip(self._actuators, self._targets, ways):
            act.max_rate = self.max_pulse_rate * way / longest if longest else self.max_pulse_rate
            stopped |= act.seek(target, dt)
        return stopped

    def step(self, t: float, dt: float) -> None:
        self.warnings = []
        self._check_inputs()
        before = [act.position for act in self._actuators]
        stopped = self._move(dt)
        after = [act.position for act in self._actuators]
        if after != before:
            reached = self._settings_of(after)
            if reached is None:
                reached = self._stall(before, after)
                stopped = True
            self._reached = reached
        self.at_limit = stopped
        self._update_outputs()

    def _stall(self, before: list[int], after: list[int]):
        """The linkage cannot take the new positions: keep, one actuator at a time, the moves that
        leave it reachable or bring it back towards the range; the others stall."""
        positions = list(before)
        reached = self._reached
        excess = range_excess_deg(*reached)
        for k in range(3):
            if after[k] == before[k]:
                continue
            trial = list(positions)
            trial[k] = after[k]
            settings = self._settings_of(trial)
            if settings is not None or self._reduces_excess(trial, excess):
                positions = trial
                if settings is not None:
                    reached, excess = settings, range_excess_deg(*settings)
        for act, position in zip(self._actuators, positions):
            if act.position != position:
                act.hold_at(position)
        self.warnings.append(f"linkage at its reach: actuators held at {positions} pulses")
        return reached

    def _reduces_excess(self, positions: list[int], excess: float) -> bool:
        try:
            abc = kinematics.solve_normalised([p / PULSES_PER_INCH for p in positions])
        except kinematics.UnreachableError:
            return False
        return range_excess_deg(*settings_from_normalised(*abc)) < excess

    # ------------------------------------------------------------------ outputs

    def _update_outputs(self) -> None:
        positions = tuple(act.position for act in self._actuators)
        if positions != self._out_positions or self._daq.noise_std_v > 0.0:
            # Displacements, readings and their solve are functions of the positions (without
            # noise): recomputed only when an actuator moved.
            self._out_positions = positions
            displacements = [act.displacement_in for act in self._actuators]
            voltages = self._daq.read(displacements)
            self.L_1, self.L_2, self.L_3 = displacements
            self.pulses_1, self.pulses_2, self.pulses_3 = positions
            self.V_pot_1, self.V_pot_2, self.V_pot_3 = voltages
            if voltages != self._meas_voltages:      # the solve only when a reading changed
                self._meas_voltages = voltages
                measured = self._solve(self._daq.displacements(voltages), measured=True)
                self.meas_valid = measured is not None
                if measured is not None:
                    self._meas = measured
        self.collective_meas, self.cyclic1_meas, self.cyclic2_meas = self._meas
        self.collective, self.cyclic1, self.cyclic2 = self._reached
        self.in_position = positions == tuple(self._targets)
        if self._reached is not self._reached_key:
            self._reached_key = self._reached
            self._reached_rad = tuple(math.radians(s) for s in self._reached)
        (self.blade_pitch_1, self.blade_pitch_2, self.blade_pitch_3,
         self.blade_pitch_4) = blade_pitches(*self._reached_rad, self.shaft_angle)
