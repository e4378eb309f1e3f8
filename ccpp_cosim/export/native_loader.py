"""A native loader in each FMU, so that hosts without Python in their process can run it.

An FMU runtime that calls Python leaves the Python C API unresolved: a host with no Python in
its process (a C/C++ master, the ``ecos`` CLI, Simulink, Dymola, OMSimulator) fails with
``undefined symbol: _Py_NoneStruct``. So ``binaries/linux64/<id>.so`` is ``loader.c``, and the
runtime sits next to it: the project's own (``<id>.runtime.so``, :mod:`ccpp_cosim.export.runtime`;
pythonfmu's binary is then left out) or, built with ``runtime="pythonfmu"``, pythonfmu's binary
renamed to ``<id>.pythonfmu.so``. On first use the loader takes the host's Python if there is
one, otherwise it loads the libpython recorded here (the runtime starts it as the python
executable recorded here: a venv's ``bin/python`` gives the venv's site-packages), then
forwards every fmi2 call to the runtime. Windows binaries are left as pythonfmu made them.

Run-time overrides (environment): ``CCPP_COSIM_LIBPYTHON`` (path of ``libpython3.X.so.1.0``),
``CCPP_COSIM_PYTHON`` (the python executable whose installation and packages to use); the usual
``PYTHONHOME``/``PYTHONPATH`` still apply.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path

LOADER_SOURCE = Path(__file__).with_name("loader.c")
REAL_BINARY_SUFFIX = ".pythonfmu.so"
RUNTIME_SUFFIX = ".runtime.so"


class NativeLoaderError(RuntimeError):
    """The loader could not be compiled although a compiler is there; the message has its output."""


@dataclass(frozen=True)
class PythonRecord:
    """What the loader needs to start the building interpreter in a process that has none.

    ``libpython``: absolute path of the shared library (may not exist for a static build);
    ``soname``: its name for the dynamic linker's search path; ``executable``: the python binary
    (for a venv, the venv's own ``bin/python``, whose ``pyvenv.cfg`` points at the base install).
    """

    libpython: str
    soname: str
    executable: str
    version: str = f"{sys.version_info.major}.{sys.version_info.minor}"
    include: str = sysconfig.get_paths()["include"]


def building_python() -> PythonRecord:
    """The interpreter running this build, found the way its own ``sysconfig`` describes it."""
    soname = sysconfig.get_config_var("INSTSONAME") or ""
    if not soname.endswith(".so.1.0"):  # a static build names its archive here
        soname = (f"libpython{sys.version_info.major}.{sys.version_info.minor}"
                  f"{sys.abiflags}.so.1.0")
    candidates = [Path(d) / soname for d in (sysconfig.get_config_var("LIBDIR"),
                                             sysconfig.get_config_var("LIBPL"),
                                             f"/usr/lib/{sysconfig.get_config_var('MULTIARCH')}")
                  if d]
    libpython = next((c for c in candidates if c.is_file()), candidates[0])
    return PythonRecord(str(libpython), soname, os.path.abspath(sys.executable))


def find_fmi_headers() -> Path:
    """The FMI 2.0 headers that fmpy ships (``fmpy/c-code``)."""
    import fmpy

    headers = Path(fmpy.__file__).parent / "c-code"
    if not (headers / "fmi2Functions.h").is_file():
        raise NativeLoaderError(f"FMI 2.0 headers not found in {headers}")
    return headers


def find_compiler() -> str | None:
    """``$CC`` if set, else gcc or cc on the PATH."""
    return os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")


def _c_string(text: str) -> str:
    return json.dumps(text, ensure_ascii=False)  # a JSON string is a valid C string literal here


def loader_config(real_binary: str, python: PythonRecord, own_runtime: bool = False) -> str:
    """The ``loader_config.h`` that records the build-time defaults."""
    return "".join(f"#define {name} {_c_string(value)}\n" for name, value in (
        ("CCPP_LIBPYTHON", python.libpython),
        ("CCPP_LIBPYTHON_SONAME", python.soname),
        ("CCPP_PYTHON", python.executable),
        ("CCPP_REAL_BINARY", real_binary),
        ("CCPP_PYTHON_VERSION", python.version),
    )) + f"#define CCPP_OWN_RUNTIME {int(own_runtime)}\n"


def compile_loader(model_identifier: str, out: Path, python: PythonRecord | None = None,
                   compiler: str | None = None, own_runtime: bool = False) -> Path:
    """Compile the loader for one FMU into the shared library ``out``: in front of the
    project's runtime (``own_runtime``) or of pythonfmu's binary."""
    compiler = compiler or find_compiler()
    if compiler is None:
        raise NativeLoaderError("no C compiler (gcc/cc, or $CC)")
    python = python or building_python()
    with tempfile.TemporaryDirectory(prefix="ccpp_loader_") as tmp:
        config = Path(tmp) / "loader_config.h"
        suffix = RUNTIME_SUFFIX if own_runtime else REAL_BINARY_SUFFIX
        config.write_text(loader_config(model_identifier + suffix, python, own_runtime),
                          encoding="utf-8")
        command = [compiler, "-shared", "-fPIC", "-O2", "-std=gnu11", "-Wall",
                   "-fvisibility=hidden", "-Wl,-Bsymbolic", "-Wl,-z,nodelete",
                   f"-I{tmp}", f"-I{find_fmi_headers()}",
                   "-o", str(out), str(LOADER_SOURCE), "-ldl", "-lpthread"]
        result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise NativeLoaderError(f"{' '.join(command)} failed:\n{result.stderr}")
    return out


def linux_binary_names(model_identifier: str) -> tuple[str, str]:
    """Archive names of the loader and of the renamed pythonfmu binary."""
    base = f"binaries/linux64/{model_identifier}"
    return base + ".so", base + REAL_BINARY_SUFFIX


def with_native_loader(entries: list[tuple[zipfile.ZipInfo, bytes]], model_identifier: str,
                       python: PythonRecord | None = None, runtime: bytes | None = None
                       ) -> list[tuple[zipfile.ZipInfo, bytes]]:
    """FMU archive entries with the loader in place of pythonfmu's linux64 binary, and behind it
    ``runtime`` (the compiled project runtime; pythonfmu's binary is dropped) or, without one,
    pythonfmu's binary renamed.

    Without a compiler the entries come back unchanged, with a warning: the FMU then loads only in
    Python hosts, or with libpython preloaded.
    """
    loader_name, real_name = linux_binary_names(model_identifier)
    runtime_name = loader_name[:-3] + RUNTIME_SUFFIX
    names = {info.filename for info, _ in entries}
    if loader_name not in names or real_name in names or runtime_name in names:
        return entries  # no linux64 binary, or the loader is in already
    if find_compiler() is None:
        warnings.warn(f"{model_identifier}: no C compiler, so no native loader: the FMU loads in "
                      "Python hosts only (native hosts need LD_PRELOAD of libpython)",
                      RuntimeWarning, stacklevel=2)
        return entries
    with tempfile.TemporaryDirectory(prefix="ccpp_loader_") as tmp:
        out = compile_loader(model_identifier, Path(tmp) / "loader.so", python,
                             own_runtime=runtime is not None)
        loader = out.read_bytes()
    result = []
    for info, data in entries:
        if info.filename == loader_name:
            behind = zipfile.ZipInfo(runtime_name if runtime is not None else real_name,
                                     info.date_time)
            behind.external_attr, behind.compress_type = info.external_attr, info.compress_type
            result += [(behind, runtime if runtime is not None else data), (info, loader)]
        else:
            result.append((info, data))
    return result
