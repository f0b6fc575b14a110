"""The load cell: a stay's cable force measured directly, beside the vibration method.

A load cell (or a strain gauge reduced to a force) at an anchorage publishes
geometry_msgs/msg/WrenchStamped: sensor_msgs has no force type, and of the two candidates
(std_msgs/msg/Float64, WrenchStamped) only the stamped one carries the sample time and
the sensor frame. The header stamp is what places a reading in an analysis window (the
node and the replay average the force over the accelerometer's window by stamp, and a bag
replayed later must give the same averages), and a bare Float64 would leave the time to
whenever the message arrived. The force is the component ``axis`` of ``wrench.force``
[N], tension positive; the torque is ignored.

Per stay (``stays.<stay>.load_cell.*``, at most one, with the stay's accelerometer):
each reading is validated (:data:`REJECT_REASONS`: not finite, negative, above
``max_force``, out of order; the node adds malformed payloads and readings before
/clock), kept in one-second bins, and averaged over each analysis window of the stay's
accelerometers (:meth:`LoadCell.window_force`); the window's force is compared with the
vibration-method tension of the same window at the load cell's anchorage
(:func:`compare`). They *agree* when the difference is within two combined standard
uncertainties or within ``tension_tolerance`` of the vibration tension, the rule the
accelerometer applies to the tension against the design. The force is published as
``<stay>/measured_force`` [N] (:data:`LOAD_CELL`'s outputs), and /diagnostics shows both
values, their difference and whether they agree.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

from ..bag.encoding import WRENCH_TYPE, decode_wrench_force
from ..parameter_schema import Parameter, entry
from . import SensorKind

NAME = "load_cell"
NS_PER_S = 1_000_000_000
AXES = ("x", "y", "z")
ANCHORAGES = ("lower", "upper")
#: Why a reading is rejected (the node counts "malformed" and "no_clock" besides).
REJECT_REASONS = ("not_finite", "negative", "above_limit", "out_of_order")
#: Why a window's force is withheld (no comparison in that window).
WINDOW_REJECT_REASONS = ("no_samples", "wrong_rate")
#: The per-stay output: the load cell's force averaged over the analysis window [N].
MEASURED_FORCE = "measured_force"


def _entry(key: str, kind: type, default, description: str, unit: str = "", low=None,
           high=None, choices=()) -> Parameter:
    return entry(f"{NAME}.{key}", kind, default, description, unit, low, high, choices,
                 read_only=True, section="stay")


SCHEMA: tuple[Parameter, ...] = (
    _entry("topic", str, "", "geometry_msgs/msg/WrenchStamped topic of the stay's load cell "
           "(header stamp = sample time; the force along axis, tension positive); '' = no "
           "load cell (needs the stay's accelerometer: averaged over its windows)"),
    _entry("axis", str, "x", "the component of wrench.force that is the cable force",
           choices=AXES),
    _entry("anchorage", str, "lower", "the anchorage whose static tension the load cell "
           "reads (compared with the vibration method's tension there)", choices=ANCHORAGES),
    _entry("rate", float, 10.0, "nominal sample rate", "Hz", 0.01, 10000.0),
    _entry("rate_tolerance", float, 0.05, "largest relative deviation of the measured rate "
           "over a window from rate (more: the window's force withheld)", "", 0.001, 0.5),
    _entry("stale_timeout", float, 5.0, "the load cell is stale (its status WARN) after "
           "this long without an accepted reading", "s", 0.01, 3600.0),
    _entry("max_force", float, 5.0e7, "larger readings are rejected (above_limit)", "N",
           1.0, 1.0e10),
    _entry("uncertainty", float, 0.01, "relative standard uncertainty of the load cell's "
           "calibration (combined with the reading's scatter and the vibration tension's "
           "sigma)", "", 0.0, 0.5),
    _entry("tension_tolerance", float, 0.05, "WARN when the window's force differs from the "
           "vibration tension by more than this fraction (beyond 2 combined sigma)", "",
           0.001, 0.5),
)


def problems(label: str, values: dict) -> list[str]:
    """The problems of one load cell's values together (``label``:
    ``stays.<stay>.<prefix>``): a stale_timeout no longer than the time between two
    readings at its rate would make it stale between every pair of readings."""
    if values["stale_timeout"] * values["rate"] <= 1.0:
        return [f"{label}stale_timeout = {values['stale_timeout']!r} s must exceed the "
                f"{1.0 / values['rate']:g} s between readings at {label}rate = "
                f"{values['rate']!r} Hz"]
    return []


LOAD_CELL = SensorKind(
    name=NAME, title="load cell", max_count=1, schema=SCHEMA, message_type=WRENCH_TYPE,
    decode=decode_wrench_force, received="received load cell messages",
    counters=REJECT_REASONS + ("malformed", "no_clock"), outputs=(MEASURED_FORCE,),
    problems=problems, needs="accelerometer")


@dataclass(frozen=True)
class LoadCellSettings:
    """One load cell's settings (the parameters ``load_cell.*`` without their prefix;
    units as there: Hz, s, N)."""

    topic: str
    axis: str = "x"
    anchorage: str = "lower"
    rate: float = 10.0
    rate_tolerance: float = 0.05
    stale_timeout: float = 5.0
    max_force: float = 5.0e7
    uncertainty: float = 0.01
    tension_tolerance: float = 0.05

    @classmethod
    def from_values(cls, values: dict) -> LoadCellSettings:
        """From the load cell's parameters (keys without the prefix; others ignored)."""
        return cls(**{k: values[k] for k in cls.__dataclass_fields__ if k in values})


