"""SIGINT and SIGTERM caught by the master, acted on between FMU calls.

A Python FMU, an in-process model and the rig proxy run in the master's interpreter, so Python's
default SIGINT handler would raise KeyboardInterrupt inside whatever model code is running: a
pythonfmu callback turns it into a Fatal status, a numba kernel into a SystemError, the proxy's
link wait into a lost step. The handler here only notes the signal; the master checks the note
after each step (and after initialisation) and ends the run as an interruption. Blocking calls
that the signal wakes (sleep, the serial link's select) resume by themselves (PEP 475), so a
model never sees it.

Handlers can only be installed in the main thread; elsewhere :func:`catching_interrupts` does
nothing and the caller's own handling applies.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

SIGNALS = (signal.SIGINT, signal.SIGTERM)

#: The signals noted (a list, so that a loop can test it without a call).
received: list[int] = []
_depth = 0


def _note(signum: int, frame: FrameType | None) -> None:
    received.append(signum)


def requested() -> bool:
    """Whether SIGINT or SIGTERM arrived since the outermost :func:`catching_interrupts` began."""
    return bool(received)


def signal_name() -> str:
    return signal.Signals(received[0]).name if received else ""


@contextmanager
def catching_interrupts() -> Iterator[None]:
    """Within: SIGINT and SIGTERM are noted, not raised (re-entrant; the outermost restores the
    previous handlers on leaving)."""
    global _depth
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {}
    if _depth == 0:
        received.clear()
        previous = {signum: signal.signal(signum, _note) for signum in SIGNALS}
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
        if _depth == 0:
            for signum, handler in previous.items():
                signal.signal(signum, handler)


@contextmanager
def ignored_by_children() -> Iterator[None]:
    """Within: SIGINT is ignored, so that processes started here (a sweep's Dask workers) ignore
    it for life (an ignored signal stays ignored across exec, and Python then installs no
    KeyboardInterrupt handler): a terminal's Ctrl-C, sent to the whole process group, reaches the
    master alone, which stops them. A SIGINT in the window itself is lost."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
