"""A bag's accelerometer record through the stay's health monitor: ``cable-gallop identify``.

Above the bag readers (it reads a bag with :func:`vibration_bags.read_vibration_bag`),
as the replay is: the ROS-free core it runs is :mod:`vibration`'s.
:func:`identify_bag` streams the samples of one Imu topic (and the wind, in time order)
through :class:`vibration.health.StayHealthMonitor`, the object a node feeds, and
summarises its
window results: frequencies and damping combined over the non-overlapping windows
(inverse-variance weights), the tension from the combined out-of-plane frequencies of
the windows whose own tension was read (no galloping, frequencies that fit one tension:
:func:`vibration.health.window_tension`), the measured damping of each mode against the model's
at the measured wind in wind-speed bins, the damping trend extrapolated to an
observed onset speed beside the model's V_cr, and the response levels. A load cell topic
(geometry_msgs/WrenchStamped, :mod:`sensors.load_cell`) is read beside it: its force over
the windows whose tension was read, against the vibration tension at its anchorage
(:func:`load_cell_comparison`).
:func:`retune` writes the cable file of the stay as measured and reports how V_cr at
the design direction moves. :meth:`BagIdentification.to_json` is what
``identify --json`` prints (fields in doc/json.md).
"""

from __future__ import annotations

import copy
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from .bag import BagError
from .bag.encoding import IMU_TYPE
from .bag.reading import find_wind_topics
from .config import CableConfig, load_cable
from .errors import InputError
from .files import FileInputError, write_text_file
from .mechanics.angles import theta_from_direction, wrap_degrees
from .mechanics.catenary import solve_static
from .model_file import PrecomputedModel
from .monitor import MonitorSettings, pairing_settings
from .pairing import WindPairing
from .precompute import config_from_model
from .sensors.accelerometer import window_problem
from .sensors.load_cell import (
    ForceComparison,
    ForceWindow,
    LoadCell,
    LoadCellSettings,
    anchorage_tension,
    compare,
)
from .vibration.accumulator import AccumulatorSettings, SensorStatistics, no_window_reason
from .vibration.damping_trend import DampingPoint, OnsetEstimate, bin_by_speed
from .vibration.health import (
    HealthResult,
    HealthSettings,
    StayHealthMonitor,
    WindHistory,
    checked_tension,
    combine,
    negative_damping,
)
from .vibration.identify import IdentificationSettings
from .vibration.response import LEVELS, NOT_ASSESSED, AcceptanceLimits, sensor_modes
from .vibration.stay import StayModel
from .vibration.tension import (
    CriticalSpeedShift,
    TensionEstimate,
    critical_speed_shift,
    tensions,
)
from .vibration_bags import SCALAR_TYPES, VibrationBag, read_engine, read_vibration_bag

NS_PER_S = 1_000_000_000
DEFAULT_WINDOW = 10800.0  # s: three hours (doc/vibration.md: window lengths)
REPORT_WINDOW, REPORT_STEP = 3600.0, 600.0  # s: the report's windows, for its time series
DEFAULT_OUTPUT_RATE = 2.0  # Hz: five times the highest modelled mode (v2, 0.24 Hz)
SPEED_BIN = 1.0  # m/s: width of the damping-against-wind bins


