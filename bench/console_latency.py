"""The console's latencies and its cost to the stepping thread, in a headless Chromium.

In one run, the default system in simulation paced to real time at its rig step (the ``[hil]``
step, 2 ms), armed and at 450 rpm:

- without a page: the pacing overruns (steps released more than 0.5 ms after their deadline);
- with the panel open in the headless browser: the same overruns, the page's update rate (the
  status line's changes, seen in the page), the time from a step's values being taken to the
  page painting them (the status line shows the step's time; the ring buffer has the wall time
  it was sampled), and the time from a click on the page to the command entering the
  controller (the session's record of when it applied it).

The two cases alternate (without, with, without, with) so that a change in the machine's load
falls on both. Targets (issue #17): updates ≥ 20 Hz, ≤ 100 ms to the screen, no added overruns.

    python bench/console_latency.py [--seconds 6] [--rounds 2]
"""

from __future__ import annotations

import argparse
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ccpp_cosim.cli import parser
from ccpp_cosim.cli.console import open_console
from ccpp_cosim.console.browser import HeadlessPanel, chromium_available
from ccpp_cosim.console.commands import checked

# Stamps, at the next paint, every change of the status line: (Date.now() [ms], text).
OBSERVE_JS = """
window.__changes = []
const status = arguments[0].shadowRoot || arguments[0]
new MutationObserver(() => {
  const text = status.textContent
  requestAnimationFrame(() => window.__changes.push([Date.now(), text]))
}).observe(status, {subtree: true, childList: true, characterData: true})
"""
CLICK_JS = "const t = Date.now(); arguments[0].click(); return t"


def start(out: Path, page: bool = False):
    """A console, its page open first if asked, stepped until its kernels are loaded."""
    args = parser().parse_args(["console", "--mode", "in-process", "--port", "0", "--out",
                                str(out), "--silence", "10"])
    session, server = open_console(args)
    panel = HeadlessPanel(server.url) if page else None
    session.start()
    while session.t < 0.05:
        time.sleep(0.02)
    return session, server, panel


def drive(session, client: str) -> None:
    for name, values in (("arm", {}), ("rpm", {"rpm": 450.0})):
        assert session.submit(checked(name, values, client)) is None


def finish(session, server) -> None:
    session.stop()
    session.join(60)
    server.shutdown()


def window(before, after) -> dict:
    """Pacing between two reports of one run: steps, late steps, their fraction."""
    steps = after.steps - before.steps
    late = after.late_steps - before.late_steps
    return {"steps": steps, "late_steps": late, "late_fraction": late / max(1, steps)}


def without_page(out: Path, seconds: float) -> dict:
    session, server, _ = start(out)
    session.seat.claim("bench")
    drive(session, "bench")
    before = session.pacer.report()
    time.sleep(seconds)
    pacing = window(before, session.pacer.report())
    finish(session, server)
    return pacing


def with_page(out: Path, seconds: float) -> tuple[dict, dict]:
    session, server, panel = start(out, page=True)
    try:
        client = panel.wait_for(lambda: session.seat.holder, 10, "the page to take the seat")
        drive(session, client)
        status = panel.find("status")
        panel.driver.execute_script(OBSERVE_JS, status)
        disarm = panel.find("disarm", "button")
        before = session.pacer.report()
        started = time.time()
        clicks = []
        while time.time() - started < seconds:
            time.sleep(0.3)
            if time.time() - started < 1.0 or time.time() - started > seconds - 0.5:
                continue
            done = sum(e.action == "disarm" for e in session.log)
            clicked = panel.driver.execute_script(CLICK_JS, disarm) / 1e3
            deadline = time.time() + 3.0
            while time.time() < deadline:
                entries = [e for e in session.log if e.action == "disarm"]
                if len(entries) > done:
                    clicks.append(entries[-1].wall - clicked)
                    break
                time.sleep(0.005)
            assert session.submit(checked("arm", {}, client)) is None
        pacing = window(before, session.pacer.report())
        changes = panel.driver.execute_script("return window.__changes")
        rows, _, _ = session.ring.since(0)
    finally:
        panel.close()
    finish(session, server)
    wall_of = dict(zip(np.round(rows[:, 0], 6), rows[:, 1]))
    to_screen = []
    for painted, text in changes:
        match = re.search(r"t = ([0-9.]+) s", text)
        wall = wall_of.get(round(float(match.group(1)), 3)) if match else None
        if wall is not None:
            to_screen.append(painted / 1e3 - wall)
    span = (changes[-1][0] - changes[0][0]) / 1e3 if len(changes) > 1 else float("nan")
    return pacing, {"updates_hz": (len(changes) - 1) / span, "to_screen": to_screen,
                    "click": clicks}


def summary(values: list[float]) -> str:
    if not values:
        return "none measured"
    ms = sorted(1e3 * v for v in values)
    return (f"median {statistics.median(ms):.1f} ms, 90th percentile "
            f"{ms[int(0.9 * (len(ms) - 1))]:.1f} ms, max {ms[-1]:.1f} ms ({len(ms)})")


def main() -> int:
    options = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    options.add_argument("--seconds", type=float, default=6.0)
    options.add_argument("--rounds", type=int, default=2)
    args = options.parse_args()
    if (missing := chromium_available()) is not None:
        print(f"console_latency: no headless browser: {missing}", file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory() as scratch:
        root = Path(scratch)
        without_page(root / "warm", 1.0)  # compiled kernels loaded once, outside the figures
        plain, paged, pages = [], [], []
        for k in range(args.rounds):
            plain.append(without_page(root / f"plain{k}", args.seconds))
            pacing, page = with_page(root / f"page{k}", args.seconds)
            paged.append(pacing)
            pages.append(page)
    print(f"default system, 2 ms step paced to real time, {args.seconds:g} s per case, "
          f"{args.rounds} rounds alternating")
    for name, reports in (("without a page", plain), ("with the panel open", paged)):
        late = [100 * r["late_fraction"] for r in reports]
        print(f"  {name:20s} overruns {', '.join(f'{v:.2f} %' for v in late)} of "
              f"{', '.join(str(r['steps']) for r in reports)} steps")
    ratio = (sum(r["late_steps"] for r in paged) / max(1, sum(r["steps"] for r in paged))) / \
        max(1e-9, sum(r["late_steps"] for r in plain) / max(1, sum(r["steps"] for r in plain)))
    print(f"  overruns with the page / without: {ratio:.2f}x")
    rates = ", ".join(f"{p['updates_hz']:.1f} Hz" for p in pages)
    print(f"  page updates: {rates} (target >= 20 Hz)")
    print(f"  step values to the screen: {summary([v for p in pages for v in p['to_screen']])}"
          " (target <= 100 ms)")
    print(f"  click to the controller: {summary([v for p in pages for v in p['click']])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
