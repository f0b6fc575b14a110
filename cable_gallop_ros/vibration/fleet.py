"""Cable health of every stay with an accelerometer: what the node and the replay share.

The node and the offline replay both hold one :class:`FleetHealth`: one
:class:`.health.StayHealthMonitor` per accelerometer (``stays.<stay>.accelerometer.topic``
and the further ``accelerometer_2.topic`` ... that are set; built from the stay's own
model, its orientation included), a :class:`StayVibration` per stay that combines its
accelerometers (:func:`combine_windows`), and ONE :class:`.health.WindHistory` fed with
every accepted wind pair of the anemometer.

A window is *cut* where the sample that completes it is handled (:meth:`FleetHealth.cut`,
O(1)); the cut fixes the window's samples and its mean wind, so the analysis
(:meth:`FleetHealth.analyse`, a fraction of a second) can run later on another thread
and still give the same numbers. Each analysed window updates its stay's combination
(:meth:`FleetHealth.apply`), whose outputs are :func:`combined_values` (one
std_msgs/Float64 per ``<stay>/<suffix>``, the suffixes of :data:`outputs.HEALTH_TOPICS`, plus
``<stay>/<sensor>/amplitude_ratio`` for a stay with several accelerometers) and a
vibration level per stay whose changes are alerts like the wind levels. With one
accelerometer these are exactly :func:`health_values` and :func:`health_level` of its
window. Times are integer nanoseconds."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError, UserError
from ..monitor import Level, LevelChange, StaySpec
from ..outputs import AMPLITUDE, HEALTH_TOPICS
from ..parameters import NodeParameters
from ..sensors.accelerometer import ACCELEROMETER, DEMAND_OUTPUTS
from ..sensors.load_cell import (
    LOAD_CELL,
    MEASURED_FORCE,
    ForceWindow,
    LoadCell,
    LoadCellSettings,
    anchorage_tension,
    compare,
)

# The analysis needs scipy; a node without accelerometers starts without it (the
# modules are imported where a stay has an accelerometer).
if TYPE_CHECKING:
    from .health import HealthResult, HealthSettings, StayHealthMonitor, WindowJob
    from .response import ResponseStatistics
    from .stay import StayModel
    from .tension import TensionEstimate

#: Suffix of the vibration level changes' names ("<stay>/vibration").
VIBRATION = "vibration"
_LEVELS = {"OK": Level.OK, "WARN": Level.WARN, "ERROR": Level.ERROR,
           "NOT_ASSESSED": Level.NOT_ASSESSED}


def warm_up_analysis() -> None:
    """Import what a window's analysis imports on use (scipy's signal, fft, stats,
    optimize and interpolate: about a second), so that the first window a node analyses
    costs what the others do instead of delaying its results by the imports."""
    import scipy.fft  # noqa: F401
    import scipy.interpolate  # noqa: F401
    import scipy.optimize  # noqa: F401
    import scipy.signal  # noqa: F401
    import scipy.stats  # noqa: F401


def _severity(level: Level) -> int:
    """Order of levels for the worst of several: NOT_ASSESSED below OK."""
    return -1 if level == Level.NOT_ASSESSED else int(level)


def health_settings(stay: str, values: dict, prefix: str = ACCELEROMETER.prefix
                    ) -> HealthSettings | None:
    """The health settings of one accelerometer of a stay from its parameters; None
    without a topic.

    Raises:
        InputError: one line naming the stay, for values the core refuses together.
    """
    a = ACCELEROMETER.values(values, prefix)
    if not a.get("topic"):
        return None
    from .accumulator import AccumulatorSettings
    from .health import HealthSettings
    from .response import AcceptanceLimits

    try:
        return HealthSettings(
            position=a["position"],
            axis_map=tuple(item.strip() for item in a["axis_map"].split(",")),
            accumulator=AccumulatorSettings(
                rate=a["rate"], output_rate=a["output_rate"], window=a["window"],
                step=a["step"], max_abs=a["max_abs"], max_gap=a["max_gap"],
                max_missing=a["max_missing"], rate_tolerance=a["rate_tolerance"]),
            limits=AcceptanceLimits(amplitude_ratio=a["amplitude_limit_ratio"]),
            design_speed=a["design_speed"])
    except InputError as exc:
        raise InputError(f"stays.{stay}.{prefix.rstrip('.')}: {exc}") from None


def health_values(result: HealthResult, labels: tuple[str, ...]) -> list[tuple[str, float]]:
    """(topic suffix, value) of one window's result, in :data:`HEALTH_TOPICS` order.

    Only numbers the window gives are published (never a made-up one): a mode's
    frequency while it is identified, its damping while that is usable
    (:attr:`.identify.ModeEstimate.damping_usable`: finite, not flagged negative, the
    sensor not near a node of the mode), the tension while it was read (see
    :func:`.health.window_tension`), an onset while the trend gives one; the amplitude
    ratio of the modes the sensor sees while it sees one."""
    modes = result.window.modes
    tension = result.tension
    amplitude = peak_amplitude(result)
    out: list[tuple[str, float]] = []
    for pattern in HEALTH_TOPICS:
        if "{label}" in pattern:
            for label in labels:
                if pattern.startswith("frequency"):
                    value = modes[label].frequency
                elif pattern.startswith("measured_damping"):
                    value = (modes[label].damping_ratio if modes[label].damping_usable
                             else math.nan)
                elif pattern in DEMAND_OUTPUTS:
                    value = _demand_value(pattern, label, result.demand, result.reserve)
                else:
                    onset = result.onsets.get(label)
                    value = math.nan if onset is None or onset.reason else onset.speed
                out.append((pattern.format(label=label), value))
        elif pattern == "tension":
            out.append((pattern, math.nan if tension is None else tension.tension))
        elif pattern == "tension_change":
            out.append((pattern, math.nan if tension is None else tension.tension_change))
        else:
            out.append((pattern, amplitude))
    return [(suffix, float(value)) for suffix, value in out if math.isfinite(value)]


def _demand_value(pattern: str, label: str, demand: dict[str, float] | None,
                  reserve: dict | None) -> float:
    """A mode's damping demand or reserve [-] for its topic (nan: none)."""
    if pattern == DEMAND_OUTPUTS[0]:
        return math.nan if demand is None else demand[label]
    found = None if reserve is None else reserve["by_mode"][label]["reserve"]
    return math.nan if found is None else found


