"""A system as an SSP 1.0 archive (``.ssp``): ``SystemStructure.ssd``, the FMUs, ``.ssv`` files.

Layout of the archive::

    SystemStructure.ssd          components, connectors (kind, type, unit), connections, units,
                                 DefaultExperiment (start, stop; the step as annotations)
    resources/<Identifier>.fmu   each FMU once, however many components use it
    resources/<component>.ssv    the component's parameters and start values (ssv:ParameterSet
                                 "parameters"), bound by the component's ssd:ParameterBindings

SSP 1.0 has no events, step, stepping order, output selection or plots. The step goes into two
annotations of ``DefaultExperiment``: libcosim's (``com.opensimulationplatform``:
``osp:FixedStepAlgorithm baseStepSize``) and ours. Everything else goes into our vendor annotation
(type :data:`ANNOTATION_TYPE`, namespace :data:`CCPP_NS`) that
:func:`ccpp_cosim.master.ssp.load_ssp` reads back, so ``system → .ssp → load_ssp`` gives the same run. Events at or before the start time
are in addition applied as start values in the ``.ssv`` (marked ``appliedAsStartValue`` in the
annotation, which our loader undoes), so that a tool that ignores the annotation still starts with
the right set-points; later events are lost to such a tool (:func:`as_plain_ssp` is the system
that such a tool runs).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path

from fmpy import read_model_description

from ccpp_cosim.build import BuildError
from ccpp_cosim.master.errors import SystemFileError
from ccpp_cosim.master.spec import ComponentSpec, Event, Scalar, SystemSpec
from ccpp_cosim.master.ssp import (ANNOTATION_TYPE, CCPP_NS, OSP_NS, SSC_NS, SSD_NAME, SSD_NS,
                                   SSV_NS)

OSP_ANNOTATION_TYPE = "com.opensimulationplatform"
PARAMETER_SET_NAME = "parameters"
FMU_MIME_TYPE = "application/x-fmu-sharedlibrary"

for _prefix, _uri in (("ssd", SSD_NS), ("ssc", SSC_NS), ("ssv", SSV_NS), ("osp", OSP_NS),
                      ("ccpp", CCPP_NS)):
    ET.register_namespace(_prefix, _uri)

_CONNECTOR_CAUSALITIES = ("input", "output", "parameter", "calculatedParameter")
_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
# A fixed time stamp for every archive member: the same system gives the same bytes.
_ZIP_TIME = (2020, 1, 1, 0, 0, 0)


class SspExportError(SystemFileError):
    """A system that cannot be written as SSP (e.g. a component that is not an FMU)."""


def ssd(tag: str) -> str:
    return f"{{{SSD_NS}}}{tag}"


def ssc(tag: str) -> str:
    return f"{{{SSC_NS}}}{tag}"


def ssv(tag: str) -> str:
    return f"{{{SSV_NS}}}{tag}"


def ccpp(tag: str) -> str:
    return f"{{{CCPP_NS}}}{tag}"


def format_value(value: Scalar, kind: str) -> str:
    """A value as the XML Schema type of an SSP ``Real``/``Integer``/``Boolean``/``String``."""
    if kind == "Real":
        number = float(value)
        if math.isnan(number):
            return "NaN"
        if math.isinf(number):
            return "INF" if number > 0 else "-INF"
        return repr(number)
    if kind == "Integer":
        return str(int(value))
    if kind == "Boolean":
        return "true" if value in (True, 1, "1", "true", "True") else "false"
    return str(value)


@dataclass(frozen=True)
class FmuVariable:
    name: str
    type: str
    causality: str
    unit: str | None
    description: str


@dataclass(frozen=True)
class ResolvedComponent:
    """A component with its FMU file and the FMU's variables by name."""

    spec: ComponentSpec
    fmu: Path
    variables: dict[str, FmuVariable]
    units: dict[str, dict[str, float]]  # unit name -> base-unit exponents, factor, offset


def fmu_variables(fmu: Path) -> tuple[dict[str, FmuVariable], dict[str, dict[str, float]]]:
    """The FMU's variables and its unit definitions (base-unit exponents, factor, offset)."""
    description = read_model_description(str(fmu))
    variables = {v.name: FmuVariable(v.name, v.type, v.causality,
                                     getattr(v, "unit", None) or None, v.description or "")
                 for v in description.modelVariables}
    units = {}
    for unit in description.unitDefinitions:
        base = unit.baseUnit
        units[unit.name] = ({key: getattr(base, key, 0) for key in (*_BASE_UNITS, "factor",
                                                                      "offset")}
                            if base is not None else {})
    return variables, units


