"""Benchmark: many accelerometers into gallop_monitor nodes, against plain rclpy.

Run:  python benchmarks/bench_vibration_node.py [--stays 272] [--rate 100] [--seconds 10]
      [--rounds 3] [--window 10800] [--nodes 1] [--groups 1] [--poll-period S]

Real processes over DDS on a private domain (localhost discovery), all alive in one
run: the monitor with N stays, each with one accelerometer (sensor_msgs/msg/Imu on
``accel/stay<k>``, header stamp = send time), and a baseline: a plain rclpy node with
the same N Imu subscriptions (the same QoS, messages deserialised by rclpy, a callback
that counts). ``--nodes K`` splits the stays into K monitor nodes (shards, namespaces
/monitor0 ... with ``diagnostics_use_fqn: true``) and K baseline nodes, each a process.
In each round this process publishes N x rate Imu messages per second (pre-serialised
CDR, published raw; ``--groups G`` spreads the stays over the sampling period in G
groups, 1 = all together as from one data logger) to the monitors for S seconds, then
to the baselines for S seconds, and reads every process's CPU time from /proc over each
phase.

Printed per round: the messages sent per second, the share each side handled (the
monitors' own counts from their input-transport statuses, the baselines' from counter
topics), the share the monitors counted as lost (sequence gaps), and the cores each
side used (summed over its processes); the ratio monitor / baseline. With several nodes
the statuses of all of them, as collected from /diagnostics, are checked against the
diagnostic_aggregator analyzers of the layout (diagnostic_groups): each in exactly one
group. With the default 3 h window no analysis window falls due during a run: the
figures are the streaming cost (receive, record-free validation, binning). ``--window
8`` makes every stay cut a window every 8 s of its phase (the analysis on the worker
thread included; such windows are far too short for a meaningful identification, the
cost is what is measured; the window must be shorter than a phase, as the pause between
phases is a gap that restarts it). The machine is shared: figures vary between runs; the
paired phases are what to compare.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_node import _cpu_seconds, _spread, _start, _stop  # noqa: E402

from cable_gallop_ros.node_publishing import EAGER_STAYS  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
COUNT_TOPIC = "/baseline/count"  # + the baseline's index


def run_baseline(first: int, stays: int, index: int) -> None:
    """The baseline ``index``: plain Imu subscriptions (deserialised) of the stays
    ``first`` ... ``first + stays - 1``, a callback that counts, the count published
    every second."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import QoSProfile, qos_profile_sensor_data
    from sensor_msgs.msg import Imu
    from std_msgs.msg import Float64

    rclpy.init(args=sys.argv)
    node = rclpy.create_node("baseline")
    qos = QoSProfile(depth=50, reliability=qos_profile_sensor_data.reliability,
                     durability=qos_profile_sensor_data.durability,
                     history=qos_profile_sensor_data.history)
    count = [0]

    def on_imu(msg: Imu) -> None:
        count[0] += 1

    subscriptions = [node.create_subscription(Imu, f"/baseline/accel/stay{k:04d}", on_imu,
                                              qos) for k in range(first, first + stays)]
    out = node.create_publisher(Float64, f"{COUNT_TOPIC}{index}", 10)
    node.create_timer(1.0, lambda: out.publish(Float64(data=float(count[0]))))
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        del subscriptions
        node.destroy_node()
        rclpy.try_shutdown()


def _params_file(folder: Path, model: Path, names: list[str], rate: float, window: float,
                 poll_period: float | None, index: int) -> Path:
    lines = ["/**/gallop_monitor:", "  ros__parameters:",
             f"    stay_names: [{', '.join(names)}]", "    input_queue_depth: 200",
             "    health_queue_depth: 1000", "    diagnostics_use_fqn: true"]
    if poll_period is not None:
        lines.append(f"    sensor_poll_period: {poll_period!r}")
    lines.append("    stays:")
    for name in names:
        lines += [f"      {name}:", f"        model_file: {model}", "        accelerometer:",
                  f"          topic: /accel/{name}", f"          rate: {rate!r}",
                  f"          window: {window!r}", f"          step: {window!r}",
                  # a short window analysed at a faster output rate: at least the 64
                  # samples a window needs (sensors.accelerometer.MIN_WINDOW_SAMPLES)
                  f"          output_rate: {max(2.0, 64.0 / window)!r}",
                  # windows of a run that loses messages are analysed, not withheld
                  "          rate_tolerance: 0.5", "          max_missing: 0.5"]
    path = folder / f"params_vibration_{index}.yaml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


