"""gallop_monitor: the ROS 2 node around :class:`session.MonitorSession`.

Subscribes to wind speed and direction (std_msgs Float64 or Float32, sensor-data
QoS), and to each stay's sensors where configured (each kind's message type,
:mod:`sensors`: accelerometers sensor_msgs/Imu, a load cell geometry_msgs/WrenchStamped),
and publishes, per stay under the node's namespace:

    <stay>/margin, utilization, critical_speed, least_margin, alpha, beta,
    damping_ratio                         std_msgs/Float64 (SI; angles in rad)
    <stay>/frequency/<mode>, measured_damping/<mode>, tension, tension_change,
    amplitude_ratio, observed_onset/<mode>
                                          std_msgs/Float64, stays with an accelerometer
                                          (several: combined, and
                                          <stay>/<sensor>/amplitude_ratio each)
    <stay>/measured_force                 std_msgs/Float64, a stay with a load cell: its
                                          force averaged over each window [N]
    fleet                                 std_msgs/Float64MultiArray (every stay, labelled)
    /diagnostics                          diagnostic_msgs/DiagnosticArray
    alerts                                std_msgs/String (JSON), reliable + transient local

(names: :mod:`outputs`). The stay values go out at ``output_rate``, through
:class:`node_publishing.NodeOutputs` (the session's outputs on the publishers): the
messages are published as the CDR the recorder writes (:mod:`recording`), so a recording
holds the published bytes, and work that would hold the wind inputs for long (a large
fleet's per-stay topics and /diagnostics array) runs in slices between the input
callbacks.

Every decision (averages, margins, levels, what to publish and when, the status
texts) is made in the ROS-free core; this module adapts messages, parameters and
timers, takes the sensors' messages itself every ``sensor_poll_period`` (their
subscriptions on a second node that no executor spins: hundreds of them would weigh on
every executor turn), and runs the accelerometer windows' analysis on one worker thread
(a window is cut, its samples and mean wind fixed, when the sample that completes it is
taken; the worker's result is published from the executor thread). Parameters follow
ros2/demos: declared with descriptors from the one schema (:mod:`parameters`), a change
validated in the on-set callback and applied in the post-set callback. Nothing in the
package imports this module.
"""

from __future__ import annotations

import contextlib
import difflib
import gc
import math
import sys
import time
from collections.abc import Iterator

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import InvalidTopicNameException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter as RosParameter
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from std_msgs.msg import Float32, Float64

from . import parameters
from .bag import BagError
from .bag.encoding import decode_scalar, encode_diagnostic_array
from .errors import UserError
from .files import printable
from .monitor import MonitorSettings, WindMonitor, stay_bearings, stay_profiles
from .node_publishing import INTAKE_SLICE_SECONDS, NodeOutputs, SlicedWork
from .parameters import NODE_NAME, NodeParameters, Parameter, ParameterError
from .ros_process import ros_process
from .ros_tools import message_class
from .sensors.kinds import kind_of_key
from .session import MonitorSession
from .status import (
    clock_status,
    recorder_status,
    transport_status,
)
from .stays import check_stay_names, load_stays
from .vibration.fleet import AnalysisWorker, FleetHealth

INPUT_TYPES = {"Float64": Float64, "Float32": Float32}
STOP_POLL = 0.1  # s: how soon the node sees SIGINT/SIGTERM
#: Longest wait [s] of a fleet message for one window's analysis (see _catch_up).
CATCH_UP_TIMEOUT = 5.0
# The input transport counters. Sequence gaps count every sample a publisher sent that
# never reached the monitor (dropped on the way or by the input queue when full); the
# middleware's own loss reports overlap them and are shown for diagnosis only.
RECEIVED_SPEED, RECEIVED_DIRECTION = "received speed messages", "received direction messages"
LOST_GAPS = "lost (sequence gaps)"
LOST_REPORTED = "lost as reported by the middleware"
WRONG_TYPE = "publishers of another type"  # now, from the ROS graph
TRANSPORT_COUNTERS = (RECEIVED_SPEED, RECEIVED_DIRECTION, LOST_GAPS, LOST_REPORTED,
                      "incompatible QoS", WRONG_TYPE)
# Parameters rclpy declares itself, or that are not ours to check.
_FOREIGN_PARAMETERS = ("use_sim_time", "start_type_description_service")


