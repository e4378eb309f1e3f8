"""Components the master steps: an FMU through fmpy, or a model class in process.

Both expose the same interface. Signals live in four typed buses (numpy arrays: float64 for
Real, int32 for Integer, Enumeration and Boolean, Python str objects for String); before the run
each component is told which bus slots feed its inputs and which receive its outputs
(:meth:`Component.bind`), so that one step costs one batched set per type, one doStep and one
batched get per type.
"""

from __future__ import annotations

import atexit
import ctypes
import os
import shutil
import sys
import tempfile
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ccpp_cosim.master.errors import SimulationError, SimulationTerminated
from ccpp_cosim.model import FastInterface, Model, ModelError, values_getter
from ccpp_cosim.units import BaseUnit

BUS_TYPES = ("Real", "Integer", "Boolean", "String")
NUMPY_TYPES = {"Real": np.float64, "Integer": np.int32, "Boolean": np.int32, "String": object}


@dataclass(frozen=True)
class VarInfo:
    """A variable as the master sees it (value reference is the index for in-process models)."""

    name: str
    type: str
    causality: str
    unit: str | None
    value_reference: int
    variability: str | None = None
    start: Any = None
    minimum: float | None = None
    maximum: float | None = None
    #: An Enumeration's items, name -> value (its ``type`` is Integer on the buses).
    items: dict[str, int] | None = None


@dataclass(frozen=True)
class ExchangeTables:
    """What a native batch (:mod:`ccpp_cosim.master.native_step`) needs to exchange with an FMU
    as :meth:`FmuComponent.write_inputs`, ``do_step`` and ``read_outputs`` do, sharing their
    buffers: per type of ``BUS_TYPES[:3]``, the inputs as (value references, bus slots, values
    last set) and the outputs as (value references, address of their first bus slot)."""

    instance: Any
    functions: dict[str, Any]
    inputs: dict[str, tuple[Any, np.ndarray, np.ndarray]]
    outputs: dict[str, tuple[Any, int]]
    inputs_sent: Any  # ctypes.c_int32: 0 until the inputs were set (the next write sets them all)


@dataclass
class Binding:
    """Bus slots of a component's inputs and outputs, per type."""

    input_vars: dict[str, list[VarInfo]]
    input_slots: dict[str, np.ndarray]
    output_vars: dict[str, list[VarInfo]]
    output_slots: dict[str, np.ndarray]


class Component(ABC):
    """Interface of everything the master can step."""

    name: str
    variables: dict[str, VarInfo]
    kind: str
    #: Whether the component takes a communication step shorter than the others (a cut last step).
    variable_step: bool = True
    #: Unit definitions of the component's own (an FMU's UnitDefinitions), by unit name.
    units: dict[str, BaseUnit] = {}
    guid: str | None = None

    def bind(self, binding: Binding, buses: dict[str, np.ndarray]) -> None:
        """Fix the bus slots of inputs and outputs; ``buses`` stay the same arrays all run."""
        self.binding = binding

    @abstractmethod
    def setup(self, start_time: float, stop_time: float) -> None: ...

    @abstractmethod
    def set_values(self, values: dict[str, Any]) -> None:
        """Set parameters, start values or event values by name (slow path)."""

    @abstractmethod
    def enter_initialization(self) -> None: ...

    @abstractmethod
    def exit_initialization(self, time: float) -> None: ...

    @abstractmethod
    def write_inputs(self, buses: dict[str, np.ndarray], time: float) -> None: ...

    @abstractmethod
    def read_outputs(self, buses: dict[str, np.ndarray], time: float) -> None: ...

    @abstractmethod
    def do_step(self, time: float, step: float) -> SimulationTerminated | None:
        """Step from ``time`` by ``step`` [s]; a SimulationTerminated (returned, not raised)
        when the component completed what it could and asks to end the run."""

    @abstractmethod
    def close(self) -> None:
        """Terminate and free everything; safe to call more than once and after a fault."""

    def check_finite(self, buses: dict[str, np.ndarray], time: float) -> None:
        slots = self.binding.output_slots["Real"]
        values = buses["Real"][slots]
        if not np.isfinite(values).all():
            bad = int(np.flatnonzero(~np.isfinite(values))[0])
            var = self.binding.output_vars["Real"][bad]
            raise SimulationError(self.name, time, f"output is {float(values[bad])}", var.name)


