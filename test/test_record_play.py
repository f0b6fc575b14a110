"""Recording and playing like rosbag2, with the real node: `cable-gallop record` of the
running node (alerts, /diagnostics, rosout, margins) read by every reader and played
back latched to a late subscriber; recovery after a kill -9 of a recording node; under
sim time, the node's STALE during a dropout on time thanks to the steady /clock, and no
recording stamped before the clock was valid."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import ros_helpers as rh
import yaml
from mcap.reader import make_reader

from cable_gallop_ros.bag.encoding import decode_string
from cable_gallop_ros.bag.reading import ReadReport, read_bag
from cable_gallop_ros.ros_tools import clock_qos, play_bag

STAY = "seed_2c"
BAGS = Path(__file__).resolve().parents[1] / "bags"
NS = 1_000_000_000


@pytest.fixture(scope="module")
def ros_env():
    pytest.importorskip("rclpy")
    with rh.private_graph(83) as env:
        yield env


def namespace(label: str) -> str:
    return f"/rp{os.getpid()}_{label}"


def start_node(env, tmp_path: Path, label: str, model_path: Path, extra=(), **params):
    params_file = rh.write_params(tmp_path / f"{label}.yaml",
                                  stays={STAY: {"model_file": str(model_path)}},
                                  hardware_id=f"anemometer_{label}", **params)
    return rh.NodeProcess(rh.node_command(params_file, namespace(label), {}, tuple(extra)),
                          env, tmp_path, label)


def start_record(env, output: Path, topics: list[str], *options: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "cable_gallop_ros.cli", "record",
                             str(output), "--topics", *topics, *options], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def read_everything(path: Path) -> dict[str, int]:
    """Messages per topic as read_bag, the mcap library (CRCs, mcap_ros2 decoding) and
    rosbags (deserialising with the file's schemas) read them; all must agree."""
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    report = ReadReport()
    ours: dict[str, int] = {}
    for msg in read_bag(path, report):
        ours[msg.topic] = ours.get(msg.topic, 0) + 1
    assert report.summary and report.losses() == [], report.losses()
    by_mcap: dict[str, int] = {}
    with open(path, "rb") as stream:
        reader = make_reader(stream, validate_crcs=True, decoder_factories=[DecoderFactory()])
        for _, channel, _, _ in reader.iter_decoded_messages(log_time_order=False):
            by_mcap[channel.topic] = by_mcap.get(channel.topic, 0) + 1
    by_rosbags: dict[str, int] = {}
    with AnyReader([path]) as reader:
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            by_rosbags[connection.topic] = by_rosbags.get(connection.topic, 0) + 1
    assert ours == by_mcap == by_rosbags
    return ours


def offered_durability(path: Path) -> dict[str, set[str]]:
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    return {c.topic: {p["durability"] for p in yaml.safe_load(c.metadata["offered_qos_profiles"])}
            for c in summary.channels.values()}


def test_record_of_the_node_is_read_everywhere_and_plays_back_latched(ros_env, model_path,
                                                                     tmp_path):
    from std_msgs.msg import String

    ns = namespace("rec")
    own = tmp_path / "node.mcap"
    node = start_node(ros_env, tmp_path, "rec", model_path, diagnostics_period=0.2,
                      record_path=str(own), record_flush_interval=0.2)
    graph = tmp_path / "graph.mcap"
    topics = [f"{ns}/alerts", "/diagnostics", "/rosout", f"{ns}/{STAY}/margin"]
    probe = rh.Probe("probe_rec")
    try:
        rh.wait_until_up(probe, node, ns)
        wind = rh.Wind(probe, ns)
        recorder = start_record(ros_env, graph, topics, "--duration", "4")
        deadline, k = time.monotonic() + 30.0, 0
        while recorder.poll() is None and time.monotonic() < deadline:
            wind.send(13.0 if k < 10 else 20.0, 45.5)  # WARN, then ERROR: alerts and rosout
            probe.spin_for(0.05)
            k += 1
        _, stderr = recorder.communicate(timeout=10)
        assert recorder.returncode == 0, stderr
        # A real crash of a recording node: its own recording ends in a torn chunk.
        node.process.send_signal(signal.SIGKILL)
        node.wait_exit(10.0)
    finally:
        probe.close()
        node.stop()

    counts = read_everything(graph)
    assert set(counts) == set(topics) and min(counts.values()) >= 1, counts
    kinds = ReadReport()
    list(read_bag(graph, kinds, topics=set()))
    assert kinds.topics["/rosout"] == "rcl_interfaces/msg/Log"
    assert kinds.topics[f"{ns}/alerts"] == "std_msgs/msg/String"
    durability = offered_durability(graph)
    assert durability[f"{ns}/alerts"] == {"transient_local"}  # latched: what the node offered
    assert durability[f"{ns}/{STAY}/margin"] == {"volatile"}
    alerts = [decode_string(m.data) for m in read_bag(graph, topics={f"{ns}/alerts"})]
    assert json.loads(alerts[0])["levels"]  # the state at subscription (transient local)
    assert any("ERROR" in json.loads(a)["levels"].values() for a in alerts)

    recovered = tmp_path / "recovered.mcap"
    result = subprocess.run([sys.executable, "-m", "cable_gallop_ros.cli", "recover", str(own),
                             "-o", str(recovered)], capture_output=True, text=True, timeout=60,
                            check=False)
    assert result.returncode == 0, result.stderr
    own_counts = read_everything(recovered)
    assert own_counts[f"{ns}/wind/speed"] > 20 and own_counts[f"{ns}/alerts"] >= 2

    # Played back: the alerts are offered latched again, so a subscriber that joins
    # after the player published one still gets it.
    thread = threading.Thread(target=lambda: play_bag(graph, topics={f"{ns}/alerts",
                                                                     f"{ns}/{STAY}/margin"}))
    thread.start()
    late = rh.Probe("late_rec")
    try:
        time.sleep(1.0)
        received = late.record(String, f"{ns}/alerts", rh.latched_qos(),
                               convert=lambda msg: msg.data)
        assert late.spin_until(lambda: bool(received), 3.0), "no latched alert for a late " \
            "subscriber"
    finally:
        late.close()
        thread.join(timeout=10.0)
    assert received[0] in alerts


def test_stale_during_a_dropout_comes_on_sim_time_and_nothing_is_stamped_before_clock(
        ros_env, model_path, tmp_path):
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    faults = BAGS / "faults.mcap"
    speed_times = [m.log_time for m in read_bag(faults, topics={"/wind/speed"})]
    gaps = [(b - a, a) for a, b in zip(speed_times, speed_times[1:])]
    gap, dropout = max(gaps)
    assert gap > 15 * NS  # the 20 s dropout of the bag's recipe
    offset = (dropout - speed_times[0]) / NS - 3.0
    ns = namespace("stale")
    stale_timeout, period = 5.0, 1.0
    own = tmp_path / "node.mcap"
    node = start_node(ros_env, tmp_path, "stale", model_path, stale_timeout=stale_timeout,
                      diagnostics_period=period, record_path=str(own),
                      extra=("-p", "use_sim_time:=true"))
    graph = tmp_path / "graph.mcap"
    probe = rh.Probe("probe_stale")
    clock = [0]
    seen: list[tuple[str, int]] = []  # (anemometer level, sim time at arrival)
    probe.node.create_subscription(Clock, "/clock", lambda m: clock.__setitem__(
        0, m.clock.sec * NS + m.clock.nanosec), clock_qos())
    probe.node.create_subscription(String, f"{ns}/alerts", lambda m: seen.append(
        (json.loads(m.data)["anemometer"], clock[0])), rh.latched_qos())
    stop = threading.Event()
    player = threading.Thread(target=lambda: play_bag(
        faults, rate=2.0, start_offset=offset, clock_rate=40.0, should_stop=stop.is_set,
        remap={"/wind/speed": f"{ns}/wind/speed",
               "/wind/direction": f"{ns}/wind/direction"}), daemon=True)
    recorder = None
    try:
        assert probe.spin_until(lambda: bool(seen), rh.STARTUP_TIMEOUT), node.output()
        recorder = start_record(ros_env, graph, [f"{ns}/alerts"], "--use-sim-time",
                                "--duration", "10")
        # the recorder subscribes before /clock starts (a fixed 2 s wait was too short when
        # it started beside a busy xdist worker: it recorded nothing)
        assert probe.spin_until(lambda: probe.node.count_subscribers(
            f"{ns}/alerts") >= 2, rh.STARTUP_TIMEOUT), "the recorder never subscribed"
        probe.spin_for(0.5)
        player.start()

        def stale_again() -> bool:
            levels = [level for level, _ in seen]
            return "OK" in levels[1:] and levels[-1] == "STALE"

        assert probe.spin_until(stale_again, 15.0), (seen, node.output()[-2000:])
    finally:
        stop.set()
        if player.ident is not None:
            player.join(timeout=5.0)
        probe.close()
        if recorder is not None:
            recorder.communicate(timeout=20)
        rc, _ = node.stop()
    arrived = seen[-1][1]
    # Without /clock across the gap the node's timer would wait for the wind to return.
    assert arrived - dropout <= (stale_timeout + period + 0.5) * NS, (arrived - dropout) / NS
    assert arrived < dropout + gap
    assert rc == 0
    assert recorder.returncode == 0
    # Neither recording starts before the clock was valid (time 0 would claim 56 years).
    for path in (own, graph):
        times = [m.log_time for m in read_bag(path)]
        assert times and min(times) >= speed_times[0], path
    held = list(read_bag(graph))
    assert held[0].topic == f"{ns}/alerts"  # the latched state, at the first valid time
    node_alerts = list(read_bag(own, topics={f"{ns}/alerts"}))
    assert node_alerts and node_alerts[0].log_time >= speed_times[0]
