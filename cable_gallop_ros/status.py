"""Diagnostic statuses and alerts from the monitor's state, without ROS.

The node publishes these on /diagnostics and ``alerts``; the offline replay writes
the same statuses and alerts into its MCAP output, so a replay reproduces what the
node published. The shape follows ros/diagnostics' diagnostic_updater: one task
function per status (a stay's, :func:`anemometer_status`, :func:`vibration_status`), each
building a summary (level and message, merged so the worst level wins) and
key/values; names are ``"<node>: <task>"``, values are strings with units.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import NamedTuple, overload

from .monitor import Level, LevelChange, StayResult, StaySpec, WindMonitor
from .pairing import REJECT_REASONS
from .vibration.accumulator import no_window_reason
from .vibration.fleet import VIBRATION, FleetHealth, StayHealth, StayVibration, peak_amplitude

#: Diagnostic level bytes (diagnostic_msgs/DiagnosticStatus constants).
OK, WARN, ERROR, STALE = 0, 1, 2, 3
ANEMOMETER = "anemometer"


class Status(NamedTuple):
    """One diagnostic_msgs/DiagnosticStatus, ROS-free (the field order of the message).

    Attributes:
        level: OK, WARN, ERROR or STALE (0..3).
        name: "<node>: <task>".
        message: one line.
        hardware_id: the stay's name or the anemometer's hardware id.
        values: (key, value) strings, keys with their units.
    """

    level: int
    name: str
    message: str
    hardware_id: str
    values: tuple[tuple[str, str], ...]


class _Builder:
    """diagnostic_updater's DiagnosticStatusWrapper in small: summary, merge, add."""

    def __init__(self) -> None:
        self.level = OK
        self.message = ""
        self.values: list[tuple[str, str]] = []

    def summary(self, level: int, message: str) -> None:
        self.level, self.message = level, message

    def merge_summary(self, level: int, message: str) -> None:
        """Keep the worst level; join the messages of the worst ones."""
        if level > self.level:
            self.level, self.message = level, message
        elif level == self.level and message:
            self.message = f"{self.message}; {message}" if self.message else message

    def add(self, key: str, value: str) -> None:
        self.values.append((key, value))

    def status(self, name: str, hardware_id: str) -> Status:
        return Status(self.level, name, self.message, hardware_id, tuple(self.values))


def _fmt(value: float, digits: int = 3) -> str:
    return "nan" if math.isnan(value) else f"{value:.{digits}f}"


def diagnostic_level(level: Level, not_assessed_level: str) -> int:
    """The /diagnostics level byte of a monitor level (NOT_ASSESSED as configured)."""
    if level == Level.NOT_ASSESSED:
        return {"OK": OK, "WARN": WARN}[not_assessed_level]
    return int(level)


def status_name(node_label: str, task: str) -> str:
    """"<node>: <task>"; ``node_label`` is the node's name or fully qualified name."""
    return f"{node_label}: {task}"


def _stay_message(level: Level, result: StayResult | None) -> str:
    if level == Level.STALE or result is None:
        return "stale: no valid wind"
    if level == Level.NOT_ASSESSED:
        return f"{result.reason or 'not assessed'} (beta {math.degrees(result.beta):.1f} deg)"
    text = {Level.OK: "stable", Level.WARN: "approaching galloping onset",
            Level.ERROR: "galloping predicted"}[level]
    if level == Level.WARN and (result.spread_above_window or result.above_window) and (
            result.peak_utilization < 1.0):
        text = "above a closed unstable window: the stay may still be oscillating"
    if result.assessed:
        return (f"{text}: margin {result.margin:.2f} m/s, utilization "
                f"{result.utilization:.3f}")
    return f"{text}: mean direction not assessed, spread reaches assessed directions"


