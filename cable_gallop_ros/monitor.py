"""The monitor: from anemometer samples to per-stay margins and alert levels.

No ROS here. The node feeds it messages as they arrive and publishes what it
returns; the offline replay feeds it a bag's messages with their recorded
receive times. Both get the same numbers, bit for bit, because both run this
code on the same sequence of (time, value) events.

Pipeline for each accepted speed sample at time t:

1. validate speed and direction samples (finite, in range, in time order, not
   not above ``max_input_rate`` on average); rejects are counted by reason and dropped;
2. pair the speed with the direction of the same time, whichever came first, else with
   the latest direction no older than ``max_skew`` (:mod:`pairing`, the one rule);
3. average the pairs of the last ``window`` seconds: speed as a plain mean,
   direction as a unit-vector (circular) mean with circular standard deviation
   sigma = sqrt(-2 ln R);
4. convert the mean measured speed to the model's reference speed V;
5. per stay: theta, alpha, beta, V_cr, margin, utilisation and damping at the
   mean direction, and the least V_cr over mean +/- ``spread_factor`` * sigma;
6. per stay: the alert level (OK, WARN, ERROR, NOT_ASSESSED) from the
   utilisation chosen by ``level_source`` and where the speed lies relative to the
   unstable window (:func:`next_level`), with hysteresis; with the model file's
   amplitude table, also from the predicted limit-cycle amplitude at the mean direction
   (:func:`next_level_predicted`).

Steps 5 and 6 run as array operations over the stays that share a model's tables (all
stays see the same wind; only their bearings differ): at least ``batch_min`` such stays
go through the batch path of :mod:`margin` together, fewer are evaluated one by one,
where numpy's per-call cost would exceed the work. Both give the same levels and change
records; values agree to rounding (numpy's and the math module's sin may differ in the
last bit), and test_monitor.py holds the one-by-one path as the reference.

STALE: when no accepted pair arrived for ``stale_timeout`` seconds, every stay
and the anemometer go STALE at exactly t_last + stale_timeout (a logical time,
independent of when the check runs).

Times are integer nanoseconds of the node's clock.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, fields
from enum import IntEnum

import numpy as np

from . import parameters
from .margin import (
    INSIDE_WINDOW,
    Margin,
    MarginEvaluator,
    not_assessed_reason,
    spread_values,
    spread_values_batch,
    window_position,
)
from .mechanics.angles import TWO_PI, reading_offset, theta_from_direction, wrap_two_pi
from .mechanics.wind_profile import WindProfile, profile_factor
from .pairing import NS_PER_S, InputStatistics, PairingSettings, WindPairing
from .parameters import ParameterError
from .speed_conversion import SpeedSectors

#: Stays sharing one model's tables are evaluated as arrays from this many on: a batch
#: costs about 0.17 ms plus 0.3 us per stay, one stay alone about 9 us (numpy's fixed
#: cost per call against Python's per stay), so below about 20 the loop is faster.
BATCH_MIN_STAYS = 20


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


@dataclass(frozen=True)
class MonitorSettings:
    """Monitor behaviour; see doc/levels.md and doc/node.md for each level and parameter.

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
        speed_sectors: with ``speed_conversion: model`` and terrain sectors, V / measured
            speed by the mean direction (:class:`SpeedSectors`; ``speed_factor`` is then
            not used); None otherwise. Not a node parameter: it comes from the models.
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
    speed_sectors: SpeedSectors | None = None

    def __post_init__(self) -> None:
        problems = validate_settings(self)
        if problems:
            raise ParameterError("; ".join(problems))

    @property
    def conversion(self) -> float | SpeedSectors:
        """V / measured speed: the factor, or the factors by direction."""
        return self.speed_factor if self.speed_sectors is None else self.speed_sectors

    def reference_speed(self, measured: float, direction_from: float) -> float:
        """V [m/s] of a mean measured speed [m/s] from mean direction [rad]."""
        if self.speed_sectors is None:
            return measured * self.speed_factor
        return float(measured * self.speed_sectors.at(np.array([direction_from]))[0])

    @classmethod
    def from_parameters(cls, values: dict,
                        profiles: Mapping[str, WindProfile | None] | None = None,
                        bearings: Mapping[str, float] | None = None) -> MonitorSettings:
        """The settings of node parameter ``values`` (names of :mod:`parameters`).

        ``speed_factor`` is the parameter of that name with ``speed_conversion:
        factor``, 1 / c_m(anemometer_height) with ``profile``, and 1 / k_v(anemometer_height)
        of the stays' own wind profile with ``model``: ``profiles`` maps each stay to the
        profile its model was precomputed with (``wind.profile``), the one definition of
        V for both the model and the anemometer. A profile with terrain sectors gives a
        factor per compass sector (:class:`SpeedSectors`, from the stays' chord
        ``bearings`` [rad]): the anemometer's V is read with the terrain of the wind's
        mean direction, the model's own.

        Raises:
            ParameterError: naming every invalid parameter, or (``model``) a stay whose
                model has no profile, or stays whose profiles differ (with sectors: by
                compass direction).
        """
        values = parameters.check({name: values[name] for name in parameters.SETTINGS_NAMES})
        kwargs = {f.name: values[f.name] for f in fields(cls) if f.name != "speed_sectors"}
        if values["speed_conversion"] == "profile":
            kwargs["speed_factor"] = reference_speed_factor(
                values["anemometer_height"], values["terrain_category"], values["wind_code"])
        elif values["speed_conversion"] == "model":
            profile = shared_profile(profiles or {}, bearings)
            height = np.array([values["anemometer_height"]])
            if profile.sectors:
                kwargs["speed_sectors"] = SpeedSectors.of_stays(profiles, bearings, height)
            else:
                kwargs["speed_factor"] = 1.0 / float(profile.factor(height)[0])
        return cls(**kwargs)