class Feeder:
    """This process's node: Imu publishers of both receivers, and the counters."""

    def __init__(self, stays: int, namespaces: list[str], baselines: int) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.event_handler import PublisherEventCallbacks
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import Imu
        from std_msgs.msg import Float64, String

        from cable_gallop_ros.bag.encoding import encode_imu

        self.rclpy = rclpy
        self.encode = encode_imu
        self.node = rclpy.create_node("vibration_feeder")
        # No QoS-event handlers on the feeder's publishers: each is a waitable every
        # spin of this process would visit (as the monitor's outputs have none), and the
        # feeder must load the machine as little as the sensors' own computers would.
        quiet = PublisherEventCallbacks(use_default_callbacks=False)
        self.publishers_of = {
            who: [self.node.create_publisher(Imu, f"{prefix}/accel/stay{k:04d}",
                                             qos_profile_sensor_data, event_callbacks=quiet)
                  for k in range(stays)]
            for who, prefix in (("monitor", ""), ("baseline", "/baseline"))}
        # Per status name (every node's), its latest counters: messages received,
        # windows analysed, messages counted lost
        self._counters: dict[str, dict[str, int]] = {}
        self._baseline_counts = [0] * baselines
        self.alerts: dict[str, list] = {namespace: [] for namespace in namespaces}
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics,
                                      100)
        for index in range(baselines):
            self.node.create_subscription(
                Float64, f"{COUNT_TOPIC}{index}",
                lambda msg, index=index: self._baseline_counts.__setitem__(index,
                                                                           int(msg.data)),
                10)
        for namespace, alerts in self.alerts.items():
            self.node.create_subscription(String, f"{namespace}/alerts", alerts.append,
                                          _latched())

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            self._counters[status.name] = {
                "received": int(values.get("received accelerometer messages", 0)),
                "windows": int(values.get("windows analysed", 0))
                if status.name.endswith(" vibration") else 0,
                "lost": sum(int(v) for k, v in values.items()
                            if k.endswith("lost (sequence gaps)"))
                if status.name.endswith(" vibration") else 0}

    def _total(self, what: str) -> int:
        return sum(counters[what] for counters in self._counters.values())

    @property
    def received(self) -> dict[str, int]:
        """Messages handled so far: by all monitors, by all baselines."""
        return {"monitor": self._total("received"), "baseline": sum(self._baseline_counts)}

    @property
    def windows(self) -> int:
        """Windows analysed by the monitors, over every stay."""
        return self._total("windows")

    @property
    def lost(self) -> int:
        """Messages the monitors counted as lost (sequence numbers), over every stay."""
        return self._total("lost")

    @property
    def status_names(self) -> list[str]:
        """Every status name seen on /diagnostics."""
        return sorted(self._counters)

    def spin_until(self, condition, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if condition():
                return True
            self.rclpy.spin_once(self.node, timeout_sec=0.05)
        return condition()

    def feed(self, who: str, seconds: float, rate: float, groups: int = 1) -> int:
        """Publish one message per topic every 1/rate s for ``seconds``, the topics in
        ``groups`` groups spread over the period (1: all at once, as from one data
        logger sampling every channel together); messages sent."""
        publishers = self.publishers_of[who]
        shares = [publishers[g::groups] for g in range(groups)]
        step = 1.0 / (rate * groups)
        sent = 0
        start = time.monotonic()
        tick = start
        k = 0
        while tick - start < seconds:
            stamp = time.time_ns()
            value = 0.01 * ((k // groups % 50) - 25)
            data = self.encode(stamp, "imu", (0.1, value, -value), 1e-6)
            for publisher in shares[k % groups]:
                publisher.publish(data)
            sent += len(shares[k % groups])
            k += 1
            tick += step
            # The counters' subscriptions once per tick, then sleep to the next tick
            self.rclpy.spin_once(self.node, timeout_sec=0.0)
            if (wait := tick - time.monotonic()) > 0:
                time.sleep(wait)
        return sent


def _peak_rss_mb(pid: int) -> float:
    """The process's peak resident set (VmHWM) [MB], nan when it cannot be read."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def _latched():
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stays", type=int, default=272)
    parser.add_argument("--rate", type=float, default=100.0, help="Hz per accelerometer")
    parser.add_argument("--seconds", type=float, default=10.0, help="per phase")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--window", type=float, default=10800.0, help="analysis window [s]")
    parser.add_argument("--groups", type=int, default=1,
                        help="the accelerometers publish in this many groups spread over "
                        "the sampling period (default 1: all together)")
    parser.add_argument("--poll-period", type=float,
                        help="the monitor's sensor_poll_period [s] (default: its default)")
    parser.add_argument("--nodes", type=int, default=1,
                        help="monitor nodes (processes) the stays are split between")
    parser.add_argument("--baseline", help=argparse.SUPPRESS)
    args, _ros_args = parser.parse_known_args()
    if args.baseline is not None:
        run_baseline(*(int(v) for v in args.baseline.split(",")))
        return

    from cable_gallop_ros.ros_tools import use_private_ros_graph

    env = use_private_ros_graph()
    print(f"machine load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores "
          "(other processes share it)")
    folder = Path(tempfile.mkdtemp(prefix="bench_vibration_node_"))
    from cable_gallop_ros.config import load_cable
    from cable_gallop_ros.model_file import save_model
    from cable_gallop_ros.precompute import build_model

    model = folder / "seed_2c.model.json"
    save_model(build_model(load_cable(REPO / "config/cables/seed_2c.yaml")), model)
    names = [f"stay{k:04d}" for k in range(args.stays)]
    cuts = [round(j * args.stays / args.nodes) for j in range(args.nodes + 1)]
    shards = [names[cuts[j]:cuts[j + 1]] for j in range(args.nodes)]
    namespaces = ["/monitor"] if args.nodes == 1 else [f"/monitor{j}" for j in
                                                       range(args.nodes)]

    import rclpy

    from cable_gallop_ros.diagnostic_groups import analyzers, matching_analyzers

    rclpy.init()
    feeder = Feeder(args.stays, namespaces, args.nodes)
    monitors, baselines, logs = [], [], []
    for j, (namespace, shard) in enumerate(zip(namespaces, shards)):
        params = _params_file(folder, model, shard, args.rate, args.window,
                              args.poll_period, j)
        logs.append(folder / f"monitor{j}.log")
        monitors.append(_start([sys.executable, "-m", "cable_gallop_ros.node", "--ros-args",
                                "-r", f"__ns:={namespace}", "--params-file", str(params)],
                               env, logs[-1]))
        baselines.append(_start([sys.executable, str(Path(__file__).resolve()), "--baseline",
                                 f"{cuts[j]},{len(shard)},{j}", "--ros-args", "-r",
                                 f"__ns:=/baseline{j}"], env, folder / f"baseline{j}.log"))
    processes = {"monitor": monitors, "baseline": baselines}
    rows = []
    try:
        if not feeder.spin_until(lambda: all(feeder.alerts.values()), 180.0):
            raise RuntimeError("a monitor did not come up: "
                               + "\n".join(log.read_text()[-1000:] for log in logs))
        every = [p for pair in feeder.publishers_of.values() for p in pair]
        feeder.spin_until(lambda: all(p.get_subscription_count() for p in every), 60.0)
        # A large fleet's per-stay output topics are created after the node is ready, in
        # slices (node_publishing.EAGER_STAYS): the steady state starts when all exist.
        if not feeder.spin_until(lambda: all(
                "topics of all" in log.read_text() or len(shard) <= EAGER_STAYS
                for log, shard in zip(logs, shards)), 300.0):
            raise RuntimeError("a monitor did not create its topics: "
                               + "\n".join(log.read_text()[-1000:] for log in logs))
        feeder.spin_until(lambda: False, 2.0)

        def cpu_seconds() -> dict[str, float]:
            return {who: sum(_cpu_seconds(p.pid) for p in group)
                    for who, group in processes.items()}

        for _ in range(args.rounds):
            row = {}
            for who in ("monitor", "baseline"):
                feeder.spin_until(lambda: False, 1.5)  # counters of the previous phase
                received0 = dict(feeder.received)
                lost0 = feeder.lost
                own0 = time.process_time()
                cpu0 = cpu_seconds()
                per_process0 = [_cpu_seconds(p.pid) for p in processes[who]]
                wall0 = time.monotonic()
                sent = feeder.feed(who, args.seconds, args.rate, args.groups)
                wall = time.monotonic() - wall0
                cpu = {name: (value - cpu0[name]) / wall
                       for name, value in cpu_seconds().items()}
                busiest = max(_cpu_seconds(p.pid) - c0 for p, c0 in
                              zip(processes[who], per_process0)) / wall
                feeder.spin_until(lambda: False, 1.5)  # the counters after the phase
                handled = (feeder.received[who] - received0[who]) / sent
                feeder_cores = (time.process_time() - own0) / wall
                row[who] = {"sent_rate": sent / wall, "cores": cpu[who],
                            "busiest_process": busiest,
                            "feeder_cores": feeder_cores,
                            # the messages the monitors count as lost (their shedding and
                            # the middleware's), against all they did not handle
                            "lost_counted": (feeder.lost - lost0) / sent
                            if who == "monitor" else float("nan"),
                            "handled": handled,
                            # CPU per message handled [us]: the fair comparison when a
                            # receiver cannot keep up and drops part of the load
                            "us_per_message": 1e6 * cpu[who] * wall / max(1.0, handled * sent)}
            rows.append(row)
            m, b = row["monitor"], row["baseline"]
            print(f"round: monitor {m['cores']:.3f} cores ({m['sent_rate']:.0f} msg/s sent, "
                  f"{100 * m['handled']:.1f} % handled); baseline {b['cores']:.3f} cores "
                  f"({b['sent_rate']:.0f} msg/s, {100 * b['handled']:.1f} %); ratio "
                  f"{m['cores'] / b['cores']:.2f}; per message handled "
                  f"{m['us_per_message']:.1f} / {b['us_per_message']:.1f} us; monitor "
                  f"counted {100 * m['lost_counted']:.2f} % lost; feeder "
                  f"{m['feeder_cores']:.2f} cores", flush=True)
        peak = {who: max(_peak_rss_mb(p.pid) for p in group)
                for who, group in processes.items()}
    finally:
        for process in monitors + baselines:
            _stop(process)
        feeder.node.destroy_node()
        rclpy.try_shutdown()
    print(f"\n{args.stays} accelerometers at {args.rate:g} Hz in {args.groups} group(s), "
          f"{args.nodes} monitor node(s), window {args.window:g} s, "
          f"{args.rounds} rounds of {args.seconds:g} s (min / median / max):")
    for who in ("monitor", "baseline"):
        print(f"  {who}: cores {_spread([r[who]['cores'] for r in rows])}, handled "
              f"{_spread([100 * r[who]['handled'] for r in rows], '{:.1f}')} %, sent "
              f"{_spread([r[who]['sent_rate'] for r in rows], '{:.0f}')} msg/s, CPU per "
              f"message handled {_spread([r[who]['us_per_message'] for r in rows], '{:.1f}')}"
              " us" + (f", busiest process "
                       f"{_spread([r[who]['busiest_process'] for r in rows])} cores"
                       if args.nodes > 1 else ""))
    cores = [r["monitor"]["cores"] / r["baseline"]["cores"] for r in rows]
    per_message = [r["monitor"]["us_per_message"] / r["baseline"]["us_per_message"]
                   for r in rows]
    print(f"  ratio monitor / baseline: cores {_spread(cores, '{:.2f}')}, CPU per message "
          f"handled {_spread(per_message, '{:.2f}')}")
    print(f"  lost as counted by the monitor (sequence gaps): "
          f"{_spread([100 * r['monitor']['lost_counted'] for r in rows], '{:.2f}')} % of "
          f"those sent; the feeder (this process) "
          f"{_spread([r['monitor']['feeder_cores'] for r in rows], '{:.2f}')} cores")
    print(f"  windows analysed by the monitor: {feeder.windows}")
    print(f"  peak RSS (VmHWM) of a process: monitor {peak['monitor']:.0f} MB, baseline "
          f"{peak['baseline']:.0f} MB (the rings of {args.window:g} s windows are touched as "
          "they fill: a run shorter than the window shows the streaming part; "
          "bench_vibration_memory.py has the full window)")
    # The layout's /diagnostics, grouped as diagnostic_aggregator would
    groups = analyzers({f"Shard {j}": namespace for j, namespace in enumerate(namespaces)})
    seen = [name for name in feeder.status_names if name.startswith(tuple(namespaces))]
    placed = [len(matching_analyzers(groups, name)) for name in seen]
    print(f"  /diagnostics: {len(seen)} statuses from {len(namespaces)} node(s); in exactly "
          f"one diagnostic_aggregator group: {sum(n == 1 for n in placed)}")
    print(f"machine load average {os.getloadavg()[0]:.2f}; logs in {folder}")


if __name__ == "__main__":
    main()
