"""The one pythonfmu slave that wraps any :class:`ccpp_cosim.model.Model`.

Each ``fmus/<name>/<unique>_fmu.py`` script subclasses :class:`ModelSlave` and names the model
class; everything else (variables, units, error handling) is here, once.

Error statuses available from a pythonfmu slave: a ``do_step`` that returns False gives
fmi2Discard, a Python exception gives fmi2Error in the project's runtime
(:mod:`ccpp_cosim.export.runtime`; fmi2Fatal in pythonfmu's binary). Bad input during a step, a
step longer than the model's ``max_communication_step``, or a step whose outputs are not finite
is logged as an error naming the variable and the value, and the step returns Discard; bad
parameters (or non-finite initial outputs) are refused at ``exitInitializationMode`` with an
exception that carries the same message, so a run never starts on a model it cannot compute.

Outputs are ``initial="calculated"``: the models compute them in ``initialize``.
"""

from __future__ import annotations

import ctypes
import math
import sys
from collections.abc import Callable
from typing import Any, ClassVar

from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from ccpp_cosim.model import Model, ModelError, Variable, values_getter

_FMI_CLASSES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}


def describe(var: Variable) -> str:
    """The FMI description of a variable: its text with the unit appended."""
    return f"{var.description} [{var.unit}]" if var.unit != "1" else var.description


def _fmi_variable(var: Variable, model: Model) -> Any:
    causality = getattr(Fmi2Causality, var.causality)
    kwargs: dict[str, Any] = {"causality": causality, "description": describe(var)}
    if var.causality == "parameter":
        kwargs["variability"] = Fmi2Variability.tunable if var.tunable else Fmi2Variability.fixed
        kwargs["initial"] = Fmi2Initial.exact
    else:
        kwargs["variability"] = (Fmi2Variability.continuous if var.type == "Real"
                                 else Fmi2Variability.discrete)
        if var.causality == "output":
            kwargs["initial"] = Fmi2Initial.calculated  # computed by initialize()
    name = var.name
    return _FMI_CLASSES[var.type](
        name,
        start=None if var.causality == "output" else var.start,
        getter=lambda: getattr(model, name),
        setter=lambda value: setattr(model, name, value),
        **kwargs,
    )


# pythonfmu 0.7.0's native findClass() re-runs the wrapper script with the module's dict as
# globals (borrowed from PyModule_GetDict) and then Py_DECREFs that dict: one reference lost per
# fmi2Instantiate. A wrapper module holds few references to its own dict, so the second instance
# in a process crashed on a freed dict. Each wrapper module's dict is given this many references
# that are never returned (through the C API's Py_IncRef), i.e. that many instantiations per
# process; the dict then lives until the process ends, as a module's dict does anyway. (A Python
# list holding the references would return them at interpreter shutdown and free the dict twice.)
_EXTRA_MODULE_DICT_REFERENCES = 1 << 16
RUNTIME_NAMESPACE_PREFIX = "_ccpp_fmu_"  # module namespaces of ccpp_cosim/export/runtime_boot.py
_protected_modules: set[str] = set()


def _protect_module_dict(module_name: str) -> None:
    module = sys.modules.get(module_name)
    if module is None or module_name in _protected_modules or module_name.startswith(
            RUNTIME_NAMESPACE_PREFIX):
        return  # (the project's runtime imported it: no pythonfmu binary, no lost reference)
    _protected_modules.add(module_name)
    incref = ctypes.pythonapi.Py_IncRef
    incref.argtypes = [ctypes.py_object]
    incref.restype = None
    namespace = ctypes.py_object(vars(module))
    for _ in range(_EXTRA_MODULE_DICT_REFERENCES):
        incref(namespace)


