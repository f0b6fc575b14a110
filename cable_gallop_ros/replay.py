"""Offline replay: a bag's wind through the same monitor the node runs, without DDS.

Messages are taken in file order with their log time as the sample time, which
is the node-clock time the live node used; so replaying the node's own
recording with its parameters reproduces every published value and level
exactly. Outputs go to CSV and/or MCAP (the node's topics and alerts); the
summary says how long each stay spent in each level, when it first reached
ERROR, its peak utilisation, and what was lost reading the bag.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from .bag import (
    BagError,
    BagWriter,
    ReadReport,
    decode_scalar,
    encode_float64,
    encode_string,
    read_bag,
)
from .monitor import Level, LevelChange, MonitorSettings, StaySpec, WindMonitor, published_values

WIND_TYPES = ("std_msgs/msg/Float64", "std_msgs/msg/Float32")
CSV_FIELDS = (
    "time_s", "stay", "level", "reference_speed", "direction_deg", "direction_sigma_deg",
    "theta_deg", "alpha_deg", "beta_deg", "critical_speed", "margin", "utilization",
    "least_margin", "peak_utilization", "damping_ratio", "assessed",
)


@dataclass
class StaySummary:
    """Per-stay results of a replay (times in seconds)."""

    seconds_in_level: dict[str, float] = field(default_factory=dict)
    first_error_time: float | None = None
    peak_utilization: float = math.nan
    least_margin: float = math.nan
    level_changes: int = 0
    final_level: str = "STALE"


@dataclass
class ReplaySummary:
    """What a replay found. Times are seconds of the bag's clock (log time / 1e9)."""

    bag: str
    speed_topic: str
    direction_topic: str
    start_time: float | None = None
    end_time: float | None = None
    wind_messages: int = 0
    updates: int = 0
    stays: dict[str, StaySummary] = field(default_factory=dict)
    changes: list[dict] = field(default_factory=list)
    rejected: dict[str, int] = field(default_factory=dict)
    losses: list[str] = field(default_factory=list)
    ignored_topics: dict[str, str] = field(default_factory=dict)
    undecodable: int = 0

    def to_json(self) -> dict:
        """JSON-ready form (documented in the README)."""
        def number(x):
            return None if x is None or (isinstance(x, float) and math.isnan(x)) else x

        return {
            "bag": self.bag,
            "speed_topic": self.speed_topic,
            "direction_topic": self.direction_topic,
            "start_time": self.start_time,
            "end_time": self.end_time,
            "duration": None if self.start_time is None else self.end_time - self.start_time,
            "wind_messages": self.wind_messages,
            "updates": self.updates,
            "stays": {
                name: {
                    "seconds_in_level": s.seconds_in_level,
                    "first_error_time": s.first_error_time,
                    "first_error_after": None if s.first_error_time is None
                    else s.first_error_time - self.start_time,
                    "peak_utilization": number(s.peak_utilization),
                    "least_margin": number(s.least_margin),
                    "level_changes": s.level_changes,
                    "final_level": s.final_level,
                }
                for name, s in self.stays.items()
            },
            "changes": self.changes,
            "rejected": self.rejected,
            "undecodable": self.undecodable,
            "losses": self.losses,
            "ignored_topics": self.ignored_topics,
        }


def find_wind_topics(topics: dict[str, str], speed_topic: str | None,
                     direction_topic: str | None) -> tuple[str, str]:
    """The speed and direction topics: given, or the ones ending in wind/speed, wind/direction.

    Raises:
        BagError: if a topic is missing or ambiguous, or of an unsupported type.
    """
    chosen = []
    for given, suffix in ((speed_topic, "wind/speed"), (direction_topic, "wind/direction")):
        if given is not None:
            if given not in topics:
                raise BagError(f"the bag has no topic {given}; topics: "
                               f"{', '.join(sorted(topics)) or 'none'}")
            name = given
        else:
            matches = sorted(t for t in topics if t.endswith(suffix))
            if not matches:
                raise BagError(f"the bag has no wind topic ending in '{suffix}'; topics: "
                               f"{', '.join(sorted(topics)) or 'none'} (name them with "
                               "--speed-topic/--direction-topic)")
            if len(matches) > 1:
                raise BagError(f"several topics end in '{suffix}': {', '.join(matches)}; "
                               "choose one with --speed-topic/--direction-topic")
            name = matches[0]
        if topics[name] not in WIND_TYPES:
            raise BagError(f"topic {name} has type {topics[name] or 'unknown'}; wind topics "
                           f"must be {' or '.join(WIND_TYPES)}")
        chosen.append(name)
    return chosen[0], chosen[1]


def _topics_of(path: Path) -> dict[str, str]:
    """Topic -> type of a bag: from its summary, or by reading it (no summary)."""
    from .bag import summary_topics

    topics = summary_topics(path)
    if topics:
        return topics
    report = ReadReport()
    for _ in read_bag(path, report, topics=set()):
        pass
    return report.topics


