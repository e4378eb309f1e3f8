"""BLDC motor, Hall sensors and servo amplifier of the CCPP (paper §3.2, eqs. 20-23, Table 2).

Modules: ``parameters`` (Table 2 and drive defaults), ``layout`` (kernel array indices),
``commutation`` (back-EMF shapes, Hall states, six-step table), ``amplifier`` (duty / current
loop), ``mechanics`` (eq. 23 with friction), ``hall`` (Hall-edge speed), ``switching``,
``average``, ``first_order`` (the three compiled kernels, cached by :mod:`ccpp_cosim.numba_cache`),
``phases`` (phase quantities of the reduced models), ``motor`` (the :class:`BldcMotor` model).
"""

from ccpp_cosim.bldc.motor import BldcMotor
from ccpp_cosim.bldc.parameters import DEFAULTS, AmplifierMode, BldcParameters, SimulationMode

__all__ = ["BldcMotor", "BldcParameters", "DEFAULTS", "SimulationMode", "AmplifierMode"]
