"""``ccpp-cosim run``: run a system or scenario, write results and plots."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ccpp_cosim.master.spec import SystemSpec

NAME = "run"
HELP = "run a system file or built-in scenario (default: the CCPP default system)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("system", nargs="?", help="system file (.toml/.json) or built-in name")
    parser.add_argument("--scenario", metavar="NAME", help="built-in scenario to run")
    parser.add_argument("--list", action="store_true", help="list built-in systems and scenarios")
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default: out/<system name>)")
    parser.add_argument("--mode", choices=("fmu", "in-process"), default="fmu",
                        help="run components as FMUs through fmpy, or their models in process")
    parser.add_argument("--algorithm", choices=("jacobi", "gauss-seidel"), default=None,
                        help="override the system's stepping order")
    parser.add_argument("--stop-time", type=float, default=None, help="override stop time [s]")
    parser.add_argument("--step", type=float, default=None,
                        help="override the communication step [s]")
    parser.add_argument("--set", metavar="NAME=VALUE", action="append", default=[],
                        help="set a parameter or start value (bldc.mode=0), the value of an "
                             "event at its time (controller.speed_setpoint_rpm@0=600) or "
                             "system.step / system.stop_time; VALUE is written as in TOML "
                             "(600, 0.5, true, '\"text\"'); repeatable")
    parser.add_argument("--fmu-dir", type=Path, default=None,
                        help="use prebuilt FMUs from this folder (ccpp-cosim build)")
    parser.add_argument("--plot", metavar="SIGNALS", nargs="?", const="", default=None,
                        help="also plot these comma-separated signals (component.variable)")
    parser.add_argument("--no-plots", action="store_true", help="write no plots")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    hil = parser.add_argument_group("hardware in the loop")
    hil.add_argument("--hil", metavar="PORT",
                     help="replace the system's [hil] components by the rig on PORT (a device "
                          "path or any pyserial URL, e.g. socket://127.0.0.1:5000)")
    hil.add_argument("--baud", type=int, default=None, help="serial baud rate of the rig link")
    hil.add_argument("--no-pacing", action="store_true",
                     help="do not align steps to the wall clock (for a lockstep emulator)")


def _default_panels(signals: list[str]) -> list[list[str]]:
    panels: dict[str, list[str]] = {}
    for signal in signals:
        panels.setdefault(signal.partition(".")[0], []).append(signal)
    return [group[i:i + 6] for group in panels.values() for i in range(0, len(group), 6)][:8]


def _setting(text: str) -> tuple[str, object]:
    """(name, value) of a ``--set NAME=VALUE``; the value parsed as a TOML value, else text."""
    import tomllib

    from ccpp_cosim.master.errors import SystemFileError

    name, equals, raw = text.partition("=")
    name = name.strip()
    if not equals or "." not in name:
        raise SystemFileError(None, "--set", f"{text!r} is not component.variable=value")
    try:
        value = tomllib.loads(f"value = {raw.strip()}")["value"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return name, value


def _with_settings(spec: SystemSpec, settings: list[str]) -> SystemSpec:
    """The system with the ``--set`` values applied (a one-line error for a name that is not
    in it; a parameter a component lacks is refused when the component is set up)."""
    from ccpp_cosim.master.errors import SystemFileError
    from ccpp_cosim.master.spec import apply_values, event_index

    values = dict(_setting(text) for text in settings)
    components = {c.name for c in spec.components}
    for name, value in values.items():
        owner = name.partition(".")[0]
        if owner == "system":
            if name not in ("system.step", "system.stop_time"):
                raise SystemFileError(None, "--set", f"{name}: only system.step and "
                                      "system.stop_time can be set")
            if not (isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0):
                raise SystemFileError(None, "--set", f"{name} = {value!r} must be a positive "
                                      "number [s]")
        elif owner not in components:
            raise SystemFileError(None, "--set", f"{name}: the system has no component "
                                  f"{owner!r} (it has: {', '.join(sorted(components))})")
        elif "@" in name:
            try:
                found = event_index(spec, name)
            except ValueError:
                found = None
            if found is None:
                times = sorted({f"{'.'.join(e.target)}@{e.time:g}" for e in spec.events})
                raise SystemFileError(None, "--set", f"{name}: no such event (events: "
                                      f"{', '.join(times) or 'none'})")
    return apply_values(spec, values)


def run(args: argparse.Namespace) -> int:
    from ccpp_cosim import systems
    from ccpp_cosim.master import Simulation, load_system
    from ccpp_cosim.master.errors import SystemFileError
    from ccpp_cosim.master.plot import plot_spec
    from ccpp_cosim.master.spec import PlotSpec

    if args.list:
        print("\n".join(systems.listing()))
        return 0
    if args.system and args.scenario:
        raise SystemFileError(None, "--scenario", "give a system or a scenario, not both")
    spec = load_system(systems.resolve(args.scenario or args.system))
    if args.set:
        spec = _with_settings(spec, args.set)
    changes = {}
    if args.stop_time is not None:
        if not args.stop_time > spec.start_time:
            raise SystemFileError(None, "--stop-time", "must be after the start time")
        changes["stop_time"] = args.stop_time
    if args.step is not None:
        if not args.step > 0:
            raise SystemFileError(None, "--step", "must be positive")
        changes["step"] = args.step
    spec = spec.with_changes(**changes) if changes else spec
    pacer = None
    if args.hil:
        from ccpp_cosim.hw.pacing import WallClockPacer
        from ccpp_cosim.master.hil import swap_in_proxy

        spec = swap_in_proxy(spec, args.hil, **({"baudrate": args.baud} if args.baud else {}))
        pacer = None if args.no_pacing else WallClockPacer(t_start=spec.start_time)
    out = args.out or Path("out") / spec.name
    simulation = Simulation(spec, mode=args.mode, fmu_dir=args.fmu_dir, algorithm=args.algorithm)
    result = simulation.run(out, progress=not args.no_progress and sys.stderr.isatty(),
                            pacer=pacer)
    print(f"{spec.name}: {result.steps} steps to t = {result.end_time:g} s in "
          f"{result.wall_time:.2f} s wall: {result.init_time:.2f} s to load and initialise, "
          f"then {result.stepping_real_time_factor:.1f}x real time")
    if pacer is not None:
        print(f"pacing: {pacer.report().summary()}")
    print(f"results: {result.csv}")
    if not args.no_plots:
        figures = list(spec.plots)
        if args.plot:
            figures.append(PlotSpec("selected signals", (tuple(args.plot.split(",")),)))
        elif not figures or args.plot == "":
            figures.append(PlotSpec(spec.name, tuple(map(tuple, _default_panels(result.signals)))))
        for k, plot in enumerate(figures, start=1):
            print(f"plot: {plot_spec(result.csv, plot, out / f'{spec.name}-{k}.png')}")
    return 0
