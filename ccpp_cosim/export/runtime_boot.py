"""The Python half of the FMU runtimes (``runtime_core.c``, for FMI 2.0 and 3.0): finding the
slave class of one FMU and importing that FMU's bundled modules apart from everything else in the
process.

The build compiles this file's text into each FMU's runtime library, which runs it once per
loaded FMU in a fresh namespace (never in ``sys.modules``), so it depends on nothing the host
has installed besides the standard library.

Isolation. An FMU's ``resources`` folder holds its own copies of packages (``ccpp_cosim``,
``pythonfmu``, the wrapper script); another FMU, or the host, may hold other copies under the
same names. So each FMU's modules live under namespaces of their own, ``<namespace>.<name>``
(hashes of the bundled sources, compiled into the runtime: one for the packages, one for the
wrapper script), always present in ``sys.modules``: ``ccpp_cosim.model`` of an FMU is
``_ccpp_fmu_1a2b….ccpp_cosim.model`` there.
The FMU's modules run with a ``__builtins__`` whose ``__import__`` maps their absolute imports
of bundled names into the namespace (at load, and any later import in a step); relative imports
resolve there by themselves, and whatever looks a module up by its ``__name__`` (pickle, numba's
cache, dataclasses) finds the right one. Nothing changes for the host: no ``sys.path`` entry, no
module under a name of its own. FMUs that bundle the same packages share their namespace (the
same code, imported once); a second copy unpacked elsewhere takes over the namespace's package
paths, so imports that come later never look in a folder that was deleted.
"""

from __future__ import annotations

import builtins
import importlib
import importlib.machinery
import importlib.util
import inspect
import os
import sys
import traceback
from types import ModuleType
from typing import Any

_builtin_import = builtins.__import__


def top_level_names(resources: str) -> frozenset[str]:
    """Modules and packages the folder provides at its top level."""
    names = set()
    for entry in os.scandir(resources):
        if entry.is_dir() and os.path.isfile(os.path.join(entry.path, "__init__.py")):
            names.add(entry.name)
        elif entry.is_file() and entry.name.endswith(".py"):
            names.add(entry.name[:-3])
    return frozenset(name for name in names if name.isidentifier())


class _IsolatedLoader:
    """Runs a module of the FMU with the FMU's builtins (its import statement)."""

    def __init__(self, loader: Any, fmu_builtins: dict[str, Any]) -> None:
        self._loader = loader
        self._builtins = fmu_builtins

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        return self._loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        module.__builtins__ = self._builtins
        self._loader.exec_module(module)

    def __getattr__(self, name: str) -> Any:  # get_data, get_resource_reader, ...
        return getattr(self._loader, name)


class _NamespaceFinder:
    """Meta-path finder of the modules under one FMU's namespaces."""

    def __init__(self, fmu: FmuModules) -> None:
        self.fmu = fmu

    def find_spec(self, fullname: str, path: Any = None, target: Any = None) -> Any:
        fmu = self.fmu
        namespace, _, rest = fullname.partition(".")
        if not rest or namespace not in fmu.namespaces:
            return None
        if path is None or "." not in rest:
            path = [fmu.resources]
        spec = importlib.machinery.PathFinder.find_spec(fullname, path, target)
        if spec is not None and hasattr(spec.loader, "exec_module"):
            spec.loader = _IsolatedLoader(spec.loader, fmu.builtins)
        return spec


def parse_namespaces(text: str) -> dict[str, str]:
    """``name=namespace;…`` (compiled into the runtime) as a dict."""
    pairs = (item.partition("=") for item in text.split(";") if "=" in item)
    return {name: namespace for name, _, namespace in pairs}


class FmuModules:
    """The modules of one FMU's resources folder, under namespaces of their own: the bundled
    packages under one named by a hash of all of them (shared by FMUs that bundle the same
    code), the wrapper script under one of its own."""

    def __init__(self, resources: str, namespaces: dict[str, str]) -> None:
        self.resources = resources
        owned = top_level_names(resources)
        shared = next(iter(namespaces.values()), "_ccpp_fmu_unnamed")
        self.prefix_of = {name: namespaces.get(name, shared) + "." for name in owned}
        self.namespaces = frozenset(prefix[:-1] for prefix in self.prefix_of.values())
        self.builtins = dict(vars(builtins))
        self.builtins["__import__"] = self.import_
        for namespace in self.namespaces:
            root = sys.modules.get(namespace)
            if root is None:
                root = ModuleType(namespace, "modules of an FMU's resources folder")
                root.__path__ = [resources]
                root.__package__ = namespace
                sys.modules[namespace] = root
            else:
                self._relocate(namespace, root.__path__[0])
            root.__path__[:] = [resources]
        for finder in sys.meta_path:
            if isinstance(finder, _NamespaceFinder) and finder.fmu.namespaces == self.namespaces:
                finder.fmu = self
                break
        else:
            sys.meta_path.insert(0, _NamespaceFinder(self))

    def _relocate(self, namespace: str, old: str) -> None:
        """Point the namespace's packages imported from ``old`` at this folder (the same code,
        unpacked again: the first folder may be gone)."""
        if old == self.resources:
            return
        prefix = namespace + "."
        for name, module in list(sys.modules.items()):
            paths = getattr(module, "__path__", None) if name.startswith(prefix) else None
            if isinstance(paths, list):
                paths[:] = [self.resources + p[len(old):] if p.startswith(old) else p
                            for p in paths]

    def import_(self, name: str, globals: Any = None, locals: Any = None,
                fromlist: Any = (), level: int = 0) -> ModuleType:
        """``__import__`` of the FMU's modules: bundled names into their namespace."""
        prefix = self.prefix_of.get(name.partition(".")[0]) if level == 0 else None
        if prefix is not None:
            module = _builtin_import(prefix + name, globals, locals, fromlist, 0)
            return module if fromlist else sys.modules[prefix + name.partition(".")[0]]
        return _builtin_import(name, globals, locals, fromlist, level)

    def import_module(self, name: str) -> ModuleType:
        """The module ``name`` as the FMU's code imports it."""
        prefix = self.prefix_of.get(name.partition(".")[0], "")
        return importlib.import_module(prefix + name)


