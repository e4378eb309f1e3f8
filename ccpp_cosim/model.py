"""Plain-Python model base: every variable declared with causality, unit and start value.

A model is a class with a ``variables`` tuple. Each variable is an attribute of the instance with
the variable's name. The life of a model instance:

1. construction: every variable takes its start value, keyword arguments override them;
2. ``initialize(start_time)``: parameters are checked (``ModelError`` on bad values), the initial
   state is set up and the outputs are made consistent with it;
3. ``step(t, dt)``: advance from ``t`` to ``t + dt`` with the inputs held constant (zero-order hold),
   then update the outputs.

The same class runs in process (the master's in-process mode, unit tests) and inside an FMU (the
thin wrappers in ``fmus/<name>/`` through :mod:`ccpp_cosim.fmi_slave`).
"""

from __future__ import annotations

import functools
import math
import operator
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

Causality = Literal["parameter", "input", "output"]
VarType = Literal["Real", "Integer", "Boolean", "String"]

PYTHON_TYPES: dict[str, type] = {"Real": float, "Integer": int, "Boolean": bool, "String": str}


class ModelError(ValueError):
    """A bad parameter or input value; the message names the variable and the value."""


@dataclass(frozen=True)
class Variable:
    """One model variable as the FMI interface shows it.

    ``unit`` is an SI (or explicitly named) unit string in Modelica notation, e.g. ``"rad/s"``,
    ``"N.m"``, ``"kg.m2"``; ``"1"`` means dimensionless. ``tunable`` parameters may change between
    communication steps (scenario events); the others are fixed after initialisation.
    """

    name: str
    causality: Causality
    start: float | int | bool | str
    unit: str = "1"
    description: str = ""
    type: VarType = "Real"
    tunable: bool = False

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise ValueError(f"variable name {self.name!r} is not an identifier")
        if self.causality not in ("parameter", "input", "output"):
            raise ValueError(f"variable {self.name}: unknown causality {self.causality!r}")
        expected = PYTHON_TYPES[self.type]
        if self.type == "Real" and isinstance(self.start, bool):
            raise ValueError(f"variable {self.name}: Real start value is a bool")
        if not isinstance(self.start, expected) and not (
            self.type == "Real" and isinstance(self.start, int)
        ):
            raise ValueError(
                f"variable {self.name}: start {self.start!r} is not of type {self.type}"
            )

    def coerce(self, value: Any) -> float | int | bool | str:
        """Convert ``value`` to this variable's Python type, or raise ModelError."""
        try:
            if self.type == "Real":
                if isinstance(value, str):
                    raise TypeError
                return float(value)
            if self.type == "Integer":
                if isinstance(value, float) and not value.is_integer():
                    raise TypeError
                return int(value)
            if self.type == "Boolean":
                if isinstance(value, str):
                    raise TypeError
                return bool(value)
            return str(value)
        except (TypeError, ValueError, OverflowError):
            raise ModelError(
                f"{self.name} = {value!r} is not a valid {self.type} value"
            ) from None


def real(name: str, causality: Causality, start: float, unit: str, description: str,
         tunable: bool = False) -> Variable:
    """Shorthand for a Real variable."""
    return Variable(name, causality, float(start), unit, description, "Real", tunable)


def integer(name: str, causality: Causality, start: int, description: str,
            unit: str = "1", tunable: bool = False) -> Variable:
    """Shorthand for an Integer variable."""
    return Variable(name, causality, int(start), unit, description, "Integer", tunable)


def boolean(name: str, causality: Causality, start: bool, description: str,
            tunable: bool = False) -> Variable:
    """Shorthand for a Boolean variable."""
    return Variable(name, causality, bool(start), "1", description, "Boolean", tunable)


def string(name: str, causality: Causality, start: str, description: str,
           tunable: bool = False) -> Variable:
    """Shorthand for a String variable."""
    return Variable(name, causality, str(start), "1", description, "String", tunable)


@dataclass(frozen=True)
class FastInterface:
    """A model's inputs and outputs as slots of its own arrays, for :meth:`Model.step_fast`.

    ``inputs`` is the float64 array the step reads the inputs ``input_names`` from (Booleans
    as 1.0/0.0, Integers as whole floats), ``input_names[k]`` in ``inputs[k]``; the model's
    other inputs it reads from their attributes. ``outputs`` pairs each array the step leaves
    outputs in (float64, int64 or bool, one dimension, contiguous) with the names of its
    entries in order; the model's other outputs are attributes as after :meth:`Model.step`.
    The arrays stay the same objects for the whole run.
    """

    inputs: Any
    input_names: tuple[str, ...]
    outputs: tuple[tuple[Any, tuple[str, ...]], ...]


