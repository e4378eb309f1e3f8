"""Generate the Reynolds-dependent NACA 0009 polar table with NeuralFoil (issue #18).

NeuralFoil (P. Sharpe, MIT; pip ``neuralfoil``, pinned in the ``polars`` extra) is a physics-
informed neural network trained on XFOIL: lift and drag of a given airfoil at any angle of
attack and Reynolds number, here NACA 0009 (coordinates from aerosandbox's 4-digit generator),
n_crit = 9 (a standard wind tunnel's free-stream turbulence), free transition. The table goes to
``ccpp_cosim/propeller/data/naca0009_neuralfoil.csv`` so that the models and FMUs read it at run
time without the tool (``ccpp_cosim.propeller.airfoil.neuralfoil_naca0009``). Grid: α −25…25°
by 1°, log10 Re 4.0…6.3 by 0.1. The symmetric section's polar is symmetrised (CL odd, CD even
in α: NeuralFoil's own asymmetry is below its confidence).

    pip install -e ".[polars]"
    python scripts/naca0009_polar.py [--out FILE] [--model-size xlarge]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = ROOT / "ccpp_cosim" / "propeller" / "data" / "naca0009_neuralfoil.csv"
ALPHA_DEG = np.arange(-25.0, 25.0 + 0.5, 1.0)
LOG10_RE = np.round(np.arange(4.0, 6.3 + 0.05, 0.1), 1)
N_CRIT = 9.0


def polar(model_size: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(CL, CD, confidence) [1], shape (len(LOG10_RE), len(ALPHA_DEG))."""
    import aerosandbox as asb
    import neuralfoil as nf

    airfoil = asb.Airfoil("naca0009")
    alpha, log_re = np.meshgrid(ALPHA_DEG, LOG10_RE)
    aero = nf.get_aero_from_airfoil(airfoil, alpha=alpha.ravel(), Re=10.0 ** log_re.ravel(),
                                    n_crit=N_CRIT, model_size=model_size)
    shape = alpha.shape
    cl, cd, conf = (np.asarray(aero[k], dtype=float).reshape(shape)
                    for k in ("CL", "CD", "analysis_confidence"))
    mirrored = slice(None, None, -1)          # ALPHA_DEG is symmetric about 0
    return (0.5 * (cl - cl[:, mirrored]), 0.5 * (cd + cd[:, mirrored]),
            np.minimum(conf, conf[:, mirrored]))


def write_table(path: Path, model_size: str) -> Path:
    import neuralfoil

    cl, cd, conf = polar(model_size)
    lines = [f"# NACA 0009 polar from NeuralFoil {neuralfoil.__version__} (model {model_size}), "
             f"n_crit {N_CRIT:g}, symmetrised; scripts/naca0009_polar.py",
             "log10_re,alpha_deg,cl,cd,confidence"]
    for i, log_re in enumerate(LOG10_RE):
        for j, alpha in enumerate(ALPHA_DEG):
            lines.append(f"{log_re:.1f},{alpha:g},{cl[i, j]:.6f},{cd[i, j]:.6f},{conf[i, j]:.3f}")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--model-size", default="xlarge")
    args = parser.parse_args(argv)
    print(f"wrote {write_table(args.out, args.model_size)}")


if __name__ == "__main__":
    main()
