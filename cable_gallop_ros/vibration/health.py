"""Cable health of one stay from its accelerometer, streaming: the object a node feeds.

:class:`StayHealthMonitor` is fed like :class:`cable_gallop_ros.monitor.WindMonitor`:
one call per received sample, times in integer nanoseconds of the node's clock, no
ROS. ``on_sample(t_ns, ax, ay, az)`` takes one accelerometer reading (sensor axes,
m/s^2); when an analysis window falls due (every ``step`` seconds once ``window``
seconds are held, see :mod:`.accumulator`) it is analysed at once and a
:class:`HealthResult` is returned, else None. ``on_wind(t_ns, speed, direction_deg)``
takes the reference wind speed V and the meteorological direction; a
:class:`WindHistory` may be shared by every stay of one anemometer.

Per window (:func:`analyse_window`): frequencies and damping of every mode of the model
(:mod:`.identify`), the response levels (:mod:`.response`), the linear model's modal
damping at the window's mean wind (:meth:`.stay.StayModel.modal_state`), the tension from
the out-of-plane frequencies (:mod:`.tension`) unless the stay may be galloping (see
:func:`galloping_reason`: the coupled in-plane/out-of-plane motion of a galloping stay
shifts the out-of-plane peak, which the inversion would read as a tension change) or
the out-of-plane frequencies fit no single tension (the same coupling near onset), and
the damping trend of each mode over the
windows seen so far, extrapolated to zero (:mod:`.damping_trend`). Only windows that do
not overlap the previous window of the trend enter it (overlapping windows share their
data, so their scatter is not independent).

The offline ``cable-gallop identify`` streams a bag's samples through this same object
(:mod:`vibration_analysis`), so a node that feeds it the same samples reports the same numbers.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..mechanics.angles import theta_from_direction, wrap_degrees
from .accumulator import (
    AccumulatorSettings,
    SensorAccumulator,
    SensorStatistics,
    SensorWindow,
    parse_axis_map,
)
from .damping_trend import DampingPoint, OnsetEstimate, extrapolate_onset
from .identify import IdentificationSettings, ModeEstimate, identify_modes
from .response import AcceptanceLimits, ResponseStatistics, response_statistics
from .stay import ModalState, StayModel
from .tension import TensionEstimate, estimate_tension, inconsistency

NS_PER_S = 1_000_000_000


def local_components(readings: np.ndarray, axis_map: tuple[str, str, str]) -> np.ndarray:
    """Accelerations along (a1, a2, a3) [m/s^2] from sensor readings, shape (3, k)."""
    return parse_axis_map(axis_map).T @ np.asarray(readings, dtype=float)


def combine(values: list[float], sigmas: list[float]) -> tuple[float, float]:
    """Inverse-variance weighted mean and its standard uncertainty (nan if none usable)."""
    pairs = [(v, s) for v, s in zip(values, sigmas)
             if math.isfinite(v) and math.isfinite(s) and s > 0.0]
    if not pairs:
        return math.nan, math.nan
    w = np.array([1.0 / s**2 for _, s in pairs])
    return float(np.sum(w * [v for v, _ in pairs]) / w.sum()), float(1.0 / math.sqrt(w.sum()))


@dataclass(frozen=True)
class WindowAnalysis:
    """One analysed window.

    Attributes:
        start_ns, end_ns: the window [ns]; speed: mean reference speed V [m/s];
        direction_deg: circular mean direction [deg, from]; theta_deg: paper's angle
        [deg] (nan without wind).
        modes: identified modes; response: levels; model: the linear model at this wind.
        cost_s: processing time of the window [s] (wall clock: not reproducible).
        gap_s: time in gaps, skipped by the analysis [s].
    """

    start_ns: int
    end_ns: int
    speed: float
    direction_deg: float
    theta_deg: float
    modes: dict[str, ModeEstimate]
    response: ResponseStatistics
    model: ModalState
    cost_s: float
    gap_s: float = 0.0

    def damping_points(self) -> list[DampingPoint]:
        """The window's identified damping beside the model's, one point per mode the
        sensor sees (a mode near a node of the sensor is left out). A flagged negative
        estimate enters with its value: it is scatter about a small damping, and leaving
        it out would bias a mean or a trend upwards."""
        return [DampingPoint(label, self.speed, self.theta_deg, e.damping_ratio,
                             e.damping_sigma, self.model.damping_ratio[label],
                             self.model.least_damping_ratio)
                for label, e in self.modes.items()
                if e.identified and not e.near_node and math.isfinite(e.damping_ratio)]


def analyse_window(readings: np.ndarray, rate: float, start_ns: int, stay: StayModel,
                   position: float, axis_map: tuple[str, str, str], speed: float,
                   direction_deg: float, settings: IdentificationSettings | None = None,
                   limits: AcceptanceLimits | None = None,
                   valid: np.ndarray | None = None) -> WindowAnalysis:
    """Identify the modes and response levels of one window.

    Args:
        readings: sensor readings [m/s^2], shape (3, n), uniform at ``rate`` [Hz].
        start_ns: time of the first reading [ns].
        stay: the stay's model (expected frequencies, shapes, damping at the wind).
        position: sensor s/l; axis_map: the sensor's axis map.
        speed: mean reference wind speed V [m/s]; direction_deg: mean direction [deg,
            from]; nan when no wind was received (the model's damping is then nan).
        valid: per sample, False in a gap (skipped); None: no gap.

    A mode whose shape at the sensor is small is marked ``near_node`` (see
    :mod:`.response`); a negative damping estimate is flagged (``damping_flag``) unless
    the model predicts that mode unstable at the window's wind: a stable stay has no
    negative damping, so such a number is the estimator's scatter, not a damping ratio.
    """
    settings = settings or IdentificationSettings()
    limits = limits or AcceptanceLimits()
    started = time.perf_counter()
    local = local_components(readings, axis_map)
    modes = identify_modes(local[1], local[2], rate, stay.frequencies_hz(), settings, valid)
    found = {k: e.frequency for k, e in modes.items() if e.identified}
    response = response_statistics(local, rate, stay, position, found, limits, valid)
    theta = math.nan
    if math.isfinite(direction_deg) and math.isfinite(speed):
        theta = float(theta_from_direction(math.radians(direction_deg),
                                           stay.config.chord_bearing))
        model = stay.modal_state(speed, theta)
    else:
        model = stay.not_assessed(speed, theta)
    modes = {k: dataclasses.replace(e, near_node=k in response.near_node,
                                    damping_flag=damping_flag(e, model))
             for k, e in modes.items()}
    end_ns = start_ns + int(round(readings.shape[1] / rate * NS_PER_S))
    gap_s = 0.0 if valid is None else float(np.count_nonzero(~np.asarray(valid))) / rate
    return WindowAnalysis(start_ns, end_ns, speed, direction_deg, math.degrees(theta), modes,
                          response, model, time.perf_counter() - started, gap_s)


def damping_flag(estimate: ModeEstimate, model: ModalState) -> str:
    """Why an identified damping ratio is not a physical one, or "" (see
    :func:`negative_damping`)."""
    if not (estimate.identified and math.isfinite(estimate.damping_ratio)):
        return ""
    return negative_damping(estimate.damping_ratio, estimate.damping_sigma,
                            model.damping_ratio.get(estimate.label, math.nan), model.assessed)


def negative_damping(zeta: float, sigma: float, predicted: float, assessed: bool) -> str:
    """Why a damping estimate ``zeta`` +/- ``sigma`` [-] is not a physical damping ratio,
    or "": a negative estimate where the model predicts the mode stable at the wind
    (``predicted`` > 0, ``assessed``) or cannot assess the wind is the estimator's
    scatter about a small positive value, not a damping ratio to print or publish.
    Where the model predicts the mode unstable a negative value is what a growing
    response shows, and is kept."""
    if not zeta < 0.0:
        return ""
    value = f"{100 * zeta:.3f} +/- {100 * sigma:.3f} %"
    if assessed and predicted < 0.0:
        return ""
    if assessed:
        return (f"negative estimate {value} where the model predicts {100 * predicted:.3f} "
                "% (stable): not a physical damping ratio")
    return (f"negative estimate {value} and no assessed wind to tell a growing response: "
            "not read as a damping ratio")


class WindHistory:
    """Wind of the last ``span`` seconds in bins, for the mean wind of analysis windows.

    The sums of V, cos and sin of the direction and the count are kept per bin of
    ``bin_width`` seconds (bins aligned on multiples of the width since the epoch); the
    mean over a window sums the bins its span touches (at most one bin width too much at
    each end: 10 s in hours by default). One history serves every stay of an anemometer.
    """

    def __init__(self, span: float, bin_width: float = 10.0) -> None:
        if not (math.isfinite(span) and span > 0.0 and math.isfinite(bin_width)
                and bin_width > 0.0):
            raise InputError("wind history span and bin width must be positive")
        self._bin_ns = int(bin_width * NS_PER_S)
        self._keep = int(math.ceil(span / bin_width)) + 2
        self._bins: deque[list] = deque()  # [index, sum V, sum cos, sum sin, count]

    def add(self, t_ns: int, speed: float, direction_deg: float) -> None:
        """One wind sample: reference speed V [m/s], direction [deg, from]. Non-finite
        values and samples older than the newest bin are ignored (the monitor that feeds
        the node's wind has validated it already)."""
        if not (math.isfinite(speed) and math.isfinite(direction_deg)):
            return
        index = t_ns // self._bin_ns
        if self._bins and index < self._bins[-1][0]:
            return
        if not self._bins or index > self._bins[-1][0]:
            self._bins.append([index, 0.0, 0.0, 0.0, 0])
            while len(self._bins) > self._keep:
                self._bins.popleft()
        angle = math.radians(direction_deg)
        row = self._bins[-1]
        row[1] += speed
        row[2] += math.cos(angle)
        row[3] += math.sin(angle)
        row[4] += 1

    def mean(self, start_ns: int, end_ns: int) -> tuple[float, float, int]:
        """(mean V [m/s], circular mean direction [deg, from], samples) over the bins that
        [start_ns, end_ns) touches; nan without samples."""
        first, last = start_ns // self._bin_ns, (end_ns - 1) // self._bin_ns
        v = c = s = 0.0
        n = 0
        for index, sv, sc, ss, count in self._bins:
            if first <= index <= last:
                v, c, s, n = v + sv, c + sc, s + ss, n + count
        if n == 0:
            return math.nan, math.nan, 0
        return v / n, wrap_degrees(math.degrees(math.atan2(s, c))), n


@dataclass(frozen=True)
class HealthSettings:
    """How one stay's accelerometer is read and analysed.

    Attributes:
        position: sensor abscissa s/l [-] (0 = lower anchorage).
        axis_map: the local direction (+a1, -a2, ...) of the sensor's x, y and z axes.
        accumulator: input validation, decimation and windowing.
        identification: frequency and damping identification.
        limits: acceptance limits of the response levels.
        trend_windows: the damping trend holds the last this many non-overlapping
            windows [-] (56 = a week of 3 h windows).
        design_speed: V_design [m/s] of the damping demand (:func:`window_demand`); 0:
            none.
    """

    position: float
    axis_map: tuple[str, str, str] = ("+a1", "+a2", "+a3")
    accumulator: AccumulatorSettings = field(default_factory=AccumulatorSettings)
    identification: IdentificationSettings = field(default_factory=IdentificationSettings)
    limits: AcceptanceLimits = field(default_factory=AcceptanceLimits)
    trend_windows: int = 56
    design_speed: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.design_speed) and self.design_speed >= 0.0):
            raise InputError(f"design_speed must be a speed [m/s] >= 0 (0: no damping "
                             f"demand), got {self.design_speed!r}")
        if not (math.isfinite(self.position) and 0.0 < self.position < 1.0):
            raise InputError(f"accelerometer position s/l must lie in (0, 1), got "
                             f"{self.position!r}")
        parse_axis_map(self.axis_map)
        if self.trend_windows < 3:
            raise InputError("trend_windows must be at least 3")


