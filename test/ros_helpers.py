"""rclpy helpers of test_node.py: the gallop_monitor node as a subprocess, and a probe
node in the test process that echoes and publishes like `ros2 topic echo` / `pub`.

Every wait here is bounded by a deadline. :func:`private_graph` puts a test module on a
private ROS domain with localhost-only discovery; node processes get the same environment.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import yaml

from cable_gallop_ros.ros_tools import use_private_ros_graph
from cable_gallop_ros.vibration.fleet import ANALYSIS_STOP_TIMEOUT

REPO_ROOT = Path(__file__).resolve().parent.parent
MONITOR_YAML = REPO_ROOT / "config" / "monitor.yaml"
NODE_KEY = "/**/gallop_monitor"
STARTUP_TIMEOUT = 10.0  # s, node process up and discovered
STOP_TIMEOUT = 5.0  # s, after SIGINT / SIGTERM before SIGKILL
#: A node with accelerometers first lets the window in analysis finish (up to
#: ANALYSIS_STOP_TIMEOUT): its stop deadline is that budget plus the usual one [s].
HEALTH_STOP_TIMEOUT = ANALYSIS_STOP_TIMEOUT + STOP_TIMEOUT


def domain_id(offset: int) -> int:
    """The ROS_DOMAIN_ID (100..199) of the test module or page with this ``offset``.

    One test run takes its own spread of domains (from its process id, so that the runs of
    several people on one machine seldom meet), and each module its own offset in it.
    Under pytest-xdist the workers of one run share the spread (the run's id) and each
    takes every n-th domain of it, so modules running at once on different workers never
    share a domain whatever their offsets."""
    run = os.environ.get("PYTEST_XDIST_TESTRUNUID")
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")
    if not run or not worker.startswith("gw"):
        return (os.getpid() + offset) % 100 + 100
    workers = max(1, int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")))
    index = int(worker[2:]) % workers
    slots = 100 // workers
    return 100 + ((int(run[:8], 16) + offset) % slots) * workers + index


@contextlib.contextmanager
def private_graph(offset: int = 0):
    """rclpy in this process on a private ROS graph; yields the environment for node
    processes. Each test module passes its own ``offset`` so modules never share a domain
    (discovery data of one module's nodes must not reach the next). The environment
    helper is the package's own (ros_tools), so tests, benchmarks and the demo isolate
    alike; the previous environment is restored afterwards."""
    saved = dict(os.environ)
    env = use_private_ros_graph(domain_id(offset))
    import rclpy

    rclpy.init(args=[])
    try:
        yield env
    finally:
        rclpy.try_shutdown()
        os.environ.clear()
        os.environ.update(saved)


def write_params(path: Path, stays: dict[str, dict] | None = None, **overrides) -> Path:
    """config/monitor.yaml with ``overrides`` (and, if given, these stays) written to ``path``.

    Real-valued parameters must be given as Python floats (the node is strict).
    """
    document = yaml.safe_load(MONITOR_YAML.read_text(encoding="utf-8"))
    params = document[NODE_KEY]["ros__parameters"]
    for key, value in overrides.items():
        assert key in params, f"unknown parameter {key}"
        params[key] = value
    if stays is not None:
        params["stay_names"] = list(stays)
        params["stays"] = {
            name: {"chord_bearing_deg": -1.0, "lower_end": "first", **values}
            for name, values in stays.items()
        }
    path.write_text(yaml.safe_dump(document, sort_keys=False), encoding="utf-8")
    return path


def node_command(params_file: Path, namespace: str, model_files: dict[str, Path],
                 extra: tuple[str, ...] = ()) -> list[str]:
    """The node's command line, as `ros2 run cable_gallop_ros gallop_monitor --ros-args ...`."""
    command = [sys.executable, "-m", "cable_gallop_ros.node", "--ros-args",
               "--params-file", str(params_file), "-r", f"__ns:={namespace}"]
    for stay, path in model_files.items():
        command += ["-p", f"stays.{stay}.model_file:={path}"]
    return command + list(extra)


class NodeProcess:
    """One gallop_monitor process; stdout and stderr go to files in ``log_dir``."""

    def __init__(self, command: list[str], env: dict[str, str], log_dir: Path,
                 label: str) -> None:
        self.command = command
        self.stderr_path = log_dir / f"{label}.stderr"
        self.stdout_path = log_dir / f"{label}.stdout"
        self._err = open(self.stderr_path, "w", encoding="utf-8")
        self._out = open(self.stdout_path, "w", encoding="utf-8")
        self.started = time.monotonic()
        self.process = subprocess.Popen(command, env=env, stdout=self._out, stderr=self._err,
                                        stdin=subprocess.DEVNULL)

    @property
    def returncode(self) -> int | None:
        return self.process.poll()

    def stderr(self) -> str:
        if not self._err.closed:
            self._err.flush()
        return self.stderr_path.read_text(encoding="utf-8", errors="replace")

    def stdout(self) -> str:
        return self.stdout_path.read_text(encoding="utf-8", errors="replace")

    def output(self) -> str:
        return self.stdout() + self.stderr()

    def wait_exit(self, timeout: float) -> int | None:
        try:
            return self.process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, sig: int = signal.SIGINT, timeout: float = STOP_TIMEOUT) -> tuple[int, float]:
        """Send ``sig``, wait up to ``timeout`` s, then SIGKILL.

        Returns (return code, seconds to exit); the time is inf if it had to be killed.
        """
        if self.process.poll() is None:
            sent = time.monotonic()
            self.process.send_signal(sig)
            rc = self.wait_exit(timeout)
            elapsed = time.monotonic() - sent
            if rc is None:
                self.process.kill()
                self.process.wait(timeout=5.0)
                elapsed = float("inf")
        else:
            elapsed = 0.0
        self._err.close()
        self._out.close()
        return self.process.returncode, elapsed


class Probe:
    """A node of the test process with its own executor: subscribe, publish, spin."""

    def __init__(self, name: str) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.node = rclpy.create_node(name)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)

    def record(self, msg_type, topic: str, qos=10, convert=None) -> list:
        """Subscribe to ``topic``; returns the list that the messages are appended to."""
        received: list = []

        def callback(msg) -> None:
            received.append(convert(msg) if convert else msg)

        self.node.create_subscription(msg_type, topic, callback, qos)
        return received

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while (remaining := deadline - time.monotonic()) > 0:
            self.executor.spin_once(timeout_sec=min(remaining, 0.02))

    def spin_until(self, condition, timeout: float = 10.0) -> bool:
        """Spin until ``condition()`` holds or ``timeout`` s passed; returns condition()."""
        deadline = time.monotonic() + timeout
        while not condition():
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return bool(condition())
            self.executor.spin_once(timeout_sec=min(remaining, 0.02))
        return True

    def call(self, srv_type, name: str, request, timeout: float = 10.0):
        """Call a service and return its response (bounded)."""
        client = self.node.create_client(srv_type, name)
        try:
            assert self.spin_until(client.service_is_ready, timeout), f"no service {name}"
            future = client.call_async(request)
            assert self.spin_until(future.done, timeout), f"no answer from {name}"
            return future.result()
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        self.executor.remove_node(self.node)
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()


