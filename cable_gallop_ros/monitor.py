"""The monitor: from anemometer samples to per-stay margins and alert levels.

No ROS here. The node feeds it messages as they arrive and publishes what it
returns; the offline replay feeds it a bag's messages with their recorded
receive times. Both get the same numbers, bit for bit, because both run this
code on the same sequence of (time, value) events.

Pipeline for each accepted speed sample at time t:

1. validate speed and direction samples (finite, in range, in time order, not
   not above ``max_input_rate`` on average); rejects are counted by reason and dropped;
2. pair the speed with the latest direction no older than ``max_skew``;
3. average the pairs of the last ``window`` seconds: speed as a plain mean,
   direction as a unit-vector (circular) mean with circular standard deviation
   sigma = sqrt(-2 ln R);
4. convert the mean measured speed to the model's reference speed V;
5. per stay: theta, alpha, beta, V_cr, margin, utilisation and damping at the
   mean direction, and the least V_cr over mean +/- ``spread_factor`` * sigma;
6. per stay: the alert level (OK, WARN, ERROR, NOT_ASSESSED) from the
   utilisation chosen by ``level_source``, with hysteresis.

STALE: when no accepted pair arrived for ``stale_timeout`` seconds, every stay
and the anemometer go STALE at exactly t_last + stale_timeout (a logical time,
independent of when the check runs).

Times are integer nanoseconds of the node's clock.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, fields
from enum import IntEnum

from . import parameters
from .margin import Margin, MarginEvaluator
from .mechanics.angles import TWO_PI, direction_reading_to_from, reading_offset, wrap_two_pi
from .mechanics.wind_profile import profile_factor
from .parameters import ParameterError

NS_PER_S = 1_000_000_000


class Level(IntEnum):
    """Alert level of a stay or of the anemometer input.

    The values of OK, WARN, ERROR and STALE equal the diagnostic_msgs
    DiagnosticStatus constants. NOT_ASSESSED (wind outside the aerodynamic data)
    is reported on /diagnostics with the level set by ``not_assessed_level``.
    """

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3
    NOT_ASSESSED = 4


REJECT_REASONS = (
    "not_finite",
    "negative_speed",
    "speed_above_limit",
    "direction_out_of_range",
    "out_of_order",
    "duplicate",
    "rate_limited",
    "unpaired",
    "malformed",
    "no_clock",
)


@dataclass(frozen=True)
class MonitorSettings:
    """Monitor behaviour; see the README for each level and parameter.

    Defaults, ranges and descriptions are those of the parameter schema
    (:mod:`parameters`); a field holds the node parameter of the same name.

    Attributes:
        direction_units: "deg" or "rad".
        direction_convention: "from" (meteorological) or "to" (where the air goes).
        heading_offset_deg: added to every direction reading [deg] (sensor alignment).
        max_skew: largest age of the direction paired with a speed [s].
        window: averaging window [s]; 0 uses the latest pair only.
        spread_factor: the direction spread is mean +/- spread_factor * sigma.
        level_source: "least" (over the spread) or "mean" (at the mean direction).
        warn_utilization: WARN at or above this V/V_cr; ERROR at or above 1.
        hysteresis: a level falls only when V/V_cr drops this far below its threshold.
        stale_timeout: STALE after this long without an accepted pair [s].
        max_input_rate: largest sustained rate of one sensor [Hz]; a token bucket
            admits short bursts (half a second's worth) and drops the excess.
        speed_limit: readings above this are rejected as implausible [m/s].
        speed_factor: V = speed_factor * measured mean speed.
        not_assessed_level: diagnostic level shown for NOT_ASSESSED ("OK" or "WARN").
    """

    direction_units: str = parameters.BY_NAME["direction_units"].default
    direction_convention: str = parameters.BY_NAME["direction_convention"].default
    heading_offset_deg: float = parameters.BY_NAME["heading_offset_deg"].default
    max_skew: float = parameters.BY_NAME["max_skew"].default
    window: float = parameters.BY_NAME["window"].default
    spread_factor: float = parameters.BY_NAME["spread_factor"].default
    level_source: str = parameters.BY_NAME["level_source"].default
    warn_utilization: float = parameters.BY_NAME["warn_utilization"].default
    hysteresis: float = parameters.BY_NAME["hysteresis"].default
    stale_timeout: float = parameters.BY_NAME["stale_timeout"].default
    max_input_rate: float = parameters.BY_NAME["max_input_rate"].default
    speed_limit: float = parameters.BY_NAME["speed_limit"].default
    speed_factor: float = parameters.BY_NAME["speed_factor"].default
    not_assessed_level: str = parameters.BY_NAME["not_assessed_level"].default

    def __post_init__(self) -> None:
        problems = validate_settings(self)
        if problems:
            raise ParameterError("; ".join(problems))

    @classmethod
    def from_parameters(cls, values: dict) -> MonitorSettings:
        """The settings of node parameter ``values`` (names of :mod:`parameters`).

        ``speed_factor`` is the parameter of that name with ``speed_conversion:
        factor``, or 1 / c_m(anemometer_height) with ``profile``.

        Raises:
            ParameterError: naming every invalid parameter.
        """
        values = parameters.check({name: values[name] for name in parameters.SETTINGS_NAMES})
        kwargs = {f.name: values[f.name] for f in fields(cls)}
        if values["speed_conversion"] == "profile":
            kwargs["speed_factor"] = reference_speed_factor(
                values["anemometer_height"], values["terrain_category"], values["wind_code"])
        return cls(**kwargs)


def validate_settings(s: MonitorSettings) -> list[str]:
    """Every problem with ``s`` as a sentence naming the parameter (empty if fine).

    The rules are the parameter schema's (:mod:`parameters`), the node's own.
    """
    return parameters.problems({f.name: getattr(s, f.name) for f in fields(s)})


def reference_speed_factor(anemometer_height: float, terrain_category: str, code: str) -> float:
    """V / measured speed for an anemometer at ``anemometer_height`` [m]: 1 / c_m(z_a)."""
    return 1.0 / profile_factor(anemometer_height, terrain_category, code)


@dataclass(frozen=True)
class StaySpec:
    """One monitored stay: its name and its margin evaluator (model + orientation)."""

    name: str
    evaluator: MarginEvaluator


@dataclass(slots=True)  # built per sample: frozen dataclasses cost microseconds
class StayResult(Margin):
    """What the monitor says of one stay for one averaged wind: the :class:`Margin` at the
    mean direction (theta, alpha, beta, critical_speed, margin, utilization,
    damping_ratio, assessed, reason, coefficient_set; nan where not assessed) and more.

    Attributes:
        name: the stay.
        least_critical_speed, least_margin, peak_utilization: over the direction
            spread (nan when no part of it is assessed).
        spread_assessed: True if the whole spread lies in assessed directions.
        level: the alert level after this sample.
    """

    name: str
    least_critical_speed: float
    least_margin: float
    peak_utilization: float
    spread_assessed: bool
    level: Level


@dataclass(slots=True)  # built per sample: frozen dataclasses cost microseconds
class LevelChange:
    """A stay's (or the anemometer's, name "anemometer") level changed at ``time_ns``."""

    time_ns: int
    name: str
    previous: Level
    level: Level
    reason: str


@dataclass(slots=True)  # built per sample: frozen dataclasses cost microseconds
class WindAverage:
    """The averaged wind of the window ending at ``time_ns``.

    Attributes:
        measured_speed: mean measured speed [m/s].
        reference_speed: V [m/s], after the speed conversion.
        direction_from: circular mean direction, meteorological [rad] in [0, 2 pi).
        direction_sigma: circular standard deviation [rad].
        samples: pairs in the window.
    """

    time_ns: int
    measured_speed: float
    reference_speed: float
    direction_from: float
    direction_sigma: float
    samples: int


@dataclass(slots=True)  # built per sample: frozen dataclasses cost microseconds
class Update:
    """Result of one accepted speed sample: the average and every stay's result."""

    wind: WindAverage
    stays: list[StayResult]
    changes: list[LevelChange]


