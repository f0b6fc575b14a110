"""The rosbag2 folder writer without ROS: metadata version 9 field by field, split files,
file compression, the MCAP ``rosbag2`` record and channel metadata, read back by rosbags,
the mcap library and the package's own reader; the QoS overrides file; the record
command's refusals (before ROS starts)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from cable_gallop_ros.bag import BagError, yaml_out
from cable_gallop_ros.bag.encoding import (
    MESSAGE_DEFINITIONS,
    encode_float64,
    offered_qos,
    qos_profile,
    qos_profiles_yaml,
)
from cable_gallop_ros.bag.qos_overrides import load_qos_overrides, parse_qos_overrides
from cable_gallop_ros.bag.reading import ReadReport, read_bag
from cable_gallop_ros.bag.rosbag2 import NO_TIME, Rosbag2Writer, Topic

F64 = "std_msgs/msg/Float64"
T0 = 1_700_000_000_000_000_000
STEP = 100_000_000  # ns between messages
REPO = Path(__file__).resolve().parents[1]


def f64_hash() -> str:
    """RIHS01 of Float64 as rosbags computes it from the type (independent of us)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY).hash_rihs01(F64)


def graph_profile() -> dict:
    """A remote publisher's profile as discovery reports it (history unknown, depth 0)."""
    return qos_profile(depth=0, reliability=1, durability=2, history=3)


def write_folder(folder: Path, count: int = 60, **options) -> dict:
    with Rosbag2Writer(folder, **options) as bag:
        bag.add_topic(Topic("/wind/speed", F64, MESSAGE_DEFINITIONS[F64], [graph_profile()],
                            f64_hash()))
        bag.add_topic(Topic("/wind/direction", F64, MESSAGE_DEFINITIONS[F64],
                            [graph_profile(), graph_profile()], ""))
        for k in range(count):
            bag.write("/wind/speed" if k % 2 == 0 else "/wind/direction", T0 + k * STEP,
                      encode_float64(float(k)))
    return yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def expected_duration_split(count: int, limit_ns: int) -> list[list[int]]:
    """Message indexes per file under rosbag2's rule, computed independently: a new file
    when a message is more than ``limit_ns`` after the first message of the open file."""
    files: list[list[int]] = [[]]
    for k in range(count):
        t = T0 + k * STEP
        if files[-1] and t - (T0 + files[-1][0] * STEP) > limit_ns:
            files.append([])
        files[-1].append(k)
    return files


# ---------------------------------------------------------------------------
# YAML in yaml-cpp's layout

# The channel metadata of rosbag2's own Jazzy test bag
# (rosbag2_tests/resources/mcap/bag_with_topics_and_service_events/metadata.yaml, a
# version-8 profile written by yaml-cpp): our emitter must lay it out byte for byte.
ROSBAG2_RESOURCE_QOS = (
    "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n"
    "    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n"
    "    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n"
    "    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false")


def test_yaml_layout_matches_yaml_cpp_on_rosbag2_resource():
    profile = yaml.safe_load(ROSBAG2_RESOURCE_QOS)
    assert yaml_out.dump(profile) == ROSBAG2_RESOURCE_QOS
    assert yaml_out.dump([]) == "[]" and yaml_out.dump({"a": {}, "b": None}) == "a: {}\nb: ~"


@pytest.mark.parametrize("text", ["", "true", "5", "1e3", "a: b", " x", "x ", "~", "null",
                                  "#c", "- x", "[x]", "line\nbreak", "\x1b[2J", "ünï",
                                  "/wind/speed", "RIHS01_ab", "std_msgs/msg/Float64", "a:",
                                  "Yes", "NULL", "Off", "/a:b", "x-1.5"])
def test_yaml_strings_read_back_as_themselves(text):
    document = {"k": text, "l": [text, {"m": text}]}
    assert yaml.safe_load(yaml_out.dump(document)) == document


def test_offered_qos_reads_named_and_numeric_styles_alike():
    named = qos_profiles_yaml([graph_profile()])
    assert "reliability: reliable" in named and "history: unknown" in named
    assert offered_qos({"offered_qos_profiles": named}) == offered_qos(
        {"offered_qos_profiles": ROSBAG2_RESOURCE_QOS}) == {"reliability": 1, "durability": 2}
    with pytest.raises(BagError):
        offered_qos({"offered_qos_profiles": "- {reliability: sure, durability: volatile}"})


# ---------------------------------------------------------------------------
# metadata.yaml, field by field