def validate_settings(s: MonitorSettings) -> list[str]:
    """Every problem with ``s`` as a sentence naming the parameter (empty if fine).

    The rules are the parameter schema's (:mod:`parameters`), the node's own.
    """
    return parameters.problems({f.name: getattr(s, f.name) for f in fields(s)
                                if f.name != "speed_sectors"})


def pairing_settings(s: MonitorSettings) -> PairingSettings:
    """The pairing's part of the monitor settings."""
    return PairingSettings(
        max_skew_ns=int(round(s.max_skew * NS_PER_S)), max_input_rate=s.max_input_rate,
        speed_limit=s.speed_limit,
        to_rad=math.pi / 180.0 if s.direction_units == "deg" else 1.0,
        direction_top=360.0 if s.direction_units == "deg" else TWO_PI,
        offset=reading_offset(s.heading_offset_deg, s.direction_convention))


def stay_profiles(stays: Sequence[StaySpec]) -> dict[str, WindProfile | None]:
    """Each stay's wind profile (None: its model has the uniform wind)."""
    return {stay.name: stay.evaluator.model.wind_model.profile for stay in stays}


def stay_bearings(stays: Sequence[StaySpec]) -> dict[str, float]:
    """Each stay's chord bearing [rad] (lower to upper anchorage), which turns its
    model's wind angle theta into compass directions."""
    return {stay.name: stay.evaluator.chord_bearing for stay in stays}


def shared_profile(profiles: Mapping[str, WindProfile | None],
                   bearings: Mapping[str, float] | None = None) -> WindProfile:
    """The one wind profile of every stay's model (``speed_conversion: model``); with
    terrain sectors, the first stay's (:meth:`SpeedSectors.of_stays` compares them by
    compass direction).

    Raises:
        ParameterError: no stays, a model without a profile, or two different profiles.
    """
    if not profiles:
        raise ParameterError("speed_conversion model: no stay's model to take the profile "
                             "from")
    missing = sorted(name for name, p in profiles.items() if p is None)
    if missing:
        raise ParameterError(
            f"speed_conversion model: the models of {', '.join(missing)} were precomputed "
            "with a uniform wind (no wind.profile); use speed_conversion factor or profile")
    # with sectors the stays' sectors in theta may differ (other bearings) for one terrain
    # per compass direction: their heights, code and reference must still agree
    distinct = {repr({**p.to_json(), "sectors": bool(p.sectors)}) if p.sectors
                else repr(p.to_json()): name for name, p in profiles.items()}
    if len(distinct) > 1:
        raise ParameterError(
            "speed_conversion model: the stays' models have different wind profiles ("
            + ", ".join(sorted(distinct.values())) + " differ); one anemometer gives one V "
            "only for one profile: precompute them with the same wind.profile")
    return next(iter(profiles.values()))


