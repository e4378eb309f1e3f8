"""Propeller FMU: blade-element thrust, torque, side forces and hub moments of the CCPP
(ccpp_cosim.propeller.model.Propeller)."""
from ccpp_cosim.fmi_slave import ModelSlave
from ccpp_cosim.propeller.model import Propeller


class CcppPropeller(ModelSlave):
    model_class = Propeller
