"""The host does not trust the rig: each way a misbehaving rig can answer ends the run with a
message naming the field and its value, and the rig is commanded safe first.

The misbehaving rigs are the emulator with one reply replaced (as the issue's fake rig did).
"""

from __future__ import annotations

import contextlib
import struct
import time
from collections.abc import Callable, Iterator

import pytest

from ccpp_cosim.hw.emulator import FaultPlan, PtyChannel, RigEmulator
from ccpp_cosim.hw.plant import StandInPlant
from ccpp_cosim.hw.protocol import Frame, Identity, MsgType, Telemetry
from ccpp_cosim.hw.proxy import HardwareProxy, LinkError, RigFault
from ccpp_cosim.hw.states import RigState
from ccpp_cosim.model import ModelError

DT = 0.01
BAD_FROM_STEP = 3


class BadRig(RigEmulator):
    """The emulator, but from step ``BAD_FROM_STEP`` its TELEMETRY payload is ``telemetry(t)``
    and its IDENTITY payload ``identity(i)`` (each None: unchanged)."""

    def __init__(self, telemetry: Callable[[Telemetry], bytes] | None = None,
                 identity: Callable[[Identity], bytes] | None = None, **options) -> None:
        super().__init__(PtyChannel(), StandInPlant(), **options)
        self.bad_telemetry, self.bad_identity = telemetry, identity

    def _reply(self, msg_type: MsgType, request: Frame, payload: bytes) -> None:
        if msg_type == MsgType.IDENTITY and self.bad_identity:
            payload = self.bad_identity(Identity.unpack(payload))
        if (msg_type == MsgType.TELEMETRY and self.bad_telemetry and self.last_step is not None
                and self.last_step >= BAD_FROM_STEP):
            payload = self.bad_telemetry(Telemetry.unpack(payload))
        super()._reply(msg_type, request, payload)


@contextlib.contextmanager
def bad_rig(**options) -> Iterator[BadRig]:
    rig = BadRig(**options).start()
    try:
        yield rig
    finally:
        rig.stop()


def proxy_for(rig: RigEmulator) -> HardwareProxy:
    # checks of what the rig says, not of timing: a loaded machine's late reply or held-up host
    # must not turn into a timeout or the rig's watchdog (suite_under_stress --busy 2 once did)
    proxy = HardwareProxy(port=rig.device, timeout=2.0, watchdog_timeout=5.0)
    proxy.set_values({"v_ref": 4.0, "enable": True, "pulse_rate_1": 100.0, "direction_1": 1})
    return proxy


def safe_soon(rig: RigEmulator) -> bool:
    end = time.monotonic() + 2.0
    while time.monotonic() < end:
        snap = rig.snapshot()
        if snap.outputs_safe and snap.state in (RigState.IDLE, RigState.FAULT):
            return True
        time.sleep(0.01)
    return False


def run_steps(proxy: HardwareProxy, n: int = 10) -> None:
    proxy.initialize(0.0)
    for k in range(n):
        proxy.step(k * DT, DT)


def with_state(state: int) -> Callable[[Telemetry], bytes]:
    return lambda t: Telemetry(state, t.faults, t.time_us, t.hall_centi_rpm, t.v_pot_mv).pack()


TELEMETRY_CASES = {
    "idle after a command": (with_state(0), r"state = 0 \(IDLE\), expected RUNNING"),
    "undefined state": (with_state(7), r"state = 7 \(state 7\)"),
    "hall speed": (lambda t: Telemetry(t.state, 0, t.time_us, 2_100_000_000, t.v_pot_mv).pack(),
                   r"hall_centi_rpm = 2100000000 outside -2000000\.\.2000000"),
    "pot at the rail": (lambda t: Telemetry(t.state, 0, t.time_us, 0, (1000, 65535, 1000)).pack(),
                        r"v_pot_mv\[1\] = 65535 outside 0\.\.10000 mV"),
    "time backwards": (lambda t: Telemetry(t.state, 0, 5, 0, t.v_pot_mv).pack(),
                       r"time_us = 5 runs backwards"),
    "short payload": (lambda t: t.pack()[:-1],
                      r"TELEMETRY does not decode: TELEMETRY payload of 16 bytes, expected 17"),
}


