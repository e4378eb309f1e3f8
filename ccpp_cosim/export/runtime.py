"""Compiling the project's FMI runtime for one FMU: ``fmi2_runtime.c`` or ``fmi3_runtime.c``, each
with ``runtime_core.c``, what both share.

Everything the runtime checks without asking Python is compiled in from the FMU's final
``modelDescription.xml``: the GUID (FMI 3.0: the instantiation token), and per value reference the
variable's type, name, and whether it may be set before and after initialisation (FMI 2.0,
section 2.2.7; FMI 3.0, section 2.3.x, the same rules: before, any variable with ``initial`` exact
or approx and every input; after, inputs and tunable parameters only; never constants,
calculated parameters, outputs or the independent variable). The Python half
(``runtime_boot.py``) is compiled in as text, so the runtime needs nothing installed but Python.
"""

from __future__ import annotations

import hashlib
import subprocess
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

from ccpp_cosim.export.native_loader import (NativeLoaderError, PythonRecord, building_python,
                                             find_compiler, find_fmi_headers)
from ccpp_cosim.fmi_slave import RUNTIME_NAMESPACE_PREFIX

HERE = Path(__file__).parent
RUNTIME_SOURCES = {"2.0": HERE / "fmi2_runtime.c", "3.0": HERE / "fmi3_runtime.c"}
CORE_SOURCE = HERE / "runtime_core.c"
BOOT_SOURCE = HERE / "runtime_boot.py"
# The variable kinds of each version's runtime, in the order of its C tables (VARS[].kind).
KINDS = {"2.0": ("Real", "Integer", "Boolean", "String"),
         "3.0": ("Float64", "Int32", "Int64", "UInt64", "Boolean", "String")}
_FMI3_ALIASES = {"Enumeration": "Int64"}  # pythonfmu3 gets and sets enumerations as Int64

# FMI 2.0 table 2.2.7: the default ``initial`` of a causality/variability pair.
_DEFAULT_INITIAL = {("parameter", "fixed"): "exact", ("parameter", "tunable"): "exact",
                    ("calculatedParameter", "fixed"): "calculated",
                    ("calculatedParameter", "tunable"): "calculated",
                    ("output", "constant"): "exact", ("local", "constant"): "exact"}


@dataclass(frozen=True)
class VariableRule:
    """What the runtime needs of one variable."""

    value_reference: int
    name: str
    kind: str
    settable_initially: bool
    settable_stepping: bool
    what: str


def _what(causality: str, variability: str) -> str:
    if variability == "constant":
        return "a constant"
    return {"parameter": f"a {variability} parameter", "calculatedParameter":
            "a calculated parameter", "input": "an input", "output": "an output",
            "local": "a local variable", "independent": "the independent variable"}.get(
                causality, f"of causality {causality}")


def fmi_version(root: ET.Element) -> str:
    """``"2.0"`` or ``"3.0"``: the model description's standard, as the runtime sources name it."""
    version = root.get("fmiVersion", "")
    if version.startswith("3."):
        return "3.0"
    if version.startswith("2."):
        return "2.0"
    raise NativeLoaderError(f"fmiVersion {version!r}: the project's runtime is for FMI 2.0 and 3.0")


def _typed_variables(root: ET.Element) -> Iterator[tuple[ET.Element, str | None]]:
    """Each variable's element (its attributes) and its kind for the runtime (None: not one the
    runtime handles)."""
    if fmi_version(root) == "2.0":
        for scalar in root.iter("ScalarVariable"):
            tag = next((child.tag for child in scalar
                        if child.tag in KINDS["2.0"] + ("Enumeration",)), None)
            yield scalar, "Integer" if tag == "Enumeration" else tag
        return
    variables = root.find("ModelVariables")
    for variable in variables if variables is not None else ():
        if variable.find("Dimension") is not None:
            raise NativeLoaderError(f"variable {variable.get('name')} is an array: the "
                                    "project's FMI 3.0 runtime exchanges scalars only")
        kind = _FMI3_ALIASES.get(variable.tag, variable.tag)
        if kind not in KINDS["3.0"]:
            raise NativeLoaderError(f"variable {variable.get('name')} is of type "
                                    f"{variable.tag}, which the project's FMI 3.0 runtime does "
                                    "not exchange")
        yield variable, kind


def variable_rules(xml_text: bytes) -> list[VariableRule]:
    """The rules for every variable of a model description (FMI 2.0 or 3.0)."""
    rules = []
    for element, kind in _typed_variables(ET.fromstring(xml_text)):
        if kind is None:
            continue
        causality = element.get("causality", "local")
        variability = element.get("variability") or (
            "continuous" if kind in ("Real", "Float64") else "discrete")
        if causality == "structuralParameter":
            causality = "parameter"
        initial = element.get("initial") or _DEFAULT_INITIAL.get((causality, variability),
                                                                 "calculated")
        if causality in ("input", "independent"):
            initial = "none"
        settable_initially = variability != "constant" and (
            causality == "input" or (initial in ("exact", "approx")
                                     and causality not in ("calculatedParameter",
                                                           "independent")))
        settable_stepping = causality == "input" or (causality == "parameter"
                                                     and variability == "tunable")
        rules.append(VariableRule(int(element.get("valueReference", "-1")),
                                  element.get("name", "?"), kind, settable_initially,
                                  settable_stepping, _what(causality, variability)))
    return rules


