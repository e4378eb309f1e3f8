"""Pins of the master that kill mutants which survived ``scripts/mutation_run.py master``
(docs/mutation.md)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ccpp_cosim.master import (ConnectionCheckError, Simulation, parse_system, read_results,
                               run_system)
from ccpp_cosim.master.graph import gauss_seidel_order
from ccpp_cosim.master.runner import RunResult
from ccpp_cosim.master.spec import Connection
from test_master_edges import edges_fmus  # noqa: F401  (the native edges FMU, built once per module)


def result(start: float, end: float, wall: float, init: float) -> RunResult:
    return RunResult(system="s", mode="in-process", algorithm="gauss-seidel", csv=Path("s.csv"),
                     steps=10, end_time=end, wall_time=wall, signals=[], start_time=start,
                     init_time=init)


def test_real_time_factors_are_simulated_seconds_per_wall_second() -> None:
    """What run.json and the README quote: (t_end − t_start) / wall time, with and without the
    initialisation; a run that took no measurable time is infinitely fast, not a division error."""
    run = result(start=0.5, end=3.0, wall=4.5, init=1.5)
    assert run.real_time_factor == pytest.approx(2.5 / 4.5, rel=1e-15)
    assert run.stepping_real_time_factor == pytest.approx(2.5 / 3.0, rel=1e-15)
    assert result(0.0, 1.0, 0.0, 0.0).real_time_factor == math.inf
    assert result(0.0, 1.0, 2.0, 2.0).stepping_real_time_factor == math.inf


def gain_system(**sections: object) -> dict:
    data = {"system": {"name": "pins", "step": 0.1, "stop_time": 0.5},
            "components": {"source": {"model": "ccpp_cosim.blocks:StepSource"},
                           "gain": {"model": "ccpp_cosim.blocks:Gain", "parameters": {"k": 2.0}}},
            "connections": [{"from": "source.y", "to": "gain.u"}]}
    data.update(sections)
    return data


def test_a_recorded_input_can_be_plotted_but_a_parameter_cannot() -> None:
    """docs/system-file.md: every plotted signal is a recorded input or output."""
    ok = gain_system(outputs={"signals": ["gain.u", "gain.y"]},
                     plots=[{"title": "t", "panels": [["gain.u", "gain.y"]]}])
    Simulation(parse_system(ok), mode="in-process").close()
    bad = gain_system(outputs={"signals": ["gain.u", "gain.y"]},
                      plots=[{"title": "t", "panels": [["gain.k"]]}])
    with pytest.raises(ConnectionCheckError) as caught:
        Simulation(parse_system(bad), mode="in-process")
    assert any("gain.k is a parameter, not an output" in problem for problem in caught.value.problems)


def test_a_run_reports_its_steps_and_an_initialisation_inside_its_wall_time(tmp_path: Path) -> None:
    result = run_system(parse_system(gain_system()), tmp_path, mode="in-process")
    assert result.status == "ok" and result.steps == 5 and result.end_time == pytest.approx(0.5)
    assert 0.0 <= result.init_time <= result.wall_time
    rows = read_results(result.csv)[0]
    np.testing.assert_allclose(rows["gain.y"], 2.0 * rows["source.y"], rtol=0, atol=0)


def test_gauss_seidel_order_breaks_ties_by_declaration_order() -> None:
    """graph.gauss_seidel_order's rule: each component after the ones feeding it, ties in the
    order the system declares them."""
    feeding = [Connection(("a", "y"), ("b", "u"))]
    assert gauss_seidel_order(["c", "a", "b"], feeding) == ["c", "a", "b"]
    assert gauss_seidel_order(["b", "c", "a"], feeding) == ["c", "a", "b"]


def test_an_event_on_a_missing_variable_names_the_variable() -> None:
    data = gain_system(events=[{"time": 0.2, "set": "gain.gian", "value": 3.0}])
    with pytest.raises(ConnectionCheckError) as caught:
        Simulation(parse_system(data), mode="in-process")
    assert any("event at 0.2 s: gain has no variable 'gian'" in problem
               for problem in caught.value.problems)


def test_an_fmu_ends_a_multirate_run_too(edges_fmus: dict[str, Path], tmp_path: Path) -> None:
    """tests/test_master_edges.py ends a single-rate run from the FMU; with a component at twice
    the base step the master takes its general stepping path, where the request must count too."""
    fmu = str(edges_fmus["variable"])
    data = {"system": {"name": "edges", "step": 0.1, "stop_time": 1.0},
            "components": {"a": {"fmu": fmu, "parameters": {"end_count": 5}},
                           "slow": {"model": "ccpp_cosim.blocks:StepSource", "rate": 2}}}
    result = run_system(parse_system(data), tmp_path)
    assert result.status == "terminated" and result.steps == 5
    assert "a asked to end the run at t = 0.5 s" in result.message
