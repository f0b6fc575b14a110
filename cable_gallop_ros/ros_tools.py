"""rclpy helpers of the command line: the wind publisher, the bag player (as ``ros2 bag
play`` behaves), the private-graph environment, the demo run (the recorder is
:mod:`recorder`).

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
import threading
import time
from collections.abc import Collection
from pathlib import Path

from .errors import UserError
from .outputs import ALERTS_TOPIC, output_topic
from .package_data import package_file
from .wind_source import WindRecipe, generate


def publish_wind(
    node,
    recipe: WindRecipe,
    speed_topic: str,
    direction_topic: str,
    message_type: str = "Float64",
    wait=time.sleep,
    should_stop=None,
    wait_for_subscribers: float = 0.0,
) -> int:
    """Publish ``recipe`` in real time from ``node``; returns the samples sent.

    Args:
        node: an rclpy node to publish from.
        recipe: the synthetic wind.
        speed_topic, direction_topic: topic names.
        message_type: "Float64" or "Float32".
        wait: callable(seconds) used between samples (e.g. to spin the node).
        should_stop: optional callable() -> bool checked every sample.
        wait_for_subscribers: wait up to this long [s] for a subscriber on both topics
            before the first sample (as `ros2 topic pub` does).
    """
    from std_msgs.msg import Float32, Float64

    msg_class = Float64 if message_type == "Float64" else Float32
    times, speeds, directions = generate(recipe)
    # Reliable: it matches the node's best-effort inputs and a default (reliable) echo alike.
    speed_pub = node.create_publisher(msg_class, speed_topic, 10)
    direction_pub = node.create_publisher(msg_class, direction_topic, 10)
    def stopped() -> bool:
        return should_stop is not None and should_stop()

    deadline = time.monotonic() + wait_for_subscribers
    while time.monotonic() < deadline and not stopped() and not (
        speed_pub.get_subscription_count() and direction_pub.get_subscription_count()
    ):
        wait(0.05)
    start = time.monotonic()
    sent = 0
    for t, v, d in zip(times, speeds, directions):
        while (remaining := start + t - time.monotonic()) > 0 and not stopped():
            wait(min(remaining, 0.02))
        if stopped():
            break
        # Direction first, so the speed it pairs with finds it.
        direction_pub.publish(msg_class(data=float(d)))
        speed_pub.publish(msg_class(data=float(v)))
        sent += 1
    return sent


def private_ros_environment(domain_id: int | str | None = None,
                            base: dict[str, str] | None = None) -> dict[str, str]:
    """The environment of a private ROS graph: one domain, discovery on this machine only.

    Args:
        domain_id: the ROS_DOMAIN_ID to use (default: a random one in 100..199, never the
            user's, so a private run cannot disturb a real graph).
        base: the environment to start from (default: this process's).

    ROS_LOCALHOST_ONLY (deprecated in Jazzy, and in conflict with the discovery range)
    is removed.
    """
    env = dict(os.environ if base is None else base)
    env["ROS_DOMAIN_ID"] = str(random.randint(100, 199) if domain_id is None else domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)
    return env


def use_private_ros_graph(domain_id: int | str | None = None) -> dict[str, str]:
    """Put this process on a private ROS graph (before rclpy.init); returns its environment
    (to hand to child processes)."""
    env = private_ros_environment(domain_id)
    os.environ.clear()
    os.environ.update(env)
    return env


class DemoError(UserError):
    """The demo could not run (the node did not come up, the bag could not be played)."""


#: Bag time [s] between two rows of the demo's margin table.
DEMO_ROW_PERIOD = 5.0
#: The demo prints a progress line each time this share of the bag has played.
DEMO_PROGRESS_STEP = 0.1


def _bag_span_ns(bag_path: Path) -> tuple[int, int] | None:
    """(first, last) log time [ns] of the bag from its summary sections, without reading
    its messages; None when a file has no summary statistics."""
    from mcap.reader import make_reader

    from .bag.reading import bag_files

    spans = []
    try:
        for file in bag_files(bag_path):
            with open(file, "rb") as stream:
                statistics = make_reader(stream).get_summary().statistics
            spans.append((statistics.message_start_time, statistics.message_end_time))
    except Exception:  # noqa: BLE001 - no or damaged summary: no progress estimate
        return None
    return (min(s for s, _ in spans), max(e for _, e in spans)) if spans else None


class DemoPrinter:
    """What the demo prints while it runs, for a person: a row of the stay's numbers every
    ``row_period`` s of bag time, a progress line every tenth of the bag (bag seconds played,
    wall time elapsed and remaining), the alerts as they come. ``echo`` takes each line."""

    HEADER = (f"# {'bag time [s]':>12}  {'stay':<12} {'level':<12} {'margin [m/s]':>12} "
              f"{'V [m/s]':>8} {'V_cr [m/s]':>10} {'utilization':>11}")

    def __init__(self, echo, stay: str, span_ns: tuple[int, int] | None, rate: float,
                 row_period: float = DEMO_ROW_PERIOD) -> None:
        self.echo, self.stay, self.rate, self.row_period = echo, stay, rate, row_period
        self.start_ns = span_ns[0] if span_ns else None
        self.duration = (span_ns[1] - span_ns[0]) / 1e9 if span_ns else None
        self.latest: dict[str, float] = {}
        self.level = "STALE"
        self.next_row = row_period
        self.next_progress = DEMO_PROGRESS_STEP
        self.wall_start: float | None = None

    def value(self, name: str, data: float) -> None:
        """The latest message of ``<stay>/<name>``."""
        self.latest[name] = data

    def levels(self, state: dict) -> None:
        """An ``alerts`` message: its changes, one line each; the stay's level."""
        self.level = state["levels"].get(self.stay, self.level)
        for change in state["changes"]:
            self.echo(f"# alert: {change['name']} {change['from']} -> {change['to']}: "
                      f"{change['reason']}")

    def playing(self) -> None:
        self.wall_start = time.monotonic()
        self.echo(self.HEADER)

    def clock(self, t_ns: int) -> None:
        """The bag's time has reached ``t_ns`` (/clock): print the rows and progress due."""
        if self.start_ns is None:
            self.start_ns = t_ns
        t = (t_ns - self.start_ns) / 1e9
        while t >= self.next_row:
            self.echo(self._row(self.next_row))
            self.next_row += self.row_period
        if self.duration and self.wall_start is not None:
            while t >= self.next_progress * self.duration and self.next_progress < 1.0 - 1e-9:
                elapsed = time.monotonic() - self.wall_start
                remaining = max(0.0, (self.duration - t) / self.rate)
                self.echo(f"# progress: {t:.0f} of {self.duration:.0f} s of the bag played; "
                          f"{elapsed:.0f} s elapsed, about {remaining:.0f} s to go")
                self.next_progress += DEMO_PROGRESS_STEP

    def _row(self, t: float) -> str:
        def shown(value: float | None, digits: int) -> str:
            return "n/a" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"

        margin = self.latest.get("margin")
        critical = self.latest.get("critical_speed")
        utilization = self.latest.get("utilization")
        speed = (utilization * critical if margin is not None and critical is not None
                 and utilization is not None else None)
        return (f"  {t:12.1f}  {self.stay:<12} {self.level:<12} {shown(margin, 2):>12} "
                f"{shown(speed, 2):>8} {shown(critical, 2):>10} {shown(utilization, 3):>11}")


def run_demo(model_path: Path, bag_path: Path, rate: float, namespace: str = "/bridge",
             stay: str = "seed_2c", echo=print, domain_id: str | None = None,
             should_stop=None) -> dict:
    """Start the node on ``model_path``, play ``bag_path`` into it, print what it says.

    The node runs as a separate process on a private ROS domain (``domain_id``, or a
    random one) with use_sim_time; the bag is played with /clock at ``rate`` times real
    time, so the node's averaging and timeouts run on the bag's clock. This process
    subscribes to the stay's topics and the alerts; ``echo`` (None: silent) gets each
    line a person reads (:class:`DemoPrinter`). Returns a summary of what arrived.
    ``should_stop`` (optional callable) ends it early, the node stopped as after the bag.

    Raises:
        DemoError: the node exited or did not come up, or playing the bag failed.
    """
    import threading

    env = use_private_ros_graph(domain_id)
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64, String

    printer = DemoPrinter(echo or (lambda line: None), stay, _bag_span_ns(bag_path), rate)
    command = [
        sys.executable, "-m", "cable_gallop_ros.node", "--ros-args",
        "--params-file", str(package_file("config/monitor.yaml")),
        "-r", f"__ns:={namespace}",
        "-p", f"stays.{stay}.model_file:={model_path}",
        "-p", "use_sim_time:=true",
    ]
    node_process = subprocess.Popen(command, env=env)
    received: dict[str, list[float]] = {"margin": [], "least_margin": [], "utilization": [],
                                        "critical_speed": []}
    alerts: list[dict] = []
    stopped = should_stop or (lambda: False)
    owns = not rclpy.ok()
    if owns:
        rclpy.init(args=[])
    listener = rclpy.create_node("cable_gallop_demo_echo")
    topic = output_topic(namespace, f"{stay}/margin")

    def on_value(msg, name: str) -> None:
        received[name].append(msg.data)
        printer.value(name, msg.data)

    def on_alert(msg) -> None:
        state = json.loads(msg.data)
        alerts.append(state)
        printer.levels(state)

    for name in received:
        listener.create_subscription(Float64, output_topic(namespace, f"{stay}/{name}"),
                                     lambda m, name=name: on_value(m, name), 1000)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    listener.create_subscription(String, output_topic(namespace, ALERTS_TOPIC), on_alert,
                                 latched)
    listener.create_subscription(
        Clock, "/clock", lambda m: printer.clock(m.clock.sec * 1_000_000_000 + m.clock.nanosec),
        clock_qos())
    played: dict = {}
    failure: list[BaseException] = []

    def play() -> None:
        try:
            played.update(play_bag(
                bag_path, rate=rate, clock_rate=DEFAULT_CLOCK_RATE, clock_all_topics=True,
                remap={"/wind/speed": f"{namespace}/wind/speed",
                       "/wind/direction": f"{namespace}/wind/direction"},
                should_stop=stopped))
        except Exception as exc:  # noqa: BLE001 - reported by the main thread
            failure.append(exc)

    try:
        deadline = time.monotonic() + 30.0
        while not alerts and time.monotonic() < deadline and not stopped():
            if node_process.poll() is not None:
                raise DemoError(f"the monitor node exited with status {node_process.returncode}")
            rclpy.spin_once(listener, timeout_sec=0.1)
        if not alerts and not stopped():
            raise DemoError("the monitor node did not come up within 30 s")
        duration = f" ({printer.duration:.0f} s of wind)" if printer.duration else ""
        printer.echo(f"# playing {bag_path}{duration} at {rate:g}x with /clock into the node; "
                     f"stay {stay}, its margin on {topic}")
        printer.playing()
        player = threading.Thread(target=play, daemon=True)
        player.start()
        while player.is_alive():
            rclpy.spin_once(listener, timeout_sec=0.05)
        if failure:
            raise DemoError(f"playing {bag_path} failed: {failure[0]}")
        settle = time.monotonic() + 1.0
        while time.monotonic() < settle and not stopped():
            rclpy.spin_once(listener, timeout_sec=0.05)
    finally:
        listener.destroy_node()
        if owns:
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
        "margin_messages": len(received["margin"]),
        "least_margin": min(received["least_margin"], default=math.nan),
        "least_margin_mean_direction": min(received["margin"], default=math.nan),
        "peak_utilization": max(received["utilization"], default=math.nan),
        "level_changes": [f"{c['name']}: {c['from']} -> {c['to']}" for c in changes],
        "first_error_time": first_error,
        "final_levels": alerts[-1]["levels"] if alerts else {},
        "messages_played": played.get("published", 0),
    }


def message_class(type_name: str):
    """The rclpy message class of ``<pkg>/msg/<Type>``.

    The name comes from a bag or the graph, so it is checked first
    (:func:`interfaces.check_installed`): only an installed ROS interface package's
    ``msg`` module is ever imported.

    Raises:
        InterfaceError: a malformed name, or a type not installed here.
    """
    import importlib

    from rclpy.type_support import check_is_valid_msg_type

    from .interfaces import InterfaceError, check_installed

    package, name = check_installed(type_name)
    try:
        cls = getattr(importlib.import_module(f"{package}.msg"), name)
        check_is_valid_msg_type(cls)
    except (ImportError, AttributeError, TypeError, NotImplementedError):
        raise InterfaceError(f"message type {type_name} has no Python interface here "
                             f"(is {package}'s Python package installed?)") from None
    return cls


def _stamp(clock_msg, t_ns: int):
    clock_msg.clock.sec, clock_msg.clock.nanosec = divmod(int(t_ns), 1_000_000_000)
    return clock_msg


DEFAULT_CLOCK_RATE = 40.0  # Hz, as `ros2 bag play --clock`


def clock_qos():
    """The QoS of /clock as ``ros2 bag play`` offers it (rclcpp's ClockQoS): keep the last
    one, best effort, volatile. rclpy's use_sim_time subscribes best effort too; a
    reliable subscriber does not match it."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                      reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


class _BagTimeline:
    """The bag time the playback has reached [ns]: from the first played message's log
    time it runs at ``rate`` times the steady clock, never past the message the player is
    about to publish (a late player holds the time there, so /clock never runs ahead of a
    message and then back to its stamp), and stands still while the playback pauses
    (waiting for a subscriber). Read by the /clock thread, set by the player."""

    def __init__(self, rate: float) -> None:
        self.rate = rate
        self._lock = threading.Lock()
        self.begin_ns: int | None = None  # bag time at wall_start
        self.wall_start = 0.0  # time.monotonic() [s]
        self._paused_at: float | None = None
        self._next_ns: int | None = None  # the next message's log time

    def start(self, begin_ns: int) -> None:
        """A pass over the bag starts at bag time ``begin_ns``, now."""
        with self._lock:
            self.begin_ns, self.wall_start, self._paused_at = begin_ns, time.monotonic(), None
            self._next_ns = begin_ns

    def next_message(self, t_ns: int) -> None:
        """The player waits for (then publishes) the message of log time ``t_ns``."""
        with self._lock:
            self._next_ns = t_ns

    def pause(self) -> None:
        with self._lock:
            self._paused_at = time.monotonic()

    def resume(self) -> None:
        """Go on from where the pause stopped the bag's time."""
        with self._lock:
            if self._paused_at is not None:
                self.wall_start += time.monotonic() - self._paused_at
                self._paused_at = None

    def wall_time_of(self, t_ns: int) -> float:
        """When bag time ``t_ns`` plays [s, time.monotonic()]."""
        with self._lock:
            return self.wall_start + (t_ns - self.begin_ns) / 1e9 / self.rate

    def now_ns(self) -> int | None:
        """The bag time now (None before the first message)."""
        with self._lock:
            if self.begin_ns is None:
                return None
            wall = self._paused_at if self._paused_at is not None else time.monotonic()
            now = self.begin_ns + int((wall - self.wall_start) * self.rate * 1e9)
            return now if self._next_ns is None else min(now, self._next_ns)


def _publish_clock_steadily(tick, rate_hz: float, done: threading.Event) -> None:
    """Call ``tick()`` (publish the bag time now) every 1 / ``rate_hz`` s of wall time, on
    a fixed schedule (ticks missed by a late wake-up are skipped, not sent in a burst),
    until ``done``."""
    period = 1.0 / rate_hz
    next_tick = time.monotonic()
    while not done.wait(max(0.0, next_tick - time.monotonic())):
        tick()
        next_tick += period
        now = time.monotonic()
        if next_tick < now:
            next_tick += math.ceil((now - next_tick) / period) * period


def _playback_qos(recorded: dict):
    """The QoS to offer for a recorded topic: what its publishers offered (reliable
    when unknown: it matches best-effort and reliable subscribers alike)."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    latched = recorded.get("durability") == 1
    return QoSProfile(
        depth=1 if latched else 50,
        reliability=ReliabilityPolicy.BEST_EFFORT if recorded.get("reliability") == 2
        else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


LONG_GAP = 10.0  # s of wall time: a wait this long in play is announced


def play_bag(path, rate: float = 1.0, loop: bool = False, start_offset: float = 0.0,
             clock_rate: float | None = None, topics: set[str] | None = None,
             remap: dict[str, str] | None = None, should_stop=None, echo=None,
             wait_for_subscribers: float = 0.0, clock_topics: Collection[str] = (),
             clock_all_topics: bool = False) -> dict:
    """Publish a bag's messages into the ROS graph with their recorded timing.

    Args:
        path: the bag (MCAP file or rosbag2 folder).
        rate: playback speed factor (2.0 = twice as fast).
        loop: start again at the end.
        start_offset: skip this many seconds [s] of the bag's start.
        clock_rate: publish /clock (for use_sim_time) this many times per second of
            wall time [Hz], from a steady timer independent of the messages (across gaps
            in the bag too), with the QoS of :func:`clock_qos`; None = no timer.
        clock_topics, clock_all_topics: also publish /clock with the log time of each
            message of these topics (or of every topic) just before it, as ``ros2 bag
            play --clock-topics`` / ``--clock-topics-all``: a use_sim_time node then
            receives each message at its recorded time exactly.
        topics: only these topics (default all with an installed type).
        remap: topic renames {recorded: published}.
        should_stop: optional callable() -> bool.
        echo: optional callable(str) for progress lines and warnings.
        wait_for_subscribers: before the first message of a topic goes out, wait up to
            this long [s of wall time] for its new publisher to match a subscriber
            (discovery takes a moment: a node that listens would miss the first
            messages); the playback pauses meanwhile, bag timing and /clock included.

    Returns counts: {"published", "loops", "skipped_types", "losses", "warnings"};
    a warning says why a selection played nothing (unknown topic, offset past the end).

    Raises:
        BagError: bad arguments or an unreadable bag.
    """
    import rclpy
    from rosgraph_msgs.msg import Clock

    from .bag import BagError
    from .bag.reading import ReadReport, read_bag

    if not (rate > 0.0 and math.isfinite(rate)):
        raise BagError(f"rate must be a positive number, got {rate!r}")
    if not (start_offset >= 0.0 and math.isfinite(start_offset)):
        raise BagError(f"start offset must be a number >= 0, got {start_offset!r}")
    if clock_rate is not None and not (0.0 < clock_rate <= 10_000.0):
        raise BagError(f"clock rate must be in (0, 10000] Hz, got {clock_rate!r}")
    remap = remap or {}
    say = echo or (lambda line: None)
    owns = not rclpy.ok()
    if owns:
        rclpy.init(args=[])  # never the user's command line: it is not --ros-args
    node = rclpy.create_node("cable_gallop_player")
    publishers: dict[str, object] = {}
    skipped: dict[str, str] = {}
    warnings: list[str] = []
    on_messages = clock_all_topics or bool(clock_topics)
    clock_pub = (node.create_publisher(Clock, "/clock", clock_qos())
                 if clock_rate or on_messages else None)
    clock_lock = threading.Lock()  # the timer thread and the player both publish /clock
    clock_msg = Clock()

    def publish_clock(t_ns: int) -> None:
        with clock_lock:
            clock_pub.publish(_stamp(clock_msg, t_ns))

    def clock_tick() -> None:
        # the time is read under the lock the player publishes a message's stamp under:
        # read before that stamp and published after it, it would go back
        with clock_lock:
            t_ns = timeline.now_ns()
            if t_ns is not None:
                clock_pub.publish(_stamp(clock_msg, t_ns))

    timeline = _BagTimeline(rate)
    clock_done = threading.Event()
    clock_thread = None
    if clock_rate:
        clock_thread = threading.Thread(
            target=_publish_clock_steadily, args=(clock_tick, clock_rate, clock_done),
            name="play-clock", daemon=True)
        clock_thread.start()
    published = loops = 0
    losses: list[str] = []
    offset_ns = int(round(start_offset * 1e9))

    def stopped() -> bool:
        return should_stop is not None and should_stop()

    def wait_until(target_ns: int) -> bool:
        """Sleep until bag time ``target_ns`` plays; False if told to stop."""
        while (remaining := timeline.wall_time_of(target_ns) - time.monotonic()) > 0:
            time.sleep(min(remaining, 0.05))
            if stopped():
                return False
        return True

    try:
        while True:
            report = ReadReport()
            begin_ns = started = None
            played_this_pass = 0
            for msg in read_bag(path, report):
                if topics is not None and msg.topic not in topics:
                    continue
                if begin_ns is None:
                    begin_ns = msg.log_time + offset_ns  # bag time that plays first
                if msg.log_time < begin_ns:
                    continue
                if started is None:
                    started = True
                    timeline.start(begin_ns)
                timeline.next_message(msg.log_time)
                gap = timeline.wall_time_of(msg.log_time) - time.monotonic()
                if gap > LONG_GAP:  # a bag can hold a gap of days: say why nothing plays
                    say(f"# next message ({msg.topic}) in {gap:.3g} s of wall time "
                        f"(bag time +{(msg.log_time - begin_ns) / 1e9:.6g} s)")
                if not wait_until(msg.log_time):
                    return {"published": published, "loops": loops, "skipped_types": skipped,
                            "losses": losses, "warnings": warnings}
                publisher = publishers.get(msg.topic)
                if publisher is None and msg.topic not in skipped:
                    try:
                        cls = message_class(msg.type_name)
                    except BagError as exc:
                        skipped[msg.topic] = str(exc)
                        say(f"# skipping {msg.topic}: {exc}")
                        continue
                    publisher = publishers[msg.topic] = node.create_publisher(
                        cls, remap.get(msg.topic, msg.topic),
                        _playback_qos(report.qos.get(msg.topic, {})))
                    timeline.pause()
                    paused = time.monotonic()
                    while (publisher.get_subscription_count() == 0 and not stopped()
                           and time.monotonic() - paused < wait_for_subscribers):
                        time.sleep(0.01)
                    timeline.resume()
                if publisher is None:
                    continue
                if clock_all_topics or msg.topic in clock_topics:
                    publish_clock(msg.log_time)
                publisher.publish(msg.data)
                published += 1
                played_this_pass += 1
            losses = report.losses()
            loops += 1
            if played_this_pass == 0:
                warnings.append(_nothing_played(report, topics, start_offset, skipped))
                say(f"# warning: {warnings[-1]}")
                break
            if not loop or stopped():
                break
    finally:
        clock_done.set()
        if clock_thread is not None:
            clock_thread.join()
        node.destroy_node()
        if owns:
            rclpy.try_shutdown()
    return {"published": published, "loops": loops, "skipped_types": skipped,
            "losses": losses, "warnings": warnings}


def _nothing_played(report, topics: set[str] | None, start_offset: float,
                    skipped: dict[str, str]) -> str:
    """Why a pass over the bag published nothing, in one sentence."""
    unknown = sorted(set(topics or ()) - set(report.topics))
    if unknown:
        return (f"nothing played: the bag has no topic {', '.join(unknown)} (it has "
                f"{', '.join(sorted(report.topics)) or 'no topics'})")
    if skipped and set(skipped) >= set(topics or report.topics):
        return "nothing played: no selected topic has a message type installed here"
    if start_offset > 0.0:
        return (f"nothing played: the start offset {start_offset:g} s is past the end of "
                "the selected messages")
    return "nothing played: the bag has no readable messages on the selected topics"
