"""A paced HIL run compiles nothing once its wall clock runs.

The paced run of the default system against the real-time rig emulator was 2.3 s late at its
first step, and the next 3500 steps (7 s) ran flat out to catch up, the rig's plant meanwhile
stepping with the wall clock: the first step of a newly built controller FMU compiled its
kernels (a new FMU's code has a numba cache of its own), after the pacer had started. Truth is
numba's own record: every signature a dispatcher gains (compiled, or loaded from the cache)
after the pacer's ``start``, in a fresh process (kernels already loaded by other tests in this
one would hide it), over the same HIL path as ``scripts/hil_realtime.py``: the controller FMU,
the proxy FMU and the master, against a lockstep emulator.
"""

from __future__ import annotations

import json
import subprocess
import sys

PROBE = """
import json, sys
from pathlib import Path
from numba.core.dispatcher import Dispatcher
from ccpp_cosim import systems
from ccpp_cosim.hw.emulator import PtyChannel, RigEmulator
from ccpp_cosim.hw.hil_pacer import HilPacer
from ccpp_cosim.hw.plant import StandInPlant
from ccpp_cosim.master import Simulation, load_system
from ccpp_cosim.master.hil import swap_in_proxy

gained = []

class Recording(HilPacer):
    def start(self):
        super().start()
        original = Dispatcher.compile
        def compile(dispatcher, signature):
            before = len(dispatcher.overloads)
            entry = original(dispatcher, signature)
            if len(dispatcher.overloads) > before:
                gained.append(f"{dispatcher.py_func.__module__}.{dispatcher.py_func.__qualname__}")
            return entry
        Dispatcher.compile = compile

spec = load_system(systems.resolve(None)).with_changes(stop_time=0.02)
with RigEmulator(PtyChannel(), StandInPlant()) as emulator:
    result = Simulation(swap_in_proxy(spec, emulator.device), mode="fmu").run(
        Path(sys.argv[1]), progress=False, pacer=Recording(paced=False))
print(json.dumps({"steps": result.steps, "gained": gained}))
"""


def test_no_kernel_is_compiled_or_loaded_after_the_pacer_starts(tmp_path) -> None:
    done = subprocess.run([sys.executable, "-c", PROBE, str(tmp_path / "run")],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["steps"] == 10                  # 0.02 s at the [hil] step of 2 ms
    assert report["gained"] == []
