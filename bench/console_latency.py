"""The console's latencies and its cost to the stepping thread, in a headless Chromium.

In one run, the default system in simulation paced to real time at its rig step (the ``[hil]``
step, 2 ms), armed and at 450 rpm:

- without a page: the pacing overruns (steps released more than 0.5 ms after their deadline);
- with the panel open in the headless browser: the same overruns, the page's update rate (the
  status line's changes, seen in the page), the time from a step's values being taken to the
  page painting them (the status line shows the step's time; the ring buffer has the wall time
  it was sampled), and the time from a click on the page to the command entering the
  controller (the session's record of when it applied it); and what the page costs: the CPU
  of the browser's processes, of the page's renderer per update drawn, and of the console's
  server thread (which shares the interpreter with the stepping thread).

The cases alternate (without, with, [with the earlier page,] without, ...) so that a change in
the machine's load falls on all; the load average is printed with each. ``--before DIR`` also
serves the page of an earlier tree (``git archive 0b8f450 | tar -x -C DIR``: its
``ccpp_cosim/console/panel.py``, on this tree's session) in the same run. ``--browser-nice N``
runs the browser at that niceness (an operator can start a browser so; the figures say so).
Targets (issue #17): updates >= 20 Hz, <= 100 ms to the screen, no added overruns.

    python bench/console_latency.py [--seconds 6] [--rounds 2] [--before DIR]
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import os
import re
import statistics
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ccpp_cosim.cli import parser
from ccpp_cosim.cli.console import open_console
from ccpp_cosim.console import server as console_server
from ccpp_cosim.console import session as console_session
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
TICK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(stat: Path) -> float:
    """User + system CPU [s] of a /proc/.../stat (0 if it is gone)."""
    try:
        fields = stat.read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / TICK


def descendants(pid: int) -> list[int]:
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError):
                continue
            children.setdefault(ppid, []).append(int(entry.name))
    found, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            found.append(child)
            todo.append(child)
    return found


def browser_cpu(panel: HeadlessPanel) -> float:
    return sum(cpu_seconds(Path(f"/proc/{pid}/stat"))
               for pid in descendants(panel.driver.service.process.pid))


def thread_cpu(name: str) -> float:
    ids = [t.native_id for t in threading.enumerate() if t.name == name]
    return cpu_seconds(Path(f"/proc/self/task/{ids[0]}/stat")) if ids else 0.0


def renice_browser(panel: HeadlessPanel, niceness: int | None) -> None:
    """Every thread of the browser's processes to ``niceness`` (Linux: per thread)."""
    if niceness is None:
        return
    root = panel.driver.service.process.pid
    for pid in [root, *descendants(root)]:
        for task in Path(f"/proc/{pid}/task").glob("*"):
            try:
                os.setpriority(os.PRIO_PROCESS, int(task.name), niceness)
            except OSError:
                pass


def start(out: Path, page: bool = False, niceness: int | None = None):
    """A console, its page open first if asked, stepped until its kernels are loaded."""
    args = parser().parse_args(["console", "--mode", "in-process", "--port", "0", "--out",
                                str(out), "--silence", "10"])
    session, server = open_console(args)
    panel = HeadlessPanel(server.url) if page else None
    if panel is not None:
        renice_browser(panel, niceness)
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
    return {"steps": steps, "late_steps": late, "late_fraction": late / max(1, steps),
            "load": os.getloadavg()[0]}


def without_page(out: Path, seconds: float) -> dict:
    session, server, _ = start(out)
    session.seat.claim("bench")
    drive(session, "bench")
    before = session.pacer.report()
    time.sleep(seconds)
    pacing = window(before, session.pacer.report())
    finish(session, server)
    pacing["priority"] = session.stepping_priority
    return pacing


def page_metric(panel: HeadlessPanel, name: str) -> float:
    """A CDP performance metric of the page (ProcessTime: its renderer's CPU [s])."""
    metrics = panel.driver.execute_cdp_cmd("Performance.getMetrics", {})["metrics"]
    return next(m["value"] for m in metrics if m["name"] == name)


def with_page(out: Path, seconds: float, make_document: Callable | None = None,
              niceness: int | None = None) -> tuple[dict, dict]:
    served = console_server.make_document
    if make_document is not None:
        console_server.make_document = make_document
    try:
        session, server, panel = start(out, page=True, niceness=niceness)
    finally:
        console_server.make_document = served
    try:
        client = panel.wait_for(lambda: session.seat.holder, 10, "the page to take the seat")
        drive(session, client)
        panel.driver.execute_cdp_cmd("Performance.enable", {})
        status = panel.find("status")
        panel.driver.execute_script(OBSERVE_JS, status)
        disarm = panel.find("disarm", "button")
        before = session.pacer.report()
        cpu_before = (browser_cpu(panel), page_metric(panel, "ProcessTime"),
                      thread_cpu("console-server"))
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
        elapsed = time.time() - started
        cpu = [(now - then) / elapsed for now, then in zip(
            (browser_cpu(panel), page_metric(panel, "ProcessTime"),
             thread_cpu("console-server")), cpu_before)]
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
    rate = (len(changes) - 1) / span
    return pacing, {"updates_hz": rate, "to_screen": to_screen, "click": clicks,
                    "browser_cores": cpu[0], "page_ms_per_update": 1e3 * cpu[1] / rate,
                    "server_cores": cpu[2]}