def health_level(result: HealthResult, tension_tolerance: float) -> tuple[Level, str]:
    """The vibration level of a window and why: the response level (modal amplitude
    against the limit), raised to WARN when the tension differs from the design by more
    than ``tension_tolerance`` [-] and by more than two standard uncertainties, and when
    the measured structural damping falls short of the demand (:func:`reserve_level`)."""
    level, reason = response_level(result.window.response, result.tension, tension_tolerance)
    return reserve_level(level, reason, result.reserve)


def least_reserve(reserve: dict | None) -> float:
    """The least damping reserve [-] over the measured modes (nan: none measured)."""
    values = [] if reserve is None else [m["reserve"] for m in reserve["by_mode"].values()
                                         if m["reserve"] is not None]
    return min(values, default=math.nan)


def reserve_level(level: Level, reason: str, reserve: dict | None) -> tuple[Level, str]:
    """``level`` and ``reason`` raised to WARN when some mode's damping reserve is below
    zero by more than its uncertainty (the reserve's ``level``), the modes named."""
    if reserve is None or reserve["level"] != "WARN":
        return level, reason
    short = ", ".join(
        f"{k} {100 * m['reserve']:+.3f} % (upper {100 * m['upper']:+.3f} %)"
        for k, m in reserve["by_mode"].items() if m["upper"] is not None and m["upper"] < 0.0)
    text = f"{reserve['message']}: damping reserve {short}"
    if level == Level.OK:
        return Level.WARN, text
    return level, f"{reason}; {text}"


def response_level(response: ResponseStatistics, tension: TensionEstimate | None,
                   tension_tolerance: float, sensor: str = "") -> tuple[Level, str]:
    """:func:`health_level` of a response and a tension (``sensor``: named in the reason
    when not "")."""
    level = _LEVELS[response.level]
    worst = response.modes.get(response.worst)
    reason = (f"amplitude {worst.amplitude_ratio:.3f} b ({response.worst}), limit "
              f"{response.limit_ratio:g} b" if worst is not None
              else "the sensor is near a node of every mode: no amplitude level")
    if response.near_node and worst is not None:
        reason += (f" (level of {', '.join(response.seen)}; near a node, not counted: "
                   f"{', '.join(response.near_node)})")
    if sensor:
        reason = f"{sensor}: {reason}"
    t = tension
    if t is not None and abs(t.tension_change) > max(tension_tolerance,
                                                     2.0 * t.tension_change_sigma):
        text = (f"tension {100 * t.tension_change:+.2f} +/- "
                f"{100 * t.tension_change_sigma:.2f} % from the design")
        if level == Level.OK:
            level, reason = Level.WARN, text
        else:
            reason = f"{reason}; {text}"
    return level, reason


