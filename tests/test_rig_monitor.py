"""The link's live figures and the operator's controls, against the rig emulator over a pty.

Truth is what the emulator did (frames it dropped, its state and outputs) and what the proxy
was asked to do, never the monitor's own arithmetic: the counts must equal the injected faults,
the round-trip percentiles the sorted samples, and an emergency stop or a disarm from another
thread must leave the emulator's outputs safe while the stepping thread is still running.
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading

import numpy as np
import pytest

from ccpp_cosim.hw import monitor as link_monitor
from ccpp_cosim.hw.emulator import FaultPlan
from ccpp_cosim.hw.hil_pacer import HilPacer
from ccpp_cosim.hw.monitor import RTT_BIN_EDGES, RoundTrips
from ccpp_cosim.hw.proxy import RigFault
from ccpp_cosim.hw.states import RigState

from test_hw_pacing import FakeClock
from test_hw_proxy import (DT, REPO, driven_proxy, rig, rig_is_safe, start_cli_emulator,
                           stop_cli_emulator, wait_for)


def test_round_trip_percentiles_are_the_sorted_samples_to_one_bin() -> None:
    rng = np.random.default_rng(7)
    samples = np.concatenate([rng.gamma(4.0, 2.5e-4, 5000), [0.0123, 0.4, 2.5]])
    trips = RoundTrips()
    for x in samples:
        trips.add(float(x))
    ordered = np.sort(samples)
    for fraction, got in zip((0.5, 0.99, 0.999), trips.percentiles((0.5, 0.99, 0.999))):
        exact = ordered[int(np.ceil(fraction * len(samples))) - 1]
        upper = RTT_BIN_EDGES[np.searchsorted(RTT_BIN_EDGES, exact)]
        assert exact <= got <= upper, fraction
    assert trips.percentiles((1.0,)) == (2.5,)                # beyond the last bin: the largest
    assert trips.mean == pytest.approx(samples.mean()) and trips.max == 2.5
    assert trips.std == pytest.approx(samples.std(), rel=1e-9)


def test_snapshot_counts_what_the_emulator_injected() -> None:
    steps = 60
    with rig(FaultPlan(drop_every=7)) as emulator:
        proxy = driven_proxy(emulator.device, timeout=0.05, retries=2)
        for k in range(steps):
            proxy.step(k * DT, DT)
        live = proxy.monitor.snapshot()
        dropped = emulator.injected["drop"]
        link = proxy.link
        proxy.terminate()
    assert dropped > 0
    assert live.steps == steps and live.missed_steps == 0 and live.armed and live.open
    # every dropped reply cost one timeout and one resend and left one gap in the sequence
    assert live.retries == live.counters["timeouts"] == live.counters["gaps"] == dropped
    assert live.counters["crc_errors"] == live.counters["framing_errors"] == 0
    assert live.round_trip_min <= live.round_trip_p50 <= live.round_trip_p99 <= \
        live.round_trip_max + 1e-12
    assert live.round_trip_max >= 0.05           # a step with a resend waited a whole timeout
    assert live.rig_clock_lag is None            # a lockstep rig: its clock is the plant's
    final = link_monitor.latest().snapshot()
    assert not final.open and final.steps == steps and final.counters == link.counters.as_dict()


def test_a_reader_thread_never_sees_a_torn_or_older_snapshot() -> None:
    seen: list[tuple[int, int]] = []
    stop = threading.Event()
    with rig() as emulator:
        proxy = driven_proxy(emulator.device)
        monitor = proxy.monitor

        def poll() -> None:
            while not stop.is_set():
                snap = monitor.snapshot()
                seen.append((snap.steps, snap.counters.get("frames_sent", 0)))

        reader = threading.Thread(target=poll)
        reader.start()
        try:
            for k in range(200):
                proxy.step(k * DT, DT)
        finally:
            stop.set()
            reader.join(5)
        proxy.terminate()
    assert len(seen) > 50
    steps = [s for s, _ in seen]
    assert steps == sorted(steps) and steps[-1] > 100 and monitor.snapshot().steps == 200
    # frames sent, as published with the step count: the handshake's HELLO and HEARTBEAT, then
    # one ARM and one COMMAND in the first step and one COMMAND in each next one
    assert all(sent == (2 if s == 0 else 3 + s) for s, sent in seen)


def test_emergency_stop_from_another_thread_makes_the_rig_safe_at_once() -> None:
    with rig() as emulator:
        proxy = driven_proxy(emulator.device)
        for k in range(5):
            proxy.step(k * DT, DT)
        assert emulator.snapshot().command.enable
        assert threading.Thread(target=proxy.emergency_stop, args=("console button",)).start() \
            is None
        # the stepping thread has not stepped since: the SAFE came from the other thread
        assert wait_for(lambda: rig_is_safe(emulator), 1.0)
        assert not proxy.arm()                       # no re-arming after an emergency stop
        with pytest.raises(RigFault, match=r"emergency stop .*console button"):
            proxy.step(5 * DT, DT)
        assert rig_is_safe(emulator) and proxy.link is None
        assert proxy.monitor.snapshot().stop_requested == "console button"


def test_disarm_holds_the_rig_safe_while_the_run_goes_on_and_arm_resumes_it() -> None:
    with rig() as emulator:
        proxy = driven_proxy(emulator.device)
        for k in range(5):
            proxy.step(k * DT, DT)
        assert proxy.disarm()
        assert wait_for(lambda: rig_is_safe(emulator), 1.0)
        for k in range(5, 10):
            proxy.step(k * DT, DT)
            assert proxy.link_ok and proxy.rig_state == RigState.IDLE
            assert rig_is_safe(emulator)
        assert proxy.monitor.snapshot().held
        assert proxy.arm()
        proxy.step(10 * DT, DT)
        assert proxy.rig_state == RigState.RUNNING and emulator.snapshot().command.enable
        proxy.terminate()
        assert wait_for(lambda: rig_is_safe(emulator))


def test_the_hil_pacer_reports_the_links_it_saw_paced_or_not() -> None:
    with rig() as emulator:
        pacer = HilPacer(paced=False)
        proxy = driven_proxy(emulator.device)
        pacer.start()
        for k in range(20):
            proxy.step(k * DT, DT)
            pacer.wait((k + 1) * DT)
        proxy.terminate()
    record = json.loads(json.dumps(pacer.report().as_dict()))
    assert record["paced"] is False and record["steps"] == 20
    (link,) = record["links"]
    assert link["port"] == emulator.device and link["steps"] == 20
    assert link["missed_steps"] == 0 and 0 < link["round_trip_mean"] <= link["round_trip_max"]


def test_a_paced_run_gives_its_late_steps_to_the_live_snapshot() -> None:
    clock = FakeClock()
    with rig() as emulator:
        pacer = HilPacer(clock=clock, sleep=clock.sleep)     # made before the run's links open
        proxy = driven_proxy(emulator.device)
        pacer.start()
        for k in range(10):
            proxy.step(k * DT, DT)
            clock.compute(0.002 if k != 4 else 0.05)   # step 5 computes for 50 ms
            pacer.wait((k + 1) * DT)
        live = proxy.monitor.snapshot()
        proxy.terminate()
    # step 5 ends 40 ms late, each next one 8 ms less (2 ms of computing in a 10 ms step):
    # steps 5-9 late, step 10 on time
    assert live.paced and live.paced_steps == 10
    assert live.late_steps == pacer.report().pacing.late_steps == 5
    assert live.worst_lateness == pytest.approx(0.040, abs=1e-4)


@pytest.mark.parametrize("mode", ["fmu", "in-process"])
def test_every_hil_run_records_its_link_in_run_json(mode: str, tmp_path) -> None:
    process, device = start_cli_emulator()
    try:
        done = subprocess.run(
            [sys.executable, "-m", "ccpp_cosim.cli", "run", "--hil", device, "--no-pacing",
             "--mode", mode, "--stop-time", "0.1", "--out", str(tmp_path / "run"), "--no-plots",
             "--no-progress"], cwd=REPO, capture_output=True, text=True, timeout=600)
    finally:
        err = stop_cli_emulator(process)
    assert done.returncode == 0, done.stderr
    record = json.loads((tmp_path / "run" / "run.json").read_text())
    pacing = record["pacing"]
    assert pacing["paced"] is False and pacing["steps"] == record["steps"] == 50   # 2 ms steps
    (link,) = pacing["links"]
    assert link["port"] == device and link["steps"] == 50 and link["missed_steps"] == 0
    assert not link["open"] and link["rig_state"] == RigState.IDLE     # SAFE at the end
    # the emulator received what the host sent: HELLO, HEARTBEAT, ARM, 50 COMMANDs, SAFE and a
    # resend for each timeout (the [hil] table's 50 ms may pass on a loaded machine)
    counters = link["counters"]
    assert counters["frames_sent"] == 54 + link["retries"]
    assert link["retries"] == counters["timeouts"]
    assert f"frames received {counters['frames_sent']}," in err, err
    assert "round trip mean" in done.stdout