@dataclass
class InputStatistics:
    """Counters of the anemometer input (shown in diagnostics)."""

    accepted_speed: int = 0
    accepted_direction: int = 0
    pairs: int = 0
    rejected: dict[str, int] = field(default_factory=lambda: dict.fromkeys(REJECT_REASONS, 0))
    last_reject_reason: str = ""
    last_reject_ns: int | None = None

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())


def next_level(previous: Level, utilization: float, warn: float, band: float) -> Level:
    """Alert level for ``utilization`` V/V_cr given the previous level (hysteresis).

    Rising is immediate; falling needs the utilisation ``band`` below the threshold
    of the level being left.
    """
    raw = Level.ERROR if utilization >= 1.0 else Level.WARN if utilization >= warn else Level.OK
    if previous not in (Level.OK, Level.WARN, Level.ERROR) or raw >= previous:
        return raw
    if previous == Level.ERROR and utilization >= 1.0 - band:
        return Level.ERROR
    if utilization >= warn - band:
        return Level.WARN
    return raw


class _RateLimiter:
    """Token bucket: ``rate`` samples per second on average, bursts of ``capacity``.

    A bucket rather than a minimum gap, because the node stamps samples when their
    callback runs: a short backlog arrives with gaps of microseconds and must pass.
    """

    BURST_SECONDS = 0.5

    def __init__(self, rate: float) -> None:
        self.rate_per_ns = rate / NS_PER_S
        self.capacity = max(1.0, rate * self.BURST_SECONDS)
        self.tokens = self.capacity
        self.last_ns: int | None = None

    def admit(self, t_ns: int) -> bool:
        if self.last_ns is not None:
            self.tokens = min(self.capacity, self.tokens + (t_ns - self.last_ns) * self.rate_per_ns)
        self.last_ns = t_ns
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False


