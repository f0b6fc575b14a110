"""The node's outputs: the session's :class:`session.Outputs` on ROS publishers.

Per stay, under the node's namespace, the topics of :data:`outputs.OUTPUT_TOPICS` (and
:data:`outputs.HEALTH_TOPICS` for a stay with an accelerometer), the fleet message, the
alerts and /diagnostics; every message published as the CDR the recorder writes
(:mod:`recording`), so a recording holds the published bytes (the fleet message is
encoded once for both). A large fleet's work is sliced so that it never holds the wind
inputs for long: the stays' publishers are created a slice at a time after the first
EAGER_STAYS, and a due update's per-stay topics and a /diagnostics array go out in
slices of SLICE_SECONDS, one executor callback each, between the input callbacks. The
fleet message and the alerts go out at once.
"""

from __future__ import annotations

import collections
import time
from collections.abc import Callable, Iterator, Sequence

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64, Float64MultiArray, String

from .bag.encoding import DiagnosticArrayEncoder, encode_float64
from .monitor import LevelChange, StaySpec, Update
from .outputs import ALERTS_TOPIC, DIAGNOSTICS_TOPIC, FLEET_TOPIC, OUTPUT_TOPICS, published_values
from .recording import FleetMessages, OutputRecorder
from .status import Status, change_text, log_severity
from .vibration.fleet import FleetHealth

#: The topics of this many stays exist when the node reports ready; the others' are
#: created after, a slice of TOPIC_SLICE seconds every TOPIC_TICK seconds (steady
#: clock). A publisher costs more the more the process has (the graph announces each new
#: one with the list of all), so 7 x 1000 of them take seconds, which the monitoring,
#: the alerts, /diagnostics and the fleet message need not wait for.
EAGER_STAYS = 50
TOPIC_SLICE = 0.02
TOPIC_TICK = 0.025
_DONE = object()  # what next() gives for a finished piece of sliced work
#: Work that would hold the wind inputs for long runs in slices of about this many
#: seconds, one executor callback each, between the input callbacks: the per-stay topics
#: of a due update (7 publishes of about 9 us per stay: 60 ms for 1000 stays) and the
#: /diagnostics array of a large fleet (about 20 us per stay to format and encode). A
#: wind pair then waits one slice at most. The fleet message and alerts go out at once.
#: Half a millisecond bounds that wait well inside the 5 ms latency goal; shorter slices
#: would spend more of the sliced work on the executor's own turns (0.1-0.2 ms each).
SLICE_SECONDS = 0.0005
#: The sensor intake's slices (:class:`SlicedWork` of its own): 272 accelerometers at
#: 100 Hz are a third of a core of intake, and in 0.5 ms slices the executor's turns
#: between them would cost a tenth of a core more; a wind pair waits 2 ms at most.
INTAKE_SLICE_SECONDS = 0.002
#: An update of at most this many stays publishes its per-stay topics at once (about
#: 1 ms); a larger one starts them FLEET_HEAD_START [s, steady clock] after its fleet
#: message, so that the fleet message reaches its subscribers before the node's burst of
#: per-stay messages (and their subscribers) compete with them for the cores.
STAYS_AT_ONCE = 16
FLEET_HEAD_START = 0.005


class SlicedWork:
    """Work that would hold the node's inputs for long, run in slices of ``slice_seconds``
    (default SLICE_SECONDS), one executor callback each, in the order it was queued.

    A piece of work is a generator that yields after each small step; a guard condition
    of ``node`` brings the next slice while any work is left.
    """

    def __init__(self, node: Node, slice_seconds: float | None = None) -> None:
        self._queue: collections.deque[Iterator[None]] = collections.deque()
        self._guard = node.create_guard_condition(self._run)
        self._slice = SLICE_SECONDS if slice_seconds is None else slice_seconds

    def queue(self, work: Iterator[None]) -> None:
        """Run ``work`` after the work queued before it; its first slice now if nothing
        is queued."""
        self._queue.append(work)
        if len(self._queue) == 1:
            self._run()

    @property
    def pending(self) -> int:
        """The pieces of work queued and not finished."""
        return len(self._queue)

    def _run(self) -> None:
        end = time.perf_counter() + self._slice
        while self._queue:
            if next(self._queue[0], _DONE) is _DONE:
                self._queue.popleft()
            elif time.perf_counter() >= end:
                self._guard.trigger()
                return

    def finish(self) -> None:
        """Everything queued, now (the node stops: nothing is left undone)."""
        while self._queue:
            for _ in self._queue.popleft():
                pass