def latched_qos():
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def record_alerts(probe: Probe, namespace: str) -> list[dict]:
    """The node's alerts (reliable, transient local), parsed from JSON."""
    from std_msgs.msg import String

    return probe.record(String, f"{namespace}/alerts", latched_qos(),
                        convert=lambda msg: json.loads(msg.data))


def record_floats(probe: Probe, topic: str) -> list[float]:
    from std_msgs.msg import Float64

    return probe.record(Float64, topic, 50, convert=lambda msg: msg.data)


def play_under_sim_time(probe: Probe, bag: Path, remap: dict[str, str], until,
                        rate: float = 100.0, clock_rate: float = 200.0) -> None:
    """Play ``bag`` into the graph (``rate`` times real time; /clock from the timer and
    with every message, so that the node's sample times are the recorded ones) from a
    thread while ``probe`` spins; then spin until ``until()`` holds (at most 10 s: a node's last
    outputs may come from a worker shortly after the last sample) and 1 s more. Each
    topic waits for its subscriber first (at 100x a second of discovery is 100 s of
    bag). The player is stopped whatever happens."""
    from cable_gallop_ros.ros_tools import play_bag

    stop = threading.Event()
    player = threading.Thread(target=lambda: play_bag(
        bag, rate=rate, clock_rate=clock_rate, clock_all_topics=True, remap=remap,
        should_stop=stop.is_set,
        wait_for_subscribers=STARTUP_TIMEOUT), daemon=True)
    player.start()
    try:
        probe.spin_until(lambda: not player.is_alive(), 60.0)
        probe.spin_until(until, 10.0)
        probe.spin_for(1.0)
    finally:
        stop.set()
        player.join(timeout=10.0)