def component_fmu(spec: ComponentSpec, system: SystemSpec, fmu_dir: Path | None = None) -> Path:
    """The FMU file of a component: its ``.fmu``, or its wrapper built (cached) on demand."""
    from ccpp_cosim.master.resolve import _wrapper, built_fmu

    item = f"components.{spec.name}.fmu"
    if spec.fmu is None:
        raise SspExportError(system.path, f"components.{spec.name}",
                             f"is an in-process model only ({spec.model}); SSP holds FMUs: give "
                             f"it an 'fmu' (catalog name, wrapper script or .fmu file) to export")
    if spec.fmu.endswith(".fmu"):
        if not Path(spec.fmu).is_file():
            raise SspExportError(system.path, item, f"no such file {spec.fmu}")
        return Path(spec.fmu)
    try:
        return built_fmu(_wrapper(spec.fmu, system, item), fmu_dir)
    except BuildError as error:
        raise SspExportError(system.path, item, str(error)) from None


def resolve_components(system: SystemSpec,
                       fmu_dir: Path | None = None) -> list[ResolvedComponent]:
    """Every component with its FMU; all in-process-only components are named in one error."""
    model_only = [spec.name for spec in system.components if spec.fmu is None]
    if model_only:
        raise SspExportError(system.path, "components",
                             f"{', '.join(model_only)}: in-process model(s) only, which SSP "
                             f"cannot hold; give each an 'fmu' to export the system")
    resolved = []
    for spec in system.components:
        fmu = component_fmu(spec, system, fmu_dir)
        variables, units = fmu_variables(fmu)
        for name in {**spec.parameters, **spec.start}:
            if name not in variables:
                raise SspExportError(system.path, f"components.{spec.name}",
                                     f"FMU {fmu.name} has no variable {name!r}")
        resolved.append(ResolvedComponent(spec, fmu, variables, units))
    return resolved


def initial_events(system: SystemSpec) -> list[Event]:
    """Events at or before the start time: start values for a tool without our annotation."""
    return [e for e in system.events if e.time <= system.start_time + 1e-9 * system.step]


def ssv_values(spec: ComponentSpec, system: SystemSpec) -> dict[str, Scalar]:
    """What a component's ``.ssv`` holds: parameters, start values, then events at the start."""
    values = {**spec.parameters, **spec.start}
    for event in initial_events(system):
        if event.target[0] == spec.name:
            values[event.target[1]] = event.value
    return values


def as_plain_ssp(system: SystemSpec) -> SystemSpec:
    """The system as a tool that reads only standard SSP 1.0 runs the export: events at the start
    become start values (set before initialisation), later events are gone, every component
    steps every step, Jacobi fashion (as libcosim and ecos do)."""
    start_events = initial_events(system)
    components = []
    for spec in system.components:
        start = dict(spec.start)
        for event in start_events:
            if event.target[0] == spec.name:
                start[event.target[1]] = event.value
        components.append(ComponentSpec(spec.name, spec.fmu, spec.model, dict(spec.parameters),
                                        start, 1))
    return system.with_changes(components=tuple(components), events=(), algorithm="jacobi")


# --- the .ssv -----------------------------------------------------------------------------------

def parameter_set(values: dict[str, Scalar], variables: dict[str, FmuVariable]) -> bytes:
    """An SSP 1.0 ``ssv:ParameterSet`` of the values, typed (and with units) as the FMU says."""
    root = ET.Element(ssv("ParameterSet"), {"version": "1.0", "name": PARAMETER_SET_NAME})
    parameters = ET.SubElement(root, ssv("Parameters"))
    for name, value in values.items():
        var = variables[name]
        parameter = ET.SubElement(parameters, ssv("Parameter"), {"name": name})
        attributes = {"value": format_value(value, var.type)}
        if var.type == "Real" and var.unit:
            attributes["unit"] = var.unit
        ET.SubElement(parameter, ssv(var.type if var.type in ("Real", "Integer", "Boolean")
                                     else "String"), attributes)
    return _xml(root)


# --- the .ssd -----------------------------------------------------------------------------------

def _connector(parent: ET.Element, var: FmuVariable) -> None:
    kind = var.causality
    attributes = {"name": var.name, "kind": kind}
    if var.description:
        attributes["description"] = var.description
    connector = ET.SubElement(parent, ssd("Connector"), attributes)
    type_name = var.type if var.type in ("Real", "Integer", "Boolean", "String") else "String"
    ET.SubElement(connector, ssc(type_name), {"unit": var.unit} if type_name == "Real"
                  and var.unit else {})


