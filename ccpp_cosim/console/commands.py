"""The operator's actions: checked where they are made, queued, applied by the stepping thread.

An action is a name and its values, e.g. ``Action("setting", {"name": "collective", "deg":
12.5})``. :func:`checked` turns what a page sends into an action with values of the right type
and range, or raises :class:`ConsoleInputError` with one line naming the value and why; nothing
reaches the controller unchecked. :class:`CommandQueue` is the only thing the page and the
stepping thread share for commands: the page puts, the stepping thread takes everything queued
at the next communication step, so a page never holds up a step.

Ranges: blade settings within the linkage's (±29° collective, ±20° each cyclic,
:data:`ccpp_cosim.linkage.settings.SETTING_LIMITS_DEG`); a jog of 1 pulse up to the actuator's
whole travel (1.4 in = 4480 pulses) at up to the drives' 3200 pulse/s; the amplifier reference
0–10 V; the speed setpoint within ±:data:`RPM_LIMIT`; gains ≥ 0; an axial thrust within
±:data:`THRUST_LIMIT`, a side force of 0–:data:`SIDE_FORCE_LIMIT`; a run speed factor within
(0, :data:`SPEED_FACTOR_MAX`].
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from ccpp_cosim.linkage.settings import SETTING_LIMITS_DEG, SETTING_NAMES

RPM_LIMIT = 1000.0            # rpm: the console's speed setpoint limit (the rig runs 0-700 rpm)
KNOB_RANGE_V = (0.0, 10.0)    # V: the amplifier's reference
PULSE_RATE_MAX = 3200.0       # pulse/s: the stepper drives' maximum (1 in/s)
JOG_PULSES_MAX = 4480         # pulses: an actuator's whole travel, 1.4 in at 3200 pulse/in
THRUST_LIMIT = 200.0          # N
SIDE_FORCE_LIMIT = 50.0       # N
SPEED_FACTOR_MAX = 100.0      # run speed over real time

#: Actions that act on the controller (recorded as events); the rest steer the run itself.
CONTROL_ACTIONS = frozenset({"arm", "disarm", "estop", "pitch_mode", "setting", "jog",
                             "speed_mode", "rpm", "knob", "gains", "allocation", "thrust",
                             "side_force"})
RUN_ACTIONS = frozenset({"pause", "resume", "single_step", "speed", "stop"})


class ConsoleInputError(ValueError):
    """A bad value from the operator or a client: one line naming it and why."""


@dataclass(frozen=True)
class Action:
    """One operator action: ``name``, checked ``values``, the ``client`` that sent it and the
    wall time [s since the epoch] it was sent."""

    name: str
    values: dict[str, Any] = field(default_factory=dict)
    client: str = "console"
    sent: float = field(default_factory=time.time)


def _number(values: dict[str, Any], key: str, low: float, high: float, unit: str) -> float:
    raw = values.get(key)
    if isinstance(raw, bool) or raw is None:
        raise ConsoleInputError(f"{key} = {raw!r} must be a number [{unit}]")
    try:
        value = float(raw)
    except (TypeError, ValueError):
        raise ConsoleInputError(f"{key} = {raw!r} must be a number [{unit}]") from None
    if not math.isfinite(value) or not low <= value <= high:
        raise ConsoleInputError(f"{key} = {raw!r} is outside {low:g} to {high:g} {unit}")
    return value


def _whole(values: dict[str, Any], key: str, low: int, high: int, unit: str) -> int:
    value = _number(values, key, low, high, unit)
    if value != int(value):
        raise ConsoleInputError(f"{key} = {values.get(key)!r} must be a whole number [{unit}]")
    return int(value)


def _flag(values: dict[str, Any], key: str) -> bool:
    raw = values.get(key)
    if not isinstance(raw, bool):
        raise ConsoleInputError(f"{key} = {raw!r} must be true or false")
    return raw


def checked(name: str, values: dict[str, Any] | None = None, client: str = "console") -> Action:
    """The action ``name`` with its values checked and converted; ConsoleInputError if not."""
    values = dict(values or {})
    if name in ("arm", "disarm", "estop", "pause", "resume", "single_step", "stop"):
        clean: dict[str, Any] = {}
    elif name == "pitch_mode" or name == "speed_mode":
        clean = {"manual": _flag(values, "manual")}
    elif name == "allocation":
        clean = {"on": _flag(values, "on")}
    elif name == "setting":
        setting = values.get("name")
        if setting not in SETTING_NAMES:
            raise ConsoleInputError(f"name = {setting!r} is not a blade setting "
                                    f"({', '.join(SETTING_NAMES)})")
        limit = SETTING_LIMITS_DEG[SETTING_NAMES.index(setting)]
        clean = {"name": setting, "deg": _number(values, "deg", -limit, limit, "deg")}
    elif name == "jog":
        direction = values.get("direction")
        if direction not in (1, -1) or isinstance(direction, bool):
            raise ConsoleInputError(f"direction = {direction!r} must be +1 (extend) or -1 "
                                    "(retract)")
        clean = {"actuator": _whole(values, "actuator", 1, 3, ""),
                 "pulses": _whole(values, "pulses", 1, JOG_PULSES_MAX, "pulse"),
                 "direction": direction,
                 "rate": _number(values, "rate", 1.0, PULSE_RATE_MAX, "pulse/s")}
    elif name == "rpm":
        clean = {"rpm": _number(values, "rpm", -RPM_LIMIT, RPM_LIMIT, "rpm")}
    elif name == "knob":
        clean = {"volts": _number(values, "volts", *KNOB_RANGE_V, "V")}
    elif name == "gains":
        units = {"kp": "V/rpm", "ki": "V/(rpm.s)", "kd": "V.s/rpm"}
        clean = {key: _number(values, key, 0.0, 1e3, unit) for key, unit in units.items()
                 if key in values}
        if not clean:
            raise ConsoleInputError("gains: give kp, ki or kd")
    elif name == "thrust":
        clean = {"newtons": _number(values, "newtons", -THRUST_LIMIT, THRUST_LIMIT, "N")}
    elif name == "side_force":
        clean = {"magnitude": _number(values, "magnitude", 0.0, SIDE_FORCE_LIMIT, "N"),
                 "direction_deg": _number(values, "direction_deg", -360.0, 360.0, "deg")}
    elif name == "speed":
        clean = {"factor": _number(values, "factor", 1e-3, SPEED_FACTOR_MAX, "x real time")}
    else:
        known = ", ".join(sorted(CONTROL_ACTIONS | RUN_ACTIONS))
        raise ConsoleInputError(f"unknown action {name!r} (known: {known})")
    return Action(name, clean, client)


class CommandQueue:
    """Actions from any thread, taken all at once by the stepping thread (never blocking it)."""

    def __init__(self) -> None:
        self._items: deque[Action] = deque()
        self._ready = threading.Condition()

    def put(self, action: Action) -> None:
        with self._ready:
            self._items.append(action)
            self._ready.notify_all()

    def take_all(self) -> list[Action]:
        """Everything queued, oldest first (empty if nothing is)."""
        with self._ready:
            items = list(self._items)
            self._items.clear()
        return items

    def wait(self, timeout: float) -> bool:
        """Block up to ``timeout`` [s] for an action to arrive; True if one is queued."""
        with self._ready:
            if not self._items:
                self._ready.wait(timeout)
            return bool(self._items)
