"""`cable-gallop play` options: start offset, rate, loop, /clock, unknown types, remap."""

from __future__ import annotations

import os
import threading
import time

import pytest
import ros_helpers as rh

from cable_gallop_ros.bag.encoding import encode_float64
from cable_gallop_ros.bag.writing import BagWriter
from cable_gallop_ros.ros_tools import play_bag

T0 = 1_767_225_600 * 1_000_000_000


@pytest.fixture(scope="module")
def ros():
    import rclpy

    with rh.private_graph(61):
        yield rclpy


def write_play_bag(path, samples=range(20)):
    """/play/value at 10 Hz (value k at T0 + k/10 s for k in ``samples``) and a topic of
    an uninstalled type."""
    with BagWriter(path) as writer:
        values = writer.channel("/play/value", "std_msgs/msg/Float64")
        other = writer.channel("/play/thing", "no_such_pkg/msg/Thing",
                               definition="float64 x\n")
        for k in samples:
            writer.write(values, T0 + k * 100_000_000, encode_float64(float(k)))
            writer.write(other, T0 + k * 100_000_000, encode_float64(0.0))
    return path


@pytest.fixture()
def bag(tmp_path):
    """2 s of /play/value at 10 Hz (values 0..19) and a topic of an uninstalled type."""
    return write_play_bag(tmp_path / "play.mcap")