def peak_amplitude(result: HealthResult) -> float:
    """The largest zero-to-peak modal amplitude / b [-] of the modes the window's sensor
    sees (nan when it sees none)."""
    return result.window.response.peak_ratio


@dataclass
class StayHealth:
    """One accelerometer of a stay and its health monitor.

    Attributes:
        name: the stay; topic: the accelerometer's topic as configured.
        monitor: the accelerometer's health monitor (its position and axis map).
        tension_tolerance: see :func:`health_level`.
        level: the vibration level of this accelerometer's windows alone (NOT_ASSESSED
            until the first window); the stay's is :attr:`StayVibration.level`.
        reason: why that level.
        worst: the worst level of any window so far (NOT_ASSESSED before the first).
        last: the latest window's result and the log time [ns] of the sample that cut it.
        malformed: Imu payloads that could not be decoded.
        no_clock: messages that came while the node's sim-time clock still read 0.
        lost: messages the sensor's publisher sent that never reached the node (the
            node's count of sequence gaps while one publisher feeds the topic).
        dropped: windows cut but not analysed (the node's analysis queue was full).
        sensor: which accelerometer of the stay: "accelerometer", "accelerometer_2", ...
    """

    name: str
    topic: str
    monitor: StayHealthMonitor
    tension_tolerance: float
    level: Level = Level.NOT_ASSESSED
    reason: str = "no window analysed yet"
    worst: Level = Level.NOT_ASSESSED
    last: tuple[HealthResult, int] | None = None
    malformed: int = 0
    no_clock: int = 0
    lost: int = 0
    dropped: int = 0
    sensor: str = ACCELEROMETER.name

    kind = ACCELEROMETER

    @property
    def labels(self) -> tuple[str, ...]:
        """The modes of the stay's model."""
        return tuple(self.monitor.stay.labels)

    def feed(self, sample: tuple[int, float, float, float]) -> WindowJob | None:
        """One decoded sample (header stamp [ns], sensor axes [m/s^2]); the window it
        completes, with its mean wind fixed now, else None."""
        return self.monitor.cut(*sample)

    @property
    def key(self) -> str:
        """``<stay>/<sensor>``: unique in the fleet."""
        return f"{self.name}/{self.sensor}"


def _pool(pairs: list[tuple[float, float]]) -> tuple[float, float]:
    """One value [any unit] and its standard uncertainty from the sensors' (value, sigma):
    the one finite value as it is; several by inverse-variance weighting
    (:func:`.health.combine`), their plain mean (sigma nan) when no sigma is usable."""
    pairs = [(v, s) for v, s in pairs if math.isfinite(v)]
    if len(pairs) <= 1:
        return pairs[0] if pairs else (math.nan, math.nan)
    from .health import combine

    value, sigma = combine([v for v, _ in pairs], [s for _, s in pairs])
    if math.isfinite(value):
        return value, sigma
    return float(sum(v for v, _ in pairs) / len(pairs)), math.nan


@dataclass(frozen=True)
class CombinedWindow:
    """What a stay's accelerometers tell together about one window (see
    :meth:`FleetHealth.apply`).

    Attributes:
        end_ns: end of the window that was just analysed [ns].
        sensors: the accelerometers combined (in configured order): the ones whose latest
            window ends within half a step of ``end_ns``.
        frequency, damping: {mode: (value, sigma)}: frequency [Hz] and total damping ratio
            [-] pooled over the sensors that identified the mode (:func:`_pool`; the
            damping over those whose damping is usable: not near a node, not flagged).
        onset: {mode: (V0 [m/s], sigma)} pooled over the sensors' damping trends.
        tension: from the pooled out-of-plane frequencies, or None; tension_reason: why
            none ("" when there is one).
        amplitude: {sensor: largest modal amplitude / b [-]}; the stay's is the largest.
        level, reason: the stay's vibration level: the worst sensor's response level,
            raised to WARN by the pooled tension (:func:`response_level`) and by a load
            cell that disagrees with it (:meth:`FleetHealth.apply`).
        force: the stay's load cell averaged over the window [N] (nan: none, or withheld).
        demand: {mode: structural damping ratio [-] needed for V_design at the window's
            wind direction}; reserve: the pooled measured structural damping against it
            (:func:`.health.structural_reserve`); both None without a design speed.
    """

    end_ns: int
    sensors: tuple[str, ...]
    frequency: dict[str, tuple[float, float]]
    damping: dict[str, tuple[float, float]]
    onset: dict[str, tuple[float, float]]
    tension: TensionEstimate | None
    tension_reason: str
    amplitude: dict[str, float]
    level: Level
    reason: str
    force: float = math.nan
    demand: dict[str, float] | None = None
    reserve: dict | None = None


