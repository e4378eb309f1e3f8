"""FMU: a 205 g four-rotor vehicle in heave with its altitude PID (ccpp_cosim.vehicle.AltitudeVehicle)."""
from ccpp_cosim.fmi_slave import ModelSlave
from ccpp_cosim.vehicle import AltitudeVehicle


class CcppVehicle(ModelSlave):
    model_class = AltitudeVehicle
