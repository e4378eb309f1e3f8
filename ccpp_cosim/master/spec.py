"""System descriptions: components, parameters, connections, events, step and outputs.

A system is a TOML (or JSON) file; ``docs/system-file.md`` documents every key with an example.
:func:`load_system` turns it into a :class:`SystemSpec`; any mistake raises
:class:`SystemFileError` naming the file and the item.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

from ccpp_cosim.master.errors import SystemFileError

Algorithm = Literal["jacobi", "gauss-seidel"]
Scalar = float | int | bool | str


@dataclass(frozen=True)
class ComponentSpec:
    """One component: an FMU (file, wrapper script or catalog name) and/or a model class.

    ``fmu`` may be a path to a ``.fmu`` file, a path to an FMU wrapper script ``*_fmu.py`` (built
    on demand), or the name of a folder under ``fmus/`` (``"bldc"``). ``model`` is
    ``"module:Class"`` of a :class:`ccpp_cosim.model.Model`, run in process. A component with a
    wrapper or catalog name runs either way; one with only a ``.fmu`` file runs only as an FMU.
    ``rate`` makes the component step every ``rate`` base steps.
    """

    name: str
    fmu: str | None = None
    model: str | None = None
    parameters: dict[str, Scalar] = field(default_factory=dict)
    start: dict[str, Scalar] = field(default_factory=dict)
    rate: int = 1


@dataclass(frozen=True)
class Connection:
    """``source`` output → ``target`` input, both as (component, variable)."""

    source: tuple[str, str]
    target: tuple[str, str]

    def __str__(self) -> str:
        return f"{'.'.join(self.source)} -> {'.'.join(self.target)}"


@dataclass(frozen=True)
class Event:
    """At ``time`` (s), set ``target`` (component, variable) to ``value``: an input that no
    connection drives, or a tunable parameter."""

    time: float
    target: tuple[str, str]
    value: Scalar


@dataclass(frozen=True)
class PlotSpec:
    """One figure: a title and the signals (``component.variable``) in each panel.

    ``kind = "time"``: signals against time, optionally only over ``window`` (start, stop) [s];
    ``kind = "polar"``: each panel lists (x, y) pairs of signals, drawn as the vector's
    magnitude against its direction atan2(y, x) (e.g. a side force F_y + i F_z).
    """

    title: str
    panels: tuple[tuple[str, ...], ...]
    kind: Literal["time", "polar"] = "time"
    window: tuple[float, float] | None = None


@dataclass(frozen=True)
class HilSpec:
    """Which components the real rig replaces, and parameters for its proxy."""

    replaces: tuple[str, ...]
    parameters: dict[str, Scalar] = field(default_factory=dict)
    step: float | None = None  # communication step with the rig [s]; default: the system's


@dataclass(frozen=True)
class SystemSpec:
    name: str
    components: tuple[ComponentSpec, ...]
    connections: tuple[Connection, ...]
    step: float
    stop_time: float
    start_time: float = 0.0
    algorithm: Algorithm = "gauss-seidel"
    events: tuple[Event, ...] = ()
    outputs: tuple[str, ...] = ()  # empty: every output of every component
    decimation: int = 1
    #: (start, stop) [s] within which every step is written whatever the decimation.
    full_rate: tuple[float, float] | None = None
    plots: tuple[PlotSpec, ...] = ()
    description: str = ""
    hil: HilSpec | None = None
    path: Path | None = None
    #: Values set over the file's (``--set``, a sweep's values), in the order given.
    overrides: tuple[tuple[str, Scalar], ...] = ()
    #: Where a value came from when not from the system file itself, by value key
    #: (``component.variable``, or ``component.variable@time`` for an event): ``--set x``, an
    #: SSP parameter set's file and item.
    origins: dict[str, str] = field(default_factory=dict)

    def component(self, name: str) -> ComponentSpec:
        for spec in self.components:
            if spec.name == name:
                return spec
        raise KeyError(name)

    def with_changes(self, **changes: Any) -> "SystemSpec":
        return replace(self, **changes)


def _signal(text: Any, path: Path | None, item: str) -> tuple[str, str]:
    if not isinstance(text, str) or text.count(".") != 1 or not all(text.split(".")):
        raise SystemFileError(path, item, f"{text!r} is not of the form 'component.variable'")
    component, variable = text.split(".")
    return component, variable


def _positive(value: Any, path: Path | None, item: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
            math.isfinite(value) and value > 0):
        raise SystemFileError(path, item, f"{value!r} must be a positive number")
    return float(value)


def _table(value: Any, path: Path | None, item: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise SystemFileError(path, item, "must be a table of name = value")
    for key, val in value.items():
        if not isinstance(val, (int, float, bool, str)):
            raise SystemFileError(path, f"{item}.{key}", f"{val!r} is not a scalar value")
    return dict(value)


_COMPONENT_KEYS = {"fmu", "model", "parameters", "start", "rate"}
_SYSTEM_KEYS = {"name", "description", "step", "stop_time", "start_time", "algorithm"}
_TOP_KEYS = {"system", "components", "connections", "events", "outputs", "plots", "hil"}


def known_table(raw: Any, item: str, known: set[str] | frozenset[str], path: Path | None,
                error: type[SystemFileError] = SystemFileError) -> dict[str, Any]:
    """``raw`` if it is a table of known keys, else ``error`` naming the first unknown key."""
    if not isinstance(raw, dict):
        raise error(path, item, "must be a table")
    unknown = set(raw) - known
    if unknown:
        raise error(path, f"{item}.{sorted(unknown)[0]}",
                    f"unknown key (known: {', '.join(sorted(known))})")
    return raw


def _component(name: str, raw: Any, path: Path | None) -> ComponentSpec:
    item = f"components.{name}"
    if not name.isidentifier():
        raise SystemFileError(path, item, "component names must be identifiers")
    known_table(raw, item, _COMPONENT_KEYS, path)
    fmu, model = raw.get("fmu"), raw.get("model")
    if fmu is None and model is None:
        raise SystemFileError(path, item, "needs 'fmu' or 'model'")
    for key, value in (("fmu", fmu), ("model", model)):
        if value is not None and not isinstance(value, str):
            raise SystemFileError(path, f"{item}.{key}", f"{value!r} must be a string")
    if model is not None and model.count(":") != 1:
        raise SystemFileError(path, f"{item}.model", f"{model!r} is not 'module:Class'")
    if fmu is not None and path is not None and (fmu.endswith(".fmu") or fmu.endswith(".py")):
        candidate = Path(fmu)
        if not candidate.is_absolute():
            fmu = str((path.parent / candidate).resolve())
    rate = raw.get("rate", 1)
    if isinstance(rate, bool) or not isinstance(rate, int) or rate < 1:
        raise SystemFileError(path, f"{item}.rate", f"{rate!r} must be a whole number ≥ 1")
    return ComponentSpec(name, fmu, model, _table(raw.get("parameters", {}), path,
                                                   f"{item}.parameters"),
                         _table(raw.get("start", {}), path, f"{item}.start"), rate)


def _plots(raw: Any, path: Path | None) -> tuple[PlotSpec, ...]:
    if not isinstance(raw, list):
        raise SystemFileError(path, "plots", "must be a list of tables with 'title' and 'panels'")
    plots = []
    for k, plot in enumerate(raw):
        item = f"plots[{k}]"
        if not isinstance(plot, dict) or not isinstance(plot.get("panels"), list):
            raise SystemFileError(path, item, "needs 'panels', a list of lists of signals")
        panels = []
        for j, panel in enumerate(plot["panels"]):
            if not isinstance(panel, list) or not panel:
                raise SystemFileError(path, f"{item}.panels[{j}]", "must be a list of signals")
            for signal in panel:
                _signal(signal, path, f"{item}.panels[{j}]")
            panels.append(tuple(panel))
        unknown = set(plot) - {"title", "panels", "kind", "window"}
        if unknown:
            raise SystemFileError(path, f"{item}.{sorted(unknown)[0]}", "unknown key")
        kind = plot.get("kind", "time")
        if kind not in ("time", "polar"):
            raise SystemFileError(path, f"{item}.kind", f"{kind!r} is neither 'time' nor 'polar'")
        if kind == "polar" and any(len(panel) % 2 for panel in panels):
            raise SystemFileError(path, f"{item}.panels", "a polar panel lists (x, y) pairs")
        window = plot.get("window")
        if window is not None:
            if (not isinstance(window, list) or len(window) != 2
                    or not all(isinstance(w, (int, float)) for w in window) or window[0] >= window[1]):
                raise SystemFileError(path, f"{item}.window", "must be [start, stop] in s")
            window = (float(window[0]), float(window[1]))
        plots.append(PlotSpec(str(plot.get("title", f"plot {k + 1}")), tuple(panels), kind, window))
    return tuple(plots)


def parse_system(data: dict[str, Any], path: Path | None = None) -> SystemSpec:
    """Validate a system description already read into Python data."""
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise SystemFileError(path, sorted(unknown)[0],
                              f"unknown section (known: {', '.join(sorted(_TOP_KEYS))})")
    system = data.get("system")
    if not isinstance(system, dict):
        raise SystemFileError(path, "system", "missing [system] table with step and stop_time")
    unknown = set(system) - _SYSTEM_KEYS
    if unknown:
        raise SystemFileError(path, f"system.{sorted(unknown)[0]}",
                              f"unknown key (known: {', '.join(sorted(_SYSTEM_KEYS))})")
    for key in ("step", "stop_time"):
        if key not in system:
            raise SystemFileError(path, f"system.{key}", "is required")
    step = _positive(system["step"], path, "system.step")
    start_time = system.get("start_time", 0.0)
    if isinstance(start_time, bool) or not isinstance(start_time, (int, float)):
        raise SystemFileError(path, "system.start_time", f"{start_time!r} must be a number")
    stop_time = _positive(system["stop_time"], path, "system.stop_time")
    if stop_time <= start_time:
        raise SystemFileError(path, "system.stop_time", "must be after start_time")
    algorithm = system.get("algorithm", "gauss-seidel")
    if algorithm not in ("jacobi", "gauss-seidel"):
        raise SystemFileError(path, "system.algorithm",
                              f"{algorithm!r} is neither 'jacobi' nor 'gauss-seidel'")

    raw_components = data.get("components")
    if not isinstance(raw_components, dict) or not raw_components:
        raise SystemFileError(path, "components", "needs at least one [components.NAME] table")
    components = tuple(_component(name, raw, path) for name, raw in raw_components.items())
    names = {c.name for c in components}

    connections = []
    raw_connections = data.get("connections", [])
    if not isinstance(raw_connections, list):
        raise SystemFileError(path, "connections", "must be a list of {from, to} tables")
    for k, raw in enumerate(raw_connections):
        item = f"connections[{k}]"
        if not isinstance(raw, dict) or set(raw) != {"from", "to"}:
            raise SystemFileError(path, item, "needs exactly 'from' and 'to'")
        source = _signal(raw["from"], path, f"{item}.from")
        target = _signal(raw["to"], path, f"{item}.to")
        for end, signal in (("from", source), ("to", target)):
            if signal[0] not in names:
                raise SystemFileError(path, f"{item}.{end}", f"no component {signal[0]!r}")
        connections.append(Connection(source, target))

    events = []
    raw_events = data.get("events", [])
    if not isinstance(raw_events, list):
        raise SystemFileError(path, "events", "must be a list of {time, set, value} tables")
    for k, raw in enumerate(raw_events):
        item = f"events[{k}]"
        if not isinstance(raw, dict) or set(raw) != {"time", "set", "value"}:
            raise SystemFileError(path, item, "needs exactly 'time', 'set' and 'value'")
        time = raw["time"]
        if isinstance(time, bool) or not isinstance(time, (int, float)) or not math.isfinite(time):
            raise SystemFileError(path, f"{item}.time", f"{time!r} is not a time in s")
        target = _signal(raw["set"], path, f"{item}.set")
        if target[0] not in names:
            raise SystemFileError(path, f"{item}.set", f"no component {target[0]!r}")
        if not isinstance(raw["value"], (int, float, bool, str)):
            raise SystemFileError(path, f"{item}.value", "must be a scalar")
        events.append(Event(float(time), target, raw["value"]))
    events.sort(key=lambda e: e.time)

    outputs_raw = data.get("outputs", {})
    if not isinstance(outputs_raw, dict):
        raise SystemFileError(path, "outputs", "must be a table with 'signals' and 'decimation'")
    signals = outputs_raw.get("signals", [])
    if not isinstance(signals, list):
        raise SystemFileError(path, "outputs.signals", "must be a list of 'component.variable'")
    for signal in signals:
        if _signal(signal, path, "outputs.signals")[0] not in names:
            raise SystemFileError(path, "outputs.signals", f"no component in {signal!r}")
    decimation = outputs_raw.get("decimation", 1)
    if isinstance(decimation, bool) or not isinstance(decimation, int) or decimation < 1:
        raise SystemFileError(path, "outputs.decimation", f"{decimation!r} must be a whole number ≥ 1")
    unknown = set(outputs_raw) - {"signals", "decimation", "full_rate"}
    if unknown:
        raise SystemFileError(path, f"outputs.{sorted(unknown)[0]}", "unknown key")
    full_rate = outputs_raw.get("full_rate")
    if full_rate is not None:
        if (not isinstance(full_rate, list) or len(full_rate) != 2
                or not all(isinstance(t, (int, float)) and not isinstance(t, bool)
                           and math.isfinite(t) for t in full_rate)
                or full_rate[0] >= full_rate[1]):
            raise SystemFileError(path, "outputs.full_rate", f"{full_rate!r} must be [start, "
                                  "stop] in s, start before stop")
        full_rate = (float(full_rate[0]), float(full_rate[1]))

    hil = None
    if "hil" in data:
        raw = data["hil"]
        if not isinstance(raw, dict) or not isinstance(raw.get("replaces"), list) or not raw["replaces"]:
            raise SystemFileError(path, "hil", "needs 'replaces', the components the rig replaces")
        for name in raw["replaces"]:
            if name not in names:
                raise SystemFileError(path, "hil.replaces", f"no component {name!r}")
        unknown = set(raw) - {"replaces", "parameters", "step"}
        if unknown:
            raise SystemFileError(path, f"hil.{sorted(unknown)[0]}", "unknown key")
        hil_step = _positive(raw["step"], path, "hil.step") if "step" in raw else None
        hil = HilSpec(tuple(raw["replaces"]), _table(raw.get("parameters", {}), path,
                                                     "hil.parameters"), hil_step)

    return SystemSpec(
        name=str(system.get("name", path.stem if path else "system")),
        description=str(system.get("description", "")),
        components=components,
        connections=tuple(connections),
        step=step,
        stop_time=stop_time,
        start_time=float(start_time),
        algorithm=algorithm,
        events=tuple(events),
        outputs=tuple(signals),
        decimation=decimation,
        full_rate=full_rate,
        plots=_plots(data.get("plots", []), path),
        hil=hil,
        path=path,
    )


def event_index(system: SystemSpec, name: str) -> int | None:
    """The event a ``component.variable@time`` name stands for (None if there is none)."""
    signal, _, at = name.partition("@")
    target = tuple(signal.split(".", 1))
    for k, event in enumerate(system.events):
        if event.target == target and abs(event.time - float(at)) <= 1e-9 * max(1.0, event.time):
            return k
    return None


def value_key(target: tuple[str, str], time: float | None = None) -> str:
    """The key of a parameter or start value (``c.v``) or of an event's value (``c.v@t``)."""
    return ".".join(target) + ("" if time is None else f"@{time:.12g}")