def _stay_status(stay: StaySpec, level: Level, result: StayResult | None,
                 reference_speed: float, not_assessed_level: str, node_label: str) -> Status:
    out = _Builder()
    out.summary(diagnostic_level(level, not_assessed_level), _stay_message(level, result))
    out.add("level", level.name)
    out.add("model id", stay.evaluator.model.model_id)
    if result is not None:
        deg = math.degrees
        for key, value in (
            ("assessed", str(result.assessed).lower()),
            ("coefficient set", result.coefficient_set or "none"),
            ("reference speed V [m/s]", _fmt(reference_speed)),
            ("theta [deg]", _fmt(deg(result.theta), 2)),
            ("alpha [deg]", _fmt(deg(result.alpha), 2)),
            ("beta [deg]", _fmt(deg(result.beta), 2)),
            ("V_cr [m/s]", _fmt(result.critical_speed)),
            ("unstable window top [m/s]", _fmt(result.window_top)),
            ("speed relative to the window", result.position or "not assessed"),
            ("calm (coefficients held below their Reynolds numbers)",
             str(result.calm).lower()),
            ("margin [m/s]", _fmt(result.margin)),
            ("utilization [-]", _fmt(result.utilization, 4)),
            ("least V_cr over spread [m/s]", _fmt(result.least_critical_speed)),
            ("least margin over spread [m/s]", _fmt(result.least_margin)),
            ("peak utilization over spread [-]", _fmt(result.peak_utilization, 4)),
            ("spread fully assessed", str(result.spread_assessed).lower()),
            ("spread above a closed window", str(result.spread_above_window).lower()),
            ("least damping ratio [%]", _fmt(result.damping_ratio * 100.0, 4)),
        ):
            out.add(key, value)
        if stay.evaluator.amplitude_table is not None:  # precompute --postcritical
            out.add("predicted amplitude / b [-]", _fmt(result.predicted_amplitude, 4))
            out.add("predicted amplitude limit / b [-]", _fmt(stay.amplitude_limit_ratio, 3))
    return out.status(status_name(node_label, stay.name), stay.name)


def anemometer_status(monitor: WindMonitor, now_ns: int, node_label: str,
                      hardware_id: str) -> Status:
    """The status of the wind input at ``now_ns``: receiving, rejecting, or stale.

    Recent rejects (within stale_timeout) raise an OK input to WARN.
    """
    stats = monitor.stats
    out = _Builder()
    if monitor.input_level == Level.OK:
        out.summary(OK, "receiving")
        recent = (stats.last_reject_ns is not None
                  and now_ns - stats.last_reject_ns < monitor.settings.stale_timeout * 1e9)
        if recent:
            out.summary(WARN, f"receiving; rejecting input ({stats.last_reject_reason})")
    else:
        out.summary(STALE, "no valid wind")
    out.add("accepted speed samples", str(stats.accepted_speed))
    out.add("accepted direction samples", str(stats.accepted_direction))
    out.add("speed-direction pairs", str(stats.pairs))
    out.add("rejected total", str(stats.rejected_total))
    for reason in REJECT_REASONS:
        out.add(f"rejected {reason}", str(stats.rejected[reason]))
    latest = monitor.latest
    if latest is not None:
        w = latest.wind
        out.add("mean speed measured [m/s]", _fmt(w.measured_speed))
        out.add("reference speed V [m/s]", _fmt(w.reference_speed))
        out.add("mean direction from [deg]", _fmt(math.degrees(w.direction_from), 2))
        out.add("direction std [deg]", _fmt(math.degrees(w.direction_sigma), 2))
        out.add("window samples", str(w.samples))
        out.add("last sample age [s]", _fmt((now_ns - w.time_ns) / 1e9, 2))
    return out.status(status_name(node_label, ANEMOMETER), hardware_id)