def _as_slice(slots: np.ndarray) -> slice | np.ndarray:
    """``slots`` as a slice where they are consecutive (as outputs of one type are)."""
    if len(slots) and np.array_equal(slots, np.arange(slots[0], slots[0] + len(slots))):
        return slice(int(slots[0]), int(slots[0]) + len(slots))
    return slots


_CTYPES = {np.dtype(np.float64): ctypes.c_double, np.dtype(np.int32): ctypes.c_int32}


def _bus_views(buses: dict[str, np.ndarray]) -> dict[str, Any]:
    """The numeric buses as ctypes views (their items come out as Python floats and ints, as
    ``tolist()`` gives them, without an array made per step), the String bus as it is."""
    return {kind: (_CTYPES[bus.dtype] * len(bus)).from_buffer(bus) if bus.dtype in _CTYPES
            else bus for kind, bus in buses.items() if len(bus)}


def _input_lines(binding: Binding, held: dict[str, int]) -> list[str]:
    """Lines of a ``write(d)`` copying the bound inputs from the bus views: into ``u[k]`` for
    an input held in slot k of a model's input array, into the model's ``__dict__`` ``d``
    otherwise (Booleans as bool there, as 1.0/0.0 in the array)."""
    lines = ["def write(d):"]
    for kind in BUS_TYPES:
        for var, slot in zip(binding.input_vars[kind], binding.input_slots[kind].tolist()):
            value = f"{kind}[{int(slot)}]"
            if var.name in held and kind != "String":
                lines.append(f"    u[{held[var.name]}] = "
                             + (f"{value} != 0" if kind == "Boolean" else value))
            else:
                lines.append(f"    d[{var.name!r}] = " + (f"bool({value})" if kind == "Boolean"
                                                           else value))
    return lines + ["    return None"]


def _input_writer(buses: dict[str, np.ndarray], binding: Binding) -> Callable[[dict], None]:
    """A function copying a component's inputs from the buses into a model's ``__dict__``:
    straight-line code, one line per input (``d['omega'] = Real[3]``), made once per run."""
    namespace: dict[str, Any] = _bus_views(buses)
    exec("\n".join(_input_lines(binding, {})), namespace)  # noqa: S102 - names and ints
    return namespace["write"]


_ARRAY_CTYPES = {**_CTYPES, np.dtype(np.int64): ctypes.c_int64, np.dtype(np.bool_): ctypes.c_bool}


def _array_view(array: np.ndarray) -> Any:
    """A ctypes view of a model's one-dimensional array (its items come out as Python numbers)."""
    return (_ARRAY_CTYPES[array.dtype] * len(array)).from_buffer(array)


def _fast_exchange(buses: dict[str, np.ndarray], binding: Binding, fast: FastInterface
                   ) -> tuple[Callable[[dict], None], Callable[[dict], None]]:
    """For a model's :class:`FastInterface`: a function copying the bound inputs from the
    buses (into the model's input array where it holds them, its ``__dict__`` otherwise) and
    one copying the bound outputs to the buses (from the model's arrays where it leaves them
    there): straight-line code made once per run, as :func:`_input_writer`'s."""
    namespace: dict[str, Any] = {**_bus_views(buses), "u": _array_view(fast.inputs)}
    held_outputs = {}
    for a, (array, names) in enumerate(fast.outputs):
        namespace[f"o{a}"] = _array_view(array)
        held_outputs.update({name: f"o{a}[{j}]" for j, name in enumerate(names)})
    read = ["def read(d):"]
    for kind in BUS_TYPES:
        for var, slot in zip(binding.output_vars[kind], binding.output_slots[kind].tolist()):
            read.append(f"    {kind}[{int(slot)}] = "
                        + held_outputs.get(var.name, f"d[{var.name!r}]"))
    held_inputs = {name: k for k, name in enumerate(fast.input_names)}
    exec("\n".join(_input_lines(binding, held_inputs)), namespace)  # noqa: S102 - names, ints
    exec("\n".join(read + ["    return None"]), namespace)  # noqa: S102 - names and ints
    return namespace["write"], namespace["read"]


