"""`cable-gallop record -o DIR` live: a rosbag2 folder recorded from the ROS graph, with
the type hash and offered QoS the graph reports and a QoS override, read by rosbags, the
mcap library and `cable-gallop replay`."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
import ros_helpers as rh
import yaml

pytest.importorskip("rclpy")


@pytest.fixture(scope="module")
def ros_env():
    with rh.private_graph(71) as env:
        yield env


def cli(env, *args) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "cable_gallop_ros.cli", *map(str, args)],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_record_folder_from_the_graph(ros_env, tmp_path):
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    overrides = tmp_path / "qos.yaml"
    overrides.write_text("/wind/direction:\n  depth: 50\n  reliability: best_effort\n")
    folder = tmp_path / "bag"
    wind = cli(ros_env, "wind", "--duration", "8", "--rate", "20", "--wait", "20")
    record = cli(ros_env, "record", "-o", folder, "--all", "--duration", "4",
                 "--max-bag-duration", "1", "--qos-profile-overrides-path", overrides)
    _, err = record.communicate(timeout=60)
    wind.kill()
    wind.communicate(timeout=20)
    assert record.returncode == 0, err
    assert "# recording /wind/direction (std_msgs/msg/Float64, best effort, volatile, QoS " \
           "override)" in err
    meta = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    speed = topics["/wind/speed"]
    # the graph's type hash is the one rosbags computes from the type itself
    expected_hash = get_typestore(Stores.ROS2_JAZZY).hash_rihs01("std_msgs/msg/Float64")
    assert speed["topic_metadata"]["type_description_hash"] == expected_hash
    # the publisher's offered QoS as discovery reports it, written as rosbag2 writes it
    (offered,) = speed["topic_metadata"]["offered_qos_profiles"]
    assert (offered["history"], offered["reliability"], offered["durability"]) == (
        "unknown", "reliable", "volatile")
    assert speed["message_count"] > 20
    names = meta["relative_file_paths"]
    assert len(names) >= 3 and names == [f"bag_{i}.mcap" for i in range(len(names))]
    assert sum(f["message_count"] for f in meta["files"]) == meta["message_count"]
    with AnyReader([folder]) as reader:
        counts: dict[str, int] = {}
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
    # --all also took the graph's /rosout and /parameter_events (as ros2 bag record -a)
    assert counts == {name: t["message_count"] for name, t in topics.items()
                      if t["message_count"]}
    with open(folder / names[0], "rb") as stream:
        channels = {c.topic: c.metadata for c in make_reader(stream).get_summary()
                    .channels.values()}
    assert channels["/wind/speed"]["topic_type_hash"] == expected_hash
    replay = subprocess.run([sys.executable, "-m", "cable_gallop_ros.cli", "replay",
                             str(folder), "--json"], capture_output=True, text=True,
                            timeout=120, check=False)
    assert replay.returncode == 0, replay.stderr
    assert json.loads(replay.stdout)["wind_messages"] == (
        topics["/wind/speed"]["message_count"] + topics["/wind/direction"]["message_count"])