def vibration_status(stay: StayVibration, node_label: str, now_ns: int) -> Status:
    """The status ``"<node>: <stay> vibration"`` of one stay's accelerometers: the stay's
    level (the latest combination of its accelerometers' windows: modal amplitude against
    the limit, tension against the design), what each accelerometer's latest window
    identified, and each one's input counters (keys prefixed with the accelerometer's
    name when the stay has several). An input that rejects samples, withholds windows or
    drops them (the node's analysis queue full), or an accelerometer left out of the
    stay's latest combination (silent, or its windows late), is WARN at least. A stay's
    load cell adds its values (its force beside the vibration tension of the latest
    window: :meth:`sensors.load_cell.LoadCell.status_values`) and is WARN when it rejects
    readings, is stale at ``now_ns`` [ns] or disagrees with the vibration tension."""
    out = _Builder()
    if stay.last is None:
        first = stay.sensors[0].monitor
        window = first.settings.accumulator.window
        text = f"no window analysed yet (one every step after {window:g} s of valid samples)"
        if first.stats.restarts:
            text += ": " + no_window_reason(first.stats, first.settings.accumulator,
                                            first.accumulator.run,
                                            option="accelerometer.window")
        out.summary(OK, text)
    elif stay.level == Level.NOT_ASSESSED:
        out.summary(WARN, stay.reason)
    else:
        out.summary(int(stay.level), stay.reason)
    several = len(stay.sensors) > 1
    troubles = []
    for entry in stay.sensors:
        stats = entry.monitor.stats
        name = f"{entry.sensor}: " if several else ""
        troubles += [f"{name}{n} {what}" for n, what in (
            (stats.rejected_total, "samples rejected"),
            (entry.malformed, "payloads malformed"), (entry.no_clock, "samples before /clock"),
            (entry.lost, "messages lost before the node"),
            (sum(stats.windows_rejected.values()), "windows withheld"),
            (entry.dropped, "windows dropped (analysis queue full)")) if n]
        if several and stay.last is not None and entry.sensor not in stay.last[0].sensors:
            troubles.append(f"{entry.sensor} not in the latest window ("
                            + ("no samples" if stats.accepted == 0 else
                               "no window yet" if entry.last is None else
                               f"its last ended at {entry.last[0].window.end_ns / 1e9:.0f} s")
                            + ")")
    if stay.load_cell is not None:
        troubles += stay.load_cell.troubles(now_ns)
    if troubles:
        out.merge_summary(WARN, ", ".join(troubles))
    out.add("level", stay.level.name)
    _reserve_values(out, stay)
    if several:
        combined = None if stay.last is None else stay.last[0]
        out.add("accelerometers combined", "none" if combined is None
                else ", ".join(combined.sensors))
        if combined is not None:
            for label, (f, sigma) in combined.frequency.items():
                out.add(f"combined frequency {label} [Hz]", _fmt(f, 5))
                out.add(f"combined frequency sigma {label} [Hz]", _fmt(sigma, 5))
            out.add("combined tension [N]", combined.tension_reason
                    if combined.tension is None else _fmt(combined.tension.tension, 0))
    for entry in stay.sensors:
        _sensor_values(out, entry, f"{entry.sensor} " if several else "")
    if stay.load_cell is not None:
        for key, value in stay.load_cell.status_values(now_ns):
            out.add(key, value)
    return out.status(status_name(node_label, f"{stay.name} {VIBRATION}"), stay.topic)


def _reserve_values(out: _Builder, stay: StayVibration) -> None:
    """The damping demand for V_design and the measured structural damping's reserve
    against it, per mode, of the stay's latest window (a stay with a design speed)."""
    design_speed = stay.design_speed
    if not design_speed > 0.0:
        return
    out.add("design speed [m/s]", _fmt(design_speed))
    out.add("fleet reserve late windows", str(stay.fleet_late))
    combined = None if stay.last is None else stay.last[0]
    if combined is None or combined.demand is None:
        out.add("damping reserve", "no window yet" if combined is None else
                "not assessed (no wind direction, or no coefficient set there)")
        return
    reserve = combined.reserve
    out.add("damping reserve", "not assessed (the model cannot assess the window's wind)"
            if reserve is None else reserve["level"] or "no mode measured")
    for label, need in combined.demand.items():
        out.add(f"damping demand {label} [%]", _fmt(100.0 * need, 3))
        m = None if reserve is None else reserve["by_mode"][label]
        if m is None or m["structural"] is None:
            out.add(f"damping reserve {label} [%]", "not measured")
            continue
        out.add(f"structural damping {label} [%]", _fmt(100.0 * m["structural"], 3))
        out.add(f"damping reserve {label} [%]", _fmt(100.0 * m["reserve"], 3))
        out.add(f"damping reserve upper {label} [%]", _fmt(100.0 * m["upper"], 3))