class NodeOutputs:
    """The session's outputs of ``node``: its publishers, created and used in slices.

    Args:
        node: the node whose publishers, timers and guard condition these are.
        stays: the monitored stays, in monitoring order.
        health: the stays' accelerometers (their health topics).
        recorder: the node's recording, or None.

    Attributes:
        diagnostics: the /diagnostics publisher (the node's own statuses go out on it too).
        work: the outputs' sliced work (the per-stay topics, /diagnostics), in order.
    """

    def __init__(self, node: Node, stays: list[StaySpec], health: FleetHealth,
                 recorder: OutputRecorder | None) -> None:
        self._node = node
        self._recorder = recorder
        # No QoS-event handlers on the outputs: each handler is a waitable the executor
        # re-adds to its wait set on every spin, which with hundreds of stays costs more
        # than the monitoring itself.
        self._quiet = PublisherEventCallbacks(use_default_callbacks=False)
        self._names = tuple(stay.name for stay in stays)
        self._fleet_messages = FleetMessages(self._names)
        self._index = {name: k for k, name in enumerate(self._names)}
        self._health_by_name = {entry.name: entry for entry in health.stays}
        self._fleet = node.create_publisher(Float64MultiArray, FLEET_TOPIC, 10,
                                            event_callbacks=self._quiet)
        self.diagnostics = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10,
                                                 event_callbacks=self._quiet)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._alerts = node.create_publisher(String, ALERTS_TOPIC, latched,
                                             event_callbacks=self._quiet)
        # Per stay, in monitoring order: its topic -> publisher, None until created.
        self._stay_publishers: list[dict | None] = [None] * len(stays)
        self._created = 0
        # The update whose per-stay values are being published (a newer one replaces it).
        self._pending: Update | None = None
        self.work = SlicedWork(node)
        self._head_start = node.create_timer(
            FLEET_HEAD_START, self._start_slices, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._head_start.cancel()
        while self._created < min(EAGER_STAYS, len(stays)):
            self._create_stay_topics()
        if self._created < len(stays):
            steady = Clock(clock_type=ClockType.STEADY_TIME)  # runs without /clock too
            self._topic_timer = node.create_timer(TOPIC_TICK, self._create_topic_slice,
                                                  clock=steady)

    def _create_stay_topics(self) -> None:
        """The per-stay publishers of the next stay without them (its health topics too
        when it has an accelerometer)."""
        name = self._names[self._created]
        entry = self._health_by_name.get(name)
        health = () if entry is None else entry.topics()
        self._stay_publishers[self._created] = {
            topic: self._node.create_publisher(Float64, f"{name}/{topic}", 10,
                                               event_callbacks=self._quiet)
            for topic in (*OUTPUT_TOPICS, *health)}
        self._created += 1

    def _create_topic_slice(self) -> None:
        """Create stay topics for TOPIC_SLICE seconds; stop the timer when all exist."""
        end = time.monotonic() + TOPIC_SLICE
        while self._created < len(self._names) and time.monotonic() < end:
            self._create_stay_topics()
        if self._created == len(self._names):
            self._node.destroy_timer(self._topic_timer)
            self._node.get_logger().info(f"topics of all {self._created} stays created")

    def publish_update(self, update: Update) -> None:
        # The fleet message first: one message, at once, however many stays follow; the
        # recording holds the same bytes.
        fleet_message = self._fleet_messages.encode(update)
        self._fleet.publish(fleet_message)
        # A newer update replaces one still being published: the stays not reached yet
        # get the newer values (under overload every stay still gets its turn).
        idle, self._pending = self._pending is None, update
        if self._recorder is not None:
            self._recorder.record_update(update, fleet_message)
        if idle:
            if len(update.stays) > STAYS_AT_ONCE:
                self._head_start.reset()
            else:
                self.work.queue(self._stay_topics_work())

    def _start_slices(self) -> None:
        self._head_start.cancel()  # a one-shot: publish_update starts it again
        self.work.queue(self._stay_topics_work())

    def _stay_topics_work(self) -> Iterator[None]:
        """Publish the per-stay topics of the pending update, a stay per step (of every
        stay whose topics exist)."""
        index = 0
        while self._pending is not None and index < min(len(self._pending.stays),
                                                        self._created):
            publishers = self._stay_publishers[index]
            for topic, value in published_values(self._pending.stays[index]):
                publishers[topic].publish(encode_float64(value))
            index += 1
            yield
        self._pending = None

    def publish_alert(self, text: str, changes: list[LevelChange], t_ns: int) -> None:
        # A log call per change, so that every line of /rosout and the console carries its
        # severity; but rclpy spends about 0.3 ms per call (it inspects the caller's frame)
        # and a fleet coming back from STALE changes every stay at once: beyond
        # LOG_LINES_PER_CALL changes of one severity, one call with a count first.
        lines: dict[str, list[str]] = {}
        for change in changes:
            lines.setdefault(log_severity(change), []).append(change_text(change))
        log = self._node.get_logger()
        # One call site per severity: rclpy refuses a site whose severity changes.
        for text_line in _log_messages(lines.get("error", [])):
            log.error(text_line)
        for text_line in _log_messages(lines.get("warning", [])):
            log.warning(text_line)
        for text_line in _log_messages(lines.get("info", [])):
            log.info(text_line)
        self._alerts.publish(String(data=text))
        if self._recorder is not None:
            self._recorder.record_alert(text, t_ns)

    def publish_health(self, stay: str, values: list[tuple[str, float]], t_ns: int) -> None:
        publishers = self._stay_publishers[self._index[stay]]
        if publishers is not None:  # else its topics are not created yet
            for suffix, value in values:
                publishers[suffix].publish(encode_float64(value))
        if self._recorder is not None:
            self._recorder.record_health(stay, values, t_ns)

    def publish_diagnostics(self, array: Sequence[Status], t_ns: int) -> None:
        # Formatted and encoded in slices: a large fleet's array takes tens of ms.
        record = None if self._recorder is None else self._recorder.reserve_diagnostics(t_ns)
        self.work.queue(self._diagnostics_work(array, t_ns, record))

    def _diagnostics_work(self, array: Sequence[Status], t_ns: int,
                          record: Callable[[bytes], None] | None) -> Iterator[None]:
        """Encode ``array`` a status per step (as CDR: building thousands of KeyValue
        objects would cost more), then publish it and hand it to the recording."""
        encoder = DiagnosticArrayEncoder(t_ns, len(array))
        for status in array:
            encoder.add(status)
            yield
        data = encoder.data()
        self.diagnostics.publish(data)
        if record is not None:
            record(data)
            self._recorder.flush_if_due()


LOG_LINES_PER_CALL = 16  # level changes of one severity logged one call each


def _log_messages(lines: list[str]) -> list[str]:
    """The log messages of ``lines`` of one severity: one each, or for a burst of more than
    LOG_LINES_PER_CALL one message that says how many follow (the alerts topic has each)."""
    if len(lines) <= LOG_LINES_PER_CALL:
        return lines
    return [f"{len(lines)} level changes:\n" + "\n".join(lines)]