@dataclass(frozen=True)
class ForceWindow:
    """The load cell over one analysis window.

    Attributes:
        start_ns, end_ns: the window [ns].
        force: mean force [N] (nan when withheld); scatter: standard deviation of the
            readings [N]; samples: readings in the window.
        rate: their measured rate [Hz] (samples / window length).
        reason: why the force is withheld ("" when it is not): no_samples, wrong_rate.
    """

    start_ns: int
    end_ns: int
    force: float
    scatter: float
    samples: int
    rate: float
    reason: str = ""


@dataclass(frozen=True)
class ForceComparison:
    """The load cell's force against the vibration-method tension of the same window.

    Attributes:
        force, force_sigma: the window's mean force and its standard uncertainty [N]
            (calibration ``uncertainty`` x force, and the readings' scatter / sqrt(n)).
        tension, tension_sigma: the vibration tension at the load cell's anchorage and its
            standard uncertainty [N].
        difference, difference_sigma: force - tension and its combined standard
            uncertainty [N]; ratio: difference / tension [-].
        agree: within 2 difference_sigma or within tension_tolerance x tension.
        anchorage: "lower" or "upper".
    """

    force: float
    force_sigma: float
    tension: float
    tension_sigma: float
    difference: float
    difference_sigma: float
    ratio: float
    agree: bool
    anchorage: str

    def text(self) -> str:
        """One line: both values, the difference and the verdict."""
        return (f"load cell {self.force:.0f} N, vibration tension {self.tension:.0f} N "
                f"({self.anchorage} anchorage): difference {100 * self.ratio:+.2f} +/- "
                f"{100 * self.difference_sigma / self.tension:.2f} %"
                + ("" if self.agree else ", they disagree"))


def compare(window: ForceWindow, tension: float, tension_sigma: float,
            settings: LoadCellSettings) -> ForceComparison | None:
    """The comparison of a window's force with the vibration tension ``tension`` [N]
    (standard uncertainty ``tension_sigma`` [N]) at the load cell's anchorage; None when
    the window's force is withheld or the tension is not finite."""
    if window.reason or not (math.isfinite(tension) and tension > 0.0):
        return None
    force_sigma = math.hypot(settings.uncertainty * window.force,
                             window.scatter / math.sqrt(window.samples))
    sigma = math.hypot(force_sigma, tension_sigma if math.isfinite(tension_sigma) else 0.0)
    difference = window.force - tension
    agree = abs(difference) <= max(2.0 * sigma, settings.tension_tolerance * tension)
    return ForceComparison(window.force, force_sigma, tension, tension_sigma, difference,
                           sigma, difference / tension, agree, settings.anchorage)


