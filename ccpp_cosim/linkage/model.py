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

import numpy as np

from ccpp_cosim.linkage import kinematics, stepping
from ccpp_cosim.linkage.actuator import PULSES_PER_INCH, pulses_from_inches
from ccpp_cosim.linkage.blades import N_BLADES
from ccpp_cosim.linkage.feedback import DAQ_BITS, DAQ_RANGE_V, NEUTRAL_IN, PotentiometerDaq
from ccpp_cosim.linkage.settings import (clamp_settings, range_excess_deg,
                                         settings_from_normalised)
from ccpp_cosim.model import (FastInterface, Model, ModelError, boolean, integer, real,
                              values_getter, values_setter)

ACTUATORS = (1, 2, 3)
BLADES = tuple(range(1, N_BLADES + 1))
#: Where the commanded settings start among the inputs (stepping.INPUT_NAMES).
_U_SETTINGS = stepping.INPUT_NAMES.index("collective_cmd")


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
        positions = [pulses_from_inches(x) for x in start]
        if any(not limits[0] <= position <= limits[1] for position in positions):
            raise ModelError(f"initial displacements {start.tolist()} in lie outside the travel "
                             f"[L_min, L_max] = [{self.L_min}, {self.L_max}] in")
        self._daq = PotentiometerDaq(self.noise_std, self.seed, self.daq_bits, self.daq_range,
                                     self.L_pot_neutral)
        self._noisy = self.noise_std > 0.0
        work = self._work = np.zeros(stepping.N_WORK)
        work[stepping.W_POSITIONS:stepping.W_POSITIONS + 3] = positions
        work[stepping.W_TARGETS:stepping.W_TARGETS + 3] = positions
        work[[stepping.W_MIN, stepping.W_MAX, stepping.W_MAX_RATE, stepping.W_OVERTRAVEL]] = (
            *limits, self.max_pulse_rate, self.overtravel)
        work[[stepping.W_NOISY, stepping.W_DAQ_BITS, stepping.W_DAQ_RANGE, stepping.W_NEUTRAL]] = (
            float(self._noisy), self.daq_bits, self.daq_range, self.L_pot_neutral)
        self._u = work[stepping.W_INPUTS:stepping.W_INPUTS + stepping.N_INPUTS]
        self._reals = work[stepping.W_REALS:]
        self._blades = self._reals[stepping.R_BLADES:]
        self._integers = np.zeros(len(stepping.INTEGER_OUTPUTS), dtype=np.int64)
        self._booleans = np.zeros(len(stepping.BOOLEAN_OUTPUTS), dtype=np.bool_)
        self._steady_flags = self._booleans[:2]
        self._booleans[stepping.B_AT_LIMIT] = self.at_limit
        self._booleans[stepping.B_MEAS_VALID] = self.meas_valid
        self._cmd_key: tuple[float, float, float] | None = None
        if self._settings_of(positions) is None:
            raise ModelError("initial actuator positions give no linkage setting")
        work[stepping.W_MEASURED:stepping.W_MEASURED + 3] = work[stepping.W_REACHED:stepping.W_REACHED + 3]
        self.warnings = []
        self._u[stepping.U_SHAFT] = self.shaft_angle
        self._draw_noise()
        stepping.publish(work, self._integers, self._booleans)
        self._store_outputs()

    # ------------------------------------------------------------------ kinematics helpers

    def _settings_of(self, positions: list[int]) -> tuple[float, float, float] | None:
        """Settings [deg] for actuator positions [pulse] (extrapolated; the reached setting from
        now on), or None if the linkage cannot be there (no root, or beyond the overtravel)."""
        if not stepping.solve_positions(self._work, np.array(positions, dtype=float)):
            return None
        return tuple(self._work[stepping.W_REACHED:stepping.W_REACHED + 3].tolist())

    # ------------------------------------------------------------------ stepping

    def _check_inputs(self, inputs: list[float]) -> None:
        """ModelError for an input a step cannot take (``inputs`` as in the workspace)."""
        if not all(map(math.isfinite, inputs)):
            self.publish_fast(outputs=False)
            self.require_finite_inputs()
        for j in ACTUATORS:
            rate = inputs[stepping.U_RATES + j - 1]
            if rate < 0.0:
                raise ModelError(f"pulse_rate_{j} = {rate!r} pulse/s must be non-negative")
            direction = inputs[stepping.U_DIRECTIONS + j - 1]
            if direction not in (-1, 0, 1):
                raise ModelError(f"direction_{j} = {int(direction)!r} must be -1, 0 or +1")

    def _auto_targets(self, cmd: tuple[float, float, float]) -> None:
        """New targets [pulse] for the commanded settings ``cmd`` [deg] (when they changed)."""
        if cmd == self._cmd_key:
            return
        self._cmd_key = cmd
        clamped = clamp_settings(*cmd)
        self.cmd_clamped = clamped != cmd
        if self.cmd_clamped:
            self.warnings.append(f"commanded settings {cmd} deg clamped to {clamped} deg")
        self._work[stepping.W_TARGETS:stepping.W_TARGETS + 3] = [
            pulses_from_inches(x) for x in kinematics.inverse(*clamped)]

    def _draw_noise(self) -> None:
        if self._noisy:
            self._work[stepping.W_NOISE:stepping.W_NOISE + 3] = self._daq.noise(3)

    def step(self, t: float, dt: float) -> None:
        self._u[:] = _inputs(self)
        if self.step_fast(t, dt) & stepping.MOVED:
            self._store_outputs()
        else:
            _store_steady(self, self._blades.tolist() + self._steady_flags.tolist())

    def fast_interface(self) -> FastInterface:
        return FastInterface(self._u, stepping.INPUT_NAMES,
                             ((self._reals[:len(stepping.REAL_OUTPUTS)], stepping.REAL_OUTPUTS),
                              (self._integers, stepping.INTEGER_OUTPUTS),
                              (self._booleans, stepping.BOOLEAN_OUTPUTS)))

    def step_fast(self, t: float, dt: float) -> int:
        """As :meth:`Model.step_fast`; the step's flags (:mod:`.stepping`)."""
        self.warnings = []
        inputs = self._u.tolist()
        if not all(map(math.isfinite, inputs)):
            self.publish_fast(outputs=False)
            self.require_finite_inputs()
        manual = inputs[stepping.U_MANUAL]
        if self._noisy or not manual:
            self._check_inputs(inputs)  # before the noise is drawn or new targets are set
        if not manual:
            self._auto_targets(tuple(inputs[_U_SETTINGS:_U_SETTINGS + 3]))
        self._draw_noise()
        flags = stepping.linkage_step(dt, self._work, self._integers, self._booleans)
        if flags & ~stepping.MOVED:
            self._sort_out(flags, inputs)
        return flags

    def _sort_out(self, flags: int, inputs: list[float]) -> None:
        """Messages for a step's flags (``inputs`` as in the workspace); the stall of a move the
        linkage cannot take."""
        if flags & stepping.BAD_INPUT:
            self._check_inputs(inputs)
        for j in ACTUATORS:
            if flags & (1 << (j - 1)):
                self.warnings.append(f"pulse_rate_{j} = {inputs[stepping.U_RATES + j - 1]!r} "
                                     f"pulse/s saturated at max_pulse_rate = "
                                     f"{self.max_pulse_rate!r} pulse/s")
        if flags & stepping.STALLED:
            self._stall()
            self._booleans[stepping.B_AT_LIMIT] = True
            stepping.publish(self._work, self._integers, self._booleans)

    def _stall(self) -> None:
        """The linkage cannot take the new positions: keep, one actuator at a time, the moves that
        leave it reachable or bring it back towards the range; the others stall."""
        work = self._work
        before = [int(p) for p in work[stepping.W_BEFORE:stepping.W_BEFORE + 3]]
        after = [int(p) for p in work[stepping.W_POSITIONS:stepping.W_POSITIONS + 3]]
        positions = list(before)
        excess = range_excess_deg(*work[stepping.W_REACHED:stepping.W_REACHED + 3])
        for k in range(3):
            if after[k] == before[k]:
                continue
            trial = list(positions)
            trial[k] = after[k]
            settings = self._settings_of(trial)     # the reached setting when not None
            if settings is not None or self._reduces_excess(trial, excess):
                positions = trial
                if settings is not None:
                    excess = range_excess_deg(*settings)
        for j, position in enumerate(positions):
            if after[j] != position:
                work[stepping.W_POSITIONS + j] = position
                work[stepping.W_FRACTIONS + j] = 0.0
        self.warnings.append(f"linkage at its reach: actuators held at {positions} pulses")

    def _reduces_excess(self, positions: list[int], excess: float) -> bool:
        try:
            abc = kinematics.solve_normalised([p / PULSES_PER_INCH for p in positions])
        except kinematics.UnreachableError:
            return False
        return range_excess_deg(*settings_from_normalised(*abc)) < excess

    # ------------------------------------------------------------------ outputs

    def _store_outputs(self) -> None:
        _store_all(self, self._reals.tolist() + self._integers.tolist()
                   + self._booleans.tolist())


_inputs = values_getter(stepping.INPUT_NAMES)
_store_all = values_setter(stepping.OUTPUT_NAMES)
_store_steady = values_setter(stepping.STEADY_OUTPUT_NAMES)