@dataclass
class BagIdentification:
    """The health of one stay as one accelerometer topic of a bag tells it.

    Attributes:
        bag, topic: where the samples came from; wind_topics: (speed, direction) or None.
        stay: the stay's model; settings: what the monitor was run with.
        results: every window's result, in time order.
        stats: the input counters of the accelerometer.
        frequencies_hz, frequency_sigma, damping_ratio, damping_sigma: combined over the
            non-overlapping (trend) windows, per label [Hz, -].
        model_damping_ratio: the model's damping of each mode at those windows' winds,
            averaged [-].
        tension: from the combined out-of-plane frequencies of the trend windows whose
            own tension was read; None with ``tension_reason``.
        damping_bins: {label: the trend windows' damping in wind-speed bins}.
        onsets: {label: the damping trend extrapolated to zero}.
        mean_speed, mean_direction_deg: the wind of the whole record [m/s, deg from].
        model_critical_speed: the model's V_cr at that direction [m/s] (nan: not
            assessed, inf: no onset below the search limit).
        retuned: the V_cr shift of the stay as measured, once :func:`retune` ran.
        reason: why no window was analysed and what would give one ("" when some were).
        damping_flag: {label: why the combined damping is no physical damping ratio,
            or ""}.
        engine: the bag's reader ("stream" or "vector"); read_s: its wall time [s].
    """

    bag: str
    topic: str
    wind_topics: tuple[str, str] | None
    stay: StayModel
    settings: HealthSettings
    results: list[HealthResult]
    stats: SensorStatistics
    frequencies_hz: dict[str, float]
    frequency_sigma: dict[str, float]
    damping_ratio: dict[str, float]
    damping_sigma: dict[str, float]
    model_damping_ratio: dict[str, float]
    tension: TensionEstimate | None
    tension_reason: str
    tension_windows: int
    damping_bins: dict[str, list[DampingPoint]]
    onsets: dict[str, OnsetEstimate]
    mean_speed: float
    mean_direction_deg: float
    model_critical_speed: float
    retuned: dict | None = None
    reason: str = ""
    damping_flag: dict[str, str] = field(default_factory=dict)
    load_cell: LoadCellResult | None = None
    engine: str = ""
    read_s: float = math.nan

    @property
    def trend(self) -> list[HealthResult]:
        """The non-overlapping windows (those combined and trended)."""
        return [r for r in self.results if r.in_trend]

    @property
    def level(self) -> str | None:
        """The worst response level of any window; NOT_ASSESSED when the sensor sees no
        mode; None without windows (see ``reason``)."""
        if not self.results:
            return None
        assessed = [r.level for r in self.results if r.level != NOT_ASSESSED]
        return max(assessed, key=LEVELS.index) if assessed else NOT_ASSESSED

    @property
    def sensor_modes(self) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """(modes the sensor sees, modes near a node of it) at its position."""
        return sensor_modes(self.stay, self.settings.position, self.settings.limits)

    def to_json(self) -> dict:
        """Plain JSON values (SI units; nan becomes null, inf "inf" when printed)."""
        cfg = self.settings
        t = self.tension
        peak = max((r.window.response.peak_ratio for r in self.results
                    if math.isfinite(r.window.response.peak_ratio)), default=math.nan)
        costs = [r.window.cost_s for r in self.results]
        seen, near = self.sensor_modes
        psi = {k: float(self.stay.shape_at(k, cfg.position)) / self.stay.shape_maximum(k)
               for k in self.stay.labels}
        damping = {k: math.nan if self.damping_flag.get(k) else v
                   for k, v in self.damping_ratio.items()}
        return {
            "bag": self.bag,
            "topic": self.topic,
            "stay": self.stay.config.name,
            "wind_topics": None if self.wind_topics is None else {
                "speed": self.wind_topics[0], "direction": self.wind_topics[1]},
            "sensor": {"position": cfg.position, "axis_map": list(cfg.axis_map),
                       "rate_hz": cfg.accumulator.rate,
                       "output_rate_hz": cfg.accumulator.output_rate},
            "window_s": cfg.accumulator.window,
            "step_s": cfg.accumulator.step,
            "windows": len(self.results),
            "windows_in_trend": len(self.trend),
            "reason": self.reason,
            "frequencies_hz": self.frequencies_hz,
            "frequency_sigma_hz": self.frequency_sigma,
            "model_frequencies_hz": self.stay.frequencies_hz(),
            "damping_ratio": damping,
            "damping_sigma": self.damping_sigma,
            "damping_flag": {k: self.damping_flag.get(k, "") for k in self.stay.labels},
            "model_damping_ratio": self.model_damping_ratio,
            "near_node": {k: k in near for k in self.stay.labels},
            "shape_ratio_at_sensor": psi,
            "near_node_fraction": cfg.limits.near_node_fraction,
            "tension": None if t is None else t.tension,
            "tension_sigma": None if t is None else t.tension_sigma,
            "tension_change": None if t is None else t.tension_change,
            "tension_change_sigma": None if t is None else t.tension_change_sigma,
            "horizontal_tension": None if t is None else t.horizontal_tension,
            "design_tension": _design_tension(self.stay.config) if t is None
            else t.design_tension,
            "cable_length": None if t is None else t.cable_length,
            "cable_length_sigma": None if t is None else t.cable_length_sigma,
            "tension_modes": [] if t is None else list(t.modes),
            "tension_windows": self.tension_windows,
            "tension_reason": self.tension_reason,
            "level": self.level,
            "level_modes": list(seen),
            "peak_amplitude_ratio": peak,
            "amplitude_limit_ratio": cfg.limits.amplitude_ratio,
            "mean_speed": self.mean_speed,
            "mean_direction_deg": self.mean_direction_deg,
            "model_V_cr": self.model_critical_speed,
            "damping_vs_model": {
                label: [{"speed": b.speed, "count": b.count, "measured": b.measured,
                         "sigma": b.sigma, "model": b.model, "model_least": b.model_least}
                        for b in bins]
                for label, bins in self.damping_bins.items()},
            "onset": {label: _onset_json(o) for label, o in self.onsets.items()},
            "retuned_cable": self.retuned,
            "series": [_window_json(r) for r in self.results],
            "input": {"accepted": self.stats.accepted, "rejected": dict(self.stats.rejected),
                      "gaps": self.stats.gaps, "restarts": self.stats.restarts,
                      "longest_restart_gap_s": self.stats.longest_restart_gap,
                      "missing_bins": self.stats.missing_bins,
                      "windows_withheld": dict(self.stats.windows_rejected)},
            "cost_per_window_s": float(np.mean(costs)) if costs else None,
            "load_cell": None if self.load_cell is None else self.load_cell.to_json(),
            "engine": self.engine, "read_s": self.read_s,
        }


