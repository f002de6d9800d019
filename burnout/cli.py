"""Entry point of the `burnout` tool: parses the subcommand and hands over.

Each subcommand lives in its own module under `burnout.commands` with
`add_parser(subparsers)` and `run(args) -> int`. Input errors (`sim.errors.InputError`,
bad flags) end in one line on stderr and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import NoReturn

from burnout.commands import modes, play, replay, run, scenarios, simulate, sweep
from sim.errors import InputError

COMMANDS = (scenarios, simulate, run, modes, sweep, replay, play)

# The library names the argument a bad value came in (InputError.origin), never a flag:
# these are the flags that feed those arguments, the same in every subcommand.
FLAG_OF_ARGUMENT = {
    "overrides": "--set",  # Scenario.with_overrides
    "preset": "--sensors",  # sim.instruments.build_instruments / InstrumentSuite.from_preset
    "extra_faults": "--sensor-faults",  # sim.instruments.build_instruments
}


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (no usage dump) with exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The full command-line parser."""
    parser = OneLineParser(prog="burnout", description=__doc__.splitlines()[0] if __doc__ else "")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    sub.required = True
    for cmd in COMMANDS:
        cmd.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the tool; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.run(args))
    except InputError as exc:
        print(f"burnout: error: {exc.renamed(FLAG_OF_ARGUMENT)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
