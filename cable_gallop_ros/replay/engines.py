"""The replay's engines: a bag's wind through the same monitor the node runs, no DDS.

:func:`replay_bag` takes a bag, a :class:`.setup.ReplaySetup` and
:class:`.setup.ReplayOptions` and returns a :class:`.results.ReplaySummary`. Messages
are taken in file order with their log time as the sample time, which is the node-clock
time the live node used; so replaying the node's own recording with its parameters
reproduces every published value and level exactly.

Two engines give that summary: the streaming monitor, message by message through the
node's session (the reference; the only one that writes the node's topics as MCAP,
follows a node recording's own /diagnostics and replays accelerometers), and the
vector engine (:mod:`.vector`), whole chunks as arrays with the same results;
:func:`choose_engine` takes the vector engine when it can.
"""

from __future__ import annotations

import csv
import dataclasses
import struct
from pathlib import Path

from ..archive_stats import ExceedanceAccumulator
from ..bag import BagError
from ..bag.encoding import decode_scalar
from ..bag.reading import ReadReport, bag_size, bag_topics, find_wind_topics, read_bag
from ..errors import UserError
from ..files import FileInputError, OutputFile
from ..monitor import NS_PER_S, Level, WindMonitor
from ..outputs import CSV_FIELDS, DIAGNOSTICS_TOPIC, output_topic
from ..recording import PARAMETERS_METADATA
from ..sensors.accelerometer import ACCELEROMETER
from ..sensors.load_cell import LoadCell
from ..session import MonitorSession
from ..vector.monitor import BlockOutput
from ..vibration.fleet import FleetHealth, StayHealth
from .results import (
    ReplayOutputs,
    ReplaySummary,
    StaySummary,
    account_changes,
    block_rows,
    close_summary,
    health_summary,
    read_replay_csv,
)
from .setup import ReplayOptions, ReplaySetup
from .vector import run_vector

#: Diagnostics ticks replayed into a silence of the wind; then, once STALE, the replay
#: jumps to the silence's end. The skipped ticks would all be the same STALE /diagnostics
#: (in ``--mcap``); levels and summaries do not depend on them.
SILENCE_TICKS = 3600
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"


def replay_bag(bag: str | Path, setup: ReplaySetup, options: ReplayOptions = ReplayOptions(),
               *, progress=None, exceedance: ExceedanceAccumulator | None = None
               ) -> ReplaySummary:
    """Run the monitor over a bag's wind, as the node would, and summarise.

    The session runs exactly as in the node (:mod:`session`): the same updates,
    alerts and /diagnostics. Its timer ticks are those of the recording when the
    bag is the node's own (its /diagnostics times), else every ``setup.naming.period``
    of bag time from the first message; at the end of the bag the STALE that is
    due is added.

    Args:
        bag: the MCAP file or rosbag2 folder.
        setup: the node's stays, settings, naming and (for accelerometers) parameters.
        options: the wind topics, the outputs and the engine.
        progress: optional callable(bytes_read, bytes_total).
        exceedance: optional accumulator of time per level by wind sector and speed,
            fed every pair and closed at the end of the bag.

    Raises:
        BagError: unreadable bag, no wind topics, wrong types.
        ReplayError: ``options.engine`` "vector" where it cannot run.
    """
    bag = Path(bag)
    topics = bag_topics(bag)
    try:
        speed_topic, direction_topic = find_wind_topics(topics, options.speed_topic,
                                                        options.direction_topic)
    except BagError as exc:  # several bags may be replayed: say which one
        raise BagError(f"{bag}: {exc}") from None
    summary = ReplaySummary(str(bag), speed_topic, direction_topic)
    health = (FleetHealth(setup.stays, setup.parameters) if setup.parameters is not None
              else None)
    sensors = _sensor_topics(health, topics, _namespace(speed_topic), summary)
    summary.ignored_topics = {t: k for t, k in topics.items()
                              if t not in (speed_topic, direction_topic)
                              and t not in sensors}
    summary.stays = {s.name: StaySummary() for s in setup.stays}
    clock_topics = {t for t, k in topics.items() if k == CLOCK_TYPE}
    if clock_topics:  # the same finding whichever engine replays the wind
        summary.losses += clock_jumps(bag, clock_topics)
    engine = choose_engine(options.engine, topics, options.mcap_path, bool(sensors),
                           any(s.evaluator.amplitude_table is not None for s in setup.stays))
    if engine == "vector":
        return _replay_vector(bag, summary, setup, options, topics, progress, exceedance)
    return _replay_stream(bag, summary, setup, options, topics, health, sensors,
                          progress, exceedance)


