"""Run an SSP system in other masters (libcosimpy, ecospy) and return its signals.

Both read the archive with their own SSP loaders: components, connections and the ``.ssv``
parameter bindings; neither reads our vendor annotation, so they run the system of
:func:`ccpp_cosim.export.ssp.as_plain_ssp` — events after the start time are not theirs. Both
step all FMUs from the outputs of the previous step (Jacobi): compare with our master run with
``algorithm="jacobi"``. ecos calls ``fmi2DoStep(k·dt, dt)`` as our master does; libcosim counts
time in integer nanoseconds.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ccpp_cosim.export.interop import Trajectory
from ccpp_cosim.export.ssp import PARAMETER_SET_NAME


def run_libcosimpy_ssp(ssp: Path, dt: float, steps: int, signals: Sequence[str]) -> Trajectory:
    """libcosim's SSP loader on the archive, a last-value observer read after every step
    (samples ``k = 1 … steps``); ``signals`` are ``component.variable``, any scalar type."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(str(ssp), step_size=round(dt * 1e9))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    slaves = {_text(info.name): info.index for info in execution.slave_infos()}
    readers = []
    for signal in signals:
        component, _, variable = signal.partition(".")
        index = slaves[component]
        found = {_text(v.name): v for v in execution.slave_variables(index)}[variable]
        kind = CosimVariableType(found.type)
        read = {CosimVariableType.REAL: observer.last_real_values,
                CosimVariableType.INTEGER: observer.last_integer_values,
                CosimVariableType.BOOLEAN: observer.last_boolean_values}[kind]
        readers.append((read, index, found.reference))
    rows = []
    for _ in range(steps):
        if not execution.step():
            raise RuntimeError(f"libcosim: step failed on {Path(ssp).name}")
        rows.append([float(read(index, [reference])[0]) for read, index, reference in readers])
    data = np.asarray(rows, dtype=float).reshape(steps, len(signals))
    return Trajectory(dt * np.arange(1, steps + 1),
                      {signal: data[:, i] for i, signal in enumerate(signals)})


def run_ecospy_ssp(ssp: Path, dt: float, steps: int, signals: Sequence[str],
                   types: dict[str, str] | None = None) -> Trajectory:
    """ecos's SSP loader on the archive, initialised with the ``.ssv`` parameter set, read after
    initialisation and after every step (samples ``k = 0 … steps``). ``types`` gives the FMI
    type of non-Real signals."""
    from ecospy import EcosSimulation
    from ecospy.lib import EcosLib

    EcosLib.set_log_level("warn")
    types = types or {}
    rows = []
    with EcosSimulation(ssp_path=str(ssp), step_size=dt) as simulation:
        if not simulation.init(parameter_set=PARAMETER_SET_NAME):
            raise RuntimeError(f"ecos: init failed on {Path(ssp).name}: {EcosLib.get_last_error()}")
        getters = [{"Integer": simulation.get_integer, "Boolean": simulation.get_bool}
                   .get(types.get(signal, "Real"), simulation.get_real) for signal in signals]
        names = [signal.replace(".", "::", 1) for signal in signals]
        for k in range(steps + 1):
            if k:
                simulation.step()
            rows.append([float(get(name)) for get, name in zip(getters, names)])
        simulation.terminate()
    data = np.asarray(rows, dtype=float).reshape(steps + 1, len(signals))
    return Trajectory(dt * np.arange(steps + 1),
                      {signal: data[:, i] for i, signal in enumerate(signals)})


def _text(value: bytes | str) -> str:
    return value.decode() if isinstance(value, bytes) else value
