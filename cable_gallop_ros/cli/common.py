"""What every command group of ``cable-gallop`` shares: parser, JSON output, progress, angles."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

from ..errors import UserError
from ..mechanics.angles import angle_from_degrees, theta_from_direction
from ..report_json import json_ready


class CommandLineError(UserError):
    """A mistake in the command line; printed as one line."""


class Parser(argparse.ArgumentParser):
    """argparse with the one-line error format of every other user mistake."""

    def error(self, message: str) -> None:
        self.exit(2, f"cable-gallop: error: {self.prog}: {message} (see {self.prog} --help)\n")


def emit_json(obj: dict) -> None:
    """Print ``obj`` as one JSON document (inf as "inf", nan as null)."""
    print(json.dumps(json_ready(obj), indent=2, allow_nan=False))


def add_direction_options(parser: argparse.ArgumentParser) -> None:
    """--direction DEG (meteorological) and --theta DEG (the paper's angle)."""
    parser.add_argument(
        "--direction", type=float,
        help="meteorological wind direction [deg]: blowing from, clockwise from true north")
    parser.add_argument(
        "--theta", type=float, help="the paper's wind angle theta [deg] (instead of --direction)")


def theta_of(args: argparse.Namespace, chord_bearing: float) -> float:
    """Paper theta [rad] in [0, 2 pi) from --theta or --direction (meteorological, from)."""
    if args.theta is not None and args.direction is not None:
        raise CommandLineError("give either --direction or --theta, not both")
    if args.theta is None and args.direction is None:
        raise CommandLineError("give the wind direction with --direction DEG (or --theta DEG)")
    try:
        if args.theta is not None:
            return angle_from_degrees(args.theta, "--theta")
        return theta_from_direction(angle_from_degrees(args.direction, "--direction"),
                                    chord_bearing)
    except ValueError as exc:
        raise CommandLineError(str(exc)) from None


def finite_number(value: float, name: str, low: float = -math.inf, high: float = math.inf
                  ) -> float:
    """``value`` if finite and in [low, high], else a CommandLineError naming ``name``."""
    if not (math.isfinite(value) and low <= value <= high):
        bounds = " and ".join(text for text in (
            f">= {low:g}" if low > -math.inf else "", f"<= {high:g}" if high < math.inf else "")
            if text)
        raise CommandLineError(f"{name} must be a finite number{' ' + bounds if bounds else ''}"
                               f", got {value!r}")
    return value


def progress_printer(label: str):
    """A progress bar on stderr for long work (only on a terminal), or None: called with
    (done, total), or (done, None) while the total is not known yet (a count is shown, so
    the bar never jumps back from a guessed 100 %)."""
    if not sys.stderr.isatty():
        return None
    last = [0.0]

    def report(done: int, total: int | None) -> None:
        now = time.monotonic()
        if done == total or now - last[0] > 0.2:
            last[0] = now
            if total is None:  # still finding out how much there is: a count, no percent
                print(f"\r{label}: {done} solved, refining\x1b[K", end="", file=sys.stderr,
                      flush=True)
                return
            fraction = done / total if total else 1.0
            bar = "#" * int(30 * fraction)
            end = "\n" if done == total else ""
            print(f"\r{label} [{bar:<30}] {fraction:6.1%}\x1b[K", end=end, file=sys.stderr,
                  flush=True)

    return report


def archive_progress_printer(label: str):
    """Progress across many bags on stderr (only on a terminal): bar, rate, ETA; or None.

    Returns a callable(bytes_done, bytes_total, messages_done).
    """
    if not sys.stderr.isatty():
        return None
    started = time.monotonic()
    last = [0.0]

    def report(done: int, total: int, messages: int) -> None:
        now = time.monotonic()
        if done < total and now - last[0] < 0.2:
            return
        last[0] = now
        fraction = done / total if total else 1.0
        elapsed = max(now - started, 1e-9)
        eta = elapsed * (1.0 - fraction) / fraction if fraction > 0 else math.inf
        eta_text = "--:--" if not math.isfinite(eta) else f"{int(eta) // 60}:{int(eta) % 60:02d}"
        bar = "#" * int(30 * fraction)
        end = "\n" if done >= total else ""
        print(f"\r{label} [{bar:<30}] {fraction:6.1%} {messages / elapsed / 1e6:5.2f} M msg/s "
              f"ETA {eta_text}", end=end, file=sys.stderr, flush=True)

    return report
