"""Sweeps on a local Dask cluster: the same numbers as runs done one by one, failures per run,
resuming without redoing work, the table, the plots and the command."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from ccpp_cosim.cli import main
from ccpp_cosim.master import parse_system, read_results, run_system
from ccpp_cosim.model import Model, real
from ccpp_cosim.sweep import SweepTableError, parse_sweep, read_table, run_sweep
from ccpp_cosim.sweep.engine import dask_client, execute_run
from ccpp_cosim.sweep.plots import heat_map_grid, plot_sweep

from conftest import LAG_WRAPPER, TESTS
from support_models import GATE_VARIABLE

STOP = 1.0


def lag_system(lag: dict, stop: float = STOP) -> dict:
    return {"system": {"name": "lag", "step": 1e-3, "stop_time": stop},
            "components": {
                "source": {"model": "ccpp_cosim.blocks:StepSource", "parameters": {"final": 1.0}},
                "lag": {**lag, "parameters": {"T": 0.1}}},
            "connections": [{"from": "source.y", "to": "lag.u"}]}


MODEL = {"model": "ccpp_cosim.blocks:FirstOrderLag"}
FIGURES = {"y_end": {"signal": "lag.y", "kind": "final"},
           "y_max": {"signal": "lag.y", "kind": "max"},
           "settle": {"signal": "lag.y", "kind": "settling_time"},
           "err": {"signal": "lag.y", "kind": "rms_error", "reference": "source.y"}}


def make_sweep(parameters: dict, lag: dict = MODEL, head: dict | None = None,
               stop: float = STOP) -> object:
    return parse_sweep({"sweep": {"name": "t", **(head or {})}, "parameters": parameters,
                        "figures": FIGURES}, system=parse_system(lag_system(lag, stop)))


@pytest.fixture(scope="module")
def client() -> Iterator[object]:
    with dask_client(n_workers=2) as active:
        yield active


def one_by_one(k: float, tau: float, tmp_path: Path) -> dict[str, float]:
    """The same run done alone with the master, its figures computed here from the CSV."""
    data = lag_system(MODEL)
    data["components"]["lag"]["parameters"] = {"T": tau, "K": k}
    result = run_system(parse_system(data), tmp_path / f"alone-{k}-{tau}", mode="in-process")
    columns, _ = read_results(result.csv)
    y, t = columns["lag.y"], columns["time"]
    return {"y_end": y[-1], "y_max": y.max(),
            "err": math.sqrt(np.trapezoid((y - 1.0) ** 2, t) / t[-1])}


def test_grid_sweep_equals_the_same_runs_one_by_one_and_the_closed_forms(
        client: object, tmp_path: Path) -> None:
    ks, taus = [1.0, 2.0], [0.05, 0.1, 0.2]
    result = run_sweep(make_sweep({"lag.K": ks, "lag.T": taus}), tmp_path / "sweep",
                       client=client, progress=False)
    assert (result.total, result.ran, result.failed) == (6, 6, 0)
    table = read_table(result.table)
    assert list(table["status"]) == ["ok"] * 6
    for row in range(6):
        k, tau = table["lag.K"][row], table["lag.T"][row]
        alone = one_by_one(k, tau, tmp_path)
        for name, value in alone.items():
            assert table[name][row] == pytest.approx(value, rel=1e-12, abs=1e-15), name
        # closed forms of K/(T s + 1) driven by a unit step
        assert table["y_end"][row] == pytest.approx(k * (1 - math.exp(-STOP / tau)), rel=1e-9)
        if STOP / tau >= 10:
            assert table["settle"][row] == pytest.approx(tau * math.log(50), rel=2e-3)
    # table in the sweep's order: K outer, T inner
    assert list(zip(table["lag.K"], table["lag.T"])) == [(k, t) for k in ks for t in taus]


def test_fmu_mode_sweep_matches_the_closed_form(client: object, tmp_path: Path) -> None:
    spec = make_sweep({"lag.K": [0.5, 3.0]}, lag={"fmu": str(LAG_WRAPPER)}, head={"mode": "fmu"},
                      stop=0.5)
    result = run_sweep(spec, tmp_path, client=client, progress=False)
    table = read_table(result.table)
    assert list(table["status"]) == ["ok", "ok"]
    np.testing.assert_allclose(table["y_end"], np.array([0.5, 3.0]) * (1 - math.exp(-5.0)),
                               rtol=1e-9)


def test_an_event_value_sweep_scales_the_step_response(client: object, tmp_path: Path) -> None:
    data = lag_system(MODEL, stop=2.0)
    data["events"] = [{"time": 0.5, "set": "source.final", "value": 1.0}]
    data["components"]["source"]["parameters"] = {"final": 0.0}
    spec = parse_sweep({"parameters": {"source.final@0.5": [0.5, 2.0]},
                        "figures": {"y": {"signal": "lag.y", "kind": "final"},
                                    "before": {"signal": "lag.y", "kind": "max", "to": 0.5}}},
                       system=parse_system(data))
    table = read_table(run_sweep(spec, tmp_path, client=client, progress=False).table)
    np.testing.assert_allclose(table["y"], np.array([0.5, 2.0]) * (1 - math.exp(-15.0)),
                               rtol=1e-9)
    np.testing.assert_array_equal(table["before"], [0.0, 0.0])


def _tasks_on_scheduler(dask_scheduler: object) -> int:
    return len(dask_scheduler.tasks)


def test_runs_stream_through_a_window_the_size_of_the_cluster(client: object,
                                                              tmp_path: Path) -> None:
    """40 runs on 2 single-thread workers: never more than the window (1 per thread) of
    futures in the client, nor on the scheduler more than the window plus the finished runs
    whose release it has not handled yet (at most one window), every row there."""
    import threading

    from ccpp_cosim.sweep.engine import WINDOW_PER_THREAD

    window = WINDOW_PER_THREAD * sum(client.nthreads().values())
    seen: list[tuple[int, int]] = []
    running = threading.Event()
    running.set()

    def watch() -> None:
        while running.is_set():
            seen.append((client.run_on_scheduler(_tasks_on_scheduler), len(client.futures)))
            time.sleep(0.01)

    watcher = threading.Thread(target=watch)
    watcher.start()
    try:
        spec = make_sweep({"lag.K": [1.0 + k for k in range(40)]}, stop=0.05)
        result = run_sweep(spec, tmp_path, client=client, progress=False)
    finally:
        running.clear()
        watcher.join()
    assert (result.ran, result.failed) == (40, 0)
    table = read_table(result.table)
    np.testing.assert_allclose(table["y_end"], table["lag.K"] * (1 - math.exp(-0.5)), rtol=1e-9)
    assert len(seen) > 5 and max(tasks for tasks, _ in seen) <= 2 * window
    assert max(futures for _, futures in seen) <= window
    assert max(tasks for tasks, _ in seen) >= 1  # the watch saw the sweep's tasks


def test_a_failing_run_is_reported_and_the_others_finish(client: object, tmp_path: Path) -> None:
    spec = make_sweep({"lag.T": [0.1, -0.1, 0.2]}, stop=0.3)
    result = run_sweep(spec, tmp_path, client=client, progress=False)
    assert (result.ran, result.failed) == (3, 1)
    table = read_table(result.table)
    assert list(table["status"]) == ["ok", "error", "ok"]
    assert "T" in table["message"][1] and "-0.1" in table["message"][1]
    assert math.isnan(table["y_end"][1])
    assert table["y_end"][2] == pytest.approx(1 - math.exp(-1.5), rel=1e-9)
    # the failed run's folder is kept (default), the successful ones removed
    kept = sorted(p.name for p in (tmp_path / "runs").iterdir())
    assert kept == [table["run_id"][1]]
    # a rerun skips everything; --retry-failed reruns only the failure
    assert run_sweep(spec, tmp_path, client=client, progress=False).ran == 0
    again = run_sweep(spec, tmp_path, client=client, progress=False, retry_failed=True)
    assert again.ran_ids == [table["run_id"][1]]


def test_a_model_bug_in_one_run_is_a_row_not_a_crash(client: object, tmp_path: Path) -> None:
    system = {"system": {"name": "bug", "step": 0.01, "stop_time": 0.2},
              "components": {"bad": {"model": "support_models:FailingModel"}}}
    spec = parse_sweep({"parameters": {"bad.fail_time": [0.05, 1.0]},
                        "figures": {"y": {"signal": "bad.y", "kind": "final"}}},
                       system=parse_system(system))
    table = read_table(run_sweep(spec, tmp_path, client=client, progress=False).table)
    assert list(table["status"]) == ["error", "ok"]
    assert "deliberate failure" in table["message"][0]
    assert table["y"][1] == pytest.approx(0.2)


def test_a_reset_fmu_instance_runs_bit_identical_to_a_fresh_one(lag_fmu: Path,
                                                                  tmp_path: Path) -> None:
    """A worker's kept instance (fmi2Terminate + fmi2Reset after each run) gives the very
    numbers of a fresh instance, including a parameter the previous run set and this one does
    not (the reset must restore the FMU's own start value, K = 1)."""
    from ccpp_cosim.sweep import workers

    system = parse_system({"system": {"name": "lag", "step": 0.01, "stop_time": 0.5},
                           "components": {"lag": {"fmu": str(lag_fmu), "start": {"u": 1.0}}}})
    figures = parse_sweep({"parameters": {"lag.T": [0.1]},
                           "figures": {"y": {"signal": "lag.y", "kind": "final"}}},
                          system=system).figures
    plain, changed = {"lag.T": 0.1}, {"lag.T": 0.3, "lag.K": 2.5}

    def run(values: dict, name: str, warm: bool) -> dict[str, np.ndarray]:
        row = execute_run(system, values, name, "fmu", figures, str(tmp_path / name), keep="all",
                          warm=warm)
        assert row["status"] == "ok", row["message"]
        return read_results(tmp_path / name / "lag.csv")[0]

    try:
        warm = [run(plain, "warm-1", True), run(changed, "warm-2", True),
                run(plain, "warm-3", True)]
        kept = dict(workers._WARM)
        assert len(kept) == 1 and next(iter(kept.values())).warm  # one instance, reused
        assert workers.warm_components(system) == {"lag": next(iter(kept.values()))}
    finally:
        workers.release_warm_components()
    fresh = [run(plain, "fresh-1", False), run(changed, "fresh-2", False)]
    for reused, new in ((warm[0], fresh[0]), (warm[1], fresh[1]), (warm[2], fresh[0])):
        assert reused.keys() == new.keys()
        for name in new:
            np.testing.assert_array_equal(reused[name], new[name], err_msg=name)
    # and they are the runs asked for: K (1 - exp(-t/T)) sampled at the step ends
    assert fresh[0]["lag.y"][-1] == pytest.approx(1 - math.exp(-5.0), rel=1e-9)
    assert fresh[1]["lag.y"][-1] == pytest.approx(2.5 * (1 - math.exp(-0.5 / 0.3)), rel=1e-9)


#: The default system's per-step kernels, one of each model's and the master's.
STEP_KERNELS = ("ccpp_cosim.bldc.step.bldc_step", "ccpp_cosim.propeller.step_kernel.propeller_step",
                "ccpp_cosim.controller.samples.run_samples",
                "ccpp_cosim.linkage.stepping.linkage_step", "ccpp_cosim.master.finite.all_finite")


def _compiled_kernels() -> dict[str, int]:
    """This process's numba kernels of ccpp_cosim: module.name -> compiled signatures."""
    from numba.core.registry import CPUDispatcher

    return {f"{name}.{attribute}": len(value.signatures)
            for name, module in list(sys.modules.items()) if name.startswith("ccpp_cosim.")
            for attribute, value in list(vars(module).items())
            if isinstance(value, CPUDispatcher)}


def test_a_joining_worker_compiles_the_kernels_before_its_first_run(client: object,
                                                                      tmp_path: Path) -> None:
    """The warm-up plugin of a sweep of the default system runs on a worker that joins the
    cluster: a fresh process that has run nothing has the step kernels compiled (or loaded
    from the cache) before its first run, and that run compiles nothing more."""
    from ccpp_cosim import systems
    from ccpp_cosim.master import load_system
    from ccpp_cosim.sweep import workers

    system = load_system(systems.resolve("ccpp"))
    spec = parse_sweep({"parameters": {"controller.speed_kp": [0.004]},
                        "figures": {"rpm": {"signal": "bldc.speed_rpm", "kind": "final"}}},
                       system=system.with_changes(stop_time=25 * system.step))
    cluster = client.cluster
    name = workers.send_system(client, spec.system, spec.mode, spec.figures)
    present = set(client.nthreads())
    try:
        cluster.scale(len(present) + 1)
        client.wait_for_workers(len(present) + 1, timeout=120)
        (joined,) = set(client.nthreads()) - present
        compiled = client.run(_compiled_kernels, workers=[joined])[joined]
        assert {kernel: compiled.get(kernel, 0) > 0 for kernel in STEP_KERNELS} == dict.fromkeys(
            STEP_KERNELS, True)
        case = spec.runs()[0]
        row = client.submit(workers.run_on_worker, name, case.values, case.run_id, "none",
                            workers=[joined], allow_other_workers=False, pure=False).result()
        assert row["status"] == "ok", row["message"]
        assert row["steps"] == 25
        assert client.run(_compiled_kernels, workers=[joined])[joined] == compiled
    finally:
        workers.withdraw(client, [name])
        cluster.scale(len(present))
        deadline = time.monotonic() + 60
        while len(client.nthreads()) > len(present) and time.monotonic() < deadline:
            time.sleep(0.1)


class CrashingModel(Model):
    """Ends its whole process at ``crash_time`` [s] when ``crash`` is 1, as a segfault would."""

    variables = (real("y", "output", 0.0, "1", "ramp"),
                 real("crash", "parameter", 0.0, "1", "1: end the process"))

    def step(self, t: float, dt: float) -> None:
        if self.crash == 1.0 and t > 0.05:
            os._exit(3)
        self.y = t + dt


def test_a_run_that_kills_its_worker_is_a_row_and_the_others_finish(
        client: object, tmp_path: Path) -> None:
    system = {"system": {"name": "crash", "step": 0.01, "stop_time": 0.2},
              "components": {"c": {"model": "test_sweep_engine:CrashingModel"}}}
    spec = parse_sweep({"parameters": {"c.crash": [0.0, 1.0, 2.0]},
                        "figures": {"y": {"signal": "c.y", "kind": "final"}}},
                       system=parse_system(system))
    result = run_sweep(spec, tmp_path, client=client, progress=False)
    table = read_table(result.table)
    assert list(table["status"]) == ["ok", "error", "ok"]
    assert "task failed on the cluster" in table["message"][1]
    np.testing.assert_allclose(table["y"][[0, 2]], [0.2, 0.2])
    client.wait_for_workers(2, timeout=120)  # the nannies' new workers, for the tests after


def test_resume_runs_only_the_missing_ids(client: object, tmp_path: Path) -> None:
    spec = make_sweep({"lag.K": [1.0, 2.0], "lag.T": [0.1, 0.2]}, stop=0.3)
    first = run_sweep(spec, tmp_path, client=client, progress=False)
    assert first.ran == 4
    before = first.table.read_text(encoding="utf-8").splitlines()
    # keep the header and rows 1 and 3; cut the last kept row in half, as a kill would
    lines = [before[0], before[1], before[3][:len(before[3]) // 2]]
    first.table.write_text("\n".join(lines), encoding="utf-8")
    second = run_sweep(spec, tmp_path, client=client, progress=False)
    ids = [line.split(",")[0] for line in before[1:]]
    assert sorted(second.ran_ids) == sorted([ids[1], ids[2], ids[3]])
    assert second.skipped == 1
    after = second.table.read_text(encoding="utf-8").splitlines()
    assert after[1] == before[1]  # the kept row is untouched
    assert [line.split(",")[:3] for line in after] == [line.split(",")[:3] for line in before]
    # a larger grid reuses the four runs already done
    bigger = make_sweep({"lag.K": [1.0, 2.0, 3.0], "lag.T": [0.1, 0.2]}, stop=0.3)
    third = run_sweep(bigger, tmp_path, client=client, progress=False)
    assert (third.ran, third.skipped) == (2, 4)
    assert all(read_table(third.table)["lag.K"][-2:] == 3.0)


def test_a_table_with_other_figures_is_refused(client: object, tmp_path: Path) -> None:
    run_sweep(make_sweep({"lag.K": [1.0]}, stop=0.1), tmp_path, client=client, progress=False)
    other = parse_sweep({"parameters": {"lag.K": [1.0]},
                         "figures": {"peak": {"signal": "lag.y", "kind": "max"}}},
                        system=parse_system(lag_system(MODEL, 0.1)))
    with pytest.raises(SweepTableError, match="--restart"):
        run_sweep(other, tmp_path, client=client, progress=False)
    restarted = run_sweep(other, tmp_path, client=client, progress=False, restart=True)
    assert restarted.ran == 1


def test_an_existing_scheduler_by_address_runs_the_sweep(client: object, tmp_path: Path) -> None:
    address = client.scheduler.address
    assert address.startswith("tcp://127.0.0.1:")
    client.wait_for_workers(2, timeout=120)  # whole again after a test that crashed a worker
    assert list(client.nthreads().values()) == [1, 1]  # two processes, one thread each
    result = run_sweep(make_sweep({"lag.K": [1.0, 2.0]}, stop=0.2), tmp_path,
                       scheduler=address, progress=False, keep="all")
    table = read_table(result.table)
    np.testing.assert_allclose(table["y_end"], np.array([1.0, 2.0]) * (1 - math.exp(-2.0)),
                               rtol=1e-9)
    for run_id in table["run_id"]:  # keep = "all": each run's own folder with its CSV
        assert (tmp_path / "runs" / run_id / "lag.csv").is_file()


def test_a_missing_scheduler_file_is_refused_naming_it(tmp_path: Path) -> None:
    from ccpp_cosim.sweep.spec import SweepFileError

    missing = tmp_path / "scheduler.json"
    with pytest.raises(SweepFileError, match=f"--scheduler: no scheduler file {missing}"):
        run_sweep(make_sweep({"lag.K": [1.0]}, stop=0.1), tmp_path / "out",
                  scheduler=str(missing), progress=False)
    assert read_table(tmp_path / "out" / "results.csv")["run_id"].tolist() == []


def test_random_sweep_rows_carry_their_samples_and_plot_as_scatter(
        client: object, tmp_path: Path) -> None:
    spec = make_sweep({"lag.K": {"distribution": "uniform", "low": 1.0, "high": 2.0}},
                      head={"method": "random", "samples": 5, "seed": 4}, stop=0.5)
    result = run_sweep(spec, tmp_path, client=client, progress=False)
    table = read_table(result.table)
    np.testing.assert_allclose(table["lag.K"], [c.values["lag.K"] for c in spec.runs()])
    np.testing.assert_allclose(table["y_end"], table["lag.K"] * (1 - math.exp(-5.0)), rtol=1e-9)
    pngs = plot_sweep(spec, result.table, tmp_path)
    assert [p.name for p in pngs] == ["t-scatter.png"] and pngs[0].stat().st_size > 0


def test_heat_map_grid_places_every_run_in_its_cell(client: object, tmp_path: Path) -> None:
    spec = make_sweep({"lag.K": [1.0, 2.0, 4.0], "lag.T": [-0.05, 0.05, 0.1]}, stop=0.5)
    result = run_sweep(spec, tmp_path, client=client, progress=False)
    assert result.failed == 3  # T < 0: a row of failed runs, still on the map's axes
    xs, ys, grid = heat_map_grid(read_table(result.table), "lag.K", "lag.T", "y_end")
    assert list(xs) == [1.0, 2.0, 4.0] and list(ys) == [-0.05, 0.05, 0.1]
    assert np.isnan(grid[0]).all()
    expected = np.outer(1 - np.exp(-0.5 / ys[1:]), xs)
    np.testing.assert_allclose(grid[1:], expected, rtol=1e-9)
    pngs = plot_sweep(spec, result.table, tmp_path)
    assert {p.name for p in pngs} == {f"t-{f}.png" for f in FIGURES}


def test_parquet_twin_has_the_same_rows(client: object, tmp_path: Path) -> None:
    pq = pytest.importorskip("pyarrow.parquet")
    result = run_sweep(make_sweep({"lag.K": [1.0, 2.0]}, stop=0.1), tmp_path, client=client,
                       progress=False)
    assert result.parquet is not None
    parquet = pq.read_table(result.parquet).to_pydict()
    csv = read_table(result.table)
    assert parquet["run_id"] == list(csv["run_id"])
    np.testing.assert_allclose(parquet["y_end"], csv["y_end"])


# --- the command -----------------------------------------------------------------------------

def write_spec(folder: Path, delay: float | None = None) -> Path:
    """A sweep file of the lag-chain system (or of slow runs to interrupt)."""
    folder.mkdir(parents=True, exist_ok=True)
    if delay is None:
        text = ('[sweep]\nname = "cli"\nsystem = "lag-chain"\nstop_time = 0.3\n'
                '[parameters]\n"lag3.K" = [1.0, 2.0]\n"lag1.T" = [0.1, 0.2]\n'
                '[figures]\ny = { signal = "lag3.y", kind = "final" }\n')
    else:
        (folder / "slow.toml").write_text(
            '[system]\nname = "slow"\nstep = 0.01\nstop_time = 1.0\n'
            '[components.clock]\nmodel = "support_models:SlowModel"\n'
            f'parameters = {{ delay = {delay} }}\n', encoding="utf-8")
        # 12 runs: the first two free, the other ten held at the gate (support_models.SlowModel)
        text = ('[sweep]\nname = "slow"\nsystem = "slow.toml"\n'
                '[parameters]\n"clock.held" = { start = -0.1, stop = 1.0, num = 12 }\n'
                '[figures]\ny = { signal = "clock.y", kind = "final" }\n')
    spec = folder / "spec.toml"
    spec.write_text(text, encoding="utf-8")
    return spec


def test_command_runs_resumes_and_plots(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    spec = write_spec(tmp_path)
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "ran 4, skipped 0 already done, failed 0 (of 4)" in printed
    assert (out / "cli-y.png").is_file() and (out / "sweep.json").is_file()
    table = read_table(out / "results.csv")
    # lag-chain: K3 · unit step through three lags; here only the grid's ordering and K3 scaling
    np.testing.assert_allclose(table["y"][2:], 2 * table["y"][:2], rtol=1e-12)
    assert main(["sweep", str(spec), "--out", str(out), "--no-plots"]) == 0
    assert "ran 0, skipped 4 already done" in capsys.readouterr().out
    assert main(["sweep", str(spec), "--dry-run"]) == 0
    assert len(capsys.readouterr().out.splitlines()) == 5


def test_command_names_a_bad_parameter_in_one_line(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture) -> None:
    spec = write_spec(tmp_path)
    spec.write_text(spec.read_text().replace('"lag1.T"', '"lag1.Tau"'), encoding="utf-8")
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out")]) == 1
    error = capsys.readouterr().err.strip()
    assert error.count("\n") == 0 and "lag1 has no variable 'Tau'" in error


def test_an_interrupted_sweep_keeps_its_rows_and_resumes_without_redoing_them(
        tmp_path: Path) -> None:
    # Deterministic wherever the signal lands: the two free runs finish, the ten held ones cannot
    # until the gate file exists, which it does only for the rerun.
    spec = write_spec(tmp_path / "spec", delay=0.004)
    out = tmp_path / "out"
    gate = tmp_path / "gate"
    env = {**os.environ, GATE_VARIABLE: str(gate), "PYTHONPATH": os.pathsep.join(
        [str(TESTS), os.environ.get("PYTHONPATH", "")])}
    command = [sys.executable, "-m", "ccpp_cosim.cli", "sweep", str(spec), "--out", str(out),
               "--workers", "2", "--no-plots", "--no-progress"]
    process = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    table = out / "results.csv"
    deadline = time.monotonic() + 120
    while not (table.is_file() and len(table.read_text().splitlines()) >= 3):
        assert time.monotonic() < deadline and process.poll() is None, "the free runs never ended"
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    done = read_table(table)["run_id"].tolist()
    assert len(done) == 2
    gate.touch()
    rerun = subprocess.run(command, env=env, capture_output=True, text=True, timeout=120)
    assert rerun.returncode == 0, rerun.stderr
    assert f"ran {12 - len(done)}, skipped {len(done)} already done" in rerun.stdout
    final = read_table(table)
    assert len(final["run_id"]) == 12 and set(done) <= set(final["run_id"])
    assert np.all(final["status"] == "ok")
