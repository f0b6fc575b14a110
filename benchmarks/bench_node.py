"""Benchmark of the gallop_monitor node against a baseline node, both alive in one run.

Run:  python benchmarks/bench_node.py [--seconds S] [--rounds R] [--stays 1,272,1000]

Every figure comes from real processes talking over DDS on a private domain
(localhost discovery). For each layout (N stays of the shipped stay, bearings spread
over the circle, every direction assessed by the shipped coefficient sets):

- the monitor and the baseline run side by side for the whole layout. The baseline
  does the monitor's ROS work without the monitoring: it subscribes to both inputs
  with the monitor's QoS, takes queued messages the same way (each callback takes the
  backlog of both queues and handles it in receive order) and publishes one Float64 per
  pair;
- paired rounds: in each round this process feeds 20 Hz wind to the monitor for S
  seconds, then to the baseline for S seconds, and reads the CPU time of both
  processes from /proc over each phase (so each phase also shows the idle one);
- delivery: of the wind pairs sent to the monitor, the share it evaluated (its
  anemometer status counts pairs); of the outputs due by the output schedule (the
  session's own, applied to the send times), the share that arrived, for the fleet
  message and for each per-stay topic of a sample of stays (first, last, spread);
- latency: the monitor runs with window 0, so each fleet message names its pair (V =
  V_cr - margin of its first row). A dashboard process subscribes to the fleet message
  alone (what a dashboard does) and logs, per message, the monitor's source time stamp
  (when its middleware wrote the message), its own middleware's receive time and its
  callback's time. From sending that pair's speed (all on CLOCK_REALTIME, one machine)
  to each of the three (and the transport between the first two): p50, p99 and max
  over the monitor phases and a last phase of ``--latency-seconds`` (default 60 s) of
  wind to the monitor alone (2 fleet messages a second at the default output rate: 60
  s give 120, whose p99 is their second largest). ``--realtime`` runs the monitor
  under SCHED_FIFO (chrt), which separates the node's own latency from waiting for a
  core on a loaded machine. A separate run times every pair: one stay, output_rate 0,
  50 Hz, wind -> margin topic and wind -> fleet message;
- start-up: from starting the process to its log line "monitoring N stay(s)" (ready:
  subscribed, alerts, /diagnostics and the fleet message up), and to the topics of
  every stay created (the node logs it; at once for a small fleet).

Rounds give min / median / max. Also printed: the import time of the node module
(``python -X importtime``, best of 5). The machine is shared: figures vary between
runs, the paired phases are what to compare.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RATE = 20.0  # Hz of wind pairs
DIRECTION = 45.0  # deg from
# Pair k has speed 10 + 1e-9 (k % 1000) m/s: its outputs name it, and no stay's level can
# change with the speed (the wind is steady), so the outputs due are the schedule's.
SPEED_BASE, SPEED_STEP, SPEED_CYCLE = 10.0, 1e-9, 1000
LATENCY_RATE, LATENCY_PAIRS = 50.0, 500  # the latency run: pairs per second, pairs


def run_baseline() -> None:
    """The baseline node: the monitor's inputs and queue handling, one Float64 per pair."""
    import rclpy
    from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import QoSProfile, qos_profile_sensor_data
    from std_msgs.msg import Float64

    rclpy.init(args=sys.argv)
    node = rclpy.create_node("baseline")
    quiet = PublisherEventCallbacks(use_default_callbacks=False)
    out = node.create_publisher(Float64, "relay", 10, event_callbacks=quiet)
    qos = QoSProfile(depth=50, reliability=qos_profile_sensor_data.reliability,
                     durability=qos_profile_sensor_data.durability,
                     history=qos_profile_sensor_data.history)
    events = SubscriptionEventCallbacks(use_default_callbacks=False)
    latest = {"direction": b""}

    def take_backlog(subscription, batch: list) -> None:
        with subscription.handle:
            while (taken := subscription.handle.take_message(subscription.msg_type, True)):
                batch.append((taken[1].get("received_timestamp") or 0, subscription, taken[0]))

    def on_message(subscription, data: bytes, info: dict) -> None:
        # As the monitor: this message and both queues' backlog, in receive order.
        batch = [(info.get("received_timestamp") or 0, subscription, data)]
        take_backlog(speed, batch)
        take_backlog(direction, batch)
        batch.sort(key=lambda item: item[0])
        for _, source, payload in batch:
            if source is speed:
                out.publish(payload)
            else:
                latest["direction"] = payload

    speed = node.create_subscription(
        Float64, "wind/speed", lambda data, info: on_message(speed, data, info), qos,
        event_callbacks=events, raw=True)
    direction = node.create_subscription(
        Float64, "wind/direction", lambda data, info: on_message(direction, data, info), qos,
        event_callbacks=events, raw=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def run_dashboard(record: str) -> None:
    """A dashboard: one subscription, the fleet message. Appends a line per message to
    ``record``: the pair it names (speed cycle), the time the monitor's middleware wrote
    it (its source time stamp), the time this process's middleware received it and the
    time this callback ran [ns, CLOCK_REALTIME, as the sender's time.time_ns()]."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64MultiArray

    from cable_gallop_ros.outputs import FLEET_DATA_OFFSET, FLEET_FIELDS, FLEET_TOPIC

    rclpy.init(args=sys.argv)
    node = rclpy.create_node("dashboard")
    margin, critical = FLEET_FIELDS.index("margin"), FLEET_FIELDS.index("critical_speed")
    out = open(record, "a", encoding="utf-8")  # noqa: SIM115 - closed at the end

    def on_fleet(data: bytes, info: dict) -> None:
        called = time.time_ns()
        row = deserialize_message(data, Float64MultiArray).data[FLEET_DATA_OFFSET:]
        cycle = int(round((row[critical] - row[margin] - SPEED_BASE) / SPEED_STEP))
        out.write(f"{cycle} {info.get('source_timestamp') or 0} "
                  f"{info.get('received_timestamp') or 0} {called}\n")
        out.flush()

    node.create_subscription(Float64MultiArray, f"/monitor/{FLEET_TOPIC}", on_fleet, 100,
                             raw=True)
    print("dashboard up", flush=True)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        out.close()
        node.destroy_node()
        rclpy.try_shutdown()


def _params_file(folder: Path, model: Path, stays: int) -> Path:
    names = [f"stay{k:04d}" for k in range(stays)]
    lines = ["/**/gallop_monitor:", "  ros__parameters:",
             f"    stay_names: [{', '.join(names)}]", "    stays:"]
    for k, name in enumerate(names):
        bearing = (90.0 + 360.0 * k / stays) % 360.0
        lines += [f"      {name}:", f"        model_file: {model}",
                  f"        chord_bearing_deg: {bearing!r}"]
    lines += ["    window: 0.0", "    diagnostics_period: 1.0"]
    path = folder / f"params_{stays}.yaml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _start(command: list[str], env: dict, log: Path) -> subprocess.Popen:
    handle = open(log, "w", encoding="utf-8")  # noqa: SIM115 - closed with the process
    return subprocess.Popen(command, env=env, stdout=handle, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL)


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return math.nan


def _spread(values: list[float], fmt: str = "{:.3f}") -> str:
    """min / median / max."""
    if not values:
        return "n/a"
    return " / ".join(fmt.format(v) for v in (min(values), statistics.median(values),
                                              max(values)))


def _import_ms(env: dict) -> float:
    """Cumulative import time of cable_gallop_ros.node [ms], best of 5."""
    best = math.inf
    for _ in range(5):
        result = subprocess.run([sys.executable, "-X", "importtime", "-c",
                                 "import cable_gallop_ros.node"], env=env,
                                capture_output=True, text=True, check=True)
        line = [x for x in result.stderr.splitlines() if x.endswith("cable_gallop_ros.node")]
        best = min(best, int(line[-1].split("|")[1]) / 1000.0)
    return best


def _import_report(env: dict, folder: Path) -> str:
    """The import time from source as here, and with bytecode as an installed package
    has it (compiled into a private cache first: the source tree stays clean)."""
    compiled = {k: v for k, v in env.items() if k != "PYTHONDONTWRITEBYTECODE"}
    compiled["PYTHONPYCACHEPREFIX"] = str(folder / "pycache")
    subprocess.run([sys.executable, "-c", "import cable_gallop_ros.node"], env=compiled,
                   check=True)
    source = "" if env.get("PYTHONDONTWRITEBYTECODE") is None else (
        f", {_import_ms(env):.0f} ms compiling the package's source (PYTHONDONTWRITEBYTECODE)")
    return (f"import cable_gallop_ros.node (python -X importtime, best of 5): "
            f"{_import_ms(compiled):.0f} ms with bytecode{source}")


class Listener:
    """This process's node: feeds wind, counts outputs, times the fleet messages."""

    def __init__(self, stays: int, sample: list[int]) -> None:
        import rclpy
        from rclpy.qos import QoSProfile, qos_profile_sensor_data
        from std_msgs.msg import Float64, String

        from cable_gallop_ros.outputs import OUTPUT_TOPICS

        self.rclpy = rclpy
        self.node = rclpy.create_node(f"bench_listener_{stays}")
        node = self.node
        self.sample = sample
        self.counts: dict[str, int] = {}
        self.alerts: list[str] = []
        self.diagnostics: list[bytes] = []  # the latest arrays (the node publishes two kinds)

        def counter(topic: str):
            self.counts[topic] = 0

            def count(_data) -> None:
                self.counts[topic] += 1
            return count

        sensor = QoSProfile(depth=10, reliability=qos_profile_sensor_data.reliability)
        self.wind = {
            who: (node.create_publisher(Float64, f"/{who}/wind/direction", sensor),
                  node.create_publisher(Float64, f"/{who}/wind/speed", sensor))
            for who in ("monitor", "baseline")}
        self.topics = [f"/monitor/stay{k:04d}/{t}" for k in sample for t in OUTPUT_TOPICS]
        for topic in self.topics:
            node.create_subscription(Float64, topic, counter(topic), 100, raw=True)
        node.create_subscription(Float64, "/baseline/relay", counter("/baseline/relay"), 100,
                                 raw=True)
        latched = QoSProfile(depth=1)
        latched.durability = 1  # transient local
        node.create_subscription(String, "/monitor/alerts",
                                 lambda msg: self.alerts.append(msg.data), latched)
        from diagnostic_msgs.msg import DiagnosticArray

        def keep(data: bytes) -> None:
            self.diagnostics = [*self.diagnostics[-3:], data]

        node.create_subscription(DiagnosticArray, "/diagnostics", keep, 10, raw=True)

    def spin_until(self, condition, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not condition() and time.monotonic() < deadline:
            self.rclpy.spin_once(self.node, timeout_sec=0.01)
        return bool(condition())

    def pairs_evaluated(self) -> int:
        """The monitor's anemometer status: speed-direction pairs (latest /diagnostics)."""
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.serialization import deserialize_message

        for data in reversed(self.diagnostics):
            for status in deserialize_message(data, DiagnosticArray).status:
                if status.name.endswith(": anemometer"):
                    return int({kv.key: kv.value for kv in status.values}
                               ["speed-direction pairs"])
        return 0

    def feed(self, who: str, seconds: float, first: int) -> list[tuple[int, int]]:
        """20 Hz wind to ``who`` for ``seconds``; (pair number, send time [ns]) of each."""
        from std_msgs.msg import Float64

        direction_pub, speed_pub = self.wind[who]
        sent = []
        start = time.monotonic()
        for k in range(first, first + int(seconds * RATE)):
            due = start + (k - first) / RATE
            while (remaining := due - time.monotonic()) > 0:
                self.rclpy.spin_once(self.node, timeout_sec=remaining)
            direction_pub.publish(Float64(data=DIRECTION))
            message = Float64(data=SPEED_BASE + SPEED_STEP * (k % SPEED_CYCLE))
            sent.append((k, time.time_ns()))  # the pair is complete with its speed
            speed_pub.publish(message)
        self.spin_until(lambda: False, 0.5)  # the last outputs arrive
        return sent


def _bench_layout(stays: int, args, env: dict, folder: Path, model: Path) -> dict:
    from cable_gallop_ros import parameters
    from cable_gallop_ros.node_publishing import EAGER_STAYS
    from cable_gallop_ros.outputs import FLEET_TOPIC
    from cable_gallop_ros.session import OutputSchedule

    sample = sorted({0, stays - 1, *range(0, stays, max(1, stays // 6))})
    listener = Listener(stays, sample)
    params = _params_file(folder, model, stays)
    started = time.time()
    # --realtime: the monitor under SCHED_FIFO, as a latency-critical node is deployed
    # (`chrt --fifo 10 ros2 run ...`; needs CAP_SYS_NICE): what is left is the node's own.
    prefix = ["chrt", "--fifo", "10"] if args.realtime else []
    monitor = _start([*prefix, sys.executable, "-m", "cable_gallop_ros.node", "--ros-args",
                      "-r", "__ns:=/monitor", "--params-file", str(params)], env,
                     folder / f"monitor_{stays}.log")
    result: dict = {"stays": stays}
    baseline = dashboard = None
    try:
        if not listener.spin_until(lambda: bool(listener.alerts), 60.0):
            raise RuntimeError(f"the monitor with {stays} stays did not come up: "
                               + (folder / f"monitor_{stays}.log").read_text()[-2000:])
        # Started once the monitor is up, so that the monitor's start-up is its own.
        baseline = _start([sys.executable, str(Path(__file__).resolve()), "--baseline",
                           "--ros-args", "-r", "__ns:=/baseline"], env,
                          folder / f"baseline_{stays}.log")
        record = folder / f"dashboard_{stays}.txt"
        record.write_text("", encoding="utf-8")
        dashboard = _start([sys.executable, str(Path(__file__).resolve()), "--dashboard",
                            str(record)], env, folder / f"dashboard_{stays}.log")
        last = f"/monitor/stay{stays - 1:04d}/beta"
        listener.spin_until(lambda: listener.node.count_publishers(last) > 0, 60.0)
        log_path = folder / f"monitor_{stays}.log"
        # The node's stream may lag behind its alert and topics; a small fleet logs no
        # "topics of all" (every topic exists at ready).
        listener.spin_until(lambda: "monitoring " in log_path.read_text(encoding="utf-8")
                            and (stays <= EAGER_STAYS or "topics of all " in log_path.read_text(
                                encoding="utf-8")), 10.0)
        log = log_path.read_text(encoding="utf-8")
        result["ready_s"] = _logged_at(log, "monitoring ") - started
        result["topics_s"] = _logged_at(log, "topics of all ", result["ready_s"]
                                        + started) - started
        # Every input and output matched before the load starts.
        listener.spin_until(lambda: all(
            pub.get_subscription_count() for pair in listener.wind.values() for pub in pair)
            and listener.node.count_subscribers(f"/monitor/{FLEET_TOPIC}") > 0, 20.0)
        listener.spin_until(lambda: False, 1.0)
        rate = parameters.BY_NAME["output_rate"].default
        rounds = []
        latencies: list[tuple[float, float]] = []
        first = 0
        for _ in range(args.rounds):
            row = {}
            for who in ("monitor", "baseline"):
                counts0 = dict(listener.counts)
                fleet0 = len(_dashboard_lines(record))
                pairs0 = listener.pairs_evaluated()
                cpu0 = {p: _cpu_seconds(p.pid) for p in (monitor, baseline)}
                wall0 = time.monotonic()
                sent = listener.feed(who, args.seconds, first)
                first = sent[-1][0] + 1
                wall = time.monotonic() - wall0
                row[who] = {name: (_cpu_seconds(p.pid) - cpu0[p]) / wall
                            for name, p in (("monitor", monitor), ("baseline", baseline))}
                if who == "baseline":
                    relayed = listener.counts["/baseline/relay"] - counts0["/baseline/relay"]
                    row["baseline_delivery"] = relayed / len(sent)
                    continue
                listener.spin_until(lambda: False, 1.2)  # a /diagnostics after the phase
                row["pairs"] = (listener.pairs_evaluated() - pairs0) / len(sent)
                schedule = OutputSchedule(rate)
                due = sum(schedule.due(t, False) for _, t in sent)
                fleet = _dashboard_lines(record)[fleet0:]
                row["fleet"] = len(fleet) / due
                row["stay_topics"] = min(
                    (listener.counts[t] - counts0[t]) / due for t in listener.topics)
                latencies += _latencies(fleet, dict(sent))
            rounds.append(row)
        if args.latency_seconds > 0:  # the monitor alone, for enough fleet messages
            fleet0 = len(_dashboard_lines(record))
            sent = listener.feed("monitor", args.latency_seconds, first)
            latencies += _latencies(_dashboard_lines(record)[fleet0:], dict(sent))
        result["rounds"] = rounds
        result["latencies"] = latencies
        result["rss_mb"] = _rss_mb(monitor.pid)
        result["due_per_phase"] = due
    finally:
        _stop(monitor)
        for process in (baseline, dashboard):
            if process is not None:
                _stop(process)
        listener.node.destroy_node()
    return result


def _logged_at(log: str, text: str, default: float | None = None) -> float:
    """The time stamp [s since the epoch] of the node's first log line holding ``text``
    (rclpy's "[INFO] [seconds.nanoseconds] [name]: ..." format)."""
    for line in log.splitlines():
        if text in line:
            return float(line.split("] [", 1)[1].split("]", 1)[0])
    if default is None:
        raise RuntimeError(f"the node never logged {text!r}:\n{log[-2000:]}")
    return default


def _dashboard_lines(record: Path) -> list[tuple[int, int, int, int]]:
    """(pair cycle, source time, receive time, callback time [ns]) of every fleet message
    the dashboard has written so far (a partly written last line is left out)."""
    text = record.read_text(encoding="utf-8")
    return [tuple(int(x) for x in line.split()) for line in text.splitlines()[
        : text.count("\n")] if line]


def _latencies(fleet, send_time: dict[int, int]) -> list[tuple[float, float, float]]:
    """(to the monitor publishing it, to the dashboard's middleware, to its callback)
    [ms] for each fleet message, from sending the speed of the pair it shows (window 0:
    the latest pair)."""
    out = []
    for cycle, source, received, called in fleet:
        candidates = [k for k in send_time if k % SPEED_CYCLE == cycle
                      and send_time[k] <= called]
        if candidates:
            sent = send_time[max(candidates)]
            out.append(tuple((t - sent) / 1e6 if t else math.nan
                             for t in (source, received, called)))
    return out


def _bench_latency(env: dict, folder: Path, model: Path) -> dict[str, list[float]]:
    """[ms] from each speed message to the margin topic and to the fleet message: one
    stay, every pair published (output_rate 0), LATENCY_RATE pairs per second."""
    import rclpy
    from rclpy.qos import QoSProfile, qos_profile_sensor_data
    from std_msgs.msg import Float64, Float64MultiArray

    node = rclpy.create_node("bench_latency")
    received: dict[str, list[int]] = {"fleet": [], "margin": []}
    for key, msg_type, topic in (("fleet", Float64MultiArray, "/latency/fleet"),
                                 ("margin", Float64, "/latency/stay0000/margin")):
        node.create_subscription(
            msg_type, topic, lambda _data, key=key: received[key].append(
                time.perf_counter_ns()), 100, raw=True)
    sensor = QoSProfile(depth=10, reliability=qos_profile_sensor_data.reliability)
    direction = node.create_publisher(Float64, "/latency/wind/direction", sensor)
    speed = node.create_publisher(Float64, "/latency/wind/speed", sensor)
    monitor = _start([sys.executable, "-m", "cable_gallop_ros.node", "--ros-args", "-r",
                      "__ns:=/latency", "--params-file", str(_params_file(folder, model, 1)),
                      "-p", "output_rate:=0.0"], env, folder / "latency.log")

    def spin(seconds: float, until=lambda: False) -> None:
        end = time.monotonic() + seconds
        while not until() and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.001)

    out: dict[str, list[float]] = {"fleet": [], "margin": []}
    try:
        spin(30.0, lambda: speed.get_subscription_count() > 0
             and node.count_publishers("/latency/fleet") > 0)
        spin(1.0)
        for k in range(LATENCY_PAIRS + 25):  # the first 25 warm the path up
            before = {key: len(v) for key, v in received.items()}
            direction.publish(Float64(data=DIRECTION))
            sent = time.perf_counter_ns()
            speed.publish(Float64(data=SPEED_BASE))
            end = time.monotonic() + 1.0 / LATENCY_RATE
            spin(1.0 / LATENCY_RATE, lambda before=before: all(
                len(received[key]) > before[key] for key in received))
            for key, times in received.items():
                if len(times) > before[key] and k >= 25:
                    out[key].append((times[before[key]] - sent) / 1e6)
            spin(end - time.monotonic())
    finally:
        _stop(monitor)
        node.destroy_node()
    return {key: sorted(values) for key, values in out.items()}


def _percentiles(values: list[float]) -> str:
    """p50, p99 and max of sorted ``values``."""
    if not values:
        return "none received"
    p99 = values[min(len(values) - 1, int(0.99 * len(values)))]
    return (f"p50 {values[len(values) // 2]:.2f} ms, p99 {p99:.2f} ms, max "
            f"{values[-1]:.2f} ms")


def _report(result: dict, rate: float) -> None:
    n = result["stays"]
    rounds = result["rounds"]
    print(f"\n{n} stays (all assessed), 20 Hz wind, output rate {rate:g} Hz, "
          f"{len(rounds)} rounds (min / median / max):")
    print(f"  start-up: ready {result['ready_s']:.2f} s, every stay's topics "
          f"{result['topics_s']:.2f} s after start; RSS {result['rss_mb']:.0f} MB")
    for phase in ("monitor", "baseline"):
        print(f"  load on the {phase}: monitor "
              f"{_spread([r[phase]['monitor'] for r in rounds])} cores, baseline "
              f"{_spread([r[phase]['baseline'] for r in rounds])} cores")
    ratio = [r["monitor"]["monitor"] / r["baseline"]["baseline"] for r in rounds
             if r["baseline"]["baseline"] > 0]
    print(f"  monitor / baseline CPU under load: {_spread(ratio, '{:.2f}')}")
    print(f"  delivery: pairs evaluated {_spread([r['pairs'] for r in rounds], '{:.1%}')}, "
          f"fleet {_spread([r['fleet'] for r in rounds], '{:.1%}')}, per-stay topics "
          f"(worst sampled) {_spread([r['stay_topics'] for r in rounds], '{:.1%}')} of "
          f"{result['due_per_phase']} due per phase; baseline relay "
          f"{_spread([r['baseline_delivery'] for r in rounds], '{:.1%}')}")
    lat = result["latencies"]
    print(f"  latency wind -> fleet message over {len(lat)} messages: published by the "
          f"monitor {_percentiles(sorted(x[0] for x in lat))}; received by the dashboard's "
          f"middleware {_percentiles(sorted(x[1] for x in lat))}; in its callback "
          f"{_percentiles(sorted(x[2] for x in lat))}")
    transport = sorted(r - p for p, r, _ in lat if math.isfinite(r - p))
    print(f"  transport, fleet message published -> dashboard's middleware: "
          f"{_percentiles(transport)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="per phase")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--stays", default="1,272,1000")
    parser.add_argument("--latency-seconds", type=float, default=60.0,
                        help="a last phase of wind to the monitor alone, for the latency")
    parser.add_argument("--realtime", action="store_true",
                        help="run the monitor under SCHED_FIFO priority 10 (chrt)")
    parser.add_argument("--baseline", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--dashboard", help=argparse.SUPPRESS)
    args, _ros_args = parser.parse_known_args()
    if args.baseline:
        run_baseline()
        return
    if args.dashboard:
        run_dashboard(args.dashboard)
        return

    from cable_gallop_ros.ros_tools import use_private_ros_graph

    env = use_private_ros_graph()
    print(f"machine load average {os.getloadavg()[0]:.2f} on "
          f"{os.cpu_count()} cores (other processes share it)")
    folder = Path(tempfile.mkdtemp(prefix="bench_node_"))
    print(_import_report(env, folder))
    from cable_gallop_ros import parameters
    from cable_gallop_ros.config import load_cable
    from cable_gallop_ros.model_file import save_model
    from cable_gallop_ros.precompute import build_model

    model = folder / "seed_2c.model.json"
    save_model(build_model(load_cable(REPO / "config/cables/seed_2c.yaml")), model)

    import rclpy

    rclpy.init()
    try:
        latency = _bench_latency(env, folder, model)
        print(f"\nlatency, 1 stay, every pair published, {LATENCY_RATE:g} Hz: wind -> margin "
              f"over {len(latency['margin'])} of {LATENCY_PAIRS} pairs: "
              f"{_percentiles(latency['margin'])}; wind -> fleet over "
              f"{len(latency['fleet'])}: {_percentiles(latency['fleet'])}")
        for stays in (int(x) for x in args.stays.split(",")):
            _report(_bench_layout(stays, args, env, folder, model),
                    parameters.BY_NAME["output_rate"].default)
    finally:
        rclpy.try_shutdown()
    print(f"\nmachine load average {os.getloadavg()[0]:.2f}; logs in {folder}")


if __name__ == "__main__":
    main()
