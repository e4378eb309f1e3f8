"""FMI 3.0 co-simulation builds of the same models, through pythonfmu3.

:func:`build_fmi3` takes an FMU wrapper (``fmus/<name>/*_fmu.py``, the FMI 2.0 one) and builds an
FMI 3.0 FMU of its model class: a generated pythonfmu3 script whose slave subclasses
:class:`Fmi3ModelSlave`, plus a copy of the ``ccpp_cosim`` package and the FMU's README as
documentation, exactly as the FMI 2.0 build carries them. The variables map one to one: Real →
Float64 (with its unit, dimensionless ones ``"1"``, all defined in ``UnitDefinitions``), Integer →
Int32, Boolean → Boolean, String → String; parameters are fixed or tunable with ``initial="exact"``;
the independent variable ``time`` [s] that FMI 3.0 requires is added.

These FMUs use pythonfmu3's own binary (no native loader): they run in Python hosts (fmpy) only,
or in native hosts with libpython preloaded and ``PYTHONHOME`` set.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any, ClassVar

from pythonfmu3 import (Boolean, DefaultExperiment, Fmi3Causality, Fmi3Initial, Fmi3Slave,
                        Fmi3Status, Fmi3Variability, Float64, Int32, String, Unit)

from ccpp_cosim.fmi_slave import ModelLifecycle
from ccpp_cosim.model import Model, Variable

_FMI3_CLASSES = {"Real": Float64, "Integer": Int32, "Boolean": Boolean, "String": String}


def _fmi3_variable(var: Variable, model: Model) -> Any:
    from ccpp_cosim.fmi_slave import describe

    kwargs: dict[str, Any] = {"causality": getattr(Fmi3Causality, var.causality),
                              "description": describe(var)}
    if var.causality == "parameter":
        kwargs["variability"] = (Fmi3Variability.tunable if var.tunable
                                 else Fmi3Variability.fixed)
        kwargs["initial"] = Fmi3Initial.exact
    else:
        kwargs["variability"] = (Fmi3Variability.continuous if var.type == "Real"
                                 else Fmi3Variability.discrete)
        if var.causality == "output":
            kwargs["initial"] = Fmi3Initial.exact
    if var.type == "Real":
        kwargs["unit"] = var.unit
    name = var.name
    return _FMI3_CLASSES[var.type](name, start=var.start,
                                   getter=lambda: getattr(model, name),
                                   setter=lambda value: setattr(model, name, value), **kwargs)


def _unit(name: str) -> Unit:
    from ccpp_cosim.units import base_unit

    if name == "1":
        return Unit(name)
    base = base_unit(name)
    return Unit(name, factor=base.factor, offset=base.offset, **base.exponents)


class Fmi3ModelSlave(ModelLifecycle, Fmi3Slave):
    """pythonfmu3 slave around one model instance; subclasses set ``model_class``.

    Errors as in the FMI 2.0 wrapper: a bad input during a step is logged (error) and the step
    returns Discard; bad parameters raise at ``fmi3ExitInitializationMode`` (Error/Fatal).
    """

    model_class: ClassVar[type[Model]]
    _warning_status = Fmi3Status.warning
    _discard_status = Fmi3Status.discard
    _error_status = Fmi3Status.error

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        cls = self.model_class
        self.model = cls()
        self.description = (cls.__doc__ or "").strip().split("\n")[0]
        self.default_experiment = DefaultExperiment(
            start_time=0.0, stop_time=cls.default_stop_time, step_size=cls.default_step)
        self._start_time = self.time = 0.0
        self.register_units([_unit(unit) for unit in
                             sorted({"s"} | {v.unit for v in cls.variables if v.type == "Real"})])
        # FMI 3.0 requires exactly one independent variable
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous, unit="s",
                                       description="simulation time [s]",
                                       getter=lambda: self.time))
        for var in cls.variables:
            self.register_variable(_fmi3_variable(var, self.model))

    def setup_experiment(self, start_time: float) -> None:
        self._start_time = self.time = start_time

    def _stepped(self, time: float) -> None:
        self.time = time


# pythonfmu3 finds the slave class with a regular expression on the script's lines: the class
# statement must name Fmi3Slave among its bases.
_SCRIPT = '''\
"""FMI 3.0 build of {identifier}: {summary}"""
from pythonfmu3 import Fmi3Slave

from ccpp_cosim.export.fmi3 import Fmi3ModelSlave
from {module} import {model}


class {identifier}(Fmi3ModelSlave, Fmi3Slave):
    model_class = {model}
'''


def fmi3_script(source: Any, folder: Path) -> tuple[Path, list[Path]]:
    """The pythonfmu3 script for an FMU wrapper, and extra project files it needs (the wrapper
    itself when the model class is defined there)."""
    model = source.model_class
    summary = (model.__doc__ or model.__name__).strip().split("\n")[0].replace('"', "'")
    script = folder / f"{source.script.stem}_fmi3.py"
    script.write_text(_SCRIPT.format(identifier=source.model_identifier, summary=summary,
                                     module=model.__module__, model=model.__name__),
                      encoding="utf-8")
    extra = [source.script] if model.__module__ == source.script.stem else []
    return script, extra


def build_fmi3(source: Any, out_dir: Path) -> Path:
    """Build the FMI 3.0 FMU of one wrapper (:class:`ccpp_cosim.build.FmuSource`) into
    ``out_dir``; the model identifier is the FMI 2.0 one."""
    from pythonfmu3 import FmuBuilder

    from ccpp_cosim.build import BuildError, _copy_package, _documentation

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="ccpp_fmi3_") as tmp:
        folder = Path(tmp)
        script, extra = fmi3_script(source, folder)
        package = _copy_package(folder / "project")
        documentation = _documentation(source, folder)
        try:
            fmu = FmuBuilder.build_FMU(script, dest=out_dir, project_files=[package, *extra],
                                       documentation_folder=documentation,
                                       canHandleVariableCommunicationStepSize=True)
        except Exception as error:
            raise BuildError(f"{source.script}: pythonfmu3 build failed: {error}") from error
    return Path(fmu)
