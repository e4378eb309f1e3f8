"""FMI 3.0 builds for the tests, cached as the master caches its FMI 2.0 builds (in the temp dir's
``ccpp_cosim-fmus``, under the same fingerprint of everything an FMU carries), and unpacked for
the scripted FMI 3.0 host (``tests/c_host/fmi3_script.c``) with their variables named by FMI 2.0
types, so that the FMI 2.0 suite's scripts drive them unchanged."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from ccpp_cosim.build import FmuSource
from ccpp_cosim.export.fmi3 import build_fmi3
from ccpp_cosim.master.resolve import _fingerprint, fmu_cache_root
from robustness import host as h

HOST_SOURCE = Path(__file__).resolve().parents[1] / "c_host" / "fmi3_script.c"
FMI2_TYPE = {"Float64": "Real", "Int32": "Integer", "Int64": "Integer", "Boolean": "Boolean",
             "String": "String"}


def built_fmi3(source: FmuSource) -> Path:
    """The FMI 3.0 FMU of a wrapper, built once per fingerprint."""
    target = fmu_cache_root() / f"{_fingerprint(source)}-fmi3" / f"{source.model_identifier}.fmu"
    if not target.is_file():
        fmu_cache_root().mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(prefix="staging_", dir=fmu_cache_root()) as staging:
            built = build_fmi3(source, Path(staging))
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(built, target)
    return target


def unpack(fmu: Path, folder: Path) -> h.Unpacked:
    fmi3 = h.unpack(fmu, folder)
    variables = tuple(h.Variable(v.name, v.vr, FMI2_TYPE.get(v.type, v.type), v.causality,
                                 v.variability) for v in fmi3.variables)
    return h.Unpacked(fmi3.folder, fmi3.identifier, fmi3.guid, variables)