@dataclass
class LoadCellResult:
    """A bag's load cell beside the vibration method (see :func:`load_cell_comparison`).

    Attributes:
        topic: its WrenchStamped topic; cell: the validated readings and counters.
        window: its force over the windows whose tension was read (pooled).
        comparison: against the combined vibration tension at its anchorage, or None
            (``reason`` says why).
    """

    topic: str
    cell: LoadCell
    window: ForceWindow
    comparison: ForceComparison | None
    reason: str = ""

    def to_json(self) -> dict:
        """Plain JSON values (SI units; nan becomes null)."""
        c, w, s = self.comparison, self.window, self.cell.settings
        return {
            "topic": self.topic, "anchorage": s.anchorage, "axis": s.axis,
            "accepted": self.cell.accepted, "rejected": dict(self.cell.rejected),
            "samples": w.samples, "rate_hz": w.rate, "force": w.force,
            "force_sigma": None if c is None else c.force_sigma,
            "vibration_tension": None if c is None else c.tension,
            "vibration_tension_sigma": None if c is None else c.tension_sigma,
            "difference": None if c is None else c.difference,
            "difference_sigma": None if c is None else c.difference_sigma,
            "difference_ratio": None if c is None else c.ratio,
            "agree": None if c is None else c.agree,
            "uncertainty": s.uncertainty, "tension_tolerance": s.tension_tolerance,
            "reason": self.reason}


def choose_force_topic(bag: VibrationBag, stay: str, topic: str | None) -> str | None:
    """The load cell topic: ``topic`` if given, else ``/<stay>/force`` or the bag's only
    WrenchStamped topic; None when the bag has none.

    Raises:
        BagError: ``topic`` is not a WrenchStamped topic of the bag, or several to choose
            from.
    """
    topics = sorted(bag.forces)
    if topic is not None:
        if topic not in bag.forces:
            raise BagError(f"the bag has no geometry_msgs/msg/WrenchStamped topic {topic} "
                           f"(WrenchStamped topics: {', '.join(topics) or 'none'})")
        return topic
    mine = [t for t in topics if t.endswith(f"/{stay}/force")]
    if len(mine) == 1 or len(topics) <= 1:
        return (mine or topics or [None])[0]
    raise BagError(f"several WrenchStamped topics ({', '.join(topics)}): name the load "
                   "cell's with --load-cell-topic")


def load_cell_comparison(bag: VibrationBag, topic: str, settings: LoadCellSettings,
                         result: BagIdentification) -> LoadCellResult:
    """The load cell's readings through :class:`sensors.load_cell.LoadCell` (validated as
    the node validates them), averaged over each trend window whose tension was read,
    pooled, and compared with the combined vibration tension at its anchorage."""
    stamps, forces = bag.forces[topic]
    span = (int(stamps[-1]) - int(stamps[0])) / NS_PER_S if len(stamps) else 0.0
    cell = LoadCell(result.stay.config.name, settings, horizon=span + 2.0)
    for t_ns, (fx, fy, fz) in zip(stamps.tolist(), forces.T.tolist()):
        cell.feed((t_ns, fx, fy, fz))
    windows = [cell.window_force(r.window.start_ns, r.window.end_ns)
               for r in result.trend if r.tension is not None]
    good = [w for w in windows if not w.reason]
    n = sum(w.samples for w in good)
    if n:
        mean = sum(w.samples * w.force for w in good) / n
        spread = sum(w.samples * (w.scatter ** 2 + (w.force - mean) ** 2) for w in good) / n
        length = sum((w.end_ns - w.start_ns) / NS_PER_S for w in good)
        pooled = ForceWindow(good[0].start_ns, good[-1].end_ns, mean, math.sqrt(spread), n,
                             n / length)
    else:
        reasons = sorted({w.reason for w in windows})
        pooled = ForceWindow(0, 0, math.nan, math.nan, 0, math.nan,
                             ", ".join(reasons) or "no window with a tension")
    comparison, reason = None, pooled.reason
    if result.tension is None:
        reason = reason or f"no vibration tension ({result.tension_reason})"
    elif not pooled.reason:
        tension, sigma = anchorage_tension(result.tension, settings.anchorage)
        comparison = compare(pooled, tension, sigma, settings)
    return LoadCellResult(topic, cell, pooled, comparison, reason)


def _design_tension(config: CableConfig) -> float:
    return tensions(solve_static(config.cable))["mean"]


def _onset_json(onset: OnsetEstimate) -> dict:
    slope_sigma = math.sqrt(onset.covariance[1][1]) if math.isfinite(
        onset.covariance[1][1]) else math.nan
    return {"speed": onset.speed, "sigma": onset.sigma, "intercept": onset.intercept,
            "slope": onset.slope, "slope_sigma": slope_sigma,
            "reduced_chi2": onset.reduced_chi2, "points": onset.points,
            "reason": onset.reason}


