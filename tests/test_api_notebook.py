"""The example notebook examples/api-open-water.ipynb runs top to bottom (nbclient, a fresh
Python 3 kernel, offline), and its checks inside it hold (η₀ = T·V_A/(Q·ω) at every point)."""

from __future__ import annotations

import os
from pathlib import Path

import nbformat
from nbclient import NotebookClient

NOTEBOOK = Path(__file__).resolve().parents[1] / "examples" / "api-open-water.ipynb"


def test_example_notebook_executes(tmp_path: Path) -> None:
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    # The kernel's scratch (IPython's profile, history, runtime files) stays in tmp_path.
    env = {"IPYTHONDIR": str(tmp_path / "ipython"), "JUPYTER_RUNTIME_DIR": str(tmp_path / "rt"),
           "MPLCONFIGDIR": str(tmp_path / "mpl")}
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        client = NotebookClient(notebook, timeout=120, kernel_name="python3",
                                resources={"metadata": {"path": str(tmp_path)}})
        client.execute()
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
    outputs = "".join(out.get("text", "") for cell in notebook.cells if cell.cell_type == "code"
                      for out in cell.get("outputs", []))
    assert "eta_0 = T V_A / (Q omega) at every point" in outputs
    assert "peak eta_0" in outputs
    errors = [out for cell in notebook.cells if cell.cell_type == "code"
              for out in cell.get("outputs", []) if out.get("output_type") == "error"]
    assert not errors