class _Outputs:
    """CSV rows and/or an MCAP of the node's topics for every update."""

    def __init__(self, csv_path: str | None, mcap_path: str | None, namespace: str) -> None:
        self._csv_file = (
            open(csv_path, "w", newline="", encoding="utf-8") if csv_path else None  # noqa: SIM115
        )
        self._csv = csv.writer(self._csv_file) if self._csv_file else None
        if self._csv:
            self._csv.writerow(CSV_FIELDS)
        self._bag = BagWriter(mcap_path) if mcap_path else None
        self._namespace = namespace.rstrip("/")

    def describe(self, metadata: dict[str, dict[str, str]]) -> None:
        if self._bag:
            for name, values in metadata.items():
                self._bag.metadata(name, values)

    @property
    def active(self) -> bool:
        """True when any output is written."""
        return self._csv is not None or self._bag is not None

    def update(self, t_ns: int, update) -> None:
        wind = update.wind
        if self._csv:
            for r in update.stays:
                self._csv.writerow([
                    f"{t_ns / 1e9:.9f}", r.name, r.level.name, repr(wind.reference_speed),
                    repr(math.degrees(wind.direction_from)),
                    repr(math.degrees(wind.direction_sigma)), repr(math.degrees(r.theta)),
                    repr(math.degrees(r.alpha)), repr(math.degrees(r.beta)),
                    repr(r.critical_speed), repr(r.margin), repr(r.utilization),
                    repr(r.least_margin), repr(r.peak_utilization), repr(r.damping_ratio),
                    str(r.assessed).lower(),
                ])
        if self._bag:
            for r in update.stays:
                for topic, value in published_values(r):
                    channel = self._bag.channel(f"{self._namespace}/{r.name}/{topic}",
                                                "std_msgs/msg/Float64")
                    self._bag.write(channel, t_ns, encode_float64(value))

    def alert(self, t_ns: int, text: str) -> None:
        if self._bag:
            channel = self._bag.channel(f"{self._namespace}/alerts", "std_msgs/msg/String",
                                        "latched")
            self._bag.write(channel, t_ns, encode_string(text))

    def close(self) -> None:
        if self._csv_file:
            self._csv_file.close()
        if self._bag:
            self._bag.close()


