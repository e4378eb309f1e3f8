"""The master's native stepper (ccpp_cosim/master/stepper.c): consecutive FMUs exchanged and
stepped by one native call per communication step.

The reference is the master's other path, one ctypes call per set, doStep and get
(``CCPP_COSIM_STEPPER=0``): results must be identical bit for bit, faults must name the same FMU
and function at the same time, an FMU that asks to end the run must end it the same way. Beside
that, the closed-form facts of the native test FMUs (echoes, gains, one step of delay per
Jacobi link) are checked on the batched runs themselves.
"""

from __future__ import annotations

import json
import logging
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
from test_master_edges import edges_fmus  # noqa: F401  (the native edges FMU, a fixture)

from ccpp_cosim.master import Simulation, SimulationError, parse_system, read_results
from ccpp_cosim.master import native_step

RPM_PER_RAD_S = 60 / (2 * math.pi)


def _run(data: dict, out: Path, batched: bool, monkeypatch: pytest.MonkeyPatch
         ) -> tuple[Simulation, Path]:
    """Run ``data`` with the stepper (or one call at a time); the simulation and its folder."""
    with monkeypatch.context() as patch:
        patch.setenv(native_step.ENVIRONMENT_SWITCH, "1" if batched else "0")
        simulation = Simulation(parse_system(data), mode="fmu")
        try:
            simulation.run(out, progress=False)
        finally:
            simulation.close()
    return simulation, out


def _both(data: dict, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
          ) -> tuple[Simulation, Simulation]:
    batched, _ = _run(data, tmp_path / "batched", True, monkeypatch)
    single, _ = _run(data, tmp_path / "single", False, monkeypatch)
    assert single.native_batches == []
    name = data["system"]["name"]
    assert ((tmp_path / "batched" / f"{name}.csv").read_bytes()
            == (tmp_path / "single" / f"{name}.csv").read_bytes())
    return batched, single


def _edges_pair(fmu: Path, **sections: object) -> dict:
    """Two edges FMUs, the first's outputs into the second's inputs (a unit conversion
    rad/s -> rpm on the way), and a plain in-process gain between them on the Real path."""
    data = {
        "system": {"name": "pair", "step": 0.1, "stop_time": 1.0},
        "components": {"e1": {"fmu": str(fmu)}, "e2": {"fmu": str(fmu)},
                       "e3": {"fmu": str(fmu)},
                       "gain": {"model": "ccpp_cosim.blocks:Gain", "parameters": {"k": 2.0}}},
        "connections": [{"from": "e1.w", "to": "e2.w_in"}, {"from": "e1.level", "to": "e2.level_in"},
                        {"from": "e1.flag", "to": "e2.flag_in"},
                        {"from": "e1.gear", "to": "e2.gear_in"},
                        {"from": "e2.temp_echo", "to": "gain.u"},
                        {"from": "gain.y", "to": "e3.length_in"},
                        {"from": "e2.level", "to": "e3.level_in"}],
        "events": [{"time": 0.2, "set": "e1.temp_in", "value": 300.0},
                   {"time": 0.3, "set": "e1.level_in", "value": 2},
                   {"time": 0.5, "set": "e1.flag_in", "value": True},
                   {"time": 0.6, "set": "e1.gear_in", "value": 3}],
        "outputs": {"signals": ["e1.w", "e2.w_echo", "e2.level", "e2.flag", "e2.gear",
                                "e2.temp_echo", "gain.y", "e3.level", "e2.count", "e3.count"]},
    }
    data.update(sections)
    return data