def _window_json(result: HealthResult) -> dict:
    w = result.window
    t = result.tension
    return {
        "start": w.start_ns / NS_PER_S, "end": w.end_ns / NS_PER_S, "speed": w.speed,
        "direction_deg": w.direction_deg, "level": w.response.level,
        "level_modes": list(w.response.seen),
        "in_trend": result.in_trend,
        "frequencies_hz": {k: e.frequency for k, e in w.modes.items()},
        "frequency_sigma_hz": {k: e.frequency_sigma for k, e in w.modes.items()},
        "damping_ratio": {k: math.nan if e.damping_flag else e.damping_ratio
                          for k, e in w.modes.items()},
        "damping_sigma": {k: e.damping_sigma for k, e in w.modes.items()},
        "damping_flag": {k: e.damping_flag for k, e in w.modes.items()},
        "near_node": {k: e.near_node for k, e in w.modes.items()},
        "model_damping_ratio": dict(w.model.damping_ratio),
        "tension": None if t is None else t.tension,
        "tension_sigma": None if t is None else t.tension_sigma,
        "tension_change": None if t is None else t.tension_change,
        "amplitude_ratio": {k: m.amplitude_ratio for k, m in w.response.modes.items()},
        "peak_amplitude_ratio": w.response.peak_ratio,
        "gap_s": w.gap_s,
    }


def choose_topic(bag: VibrationBag, stay: str | None) -> str:
    """The Imu topic of ``stay`` (``/<stay>/accel``, or the one topic naming it), or the
    bag's only Imu topic.

    Raises:
        BagError: no Imu topic, none of the stay, or several to choose from.
    """
    topics = sorted(bag.accel)
    if not topics:
        raise BagError(f"the bag has no sensor_msgs/msg/Imu topic; topics: "
                       f"{', '.join(sorted(bag.report.topics)) or 'none'}")
    if stay is not None:
        mine = [t for t in topics if t.endswith(f"/{stay}/accel")] or [
            t for t in topics if stay in t.split("/")]
        if len(mine) != 1:
            raise BagError(f"{'no' if not mine else 'several'} Imu topic of stay {stay!r} "
                           f"(Imu topics: {', '.join(topics)})")
        return mine[0]
    if len(topics) > 1:
        raise BagError(f"several Imu topics ({', '.join(topics)}): name the stay with --stay")
    return topics[0]


def sensor_rate(stamps: np.ndarray) -> float:
    """The input rate [Hz] the stamps show (median spacing).

    Raises:
        BagError: fewer than two distinct stamps.
    """
    steps = np.diff(stamps)
    steps = steps[steps > 0]
    if len(steps) == 0:
        raise BagError("the accelerometer topic holds fewer than two samples")
    return NS_PER_S / float(np.median(steps))