def combine_windows(stay: StayModel, results: list[tuple[str, HealthResult]],
                    tension_tolerance: float) -> CombinedWindow:
    """Combine the latest windows of a stay's accelerometers, ``results``: (sensor,
    result) in configured order.

    Per mode the frequency and the damping are pooled (inverse-variance) over the sensors
    that identified it. The tension is inverted once from the pooled out-of-plane
    frequencies: they are one property of the stay measured several times, and the
    inversion's consistency check (one tension for every mode) then sees the best
    estimate of each; with one sensor it is that sensor's own tension. No tension while
    any sensor's window may hold galloping (:func:`.health.galloping_reason`). The level
    is the worst sensor's response level, then the pooled tension's, then the damping
    reserve's (the pooled measured damping against the first sensor's demand: every
    sensor's window has the stay's one wind).
    """
    from .health import checked_tension, galloping_reason, structural_reserve

    labels = tuple(stay.labels)
    windows = [(name, r.window) for name, r in results]
    frequency = {k: _pool([(w.modes[k].frequency, w.modes[k].frequency_sigma)
                           for _, w in windows if w.modes[k].identified]) for k in labels}
    damping = {k: _pool([(w.modes[k].damping_ratio, w.modes[k].damping_sigma)
                         for _, w in windows if w.modes[k].damping_usable])
               for k in labels}
    onset = {}
    for k in labels:
        found = [r.onsets.get(k) for _, r in results]
        onset[k] = _pool([(o.speed, o.sigma) for o in found if o is not None and not o.reason])
    if len(results) == 1:
        tension, reason = results[0][1].tension, results[0][1].tension_reason
    else:
        reason = next((why for why in (galloping_reason(w) for _, w in windows) if why), "")
        tension = None
        if not reason:
            wanted = {k: v for k, v in frequency.items()
                      if k.startswith("w") and math.isfinite(v[0])}
            tension, reason = checked_tension(stay, {k: v[0] for k, v in wanted.items()},
                                              {k: v[1] for k, v in wanted.items()})
    named = len(results) > 1
    levels = [response_level(r.window.response, None, tension_tolerance,
                             name if named else "") for name, r in results]
    worst = max(range(len(levels)), key=lambda i: _severity(levels[i][0]))
    level, why = response_level(results[worst][1].window.response, tension,
                                tension_tolerance, results[worst][0] if named else "")
    first = results[0][1]
    reserve = structural_reserve(stay, first.window.model, first.demand, damping)
    level, why = reserve_level(level, why, reserve)
    return CombinedWindow(max(w.end_ns for _, w in windows),
                          tuple(name for name, _ in results), frequency, damping, onset,
                          tension, reason, {name: peak_amplitude(r) for name, r in results},
                          level, why, demand=first.demand, reserve=reserve)


def combined_values(combined: CombinedWindow, labels: tuple[str, ...],
                    per_sensor: bool) -> list[tuple[str, float]]:
    """(topic suffix, value) of a stay's combined window, in :data:`HEALTH_TOPICS` order,
    then (``per_sensor``: the stay has several accelerometers) each combined sensor's
    ``<sensor>/amplitude_ratio``. Only finite numbers (see :func:`health_values`)."""
    tension = combined.tension
    out: list[tuple[str, float]] = []
    for pattern in HEALTH_TOPICS:
        if "{label}" in pattern:
            if pattern in DEMAND_OUTPUTS:
                out.extend((pattern.format(label=k),
                            _demand_value(pattern, k, combined.demand, combined.reserve))
                           for k in labels)
                continue
            source = (combined.frequency if pattern.startswith("frequency") else
                      combined.damping if pattern.startswith("measured_damping")
                      else combined.onset)
            out.extend((pattern.format(label=k), source[k][0]) for k in labels)
        elif pattern == "tension":
            out.append((pattern, math.nan if tension is None else tension.tension))
        elif pattern == "tension_change":
            out.append((pattern, math.nan if tension is None else tension.tension_change))
        else:
            out.append((pattern, max(combined.amplitude.values(), default=math.nan)))
    out.append((MEASURED_FORCE, combined.force))
    if per_sensor:
        out.extend((f"{name}/{AMPLITUDE}", value) for name, value in combined.amplitude.items())
    return [(suffix, float(value)) for suffix, value in out if math.isfinite(value)]