def _sensor_values(out: _Builder, entry: StayHealth, prefix: str) -> None:
    """One accelerometer's input counters and latest window on a vibration status."""
    stats = entry.monitor.stats
    out.add(f"{prefix}accelerometer topic", entry.topic)
    out.add(f"{prefix}accepted samples", str(stats.accepted))
    for reason, count in stats.rejected.items():
        out.add(f"{prefix}rejected {reason}", str(count))
    out.add(f"{prefix}malformed payloads", str(entry.malformed))
    out.add(f"{prefix}rejected no_clock", str(entry.no_clock))
    out.add(f"{prefix}lost (sequence gaps)", str(entry.lost))
    out.add(f"{prefix}gaps", str(stats.gaps))
    out.add(f"{prefix}restarts", str(stats.restarts))
    out.add(f"{prefix}missing bins", str(stats.missing_bins))
    out.add(f"{prefix}windows analysed", str(stats.windows))
    for reason, count in stats.windows_rejected.items():
        out.add(f"{prefix}windows withheld {reason}", str(count))
    out.add(f"{prefix}windows dropped", str(entry.dropped))
    if entry.last is not None:
        result, _ = entry.last
        window = result.window
        out.add(f"{prefix}window end [s]", _fmt(window.end_ns / 1e9, 3))
        out.add(f"{prefix}window mean V [m/s]", _fmt(window.speed))
        for label, mode in window.modes.items():
            out.add(f"{prefix}frequency {label} [Hz]", _fmt(mode.frequency, 5))
            out.add(f"{prefix}damping {label} [%]", "sensor near a node" if mode.near_node
                    else mode.damping_flag or _fmt(mode.damping_ratio * 100.0, 3))
            out.add(f"{prefix}model damping {label} [%]",
                    _fmt(window.model.damping_ratio[label] * 100.0, 3))
        out.add(f"{prefix}peak amplitude / b [-]", _fmt(peak_amplitude(result), 4))
        out.add(f"{prefix}amplitude limit / b [-]", _fmt(window.response.limit_ratio, 3))
        tension = result.tension
        out.add(f"{prefix}tension [N]", result.tension_reason if tension is None
                else _fmt(tension.tension, 0))
        if tension is not None:
            out.add(f"{prefix}tension change [%]", _fmt(100.0 * tension.tension_change, 3))
            out.add(f"{prefix}tension change sigma [%]",
                    _fmt(100.0 * tension.tension_change_sigma, 3))


class StatusArray(Sequence[Status]):
    """Every status of one /diagnostics message at its time: each stay, then the
    anemometer, then the accelerometers of each stay that has them.

    What the statuses say is fixed when the array is made; a stay's status is formatted
    only when it is read. Formatting is most of the cost of a large fleet's array (about
    12 us a stay), and the node spreads it over slices between its input callbacks.
    """

    def __init__(self, monitor: WindMonitor, now_ns: int, node_label: str,
                 hardware_id: str, health: FleetHealth | None = None) -> None:
        latest = monitor.latest
        self._stays = monitor.stays
        # The latest update lists the stays in the monitor's order; an update and its
        # results are not changed after it is made, the levels are: copied.
        self._results = [None] * len(self._stays) if latest is None else latest.stays
        self._levels = [monitor.levels[stay.name] for stay in self._stays]
        self._speed = math.nan if latest is None else latest.wind.reference_speed
        self._not_assessed_level = monitor.settings.not_assessed_level
        self._label = node_label
        self._others = [anemometer_status(monitor, now_ns, node_label, hardware_id)]
        if health:
            self._others.extend(vibration_status(entry, node_label, now_ns)
                                for entry in health.stays)

    def __len__(self) -> int:
        return len(self._stays) + len(self._others)

    @overload
    def __getitem__(self, index: int) -> Status: ...

    @overload
    def __getitem__(self, index: slice) -> list[Status]: ...

    def __getitem__(self, index):
        if isinstance(index, slice):
            return [self[k] for k in range(*index.indices(len(self)))]
        if index < 0:
            index += len(self)
        if not 0 <= index < len(self):
            raise IndexError(index)
        if index >= len(self._stays):
            return self._others[index - len(self._stays)]
        return _stay_status(self._stays[index], self._levels[index], self._results[index],
                            self._speed, self._not_assessed_level, self._label)


