"""FMU: the CCPP's BLDC motor, Hall sensors and servo amplifier (ccpp_cosim.bldc.BldcMotor)."""
from ccpp_cosim.bldc import BldcMotor
from ccpp_cosim.fmi_slave import ModelSlave


class CcppBldc(ModelSlave):
    model_class = BldcMotor