@dataclass
class StayVibration:
    """A stay's accelerometers (one or more) and their combined health.

    Attributes:
        name: the stay; sensors: its accelerometers in configured order.
        tension_tolerance: see :func:`health_level` (the first accelerometer's).
        level, reason: the stay's vibration level (NOT_ASSESSED until the first window)
            and why; worst: the worst so far.
        last: the latest combination and the log time [ns] of the sample that cut it.
        load_cell: the stay's load cell, or None.
    """

    name: str
    sensors: list[StayHealth]
    tension_tolerance: float
    level: Level = Level.NOT_ASSESSED
    reason: str = "no window analysed yet"
    worst: Level = Level.NOT_ASSESSED
    last: tuple[CombinedWindow, int] | None = None
    load_cell: LoadCell | None = None
    #: the load cell's force over each accelerometer window cut and not yet applied, by
    #: (sensor key, window end [ns]): averaged when the window is cut, so that the node
    #: (which applies after its worker's analysis) and a replay (at once) average the
    #: same readings
    load_cell_windows: dict = field(default_factory=dict)
    #: the fleet message's damping reserve [-] (:meth:`FleetHealth.fleet_column`): the
    #: value shown, and the windows' values waiting for their time, (from [ns], value)
    fleet_reserve: float = math.nan
    fleet_pending: list = field(default_factory=list)
    #: windows whose reserve reached the fleet message later than their time (the node's
    #: analysis took longer than a step): there the node's rows differ from a replay's
    fleet_late: int = 0

    @property
    def labels(self) -> tuple[str, ...]:
        """The modes of the stay's model."""
        return self.sensors[0].labels

    @property
    def topic(self) -> str:
        """The first accelerometer's topic."""
        return self.sensors[0].topic

    @property
    def design_speed(self) -> float:
        """V_design [m/s] of the damping demand (the first accelerometer's; 0: none)."""
        return self.sensors[0].monitor.settings.design_speed

    def topics(self) -> list[str]:
        """Every health topic suffix of the stay (under ``<stay>/``)."""
        demand = self.design_speed > 0.0
        out = [pattern.format(label=label) for pattern in HEALTH_TOPICS
               if demand or pattern not in DEMAND_OUTPUTS
               for label in (self.labels if "{label}" in pattern else ("",))]
        if self.load_cell is not None:
            out.extend(LOAD_CELL.outputs)
        if len(self.sensors) > 1:
            out.extend(f"{s.sensor}/{AMPLITUDE}" for s in self.sensors)
        return out