def summary(values: list[float]) -> str:
    if not values:
        return "none measured"
    ms = sorted(1e3 * v for v in values)
    return (f"median {statistics.median(ms):.1f} ms, 90th percentile "
            f"{ms[math.ceil(0.9 * len(ms)) - 1]:.1f} ms, max {ms[-1]:.1f} ms ({len(ms)})")


def earlier_page(tree: Path) -> Callable:
    """The make_document of the panel module in another tree (its own module name)."""
    path = tree / "ccpp_cosim" / "console" / "panel.py"
    if not path.is_file():
        raise SystemExit(f"console_latency: --before {tree}: no {path}")
    spec = importlib.util.spec_from_file_location("ccpp_console_panel_before", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.make_document


def late(reports: list[dict]) -> float:
    return sum(r["late_steps"] for r in reports) / max(1, sum(r["steps"] for r in reports))


def main() -> int:
    options = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    options.add_argument("--seconds", type=float, default=6.0)
    options.add_argument("--rounds", type=int, default=2)
    options.add_argument("--before", type=Path, default=None, metavar="DIR",
                         help="also serve the page of the tree in DIR, in the same run")
    options.add_argument("--browser-nice", type=int, default=None, metavar="N",
                         help="run the headless browser at niceness N")
    options.add_argument("--switch-interval", type=float, default=None, metavar="S",
                         help="the interpreter's switch interval while the console runs [s] "
                              f"(default: the console's, {console_session.SWITCH_INTERVAL:g})")
    options.add_argument("--stepping-nice", default=None, metavar="N|off",
                         help="the niceness the stepping thread asks for (default: the "
                              f"console's, {console_session.STEPPING_NICE}; off: as started)")
    args = options.parse_args()
    if args.switch_interval is not None:
        console_session.SWITCH_INTERVAL = args.switch_interval
    if args.stepping_nice is not None:
        console_session.STEPPING_NICE = (None if args.stepping_nice == "off"
                                         else int(args.stepping_nice))
    if (missing := chromium_available()) is not None:
        print(f"console_latency: no headless browser: {missing}", file=sys.stderr)
        return 1
    pages = {"this page": None}
    if args.before is not None:
        pages[f"page of {args.before}"] = earlier_page(args.before)
    results: dict[str, list[tuple[dict, dict]]] = {name: [] for name in pages}
    plain = []
    with tempfile.TemporaryDirectory() as scratch:
        root = Path(scratch)
        without_page(root / "warm", 1.0)  # compiled kernels loaded once, outside the figures
        for k in range(args.rounds):
            plain.append(without_page(root / f"plain{k}", args.seconds))
            for j, (name, make_document) in enumerate(pages.items()):
                results[name].append(with_page(root / f"page{k}-{j}", args.seconds,
                                               make_document, args.browser_nice))
    nice = "" if args.browser_nice is None else f", browser at nice {args.browser_nice}"
    print(f"default system, 2 ms step paced to real time, {args.seconds:g} s per case, "
          f"{args.rounds} rounds alternating{nice}, switch interval "
          f"{1e3 * console_session.SWITCH_INTERVAL:g} ms, stepping thread "
          f"{plain[0]['priority']}")
    print(f"  without a page: overruns "
          + ", ".join(f"{100 * r['late_fraction']:.2f} % (load {r['load']:.1f})" for r in plain)
          + f" of {', '.join(str(r['steps']) for r in plain)} steps")
    for name, runs in results.items():
        paced = [pacing for pacing, _ in runs]
        measured = [page for _, page in runs]
        print(f"  {name}:")
        print("    overruns " + ", ".join(f"{100 * r['late_fraction']:.2f} % (load "
                                         f"{r['load']:.1f})" for r in paced)
              + f"; with the page / without: {late(paced) / max(1e-9, late(plain)):.2f}x")
        print("    page updates: " + ", ".join(f"{p['updates_hz']:.1f} Hz" for p in measured)
              + " (target >= 20 Hz)")
        print("    step values to the screen: "
              f"{summary([v for p in measured for v in p['to_screen']])} (target <= 100 ms)")
        print(f"    click to the controller: "
              f"{summary([v for p in measured for v in p['click']])}")
        print("    CPU: browser " + ", ".join(f"{p['browser_cores']:.2f}" for p in measured)
              + " cores; page " + ", ".join(f"{p['page_ms_per_update']:.0f}" for p in measured)
              + " ms per update; server thread "
              + ", ".join(f"{p['server_cores']:.3f}" for p in measured) + " cores")
    return 0


if __name__ == "__main__":
    sys.exit(main())
