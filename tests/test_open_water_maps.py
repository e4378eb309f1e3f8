"""Side force and hub moment against cyclic amplitude and phase, and the thrust vector at a
given shaft power (examples/sweeps/cyclic-map.toml, thrust-vector-power.toml), against
independent truth: the disc's axisymmetry (the phase turns the vector and leaves its size),
linearity at small cyclic, and momentum theory's ideal disc, which makes at most
(2ρA P²)^{1/3} of force from the power P."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from ccpp_cosim.master import load_system, read_results, run_system
from ccpp_cosim.master.spec import apply_values
from ccpp_cosim.sweep import load_sweep, parse_sweep, read_table, run_sweep
from ccpp_cosim.sweep.plots import plot_sweep
from ccpp_cosim.sweep.spec import SweepFileError
from ccpp_cosim.systems import resolve

ROOT = Path(__file__).resolve().parents[1]
SWEEPS = ROOT / "examples" / "sweeps"
RHO, D = 1025.9, 0.25


def _point(tmp_path: Path, name: str, **values: float) -> dict[str, float]:
    system = apply_values(load_system(resolve("open-water")),
                          {f"rig.{k}": v for k, v in values.items()})
    columns, _ = read_results(run_system(system, tmp_path / name, mode="in-process").csv)
    return {k: float(v[-1]) for k, v in columns.items()}


def _wrapped(angle_deg: float) -> float:
    return (angle_deg + 180.0) % 360.0 - 180.0


def test_cyclic_phase_turns_side_force_and_hub_moment_without_changing_their_size(
        tmp_path: Path) -> None:
    phases = (0.0, 90.0, 200.0)
    runs = [_point(tmp_path, f"p{phase}", collective=20.0, advance_ratio=0.3,
                   cyclic_amplitude=7.5, cyclic_phase=phase) for phase in phases]
    for key in ("side_force", "hub_moment"):
        sizes = [r[f"rig.{key}"] for r in runs]
        assert max(sizes) == pytest.approx(min(sizes), rel=2e-3)
        offsets = [_wrapped(r[f"rig.{key}_angle"] - phase) for r, phase in zip(runs, phases)]
        assert max(offsets) - min(offsets) < 0.5          # deg: the same lag at every phase
    # cyclic 1 (pitch maximum at +y) gives a side force along -z (paper's convention, README)
    assert _wrapped(runs[0]["rig.side_force_angle"]) == pytest.approx(-90.0, abs=0.5)
    # the axial thrust does not depend on where the pitch maximum is
    assert runs[1]["rig.KT"] == pytest.approx(runs[0]["rig.KT"], rel=1e-4)


def test_side_force_is_linear_in_small_cyclic(tmp_path: Path) -> None:
    small = _point(tmp_path, "a1", collective=20.0, advance_ratio=0.3, cyclic_amplitude=1.0)
    double = _point(tmp_path, "a2", collective=20.0, advance_ratio=0.3, cyclic_amplitude=2.0)
    assert double["rig.side_force"] / small["rig.side_force"] == pytest.approx(2.0, rel=0.01)
    assert double["rig.hub_moment"] / small["rig.hub_moment"] == pytest.approx(2.0, rel=0.01)


@pytest.fixture(scope="module")
def power_sweep(tmp_path_factory: pytest.TempPathFactory) -> tuple[object, Path]:
    """thrust-vector-power.toml on two collectives x three amplitudes, one worker."""
    path = SWEEPS / "thrust-vector-power.toml"
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    data["parameters"]["rig.collective"] = [10.0, 20.0]
    data["parameters"]["rig.cyclic_amplitude"] = [0.0, 7.5, 15.0]
    spec = parse_sweep(data, path)
    result = run_sweep(spec, tmp_path_factory.mktemp("power_sweep"), n_workers=1,
                       progress=False)
    assert result.failed == 0
    return spec, result.table


def test_thrust_vector_at_fixed_power_stays_inside_the_ideal_disc(power_sweep) -> None:
    spec, table = power_sweep
    columns = read_table(table)
    power = columns["rig.shaft_power"]
    np.testing.assert_allclose(columns["shaft_power"], power, rtol=1e-6)
    force = np.hypot(columns["thrust"], columns["side_force"])
    ideal = (2.0 * RHO * math.pi * D ** 2 / 4.0 * power ** 2) ** (1.0 / 3.0)
    assert np.all(force < ideal)
    assert np.all(force > 0.4 * ideal)
    for collective in (10.0, 20.0):
        rows = columns["rig.collective"] == collective
        order = np.argsort(columns["rig.cyclic_amplitude"][rows])
        thrust = columns["thrust"][rows][order]
        side = columns["side_force"][rows][order]
        # more cyclic buys side force with axial thrust at the same power
        assert np.all(np.diff(side) > 0) and np.all(np.diff(thrust) < 0)
        assert side[0] == pytest.approx(0.0, abs=1e-9)


def test_power_sweep_plots_the_reachable_thrust_vectors(power_sweep) -> None:
    spec, table = power_sweep
    names = {p.name for p in plot_sweep(spec, table, table.parent)}
    assert {"thrust-vector-power-xy.png", "thrust-vector-power-lines.png",
            "thrust-vector-power-thrust.png"} <= names


def test_example_map_sweeps_parse_and_bad_plot_keys_are_named() -> None:
    for name in ("cyclic-map", "thrust-vector-power"):
        assert load_sweep(SWEEPS / f"{name}.toml").plots["lines_by"]
    data = tomllib.loads((SWEEPS / "cyclic-map.toml").read_text(encoding="utf-8"))
    for bad, item in (({"lines_by": "rig.collective"}, "plots.lines_by"),
                      ({"lines_by": "rig.cyclic_phase", "xy": ["KT"]}, "plots.xy"),
                      ({"colour": 1}, "plots.colour")):
        with pytest.raises(SweepFileError, match=item.replace(".", r"\.")):
            parse_sweep({**data, "plots": bad}, SWEEPS / "cyclic-map.toml")
