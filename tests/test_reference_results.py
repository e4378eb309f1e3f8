"""Every committed reference result ``fmus/*/reference/*.csv`` is reproduced by its own
``make_reference.py`` (built FMU, demo run through fmpy), so a change to a model, a wrapper or the
FMI layer that moves a reference result fails here instead of drifting unnoticed.

The CSVs are printed to 6–9 significant digits: the reproduced values must equal the committed
ones to within one unit of the last printed digit (relative 2e-6), and the header and sample times
exactly. Regenerate a reference on purpose with ``python fmus/<name>/make_reference.py``.
"""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
SCRIPTS = sorted(REPO.glob("fmus/*/make_reference.py"))
WRAPPERS = sorted(REPO.glob("fmus/*/*_fmu.py"))
PRINTED_PRECISION = 2e-6


BOOLEANS = {"True": 1.0, "False": 0.0}


def read_table(path: Path) -> tuple[list[str], np.ndarray]:
    """Header and values of a reference CSV (fmpy writes Booleans as True/False)."""
    with path.open(newline="") as handle:
        rows = list(csv.reader(handle))
    header = [name for name in rows[0] if name]
    values = np.array([[BOOLEANS.get(v) if v in BOOLEANS else float(v) for v in row[:len(header)]]
                       for row in rows[1:]])
    return header, values


def test_every_fmu_has_a_reference_script_and_result():
    assert len(SCRIPTS) == len(WRAPPERS) >= 6
    for script in SCRIPTS:
        assert len(list((script.parent / "reference").glob("*_ref.csv"))) == 1, script.parent


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda s: s.parent.name)
def test_reference_result_is_reproduced_by_its_script(script: Path, tmp_path: Path) -> None:
    committed = next((script.parent / "reference").glob("*_ref.csv"))
    done = subprocess.run([sys.executable, str(script), "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    header, values = read_table(tmp_path / "reference" / committed.name)
    committed_header, committed_values = read_table(committed)
    assert header == committed_header
    assert values.shape == committed_values.shape
    np.testing.assert_array_equal(values[:, 0], committed_values[:, 0])  # the sample times
    scale = np.maximum(np.abs(committed_values).max(axis=0), 1e-300)
    worst = np.abs(values - committed_values) / np.maximum(np.abs(committed_values), 1e-6 * scale)
    column = int(np.argmax(worst.max(axis=0)))
    assert worst.max() <= PRINTED_PRECISION, (
        f"{committed.name}: {header[column]} moved by {worst.max():.2e} relative")
    assert list(tmp_path.glob("*.png")), "the script's plot was not written"


def test_reference_script_refuses_an_output_folder_it_cannot_create(tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    done = subprocess.run([sys.executable, str(SCRIPTS[0]), "--out", str(blocker / "x")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and str(blocker / "x") in done.stderr
    assert "Traceback" not in done.stderr