class ModelLifecycle:
    """Initialisation, stepping, warnings and errors of a wrapped model, for the FMI 2.0 slave
    here and the FMI 3.0 one (ccpp_cosim.export.fmi3): they differ only in their status enum."""

    model: Model
    instance_name: str
    _start_time: float
    _warning_status: ClassVar[Any]
    _discard_status: ClassVar[Any]
    _error_status: ClassVar[Any]

    def _log_model_warnings(self) -> None:
        warnings = getattr(self.model, "warnings", None)
        if warnings:
            for message in warnings:
                self.log(f"{self.instance_name}: {message}", self._warning_status)
            warnings.clear()

    def exit_initialization_mode(self) -> None:
        model = self.model
        try:
            model.initialize(self._start_time)
            model.require_finite_outputs()
        except ModelError as error:
            self.log(f"{self.instance_name}: {error}", self._error_status)
            raise
        self._max_step = type(model).max_communication_step
        self._real_outputs = values_getter(v.name for v in type(model).variables
                                           if v.causality == "output" and v.type == "Real")
        self._log_model_warnings()

    def _refuse_step(self, current_time: float, error: Exception) -> bool:
        self.log(f"{self.instance_name} at t = {current_time:.9g} s: {error}",
                 self._discard_status)
        return False

    def do_step(self, current_time: float, step_size: float) -> bool:
        model = self.model
        if not 0.0 < step_size <= self._max_step:
            if not step_size > 0:
                self.log(f"{self.instance_name}: communication step {step_size!r} s must be "
                         "positive", self._discard_status)
                return False
            try:
                model.require_step_within_bounds(step_size)
            except ModelError as error:
                return self._refuse_step(current_time, error)
        try:
            model.step(current_time, step_size)
        except (ModelError, OverflowError, ZeroDivisionError) as error:
            return self._refuse_step(current_time, error)
        # one sum says whether all outputs are finite (NaN and inf propagate; an overflow of
        # the sum alone is told apart by the exact check)
        if not math.isfinite(sum(self._real_outputs(model))):
            try:
                model.require_finite_outputs()
            except ModelError as error:
                return self._refuse_step(current_time, error)
        self._stepped(current_time + step_size)
        if getattr(model, "warnings", None):
            self._log_model_warnings()
        return True

    def _stepped(self, time: float) -> None:
        """Hook after a successful step (the FMI 3.0 slave keeps its time variable)."""

    def terminate(self) -> None:
        close = getattr(self.model, "close", None)
        if callable(close):
            close()


class ModelSlave(ModelLifecycle, Fmi2Slave):
    """pythonfmu slave around one model instance; subclasses set ``model_class``."""

    _warning_status = Fmi2Status.warning
    _discard_status = Fmi2Status.discard
    _error_status = Fmi2Status.error

    model_class: ClassVar[type[Model]]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        _protect_module_dict(cls.__module__)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        cls = self.model_class
        self.model = cls()
        self.description = getattr(type(self), "description", None) or (cls.__doc__ or "").strip().split("\n")[0]
        self.default_experiment = DefaultExperiment(
            start_time=0.0, stop_time=cls.default_stop_time, step_size=cls.default_step)
        self._start_time = 0.0
        self._names: dict[str, dict[int, str]] = {kind: {} for kind in _FMI_CLASSES}
        self._batches: dict[tuple, tuple[str, ...]] = {}
        self._getters: dict[tuple, Callable[[Model], tuple]] = {}
        for var in cls.variables:
            fmi_var = _fmi_variable(var, self.model)
            self.register_variable(fmi_var)
            self._names[var.type][fmi_var.value_reference] = var.name

    # Batched get/set straight on the model's attributes: pythonfmu's generic versions go through
    # a getter closure and a type check per value, which dominates a step of a cheap model. A
    # master asks for the same value-reference lists at every step, so each list's names are
    # looked up once; model variables are plain instance attributes, so a batch is one
    # attrgetter call or one dict update.

    def _names_of(self, kind: str, vrs: list[int]) -> tuple[str, ...]:
        key = (kind, tuple(vrs))
        names = self._batches.get(key)
        if names is None:
            by_reference = self._names[kind]
            try:
                names = tuple(by_reference[vr] for vr in vrs)
            except KeyError as missing:
                raise TypeError(f"variable with valueReference={missing} is not of type {kind}") from None
            self._batches[key] = names
        return names

    def _get(self, kind: str, vrs: list[int]) -> tuple:
        key = (kind, tuple(vrs))
        getter = self._getters.get(key)
        if getter is None:
            getter = self._getters[key] = values_getter(self._names_of(kind, vrs))
        return getter(self.model)

    def get_real(self, vrs: list[int]) -> list[float]:
        return list(map(float, self._get("Real", vrs)))

    def get_integer(self, vrs: list[int]) -> list[int]:
        return list(map(int, self._get("Integer", vrs)))

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        return list(map(bool, self._get("Boolean", vrs)))

    def _ccpp_batch(self, kind: str, vrs: list[int]) -> tuple[dict[str, Any], tuple[str, ...]] | None:
        """For the project's FMI runtime (ccpp_cosim/export/fmi2_runtime.c): where these
        variables live, so that it reads and writes them without calling Python. They are plain
        attributes of the model (as set_real and friends assume too)."""
        if kind == "String":
            return None
        return self.model.__dict__, self._names_of(kind, vrs)

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        self.model.__dict__.update(zip(self._names_of("Real", vrs), values))

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self.model.__dict__.update(zip(self._names_of("Integer", vrs), values))

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self.model.__dict__.update(zip(self._names_of("Boolean", vrs), map(bool, values)))

    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        self._start_time = start_time

def is_model_slave(cls: object) -> bool:
    """True for a wrapper's slave class (a concrete subclass of ModelSlave)."""
    return isinstance(cls, type) and issubclass(cls, ModelSlave) and cls is not ModelSlave