class _Window:
    """Pairs of the last ``window`` ns with running sums (periodically re-summed)."""

    def __init__(self, window_ns: int) -> None:
        self.window_ns = window_ns
        self.items: deque[tuple[int, float, float, float]] = deque()
        self.sum_speed = self.sum_cos = self.sum_sin = 0.0
        self._removed = 0

    def add(self, t_ns: int, speed: float, direction: float) -> None:
        c, s = math.cos(direction), math.sin(direction)
        self.items.append((t_ns, speed, c, s))
        self.sum_speed += speed
        self.sum_cos += c
        self.sum_sin += s
        horizon = t_ns - self.window_ns
        while self.items[0][0] < horizon or (self.window_ns == 0 and len(self.items) > 1):
            _, v, c0, s0 = self.items.popleft()
            self.sum_speed -= v
            self.sum_cos -= c0
            self.sum_sin -= s0
            self._removed += 1
        if self._removed > len(self.items):
            # Re-sum now and then so rounding from subtractions cannot build up.
            self.sum_speed = math.fsum(x[1] for x in self.items)
            self.sum_cos = math.fsum(x[2] for x in self.items)
            self.sum_sin = math.fsum(x[3] for x in self.items)
            self._removed = 0

    def clear(self) -> None:
        self.items.clear()
        self.sum_speed = self.sum_cos = self.sum_sin = 0.0
        self._removed = 0


