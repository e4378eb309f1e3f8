"""The thesis's measured lift of its variable-pitch bench (Şanlıtürk 2019, Table 3.5).

Published numbers, kept here once for the scripts that compare the model against them. Read the
caveats in ``shared/reference/ccpp-models.md`` §4 before trusting them: the 15°→20° plateau, the
rpm^1.6–1.75 growth, and the value 0.21484 N that appears twice.
"""

from __future__ import annotations

import numpy as np

#: Shaft speeds of the table's rows [rpm].
RPM = np.array([1500, 2000, 3000, 4000, 5000, 6000, 7000, 8000], dtype=float)
#: Blade pitches of the table's columns [deg].
PITCH_DEG = np.array([0, 5, 10, 15, 20], dtype=float)
#: Measured lift [N], rows RPM, columns PITCH_DEG.
LIFT_N = np.array([
    [0.00402, 0.01530, 0.02649, 0.06180, 0.06298],
    [0.00628, 0.02207, 0.04120, 0.08888, 0.08976],
    [0.01678, 0.05356, 0.09241, 0.21484, 0.21572],
    [0.02776, 0.08858, 0.15421, 0.35463, 0.35551],
    [0.04032, 0.12596, 0.21484, 0.50472, 0.50561],
    [0.04827, 0.15304, 0.26104, 0.61509, 0.61568],
    [0.06131, 0.18865, 0.31196, 0.71809, 0.71868],
    [0.07573, 0.23309, 0.39642, 0.93411, 0.93440],
])


def table35_points() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Table 3.5 as points (rpm [rpm], pitch [deg], lift [N]), one per cell: the reference a
    sweep's plot draws (``[plots] reference`` in ``examples/sweeps/thesis-thrust-table.toml``)."""
    rpm, pitch = np.meshgrid(RPM, PITCH_DEG, indexing="ij")
    return rpm.ravel(), pitch.ravel(), LIFT_N.ravel()