class SlaveError(RuntimeError):
    """The FMU's slave class cannot be loaded; the message says why and what to do."""


def _requirements_hint(resources: str, module: str) -> str:
    path = os.path.join(resources, "requirements.txt")
    wanted = module.replace("_", "-").lower()
    line = ""
    try:
        with open(path, encoding="utf-8") as file:
            for text in file:
                text = text.split("#", 1)[0].strip()
                name = text.split("==")[0].split(">")[0].split("<")[0].strip()
                if name.replace("_", "-").lower() == wanted:
                    line = text
    except OSError:
        return f"{sys.executable} -m pip install {module}"
    install = f"{sys.executable} -m pip install -r {path}"
    return f"{install} (it lists {line})" if line else install


def _slave_base(fmu: FmuModules, base: str) -> type:
    """The class ``module:Class`` as the FMU imports it (pythonfmu's ``Fmi2Slave``,
    pythonfmu3's ``Fmi3SlaveBase``)."""
    module, _, name = base.partition(":")
    return getattr(fmu.import_module(module), name)


def find_slave_class(module: ModuleType, base: type) -> type:
    """The module's concrete subclass of ``base`` with the longest ancestry (as pythonfmu's
    builder chooses it), preferring classes defined in the module itself."""
    candidates = [obj for obj in vars(module).values()
                  if isinstance(obj, type) and issubclass(obj, base) and obj is not base
                  and not inspect.isabstract(obj)]
    own = [obj for obj in candidates if obj.__module__ == module.__name__]
    candidates = own or candidates
    if not candidates:
        raise SlaveError(f"module {module.__name__} defines no subclass of {base.__name__}")
    longest = max(len(obj.__mro__) for obj in candidates)
    chosen = [obj for obj in candidates if len(obj.__mro__) == longest]
    if len(chosen) > 1:
        names = ", ".join(sorted(obj.__name__ for obj in chosen))
        raise SlaveError(f"module {module.__name__} has several slave classes: {names}")
    return chosen[0]


def load(resources: str, namespaces: str,
         base: str = "pythonfmu.fmi2slave:Fmi2Slave") -> tuple[type, FmuModules]:
    """The slave class named by ``resources/slavemodule.txt``, a subclass of ``base``
    (``module:Class``), imported in isolation (``namespaces``: see :func:`parse_namespaces`)."""
    try:
        with open(os.path.join(resources, "slavemodule.txt"), encoding="utf-8") as file:
            module_name = file.readline().strip()
    except OSError as error:
        raise SlaveError(f"cannot read the slave module name: {error}") from None
    fmu = FmuModules(resources, parse_namespaces(namespaces))
    try:
        module = fmu.import_module(module_name)
        base_class = _slave_base(fmu, base)
    except ModuleNotFoundError as error:
        missing = (error.name or "").partition(".")[0]
        if missing and missing not in fmu.prefix_of:
            raise SlaveError(
                f"the FMU needs the Python module '{missing}', which {sys.executable} "
                f"(Python {sys.version.split()[0]}) does not have: "
                f"{_requirements_hint(resources, missing)}") from None
        raise
    return find_slave_class(module, base_class), fmu


def new_slave(cls: type, instance_name: str, resources: str, visible: bool) -> Any:
    return cls(instance_name=instance_name, resources=resources, visible=visible)


def log_queue(slave: Any) -> list:
    getter = getattr(slave, "_get_log_queue", None)
    queue = getter() if callable(getter) else getattr(slave, "log_queue", None)
    if not isinstance(queue, list):
        raise SlaveError("the slave has no log queue (not a pythonfmu Fmi2Slave?)")
    return queue


def drain(queue: list) -> list[tuple[int, str, str]]:
    """The queued log messages as (status, category, text), emptying the queue."""
    messages = []
    for message in queue:
        status = int(getattr(message, "status", 0))
        category = getattr(message, "category", None) or ""
        messages.append((status, str(category), str(getattr(message, "msg", message))))
    del queue[:]
    return messages


def setup_experiment(slave: Any, start: float, stop: float | None,
                     tolerance: float | None) -> None:
    """Call the slave's ``setup_experiment`` with as many of the arguments as it takes."""
    method = slave.setup_experiment
    try:
        parameters = inspect.signature(method).parameters.values()
    except (TypeError, ValueError):
        method(start, stop, tolerance)
        return
    if any(p.kind is p.VAR_POSITIONAL for p in parameters):
        method(start, stop, tolerance)
        return
    positional = [p for p in parameters if p.kind in (p.POSITIONAL_ONLY,
                                                     p.POSITIONAL_OR_KEYWORD)]
    method(*(start, stop, tolerance)[:max(1, len(positional))])


def exception_line(error: BaseException) -> str:
    """One line for an exception: its type and message, and where it was raised."""
    text = "".join(traceback.format_exception_only(type(error), error)).strip()
    text = " ".join(text.split())
    if isinstance(error, SlaveError):
        return str(error)
    frames = traceback.extract_tb(error.__traceback__)
    if frames:
        last = frames[-1]
        text += f" (at {os.path.basename(last.filename)}:{last.lineno})"
    return text