class WindMonitor:
    """Stateful monitor of a list of stays fed by one anemometer.

    Args:
        stays: the monitored stays.
        settings: behaviour (validated).
    """

    def __init__(self, stays: list[StaySpec], settings: MonitorSettings) -> None:
        if not stays:
            raise ValueError("at least one stay must be monitored")
        names = [s.name for s in stays]
        if len(set(names)) != len(names):
            raise ValueError("stay names must be unique")
        self.stays = list(stays)
        self.stats = InputStatistics()
        self._window = _Window(0)
        self.reconfigure(settings)
        self._last_speed: tuple[int, float] | None = None
        self._last_direction: tuple[int, float] | None = None  # (t, direction_from rad)
        self._raw_direction = math.nan  # last accepted reading as sent (for duplicates)
        self._last_pair_ns: int | None = None
        self.levels: dict[str, Level] = {s.name: Level.STALE for s in stays}
        self.input_level = Level.STALE
        self.latest: Update | None = None

    def reconfigure(self, settings: MonitorSettings) -> None:
        """Apply new settings; the window's samples and the levels are kept."""
        self.settings = settings
        self._window.window_ns = int(round(settings.window * NS_PER_S))
        self._skew_ns = int(round(settings.max_skew * NS_PER_S))
        self._stale_ns = int(round(settings.stale_timeout * NS_PER_S))
        self._speed_limiter = _RateLimiter(settings.max_input_rate)
        self._direction_limiter = _RateLimiter(settings.max_input_rate)
        self._to_rad = math.pi / 180.0 if settings.direction_units == "deg" else 1.0
        self._direction_top = 360.0 if settings.direction_units == "deg" else TWO_PI
        self._offset = reading_offset(settings.heading_offset_deg, settings.direction_convention)

    # -- inputs -------------------------------------------------------------

    def reject(self, t_ns: int, reason: str) -> None:
        """Count a sample dropped before it reached the monitor (e.g. "malformed")."""
        self.stats.rejected[reason] += 1
        self.stats.last_reject_reason = reason
        self.stats.last_reject_ns = t_ns

    def _in_order(self, t_ns: int, value: float, last: tuple[int, float] | None,
                  limiter: _RateLimiter) -> bool:
        if last is not None:
            if t_ns < last[0]:
                self.reject(t_ns, "out_of_order")
                return False
            if t_ns == last[0] and value == last[1]:
                self.reject(t_ns, "duplicate")
                return False
        if not limiter.admit(t_ns):
            self.reject(t_ns, "rate_limited")
            return False
        return True

    def on_direction(self, t_ns: int, value: float) -> bool:
        """Feed one direction reading (units and convention per settings).

        Returns True if accepted.
        """
        if not math.isfinite(value):
            self.reject(t_ns, "not_finite")
            return False
        if not 0.0 <= value <= self._direction_top:
            self.reject(t_ns, "direction_out_of_range")
            return False
        last = self._last_direction
        raw_last = None if last is None else (last[0], self._raw_direction)
        if not self._in_order(t_ns, value, raw_last, self._direction_limiter):
            return False
        self._raw_direction = value
        direction = direction_reading_to_from(value, self._to_rad, self._offset)
        self._last_direction = (t_ns, direction)
        self.stats.accepted_direction += 1
        return True

    def on_speed(self, t_ns: int, value: float) -> Update | None:
        """Feed one speed reading [m/s]; returns the update if it formed a pair."""
        if not math.isfinite(value):
            self.reject(t_ns, "not_finite")
            return None
        if value < 0.0:
            self.reject(t_ns, "negative_speed")
            return None
        if value > self.settings.speed_limit:
            self.reject(t_ns, "speed_above_limit")
            return None
        if not self._in_order(t_ns, value, self._last_speed, self._speed_limiter):
            return None
        self._last_speed = (t_ns, value)
        self.stats.accepted_speed += 1
        direction = self._last_direction
        if direction is None or abs(t_ns - direction[0]) > self._skew_ns:
            self.reject(t_ns, "unpaired")
            return None
        changes = self.check_stale(t_ns)
        if self._last_pair_ns is not None and t_ns - self._last_pair_ns >= self._stale_ns:
            self._window.clear()  # after a silence the old window is no longer "current"
        self._last_pair_ns = t_ns
        self.stats.pairs += 1
        self._window.add(t_ns, value, direction[1])
        if self.input_level != Level.OK:
            changes.append(LevelChange(t_ns, "anemometer", self.input_level, Level.OK,
                                       "wind input receiving"))
            self.input_level = Level.OK
        update = self._evaluate(t_ns, changes)
        self.latest = update
        return update

    def check_stale(self, now_ns: int) -> list[LevelChange]:
        """Level changes to STALE due by ``now_ns`` (stamped at the logical time)."""
        if self._last_pair_ns is None:
            return []
        due = self._last_pair_ns + self._stale_ns
        if now_ns < due or self.input_level == Level.STALE:
            return []
        text = f"no accepted wind for {self.settings.stale_timeout:g} s"
        changes = [LevelChange(due, "anemometer", self.input_level, Level.STALE, text)]
        self.input_level = Level.STALE
        for name, level in self.levels.items():
            if level != Level.STALE:
                changes.append(LevelChange(due, name, level, Level.STALE, text))
                self.levels[name] = Level.STALE
        return changes

    # -- evaluation ---------------------------------------------------------

    def _average(self, t_ns: int) -> WindAverage:
        w = self._window
        n = len(w.items)
        mean_cos, mean_sin = w.sum_cos / n, w.sum_sin / n
        resultant = math.hypot(mean_cos, mean_sin)
        if resultant <= 0.0:
            sigma = math.pi  # directions cancel: no mean direction
        else:
            spread = -2.0 * math.log(min(resultant, 1.0))
            # R can come out an ulp below 1 for identical directions; that is no spread.
            sigma = math.sqrt(spread) if spread > 1e-14 else 0.0
        direction = wrap_two_pi(math.atan2(mean_sin, mean_cos))
        measured = w.sum_speed / n
        return WindAverage(
            time_ns=t_ns,
            measured_speed=measured,
            reference_speed=measured * self.settings.speed_factor,
            direction_from=direction,
            direction_sigma=sigma,
            samples=n,
        )

    def _evaluate(self, t_ns: int, changes: list[LevelChange]) -> Update:
        wind = self._average(t_ns)
        s = self.settings
        half = min(s.spread_factor * wind.direction_sigma, math.pi)
        speed = wind.reference_speed
        results = []
        for stay in self.stays:
            ev = stay.evaluator
            theta = ev.theta_from_direction(wind.direction_from)
            m = ev.evaluate(theta, speed)
            least, spread_ok = ev.least_critical_speed(theta - half, 2.0 * half, speed)
            if math.isnan(least):
                least_margin = peak = math.nan
            else:
                least_margin = least - speed
                peak = speed / least
            # With "least", an assessed part of the spread drives the level even when
            # the mean direction is not assessed: a predicted onset is never hidden.
            driving = peak if s.level_source == "least" else m.utilization
            previous = self.levels[stay.name]
            if math.isnan(driving):
                level = Level.NOT_ASSESSED
                reason = f"{m.reason or 'not assessed'} (beta = {math.degrees(m.beta):.2f} deg)"
            else:
                level = next_level(previous, driving, s.warn_utilization, s.hysteresis)
                reason = f"V/V_cr = {driving:.3f} ({s.level_source}), V = {speed:.2f} m/s"
            if level != previous:
                changes.append(LevelChange(t_ns, stay.name, previous, level, reason))
                self.levels[stay.name] = level
            results.append(StayResult(
                m.theta, m.alpha, m.beta, m.critical_speed, m.margin, m.utilization,
                m.damping_ratio, m.assessed, m.reason, m.coefficient_set, stay.name, least,
                least_margin, peak, spread_ok, level))
        return Update(wind=wind, stays=results, changes=changes)


#: Per-stay output topics (under ``<stay>/``), in publishing order.
OUTPUT_TOPICS = ("margin", "utilization", "critical_speed", "damping_ratio", "least_margin",
                 "alpha", "beta")


def published_values(result: StayResult) -> list[tuple[str, float]]:
    """(topic suffix, value) the node publishes for one stay result, in OUTPUT_TOPICS order.

    Each topic carries the result's field of the same name: margin, utilization,
    critical_speed and damping_ratio only while the mean direction is assessed;
    least_margin while any of the spread is; alpha, beta always. The node and the
    offline replay both publish exactly this.
    """
    spread = not math.isnan(result.least_margin)
    shown = {"margin": result.assessed, "utilization": result.assessed,
             "critical_speed": result.assessed, "damping_ratio": result.assessed,
             "least_margin": spread, "alpha": True, "beta": True}
    return [(topic, getattr(result, topic)) for topic in OUTPUT_TOPICS if shown[topic]]