class FleetHealth:
    """The health monitors of every stay with an accelerometer (see the module doc).

    Each accelerometer (``stays.<stay>.accelerometer.*``, ``accelerometer_2.*`` ...) has
    its own monitor (:attr:`sensors`, a :class:`StayHealth` each); each stay with one has a
    :class:`StayVibration` (:attr:`stays`) that combines them, and its load cell
    (``load_cell.*``), if any. :attr:`inputs` holds every sensor of every kind (each has
    ``kind``, ``topic``, ``feed``, ``malformed`` and ``no_clock``): the node subscribes to
    them and the replay reads them from a bag.

    Args:
        stays: the monitored stays (their models and orientations).
        params: the node's parameters (the stays' accelerometers).
        log: optional callable(str) told of each model built.

    Raises:
        InputError: an accelerometer's settings or a model cannot be used, or two stays'
            accelerometers share a topic (one line).
    """

    def __init__(self, stays: list[StaySpec], params: NodeParameters, log=None) -> None:
        self.stays: list[StayVibration] = []
        self.sensors: list[StayHealth] = []
        self.inputs: list[StayHealth | LoadCell] = []
        self.wind = None
        self._stay_count = len(stays)
        self._reserve_stays: list[tuple[int, StayVibration]] = []
        self._fleet_time: int | None = None
        #: called with the update time first by :meth:`fleet_column` (the node: apply
        #: the windows analysed on its worker that are due)
        self.catch_up = None
        models: dict[tuple[str, float], StayModel] = {}
        configured = []
        for stay in stays:
            values = params.stays.get(stay.name, {})
            for prefix in ACCELEROMETER.prefixes:
                settings = health_settings(stay.name, values, prefix)
                if settings is not None:
                    configured.append((stay, prefix, ACCELEROMETER.values(values, prefix),
                                       settings))
        if not configured:
            return
        from .health import StayHealthMonitor, WindHistory

        warm_up_analysis()

        seen: dict[str, str] = {}
        load_cells = [(stay, LOAD_CELL.values(params.stays.get(stay.name, {})))
                      for stay in stays]
        for stay, prefix, values in [(s, p, v) for s, p, v, _ in configured] + [
                (s, LOAD_CELL.prefix, v) for s, v in load_cells if v.get("topic")]:
            label = f"stays.{stay.name}.{prefix}topic"
            if values["topic"] in seen:
                raise InputError(f"{label} = {values['topic']!r} is also "
                                 f"{seen[values['topic']]}: each sensor needs its own topic")
            seen[values["topic"]] = label
        #: One history of the anemometer's wind for every stay, as long as the longest
        #: window (plus a bin at each end).
        self.wind = WindHistory(max([s.accumulator.window for *_, s in configured],
                                    default=1.0))
        by_stay: dict[str, StayVibration] = {}
        first_speed: dict[str, tuple[str, float]] = {}
        for stay, prefix, _, settings in configured:
            key, speed = first_speed.setdefault(stay.name, (prefix, settings.design_speed))
            if settings.design_speed != speed:
                raise InputError(
                    f"stays.{stay.name}.{prefix}design_speed = {settings.design_speed!r} "
                    f"differs from stays.{stay.name}.{key}design_speed = {speed!r}: V_design "
                    "is one speed per stay (give each accelerometer the same, or 0 to all)")
        for stay, prefix, values, settings in configured:
            model = self._model(stay, models, log)
            if settings.design_speed > 0.0:
                from ..precompute import require_uniform_wind

                try:
                    require_uniform_wind(model.config.wind,
                                         f"stays.{stay.name}.{prefix}design_speed (the "
                                         "damping demand)")
                except InputError as exc:
                    raise InputError(f"stay {stay.name}: {exc}") from None
            entry = StayHealth(stay.name, values["topic"],
                               StayHealthMonitor(model, settings, self.wind),
                               values["tension_tolerance"], sensor=prefix.rstrip("."))
            self.sensors.append(entry)
            if stay.name not in by_stay:
                by_stay[stay.name] = StayVibration(stay.name, [], entry.tension_tolerance)
                self.stays.append(by_stay[stay.name])
            by_stay[stay.name].sensors.append(entry)
        self.inputs = list(self.sensors)
        # A stay's load cell is read over its accelerometers' windows: kept for two of the
        # longest (a window is averaged when its analysis is done, after it was cut).
        for stay, values in load_cells:
            if values.get("topic") and stay.name in by_stay:
                vibration = by_stay[stay.name]
                longest = max(s.monitor.settings.accumulator.window
                              + s.monitor.settings.accumulator.step for s in vibration.sensors)
                vibration.load_cell = LoadCell(stay.name, LoadCellSettings.from_values(values),
                                               horizon=2.0 * longest)
                self.inputs.append(vibration.load_cell)
        self._stay_of = {entry.key: by_stay[entry.name] for entry in self.inputs}
        self._reserve_stays = [(k, by_stay[stay.name]) for k, stay in enumerate(stays)
                               if stay.name in by_stay and by_stay[stay.name].design_speed > 0]

    @staticmethod
    def _model(stay: StaySpec, models: dict, log) -> StayModel:
        """The stay's model in the vibration code's form, shared by stays of the same model
        and orientation."""
        from ..precompute import config_from_model
        from .stay import StayModel

        model = stay.evaluator.model
        key = (model.model_id, stay.evaluator.chord_bearing)
        if key not in models:
            try:
                config = config_from_model(model)
            except UserError as exc:
                raise InputError(f"stay {stay.name}: {exc}") from None
            config = dataclasses.replace(config, chord_bearing=stay.evaluator.chord_bearing)
            models[key] = StayModel.build(config)
            if log is not None:
                log(f"stay {stay.name}: vibration model built ({', '.join(models[key].labels)})")
        return models[key]

    def __bool__(self) -> bool:
        return bool(self.stays)

    def stay_of(self, entry: StayHealth | LoadCell) -> StayVibration:
        """The stay a sensor belongs to."""
        return self._stay_of[entry.key]

    def on_wind(self, t_ns: int, speed: float, direction_deg: float) -> None:
        """One accepted wind pair: reference speed V [m/s], direction [deg, from]."""
        if self.wind is not None:
            self.wind.add(t_ns, speed, direction_deg)

    def feed(self, entry: StayHealth | LoadCell, sample: tuple) -> WindowJob | None:
        """One decoded sample of the sensor ``entry`` (its kind's decode); the window an
        accelerometer sample completes, with its mean wind fixed now (and the stay's load
        cell averaged over it now), else None."""
        job = entry.feed(sample)
        if job is not None:
            stay = self.stay_of(entry)
            if stay.load_cell is not None:
                stay.load_cell_windows[(entry.key, job.window.end_ns)] = (
                    stay.load_cell.window_force(job.window.start_ns, job.window.end_ns))
        return job

    def analyse(self, entry: StayHealth, job: WindowJob) -> HealthResult:
        """Analyse a window (any thread; the jobs of one stay in the order they were cut)."""
        return entry.monitor.analyse(job)

    def apply(self, entry: StayHealth, result: HealthResult, t_ns: int
              ) -> tuple[StayVibration, CombinedWindow, LevelChange | None]:
        """Take a window's result of the accelerometer ``entry``, cut by the sample logged
        at ``t_ns``: the accelerometer's latest result and own level, then the stay's
        combination of every accelerometer whose latest window ends within half a step of
        this one (a silent accelerometer drops out; it never holds the others back), the
        stay's level; returns the stay, the combination and the level change, if any."""
        entry.last = (result, t_ns)
        level, entry.reason = health_level(result, entry.tension_tolerance)
        entry.level = level
        if entry.worst == Level.NOT_ASSESSED or _severity(level) > _severity(entry.worst):
            entry.worst = level
        stay = self.stay_of(entry)
        end_ns = result.window.end_ns
        half_step = int(entry.monitor.settings.accumulator.step * 5e8)
        current = [(s.sensor, s.last[0]) for s in stay.sensors if s.last is not None
                   and abs(s.last[0].window.end_ns - end_ns) <= half_step]
        combined = combine_windows(entry.monitor.stay, current, stay.tension_tolerance)
        if stay.load_cell is not None:
            window = stay.load_cell_windows.pop((entry.key, end_ns), None)
            for key in [k for k in stay.load_cell_windows if k[0] == entry.key and k[1] < end_ns]:
                del stay.load_cell_windows[key]  # windows the worker dropped unanalysed
            if window is None:  # a window fed without feed() (tests of apply alone)
                window = stay.load_cell.window_force(result.window.start_ns, end_ns)
            combined = self._with_load_cell(stay.load_cell, window, combined)
        stay.last = (combined, t_ns)
        shown_from = self.fleet_due(entry, t_ns)
        if shown_from is not None:
            if self._fleet_time is not None and shown_from <= self._fleet_time:
                stay.fleet_late += 1
            stay.fleet_pending.append((shown_from, least_reserve(combined.reserve)))
        previous, stay.reason = stay.level, combined.reason
        if (stay.worst == Level.NOT_ASSESSED
                or _severity(combined.level) > _severity(stay.worst)):
            stay.worst = combined.level
        if combined.level == previous:
            return stay, combined, None
        stay.level = combined.level
        return stay, combined, LevelChange(t_ns, f"{stay.name}/{VIBRATION}", previous,
                                           combined.level, combined.reason)

    @staticmethod
    def _with_load_cell(load_cell: LoadCell, window: ForceWindow, combined: CombinedWindow
                        ) -> CombinedWindow:
        """The stay's load cell over the window just analysed (``window``, averaged when it
        was cut), compared with the combined tension at its anchorage: its force on the
        combination, and WARN when they disagree."""
        comparison = None
        if combined.tension is not None:
            tension, sigma = anchorage_tension(combined.tension, load_cell.settings.anchorage)
            comparison = compare(window, tension, sigma, load_cell.settings)
        load_cell.last = (window, comparison)
        level, reason = combined.level, combined.reason
        if comparison is not None and not comparison.agree:
            if level == Level.OK:
                level, reason = Level.WARN, comparison.text()
            else:
                reason = f"{reason}; {comparison.text()}"
        return dataclasses.replace(combined, force=window.force, level=level, reason=reason)

    def levels(self) -> dict[str, str]:
        """{stay: vibration level name} of the stays with an accelerometer."""
        return {entry.name: entry.level.name for entry in self.stays}

    def fleet_due(self, entry: StayHealth, t_ns: int) -> int | None:
        """From when [ns] the fleet message shows the reserve of the window of ``entry``
        cut by the sample logged at ``t_ns``: one step later; None when its stay has no
        design speed."""
        if not self.stay_of(entry).design_speed > 0.0:
            return None
        return t_ns + int(round(entry.monitor.settings.accumulator.step * 1e9))

    def fleet_column(self, t_ns: int) -> np.ndarray | None:
        """The fleet message's :data:`outputs.FLEET_RESERVE` column at the update time
        ``t_ns`` [ns], a value per monitored stay in monitoring order; None when no stay
        has a design speed.

        A window's reserve is shown from one accelerometer step after the sample that cut
        it: the node analyses windows on its worker thread, and a time fixed by the data
        (not by when the analysis ends) gives the node and a replay the same rows: the
        node's ``catch_up`` applies the due windows first, waiting for its worker if need
        be. A result applied later than that all the same is counted (``fleet_late``)."""
        if not self._reserve_stays:
            return None
        if self.catch_up is not None:
            self.catch_up(t_ns)
        self._fleet_time = t_ns
        out = np.full(self._stay_count, np.nan)
        for index, stay in self._reserve_stays:
            due = [item for item in stay.fleet_pending if item[0] <= t_ns]
            if due:  # the latest due (a stay's sensors may have different steps)
                stay.fleet_reserve = max(due, key=lambda item: item[0])[1]
                stay.fleet_pending = [item for item in stay.fleet_pending if item[0] > t_ns]
            out[index] = stay.fleet_reserve
        return out


