"""A small multirotor vehicle for the thesis's altitude comparison (thesis §4, Table 4.2).

Modules: ``heave`` (vertical rigid-body motion with ground contact), ``thrust_map`` (the rotor's
thrust against speed and pitch, from the propeller model, and its inversions), ``model``
(:class:`AltitudeVehicle`: the vehicle with its altitude PID, thrust allocation and pitch servo).
"""

from ccpp_cosim.vehicle.heave import HeaveState, advance_heave
from ccpp_cosim.vehicle.model import Actuation, AltitudeVehicle
from ccpp_cosim.vehicle.thrust_map import RotorThrustMap

__all__ = ["AltitudeVehicle", "Actuation", "HeaveState", "advance_heave", "RotorThrustMap"]