def _namespace(speed_topic: str) -> str:
    """The namespace of a node whose wind topics these are (its outputs are under it)."""
    return speed_topic.rsplit("/wind/speed", 1)[0] or ""


def _replay_stream(bag: Path, summary: ReplaySummary, setup: ReplaySetup,
                   options: ReplayOptions, topics: dict[str, str], health: FleetHealth | None,
                   sensors: dict[str, StayHealth | LoadCell], progress,
                   exceedance: ExceedanceAccumulator | None) -> ReplaySummary:
    """:func:`replay_bag` with the streaming engine: the node's session, message by
    message."""
    stays, settings, naming = setup.stays, setup.settings, setup.naming
    speed_topic, direction_topic = summary.speed_topic, summary.direction_topic
    namespace = _namespace(speed_topic)
    monitor = WindMonitor(stays, settings)
    speed_type, direction_type = topics[speed_topic], topics[direction_topic]
    outputs = ReplayOutputs(summary, options.csv_path, options.mcap_path, namespace,
                            exceedance)
    node_label = naming.node_label(namespace)
    session = MonitorSession(monitor, outputs, node_label, naming.hardware_id,
                             naming.output_rate, health)
    report = ReadReport()
    total = bag_size(bag)
    period_ns = int(round(naming.period * NS_PER_S))
    wanted = {speed_topic, direction_topic, *sensors}
    if topics.get(DIAGNOSTICS_TOPIC) == "diagnostic_msgs/msg/DiagnosticArray":
        wanted.add(DIAGNOSTICS_TOPIC)
    first_t = last_t = next_tick = None
    messages = undecodable = 0

    def account(updates) -> None:
        for update in updates:
            outputs.account(update)
            if update.changes:  # its /diagnostics array, in the recording
                outputs.announced[update.wind.time_ns] += 1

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
                        account(session.resolve(t))
                        session.tick(t)
                continue
            while not recorded_ticks and next_tick <= t:
                account(session.resolve(next_tick))
                session.tick(next_tick)
                next_tick += period_ns
                if (last_t is not None and next_tick - last_t > SILENCE_TICKS * period_ns
                        and next_tick <= t and monitor.input_level == Level.STALE):
                    # A silence of years would be billions of identical STALE ticks:
                    # after the first SILENCE_TICKS of a silence, jump to its end.
                    next_tick += (t - next_tick) // period_ns * period_ns
            last_t = t if last_t is None else max(last_t, t)  # the bag's end: its latest
            entry = sensors.get(msg.topic)
            if entry is not None:
                account(session.resolve(t))
                try:
                    sample = entry.kind.decode(msg.data)
                except BagError:
                    entry.malformed += 1
                    continue
                if session.on_sensor(entry, t, sample) is not None:
                    outputs.announced[t] += 1  # its /diagnostics array, in the recording
                continue
            messages += 1
            try:
                if msg.topic == speed_topic:
                    updates = session.on_speed(t, decode_scalar(msg.data, speed_type))
                else:
                    updates = session.on_direction(t, decode_scalar(msg.data, direction_type))
                account(updates)
                if recorded_ticks and _wall_clock(report):
                    # A node on the wall clock pairs a speed as soon as it has handled it
                    # (no later message can share its stamp): so does its replay.
                    account(session.resolve(t + 1))
            except BagError:
                undecodable += 1  # a payload that is not the topic's type
            if progress is not None and messages % 8192 == 0:
                progress(report.bytes_read, total)
        account(session.flush())  # a speed still waiting for its direction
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
    except OSError as exc:  # a write of the CSV (a full disk): reading says its own
        raise outputs.failed(exc) from None
    except BaseException:
        outputs.abandon()
        raise
    outputs.close()
    if progress is not None:
        progress(total, total)
    if exceedance is not None:
        outputs.flush_pairs()
        exceedance.close(last_t if last_t is not None else 0)
    close_summary(summary, outputs.level_since, first_t, last_t, monitor.levels,
                   monitor.stats.rejected, report, messages, undecodable)
    if health:
        summary.health = health_summary(health, outputs.health_windows)
        summary.health_windows = outputs.health_windows
    return summary