@dataclass(frozen=True)
class WindowJob:
    """A window that fell due, with the mean wind over it (see
    :meth:`StayHealthMonitor.cut`).

    Attributes:
        window: the accumulator's window (sensor axes, uniform samples).
        speed, direction_deg: mean reference speed V [m/s] and direction [deg, from]
            over the window; nan without wind.
    """

    window: SensorWindow
    speed: float
    direction_deg: float


@dataclass(frozen=True)
class HealthResult:
    """What one analysis window tells about the stay.

    Attributes:
        window: the identified modes, levels and model damping of the window.
        tension: the tension from the window's out-of-plane frequencies, or None.
        tension_reason: why there is none ("" when there is).
        in_trend: the window entered the damping trend (it overlaps no earlier trend
            window).
        onsets: {label: the damping trend of the mode extrapolated to zero}.
        demand: {label: structural damping ratio [-] the mode needs for the settings'
            ``design_speed`` at the window's wind direction}; None without a design
            speed, a wind direction, or a coefficient set there (:func:`window_demand`).
        reserve: the window's measured structural damping against the demand
            (:func:`structural_reserve`); None without a demand.
    """

    window: WindowAnalysis
    tension: TensionEstimate | None
    tension_reason: str
    in_trend: bool
    onsets: dict[str, OnsetEstimate]
    demand: dict[str, float] | None = None
    reserve: dict | None = None

    @property
    def level(self) -> str:
        """Response level of the window: OK, WARN or ERROR."""
        return self.window.response.level