def _whole_numbers_as_reals(changed: list[RosParameter]) -> list[RosParameter]:
    """A whole number set for a real-valued parameter of ours, as that real (dynamic typing
    lets it through; stored as an integer, `ros2 param get` would then say Integer)."""
    out = []
    for item in changed:
        spec = parameters.BY_NAME.get(item.name)
        if spec is not None and spec.kind is float and type(item.value) is int:
            item = RosParameter(item.name, RosParameter.Type.DOUBLE, float(item.value))
        out.append(item)
    return out


def _descriptor(name: str, spec: Parameter) -> ParameterDescriptor:
    """The ROS descriptor of a schema entry (dynamic typing: our schema checks types, so a
    whole number is accepted for a real-valued parameter)."""
    text = spec.description
    if spec.unit:
        text += f" [{spec.unit}]"
    if spec.choices:
        text += f" (one of: {', '.join(spec.choices)})"
    descriptor = ParameterDescriptor(name=name, description=text, read_only=spec.read_only,
                                     dynamic_typing=True)
    if spec.kind is float and spec.low is not None:
        descriptor.floating_point_range = [
            FloatingPointRange(from_value=spec.low, to_value=spec.high, step=0.0)]
    elif spec.kind is int and spec.low is not None:
        descriptor.integer_range = [
            IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)]
    return descriptor


