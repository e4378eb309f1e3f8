"""Run one FMU in other masters, on one fixed communication grid, and return its Real outputs.

Every runner takes the FMU, the communication step ``dt`` (s), the number of steps and start
values by variable name, and returns a :class:`Trajectory` sampled at ``t = k·dt`` for
``k = 0 … steps`` (``k = 0``: right after initialisation) where the master can observe it. The
masters: fmpy (ours), libcosimpy and ecospy in this process, and two native hosts with no Python in
their process: a C host (``tests/c_host``) and the ``ecos`` command line, both started with an
empty environment.
"""

from __future__ import annotations

import csv
import shutil
import subprocess
import tempfile
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fmpy import read_model_description, simulate_fmu

from ccpp_cosim.export.native_loader import find_compiler, find_fmi_headers

StartValues = Mapping[str, float]


@dataclass(frozen=True)
class Trajectory:
    """Sample times (s) and values of the named Real outputs, one row per time."""

    time: np.ndarray
    values: dict[str, np.ndarray]


def real_outputs(fmu: Path) -> dict[str, int]:
    """Names and value references of the FMU's Real outputs."""
    description = read_model_description(str(fmu))
    return {v.name: v.valueReference for v in description.modelVariables
            if v.causality == "output" and v.type == "Real"}


def _value_references(fmu: Path) -> dict[str, tuple[int, str]]:
    description = read_model_description(str(fmu))
    return {v.name: (v.valueReference, v.type) for v in description.modelVariables}


def run_fmpy(fmu: Path, dt: float, steps: int,
             start_values: StartValues | None = None) -> Trajectory:
    """The reference: fmpy's ``simulate_fmu`` with output at every communication point."""
    names = list(real_outputs(fmu))
    result = simulate_fmu(str(fmu), start_time=0.0, stop_time=steps * dt, step_size=dt,
                          output_interval=dt, start_values=dict(start_values or {}),
                          output=names)
    return Trajectory(np.asarray(result["time"]), {n: np.asarray(result[n]) for n in names})


def run_fmpy_fixed_step(fmu: Path, dt: float, steps: int,
                        start_values: StartValues | None = None) -> Trajectory:
    """Ours with the communication points ``(k−1)·dt`` and a constant step ``dt``, as ecos calls
    an FMU; ``simulate_fmu`` (and libcosim) pass ``k·dt − (k−1)·dt`` instead, which differs in
    the last bit, and a model with a threshold on the step grid can tell the two apart."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    description = read_model_description(str(fmu))
    references = _value_references(fmu)
    outputs = real_outputs(fmu)
    unzipped = extract(str(fmu))
    slave = FMU2Slave(guid=description.guid, unzipDirectory=unzipped,
                      modelIdentifier=description.coSimulation.modelIdentifier,
                      instanceName="model")
    try:
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        for name, value in (start_values or {}).items():
            slave.setReal([references[name][0]], [float(value)])
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        rows = [slave.getReal(list(outputs.values()))]
        for k in range(1, steps + 1):
            slave.doStep((k - 1) * dt, dt)
            rows.append(slave.getReal(list(outputs.values())))
        slave.terminate()
        slave.freeInstance()
    finally:
        shutil.rmtree(unzipped, ignore_errors=True)
    data = np.asarray(rows, dtype=float).reshape(steps + 1, len(outputs))
    return Trajectory(dt * np.arange(steps + 1), {n: data[:, i] for i, n in enumerate(outputs)})


def run_libcosimpy(fmu: Path, dt: float, steps: int,
                   start_values: StartValues | None = None) -> Trajectory:
    """libcosim (in process) with a last-value observer read after every step (``k ≥ 1``)."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    outputs = real_outputs(fmu)
    references = _value_references(fmu)
    execution = CosimExecution.from_step_size(round(dt * 1e9))
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=str(fmu), instance_name="model"))
    for name, value in (start_values or {}).items():
        execution.real_initial_value(index, references[name][0], float(value))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    rows = []
    for _ in range(steps):
        if not execution.step():
            raise RuntimeError(f"libcosim: step failed for {fmu.name}")
        rows.append(observer.last_real_values(index, list(outputs.values())))
    data = np.asarray(rows, dtype=float).reshape(steps, len(outputs))
    return Trajectory(dt * np.arange(1, steps + 1),
                      {name: data[:, i] for i, name in enumerate(outputs)})


def run_ecospy(fmu: Path, dt: float, steps: int,
               start_values: StartValues | None = None) -> Trajectory:
    """ecos (in process through ecospy), read after initialisation and after every step.

    ecos steps with a constant ``dt``: compare with :func:`run_fmpy_fixed_step`.
    """
    from ecospy import EcosSimulation, EcosSimulationStructure

    outputs = list(real_outputs(fmu))
    structure = EcosSimulationStructure()
    structure.add_model("model", str(fmu))
    parameter_set = None
    if start_values:
        structure.add_parameter_set("start", {f"model::{k}": float(v)
                                              for k, v in start_values.items()})
        parameter_set = "start"
    rows = []
    with EcosSimulation(structure=structure, step_size=dt) as simulation:
        simulation.init(parameter_set=parameter_set)
        for k in range(steps + 1):
            if k:
                simulation.step()
            rows.append([simulation.get_real(f"model::{name}") for name in outputs])
        simulation.terminate()
    data = np.asarray(rows, dtype=float).reshape(steps + 1, len(outputs))
    return Trajectory(dt * np.arange(steps + 1), {n: data[:, i] for i, n in enumerate(outputs)})


