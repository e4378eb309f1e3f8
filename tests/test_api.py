"""ccpp_cosim.api: load, change values, run, read results — against a first-order lag's closed
form, the master run directly, and bad input as one-line messages."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from ccpp_cosim import api
from ccpp_cosim.master import parse_system, read_results, run_system
from ccpp_cosim.master.errors import SystemFileError

LAG = {"system": {"name": "lag", "step": 1e-3, "stop_time": 0.5},
       "components": {"source": {"model": "ccpp_cosim.blocks:StepSource",
                                 "parameters": {"final": 1.0, "t_step": 0.0}},
                      "lag": {"model": "ccpp_cosim.blocks:FirstOrderLag",
                              "parameters": {"T": 0.1, "K": 1.0}}},
       "connections": [{"from": "source.y", "to": "lag.u"}],
       "events": [{"time": 0.25, "set": "source.final", "value": 1.0}]}


def test_run_with_values_gives_the_closed_form_lag_response() -> None:
    results = api.run(parse_system(LAG), {"lag.T": 0.05, "lag.K": 3.0, "system.stop_time": 0.2})
    t, y = results.time, results["lag.y"]
    assert t[-1] == pytest.approx(0.2)
    # the step source holds 1 over each step; the lag is exact for a held input
    np.testing.assert_allclose(y, 3.0 * (1.0 - np.exp(-t / 0.05)), rtol=1e-9, atol=1e-12)
    assert results.unit("lag.y") == "1" and results.signals == ["source.y", "lag.y"]
    assert results.figure("settling_time", "lag.y", target=3.0) == pytest.approx(
        0.05 * math.log(50), rel=1e-3)
    assert results.figure("final", "lag.y") == pytest.approx(3 * (1 - math.exp(-4)), rel=1e-9)
    assert results.record.status == "ok" and results.folder is None


def test_event_values_are_set_by_name_at_their_time() -> None:
    results = api.run(parse_system(LAG), {"source.final@0.25": 2.0})
    t, y = results.time, results["lag.y"]
    late = t >= 0.3
    expected = 2.0 + (1 - math.exp(-2.5) - 2.0) * np.exp(-(t[late] - 0.25) / 0.1)
    np.testing.assert_allclose(y[late], expected, rtol=1e-9)


def test_api_run_equals_the_master_run_and_writes_where_asked(tmp_path: Path) -> None:
    spec = parse_system(LAG)
    direct, _ = read_results(run_system(spec, tmp_path / "direct", mode="in-process").csv)
    results = api.run(spec, out=tmp_path / "api")
    np.testing.assert_array_equal(results["lag.y"], direct["lag.y"])
    assert results.folder == tmp_path / "api" and (tmp_path / "api" / "run.json").is_file()


def test_built_in_system_by_name_and_the_dataframe() -> None:
    import pandas   # in the test extra
    results = api.run("open-water", {"rig.advance_ratio": 0.3})
    frame = results.to_dataframe()
    assert isinstance(frame, pandas.DataFrame)
    assert frame.index.name == "time" and frame.attrs["units"]["propeller.thrust_mean"] == "N"
    np.testing.assert_array_equal(frame["rig.KT"].to_numpy(), results["rig.KT"])


def test_dataframe_without_pandas_says_so(monkeypatch: pytest.MonkeyPatch) -> None:
    results = api.run(parse_system(LAG), {"system.stop_time": 0.01})
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match="needs pandas"):
        results.to_dataframe()


@pytest.mark.parametrize("values, words", [
    ({"nosuch.T": 1.0}, "nosuch.T"),
    ({"lagT": 1.0}, "lagT"),
    ({"source.final@0.7": 1.0}, "no such event"),
    ({"lag.T": -1.0}, "T"),
    ({"lag.nothing": 1.0}, "nothing"),
])
def test_bad_values_are_one_line_messages(values: dict, words: str) -> None:
    with pytest.raises(Exception) as caught:
        api.run(parse_system(LAG), values)
    message = str(caught.value)
    assert words in message and "\n" not in message.strip()


def test_unknown_signal_and_figure_name_what_is_there() -> None:
    results = api.run(parse_system(LAG), {"system.stop_time": 0.01})
    with pytest.raises(KeyError, match="recorded: source.y, lag.y"):
        results["lag.z"]
    with pytest.raises(ValueError, match="kind 'average' is not one of"):
        results.figure("average", "lag.y")
    with pytest.raises(SystemFileError, match="no such system"):
        api.load("no-such-system")