def test_metadata_yaml_fields_of_a_duration_split_folder(tmp_path):
    folder = tmp_path / "run"
    meta = write_folder(folder, count=60, max_bag_duration=2)
    split = expected_duration_split(60, 2_000_000_000)
    names = [f"run_{i}.mcap" for i in range(len(split))]
    assert len(split) == 3
    assert list(meta) == ["version", "storage_identifier", "duration", "starting_time",
                          "message_count", "topics_with_message_count",
                          "compression_format", "compression_mode", "relative_file_paths",
                          "files", "custom_data", "ros_distro"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["starting_time"] == {"nanoseconds_since_epoch": T0}
    assert meta["duration"] == {"nanoseconds": 59 * STEP}
    assert meta["message_count"] == 60
    assert meta["compression_format"] == "" and meta["compression_mode"] == ""
    assert meta["custom_data"] is None and isinstance(meta["ros_distro"], str)
    assert meta["relative_file_paths"] == names
    assert sorted(p.name for p in folder.iterdir()) == sorted([*names, "metadata.yaml"])
    assert meta["files"] == [
        {"path": name, "starting_time": {"nanoseconds_since_epoch": T0 + part[0] * STEP},
         "duration": {"nanoseconds": (part[-1] - part[0]) * STEP},
         "message_count": len(part)} for name, part in zip(names, split, strict=True)]
    speed, direction = meta["topics_with_message_count"]
    assert speed["message_count"] == direction["message_count"] == 30
    assert list(speed["topic_metadata"]) == ["name", "type", "serialization_format",
                                             "offered_qos_profiles", "type_description_hash"]
    assert speed["topic_metadata"]["type_description_hash"] == f64_hash()
    assert direction["topic_metadata"]["type_description_hash"] == ""  # unknown: as rosbag2
    (profile,) = speed["topic_metadata"]["offered_qos_profiles"]  # a YAML list in version 9
    assert profile == {"history": "unknown", "depth": 0, "reliability": "reliable",
                       "durability": "volatile",
                       "deadline": {"sec": 9223372036, "nsec": 854775807},
                       "lifespan": {"sec": 9223372036, "nsec": 854775807},
                       "liveliness": "automatic",
                       "liveliness_lease_duration": {"sec": 9223372036, "nsec": 854775807},
                       "avoid_ros_namespace_conventions": False}
    assert len(direction["topic_metadata"]["offered_qos_profiles"]) == 2


def test_mcap_files_carry_rosbag2_record_and_channel_metadata(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    folder = tmp_path / "run"
    meta = write_folder(folder, count=60, max_bag_duration=2)
    values = []
    for index, name in enumerate(meta["relative_file_paths"]):
        with open(folder / name, "rb") as stream:
            reader = make_reader(stream, validate_crcs=True,
                                 decoder_factories=[DecoderFactory()])
            summary = reader.get_summary()
            assert reader.get_header().profile == "ros2"
            channels = {c.topic: c.metadata for c in summary.channels.values()}
            assert set(channels) == {"/wind/speed", "/wind/direction"}  # in every file
            assert channels["/wind/speed"]["topic_type_hash"] == f64_hash()
            assert yaml.safe_load(channels["/wind/speed"]["offered_qos_profiles"]) == (
                meta["topics_with_message_count"][0]["topic_metadata"]["offered_qos_profiles"])
            records = [yaml.safe_load(m.metadata["serialized_metadata"])
                       for m in reader.iter_metadata() if m.name == "rosbag2"]
            values += [m.data for _, _, _, m in reader.iter_decoded_messages()]
        # one record when the file opens, one when it closes (McapStorage::update_metadata)
        assert len(records) == 2
        opened, closed = records
        assert opened["version"] == 9 and opened["message_count"] == 0
        if index == 0:
            assert opened["starting_time"] == {"nanoseconds_since_epoch": NO_TIME}
            assert opened["relative_file_paths"] == [name]
        else:  # written before the new file is listed, as rosbag2's split does
            assert opened["relative_file_paths"] == meta["relative_file_paths"][:index]
        if index == len(meta["relative_file_paths"]) - 1:
            assert closed == meta  # the last file's closing record is the final metadata
        else:
            assert closed["topics_with_message_count"] == []  # finalized only at close
    assert values == [float(k) for k in range(60)]


def test_folder_is_read_by_rosbags_mcap_and_our_reader(tmp_path):
    from rosbags.highlevel import AnyReader

    folder = tmp_path / "run"
    write_folder(folder, count=40, max_bag_duration=1)
    with AnyReader([folder]) as reader:  # also checks the RIHS01 against its own hash
        got = [(c.topic, t, reader.deserialize(raw, c.msgtype).data)
               for c, t, raw in reader.messages()]
        assert reader.message_count == 40
    expected = [("/wind/speed" if k % 2 == 0 else "/wind/direction", T0 + k * STEP, float(k))
                for k in range(40)]
    assert got == expected
    report = ReadReport()
    ours = [(m.topic, m.log_time) for m in read_bag(folder, report)]
    assert ours == [(topic, t) for topic, t, _ in expected]
    assert report.losses() == [] and report.qos["/wind/speed"] == {"reliability": 1,
                                                                   "durability": 2}


def test_size_split_files_each_reach_the_limit(tmp_path):
    folder = tmp_path / "big"
    meta = write_folder(folder, count=80, max_bag_size=2048, chunk_size=256)
    sizes = [(folder / n).stat().st_size for n in meta["relative_file_paths"]]
    assert len(sizes) >= 3
    # a file is closed at the first message after it reached the limit: never below it
    assert all(size >= 2048 for size in sizes[:-1]), sizes
    assert sum(f["message_count"] for f in meta["files"]) == meta["message_count"] == 80


def test_file_compression_as_rosbag2_compression(tmp_path):
    import zstandard
    from rosbags.highlevel import AnyReader

    folder = tmp_path / "zipped"
    meta = write_folder(folder, count=30, max_bag_duration=1, compression_mode="file",
                        compression_format="zstd")
    assert meta["compression_format"] == "zstd" and meta["compression_mode"] == "FILE"
    names = meta["relative_file_paths"]
    assert names == [f"zipped_{i}.mcap.zstd" for i in range(len(names))] and len(names) > 1
    # rosbag2 renames relative_file_paths only; files[].path keeps the name written
    assert [f["path"] for f in meta["files"]] == [n[:-len(".zstd")] for n in names]
    assert not list(folder.glob("*.mcap"))
    for name in names:
        with open(folder / name, "rb") as stream:
            assert zstandard.ZstdDecompressor().stream_reader(stream).read(8) == (
                b"\x89MCAP0\r\n")
    with AnyReader([folder]) as reader:
        assert [reader.deserialize(raw, c.msgtype).data for c, _, raw in reader.messages()
                ] == [float(k) for k in range(30)]
    # the package's own readers (play, replay, report, identify all read through
    # bag_files/read_bag) see the same messages as from the uncompressed folder
    plain = tmp_path / "plain"
    write_folder(plain, count=30, max_bag_duration=1)
    report = ReadReport()
    got = [(m.topic, m.log_time, m.data) for m in read_bag(folder, report)]
    assert got == [(m.topic, m.log_time, m.data) for m in read_bag(plain)]
    assert len(got) == 30 and report.losses() == []


def test_a_damaged_whole_file_compression_is_one_clear_error(tmp_path):
    folder = tmp_path / "zipped"
    meta = write_folder(folder, count=10, compression_mode="file", compression_format="zstd")
    first = folder / meta["relative_file_paths"][0]
    first.write_bytes(b"not zstd at all" * 10)
    with pytest.raises(BagError, match="not a zstd-compressed file"):
        list(read_bag(folder))


@pytest.mark.parametrize(("options", "words"), [
    ({"compression_mode": "message", "compression_format": "zstd"}, "does not support"),
    ({"compression_mode": "none", "compression_format": "zstd"}, "needs --compression-mode"),
    ({"compression_mode": "file"}, "needs --compression-format"),
    ({"max_bag_size": 1000}, "minimum split size"),
    ({"max_bag_duration": -1}, "positive"),
])
def test_refused_options(tmp_path, options, words):
    with pytest.raises(BagError, match=words):
        Rosbag2Writer(tmp_path / "x", **options)
    assert not (tmp_path / "x").exists()


def test_existing_folder_is_never_replaced(tmp_path):
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "keep").write_text("data")
    with pytest.raises(BagError, match="exists already"):
        Rosbag2Writer(tmp_path / "x")
    assert (tmp_path / "x" / "keep").read_text() == "data"


# ---------------------------------------------------------------------------
# QoS overrides

# The example of rosbag2's README (Jazzy), as ros2 bag record takes it.
README_OVERRIDE = """\
/topic_name:
  history: keep_last
  depth: 10
  reliability: reliable
  durability: volatile
  deadline:
    # unspecified/infinity
    sec: 0
    nsec: 0
  lifespan:
    # unspecified/infinity
    sec: 0
    nsec: 0
  liveliness: system_default
  liveliness_lease_duration:
    # unspecified/infinity
    sec: 0
    nsec: 0
  avoid_ros_namespace_conventions: false
"""


def test_qos_overrides_of_the_rosbag2_readme(tmp_path):
    path = tmp_path / "override.yaml"
    path.write_text(README_OVERRIDE + "/wind/speed:\n  depth: 5\n  reliability: best_effort\n"
                    "  deadline: {sec: 1, nsec: 500}\n")
    overrides = load_qos_overrides(path)
    assert overrides["/topic_name"] == {
        "history": 1, "depth": 10, "reliability": 1, "durability": 2, "liveliness": 0,
        "deadline": 0, "lifespan": 0, "liveliness_lease_duration": 0,
        "avoid_ros_namespace_conventions": False}
    speed = overrides["/wind/speed"]
    assert (speed["history"], speed["depth"], speed["reliability"]) == (1, 5, 2)
    assert speed["deadline"] == 1_000_000_500 and speed["durability"] == 2


@pytest.mark.parametrize(("document", "words"), [
    ("[1, 2]", "mapping of topic names"),
    ("/t: 3", "mapping of policies"),
    ("t: {depth: 1}", "full topic name"),
    ("/t: {depth: 1, colour: red}", "unexpected key 'colour'"),
    ("/t: {depth: 1, reliability: sometimes}", "reliability 'sometimes' is not one of"),
    ("/t: {depth: 1, reliability: 1}", "reliability 1 is not one of"),
    ("/t: {depth: -1}", "depth -1"),
    ("/t: {depth: 1.5}", "depth 1.5"),
    ("/t: {reliability: reliable}", "history and/or depth"),
    ("/t: {history: keep_last}", "needs a depth"),
    ("/t: {depth: 1, deadline: {sec: 1}}", "both"),
    ("/t: {depth: 1, lifespan: {sec: -1, nsec: 0}}", "negative"),
    ("/t: {depth: 1, avoid_ros_namespace_conventions: 'no'}", "true or false"),
    ("/t: {history: unknown, depth: 1}", "history 'unknown' is not one of"),
])
def test_bad_qos_overrides_are_one_clear_error(document, words):
    with pytest.raises(BagError) as info:
        parse_qos_overrides(yaml.safe_load(document), "o.yaml")
    assert words in str(info.value) and "\n" not in str(info.value)


# ---------------------------------------------------------------------------
# the command's refusals, before ROS starts


def run_record(*args, cwd) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cable_gallop_ros.cli", "record", *args],
                          capture_output=True, text=True, cwd=cwd, timeout=60, check=False)


