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
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from . import parameters
from .bag import BagError, ReadReport, bag_size, decode_scalar, read_bag, summary_topics
from .model_file import load_model
from .monitor import (
    NS_PER_S,
    Level,
    LevelChange,
    MonitorSettings,
    StaySpec,
    Update,
    WindMonitor,
)
from .package_data import package_file
from .parameters import NODE_NAME, NodeParameters, ParameterError, load_parameters_file
from .recording import DIAGNOSTICS_TOPIC, PARAMETERS_METADATA, OutputRecorder
from .session import MonitorSession
from .status import change_record
from .stays import load_stays

WIND_TYPES = ("std_msgs/msg/Float64", "std_msgs/msg/Float32")
#: Diagnostics ticks replayed into a silence of the wind (then, once STALE, the replay
#: jumps to the silence's end and counts the ticks it skipped).
SILENCE_TICKS = 3600
CSV_FIELDS = (
    "time_s", "stay", "level", "reference_speed", "direction_deg", "direction_sigma_deg",
    "theta_deg", "alpha_deg", "beta_deg", "critical_speed", "margin", "utilization",
    "least_margin", "peak_utilization", "damping_ratio", "assessed", "coefficient_set",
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
    silent_ticks_skipped: int = 0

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
            "silent_ticks_skipped": self.silent_ticks_skipped,
            "losses": self.losses,
            "ignored_topics": self.ignored_topics,
        }


def _names(items) -> str:
    """Names for a message: at most ten, each cut to 80 characters ("none" when empty)."""
    items = sorted(items)
    shown = [n if len(n) <= 80 else f"{n[:70]}..." for n in items[:10]]
    more = f" and {len(items) - 10} more" if len(items) > 10 else ""
    return (", ".join(shown) or "none") + more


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
                raise BagError(f"the bag has no topic {_names([given])}; topics: "
                               f"{_names(topics)}")
            name = given
        else:
            matches = sorted(t for t in topics if t.endswith(suffix))
            if not matches:
                raise BagError(f"the bag has no wind topic ending in '{suffix}'; topics: "
                               f"{_names(topics)} (name them with "
                               "--speed-topic/--direction-topic)")
            if len(matches) > 1:
                raise BagError(f"several topics end in '{suffix}': {_names(matches)}; "
                               "choose one with --speed-topic/--direction-topic")
            name = matches[0]
        if topics[name] not in WIND_TYPES:
            raise BagError(f"topic {_names([name])} has type {_names([topics[name] or 'unknown'])}"
                           f"; wind topics must be {' or '.join(WIND_TYPES)}")
        chosen.append(name)
    return chosen[0], chosen[1]


def _topics_of(path: Path) -> dict[str, str]:
    """Topic -> type of a bag: from its summary, or by reading it (no summary).

    Raises:
        BagError: a bag in which no channel is readable, naming the damage found.
    """
    topics = summary_topics(path)
    if topics:
        return topics
    report = ReadReport()
    for _ in read_bag(path, report, topics=set()):
        pass
    if not report.topics and report.losses():
        raise BagError(f"{path}: no readable channel ({'; '.join(report.losses())})")
    return report.topics


@dataclass(frozen=True)
class DiagnosticsNaming:
    """How the replayed /diagnostics are named and timed, and how often the stay values
    go out (the node's parameters).

    Attributes:
        use_fqn: statuses named by the node's fully qualified name (diagnostics_use_fqn).
        hardware_id: hardware_id of the anemometer status.
        period: timer period [s] (diagnostics_period).
        output_rate: rate of the per-stay topics and the fleet message [Hz] (output_rate).
    """

    use_fqn: bool = False
    hardware_id: str = "anemometer"
    period: float = 1.0
    output_rate: float = parameters.BY_NAME["output_rate"].default

    def node_label(self, namespace: str) -> str:
        """The status name before the colon for a node in ``namespace``."""
        return f"{namespace.rstrip('/')}/{NODE_NAME}" if self.use_fqn else NODE_NAME


@dataclass(frozen=True)
class ReplaySetup:
    """What a replay runs with: the node's stays, settings and status naming."""

    stays: list[StaySpec]
    settings: MonitorSettings
    naming: DiagnosticsNaming
    parameters: NodeParameters


def replay_setup(params_path: str | Path | None = None, sets: list[str] = (),
                 model_path: str | None = None, stay: str | None = None) -> ReplaySetup:
    """Stays, settings and naming from a node params file, as the node builds them.

    Args:
        params_path: ros__parameters YAML (default: the shipped config/monitor.yaml).
        sets: ``NAME=VALUE`` overrides of node parameters.
        model_path: one model file to monitor instead of the params' stays.
        stay: that stay's name (default: the model's cable name).

    Raises:
        UserError: an invalid params file, override, stay or model file.
    """
    params = load_parameters_file(params_path or package_file("config/monitor.yaml"))
    changes = {}
    for item in sets:
        name, sep, text = item.partition("=")
        if not sep:
            raise ParameterError(f"--set expects NAME=VALUE, got {item!r}")
        if parameters.parameter(name).section == "stay":
            raise ParameterError(f"--set cannot change the stay parameter {name}")
        changes[name] = parameters.parse_text(name, text)
    params = params.with_values(changes)
    if model_path is not None:
        name = stay or load_model(model_path).cable_name
        params = NodeParameters(params.values | {"stay_names": [name]},
                                {name: parameters.stay_defaults() | {"model_file": model_path}},
                                params.source)
    values = params.values
    return ReplaySetup(load_stays(params), MonitorSettings.from_parameters(values),
                       DiagnosticsNaming(values["diagnostics_use_fqn"], values["hardware_id"],
                                         values["diagnostics_period"], values["output_rate"]),
                       params)


