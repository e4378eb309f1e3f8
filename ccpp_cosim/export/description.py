"""Model-description completion beyond units (which :mod:`ccpp_cosim.build` adds), and checks.

What an importing tool expects and pythonfmu does not write:

- an explicit unit on every Real variable: dimensionless ones get ``unit="1"`` (defined in
  ``UnitDefinitions`` with an all-zero ``BaseUnit``), so "dimensionless" is not read as "unknown";
  FMI 2.0 has no unit attribute on Integer and Boolean variables;
- ``version``, ``license`` and a ``generationTool`` naming ccpp-cosim as well as PythonFMU;
- ``ModelStructure/InitialUnknowns``: every output that is ``initial="calculated"`` or
  ``"approx"`` (computed in initialisation), as FMI 2.0 requires (dependencies not stated: on
  everything); in FMI 3.0 descriptions (pythonfmu3's) one ``InitialUnknown`` per such output;
- FMI 3.0: ``canHandleVariableCommunicationStepSize`` as the model says (pythonfmu3 0.3.4 writes
  the value of its last common option there, whatever it was given).

``description_problems`` lists what is still missing (a variable without description, a Real
without unit, no default experiment, no documentation entry point, a claim of state handling) so
tests can hold every FMU to it.
"""

from __future__ import annotations

from xml.etree import ElementTree as ET

import ccpp_cosim

DIMENSIONLESS = "1"
LICENSE = "MIT"


def _unit_definitions(root: ET.Element) -> ET.Element:
    definitions = root.find("UnitDefinitions")
    if definitions is None:
        definitions = ET.Element("UnitDefinitions")
        anchor = root.find("CoSimulation")
        root.insert(list(root).index(anchor) + 1 if anchor is not None else 0, definitions)
    return definitions


def _initial_unknowns(root: ET.Element) -> None:
    """List the outputs computed during initialisation in ``InitialUnknowns``."""
    structure = root.find("ModelStructure")
    if structure is None:
        structure = ET.SubElement(root, "ModelStructure")
    indices = [str(k) for k, scalar in enumerate(root.iter("ScalarVariable"), start=1)
               if scalar.get("causality") == "output"
               and scalar.get("initial", "calculated") in ("calculated", "approx")]
    old = structure.find("InitialUnknowns")
    if old is not None:
        structure.remove(old)
    if indices:
        unknowns = ET.SubElement(structure, "InitialUnknowns")
        for index in indices:
            ET.SubElement(unknowns, "Unknown", index=index)


def _fmi3_initial_unknowns(root: ET.Element) -> None:
    """FMI 3.0: one ``InitialUnknown`` per output computed during initialisation, after the
    ``Output`` (and derivative) elements, as the schema orders them."""
    structure = root.find("ModelStructure")
    if structure is None:
        structure = ET.SubElement(root, "ModelStructure")
    for old in structure.findall("InitialUnknown"):
        structure.remove(old)
    variables = root.find("ModelVariables")
    computed = [v.get("valueReference") for v in (variables if variables is not None else ())
                if v.get("causality") == "output"
                and v.get("initial", "calculated") in ("calculated", "approx")]
    later = [child for child in structure if child.tag == "EventIndicator"]
    position = list(structure).index(later[0]) if later else len(structure)
    for offset, vr in enumerate(computed):
        structure.insert(position + offset, ET.Element("InitialUnknown", valueReference=vr))


def complete_description(xml_text: bytes, variable_step: bool | None = None) -> bytes:
    """Add the dimensionless unit, the initial unknowns and the tool attributes to a model
    description (FMI 2.0 or 3.0); ``variable_step``, if given, is written as
    ``canHandleVariableCommunicationStepSize``."""
    root = ET.fromstring(xml_text)
    if root.get("fmiVersion", "").startswith("3."):
        _fmi3_initial_unknowns(root)
    else:
        _initial_unknowns(root)
    cosim = root.find("CoSimulation")
    if variable_step is not None and cosim is not None:
        cosim.set("canHandleVariableCommunicationStepSize", str(bool(variable_step)).lower())
    dimensionless = [real for real in root.iter("Real")
                     if real.get("unit") is None and real.get("declaredType") is None]
    for real in dimensionless:
        real.set("unit", DIMENSIONLESS)
    if dimensionless:
        definitions = _unit_definitions(root)
        if not any(u.get("name") == DIMENSIONLESS for u in definitions.iter("Unit")):
            unit = ET.Element("Unit", name=DIMENSIONLESS)
            ET.SubElement(unit, "BaseUnit")
            definitions.insert(0, unit)
    tool = root.get("generationTool", "")
    if "ccpp-cosim" not in tool:
        ours = f"ccpp-cosim {ccpp_cosim.__version__}"
        root.set("generationTool", f"{ours} ({tool})" if tool else ours)
    root.set("version", ccpp_cosim.__version__)
    root.set("license", LICENSE)
    ET.indent(root)
    return ET.tostring(root, encoding="utf-8", xml_declaration=True)


def description_problems(xml_text: bytes, archive_names: set[str]) -> list[str]:
    """What an importing engineer would miss in this FMU's description; empty when complete."""
    root = ET.fromstring(xml_text)
    problems = []
    units = {u.get("name") for u in root.iter("Unit")}
    for scalar in root.iter("ScalarVariable"):
        name = scalar.get("name")
        if not scalar.get("description", "").strip():
            problems.append(f"variable {name} has no description")
        real = scalar.find("Real")
        if real is not None:
            unit = real.get("unit")
            if unit is None:
                problems.append(f"Real variable {name} has no unit")
            elif unit not in units:
                problems.append(f"unit {unit!r} of {name} is not in UnitDefinitions")
    experiment = root.find("DefaultExperiment")
    if experiment is None or None in (experiment.get("stepSize"), experiment.get("stopTime")):
        problems.append("no DefaultExperiment with stopTime and stepSize")
    if "documentation/index.html" not in archive_names:
        problems.append("no documentation/index.html")
    cosim = root.find("CoSimulation")
    if cosim is None:
        problems.append("no CoSimulation element")
    elif cosim.get("canGetAndSetFMUstate") == "true" or cosim.get("canSerializeFMUstate") == "true":
        problems.append("claims FMU state handling, which the wrappers do not provide")
    return problems