def test_batched_steps_give_the_results_of_one_call_at_a_time(
        edges_fmus: dict[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Integer, Enumeration and Boolean signals, events, a unit conversion, and an in-process
    block between two batches (FMU e1 and e2 | gain | e3)."""
    batched, _ = _both(_edges_pair(edges_fmus["variable"]), tmp_path, monkeypatch)
    assert batched.native_batches == [("e1", "e2"), ("e3",)]
    rows = read_results(tmp_path / "batched" / "pair.csv")[0]
    # Gauss-Seidel: e2 takes e1's outputs of the same step, converted to rpm.
    np.testing.assert_allclose(rows["e2.w_echo"], rows["e1.w"] * RPM_PER_RAD_S, rtol=1e-15)
    t = rows["time"]
    np.testing.assert_array_equal(rows["e2.level"], np.where(t > 0.3 + 1e-9, 2, 0))
    np.testing.assert_array_equal(rows["e2.flag"], np.where(t > 0.5 + 1e-9, 1, 0))
    np.testing.assert_array_equal(rows["e2.gear"], np.where(t > 0.6 + 1e-9, 3, 1))
    np.testing.assert_array_equal(rows["e3.level"], rows["e2.level"])
    np.testing.assert_array_equal(rows["gain.y"], 2.0 * rows["e2.temp_echo"])
    np.testing.assert_array_equal(rows["e3.count"], np.round(t / 0.1))


def _counter_chain(fmu: Path, algorithm: str, **parameters: dict) -> dict:
    """Three native counters n1 -> n2 -> n3 (y = gain u), n1's input stepped by events."""
    components = {f"n{k}": {"fmu": str(fmu), "parameters": {"gain": gain,
                                                               **parameters.get(f"n{k}", {})}}
                  for k, gain in ((1, 2.0), (2, 0.5), (3, 3.0))}
    return {"system": {"name": "chain", "step": 0.01, "stop_time": 0.5, "algorithm": algorithm},
            "components": components,
            "connections": [{"from": "n1.y", "to": "n2.u"}, {"from": "n2.y", "to": "n3.u"}],
            "events": [{"time": 0.1 * k, "set": "n1.u", "value": float(k * k)} for k in range(5)],
            "outputs": {"signals": ["n1.y", "n2.y", "n3.y", "n1.count", "n3.count"]}}


def test_jacobi_through_the_stepper_delays_each_link_by_one_step(
        native_fmu: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    jacobi, _ = _both(_counter_chain(native_fmu, "jacobi"), tmp_path / "j", monkeypatch)
    gauss_seidel, _ = _both(_counter_chain(native_fmu, "gauss-seidel"), tmp_path / "gs",
                            monkeypatch)
    assert jacobi.native_batches == gauss_seidel.native_batches == [("n1", "n2", "n3")]
    j = read_results(tmp_path / "j" / "batched" / "chain.csv")[0]
    gs = read_results(tmp_path / "gs" / "batched" / "chain.csv")[0]
    np.testing.assert_array_equal(j["n1.y"], gs["n1.y"])
    np.testing.assert_array_equal(j["n2.y"][1:], gs["n2.y"][:-1])
    np.testing.assert_array_equal(j["n3.y"][2:], gs["n3.y"][:-2])
    # y = gain u, u held over the step: n3.y = 3 * 0.5 * n1.y of the same step (Gauss-Seidel),
    # n1.y = 2 u1 with u1 = k^2 from 0.1 k s.
    np.testing.assert_array_equal(gs["n3.y"], 1.5 * gs["n1.y"])
    np.testing.assert_array_equal(gs["n1.y"][1:], 2.0 * np.floor(gs["time"][:-1] * 10 + 1e-9) ** 2)
    np.testing.assert_array_equal(gs["n3.count"], np.round(gs["time"] / 0.01))


@pytest.mark.parametrize("status, word", [(2, "Discard"), (3, "Error"), (4, "Fatal")])
def test_a_step_failing_mid_batch_names_that_fmu(native_fmu: Path, tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch,
                                                 status: int, word: str) -> None:
    data = _counter_chain(native_fmu, "gauss-seidel",
                          n2={"fail_time": 0.3, "fail_status": status})
    errors = []
    for batched in (True, False):
        with pytest.raises(SimulationError) as caught:
            _run(data, tmp_path / str(batched), batched, monkeypatch)
        errors.append(caught.value)
        rows = read_results(tmp_path / str(batched) / "chain.csv")[0]
        assert rows["time"][-1] == pytest.approx(0.3) and len(rows["time"]) == 31
    assert str(errors[0]) == str(errors[1])
    assert errors[0].component == "n2" and errors[0].time == pytest.approx(0.3)
    assert f"doStep returned {word}" in str(errors[0]) and "failing on purpose" in str(errors[0])


def _gear_as_integer(fmu: Path, out: Path) -> Path:
    """The edges FMU with its enumeration input ``gear_in`` described as a plain Integer (the
    library still refuses a gear outside 1..3, with fmi2Error and a message)."""
    with zipfile.ZipFile(fmu) as archive:
        files = {name: archive.read(name) for name in archive.namelist()}
    text = files["modelDescription.xml"].decode()
    loose = text.replace('<Enumeration declaredType="Gear" start="1"/></ScalarVariable>\n'
                         '    <ScalarVariable name="gear" ',
                         '<Integer start="1"/></ScalarVariable>\n'
                         '    <ScalarVariable name="gear" ')
    assert loose != text
    files["modelDescription.xml"] = loose.encode()
    with zipfile.ZipFile(out, "w") as archive:
        for name, content in files.items():
            archive.writestr(name, content)
    return out


def test_a_set_failing_mid_batch_names_that_fmu_and_function(
        edges_fmus: dict[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """e1 echoes an Integer 7 into e2's gear input, whose gears are 1..3: e2's fmi2SetInteger
    refuses it within the batch, after e1 has stepped."""
    data = _edges_pair(edges_fmus["variable"])
    data["components"]["e2"]["fmu"] = str(_gear_as_integer(edges_fmus["variable"],
                                                           tmp_path / "loose.fmu"))
    data["connections"] = [c for c in data["connections"] if c["to"] != "e2.gear_in"]
    data["connections"].append({"from": "e1.level", "to": "e2.gear_in"})
    data["connections"] = [c for c in data["connections"] if c["to"] != "e2.level_in"]
    data["components"]["e1"]["start"] = {"level_in": 1}  # a valid gear until the event
    data["events"] = [{"time": 0.3, "set": "e1.level_in", "value": 7}]
    errors = []
    for batched in (True, False):
        with pytest.raises(SimulationError) as caught:
            _run(data, tmp_path / str(batched), batched, monkeypatch)
        errors.append(caught.value)
        record = json.loads((tmp_path / str(batched) / "run.json").read_text())
        assert record["status"] == "error" and record["message"] == str(caught.value)
    assert str(errors[0]) == str(errors[1])
    assert errors[0].component == "e2" and errors[0].time == pytest.approx(0.3)
    assert "fmi2SetInteger returned Error" in str(errors[0])
    assert "gear out of range" in str(errors[0])
    assert ((tmp_path / "True" / "pair.csv").read_bytes()
            == (tmp_path / "False" / "pair.csv").read_bytes())


def test_an_fmu_asking_to_end_mid_batch_ends_the_run_after_the_others_finish_the_step(
        edges_fmus: dict[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    data = _edges_pair(edges_fmus["variable"])
    data["components"]["e2"]["parameters"] = {"end_count": 4}
    batched, _ = _both(data, tmp_path, monkeypatch)
    assert batched.native_batches == [("e1", "e2"), ("e3",)]
    records = [json.loads((tmp_path / name / "run.json").read_text())
               for name in ("batched", "single")]
    assert records[0]["status"] == records[1]["status"] == "terminated"
    assert records[0]["message"] == records[1]["message"]
    assert records[0]["message"].startswith("e2 asked to end the run at t = 0.4 s")
    rows = read_results(tmp_path / "batched" / "pair.csv")[0]
    # The step e2 ended in was completed by every FMU, e3 (after e2 in the order) included.
    assert rows["time"][-1] == pytest.approx(0.4)
    assert rows["e2.count"][-1] == rows["e3.count"][-1] == 4


@pytest.fixture
def no_compiler(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """A machine without a C compiler, and no stepper compiled before."""
    monkeypatch.setattr(native_step, "stepper_cache_root", lambda: tmp_path / "stepper-cache")
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    native_step.forget_stepper()
    yield
    native_step.forget_stepper()


def test_without_a_compiler_the_master_says_so_once_and_steps_one_call_at_a_time(
        native_fmu: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        caplog: pytest.LogCaptureFixture, no_compiler: None) -> None:
    data = _counter_chain(native_fmu, "gauss-seidel")
    with caplog.at_level(logging.WARNING):
        first, _ = _run(data, tmp_path / "first", True, monkeypatch)
        second, _ = _run(data, tmp_path / "second", True, monkeypatch)
    assert first.native_batches == second.native_batches == []
    said = [r.getMessage() for r in caplog.records if "native stepper" in r.getMessage()]
    assert len(said) == 1 and "same results, slower" in said[0] and "\n" not in said[0]
    assert not (tmp_path / "stepper-cache").exists() or not any(
        (tmp_path / "stepper-cache").glob("*.so"))
    native_step.forget_stepper()
    monkeypatch.delenv("CC")  # a compiler again: the stepper is compiled into the empty cache
    with_stepper, _ = _run(data, tmp_path / "with", True, monkeypatch)
    assert with_stepper.native_batches == [("n1", "n2", "n3")]
    assert len(list((tmp_path / "stepper-cache").glob("stepper-*.so"))) == 1
    assert ((tmp_path / "first" / "chain.csv").read_bytes()
            == (tmp_path / "with" / "chain.csv").read_bytes())


# Recording by the stepper: the batch that ends the common step fills each row of the results'
# block itself (decimation 1, no String recorded); the rows written from Python are the initial
# and the last (or the one an end request or an interrupt leaves).

@pytest.fixture
def python_rows(monkeypatch: pytest.MonkeyPatch) -> list[float]:
    """The times [s] of the rows that ResultWriter.write is called for (from Python)."""
    from ccpp_cosim.master import results

    written: list[float] = []
    for name in ("write", "_write_one"):
        original = getattr(results.ResultWriter, name)

        def counting(self, time: float, original=original) -> None:
            written.append(time)
            original(self, time)
        monkeypatch.setattr(results.ResultWriter, name, counting)
    return written


def test_rows_the_stepper_records_across_blocks_are_those_of_python(
        native_fmu: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        python_rows: list[float]) -> None:
    """20 000 steps: past a block of 16 384 rows and many flush checks of 64 rows."""
    data = _counter_chain(native_fmu, "gauss-seidel")
    data["system"].update(step=0.001, stop_time=20.0)
    _run(data, tmp_path / "batched", True, monkeypatch)
    assert python_rows == [0.0, 20.0]
    python_rows.clear()
    _run(data, tmp_path / "single", False, monkeypatch)
    assert len(python_rows) == 20_001
    assert ((tmp_path / "batched" / "chain.csv").read_bytes()
            == (tmp_path / "single" / "chain.csv").read_bytes())
    rows = read_results(tmp_path / "batched" / "chain.csv")[0]
    k = np.arange(20_001)
    np.testing.assert_array_equal(np.round(rows["time"] / 0.001), k)
    np.testing.assert_array_equal(rows["n3.count"], k)  # the steps each FMU took
    np.testing.assert_array_equal(rows["n3.y"], 1.5 * rows["n1.y"])


def test_a_non_finite_output_stops_a_recorded_run_at_the_last_finite_row(
        native_fmu: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        python_rows: list[float]) -> None:
    """n3's output turns NaN in the step from 0.3 s: the stepper has recorded that step's row
    when the master's finite check finds it, and takes it back (the Python path never writes
    it)."""
    data = _counter_chain(native_fmu, "gauss-seidel", n3={"fail_time": 0.3, "fail_status": 5})
    errors = []
    for batched in (True, False):
        with pytest.raises(SimulationError) as caught:
            _run(data, tmp_path / str(batched), batched, monkeypatch)
        errors.append(str(caught.value))
        record = json.loads((tmp_path / str(batched) / "run.json").read_text())
        assert record["status"] == "error" and record["steps"] == 30
    assert python_rows[0] == 0.0 and len(python_rows) == 1 + 31  # only the initial row batched
    assert errors[0] == errors[1] and "n3" in errors[0]
    assert ((tmp_path / "True" / "chain.csv").read_bytes()
            == (tmp_path / "False" / "chain.csv").read_bytes())
    rows = read_results(tmp_path / "True" / "chain.csv")[0]
    np.testing.assert_array_equal(np.round(rows["time"] / 0.01), np.arange(31))
    assert np.isfinite(rows["n3.y"]).all()


@pytest.mark.parametrize("fraction", [1.0, 0.5])
def test_the_recording_fmu_ending_the_run_keeps_the_rows_of_completed_steps(
        edges_fmus: dict[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        python_rows: list[float], fraction: float) -> None:
    """One batch (e1, e2) records; e2 asks to end the run in its 4th step, having done all of it
    (its row is on disk) or half (the last row is that of the step before)."""
    data = _edges_pair(edges_fmus["variable"])
    del data["components"]["gain"], data["components"]["e3"]
    data["connections"] = [c for c in data["connections"]
                           if c["from"].startswith("e1") and c["to"].startswith("e2")]
    data["outputs"]["signals"] = ["e1.w", "e2.w_echo", "e2.level", "e2.flag", "e2.gear",
                                  "e2.count"]
    data["components"]["e2"]["parameters"] = {"end_count": 4, "end_fraction": fraction}
    batched, _ = _both(data, tmp_path, monkeypatch)
    assert batched.native_batches == [("e1", "e2")]
    record = json.loads((tmp_path / "batched" / "run.json").read_text())
    assert record["status"] == "terminated"
    rows = read_results(tmp_path / "batched" / "pair.csv")[0]
    last = 4 if fraction == 1.0 else 3
    np.testing.assert_array_equal(np.round(rows["time"] / 0.1), np.arange(last + 1))
    np.testing.assert_array_equal(rows["e2.count"], np.arange(last + 1))
    assert python_rows[0] == 0.0


def test_an_interrupt_mid_block_keeps_the_rows_the_stepper_recorded(
        native_fmu: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """SIGINT by pid at t = 2.345 s of a 10 s run in 1 ms steps, in a block (rows 0..2345 on
    disk, the interrupted step's included), the same as one call at a time."""
    import os
    import signal

    from ccpp_cosim.master import SimulationInterrupted

    data = _counter_chain(native_fmu, "gauss-seidel")
    data["system"].update(step=0.001, stop_time=10.0)

    def interrupt_at(time: float) -> None:
        if abs(time - 2.345) < 1e-9:
            os.kill(os.getpid(), signal.SIGINT)

    for batched in (True, False):
        with monkeypatch.context() as patch:
            patch.setenv(native_step.ENVIRONMENT_SWITCH, "1" if batched else "0")
            simulation = Simulation(parse_system(data), mode="fmu")
            with pytest.raises(SimulationInterrupted):
                simulation.run(tmp_path / str(batched), progress=False, on_step=interrupt_at)
        record = json.loads((tmp_path / str(batched) / "run.json").read_text())
        assert record["status"] == "interrupted" and record["steps"] == 2345
    assert ((tmp_path / "True" / "chain.csv").read_bytes()
            == (tmp_path / "False" / "chain.csv").read_bytes())
    rows = read_results(tmp_path / "True" / "chain.csv")[0]
    np.testing.assert_array_equal(rows["n3.count"], np.arange(2346))


def test_a_recorded_string_or_decimation_leaves_the_rows_to_python(
        edges_fmus: dict[str, Path], native_fmu: Path, tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch, python_rows: list[float]) -> None:
    strings = _edges_pair(edges_fmus["variable"])
    strings["outputs"]["signals"].append("e3.text")
    _both(strings, tmp_path / "strings", monkeypatch)
    assert len(python_rows) == 2 * 11
    python_rows.clear()
    decimated = _counter_chain(native_fmu, "gauss-seidel")
    decimated["outputs"]["decimation"] = 7
    _both(decimated, tmp_path / "decimated", monkeypatch)
    rows = read_results(tmp_path / "decimated" / "batched" / "chain.csv")[0]
    np.testing.assert_array_equal(np.round(rows["time"] / 0.01), [0, 7, 14, 21, 28, 35, 42, 49, 50])
    assert len(python_rows) == 2 * 9