def _real_view(bus: np.ndarray, slots: np.ndarray) -> Any:
    """A ctypes view of the consecutive Real slots ``slots`` of ``bus`` (None for other types)."""
    where = _as_slice(slots)
    if bus.dtype != np.float64 or not isinstance(where, slice):
        return None
    return (ctypes.c_double * (where.stop - where.start)).from_buffer(bus, where.start * 8)


class ModelComponent(Component):
    """A :class:`ccpp_cosim.model.Model` stepped directly, without the FMI layer."""

    kind = "in-process"

    def __init__(self, name: str, model_class: type[Model]) -> None:
        self.name = name
        self.model_class = model_class
        self.model = model_class()
        self.variables = {
            v.name: VarInfo(v.name, v.type, v.causality, None if v.unit == "1" else v.unit, k,
                            "tunable" if v.tunable else ("fixed" if v.causality == "parameter"
                                                         else None), v.start)
            for k, v in enumerate(model_class.variables)}
        self._start_time = 0.0
        self._fast: FastInterface | None = None

    def _fail(self, time: float, error: Exception, during: str) -> SimulationError:
        message = f"{during}: {error}" if not isinstance(error, ModelError) else str(error)
        return SimulationError(self.name, time, message)

    def setup(self, start_time: float, stop_time: float) -> None:
        self._start_time = start_time

    def enter_initialization(self) -> None:
        pass

    def exit_initialization(self, time: float) -> None:
        try:
            self.model.initialize(time)
        except Exception as error:
            raise self._fail(time, error, "initialisation failed") from error
        self._use_fast_interface()

    def bind(self, binding: Binding, buses: dict[str, np.ndarray]) -> None:
        super().bind(binding, buses)
        # Model variables are plain instance attributes, so inputs go straight into the
        # model's __dict__ (_input_writer) and a batch of outputs is one attrgetter call (a
        # loop of setattr/getattr costs several times more, at every step). A component's
        # outputs of one type sit in consecutive slots: Real ones go in through a ctypes view
        # of those slots (half the cost of numpy's conversion of a tuple), others as one
        # numpy slice (numpy's conversion to int32, as before).
        self._buses = buses
        self._write = _input_writer(buses, binding)
        self._outputs = [(buses[kind], _as_slice(binding.output_slots[kind]),
                          _real_view(buses[kind], binding.output_slots[kind]),
                          values_getter(v.name for v in binding.output_vars[kind]))
                         for kind in BUS_TYPES if binding.output_vars[kind]]
        self._read = self._read_attributes
        self._step = self.model.step

    def _use_fast_interface(self) -> None:
        """Step through the model's :meth:`Model.step_fast` where it has one (and its step was
        not replaced on the instance, as a test recording the inputs does): inputs copied into
        its arrays and outputs out of them, its attributes set at the end of the run."""
        model = self.model
        fast = model.fast_interface() if "step" not in vars(model) else None
        if fast is None or not hasattr(self, "binding"):
            self._step = model.step  # as it is now: replaced on the instance after bind, perhaps
            return
        self._fast = fast
        self._write, self._read_held = _fast_exchange(self._buses, self.binding, fast)
        self._read = self._read_fast
        self._step = model.step_fast
        self._unbound_held = [(k, name) for k, name in enumerate(fast.input_names)
                              if name not in {v.name for vs in self.binding.input_vars.values()
                                              for v in vs}]
        self._hold_unbound_inputs()

    def _hold_unbound_inputs(self) -> None:
        """The model's inputs no bus feeds (start and event values) into its input array."""
        if self._fast is not None:
            for k, name in self._unbound_held:
                self._fast.inputs[k] = float(getattr(self.model, name))

    def set_values(self, values: dict[str, Any]) -> None:
        try:
            self.model.set_values(values)
        except ModelError as error:
            raise SimulationError(self.name, self._start_time, str(error)) from None
        self._hold_unbound_inputs()

    def write_inputs(self, buses: dict[str, np.ndarray], time: float) -> None:
        """Inputs from the buses bound (the same arrays as ``buses``)."""
        self._write(self.model.__dict__)

    def read_outputs(self, buses: dict[str, np.ndarray], time: float) -> None:
        """Outputs into the buses bound (the same arrays as ``buses``)."""
        self._read()

    def _read_attributes(self) -> None:
        model = self.model
        for bus, where, view, getter in self._outputs:
            if view is None:
                bus[where] = getter(model)
                continue
            try:
                view[:] = getter(model)
            except TypeError:  # not a number (None, a str): numpy's conversion, as before
                bus[where] = getter(model)

    def _read_fast(self) -> None:
        try:
            self._read_held(self.model.__dict__)
        except TypeError:  # an attribute output not a number: numpy's conversion, as before
            self.model.publish_fast()
            self._read_attributes()

    def do_step(self, time: float, step: float) -> None:
        try:
            self._step(time, step)
        except Exception as error:
            raise self._fail(time, error, f"step failed ({type(error).__name__})") from error

    def close(self) -> None:
        if self._fast is not None:
            self.model.publish_fast()
        close = getattr(self.model, "close", None)
        if callable(close):
            close()


