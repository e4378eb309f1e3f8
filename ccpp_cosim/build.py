"""Build the FMUs: each ``fmus/<name>/*_fmu.py`` wrapper becomes one FMI 2.0 co-simulation FMU
(or, ``fmi_version="3.0"``, one FMI 3.0 co-simulation FMU: :mod:`ccpp_cosim.export.fmi3`).

pythonfmu packs the wrapper script; we add a clean copy of the ``ccpp_cosim`` package as project
files (so each FMU carries the model code it runs), the FMU's README as its documentation, and we
complete the model description pythonfmu writes with units and ``UnitDefinitions``.
"""

from __future__ import annotations

import importlib.util
import shutil
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

from pythonfmu.builder import FmuBuilder

from ccpp_cosim.export import Runtime, finish_fmu
from ccpp_cosim.fmi_slave import ModelSlave, is_model_slave
from ccpp_cosim.model import Model
from ccpp_cosim.units import base_unit

PACKAGE_DIR = Path(__file__).resolve().parent
REPO_ROOT = PACKAGE_DIR.parent
FMU_SOURCES = REPO_ROOT / "fmus"


class BuildError(RuntimeError):
    """An FMU could not be built; the message names the wrapper script and the cause."""


@dataclass(frozen=True)
class FmuSource:
    """One FMU wrapper: its folder name (``bldc``), script and slave class."""

    name: str
    script: Path
    slave_class: type[ModelSlave]

    @property
    def model_class(self) -> type[Model]:
        return self.slave_class.model_class

    @property
    def model_identifier(self) -> str:
        return self.slave_class.__name__

    @property
    def readme(self) -> Path:
        return self.script.parent / "README.md"


def load_slave_class(script: Path) -> type[ModelSlave]:
    """Import a wrapper script under its own (unique) module name and return its slave class."""
    module_name = script.stem
    module = sys.modules.get(module_name)
    if module is None or Path(getattr(module, "__file__", "")).resolve() != script.resolve():
        spec = importlib.util.spec_from_file_location(module_name, script)
        if spec is None or spec.loader is None:
            raise BuildError(f"{script}: cannot be imported")
        module = importlib.util.module_from_spec(spec)
        sys.modules[module_name] = module
        spec.loader.exec_module(module)
    slaves = [obj for obj in vars(module).values()
              if is_model_slave(obj) and obj.__module__ == module_name]
    if len(slaves) != 1:
        raise BuildError(f"{script}: expected one ModelSlave subclass, found {len(slaves)}")
    return slaves[0]


def fmu_source(script: Path) -> FmuSource:
    script = Path(script).resolve()
    return FmuSource(script.parent.name, script, load_slave_class(script))


def discover(root: Path = FMU_SOURCES) -> dict[str, FmuSource]:
    """All FMU wrappers below ``root``, by folder name."""
    if not root.is_dir():
        raise BuildError(f"no FMU sources at {root} (install the project with 'pip install -e .')")
    sources = {}
    for script in sorted(root.glob("*/*_fmu.py")):
        source = fmu_source(script)
        sources[source.name] = source
    return sources