def identify_bag(path: str | Path, config: CableConfig | None, *, stay: str | None = None,
                 modes: list[str] | None = None, position: float | None = None,
                 axis_map: tuple[str, str, str] | None = None, window: float | None = None,
                 step: float | None = None, longest_window: float = DEFAULT_WINDOW,
                 output_rate: float = DEFAULT_OUTPUT_RATE,
                 speed_topic: str | None = None, direction_topic: str | None = None,
                 identification: IdentificationSettings | None = None,
                 limits: AcceptanceLimits | None = None, progress=None,
                 load_cell_topic: str | None = None, load_cell_anchorage: str | None = None,
                 engine: str = "auto", design_speed: float = 0.0) -> BagIdentification:
    """Identify the health of a stay from one accelerometer topic of a bag.

    Args:
        path: MCAP file or rosbag2 folder.
        config: the stay as designed (its model: expected frequencies, damping at the
            wind; its catenary: the tension inversion); None: the design cable of the
            bag's recipe (a simulated bag).
        stay: stay name choosing the Imu topic (default: the only one).
        modes: modes of the model (default: the config's).
        position, axis_map: sensor s/l and axis map; default: the bag's recipe (a real
            recording must give them).
        window, step: analysis window and the time between windows [s]; default
            ``longest_window`` (3 h) or the whole record if shorter; step = window.
        output_rate: rate of the analysed samples [Hz] (boxcar decimation of the input).
        speed_topic, direction_topic: the wind (default: the topics ending in
            wind/speed and wind/direction; none: frequencies and tension only).
        identification, limits: method settings and the acceptance limit.
        progress: optional callable(done, total) over the samples.
        load_cell_topic: the load cell's WrenchStamped topic (default ``/<stay>/force`` or
            the only one; none in the bag: no comparison).
        load_cell_anchorage: "lower" or "upper" (default: the bag's recipe, else lower).
            Its nominal rate is the recipe's, else the median rate of its stamps.
        engine: the bag's reader, "stream", "vector" or "auto" (see
            :func:`vibration_bags.read_vibration_bag`: the same results).
        design_speed: V_design [m/s]: each window's damping demand and reserve (0: none).

    Raises:
        BagError: unreadable bag, no or ambiguous Imu topic, unusable wind topics.
        InputError: missing sensor geometry, a window the record or rates cannot give.
    """
    started = time.perf_counter()
    bag = read_vibration_bag(path, engine)
    read_s = time.perf_counter() - started
    topic = choose_topic(bag, stay)
    if config is None:
        if bag.recipe is None:
            raise InputError("the bag records no recipe: give the stay's design with "
                             "--cable CABLE.yaml or --model MODEL")
        config = load_cable(bag.recipe.cable_path())
    sensor = bag.recipe.sensor if bag.recipe is not None else None
    position = position if position is not None else (sensor.position if sensor else None)
    axis_map = tuple(axis_map) if axis_map else (sensor.axis_map if sensor else None)
    if position is None or axis_map is None:
        raise InputError("the bag records no sensor geometry: give the accelerometer's "
                         "position (--position S_OVER_L) and axes (--axis-map +a1,+a2,+a3)")
    stamps, readings, _ = bag.accel[topic]
    rate = sensor_rate(stamps)
    if not (math.isfinite(output_rate) and output_rate > 0.0):
        raise InputError(f"the output rate must be a positive number of Hz, got {output_rate}")
    output_rate = min(float(output_rate), rate)
    record = (int(stamps[-1]) - int(stamps[0])) / NS_PER_S
    if window is None:
        window = min(longest_window, math.floor(record * output_rate) / output_rate)
    if short := window_problem(window, output_rate):
        raise InputError(f"window {window:g} s {short}: give a longer --window or a higher "
                         "--output-rate")
    settings = HealthSettings(
        position=float(position), axis_map=axis_map,
        accumulator=AccumulatorSettings(rate=rate, output_rate=output_rate, window=window,
                                        step=window if step is None else step),
        identification=identification or IdentificationSettings(),
        limits=limits or AcceptanceLimits(), design_speed=design_speed)
    if window > record + 1e-9:
        raise InputError(f"window {window:g} s is longer than the record ({record:g} s)")
    model = StayModel.build(config, modes)
    # before the analysis (minutes on a long record): a wrong or ambiguous topic fails now
    force_topic = choose_force_topic(bag, model.config.name, load_cell_topic)
    wind_topics = _wind_topics(bag, speed_topic, direction_topic)
    monitor = StayHealthMonitor(model, settings, WindHistory(record + settings.accumulator.step))
    results = _stream(monitor, stamps, readings, bag, wind_topics, progress)
    out = summarise(str(path), topic, wind_topics, monitor, results, bag)
    out.engine, out.read_s = read_engine(engine), read_s
    if not results:
        out.reason = no_window_reason(monitor.stats, settings.accumulator,
                                      monitor.accumulator.run, int(stamps[0]))
    if force_topic is not None:
        spec = bag.recipe.load_cell if bag.recipe is not None else None
        anchorage = load_cell_anchorage or (spec.anchorage if spec is not None else "lower")
        stamps = bag.forces[force_topic][0]
        rate = spec.rate if spec is not None else (sensor_rate(stamps) if len(stamps) > 1
                                                   else 1.0)
        out.load_cell = load_cell_comparison(
            bag, force_topic, LoadCellSettings(force_topic, anchorage=anchorage, rate=rate),
            out)
    return out


def _wind_topics(bag: VibrationBag, speed_topic: str | None, direction_topic: str | None
                 ) -> tuple[str, str] | None:
    topics = {t: kind for t, kind in bag.report.topics.items() if kind in SCALAR_TYPES}
    wanted = speed_topic is not None or direction_topic is not None
    if not wanted and not any(t.endswith("wind/speed") for t in topics):
        return None  # an accelerometer-only record: frequencies and tension still tell
    return find_wind_topics(topics, speed_topic, direction_topic)


def wind_pairs(speed_times: np.ndarray, speeds: np.ndarray, direction_times: np.ndarray,
               directions: np.ndarray) -> list[tuple[int, float, float]]:
    """(time [ns], speed [m/s], direction from [deg]) of every pair the wind monitor would
    make of these readings with its default settings: the one pairing rule of
    :mod:`pairing` (a speed and a direction of the same time pair whichever came first;
    else the latest direction not older than ``max_skew``), on the readings in time order
    (at equal times the order does not change the pairs)."""
    pairing = WindPairing(pairing_settings(MonitorSettings()))
    events = sorted([(int(t), 1, float(v)) for t, v in zip(direction_times, directions)]
                    + [(int(t), 0, float(v)) for t, v in zip(speed_times, speeds)],
                    key=lambda e: e[0])
    pairs = []
    for t, kind, value in events:
        pairs += pairing.on_direction(t, value) if kind else pairing.on_speed(t, value)
    pairs += pairing.flush()
    return [(p.time_ns, p.speed, math.degrees(p.direction_from)) for p in pairs]


