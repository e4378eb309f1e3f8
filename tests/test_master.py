"""The master against closed forms and co-simulation theory, and every fault path."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ccpp_cosim.master import (ConnectionCheckError, Simulation, SimulationError, SystemFileError,
                               load_system, parse_system, read_results, run_system)

from conftest import LAG_WRAPPER, TESTS

T1, T2, T3, K3 = 0.1, 0.05, 0.2, 2.0


def lag_chain(fmu: str, step: float = 1e-3, stop: float = 1.0, algorithm: str = "gauss-seidel",
              **extra: object) -> dict:
    return {
        "system": {"name": "chain", "step": step, "stop_time": stop, "algorithm": algorithm},
        "components": {
            "source": {"model": "ccpp_cosim.blocks:StepSource", "parameters": {"final": 1.0}},
            "lag1": {"fmu": fmu, "parameters": {"T": T1}},
            "lag2": {"fmu": fmu, "parameters": {"T": T2}},
            "lag3": {"fmu": fmu, "parameters": {"T": T3, "K": K3}},
        },
        "connections": [{"from": "source.y", "to": "lag1.u"}, {"from": "lag1.y", "to": "lag2.u"},
                        {"from": "lag2.y", "to": "lag3.u"}],
        **extra,
    }


def cascade_step_response(t: np.ndarray) -> np.ndarray:
    """Closed-form unit-step response of K3 / ((T1 s + 1)(T2 s + 1)(T3 s + 1))."""
    taus = (T1, T2, T3)
    response = np.ones_like(t)
    for i, ti in enumerate(taus):
        others = [tj for j, tj in enumerate(taus) if j != i]
        response -= ti ** 2 / ((ti - others[0]) * (ti - others[1])) * np.exp(-t / ti)
    return K3 * response


def run(data: dict, tmp_path: Path, mode: str = "fmu", name: str = "run") -> dict[str, np.ndarray]:
    result = run_system(parse_system(data), tmp_path / name, mode=mode)
    return read_results(result.csv)[0]


def test_three_fmu_chain_matches_closed_form_and_converges_first_order(tmp_path: Path) -> None:
    fine = run(lag_chain(str(LAG_WRAPPER)), tmp_path, "fmu", "fine")
    exact = cascade_step_response(fine["time"])
    error_fine = np.max(np.abs(fine["lag3.y"] - exact))
    assert error_fine < 5e-3
    coarse = run(lag_chain(str(LAG_WRAPPER), step=2e-3), tmp_path, "in-process", "coarse")
    error_coarse = np.max(np.abs(coarse["lag3.y"] - cascade_step_response(coarse["time"])))
    # Zero-order hold between components: the coupling error is first order in the step.
    assert 1.7 < error_coarse / error_fine < 2.3
    assert fine["lag3.y"][-1] == pytest.approx(exact[-1], abs=2e-3)


def test_jacobi_delays_each_link_by_one_step_against_gauss_seidel(tmp_path: Path) -> None:
    gs = run(lag_chain(str(LAG_WRAPPER), stop=0.3), tmp_path, "in-process", "gs")
    jacobi = run(lag_chain(str(LAG_WRAPPER), stop=0.3, algorithm="jacobi"), tmp_path,
                 "in-process", "jacobi")
    # The source is constant from t = 0, so lag1 is the same; lag2 sees lag1 one step late,
    # lag3 two steps late.
    np.testing.assert_allclose(jacobi["lag1.y"], gs["lag1.y"], rtol=0, atol=1e-15)
    np.testing.assert_allclose(jacobi["lag2.y"][1:], gs["lag2.y"][:-1], rtol=0, atol=1e-15)
    np.testing.assert_allclose(jacobi["lag3.y"][2:], gs["lag3.y"][:-2], rtol=0, atol=1e-15)
    assert np.max(np.abs(jacobi["lag3.y"] - gs["lag3.y"])) > 1e-3


def test_gauss_seidel_follows_the_connections_not_the_declaration_order(tmp_path: Path) -> None:
    # The chain declared downstream first: Gauss–Seidel must still step source, lag1, lag2, lag3
    # (each sees its upstream's value of the same step), not lag3 first (a Jacobi-like delay).
    ordered = lag_chain(str(LAG_WRAPPER), stop=0.3)
    reversed_chain = {**ordered, "components": dict(reversed(list(ordered["components"].items()))),
                      "connections": list(reversed(ordered["connections"]))}
    assert list(reversed_chain["components"]) == ["lag3", "lag2", "lag1", "source"]
    gs = run(ordered, tmp_path, "in-process", "ordered")
    for mode in ("in-process", "fmu"):
        backwards = run(reversed_chain, tmp_path, mode, f"reversed-{mode}")
        for name in ("lag1.y", "lag2.y", "lag3.y"):
            np.testing.assert_allclose(backwards[name], gs[name], rtol=0, atol=1e-15)


def test_fmu_mode_equals_in_process_mode(tmp_path: Path) -> None:
    fmu = run(lag_chain(str(LAG_WRAPPER), stop=0.5), tmp_path, "fmu", "fmu")
    inproc = run(lag_chain(str(LAG_WRAPPER), stop=0.5), tmp_path, "in-process", "inproc")
    assert fmu.keys() == inproc.keys()
    for name in fmu:
        np.testing.assert_allclose(fmu[name], inproc[name], rtol=0, atol=1e-12)


def test_component_at_a_multiple_of_the_base_step(tmp_path: Path) -> None:
    data = lag_chain(str(LAG_WRAPPER), stop=0.2)
    data["components"]["lag1"]["rate"] = 4
    multi = run(data, tmp_path, "in-process", "multi")
    single = run({"system": {"name": "one", "step": 4e-3, "stop_time": 0.2},
                  "components": {"lag": {"fmu": str(LAG_WRAPPER), "parameters": {"T": T1, "u": 1.0}}}},
                 tmp_path, "in-process", "single")
    # The rate-4 lag holds its output between its own steps and matches a lag stepped at 4 h.
    np.testing.assert_allclose(multi["lag1.y"][::4], single["lag.y"], rtol=0, atol=1e-14)
    np.testing.assert_array_equal(multi["lag1.y"][1:4], multi["lag1.y"][0])


def test_native_c_fmu_beside_python_fmus_with_integer_boolean_string(tmp_path: Path,
                                                                   native_fmu: Path) -> None:
    data = {
        "system": {"name": "mixed", "step": 0.01, "stop_time": 1.0},
        "components": {
            "lag": {"fmu": str(LAG_WRAPPER), "parameters": {"T": 0.1, "u": 1.0}},
            "native": {"fmu": str(native_fmu), "parameters": {"gain": 3.0, "label": "rig A"}},
        },
        "connections": [{"from": "lag.y", "to": "native.u"}],
        "events": [{"time": 0.5, "set": "native.offset", "value": 100},
                   {"time": 0.7, "set": "native.gain", "value": -1.0}],
        "outputs": {"signals": ["lag.y", "native.y", "native.count", "native.positive"]},
    }
    out = run(data, tmp_path, "fmu")
    t = out["time"]
    steps = np.round(t / 0.01)
    # y = gain * u with u the lag's output at the start of the step (Gauss-Seidel: lag first).
    lag_exact = 1 - np.exp(-t / 0.1)
    np.testing.assert_allclose(out["lag.y"], lag_exact, atol=1e-12)
    gain = np.where(t > 0.7 + 1e-9, -1.0, 3.0)
    np.testing.assert_allclose(out["native.y"][1:], (gain * lag_exact)[1:], atol=1e-12)
    np.testing.assert_array_equal(out["native.count"], steps + np.where(t > 0.5 + 1e-9, 100, 0))
    assert out["native.positive"][0] == 0 and np.all(out["native.positive"][1:] == 1)


@pytest.mark.parametrize("status, word", [(2, "Discard"), (3, "Error"), (4, "Fatal")])
def test_fmu_status_stops_the_run_with_rows_on_disk(tmp_path: Path, native_fmu: Path,
                                                   status: int, word: str) -> None:
    data = {"system": {"name": "fail", "step": 0.01, "stop_time": 1.0},
            "components": {"native": {"fmu": str(native_fmu),
                                      "parameters": {"fail_time": 0.3, "fail_status": status}}}}
    with pytest.raises(SimulationError) as caught:
        run_system(parse_system(data), tmp_path)
    error = caught.value
    assert error.component == "native" and error.time == pytest.approx(0.3)
    assert word in str(error) and "failing on purpose" in str(error)
    rows = read_results(tmp_path / "fail.csv")[0]
    assert rows["time"][-1] == pytest.approx(0.3) and len(rows["time"]) == 31


def test_nan_output_names_component_variable_and_time(tmp_path: Path, native_fmu: Path) -> None:
    data = {"system": {"name": "nan", "step": 0.01, "stop_time": 1.0},
            "components": {"native": {"fmu": str(native_fmu),
                                      "parameters": {"fail_time": 0.2, "fail_status": 5}}}}
    with pytest.raises(SimulationError) as caught:
        run_system(parse_system(data), tmp_path)
    assert (caught.value.component, caught.value.variable) == ("native", "y")
    assert caught.value.time == pytest.approx(0.21)
    assert read_results(tmp_path / "nan.csv")[0]["time"][-1] == pytest.approx(0.2)


def test_bad_input_to_python_fmu_is_discard_with_its_message(tmp_path: Path) -> None:
    data = {"system": {"name": "badin", "step": 0.01, "stop_time": 1.0},
            "components": {"lag": {"fmu": str(LAG_WRAPPER)}},
            "events": [{"time": 0.1, "set": "lag.u", "value": math.nan}]}
    with pytest.raises(SimulationError) as caught:
        run_system(parse_system(data), tmp_path)
    message = str(caught.value)
    assert caught.value.component == "lag" and caught.value.time == pytest.approx(0.1)
    assert "Discard" in message and "u = nan is not finite" in message


def test_bad_parameter_refused_at_initialisation(tmp_path: Path) -> None:
    data = {"system": {"name": "badpar", "step": 0.01, "stop_time": 1.0},
            "components": {"lag": {"fmu": str(LAG_WRAPPER), "parameters": {"T": -1.0}}}}
    for mode in ("fmu", "in-process"):
        with pytest.raises(SimulationError, match=r"T = -1.0 must be positive"):
            run_system(parse_system(data), tmp_path / mode, mode=mode)


def test_in_process_exception_stops_the_run(tmp_path: Path) -> None:
    sys.path.insert(0, str(TESTS))
    data = {"system": {"name": "raise", "step": 0.01, "stop_time": 1.0},
            "components": {"bad": {"model": "support_models:FailingModel"}}}
    with pytest.raises(SimulationError, match=r"bad at t = 0.05 s: .*RuntimeError.*deliberate"):
        run_system(parse_system(data), tmp_path)
    assert read_results(tmp_path / "raise.csv")[0]["time"][-1] == pytest.approx(0.05)


def test_connection_check_says_exactly_what_is_wrong(native_fmu: Path) -> None:
    sys.path.insert(0, str(TESTS))
    data = {"system": {"name": "wrong", "step": 0.01, "stop_time": 1.0},
            "components": {"lag": {"fmu": str(LAG_WRAPPER)}, "native": {"fmu": str(native_fmu)},
                           "sink": {"model": "support_models:CurrentSink"}},
            "connections": [{"from": "lag.z", "to": "native.u"},
                            {"from": "lag.u", "to": "native.u"},
                            {"from": "native.count", "to": "lag.u"},
                            {"from": "native.y", "to": "sink.i"},
                            {"from": "lag.y", "to": "sink.q"}]}
    with pytest.raises(ConnectionCheckError) as caught:
        Simulation(parse_system(data), mode="fmu")
    problems = caught.value.problems
    assert "lag.z -> native.u: lag has no variable 'z'" in problems
    assert "lag.u -> native.u: lag.u is an input, not an output" in problems
    assert "native.count -> lag.u: type Integer does not match Real" in problems
    assert "native.y -> sink.i: unit V does not match A" in problems
    assert "lag.y -> sink.q: sink.q is an output, not an input" in problems


@pytest.mark.parametrize("text, item", [
    ("[system]\nstep = 0.1\n", "system.stop_time"),
    ("[system]\nstep = -1\nstop_time = 1\n", "system.step"),
    ("[system]\nstep = 0.1\nstop_time = 1\n[components.a]\nmodle = 'x:y'\n", "components.a.modle"),
    ("[system]\nstep = 0.1\nstop_time = 1\n[components.a]\nmodel = 'x:y'\n"
     "[[connections]]\nfrom = 'a.y'\nto = 'b.u'\n", "connections[0].to"),
    ("[system\n", "syntax"),
])
def test_bad_system_file_names_file_and_item(tmp_path: Path, text: str, item: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(SystemFileError) as caught:
        load_system(path)
    assert caught.value.item == item and str(path) in str(caught.value)


def _cli(*args: str, **kwargs: object) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(TESTS)}
    return subprocess.run([sys.executable, "-m", "ccpp_cosim.cli", *args], capture_output=True,
                          text=True, env=env, timeout=120, **kwargs)


def test_cli_bad_system_is_one_line_without_traceback(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("[system]\nstep = 0.1\nstop_time = 1\n[components.a]\nmodel = 'nomodule:X'\n")
    done = _cli("run", str(path), "--out", str(tmp_path / "out"))
    assert done.returncode == 1
    assert "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and "components.a.model" in lines[0]


def test_cli_fault_exits_non_zero_with_message(tmp_path: Path, native_fmu: Path) -> None:
    path = tmp_path / "fail.toml"
    path.write_text(f"[system]\nname='fail'\nstep = 0.01\nstop_time = 1\n"
                    f"[components.native]\nfmu = '{native_fmu}'\n"
                    f"parameters = {{ fail_time = 0.5, fail_status = 3 }}\n")
    done = _cli("run", str(path), "--out", str(tmp_path / "out"), "--no-plots")
    assert done.returncode == 1
    assert "native at t = 0.5 s" in done.stderr and "Traceback" not in done.stderr
    assert read_results(tmp_path / "out" / "fail.csv")[0]["time"][-1] == pytest.approx(0.5)


def test_ctrl_c_ends_cleanly_with_rows_on_disk(tmp_path: Path) -> None:
    path = tmp_path / "slow.toml"
    path.write_text("[system]\nname='slow'\nstep = 0.001\nstop_time = 100\n"
                    "[components.slow]\nmodel = 'support_models:SlowModel'\n")
    env = {**os.environ, "PYTHONPATH": str(TESTS)}
    process = subprocess.Popen([sys.executable, "-m", "ccpp_cosim.cli", "run", str(path), "--out",
                                str(tmp_path / "out"), "--no-plots"], env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    csv = tmp_path / "out" / "slow.csv"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (csv.exists() and csv.stat().st_size > 2000):
        time.sleep(0.1)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130
    assert "interrupted" in stderr and "Traceback" not in stderr
    rows = read_results(csv)[0]
    assert len(rows["time"]) > 20
    np.testing.assert_allclose(rows["slow.y"], rows["time"], atol=1e-12)


def test_results_header_carries_units_and_decimation(tmp_path: Path) -> None:
    data = lag_chain(str(LAG_WRAPPER), stop=0.1, outputs={"signals": ["lag3.y"], "decimation": 10})
    result = run_system(parse_system(data), tmp_path, mode="in-process")
    header = result.csv.read_text().splitlines()[0]
    assert header == "time [s],lag3.y"
    times = read_results(result.csv)[0]["time"]
    np.testing.assert_allclose(times, np.linspace(0, 0.1, 11), atol=1e-12)


def test_built_in_system_runs_by_name(tmp_path: Path) -> None:
    from ccpp_cosim import systems

    spec = load_system(systems.resolve("lag-chain"))
    result = run_system(spec, tmp_path)
    assert result.status == "ok" and result.steps == round(spec.stop_time / spec.step)
