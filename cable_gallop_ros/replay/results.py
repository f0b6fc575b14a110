"""What a replay gives: its summary, its CSV rows, and the node's topics as MCAP.

:class:`ReplaySummary` is what the ``replay`` command prints (time in each level, first
ERROR, peak utilisation, least margin, losses). The CSV has a row per stay and accepted
pair, its columns :data:`outputs.CSV_COLUMNS`: both engines make their rows from that
one definition (:func:`stream_rows` from the streaming monitor's updates,
:func:`block_rows` from the vector engine's blocks), so the two files are equal.
:class:`ReplayOutputs` is the session's :class:`session.Outputs` offline: it accounts
the summary and the CSV and records what the node would publish
(:class:`recording.OutputRecorder`).
"""

from __future__ import annotations

import csv
import json
import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..archive_stats import ExceedanceAccumulator
from ..bag import BagError
from ..bag.encoding import encode_diagnostic_array
from ..bag.reading import ReadReport
from ..files import OutputFile, printable
from ..monitor import Level, LevelChange, StayResult, StaySpec, Update, WindAverage
from ..outputs import CSV_COLUMNS, CSV_FIELDS, CSV_TEXT, CsvColumn
from ..recording import FleetMessages, OutputRecorder
from ..report_json import json_ready
from ..status import change_record
from ..vector.monitor import BlockOutput
from ..vibration.fleet import FleetHealth


@dataclass
class StaySummary:
    """Per-stay results of a replay (times in seconds)."""

    seconds_in_level: dict[str, float] = field(default_factory=dict)
    first_error_time: float | None = None
    peak_utilization: float = math.nan
    least_margin: float = math.nan
    least_margin_time: float | None = None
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
    health: dict[str, dict] = field(default_factory=dict)
    #: per stay, (time [s, bag clock], values) of every analysed window, in order: what
    #: an archive merges (:mod:`archive_health`); not in the JSON (its ``health`` has the
    #: count and the last window)
    health_windows: dict[str, list[tuple[float, dict[str, float]]]] = field(
        default_factory=dict)

    def to_json(self) -> dict:
        """JSON-ready form (documented in doc/json.md)."""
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
                    "least_margin_time": s.least_margin_time,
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
        } | ({"health": self.health} if self.health else {})



def account_changes(summary: ReplaySummary, level_since: dict[str, tuple[Level, int]],
                     changes: list[LevelChange]) -> None:
    """Add level changes to the summary: the list, time in each level, first ERROR."""
    for c in changes:
        summary.changes.append(change_record(c))
        s = summary.stays.get(c.name)
        if s is None:
            continue  # the anemometer
        s.level_changes += 1
        level, since = level_since[c.name]
        s.seconds_in_level[level.name] = (s.seconds_in_level.get(level.name, 0.0)
                                          + (c.time_ns - since) / 1e9)
        level_since[c.name] = (c.level, c.time_ns)
        if c.level == Level.ERROR and s.first_error_time is None:
            s.first_error_time = c.time_ns / 1e9


def close_summary(summary: ReplaySummary, level_since: dict[str, tuple[Level, int]],
                   first_t: int | None, last_t: int | None, levels: dict[str, Level],
                   rejected: dict[str, int], report: ReadReport, messages: int,
                   undecodable: int) -> None:
    """The end of a replay: the last level runs to ``last_t``; counts and losses."""
    summary.wind_messages, summary.undecodable = messages, undecodable
    summary.start_time = None if first_t is None else first_t / 1e9
    summary.end_time = None if last_t is None else last_t / 1e9
    for name, s in summary.stays.items():
        if name in level_since:
            level, since = level_since[name]
            s.seconds_in_level[level.name] = (
                s.seconds_in_level.get(level.name, 0.0) + (last_t - since) / 1e9)
        s.final_level = levels[name].name
    summary.rejected = {k: v for k, v in rejected.items() if v}
    summary.losses = report.losses() + summary.losses  # + what the replay found itself
    if summary.undecodable:
        summary.losses.append(f"{summary.undecodable} wind messages could not be decoded")
    if summary.wind_messages == 0:
        # the first losses, the rest counted: one line a person reads (a hostile bag can
        # hold thousands of topics with unreadable QoS)
        shown = "; ".join(printable(x)[:300] for x in summary.losses[:3])
        more = len(summary.losses) - 3
        raise BagError(f"{summary.bag}: no readable messages on {summary.speed_topic} and "
                       f"{summary.direction_topic}"
                       + (f" ({shown}{f'; and {more} more' if more > 0 else ''})"
                          if summary.losses else ""))


# ---------------------------------------------------------------------------
# The CSV: its rows from outputs.CSV_COLUMNS, for either engine


