"""Cable health of every stay with an accelerometer: what the node and the replay share.

The node and the offline replay both hold one :class:`FleetHealth`: one
:class:`.health.StayHealthMonitor` per stay whose ``stays.<stay>.accelerometer.topic``
is set (built from the stay's own model, its orientation included), and ONE
:class:`.health.WindHistory` fed with every accepted wind pair of the anemometer.

A window is *cut* where the sample that completes it is handled (:meth:`FleetHealth.cut`,
O(1)); the cut fixes the window's samples and its mean wind, so the analysis
(:meth:`FleetHealth.analyse`, a fraction of a second) can run later on another thread
and still give the same numbers. Its outputs are :func:`health_values` (one
std_msgs/Float64 per ``<stay>/<suffix>``, the suffixes of :data:`HEALTH_TOPICS`) and a
vibration level per stay (:func:`health_level`) whose changes are alerts like the wind
levels. Times are integer nanoseconds.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..errors import InputError, UserError
from ..monitor import Level, LevelChange, StaySpec
from ..parameters import ACCELEROMETER, NodeParameters

# The analysis needs scipy; a node without accelerometers starts without it (the
# modules are imported where a stay has an accelerometer).
if TYPE_CHECKING:
    from .health import HealthResult, HealthSettings, StayHealthMonitor, WindowJob
    from .stay import StayModel

#: Per-stay health topics (under ``<stay>/``); "{label}" is each mode of the model (v1,
#: w1, ...). Units: frequency [Hz], measured_damping [-] (total damping ratio), tension [N]
#: (mean static tension), tension_change [-] (tension / design - 1), amplitude_ratio [-]
#: (largest zero-to-peak modal antinode amplitude / b), observed_onset [m/s] (the damping
#: trend of the mode extrapolated to zero, beside the model's critical_speed).
HEALTH_TOPICS = ("frequency/{label}", "measured_damping/{label}", "tension",
                 "tension_change", "amplitude_ratio", "observed_onset/{label}")
#: Suffix of the vibration level changes' names ("<stay>/vibration").
VIBRATION = "vibration"
_LEVELS = {"OK": Level.OK, "WARN": Level.WARN, "ERROR": Level.ERROR}


def accelerometer_values(values: dict) -> dict:
    """The ``accelerometer.*`` parameters of one stay, keys without the prefix."""
    return {key[len(ACCELEROMETER):]: value for key, value in values.items()
            if key.startswith(ACCELEROMETER)}


def health_settings(stay: str, values: dict) -> HealthSettings | None:
    """The health settings of one stay from its parameters; None without an accelerometer
    topic.

    Raises:
        InputError: one line naming the stay, for values the core refuses together.
    """
    a = accelerometer_values(values)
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
            limits=AcceptanceLimits(amplitude_ratio=a["amplitude_limit_ratio"]))
    except InputError as exc:
        raise InputError(f"stays.{stay}.accelerometer: {exc}") from None


def health_values(result: HealthResult, labels: tuple[str, ...]) -> list[tuple[str, float]]:
    """(topic suffix, value) of one window's result, in :data:`HEALTH_TOPICS` order.

    Only numbers the window gives are published (never a made-up one): a mode's
    frequency while it is identified, its damping while that is finite, the tension
    while it was read (see :func:`.health.window_tension`), an onset while the trend
    gives one; the amplitude ratio always."""
    modes = result.window.modes
    tension = result.tension
    amplitude = max((m.amplitude_ratio for m in result.window.response.modes.values()),
                    default=math.nan)
    out: list[tuple[str, float]] = []
    for pattern in HEALTH_TOPICS:
        if "{label}" in pattern:
            for label in labels:
                if pattern.startswith("frequency"):
                    value = modes[label].frequency
                elif pattern.startswith("measured_damping"):
                    value = modes[label].damping_ratio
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


def health_level(result: HealthResult, tension_tolerance: float) -> tuple[Level, str]:
    """The vibration level of a window and why: the response level (modal amplitude
    against the limit), raised to WARN when the tension differs from the design by more
    than ``tension_tolerance`` [-] and by more than two standard uncertainties."""
    response = result.window.response
    level = _LEVELS[response.level]
    worst = response.modes.get(response.worst)
    reason = (f"amplitude {worst.amplitude_ratio:.3f} b ({response.worst}), limit "
              f"{response.limit_ratio:g} b" if worst is not None else "no mode amplitude")
    t = result.tension
    if t is not None and abs(t.tension_change) > max(tension_tolerance,
                                                     2.0 * t.tension_change_sigma):
        text = (f"tension {100 * t.tension_change:+.2f} +/- "
                f"{100 * t.tension_change_sigma:.2f} % from the design")
        if level == Level.OK:
            level, reason = Level.WARN, text
        else:
            reason = f"{reason}; {text}"
    return level, reason


@dataclass
class StayHealth:
    """One stay's accelerometer and its health monitor.

    Attributes:
        name: the stay; topic: its accelerometer topic as configured.
        monitor: the stay's health monitor.
        tension_tolerance: see :func:`health_level`.
        level: the vibration level (NOT_ASSESSED until the first window).
        reason: why that level.
        worst: the worst level of any window so far (NOT_ASSESSED before the first).
        last: the latest window's result and the log time [ns] of the sample that cut it.
        malformed: Imu payloads that could not be decoded.
        no_clock: messages that came while the node's sim-time clock still read 0.
        dropped: windows cut but not analysed (the node's analysis queue was full).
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
    dropped: int = 0

    @property
    def labels(self) -> tuple[str, ...]:
        """The modes of the stay's model."""
        return tuple(self.monitor.stay.labels)


class FleetHealth:
    """The health monitors of every stay with an accelerometer (see the module doc).

    Args:
        stays: the monitored stays (their models and orientations).
        params: the node's parameters (the stays' ``accelerometer.*``).
        log: optional callable(str) told of each model built.

    Raises:
        InputError: a stay's accelerometer settings or model cannot be used (one line).
    """

    def __init__(self, stays: list[StaySpec], params: NodeParameters, log=None) -> None:
        self.stays: list[StayHealth] = []
        self.wind = None
        models: dict[tuple[str, float], StayModel] = {}
        configured = [(stay, accelerometer_values(params.stays.get(stay.name, {})),
                       health_settings(stay.name, params.stays.get(stay.name, {})))
                      for stay in stays]
        configured = [item for item in configured if item[2] is not None]
        if not configured:
            return
        from .health import StayHealthMonitor, WindHistory

        #: One history of the anemometer's wind for every stay, as long as the longest
        #: window (plus a bin at each end).
        self.wind = WindHistory(max([s.accumulator.window for _, _, s in configured],
                                    default=1.0))
        for stay, values, settings in configured:
            model = self._model(stay, models, log)
            self.stays.append(StayHealth(stay.name, values["topic"],
                                         StayHealthMonitor(model, settings, self.wind),
                                         values["tension_tolerance"]))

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

    def on_wind(self, t_ns: int, speed: float, direction_deg: float) -> None:
        """One accepted wind pair: reference speed V [m/s], direction [deg, from]."""
        if self.wind is not None:
            self.wind.add(t_ns, speed, direction_deg)

    def cut(self, entry: StayHealth, stamp_ns: int, ax: float, ay: float,
            az: float) -> WindowJob | None:
        """One accelerometer sample of ``entry`` (header stamp [ns], sensor axes [m/s^2]);
        the window it completes, with its mean wind fixed now, else None."""
        return entry.monitor.cut(stamp_ns, ax, ay, az)

    def analyse(self, entry: StayHealth, job: WindowJob) -> HealthResult:
        """Analyse a window (any thread; the jobs of one stay in the order they were cut)."""
        return entry.monitor.analyse(job)

    def apply(self, entry: StayHealth, result: HealthResult, t_ns: int) -> LevelChange | None:
        """Take a window's result, cut by the sample logged at ``t_ns``: the stay's latest
        result and level; the level change, if any."""
        entry.last = (result, t_ns)
        level, reason = health_level(result, entry.tension_tolerance)
        previous, entry.reason = entry.level, reason
        if entry.worst == Level.NOT_ASSESSED or level > entry.worst:
            entry.worst = level
        if level == previous:
            return None
        entry.level = level
        return LevelChange(t_ns, f"{entry.name}/{VIBRATION}", previous, level, reason)

    def levels(self) -> dict[str, str]:
        """{stay: vibration level name} of the stays with an accelerometer."""
        return {entry.name: entry.level.name for entry in self.stays}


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
            self._notify()

    def stop(self, timeout: float = 5.0) -> None:
        """Let the window in analysis finish, drop the waiting ones, end the thread."""
        while True:
            try:
                self._jobs.put_nowait(None)
                break
            except self._full:
                try:
                    self._jobs.get_nowait()
                except Exception:  # noqa: BLE001 - queue.Empty: the worker took it
                    pass
        self._thread.join(timeout=timeout)
