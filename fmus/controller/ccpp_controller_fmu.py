"""FMU wrapper: the CCPP control program (ccpp_cosim.controller.model.CcppController)."""
from ccpp_cosim.controller.model import CcppController
from ccpp_cosim.fmi_slave import ModelSlave


class CcppControllerFmu(ModelSlave):
    model_class = CcppController
