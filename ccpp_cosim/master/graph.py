"""Connection checks and the Gauss–Seidel order of a system."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from ccpp_cosim.master.components import Component
from ccpp_cosim.master.spec import Connection, Event


def check_connections(components: Mapping[str, Component], connections: Sequence[Connection],
                      events: Sequence[Event] = (), outputs: Sequence[str] = (),
                      plotted: Sequence[str] = ()) -> list[str]:
    """Every problem with the connections, events and recorded signals, one sentence each."""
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
            problems.append(f"{connection}: {'.'.join(connection.source)} is a "
                            f"{source.causality}, not an output")
        if target.causality != "input":
            problems.append(f"{connection}: {'.'.join(connection.target)} is a "
                            f"{target.causality}, not an input")
        if source.type != target.type:
            problems.append(f"{connection}: type {source.type} does not match {target.type}")
        if source.unit and target.unit and source.unit != target.unit:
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
            problems.append(f"event at {event.time} s: {name} is a {var.causality}")

    for signal in outputs:
        component, _, name = signal.partition(".")
        var = components[component].variables.get(name)
        if var is None:
            problems.append(f"outputs: {component} has no variable {name!r}")
        elif var.causality not in ("output", "input") or var.type not in ("Real", "Integer",
                                                                            "Boolean"):
            problems.append(f"outputs: {signal} is not a recordable input or output")
    recorded = set(outputs)
    for signal in plotted:
        component, _, name = signal.partition(".")
        if recorded:
            if signal not in recorded:
                problems.append(f"plots: {signal} is not among the recorded outputs.signals")
            continue
        var = components[component].variables.get(name) if component in components else None
        if var is None or var.causality != "output":
            problems.append(f"plots: {signal} is not an output of the system")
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
