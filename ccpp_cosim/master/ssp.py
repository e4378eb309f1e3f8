"""Read an SSP 1.0 system (``.ssp`` archive or ``.ssd`` file) as a :class:`SystemSpec`.

An ``.ssp`` is unpacked once per content into the temp dir (``<tmp>/ccpp_cosim-ssp/<hash>/``)
and reused; an ``.ssd`` is read in place, its FMUs and ``.ssv`` files relative to it. Components
are FMUs (``source``), their ``.ssv`` parameter bindings become parameters (FMU causality
``parameter``) and start values (the rest), connections map one to one. The step comes from our
vendor annotation, else libcosim's ``osp:FixedStepAlgorithm``, else the smallest default step of
the FMUs. The vendor annotation written by :mod:`ccpp_cosim.export.ssp` restores what SSP 1.0
cannot say: events, stepping order, decimation, outputs, plots, rates, hardware in the loop.
"""

from __future__ import annotations

import hashlib
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path, PurePosixPath
from typing import Any
from urllib.parse import unquote, urlparse

from ccpp_cosim.master.errors import SystemFileError
from ccpp_cosim.master.spec import Scalar, SystemSpec, parse_system

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
CCPP_NS = "urn:ccpp-cosim:ssp:1"
ANNOTATION_TYPE = "org.ccpp-cosim.system"
SSD_NAME = "SystemStructure.ssd"
_PARAMETER_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")


def ssp_cache_root() -> Path:
    """Where ``.ssp`` archives are unpacked (inside the temp dir)."""
    return Path(tempfile.gettempdir()) / "ccpp_cosim-ssp"


def _q(namespace: str, tag: str) -> str:
    return f"{{{namespace}}}{tag}"


def parse_value(text: str, kind: str, path: Path, item: str) -> Scalar:
    """An SSP value (XML Schema lexical form) as a Python scalar of the SSP type ``kind``."""
    try:
        if kind == "Real":
            return float({"INF": "inf", "-INF": "-inf", "NaN": "nan"}.get(text, text))
        if kind == "Integer":
            return int(text)
        if kind == "Boolean":
            if text not in ("true", "false", "1", "0"):
                raise ValueError(text)
            return text in ("true", "1")
    except ValueError:
        raise SystemFileError(path, item, f"{text!r} is not a valid {kind} value") from None
    return text


def unpack(archive: Path) -> Path:
    """The folder holding the unpacked ``.ssp`` (unpacked on first use, keyed by content)."""
    digest = hashlib.sha256()
    with archive.open("rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    target = ssp_cache_root() / digest.hexdigest()[:16]
    if (target / SSD_NAME).is_file():
        return target
    ssp_cache_root().mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix="staging_", dir=ssp_cache_root()))
    try:
        with zipfile.ZipFile(archive) as zipped:
            for info in zipped.infolist():
                member = PurePosixPath(info.filename)
                if member.is_absolute() or ".." in member.parts:
                    raise SystemFileError(archive, info.filename, "member outside the archive")
            zipped.extractall(staging)
        if not (staging / SSD_NAME).is_file():
            raise SystemFileError(archive, SSD_NAME, "the archive has no SystemStructure.ssd")
        try:
            staging.rename(target)
        except OSError:  # unpacked meanwhile by another process
            shutil.rmtree(staging, ignore_errors=True)
    except zipfile.BadZipFile as error:
        shutil.rmtree(staging, ignore_errors=True)
        raise SystemFileError(archive, "file", f"not an SSP archive ({error})") from None
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return target


def _read_xml(path: Path, shown: Path, item: str) -> ET.Element:
    try:
        return ET.parse(path).getroot()
    except FileNotFoundError:
        raise SystemFileError(shown, item, f"no such file {path}") from None
    except ET.ParseError as error:
        raise SystemFileError(shown, item, f"not valid XML ({error})") from None


def _resource(base: Path, uri: str, shown: Path, item: str) -> Path:
    """A ``source`` URI of the SSD (relative to its folder, or a file: URI) as a path."""
    parsed = urlparse(uri)
    if parsed.scheme == "file":
        return Path(unquote(parsed.path))
    if parsed.scheme:
        raise SystemFileError(shown, item, f"unsupported source URI {uri!r}")
    candidate = (base / unquote(uri)).resolve()
    if not candidate.is_file():
        raise SystemFileError(shown, item, f"no such file {uri} (next to the .ssd)")
    return candidate


def parameter_values(parameter_set: ET.Element, shown: Path, item: str) -> dict[str, Scalar]:
    """The parameters of an ``ssv:ParameterSet`` element by name."""
    values: dict[str, Scalar] = {}
    for parameter in parameter_set.iter(_q(SSV_NS, "Parameter")):
        name = parameter.get("name", "")
        for kind in _PARAMETER_TYPES:
            element = parameter.find(_q(SSV_NS, kind))
            if element is not None:
                values[name] = parse_value(element.get("value", ""), kind if kind != "Enumeration"
                                           else "String", shown, f"{item}: {name}")
                break
        else:
            raise SystemFileError(shown, f"{item}: {name}", "parameter of an unsupported type")
    return values


