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
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path

LOADER_SOURCES = {"2.0": Path(__file__).with_name("loader.c"),
                  "3.0": Path(__file__).with_name("loader3.c")}
LOADER_CORE = Path(__file__).with_name("loader_core.c")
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
    """The FMI 2.0 and 3.0 headers that fmpy ships (``fmpy/c-code``)."""
    import fmpy

    headers = Path(fmpy.__file__).parent / "c-code"
    for name in ("fmi2Functions.h", "fmi3Functions.h", "fmi3FunctionTypes.h"):
        if not (headers / name).is_file():
            raise NativeLoaderError(f"FMI header {name} not found in {headers}")
    return headers


_FUNCTION_TYPE = re.compile(r"typedef\s+(?P<result>[\w*\s]+?)\s*(?P<name>fmi3\w+)TYPE\s*"
                            r"\((?P<parameters>[^;]*)\)\s*;")


def fmi3_forwarding(function_types: str) -> str:
    """``loader3_forward.h``: for every function type of ``fmi3FunctionTypes.h`` (but
    fmi3GetVersion, which the loader answers), the runtime's function pointer, its lookup in
    ``resolve_all`` and the exported function that forwards to it once the runtime is loaded
    (a status function answers fmi3Error without one, an instantiation NULL with the reason
    logged, fmi3FreeInstance nothing)."""
    pointers, lookups, functions = [], [], []
    for match in _FUNCTION_TYPE.finditer(function_types):
        name, result = match["name"], " ".join(match["result"].split())
        if name == "fmi3GetVersion":
            continue
        parameters = " ".join(match["parameters"].split())
        arguments = ", ".join(re.sub(r"\W", "", p.split()[-1].split("[")[0])
                              for p in parameters.split(","))
        call = f"real_{name}({arguments})"
        if result == "fmi3Status":
            body = f"return ensure_loaded() ? {call} : fmi3Error;"
        elif result == "fmi3Instance":
            body = (f"if (!ensure_loaded()) {{\n        load_failed(instanceName, "
                    f"instanceEnvironment, logMessage);\n        return NULL;\n    }}\n"
                    f"    return {call};")
        elif result == "void" and arguments == "instance":
            body = f"if (instance != NULL && ensure_loaded()) {call};"
        else:
            raise NativeLoaderError(f"{name}: no forwarding rule for a function returning "
                                    f"{result}")
        pointers.append(f"static {name}TYPE *real_{name};")
        lookups.append(f"resolve(handle, (void **)&real_{name}, \"{name}\")")
        functions.append(f"{result} {name}({parameters}) {{\n    {body}\n}}\n")
    if len(pointers) < 60:
        raise NativeLoaderError(f"only {len(pointers)} FMI 3.0 functions found in the headers")
    return "\n".join([*pointers, "",
                      "static int resolve_all(void *handle) {",
                      "    return " + " &&\n           ".join(lookups) + ";", "}", "",
                      *functions])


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
                   compiler: str | None = None, own_runtime: bool = False,
                   fmi_version: str = "2.0") -> Path:
    """Compile the loader for one FMU into the shared library ``out``: in front of the
    project's runtime (``own_runtime``; always for FMI 3.0) or of pythonfmu's binary."""
    compiler = compiler or find_compiler()
    if compiler is None:
        raise NativeLoaderError("no C compiler (gcc/cc, or $CC)")
    if fmi_version not in LOADER_SOURCES or (fmi_version == "3.0" and not own_runtime):
        raise NativeLoaderError(f"no native loader for FMI {fmi_version} "
                                f"{'' if own_runtime else 'without the project runtime'}")
    python = python or building_python()
    headers = find_fmi_headers()
    with tempfile.TemporaryDirectory(prefix="ccpp_loader_") as tmp:
        config = Path(tmp) / "loader_config.h"
        suffix = RUNTIME_SUFFIX if own_runtime else REAL_BINARY_SUFFIX
        config.write_text(loader_config(model_identifier + suffix, python, own_runtime),
                          encoding="utf-8")
        if fmi_version == "3.0":
            types = (headers / "fmi3FunctionTypes.h").read_text(encoding="utf-8")
            (Path(tmp) / "loader3_forward.h").write_text(fmi3_forwarding(types),
                                                         encoding="utf-8")
        command = [compiler, "-shared", "-fPIC", "-O2", "-std=gnu11", "-Wall",
                   "-fvisibility=hidden", "-Wl,-Bsymbolic", "-Wl,-z,nodelete",
                   f"-I{tmp}", f"-I{headers}", "-o", str(out),
                   str(LOADER_SOURCES[fmi_version]), str(LOADER_CORE), "-ldl", "-lpthread"]
        result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise NativeLoaderError(f"{' '.join(command)} failed:\n{result.stderr}")
    return out


LINUX_PLATFORMS = {"2.0": "linux64", "3.0": "x86_64-linux"}  # binaries/<platform>/


def fmu_libraries_without_runtime(maps: str | None = None) -> list[str]:
    """FMU binaries mapped into this process (``…/binaries/<platform>/*.so``, per
    ``/proc/self/maps`` or ``maps``) that are not the project's loader and runtime: pythonfmu's
    or pythonfmu3's binary, renamed or not, or another FMU's. Only those can corrupt the heap at
    exit (pythonfmu's finaliser runs after its own static destructors); the project's runtime
    never finalises Python and frees nothing at exit."""
    if maps is None:
        try:
            with open("/proc/self/maps", encoding="utf-8", errors="replace") as file:
                maps = file.read()
        except OSError:
            return ["(no /proc/self/maps)"]
    mapped = set()
    for line in maps.splitlines():
        fields = line.split(maxsplit=5)
        path = fields[5].strip().removesuffix(" (deleted)") if len(fields) == 6 else ""
        if "/binaries/" in path and path.endswith(".so"):
            mapped.add(path)
    ours = {path.removesuffix(RUNTIME_SUFFIX) for path in mapped if path.endswith(RUNTIME_SUFFIX)}
    return sorted(path for path in mapped
                  if not path.endswith(RUNTIME_SUFFIX) and path.removesuffix(".so") not in ours)


def linux_binary_names(model_identifier: str, fmi_version: str = "2.0") -> tuple[str, str]:
    """Archive names of the loader and of the renamed pythonfmu binary."""
    base = f"binaries/{LINUX_PLATFORMS[fmi_version]}/{model_identifier}"
    return base + ".so", base + REAL_BINARY_SUFFIX


def with_native_loader(entries: list[tuple[zipfile.ZipInfo, bytes]], model_identifier: str,
                       python: PythonRecord | None = None, runtime: bytes | None = None,
                       fmi_version: str = "2.0") -> list[tuple[zipfile.ZipInfo, bytes]]:
    """FMU archive entries with the loader in place of pythonfmu's (pythonfmu3's) Linux binary,
    and behind it ``runtime`` (the compiled project runtime; pythonfmu's binary is dropped) or,
    without one (FMI 2.0 only), pythonfmu's binary renamed.

    Without a compiler the entries come back unchanged, with a warning: the FMU then loads only in
    Python hosts, or with libpython preloaded.
    """
    loader_name, real_name = linux_binary_names(model_identifier, fmi_version)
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
                             own_runtime=runtime is not None, fmi_version=fmi_version)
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
