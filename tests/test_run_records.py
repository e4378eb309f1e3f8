"""Run records: a folder per run with its provenance in run.json, an explicit --out that keeps
an earlier run, one-line I/O errors for every command that writes, the results file's two
writers, and ``ccpp-cosim compare`` against closed forms."""

from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from datetime import datetime
from pathlib import Path

import fmpy
import numpy as np
import pytest

import ccpp_cosim.master.results as results
from ccpp_cosim.master import read_results

TESTS = Path(__file__).resolve().parent
LAG_WRAPPER = TESTS / "fmus" / "lag" / "ccpp_test_lag_fmu.py"


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run([sys.executable, "-m", "ccpp_cosim.cli", *args], capture_output=True,
                          text=True, timeout=180, cwd=cwd, env=env)


def _lag_system(folder: Path, name: str = "lag", K: float = 1.0, T: float = 0.1,
                stop: float = 1.0, fmu: str | None = None) -> Path:
    component = f"fmu = '{fmu}'" if fmu else "model = 'ccpp_cosim.blocks:FirstOrderLag'"
    path = folder / f"{name}.toml"
    path.write_text(f"[system]\nname = '{name}'\nstep = 0.001\nstop_time = {stop}\n"
                    f"[components.lag]\n{component}\nparameters = {{ K = {K}, T = {T} }}\n"
                    f"start = {{ u = 1.0 }}\n")
    return path


def test_each_run_has_its_own_folder_and_latest_points_at_the_newest(tmp_path: Path,
                                                                     native_fmu: Path) -> None:
    system = tmp_path / "native.toml"
    system.write_text(f"[system]\nname = 'native'\nstep = 0.01\nstop_time = 0.1\n"
                      f"[components.n]\nfmu = '{native_fmu}'\n")
    first = _cli("run", str(system), "--no-plots", cwd=tmp_path)
    second = _cli("run", str(system), "--no-plots", "--set", "n.gain=4", cwd=tmp_path)
    assert first.returncode == 0 and second.returncode == 0, (first.stderr, second.stderr)
    folders = sorted(p for p in (tmp_path / "out" / "native").iterdir() if p.name != "latest")
    assert len(folders) == 2 and all(p.name.startswith("native-") for p in folders)
    latest = tmp_path / "out" / "native" / "latest"
    assert latest.is_symlink() and latest.resolve() == folders[1].resolve()
    first_record = json.loads((folders[0] / "run.json").read_text())
    record = json.loads((latest / "run.json").read_text())
    assert first_record["overrides"] == {} and record["overrides"] == {"n.gain": 4}
    assert read_results(latest / "native.csv")[0]["n.y"][-1] == 0.0  # u = 0: the runs differ
    # provenance, each against its own source
    assert record["system_file"] == str(system.resolve())
    assert record["system_file_sha256"] == hashlib.sha256(system.read_bytes()).hexdigest()
    guid = ET.fromstring(zipfile.ZipFile(native_fmu).read("modelDescription.xml")).get("guid")
    assert record["fmus"]["n"]["guid"] == guid
    assert record["versions"]["python"] == platform.python_version()
    assert record["versions"]["fmpy"] == fmpy.__version__
    assert record["machine"]["host"] == platform.node()
    started, ended = (datetime.fromisoformat(record[k]) for k in ("started", "ended"))
    assert started <= ended and record["status"] == "ok" and record["message"] == ""


