"""``cable-gallop record``: topics of the ROS graph to an MCAP file or a rosbag2 folder.

As ``ros2 bag record -s mcap`` records: each topic's type, offered QoS profiles and type
description hash (RIHS01) from its publishers in the graph; the subscription matches
what they offer (or a ``--qos-profile-overrides-path`` profile); messages stored as
received (CDR). The folder itself is :class:`bag.rosbag2.Rosbag2Writer`'s trade, the
single file :class:`bag.writing.BagWriter`'s. Imported only when the command runs.
"""

from __future__ import annotations

import re
import time
from pathlib import Path

from .bag import BagError
from .bag.encoding import INFINITE_DURATION, qos_profile
from .bag.rosbag2 import Rosbag2Writer, Topic
from .bag.writing import BagWriter
from .interfaces import InterfaceError, message_definition
from .ros_tools import message_class

RECORD_DEPTH = 100  # subscription history of the recorder: a burst waits here
DISCOVERY_PERIOD = 1.0  # s between looks for new topics under --all
_TYPE_HASH = re.compile(r"RIHS01_[0-9a-f]{64}")


def _offered_profile(qos) -> dict:
    """A publisher's offered QoS (rclpy QoSProfile from the graph) as rosbag2 records it."""

    def duration(value) -> dict:
        ns = value.nanoseconds
        if ns >= (1 << 63) - 1 or ns < 0:
            return dict(INFINITE_DURATION)
        sec, nsec = divmod(ns, 1_000_000_000)
        return {"sec": sec, "nsec": nsec}

    return qos_profile(depth=qos.depth, reliability=qos.reliability.value,
                       durability=qos.durability.value, history=qos.history.value,
                       liveliness=qos.liveliness.value, deadline=duration(qos.deadline),
                       lifespan=duration(qos.lifespan),
                       liveliness_lease_duration=duration(qos.liveliness_lease_duration),
                       avoid_ros_namespace_conventions=qos.avoid_ros_namespace_conventions)


def type_description_hash(infos, echo=None) -> str:
    """The topic's RIHS01 type hash as rosbag2's recorder takes it from the publishers'
    endpoint infos: the one they agree on, "" when none gives one or two disagree."""
    found = {str(getattr(info, "topic_type_hash", "") or "") for info in infos}
    found = {h for h in found if _TYPE_HASH.fullmatch(h)}
    if len(found) > 1:
        if echo:
            echo(f"# type description hashes of {infos[0].topic_type} conflict: "
                 f"{', '.join(sorted(found))}; none recorded")
        return ""
    return found.pop() if found else ""