def galloping_reason(window: WindowAnalysis) -> str:
    """Why the window may hold galloping (then its frequencies are not read as tension),
    or "": the model predicts instability at the window's mean wind (least modal damping
    below zero); or, without a wind the model can assess, the response level is ERROR;
    or an identified mode's damping is negative by more than two standard deviations
    (a growing response, whatever the model says)."""
    model = window.model
    if model.assessed and model.least_damping_ratio < 0.0:
        return (f"the model predicts galloping at the window's wind (V = "
                f"{window.speed:.2f} m/s, least damping {model.least_damping_ratio:.2g})")
    if not model.assessed and window.response.level == "ERROR":
        return "response level ERROR and no assessed wind to tell buffeting from galloping"
    growing = [k for k, e in window.modes.items() if e.identified
               and e.damping_ratio + 2.0 * e.damping_sigma < 0.0]
    if growing:
        return f"negative measured damping of {', '.join(growing)}: a growing response"
    return ""


def window_demand(stay: StayModel, window: WindowAnalysis, design_speed: float
                  ) -> dict[str, float] | None:
    """The damping demand of every mode for V_design ``design_speed`` [m/s] at the
    window's mean wind direction (:func:`damping_demand.demand_at` on the stay's model:
    the structural damping ratio [-] each mode needs so that no onset lies below
    V_design there); None for no design speed (0), no wind direction, or no coefficient
    set holding that direction."""
    if not (design_speed > 0.0 and math.isfinite(window.theta_deg)):
        return None
    from ..damping_demand import demand_at

    cfg = stay.config
    found = demand_at(stay.galerkin, cfg.aero_sets, cfg.cable.chord_inclination,
                      cfg.speed_factor, math.radians(window.theta_deg), design_speed,
                      diameter=cfg.cable.diameter, kinematic_viscosity=cfg.kinematic_viscosity)
    return dict(found.required) if found.assessed else None


