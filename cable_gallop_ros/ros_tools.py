"""rclpy helpers of the command line: the wind publisher and the demo run.

Imported only by the subcommands that need ROS, so the rest of the command line
works without rclpy.
"""

from __future__ import annotations

import json
import math
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

from .wind_source import WindRecipe, generate

PACKAGE = "cable_gallop_ros"


def package_file(relative: str) -> Path:
    """A file shipped with the package (config/, bags/): the source tree first,
    then the ament share directory of an installed package."""
    here = Path(__file__).resolve().parents[1] / relative
    if here.exists():
        return here
    try:
        from ament_index_python.packages import get_package_share_directory

        shared = Path(get_package_share_directory(PACKAGE)) / relative
        if shared.exists():
            return shared
    except (ImportError, LookupError, ValueError):
        pass
    installed = Path(sys.prefix) / "share" / PACKAGE / relative
    if installed.exists():
        return installed
    raise FileNotFoundError(f"cannot find the package file {relative}")


def publish_wind(
    node,
    recipe: WindRecipe,
    speed_topic: str,
    direction_topic: str,
    message_type: str = "Float64",
    wait=time.sleep,
    should_stop=None,
) -> int:
    """Publish ``recipe`` in real time from ``node``; returns the samples sent.

    Args:
        node: an rclpy node to publish from.
        recipe: the synthetic wind.
        speed_topic, direction_topic: topic names.
        message_type: "Float64" or "Float32".
        wait: callable(seconds) used between samples (e.g. to spin the node).
        should_stop: optional callable() -> bool checked every sample.
    """
    from rclpy.qos import qos_profile_sensor_data
    from std_msgs.msg import Float32, Float64

    msg_class = Float64 if message_type == "Float64" else Float32
    times, speeds, directions = generate(recipe)
    speed_pub = node.create_publisher(msg_class, speed_topic, qos_profile_sensor_data)
    direction_pub = node.create_publisher(msg_class, direction_topic, qos_profile_sensor_data)
    start = time.monotonic()
    sent = 0
    for t, v, d in zip(times, speeds, directions):
        while (remaining := start + t - time.monotonic()) > 0:
            wait(min(remaining, 0.02))
        if should_stop is not None and should_stop():
            break
        # Direction first, so the speed it pairs with finds it.
        direction_pub.publish(msg_class(data=float(d)))
        speed_pub.publish(msg_class(data=float(v)))
        sent += 1
    return sent


def isolated_ros_environment() -> dict[str, str]:
    """Environment for a private ROS graph: random domain id, localhost discovery."""
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(random.randint(100, 200)))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return env


def run_demo(model_path: Path, recipe: WindRecipe, namespace: str = "/bridge",
             stay: str = "seed_2c", echo=print) -> dict:
    """Start the node on ``model_path``, feed it ``recipe``, echo margins; return a summary.

    The node runs as a separate process on a private ROS domain, as on a real
    system; this process publishes the wind and subscribes like `ros2 topic echo`.
    """
    env = isolated_ros_environment()
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64, String

    params = package_file("config/monitor.yaml")
    command = [
        sys.executable, "-m", "cable_gallop_ros.node", "--ros-args",
        "--params-file", str(params),
        "-r", f"__ns:={namespace}",
        "-p", f"stays.{stay}.model_file:={model_path}",
    ]
    node_process = subprocess.Popen(command, env=env)
    margins: list[tuple[float, float]] = []
    utilizations: list[float] = []
    alerts: list[dict] = []
    rclpy.init()
    listener = rclpy.create_node("cable_gallop_demo_echo")
    topic = f"{namespace}/{stay}/margin"
    started = time.monotonic()

    def on_margin(msg) -> None:
        margins.append((time.monotonic() - started, msg.data))
        echo(f"data: {msg.data}\n---")

    def on_alert(msg) -> None:
        state = json.loads(msg.data)
        alerts.append(state)
        for change in state["changes"]:
            echo(f"# alert: {change['name']} {change['from']} -> {change['to']}: "
                 f"{change['reason']}")

    listener.create_subscription(Float64, topic, on_margin, 50)
    listener.create_subscription(
        Float64, f"{namespace}/{stay}/utilization", lambda m: utilizations.append(m.data), 50
    )
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    listener.create_subscription(String, f"{namespace}/alerts", on_alert, latched)
    try:
        deadline = time.monotonic() + 30.0
        while not alerts and time.monotonic() < deadline:
            if node_process.poll() is not None:
                raise RuntimeError(f"the monitor node exited with status {node_process.returncode}")
            rclpy.spin_once(listener, timeout_sec=0.1)
        if not alerts:
            raise RuntimeError("the monitor node did not come up within 30 s")
        echo(f"# echoing {topic} (as `ros2 topic echo {topic}`)")
        publish_wind(listener, recipe, f"{namespace}/wind/speed", f"{namespace}/wind/direction",
                     wait=lambda seconds: rclpy.spin_once(listener, timeout_sec=seconds))
        settle = time.monotonic() + 1.0
        while time.monotonic() < settle:
            rclpy.spin_once(listener, timeout_sec=0.05)
    finally:
        listener.destroy_node()
        rclpy.try_shutdown()
        if node_process.poll() is None:
            node_process.send_signal(signal.SIGINT)
            try:
                node_process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                node_process.kill()
    changes = [c for state in alerts for c in state["changes"]]
    first_error = next((c["time"] for c in changes if c["to"] == "ERROR"), None)
    return {
        "margin_messages": len(margins),
        "least_margin": min((m for _, m in margins), default=math.nan),
        "peak_utilization": max(utilizations, default=math.nan),
        "level_changes": [f"{c['name']}: {c['from']} -> {c['to']}" for c in changes],
        "first_error_time": first_error,
        "final_levels": alerts[-1]["levels"] if alerts else {},
        "wind_samples": recipe.count,
    }
