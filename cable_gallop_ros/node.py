"""gallop_monitor: the ROS 2 node around :class:`monitor.WindMonitor`.

Subscribes to wind speed and direction (std_msgs Float64 or Float32, sensor-data
QoS) and publishes, per stay under the node's namespace:

    <stay>/margin, utilization, critical_speed, least_margin, alpha, beta,
    damping_ratio                         std_msgs/Float64 (SI; angles in rad)
    /diagnostics                          diagnostic_msgs/DiagnosticArray
    alerts                                std_msgs/String (JSON), reliable + transient local

All decisions are made in the monitor; this module only adapts messages,
parameters and timers. See the README for topics, parameters and levels.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

from .bag import BagError, BagWriter, encode_float64
from .margin import MarginEvaluator
from .model_file import ModelFileError, load_model
from .monitor import (
    REJECT_REASONS,
    Level,
    LevelChange,
    MonitorSettings,
    StaySpec,
    Update,
    WindMonitor,
    published_values,
    reference_speed_factor,
)

NODE_NAME = "gallop_monitor"
OUTPUT_TOPICS = (
    "margin",
    "utilization",
    "critical_speed",
    "least_margin",
    "alpha",
    "beta",
    "damping_ratio",
)


@dataclass(frozen=True)
class ParameterSpec:
    """A node parameter: default, description, and range for numbers."""

    default: object
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False


# Parameters that map one-to-one onto MonitorSettings fields.
SETTINGS_PARAMETERS = {
    "direction_units": ParameterSpec("deg", "units of the direction topic", choices=("deg", "rad")),
    "direction_convention": ParameterSpec(
        "from", "'from': meteorological (wind blowing from); 'to': where the air goes",
        choices=("from", "to")),
    "heading_offset_deg": ParameterSpec(0.0, "added to every direction reading [deg]",
                                        -360.0, 360.0),
    "max_skew": ParameterSpec(0.5, "largest age of the direction paired with a speed [s]",
                              0.001, 60.0),
    "window": ParameterSpec(10.0, "averaging window [s]; 0 = latest pair only", 0.0, 3600.0),
    "spread_factor": ParameterSpec(1.0, "direction spread = mean +/- factor * circular std",
                                   0.0, 5.0),
    "level_source": ParameterSpec("least", "utilisation driving the levels: 'least' over the "
                                  "direction spread or 'mean' direction",
                                  choices=("least", "mean")),
    "warn_utilization": ParameterSpec(0.8, "WARN at or above this V/V_cr", 0.01, 0.99),
    "hysteresis": ParameterSpec(0.05, "V/V_cr band below a threshold before a level falls",
                                0.0, 0.5),
    "stale_timeout": ParameterSpec(5.0, "STALE after this long without valid wind [s]",
                                   0.01, 3600.0),
    "max_input_rate": ParameterSpec(200.0, "largest sustained rate of one sensor [Hz]; "
                                    "bursts of half a second pass, the excess is dropped",
                                    0.1, 10000.0),
    "speed_limit": ParameterSpec(100.0, "readings above this are rejected [m/s]", 1.0, 200.0),
    "not_assessed_level": ParameterSpec("WARN", "diagnostic level shown when not assessed",
                                        choices=("OK", "WARN")),
}
# Parameters of the speed conversion (-> MonitorSettings.speed_factor).
CONVERSION_PARAMETERS = {
    "speed_conversion": ParameterSpec(
        "factor", "'factor': V = speed_factor * reading; 'profile': V = reading / c_m(height)",
        choices=("factor", "profile")),
    "speed_factor": ParameterSpec(1.0, "V / anemometer reading when speed_conversion=factor",
                                  0.01, 10.0),
    "anemometer_height": ParameterSpec(10.0, "anemometer height above ground [m]", 0.5, 1000.0),
    "terrain_category": ParameterSpec("II", "terrain category of the wind code",
                                      choices=("0", "I", "II", "III", "IV", "V")),
    "wind_code": ParameterSpec("NTC2018", "wind profile code", choices=("NTC2018", "EN1991")),
}
OTHER_PARAMETERS = {
    "stay_names": ParameterSpec([""], "names of the monitored stays", read_only=True),
    "speed_topic": ParameterSpec("wind/speed", "wind speed topic [m/s]", read_only=True),
    "direction_topic": ParameterSpec("wind/direction", "wind direction topic", read_only=True),
    "input_type": ParameterSpec("Float64", "message type of both inputs",
                                choices=("Float64", "Float32"), read_only=True),
    "input_queue_depth": ParameterSpec(50, "history depth of the input subscriptions",
                                       1, 10000, read_only=True),
    "record_path": ParameterSpec("", "MCAP file to record inputs and outputs to; '' = off",
                                 read_only=True),
    "record_flush_interval": ParameterSpec(1.0, "longest time recorded data wait in memory "
                                           "before reaching the disk [s]", 0.05, 60.0,
                                           read_only=True),
    "diagnostics_period": ParameterSpec(1.0, "period of /diagnostics [s]", 0.05, 60.0,
                                        read_only=True),
    "hardware_id": ParameterSpec("anemometer", "hardware_id of the anemometer status",
                                 read_only=True),
}
STAY_PARAMETERS = {
    "model_file": ParameterSpec("", "model file from `cable-gallop precompute`", read_only=True),
    "chord_bearing_deg": ParameterSpec(-1.0, "plan bearing of the chord from its first to its "
                                       "second end [deg]; -1 = the model file's", -1.0, 360.0,
                                       read_only=True),
    "lower_end": ParameterSpec("first", "which end of the chord is the lower anchorage",
                               choices=("first", "second"), read_only=True),
}


class StartupError(RuntimeError):
    """The node cannot start: bad parameters or model files."""


def settings_from_values(values: dict) -> MonitorSettings:
    """MonitorSettings from parameter values (names as in SETTINGS/CONVERSION_PARAMETERS).

    Raises:
        ValueError: with every problem, parameter names included.
    """
    kwargs = {k: values[k] for k in SETTINGS_PARAMETERS}
    if values["speed_conversion"] == "profile":
        kwargs["speed_factor"] = reference_speed_factor(
            values["anemometer_height"], values["terrain_category"], values["wind_code"]
        )
    else:
        kwargs["speed_factor"] = values["speed_factor"]
    return MonitorSettings(**kwargs)


def load_stays(names: list[str], stay_values: dict[str, dict]) -> list[StaySpec]:
    """Load each stay's model file and orientation.

    Raises:
        StartupError: no stays, a missing or invalid model file.
    """
    names = [n for n in names if n]
    if not names:
        raise StartupError("parameter stay_names is empty: name at least one stay")
    evaluators: dict[str, MarginEvaluator] = {}
    stays = []
    for name in names:
        values = stay_values[name]
        path = values["model_file"]
        if not path:
            raise StartupError(f"parameter stays.{name}.model_file is not set")
        resolved = str(Path(path).expanduser().resolve())
        if resolved not in evaluators:
            try:
                evaluators[resolved] = MarginEvaluator(load_model(resolved))
            except ModelFileError as exc:
                raise StartupError(f"stay {name}: {exc}") from None
        evaluator = evaluators[resolved]
        bearing = values["chord_bearing_deg"]
        if bearing >= 0.0:
            flip = 180.0 if values["lower_end"] == "second" else 0.0
            evaluator = evaluator.oriented(math.radians((bearing + flip) % 360.0))
        stays.append(StaySpec(name, evaluator))
    return stays


def load_parameters_file(path: str | Path) -> dict:
    """Parameter values of a ros__parameters YAML for this node, defaults filled in.

    Used by the offline replay to run with exactly the node's parameters. Types are
    checked as rclpy would (a real-valued parameter needs 10.0, not 10).

    Raises:
        StartupError: unreadable file, no ros__parameters section, unknown or mistyped
            parameter.
    """
    import yaml

    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise StartupError(f"cannot read parameters file {path}: {exc}") from None
    sections = [v["ros__parameters"] for v in (data or {}).values()
                if isinstance(v, dict) and isinstance(v.get("ros__parameters"), dict)]
    if len(sections) != 1:
        raise StartupError(f"{path}: expected one node section with ros__parameters")
    flat: dict = {}

    def walk(prefix: str, node: dict) -> None:
        for key, value in node.items():
            name = f"{prefix}{key}"
            if isinstance(value, dict):
                walk(f"{name}.", value)
            else:
                flat[name] = value

    walk("", sections[0])
    known = {**SETTINGS_PARAMETERS, **CONVERSION_PARAMETERS, **OTHER_PARAMETERS}
    values = {name: spec.default for name, spec in known.items()}
    stays: dict[str, dict] = {}
    for name, value in flat.items():
        if name == "use_sim_time":
            continue
        if name.startswith("stays."):
            stay, _, key = name[len("stays."):].rpartition(".")
            spec = STAY_PARAMETERS.get(key)
            target = stays.setdefault(stay, {k: v.default for k, v in STAY_PARAMETERS.items()})
        else:
            spec, key, target = known.get(name), name, values
        if spec is None:
            raise StartupError(f"{path}: unknown parameter {name}")
        if type(value) is not type(spec.default) and not (
            isinstance(spec.default, list) and isinstance(value, list)
        ):
            raise StartupError(f"{path}: parameter {name} = {value!r} has the wrong type "
                               f"(expected {type(spec.default).__name__})")
        if spec.choices and value not in spec.choices:
            raise StartupError(f"{path}: parameter {name} = {value!r} is not one of "
                               f"{', '.join(spec.choices)}")
        target[key] = value
    values["stays"] = stays
    return values


def alert_json(changes: list[LevelChange], levels: dict[str, Level], input_level: Level) -> str:
    """The alerts message: the changes and the current level of every stay."""
    return json.dumps(
        {
            "changes": [
                {
                    "time": c.time_ns / 1e9,
                    "name": c.name,
                    "from": c.previous.name,
                    "to": c.level.name,
                    "reason": c.reason,
                }
                for c in changes
            ],
            "levels": {name: level.name for name, level in levels.items()},
            "anemometer": input_level.name,
        },
        separators=(",", ":"),
    )


def _fmt(value: float, digits: int = 3) -> str:
    return "nan" if math.isnan(value) else f"{value:.{digits}f}"


class _Recorder:
    """The node's MCAP recording: its inputs as received and its outputs as published.

    Inputs are stamped with the same node-clock time the monitor used, so an offline
    replay of the file reproduces the outputs exactly.
    """

    def __init__(self, path: str, flush_interval: float, input_type: str) -> None:
        try:
            self.writer = BagWriter(path, flush_interval=flush_interval)
        except BagError as exc:
            raise StartupError(str(exc)) from None
        self.input_type = input_type
        self._channels: dict[str, int] = {}

    def describe(self, stays: list[StaySpec], parameters: dict, node_name: str) -> None:
        """Metadata records: what produced the bag (models, coefficient sets, parameters)."""
        self.writer.metadata("cable_gallop_ros.parameters",
                             {"node": node_name} | {k: repr(v) for k, v in parameters.items()})
        for stay in stays:
            model = stay.evaluator.model
            self.writer.metadata(f"cable_gallop_ros.stay.{stay.name}", {
                "model_id": model.model_id,
                "cable": model.cable_name,
                "aero_set": model.aero.name,
                "chord_bearing_deg": repr(math.degrees(stay.evaluator.chord_bearing)),
                "input_digest": str(model.provenance.get("input_digest", "")),
                "software": str(model.provenance.get("software", "")),
            })

    def _channel(self, topic: str, type_name: str, qos: str) -> int:
        channel = self._channels.get(topic)
        if channel is None:
            channel = self._channels[topic] = self.writer.channel(topic, type_name, qos)
        return channel

    def record_input(self, topic: str, msg, t_ns: int) -> None:
        from rclpy.serialization import serialize_message

        channel = self._channel(topic, self.input_type, "sensor")
        self.writer.write(channel, t_ns, serialize_message(msg))

    def record_float(self, topic: str, value: float, t_ns: int) -> None:
        self.writer.write(self._channel(topic, "std_msgs/msg/Float64", "reliable"), t_ns,
                          encode_float64(value))

    def record_message(self, topic: str, type_name: str, qos: str, msg, t_ns: int) -> None:
        """Record ``msg``; its publish time is its header stamp where it has one."""
        from rclpy.serialization import serialize_message

        header = getattr(msg, "header", None)
        publish = None if header is None else (
            header.stamp.sec * 1_000_000_000 + header.stamp.nanosec)
        self.writer.write(self._channel(topic, type_name, qos), t_ns, serialize_message(msg),
                          publish_time_ns=publish)

    def flush_if_due(self) -> None:
        self.writer.flush_if_due()

    def close(self) -> None:
        self.writer.close()


# ---------------------------------------------------------------------------
# The rclpy shell (imports kept inside so the rest is usable without ROS)


def _make_node_class():
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rcl_interfaces.msg import (
        FloatingPointRange,
        IntegerRange,
        ParameterDescriptor,
        SetParametersResult,
    )
    from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
    from rclpy.node import Node
    from rclpy.qos import (
        DurabilityPolicy,
        QoSProfile,
        ReliabilityPolicy,
        qos_profile_sensor_data,
    )
    from std_msgs.msg import Float32, Float64, String

    def descriptor(name: str, spec: ParameterSpec) -> ParameterDescriptor:
        text = spec.description
        if spec.choices:
            text += f" (one of: {', '.join(spec.choices)})"
        d = ParameterDescriptor(name=name, description=text, read_only=spec.read_only)
        if spec.low is not None and isinstance(spec.default, float):
            d.floating_point_range = [
                FloatingPointRange(from_value=spec.low, to_value=spec.high, step=0.0)
            ]
        elif spec.low is not None and isinstance(spec.default, int):
            d.integer_range = [
                IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)
            ]
        return d

    class GallopMonitorNode(Node):
        """The gallop_monitor node (see the module docstring)."""

        def __init__(self, **kwargs) -> None:
            super().__init__(NODE_NAME, **kwargs)
            self._specs: dict[str, ParameterSpec] = {}
            for group in (SETTINGS_PARAMETERS, CONVERSION_PARAMETERS, OTHER_PARAMETERS):
                for name, spec in group.items():
                    self._declare(name, spec)
            names = [n for n in self.get_parameter("stay_names").value if n]
            stay_values = {}
            for stay in names:
                stay_values[stay] = {
                    key: self._declare(f"stays.{stay}.{key}", spec)
                    for key, spec in STAY_PARAMETERS.items()
                }
            stays = load_stays(names, stay_values)
            try:
                settings = settings_from_values(self._values())
            except ValueError as exc:
                raise StartupError(f"invalid parameters: {exc}") from None
            self.monitor = WindMonitor(stays, settings)
            # No QoS-event handlers on the outputs: each handler is a waitable the
            # executor re-adds to its wait set on every spin, which with hundreds of
            # stays costs more than the monitoring itself.
            quiet = PublisherEventCallbacks(use_default_callbacks=False)
            self._stay_publishers = {
                stay.name: {
                    topic: self.create_publisher(Float64, f"{stay.name}/{topic}", 10,
                                                 event_callbacks=quiet)
                    for topic in OUTPUT_TOPICS
                }
                for stay in stays
            }
            self._diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", 10,
                                                      event_callbacks=quiet)
            latched = QoSProfile(
                depth=1,
                reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.TRANSIENT_LOCAL,
            )
            self._alerts = self.create_publisher(String, "alerts", latched,
                                                 event_callbacks=quiet)
            # Sensor-data QoS (best effort, volatile) with a deeper history than its
            # default of 5: the executor takes messages in batches, and 5 drops samples
            # at a few hundred Hz.
            self._input_qos = QoSProfile(
                depth=self.get_parameter("input_queue_depth").value,
                reliability=qos_profile_sensor_data.reliability,
                durability=qos_profile_sensor_data.durability,
                history=qos_profile_sensor_data.history,
            )
            msg_type = Float64 if self.get_parameter("input_type").value == "Float64" else Float32
            # Inputs keep one QoS-event handler: a sensor publishing with incompatible
            # QoS is an integration fault worth a warning.
            inputs = SubscriptionEventCallbacks(
                incompatible_qos=self._incompatible_input_qos, use_default_callbacks=False
            )
            self._recorder = None
            speed_sub = self.create_subscription(
                msg_type, self.get_parameter("speed_topic").value, self._on_speed,
                self._input_qos, event_callbacks=inputs)
            direction_sub = self.create_subscription(
                msg_type, self.get_parameter("direction_topic").value, self._on_direction,
                self._input_qos, event_callbacks=inputs)
            self._speed_topic = speed_sub.topic_name
            self._direction_topic = direction_sub.topic_name
            self._speed_sub, self._direction_sub = speed_sub, direction_sub
            record_path = self.get_parameter("record_path").value
            if record_path:
                self._recorder = _Recorder(
                    record_path, self.get_parameter("record_flush_interval").value,
                    f"std_msgs/msg/{self.get_parameter('input_type').value}",
                )
                self._recorder.describe(stays, self._values(), self.get_fully_qualified_name())
                flush = self.get_parameter("record_flush_interval").value
                self.create_timer(flush / 2.0, self._recorder.flush_if_due)
                self.get_logger().info(f"recording inputs and outputs to {record_path}")
            self.add_on_set_parameters_callback(self._on_set_parameters)
            period = self.get_parameter("diagnostics_period").value
            self.create_timer(period, self._on_timer)
            self._float = Float64()
            self._publish_alert([])
            self.get_logger().info(
                f"monitoring {len(stays)} stay(s) "
                f"({', '.join(s.name for s in stays[:5])}{', ...' if len(stays) > 5 else ''}) "
                f"from {self.get_parameter('speed_topic').value} and "
                f"{self.get_parameter('direction_topic').value}"
            )

        def _incompatible_input_qos(self, event) -> None:
            self.get_logger().warning(
                "a wind publisher offers QoS incompatible with the monitor's best-effort "
                f"inputs (policy {event.last_policy_kind}); its messages are not received"
            )

        def destroy_node(self) -> None:
            if self._recorder is not None:
                self._recorder.close()
            super().destroy_node()

        # -- parameters -------------------------------------------------------

        def _declare(self, name: str, spec: ParameterSpec):
            self._specs[name] = spec
            value = self.declare_parameter(name, spec.default, descriptor(name, spec)).value
            if spec.choices and value not in spec.choices:
                raise StartupError(
                    f"parameter {name} = {value!r} is not one of {', '.join(spec.choices)}"
                )
            return value

        def _values(self, overrides: dict | None = None) -> dict:
            values = {
                name: self.get_parameter(name).value
                for name in (*SETTINGS_PARAMETERS, *CONVERSION_PARAMETERS)
            }
            values.update(overrides or {})
            return values

        def _on_set_parameters(self, params) -> SetParametersResult:
            overrides = {}
            for p in params:
                spec = self._specs.get(p.name)
                if spec is None:
                    continue  # use_sim_time and other rclpy parameters
                if spec.choices and p.value not in spec.choices:
                    return SetParametersResult(
                        successful=False,
                        reason=f"{p.name} must be one of {', '.join(spec.choices)}",
                    )
                if isinstance(spec.default, float) and not (
                    isinstance(p.value, float) and math.isfinite(p.value)
                ):
                    return SetParametersResult(
                        successful=False, reason=f"{p.name} must be a finite number"
                    )
                overrides[p.name] = p.value
            if not overrides or not (set(overrides) & (set(SETTINGS_PARAMETERS)
                                                       | set(CONVERSION_PARAMETERS))):
                return SetParametersResult(successful=True)
            try:
                settings = settings_from_values(self._values(overrides))
            except ValueError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            self.monitor.reconfigure(settings)
            self.get_logger().info(f"parameters changed: {', '.join(sorted(overrides))}")
            return SetParametersResult(successful=True)

        # -- inputs -----------------------------------------------------------

        def _now_ns(self) -> int:
            return self.get_clock().now().nanoseconds

        def _on_direction(self, msg) -> None:
            t_ns = self._now_ns()
            if self._recorder is not None:
                self._recorder.record_input(self._direction_topic, msg, t_ns)
            self.monitor.on_direction(t_ns, float(msg.data))

        def _drain(self, subscription, handler) -> None:
            """Handle every message already queued on ``subscription``.

            Under load the executor pays its wait-set cost once per message; taking the
            backlog in one go saves those iterations. Each topic keeps its order; across the
            two, queued directions are handled before queued speeds (the recording keeps the
            order the monitor saw, so replays stay exact).
            """
            with subscription.handle:
                while True:
                    taken = subscription.handle.take_message(subscription.msg_type, False)
                    if taken is None:
                        return
                    handler(taken[0])

        def _on_speed(self, msg) -> None:
            self._handle_speed(msg)
            self._drain(self._direction_sub, self._on_direction)
            self._drain(self._speed_sub, self._handle_speed)

        def _handle_speed(self, msg) -> None:
            t_ns = self._now_ns()
            if self._recorder is not None:
                self._recorder.record_input(self._speed_topic, msg, t_ns)
            update = self.monitor.on_speed(t_ns, float(msg.data))
            if update is not None:
                self._publish_update(update)

        def _on_timer(self) -> None:
            changes = self.monitor.check_stale(self._now_ns())
            if changes:
                self._announce(changes)
            self._publish_diagnostics()

        # -- outputs ----------------------------------------------------------

        def _publish_update(self, update: Update) -> None:
            out = self._float
            for result in update.stays:
                pubs = self._stay_publishers[result.name]
                for topic, value in published_values(result):
                    out.data = value
                    pubs[topic].publish(out)
                    if self._recorder is not None:
                        self._recorder.record_float(pubs[topic].topic_name, value,
                                                    self._now_ns())
            if update.changes:
                self._announce(update.changes)

        def _announce(self, changes: list[LevelChange]) -> None:
            log = self.get_logger()
            for c in changes:
                text = f"{c.name}: {c.previous.name} -> {c.level.name} ({c.reason})"
                if c.level == Level.ERROR:
                    log.error(text)
                elif c.level in (Level.WARN, Level.STALE):
                    log.warning(text)
                else:
                    log.info(text)
            self._publish_alert(changes)
            self._publish_diagnostics()

        def _publish_alert(self, changes: list[LevelChange]) -> None:
            msg = String(data=alert_json(changes, self.monitor.levels, self.monitor.input_level))
            self._alerts.publish(msg)
            if self._recorder is not None:
                self._recorder.record_message(self._alerts.topic_name, "std_msgs/msg/String",
                                              "latched", msg, self._now_ns())

        def _diagnostic_level(self, level: Level) -> bytes:
            if level == Level.NOT_ASSESSED:
                level = Level[self.monitor.settings.not_assessed_level]
            return bytes([int(level)])

        def _publish_diagnostics(self) -> None:
            array = DiagnosticArray()
            array.header.stamp = self.get_clock().now().to_msg()
            latest = self.monitor.latest
            by_name = {r.name: r for r in latest.stays} if latest else {}
            node = self.get_name()
            for stay in self.monitor.stays:
                level = self.monitor.levels[stay.name]
                status = DiagnosticStatus(
                    level=self._diagnostic_level(level),
                    name=f"{node}: {stay.name}",
                    hardware_id=stay.name,
                )
                r = by_name.get(stay.name)
                status.message = _stay_message(level, r)
                status.values = [KeyValue(key=k, value=v) for k, v in _stay_values(
                    stay, level, r, latest)]
                array.status.append(status)
            array.status.append(self._anemometer_status(node))
            self._diagnostics.publish(array)
            if self._recorder is not None:
                self._recorder.record_message("/diagnostics",
                                              "diagnostic_msgs/msg/DiagnosticArray",
                                              "reliable", array, self._now_ns())
                self._recorder.flush_if_due()

        def _anemometer_status(self, node: str):
            m = self.monitor
            stats = m.stats
            level = m.input_level
            recent_rejects = (
                stats.last_reject_ns is not None
                and self._now_ns() - stats.last_reject_ns < m.settings.stale_timeout * 1e9
            )
            if level == Level.OK and recent_rejects:
                message = f"receiving; rejecting input ({stats.last_reject_reason})"
                shown = Level.WARN
            elif level == Level.OK:
                message, shown = "receiving", Level.OK
            else:
                message, shown = "no valid wind", Level.STALE
            status = DiagnosticStatus(level=bytes([int(shown)]), name=f"{node}: anemometer",
                                      hardware_id=self.get_parameter("hardware_id").value,
                                      message=message)
            values = [
                ("accepted speed samples", str(stats.accepted_speed)),
                ("accepted direction samples", str(stats.accepted_direction)),
                ("speed-direction pairs", str(stats.pairs)),
                ("rejected total", str(stats.rejected_total)),
            ]
            values += [(f"rejected {reason}", str(stats.rejected[reason]))
                       for reason in REJECT_REASONS]
            if m.latest is not None:
                w = m.latest.wind
                values += [
                    ("mean speed measured [m/s]", _fmt(w.measured_speed)),
                    ("reference speed V [m/s]", _fmt(w.reference_speed)),
                    ("mean direction from [deg]", _fmt(math.degrees(w.direction_from), 2)),
                    ("direction std [deg]", _fmt(math.degrees(w.direction_sigma), 2)),
                    ("window samples", str(w.samples)),
                    ("last sample age [s]", _fmt((self._now_ns() - w.time_ns) / 1e9, 2)),
                ]
            status.values = [KeyValue(key=k, value=v) for k, v in values]
            return status

    return GallopMonitorNode


def _stay_message(level: Level, result) -> str:
    if level == Level.STALE or result is None:
        return "stale: no valid wind"
    if level == Level.NOT_ASSESSED:
        return (f"not assessed: beta {math.degrees(result.beta):.1f} deg outside the "
                "aerodynamic data")
    text = {Level.OK: "stable", Level.WARN: "approaching galloping onset",
            Level.ERROR: "galloping predicted"}[level]
    if result.assessed:
        return f"{text}: margin {result.margin:.2f} m/s, V/V_cr {result.utilization:.3f}"
    return f"{text}: mean direction not assessed, spread reaches assessed directions"


def _stay_values(stay: StaySpec, level: Level, r, latest) -> list[tuple[str, str]]:
    values = [("level", level.name), ("model id", stay.evaluator.model.model_id)]
    if r is None:
        return values
    deg = math.degrees
    values += [
        ("assessed", str(r.assessed).lower()),
        ("reference speed V [m/s]", _fmt(latest.wind.reference_speed)),
        ("theta [deg]", _fmt(deg(r.theta), 2)),
        ("alpha [deg]", _fmt(deg(r.alpha), 2)),
        ("beta [deg]", _fmt(deg(r.beta), 2)),
        ("V_cr [m/s]", _fmt(r.critical_speed)),
        ("margin [m/s]", _fmt(r.margin)),
        ("utilization [-]", _fmt(r.utilization, 4)),
        ("least V_cr over spread [m/s]", _fmt(r.least_critical_speed)),
        ("least margin over spread [m/s]", _fmt(r.least_margin)),
        ("peak utilization over spread [-]", _fmt(r.peak_utilization, 4)),
        ("spread fully assessed", str(r.spread_assessed).lower()),
        ("least damping ratio [%]", _fmt(r.damping_ratio * 100.0, 4)),
    ]
    return values


def main(args: list[str] | None = None) -> int:
    """Entry point of ``gallop_monitor`` (``ros2 run cable_gallop_ros gallop_monitor``)."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=args)
    node = None
    status = 0
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

    try:
        node = _make_node_class()()
        rclpy.spin(node)
    except InvalidParameterTypeException as exc:
        print(f"gallop_monitor: error: parameter of the wrong type: {exc} "
              "(write 10.0, not 10, for a real-valued parameter)", file=sys.stderr)
        status = 2
    except InvalidParameterValueException as exc:
        print(f"gallop_monitor: error: parameter out of range: {exc}", file=sys.stderr)
        status = 2
    except StartupError as exc:
        print(f"gallop_monitor: error: {exc}", file=sys.stderr)
        status = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == "__main__":
    sys.exit(main())
