"""ccpp-cosim: FMI co-simulation of a cyclic and collective pitch propeller (CCPP)."""

__version__ = "0.1.0"
