"""What the operator asked for, and the controller inputs it gives.

The operator's requests (modes, settings, setpoints, jogs) are kept whatever the arm state; the
inputs the controller gets (:meth:`OperatorState.controller_inputs`) are those requests passed
through one gate: disarmed (the state at start, after *disarm* and after an emergency stop) the
speed PID is held in reset (``speed_reset``: reference at ``v_ref_min``, drive disabled) and the
pitch loop in manual with no pulses (actuators held) — the rig's safe state, reached by the
controller's outputs in the communication step the gate closes in. Disarm and emergency stop
also clear the speed demands (setpoint, knob, thrust, side force) and stop every jog, so that
arming again never restarts the motor by itself.

A jog of N pulses at a rate R runs for a whole number of communication steps n = round(N /
(R·h)) ≥ 1 at the rate N/(n·h) (so exactly N pulses reach the drive, within R's rounding to
n steps; one step more where that rate would exceed the drives' 3200 pulse/s), then its
rate returns to zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ccpp_cosim.console.commands import PULSE_RATE_MAX, Action

#: The controller's operator inputs the console drives (docs/interface.md, the controller FMU).
CONTROLLER_INPUTS = (
    "speed_reset", "speed_manual", "speed_knob_V", "speed_setpoint_rpm",
    "pitch_manual", "collective_cmd", "cyclic1_cmd", "cyclic2_cmd",
    "manual_pulse_rate_1", "manual_pulse_rate_2", "manual_pulse_rate_3",
    "manual_direction_1", "manual_direction_2", "manual_direction_3",
    "allocation_on", "thrust_cmd", "force_y_cmd", "force_z_cmd",
)
#: The speed PID's gains, tunable parameters of the controller.
GAIN_PARAMETERS = {"kp": "speed_kp", "ki": "speed_ki", "kd": "speed_kd"}
SETTING_INPUTS = {"collective": "collective_cmd", "cyclic1": "cyclic1_cmd",
                  "cyclic2": "cyclic2_cmd"}


#: Actions that set one request: action → (attribute, the action's value).
_PLAIN = {"speed_mode": ("speed_manual", "manual"), "rpm": ("setpoint_rpm", "rpm"),
          "knob": ("knob_V", "volts"), "allocation": ("allocation_on", "on"),
          "thrust": ("thrust_N", "newtons")}


@dataclass
class Jog:
    """A running jog: ``rate`` [pulse/s] in ``direction`` until step ``end_step``."""

    rate: float
    direction: int
    end_step: int
    pulses: int


@dataclass
class OperatorState:
    """The operator's requests, the arm state, the running jogs and the PID gains [V/rpm…]."""

    gains: dict[str, float]
    armed: bool = False
    estopped: bool = False
    pitch_manual: bool = False
    settings_deg: dict[str, float] = field(
        default_factory=lambda: {"collective": 0.0, "cyclic1": 0.0, "cyclic2": 0.0})
    speed_manual: bool = False
    knob_V: float = 0.0
    setpoint_rpm: float = 0.0
    allocation_on: bool = False
    thrust_N: float = 0.0
    side_force_N: float = 0.0
    side_direction_deg: float = 0.0
    jogs: dict[int, Jog] = field(default_factory=dict)

    def apply(self, action: Action, step: int, h: float) -> str | None:
        """Take a checked control action at base step ``step`` (step length ``h`` [s]); a
        one-line reason if it is refused (the state then is unchanged)."""
        values = action.values
        name = action.name
        if name == "arm":
            self.armed, self.estopped = True, False
        elif name in ("disarm", "estop"):
            self.armed = False
            self.estopped = self.estopped or name == "estop"
            self.setpoint_rpm = self.knob_V = self.thrust_N = self.side_force_N = 0.0
            self.jogs.clear()
        elif name == "pitch_mode":
            self.pitch_manual = values["manual"]
            self.jogs.clear()
        elif name == "setting":
            self.settings_deg[values["name"]] = values["deg"]
        elif name == "jog":
            if not self.armed:
                return "jog refused: the console is disarmed (arm first)"
            if not self.pitch_manual:
                return "jog refused: pitch is in automatic (switch to manual first)"
            steps = max(1, round(values["pulses"] / (values["rate"] * h)))
            if values["pulses"] / (steps * h) > PULSE_RATE_MAX:
                steps += 1
            self.jogs[values["actuator"]] = Jog(values["pulses"] / (steps * h),
                                                values["direction"], step + steps,
                                                values["pulses"])
        elif name in _PLAIN:
            attribute, key = _PLAIN[name]
            setattr(self, attribute, values[key])
        elif name == "gains":
            self.gains.update({GAIN_PARAMETERS[k]: v for k, v in values.items()})
        elif name == "side_force":
            self.side_force_N = values["magnitude"]
            self.side_direction_deg = values["direction_deg"]
        return None

    def end_jogs(self, step: int) -> bool:
        """Stop the jogs whose last step is done at ``step``; True if any stopped."""
        done = [j for j, jog in self.jogs.items() if jog.end_step <= step]
        for j in done:
            del self.jogs[j]
        return bool(done)

    def controller_inputs(self) -> dict[str, float | int | bool]:
        """The controller inputs these requests give, through the arm gate."""
        angle = math.radians(self.side_direction_deg)
        inputs: dict[str, float | int | bool] = {
            "speed_reset": not self.armed,
            "speed_manual": self.speed_manual,
            "speed_knob_V": self.knob_V,
            "speed_setpoint_rpm": self.setpoint_rpm,
            "pitch_manual": self.pitch_manual or not self.armed,
            "allocation_on": self.allocation_on,
            "thrust_cmd": self.thrust_N,
            "force_y_cmd": self.side_force_N * math.cos(angle),
            "force_z_cmd": self.side_force_N * math.sin(angle),
        }
        for setting, variable in SETTING_INPUTS.items():
            inputs[variable] = self.settings_deg[setting]
        for j in (1, 2, 3):
            jog = self.jogs.get(j) if self.armed else None
            inputs[f"manual_pulse_rate_{j}"] = jog.rate if jog else 0.0
            inputs[f"manual_direction_{j}"] = jog.direction if jog else 0
        return inputs
