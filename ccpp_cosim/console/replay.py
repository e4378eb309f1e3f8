"""The operator's run as a system file: ``ccpp-cosim run FILE`` replays it in simulation.

The file is the system the console ran (components with their parameters and start values,
connections, outputs, plots, the ``[hil]`` table), with the step it ran at, a stop time at the
time the console stopped and, as its ``[[events]]``, every controller input and tunable parameter
the console set, at the start of the communication step it was applied in. The master applies an
event at the first communication point at or after its time; the times written are those points
themselves (``repr`` of the float, exact), so the replay applies each value before the same step
the console did and gives the same results. For a hardware-in-the-loop run the file is the
simulated system (the plant models in place of the rig) with the controller settings of its
``[hil]`` table, for ``ccpp-cosim compare`` against the rig's run.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from ccpp_cosim.master.spec import Event, SystemSpec


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"cannot write {value!r} ({type(value).__name__}) in TOML")


def _key(key: str) -> str:
    return key if key.replace("_", "").replace("-", "").isalnum() else json.dumps(key)


def replay_text(system: SystemSpec, events: list[Event], stop_time: float,
                comment: str = "") -> str:
    """The system file (TOML) of ``system`` with ``events`` and ``stop_time`` [s]."""
    lines = [f"# {line}" for line in comment.splitlines()] + [""] if comment else []
    lines += ["[system]", f"name = {_value(system.name + '-replay')}",
              f"description = {_value(system.description or system.name)}",
              f"step = {_value(float(system.step))}",
              f"stop_time = {_value(float(stop_time))}",
              f"start_time = {_value(float(system.start_time))}",
              f"algorithm = {_value(system.algorithm)}", ""]
    for component in system.components:
        lines.append(f"[components.{component.name}]")
        for key in ("fmu", "model"):
            if getattr(component, key) is not None:
                lines.append(f"{key} = {_value(getattr(component, key))}")
        if component.parameters:
            lines.append(f"parameters = {_value(component.parameters)}")
        if component.start:
            lines.append(f"start = {_value(component.start)}")
        if component.rate != 1:
            lines.append(f"rate = {component.rate}")
        lines.append("")
    for connection in system.connections:
        lines += ["[[connections]]", f"from = {_value('.'.join(connection.source))}",
                  f"to = {_value('.'.join(connection.target))}"]
    for event in events:
        lines += ["[[events]]", f"time = {_value(float(event.time))}",
                  f"set = {_value('.'.join(event.target))}", f"value = {_value(event.value)}"]
    lines += ["", "[outputs]", f"decimation = {system.decimation}"]
    if system.outputs:
        lines.append(f"signals = {_value(list(system.outputs))}")
    if system.full_rate is not None:
        lines.append(f"full_rate = {_value(list(system.full_rate))}")
    for plot in system.plots:
        lines += ["", "[[plots]]", f"title = {_value(plot.title)}",
                  f"panels = {_value([list(p) for p in plot.panels])}"]
        if plot.kind != "time":
            lines.append(f"kind = {_value(plot.kind)}")
        if plot.window is not None:
            lines.append(f"window = {_value(list(plot.window))}")
    if system.hil is not None:
        lines += ["", "[hil]", f"replaces = {_value(list(system.hil.replaces))}"]
        if system.hil.parameters:
            lines.append(f"parameters = {_value(system.hil.parameters)}")
        if system.hil.step is not None:
            lines.append(f"step = {_value(float(system.hil.step))}")
    return "\n".join(lines) + "\n"


def write_replay(path: Path, system: SystemSpec, events: list[Event], stop_time: float,
                 comment: str = "") -> Path:
    path.write_text(replay_text(system, events, stop_time, comment), encoding="utf-8")
    return path