_STATUS = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]

# fmpy's native logger proxy (it formats printf-style messages) keeps ONE logger in a C global that
# every addLoggerProxy() call overwrites (fmpy's simulate_fmu points it at a closure that dies when
# it returns). So every FMU here shares one callbacks struct whose logger is immortal (never
# freed, not even at interpreter shutdown), and the proxy is pointed back at it before each FMU
# is instantiated; the logger hands each message to the log of the component with that name.
_LOG_SINKS: dict[str, deque[str]] = {}
_CALLBACKS: Any = None
_ISSUED_CALLBACKS: list[Any] = []


# Each FMU file is unpacked once per process and its library loaded once: a pythonfmu library stays
# mapped after dlclose, so unpacking it afresh for every component of every run would map a new
# copy each time (about 1 MiB per instance per run in a long sweep). The folders go at exit.
_EXTRACTIONS: dict[tuple[str, int, int], str] = {}
_unpack_root: str | None = None  # where to unpack instead of the temp dir (a sweep worker's)


def unpack_fmus_into(folder: str) -> None:
    """Unpack FMUs below ``folder`` from now on: a Dask worker's own directory, which goes with
    the worker, since a worker process is ended past the exit handlers that remove them."""
    global _unpack_root
    _unpack_root = folder


def _extracted(fmu: Path) -> str:
    from fmpy import extract

    stat = fmu.stat()
    key = (str(fmu.resolve()), stat.st_mtime_ns, stat.st_size)
    if key not in _EXTRACTIONS:
        target = tempfile.mkdtemp(prefix=f"ccpp_{fmu.stem}_", dir=_unpack_root)
        _EXTRACTIONS[key] = str(extract(str(fmu), unzipdir=target))
    return _EXTRACTIONS[key]


def remove_extractions() -> None:
    """Delete the unpacked FMU folders (at exit; the libraries in them stay mapped)."""
    for folder in _EXTRACTIONS.values():
        shutil.rmtree(folder, ignore_errors=True)
    _EXTRACTIONS.clear()


atexit.register(remove_extractions)


def forget_fmu_resources() -> None:
    """Drop unpacked FMUs' ``resources`` folders from ``sys.path``.

    pythonfmu puts an FMU's ``resources`` first on ``sys.path`` at every instantiation, so later
    imports in this process, and in processes started from it (sweep workers), would take the
    FMU's bundled copies of ``ccpp_cosim`` and ``pythonfmu`` (which has no native binaries to
    build FMUs with) instead of the installed ones. The FMU's own modules are imported by then.
    """
    sys.path[:] = [p for p in sys.path if not os.path.isfile(os.path.join(p, "slavemodule.txt"))]


