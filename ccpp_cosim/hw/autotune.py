"""The speed loop's gains tuned through the rig link: the controller's relay auto-tune
(:func:`ccpp_cosim.controller.tuning.relay_tune`, Åström–Hägglund relay and Ziegler–Nichols)
run with the rig in the loop, so the gains fit the delay the link really has.

The relay drives the amplifier reference ``v_ref`` [V] (drive enabled, direction +1) from the
Hall speed [rpm] that each step's telemetry returns, one exchange per communication step ``dt``
[s], exactly as the controller FMU would: a real rig's telemetry is sampled as the command
arrives, so the oscillation's period and amplitude include the link's delay of one step, the
wire and the Hall speed estimate's lag.

The reference needed to hold the setpoint is not known beforehand (it depends on the load), so
the relay is biased and the bias adapted once per cycle until the relay is as long high as low
(u₀ ← u₀ + d·(t_high − t_low)/(t_high + t_low), a standard biased-relay step): the describing
function estimate Ku = 4d/(πa) holds for a symmetric oscillation about the operating point.
The reference stays in 0–10 V (the amplifier's range) and the bias at least the relay
amplitude (the amplifier cannot brake): where holding the setpoint takes less (the default
system's unloaded propeller at 450 rpm needs well under 50 mV), the relay is 0 / 2d and its
cycle uneven; the summary says so.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from ccpp_cosim.controller.pid import PidGains
from ccpp_cosim.controller.tuning import RelayResult, relay_tune
from ccpp_cosim.hw.protocol import V_REF_MAX
from ccpp_cosim.hw.proxy import HardwareProxy
from ccpp_cosim.model import ModelError


@dataclass(frozen=True)
class RigTuning:
    """Gains for the controller's speed PID (``speed_kp`` [V/rpm], ``speed_ki`` [V/(rpm.s)],
    ``speed_kd`` [V.s/rpm]) from a relay experiment through the link; ``bias_v`` [V] the
    reference that held the setpoint, ``step`` [s] the exchange it was tuned at."""

    gains: PidGains
    relay: RelayResult
    bias_v: float
    step: float
    kind: str

    @property
    def bias_floored(self) -> bool:
        return self.bias_v <= float(self.relay.u.max()) + 1e-12     # u: the relay's +-d

    def settings(self) -> dict[str, float]:
        """The controller parameters, by their names in a system file."""
        return {"controller.speed_kp": self.gains.kp, "controller.speed_ki": self.gains.ki,
                "controller.speed_kd": self.gains.kd}

    def summary(self) -> str:
        r = self.relay
        return (f"relay through the link at {1e3 * self.step:g} ms: Ku = {r.ku:.6g} V/rpm, "
                f"Tu = {1e3 * r.tu:.4g} ms, amplitude {r.amplitude:.4g} rpm over {r.cycles} "
                f"cycles, bias {self.bias_v:.4g} V"
                + (" (its floor: the setpoint needs less)" if self.bias_floored else "")
                + f"; Ziegler-Nichols {self.kind}: "
                f"kp = {self.gains.kp:.6g} V/rpm, ki = {self.gains.ki:.6g} V/(rpm.s), "
                f"kd = {self.gains.kd:.6g} V.s/rpm")


class BiasedRelayPlant:
    """The rig as ``plant_step(u, dt) -> speed`` for the relay: ``u`` = ±d about 0 from the
    relay becomes v_ref = u₀ + u, u₀ adapted each full cycle. ``wait(t)`` (a pacer's) is called
    after each exchange with the simulated time reached [s]."""

    def __init__(self, proxy: HardwareProxy, bias_v: float, relay_v: float,
                 wait: Callable[[float], object] | None = None) -> None:
        self.proxy = proxy
        self.bias_v = bias_v
        self.relay_v = relay_v
        self.wait = wait
        self.t = 0.0
        self._high: bool | None = None
        self._since = 0.0            # s, time of the last switch
        self._durations: dict[bool, float] = {}

    def __call__(self, u: float, dt: float) -> float:
        high = u > 0.0
        if high != self._high:
            if self._high is not None:
                self._durations[self._high] = self.t - self._since
                if high and len(self._durations) == 2:     # a full cycle: low ended
                    t_high, t_low = self._durations[True], self._durations[False]
                    self.bias_v += self.relay_v * (t_high - t_low) / (t_high + t_low)
                    self.bias_v = min(max(self.bias_v, self.relay_v), V_REF_MAX - self.relay_v)
            self._high, self._since = high, self.t
        proxy = self.proxy
        proxy.v_ref = min(max(self.bias_v + u, 0.0), V_REF_MAX)
        proxy.step(self.t, dt)
        self.t += dt
        if self.wait is not None:
            self.wait(self.t)
        return proxy.hall_speed_rpm


def tune_speed(proxy: HardwareProxy, *, setpoint_rpm: float, dt: float, relay_v: float = 0.05,
               bias_v: float | None = None, duration: float = 6.0, hysteresis_rpm: float = 2.0,
               kind: str = "PI", wait: Callable[[float], object] | None = None) -> RigTuning:
    """Relay experiment on the rig behind ``proxy`` (initialised, outputs safe) at
    ``setpoint_rpm`` [rpm], one exchange per ``dt`` [s] for ``duration`` [s]; the relay swings
    v_ref by ±``relay_v`` [V] about a bias (start: ``bias_v`` [V], default ``relay_v``).
    ``wait``: called with the time reached after each exchange (a wall-clock pacer for a real
    rig; None for a lockstep emulator). The drive is disabled (v_ref 0) at the end."""
    for label, value in (("setpoint_rpm", setpoint_rpm), ("dt", dt), ("relay_v", relay_v),
                         ("duration", duration)):
        if not (math.isfinite(value) and value > 0):
            raise ModelError(f"{label} = {value!r} must be positive and finite")
    if not 2 * relay_v < V_REF_MAX:
        raise ModelError(f"relay_v = {relay_v!r} V: the relay must fit in 0-{V_REF_MAX:g} V")
    plant = BiasedRelayPlant(proxy, relay_v if bias_v is None else bias_v, relay_v, wait)
    proxy.set_values({"enable": True, "direction": 1, "v_ref": 0.0})
    try:
        gains, result = relay_tune(plant, kind=kind, y0=proxy.hall_speed_rpm,
                                   setpoint=setpoint_rpm, bias=0.0, relay_amplitude=relay_v,
                                   dt=dt, duration=duration, hysteresis=hysteresis_rpm)
    finally:
        proxy.set_values({"enable": False, "v_ref": 0.0})
    return RigTuning(gains, result, plant.bias_v, dt, kind)