# ---------------------------------------------------------------------------
# Alerts and level changes


def change_record(change: LevelChange) -> dict:
    """A level change as JSON-ready dict: time [s], name, from, to, reason."""
    return {"time": change.time_ns / 1e9, "name": change.name, "from": change.previous.name,
            "to": change.level.name, "reason": change.reason}


def alert_json(changes: list[LevelChange], monitor: WindMonitor,
               health: FleetHealth | None = None) -> str:
    """The alerts message: the changes and the current level of every stay (and, with
    accelerometers, ``vibration``: the vibration level of each stay that has one)."""
    data = {
        "changes": [change_record(c) for c in changes],
        "levels": {name: level.name for name, level in monitor.levels.items()},
        "anemometer": monitor.input_level.name,
    }
    if health:
        data[VIBRATION] = health.levels()
    return json.dumps(data, separators=(",", ":"))


def change_text(change: LevelChange) -> str:
    """One log line for a level change."""
    return f"{change.name}: {change.previous.name} -> {change.level.name} ({change.reason})"


def log_severity(change: LevelChange) -> str:
    """The rosout severity of a change: "error", "warning" or "info"."""
    if change.level == Level.ERROR:
        return "error"
    if change.level in (Level.WARN, Level.STALE):
        return "warning"
    return "info"



# ---------------------------------------------------------------------------
# Statuses of the node itself (published by the node alone: they describe its transport,
# clock and recording, which a replay of the recording cannot know)


def transport_status(node_label: str, hardware_id: str, counters: dict[str, int],
                     recent_loss: bool) -> Status:
    """How the wind reached the node: samples lost by the middleware or in the input
    queue, publishers refused for incompatible QoS or type. WARN while losses are
    recent or a publisher is refused."""
    out = _Builder()
    out.summary(OK, "no losses")
    refused = counters.get("incompatible QoS", 0) + counters.get("publishers of another type", 0)
    if refused:
        out.merge_summary(WARN, "a wind publisher is refused (incompatible QoS or type)")
    if recent_loss:
        out.merge_summary(WARN, "wind samples lost in transport")
    for key, value in counters.items():
        out.add(key, str(value))
    return out.status(status_name(node_label, "input transport"), hardware_id)


def recorder_status(node_label: str, path: str, failure: str | None) -> Status:
    """The node's own recording: ERROR once it failed (monitoring goes on without it)."""
    out = _Builder()
    if failure is None:
        out.summary(OK, f"recording to {path}")
    else:
        out.summary(ERROR, f"recording stopped: {failure}; monitoring goes on")
    out.add("record path", path)
    return out.status(status_name(node_label, "recorder"), path)


def clock_status(node_label: str, stalled_s: float | None, rejected: int,
                 jumps_back: int = 0, last_jump_s: float = 0.0, recent_jump: bool = False
                 ) -> Status:
    """The node's clock: WARN while /clock does not advance (``stalled_s`` [s] since it
    last did, or since start; None: running), and while a jump back is recent
    (``recent_jump``: within stale_timeout); ``rejected`` counts the wind samples that came
    while the clock still read 0, ``jumps_back`` the times the clock went backwards
    (``last_jump_s`` [s] the last one's size): samples judged across a jump are out of
    order, and a bag recorded across one has times that overlap."""
    out = _Builder()
    if stalled_s is not None:
        out.summary(WARN, f"use_sim_time is true but /clock has not advanced for "
                          f"{stalled_s:.0f} s: no wind can be judged")
    elif recent_jump:
        out.summary(WARN, f"the clock jumped back by {last_jump_s:.3f} s")
    else:
        out.summary(OK, "sim time running")
    out.add("rejected no_clock", str(rejected))
    out.add("clock jumps back", str(jumps_back))
    if jumps_back:
        out.add("last jump back [s]", f"{last_jump_s:.3f}")
    return out.status(status_name(node_label, "clock"), "/clock")
