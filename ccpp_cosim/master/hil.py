"""Hardware in the loop: the same system with the real rig in place of its plant components.

The system file's ``[hil]`` table names the components the rig replaces. The swap removes them
with their internal connections and puts one hardware-proxy component (``fmus/hwproxy``) in
their place; every connection that crossed between the rig and the rest of the system now ends
on the proxy's variable of the same name (the rig interface, docs/interface.md), so the
controller and its connections do not change. Recorded signals and plots of replaced components
are kept where the proxy has the same variable, dropped otherwise. ``[hil] step`` sets the
communication step with the rig (a serial link exchanges a frame pair per step: at 115200 baud
that takes 5.4 ms, so the default system runs the rig at 10 ms); a step given on the command line
(``--step``, recorded as an override of ``system.step``) takes precedence. A step the rig would
refuse (above the limits table's ``dt_us``) is refused here, before anything runs.

``[hil] parameters`` go to the proxy, except names of the form ``component.parameter``: those set
a parameter of a component that stays (``"controller.speed_kp"``: gains chosen for the link's
delay), unless the same name was set on the command line (``--set``), which wins.
"""

from __future__ import annotations

from typing import Any

from ccpp_cosim.hw.protocol import DT_MAX, TIME_LSB
from ccpp_cosim.master.errors import SystemFileError
from ccpp_cosim.master.spec import ComponentSpec, Connection, PlotSpec, SystemSpec, apply_values
from ccpp_cosim.master.subsystem import split

PROXY = "rig"
PROXY_FMU = "hwproxy"


def swap_in_proxy(system: SystemSpec, port: str, **proxy_parameters: Any) -> SystemSpec:
    """The system with its ``[hil]`` components replaced by a proxy talking to ``port``."""
    if system.hil is None:
        raise SystemFileError(system.path, "hil", "this system has no [hil] table naming the "
                              "components the rig replaces")
    members = system.hil.replaces
    _, inward, outward = split(system, members)

    def retarget(end: tuple[str, str]) -> tuple[str, str]:
        return (PROXY, end[1]) if end[0] in members else end

    connections = [c for c in system.connections
                   if not (c.source[0] in members or c.target[0] in members)]
    connections += [Connection(retarget(c.source), retarget(c.target)) for c in inward + outward]
    proxy_names = {c.target[1] for c in inward} | {c.source[1] for c in outward}

    def kept(signal: str) -> str | None:
        component, _, variable = signal.partition(".")
        if component not in members:
            return signal
        return f"{PROXY}.{variable}" if variable in proxy_names else None

    outputs = tuple(s for s in (kept(s) for s in system.outputs) if s is not None)
    plots = []
    for plot in system.plots:
        panels = tuple(p for p in (tuple(s for s in (kept(s) for s in panel) if s)
                                   for panel in plot.panels) if p)
        if panels:
            plots.append(PlotSpec(plot.title, panels))
    own = {k: v for k, v in system.hil.parameters.items() if "." not in k}
    proxy = ComponentSpec(PROXY, fmu=PROXY_FMU,
                          parameters={**own, **proxy_parameters, "port": port})
    system = with_component_settings(system)
    return system.with_changes(
        name=f"{system.name}-hil",
        step=rig_step(system),
        components=tuple(c for c in system.components if c.name not in members) + (proxy,),
        connections=tuple(connections),
        events=tuple(e for e in system.events if e.target[0] not in members),
        outputs=outputs, plots=tuple(plots))


def rig_step(system: SystemSpec) -> float:
    """The communication step with the rig [s]: an override of ``system.step`` (``--step``),
    else ``[hil] step``, else the system's step; refused if the rig cannot take it."""
    assert system.hil is not None
    overridden = any(name == "system.step" for name, _ in system.overrides)
    step = system.step if overridden else (system.hil.step or system.step)
    where = "--step" if overridden else ("hil.step" if system.hil.step else "system.step")
    if not TIME_LSB <= step <= DT_MAX:
        raise SystemFileError(system.path, where, f"step = {step!r} s: the rig accepts "
                              f"{TIME_LSB:g} to {DT_MAX:g} s (PROTOCOL.md, limits)")
    return step


def with_component_settings(system: SystemSpec) -> SystemSpec:
    """``system`` with the ``component.parameter`` entries of its ``[hil] parameters`` set on
    the components that stay with the rig in the loop (``"controller.speed_kp"``: gains chosen
    for the link's delay); a name also set on the command line (``--set``) keeps that value.

    Used by :func:`swap_in_proxy` and by anything that runs the same system simulated with the
    rig's settings (the console's replay of a rig run). Raises :class:`SystemFileError` for an
    entry naming a component the system lacks or one the rig replaces.
    """
    assert system.hil is not None
    overridden = {name for name, _ in system.overrides}
    names = {c.name for c in system.components}
    settings = {}
    for key, value in system.hil.parameters.items():
        component, dot, _ = key.partition(".")
        if not dot:
            continue
        if component not in names or component in system.hil.replaces:
            raise SystemFileError(system.path, f"hil.parameters.{key}",
                                  f"no component {component!r} that stays with the rig in the loop")
        if key not in overridden:
            settings[key] = value
    return apply_values(system, settings, source="[hil]") if settings else system