def anchorage_tension(estimate, anchorage: str) -> tuple[float, float]:
    """(tension [N], standard uncertainty [N]) at ``anchorage`` of a vibration-method
    tension estimate (:class:`vibration.tension.TensionEstimate`: its lower_tension or
    upper_tension; the sigma is the mean tension's scaled by their ratio, as every static
    tension of the fitted catenary moves with the one fitted length)."""
    value = estimate.lower_tension if anchorage == "lower" else estimate.upper_tension
    return value, estimate.tension_sigma * value / estimate.tension


@dataclass
class LoadCell:
    """One stay's load cell: validated readings in one-second bins, averaged per window.

    Args:
        name: the stay; settings: the load cell's.
        horizon: how long readings are kept [s] (the node keeps two of the longest windows:
            a window is averaged when its analysis is done, after it was cut).

    Attributes:
        accepted, rejected: counters of readings (rejected by reason, :data:`REJECT_REASONS`).
        malformed, no_clock: payloads that did not decode, readings before /clock (the node).
        lost: messages that never reached the node (its count of sequence gaps).
        windows, windows_withheld: windows averaged, and withheld by reason.
        last_force, last_ns: the latest accepted reading [N] and its stamp [ns].
        last: the latest window's force and its comparison (None before the first window).
    """

    name: str
    settings: LoadCellSettings
    horizon: float = 21600.0
    accepted: int = 0
    rejected: dict[str, int] = field(default_factory=lambda: dict.fromkeys(REJECT_REASONS, 0))
    malformed: int = 0
    no_clock: int = 0
    lost: int = 0
    windows: int = 0
    windows_withheld: dict[str, int] = field(
        default_factory=lambda: dict.fromkeys(WINDOW_REJECT_REASONS, 0))
    last_force: float = math.nan
    last_ns: int | None = None
    last: tuple[ForceWindow, ForceComparison | None] | None = None
    # [second, n, sum, sum of squares] of (force - reference), oldest first
    _bins: deque = field(default_factory=deque)
    _reference: float | None = None

    kind = LOAD_CELL
    sensor = NAME

    @property
    def topic(self) -> str:
        """The load cell's topic as configured."""
        return self.settings.topic

    @property
    def key(self) -> str:
        """``<stay>/load_cell``: unique in the fleet."""
        return f"{self.name}/{self.sensor}"

    def feed(self, sample: tuple[int, float, float, float]) -> None:
        """One decoded reading: (header stamp [ns], force x, y, z [N]); counted and kept or
        rejected. Nothing here ever raises on bad data."""
        stamp_ns = sample[0]
        force = sample[1 + AXES.index(self.settings.axis)]
        if not math.isfinite(force):
            reason = "not_finite"
        elif force < 0.0:
            reason = "negative"
        elif force > self.settings.max_force:
            reason = "above_limit"
        elif self.last_ns is not None and stamp_ns <= self.last_ns:
            reason = "out_of_order"
        else:
            reason = ""
        if reason:
            self.rejected[reason] += 1
            return
        self.accepted += 1
        self.last_force, self.last_ns = force, stamp_ns
        if self._reference is None:
            self._reference = force  # sums of deviations from it: no cancellation
        x = force - self._reference
        second = stamp_ns // NS_PER_S
        bins = self._bins
        if bins and bins[-1][0] == second:
            last = bins[-1]
            last[1] += 1
            last[2] += x
            last[3] += x * x
        else:
            bins.append([second, 1, x, x * x])
        oldest = second - int(math.ceil(self.horizon))
        while bins[0][0] < oldest:
            bins.popleft()

    def window_force(self, start_ns: int, end_ns: int) -> ForceWindow:
        """The readings of the window [start_ns, end_ns] (whole seconds: the bins from the
        one holding ``start_ns`` to the one before ``end_ns``'s, so that windows a step
        apart never share a second): their mean and scatter, withheld without readings or
        at a rate more than ``rate_tolerance`` from ``rate``."""
        first, last = start_ns // NS_PER_S, end_ns // NS_PER_S
        n = total = squares = 0.0
        for second, count, s, s2 in self._bins:
            if first <= second < last:
                n += count
                total += s
                squares += s2
        length = max(last - first, 1)
        rate = n / length
        self.windows += 1
        reason = ""
        if n == 0:
            reason = "no_samples"
        elif abs(rate / self.settings.rate - 1.0) > self.settings.rate_tolerance:
            reason = "wrong_rate"
        if reason:
            self.windows_withheld[reason] += 1
            return ForceWindow(start_ns, end_ns, math.nan, math.nan, int(n), rate, reason)
        mean = total / n
        scatter = math.sqrt(max(squares / n - mean * mean, 0.0))
        return ForceWindow(start_ns, end_ns, self._reference + mean, scatter, int(n), rate)

    def stale(self, now_ns: int) -> bool:
        """No accepted reading for longer than ``stale_timeout`` at ``now_ns`` (stamps and
        the clock are both the node's time base: the header stamps of the sensor)."""
        return self.last_ns is None or (now_ns - self.last_ns) > (
            self.settings.stale_timeout * NS_PER_S)

    def troubles(self, now_ns: int) -> list[str]:
        """What makes the load cell's part of the stay's status WARN."""
        out = [f"load cell: {n} {what}" for n, what in (
            (sum(self.rejected.values()), "readings rejected"),
            (self.malformed, "payloads malformed"), (self.no_clock, "readings before /clock"),
            (self.lost, "messages lost before the node"),
            (sum(self.windows_withheld.values()), "windows withheld")) if n]
        if self.stale(now_ns):
            out.append("load cell stale" + ("" if self.last_ns is None else
                                            f" ({(now_ns - self.last_ns) / 1e9:.1f} s)"))
        if self.last is not None and self.last[1] is not None and not self.last[1].agree:
            out.append(self.last[1].text())
        return out

    def status_values(self, now_ns: int) -> list[tuple[str, str]]:
        """The load cell's keys and values on the stay's vibration status."""
        out = [("load cell topic", self.topic), ("load cell accepted readings",
                                                 str(self.accepted))]
        out += [(f"load cell rejected {reason}", str(n)) for reason, n in self.rejected.items()]
        out += [("load cell malformed payloads", str(self.malformed)),
                ("load cell rejected no_clock", str(self.no_clock)),
                ("load cell lost (sequence gaps)", str(self.lost)),
                ("load cell last force [N]", _fmt(self.last_force, 0)),
                ("load cell last reading age [s]", "n/a" if self.last_ns is None
                 else _fmt((now_ns - self.last_ns) / 1e9, 2)),
                ("load cell windows", str(self.windows))]
        out += [(f"load cell windows withheld {reason}", str(n))
                for reason, n in self.windows_withheld.items()]
        if self.last is None:
            return out
        window, comparison = self.last
        out += [("load cell window force [N]", window.reason or _fmt(window.force, 0)),
                ("load cell window rate [Hz]", _fmt(window.rate, 3))]
        if comparison is None:
            out.append(("load cell vs vibration", window.reason
                        or "no vibration tension in this window"))
            return out
        c = comparison
        out += [(f"vibration tension at the {c.anchorage} anchorage [N]", _fmt(c.tension, 0)),
                ("vibration tension sigma [N]", _fmt(c.tension_sigma, 0)),
                ("load cell force sigma [N]", _fmt(c.force_sigma, 0)),
                ("load cell - vibration [N]", _fmt(c.difference, 0)),
                ("load cell - vibration [%]", _fmt(100.0 * c.ratio, 3)),
                ("load cell - vibration sigma [N]", _fmt(c.difference_sigma, 0)),
                ("load cell and vibration agree", "yes" if c.agree else "no")]
        return out


def _fmt(value: float, digits: int) -> str:
    return "n/a" if not math.isfinite(value) else f"{value:.{digits}f}"
