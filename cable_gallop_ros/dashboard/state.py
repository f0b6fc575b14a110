"""What the dashboard knows, in bounded memory, and the messages it pushes to browsers.

ROS-free: the feeds (ROS or a bag) call the ``on_*`` methods from their thread, the server
reads :meth:`DashboardState.message` from its own; one lock keeps them apart. Everything is
bounded whatever the uptime or the input (see :class:`Limits`): per-stay rings of the last
hour, a fixed-length alert log, capped statuses and strings. Values from the topics are
kept as data (numbers and plain strings); the page writes them as text, never as markup.
"""

from __future__ import annotations

import collections
import json
import math
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass

import numpy as np

from ..outputs import FLEET_FIELDS, FLEET_TIME, fleet_time_ns
from ..vibration.fleet import VIBRATION
from .cdr import FleetMessage, StatusMessage
from .topics import LEVEL_WORDS, level_word, parse_fleet_labels

NS_PER_S = 1_000_000_000
#: The fleet's value columns the page shows (FLEET_FIELDS without the level).
VALUE_FIELDS = tuple(f for f in FLEET_FIELDS if f != "level")
ANEMOMETER = "anemometer"


def fleet_time(message: FleetMessage, received_ns: int) -> int:
    """The sample time [ns] of a fleet message: the one it carries ahead of its table
    (:data:`outputs.FLEET_TIME`, the node's messages: whole seconds >= 0 and nanoseconds
    in [0, 1e9)), else ``received_ns``."""
    if message.leading.size == len(FLEET_TIME):
        sec, nanosec = (float(x) for x in message.leading)
        if (math.isfinite(sec) and 0.0 <= sec < 2.0**62 / 1e9 and 0.0 <= nanosec < 1e9
                and sec.is_integer() and nanosec.is_integer()):
            return fleet_time_ns(message.leading)
    return received_ns  # no time, or not one (another publisher's message)


