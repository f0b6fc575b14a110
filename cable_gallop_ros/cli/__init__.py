"""The ``cable-gallop`` command.

Every subcommand prints a human-readable report, or one JSON object with
``--json`` (field names in the README). A user mistake (any
:class:`errors.UserError`: a bad file, parameter or argument) prints one line
``cable-gallop: error: ...`` on stderr and exits with status 2; anything else is a
bug and keeps its traceback (status 1).

Command groups, one module each: model commands (precompute, margin, sweep,
calibrate, aero-compare), bag commands (synth-wind, replay, recover), vibration commands
(synth-vibration, identify), figure commands (plot, report) and ROS commands (wind,
play, record, demo).
"""

from __future__ import annotations

import argparse
import os
import sys

from ..errors import UserError
from . import bag_commands, figure_commands, model_commands, ros_commands, vibration_commands
from .common import Parser

PROG = "cable-gallop"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = Parser(
        prog=PROG,
        description="Dry-galloping stability of stay cables: precompute models, query margins.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND",
                                parser_class=Parser)
    for group in (model_commands, ros_commands, bag_commands, vibration_commands,
                  figure_commands):
        group.add_parsers(sub)
    return parser


def _quiet_broken_pipe() -> int:
    """The reader (e.g. `head`) went away: stop quietly, as shell tools do (and keep the
    interpreter's final flush of stdout from failing again)."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    return 141


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    args.argv = argv
    try:
        status = args.func(args)
        sys.stdout.flush()
        return status
    except UserError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return _quiet_broken_pipe()