def reference_speed_factor(anemometer_height: float, terrain_category: str, code: str) -> float:
    """V / measured speed for an anemometer at ``anemometer_height`` [m]: 1 / c_m(z_a)."""
    return 1.0 / profile_factor(anemometer_height, terrain_category, code)


#: The amplitude limit / b [-] of a stay without an accelerometer (the default of the
#: vibration path's ``accelerometer.amplitude_limit_ratio``).
DEFAULT_AMPLITUDE_LIMIT = 0.5


@dataclass(frozen=True)
class StaySpec:
    """One monitored stay: its name, its margin evaluator (model + orientation) and the
    predicted amplitude above which it is ERROR, amplitude / b [-] (the vibration path's
    acceptance limit of its accelerometer; used only with an amplitude table)."""

    name: str
    evaluator: MarginEvaluator
    amplitude_limit_ratio: float = DEFAULT_AMPLITUDE_LIMIT


@dataclass(slots=True)  # built per sample: frozen dataclasses cost microseconds
class StayResult(Margin):
    """What the monitor says of one stay for one averaged wind: the :class:`Margin` at the
    mean direction (theta, alpha, beta, critical_speed, margin, utilization,
    damping_ratio, assessed, reason, coefficient_set; nan where not assessed) and more.

    Attributes:
        name: the stay.
        least_critical_speed, least_margin, peak_utilization: over the direction
            spread (nan when no part of it is assessed; see :func:`margin.spread_values`).
        spread_assessed: True if the whole spread lies in assessed directions.
        spread_above_window: True if somewhere in the spread the speed lies above a
            closed unstable window.
        level: the alert level after this sample.
        predicted_amplitude: the largest stable limit cycle's amplitude over the span / b
            [-] at the mean direction and V, from the model file's amplitude table (0
            where the cable at rest is the only attractor; nan without a table or outside
            its speeds).
    """

    name: str
    least_critical_speed: float
    least_margin: float
    peak_utilization: float
    spread_assessed: bool
    spread_above_window: bool
    level: Level
    predicted_amplitude: float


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


_RESULT_FIELDS = tuple(f.name for f in fields(StayResult))  # its constructor's order


class StayResults(Sequence):
    """Every stay's :class:`StayResult` for one wind, in monitoring order.

    A batch of stays keeps its results as arrays; its StayResult objects are built on
    first access (the node needs them only when it publishes, at the output rate), and
    :meth:`columns` reads fields of every stay without building them.
    """

    def __init__(self, count: int) -> None:
        self._count = count
        self._single: list[tuple[int, StayResult]] = []
        self._batches: list[tuple[_Batch, dict[str, np.ndarray]]] = []
        self._objects: list[StayResult] | None = None

    def add(self, index: int, result: StayResult) -> None:
        """The result of the stay at position ``index``, evaluated alone."""
        self._single.append((index, result))

    def add_batch(self, batch: _Batch, arrays: dict[str, np.ndarray]) -> None:
        """A batch's result arrays (see :meth:`WindMonitor._evaluate_batch`)."""
        self._batches.append((batch, arrays))

    def __len__(self) -> int:
        return self._count

    def __getitem__(self, index: int | slice):
        return self._materialized()[index]

    def __iter__(self) -> Iterator[StayResult]:
        return iter(self._materialized())

    def columns(self, names: Sequence[str]) -> np.ndarray:
        """Fields ``names`` of every stay as floats (a level as its code): a row per stay,
        a column per name."""
        out = np.empty((self._count, len(names)))
        for index, result in self._single:
            out[index] = [float(getattr(result, name)) for name in names]
        for batch, arrays in self._batches:
            out[batch.positions] = np.column_stack([arrays[name] for name in names])
        return out

    def _materialized(self) -> list[StayResult]:
        if self._objects is None:
            objects: list = [None] * self._count
            for index, result in self._single:
                objects[index] = result
            for batch, arrays in self._batches:
                for index, result in zip(batch.indices, _batch_objects(batch, arrays)):
                    objects[index] = result
            self._objects = objects
        return self._objects