def _value_attributes(value: Scalar, kind: str) -> dict[str, str]:
    return {"value": format_value(value, kind), "type": kind}


def _vendor_annotation(system: SystemSpec, resolved: list[ResolvedComponent]) -> ET.Element:
    """Everything of the system that SSP 1.0 cannot say, for our loader."""
    by_name = {c.spec.name: c for c in resolved}
    root = ET.Element(ccpp("System"), {"version": "1"})
    ET.SubElement(root, ccpp("Experiment"), {
        "step": repr(system.step), "algorithm": system.algorithm,
        "decimation": str(system.decimation)})
    if system.description:
        ET.SubElement(root, ccpp("Description")).text = system.description
    for component in resolved:
        spec = component.spec
        attributes = {"name": spec.name}
        if spec.rate != 1:
            attributes["rate"] = str(spec.rate)
        if spec.model is not None:
            attributes["model"] = spec.model
        if spec.start:  # which .ssv values are start values rather than parameters
            attributes["start"] = " ".join(spec.start)
        if spec.fmu is not None and not spec.fmu.endswith(".fmu"):
            attributes["wrapper"] = Path(spec.fmu).name if spec.fmu.endswith(".py") else spec.fmu
        ET.SubElement(root, ccpp("Component"), attributes)
    at_start = {id(e) for e in initial_events(system)}
    events = ET.SubElement(root, ccpp("Events"))
    for event in system.events:
        component, variable = event.target
        var = by_name[component].variables.get(variable)
        kind = var.type if var is not None else "Real"
        attributes = {"time": repr(event.time), "component": component, "variable": variable,
                      **_value_attributes(event.value, kind)}
        if id(event) in at_start:
            attributes["appliedAsStartValue"] = "true"
            configured = {**by_name[component].spec.parameters,
                          **by_name[component].spec.start}
            if variable in configured:
                attributes["configuredValue"] = format_value(configured[variable], kind)
        ET.SubElement(events, ccpp("Event"), attributes)
    if system.outputs:
        outputs = ET.SubElement(root, ccpp("Outputs"))
        for signal in system.outputs:
            ET.SubElement(outputs, ccpp("Signal"), {"name": signal})
    for plot in system.plots:
        element = ET.SubElement(root, ccpp("Plot"), {"title": plot.title})
        for panel in plot.panels:
            ET.SubElement(element, ccpp("Panel"), {"signals": " ".join(panel)})
    if system.hil is not None:
        hil = ET.SubElement(root, ccpp("Hil"), {"replaces": " ".join(system.hil.replaces)})
        for name, value in system.hil.parameters.items():
            kind = ("Boolean" if isinstance(value, bool) else "Integer" if isinstance(value, int)
                    else "Real" if isinstance(value, float) else "String")
            ET.SubElement(hil, ccpp("Parameter"), {"name": name, **_value_attributes(value, kind)})
    return root


