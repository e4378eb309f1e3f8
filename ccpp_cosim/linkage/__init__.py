"""Swash-plate linkage of the CCPP (paper §3.1): blade settings ↔ actuator displacements, stepper
actuators, potentiometer feedback through the DAQ, and the blade pitch over the revolution."""

from ccpp_cosim.linkage.kinematics import UnreachableError, forward, inverse
from ccpp_cosim.linkage.model import SwashPlateLinkage

__all__ = ["SwashPlateLinkage", "UnreachableError", "forward", "inverse"]