def c_string(text: str) -> str:
    """A C string literal of ``text`` (UTF-8), split into lines for the compiler."""
    pieces, line = [], []
    for byte in text.encode("utf-8"):
        char = chr(byte)
        if char in '"\\' or not 32 <= byte < 127:
            line.append(f"\\{byte:03o}")
        else:
            line.append(char)
        if char == "\n":
            pieces.append('"' + "".join(line) + '"')
            line = []
    pieces.append('"' + "".join(line) + '"')
    return "\n    ".join(pieces)


def module_namespaces(files: dict[str, bytes]) -> str:
    """The namespaces of an FMU's bundled modules (archive name → content), as the runtime
    reads them (``name=namespace;…``): the packages under a hash of all their Python sources,
    so that FMUs with the same code share them and any difference gets its own, and the
    wrapper script (``resources/slavemodule.txt``) under a hash of that and of itself."""
    script = files.get("resources/slavemodule.txt", b"").decode("utf-8").strip()
    top_level = set()
    packages = hashlib.sha256()
    for name in sorted(files):
        if name.startswith("resources/") and name.endswith(".py"):
            top = name[len("resources/"):].partition("/")[0].removesuffix(".py")
            top_level.add(top)
            if top != script:
                packages.update(name.encode("utf-8") + b"\0" + files[name] + b"\0")
    shared = RUNTIME_NAMESPACE_PREFIX + packages.hexdigest()[:16]
    own = hashlib.sha256(shared.encode() + files.get(f"resources/{script}.py", b""))
    namespaces = {name: shared for name in sorted(top_level - {script})}
    if script:
        namespaces[script] = RUNTIME_NAMESPACE_PREFIX + own.hexdigest()[:16]
    return ";".join(f"{name}={namespace}" for name, namespace in namespaces.items())


def runtime_header(xml_text: bytes, python: PythonRecord, namespaces: str) -> str:
    """``runtime_model.h``: the FMU's identity, variable tables, log categories and boot code."""
    root = ET.fromstring(xml_text)
    version = fmi_version(root)
    cosim = root.find("CoSimulation")
    identifier = cosim.get("modelIdentifier") if cosim is not None else None
    token = root.get("guid" if version == "2.0" else "instantiationToken")
    if not identifier or not token:
        raise NativeLoaderError("the model description has no guid (instantiationToken) or "
                                "co-simulation identifier")
    rules = variable_rules(xml_text)
    if any(rule.value_reference < 0 for rule in rules):
        raise NativeLoaderError("a variable without valueReference")
    size = max((rule.value_reference for rule in rules), default=-1) + 1
    if size > 1_000_000:
        raise NativeLoaderError(f"value references up to {size - 1}: too sparse for the table")
    by_reference = {rule.value_reference: rule for rule in rules}
    rows = []
    for vr in range(size):
        rule = by_reference.get(vr)
        rows.append("{0, 0, 0, 0, NULL, NULL}" if rule is None else
                    f"{{1, {KINDS[version].index(rule.kind)}, {int(rule.settable_initially)}, "
                    f"{int(rule.settable_stepping)}, {c_string(rule.name)}, "
                    f"{c_string(rule.what)}}}")
    categories = [c.get("name", "") for c in root.iter("Category")] or ["logAll"]
    return "\n".join([
        "typedef struct {",
        "    unsigned char present, kind, settable_initially, settable_stepping;",
        "    const char *name, *what;",
        "} var_info;",
        f"#define MODEL_GUID {c_string(token)}",
        f"#define MODEL_IDENTIFIER {c_string(identifier)}",
        f"#define RUNTIME_PYTHON {c_string(python.executable)}",
        f"#define RUNTIME_NAMESPACES {c_string(namespaces)}",
        f"#define N_VARS {size}u",
        f"static const var_info VARS[{max(size, 1)}] = {{",
        "    " + (",\n    ".join(rows) if rows else "{0, 0, 0, 0, NULL, NULL}"),
        "};",
        f"#define N_CATEGORIES {len(categories)}",
        "static const char *const CATEGORIES[] = {"
        + ", ".join(c_string(c) for c in categories) + "};",
        "static const char RUNTIME_BOOT[] =",
        "    " + c_string(BOOT_SOURCE.read_text(encoding="utf-8")) + ";",
        "",
    ])


def compile_runtime(xml_text: bytes, namespaces: str, out: Path,
                    python: PythonRecord | None = None, compiler: str | None = None) -> Path:
    """Compile the runtime of the model description's FMI version for the FMU with this model
    description and module namespaces (:func:`module_namespaces`) into ``out``."""
    compiler = compiler or find_compiler()
    if compiler is None:
        raise NativeLoaderError("no C compiler (gcc/cc, or $CC)")
    python = python or building_python()
    with tempfile.TemporaryDirectory(prefix="ccpp_runtime_") as tmp:
        (Path(tmp) / "runtime_model.h").write_text(runtime_header(xml_text, python, namespaces),
                                                   encoding="utf-8")
        command = [compiler, "-shared", "-fPIC", "-O2", "-std=gnu11", "-Wall",
                   "-fvisibility=hidden", "-Wl,-Bsymbolic", "-Wl,-z,nodelete",
                   f"-I{tmp}", f"-I{find_fmi_headers()}", f"-I{python.include}",
                   "-o", str(out), str(RUNTIME_SOURCES[fmi_version(ET.fromstring(xml_text))]),
                   str(CORE_SOURCE), "-ldl", "-lpthread", "-lm"]
        result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise NativeLoaderError(f"{' '.join(command)} failed:\n{result.stderr}")
    return out