def _play_and_listen(ros, bag, topic, **options):
    """Play in a thread; collect (arrival time, value) on ``topic`` and /clock stamps."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64

    node = ros.create_node(f"play_listener_{os.getpid()}_{time.monotonic_ns()}")
    received, clocks = [], []
    node.create_subscription(Float64, topic, lambda m: received.append(
        (time.monotonic(), m.data)), 100)
    # best effort as the player offers it (a reliable subscriber would not match); a deep
    # history so that ticks arriving within one spin are all kept
    node.create_subscription(Clock, "/clock", lambda m: clocks.append(
        (time.monotonic(), m.clock.sec * 1_000_000_000 + m.clock.nanosec)),
        QoSProfile(depth=200, reliability=ReliabilityPolicy.BEST_EFFORT))
    stop = threading.Event()
    result = {}
    if options.pop("stop_after", None) is not None:
        limit = 25
        options["should_stop"] = lambda: len(received) >= limit or stop.is_set()
    time.sleep(0.5)  # the listener is discoverable before the player starts
    thread = threading.Thread(target=lambda: result.update(play_bag(bag, **options)))
    thread.start()
    deadline = time.monotonic() + 20.0
    while thread.is_alive() and time.monotonic() < deadline:
        ros.spin_once(node, timeout_sec=0.02)
    stop.set()
    thread.join(timeout=5.0)
    settle = time.monotonic() + 0.3
    while time.monotonic() < settle:
        ros.spin_once(node, timeout_sec=0.02)
    node.destroy_node()
    return received, clocks, result


def test_start_offset_skips_the_bag_start_and_rate_speeds_it_up(ros, bag):
    received, _, result = _play_and_listen(ros, bag, "/play/value", rate=4.0,
                                           start_offset=1.0)
    values = [v for _, v in received]
    assert values and values[-1] == 19.0
    assert min(values) >= 10.0  # the first second was skipped
    assert values == sorted(values)
    # 0.9 s of bag time at 4x: about 0.23 s between the first and last sample.
    span = received[-1][0] - received[0][0]
    assert 0.1 < span < 0.6
    assert "/play/thing" in result["skipped_types"]
    assert "no_such_pkg/msg/Thing" in result["skipped_types"]["/play/thing"]


def test_clock_ticks_at_its_rate_with_the_clock_qos_independent_of_the_messages(ros, bag):
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    offered = []

    def qos_of_clock() -> bool:  # sampled by the player's should_stop while it plays
        offered.extend(info.qos_profile for info in probe.get_publishers_info_by_topic("/clock"))
        return False

    probe = ros.create_node(f"clock_qos_probe_{os.getpid()}")
    try:
        _, clocks, result = _play_and_listen(ros, bag, "/play/value", rate=1.0,
                                             clock_rate=40.0, should_stop=qos_of_clock)
    finally:
        probe.destroy_node()
    assert result["published"] == 20
    stamps = [t for _, t in clocks]
    assert stamps == sorted(stamps) and T0 <= stamps[0] <= stamps[-1] <= T0 + 2_000_000_000
    message_times = {T0 + k * 100_000_000 for k in range(20)}
    # the timer's times, not the messages' (one may coincide where the timer waited for a
    # late message: the clock never runs past a message before it is published)
    assert len(message_times & set(stamps)) <= 3
    # 1.9 s of bag at 1x: about 76 ticks; the rate from their arrival times (a shared
    # machine: loose bounds, and best effort may drop one)
    arrivals = [a for a, _ in clocks]
    measured = (len(arrivals) - 1) / (arrivals[-1] - arrivals[0])
    assert 30.0 < measured < 50.0, measured
    assert len(clocks) >= 55, len(clocks)
    # the bag time advances with the wall time at the playback rate between ticks
    pace = (stamps[-1] - stamps[0]) / 1e9 / (arrivals[-1] - arrivals[0])
    assert 0.8 < pace < 1.2, pace
    # (discovery carries reliability and durability, not the history depth)
    assert offered and all(q.reliability == ReliabilityPolicy.BEST_EFFORT
                           and q.durability == DurabilityPolicy.VOLATILE
                           for q in offered), [(q.reliability, q.durability) for q in offered]


def test_clock_topics_all_stamps_every_message_besides_the_timer(ros, bag):
    _, clocks, result = _play_and_listen(ros, bag, "/play/value", rate=2.0,
                                         clock_rate=40.0, clock_all_topics=True)
    assert result["published"] == 20
    stamps = [t for _, t in clocks]
    message_times = {T0 + k * 100_000_000 for k in range(20)}
    assert message_times <= set(stamps)  # /clock with each message
    assert stamps == sorted(stamps)  # never back: the timer never passes the next message
    # ... and the timer's ticks in between: 1.9 s of bag at 2x is ~0.95 s, ~38 ticks
    between = [c for c in stamps if c not in message_times]
    assert 20 <= len(between) <= 60, len(between)


def test_clock_topics_stamp_only_their_messages_and_no_timer_without_a_rate(ros, bag):
    _, clocks, result = _play_and_listen(ros, bag, "/play/value", rate=4.0,
                                         clock_topics={"/play/value"})
    assert result["published"] == 20
    assert sorted(t for _, t in clocks) == [T0 + k * 100_000_000 for k in range(20)]


def test_loop_starts_again_until_stopped(ros, bag):
    received, _, result = _play_and_listen(ros, bag, "/play/value", rate=10.0, loop=True,
                                           stop_after=True)
    values = [v for _, v in received]
    assert result["loops"] >= 1
    # the values restart from the beginning after 19
    restart = values.index(19.0) + 1
    assert values[restart] == 0.0


def test_remap_publishes_under_the_new_name(ros, bag):
    received, _, _ = _play_and_listen(ros, bag, "/elsewhere/value", rate=10.0,
                                      remap={"/play/value": "/elsewhere/value"})
    assert [v for _, v in received][-1] == 19.0


def test_player_offers_the_recorded_qos(ros, tmp_path):
    """A latched (transient local) recording is replayed latched: a subscriber that joins
    after the message was published still gets it, as with the node's alerts."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    from cable_gallop_ros.bag.encoding import encode_string
    from cable_gallop_ros.bag.reading import ReadReport, read_bag

    path = tmp_path / "latched.mcap"
    with BagWriter(path) as writer:
        channel = writer.channel("/play/state", "std_msgs/msg/String", "latched")
        writer.write(channel, T0, encode_string("first state"))
        writer.write(channel, T0 + 3_000_000_000, encode_string("second state"))
    report = ReadReport()
    list(read_bag(path, report))
    assert report.qos["/play/state"] == {"reliability": 1, "durability": 1}
    thread = threading.Thread(target=lambda: play_bag(path))
    thread.start()
    time.sleep(1.5)  # the first message is out; the player waits for the second
    node = ros.create_node(f"late_listener_{os.getpid()}")
    received = []
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(String, "/play/state", lambda m: received.append(m.data),
                             latched)
    deadline = time.monotonic() + 1.2
    while time.monotonic() < deadline and not received:
        ros.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    thread.join(timeout=5.0)
    assert received[:1] == ["first state"]