def apply_values(system: SystemSpec, values: dict[str, Scalar],
                 source: str = "override") -> SystemSpec:
    """The system with the values set: ``component.parameter`` (a parameter or start value),
    ``component.variable@time`` (the value of the event at that time) or ``system.step`` /
    ``system.stop_time``. Each is recorded in ``overrides``, and its origin as
    ``"<source> <name>"`` (``--set bldc.mode``)."""
    components = {spec.name: spec for spec in system.components}
    events = list(system.events)
    origins = dict(system.origins)
    changes: dict[str, Any] = {"overrides": system.overrides + tuple(values.items()),
                               "origins": origins}
    for name, value in values.items():
        if "@" in name:
            k = event_index(system, name)
            if k is None:
                raise KeyError(f"no event {name!r}")
            events[k] = replace(events[k], value=value)
            origins[value_key(events[k].target, events[k].time)] = f"{source} {name}"
            continue
        origins[name] = f"{source} {name}"
        owner, _, variable = name.partition(".")
        if owner == "system" and owner not in components:
            changes[variable] = float(value)
            continue
        spec = components[owner]
        if variable in spec.start:
            components[owner] = replace(spec, start={**spec.start, variable: value})
        else:
            components[owner] = replace(spec, parameters={**spec.parameters, variable: value})
    return replace(system, components=tuple(components[s.name] for s in system.components),
                   events=tuple(events), **changes)


def load_system(path: Path | str) -> SystemSpec:
    """Read and validate a system file (``.toml`` or ``.json``)."""
    path = Path(path)
    if path.suffix in (".ssp", ".ssd"):  # SSP 1.0 archive or system structure description
        from ccpp_cosim.master.ssp import load_ssp

        return load_ssp(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise SystemFileError(path, "file", error.strerror or str(error)) from None
    try:
        data = json.loads(text) if path.suffix == ".json" else tomllib.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as error:
        raise SystemFileError(path, "syntax", str(error)) from None
    return parse_system(data, path.resolve())
