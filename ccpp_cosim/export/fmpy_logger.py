"""A repair for fmpy 0.3.32's logger proxy, for processes that use fmpy's default callbacks.

fmpy formats an FMU's printf-style log messages in a native proxy that keeps ONE target logger
in a C global: every ``simulate_fmu(logger=...)`` points it at a closure that is freed when
``simulate_fmu`` returns, and fmpy's default callbacks (``FMU2Slave.instantiate()`` without
callbacks, ``simulate_fmu`` without a logger) then call through the dangling pointer. The FMUs'
runtime logs Error and Fatal messages whatever ``loggingOn`` says (as the FMI Reference FMUs
do), so such a message after a ``simulate_fmu(logger=...)`` in the same process crashes it in
fmpy's proxy. :func:`restore_default_logger` points the proxy back at fmpy's own printer.
"""

from __future__ import annotations

import ctypes


def restore_default_logger() -> None:
    """Point fmpy's logger proxy at fmpy's default printer again (call after a
    ``simulate_fmu(logger=...)`` in a process that goes on using the default callbacks)."""
    from fmpy import fmi2
    from fmpy.logging import addLoggerProxy

    fmi2.defaultCallbacks.logger = fmi2.fmi2CallbackLoggerTYPE(fmi2.printLogMessage)
    addLoggerProxy(ctypes.byref(fmi2.defaultCallbacks))