def _copy_package(dest: Path) -> Path:
    target = dest / "ccpp_cosim"
    shutil.copytree(PACKAGE_DIR, target, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    return target


def _documentation(source: FmuSource, dest: Path) -> Path:
    """FMI documentation folder: the README and an index.html that shows it."""
    doc = dest / "documentation"
    doc.mkdir()
    if source.readme.is_file():
        text = source.readme.read_text(encoding="utf-8")
        shutil.copy2(source.readme, doc / "README.md")
        for image in source.readme.parent.glob("*.png"):
            shutil.copy2(image, doc / image.name)
    else:
        text = source.model_class.__doc__ or source.model_identifier
    escaped = text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    (doc / "index.html").write_text(
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{source.model_identifier}"
        f"</title></head><body><pre>{escaped}</pre></body></html>\n", encoding="utf-8")
    return doc


def complete_model_description(xml_text: bytes, model_class: type[Model]) -> bytes:
    """Add each variable's unit and the ``UnitDefinitions`` element to pythonfmu's description."""
    root = ET.fromstring(xml_text)
    variables = {v.name: v for v in model_class.variables}
    used: set[str] = set()
    for scalar in root.iter("ScalarVariable"):
        var = variables.get(scalar.get("name", ""))
        real = scalar.find("Real")
        if var is None or real is None or var.unit == "1":
            continue
        base_unit(var.unit)
        real.set("unit", var.unit)
        used.add(var.unit)
    if used:
        definitions = ET.Element("UnitDefinitions")
        for unit in sorted(used):
            element = ET.SubElement(definitions, "Unit", name=unit)
            base = base_unit(unit)
            attrib = {key: str(value) for key, value in base.exponents.items() if value}
            if base.factor != 1.0:
                attrib["factor"] = repr(base.factor)
            ET.SubElement(element, "BaseUnit", attrib)
        position = list(root).index(root.find("CoSimulation")) + 1
        root.insert(position, definitions)
    ET.indent(root)
    return ET.tostring(root, encoding="utf-8", xml_declaration=True)


def _rewrite_description(fmu: Path, model_class: type[Model]) -> None:
    with zipfile.ZipFile(fmu) as archive:
        entries = [(info, archive.read(info)) for info in archive.infolist()]
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as archive:
        for info, data in entries:
            if info.filename == "modelDescription.xml":
                data = complete_model_description(data, model_class)
            archive.writestr(info, data)


def _check_pythonfmu() -> None:
    import pythonfmu

    binaries = Path(pythonfmu.__file__).parent / "resources" / "binaries" / "linux64"
    if not binaries.is_dir():
        raise BuildError(f"pythonfmu imported from {Path(pythonfmu.__file__).parent} has no "
                         "native binaries (an unpacked FMU's copy?): build from a process that "
                         "imports the installed pythonfmu")


def build_fmu(source: FmuSource, out_dir: Path, runtime: Runtime = "ccpp") -> Path:
    """Build one FMU into ``out_dir`` and return its path. ``runtime``: the project's FMI
    runtime (``"ccpp"``) or pythonfmu's own binary (``"pythonfmu"``, for comparisons)."""
    _check_pythonfmu()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="ccpp_build_") as tmp:
        tmp_path = Path(tmp)
        package = _copy_package(tmp_path)
        documentation = _documentation(source, tmp_path)
        try:
            fmu = FmuBuilder.build_FMU(
                source.script, dest=out_dir, project_files=[package],
                documentation_folder=documentation,
                canHandleVariableCommunicationStepSize=source.model_class.step_sequence_invariant)
        except Exception as error:
            raise BuildError(f"{source.script}: pythonfmu build failed: {error}") from error
    fmu = Path(fmu)
    _rewrite_description(fmu, source.model_class)
    finish_fmu(fmu, source.model_identifier, runtime=runtime)
    return fmu


FMI_VERSIONS = ("2.0", "3.0")


def build_all(out_dir: Path, names: list[str] | None = None,
              root: Path = FMU_SOURCES, runtime: Runtime = "ccpp",
              fmi_version: str = "2.0") -> list[Path]:
    """Build the named FMUs (all when none) into ``out_dir``: FMI 2.0 co-simulation FMUs, or
    their FMI 3.0 builds (:func:`ccpp_cosim.export.fmi3.build_fmi3`), with the project's
    runtime for that version unless ``runtime="pythonfmu"``."""
    if fmi_version not in FMI_VERSIONS:
        raise BuildError(f"FMI version {fmi_version!r}: known are {', '.join(FMI_VERSIONS)}")
    sources = discover(root)
    unknown = sorted(set(names or []) - set(sources))
    if unknown:
        raise BuildError(f"unknown FMU {', '.join(unknown)} (known: {', '.join(sources)})")
    selected = [sources[name] for name in (names or sources)]
    if fmi_version == "3.0":
        from ccpp_cosim.export.fmi3 import build_fmi3

        return [build_fmi3(source, out_dir, runtime) for source in selected]
    return [build_fmu(source, out_dir, runtime) for source in selected]