@dataclass(frozen=True)
class Limits:
    """The bounds of the dashboard's memory (defaults stated in doc/dashboard.md).

    Attributes:
        history_points: points of margin and utilisation history, all stays together
            (16 bytes each: time float64, two float32); each stay gets
            ``history_points // stays`` of them, between 60 and 3600.
        history_span: the history's span [s of sample time].
        alerts: level changes kept in the alert log.
        stays: most stays of a fleet message taken (the rest are dropped).
        text: longest string kept [characters] (alert reasons, status messages, values).
        status_values: most key/values kept of one status.
        health_topics: most vibration output topics kept per stay.
        message_bytes: longest alerts JSON or status array read [bytes].
        stale_after: wall seconds without a fleet message (the monitor's updates) before
            the page says STALE.
    """

    history_points: int = 360_000
    history_span: float = 3600.0
    alerts: int = 200
    stays: int = 5000
    text: int = 300
    status_values: int = 80
    health_topics: int = 40
    message_bytes: int = 4 << 20
    stale_after: float = 5.0

    def per_stay(self, stays: int) -> int:
        """History points of one stay in a fleet of ``stays``."""
        return int(min(3600, max(60, self.history_points // max(stays, 1))))


def _clip(text: object, limit: int) -> str:
    text = str(text)
    return text if len(text) <= limit else text[:limit - 1] + "\u2026"


def _number(value: float) -> float | None:
    """A finite float for JSON, None for nan and inf (JSON has neither)."""
    value = float(value)
    return value if math.isfinite(value) else None


class History:
    """The last ``span`` seconds of one stay's margin and utilisation, ``capacity``
    points at most: one point per ``span / capacity`` seconds of sample time, the worst
    of that interval (least margin, highest utilisation), so an excursion between two
    points is never hidden.

    Every point has an index (how many were appended before it); a reader that holds
    points up to an index asks for what came since (:meth:`since`). The newest point is
    still being merged into while its interval lasts, so it is sent again.
    """

    def __init__(self, capacity: int, span: float) -> None:
        self.capacity = capacity
        self.resolution = span / capacity
        self.t = np.zeros(capacity)  # s
        self.margin = np.zeros(capacity, dtype=np.float32)  # m/s
        self.utilization = np.zeros(capacity, dtype=np.float32)  # -
        self.total = 0  # points ever appended
        self.epoch = 0  # changes when the history restarts (time went back)

    def add(self, t: float, margin: float, utilization: float) -> None:
        """A sample at ``t`` [s]; nan values are gaps (not assessed)."""
        if self.total:
            last = (self.total - 1) % self.capacity
            start = self.t[last]
            if t < start:  # the clock went back (a new bag, a restarted sim clock)
                self.total = 0
                self.epoch += 1
            elif t < start + self.resolution:
                self.margin[last] = np.fmin(self.margin[last], margin)
                self.utilization[last] = np.fmax(self.utilization[last], utilization)
                return
        k = self.total % self.capacity
        self.t[k], self.margin[k], self.utilization[k] = t, margin, utilization
        self.total += 1

    def since(self, index: int) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
        """(first index, t, margin, utilisation) of the points from ``index`` on (all
        that are kept when ``index`` is older), in time order."""
        first = max(index, self.total - self.capacity, 0)
        order = np.arange(first, self.total) % self.capacity
        return first, self.t[order], self.margin[order], self.utilization[order]


@dataclass
class StayRow:
    """One stay as the page shows it."""

    name: str
    level: str = "STALE"
    values: dict | None = None  # field -> float (nan: not published)
    theta_deg: float = math.nan
    status: str = ""


class DashboardState:
    """The dashboard's state (see the module docstring).

    Args:
        namespace: the node's namespace (status names may carry it).
        limits: the memory bounds.
        roses: per stay, its stability rose (:func:`.rose.stay_roses`), sent once.
        plan: per stay, its plan drawing (:func:`.rose.stay_plan`), sent once.
        source: what feeds it, for the page's header.
        clock: wall clock [s] (monotonic; the tests pass their own).
    """

    def __init__(self, namespace: str = "/bridge", limits: Limits | None = None,
                 roses: dict | None = None, plan: dict | None = None, source: str = "",
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.namespace = namespace.rstrip("/")
        self.limits = limits = limits or Limits()
        self.roses = roses or {}
        self.plan = plan or {}
        self.source = source
        self._clock = clock
        self._lock = threading.Lock()
        self.version = 0  # bumped by every change: the server pushes only what changed
        self.rows: dict[str, StayRow] = {}
        self.histories: dict[str, History] = {}
        self.alerts: collections.deque[dict] = collections.deque(maxlen=limits.alerts)
        self._seen_changes: collections.deque[tuple] = collections.deque(maxlen=limits.alerts)
        self.wind: dict = {}
        self.vibration: dict[str, dict] = {}
        self.node_statuses: dict[str, dict] = {}
        self.sample_time: float | None = None  # s, latest sample time seen
        self.last_message: float | None = None  # wall s, latest fleet message
        self.counts = collections.Counter()  # messages taken and refused, by kind
        labels = ("gallop_monitor", f"{self.namespace}/gallop_monitor")
        self._prefixes = tuple(f"{label}: " for label in labels)

    # -- feeds ------------------------------------------------------------------

    def _received(self, kind: str) -> None:
        if kind == "fleet":
            # Only the monitor's updates are data: the node's own /diagnostics arrays
            # (wall-clock timer) go on when the wind, and so the updates, stop.
            self.last_message = self._clock()
        self.counts[kind] += 1
        self.version += 1

    def _row(self, name: str) -> StayRow | None:
        row = self.rows.get(name)
        if row is None and len(self.rows) < self.limits.stays:
            row = self.rows[name] = StayRow(name)
        return row

    def on_fleet(self, t_ns: int, message: FleetMessage) -> None:
        """A fleet message of sample time ``t_ns`` (0 or less: no valid time yet, e.g. a
        sim clock before its first /clock: no history point; see :func:`fleet_time`)."""
        try:
            stays, fields = parse_fleet_labels(list(message.labels))
        except ValueError:
            with self._lock:
                self.counts["fleet refused"] += 1
            return
        width = len(fields)
        if width == 0 or message.data.size != len(stays) * width:
            with self._lock:
                self.counts["fleet refused"] += 1
            return
        stays = stays[:self.limits.stays]
        table = message.data[:len(stays) * width].reshape(len(stays), width)
        column = {f: k for k, f in enumerate(fields)}
        t = t_ns / NS_PER_S
        with self._lock:
            self._received("fleet")
            if set(stays) != set(self.rows) and len(stays) == len(set(stays)):
                # A new fleet (another node, changed stay_names): its stays only.
                self.rows = {name: self.rows.get(name) or StayRow(name) for name in stays}
                self.histories = {name: h for name, h in self.histories.items()
                                  if name in self.rows}
            per_stay = self.limits.per_stay(len(stays))
            for name, values in zip(stays, table):
                row = self._row(name)
                if row is None:
                    continue
                row.values = {f: float(values[column[f]]) for f in VALUE_FIELDS
                              if f in column}
                if "level" in column:
                    row.level = level_word(values[column["level"]])
                if t_ns > 0:
                    history = self.histories.get(name)
                    if history is None or history.capacity != per_stay:
                        history = self.histories[name] = History(per_stay,
                                                                 self.limits.history_span)
                    history.add(t, row.values.get("margin", math.nan),
                                row.values.get("utilization", math.nan))
            if t_ns > 0:
                self.sample_time = t

    def on_alert(self, text: str) -> None:
        """An alerts message (JSON: changes, levels, anemometer)."""
        if len(text) > self.limits.message_bytes:
            with self._lock:
                self.counts["alerts refused"] += 1
            return
        try:
            state = json.loads(text)
            changes = state.get("changes", [])
            levels = state.get("levels", {})
            if not isinstance(changes, list) or not isinstance(levels, dict):
                raise TypeError
        except (ValueError, TypeError, AttributeError):
            with self._lock:
                self.counts["alerts refused"] += 1
            return
        clip = self.limits.text
        with self._lock:
            self._received("alerts")
            for change in changes[-self.limits.alerts:]:
                if not isinstance(change, dict):
                    continue
                record = {key: _clip(change.get(key, ""), clip)
                          for key in ("name", "from", "to", "reason")}
                when = change.get("time")
                record["time"] = float(when) if isinstance(when, (int, float)) and not (
                    isinstance(when, bool)) and math.isfinite(when) else None
                key = (record["time"], record["name"], record["from"], record["to"])
                if key in self._seen_changes:  # the latched state again (a reconnect)
                    continue
                self._seen_changes.append(key)
                self.alerts.append(record)
            for name, level in list(levels.items())[:self.limits.stays]:
                row = self.rows.get(name) if isinstance(name, str) else None
                if row is None and isinstance(name, str) and not self.histories:
                    row = self._row(_clip(name, clip))  # before the first fleet message
                if row is not None and level in LEVEL_WORDS.values():
                    row.level = level
            anemometer = state.get("anemometer")
            if anemometer in LEVEL_WORDS.values():
                self.wind["level"] = anemometer

    def _task(self, name: str) -> str | None:
        for prefix in self._prefixes:
            if name.startswith(prefix):
                return name[len(prefix):]
        return None

    def on_diagnostics(self, statuses: Iterable[StatusMessage]) -> None:
        """A /diagnostics array; statuses of other nodes are ignored."""
        limits = self.limits
        taken = False
        with self._lock:
            for status in statuses:
                task = self._task(status.name)
                if task is None:
                    continue
                taken = True
                values = {_clip(k, limits.text): _clip(v, limits.text)
                          for k, v in status.values[:limits.status_values]}
                message = _clip(status.message, limits.text)
                stay, _, suffix = task.rpartition(" ")
                if task in self.rows:
                    row = self.rows[task]
                    row.status = message
                    if values.get("level") in LEVEL_WORDS.values():
                        row.level = values["level"]
                    row.theta_deg = _float(values.get("theta [deg]"))
                elif task == ANEMOMETER:
                    self.wind.update(
                        direction_from_deg=_float(values.get("mean direction from [deg]")),
                        speed=_float(values.get("reference speed V [m/s]")),
                        status=message)
                elif suffix == VIBRATION and stay in self.rows:
                    self.vibration.setdefault(stay, {}).update(
                        level=values.get("level", ""), status=message,
                        modes=_modes(values))
                elif len(self.node_statuses) < 16 or task in self.node_statuses:
                    self.node_statuses[task] = {"level": int(status.level),
                                                "message": message}
            if taken:
                self._received("diagnostics")

    def on_health(self, stay: str, suffix: str, value: float) -> None:
        """One vibration output (``<stay>/<suffix>``, e.g. ``frequency/v1``)."""
        with self._lock:
            if stay not in self.rows:
                return
            entry = self.vibration.setdefault(stay, {})
            topics = entry.setdefault("topics", {})
            if suffix in topics or len(topics) < self.limits.health_topics:
                topics[suffix] = float(value)
                self._received("health")

    # -- what the page gets -------------------------------------------------------

    def stale_for(self) -> float | None:
        """Wall seconds since the last fleet message, None before the first."""
        return None if self.last_message is None else self._clock() - self.last_message

    def message(self, cursor: dict | None = None) -> tuple[dict, dict]:
        """(the JSON-ready state, the new cursor). ``cursor`` (None: a new page) says
        which history points the page already holds; the first message also carries the
        static parts (roses, plan, limits)."""
        first = cursor is None
        cursor = dict(cursor or {})
        with self._lock:
            stale_for = self.stale_for()
            stale = stale_for is None or stale_for > self.limits.stale_after
            rows = []
            for row in self.rows.values():
                values = row.values or {}
                rows.append({"name": row.name,
                             "level": "STALE" if stale else row.level,
                             "reported_level": row.level,
                             **{f: _number(values.get(f, math.nan)) for f in VALUE_FIELDS},
                             "theta_deg": _number(row.theta_deg), "status": row.status})
            history = {}
            for name, h in self.histories.items():
                epoch, index = cursor.get(name, (h.epoch, 0))
                if epoch != h.epoch:
                    index = 0
                start, t, margin, utilization = h.since(max(index - 1, 0))
                if first or len(t) or epoch != h.epoch:
                    history[name] = {"epoch": h.epoch, "from": start,
                                     "t": [round(float(x), 3) for x in t],
                                     "margin": [_number(round(float(x), 4)) for x in margin],
                                     "utilization": [_number(round(float(x), 5))
                                                     for x in utilization]}
                cursor[name] = (h.epoch, h.total)
            out = {
                "type": "state",
                "source": self.source,
                "namespace": self.namespace,
                "stale": stale,
                "stale_for": None if stale_for is None else round(stale_for, 1),
                "stale_after": self.limits.stale_after,
                "sample_time": self.sample_time,
                "stays": rows,
                "wind": {k: (_number(v) if isinstance(v, float) else v)
                         for k, v in self.wind.items()},
                "alerts": list(self.alerts)[-50:][::-1],
                "vibration": {name: {"level": v.get("level", ""),
                                     "status": v.get("status", ""),
                                     "modes": v.get("modes", {}),
                                     "topics": {k: _number(x) for k, x in
                                                sorted(v.get("topics", {}).items())}}
                              for name, v in self.vibration.items()},
                "node": self.node_statuses,
                "history": history,
                "counts": dict(self.counts),
            }
            if first:
                out["roses"] = self.roses
                out["plan"] = self.plan
                out["limits"] = asdict(self.limits)
        return out, cursor


def _float(text: str | None) -> float:
    try:
        return float(text) if text is not None else math.nan
    except ValueError:
        return math.nan


def _modes(values: dict[str, str]) -> dict[str, dict]:
    """Per mode, from a vibration status: frequency [Hz], measured and model damping [%]
    (the measured one may be a reason: "sensor near a node", a flag)."""
    modes: dict[str, dict] = {}
    for key, value in values.items():
        for prefix, field in (("frequency ", "frequency_hz"), ("damping ", "damping_pct"),
                              ("model damping ", "model_damping_pct")):
            if key.startswith(prefix) and key.endswith("]") and " [" in key:
                label = key[len(prefix):key.index(" [")]
                if " " not in label and (label in modes or len(modes) < 12):
                    number = _float(value)
                    modes.setdefault(label, {})[field] = (
                        _number(number) if math.isfinite(number) else value)
    for key in ("tension change [%]", "peak amplitude / b [-]", "tension [N]"):
        if key in values:
            modes.setdefault("_stay", {})[key] = values[key]
    return modes
