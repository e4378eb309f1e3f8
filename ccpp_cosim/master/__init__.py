"""The co-simulation master: system files, components (FMU or in process), stepping, results."""

from ccpp_cosim.master.errors import (ConnectionCheckError, MasterError, SimulationError,
                                      SimulationInterrupted, SystemFileError)
from ccpp_cosim.master.results import read_results
from ccpp_cosim.master.runner import RunResult, Simulation, run_system
from ccpp_cosim.master.spec import SystemSpec, load_system, parse_system

__all__ = ["ConnectionCheckError", "MasterError", "RunResult", "Simulation", "SimulationError",
           "SimulationInterrupted", "SystemFileError", "SystemSpec", "load_system", "parse_system",
           "read_results", "run_system"]