def structural_reserve(stay: StayModel, model: ModalState, demand: dict[str, float] | None,
                       damping: dict[str, tuple[float, float]]) -> dict | None:
    """The measured structural damping of each mode against its ``demand``
    (:func:`damping_demand.damping_reserve`): ``damping`` {label: (total damping ratio,
    sigma)} measured (nan where not usable), less the model's aerodynamic part at the
    window's wind (``model``: its total minus the stay's installed structural damping).
    None without a demand or where the model cannot assess the wind (no aerodynamic part
    to remove)."""
    if demand is None or not model.assessed:
        return None
    from ..damping_demand import damping_reserve
    from ..mechanics.damper import modal_damping_ratios

    return damping_reserve({k: v for k, (v, _) in damping.items()},
                           {k: e for k, (_, e) in damping.items()}, model.damping_ratio,
                           modal_damping_ratios(stay.galerkin), demand)


def usable_damping(modes: dict[str, ModeEstimate]) -> dict[str, tuple[float, float]]:
    """{label: (total damping ratio, sigma)} of a window's modes, nan where the damping is
    not usable (:attr:`.identify.ModeEstimate.damping_usable`)."""
    return {k: (e.damping_ratio, e.damping_sigma) if e.damping_usable else (math.nan, math.nan)
            for k, e in modes.items()}


def window_tension(stay: StayModel, window: WindowAnalysis
                   ) -> tuple[TensionEstimate | None, str]:
    """The tension from a window's identified out-of-plane frequencies, and why not."""
    reason = galloping_reason(window)
    if reason:
        return None, reason
    found = {k: e for k, e in window.modes.items() if k.startswith("w") and e.identified}
    return checked_tension(stay, {k: e.frequency for k, e in found.items()},
                           {k: e.frequency_sigma for k, e in found.items()})