def _batch_objects(batch: _Batch, arrays: dict[str, np.ndarray]) -> list[StayResult]:
    """The StayResult objects of a batch's result arrays."""
    set_index = arrays["set_index"].tolist()
    set_names = {k: batch.evaluator.set_name(k) for k in set(set_index)}
    sets = [set_names[k] for k in set_index]
    assessed = arrays["assessed"].tolist()
    columns = {
        "assessed": assessed, "coefficient_set": sets, "name": batch.names,
        "calm": arrays["calm"].tolist(), "above_window": arrays["above_window"].tolist(),
        "spread_above_window": arrays["spread_above_window"].tolist(),
        "reason": ["" if ok else not_assessed_reason(name) for ok, name in zip(assessed, sets)],
        "level": [_LEVELS[c] for c in arrays["level"].tolist()]}
    return list(map(StayResult, *(
        columns[name] if name in columns else arrays[name].tolist() for name in _RESULT_FIELDS)))


@dataclass(slots=True)  # built per sample: frozen dataclasses cost microseconds
class Update:
    """Result of one accepted speed sample: the average and every stay's result.

    ``fleet_health``: the fleet message's health column of every stay (the damping
    reserve, :meth:`vibration.fleet.FleetHealth.fleet_column`), set by the session that
    publishes it; None: nan for every stay."""

    wind: WindAverage
    stays: StayResults
    changes: list[LevelChange]
    fleet_health: np.ndarray | None = None


def next_level(previous: Level, utilization: float, above_window: bool, warn: float,
               band: float) -> Level:
    """Alert level for ``utilization`` (:mod:`margin`: >= 1 inside the unstable window)
    and whether the speed is above a closed window, given the previous level.

    ERROR inside the window or on its edge; WARN at or above ``warn`` or above a closed
    window (a stay that passed through the window may still be oscillating); else OK.
    Rising is immediate; falling needs the utilisation ``band`` below the threshold of
    the level being left.
    """
    return _LEVELS[_level_codes(previous, utilization, above_window, warn, band)]


def _level_codes(previous, utilization, above_window, warn: float, band: float):
    """The hysteresis rule on level codes, written with operators only so that one
    expression serves a Python float and a numpy array of stays alike.

    ``warn`` < 1 and ``band`` < ``warn``; a nan utilisation gives OK (the caller makes
    it NOT_ASSESSED).
    """
    warned = (utilization >= warn) | above_window
    raw = (utilization >= 1.0) * 1 + warned * 1  # 0 OK, 1 WARN, 2 ERROR
    # Leaving OK/WARN/ERROR downwards; STALE and NOT_ASSESSED take the raw level.
    falling = (previous <= Level.ERROR) & (raw < previous)
    # Falling, WARN holds within the band below warn (and above a closed window), ERROR
    # within the band below 1 (the second term counts only where the first does:
    # 1 - band > warn - band).
    held = (((utilization >= warn - band) | above_window) * 1
            + ((previous == Level.ERROR) & (utilization >= 1.0 - band)) * 1)
    return raw + falling * (held - raw)


def next_level_predicted(previous: Level, utilization: float, above_window: bool,
                         amplitude: float, limit: float, warn: float, band: float,
                         galloping: bool | None = None) -> Level:
    """:func:`next_level` with the predicted limit-cycle ``amplitude`` / b [-] of the
    model's amplitude table (nan: no table, or outside its speeds: :func:`next_level`).

    ERROR where the linear onset is passed (utilisation >= 1) or the amplitude exceeds
    ``limit`` / b; above a closed window WARN while a stable cycle coexists (amplitude >
    0), OK when none does (the table, not the utilisation, decides there); below the onset a
    stable cycle that coexists with the cable at rest (a subcritical branch) is WARN, and
    a stay that was ERROR stays ERROR as long as one does: falling, the cable stays on
    its cycle until the wind is below the cycle's lowest speed. ``galloping``: the stay's
    last assessed level was ERROR (default: ``previous`` is ERROR); the monitor keeps it
    through STALE and NOT_ASSESSED, which say nothing of the cable's motion, so that an
    anemometer outage does not end the hold.
    """
    return _LEVELS[_predicted_codes(previous, utilization, above_window, amplitude, limit,
                                    warn, band, galloping)]