def _stream_cell(column: CsvColumn) -> Callable[[WindAverage, StayResult], str]:
    """The text of ``column`` for one stay's result of the streaming monitor."""
    kind, name = column.kind, column.field
    if kind == "time":
        return lambda wind, result: f"{wind.time_ns / 1e9:.9f}"
    if kind == "stay":
        return lambda wind, result: result.name
    if kind == "level":
        return lambda wind, result: result.level.name
    if kind == "assessed":
        return lambda wind, result: "true" if result.assessed else "false"
    if kind == "set":
        return lambda wind, result: result.coefficient_set
    if kind == "wind":
        if column.degrees:
            return lambda wind, result: repr(math.degrees(getattr(wind, name)))
        return lambda wind, result: repr(getattr(wind, name))
    if kind == "result":
        if column.degrees:
            return lambda wind, result: repr(math.degrees(getattr(result, name)))
        return lambda wind, result: repr(getattr(result, name))
    raise ValueError(f"unknown CSV column kind {kind!r}")


_STREAM_CELLS = tuple(_stream_cell(column) for column in CSV_COLUMNS)
_DEGREES = 180.0 / math.pi  # math.degrees' factor: the same product over arrays


def stream_rows(update: Update) -> list[list[str]]:
    """The CSV rows of one update of the streaming monitor, a row per stay."""
    wind = update.wind
    return [[cell(wind, result) for cell in _STREAM_CELLS] for result in update.stays]


def _block_column(column: CsvColumn, out: BlockOutput, stay: StaySpec, arrays
                  ) -> list[str]:
    """The texts of ``column`` for one stay over a block of the vector engine (its
    arrays named like :class:`monitor.StayResult`: the margin at the mean direction, the
    rest beside it)."""
    kind, margin = column.kind, arrays.margin
    if kind == "time":
        return [f"{t / 1e9:.9f}" for t in out.wind.time.tolist()]
    if kind == "stay":
        return [stay.name] * len(out.wind.time)
    if kind == "level":
        return [Level(x).name for x in arrays.level.tolist()]
    if kind == "assessed":
        return ["true" if x else "false" for x in margin["assessed"].tolist()]
    if kind == "set":
        return list(map(stay.evaluator.set_name, margin["set_index"].tolist()))
    if kind == "wind":
        values = getattr(out.wind, column.field)
    elif kind == "result":
        values = (margin[column.field] if column.field in margin
                  else getattr(arrays, column.field))
    else:
        raise ValueError(f"unknown CSV column kind {kind!r}")
    return list(map(repr, (values * _DEGREES if column.degrees else values).tolist()))


def block_rows(out: BlockOutput, stays: list[StaySpec]) -> list[tuple[str, ...]]:
    """The CSV rows of one block of the vector engine, in the streaming engine's order
    (by pair, then by stay)."""
    per_stay = [list(zip(*(_block_column(column, out, stay, arrays)
                           for column in CSV_COLUMNS)))
                for stay, arrays in zip(stays, out.stays)]
    return [row for rows in zip(*per_stay) for row in rows]


