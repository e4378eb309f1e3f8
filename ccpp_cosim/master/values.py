"""Values checked before the first step: every parameter, start value and event value of a
system converted to its variable's type and checked against its range and enumeration.

A value comes from the system file, an SSP parameter set or an override (``--set``, a sweep);
each problem names where it came from, the item and the value, and all of them are reported
together (:class:`ccpp_cosim.master.errors.ConnectionCheckError`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

from ccpp_cosim.master.components import Component, VarInfo
from ccpp_cosim.master.spec import Scalar, SystemSpec, value_key

_TRUE, _FALSE = ("true", "1"), ("false", "0")


def _kind(var: VarInfo) -> str:
    return "Enumeration" if var.items is not None else var.type


def convert(value: Any, var: VarInfo) -> tuple[Scalar | None, str | None]:
    """``value`` as the Python scalar of ``var``'s type: (converted, None), or (None, why not)."""
    kind = _kind(var)
    if kind == "Boolean":
        if isinstance(value, bool):
            return value, None
        if isinstance(value, int) and value in (0, 1):
            return bool(value), None
        if isinstance(value, str) and value.strip().lower() in _TRUE + _FALSE:
            return value.strip().lower() in _TRUE, None
        return None, "is not a Boolean (true or false)"
    if kind == "String":
        if isinstance(value, str):
            return value, None
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return str(value), None
        return None, "is not a String"
    if kind == "Enumeration":
        assert var.items is not None
        listed = ", ".join(f"{name} = {number}" for name, number in var.items.items())
        if isinstance(value, str) and value in var.items:
            return var.items[value], None
        if (isinstance(value, (int, float)) and not isinstance(value, bool)
                and value in var.items.values()):
            return int(value), None
        return None, f"is not one of the enumeration's items ({listed})"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None, f"is not a number ({var.name} is a{'n' if kind == 'Integer' else ''} {kind})"
    if kind == "Integer":
        if not math.isfinite(value) or float(value) != int(value):
            return None, "is not a whole number (an Integer)"
        value = int(value)
        if not -2**31 <= value < 2**31:
            return None, "does not fit a 32-bit Integer"
    else:
        value = float(value)
    if var.minimum is not None and value < var.minimum:  # NaN passes: the model judges it
        return None, f"is below the minimum {var.minimum:g}"
    if var.maximum is not None and value > var.maximum:
        return None, f"is above the maximum {var.maximum:g}"
    return value, None


def shown(value: Any) -> str:
    """A value as it would be written in a system file."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace('"', '\\"') + '"'
    return repr(value)


def _where(system: SystemSpec, key: str, item: str) -> str:
    if key in system.origins:
        return system.origins[key]
    return f"{system.path}: {item}" if system.path else item


def check_values(system: SystemSpec, components: Mapping[str, Component]
                 ) -> tuple[SystemSpec, list[str]]:
    """The system with every value converted to its variable's type, and every problem found."""
    problems: list[str] = []

    def checked(key: str, item: str, var: VarInfo | None, value: Any) -> Any:
        if var is None:
            return value  # a missing variable is reported with its name by the other checks
        if var.causality not in ("parameter", "input") and not key.count("@"):
            problems.append(f"{_where(system, key, item)}: {var.name} is "
                            f"{'an' if var.causality[0] in 'aeiou' else 'a'} {var.causality}, "
                            "which cannot be set")
            return value
        converted, why = convert(value, var)
        if why is not None:
            problems.append(f"{_where(system, key, item)}: {shown(value)} {why}")
            return value
        return converted

    specs = []
    for spec in system.components:
        variables = components[spec.name].variables
        sections = {}
        for section in ("parameters", "start"):
            values = getattr(spec, section)
            sections[section] = {
                name: checked(f"{spec.name}.{name}", f"components.{spec.name}.{section}.{name}",
                              variables.get(name), value) for name, value in values.items()}
        specs.append(replace(spec, **sections))
    events = []
    for event in system.events:
        component, variable = event.target
        var = components[component].variables.get(variable) if component in components else None
        value = checked(value_key(event.target, event.time),
                        f"event at {event.time:g} s setting {component}.{variable}", var,
                        event.value)
        events.append(replace(event, value=value))
    return system.with_changes(components=tuple(specs), events=tuple(events)), problems


def missing_parameters(system: SystemSpec, components: Mapping[str, Component]) -> list[str]:
    """Parameters and start values naming a variable the component does not have."""
    problems = []
    for spec in system.components:
        variables = components[spec.name].variables
        for section in ("parameters", "start"):
            for name, value in getattr(spec, section).items():
                if name not in variables:
                    settable = sorted(v.name for v in variables.values()
                                      if v.causality in ("parameter", "input"))
                    where = _where(system, f"{spec.name}.{name}",
                                   f"components.{spec.name}.{section}.{name}")
                    problems.append(f"{where}: {spec.name} has no variable {name!r} "
                                    f"(parameters and inputs: {', '.join(settable)})")
    return problems