def test_explicit_out_keeps_an_earlier_run_unless_told_to_overwrite(tmp_path: Path) -> None:
    system = _lag_system(tmp_path)
    out = tmp_path / "kept"
    assert _cli("run", str(system), "--out", str(out), "--no-plots", cwd=tmp_path).returncode == 0
    before = (out / "lag.csv").read_bytes()
    again = _cli("run", str(system), "--out", str(out), "--no-plots", "--set", "lag.K=2",
                 cwd=tmp_path)
    assert again.returncode == 1
    assert again.stderr.strip() == (f"ccpp-cosim: error: {out}: holds an earlier run (run.json); "
                                    "give another --out, or --overwrite to replace it")
    assert (out / "lag.csv").read_bytes() == before
    forced = _cli("run", str(system), "--out", str(out), "--no-plots", "--set", "lag.K=2",
                  "--overwrite", cwd=tmp_path)
    assert forced.returncode == 0, forced.stderr
    assert read_results(out / "lag.csv")[0]["lag.y"][-1] == pytest.approx(2 * (1 - math.exp(-10)))


@pytest.mark.parametrize("command, where, reason", [
    (["run", "{system}", "--out", "{file}"], "{file}", "--out is a file, not a folder"),
    (["run", "{system}", "--out", "{file}/sub"], "{file}/sub", "Not a directory"),
    (["export-ssp", "{system}", "--out", "{file}/x.ssp"], "{file}",
     "the folder of --out is a file, not a folder"),
    (["export-ssp", "{system}", "--out", "{folder}"], "--out", "must end in .ssp"),
    (["build", "--out", "{file}"], "{file}", "--out is a file, not a folder"),
    (["sweep", "{sweep}", "--out", "{file}/sub"], "{file}/sub", "Not a directory"),
    (["compare", "{folder}", "{folder}"], "{folder}", "is not a run folder (no run.json)"),
])
def test_every_command_reports_an_unusable_path_in_one_line(tmp_path: Path, command: list[str],
                                                            where: str, reason: str) -> None:
    names = {"system": str(_lag_system(tmp_path)), "file": str(tmp_path / "a-file"),
             "folder": str(tmp_path / "a-folder"), "sweep": str(tmp_path / "sweep.toml")}
    (tmp_path / "a-file").write_text("not a folder")
    (tmp_path / "a-folder").mkdir()
    (tmp_path / "sweep.toml").write_text('[sweep]\nname = "s"\nsystem = "lag.toml"\n'
                                         '[parameters]\n"lag.K" = [1.0, 2.0]\n'
                                         '[figures]\ny = { signal = "lag.y", kind = "final" }\n')
    done = _cli(*[part.format(**names) for part in command], cwd=tmp_path)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 1 and "Traceback" not in done.stderr
    assert len(lines) == 1 and where.format(**names) in lines[0] and reason in lines[0], lines


def test_debug_shows_the_traceback(tmp_path: Path) -> None:
    (tmp_path / "a-file").write_text("")
    done = _cli("--debug", "run", str(_lag_system(tmp_path)), "--out", str(tmp_path / "a-file"),
                cwd=tmp_path)
    assert done.returncode != 0 and "Traceback" in done.stderr


# --- the results file -------------------------------------------------------------------------

VALUES = [0.1, 1e-5, 1 / 3, 1e22, math.nan, math.inf, -0.0, 5e-324, 123456789.125]
TEXTS = ["x", 'he said "hi"', "a,b", "", "é", "line", "q", "w", "e"]


def _write_mixed(path: Path) -> None:
    buses = {"Real": np.zeros(1), "Integer": np.zeros(1, np.int32),
             "Boolean": np.zeros(1, np.int32), "String": np.array([""], dtype=object)}
    writer = results.ResultWriter(path, ["r", "i", "b", "s"], ["m", None, None, None],
                                  [("Real", 0), ("Integer", 0), ("Boolean", 0), ("String", 0)],
                                  buses, block_rows=4)  # several blocks
    for k, (value, text) in enumerate(zip(VALUES, TEXTS)):
        buses["Real"][0], buses["Integer"][0], buses["Boolean"][0] = value, -k, k % 2
        buses["String"][0] = text
        writer.write(k * 0.25)
    writer.close()


