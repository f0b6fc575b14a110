"""The dashboard fed from the ROS graph: a node of its own that subscribes to a monitor's
fleet message, alerts, /diagnostics and its stays' health topics, raw (the CDR decoded by
:mod:`.cdr`, the same bytes passed on to Foxglove), spun in a thread of its own.

Sample times are this node's clock at receipt: the node publishes an update right after
the wind pair that makes it, and under ``use_sim_time`` (a bag played with /clock) the
clock is the bag's. The health topics exist only for stays with an accelerometer; they are
looked up in the graph every few seconds and subscribed once they appear.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable

from .. import outputs
from ..bag import BagError
from ..bag.encoding import decode_scalar, decode_string
from . import topics as names
from .cdr import decode_diagnostics, decode_fleet
from .state import DashboardState, fleet_time

RawSink = Callable[[str, str, int, bytes], None]
#: How often the graph is searched for new health topics [s].
DISCOVERY_PERIOD = 3.0
#: Most health topics subscribed, all stays together.
MAX_HEALTH_TOPICS = 2000


class RosFeed:
    """Subscriptions of one dashboard (see the module docstring).

    Args:
        state: what it feeds.
        namespace: the monitor node's namespace.
        use_sim_time: follow /clock (a bag played with --clock).
        raw: optional sink of every message taken, as received (Foxglove).

    rclpy must be initialised (:func:`.app.start_dashboard` does it when needed).
    """

    def __init__(self, state: DashboardState, namespace: str, use_sim_time: bool = False,
                 raw: RawSink | None = None) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import Float64MultiArray, String

        self.state, self.raw = state, raw
        self.namespace = namespace.rstrip("/")
        self.node = rclpy.create_node(
            f"cable_gallop_dashboard_{os.getpid()}",
            parameter_overrides=[Parameter("use_sim_time", value=use_sim_time)])
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.fleet_topic = outputs.output_topic(self.namespace, outputs.FLEET_TOPIC)
        self.alerts_topic = outputs.output_topic(self.namespace, outputs.ALERTS_TOPIC)
        for msg_type, topic, qos, handler in (
                (Float64MultiArray, self.fleet_topic, 10, self._on_fleet),
                (String, self.alerts_topic, latched, self._on_alert),
                (DiagnosticArray, outputs.DIAGNOSTICS_TOPIC, 50, self._on_diagnostics)):
            self.node.create_subscription(msg_type, topic, handler, qos, raw=True)
        self._health: set[str] = set()
        self.node.create_timer(DISCOVERY_PERIOD, self._discover)
        self.undecodable = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, name="dashboard-ros", daemon=True)

    def _now(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def _pass_on(self, topic: str, type_name: str, t_ns: int, data: bytes) -> None:
        if self.raw is not None:
            self.raw(topic, type_name, t_ns, data)

    def _on_fleet(self, data: bytes) -> None:
        t = self._now()
        try:
            message = decode_fleet(data)
            self.state.on_fleet(fleet_time(message, t), message)
        except BagError:
            self.undecodable += 1
            return
        self._pass_on(self.fleet_topic, names.FLEET_TYPE, t, data)

    def _on_alert(self, data: bytes) -> None:
        try:
            self.state.on_alert(decode_string(data))
        except BagError:
            self.undecodable += 1
            return
        self._pass_on(self.alerts_topic, names.ALERTS_TYPE, self._now(), data)

    def _on_diagnostics(self, data: bytes) -> None:
        try:
            self.state.on_diagnostics(decode_diagnostics(data)[1])
        except BagError:
            self.undecodable += 1
            return
        self._pass_on(outputs.DIAGNOSTICS_TOPIC, names.DIAGNOSTICS_TYPE, self._now(), data)

    def _discover(self) -> None:
        """Subscribe to the health topics of known stays that appeared in the graph."""
        from std_msgs.msg import Float64

        prefix = f"{self.namespace}/"
        stays = set(self.state.rows)
        for topic, kinds in self.node.get_topic_names_and_types():
            if topic in self._health or not topic.startswith(prefix):
                continue
            stay, _, suffix = topic[len(prefix):].partition("/")
            if (stay in stays and names.health_suffix(suffix) and names.FLOAT_TYPE in kinds
                    and len(self._health) < MAX_HEALTH_TOPICS):
                self._health.add(topic)

                def on_value(data: bytes, stay=stay, suffix=suffix, topic=topic) -> None:
                    try:
                        self.state.on_health(stay, suffix, decode_scalar(data, names.FLOAT_TYPE))
                    except BagError:
                        self.undecodable += 1
                        return
                    self._pass_on(topic, names.FLOAT_TYPE, self._now(), data)

                self.node.create_subscription(Float64, topic, on_value, 10, raw=True)

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.1)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.executor.remove_node(self.node)
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