def _stream(monitor: StayHealthMonitor, stamps: np.ndarray, readings: np.ndarray,
            bag: VibrationBag, wind_topics: tuple[str, str] | None, progress
            ) -> list[HealthResult]:
    """Feed the samples in time order (the wind up to each accelerometer sample first),
    as a node receives them."""
    wind: list[tuple[int, float, float]] = []
    if wind_topics is not None:
        (ts, vs), (td, vd) = bag.scalars[wind_topics[0]], bag.scalars[wind_topics[1]]
        wind = wind_pairs(ts, vs, td, vd)
    results = []
    values = readings.T
    total = len(stamps)
    # The samples between two wind samples go in one block (monitor.cut_block: the same
    # windows as sample by sample); each wind sample before the first sample after it.
    wind_ns = np.array([w[0] for w in wind], dtype=np.int64)
    edges = np.searchsorted(stamps, wind_ns, side="left")  # first sample at or after
    start, done = 0, 0
    for j, edge in enumerate([*edges.tolist(), total]):
        for job in monitor.cut_block(stamps[start:edge], values[start:edge]):
            results.append(monitor.analyse(job))
        start = max(start, edge)
        if j < len(wind) and edge < total:  # as sample by sample: none after the last
            monitor.on_wind(*wind[j])
        if progress is not None and total and (start - done >= 20000 or start == total):
            done = start
            progress(start, total)
    return results


def summarise(bag: str, topic: str, wind_topics: tuple[str, str] | None,
              monitor: StayHealthMonitor, results: list[HealthResult],
              source: VibrationBag) -> BagIdentification:
    """Combine the window results of one stay (see :class:`BagIdentification`)."""
    stay = monitor.stay
    trend = [r for r in results if r.in_trend]
    freq, fsig, zeta, zsig, model, flags = {}, {}, {}, {}, {}, {}
    for label in stay.labels:
        est = [r.window.modes[label] for r in trend if r.window.modes[label].identified]
        freq[label], fsig[label] = combine([e.frequency for e in est],
                                           [e.frequency_sigma for e in est])
        # every estimate of a mode the sensor sees, flagged negative ones too (leaving
        # them out would bias the mean up); the combination is flagged in its turn
        est = [e for e in est if not e.near_node]
        zeta[label], zsig[label] = combine([e.damping_ratio for e in est],
                                           [e.damping_sigma for e in est])
        predicted = [r.window.model.damping_ratio[label] for r in trend]
        predicted = [p for p in predicted if math.isfinite(p)]
        model[label] = float(np.mean(predicted)) if predicted else math.nan
        assessed = bool(predicted) and all(r.window.model.assessed for r in trend)
        flags[label] = negative_damping(zeta[label], zsig[label], model[label], assessed)
    tension, reason, used = _combined_tension(stay, trend)
    bins = {label: bin_by_speed([p for r in trend for p in r.window.damping_points()
                                 if p.label == label], SPEED_BIN) for label in stay.labels}
    onsets = monitor.last.onsets if monitor.last is not None else {}
    speed, direction = _record_wind(source, wind_topics)
    v_cr = math.nan
    if math.isfinite(direction):
        here = stay.stability(theta_from_direction(math.radians(direction),
                                                   stay.config.chord_bearing))
        if here.assessed:
            v_cr = here.checked_onsets(stay.config.settings.max_speed).critical_speed
    return BagIdentification(bag, topic, wind_topics, stay, monitor.settings, results,
                             monitor.stats, freq, fsig, zeta, zsig, model, tension, reason,
                             used, bins, onsets, speed, direction, v_cr,
                             damping_flag=flags)


def _combined_tension(stay: StayModel, trend: list[HealthResult]
                      ) -> tuple[TensionEstimate | None, str, int]:
    """The tension of the combined out-of-plane frequencies of the trend windows whose
    own tension was read (no galloping, consistent frequencies)."""
    quiet = [r for r in trend if r.tension is not None]
    if not quiet:
        return None, (f"no window gives a tension (first: {trend[0].tension_reason})"
                      if trend else "no analysis window"), 0
    freq, sigma = {}, {}
    for label in (x for x in stay.labels if x.startswith("w")):
        est = [r.window.modes[label] for r in quiet if r.window.modes[label].identified]
        freq[label], sigma[label] = combine([e.frequency for e in est],
                                            [e.frequency_sigma for e in est])
    estimate, reason = checked_tension(stay, freq, sigma)
    return estimate, reason, len(quiet)


