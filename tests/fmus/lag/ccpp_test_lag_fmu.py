"""Test FMU: a first-order lag (ccpp_cosim.blocks.FirstOrderLag)."""
from ccpp_cosim.blocks import FirstOrderLag
from ccpp_cosim.fmi_slave import ModelSlave


class CcppTestLag(ModelSlave):
    model_class = FirstOrderLag
