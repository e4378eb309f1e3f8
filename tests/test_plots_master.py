"""Run plots (ccpp_cosim.master.plot) and the full-rate output window ([outputs] full_rate):
units on every line and axis, angles in degrees, event times marked, default panels by unit,
and every step written inside the window whatever the decimation (against the closed-form
response of a first-order lag and an undecimated run)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ccpp_cosim.master import parse_system, read_results, run_system
from ccpp_cosim.master.errors import SystemFileError
from ccpp_cosim.master.plot import default_panels, plot_spec, shown, signals_figure
from ccpp_cosim.master.spec import Event, PlotSpec


def _lag_system(**outputs: object) -> dict:
    return {"system": {"name": "lag", "step": 1e-3, "stop_time": 0.5},
            "components": {
                "source": {"model": "ccpp_cosim.blocks:StepSource",
                           "parameters": {"final": 1.0, "t_step": 0.1}},
                "lag": {"model": "ccpp_cosim.blocks:FirstOrderLag", "parameters": {"T": 0.05}}},
            "connections": [{"from": "source.y", "to": "lag.u"}],
            "events": [{"time": 0.3, "set": "source.final", "value": 2.0}],
            "outputs": {"signals": ["source.y", "lag.y"], **outputs}}


def test_full_rate_window_writes_every_step_inside_and_decimates_outside(tmp_path: Path) -> None:
    system = parse_system(_lag_system(decimation=50, full_rate=[0.1, 0.12]))
    columns, _ = read_results(run_system(system, tmp_path / "w", mode="in-process").csv)
    time = columns["time"]
    inside = (time >= 0.1 - 1e-12) & (time <= 0.12 + 1e-12)
    assert inside.sum() == 21                              # 0.100, 0.101, …, 0.120
    np.testing.assert_allclose(np.diff(time[inside]), 1e-3, rtol=1e-9)
    decimated = [0.0] + [0.05 * k for k in range(1, 11) if not 0.1 <= 0.05 * k <= 0.12 + 1e-12]
    np.testing.assert_allclose(time[~inside], decimated, atol=1e-12)
    # the window's samples are the run's own: the lag's closed form after the step at 0.1 s
    # (the source's new value is seen from the step that ends after it)
    full, _ = read_results(run_system(parse_system(_lag_system()), tmp_path / "all",
                                      mode="in-process").csv)
    keep = np.isin(np.round(full["time"], 9), np.round(time, 9))
    np.testing.assert_array_equal(full["lag.y"][keep], columns["lag.y"])
    t = time[inside]
    expected = 1.0 - np.exp(-(t - 0.1) / 0.05)
    np.testing.assert_allclose(columns["lag.y"][inside], expected, atol=0.03)


@pytest.mark.parametrize("window", [[0.2], [0.3, 0.2], ["a", 1.0], [0.1, math.inf]])
def test_bad_full_rate_window_is_one_message(window: list) -> None:
    with pytest.raises(SystemFileError, match=r"outputs\.full_rate") as caught:
        parse_system(_lag_system(full_rate=window))
    assert "\n" not in str(caught.value)


def test_angles_are_drawn_in_degrees() -> None:
    values, unit = shown(np.array([math.pi, -math.pi / 2]), "rad")
    assert unit == "deg" and values.tolist() == pytest.approx([180.0, -90.0])
    assert shown(np.array([3.0]), "rad/s")[1] == "rad/s"
    assert shown(np.array([3.0]), None)[1] == "1"


def test_default_panels_group_signals_by_unit() -> None:
    signals = [f"s{k}" for k in range(10)]
    units = ["rpm", "rad", "deg", "N", "rpm", None, "N", "N", "N", "N"]
    figures = default_panels(signals, units)
    panels = [panel for figure in figures for panel in figure]
    assert panels[0] == ["s0", "s4"]                       # rpm
    assert panels[1] == ["s1", "s2"]                       # angles, rad and deg together
    assert panels[2] == ["s3", "s6", "s7", "s8", "s9"]     # N
    assert panels[3] == ["s5"]                             # no unit
    many = default_panels([f"x{k}" for k in range(40)], ["V"] * 20 + [f"u{k}" for k in range(20)])
    assert all(len(p) <= 6 for f in many for p in f) and all(len(f) <= 6 for f in many)
    assert sum(len(p) for f in many for p in f) == 40


def test_time_plot_has_units_degrees_and_event_marks(tmp_path: Path) -> None:
    csv = tmp_path / "r.csv"
    t = np.linspace(0.0, 1.0, 11)
    lines = ["time [s],shaft.angle [rad],shaft.speed [rpm]"]
    lines += [f"{x:.3f},{math.pi * x:.12g},{600 * x:.12g}" for x in t]
    csv.write_text("\n".join(lines) + "\n", encoding="utf-8")
    events = (Event(0.4, ("ctl", "setpoint"), 300.0), Event(2.0, ("ctl", "late"), 1.0))
    fig = signals_figure(csv, [["shaft.angle"], ["shaft.speed"]], "t", None, events)
    top, bottom = fig.axes
    assert [x.get_text() for x in top.get_legend().get_texts()] == ["shaft.angle [deg]"]
    assert top.get_ylabel() == "[deg]" and bottom.get_ylabel() == "[rpm]"
    assert top.lines[0].get_ydata()[-1] == pytest.approx(180.0)
    marks = [line for line in bottom.lines if list(line.get_xdata()) == [0.4, 0.4]]
    assert len(marks) == 1                                  # the 2.0 s event is past the run
    assert any("setpoint = 300" in text.get_text() for text in top.texts)
    png = plot_spec(csv, PlotSpec("t", (("shaft.angle",),)), tmp_path / "p.png", events)
    assert png.stat().st_size > 5_000