class _ReplayOutputs:
    """The session's outputs offline: summary accounting, CSV rows, an MCAP recording."""

    def __init__(self, summary: ReplaySummary, csv_path: str | None, mcap_path: str | None,
                 namespace: str) -> None:
        self.summary = summary
        self._csv_file = (
            open(csv_path, "w", newline="", encoding="utf-8") if csv_path else None  # noqa: SIM115
        )
        self._csv = csv.writer(self._csv_file) if self._csv_file else None
        if self._csv:
            self._csv.writerow(CSV_FIELDS)
        self.recorder = OutputRecorder(mcap_path, namespace) if mcap_path else None
        self.wants_diagnostics = self.recorder is not None
        self.announced: Counter[int] = Counter()  # diagnostics times published on changes
        self.level_since: dict[str, tuple[Level, int]] = {}

    def account(self, update: Update) -> None:
        """Summary and CSV rows of every update, published or not."""
        self.summary.updates += 1
        for r in update.stays:
            s = self.summary.stays[r.name]
            if r.peak_utilization > s.peak_utilization or math.isnan(s.peak_utilization):
                s.peak_utilization = r.peak_utilization
            if r.least_margin < s.least_margin or math.isnan(s.least_margin):
                s.least_margin = r.least_margin
        if self._csv:
            wind = update.wind
            t_s = f"{wind.time_ns / 1e9:.9f}"
            for r in update.stays:
                self._csv.writerow([
                    t_s, r.name, r.level.name, repr(wind.reference_speed),
                    repr(math.degrees(wind.direction_from)),
                    repr(math.degrees(wind.direction_sigma)), repr(math.degrees(r.theta)),
                    repr(math.degrees(r.alpha)), repr(math.degrees(r.beta)),
                    repr(r.critical_speed), repr(r.margin), repr(r.utilization),
                    repr(r.least_margin), repr(r.peak_utilization), repr(r.damping_ratio),
                    str(r.assessed).lower(), r.coefficient_set,
                ])

    def publish_update(self, update: Update) -> None:
        if self.recorder:
            self.recorder.record_update(update)

    def publish_alert(self, text: str, changes: list[LevelChange], t_ns: int) -> None:
        for c in changes:
            self.summary.changes.append(change_record(c))
            s = self.summary.stays.get(c.name)
            if s is None:
                continue  # the anemometer
            s.level_changes += 1
            level, since = self.level_since[c.name]
            s.seconds_in_level[level.name] = (s.seconds_in_level.get(level.name, 0.0)
                                              + (c.time_ns - since) / 1e9)
            self.level_since[c.name] = (c.level, c.time_ns)
            if c.level == Level.ERROR and s.first_error_time is None:
                s.first_error_time = c.time_ns / 1e9
        if self.recorder:
            self.recorder.record_alert(text, t_ns)

    def publish_diagnostics(self, array, t_ns: int) -> None:
        if self.recorder:
            self.recorder.record_diagnostics(array, t_ns)

    def close(self) -> None:
        if self._csv_file:
            self._csv_file.close()
        if self.recorder:
            self.recorder.close()