def replay_bag(
    bag: str | Path,
    stays: list[StaySpec],
    settings: MonitorSettings,
    speed_topic: str | None = None,
    direction_topic: str | None = None,
    csv_path: str | None = None,
    mcap_path: str | None = None,
    progress=None,
) -> ReplaySummary:
    """Run the monitor over a bag's wind and summarise.

    Args:
        bag: the MCAP file.
        stays, settings: as for the node.
        speed_topic, direction_topic: full topic names; default: the topics ending in
            wind/speed and wind/direction.
        csv_path, mcap_path: optional outputs.
        progress: optional callable(bytes_read, bytes_total).

    Raises:
        BagError: unreadable bag, no wind topics, wrong types.
    """
    from .node import alert_json  # the alert format is the node's

    bag = Path(bag)
    topics = _topics_of(bag)
    speed_topic, direction_topic = find_wind_topics(topics, speed_topic, direction_topic)
    summary = ReplaySummary(str(bag), speed_topic, direction_topic)
    summary.ignored_topics = {t: k for t, k in topics.items()
                              if t not in (speed_topic, direction_topic)}
    monitor = WindMonitor(stays, settings)
    speed_type, direction_type = topics[speed_topic], topics[direction_topic]
    outputs = _Outputs(csv_path, mcap_path, speed_topic.rsplit("/wind/speed", 1)[0] or "")
    report = ReadReport()
    level_since: dict[str, tuple[Level, int]] = {}
    per_stay = {s.name: StaySummary() for s in stays}
    summary.stays = per_stay
    total = bag.stat().st_size
    last_t = None

    def account(changes: list[LevelChange]) -> None:
        for c in changes:
            summary.changes.append({"time": c.time_ns / 1e9, "name": c.name,
                                    "from": c.previous.name, "to": c.level.name,
                                    "reason": c.reason})
            if c.name not in per_stay:
                continue
            s = per_stay[c.name]
            s.level_changes += 1
            level, since = level_since[c.name]
            key = level.name
            s.seconds_in_level[key] = s.seconds_in_level.get(key, 0.0) + (c.time_ns - since) / 1e9
            level_since[c.name] = (c.level, c.time_ns)
            if c.level == Level.ERROR and s.first_error_time is None:
                s.first_error_time = c.time_ns / 1e9

    try:
        messages = updates = undecodable = 0
        writing = outputs.active
        on_speed, on_direction = monitor.on_speed, monitor.on_direction
        for msg in read_bag(bag, report, {speed_topic, direction_topic}):
            t = msg.log_time
            if last_t is None:
                summary.start_time = t / 1e9
                # Every stay is STALE from the start of the bag until its first level.
                level_since.update({x.name: (Level.STALE, t) for x in stays})
            last_t = t
            messages += 1
            try:
                if msg.topic == speed_topic:
                    update = on_speed(t, decode_scalar(msg.data, speed_type))
                else:
                    on_direction(t, decode_scalar(msg.data, direction_type))
                    update = None
            except BagError:
                undecodable += 1  # a payload that is not the topic's type
                continue
            if progress is not None and messages % 8192 == 0:
                progress(report.bytes_read, total)
            if update is None:
                continue
            updates += 1
            for r in update.stays:
                s = per_stay[r.name]
                if r.peak_utilization > s.peak_utilization or math.isnan(s.peak_utilization):
                    s.peak_utilization = r.peak_utilization
                if r.least_margin < s.least_margin or math.isnan(s.least_margin):
                    s.least_margin = r.least_margin
            if writing:
                outputs.update(t, update)
            if update.changes:
                account(update.changes)
                outputs.alert(t, alert_json(update.changes, monitor.levels,
                                            monitor.input_level))
        summary.wind_messages, summary.updates, summary.undecodable = (
            messages, updates, undecodable)
        if last_t is not None:
            # Silence at the end of the bag: STALE is due once the timeout has passed.
            tail = monitor.check_stale(last_t + int(settings.stale_timeout * 1e9))
            if tail:
                account(tail)
                outputs.alert(tail[0].time_ns, alert_json(tail, monitor.levels,
                                                          monitor.input_level))
                last_t = max(last_t, tail[0].time_ns)
        outputs.describe(report.metadata | {"cable_gallop_ros.replay": {
            "source_bag": str(bag), "settings": repr(settings),
            "stays": ",".join(f"{x.name}={x.evaluator.model.model_id}" for x in stays)}})
    finally:
        outputs.close()
    if progress is not None:
        progress(total, total)
    summary.end_time = None if last_t is None else last_t / 1e9
    for name, s in per_stay.items():
        level, since = level_since.get(name, (Level.STALE, last_t or 0))
        if last_t is not None and name in level_since:
            s.seconds_in_level[level.name] = (
                s.seconds_in_level.get(level.name, 0.0) + (last_t - since) / 1e9
            )
        s.final_level = monitor.levels[name].name
    summary.rejected = {k: v for k, v in monitor.stats.rejected.items() if v}
    summary.losses = report.losses()
    if summary.undecodable:
        summary.losses.append(f"{summary.undecodable} wind messages could not be decoded")
    if summary.wind_messages == 0:
        raise BagError(f"{bag}: no readable messages on {speed_topic} and {direction_topic}"
                       + (f" ({'; '.join(summary.losses)})" if summary.losses else ""))
    return summary


def summary_text(summary: ReplaySummary) -> str:
    """The human-readable replay report."""
    data = summary.to_json()
    lines = [f"replay of {data['bag']}: {data['wind_messages']} wind messages "
             f"({data['speed_topic']}, {data['direction_topic']}), {data['updates']} updates, "
             f"{data['duration'] or 0:.1f} s of bag time"]
    for name, s in data["stays"].items():
        levels = ", ".join(f"{k} {v:.1f} s" for k, v in sorted(s["seconds_in_level"].items()))
        first = ("never" if s["first_error_after"] is None
                 else f"after {s['first_error_after']:.2f} s")
        peak = s["peak_utilization"]
        lines.append(f"  {name}: {levels or 'no levels'}; first ERROR {first}; peak "
                     f"utilization {'n/a' if peak is None else f'{peak:.3f}'}; final "
                     f"{s['final_level']}")
    if data["rejected"]:
        lines.append("  rejected input: " + ", ".join(f"{k} {v}" for k, v in
                                                       data["rejected"].items()))
    for loss in data["losses"]:
        lines.append(f"  loss: {loss}")
    return "\n".join(lines)


def dumps(summary: ReplaySummary) -> str:
    """The summary as JSON text."""
    return json.dumps(summary.to_json(), indent=2, allow_nan=False)


def read_replay_csv(path: str | Path) -> dict:
    """The CSV written by :func:`replay_bag` as columns (numpy arrays; text columns kept)."""
    import numpy as np

    with open(path, newline="", encoding="utf-8") as handle:
        reader = csv.reader(handle)
        header = next(reader)
        if tuple(header) != CSV_FIELDS:
            raise BagError(f"{path} is not a replay CSV (columns {header})")
        columns = list(zip(*reader)) or [()] * len(header)
    text = {"stay", "level", "assessed"}
    return {name: np.array(col, dtype=object if name in text else float)
            for name, col in zip(header, columns)}