@pytest.mark.parametrize("case", TELEMETRY_CASES)
def test_bad_telemetry_stops_the_run_naming_the_field_and_the_rig_is_safe(case: str) -> None:
    mutate, message = TELEMETRY_CASES[case]
    with bad_rig(telemetry=mutate) as rig:
        proxy = proxy_for(rig)
        with pytest.raises(RigFault, match=message):
            run_steps(proxy)
        assert proxy.link is None                    # SAFE was sent and the link closed
        assert safe_soon(rig)
        assert rig.snapshot().state == RigState.IDLE  # by the host's SAFE, not the watchdog


def test_an_identity_of_another_protocol_version_is_refused() -> None:
    def version_2(i: Identity) -> bytes:
        return Identity(2, i.state, i.capabilities, i.serial_number, i.rig_id, i.firmware).pack()

    with bad_rig(identity=version_2) as rig:
        with pytest.raises(RigFault, match="protocol version 2, this host version 1"):
            run_steps(proxy_for(rig))
        assert safe_soon(rig)


def test_a_garbled_identity_names_the_cause() -> None:
    with bad_rig(identity=lambda i: i.pack()[:-3]) as rig:
        with pytest.raises(RigFault, match="IDENTITY does not decode: IDENTITY payload: string"):
            run_steps(proxy_for(rig))


def test_a_closed_port_is_reported_as_closed_at_once() -> None:
    rig = RigEmulator(PtyChannel(), StandInPlant(), faults=FaultPlan(vanish_after=6)).start()
    try:
        proxy = proxy_for(rig)
        proxy.max_link_errors = 5
        with pytest.raises(LinkError) as error:
            run_steps(proxy, 20)
        message = str(error.value)
        assert "during COMMAND" in message and "timeouts" not in message
        assert proxy.link_failed_steps == 0          # not retried as if it might come back
    finally:
        rig.stop()


def test_a_step_longer_than_the_rig_accepts_is_refused_before_sending() -> None:
    with bad_rig() as rig:
        proxy = proxy_for(rig)
        proxy.initialize(0.0)
        with pytest.raises(ModelError, match=r"dt = 1\.5 s: the rig accepts up to 1 s"):
            proxy.step(0.0, 1.5)
        assert safe_soon(rig)


@pytest.mark.parametrize("seconds", [0.0, 0.005, 11.0])
def test_a_watchdog_outside_the_rig_range_is_refused(seconds: float) -> None:
    proxy = HardwareProxy(port="/dev/null", watchdog_timeout=seconds)
    with pytest.raises(ModelError, match="watchdog_timeout"):
        proxy.initialize(0.0)


def test_the_checks_accept_a_correct_rig() -> None:
    with bad_rig() as rig:
        proxy = proxy_for(rig)
        run_steps(proxy, 20)
        assert proxy.rig_time == pytest.approx(20 * DT, abs=1e-6)
        proxy.terminate()
    assert struct.calcsize("<BHIiHHH") == 17            # the TELEMETRY the cases cut short


# ---------------------------------------------------------------- the rig's step

def test_run_hil_step_is_honoured_and_a_step_the_rig_refuses_is_refused() -> None:
    from ccpp_cosim import systems
    from ccpp_cosim.master import load_system
    from ccpp_cosim.master.errors import SystemFileError
    from ccpp_cosim.master.hil import swap_in_proxy
    from ccpp_cosim.master.spec import apply_values

    spec = load_system(systems.resolve(None))
    assert swap_in_proxy(spec, "/dev/null").step == spec.hil.step          # [hil] step
    fast = apply_values(spec, {"system.step": 0.02}, source="--step")
    assert swap_in_proxy(fast, "/dev/null").step == 0.02                    # --step wins
    slow = apply_values(spec, {"system.step": 1.5}, source="--step")
    with pytest.raises(SystemFileError, match=r"--step.*the rig accepts 1e-06 to 1 s"):
        swap_in_proxy(slow, "/dev/null")