def _subscription_qos(profiles: list[dict]):
    """The QoS that matches every offered profile, as rosbag2 records: reliable only if all
    publishers are reliable, transient local only if all are (so a latched topic's
    current message is received on subscribing)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    reliable = all(p["reliability"] == "reliable" for p in profiles)
    latched = all(p["durability"] == "transient_local" for p in profiles)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=RECORD_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def _override_qos(profile: dict):
    """An rclpy QoSProfile from a checked override (:mod:`bag.qos_overrides`)."""
    from rclpy.duration import Duration
    from rclpy.qos import (
        DurabilityPolicy,
        HistoryPolicy,
        LivelinessPolicy,
        QoSProfile,
        ReliabilityPolicy,
    )

    return QoSProfile(
        history=HistoryPolicy(profile["history"]), depth=profile["depth"],
        reliability=ReliabilityPolicy(profile["reliability"]),
        durability=DurabilityPolicy(profile["durability"]),
        liveliness=LivelinessPolicy(profile["liveliness"]),
        deadline=Duration(nanoseconds=profile["deadline"]),
        lifespan=Duration(nanoseconds=profile["lifespan"]),
        liveliness_lease_duration=Duration(nanoseconds=profile["liveliness_lease_duration"]),
        avoid_ros_namespace_conventions=profile["avoid_ros_namespace_conventions"])


class _FileSink:
    """The single-file recording: one MCAP file with the same channels a folder has."""

    def __init__(self, path, flush_interval: float) -> None:
        self._writer = BagWriter(path, flush_interval=flush_interval, create="new")
        self._channels: dict[str, int] = {}
        self.file_paths = [Path(path)]

    def add_topic(self, topic: Topic) -> None:
        self._channels[topic.name] = self._writer.channel(
            topic.name, topic.type, definition=topic.definition,
            metadata=topic.channel_metadata())

    def write(self, topic: str, t_ns: int, data: bytes) -> None:
        self._writer.write(self._channels[topic], t_ns, data)

    def flush_if_due(self) -> None:
        self._writer.flush_if_due()

    def close(self) -> None:
        self._writer.close()


def _hidden(topic: str) -> bool:
    """A hidden topic (a name part starting with "_"), which ``--all`` leaves out as
    ``ros2 bag record -a`` does."""
    return any(part.startswith("_") for part in topic.split("/"))


def record_topics(path, topics: list[str] | None, duration: float | None = None,
                  flush_interval: float = 1.0, discovery_timeout: float = 5.0,
                  use_sim_time: bool = False, should_stop=None, echo=None,
                  all_topics: bool = False, folder: dict | None = None,
                  qos_overrides: dict[str, dict] | None = None) -> dict:
    """Record ``topics`` (or, ``all_topics``, every visible topic with a publisher, new
    ones as they appear) from the ROS graph.

    Args:
        path: the MCAP file, or with ``folder`` the rosbag2 folder, to create.
        topics: full topic names (None with ``all_topics``).
        duration: stop after this long [s of wall time].
        flush_interval: longest time data wait in memory [s].
        discovery_timeout: how long to wait for the publishers of ``topics`` [s].
        use_sim_time: stamp with /clock; nothing is stamped before the first /clock (a
            latched topic's messages received before it are written at the first valid
            time, others dropped and counted).
        should_stop: callable, true to stop (the file or folder is complete either way,
            also on KeyboardInterrupt).
        echo: one-line progress messages.
        folder: keyword arguments of :class:`Rosbag2Writer` (max_bag_size,
            max_bag_duration, compression_mode, compression_format): a rosbag2 folder.
        qos_overrides: {topic: checked profile} to subscribe with
            (:func:`bag.qos_overrides.load_qos_overrides`).

    Returns: {"counts": {topic: messages}, "dropped_before_clock": n, "files": [paths]}.

    Raises:
        BagError: no publisher for a named topic, publishers of different types, a type
            whose interface is not installed (a named topic; ``--all`` skips and says).
    """
    import rclpy
    from rclpy.parameter import Parameter

    overrides = dict(qos_overrides or {})

    def say(line: str) -> None:
        if echo:
            echo(line)

    def stopped() -> bool:
        return should_stop is not None and should_stop()

    owns = not rclpy.ok()
    if owns:
        rclpy.init(args=[])
    node = rclpy.create_node("cable_gallop_recorder", parameter_overrides=[
        Parameter("use_sim_time", Parameter.Type.BOOL, bool(use_sim_time))])
    sink = None
    counts: dict[str, int] = {}
    held: list[tuple[str, bytes]] = []  # latched messages received before the clock
    dropped = [0]
    skipped: set[str] = set()
    clock_valid = [not use_sim_time]

    def now_ns() -> int:
        t_ns = node.get_clock().now().nanoseconds
        if not clock_valid[0] and t_ns > 0:
            clock_valid[0] = True
            for topic, data in held:
                sink.write(topic, t_ns, data)
                counts[topic] += 1
            held.clear()
        return t_ns

    def plan(topic: str, infos, named: bool):
        """(Topic, subscription QoS, message class), or None for a topic ``--all`` skips."""
        kinds = sorted({info.topic_type for info in infos})
        try:
            if len(kinds) != 1:
                raise BagError(f"{topic} is published with several types: {', '.join(kinds)}")
            cls = message_class(kinds[0])  # checks the name before anything is imported
            definition = message_definition(kinds[0])
        except (BagError, InterfaceError) as exc:
            if named:
                raise
            say(f"# not recording {topic}: {exc}")
            return None
        profiles = [_offered_profile(i.qos_profile) for i in infos]
        qos = (_override_qos(overrides[topic]) if topic in overrides
               else _subscription_qos(profiles))
        return (Topic(topic, kinds[0], definition, profiles,
                      type_description_hash(infos, say)), qos, cls)

    def subscribe(topic: Topic, qos, cls) -> None:
        sink.add_topic(topic)
        counts[topic.name] = 0
        latched = qos.durability.value == 1

        def store(data, name=topic.name) -> None:
            t_ns = now_ns()
            if clock_valid[0]:
                sink.write(name, t_ns, data)
                counts[name] += 1
            elif latched:
                held.append((name, data))
            else:
                dropped[0] += 1

        node.create_subscription(cls, topic.name, store, qos, raw=True)
        say(f"# recording {topic.name} ({topic.type}, "
            f"{'reliable' if qos.reliability.value == 1 else 'best effort'}, "
            f"{'transient local' if qos.durability.value == 1 else 'volatile'}"
            f"{', QoS override' if topic.name in overrides else ''})")

    def discover_all() -> None:
        for name, _types in node.get_topic_names_and_types():
            if name in counts or name in skipped or _hidden(name):
                continue
            infos = node.get_publishers_info_by_topic(name)
            if not infos:
                continue  # recorded once a publisher appears
            planned = plan(name, infos, named=False)
            if planned is None:
                skipped.add(name)
            else:
                subscribe(*planned)

    try:
        plans = []
        if not all_topics:
            publishers: dict[str, list] = {}
            deadline = time.monotonic() + discovery_timeout
            while True:
                for topic in topics:
                    infos = node.get_publishers_info_by_topic(topic)
                    if infos:
                        publishers[topic] = infos
                if (len(publishers) == len(topics) or time.monotonic() >= deadline
                        or stopped()):
                    break
                rclpy.spin_once(node, timeout_sec=0.1)
            if stopped():
                return {"counts": {}, "dropped_before_clock": 0, "files": []}
            missing = [t for t in topics if t not in publishers]
            if missing:
                raise BagError(f"no publisher found for {', '.join(missing)} within "
                               f"{discovery_timeout:g} s")
            plans = [plan(topic, infos, named=True) for topic, infos in publishers.items()]
            unused = sorted(set(overrides) - set(topics))
            if unused:
                say(f"# QoS overrides of topics not recorded (ignored): {', '.join(unused)}")
        sink = (Rosbag2Writer(path, flush_interval=flush_interval, **folder)
                if folder is not None else _FileSink(path, flush_interval))
        for planned in plans:
            subscribe(*planned)
        next_look = time.monotonic()
        end = None if duration is None else time.monotonic() + duration
        try:
            while rclpy.ok() and not stopped() and (end is None or time.monotonic() < end):
                if all_topics and time.monotonic() >= next_look:
                    discover_all()
                    next_look = time.monotonic() + DISCOVERY_PERIOD
                rclpy.spin_once(node, timeout_sec=0.1)
                now_ns()
                sink.flush_if_due()
        except KeyboardInterrupt:
            pass
    finally:
        files = []
        if sink is not None:
            sink.close()
            files = sink.file_paths
        node.destroy_node()
        if owns:
            rclpy.try_shutdown()
    if held:
        say(f"# {len(held)} latched messages were never written: no /clock arrived")
    return {"counts": counts, "dropped_before_clock": dropped[0], "files": files}
