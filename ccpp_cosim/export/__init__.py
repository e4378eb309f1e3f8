"""Making the built FMUs run in other tools: description completion and the native loader.

:func:`finish_fmu` is the one post-build step :func:`ccpp_cosim.build.build_fmu` calls.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

from ccpp_cosim.export.description import complete_description, description_problems
from ccpp_cosim.export.native_loader import NativeLoaderError, PythonRecord, with_native_loader

__all__ = ["finish_fmu", "complete_description", "description_problems", "NativeLoaderError",
           "PythonRecord"]


def finish_fmu(fmu: Path, model_identifier: str, python: PythonRecord | None = None) -> Path:
    """Complete the model description and put the native loader into the FMU, in place."""
    fmu = Path(fmu)
    with zipfile.ZipFile(fmu) as archive:
        entries = [(info, archive.read(info)) for info in archive.infolist()]
    entries = [(info, complete_description(data) if info.filename == "modelDescription.xml"
                else data) for info, data in entries]
    entries = with_native_loader(entries, model_identifier, python)
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as archive:
        for info, data in entries:
            archive.writestr(info, data)
    return fmu
