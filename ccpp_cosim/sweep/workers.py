"""What a sweep's Dask workers need, made to travel or checked: shipped FMUs, warm-up, checks.

- **FMUs travel.** In FMU mode the client resolves (and builds, once) every component's FMU and
  sends their bytes to the cluster once per sweep, in a worker plugin keyed by the files' hash:
  each worker, present or joining later, writes them into its own local directory and the runs
  use those copies. A worker needs neither the client's FMU folder nor its FMU cache.
- **Checks.** Whatever still has to be on a worker (in-process model modules and wrapper
  scripts) is looked for on every worker before the first run; a missing one stops the sweep
  with one line naming the path or module and the worker.
- **Run folders travel back.** A run writes into the worker's own directory; the folders to
  keep come back with the run's row (file name → bytes) and are written by the client under
  ``OUT/runs/<run_id>/``; nothing is left on a worker's disk.
- **The system travels once.** The sweep's system goes to the cluster in a worker plugin
  (which the scheduler keeps and gives to every worker that joins); each run's task names the
  plugin and carries only its values, so neither the scheduler nor the client holds a copy of
  the system per run (Dask keeps its last 1000 messages per connection for debugging).
- **Warm workers.** That plugin runs one step of the system on each worker when it joins, so
  numba kernels are compiled (or loaded from the worker's cache) and FMUs unpacked before the
  first run, not inside it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import os
import shutil
import threading
from pathlib import Path
from typing import Any

from distributed.diagnostics.plugin import WorkerPlugin

from ccpp_cosim.master.spec import Scalar, SystemSpec

#: Prefix of a component's ``fmu`` in the system sent to workers: an FMU shipped with the sweep.
SHIPPED = "shipped-fmu:"
_SHIPPED_FOLDER = "ccpp-shipped-fmus"
_RUNS_FOLDER = "ccpp-runs"


# --- FMUs shipped once per sweep -----------------------------------------------------------

def fmu_files(system: SystemSpec, mode: str, fmu_dir: Path | None) -> dict[str, Path]:
    """The FMU file each component runs from in ``mode`` (built once here if needed)."""
    from ccpp_cosim.master.resolve import _wrapper, built_fmu

    files: dict[str, Path] = {}
    for spec in system.components:
        if spec.fmu is None:
            continue
        if spec.fmu.endswith(".fmu"):
            files[spec.name] = Path(spec.fmu)
        elif mode == "fmu":
            source = _wrapper(spec.fmu, system, f"components.{spec.name}.fmu")
            files[spec.name] = built_fmu(source, fmu_dir)
    return files


def ship_fmus(client: Any, system: SystemSpec, mode: str,
              fmu_dir: Path | None) -> tuple[SystemSpec, str | None]:
    """Send the system's FMUs to every worker of ``client`` (once: a plugin keyed by their
    hash); returns the system to send with the runs, its FMUs named by hash, and the
    plugin's name (None if there was nothing to ship)."""
    files = fmu_files(system, mode, fmu_dir)
    if not files:
        return system, None
    payload: dict[str, bytes] = {}
    names: dict[str, str] = {}
    for component, path in files.items():
        data = path.read_bytes()
        digest = hashlib.sha256(data).hexdigest()[:20]
        payload[f"{digest}/{path.name}"] = data
        names[component] = f"{SHIPPED}{digest}/{path.name}"
    key = hashlib.sha256("".join(sorted(payload)).encode()).hexdigest()[:12]
    name = f"ccpp-cosim-fmus-{key}"
    client.register_plugin(ShippedFmus(payload), name=name)
    components = tuple(dataclasses.replace(spec, fmu=names[spec.name])
                       if spec.name in names else spec for spec in system.components)
    return system.with_changes(components=components), name


class ShippedFmus(WorkerPlugin):
    """Worker plugin: writes the shipped FMU files into the worker's local directory."""

    idempotent = True  # the same files registered again (the next sweep) are not resent

    def __init__(self, payload: dict[str, bytes]) -> None:
        self.payload = payload

    def setup(self, worker: Any) -> None:
        root = Path(worker.local_directory) / _SHIPPED_FOLDER
        for relative, data in self.payload.items():
            target = root / relative
            if target.is_file() and target.stat().st_size == len(data):
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            staging = target.with_suffix(".part")
            staging.write_bytes(data)
            os.replace(staging, target)

def local_system(system: SystemSpec, local_directory: Path) -> SystemSpec:
    """The system with its shipped FMUs named by their path on the worker whose own folder is
    ``local_directory``."""
    root = local_directory / _SHIPPED_FOLDER
    components = tuple(
        dataclasses.replace(spec, fmu=str(root / spec.fmu[len(SHIPPED):]))
        if spec.fmu is not None and spec.fmu.startswith(SHIPPED) else spec
        for spec in system.components)
    return system.with_changes(components=components)


# --- what must be visible on every worker ------------------------------------------------

def needed_on_workers(system: SystemSpec, mode: str) -> list[tuple[str, str]]:
    """(kind, what) a worker must find itself: wrapper scripts and FMU files not shipped,
    model modules of in-process components."""
    needs: list[tuple[str, str]] = []
    for spec in system.components:
        if spec.fmu is not None and spec.fmu.startswith(SHIPPED):
            continue
        if spec.fmu is not None and spec.fmu.endswith((".py", ".fmu")):
            needs.append(("file", spec.fmu))
        elif spec.model is not None and (spec.fmu is None or mode != "fmu"):
            needs.append(("module", spec.model.partition(":")[0]))
    return needs