@pytest.mark.parametrize("options, words", [
    ({"topics": {"/no/such/topic"}}, "the bag has no topic /no/such/topic"),
    ({"start_offset": 100.0}, "start offset 100 s is past the end"),
    ({"start_offset": 100.0, "loop": True}, "start offset 100 s is past the end"),
    ({"topics": {"/play/thing"}}, "no selected topic has a message type installed"),
])
def test_a_selection_that_plays_nothing_says_why(ros, bag, options, words):
    said: list[str] = []
    result = play_bag(bag, echo=said.append, **options)  # a loop ends too: nothing to play
    assert result["published"] == 0
    assert len(result["warnings"]) == 1 and words in result["warnings"][0]
    assert any(line.startswith("# warning: nothing played") for line in said)


def test_play_command_prints_the_warning(ros, bag):
    import subprocess
    import sys

    result = subprocess.run([sys.executable, "-m", "cable_gallop_ros.cli", "play", str(bag),
                             "--start-offset", "50", "--clock"], capture_output=True,
                            text=True, timeout=60, check=False)
    assert result.returncode == 0, result.stderr
    assert "warning: nothing played: the start offset 50 s" in result.stderr
    assert "published 0 messages" in result.stderr


def test_a_rosbag2_folder_plays_as_its_files_in_the_metadata_order(ros, tmp_path):
    """A recorder's folder (metadata.yaml and split files) plays as one bag."""
    import yaml

    folder = tmp_path / "recorded"
    folder.mkdir()
    write_play_bag(folder / "recorded_0.mcap", range(15))
    write_play_bag(folder / "recorded_1.mcap", range(15, 20))
    (folder / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": {
        "storage_identifier": "mcap",
        "relative_file_paths": ["recorded_0.mcap", "recorded_1.mcap"]}}), encoding="utf-8")
    received, _, result = _play_and_listen(ros, folder, "/play/value", rate=10.0)
    assert [v for _, v in received] == [float(k) for k in range(20)]
    assert result["published"] == 20


def test_play_clock_without_a_rate_is_40_hz_as_ros2_bag_play():
    from cable_gallop_ros.cli import build_parser

    parser = build_parser()
    assert parser.parse_args(["play", "x.mcap", "--clock"]).clock == 40.0
    assert parser.parse_args(["play", "x.mcap", "--clock", "100"]).clock == 100.0
    assert parser.parse_args(["play", "x.mcap"]).clock is None


def test_wait_for_subscribers_pauses_until_a_late_listener_is_there(ros, bag):
    """The listener subscribes a second after the player started: with the wait it still
    gets every message, in order, at the bag's pace after the pause."""
    from std_msgs.msg import Float64

    topic = f"/late{os.getpid()}/value"
    result = {}
    thread = threading.Thread(target=lambda: result.update(play_bag(
        bag, rate=4.0, topics={"/play/value"}, remap={"/play/value": topic},
        wait_for_subscribers=10.0)))
    thread.start()
    time.sleep(1.0)
    node = ros.create_node(f"late_listener_{os.getpid()}")
    received = []
    node.create_subscription(Float64, topic, lambda m: received.append(
        (time.monotonic(), m.data)), 100)
    deadline = time.monotonic() + 20.0
    while (thread.is_alive() or len(received) < 20) and time.monotonic() < deadline:
        ros.spin_once(node, timeout_sec=0.02)
    thread.join(timeout=5.0)
    node.destroy_node()
    assert [v for _, v in received] == [float(k) for k in range(20)]
    # 1.9 s of bag at 4x after the pause: about 0.5 s from the first to the last message.
    assert 0.2 < received[-1][0] - received[0][0] < 1.5