def wait_until_up(probe: Probe, node: NodeProcess, namespace: str,
                  timeout: float = STARTUP_TIMEOUT) -> list[dict]:
    """Wait for the node's latched alert (it publishes one at start); returns the alert list."""
    alerts = record_alerts(probe, namespace)
    up = probe.spin_until(lambda: bool(alerts) or node.returncode is not None, timeout)
    assert up and alerts, (
        f"gallop_monitor in {namespace} not up within {timeout} s "
        f"(exit status {node.returncode}):\n{node.output()}"
    )
    return alerts


class DiagnosticsLog:
    """/diagnostics arrays of one node, told apart by its anemometer hardware_id
    (every gallop_monitor names its statuses "gallop_monitor: ...", whatever its namespace):
    the monitor's arrays (stays and anemometer) and the node's own (input transport,
    recorder, clock)."""

    def __init__(self, probe: Probe, hardware_id: str) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        self.hardware_id = hardware_id
        self.arrays: list = []

        def on_array(msg) -> None:
            if any(s.name.endswith((": anemometer", ": input transport"))
                   and s.hardware_id == hardware_id for s in msg.status):
                self.arrays.append(msg)

        probe.node.create_subscription(DiagnosticArray, "/diagnostics", on_array, 100)

    def statuses(self, name: str) -> list:
        """Every status called ``name``, oldest first."""
        return [s for a in self.arrays for s in a.status if s.name == name]

    def latest(self, name: str):
        found = self.statuses(name)
        return found[-1] if found else None

    def values(self, name: str) -> dict[str, str]:
        status = self.latest(name)
        return {} if status is None else {kv.key: kv.value for kv in status.values}


class Wind:
    """Anemometer publishers (sensor-data QoS) on ``<namespace>/wind/...``."""

    def __init__(self, probe: Probe, namespace: str, msg_type=None) -> None:
        from rclpy.qos import qos_profile_sensor_data
        from std_msgs.msg import Float64

        self.probe = probe
        self.msg_type = msg_type or Float64
        node = probe.node
        self.speed = node.create_publisher(self.msg_type, f"{namespace}/wind/speed",
                                           qos_profile_sensor_data)
        self.direction = node.create_publisher(self.msg_type, f"{namespace}/wind/direction",
                                               qos_profile_sensor_data)

    def send(self, speed: float | None, direction: float | None) -> None:
        """Direction first, then speed (either may be None: not sent)."""
        if direction is not None:
            self.direction.publish(self.msg_type(data=float(direction)))
        if speed is not None:
            self.speed.publish(self.msg_type(data=float(speed)))

    def feed_until(self, speed: float | None, direction: float | None, condition,
                   timeout: float = 10.0, period: float = 0.05) -> bool:
        """Send the sample every ``period`` s until ``condition()`` or ``timeout``."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.send(speed, direction)
            self.probe.spin_for(period)
            if condition():
                return True
        return bool(condition())
