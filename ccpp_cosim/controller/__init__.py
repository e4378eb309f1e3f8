"""The CCPP control program: speed PID, pitch on-off loop, manual modes, thrust-vector allocation.

Modules: :mod:`pid` (discrete PID), :mod:`speed_loop`, :mod:`pitch_loop`, :mod:`allocation`,
:mod:`tuning` (Ziegler–Nichols, relay auto-tune), :mod:`speed_plant` (the averaged plant the
default gains are designed on), :mod:`model` (the :class:`CcppController` model of the FMU).
Import the submodules directly; this package file imports nothing so that the FMU loads fast.
"""