class Model:
    """Base class of all ccpp-cosim models. Subclasses declare ``variables`` and implement
    :meth:`initialize` and :meth:`step`; optionally :meth:`fast_interface` and
    :meth:`step_fast` (the in-process master's path without the attributes)."""

    variables: ClassVar[tuple[Variable, ...]] = ()
    #: Communication step and stop time a demo run of this model uses (s).
    default_step: ClassVar[float] = 1e-3
    default_stop_time: ClassVar[float] = 1.0
    #: Longest communication step (s) the model accepts: the FMU refuses a longer one (Discard)
    #: rather than run for a time nobody can wait for or cancel. 10 s bounds the costliest model
    #: (the BLDC's 40 µs substeps, about 0.7 s of wall time per simulated second at speed).
    max_communication_step: ClassVar[float] = 10.0
    #: Whether results depend only on the communication points, not on the step sequence
    #: between them (the FMI flag canHandleVariableCommunicationStepSize is set from it).
    step_sequence_invariant: ClassVar[bool] = False

    def __init__(self, **values: Any) -> None:
        for var in self.variables:
            setattr(self, var.name, var.start)
        self.set_values(values)

    @classmethod
    def variable(cls, name: str) -> Variable:
        for var in cls.variables:
            if var.name == name:
                return var
        known = ", ".join(v.name for v in cls.variables)
        raise ModelError(f"{cls.__name__} has no variable {name!r} (it has: {known})")

    @classmethod
    def with_causality(cls, causality: Causality) -> tuple[Variable, ...]:
        return tuple(v for v in cls.variables if v.causality == causality)

    def set_values(self, values: Mapping[str, Any]) -> None:
        """Set variables by name, with type conversion; unknown names raise ModelError."""
        for name, value in values.items():
            setattr(self, name, self.variable(name).coerce(value))

    def get_values(self, names: Iterable[str]) -> list[Any]:
        return [getattr(self, name) for name in names]

    def initialize(self, start_time: float) -> None:
        """Check parameters, set the initial state and make the outputs consistent with it."""

    def step(self, t: float, dt: float) -> None:
        """Advance from ``t`` to ``t + dt`` (s) with the inputs held, then update the outputs."""
        raise NotImplementedError

    def fast_interface(self) -> FastInterface | None:
        """After :meth:`initialize`: where :meth:`step_fast` takes its inputs and leaves its
        outputs, or None for a model that has only :meth:`step`."""
        return None

    def step_fast(self, t: float, dt: float) -> None:
        """As :meth:`step` [s], but the inputs of :meth:`fast_interface` are read from its
        array and its outputs left in its arrays only (their attributes are set by
        :meth:`publish_fast`); the same physics, the same errors."""
        raise NotImplementedError

    def publish_fast(self, outputs: bool = True) -> None:
        """The inputs (and ``outputs``) held in the arrays of :meth:`fast_interface` as
        attributes (as :meth:`step` leaves them), typed as the variables are."""
        fast = self.fast_interface()
        if fast is None:
            return
        values = dict(zip(fast.input_names, fast.inputs.tolist()))
        for array, names in fast.outputs if outputs else ():
            values.update(zip(names, array.tolist()))
        for name, value in values.items():
            kind = self.variable(name).type
            setattr(self, name, bool(value) if kind == "Boolean" else
                    int(value) if kind == "Integer" else value)

    # Checks shared by the models' initialize() and step().

    def require_finite(self, names: Iterable[str]) -> None:
        for name in names:
            value = getattr(self, name)
            if isinstance(value, float) and not math.isfinite(value):
                raise ModelError(f"{name} = {value!r} is not finite")

    def require_finite_outputs(self) -> None:
        """ModelError naming the first Real output that is NaN or infinite."""
        names, values_of = _real_outputs(type(self))
        if names and not all(map(math.isfinite, values_of(self))):
            self.require_finite(names)

    def require_step_within_bounds(self, dt: float) -> None:
        """ModelError when ``dt`` [s] exceeds the model's ``max_communication_step``."""
        limit = type(self).max_communication_step
        if not dt <= limit:
            raise ModelError(f"communication step {dt!r} s exceeds {type(self).__name__}'s "
                             f"max_communication_step of {limit!r} s")

    def require_finite_inputs(self) -> None:
        """ModelError naming the first Real input that is NaN or infinite (a per-step check:
        the values are fetched in one attrgetter call, and searched only when one fails)."""
        names, values_of = _real_inputs(type(self))
        if names and not all(map(math.isfinite, values_of(self))):
            self.require_finite(names)

    def require_positive(self, *names: str) -> None:
        for name in names:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ModelError(f"{name} = {value!r} must be positive and finite")

    def require_non_negative(self, *names: str) -> None:
        for name in names:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ModelError(f"{name} = {value!r} must be non-negative and finite")

    def require_range(self, name: str, low: float, high: float) -> None:
        value = getattr(self, name)
        if not (math.isfinite(value) and low <= value <= high):
            raise ModelError(f"{name} = {value!r} is outside [{low}, {high}]")


def values_getter(names: Iterable[str]) -> Callable[[Any], tuple]:
    """A function of a model returning the values of the attributes ``names``, always as a
    tuple (one C-level attrgetter call, for per-step batches)."""
    names = tuple(names)
    if not names:
        return lambda model: ()
    get = operator.attrgetter(*names)
    return (lambda model: (get(model),)) if len(names) == 1 else get


def values_setter(names: Iterable[str]) -> Callable[[Any, Sequence[Any]], None]:
    """A function storing a sequence of values into a model's attributes ``names``, in order
    (one unpacking into the instance dict, made once: half the cost of a dict update from a
    zip, for per-step batches of outputs)."""
    names = tuple(names)
    if not names or not all(name.isidentifier() for name in names):
        raise ValueError(f"names {names!r} must be one or more identifiers")
    targets = ", ".join(f"d[{name!r}]" for name in names)
    namespace: dict[str, Any] = {}
    exec(f"def store(model, values):\n    d = model.__dict__\n    ({targets},) = values\n",
         namespace)
    return namespace["store"]


def _real_variables(cls: type[Model], causality: Causality
                    ) -> tuple[tuple[str, ...], Callable[[Model], tuple]]:
    names = tuple(v.name for v in cls.variables if v.causality == causality and v.type == "Real")
    return names, values_getter(names)


@functools.cache
def _real_inputs(cls: type[Model]) -> tuple[tuple[str, ...], Callable[[Model], tuple]]:
    """The names of ``cls``'s Real inputs and a function returning their values as a tuple."""
    return _real_variables(cls, "input")


@functools.cache
def _real_outputs(cls: type[Model]) -> tuple[tuple[str, ...], Callable[[Model], tuple]]:
    """The names of ``cls``'s Real outputs and a function returning their values as a tuple."""
    return _real_variables(cls, "output")