@pytest.mark.parametrize(("args", "words"), [
    (["out.mcap", "--all", "--max-bag-size", "4096"], "write a rosbag2 folder"),
    (["-o", "taken", "--all"], "exists already"),
    (["-o", "new", "--all", "--compression-mode", "message", "--compression-format",
      "zstd"], "does not support message compression"),
    (["-o", "new", "--all", "--qos-profile-overrides-path", "bad.yaml"], "unexpected key"),
])
@pytest.mark.slow  # a command-line process each
def test_record_refuses_before_ros_starts(tmp_path, args, words):
    (tmp_path / "taken").mkdir()
    (tmp_path / "bad.yaml").write_text("/t: {depth: 1, speed: 3}\n")
    result = run_record(*args, cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith("cable-gallop: error:") and words in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml", "taken"]


def test_a_compressed_folder_lists_its_own_files_and_decompresses_when_read(tmp_path):
    """The lists of a bag's files (what output checks and archives compare with) name the
    .mcap.zstd files themselves; nothing is decompressed until a file is opened."""
    from cable_gallop_ros.bag import whole_file
    from cable_gallop_ros.bag.reading import bag_files

    folder = tmp_path / "zipped"
    meta = write_folder(folder, count=10, compression_mode="file", compression_format="zstd")
    before = dict(whole_file._DECOMPRESSED)
    assert bag_files(folder) == [folder / n for n in meta["relative_file_paths"]]
    assert whole_file._DECOMPRESSED == before
    assert len(list(read_bag(folder))) == 10
    assert len(whole_file._DECOMPRESSED) == len(before) + len(meta["relative_file_paths"])
