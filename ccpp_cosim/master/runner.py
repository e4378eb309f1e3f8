"""The co-simulation master: initialise a system along its connection graph, then step it.

One run: components are created (FMUs through fmpy, or model classes in process), every
connection is checked, parameters and start values are applied, initialisation propagates
outputs along the connection graph, then the system steps at a fixed communication step in
Jacobi or Gauss–Seidel order, each component at a multiple of the base step. Results go to a CSV
as the run goes; any fault stops the run with one message naming component, variable and time,
after the rows up to the fault are on disk.
"""

from __future__ import annotations

import json
import math
import time as _time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from tqdm import tqdm

from ccpp_cosim.master.components import BUS_TYPES, NUMPY_TYPES, Binding, Component, VarInfo
from ccpp_cosim.master.errors import ConnectionCheckError, SimulationError, SimulationInterrupted
from ccpp_cosim.master.graph import check_connections, gauss_seidel_order
from ccpp_cosim.master.resolve import Mode, make_component
from ccpp_cosim.master.results import CsvResults
from ccpp_cosim.master.spec import Algorithm, Event, SystemSpec


class Pacer(Protocol):
    """Wall-clock pacing for hardware in the loop (ccpp_cosim.hw.pacing.WallClockPacer)."""

    def start(self) -> None: ...

    def wait(self, t: float) -> float:
        """Block until the wall-clock deadline of simulated time ``t`` [s]; return lateness."""

    def report(self) -> Any:
        """Overruns, worst lateness and jitter; a dataclass with ``as_dict()``."""