class GallopMonitorNode(Node):
    """The gallop_monitor node (see the module docstring).

    Raises:
        UserError: at start, for invalid parameters or model files (one line each).
    """

    # The clock going backwards (a /clock source restarted or looped, a stepped system
    # clock): counted where the node reads the time, shown on its clock status.
    _clock_high = -1  # the last time read [ns]
    _clock_jumps = 0
    _clock_jump_ns = 0  # size of the last jump back [ns]
    _clock_jump_at = -math.inf  # when it was seen [s, monotonic]

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._check_overrides()
        values = {spec.name: self._declare(spec.name, spec) for spec in parameters.SCHEMA}
        # Checked before their parameters are declared: a repeated name would be
        # declared twice, an invalid token would make an invalid parameter name.
        # A stay's accelerometer parameters are declared only if the params give one of
        # them: declaring a dozen unused parameters for each of 1000 stays costs about
        # 0.8 s of start-up (rclpy, ~60 us each). The others take their defaults.
        with_sensors = self._stays_with_sensors()
        stays_values = {
            stay: {spec.name: self._declare(f"stays.{stay}.{spec.name}", spec)
                   if stay in with_sensors or kind_of_key(spec.name) is None
                   else spec.coerce(spec.default)
                   for spec in parameters.STAY_SCHEMA}
            for stay in check_stay_names(values["stay_names"])}
        for stay, stay_values in stays_values.items():
            found = parameters.stay_problems(stay, stay_values)
            if found:
                raise ParameterError("; ".join(found))
        self._params = NodeParameters(parameters.check(values), stays_values)
        stays = load_stays(self._params, log=self.get_logger().info)
        self._health = FleetHealth(stays, self._params)
        self._profiles = stay_profiles(stays)
        self._bearings = stay_bearings(stays)
        settings = MonitorSettings.from_parameters(self._params.values, self._profiles,
                                                   self._bearings)
        p = self._params.values
        label = self.get_fully_qualified_name() if p["diagnostics_use_fqn"] else self.get_name()
        self._input_type = f"std_msgs/msg/{p['input_type']}"
        self._label = label
        self._sim_time = bool(self.get_parameter("use_sim_time").value)
        self._recorder = None
        self._record_failure: str | None = None
        if p["record_path"]:
            self._start_recording(p, stays)
        self.outputs = NodeOutputs(self, stays, self._health, self._recorder)
        self.session = MonitorSession(WindMonitor(stays, settings), self.outputs, label,
                                      p["hardware_id"], p["output_rate"], self._health)
        self._create_inputs(p)
        self._start_health(p)
        self.add_pre_set_parameters_callback(_whole_numbers_as_reals)
        self.add_on_set_parameters_callback(self._validate_change)
        self.add_post_set_parameters_callback(self._apply_change)
        self.create_timer(p["diagnostics_period"], self._on_timer)
        # The node's own statuses run on the steady clock: under sim time without /clock
        # the ROS-time timer above never fires, and the node must not go dark silently.
        self._clock_seen = (time.monotonic(), self._now_ns())
        self.create_timer(p["diagnostics_period"], self._on_steady_timer,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.session.start(self._now_ns())
        names = ", ".join(s.name for s in stays[:5]) + (", ..." if len(stays) > 5 else "")
        self.get_logger().info(f"monitoring {len(stays)} stay(s) ({names}) from "
                               f"{self._speed_topic} and {self._direction_topic}"
                               + (f", {len(self._health.stays)} with an accelerometer"
                                  if self._health else ""))

    def _start_recording(self, p: dict, stays) -> None:
        """Open the recording; if it cannot be opened, monitor without it (and say so)."""
        # Imported here: without recording the node needs no MCAP library.
        try:
            import mcap.writer  # noqa: F401

            from .recording import OutputRecorder
        except ImportError as exc:
            raise UserError(f"record_path needs the MCAP library ({exc}): pip install "
                            "mcap, or rosdep key mcap-ros2-support") from None
        try:
            # Under sim time the clock reads 0 until /clock arrives: nothing is recorded at
            # time 0 (the recorder keeps the latest alert for the first valid time). An
            # existing file is never replaced; a write failure stops only the recording.
            self._recorder = OutputRecorder(p["record_path"], self.get_namespace(),
                                            p["record_flush_interval"],
                                            wait_for_clock=self._sim_time, keep_going=True,
                                            keep_existing=True)
        except BagError as exc:
            self._record_failure = str(exc)
            self.get_logger().error(printable(f"not recording: {exc}; monitoring goes on"))
            return
        # use_sim_time tells a replay how the node resolved a speed waiting for its
        # direction (pairing.py): on the wall clock at once, under sim time when the clock
        # moved on.
        self._recorder.describe(stays, {"node": self.get_fully_qualified_name(),
                                        "use_sim_time": repr(self._sim_time)} | {
            k: repr(v) for k, v in self._params.values.items()})
        self.create_timer(p["record_flush_interval"] / 2.0, self._recorder.flush_if_due)
        self.get_logger().info(printable(f"recording inputs and outputs to "
                                         f"{self._recorder.path}"))

    @property
    def monitor(self) -> WindMonitor:
        """The wind monitor of this node."""
        return self.session.monitor

    # -- parameters ---------------------------------------------------------

    def _check_overrides(self) -> None:
        """Refuse a params file naming a parameter this node does not have (a typo must
        not be silently ignored). rclpy keeps the overrides privately; without them
        there is nothing to check."""
        overrides = getattr(self, "_parameter_overrides", {})
        known = [p.name for p in parameters.SCHEMA]
        for name in overrides:
            if name in _FOREIGN_PARAMETERS or name.startswith("qos_overrides."):
                continue
            try:
                parameters.parameter(name)
            except ParameterError:
                close = difflib.get_close_matches(name, known, n=1)
                hint = f" (did you mean {close[0]}?)" if close else ""
                raise ParameterError(f"unknown parameter {name}{hint}") from None

    def _stays_with_sensors(self) -> set[str]:
        """Stays whose params give any key of a sensor (``stays.<stay>.accelerometer...``,
        any kind of :data:`sensors.kinds.KINDS`)."""
        found = set()
        for name in self._parameter_overrides:
            if name.startswith(parameters.STAY_PREFIX):
                stay, key = parameters.split_stay_name(name)
                if kind_of_key(key) is not None:
                    found.add(stay)
        return found

    def _declare(self, name: str, spec: Parameter):
        """Declare ``name`` and return its value, checked by the schema.

        The value given at start (the override, else the default) is checked before the
        parameter is declared with its full descriptor, ranges included for ``ros2 param
        describe``: the schema, not rclpy, words a refusal with the user's own value, and
        each parameter is declared once (a fleet of stays has thousands).
        """
        override = self._parameter_overrides.get(name)
        if override is not None and spec.kind is float and type(override.value) is int:
            # window:=5 means 5.0 s: stored as the real it is (`ros2 param get` says Double)
            override = self._parameter_overrides[name] = RosParameter(
                name, RosParameter.Type.DOUBLE, float(override.value))
        value = spec.default if override is None else override.value
        problem = spec.problem(value, name)
        if problem:
            raise ParameterError(problem)
        self.declare_parameter(name, spec.default, _descriptor(name, spec))
        return spec.coerce(value)

    def _validate_change(self, changed) -> SetParametersResult:
        for item in changed:
            if (item.name == "use_sim_time" and item.value is True and not self._sim_time
                    and self.count_publishers("/clock") == 0):
                # Accepted, the ROS clock would stop at 0 and every sample be rejected.
                return SetParametersResult(successful=False, reason=(
                    "use_sim_time:=true refused: nothing publishes /clock (start the clock "
                    "source first, e.g. `cable-gallop play --clock`)"))
        ours = {p.name: p.value for p in changed if p.name in parameters.BY_NAME}
        if not ours:
            return SetParametersResult(successful=True)
        try:
            MonitorSettings.from_parameters(self._params.with_values(ours).values,
                                            self._profiles, self._bearings)
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_change(self, changed) -> None:
        for item in changed:
            if item.name == "use_sim_time" and isinstance(item.value, bool):
                self._sim_time = item.value
                self._clock_seen = (time.monotonic(), self._now_ns())
        ours = {p.name: p.value for p in changed if p.name in parameters.BY_NAME}
        if not ours:
            return
        self._params = self._params.with_values(ours)
        self.monitor.reconfigure(MonitorSettings.from_parameters(
            self._params.values, self._profiles, self._bearings))
        self.get_logger().info(f"parameters changed: {', '.join(sorted(ours))}")

    # -- topics -------------------------------------------------------------

    def _create_inputs(self, p: dict) -> None:
        # Sensor-data QoS (best effort, volatile) with a deeper history than its default
        # of 5: the executor takes messages in batches, and 5 drops samples at a few
        # hundred Hz. Raw (CDR) messages: decoded here, recorded as received.
        qos = QoSProfile(depth=p["input_queue_depth"],
                         reliability=qos_profile_sensor_data.reliability,
                         durability=qos_profile_sensor_data.durability,
                         history=qos_profile_sensor_data.history)
        msg_type = INPUT_TYPES[p["input_type"]]
        # Inputs keep their QoS-event handlers: a sensor publishing with incompatible QoS
        # or type, or samples lost by the middleware, are integration faults to count.
        self._transport = dict.fromkeys(TRANSPORT_COUNTERS, 0)
        self._last_loss_ns = None
        self._sequence: dict[str, int] = {}
        self._input_publishers = {"speed": 0, "direction": 0}
        self._wrong_types: set[tuple[str, str, str, str]] = set()

        def events(role: str) -> SubscriptionEventCallbacks:
            return SubscriptionEventCallbacks(
                incompatible_qos=self._incompatible_input_qos,
                message_lost=self._input_lost,
                matched=lambda event: self._input_matched(role, event),
                use_default_callbacks=False)

        try:
            self._speed_sub = self.create_subscription(
                msg_type, p["speed_topic"], self._on_speed, qos,
                event_callbacks=events("speed"), raw=True)
            self._direction_sub = self.create_subscription(
                msg_type, p["direction_topic"], self._on_direction, qos,
                event_callbacks=events("direction"), raw=True)
        except (InvalidTopicNameException, ValueError) as exc:
            raise ParameterError(f"speed_topic or direction_topic is not a valid topic name: "
                                 f"{str(exc).splitlines()[0]}") from None
        self._speed_topic = self._speed_sub.topic_name
        self._direction_topic = self._direction_sub.topic_name

    def _incompatible_input_qos(self, event) -> None:
        self._transport["incompatible QoS"] += event.total_count_change
        self.get_logger().warning(
            "a wind publisher offers QoS incompatible with the monitor's best-effort inputs "
            f"(policy {event.last_policy_kind}); its messages are not received")

    def _check_input_types(self) -> None:
        """Count the wind publishers of another type than input_type, from the ROS graph
        (not every middleware reports an incompatible-type event); warn once for each."""
        wrong = set()
        for topic in (self._speed_topic, self._direction_topic):
            for info in self.get_publishers_info_by_topic(topic):
                if info.topic_type != self._input_type:
                    wrong.add((topic, info.node_namespace, info.node_name, info.topic_type))
        for topic, namespace, name, kind in sorted(wrong - self._wrong_types):
            self.get_logger().warning(
                f"{namespace.rstrip('/')}/{name} publishes {kind} on {topic}: another message "
                f"type than input_type {self._input_type}; its messages are not received")
        self._wrong_types = wrong
        self._transport[WRONG_TYPE] = len(wrong)

    def _input_matched(self, role: str, event) -> None:
        self._publishers_now(role, event.current_count)

    def _publishers_now(self, key: str, count: int) -> None:
        # Sequence numbers are per publisher and messages do not say whose they are:
        # gaps are counted only while one publisher feeds the topic.
        if count != self._input_publishers.get(key, 0):
            self._input_publishers[key] = count
            self._sequence.pop(key, None)

    def _poll_sensor_publishers(self) -> None:
        """The publisher count of each sensor input, from the graph (what the wind
        inputs learn from their matched events). A publisher restarted between two polls
        is caught by its sequence numbers starting again (:meth:`_sequence_gap`)."""
        for entry, subscription in self._sensor_subscriptions:
            self._publishers_now(entry.key, subscription.get_publisher_count())

    def _input_lost(self, event) -> None:
        self._transport[LOST_REPORTED] += event.total_count_change
        self._last_loss_ns = time.monotonic_ns()

    def destroy_node(self) -> None:
        if getattr(self, "_worker", None) is not None:  # what the sensors sent until now
            self._intake.finish()
            for _ in self._sensor_intake():
                pass
        self._stop_health()
        if getattr(self, "_sensor_node", None) is not None:
            self._sensor_node.destroy_node()
            self._sensor_node = None
        self.session.flush()  # a speed still waiting for its direction, as a replay ends
        self.outputs.work.finish()
        if self._recorder is not None:
            self._recorder.close()
        super().destroy_node()

    # -- sensors (accelerometers, load cells) -------------------------------

    def _start_health(self, p: dict) -> None:
        """The sensors' subscriptions (raw CDR: decoded here by their kind, recorded as
        received) and the analysis worker with its bounded queue."""
        self._sensor_subscriptions = []
        self._sensor_topics: dict[str, str] = {}
        self._worker = None
        if not self._health:
            return
        qos = QoSProfile(depth=p["input_queue_depth"],
                         reliability=qos_profile_sensor_data.reliability,
                         durability=qos_profile_sensor_data.durability,
                         history=qos_profile_sensor_data.history)
        # The sensor inputs are taken from their queues by the node itself, all together
        # every sensor_poll_period (:meth:`_take_sensor_messages`): hundreds of them in
        # the executor's wait set would cost every executor turn a visit to each, and a
        # turn per message. So they belong to a second node that no executor spins
        # (<name>_sensors in the graph), on the topic names this node resolves (its
        # namespace and remappings). They have no QoS-event handlers and need none: a
        # best-effort, volatile subscription is compatible with every publisher; lost
        # samples are counted from the sequence numbers (:meth:`_sequence_gap`), with the
        # publisher count polled on the steady timer (:meth:`_poll_sensor_publishers`).
        self._sensor_node = Node(
            f"{self.get_name()}_sensors", namespace=self.get_namespace(),
            context=self.context, use_global_arguments=False, enable_rosout=False,
            start_parameter_services=False, parameter_overrides=[
                RosParameter("start_type_description_service", value=False)])
        for entry in self._health.inputs:
            self._transport.setdefault(entry.kind.received, 0)
            kind = message_class(entry.kind.message_type)
            try:
                subscription = self._sensor_node.create_subscription(
                    kind, self.resolve_topic_name(entry.topic), _never_called, qos,
                    raw=True, event_callbacks=SubscriptionEventCallbacks(
                        use_default_callbacks=False))
            except (InvalidTopicNameException, ValueError, RuntimeError) as exc:
                reason = str(exc).splitlines()[0].split(", at ")[0]
                raise ParameterError(f"stays.{entry.name}.{entry.sensor}.topic = "
                                     f"{entry.topic!r} is not a valid topic name: "
                                     f"{reason}") from None
            self._sensor_subscriptions.append((entry, subscription))
            self._sensor_topics[entry.key] = subscription.topic_name
        self._intake = SlicedWork(self, INTAKE_SLICE_SECONDS)  # the intake's turn alone
        self.create_timer(p["sensor_poll_period"], self._take_sensor_messages,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        # Windows go to one worker thread, in the order they were cut; results come back
        # through a guard condition: published, recorded and levelled on the executor
        # thread, like everything else.
        self._done_guard = self.create_guard_condition(self._publish_done)
        self._worker = AnalysisWorker(self._health, p["health_queue_depth"],
                                      self._done_guard.trigger)
        # Per window submitted and not yet applied, by (sensor key, log time of the sample
        # that cut it): [from when the fleet message shows its damping reserve [ns] (None:
        # its stay has no design speed, or it was waited for in vain), its place in the
        # recording (None: not recording)].
        self._in_flight: dict[tuple[str, int], list] = {}
        self._health.catch_up = self._catch_up

    def _catch_up(self, t_ns: int) -> None:
        """Before a fleet message at ``t_ns``: apply every window whose reserve it must show
        (:meth:`FleetHealth.fleet_column`), waiting for the worker if its analysis lags a
        whole step behind, so that the node's rows are a replay's. A wait that lasts
        ``CATCH_UP_TIMEOUT`` gives up on the windows due: they are late (counted when they
        are applied) and not waited for again."""
        while self._worker is not None and any(
                item[0] is not None and item[0] <= t_ns for item in self._in_flight.values()):
            if not self._worker.wait_result(CATCH_UP_TIMEOUT):
                for item in self._in_flight.values():
                    if item[0] is not None and item[0] <= t_ns:
                        item[0] = None
                return
            self._publish_done()

    def _stop_health(self) -> None:
        worker = getattr(self, "_worker", None)
        if worker is not None:
            worker.stop()
            # The window in analysis when the node stops is published and recorded: its
            # samples are in the recording, and a replay of it analyses that window too.
            self._publish_done()
            for _, slot in self._in_flight.values():  # dropped unanalysed by the stop
                if self._recorder is not None:
                    self._recorder.close_slot(slot)
            self._in_flight.clear()
        self._worker = None

    def _publish_done(self) -> None:
        """Analysed windows, on the executor thread: health values, levels, alerts."""
        failures = []
        for entry, result, t_ns, failure in self._worker.take() if self._worker else ():
            _, slot = self._in_flight.pop((entry.key, t_ns), (None, None))
            if result is None:
                failures.append(f"stay {entry.name}: window analysis failed: {failure}")
                if self._recorder is not None:
                    self._recorder.close_slot(slot)
                continue
            with (contextlib.nullcontext() if self._recorder is None
                  else self._recorder.filling(slot)):  # recorded at the window's place
                self.session.finish(entry, result, t_ns)
        if failures:
            self.get_logger().error("\n".join(failures))

    def _take_sensor_messages(self) -> None:
        """Every sensor_poll_period: the messages queued on the sensor inputs, taken in
        slices between the other callbacks (a wind input waits one slice at most). A
        turn still running when the next is due is not doubled."""
        if not self._intake.pending:
            self._intake.queue(self._sensor_intake())

    def _sensor_intake(self) -> Iterator[None]:
        """Each sensor input's queue in turn, a message per step, until empty."""
        for entry, subscription in self._sensor_subscriptions:
            key, kind = entry.key, subscription.msg_type
            with subscription.handle:
                take = subscription.handle.take_message
                while (taken := take(kind, True)):
                    self._handle_sensor(entry, key, taken[0], taken[1], subscription)
                    yield

    def _handle_sensor(self, entry, key: str, data: bytes, info: dict, subscription) -> None:
        """One message of the sensor ``entry`` (its key ``<stay>/<sensor>``)."""
        entry.lost += self._sequence_gap(key, info, subscription)
        kind = entry.kind
        self._transport[kind.received] += 1
        t_ns = self._now_ns()
        if self._sim_time and t_ns <= 0:
            entry.no_clock += 1  # no time to log it at: /clock missing
            return
        # A waiting speed joins the wind history first, and is recorded before this
        # later input (the recording stays in log-time order).
        self.session.resolve(t_ns)
        if self._recorder is not None:
            self._recorder.record_input(self._sensor_topics[key], kind.message_type,
                                        data, t_ns)
        try:
            sample = kind.decode(data)
        except BagError:
            entry.malformed += 1
            return
        job = self.session.feed(entry, sample)
        if job is not None:
            if self._worker.submit(entry, job, t_ns):  # a full queue drops it, counted
                slot = None if self._recorder is None else self._recorder.reserve_window(t_ns)
                self._in_flight[(key, t_ns)] = [self._health.fleet_due(entry, t_ns), slot]

    # -- inputs -------------------------------------------------------------

    def _now_ns(self) -> int:
        # Off sim time the node's ROS clock is the system clock: read directly, without
        # the Time object rclpy makes (a sixth of the cost of an accelerometer sample).
        now = self.get_clock().now().nanoseconds if self._sim_time else time.time_ns()
        if now < self._clock_high:
            self._clock_jumps += 1
            self._clock_jump_ns = self._clock_high - now
            self._clock_jump_at = time.monotonic()
            self.get_logger().warning(f"the clock jumped back by "
                                      f"{self._clock_jump_ns / 1e9:.3f} s")
        self._clock_high = now
        return now

    def _decode(self, topic: str, data: bytes, t_ns: int) -> float | None:
        if self._sim_time and t_ns <= 0:
            self.monitor.reject(t_ns, "no_clock")  # no time to judge it at: /clock missing
            return None
        if self._recorder is not None:
            self._recorder.record_input(topic, self._input_type, data, t_ns)
        try:
            return decode_scalar(data, self._input_type)
        except BagError:
            self.monitor.reject(t_ns, "malformed")
            return None

    def _count_gap(self, role: str, info: dict) -> None:
        """A wind input's samples lost before the monitor (:meth:`_sequence_gap`)."""
        subscription = self._speed_sub if role == "speed" else self._direction_sub
        lost = self._sequence_gap(role, info, subscription)
        if lost:
            self._transport[LOST_GAPS] += lost

    def _sequence_gap(self, key: str, info: dict, subscription) -> int:
        """Messages lost between the publisher of input ``key`` and the node (on the way,
        or dropped by the full input queue, the node's shedding under load), from the
        publisher's sequence numbers. Counted while the topic has one publisher; a number
        that does not rise (a restarted publisher) starts afresh rather than guessing."""
        number = info.get("publication_sequence_number")
        if number is None:
            return 0
        if self._input_publishers.get(key, 0) == 0:  # data came before the matched event
            self._input_publishers[key] = subscription.get_publisher_count()
        if self._input_publishers[key] != 1:
            return 0
        last = self._sequence.get(key)
        self._sequence[key] = number
        if last is not None and number > last + 1:
            self._last_loss_ns = time.monotonic_ns()
            return number - last - 1
        return 0

    def _handle(self, topic: str, data: bytes, info: dict) -> None:
        role = "speed" if topic == self._speed_topic else "direction"
        self._count_gap(role, info)
        self._transport[RECEIVED_SPEED if role == "speed" else RECEIVED_DIRECTION] += 1
        t_ns = self._now_ns()
        # A speed waiting for the direction of its time is resolved by this later input
        # (pairing.py) before the input is recorded: its update, stamped with the speed's
        # time, comes first in the recording, which stays in log-time order.
        self.session.resolve(t_ns)
        value = self._decode(topic, data, t_ns)
        if value is None:
            return
        if role == "speed":
            self.session.on_speed(t_ns, value)
        else:
            self.session.on_direction(t_ns, value)

    def _take_backlog(self, topic: str, subscription, batch: list) -> None:
        with subscription.handle:
            while (taken := subscription.handle.take_message(subscription.msg_type, True)):
                batch.append((taken[1].get("received_timestamp") or 0, topic, *taken))

    def _on_message(self, topic: str, data: bytes, info: dict) -> None:
        """Handle a wind message and everything already queued on both inputs, in the
        order the middleware received them.

        Under load the executor pays its wait-set cost once per message; taking the
        backlog in one go saves those iterations, and sorting it by receive time keeps a
        speed paired with the direction that arrived before it (the recording keeps the
        order the monitor saw, so replays stay exact).
        """
        batch = [(info.get("received_timestamp") or 0, topic, data, info)]
        self._take_backlog(self._speed_topic, self._speed_sub, batch)
        self._take_backlog(self._direction_topic, self._direction_sub, batch)
        batch.sort(key=lambda item: item[0])  # stable: equal times keep their order
        for _, name, payload, message_info in batch:
            self._handle(name, payload, message_info)
        # A speed waiting for the direction of its time: on the wall clock no later message
        # can have its stamp once the clock has moved on (under sim time it may).
        self.session.resolve(self._now_ns())

    def _on_speed(self, data: bytes, info) -> None:
        self._on_message(self._speed_topic, data, info)

    def _on_direction(self, data: bytes, info) -> None:
        self._on_message(self._direction_topic, data, info)

    def _on_timer(self) -> None:
        self.session.tick(self._now_ns())

    def _on_steady_timer(self) -> None:
        """The node's own statuses (transport, recorder, clock), on the steady clock."""
        self._check_input_types()
        self._poll_sensor_publishers()
        statuses = [transport_status(
            self._label, self.session.hardware_id, self._transport,
            self._last_loss_ns is not None
            and time.monotonic_ns() - self._last_loss_ns < self.monitor.settings.stale_timeout
            * 1e9)]
        if self._recorder is not None or self._record_failure is not None:
            failure = self._record_failure or self._recorder.failure
            if failure is not None and self._record_failure is None:
                self._record_failure = failure
                self.get_logger().error(f"{failure}: recording stopped, monitoring goes on")
            path = str(self._recorder.path if self._recorder is not None
                       else self._params.values["record_path"])
            statuses.append(recorder_status(self._label, path, self._record_failure))
        if self._sim_time or self._clock_jumps:
            now = self._now_ns()
            wall, last = self._clock_seen
            if now != last:
                self._clock_seen = (time.monotonic(), now)
                stalled = None
            else:
                stalled = time.monotonic() - wall
                if stalled < self.monitor.settings.stale_timeout or not self._sim_time:
                    stalled = None
                else:
                    self.get_logger().warning(
                        f"use_sim_time is true but /clock has not advanced for "
                        f"{stalled:.0f} s", throttle_duration_sec=30.0)
            statuses.append(clock_status(
                self._label, stalled,
                self.monitor.stats.rejected["no_clock"], self._clock_jumps,
                self._clock_jump_ns / 1e9, time.monotonic() - self._clock_jump_at
                < self.monitor.settings.stale_timeout))
        self.outputs.diagnostics.publish(encode_diagnostic_array(self._now_ns(), statuses))


def _never_called(_message) -> None:
    """The callback of a sensor subscription: its node is never spun, the monitor takes
    the messages (:meth:`GallopMonitorNode._take_sensor_messages`)."""


USAGE = f"""\
usage: {NODE_NAME} [-h] --ros-args --params-file PARAMS.yaml [-p NAME:=VALUE ...] [-r __ns:=/NS]

The cable_gallop_ros monitor node: reads anemometer wind speed and direction topics and
publishes each stay's margin [m/s], utilization, level and damping ratio, the fleet message,
alerts and /diagnostics. The parameters come from a params file (config/monitor.yaml is an
example): stay_names and, per stay, stays.<stay>.model_file or stays.<stay>.cable_file are
required. Exit status 0 after SIGINT or SIGTERM, 2 for a user error.
Parameters and topics: doc/node.md; a pip install has no `ros2 run`: run {NODE_NAME} itself.
"""


def _usage_request(argv: list[str]) -> bool | None:
    """True for -h/--help before any --ros-args, False for no arguments at all (nothing
    can configure the node then), None otherwise."""
    ours = argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    if any(a in ("-h", "--help") for a in ours):
        return True
    return False if len(argv) <= 1 else None


def main(args: list[str] | None = None) -> int:
    """Entry point of ``gallop_monitor`` (``ros2 run cable_gallop_ros gallop_monitor``).

    Exit status 0 after SIGINT or SIGTERM (the recording closed) and for ``--help``, 2 for
    a user error (one line on stderr) and for no arguments at all (the usage on stderr).
    """
    argv = sys.argv if args is None else args
    wanted = _usage_request(list(argv))
    if wanted is not None:
        print(USAGE, end="", file=sys.stdout if wanted else sys.stderr)
        return 0 if wanted else 2
    node = None
    try:
        with ros_process(argv) as stop:
            node = GallopMonitorNode()
            # What start-up built (models, tables, publishers) lives as long as the node:
            # kept out of the collector's scans, which would otherwise walk it all the time.
            gc.freeze()
            executor = SingleThreadedExecutor()
            executor.add_node(node)
            try:
                while not stop():
                    executor.spin_once(timeout_sec=STOP_POLL)
            except ExternalShutdownException:
                pass  # the context was shut down from elsewhere: end as after a signal
            node.get_logger().info(f"stopping ({stop.signal_name or 'shutdown'})")
            node.destroy_node()
            node = None
    except UserError as exc:
        print(printable(f"{NODE_NAME}: error: {exc}"), file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
    return 0


if __name__ == "__main__":
    sys.exit(main())