def _predicted_codes(previous, utilization, above_window, amplitude, limit, warn: float,
                     band: float, galloping=None):
    """:func:`next_level_predicted` on level codes, with operators only (a float or a
    numpy array of stays alike, like :func:`_level_codes`)."""
    if galloping is None:
        galloping = previous == Level.ERROR
    known = (amplitude == amplitude) * 1  # not nan
    cycle = (amplitude > 0.0) * 1
    # Above a closed window the table alone decides (a cycle: WARN, none: OK); elsewhere
    # the linear rule, raised by the amplitude.
    decided = above_window * known
    codes = _level_codes(previous, utilization, above_window, warn, band) * (1 - decided)
    held = cycle * (1 - above_window * 1) * galloping
    raised = cycle + (((amplitude > limit) * 1 + held) > 0) * 1
    return codes + (raised > codes) * (raised - codes)


_LEVELS = tuple(Level)  # code -> Level without IntEnum's lookup (per stay and sample)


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


class _Batch:
    """Stays sharing one model's tables (their positions in the monitor's list), evaluated
    together for one wind."""

    def __init__(self, indices: list[int], stays: list[StaySpec]) -> None:
        self.indices = indices
        self.positions = np.array(indices)
        self.names = [s.name for s in stays]
        self.evaluator = stays[0].evaluator
        self.bearings = np.array([s.evaluator.chord_bearing for s in stays])
        self.amplitudes = self.evaluator.amplitude_table
        self.limits = np.array([s.amplitude_limit_ratio for s in stays])
        # The stays' levels as codes, kept equal to the monitor's ``levels``.
        self.codes = np.full(len(stays), int(Level.STALE), dtype=np.int64)
        # Each stay's last assessed level was ERROR (the monitor's ``_galloping``).
        self.galloping = np.zeros(len(stays), dtype=bool)


def _batches(stays: list[StaySpec], batch_min: int) -> tuple[list[int], list[_Batch]]:
    """(positions of the stays evaluated one by one, the batches of the others)."""
    groups: dict[int, list[int]] = {}
    for index, stay in enumerate(stays):
        groups.setdefault(stay.evaluator.tables_id, []).append(index)
    single = sorted(i for g in groups.values() if len(g) < batch_min for i in g)
    return single, [_Batch(g, [stays[i] for i in g]) for g in groups.values()
                    if len(g) >= batch_min]