def read_parameter_set(path: Path, shown: Path, item: str) -> dict[str, Scalar]:
    """The parameters of an ``.ssv`` file (``ssv:ParameterSet``) by name."""
    root = _read_xml(path, shown, item)
    if root.tag != _q(SSV_NS, "ParameterSet"):
        raise SystemFileError(shown, item, f"{path.name} is not an ssv:ParameterSet")
    return parameter_values(root, shown, item)


def _causalities(fmu: Path) -> dict[str, str]:
    from fmpy import read_model_description

    return {v.name: v.causality for v in read_model_description(str(fmu)).modelVariables}


def _default_step(fmus: list[Path]) -> float | None:
    from fmpy import read_model_description

    steps = []
    for fmu in fmus:
        experiment = read_model_description(str(fmu)).defaultExperiment
        if experiment is not None and experiment.stepSize:
            steps.append(float(experiment.stepSize))
    return min(steps) if steps else None


def _vendor(root: ET.Element) -> ET.Element | None:
    for annotations in (*root.findall(_q(SSD_NS, "Annotations")),
                        *root.findall(_q(SSC_NS, "Annotations"))):
        for annotation in annotations.findall(_q(SSC_NS, "Annotation")):
            if annotation.get("type") == ANNOTATION_TYPE:
                return annotation.find(_q(CCPP_NS, "System"))
    return None


def _osp_step(experiment: ET.Element | None) -> float | None:
    if experiment is None:
        return None
    for algorithm in experiment.iter(_q(OSP_NS, "FixedStepAlgorithm")):
        if algorithm.get("baseStepSize"):
            return float(algorithm.get("baseStepSize"))
    return None


def read_ssd(ssd_file: Path, shown: Path | None = None,
             origins: dict[str, str] | None = None) -> dict[str, Any]:
    """An ``.ssd`` as the data of a system file (what :func:`parse_system` validates);
    ``origins`` receives where each parameter value came from (``component.name`` -> the
    parameter set's file and item), for the messages of the value checks."""
    shown = shown or ssd_file
    base = ssd_file.parent
    root = _read_xml(ssd_file, shown, SSD_NAME)
    if root.tag != _q(SSD_NS, "SystemStructureDescription"):
        raise SystemFileError(shown, SSD_NAME, "not an ssd:SystemStructureDescription")
    system = root.find(_q(SSD_NS, "System"))
    if system is None:
        raise SystemFileError(shown, "ssd:System", "missing")
    vendor = _vendor(root)

    components: dict[str, dict[str, Any]] = {}
    fmus = []
    elements = system.find(_q(SSD_NS, "Elements"))
    for element in (elements if elements is not None else []):
        name = element.get("name", "")
        item = f"ssd:Component {name!r}"
        if element.tag == _q(SSD_NS, "System"):
            raise SystemFileError(shown, item, "nested systems are not supported")
        if element.tag != _q(SSD_NS, "Component"):
            continue
        kind = element.get("type", "application/x-fmu-sharedlibrary")
        if kind != "application/x-fmu-sharedlibrary":
            raise SystemFileError(shown, item, f"component type {kind!r} is not an FMU")
        fmu = _resource(base, element.get("source", ""), shown, f"{item} source")
        fmus.append(fmu)
        values: dict[str, Scalar] = {}
        bindings = element.find(_q(SSD_NS, "ParameterBindings"))
        for binding in (bindings if bindings is not None else []):
            prefix = binding.get("prefix", "")
            where = f"{shown}: {item} ParameterBinding"
            if binding.find(_q(SSD_NS, "ParameterMapping")) is not None:
                raise SystemFileError(shown, f"{item} ParameterBinding",
                                      "parameter mappings are not supported")
            if binding.get("source"):
                found = read_parameter_set(_resource(base, binding.get("source"), shown,
                                                     f"{item} ParameterBinding"),
                                           shown, f"{item} ParameterBinding")
                where = f"{shown}: {binding.get('source')}"
            else:
                inline = binding.find(
                    f"{_q(SSD_NS, 'ParameterValues')}/{_q(SSV_NS, 'ParameterSet')}")
                if inline is None:
                    continue
                found = parameter_values(inline, shown, f"{item} ParameterBinding")
            values.update({prefix + key if prefix else key: value for key, value in found.items()})
            if origins is not None:
                origins.update({f"{name}.{prefix}{key}": f"{where} parameter {key!r}"
                                for key in found})
        components[name] = {"fmu": str(fmu), "values": values}

    connections = []
    for connection in system.iter(_q(SSD_NS, "Connection")):
        start, end = connection.get("startElement"), connection.get("endElement")
        if not start or not end:
            raise SystemFileError(shown, "ssd:Connection", "connections to the system's own "
                                  "connectors are not supported")
        connections.append({"from": f"{start}.{connection.get('startConnector')}",
                            "to": f"{end}.{connection.get('endConnector')}"})

    experiment = root.find(_q(SSD_NS, "DefaultExperiment"))
    start_time = float(experiment.get("startTime", 0.0)) if experiment is not None else 0.0
    stop_text = experiment.get("stopTime") if experiment is not None else None
    if stop_text is None:
        raise SystemFileError(shown, "ssd:DefaultExperiment", "needs a stopTime")
    header: dict[str, Any] = {"name": root.get("name") or shown.stem,
                              "start_time": start_time, "stop_time": float(stop_text)}
    if root.get("description"):
        header["description"] = root.get("description")
    data: dict[str, Any] = {"system": header, "connections": connections}

    restored_events: list[dict[str, Any]] = []
    if vendor is not None:
        _apply_vendor(vendor, data, components, restored_events, shown)
    step = header.get("step") or _osp_step(experiment) or _default_step(fmus)
    if step is None:
        raise SystemFileError(shown, "ssd:DefaultExperiment",
                              "no step: neither our annotation, an osp:FixedStepAlgorithm nor a "
                              "default experiment of the FMUs gives one (use --step)")
    header["step"] = step
    if restored_events:
        data["events"] = restored_events

    data["components"] = {}
    for name, raw in components.items():
        if "start_names" in raw:  # written by us: the split of the original system
            start_names = set(raw["start_names"])
        else:  # any other SSP: FMU parameters are parameters, the rest start values
            causality = _causalities(Path(raw["fmu"]))
            start_names = {k for k in raw["values"]
                           if causality.get(k) not in ("parameter", "calculatedParameter")}
        parameters = {k: v for k, v in raw["values"].items() if k not in start_names}
        start = {k: v for k, v in raw["values"].items() if k in start_names}
        entry: dict[str, Any] = {"fmu": raw["fmu"]}
        if parameters:
            entry["parameters"] = parameters
        if start:
            entry["start"] = start
        if raw.get("rate", 1) != 1:
            entry["rate"] = raw["rate"]
        data["components"][name] = entry
    return data