def _wall_clock(report: ReadReport) -> bool:
    """True for a node recording made on the wall clock (``use_sim_time`` False at start;
    recordings that predate the record count as such)."""
    return report.metadata.get(PARAMETERS_METADATA, {}).get("use_sim_time", "False") == "False"


ENGINES = ("auto", "stream", "vector")


class ReplayError(UserError, ValueError):
    """A replay cannot run as asked (e.g. the vector engine with an MCAP output)."""


def choose_engine(engine: str, topics: dict[str, str], mcap_path: str | None,
                  accelerometers: bool = False, amplitude_tables: bool = False) -> str:
    """"stream" or "vector" for a replay of a bag with ``topics`` (topic -> type).

    The vector engine gives the summary and the CSV; the node's topics, alerts and
    /diagnostics as MCAP, replays timed by a node recording's own /diagnostics, and
    cable health from accelerometers (``accelerometers``: the stays have some in the
    bag) and the predicted amplitude's level rule (``amplitude_tables``: a stay's model
    file has an amplitude table) stay on the streaming path, which reproduces them byte
    for byte.

    Raises:
        ReplayError: ``engine`` is "vector" where it cannot run, or unknown.
    """
    if engine not in ENGINES:
        raise ReplayError(f"unknown replay engine {engine!r}; use {', '.join(ENGINES)}")
    why = []
    if mcap_path:
        why.append("it does not write the node's topics as MCAP (--mcap)")
    if topics.get(DIAGNOSTICS_TOPIC) == "diagnostic_msgs/msg/DiagnosticArray":
        why.append("the bag has the node's /diagnostics, the timer of its replay")
    if accelerometers:
        why.append("cable health from accelerometers runs sample by sample")
    if amplitude_tables:
        why.append("the predicted amplitude's level rule (a model's amplitude table) runs "
                   "sample by sample")
    if engine == "auto":
        return "stream" if why else "vector"
    if engine == "vector" and why:
        raise ReplayError(f"the vector engine cannot replay this: {'; '.join(why)}; use "
                          "--engine stream or auto")
    return engine



