"""FMU: the CCPP swash-plate linkage (ccpp_cosim.linkage.SwashPlateLinkage).

Clamped commands and travel limits are the model's ``warnings``; ModelSlave logs them as
fmi2Warning after each step.
"""
from ccpp_cosim.fmi_slave import ModelSlave
from ccpp_cosim.linkage import SwashPlateLinkage


class CcppLinkage(ModelSlave):
    model_class = SwashPlateLinkage