def _apply_vendor(vendor: ET.Element, data: dict[str, Any], components: dict[str, dict],
                  events: list[dict[str, Any]], shown: Path) -> None:
    header = data["system"]
    experiment = vendor.find(_q(CCPP_NS, "Experiment"))
    if experiment is not None:
        header["step"] = float(experiment.get("step"))
        header["algorithm"] = experiment.get("algorithm", "gauss-seidel")
        decimation = int(experiment.get("decimation", "1"))
    else:
        decimation = 1
    description = vendor.find(_q(CCPP_NS, "Description"))
    if description is not None and description.text:
        header["description"] = description.text
    for component in vendor.findall(_q(CCPP_NS, "Component")):
        name = component.get("name")
        if name not in components:
            continue
        if component.get("rate"):
            components[name]["rate"] = int(component.get("rate"))
        components[name]["start_names"] = component.get("start", "").split()
    for event in vendor.iter(_q(CCPP_NS, "Event")):
        component, variable = event.get("component"), event.get("variable")
        item = f"ccpp:Event {component}.{variable}"
        kind = event.get("type", "Real")
        value = parse_value(event.get("value", ""), kind, shown, item)
        events.append({"time": float(event.get("time")), "set": f"{component}.{variable}",
                       "value": value})
        if event.get("appliedAsStartValue") == "true" and component in components:
            values = components[component]["values"]
            if event.get("configuredValue") is not None:
                values[variable] = parse_value(event.get("configuredValue"), kind, shown, item)
            else:
                values.pop(variable, None)
    signals = [s.get("name") for s in vendor.iter(_q(CCPP_NS, "Signal"))]
    if signals or decimation != 1:
        data["outputs"] = {"signals": signals, "decimation": decimation}
    plots = [{"title": plot.get("title", ""),
              "panels": [panel.get("signals", "").split() for panel in
                         plot.findall(_q(CCPP_NS, "Panel"))]}
             for plot in vendor.findall(_q(CCPP_NS, "Plot"))]
    if plots:
        data["plots"] = plots
    hil = vendor.find(_q(CCPP_NS, "Hil"))
    if hil is not None:
        parameters = {p.get("name"): parse_value(p.get("value", ""), p.get("type", "Real"),
                                                 shown, "ccpp:Hil")
                      for p in hil.findall(_q(CCPP_NS, "Parameter"))}
        data["hil"] = {"replaces": hil.get("replaces", "").split(), "parameters": parameters}


def load_ssp(path: Path | str) -> SystemSpec:
    """An ``.ssp`` archive or an ``.ssd`` file as a validated :class:`SystemSpec`."""
    path = Path(path)
    if not path.is_file():
        raise SystemFileError(path, "file", "no such file")
    if path.suffix == ".ssd":
        ssd_file = path
    else:
        ssd_file = unpack(path) / SSD_NAME
    origins: dict[str, str] = {}
    spec = parse_system(read_ssd(ssd_file, path, origins), path.resolve())
    return spec.with_changes(origins=origins)