def missing_here(needs: list[tuple[str, str]]) -> list[str]:
    """The needs this process cannot meet, each as 'file PATH' or 'module NAME (why)'."""
    missing = []
    for kind, what in needs:
        if kind == "file" and not Path(what).is_file():
            missing.append(f"file {what}")
        elif kind == "module":
            try:
                importlib.import_module(what)
            except Exception as error:  # noqa: BLE001 - any import failure is "not there"
                missing.append(f"module {what} ({type(error).__name__}: {error})")
    return missing


def check_workers(client: Any, needs: list[tuple[str, str]]) -> str | None:
    """One line naming the first worker that cannot see a path or module the sweep needs."""
    if not needs:
        return None
    for worker, missing in sorted(client.run(missing_here, needs).items()):
        if missing:
            return (f"worker {worker} cannot see {missing[0]}"
                    f"{f' (and {len(missing) - 1} more)' if len(missing) > 1 else ''}; make it "
                    "visible at the same path on every worker (or use mode = \"fmu\", whose "
                    "FMUs are shipped)")
    return None


# --- one run on a worker --------------------------------------------------------------------

def run_on_worker(sweep: str, values: dict[str, Scalar], run_id: str,
                  keep: str) -> dict[str, Any]:
    """One run of the sweep whose system is the worker plugin named ``sweep``
    (:func:`send_system`), in this worker's own directory; the folder, if kept, comes back in
    the row (``_files``: path relative to the run folder → bytes) and is removed here."""
    from distributed import get_worker

    from ccpp_cosim.sweep.engine import execute_run

    worker = get_worker()
    plugin = worker.plugins.get(sweep)
    if not isinstance(plugin, SweepSystem):
        raise LookupError(f"worker {worker.address} has no system of sweep {sweep} (withdrawn?)")
    folder = Path(worker.local_directory) / _RUNS_FOLDER / run_id
    shutil.rmtree(folder, ignore_errors=True)  # a half run of a worker killed before
    try:
        row = execute_run(plugin.local, values, run_id, plugin.mode, plugin.figures,
                          str(folder), None, keep, warm=True)  # type: ignore[arg-type]
        if folder.is_dir():
            row["_files"] = {str(p.relative_to(folder)): p.read_bytes()
                             for p in sorted(folder.rglob("*")) if p.is_file()}
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return row


# FMU instances kept by this process between runs: (thread, component name, FMU path) →
# instance; per thread, since a worker with several threads runs several runs at once.
_WARM: dict[tuple[int, str, str], Any] = {}


def warm_components(system: SystemSpec) -> dict[str, Any]:
    """The system's ``.fmu`` components on this process's kept instances: each FMU loaded and
    instantiated once, then reset (fmi2Reset) after every run rather than freed; an instance
    that ended a run in Error or worse is freed and replaced."""
    from ccpp_cosim.master.components import FmuComponent

    chosen: dict[str, Any] = {}
    for spec in system.components:
        if spec.fmu is None or not spec.fmu.endswith(".fmu"):
            continue
        key = (threading.get_ident(), spec.name, spec.fmu)
        component = _WARM.get(key)
        if component is None or not component.warm:
            component = FmuComponent(spec.name, Path(spec.fmu))
            component.keep_warm = True
            _WARM[key] = component
        chosen[spec.name] = component
    return chosen


def release_warm_components() -> None:
    """Free every kept instance (a worker closing, or a test)."""
    for component in _WARM.values():
        component.keep_warm = False
        component.close()
    _WARM.clear()


def write_run_folder(folder: Path, files: dict[str, bytes]) -> None:
    """A kept run's files, written on the client."""
    for relative, data in files.items():
        target = folder / relative
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)


# --- the system, once per sweep, and the warm-up --------------------------------------------

class SweepSystem(WorkerPlugin):
    """Worker plugin: the sweep's system, mode and figures, which every run on the worker uses
    (its task names the plugin); on setup, when a worker joins, one communication step of the
    system, so that kernels are compiled and FMUs unpacked before its first run. A failure of
    that step is left to the runs, which report it in their rows."""

    idempotent = True

    def __init__(self, system: SystemSpec, mode: str, figures: tuple[Any, ...]) -> None:
        self.system = system
        self.mode = mode
        self.figures = figures
        self.local = system

    def setup(self, worker: Any) -> None:
        from ccpp_cosim.master.runner import Simulation

        self.local = local_system(self.system, Path(worker.local_directory))
        short = self.local.with_changes(stop_time=self.local.start_time + self.local.step)
        folder = Path(worker.local_directory) / _RUNS_FOLDER / "warm-up"
        try:
            simulation = Simulation(short, mode=self.mode)  # type: ignore[arg-type]
            simulation.run(folder, progress=False)
        except Exception:  # noqa: BLE001 - the first run reports it, with its row
            pass
        finally:
            shutil.rmtree(folder, ignore_errors=True)


def send_system(client: Any, system: SystemSpec, mode: str, figures: tuple[Any, ...]) -> str:
    """The sweep's system to every worker, present or joining, which it warms; returns the
    plugin's name, which each run's task gives instead of the system."""
    key = hashlib.sha256(repr((system, mode, figures)).encode()).hexdigest()[:12]
    name = f"ccpp-cosim-sweep-{key}"
    client.register_plugin(SweepSystem(system, mode, figures), name=name)
    return name


def withdraw(client: Any, names: list[str]) -> None:
    """The sweep's plugins off the scheduler at its end, so that workers joining a long-lived
    cluster later do not get every past sweep's FMUs and warm-up; the kept FMU instances
    freed on every worker."""
    try:
        client.run(release_warm_components)
    except Exception:  # noqa: BLE001 - a cluster already gone has nothing to free
        pass
    for name in names:
        try:
            client.unregister_worker_plugin(name)
        except Exception:  # noqa: BLE001 - a cluster already gone has nothing to withdraw
            pass
