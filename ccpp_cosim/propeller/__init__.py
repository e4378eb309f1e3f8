"""Blade-element propeller with momentum/tip-loss and Pitt–Peters inflow (thesis §2.4, §3.4).

Modules, one job each: :mod:`medium` (fluid), :mod:`airfoil` (QPROP section model),
:mod:`geometry` (rotor, axes, presets), :mod:`sections` (section forces), :mod:`inflow`
(momentum with tip loss, solved in φ), :mod:`elements` (sums into hull loads),
:mod:`pitt_peters` (dynamic inflow), :mod:`loads` (public load functions), :mod:`model`
(the ``Propeller`` model the FMU wraps).
"""

from ccpp_cosim import numba_cache  # noqa: F401  (kernel cache that survives FMU unpacking)
