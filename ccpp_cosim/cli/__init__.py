"""The ``ccpp-cosim`` command. Each sub-command is a module of this package that defines
``NAME``, ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``; they are found by name,
so adding one is adding a file."""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from collections.abc import Sequence
from types import ModuleType

from ccpp_cosim import __version__

EXIT_OK, EXIT_ERROR, EXIT_INTERRUPTED = 0, 1, 130


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows a default only where there is one and the help text does not already say it."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if action.default in (None, False, argparse.SUPPRESS) or "default" in text:
            return text
        return super()._get_help_string(action)


def _commands() -> list[ModuleType]:
    modules = []
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        if all(hasattr(module, attr) for attr in ("NAME", "HELP", "add_arguments", "run")):
            modules.append(module)
    return modules


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(
        prog="ccpp-cosim",
        description="FMI co-simulation of a cyclic and collective pitch propeller (CCPP): "
                    "build the FMUs, run systems and scenarios, drive the rig in the loop.")
    top.add_argument("--version", action="version", version=f"ccpp-cosim {__version__}")
    top.add_argument("--debug", action="store_true",
                     help="show the traceback of an error instead of its one-line message")
    sub = top.add_subparsers(dest="command", metavar="COMMAND")
    for module in _commands():
        command = sub.add_parser(module.NAME, help=module.HELP, description=module.HELP,
                                 formatter_class=_HelpFormatter)
        module.add_arguments(command)
        command.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                             help="show the traceback of an error instead of its message")
        command.set_defaults(handler=module.run)
    return top


def main(argv: Sequence[str] | None = None) -> int:
    """Run a sub-command. Every problem a user can cause ends as one line on stderr (exit 1);
    an interruption (SIGINT, SIGTERM) as one line and exit 130; ``--debug`` shows tracebacks."""
    from ccpp_cosim.build import BuildError
    from ccpp_cosim.master.errors import MasterError, SimulationInterrupted

    args = parser().parse_args(argv)
    if getattr(args, "handler", None) is None:
        parser().print_help()
        return EXIT_ERROR
    try:
        return int(args.handler(args) or EXIT_OK)
    except SimulationInterrupted as error:
        if args.debug:
            raise
        print(f"ccpp-cosim: {error}; results up to then are on disk", file=sys.stderr)
        return EXIT_INTERRUPTED
    except KeyboardInterrupt:
        if args.debug:
            raise
        print("ccpp-cosim: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (MasterError, BuildError) as error:
        if args.debug:
            raise
        print(f"ccpp-cosim: error: {error}", file=sys.stderr)
        return EXIT_ERROR
    except OSError as error:
        if args.debug:
            raise
        where = f"{error.filename}: " if error.filename else ""
        print(f"ccpp-cosim: error: {where}{error.strerror or error}", file=sys.stderr)
        return EXIT_ERROR
    except Exception as error:
        if args.debug:
            raise
        text = " ".join(str(error).split())
        print(f"ccpp-cosim: internal error: {type(error).__name__}: {text} (--debug shows "
              "where)", file=sys.stderr)
        return EXIT_ERROR


def console_main() -> None:
    """The ``ccpp-cosim`` entry point: :func:`main`, then an exit that skips the native exit
    handlers of loaded FMU libraries (see ccpp_cosim.master.components.exit_process)."""
    from ccpp_cosim.master.components import exit_process

    exit_process(main())


if __name__ == "__main__":
    console_main()