def _record_wind(bag: VibrationBag, wind_topics: tuple[str, str] | None
                 ) -> tuple[float, float]:
    if wind_topics is None:
        return math.nan, math.nan
    speeds = bag.scalars[wind_topics[0]][1]
    angles = np.radians(bag.scalars[wind_topics[1]][1])
    if len(speeds) == 0 or len(angles) == 0:
        return math.nan, math.nan
    direction = math.degrees(math.atan2(np.sin(angles).mean(), np.cos(angles).mean()))
    return float(speeds.mean()), wrap_degrees(direction)


def retune(result: BagIdentification, path: str | Path) -> CriticalSpeedShift:
    """Write the cable file of the stay as measured (the unstretched length whose
    catenary has the identified out-of-plane frequencies) and record, in
    ``result.retuned``, how V_cr at the design direction moves.

    Raises:
        InputError: no tension was identified, or the file cannot be written.
    """
    if result.tension is None:
        raise InputError(f"no retuned cable: {result.tension_reason}")
    design = result.stay.config
    measured = write_retuned_cable(design, result.tension.cable_length, path, note=(
        f"Tension {result.tension.tension:.0f} N from {', '.join(result.tension.modes)} "
        f"identified in {result.bag} ({result.topic})."))
    shift = critical_speed_shift(design, measured, list(result.stay.labels))
    result.retuned = {
        "path": str(path), "cable_length": result.tension.cable_length,
        "design_cable_length": design.cable.cable_length, "theta_deg": shift.theta_deg,
        "modes": list(shift.modes), "V_cr_design": shift.design,
        "V_cr_measured": shift.measured, "V_cr_shift": shift.change}
    return shift


def write_retuned_cable(config: CableConfig, cable_length: float, path: str | Path,
                        name: str | None = None, note: str = "") -> CableConfig:
    """Write the cable YAML of the stay as measured and load it back.

    Same schema (``cable_gallop_ros/cable/1``) and fields as ``config``'s file; only
    ``geometry.cable_length``, ``name`` and ``description`` change, and the ``aero``
    reference is rewritten relative to the new file. ``cable-gallop precompute`` builds
    the model of the measured stay from it.

    Returns:
        The configuration :func:`config.load_cable` reads back from ``path``.
    """
    path = Path(path)
    source = copy.deepcopy(config.source)
    source["geometry"]["cable_length"] = float(cable_length)
    source["name"] = name or f"{config.name}_measured"
    text = (f"{config.name} retuned from measured vibration: unstretched length "
            f"{cable_length:.4f} m (design {config.cable.cable_length:.4f} m)")
    source["description"] = f"{text}. {note}".strip()
    if config.aero_paths:  # the same sets in the same priority order, from the new place
        source["aero"] = [_relative_to(p, path.resolve().parent) for p in config.aero_paths]
    header = ("# Written by cable-gallop identify --retuned-cable; schema in "
              "config/README.md.\n")
    try:
        write_text_file(path, header + yaml.safe_dump(source, sort_keys=False),
                        "retuned cable file")
    except FileInputError as exc:
        raise InputError(str(exc)) from None
    return load_cable(path, with_aero=bool(config.aero_sets))


def _relative_to(target: str, folder: Path) -> str:
    try:
        return os.path.relpath(target, folder)
    except ValueError:  # another drive: keep it absolute
        return str(target)


def _number(value: float, fmt: str) -> str:
    return "n/a" if not math.isfinite(value) else format(value, fmt)


def summary_text(result: BagIdentification) -> str:
    """A human-readable account of :class:`BagIdentification` (what ``identify`` prints
    without --json)."""
    head = (f"{result.bag}: {result.topic}, stay {result.stay.config.name}, "
            f"{len(result.results)} window(s) of {result.settings.accumulator.window:g} s")
    if not result.results:
        return f"{head}: no window analysed, level n/a\n  {result.reason}"
    seen, near = result.sensor_modes
    level = f"level {result.level}"
    if near:
        level += (f" (from {', '.join(seen) or 'no mode'}; near a node of the sensor, not "
                  f"counted: {', '.join(near)})")
    lines = [f"{head} ({len(result.trend)} not overlapping), {level}"]
    model = result.stay.frequencies_hz()
    for label in result.stay.labels:
        flag = result.damping_flag.get(label, "")
        if label in near:
            damping = "damping not read (the sensor is near a node of the mode)"
        elif flag:
            damping = f"damping flagged: {flag}"
        else:
            damping = (f"damping {_number(100 * result.damping_ratio[label], '.3f')} +/- "
                       f"{_number(100 * result.damping_sigma[label], '.3f')} %")
        lines.append(
            f"  {label}: f = {_number(result.frequencies_hz[label], '.5f')} +/- "
            f"{_number(result.frequency_sigma[label], '.5f')} Hz (model "
            f"{model[label]:.5f}), {damping} (model "
            f"{_number(100 * result.model_damping_ratio[label], '.3f')} %)")
    t = result.tension
    if t is None:
        lines.append(f"  tension: not identified ({result.tension_reason})")
    else:
        lines.append(f"  tension {t.tension:.0f} +/- {t.tension_sigma:.0f} N (mean along the "
                     f"cable; design {t.design_tension:.0f} N): change "
                     f"{100 * t.tension_change:+.2f} +/- {100 * t.tension_change_sigma:.2f} %"
                     f" from {', '.join(t.modes)}")
    for label, onset in result.onsets.items():
        if not onset.reason:
            lines.append(f"  damping trend of {label}: onset {onset.speed:.2f} +/- "
                         f"{onset.sigma:.2f} m/s (model V_cr "
                         f"{_number(result.model_critical_speed, '.2f')} m/s)")
    if result.load_cell is not None:
        lines.append(_load_cell_text(result.load_cell))
    if result.retuned is not None:
        r = result.retuned
        lines.append(f"  retuned cable {r['path']}: V_cr at theta = {r['theta_deg']:g} deg "
                     f"{r['V_cr_design']:.3f} -> {r['V_cr_measured']:.3f} m/s "
                     f"({r['V_cr_shift']:+.3f} m/s)")
    return "\n".join(lines)


