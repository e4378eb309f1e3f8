"""Sweep plots made by the command line: the thesis's Table 3.5 as a thrust-against-rpm figure
(examples/sweeps/thesis-thrust-table.toml, the measurements drawn from
ccpp_cosim.propeller.thesis_table), its numbers those of the blade-element model called
directly (scripts/propeller_table35.py's computed table), and the units on the axes."""

from __future__ import annotations

import math
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from ccpp_cosim.propeller import geometry, loads
from ccpp_cosim.propeller.thesis_table import LIFT_N, PITCH_DEG, RPM, table35_points
from ccpp_cosim.sweep import load_sweep, read_table
from ccpp_cosim.sweep.plots import parameter_units

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "examples" / "sweeps" / "thesis-thrust-table.toml"


def _toml(data: dict) -> str:
    """The few TOML forms the sweep file uses (tables of scalars, lists and inline tables)."""
    def value(v: object) -> str:
        if isinstance(v, str):
            return f'"{v}"'
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        return repr(v)
    return "\n".join(f"[{section}]\n" + "\n".join(f'"{k}" = {value(v)}' for k, v in body.items())
                     for section, body in data.items()) + "\n"


def test_table35_points_are_the_table_cell_by_cell() -> None:
    rpm, pitch, lift = table35_points()
    assert len(rpm) == RPM.size * PITCH_DEG.size
    for r, p, value in zip(rpm, pitch, lift):
        assert value == LIFT_N[list(RPM).index(r), list(PITCH_DEG).index(p)]


def test_thesis_table_sweep_by_the_cli_draws_thrust_against_rpm(tmp_path: Path) -> None:
    data = tomllib.loads(SPEC.read_text(encoding="utf-8"))
    data["parameters"]["rig.rpm"] = [2000.0, 8000.0]
    data["parameters"]["rig.collective"] = [5.0, 20.0]
    spec_file = tmp_path / "table35.toml"
    spec_file.write_text(_toml(data), encoding="utf-8")
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "ccpp_cosim.cli", "sweep", str(spec_file),
                           "--out", str(out), "--workers", "1", "--no-progress"],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    assert (out / "thesis-thrust-table-lines.png").stat().st_size > 10_000
    table = read_table(out / "results.csv")
    rotor = geometry.thesis_bench()
    for rpm, pitch, thrust in zip(table["rig.rpm"], table["rig.collective"], table["thrust"]):
        direct = loads.revolution_averaged(rotor, rpm * math.pi / 30, 0.0, pitch, 0.0, 0.0)
        assert thrust == pytest.approx(direct.thrust, rel=1e-9)


def test_swept_variables_have_their_units() -> None:
    units = parameter_units(load_sweep(SPEC))
    assert units["rig.rpm"] == "rpm" and units["rig.collective"] == "deg"
    assert units["rig.diameter"] == "m" and units["rig.density"] == "kg/m3"