def compile_c_host(source: Path, out: Path) -> Path:
    """Compile the native test host (``tests/c_host/*.c``) against fmpy's FMI 2.0 headers.

    The host links libm as C programs that compute do: a process that first gets libm through
    dlopen (here: with libpython) aborts at exit in scipy's bundled libgfortran ("free():
    corrupted unsorted chunks") once scipy.linalg was imported.
    """
    compiler = find_compiler()
    if compiler is None:
        raise RuntimeError("no C compiler for the native host")
    command = [compiler, "-O2", "-Wall", f"-I{find_fmi_headers()}", "-o", str(out), str(source),
               "-ldl", "-Wl,--no-as-needed", "-lm"]
    subprocess.run(command, check=True, capture_output=True, text=True)
    return out


def clean_environment(**extra: str) -> dict[str, str]:
    """An environment with no Python in it: no LD_PRELOAD, no PYTHONHOME/PYTHONPATH, no venv."""
    return {"PATH": "/usr/bin:/bin", **extra}


def run_c_host(host: Path, fmu: Path, dt: float, steps: int,
               start_values: StartValues | None = None,
               env: Mapping[str, str] | None = None) -> Trajectory:
    """The native C host on the unzipped FMU, in ``env`` (default: :func:`clean_environment`).

    It steps as ``simulate_fmu`` does (steps ``k·dt − (k−1)·dt``): compare with
    :func:`run_fmpy`.
    """
    outputs = real_outputs(fmu)
    references = _value_references(fmu)
    description = read_model_description(str(fmu))
    sets = [f"{references[name][0]}={float(value)!r}"
            for name, value in (start_values or {}).items()]
    with tempfile.TemporaryDirectory(prefix="ccpp_host_") as tmp:
        with zipfile.ZipFile(fmu) as archive:
            archive.extractall(tmp)
        command = [str(Path(host).resolve()), tmp, description.coSimulation.modelIdentifier,
                   description.guid, repr(dt), str(steps),
                   ",".join(str(vr) for vr in outputs.values()), *sets]
        result = subprocess.run(command, capture_output=True, text=True, timeout=120,
                                env=dict(env if env is not None else clean_environment()))
    if result.returncode != 0:
        raise RuntimeError(f"C host exit {result.returncode} on {fmu.name}:\n{result.stderr}")
    data = np.loadtxt(result.stdout.splitlines(), ndmin=2)
    return Trajectory(data[:, 0], {name: data[:, i + 1] for i, name in enumerate(outputs)})


def ecos_binaries(dest: Path) -> Path:
    """Copies of ecospy's bundled ``ecos`` and ``proxyfmu`` with the run bit (the wheel lacks it).

    Returns the path of the copied ``ecos``; ecospy's own folder is left as installed.
    """
    import ecospy

    source = Path(ecospy.__file__).parent / "binaries"
    dest.mkdir(parents=True, exist_ok=True)
    for name in ("ecos", "proxyfmu", "libecosc.so"):
        target = dest / name
        shutil.copy2(source / name, target)
        target.chmod(0o755)
    return dest / "ecos"


def run_ecos_cli(ecos: Path, fmu: Path, dt: float, steps: int, workdir: Path,
                 env: Mapping[str, str] | None = None) -> Trajectory:
    """``ecos simulate`` on the FMU with default start values, in ``env`` (default: clean).

    The CLI writes its CSV with six decimals (``%f``), so compare its values to within 5e-7. It
    needs at least 10 steps: its progress report divides by steps/10 (SIGFPE otherwise).
    """
    if steps < 10:
        raise ValueError(f"the ecos CLI needs at least 10 steps, not {steps}")
    outputs = list(real_outputs(fmu))
    workdir.mkdir(parents=True, exist_ok=True)
    command = [str(Path(ecos).resolve()), "simulate", "--path", str(Path(fmu).resolve()),
               "--stepSize", repr(dt), "--stopTime", repr(steps * dt), "--noParallel"]
    result = subprocess.run(command, cwd=workdir, capture_output=True, text=True, timeout=120,
                            env=dict(env if env is not None else clean_environment()))
    csv_file = workdir / f"{fmu.stem}.csv"
    if result.returncode != 0 or not csv_file.is_file():
        raise RuntimeError(f"ecos exit {result.returncode} on {fmu.name}:\n{result.stdout}"
                           f"{result.stderr}")
    with csv_file.open(newline="") as stream:
        rows = [[cell.strip() for cell in row] for row in csv.reader(stream)]
    header = rows[0]
    columns = {name: header.index(f"instance::{name}[REAL]") for name in outputs}
    data = np.asarray([[float(cell) for cell in row] for row in rows[1:]])
    return Trajectory(data[:, header.index("time")], {n: data[:, c] for n, c in columns.items()})


def max_difference(ours: Trajectory, theirs: Trajectory) -> float:
    """Largest absolute difference of all outputs on the samples both trajectories have."""
    index = np.searchsorted(ours.time, theirs.time - 1e-12)
    if not np.allclose(ours.time[index], theirs.time, rtol=0, atol=1e-9):
        raise ValueError("the trajectories are not on one time grid")
    return max((float(np.max(np.abs(ours.values[n][index] - theirs.values[n]), initial=0.0))
                for n in theirs.values), default=0.0)