def _load_cell_text(lc: LoadCellResult) -> str:
    """The summary's load cell line."""
    head = f"  load cell {lc.topic}: {lc.cell.accepted} readings"
    rejected = sum(lc.cell.rejected.values())
    if rejected:
        head += f" ({rejected} rejected)"
    c = lc.comparison
    if c is None:
        return f"{head}; no comparison ({lc.reason})"
    return (f"{head}; force {c.force:.0f} +/- {c.force_sigma:.0f} N, vibration tension at "
            f"the {c.anchorage} anchorage {c.tension:.0f} +/- {c.tension_sigma:.0f} N: "
            f"difference {100 * c.ratio:+.2f} +/- {100 * c.difference_sigma / c.tension:.2f} "
            f"%, {'they agree' if c.agree else 'they DISAGREE'}")


def report_identification(bag: str | Path, model: PrecomputedModel, topics: dict[str, str],
                          stay: str) -> BagIdentification | None:
    """The vibration section of a replay report: None when the bag has no accelerometer
    (``topics``: topic -> type, e.g. the replay's ignored topics), else the
    identification against the stay the model was built from, in windows of an hour
    every ten minutes (the time series the report plots; the stay's topic is chosen by
    name when there are several)."""
    imu = [t for t, kind in topics.items() if kind == IMU_TYPE]
    if not imu:
        return None
    return identify_bag(bag, config_from_model(model), stay=stay if len(imu) > 1 else None,
                        longest_window=REPORT_WINDOW, step=REPORT_STEP)


def model_damping_curves(result: BagIdentification, speeds: np.ndarray
                         ) -> dict[str, np.ndarray]:
    """The model's damping ratio of each mode [-] at reference speeds ``speeds`` [m/s] and
    the record's mean direction (nan where not assessed)."""
    curves = {label: np.full(len(speeds), math.nan) for label in result.stay.labels}
    if not math.isfinite(result.mean_direction_deg):
        return curves
    theta = theta_from_direction(math.radians(result.mean_direction_deg),
                                 result.stay.config.chord_bearing)
    for k, speed in enumerate(np.asarray(speeds, dtype=float)):
        state = result.stay.modal_state(float(speed), theta)
        for label in curves:
            curves[label][k] = state.damping_ratio[label]
    return curves


def report_table(result: BagIdentification) -> dict:
    """The summary rows of the report's vibration section (SI units in the keys)."""
    data = result.to_json()
    table = {"accelerometer topic": result.topic,
             "windows (not overlapping)": f"{data['windows']} ({data['windows_in_trend']})",
             "window / step [s]": f"{data['window_s']:g} / {data['step_s']:g}",
             "response level": data["level"],
             "peak amplitude / b [-]": data["peak_amplitude_ratio"]}
    for label in result.stay.labels:
        table[f"f {label} [Hz] (model)"] = (
            f"{_number(data['frequencies_hz'][label], '.5f')} +/- "
            f"{_number(data['frequency_sigma_hz'][label], '.5f')} "
            f"({data['model_frequencies_hz'][label]:.5f})")
        table[f"damping {label} [%] (model)"] = (
            f"{_number(100 * data['damping_ratio'][label], '.3f')} +/- "
            f"{_number(100 * data['damping_sigma'][label], '.3f')} "
            f"({_number(100 * data['model_damping_ratio'][label], '.3f')})")
    t = result.tension
    table["tension [N]"] = result.tension_reason if t is None else (
        f"{t.tension:.0f} +/- {t.tension_sigma:.0f} (change {100 * t.tension_change:+.2f} "
        f"+/- {100 * t.tension_change_sigma:.2f} %)")
    table["model V_cr at the mean direction [m/s]"] = result.model_critical_speed
    for label, onset in result.onsets.items():
        table[f"damping trend {label}"] = onset.reason or (
            f"onset {onset.speed:.2f} +/- {onset.sigma:.2f} m/s")
    return table