def exit_process(code: int | None, force: bool = False) -> None:
    """End the process now, skipping native exit handlers, once FMU libraries were loaded
    (through the master; ``force`` for a script that loaded them through fmpy itself) of which
    one is not the project's runtime; else exit the ordinary way.

    pythonfmu 0.7.0's shared library runs a finaliser at process exit (``finalizePythonInterpreter``,
    from ``_dl_fini``) that reads memory its own static destructors have already freed (valgrind
    shows it); now and then this corrupts the heap and the process aborts after its work is done
    ("corrupted double-linked list", exit 134). Everything the run wrote is closed and flushed
    before this is called; nothing else is left to do at exit. The project's runtime (FMI 2.0 and
    3.0, ``<id>.runtime.so`` behind the loader) never finalises Python and frees nothing at exit:
    FMUs that carry it need no such exit (``fmu_libraries_without_runtime``).
    """
    from ccpp_cosim.export.native_loader import fmu_libraries_without_runtime

    code = code or 0
    remove_extractions()
    sys.stdout.flush()
    sys.stderr.flush()
    if (_NATIVE_LIBRARIES_LOADED or force) and fmu_libraries_without_runtime():
        os._exit(code)
    raise SystemExit(code)


_NATIVE_LIBRARIES_LOADED = False


def _log_message(env: Any, instance: bytes, status: int, category: bytes, message: bytes) -> None:
    sink = _LOG_SINKS.get(instance.decode("utf-8", "replace") if instance else "")
    if sink is not None:
        label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
        sink.append(f"[{label}] {message.decode('utf-8', 'replace') if message else ''}")


def _shared_callbacks() -> Any:
    global _CALLBACKS
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
    from fmpy.logging import addLoggerProxy

    if _CALLBACKS is None:
        from fmpy import calloc, free

        logger = fmi2CallbackLoggerTYPE(_log_message)
        incref = ctypes.pythonapi.Py_IncRef
        incref.argtypes = [ctypes.py_object]
        for immortal in (logger, _log_message, _LOG_SINKS):
            incref(immortal)
        _CALLBACKS = (logger, fmi2CallbackAllocateMemoryTYPE(calloc),
                      fmi2CallbackFreeMemoryTYPE(free))
        incref(_CALLBACKS)
    callbacks = fmi2CallbackFunctions()
    callbacks.logger, callbacks.allocateMemory, callbacks.freeMemory = _CALLBACKS
    addLoggerProxy(ctypes.byref(callbacks))  # replaces callbacks.logger by the proxy, which calls ours
    _ISSUED_CALLBACKS.append(callbacks)  # an FMU left without fmi2FreeInstance may still use it
    return callbacks


_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def _number(text: Any) -> float | None:
    return None if text in (None, "") else float(text)


