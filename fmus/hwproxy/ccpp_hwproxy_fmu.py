"""FMU: the hardware proxy (ccpp_cosim.hw.proxy.HardwareProxy), the real rig behind a serial link.

A lost link or a rig fault ends the step with an error status that is not fmi2Discard (hardware
cannot retry a step), after the rig has been commanded safe. Bad inputs give fmi2Discard as in
every other FMU (the rig is commanded safe first too). ``fmi2Terminate`` commands the rig safe.
State save/restore is never claimed: a rig cannot be rolled back.
"""
from pythonfmu.enums import Fmi2Status

from ccpp_cosim.fmi_slave import ModelSlave
from ccpp_cosim.hw.proxy import HardwareProxy, LinkError, RigFault
from ccpp_cosim.model import ModelError


class CcppHardwareProxy(ModelSlave):
    model_class = HardwareProxy

    def do_step(self, current_time: float, step_size: float) -> bool:
        if not step_size > 0:
            return super().do_step(current_time, step_size)
        try:
            self.model.step(current_time, step_size)
        except (LinkError, RigFault) as error:
            self.log(f"{self.instance_name} at t = {current_time:.9g} s: {error}",
                     Fmi2Status.error)
            raise
        except ModelError as error:
            self.log(f"{self.instance_name} at t = {current_time:.9g} s: {error}",
                     Fmi2Status.error)
            return False
        return True

    def terminate(self) -> None:
        self.model.terminate()