def checked_tension(stay: StayModel, frequencies: dict[str, float], sigmas: dict[str, float]
                    ) -> tuple[TensionEstimate | None, str]:
    """The tension of out-of-plane frequencies [Hz] with their uncertainties, unless none
    is usable or they fit no single tension (:func:`.tension.inconsistency`)."""
    try:
        estimate = estimate_tension(stay.config, frequencies, sigmas)
    except InputError as exc:
        return None, str(exc)
    reason = inconsistency(estimate)
    return (None, reason) if reason else (estimate, "")


class StayHealthMonitor:
    """Streaming health of one stay: accelerometer samples in, window results out.

    Args:
        stay: the stay's model (modes, shapes, damping at a wind, tension inversion).
        settings: sensor geometry, windowing, identification, limits.
        wind: the anemometer's history (shared between stays); None: a private one fed
            by :meth:`on_wind`.
    """

    def __init__(self, stay: StayModel, settings: HealthSettings,
                 wind: WindHistory | None = None) -> None:
        self.stay = stay
        self.settings = settings
        self.accumulator = SensorAccumulator(settings.accumulator)
        self.wind = wind or WindHistory(settings.accumulator.window)
        self._trend: dict[str, deque[DampingPoint]] = {
            label: deque(maxlen=settings.trend_windows) for label in stay.labels}
        self._trend_end_ns: int | None = None
        self.last: HealthResult | None = None

    @property
    def stats(self) -> SensorStatistics:
        """Input counters (accepted, rejected by reason, gaps, missing bins, windows)."""
        return self.accumulator.stats

    def on_wind(self, t_ns: int, speed: float, direction_deg: float) -> None:
        """One wind sample: reference speed V [m/s], direction [deg, from]."""
        self.wind.add(t_ns, speed, direction_deg)

    def on_sample(self, t_ns: int, ax: float, ay: float, az: float) -> HealthResult | None:
        """One accelerometer sample (sensor axes [m/s^2]); the result of the window that
        fell due with it, else None. Bad samples are counted and dropped, never raised.
        The same as :meth:`cut` followed by :meth:`analyse`."""
        job = self.cut(t_ns, ax, ay, az)
        return None if job is None else self.analyse(job)

    def cut(self, t_ns: int, ax: float, ay: float, az: float) -> WindowJob | None:
        """The O(1) half of :meth:`on_sample`: validate and bin the sample; when a window
        falls due, return it with its mean wind (taken now, so the job does not depend on
        when it is analysed). A node can call this in its callback and hand the jobs, in
        order, to a worker that calls :meth:`analyse` (a window costs a fraction of a
        second)."""
        window = self.accumulator.add(t_ns, ax, ay, az)
        if window is None:
            return None
        speed, direction, _ = self.wind.mean(window.start_ns, window.end_ns)
        return WindowJob(window, speed, direction)

    def cut_block(self, t_ns: np.ndarray, xyz: np.ndarray) -> list[WindowJob]:
        """:meth:`cut` of many samples ((k,) stamps [ns], (k, 3) sensor axes [m/s^2]) with
        no wind sample among them (the wind history is the same for each): the jobs in
        order, bit for bit those of :meth:`cut` sample by sample
        (:meth:`.SensorAccumulator.add_block`)."""
        jobs = []
        for _, window in self.accumulator.add_block(t_ns, xyz):
            speed, direction, _ = self.wind.mean(window.start_ns, window.end_ns)
            jobs.append(WindowJob(window, speed, direction))
        return jobs

    def analyse(self, job: WindowJob) -> HealthResult:
        """Analyse one window and update the damping trend (call in the order the jobs
        were cut: the trend depends on it)."""
        s = self.settings
        window = job.window
        analysis = analyse_window(window.samples, window.rate, window.start_ns, self.stay,
                                  s.position, s.axis_map, job.speed, job.direction_deg,
                                  s.identification, s.limits, window.valid)
        tension, reason = window_tension(self.stay, analysis)
        in_trend = self._trend_end_ns is None or window.start_ns >= self._trend_end_ns
        if in_trend:
            self._trend_end_ns = window.end_ns
            for point in analysis.damping_points():
                self._trend[point.label].append(point)
        onsets = {label: extrapolate_onset(list(points), label)
                  for label, points in self._trend.items()}
        demand = window_demand(self.stay, analysis, s.design_speed)
        reserve = structural_reserve(self.stay, analysis.model, demand,
                                     usable_damping(analysis.modes))
        self.last = HealthResult(analysis, tension, reason, in_trend, onsets, demand, reserve)
        return self.last