def _check_mixed(path: Path) -> None:
    columns, units = read_results(path)
    assert units == {"time": "s", "r": "m", "i": None, "b": None, "s": None}
    np.testing.assert_array_equal(columns["time"], np.arange(9) * 0.25)
    np.testing.assert_array_equal(columns["r"], VALUES)  # exact, NaN in place
    assert math.copysign(1, columns["r"][6]) == -1
    np.testing.assert_array_equal(columns["i"], -np.arange(9))
    np.testing.assert_array_equal(columns["b"], np.arange(9) % 2)
    assert list(columns["s"]) == TEXTS


def test_results_round_trip_exactly_with_arrow(tmp_path: Path) -> None:
    if results._pa is None:
        pytest.skip("pyarrow is not installed")
    _write_mixed(tmp_path / "arrow.csv")
    _check_mixed(tmp_path / "arrow.csv")


def test_results_round_trip_exactly_without_arrow(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(results, "_pa", None)
    _write_mixed(tmp_path / "python.csv")
    _check_mixed(tmp_path / "python.csv")


def test_parquet_twin_holds_the_same_rows(tmp_path: Path) -> None:
    pq = pytest.importorskip("pyarrow.parquet")
    done = _cli("run", str(_lag_system(tmp_path)), "--out", str(tmp_path / "out"), "--no-plots",
                "--parquet", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    columns = read_results(tmp_path / "out" / "lag.csv")[0]
    table = pq.read_table(tmp_path / "out" / "lag.parquet").to_pydict()
    for name, column in columns.items():
        np.testing.assert_array_equal(table[name], column)


# --- compare ----------------------------------------------------------------------------------

def test_compare_overlays_runs_and_tabulates_against_closed_forms(tmp_path: Path) -> None:
    T, stop = 0.1, 1.0
    for name, K in (("one", 1.0), ("two", 2.0)):
        done = _cli("run", str(_lag_system(tmp_path, name, K=K, T=T, stop=stop)), "--out",
                    str(tmp_path / name), "--no-plots", cwd=tmp_path)
        assert done.returncode == 0, done.stderr
    done = _cli("compare", str(tmp_path / "one"), str(tmp_path / "two"), "--signals", "lag.y",
                "--out", str(tmp_path / "cmp"), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "cmp" / "compare-1.png").is_file()
    rows = {line.split("|")[2].strip(): [c.strip() for c in line.split("|")[3:7]]
            for line in (tmp_path / "cmp" / "compare.md").read_text().splitlines()
            if line.startswith("| lag.y")}
    decay = math.exp(-stop / T)
    mean = 1 - T / stop * (1 - decay)  # of 1 - exp(-t/T) over [0, stop]
    mean_square = 1 - 2 * T / stop * (1 - decay) + T / (2 * stop) * (1 - decay ** 2)
    settling = -T * math.log(0.02 * (1 - decay) + decay)  # into 2 % of its own final value
    for run, K in (("one", 1.0), ("two", 2.0)):
        run_mean, run_settling, rms, largest = (float(c) if c != "—" else math.nan
                                                for c in rows[run])
        assert run_mean == pytest.approx(K * mean, rel=1e-5)
        assert run_settling == pytest.approx(settling, abs=1e-5)
    assert float(rows["one"][2]) == 0.0
    # two − one = 1 − exp(−t/T): its RMS and its largest value (at the stop time)
    assert float(rows["two"][2]) == pytest.approx(math.sqrt(mean_square), rel=1e-5)
    assert float(rows["two"][3]) == pytest.approx(1 - decay, rel=1e-9)


def test_compare_refuses_runs_that_share_no_signal(tmp_path: Path) -> None:
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    a.write_text("time [s],x\n0,1\n1,2\n")
    b.write_text("time [s],y\n0,1\n1,2\n")
    done = _cli("compare", str(a), str(b), "--out", str(tmp_path / "cmp"), cwd=tmp_path)
    assert done.returncode == 1
    assert done.stderr.strip() == "ccpp-cosim: error: a, b: the runs share no signal"
