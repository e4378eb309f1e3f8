"""The rig's control program as one model: speed PID, pitch on-off loop, thrust-vector allocation.

Sampling: both loops sample their inputs at t_k = t0 + k·Ts (``sample_time``). A communication
step from t to t + dt runs every sample with t ≤ t_k < t + dt on the inputs held over the step and
ends with the outputs of the last of them, so a command computed from the measurements at t is seen
by the plant from t + dt: the one-step computation delay of a DAQ loop (and of any non-feedthrough
co-simulation component). With dt = Ts that is exactly one sample per step. Between samples the
outputs are held (zero-order hold). ``initialize`` sets the outputs to the safe state (drive
disabled at v_ref_min, actuators held) without sampling.

Inputs (from the plant): ``hall_speed_rpm`` [rpm], signed, + in direction +1; ``V_pot_1..3`` [V].
Inputs (operator / scenario): ``speed_setpoint_rpm`` [rpm] (its sign selects the direction),
``collective_cmd``, ``cyclic1_cmd``, ``cyclic2_cmd`` [deg], ``speed_manual``, ``speed_knob_V`` [V],
``speed_reset``, ``pitch_manual``, ``manual_pulse_rate_1..3`` [pulse/s], ``manual_direction_1..3``,
``allocation_on``, ``thrust_cmd``, ``force_y_cmd``, ``force_z_cmd`` [N].
Outputs (to the plant): ``v_ref`` [V], ``enable``, ``direction``, ``pulse_rate_1..3`` [pulse/s],
``direction_1..3`` (+1 extend, −1 retract, 0 hold).
Outputs (monitoring): ``speed_reference_rpm`` (ramped, signed), ``speed_error_rpm`` [rpm],
``L_target_1..3``, ``L_measured_1..3`` [in],
``pitch_in_position``; allocation: ``collective_alloc``, ``cyclic1_alloc``, ``cyclic2_alloc``
[deg], ``speed_alloc_rpm`` [rpm], ``thrust_achieved``, ``force_y_achieved``, ``force_z_achieved``
[N], ``allocation_saturated``.

Parameters: ``sample_time`` [s]; the speed PID (``speed_kp`` [V/rpm], ``speed_ki`` [V/(rpm.s)],
``speed_kd`` [V.s/rpm], ``speed_b``, ``speed_c``, ``speed_t_filter``, ``speed_t_track`` [s],
``speed_ramp`` [rpm/s], ``speed_anti_windup``), the limits ``v_ref_min``, ``v_ref_max`` [V]; the
pitch loop (``pitch_deadband``, ``pitch_hysteresis`` [in], ``pitch_rate_max``, ``pitch_rate_min``
[pulse/s], ``pitch_proportional``, ``pitch_gain`` [1/s]); the allocation (``allocation_v_axial``
[m/s], ``allocation_rpm_min``, ``_max``, ``_nominal`` [rpm], ``allocation_period`` [s],
``allocation_refine``).

With ``allocation_on`` the allocation's settings and rpm replace the operator's collective, cyclic
and rpm setpoint (in automatic modes); off, the allocation outputs hold their last values.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import ClassVar

from ccpp_cosim.controller import samples
from ccpp_cosim.controller.pid import AntiWindup, PidGains, PidSettings
from ccpp_cosim.controller.pitch_loop import (PitchLoop, PitchSettings, check_manual,
                                              target_displacements)
from ccpp_cosim.controller.speed_loop import SpeedLoop, check_knob
from ccpp_cosim.model import (FastInterface, Model, ModelError, Variable, boolean, integer, real,
                              values_getter, values_setter)

#: Default speed gains: Ziegler–Nichols PI from a relay experiment on the project's motor model
#: (ccpp_cosim.bldc.BldcMotor, average-value mode, torque-mode amplifier 2.5 A/V) under the
#: propeller-like load k_q ω², k_q = 7.6e-4 N·m·s² (3 N·m at 600 rpm), at 300 rpm, Ts = 1 ms with
#: the one-step co-simulation delay: Ku ≈ 0.0098 V/rpm, Tu ≈ 22 ms → Kp = 0.45 Ku, Ti = Tu/1.2.
#: 300 rpm is the low end of the operating range, where the Hall estimate lags most (one edge
#: interval, 5.6 ms); see fmus/controller/README.md.
DEFAULT_SPEED_GAINS = PidGains(kp=0.0044, ki=0.24, kd=0.0)
DEFAULT_SPEED_B = 1.0
#: Reference rate limit [rpm/s]: keeps start-up overshoot (Hall speed blind until the rotor
#: turns) to a few per cent; a setpoint step then passes as a ramp and needs no setpoint weight.
DEFAULT_SPEED_RAMP = 3000.0


def _per_actuator(name: str, causality: str, start: float, unit: str, text: str) -> tuple:
    return tuple(real(f"{name}_{j}", causality, start, unit,  # type: ignore[arg-type]
                      f"{text} {j}") for j in (1, 2, 3))


class CcppController(Model):
    """CCPP control program: PID speed loop, on-off pitch loop, manual modes, thrust allocation.

    See the module docstring for the variables and their units.
    """

    variables: ClassVar[tuple[Variable, ...]] = (
        # parameters
        real("sample_time", "parameter", 1e-3, "s", "sample time of both loops"),
        real("speed_kp", "parameter", DEFAULT_SPEED_GAINS.kp, "V/rpm",
             "speed PID proportional gain", tunable=True),
        real("speed_ki", "parameter", DEFAULT_SPEED_GAINS.ki, "V/(rpm.s)",
             "speed PID integral gain", tunable=True),
        real("speed_kd", "parameter", DEFAULT_SPEED_GAINS.kd, "V.s/rpm",
             "speed PID derivative gain", tunable=True),
        real("speed_b", "parameter", DEFAULT_SPEED_B, "1",
             "setpoint weight on the proportional term", tunable=True),
        real("speed_c", "parameter", 0.0, "1", "setpoint weight on the derivative term "
             "(0: derivative on measurement)", tunable=True),
        real("speed_t_filter", "parameter", 1e-3, "s", "derivative filter time constant",
             tunable=True),
        real("speed_t_track", "parameter", 0.02, "s", "back-calculation tracking time constant",
             tunable=True),
        real("speed_ramp", "parameter", DEFAULT_SPEED_RAMP, "rpm/s",
             "rate limit of the speed reference (0: none)", tunable=False),
        integer("speed_anti_windup", "parameter", int(AntiWindup.BACK_CALCULATION),
                "anti-windup: 0 none, 1 back-calculation, 2 clamping"),
        real("v_ref_min", "parameter", 0.0, "V", "lower limit of the amplifier reference"),
        real("v_ref_max", "parameter", 10.0, "V", "upper limit of the amplifier reference"),
        real("pitch_deadband", "parameter", 0.001, "in", "actuator deadband half-width"),
        real("pitch_hysteresis", "parameter", 0.0005, "in",
             "restart hysteresis beyond the deadband"),
        real("pitch_rate_max", "parameter", 2000.0, "pulse/s", "actuator pulse rate (on-off)"),
        real("pitch_rate_min", "parameter", 200.0, "pulse/s",
             "slowest rate of the proportional law"),
        boolean("pitch_proportional", "parameter", False,
                "proportional pulse rate instead of on-off"),
        real("pitch_gain", "parameter", 50.0, "1/s",
             "proportional law: rate [in/s] per inch of error"),
        real("allocation_v_axial", "parameter", 0.0, "m/s",
             "axial advance speed of the allocation map"),
        real("allocation_rpm_min", "parameter", 200.0, "rpm",
             "lowest shaft speed of the allocation"),
        real("allocation_rpm_max", "parameter", 700.0, "rpm",
             "highest shaft speed of the allocation"),
        real("allocation_rpm_nominal", "parameter", 450.0, "rpm",
             "shaft speed the allocation holds while pitch alone reaches the demand"),
        real("allocation_period", "parameter", 0.05, "s",
             "the allocation is solved again at most this often (when the demand changed)"),
        boolean("allocation_refine", "parameter", True,
                "refine the map solution on the propeller model"),
        # inputs from the plant
        real("hall_speed_rpm", "input", 0.0, "rpm", "measured shaft speed (signed)"),
        *_per_actuator("V_pot", "input", 5.0, "V", "potentiometer voltage of actuator"),
        # operator and scenario inputs
        real("speed_setpoint_rpm", "input", 0.0, "rpm", "shaft speed setpoint (sign = direction)"),
        real("collective_cmd", "input", 0.0, "deg", "commanded collective pitch"),
        real("cyclic1_cmd", "input", 0.0, "deg", "commanded cyclic pitch 1"),
        real("cyclic2_cmd", "input", 0.0, "deg", "commanded cyclic pitch 2"),
        boolean("speed_manual", "input", False, "speed loop in manual (knob) mode"),
        real("speed_knob_V", "input", 0.0, "V", "manual amplifier reference"),
        boolean("speed_reset", "input", False, "hold the speed PID in reset"),
        boolean("pitch_manual", "input", False, "pitch loop in manual (pulse) mode"),
        *_per_actuator("manual_pulse_rate", "input", 0.0, "pulse/s",
                       "manual pulse rate of actuator"),
        *(integer(f"manual_direction_{j}", "input", 0,
                  f"manual direction of actuator {j} (+1, -1, 0)") for j in (1, 2, 3)),
        boolean("allocation_on", "input", False, "thrust-vector allocation sets pitch and rpm"),
        real("thrust_cmd", "input", 0.0, "N", "demanded axial thrust"),
        real("force_y_cmd", "input", 0.0, "N", "demanded side force y"),
        real("force_z_cmd", "input", 0.0, "N", "demanded side force z"),
        # outputs to the plant
        real("v_ref", "output", 0.0, "V", "amplifier reference"),
        boolean("enable", "output", False, "drive enable"),
        integer("direction", "output", 1, "rotation direction (+1, -1)"),
        *_per_actuator("pulse_rate", "output", 0.0, "pulse/s", "pulse rate of actuator"),
        *(integer(f"direction_{j}", "output", 0, f"direction of actuator {j} (+1 extend, "
                  "-1 retract, 0 hold)") for j in (1, 2, 3)),
        # monitoring outputs
        real("speed_reference_rpm", "output", 0.0, "rpm", "ramped speed reference (signed)"),
        real("speed_error_rpm", "output", 0.0, "rpm", "speed reference minus measured speed"),
        *_per_actuator("L_target", "output", 0.0, "in", "target displacement of actuator"),
        *_per_actuator("L_measured", "output", 0.0, "in", "measured displacement of actuator"),
        boolean("pitch_in_position", "output", False, "all actuators stopped inside the deadband"),
        real("collective_alloc", "output", 0.0, "deg", "allocated collective pitch"),
        real("cyclic1_alloc", "output", 0.0, "deg", "allocated cyclic pitch 1"),
        real("cyclic2_alloc", "output", 0.0, "deg", "allocated cyclic pitch 2"),
        real("speed_alloc_rpm", "output", 0.0, "rpm", "allocated shaft speed"),
        real("thrust_achieved", "output", 0.0, "N", "axial thrust of the allocated settings"),
        real("force_y_achieved", "output", 0.0, "N", "side force y of the allocated settings"),
        real("force_z_achieved", "output", 0.0, "N", "side force z of the allocated settings"),
        boolean("allocation_saturated", "output", False, "demand outside the reachable set"),
    )
    default_step: ClassVar[float] = 1e-3
    default_stop_time: ClassVar[float] = 1.0

    _SPEED_TUNABLES = ("speed_kp", "speed_ki", "speed_kd", "speed_b", "speed_c",
                       "speed_t_filter", "speed_t_track")

    # -- set-up ---------------------------------------------------------------------------------

    def _speed_settings(self) -> PidSettings:
        return PidSettings(
            gains=PidGains(self.speed_kp, self.speed_ki, self.speed_kd),
            sample_time=self.sample_time, u_min=self.v_ref_min, u_max=self.v_ref_max,
            b=self.speed_b, c=self.speed_c, t_filter=self.speed_t_filter,
            t_track=self.speed_t_track, anti_windup=self.speed_anti_windup, name="speed_")

    def _pitch_settings(self) -> PitchSettings:
        return PitchSettings(deadband_in=self.pitch_deadband, hysteresis_in=self.pitch_hysteresis,
                             rate_max=self.pitch_rate_max, rate_min=self.pitch_rate_min,
                             proportional=self.pitch_proportional, gain=self.pitch_gain)

    def initialize(self, start_time: float) -> None:
        self.require_positive("sample_time")
        self.require_finite(["v_ref_min", "v_ref_max", "allocation_v_axial"])
        self.require_positive("allocation_rpm_min", "allocation_rpm_max", "allocation_period")
        if not self.allocation_rpm_min < self.allocation_rpm_max:
            raise ModelError(f"allocation_rpm_min = {self.allocation_rpm_min!r} is not below "
                             f"allocation_rpm_max = {self.allocation_rpm_max!r} rpm")
        self.require_range("allocation_rpm_nominal", self.allocation_rpm_min,
                           self.allocation_rpm_max)
        self.speed_loop = SpeedLoop(self._speed_settings(), self.speed_ramp)
        self.pitch_loop = PitchLoop(self._pitch_settings())
        self._speed_tuning = self._tuning_values()
        self._allocator = None
        self._demand: tuple[float, float, float] | None = None
        self._next_allocation = start_time
        self._work = samples.workspace(self.speed_loop, self.pitch_loop)
        self._clock = self._work[samples.W_CLOCK:samples.W_CLOCK + samples.N_CLOCK]
        self._clock[samples.K_T0] = start_time
        self._clock[samples.K_TS] = self.sample_time
        self._u = self._work[samples.W_INPUTS:samples.W_INPUTS + samples.N_INPUTS]
        self._reals = self._work[samples.W_REALS:]
        self._integers, self._booleans = samples.output_arrays()
        self.require_finite_inputs()
        self.v_ref = self.v_ref_min
        self.enable = False
        self.direction = -1 if self.speed_setpoint_rpm < 0 else 1
        for j in (1, 2, 3):
            setattr(self, f"pulse_rate_{j}", 0.0)
            setattr(self, f"direction_{j}", 0)
        targets = target_displacements(self.collective_cmd, self.cyclic1_cmd, self.cyclic2_cmd)
        for j, target in enumerate(targets, start=1):
            setattr(self, f"L_target_{j}", float(target))
        self.pitch_in_position = False
        # The output arrays hold the outputs from now on (the samples only write them).
        values = _output_values(self)
        n_reals, n_integers = len(self._reals), len(self._integers)
        self._reals[:] = values[:n_reals]
        self._integers[:] = values[n_reals:n_reals + n_integers]
        self._booleans[:] = values[n_reals + n_integers:]
        # The kernels compiled (or loaded from numba's cache) now, by a call that runs no
        # sample, not in the first step: a paced run's wall clock starts after initialisation,
        # and the first step of a newly built FMU, compiling them, was 2-3 s late (HIL).
        samples.run_samples(float(start_time), 0.0, 0, self._work, self._integers,
                            self._booleans)
        if self.allocation_on:
            self._allocate(start_time)

    def _tuning_values(self) -> tuple[float, ...]:
        return _speed_tunables(self)

    # -- allocation -----------------------------------------------------------------------------

    def _allocate(self, t: float) -> None:
        """Solve the allocation for the current demand: only when it changed, at most once per
        ``allocation_period`` (an outer loop: the actuators need ~0.1 s to follow anyway)."""
        demand = (self.thrust_cmd, self.force_y_cmd, self.force_z_cmd)
        if demand == self._demand or t < self._next_allocation:
            return
        if self._allocator is None:
            # Imported here: the propeller model and the map are only needed in this mode.
            from ccpp_cosim.controller.allocation import ThrustAllocator
            self._allocator = ThrustAllocator(v_axial=self.allocation_v_axial,
                                              rpm_min=self.allocation_rpm_min,
                                              rpm_max=self.allocation_rpm_max,
                                              rpm_nominal=self.allocation_rpm_nominal,
                                              refine=self.allocation_refine)
        result = self._allocator.solve(*demand)
        self._demand = demand
        self._next_allocation = t + self.allocation_period - 1e-9 * self.sample_time
        self.collective_alloc = result.collective_deg
        self.cyclic1_alloc = result.cyclic1_deg
        self.cyclic2_alloc = result.cyclic2_deg
        self.speed_alloc_rpm = result.rpm
        self.thrust_achieved = result.thrust
        self.force_y_achieved = result.force_y
        self.force_z_achieved = result.force_z
        self.allocation_saturated = result.saturated

    # -- the samples of a step ------------------------------------------------------------------

    def _retune_if_changed(self) -> None:
        tuning = self._tuning_values()
        if tuning != self._speed_tuning:
            self.speed_loop.pid.retune(self._speed_settings())
            self._speed_tuning = tuning

    def _check_sample_inputs(self, inputs: list[float], settings: Sequence[float]) -> None:
        """ModelError for a knob, setting or manual pitch command a sample cannot take (the
        ``inputs`` as in the workspace); the pitch loop's targets for ``settings`` [deg]."""
        if not inputs[samples.U_RESET]:
            check_knob(inputs[samples.U_KNOB])
        self.pitch_loop.set_targets(settings)
        if inputs[samples.U_PITCH_MANUAL]:
            check_manual(inputs[samples.U_MANUAL_RATES:samples.U_MANUAL_RATES + 3],
                         [int(d) for d in inputs[samples.U_MANUAL_DIRECTIONS:
                                                 samples.U_MANUAL_DIRECTIONS + 3]])

    def _run(self, t: float, dt: float, limit: int) -> int:
        return samples.run_samples(t, dt, limit, self._work, self._integers, self._booleans)

    def step(self, t: float, dt: float) -> None:
        self._u[:] = _inputs(self)
        if self.step_fast(t, dt):
            _store_outputs(self, self._reals.tolist() + self._integers.tolist()
                           + self._booleans.tolist())

    def fast_interface(self) -> FastInterface:
        return FastInterface(self._u, samples.INPUT_NAMES,
                             ((self._reals, samples.REAL_OUTPUTS),
                              (self._integers, samples.INTEGER_OUTPUTS),
                              (self._booleans, samples.BOOLEAN_OUTPUTS)))

    def step_fast(self, t: float, dt: float) -> int:
        """As :meth:`Model.step_fast`; the number of samples run (0: the outputs held)."""
        inputs = self._u.tolist()
        if not all(map(math.isfinite, inputs)):
            self.publish_fast(outputs=False)
            self.require_finite_inputs()
        self._retune_if_changed()
        if not self.allocation_on:
            self._check_sample_inputs(inputs, inputs[samples.U_SETTINGS:samples.U_SETTINGS + 3])
            return self._run(t, dt, _ALL_SAMPLES)
        # The allocation may change the setpoint and settings at any sample: one at a time
        # (on the inputs as attributes, the setpoint input restored after).
        self.publish_fast(outputs=False)
        ran = 0
        while not math.isnan(t_k := samples.pending_sample(t, dt, self._clock)):
            self._allocate(t_k)
            self._u[samples.U_SETPOINT] = self.speed_alloc_rpm
            self._check_sample_inputs(inputs, _allocated_settings(self))
            ran += self._run(t, dt, 1)
        self._u[samples.U_SETPOINT] = inputs[samples.U_SETPOINT]
        return ran


_ALL_SAMPLES = 2 ** 62
_speed_tunables = values_getter(CcppController._SPEED_TUNABLES)
_inputs = values_getter(samples.INPUT_NAMES)
_store_outputs = values_setter(samples.OUTPUT_NAMES)
_output_values = values_getter(samples.OUTPUT_NAMES)
_allocated_settings = values_getter(("collective_alloc", "cyclic1_alloc", "cyclic2_alloc"))

