"""Parameter sweeps and ensembles: sweep files, figures of merit, execution on Dask, plots."""

from ccpp_cosim.sweep.engine import SweepResult, check_sweep, dask_client, execute_run, run_sweep
from ccpp_cosim.sweep.figures import FIGURE_KINDS, Figure, evaluate, parse_figure
from ccpp_cosim.sweep.spec import (Case, SweepFileError, SweepSpec, apply_values, load_sweep,
                                   parse_sweep)
from ccpp_cosim.sweep.table import SweepTableError, read_table

__all__ = ["Case", "FIGURE_KINDS", "Figure", "SweepFileError", "SweepResult", "SweepSpec",
           "SweepTableError", "apply_values", "check_sweep", "dask_client", "evaluate",
           "execute_run", "load_sweep", "parse_figure", "parse_sweep", "read_table", "run_sweep"]