#: How long a stopping worker waits for the window in analysis [s].
ANALYSIS_STOP_TIMEOUT = 5.0


class AnalysisWorker:
    """One thread that analyses the windows cut by the executor, in the order they were
    cut (a stay's damping trend depends on it), from a bounded queue.

    :meth:`submit` never blocks: a window cut while ``depth`` windows wait is dropped and
    counted on its stay (``StayHealth.dropped``). Results wait in :meth:`take` for the
    caller's thread (the node's executor: it publishes, records and levels them); after
    each one ``notify`` is called from the worker (the node triggers a guard condition).

    Args:
        health: the stays' monitors (:meth:`FleetHealth.analyse`).
        depth: windows that may wait [-].
        notify: called (from the worker thread) after each result.
    """

    def __init__(self, health: FleetHealth, depth: int, notify) -> None:
        import queue
        import threading
        from collections import deque

        self._health = health
        self._notify = notify
        self._full = queue.Full
        self._jobs = queue.Queue(maxsize=depth)
        self._done: deque = deque()
        self._answered = threading.Condition()
        self._thread = threading.Thread(target=self._run, name="health-analysis",
                                        daemon=True)
        self._thread.start()

    def submit(self, entry: StayHealth, job: WindowJob, t_ns: int) -> bool:
        """Queue a window cut by the sample logged at ``t_ns``; False (and counted on the
        stay) if the queue is full."""
        try:
            self._jobs.put_nowait((entry, job, t_ns))
        except self._full:
            entry.dropped += 1
            return False
        return True

    def wait_result(self, timeout: float) -> bool:
        """Wait up to ``timeout`` [s] for a result to :meth:`take`; False if none came."""
        with self._answered:
            return self._answered.wait_for(lambda: bool(self._done), timeout)

    def take(self) -> list[tuple[StayHealth, HealthResult | None, int, str]]:
        """The results so far, oldest first: (stay, result or None, t_ns, why it failed)."""
        out = []
        while self._done:
            out.append(self._done.popleft())
        return out

    def _run(self) -> None:
        while (item := self._jobs.get()) is not None:
            entry, job, t_ns = item
            try:
                self._done.append((entry, self._health.analyse(entry, job), t_ns, ""))
            except Exception as exc:  # noqa: BLE001 - a bug must not stop the other stays
                self._done.append((entry, None, t_ns, f"{type(exc).__name__}: {exc}"))
            with self._answered:
                self._answered.notify_all()
            self._notify()

    def stop(self, timeout: float = ANALYSIS_STOP_TIMEOUT) -> None:
        """Let the window in analysis finish, drop the waiting ones, end the thread."""
        while True:
            try:
                self._jobs.get_nowait()
            except Exception:  # noqa: BLE001 - queue.Empty: none waits any more
                break
        while True:
            try:
                self._jobs.put_nowait(None)
                break
            except self._full:  # the worker is between two gets: make room again
                try:
                    self._jobs.get_nowait()
                except Exception:  # noqa: BLE001 - queue.Empty: the worker took it
                    pass
        self._thread.join(timeout=timeout)
