"""FMI 3.0 co-simulation builds of the same models, through pythonfmu3.

:func:`build_fmi3` takes an FMU wrapper (``fmus/<name>/*_fmu.py``, the FMI 2.0 one) and builds an
FMI 3.0 FMU of its model class: a generated pythonfmu3 script whose slave subclasses
:class:`Fmi3ModelSlave`, plus a copy of the ``ccpp_cosim`` package and the FMU's README as
documentation, exactly as the FMI 2.0 build carries them. The variables map one to one: Real →
Float64 (with its unit, dimensionless ones ``"1"``, all defined in ``UnitDefinitions``), Integer →
Int32, Boolean → Boolean, String → String; parameters are fixed or tunable with ``initial="exact"``,
outputs ``initial="calculated"`` (the models compute them in ``initialize``; each is an
``InitialUnknown``); the independent variable ``time`` [s] that FMI 3.0 requires is added.

The build then puts the project's FMI 3.0 runtime (``fmi3_runtime.c``) and the native loader in
front of it in ``binaries/x86_64-linux/`` in place of pythonfmu3's binary, as the FMI 2.0 build
does (:func:`ccpp_cosim.export.finish_fmu`): the FMUs load in native hosts too.
``runtime="pythonfmu"`` keeps pythonfmu3's binary, for comparisons.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any, ClassVar

from pythonfmu3 import (Boolean, DefaultExperiment, Fmi3Causality, Fmi3Initial, Fmi3Slave,
                        Fmi3Status, Fmi3Variability, Float64, Int32, String, Unit)

from ccpp_cosim.export import Runtime
from ccpp_cosim.fmi_slave import ModelLifecycle
from ccpp_cosim.model import Model, Variable

_FMI3_CLASSES = {"Real": Float64, "Integer": Int32, "Boolean": Boolean, "String": String}
_FMI3_BY_NAME = {cls.__name__: cls for cls in _FMI3_CLASSES.values()}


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
            kwargs["initial"] = Fmi3Initial.calculated  # computed by initialize()
    if var.type == "Real":
        kwargs["unit"] = var.unit
    name = var.name
    return _FMI3_CLASSES[var.type](name, start=None if var.causality == "output" else var.start,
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
        self._names: dict[str, dict[int, str]] = {kind: {} for kind in _FMI3_CLASSES.values()}
        self.register_units([_unit(unit) for unit in
                             sorted({"s"} | {v.unit for v in cls.variables if v.type == "Real"})])
        # FMI 3.0 requires exactly one independent variable
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous, unit="s",
                                       description="simulation time [s]",
                                       getter=lambda: self.time))
        for var in cls.variables:
            fmi_var = _fmi3_variable(var, self.model)
            self.register_variable(fmi_var)
            self._names[type(fmi_var)][fmi_var.value_reference] = var.name

    def _ccpp_batch(self, kind: str, vrs: list[int]
                    ) -> tuple[dict[str, Any], tuple[str, ...]] | None:
        """For the project's FMI runtime (ccpp_cosim/export/runtime_core.c): the model's dict
        and attribute names of these variables, so that it reads and writes them without a
        Python call; None where that does not hold (Strings, the slave's own ``time``)."""
        by_reference = self._names.get(_FMI3_BY_NAME.get(kind), {})
        if kind == "String" or not all(vr in by_reference for vr in vrs):
            return None
        return self.model.__dict__, tuple(by_reference[vr] for vr in vrs)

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


def build_fmi3(source: Any, out_dir: Path, runtime: Runtime = "ccpp") -> Path:
    """Build the FMI 3.0 FMU of one wrapper (:class:`ccpp_cosim.build.FmuSource`) into
    ``out_dir``; the model identifier is the FMI 2.0 one. ``runtime``: the project's FMI 3.0
    runtime (``"ccpp"``) or pythonfmu3's binary (``"pythonfmu"``)."""
    from pythonfmu3 import FmuBuilder

    from ccpp_cosim.build import BuildError, _copy_package, _documentation
    from ccpp_cosim.export import finish_fmu

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="ccpp_fmi3_") as tmp:
        folder = Path(tmp)
        script, extra = fmi3_script(source, folder)
        package = _copy_package(folder / "project")
        documentation = _documentation(source, folder)
        try:
            fmu = FmuBuilder.build_FMU(script, dest=out_dir, project_files=[package, *extra],
                                       documentation_folder=documentation)
        except Exception as error:
            raise BuildError(f"{source.script}: pythonfmu3 build failed: {error}") from error
    return finish_fmu(Path(fmu), source.model_identifier, runtime=runtime,
                      variable_step=source.model_class.step_sequence_invariant)