def _replay_vector(bag: Path, summary: ReplaySummary, setup: ReplaySetup,
                   options: ReplayOptions, topics: dict[str, str], progress,
                   exceedance: ExceedanceAccumulator | None) -> ReplaySummary:
    """:func:`replay_bag` with the vector engine (:func:`.vector.run_vector`)."""
    stays, settings = setup.stays, setup.settings
    output = OutputFile(options.csv_path, "CSV") if options.csv_path else None
    writer = csv.writer(output.stream) if output else None

    def on_block(out: BlockOutput) -> None:
        if writer:
            writer.writerows(block_rows(out, stays))
        if exceedance is not None:
            exceedance.add(out.wind.time, out.wind.reference_speed, out.wind.direction_from,
                           [arrays.level for arrays in out.stays])

    try:
        if writer:
            writer.writerow(CSV_FIELDS)
        run = run_vector(
            bag, stays, settings, (summary.speed_topic, topics[summary.speed_topic]),
            (summary.direction_topic, topics[summary.direction_topic]),
            int(round(setup.naming.period * NS_PER_S)), on_block=on_block, progress=progress,
            with_mean=writer is not None, exact=writer is not None,
            bins=None if exceedance is None else exceedance.bins)
    except OSError as exc:  # a write of the CSV (a full disk)
        if output is None:
            raise
        raise BagError(str(output.failed(exc))) from None
    except BaseException:
        if output:
            output.discard()
        raise
    if output:
        try:
            output.commit()
        except FileInputError as exc:
            raise BagError(str(exc)) from None
    if exceedance is not None:
        exceedance.close(run.end_time if run.end_time is not None else 0)
    summary.updates = run.updates
    for name, extremes in run.extremes.items():
        stay = summary.stays[name]
        stay.peak_utilization = extremes.peak_utilization
        stay.least_margin = extremes.least_margin
        if extremes.least_margin_time is not None:
            stay.least_margin_time = extremes.least_margin_time / 1e9
    level_since = ({} if run.first_time is None
                   else {x.name: (Level.STALE, run.first_time) for x in stays})
    account_changes(summary, level_since, run.changes)
    close_summary(summary, level_since, run.first_time, run.end_time, run.levels,
                   run.rejected, run.report, run.messages, run.undecodable)
    return summary


def _sensor_topics(health: FleetHealth | None, topics: dict[str, str], namespace: str,
                   summary: ReplaySummary) -> dict[str, StayHealth | LoadCell]:
    """Full topic -> sensor of every configured sensor (every kind) the bag holds with its
    kind's message type; the others are named as losses (relative topics resolve under
    the namespace of the wind topics, as the node's do under its own)."""
    found: dict[str, StayHealth | LoadCell] = {}
    for entry in health.inputs if health else ():
        topic = entry.topic if entry.topic.startswith("/") else output_topic(namespace,
                                                                           entry.topic)
        kind = entry.kind.message_type
        if topics.get(topic) == kind:
            found[topic] = entry
        else:
            which = "" if entry.sensor == ACCELEROMETER.name else f" {entry.sensor}"
            summary.losses.append(
                f"stay {entry.name}{which}: the bag has no {kind} topic {topic}"
                + (f" (it is {topics[topic]})" if topic in topics else ""))
    return found


def clock_jumps(bag: str | Path, topics: set[str]) -> list[str]:
    """Where a recorded sim-time clock (rosgraph_msgs/msg/Clock) goes backwards: one
    sentence per topic that does (how often, the largest jump), for the losses. The wind
    recorded across such a jump was judged by the node against a clock that went back."""
    out = []
    last: dict[str, int] = {}
    jumps: dict[str, list[int]] = {}
    for msg in read_bag(bag, ReadReport(), topics):
        data = msg.data
        if len(data) < 12 or data[:4] not in (b"\x00\x01\x00\x00", b"\x00\x00\x00\x00"):
            continue  # not a CDR Clock: the reader of the wind says nothing of it either
        order = "<" if data[1] == 1 else ">"
        sec, nanosec = struct.unpack_from(order + "iI", data, 4)
        t = sec * 1_000_000_000 + nanosec
        if msg.topic in last and t < last[msg.topic]:
            jumps.setdefault(msg.topic, []).append(last[msg.topic] - t)
        last[msg.topic] = t
    for topic, sizes in jumps.items():
        out.append(f"{topic} jumped back {len(sizes)} times (the largest by "
                   f"{max(sizes) / 1e9:.3f} s): samples judged across a jump are out of order")
    return out



def replay_columns(bag: str | Path, setup: ReplaySetup, options: ReplayOptions = ReplayOptions(),
                   progress=None) -> tuple[ReplaySummary, dict]:
    """Replay ``bag`` and return the summary and the CSV's columns (see
    :func:`.results.read_replay_csv`); ``options``' CSV is a temporary file."""
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        csv_path = Path(folder) / "replay.csv"
        summary = replay_bag(bag, setup, dataclasses.replace(options, csv_path=str(csv_path)),
                             progress=progress)
        return summary, read_replay_csv(csv_path)
