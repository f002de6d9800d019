"""Entry point of the `burnout` tool: parses the subcommand and hands over.

Each subcommand lives in its own module under `burnout.commands` with
`add_parser(subparsers)` and `run(args) -> int`; heavy libraries (scipy, dask, rerun,
matplotlib) are imported inside `run`, so `burnout --help` and `burnout scenarios`
start at once. Input errors (`sim.errors.InputError`, bad flags) end in one line on
stderr and exit status 2, never a traceback. SIGINT and SIGTERM are handled from the
first line (`burnout.signals`).
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
from collections.abc import Sequence
from typing import NoReturn

from burnout.signals import StopRequest

COOPERATIVE = ("run",)  # commands that poll args.stop and finalise by themselves
# Commands whose every output is written and closed when they return: run as the program,
# they end without the interpreter's last full garbage collection (see `main`).
QUICK_EXIT = ("simulate",)

# The library names the argument a bad value came in (InputError.origin), never a flag:
# these are the flags that feed those arguments, the same in every subcommand.
FLAG_OF_ARGUMENT = {
    "overrides": "--set",  # Scenario.with_overrides
    "preset": "--sensors",  # sim.instruments.build_instruments / InstrumentSuite.from_preset
    "extra_faults": "--sensor-faults",  # sim.instruments.build_instruments
    "sensor_faults": "--sensor-faults",  # telemetry.run_config.RunConfig.sensor_faults
}


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (no usage dump) with exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def package_version() -> str:
    from importlib import metadata

    try:
        return metadata.version("burnout")
    except metadata.PackageNotFoundError:
        return "unknown"


class _Version(argparse.Action):
    """--version, reading the package metadata only when asked (start-up stays fast)."""

    def __call__(self, parser, namespace, values, option_string=None) -> NoReturn:
        print(f"burnout {package_version()}")
        parser.exit(0)
        raise AssertionError("unreachable")  # parser.exit raises SystemExit


# The subcommands, in the order `burnout --help` lists them: burnout.commands.<name>.
COMMANDS = ("scenarios", "simulate", "run", "modes", "sweep", "replay", "play")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The full command-line parser or, given `command` (one of COMMANDS), a parser with
    that subcommand alone: a command line naming its subcommand first builds, and imports
    for, no other (`run`'s help lists the MAVLink stream table, which loads pymavlink)."""
    import importlib

    parser = OneLineParser(prog="burnout", description=__doc__.splitlines()[0] if __doc__ else "")
    parser.add_argument("--version", action=_Version, nargs=0,
                        help="show the program's version number and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    sub.required = True
    for name in COMMANDS if command is None else (command,):
        importlib.import_module(f"burnout.commands.{name}").add_parser(sub)
    return parser


BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def pin_blas_threads() -> None:
    """One BLAS thread unless the environment says otherwise, set before numpy loads.

    Why: the models' matrices are small (5x5 to 17x17), where BLAS threads only spin
    (CPU the real-time loop and the programs beside it need), and OpenBLAS rounds the
    same product differently with another thread count, so the numbers of a seed would
    depend on the machine's cores. With one thread they do not (the golden tests pin
    it the same way, tests/conftest.py). No effect once numpy is loaded (a library
    caller's process keeps its own setting)."""
    if "numpy" not in sys.modules:
        for name in BLAS_THREAD_VARIABLES:
            os.environ.setdefault(name, "1")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the tool; returns the exit status."""
    pin_blas_threads()
    stop = StopRequest()
    previous = stop.install()
    try:
        from sim.errors import InputError

        as_program = argv is None
        argv = list(sys.argv[1:] if argv is None else argv)
        args = build_parser(argv[0] if argv and argv[0] in COMMANDS else None).parse_args(argv)
        args.stop = stop.cooperative() if args.command in COOPERATIVE else None
        if args.stop is None:
            stop.raising()
        try:
            status = int(args.run(args))
            if as_program and args.command in QUICK_EXIT:
                # Exempts the objects alive now (numba's, scipy's: about 1e6) from the
                # collection at interpreter exit: 0.05-0.1 s of a 60 s two-body run (0.9 s).
                gc.freeze()
            return status
        except InputError as exc:
            print(f"burnout: error: {exc.renamed(FLAG_OF_ARGUMENT)}", file=sys.stderr)
            return 2
    except KeyboardInterrupt:
        return 130
    finally:
        stop.restore(previous)


if __name__ == "__main__":
    sys.exit(main())