@dataclass
class RunResult:
    system: str
    mode: str
    algorithm: str
    csv: Path
    steps: int
    end_time: float
    wall_time: float
    signals: list[str]
    status: str = "ok"
    message: str = ""
    pacing: dict[str, Any] = field(default_factory=dict)
    start_time: float = 0.0
    #: Wall time [s] of the initialisation (loading the components, compiling their kernels on
    #: a machine's first run, initialisation mode), included in ``wall_time``.
    init_time: float = 0.0

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall second, initialisation included."""
        simulated = self.end_time - self.start_time
        return simulated / self.wall_time if self.wall_time > 0 else math.inf

    @property
    def stepping_real_time_factor(self) -> float:
        """Simulated seconds per wall second of the stepping alone."""
        stepping = self.wall_time - self.init_time
        return (self.end_time - self.start_time) / stepping if stepping > 0 else math.inf


def _start_value(var: VarInfo) -> float | int:
    start = var.start
    if var.type == "Real":
        return float(start) if start is not None else 0.0
    if var.type == "Boolean":
        return int(start in (True, 1, "1", "true", "True"))
    return int(start) if start is not None else 0


class Simulation:
    """A system made ready to run: components created, connections checked, buses laid out."""

    def __init__(self, system: SystemSpec, mode: Mode = "fmu", fmu_dir: Path | None = None,
                 algorithm: Algorithm | None = None,
                 components: dict[str, Component] | None = None) -> None:
        self.system = system
        self.mode = mode
        self.algorithm: Algorithm = algorithm or system.algorithm
        self.components: dict[str, Component] = {}
        try:
            for spec in system.components:
                given = (components or {}).get(spec.name)
                self.components[spec.name] = given or make_component(spec, system, mode, fmu_dir)
            plotted = [signal for plot in system.plots for panel in plot.panels for signal in panel]
            problems = check_connections(self.components, system.connections, system.events,
                                         system.outputs, plotted)
            if problems:
                raise ConnectionCheckError(problems)
            self._layout()
        except BaseException:
            self.close()
            raise

    # Buses: every output has a slot of its type; a connected input shares its source's slot,
    # an unconnected input has a slot of its own (its start value, changed by events).
    def _layout(self) -> None:
        system = self.system
        counts = dict.fromkeys(BUS_TYPES, 0)
        self.slot: dict[tuple[str, str], tuple[str, int]] = {}
        initial: dict[str, list[float | int]] = {kind: [] for kind in BUS_TYPES}

        def allocate(key: tuple[str, str], var: VarInfo, value: float | int) -> None:
            self.slot[key] = (var.type, counts[var.type])
            counts[var.type] += 1
            initial[var.type].append(value)

        # With the recorded signals named, only the outputs that something uses are read each
        # step (an FMU's get costs per value); without, every output is recorded and read.
        needed: set[tuple[str, str]] | None = None
        if system.outputs:
            needed = {c.source for c in system.connections}
            needed |= {tuple(signal.split(".", 1)) for signal in system.outputs}
        for name, component in self.components.items():
            for var in component.variables.values():
                if (var.causality == "output" and var.type in BUS_TYPES
                        and (needed is None or (name, var.name) in needed)):
                    allocate((name, var.name), var, _start_value(var))
        sources = {c.target: c.source for c in system.connections}
        for spec in system.components:
            component = self.components[spec.name]
            for var in component.variables.values():
                key = (spec.name, var.name)
                if var.causality != "input" or var.type not in BUS_TYPES:
                    continue
                if key in sources:
                    self.slot[key] = self.slot[sources[key]]
                else:
                    value = {**spec.parameters, **spec.start}.get(var.name, _start_value(var))
                    allocate(key, var, float(value) if var.type == "Real" else int(value))
        self.buses = {kind: np.array(initial[kind], dtype=NUMPY_TYPES[kind])
                      for kind in BUS_TYPES}
        self._zeros = np.zeros_like(self.buses["Real"])
        for name, component in self.components.items():
            inputs = {kind: [] for kind in BUS_TYPES}
            outputs = {kind: [] for kind in BUS_TYPES}
            for var in component.variables.values():
                if (name, var.name) in self.slot and var.causality in ("input", "output"):
                    (inputs if var.causality == "input" else outputs)[var.type].append(var)
            slots = lambda groups: {kind: np.array([self.slot[(name, v.name)][1]  # noqa: E731
                                                    for v in groups[kind]], dtype=np.intp)
                                    for kind in BUS_TYPES}
            component.bind(Binding(inputs, slots(inputs), outputs, slots(outputs)), self.buses)

        recorded = list(system.outputs) or [
            f"{name}.{var.name}" for name, component in self.components.items()
            for var in component.variables.values()
            if var.causality == "output" and var.type in BUS_TYPES]
        self.recorded = recorded
        self.recorded_units = []
        indices: dict[str, list[int]] = {kind: [] for kind in BUS_TYPES}
        positions: list[tuple[str, int]] = []
        for signal in recorded:
            component, _, variable = signal.partition(".")
            kind, index = self.slot[(component, variable)]
            self.recorded_units.append(self.components[component].variables[variable].unit)
            positions.append((kind, len(indices[kind])))
            indices[kind].append(index)
        self._rec_index = {kind: np.array(indices[kind], dtype=np.intp) for kind in BUS_TYPES}
        offsets = np.cumsum([0] + [len(indices[kind]) for kind in BUS_TYPES])
        offset = dict(zip(BUS_TYPES, offsets))
        self._rec_perm = np.array([offset[kind] + k for kind, k in positions], dtype=np.intp)
        self._record_real_only = all(kind == "Real" for kind, _ in positions)

    def _record_values(self) -> np.ndarray:
        if self._record_real_only:
            return self.buses["Real"][self._rec_index["Real"]]
        row = np.concatenate([self.buses[kind][self._rec_index[kind]].astype(np.float64)
                              for kind in BUS_TYPES])
        return row[self._rec_perm]

    def _apply_event(self, event: Event, time: float) -> None:
        component, variable = event.target
        var = self.components[component].variables[variable]
        if var.causality == "input":
            kind, index = self.slot[event.target]
            self.buses[kind][index] = event.value
        else:
            self.components[component].set_values({variable: event.value})

    def _check_finite(self, time: float) -> None:
        # bus · 0 is 0 unless a value is NaN or infinite (inf · 0 is NaN): one cheap dot product
        # per step; the components are searched only when it fails.
        real = self.buses["Real"]
        if real.size and real.dot(self._zeros) != 0.0:
            for component in self.components.values():
                component.check_finite(self.buses, time)

    @property
    def n_steps(self) -> int:
        system = self.system
        return int(round((system.stop_time - system.start_time) / system.step))

    def initialize(self) -> None:
        """Apply parameters and start values, then initialise along the connection graph."""
        system = self.system
        names = list(self.components)
        order = gauss_seidel_order(names, system.connections)
        specs = {spec.name: spec for spec in system.components}
        self._stepping = [(self.components[name], specs[name].rate)
                          for name in (order if self.algorithm == "gauss-seidel" else names)]
        self._events = list(system.events)
        for spec in system.components:
            component = self.components[spec.name]
            component.setup(system.start_time, system.stop_time)
            values = {**spec.parameters, **spec.start}
            if values:
                component.set_values(values)
        for component in self.components.values():
            component.enter_initialization()
        for name in order:
            component = self.components[name]
            component.write_inputs(self.buses, system.start_time)
            component.exit_initialization(system.start_time)
            component.read_outputs(self.buses, system.start_time)
        self._check_finite(system.start_time)

    def advance(self, k: int, n_steps: int | None = None) -> float:
        """Take base step ``k`` (from t0 + k·h) and return the time reached; components with a
        rate step when k is a multiple of it (their last step is cut at ``n_steps``)."""
        system = self.system
        h, t0 = system.step, system.start_time
        n_steps = self.n_steps if n_steps is None else n_steps
        buses = self.buses
        time = t0 + k * h
        events = self._events
        while events and events[0].time <= time + 1e-9 * h:
            self._apply_event(events.pop(0), time)
        last = k + 1 == n_steps
        if self.algorithm == "jacobi":
            active = [(component, min(rate, n_steps - k) * h)
                      for component, rate in self._stepping if k % rate == 0]
            for component, _ in active:
                component.write_inputs(buses, time)
            for component, dt in active:
                component.do_step(time, dt)
            for component, rate in self._stepping:
                if (k + 1) % rate == 0 or last:
                    component.read_outputs(buses, time + h)
        else:
            for component, rate in self._stepping:
                if k % rate == 0:
                    component.write_inputs(buses, time)
                    component.do_step(time, min(rate, n_steps - k) * h)
                if (k + 1) % rate == 0 or last:
                    component.read_outputs(buses, time + h)
        time = t0 + (k + 1) * h
        self._check_finite(time)
        return time

    def value(self, component: str, variable: str) -> float:
        """The current value of an input or output on the buses."""
        kind, index = self.slot[(component, variable)]
        return float(self.buses[kind][index])

    def set_input(self, component: str, variable: str, value: float) -> None:
        """Set an input that no connection drives (its bus slot) before the next step."""
        kind, index = self.slot[(component, variable)]
        self.buses[kind][index] = value

    def run(self, out_dir: Path, progress: bool = True, pacer: Pacer | None = None,
            on_step: Callable[[float], None] | None = None) -> RunResult:
        """Run to the stop time, writing ``<out_dir>/<system name>.csv`` and ``run.json``."""
        system = self.system
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        csv_path = out_dir / f"{system.name}.csv"
        n_steps = self.n_steps
        writer = CsvResults(csv_path, self.recorded, self.recorded_units)
        result = RunResult(system.name, self.mode, self.algorithm, csv_path, 0,
                           system.start_time, 0.0, self.recorded, start_time=system.start_time)
        wall_start = _time.perf_counter()
        bar = tqdm(total=n_steps, unit="step", disable=not progress, mininterval=0.5,
                   desc=system.name, leave=False)
        chunk = max(1, n_steps // 200)
        time = system.start_time
        try:
            self.initialize()
            writer.write(time, self._record_values())
            result.init_time = _time.perf_counter() - wall_start
            if pacer is not None:
                pacer.start()
            for k in range(n_steps):
                time = self.advance(k, n_steps)
                result.steps, result.end_time = k + 1, time
                if (k + 1) % system.decimation == 0 or k + 1 == n_steps:
                    writer.write(time, self._record_values())
                if on_step is not None:
                    on_step(time)
                if pacer is not None:
                    pacer.wait(time)
                if (k + 1) % chunk == 0:
                    bar.update(chunk)
        except SimulationError as error:
            result.status, result.message = "error", str(error)
            raise
        except KeyboardInterrupt:
            result.status = "interrupted"
            result.message = f"interrupted by the user at t = {time:.9g} s"
            raise SimulationInterrupted("master", time, "interrupted by the user") from None
        finally:
            bar.close()
            writer.close()
            self.close()
            result.wall_time = _time.perf_counter() - wall_start
            if pacer is not None:
                report = pacer.report()
                result.pacing = report.as_dict() if hasattr(report, "as_dict") else dict(report)
            self._write_summary(out_dir, result)
        return result

    def _write_summary(self, out_dir: Path, result: RunResult) -> None:
        summary = {
            "system": result.system, "mode": result.mode, "algorithm": result.algorithm,
            "status": result.status, "message": result.message, "steps": result.steps,
            "end_time_s": result.end_time, "wall_time_s": result.wall_time,
            "init_time_s": result.init_time,
            "step_s": self.system.step, "csv": result.csv.name, "pacing": result.pacing,
            "components": {name: c.kind for name, c in self.components.items()},
        }
        (out_dir / "run.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")

    def close(self) -> None:
        for component in self.components.values():
            try:
                component.close()
            except Exception:
                pass


def run_system(system: SystemSpec, out_dir: Path, mode: Mode = "fmu",
               algorithm: Algorithm | None = None, fmu_dir: Path | None = None,
               progress: bool = False, pacer: Pacer | None = None) -> RunResult:
    """Create, check and run a system in one call."""
    return Simulation(system, mode, fmu_dir, algorithm).run(out_dir, progress, pacer)