class FmuComponent(Component):
    """An FMI 2.0 co-simulation FMU (Python-made or native) driven through fmpy's raw calls."""

    kind = "fmu"

    def __init__(self, name: str, fmu_path: Path, logging_on: bool = True) -> None:
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.name = name
        self.path = Path(fmu_path)
        try:
            self.description = read_model_description(str(self.path), validate=False)
        except Exception as error:
            raise SimulationError(name, 0.0, f"cannot read {self.path}: {error}") from None
        if self.description.fmiVersion != "2.0" or self.description.coSimulation is None:
            raise SimulationError(name, 0.0, f"{self.path} is not an FMI 2.0 co-simulation FMU")
        self.variables = {}
        for v in self.description.modelVariables:
            unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None)
            unit = None if unit in ("", "1") else unit
            kind = "Integer" if v.type == "Enumeration" else v.type
            declared = v.declaredType
            items = ({item.name: int(item.value) for item in declared.items}
                     if v.type == "Enumeration" and declared is not None else None)
            bound = lambda own, typed: own if own is not None else (  # noqa: E731
                typed if declared is not None else None)
            self.variables[v.name] = VarInfo(
                v.name, kind, v.causality, unit, v.valueReference, v.variability, v.start,
                _number(bound(v.min, getattr(declared, "min", None))),
                _number(bound(v.max, getattr(declared, "max", None))), items)
        self.variable_step = bool(self.description.coSimulation.canHandleVariableCommunicationStepSize)
        self.guid = self.description.guid
        self.units = {u.name: BaseUnit({k: int(getattr(u.baseUnit, k)) for k in _BASE_UNITS
                                        if getattr(u.baseUnit, k, 0)},
                                       float(u.baseUnit.factor), float(u.baseUnit.offset))
                      for u in self.description.unitDefinitions if u.baseUnit is not None}
        global _NATIVE_LIBRARIES_LOADED
        _NATIVE_LIBRARIES_LOADED = True
        self.log: deque[str] = deque(maxlen=40)
        self._logging_on = logging_on
        unzip = _extracted(self.path)
        self.fmu = FMU2Slave(guid=self.description.guid, unzipDirectory=unzip,
                             modelIdentifier=self.description.coSimulation.modelIdentifier,
                             instanceName=name)
        self._instantiated = False
        self._library_loaded = True
        self._worst_status = 0
        _LOG_SINKS[name] = self.log
        try:
            self.fmu.instantiate(callbacks=_shared_callbacks(), loggingOn=logging_on)
        except Exception as error:
            self.close()
            raise SimulationError(name, 0.0, f"instantiation failed: {error}{self._log_tail()}") from None
        finally:
            forget_fmu_resources()
        self._instantiated = True
        self._inputs_sent = ctypes.c_int32(0)
        self._raw = self.fmu._functions
        self._component = self.fmu.component
        self._time = 0.0

    def _log_tail(self, plain: bool = False) -> str:
        """The FMU's last messages worth showing: not OK ones, and not pythonfmu's own echo of
        a Python exception (its model message came first); ``plain``: the last message of any
        status, without the prefix (what an FMU that ends the run said)."""
        if plain:
            return self.log[-1].split("] ", 1)[-1].strip() if self.log else ""
        lines = [line for line in self.log if not line.startswith("[OK]")
                 and "Fatal py exception encountered" not in line
                 and line.split("] ", 1)[-1].strip() not in ("unknown error", "")]
        return (" — FMU log: " + " | ".join(lines[-3:])) if lines else ""

    def _call(self, what: str, time: float, function: Any, *args: Any) -> None:
        try:
            status = function(*args)
        except Exception as error:  # fmpy raises on status > warning
            self._record_status(getattr(error, "status", 4))
            raise SimulationError(self.name, time, f"{what} failed: {error}{self._log_tail()}") from None
        if status is not None and status > 1:
            raise self._failure(time, what, status)

    def _record_status(self, status: int) -> None:
        self._worst_status = max(self._worst_status, status)

    def _failure(self, time: float, what: str, status: int) -> SimulationError:
        self._record_status(status)
        return SimulationError(self.name, time, f"{what} returned {_STATUS[status]}{self._log_tail()}")

    def setup(self, start_time: float, stop_time: float) -> None:
        self._time = start_time
        self._call("setupExperiment", start_time, self.fmu.setupExperiment, None, start_time, stop_time)

    def set_values(self, values: dict[str, Any]) -> None:
        self._inputs_sent.value = 0      # an input set here is not what write_inputs last set
        for name, value in values.items():
            var = self.variables.get(name)
            if var is None:
                settable = sorted(v.name for v in self.variables.values()
                                  if v.causality in ("parameter", "input"))
                raise SimulationError(self.name, self._time, f"FMU has no variable {name!r} "
                                      f"(parameters and inputs: {', '.join(settable)})")
            vr = [var.value_reference]
            setter = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger,
                      "Boolean": self.fmu.setBoolean, "String": self.fmu.setString}[var.type]
            converted = {"Real": float, "Integer": int, "Boolean": bool, "String": str}[var.type](value)
            self._call(f"set {name} = {value!r}", self._time, setter, vr, [converted])

    def enter_initialization(self) -> None:
        self._call("enterInitializationMode", self._time, self.fmu.enterInitializationMode)

    def exit_initialization(self, time: float) -> None:
        self._call("exitInitializationMode", time, self.fmu.exitInitializationMode)

    def bind(self, binding: Binding, buses: dict[str, np.ndarray]) -> None:
        """Prepare one raw set and one raw get per type. Outputs of one type sit in consecutive
        bus slots, so fmi2Get* writes straight into the bus; inputs are gathered with np.take."""
        super().bind(binding, buses)
        raw = self._raw
        self._setters, self._getters = [], []
        self._inputs_sent.value = 0
        self._strings_in = self._strings_out = None
        if binding.input_vars["String"]:
            self._strings_in = self._string_batch(binding.input_vars["String"],
                                                  binding.input_slots["String"])
        if binding.output_vars["String"]:
            self._strings_out = self._string_batch(binding.output_vars["String"],
                                                   binding.output_slots["String"])
        for kind in BUS_TYPES[:3]:
            ctype = ctypes.c_double if kind == "Real" else ctypes.c_int
            if binding.input_vars[kind]:
                n = len(binding.input_vars[kind])
                vrs = (ctypes.c_uint * n)(*[v.value_reference for v in binding.input_vars[kind]])
                values = np.zeros(n, dtype=NUMPY_TYPES[kind])
                pointer = values.ctypes.data_as(ctypes.POINTER(ctype))
                self._setters.append((kind, raw[f"fmi2Set{kind}"], vrs, n, values, pointer,
                                      binding.input_slots[kind], buses[kind]))
            if binding.output_vars[kind]:
                n = len(binding.output_vars[kind])
                slots = binding.output_slots[kind]
                if not np.array_equal(slots, np.arange(slots[0], slots[0] + n)):
                    raise ValueError(f"{self.name}: {kind} outputs are not in consecutive slots")
                vrs = (ctypes.c_uint * n)(*[v.value_reference for v in binding.output_vars[kind]])
                bus = buses[kind]
                address = bus.ctypes.data + int(slots[0]) * bus.itemsize
                pointer = ctypes.cast(ctypes.c_void_p(address), ctypes.POINTER(ctype))
                self._getters.append((kind, raw[f"fmi2Get{kind}"], vrs, n, pointer))

    @staticmethod
    def _string_batch(variables: list[VarInfo], slots: np.ndarray) -> list[Any]:
        n = len(variables)
        return [(ctypes.c_uint * n)(*[v.value_reference for v in variables]), n,
                (ctypes.c_char_p * n)(), slots, None]

    def _write_strings(self, bus: np.ndarray, time: float) -> None:
        batch = self._strings_in
        vrs, n, values, slots, last = batch
        new = bus[slots].tolist()
        if new != last:
            values[:] = [text.encode("utf-8") for text in new]
            status = self._raw["fmi2SetString"](self._component, vrs, n, values)
            if status > 1:
                raise self._failure(time, "fmi2SetString", status)
            batch[4] = new

    def _read_strings(self, bus: np.ndarray, time: float) -> None:
        vrs, n, values, slots, _ = self._strings_out
        status = self._raw["fmi2GetString"](self._component, vrs, n, values)
        if status > 1:
            raise self._failure(time, "fmi2GetString", status)
        bus[slots] = [(v or b"").decode("utf-8", "replace") for v in values]

    def write_inputs(self, buses: dict[str, np.ndarray], time: float) -> None:
        """Set the inputs of each type whose values differ, bit for bit, from those last set:
        an FMU keeps an input until it is set again (FMI 2.0, 4.2.4), so skipping an unchanged
        batch changes nothing but saves a call (the drive's enable and direction, say, are
        constant for most of a run)."""
        component = self._component
        sent = self._inputs_sent.value
        for kind, function, vrs, n, values, pointer, slots, bus in self._setters:
            new = bus.take(slots)
            if sent and new.tobytes() == values.tobytes():
                continue
            values[:] = new
            status = function(component, vrs, n, pointer)
            if status > 1:
                raise self.set_failure(time, kind, status)
        if self._strings_in is not None:
            if not sent:
                self._strings_in[4] = None
            self._write_strings(buses["String"], time)
        self._inputs_sent.value = 1

    def read_outputs(self, buses: dict[str, np.ndarray], time: float) -> None:
        component = self._component
        for kind, function, vrs, n, pointer in self._getters:
            status = function(component, vrs, n, pointer)
            if status > 1:
                raise self.get_failure(time, kind, status)
        if self._strings_out is not None:
            self._read_strings(buses["String"], time)

    @property
    def batchable(self) -> bool:
        """Whether a native batch can do this FMU's exchange (it has no String inputs or
        outputs, which go through Python's str)."""
        return self._strings_in is None and self._strings_out is None

    def exchange_tables(self) -> ExchangeTables:
        """The buffers and functions :meth:`write_inputs`, ``do_step`` and ``read_outputs``
        use, for a native batch doing the same (after :meth:`bind`)."""
        inputs = {kind: (vrs, slots, values)
                  for kind, _, vrs, _, values, _, slots, _ in self._setters}
        outputs = {kind: (vrs, ctypes.cast(pointer, ctypes.c_void_p).value)
                   for kind, _, vrs, _, pointer in self._getters}
        return ExchangeTables(self._component, self._raw, inputs, outputs, self._inputs_sent)

    def set_failure(self, time: float, kind: str, status: int) -> SimulationError:
        return self._failure(time, f"fmi2Set{kind}", status)

    def get_failure(self, time: float, kind: str, status: int) -> SimulationError:
        return self._failure(time, f"fmi2Get{kind}", status)

    def do_step(self, time: float, step: float) -> SimulationTerminated | None:
        status = self._raw["fmi2DoStep"](self._component, time, step, 1)
        return self.step_outcome(time, step, status) if status > 1 else None

    def step_outcome(self, time: float, step: float, status: int) -> SimulationTerminated:
        """After a doStep worse than Warning: the FMU's request to end the run (Discard with
        fmi2Terminated), else the fault raised."""
        if status == 2 and self._asks_to_terminate():
            self._record_status(status)
            return SimulationTerminated(self.name, time, self._log_tail(plain=True) or
                                        "the FMU asked to end the run",
                                        end_time=self._last_successful_time(time + step))
        raise self._failure(time, "doStep", status)

    def _asks_to_terminate(self) -> bool:
        """fmi2GetBooleanStatus(fmi2Terminated) after a Discard (FMI 2.0, 4.2.3), unless the
        FMU logged the step as failed: pythonfmu 0.7.0 answers true after every Discard, with
        the model's error logged (a step that ran into a fault stays a fault)."""
        if self.log and self.log[-1].startswith(("[Discard]", "[Error]", "[Fatal]")):
            return False
        flag = ctypes.c_int(0)
        try:
            status = self._raw["fmi2GetBooleanStatus"](self._component, 3, ctypes.byref(flag))
        except Exception:
            return False
        return status == 0 and bool(flag.value)

    def _last_successful_time(self, default: float) -> float:
        value = ctypes.c_double(default)
        try:
            status = self._raw["fmi2GetRealStatus"](self._component, 2, ctypes.byref(value))
        except Exception:
            return default
        return float(value.value) if status == 0 else default

    #: Set by a caller that reuses instances (a sweep worker): ``close`` then ends the run with
    #: fmi2Terminate + fmi2Reset and keeps the instance, ready for the next run, when the run
    #: ended with no status worse than Warning; otherwise it frees it as usual.
    keep_warm: bool = False

    @property
    def warm(self) -> bool:
        """Instantiated and reset after a closed run: may run again from a fresh instance's values."""
        return self._instantiated and self._worst_status <= 1

    def _reset(self) -> bool:
        for function in ("fmi2Terminate", "fmi2Reset"):
            try:
                status = self._raw[function](self._component)
            except Exception:
                return False
            if status > 1:
                return False
        self._worst_status = 0
        self._time = 0.0
        self.log.clear()
        return True

    def close(self) -> None:
        """Terminate and free as the FMI state machine allows: after Error only free, after
        Fatal nothing (the instance may not be called again); with ``keep_warm``, reset and
        keep a healthy instance instead."""
        if self.keep_warm and self.warm and self._reset():
            return
        if self._instantiated:
            self._instantiated = False
            calls = {0: ("fmi2Terminate", "fmi2FreeInstance"), 1: ("fmi2Terminate", "fmi2FreeInstance"),
                     2: ("fmi2Terminate", "fmi2FreeInstance"), 3: ("fmi2FreeInstance",)}
            for function in calls.get(self._worst_status, ()):
                try:
                    self._raw[function](self._component)
                except Exception:
                    pass
        if self._library_loaded and self._worst_status < 4:  # a Fatal instance stays loaded
            self._library_loaded = False
            try:
                self.fmu.freeLibrary()
            except Exception:
                pass
        if _LOG_SINKS.get(self.name) is self.log:
            del _LOG_SINKS[self.name]
