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
                        help="write the run into this folder (refused if it holds an earlier "
                             "run, unless --overwrite); default: a new folder "
                             "out/<system>/<system>-<date>-<time>, with out/<system>/latest "
                             "pointing at it")
    parser.add_argument("--overwrite", action="store_true",
                        help="let --out replace the earlier run in its folder")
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
    parser.add_argument("--parquet", action="store_true",
                        help="also write the results as Parquet (needs pyarrow)")
    parser.add_argument("--no-plots", action="store_true", help="write no plots")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    hil = parser.add_argument_group("hardware in the loop")
    hil.add_argument("--hil", metavar="PORT",
                     help="replace the system's [hil] components by the rig on PORT (a device "
                          "path or any pyserial URL, e.g. socket://127.0.0.1:5000)")
    hil.add_argument("--baud", type=int, default=None, help="serial baud rate of the rig link")
    hil.add_argument("--no-pacing", action="store_true",
                     help="do not align steps to the wall clock (for a lockstep emulator)")


def _setting(text: str) -> tuple[str, object]:
    """(name, value) of a ``--set NAME=VALUE``; the value parsed as a TOML value, else text."""
    import tomllib

    name, equals, raw = text.partition("=")
    name = name.strip()
    if not equals or "." not in name:
        raise ValueError(f"--set {text!r} is not component.variable=value")
    try:
        value = tomllib.loads(f"value = {raw.strip()}")["value"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return name, value


def _with_settings(spec: SystemSpec, settings: list[str]) -> SystemSpec:
    """The system with the ``--set`` values applied; every name that is not in it is reported
    at once (values are checked against their variables with the rest of the system, before
    the first step)."""
    from ccpp_cosim.master.errors import ConnectionCheckError
    from ccpp_cosim.master.spec import apply_values, event_index

    problems: list[str] = []
    values = {}
    for text in settings:
        try:
            name, value = _setting(text)
        except ValueError as error:
            problems.append(str(error))
            continue
        values[name] = value
    components = {c.name for c in spec.components}
    for name, value in values.items():
        owner = name.partition(".")[0]
        if owner == "system":
            if name not in ("system.step", "system.stop_time"):
                problems.append(f"--set {name}: only system.step and system.stop_time can be set")
            elif not (isinstance(value, (int, float)) and not isinstance(value, bool)
                      and value > 0):
                problems.append(f"--set {name} = {value!r} must be a positive number [s]")
        elif owner not in components:
            problems.append(f"--set {name}: the system has no component {owner!r} (it has: "
                            f"{', '.join(sorted(components))})")
        elif "@" in name:
            try:
                found = event_index(spec, name)
            except ValueError:
                found = None
            if found is None:
                times = sorted({f"{'.'.join(e.target)}@{e.time:g}" for e in spec.events})
                problems.append(f"--set {name}: no such event (events: "
                                f"{', '.join(times) or 'none'})")
    if problems:
        raise ConnectionCheckError(problems)
    return apply_values(spec, values, source="--set")


def _prepared(args: argparse.Namespace) -> SystemSpec:
    """The system to run: the file, the --set values and options, the rig swapped in."""
    from ccpp_cosim import systems
    from ccpp_cosim.master import load_system
    from ccpp_cosim.master.errors import SystemFileError
    from ccpp_cosim.master.spec import PlotSpec, apply_values

    if args.system and args.scenario:
        raise SystemFileError(None, "--scenario", "give a system or a scenario, not both")
    spec = load_system(systems.resolve(args.scenario or args.system))
    if args.set:
        spec = _with_settings(spec, args.set)
    if args.stop_time is not None:
        if not args.stop_time > spec.start_time:
            raise SystemFileError(None, "--stop-time", "must be after the start time")
        spec = apply_values(spec, {"system.stop_time": args.stop_time}, source="--stop-time")
    if args.step is not None:
        if not args.step > 0:
            raise SystemFileError(None, "--step", "must be positive")
        spec = apply_values(spec, {"system.step": args.step}, source="--step")
    if args.hil:
        from ccpp_cosim.master.hil import swap_in_proxy

        spec = swap_in_proxy(spec, args.hil, **({"baudrate": args.baud} if args.baud else {}))
    if args.stop_time is not None or args.step is not None:
        origins = dict(spec.origins)
        origins.update({"system.stop_time": "--stop-time"} if args.stop_time is not None else {})
        origins.update({"system.step": "--step"} if args.step is not None else {})
        spec = spec.with_changes(origins=origins)
    if args.plot and not args.no_plots:  # checked with the system, before the run
        signals = tuple(s.strip() for s in args.plot.split(",") if s.strip())
        spec = spec.with_changes(plots=spec.plots + (PlotSpec("selected signals", (signals,)),),
                                 origins={**spec.origins, f"plots[{len(spec.plots)}]": "--plot"})
    return spec


def run(args: argparse.Namespace) -> int:
    from ccpp_cosim import systems
    from ccpp_cosim.master import Simulation
    from ccpp_cosim.master.interrupts import catching_interrupts
    from ccpp_cosim.master.plot import default_panels, plot_spec
    from ccpp_cosim.master.records import can_create, explicit_out, new_run_folder, point_latest
    from ccpp_cosim.master.spec import PlotSpec

    if args.list:
        print("\n".join(systems.listing()))
        return 0
    spec = _prepared(args)
    pacer = None
    if args.hil:  # paced or not, the link's figures go into run.json
        from ccpp_cosim.hw.hil_pacer import HilPacer

        pacer = HilPacer(paced=not args.no_pacing, t_start=spec.start_time)
    # The output folder is checked before the FMUs load; a new run folder is made once the
    # system has passed its checks (a refused system leaves no empty folder).
    out = explicit_out(args.out, args.overwrite) if args.out is not None else None
    if out is None:
        can_create(Path("out") / spec.name, "the output folder")
    with catching_interrupts():  # Ctrl-C while the FMUs load ends as an interrupted run too
        simulation = Simulation(spec, mode=args.mode, fmu_dir=args.fmu_dir,
                                algorithm=args.algorithm)
        if out is None:
            try:
                out = new_run_folder(Path("out"), spec.name)
            except BaseException:
                simulation.close()
                raise
            point_latest(out)
        print(f"run folder: {out}")
        for note in simulation.notes:
            print(f"note: {note}")
        result = simulation.run(out, progress=not args.no_progress and sys.stderr.isatty(),
                                pacer=pacer, parquet=args.parquet)
    print(f"{spec.name}: {result.steps} steps to t = {result.end_time:g} s in "
          f"{result.wall_time:.2f} s wall: {result.init_time:.2f} s to load and initialise, "
          f"then {result.stepping_real_time_factor:.1f}x real time")
    if result.status == "terminated":
        print(f"ended early: {result.message}")
    if pacer is not None:
        print(f"pacing: {pacer.report().summary()}")
    print(f"results: {result.csv}")
    if result.parquet is not None:
        print(f"results: {result.parquet}")
    if not args.no_plots:
        figures = list(spec.plots)
        if not figures or args.plot == "":
            numeric = [(s, u) for s, u, kind in zip(result.signals, simulation.recorded_units,
                                                     simulation.recorded_columns)
                       if kind[0] != "String"]
            groups = default_panels([s for s, _ in numeric], [u for _, u in numeric])
            figures += [PlotSpec(f"{spec.name} ({k} of {len(groups)})" if len(groups) > 1
                                 else spec.name, tuple(map(tuple, panels)))
                        for k, panels in enumerate(groups, start=1)]
        for k, plot in enumerate(figures, start=1):
            print(f"plot: {plot_spec(result.csv, plot, out / f'{spec.name}-{k}.png', spec.events)}")
    return 0