class WindMonitor:
    """Stateful monitor of a list of stays fed by one anemometer.

    Args:
        stays: the monitored stays.
        settings: behaviour (validated).
        batch_min: stays sharing a model's tables are evaluated as arrays from this many
            on (see the module docstring); ``len(stays) + 1`` evaluates every stay one by
            one.
    """

    def __init__(self, stays: list[StaySpec], settings: MonitorSettings,
                 batch_min: int = BATCH_MIN_STAYS) -> None:
        if not stays:
            raise ValueError("at least one stay must be monitored")
        names = [s.name for s in stays]
        if len(set(names)) != len(names):
            raise ValueError("stay names must be unique")
        self.stays = list(stays)
        self._single, self._batches = _batches(self.stays, batch_min)
        self._window = _Window(0)
        self.pairing = WindPairing(pairing_settings(settings))
        self.reconfigure(settings)
        self._last_pair_ns: int | None = None
        self.levels: dict[str, Level] = {s.name: Level.STALE for s in stays}
        # Whether each stay's last assessed level (not STALE, not NOT_ASSESSED) was ERROR:
        # the subcritical hold of next_level_predicted outlasts an outage.
        self._galloping: dict[str, bool] = {s.name: False for s in stays}
        self.input_level = Level.STALE
        self.latest: Update | None = None

    @property
    def stats(self) -> InputStatistics:
        """Counters of the anemometer input (the pairing's)."""
        return self.pairing.stats

    def reconfigure(self, settings: MonitorSettings) -> None:
        """Apply new settings; the window's samples and the levels are kept."""
        self.settings = settings
        self._window.window_ns = int(round(settings.window * NS_PER_S))
        self._stale_ns = int(round(settings.stale_timeout * NS_PER_S))
        self.pairing.configure(pairing_settings(settings))

    # -- inputs -------------------------------------------------------------

    def reject(self, t_ns: int, reason: str) -> None:
        """Count a sample dropped before it reached the monitor (e.g. "malformed")."""
        self.pairing.reject(t_ns, reason)

    def on_direction(self, t_ns: int, value: float) -> list[Update]:
        """Feed one direction reading (units and convention per settings); the updates of
        the pairs it completes (see :mod:`pairing`)."""
        return [self._on_pair(*p) for p in self.pairing.on_direction(t_ns, value)]

    def on_speed(self, t_ns: int, value: float) -> list[Update]:
        """Feed one speed reading [m/s]; the updates of the pairs it completes (itself,
        if its direction is there, and a speed still waiting for one)."""
        return [self._on_pair(*p) for p in self.pairing.on_speed(t_ns, value)]

    def resolve(self, now_ns: int) -> list[Update]:
        """The update of a speed that waited for the direction of its time, once the
        clock is past it (``now_ns``)."""
        return [self._on_pair(*p) for p in self.pairing.resolve(now_ns)]

    def flush(self) -> list[Update]:
        """The update of a speed still waiting for its direction (the end of a stream)."""
        return [self._on_pair(*p) for p in self.pairing.flush()]

    def _on_pair(self, t_ns: int, value: float, direction_from: float) -> Update:
        changes = self.check_stale(t_ns)
        if self._last_pair_ns is not None and t_ns - self._last_pair_ns >= self._stale_ns:
            self._window.clear()  # after a silence the old window is no longer "current"
        self._last_pair_ns = t_ns
        self._window.add(t_ns, value, direction_from)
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
        for batch in self._batches:  # a new array: past results hold the old one
            batch.codes = np.full_like(batch.codes, Level.STALE)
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
            reference_speed=self.settings.reference_speed(measured, direction),
            direction_from=direction,
            direction_sigma=sigma,
            samples=n,
        )

    def _evaluate(self, t_ns: int, changes: list[LevelChange]) -> Update:
        wind = self._average(t_ns)
        half = min(self.settings.spread_factor * wind.direction_sigma, math.pi)
        results = StayResults(len(self.stays))
        found: list[tuple[int, LevelChange]] = []  # (stay position, change)
        for index in self._single:
            results.add(index, self._evaluate_stay(index, wind, half, found))
        for batch in self._batches:
            results.add_batch(batch, self._evaluate_batch(batch, wind, half, found))
        found.sort(key=lambda item: item[0])  # changes in stay order, whatever the path
        changes.extend(change for _, change in found)
        return Update(wind=wind, stays=results, changes=changes)

    def _evaluate_stay(self, index: int, wind: WindAverage, half: float,
                       found: list[tuple[int, LevelChange]]) -> StayResult:
        """One stay's result (the reference path); its level change goes to ``found``."""
        s = self.settings
        speed = wind.reference_speed
        stay = self.stays[index]
        ev = stay.evaluator
        m, spread = ev.assess(ev.theta_from_direction(wind.direction_from), speed, half)
        least_margin, peak, spread_above = spread_values(speed, spread)
        # With "least", an assessed part of the spread drives the level even when
        # the mean direction is not assessed: a predicted onset is never hidden.
        if s.level_source == "least":
            driving, above = peak, spread_above
        else:
            driving, above = m.utilization, m.above_window
        previous = self.levels[stay.name]
        table = ev.amplitude_table
        amplitude = math.nan if table is None else table.lookup(m.theta, speed)
        if math.isnan(driving):
            level = Level.NOT_ASSESSED
        elif table is None:
            level = next_level(previous, driving, above, s.warn_utilization, s.hysteresis)
        else:
            level = next_level_predicted(previous, driving, above, amplitude,
                                         stay.amplitude_limit_ratio, s.warn_utilization,
                                         s.hysteresis, self._galloping[stay.name])
        if level != Level.NOT_ASSESSED:
            self._galloping[stay.name] = level == Level.ERROR
        if level != previous:
            found.append((index, self._change(wind, stay.name, previous, level, driving,
                                              above, m.reason, m.beta, m.calm, amplitude,
                                              stay.amplitude_limit_ratio)))
        return StayResult(
            m.theta, m.alpha, m.beta, m.critical_speed, m.window_top, m.margin,
            m.utilization, m.damping_ratio, m.assessed, m.reason, m.coefficient_set, m.calm,
            m.above_window, stay.name, spread.least_critical_speed, least_margin, peak,
            spread.assessed, spread_above, level, amplitude)

    def _evaluate_batch(self, batch: _Batch, wind: WindAverage, half: float,
                        found: list[tuple[int, LevelChange]]) -> dict[str, np.ndarray]:
        """The result arrays of a batch's stays (fields of StayResult, ``set_index`` for
        the set names, ``level`` as codes): the steps of :meth:`_evaluate_stay` as array
        operations; level changes go to ``found``."""
        s = self.settings
        speed = wind.reference_speed
        ev = batch.evaluator
        theta = theta_from_direction(wind.direction_from, batch.bearings)
        m = ev.assess_batch(theta, speed, half)
        least_margin, peak, spread_above = spread_values_batch(speed, m)
        if s.level_source == "least":
            driving, above = peak, spread_above
        else:
            driving, above = m["utilization"], m["above_window"]
        if batch.amplitudes is None:
            amplitude = np.full(len(batch.names), math.nan)
        else:
            amplitude = batch.amplitudes.lookup_many(m["theta"], speed)
        with np.errstate(invalid="ignore"):
            previous = batch.codes
            rule = (_level_codes(previous, driving, above, s.warn_utilization, s.hysteresis)
                    if batch.amplitudes is None else
                    _predicted_codes(previous, driving, above, amplitude, batch.limits,
                                     s.warn_utilization, s.hysteresis, batch.galloping))
            codes = np.where(np.isnan(driving), Level.NOT_ASSESSED, rule)
            batch.galloping = np.where(codes == Level.NOT_ASSESSED, batch.galloping,
                                       codes == Level.ERROR)
        for k in np.flatnonzero(codes != previous).tolist():
            name = batch.names[k]
            set_name = ev.set_name(int(m["set_index"][k]))
            reason = "" if m["assessed"][k] else not_assessed_reason(set_name)
            found.append((batch.indices[k], self._change(
                wind, name, self.levels[name], _LEVELS[codes[k]], float(driving[k]),
                bool(above[k]), reason, float(m["beta"][k]), bool(m["calm"][k]),
                float(amplitude[k]), float(batch.limits[k]))))
        batch.codes = codes
        m.update(least_margin=least_margin, peak_utilization=peak,
                 spread_above_window=spread_above, level=codes, predicted_amplitude=amplitude)
        return m

    def _change(self, wind: WindAverage, name: str, previous: Level, level: Level,
                driving: float, above: bool, reason: str, beta: float, calm: bool,
                amplitude: float, limit: float) -> LevelChange:
        """The record of ``name``'s level change (applied to :attr:`levels`)."""
        self.levels[name] = level
        return LevelChange(wind.time_ns, name, previous, level, change_reason(
            level, driving, above, self.settings.level_source, wind.reference_speed, reason,
            beta, calm, amplitude, limit))


def change_reason(level: Level, driving: float, above: bool, level_source: str,
                  speed: float, reason: str, beta: float, calm: bool,
                  amplitude: float = math.nan, limit: float = math.nan) -> str:
    """The reason text of a level change (the monitor's and the vector engine's): the
    utilisation that drove it, where the speed lies relative to the unstable window, V,
    the predicted amplitude against its limit (with an amplitude table) and why a wind is
    not assessed."""
    if level == Level.NOT_ASSESSED:
        return f"{reason or 'not assessed'} (beta = {math.degrees(beta):.2f} deg)"
    position = window_position(driving, above)
    where = {INSIDE_WINDOW: ", inside the unstable window",
             "above": ", above a closed unstable window: the stay may still be oscillating"
             }.get(position, "")
    quiet = " (calm: below the data's Reynolds numbers)" if calm else ""
    predicted = ("" if math.isnan(amplitude) else
                 f", predicted amplitude {amplitude:.3f} b (limit {limit:g} b)")
    return (f"utilization {driving:.3f} ({level_source}){where}{predicted}, "
            f"V = {speed:.2f} m/s{quiet}")
