"""Making the built FMUs run in other tools: description completion, the project's FMI runtime
and the native loader in front of it.

:func:`finish_fmu` is the one post-build step :func:`ccpp_cosim.build.build_fmu` calls.
"""

from __future__ import annotations

import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET
from typing import Literal

from ccpp_cosim.export.description import complete_description, description_problems
from ccpp_cosim.export.native_loader import (NativeLoaderError, PythonRecord, find_compiler,
                                             with_native_loader)
from ccpp_cosim.export.requirements import REQUIREMENTS, requirements_text
from ccpp_cosim.export.runtime import compile_runtime, fmi_version, module_namespaces

Runtime = Literal["ccpp", "pythonfmu"]
RUNTIMES: tuple[Runtime, ...] = ("ccpp", "pythonfmu")

__all__ = ["finish_fmu", "complete_description", "description_problems", "NativeLoaderError",
           "PythonRecord", "RUNTIMES", "Runtime"]


def finish_fmu(fmu: Path, model_identifier: str, python: PythonRecord | None = None,
               runtime: Runtime = "ccpp", variable_step: bool | None = None) -> Path:
    """Complete the model description (``variable_step``: see
    :func:`complete_description`) and put the native loader and the Linux runtime (the
    project's, or pythonfmu's or pythonfmu3's binary) into the FMU, in place; FMI 2.0 or 3.0,
    as the description says."""
    if runtime not in RUNTIMES:
        raise ValueError(f"unknown FMU runtime {runtime!r} (known: {', '.join(RUNTIMES)})")
    fmu = Path(fmu)
    with zipfile.ZipFile(fmu) as archive:
        entries = [(info, archive.read(info)) for info in archive.infolist()]
    entries = [(info, complete_description(data, variable_step)
                if info.filename == "modelDescription.xml" else data) for info, data in entries]
    if all(info.filename != REQUIREMENTS for info, _ in entries):
        text = requirements_text({info.filename: data for info, data in entries})
        entries.append((zipfile.ZipInfo(REQUIREMENTS, entries[0][0].date_time),
                        text.encode("utf-8")))
    files = {info.filename: data for info, data in entries}
    version = fmi_version(ET.fromstring(files["modelDescription.xml"]))
    compiled = None
    if runtime == "ccpp" and find_compiler() is not None:
        with tempfile.TemporaryDirectory(prefix="ccpp_runtime_") as tmp:
            compiled = compile_runtime(files["modelDescription.xml"], module_namespaces(files),
                                       Path(tmp) / "runtime.so", python).read_bytes()
    if version == "2.0" or compiled is not None:
        entries = with_native_loader(entries, model_identifier, python, compiled, version)
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as archive:
        for info, data in entries:
            archive.writestr(info, data)
    return fmu
