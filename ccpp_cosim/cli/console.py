"""``ccpp-cosim console``: run a system live, paced to the wall clock, from a browser panel."""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

NAME = "console"
HELP = ("the operator's console: run the system (or the rig) live from a front panel in the "
        "browser, every action recorded and written out as a replayable system file")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("system", nargs="?", help="system file (.toml/.json) or built-in name")
    parser.add_argument("--scenario", metavar="NAME",
                        help="built-in scenario whose system to run (its events are not "
                             "played: the operator's are)")
    run = parser.add_argument_group("the run")
    run.add_argument("--speed", type=float, default=1.0,
                     help="simulation speed over real time (simulation only)")
    run.add_argument("--paused", action="store_true",
                     help="start paused (single-step or resume from the panel; simulation only)")
    run.add_argument("--mode", choices=("fmu", "in-process"), default="fmu",
                     help="run components as FMUs through fmpy, or their models in process")
    run.add_argument("--fmu-dir", type=Path, default=None,
                     help="use prebuilt FMUs from this folder (ccpp-cosim build)")
    run.add_argument("--step", type=float, default=None, help="override the communication step [s]")
    run.add_argument("--set", metavar="NAME=VALUE", action="append", default=[],
                     help="set a parameter or start value, as for ccpp-cosim run")
    run.add_argument("--out", type=Path, default=None,
                     help="write the run into this folder (default: a new folder "
                          "out/<system>-console/<system>-console-<date>-<time>)")
    run.add_argument("--overwrite", action="store_true",
                     help="let --out replace the earlier run in its folder")
    rig = parser.add_argument_group("hardware in the loop")
    rig.add_argument("--hil", metavar="PORT",
                     help="the rig on PORT in place of the system's [hil] components (paced to "
                          "real time)")
    rig.add_argument("--baud", type=int, default=None, help="serial baud rate of the rig link")
    page = parser.add_argument_group("the panel and who may use it")
    page.add_argument("--port", type=int, default=5017, help="port of the panel (0: any free)")
    page.add_argument("--host", default="127.0.0.1",
                      help="address to serve on; other than 127.0.0.1 needs --token")
    page.add_argument("--token", default=None,
                      help="secret every page request must carry (?token=...); at least 16 "
                           "characters")
    page.add_argument("--silence", type=float, default=2.0,
                      help="seconds without a heartbeat after which the controlling page loses "
                           "control (with the rig in the loop: an emergency stop)")


def _options(args: argparse.Namespace, hil: str | None) -> argparse.Namespace:
    """The arguments ``ccpp-cosim run`` would get for this system."""
    return argparse.Namespace(system=args.system, scenario=args.scenario, set=args.set,
                              stop_time=None, step=args.step, hil=hil, baud=args.baud,
                              plot=None, no_plots=True)


def _check(args: argparse.Namespace) -> None:
    from ccpp_cosim.console.access import check_token
    from ccpp_cosim.console.commands import SPEED_FACTOR_MAX

    check_token(args.host, args.token)
    if not 0 <= args.port <= 65535:
        raise ValueError(f"--port {args.port}: must be 0 to 65535")
    if not (math.isfinite(args.speed) and 0 < args.speed <= SPEED_FACTOR_MAX):
        raise ValueError(f"--speed {args.speed!r}: must be above 0 and at most "
                         f"{SPEED_FACTOR_MAX:g} (x real time)")
    if args.hil and (args.speed != 1.0 or args.paused):
        raise ValueError("--speed and --paused are for simulation: the rig runs in real time")
    if not (math.isfinite(args.silence) and args.silence > 0):
        raise ValueError(f"--silence {args.silence!r}: must be a positive number of seconds")


def _replay_system(args: argparse.Namespace, spec):  # noqa: ANN001, ANN202
    """The simulated system the operator's run replays in: the rig's step and, for a rig
    run, the controller settings of the [hil] table."""
    from ccpp_cosim.cli.run import _prepared
    from ccpp_cosim.console.session import with_panel_outputs
    from ccpp_cosim.master.hil import with_component_settings

    simulated = _prepared(_options(args, None))
    if args.hil:
        simulated = with_component_settings(simulated)
    return with_panel_outputs(simulated.with_changes(step=spec.step, events=()))


def _run_folder(args: argparse.Namespace, name: str) -> Path:
    from ccpp_cosim.master.records import can_create, explicit_out, new_run_folder, point_latest

    if args.out is not None:
        return explicit_out(args.out, args.overwrite)
    can_create(Path("out") / name, "the output folder")
    out = new_run_folder(Path("out"), name)
    point_latest(out)
    return out


def open_console(args: argparse.Namespace):  # noqa: ANN201
    """(session, server) for parsed ``console`` arguments: the run built and the panel
    served, the stepping not yet started; ValueError (one line) for a bad option."""
    try:
        import bokeh  # noqa: F401
    except ImportError:
        raise ValueError("the console needs bokeh: pip install -e '.[console]'") from None
    from ccpp_cosim.cli.run import _prepared
    from ccpp_cosim.console.access import ControlSeat
    from ccpp_cosim.console.server import ConsoleServer
    from ccpp_cosim.console.session import ConsoleSession, check_system, with_panel_outputs

    _check(args)
    spec = with_panel_outputs(_prepared(_options(args, args.hil)))
    check_system(spec)
    replay_system = _replay_system(args, spec)
    out = _run_folder(args, f"{spec.name}-console")
    session = ConsoleSession(spec, out, replay_system=replay_system, mode=args.mode,
                             fmu_dir=args.fmu_dir, hil=bool(args.hil), speed=args.speed,
                             paused=args.paused, seat=ControlSeat(args.silence))
    try:
        server = ConsoleServer(session, args.host, args.port, args.token).start_in_thread()
    except BaseException:
        session.simulation.close()
        raise
    return session, server


def run(args: argparse.Namespace) -> int:
    try:
        session, server = open_console(args)
    except ValueError as error:
        print(f"ccpp-cosim console: error: {error}", file=sys.stderr)
        return 1
    print(f"run folder: {session.out_dir}")
    print(f"console: {server.url}", flush=True)
    session.start()
    try:
        while session.running():
            time.sleep(0.2)
    except KeyboardInterrupt:
        session.stop("interrupted (Ctrl-C)")
        session.join(30)
    finally:
        server.shutdown()
    if session.error is not None:
        raise session.error
    name = session.system.name
    print(f"{name}: stopped at t = {session.t:.6g} s; pacing: "
          f"{session.pacer.report().summary()}")
    print(f"results: {session.out_dir / (name + '.csv')}")
    print(f"replay: ccpp-cosim run {session.replay_path}")
    return 0