class ReplayOutputs:
    """The session's outputs offline: summary accounting, CSV rows, an MCAP recording."""

    def __init__(self, summary: ReplaySummary, csv_path: str | None, mcap_path: str | None,
                 namespace: str, exceedance: ExceedanceAccumulator | None = None) -> None:
        self.summary = summary
        self.exceedance = exceedance
        self._pairs: list[tuple] = []  # buffered for the exceedance table
        self._csv_out = OutputFile(csv_path, "CSV") if csv_path else None
        self._csv = csv.writer(self._csv_out.stream) if self._csv_out else None
        try:
            if self._csv:
                self._csv.writerow(CSV_FIELDS)
            self.recorder = OutputRecorder(mcap_path, namespace) if mcap_path else None
        except BaseException:
            self.abandon()
            raise
        self.wants_diagnostics = self.recorder is not None
        self._fleet: FleetMessages | None = None
        self.announced: Counter[int] = Counter()  # diagnostics times published on changes
        self.level_since: dict[str, tuple[Level, int]] = {}
        self.health_windows: dict[str, list[tuple[float, dict[str, float]]]] = {}

    def account(self, update: Update) -> None:
        """Summary and CSV rows of every update, published or not."""
        self.summary.updates += 1
        for r in update.stays:
            s = self.summary.stays[r.name]
            if r.peak_utilization > s.peak_utilization or math.isnan(s.peak_utilization):
                s.peak_utilization = r.peak_utilization
            if r.least_margin < s.least_margin or math.isnan(s.least_margin):
                s.least_margin = r.least_margin
                if not math.isnan(r.least_margin):
                    s.least_margin_time = update.wind.time_ns / 1e9
        if self.exceedance is not None:
            wind = update.wind
            self._pairs.append((wind.time_ns, wind.reference_speed, wind.direction_from,
                                *(int(r.level) for r in update.stays)))
            if len(self._pairs) >= 4096:
                self.flush_pairs()
        if self._csv:
            self._csv.writerows(stream_rows(update))

    def publish_update(self, update: Update) -> None:
        """The stay values due at the output rate: the MCAP recording's topics."""
        if self.recorder:
            if self._fleet is None:  # the stays are known at the first update
                self._fleet = FleetMessages(tuple(result.name for result in update.stays))
            self.recorder.record_update(update, self._fleet.encode(update))

    def publish_alert(self, text: str, changes: list[LevelChange], t_ns: int) -> None:
        account_changes(self.summary, self.level_since, changes)
        if self.recorder:
            self.recorder.record_alert(text, t_ns)

    def publish_diagnostics(self, array, t_ns: int) -> None:
        if self.recorder:
            self.recorder.record_diagnostics(encode_diagnostic_array(t_ns, array), t_ns)

    def publish_health(self, stay: str, values: list[tuple[str, float]], t_ns: int) -> None:
        self.health_windows.setdefault(stay, []).append((t_ns / 1e9, dict(values)))
        if self.recorder:
            self.recorder.record_health(stay, values, t_ns)

    def flush_pairs(self) -> None:
        """Hand the buffered pairs to the exceedance table."""
        if self._pairs:
            columns = list(zip(*self._pairs))
            self.exceedance.add(np.array(columns[0], np.int64), np.array(columns[1]),
                                np.array(columns[2]), [np.array(c) for c in columns[3:]])
            self._pairs = []

    def close(self) -> None:
        """Finish the outputs (each put at its path only when complete)."""
        try:
            if self._csv_out:
                self._csv_out.commit()
        except BaseException:
            self.abandon()
            raise
        if self.recorder:
            self.recorder.close()

    def abandon(self) -> None:
        """Give the outputs up after a failure: files being replaced stay as they were."""
        if self._csv_out:
            self._csv_out.discard()
        if getattr(self, "recorder", None):
            self.recorder.writer.abandon()

    def failed(self, exc: OSError) -> BagError:
        """The outputs abandoned after a failed write; its one-line error."""
        self.abandon()
        names = [str(f.path) for f in (self._csv_out,) if f]
        if self.recorder:
            names.append(str(self.recorder.path))
        return BagError(f"writing {' and '.join(names) or 'the outputs'} failed: "
                        f"{exc.strerror or type(exc).__name__}")


def health_summary(health: FleetHealth,
                   windows: dict[str, list[tuple[float, dict[str, float]]]]
                   ) -> dict[str, dict]:
    """Per stay with an accelerometer: its windows, levels and input counters (of its
    first accelerometer; with several, each one's under ``sensors``)."""
    out = {}
    for stay in health.stays:
        mine = [values for _, values in windows.get(stay.name, [])]
        inputs = {entry.sensor: {
            "topic": entry.topic, "input": {
                "accepted": entry.monitor.stats.accepted,
                "rejected": dict(entry.monitor.stats.rejected), "malformed": entry.malformed,
                "gaps": entry.monitor.stats.gaps,
                "missing_bins": entry.monitor.stats.missing_bins,
                "windows_withheld": dict(entry.monitor.stats.windows_rejected)}}
            for entry in stay.sensors}
        first = inputs[stay.sensors[0].sensor]
        out[stay.name] = {
            "topic": first["topic"], "windows": len(mine), "final_level": stay.level.name,
            "worst_level": stay.worst.name,
            "peak_amplitude_ratio": max((w["amplitude_ratio"] for w in mine
                                         if "amplitude_ratio" in w), default=None),
            "last": mine[-1] if mine else {}, "input": first["input"]}
        # the latest window's damping demand for V_design and the reserve against it
        latest = None if stay.last is None else stay.last[0]
        out[stay.name].update(json_ready({  # an infinite demand: "inf", reserve "-inf"
            "design_speed": stay.design_speed,
            "damping_demand": None if latest is None else latest.demand,
            "damping_reserve": None if latest is None else latest.reserve}))
        if len(stay.sensors) > 1:
            out[stay.name]["sensors"] = inputs
    return out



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
    return "\n".join(map(printable, lines))  # names from the bag: no raw control character


def dumps(summary: ReplaySummary) -> str:
    """The summary as JSON text."""
    return json.dumps(summary.to_json(), indent=2, allow_nan=False)


def read_replay_csv(path: str | Path) -> dict:
    """The CSV written by :func:`.engines.replay_bag` as columns (numpy arrays; text
    columns kept)."""
    with open(path, newline="", encoding="utf-8") as handle:
        reader = csv.reader(handle)
        header = next(reader)
        if tuple(header) != CSV_FIELDS:
            raise BagError(f"{path} is not a replay CSV (columns {header})")
        columns = list(zip(*reader)) or [()] * len(header)
    return {name: np.array(col, dtype=object if name in CSV_TEXT else float)
            for name, col in zip(header, columns)}

