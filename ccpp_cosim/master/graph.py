"""Connection checks, unit conversions on connections, and the Gauss–Seidel order of a system."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from ccpp_cosim.master.components import BUS_TYPES, Component
from ccpp_cosim.master.spec import Connection, Event
from ccpp_cosim.units import UNITS, BaseUnit


def a_or_an(word: str) -> str:
    return f"{'an' if word[:1].lower() in 'aeiou' else 'a'} {word}"


def _definition(component: Component, unit: str) -> BaseUnit | None:
    return component.units.get(unit) or UNITS.get(unit)


def unit_conversion(source: Component, source_unit: str, target: Component,
                    target_unit: str) -> tuple[float, float] | None:
    """(scale, offset) with target value = scale * source value + offset, when both units are
    defined (the component's UnitDefinitions, else ccpp_cosim.units) on the same base units;
    None otherwise."""
    a, b = _definition(source, source_unit), _definition(target, target_unit)
    if a is None or b is None:
        return None
    exponents = lambda u: {k: v for k, v in u.exponents.items() if v}  # noqa: E731
    if exponents(a) != exponents(b):
        return None
    return a.factor / b.factor, (a.offset - b.offset) / b.factor


def conversions(components: Mapping[str, Component], connections: Sequence[Connection]
                ) -> dict[Connection, tuple[float, float]]:
    """The connections between different units of the same base units, with their conversion."""
    found = {}
    for connection in connections:
        source = components[connection.source[0]]
        target = components[connection.target[0]]
        s_var = source.variables.get(connection.source[1])
        t_var = target.variables.get(connection.target[1])
        if (s_var is not None and t_var is not None and s_var.unit and t_var.unit
                and s_var.unit != t_var.unit):
            conversion = unit_conversion(source, s_var.unit, target, t_var.unit)
            if conversion is not None and conversion != (1.0, 0.0):
                found[connection] = conversion
    return found


def check_connections(components: Mapping[str, Component], connections: Sequence[Connection],
                      events: Sequence[Event] = (), outputs: Sequence[str] = (),
                      plotted: Sequence[tuple[str, str]] = (), origin: str = "") -> list[str]:
    """Every problem with the connections, events, recorded and plotted signals (``plotted``:
    (where, signal) pairs), one sentence each; ``origin``, the system file, begins each but
    the plots' (their ``where`` says it)."""
    problems: list[str] = []
    driven: dict[tuple[str, str], Connection] = {}

    def variable(end: str, signal: tuple[str, str], connection: object) -> object:
        component = components[signal[0]]
        var = component.variables.get(signal[1])
        if var is None:
            problems.append(f"{connection}: {signal[0]} has no variable {signal[1]!r}")
        return var

    for connection in connections:
        source = variable("from", connection.source, connection)
        target = variable("to", connection.target, connection)
        if source is None or target is None:
            continue
        if source.causality != "output":
            problems.append(f"{connection}: {'.'.join(connection.source)} is "
                            f"{a_or_an(source.causality)}, not an output")
        if target.causality != "input":
            problems.append(f"{connection}: {'.'.join(connection.target)} is "
                            f"{a_or_an(target.causality)}, not an input")
        if source.type != target.type:
            problems.append(f"{connection}: type {source.type} does not match {target.type}")
        elif (source.items or None) != (target.items or None):
            problems.append(f"{connection}: the enumerations' items differ")
        if source.unit and target.unit and source.unit != target.unit and (
                source.type != "Real" or unit_conversion(
                    components[connection.source[0]], source.unit,
                    components[connection.target[0]], target.unit) is None):
            problems.append(f"{connection}: unit {source.unit} does not match {target.unit}")
        if connection.target in driven:
            problems.append(f"{connection}: {'.'.join(connection.target)} is already driven by "
                            f"{'.'.join(driven[connection.target].source)}")
        driven[connection.target] = connection

    for event in events:
        name = ".".join(event.target)
        var = components[event.target[0]].variables.get(event.target[1])
        if var is None:
            problems.append(f"event at {event.time} s: {event.target[0]} has no variable "
                            f"{event.target[1]!r}")
        elif var.causality == "input" and event.target in driven:
            problems.append(f"event at {event.time} s: {name} is driven by a connection")
        elif var.causality == "parameter" and var.variability != "tunable":
            problems.append(f"event at {event.time} s: parameter {name} is not tunable")
        elif var.causality not in ("input", "parameter"):
            problems.append(f"event at {event.time} s: {name} is {a_or_an(var.causality)}, "
                            "which cannot be set")

    for signal in outputs:
        component, _, name = signal.partition(".")
        var = components[component].variables.get(name)
        if var is None:
            problems.append(f"outputs: {component} has no variable {name!r}")
        elif var.causality not in ("output", "input") or var.type not in BUS_TYPES:
            problems.append(f"outputs: {signal} is {a_or_an(var.causality)}, not a recordable "
                            "input or output")
    if origin:  # the file the connections, events and outputs came from
        problems = [f"{origin}: {problem}" for problem in problems]
    for where, signal in plotted:
        component, _, name = signal.partition(".")
        var = components[component].variables.get(name) if component in components else None
        if var is None:
            problems.append(f"{where}: {signal}: "
                            + (f"{component} has no variable {name!r}" if component in components
                               else f"the system has no component {component!r}"))
        elif var.type == "String":
            problems.append(f"{where}: {signal} is a String, which cannot be plotted")
        elif var.causality != "output" and not (outputs and var.causality == "input"):
            problems.append(f"{where}: {signal} is {a_or_an(var.causality)}, not an output")
    return problems


def gauss_seidel_order(names: Sequence[str], connections: Sequence[Connection]) -> list[str]:
    """Components ordered so that each comes after the ones feeding it.

    Kahn's algorithm with ties broken by declaration order; a cycle is broken at its first
    declared member, whose inputs from later members then lag by one step.
    """
    upstream: dict[str, set[str]] = {name: set() for name in names}
    for connection in connections:
        source, target = connection.source[0], connection.target[0]
        if source != target:
            upstream[target].add(source)
    order: list[str] = []
    remaining = list(names)
    while remaining:
        ready = [name for name in remaining if not (upstream[name] - set(order))]
        chosen = ready[0] if ready else remaining[0]
        order.append(chosen)
        remaining.remove(chosen)
    return order