def replay_bag(
    bag: str | Path,
    stays: list[StaySpec],
    settings: MonitorSettings,
    speed_topic: str | None = None,
    direction_topic: str | None = None,
    csv_path: str | None = None,
    mcap_path: str | None = None,
    progress=None,
    naming: DiagnosticsNaming | None = None,
) -> ReplaySummary:
    """Run the monitor over a bag's wind, as the node would, and summarise.

    The session runs exactly as in the node (:mod:`session`): the same updates,
    alerts and /diagnostics. Its timer ticks are those of the recording when the
    bag is the node's own (its /diagnostics times), else every ``naming.period``
    of bag time from the first message; at the end of the bag the STALE that is
    due is added.

    Args:
        bag: the MCAP file.
        stays, settings: as for the node.
        speed_topic, direction_topic: full topic names; default: the topics ending in
            wind/speed and wind/direction.
        csv_path, mcap_path: optional outputs (MCAP: the node's topics, alerts and
            /diagnostics).
        progress: optional callable(bytes_read, bytes_total).
        naming: status names and timer period (default: the node's defaults).

    Raises:
        BagError: unreadable bag, no wind topics, wrong types.
    """
    naming = naming or DiagnosticsNaming()
    bag = Path(bag)
    topics = _topics_of(bag)
    try:
        speed_topic, direction_topic = find_wind_topics(topics, speed_topic, direction_topic)
    except BagError as exc:  # several bags may be replayed: say which one
        raise BagError(f"{bag}: {exc}") from None
    summary = ReplaySummary(str(bag), speed_topic, direction_topic)
    summary.ignored_topics = {t: k for t, k in topics.items()
                              if t not in (speed_topic, direction_topic)}
    summary.stays = {s.name: StaySummary() for s in stays}
    monitor = WindMonitor(stays, settings)
    speed_type, direction_type = topics[speed_topic], topics[direction_topic]
    namespace = speed_topic.rsplit("/wind/speed", 1)[0] or ""
    outputs = _ReplayOutputs(summary, csv_path, mcap_path, namespace)
    node_label = naming.node_label(namespace)
    session = MonitorSession(monitor, outputs, node_label, naming.hardware_id,
                             naming.output_rate)
    report = ReadReport()
    total = bag_size(bag)
    period_ns = int(round(naming.period * NS_PER_S))
    wanted = {speed_topic, direction_topic}
    if topics.get(DIAGNOSTICS_TOPIC) == "diagnostic_msgs/msg/DiagnosticArray":
        wanted.add(DIAGNOSTICS_TOPIC)
    first_t = last_t = next_tick = None
    messages = undecodable = 0
    try:
        for msg in read_bag(bag, report, wanted):
            t = msg.log_time
            if first_t is None:
                first_t = next_tick = t
                # Every stay is STALE from the start of the bag until its first level.
                outputs.level_since.update({x.name: (Level.STALE, t) for x in stays})
                session.start(t)
            recorded_ticks = PARAMETERS_METADATA in report.metadata
            if msg.topic == DIAGNOSTICS_TOPIC:
                if recorded_ticks:
                    # The node's own /diagnostics: a tick, unless it was the array the
                    # node published with a level change (already replayed then).
                    if outputs.announced[t]:
                        outputs.announced[t] -= 1
                    else:
                        session.tick(t)
                continue
            while not recorded_ticks and next_tick <= t:
                session.tick(next_tick)
                next_tick += period_ns
                if (last_t is not None and next_tick - last_t > SILENCE_TICKS * period_ns
                        and next_tick <= t and monitor.input_level == Level.STALE):
                    # A silence of years would be billions of identical STALE ticks:
                    # after the first SILENCE_TICKS of a silence, jump to its end.
                    skipped = (t - next_tick) // period_ns
                    next_tick += skipped * period_ns
                    summary.silent_ticks_skipped += skipped
            last_t = t
            messages += 1
            try:
                if msg.topic == speed_topic:
                    update = session.on_speed(t, decode_scalar(msg.data, speed_type))
                    if update is not None:
                        outputs.account(update)
                        if update.changes:
                            outputs.announced[t] += 1
                else:
                    session.on_direction(t, decode_scalar(msg.data, direction_type))
            except BagError:
                undecodable += 1  # a payload that is not the topic's type
            if progress is not None and messages % 8192 == 0:
                progress(report.bytes_read, total)
        if last_t is not None and monitor.input_level != Level.STALE:
            # Silence at the end of the bag: STALE is due once the timeout has passed.
            due = last_t + int(settings.stale_timeout * NS_PER_S)
            if session.tick(due):
                last_t = max(last_t, due)
        if outputs.recorder:
            outputs.recorder.describe(stays, {"node": node_label}, {
                "cable_gallop_ros.replay": {
                    "source_bag": str(bag), "settings": repr(settings),
                    "stays": ",".join(f"{x.name}={x.evaluator.model.model_id}"
                                      for x in stays)}})
    finally:
        outputs.close()
    if progress is not None:
        progress(total, total)
    summary.wind_messages, summary.undecodable = messages, undecodable
    summary.start_time = None if first_t is None else first_t / 1e9
    summary.end_time = None if last_t is None else last_t / 1e9
    for name, s in summary.stays.items():
        if name in outputs.level_since:
            level, since = outputs.level_since[name]
            s.seconds_in_level[level.name] = (
                s.seconds_in_level.get(level.name, 0.0) + (last_t - since) / 1e9)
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
    text = {"stay", "level", "assessed", "coefficient_set"}
    return {name: np.array(col, dtype=object if name in text else float)
            for name, col in zip(header, columns)}


def replay_columns(bag: str | Path, setup: ReplaySetup, speed_topic: str | None = None,
                   direction_topic: str | None = None, progress=None
                   ) -> tuple[ReplaySummary, dict]:
    """Replay ``bag`` and return the summary and the CSV's columns (see read_replay_csv)."""
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        csv_path = Path(folder) / "replay.csv"
        summary = replay_bag(bag, setup.stays, setup.settings, speed_topic, direction_topic,
                             csv_path=str(csv_path), progress=progress, naming=setup.naming)
        return summary, read_replay_csv(csv_path)