def system_structure(system: SystemSpec, resolved: list[ResolvedComponent],
                     fmus: dict[str, str]) -> bytes:
    """``SystemStructure.ssd``; ``fmus`` maps each component to its FMU's path in the archive."""
    root = ET.Element(ssd("SystemStructureDescription"), {
        "version": "1.0", "name": system.name, "generationTool": "ccpp-cosim export-ssp"})
    if system.description:
        root.set("description", system.description)
    element_system = ET.SubElement(root, ssd("System"), {"name": system.name})
    elements = ET.SubElement(element_system, ssd("Elements"))
    for component in resolved:
        spec = component.spec
        element = ET.SubElement(elements, ssd("Component"), {
            "name": spec.name, "type": FMU_MIME_TYPE, "source": fmus[spec.name],
            "implementation": "CoSimulation"})
        connectors = ET.SubElement(element, ssd("Connectors"))
        for var in component.variables.values():
            if var.causality in _CONNECTOR_CAUSALITIES:
                _connector(connectors, var)
        if ssv_values(spec, system):
            bindings = ET.SubElement(element, ssd("ParameterBindings"))
            ET.SubElement(bindings, ssd("ParameterBinding"), {
                "type": "application/x-ssp-parameter-set",
                "source": f"resources/{spec.name}.ssv"})
    if system.connections:
        connections = ET.SubElement(element_system, ssd("Connections"))
        for connection in system.connections:
            ET.SubElement(connections, ssd("Connection"), {
                "startElement": connection.source[0], "startConnector": connection.source[1],
                "endElement": connection.target[0], "endConnector": connection.target[1]})

    used_units = sorted({var.unit for c in resolved for var in c.variables.values()
                         if var.unit and var.causality in _CONNECTOR_CAUSALITIES})
    definitions = {name: base for c in resolved for name, base in c.units.items()}
    if used_units:
        units = ET.SubElement(root, ssd("Units"))
        for name in used_units:
            unit = ET.SubElement(units, ssc("Unit"), {"name": name})
            base = definitions.get(name, {})
            ET.SubElement(unit, ssc("BaseUnit"), {
                key: (repr(float(base[key])) if key in ("factor", "offset") else str(base[key]))
                for key in (*_BASE_UNITS, "factor", "offset")
                if key in base and base[key] not in (0, None)
                and not (key == "factor" and base[key] == 1.0)})

    experiment = ET.SubElement(root, ssd("DefaultExperiment"), {
        "startTime": repr(system.start_time), "stopTime": repr(system.stop_time)})
    annotations = ET.SubElement(experiment, ssd("Annotations"))
    osp = ET.SubElement(annotations, ssc("Annotation"), {"type": OSP_ANNOTATION_TYPE})
    algorithm = ET.SubElement(osp, f"{{{OSP_NS}}}Algorithm")
    ET.SubElement(algorithm, f"{{{OSP_NS}}}FixedStepAlgorithm",
                  {"baseStepSize": repr(system.step)})

    top = ET.SubElement(root, ssd("Annotations"))
    vendor = ET.SubElement(top, ssc("Annotation"), {"type": ANNOTATION_TYPE})
    vendor.append(_vendor_annotation(system, resolved))
    return _xml(root)


def _xml(root: ET.Element) -> bytes:
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def _archive_names(resolved: list[ResolvedComponent]) -> dict[str, str]:
    """Each component's FMU in ``resources/``: one file per distinct FMU, named after it."""
    by_file: dict[Path, str] = {}
    taken: set[str] = set()
    names = {}
    for component in resolved:
        key = component.fmu.resolve()
        if key not in by_file:
            stem, candidate, k = component.fmu.stem, f"resources/{component.fmu.stem}.fmu", 1
            while candidate in taken:
                k += 1
                candidate = f"resources/{stem}_{k}.fmu"
            taken.add(candidate)
            by_file[key] = candidate
        names[component.spec.name] = by_file[key]
    return names


def export_ssp(system: SystemSpec, out: Path, fmu_dir: Path | None = None) -> Path:
    """Write ``system`` as the SSP 1.0 archive ``out`` (``.ssp``) and return its path.

    FMUs come from the component's ``.fmu`` file or are built from its wrapper (cached, or taken
    from ``fmu_dir``). Raises :class:`SspExportError` for components that are no FMU.
    """
    out = Path(out)
    resolved = resolve_components(system, fmu_dir)
    fmus = _archive_names(resolved)
    members: list[tuple[str, bytes, int]] = [
        (SSD_NAME, system_structure(system, resolved, fmus), zipfile.ZIP_DEFLATED)]
    written = set()
    for component in resolved:
        name = fmus[component.spec.name]
        if name not in written:
            members.append((name, component.fmu.read_bytes(), zipfile.ZIP_STORED))
            written.add(name)
    for component in resolved:
        spec = component.spec
        values = ssv_values(spec, system)
        if values:
            members.append((f"resources/{spec.name}.ssv",
                            parameter_set(values, component.variables), zipfile.ZIP_DEFLATED))
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(out.name + ".partial")
    with zipfile.ZipFile(partial, "w") as archive:
        for name, data, compression in members:
            info = zipfile.ZipInfo(name, date_time=_ZIP_TIME)
            info.compress_type = compression
            info.external_attr = 0o644 << 16
            archive.writestr(info, data)
    partial.replace(out)
    return out


def lost_in_plain_ssp(system: SystemSpec) -> list[str]:
    """What a tool that reads only standard SSP 1.0 (no vendor annotation) does not get."""
    lost = [f"event at t = {e.time:g} s: {'.'.join(e.target)} = {e.value!r}"
            for e in system.events if e not in initial_events(system)]
    if system.algorithm != "jacobi":
        lost.append(f"stepping order {system.algorithm} (SSP 1.0 has none; libcosim steps "
                    f"Jacobi)")
    lost += [f"rate {c.rate} of {c.name}" for c in system.components if c.rate != 1]
    return lost
