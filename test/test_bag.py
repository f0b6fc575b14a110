"""MCAP bags: the ROS 2 profile of what BagWriter writes (checked with mcap, mcap_ros2,
rosbags and rclpy), CDR of the scalar std_msgs, metadata, crash safety (kill -9 of a
writing process), damaged files, the synth-wind / replay commands and the bundled bags."""

import json
import math
import os
import signal
import struct
import subprocess
import sys
import textwrap
import time
import zlib
from pathlib import Path

import pytest
import yaml
import zstandard
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import StreamReader

from cable_gallop_ros import cli, interfaces
from cable_gallop_ros.bag import BagError
from cable_gallop_ros.bag.encoding import (
    MESSAGE_DEFINITIONS,
    QOS_PROFILES,
    DiagnosticArrayEncoder,
    Float64MultiArrayEncoder,
    decode_scalar,
    decode_string,
    encode_diagnostic_array,
    encode_float32,
    encode_float64,
    encode_float64_multi_array,
    encode_string,
)
from cable_gallop_ros.bag.reading import (
    ReadReport,
    bag_size,
    find_wind_topics,
    is_rosbag2_folder,
    read_bag,
    summary_topics,
)
from cable_gallop_ros.bag.recovery import recover_bag
from cable_gallop_ros.bag.writing import BagWriter
from cable_gallop_ros.replay.engines import replay_bag
from cable_gallop_ros.replay.setup import ReplayOptions, ReplaySetup, replay_setup
from cable_gallop_ros.wind_bags import BAG_PRESETS, bag_events

REPO_ROOT = Path(__file__).resolve().parent.parent
BAGS = REPO_ROOT / "bags"
SHARE = Path(sys.prefix) / "share"
SEPARATOR = "=" * 80
ERROR_PREFIX = "cable-gallop: error:"
F64, F32, STR = "std_msgs/msg/Float64", "std_msgs/msg/Float32", "std_msgs/msg/String"
DIAG = "diagnostic_msgs/msg/DiagnosticArray"
T0 = 1_767_225_600 * 10**9  # 2026-01-01T00:00:00Z [ns]
QOS_KEYS = {"history", "depth", "reliability", "durability", "deadline", "lifespan",
            "liveliness", "liveliness_lease_duration", "avoid_ros_namespace_conventions"}


# ---------------------------------------------------------------------------
# helpers


def messages_of(path, topics=None) -> tuple[list, ReadReport]:
    """All messages read_bag delivers from ``path``, and its report."""
    report = ReadReport()
    return list(read_bag(path, report, topics)), report


def values_of(messages) -> list[float]:
    return [decode_scalar(m.data, m.type_name) for m in messages]


def message_tuples(path) -> list[tuple]:
    """(topic, log time, publish time, payload) of every message, in file order."""
    messages, report = messages_of(path)
    assert report.losses() == [], report.losses()
    return [(m.topic, m.log_time, m.publish_time, m.data) for m in messages]


def write_batches(path, batches=4, per_batch=50, compression="zstd") -> list[int]:
    """A wind-speed bag with one chunk per batch (writer.flush() in between); value k
    at T0 + k * 0.1 s. Returns the chunk start offsets from the summary."""
    with BagWriter(path, compression=compression, flush_interval=1e6) as bag:
        channel = bag.channel("/wind/speed", F64, "sensor")
        for b in range(batches):
            for i in range(per_batch):
                k = b * per_batch + i
                bag.write(channel, T0 + k * 10**8, encode_float64(float(k)))
            bag.flush()
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    offsets = [c.chunk_start_offset for c in summary.chunk_indexes]
    assert len(offsets) == batches
    return offsets


def chunk_ranges(path) -> list[tuple[int, int]]:
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    return [(c.chunk_start_offset, c.chunk_length) for c in summary.chunk_indexes]


def damage_chunk(path, index: int) -> int:
    """Flip 8 bytes inside the compressed payload of chunk ``index``; its offset."""
    start, length = chunk_ranges(path)[index]
    raw = bytearray(path.read_bytes())
    where = start + length - 24  # well inside the records, after the chunk header
    for j in range(8):
        raw[where + j] ^= 0xFF
    path.write_bytes(bytes(raw))
    return start


def run_cli(*args, timeout=60) -> subprocess.CompletedProcess:
    """`cable-gallop ARGS` as a separate, time-bounded process."""
    return subprocess.run([sys.executable, "-m", "cable_gallop_ros.cli", *map(str, args)],
                          capture_output=True, text=True, cwd=REPO_ROOT, timeout=timeout,
                          check=False)


def assert_one_error_line(result: subprocess.CompletedProcess, *words: str) -> None:
    assert result.returncode == 2, (result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(ERROR_PREFIX)
    assert "Traceback" not in result.stderr
    for word in words:
        assert word in lines[0], lines[0]


@pytest.fixture(scope="session")
def stays_and_settings(model_path):
    """(stays, settings) as `replay --model` builds them (default node parameters)."""
    setup = replay_setup(model_path=str(model_path))
    return setup.stays, setup.settings


def write_wind_bag(path, times_s, speed=10.0, direction=47.0):
    """Direction then speed at each time [s after T0] (as the synthetic bags are)."""
    with BagWriter(path) as bag:
        d = bag.channel("/wind/direction", F64, "sensor")
        s = bag.channel("/wind/speed", F64, "sensor")
        for t in times_s:
            t_ns = T0 + int(round(t * 1e9))
            bag.write(d, t_ns, encode_float64(direction))
            bag.write(s, t_ns, encode_float64(speed))


@pytest.fixture(scope="module")
def profile_bag(tmp_path_factory):
    """A closed bag with Float64, String and DiagnosticArray topics and its sources."""
    serialization = pytest.importorskip("rclpy.serialization")
    diagnostic_msgs = pytest.importorskip("diagnostic_msgs.msg")
    array = diagnostic_msgs.DiagnosticArray()
    array.header.stamp.sec = 1_767_225_601
    array.header.stamp.nanosec = 250_000_000
    array.header.frame_id = "seed_2c"
    array.status = [diagnostic_msgs.DiagnosticStatus(
        level=bytes([1]), name="cable_gallop: seed_2c", message="WARN: V/V_cr 0.91",
        hardware_id="stay 2C", values=[diagnostic_msgs.KeyValue(key="margin", value="1.25"),
                                       diagnostic_msgs.KeyValue(key="utilization",
                                                                value="0.91")])]
    path = tmp_path_factory.mktemp("profile") / "profile.mcap"
    speeds = [0.5 * k for k in range(20)]
    texts = [f"alert {k} — ä" for k in range(5)]
    with BagWriter(path) as bag:
        f = bag.channel("/wind/speed", F64, "sensor")
        s = bag.channel("/cable_gallop/alerts", STR, "latched")
        g = bag.channel("/diagnostics", DIAG)
        for k, v in enumerate(speeds):
            bag.write(f, T0 + k * 10**8, encode_float64(v))
        for k, text in enumerate(texts):
            bag.write(s, T0 + 2 * 10**9 + k, encode_string(text))
        bag.write(g, T0 + 3 * 10**9, serialization.serialize_message(array))
    return path, speeds, texts, array


# ---------------------------------------------------------------------------
# 1. the ROS 2 profile


def test_profile_header_schemas_channels_and_qos(profile_bag):
    path = profile_bag[0]
    rclpy_qos = pytest.importorskip("rclpy.qos")
    with open(path, "rb") as stream:
        reader = make_reader(stream, validate_crcs=True)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
    assert summary is not None
    names = {s.name for s in summary.schemas.values()}
    assert names == {F64, STR, DIAG}
    for schema in summary.schemas.values():
        assert schema.encoding == "ros2msg"
        assert schema.data.decode() == MESSAGE_DEFINITIONS[schema.name]
    expected_qos = {
        "/wind/speed": (rclpy_qos.ReliabilityPolicy.BEST_EFFORT,
                        rclpy_qos.DurabilityPolicy.VOLATILE, 50),
        "/cable_gallop/alerts": (rclpy_qos.ReliabilityPolicy.RELIABLE,
                                 rclpy_qos.DurabilityPolicy.TRANSIENT_LOCAL, 1),
        "/diagnostics": (rclpy_qos.ReliabilityPolicy.RELIABLE,
                         rclpy_qos.DurabilityPolicy.VOLATILE, 10),
    }
    assert {c.topic for c in summary.channels.values()} == set(expected_qos)
    for channel in summary.channels.values():
        assert channel.message_encoding == "cdr"
        profiles = yaml.safe_load(channel.metadata["offered_qos_profiles"])
        assert isinstance(profiles, list) and len(profiles) == 1
        qos = profiles[0]
        assert set(qos) == QOS_KEYS
        reliability, durability, depth = expected_qos[channel.topic]
        # rosbag2 metadata version 9 names the policies as rmw's short keys (rclpy's)
        assert qos["history"] == rclpy_qos.HistoryPolicy.KEEP_LAST.short_key
        assert qos["depth"] == depth
        assert qos["reliability"] == reliability.short_key
        assert qos["durability"] == durability.short_key
        assert qos["liveliness"] == rclpy_qos.LivelinessPolicy.AUTOMATIC.short_key
        for key in ("deadline", "lifespan", "liveliness_lease_duration"):
            # RMW_DURATION_INFINITE: INT64_MAX ns as {sec, nsec}
            assert qos[key] == {"sec": 9223372036, "nsec": 854775807}
            assert qos[key]["sec"] * 10**9 + qos[key]["nsec"] == 2**63 - 1
        assert qos["avoid_ros_namespace_conventions"] is False
    assert set(QOS_PROFILES) == {"sensor", "reliable", "latched"}


def test_profile_summary_statistics_indexes_and_crcs(profile_bag):
    path = profile_bag[0]
    with open(path, "rb") as stream:
        summary = make_reader(stream, validate_crcs=True).get_summary()
    stats = summary.statistics
    assert stats.message_count == 26
    assert stats.schema_count == 3 and stats.channel_count == 3
    by_topic = {summary.channels[k].topic: n for k, n in stats.channel_message_counts.items()}
    assert by_topic == {"/wind/speed": 20, "/cable_gallop/alerts": 5, "/diagnostics": 1}
    assert stats.message_start_time == T0
    assert stats.message_end_time == T0 + 3 * 10**9
    assert summary.chunk_indexes
    assert stats.chunk_count == len(summary.chunk_indexes)
    indexed = set()
    for index in summary.chunk_indexes:
        assert index.message_index_offsets and index.message_index_length > 0
        indexed |= set(index.message_index_offsets)
    assert indexed == set(summary.channels)
    with open(path, "rb") as stream:
        chunks = [r for r in StreamReader(stream, emit_chunks=True).records
                  if isinstance(r, Chunk)]
    assert len(chunks) == stats.chunk_count
    for chunk in chunks:
        assert chunk.compression == "zstd"
        assert chunk.uncompressed_crc != 0
        data = zstandard.ZstdDecompressor().decompress(
            chunk.data, max_output_size=chunk.uncompressed_size)
        assert zlib.crc32(data) == chunk.uncompressed_crc


def test_profile_read_back_with_mcap_and_mcap_ros2(profile_bag):
    from mcap_ros2.decoder import DecoderFactory

    path, speeds, texts, array = profile_bag
    with open(path, "rb") as stream:
        reader = make_reader(stream, validate_crcs=True, decoder_factories=[DecoderFactory()])
        raw = [(c.topic, m.log_time, m.sequence) for _, c, m in reader.iter_messages()]
        decoded = {}
        for _, channel, _, value in reader.iter_decoded_messages():
            decoded.setdefault(channel.topic, []).append(value)
    assert len(raw) == 26
    speed_seq = [seq for topic, _, seq in raw if topic == "/wind/speed"]
    assert speed_seq == list(range(20))  # per-channel sequence numbers
    assert [m.data for m in decoded["/wind/speed"]] == speeds
    assert [m.data for m in decoded["/cable_gallop/alerts"]] == texts
    (diag,) = decoded["/diagnostics"]
    assert diag.header.stamp.sec == array.header.stamp.sec
    assert diag.header.frame_id == "seed_2c"
    assert [(kv.key, kv.value) for kv in diag.status[0].values] == [
        ("margin", "1.25"), ("utilization", "0.91")]


def test_profile_read_back_with_rosbags_using_the_bags_definitions(profile_bag):
    """rosbags builds its types from the schemas in the file (no default typestore), so
    this fails if a MESSAGE_DEFINITIONS entry does not match the CDR that rclpy wrote."""
    anyreader = pytest.importorskip("rosbags.highlevel")
    path, speeds, texts, array = profile_bag
    got: dict[str, list] = {}
    with anyreader.AnyReader([path]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == {
            "/wind/speed": F64, "/cable_gallop/alerts": STR, "/diagnostics": DIAG}
        for connection, timestamp, rawdata in reader.messages():
            got.setdefault(connection.topic, []).append(
                (timestamp, reader.deserialize(rawdata, connection.msgtype)))
    assert [m.data for _, m in got["/wind/speed"]] == speeds
    assert [t for t, _ in got["/wind/speed"]] == [T0 + k * 10**8 for k in range(20)]
    assert [m.data for _, m in got["/cable_gallop/alerts"]] == texts
    ((_, diag),) = got["/diagnostics"]
    assert (diag.header.stamp.sec, diag.header.stamp.nanosec) == (1_767_225_601, 250_000_000)
    assert diag.header.frame_id == "seed_2c"
    (status,) = diag.status
    assert status.level == 1
    assert (status.name, status.message, status.hardware_id) == (
        "cable_gallop: seed_2c", "WARN: V/V_cr 0.91", "stay 2C")
    assert [(kv.key, kv.value) for kv in status.values] == [
        ("margin", "1.25"), ("utilization", "0.91")]


def test_writer_rejects_bad_arguments(tmp_path):
    with pytest.raises(BagError, match="flush interval must be positive"):
        BagWriter(tmp_path / "a.mcap", flush_interval=0.0)
    with pytest.raises(BagError, match="unknown compression"):
        BagWriter(tmp_path / "a.mcap", compression="gzip")
    with pytest.raises(BagError, match="cannot write bag"):
        BagWriter(tmp_path / "no" / "such" / "dir" / "a.mcap")
    with BagWriter(tmp_path / "b.mcap") as bag, pytest.raises(BagError,
                                                              match="no message definition"):
        bag.channel("/x", "my_msgs/msg/Unknown")


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_round_trip_each_compression(tmp_path, compression):
    path = tmp_path / "c.mcap"
    write_batches(path, batches=3, per_batch=10, compression=compression)
    messages, report = messages_of(path)
    assert values_of(messages) == [float(k) for k in range(30)]
    assert report.chunks == 3 and report.summary and report.losses() == []
    with open(path, "rb") as stream:
        assert len(list(make_reader(stream, validate_crcs=True).iter_messages())) == 30


# ---------------------------------------------------------------------------
# 2. MESSAGE_DEFINITIONS are the installed .msg files


def _field_lines(text: str) -> list[str]:
    """Field and constant lines without comments, blank lines or spacing differences."""
    out = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        kind, rest = line.split(None, 1)
        if "=" in rest:  # constant: NAME=VALUE
            name, value = rest.split("=", 1)
            out.append(f"{kind} {name.strip()}={value.strip()}")
        else:
            out.append(" ".join([kind, *rest.split()]))
    return out


def _sections(type_name: str, text: str | None = None) -> dict[str, str]:
    """pkg/Type -> field text of every section of a definition (main type first;
    default: the bag's own definition of ``type_name``)."""
    text = MESSAGE_DEFINITIONS[type_name] if text is None else text
    parts = text.split(SEPARATOR + "\n")
    pkg, _, name = type_name.split("/")
    sections = {f"{pkg}/{name}": parts[0]}
    for part in parts[1:]:
        head, _, body = part.partition("\n")
        assert head.startswith("MSG: "), head
        sections[head[len("MSG: "):]] = body
    return sections


@pytest.mark.parametrize("type_name", sorted(MESSAGE_DEFINITIONS))
def test_message_definitions_equal_installed_msg_files(type_name):
    if not SHARE.is_dir():
        pytest.skip(f"no share directory {SHARE}")
    sections = _sections(type_name)
    for section, body in sections.items():
        pkg, name = section.split("/")
        msg = SHARE / pkg / "msg" / f"{name}.msg"
        if not msg.exists():
            pytest.skip(f"{msg} is not installed")
        assert _field_lines(body) == _field_lines(msg.read_text(encoding="utf-8")), section
    # every non-primitive field type has its own section, each once
    primitives = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16",
                  "uint16", "int32", "uint32", "int64", "uint64", "string", "wstring"}
    pkg = type_name.split("/")[0]
    for body in sections.values():
        for line in _field_lines(body):
            kind = line.split()[0].split("[")[0]
            if kind in primitives:
                continue
            full = kind if "/" in kind else f"{pkg}/{kind}"
            assert full in sections, (type_name, kind)


def test_float64_multi_array_cdr_reads_back_with_rclpy_and_rosbags(tmp_path):
    """The fleet message's encoding: rclpy deserialises it to the same layout and data
    (rclpy's own serialisation leaves its padding bytes unset, so bytes are not
    compared), and rosbags reads it with the bag's definition."""
    serialization = pytest.importorskip("rclpy.serialization")
    from std_msgs.msg import Float64MultiArray

    dimensions = [("stay: a,b_2", 2, 6), ("field: x,y,z", 3, 3)]
    values = [1.5, -2.0, math.nan, math.inf, 1e-300, 7.0]
    data = encode_float64_multi_array(dimensions, values)
    message = serialization.deserialize_message(data, Float64MultiArray)
    assert [(d.label, d.size, d.stride) for d in message.layout.dim] == dimensions
    assert message.layout.data_offset == 0
    assert _bits(message.data) == _bits(values)
    path = tmp_path / "fleet.mcap"
    with BagWriter(path) as bag:
        bag.write(bag.channel("/fleet", "std_msgs/msg/Float64MultiArray"), T0, data)
    anyreader = pytest.importorskip("rosbags.highlevel")
    with anyreader.AnyReader([path]) as reader:
        ((connection, _, raw),) = list(reader.messages())
        got = reader.deserialize(raw, connection.msgtype)
    assert [(d.label, d.size, d.stride) for d in got.layout.dim] == dimensions
    assert _bits(got.data) == _bits(values)


def test_a_float64_multi_array_encoder_keeps_its_layout_for_every_message():
    """The node encodes the fleet layout once and each update's values after it: with
    labels whose lengths need padding before the data and none, every message reads back
    with rclpy, and values of another length are refused."""
    serialization = pytest.importorskip("rclpy.serialization")
    from std_msgs.msg import Float64MultiArray

    for label in ("stay: a", "stay: ab", "stay: abc", "stay: abcd"):
        dimensions = [(label, 2, 4), ("field: x,y", 2, 2)]
        encoder = Float64MultiArrayEncoder(dimensions, 4)
        heads = set()
        for values in ([1.0, 2.0, 3.0, 4.0], [math.nan, -0.0, 5e-324, -math.inf]):
            data = encoder.encode(tuple(values))
            assert data[-32:] == _bits(values)  # the values last, 8-byte aligned
            heads.add(data[:-32])
            message = serialization.deserialize_message(data, Float64MultiArray)
            assert [(d.label, d.size, d.stride) for d in message.layout.dim] == dimensions
            assert _bits(message.data) == _bits(values)
        assert len(heads) == 1 and (len(next(iter(heads))) - 4) % 8 == 0
        with pytest.raises(ValueError, match="holds 4 values, got 3"):
            encoder.encode([1.0, 2.0, 3.0])


def _bits(values) -> bytes:
    return struct.pack(f"<{len(values)}d", *values)


def test_message_definitions_cover_the_required_types():
    assert {F64, F32, STR, DIAG, "rosgraph_msgs/msg/Clock"} <= set(MESSAGE_DEFINITIONS)
    assert set(_sections(DIAG)) == {
        "diagnostic_msgs/DiagnosticArray", "std_msgs/Header", "builtin_interfaces/Time",
        "diagnostic_msgs/DiagnosticStatus", "diagnostic_msgs/KeyValue"}


# ---------------------------------------------------------------------------
# 3. CDR


FLOATS = [0.0, -0.0, 1.5, -273.15, 0.1, 1e300, -1e-300, float("inf"), float("-inf")]
TEXTS = ["", "a", "abc", "abcd", "héllo wörld ✓", "x" * 1000, '{"alert": "ERROR"}']


@pytest.mark.parametrize("value", FLOATS)
def test_cdr_float64_equals_rclpy(value):
    serialization = pytest.importorskip("rclpy.serialization")
    std_msgs = pytest.importorskip("std_msgs.msg")
    data = encode_float64(value)
    assert data == bytes(serialization.serialize_message(std_msgs.Float64(data=value)))
    assert decode_scalar(data, F64) == value
    assert serialization.deserialize_message(data, std_msgs.Float64).data == value


@pytest.mark.parametrize("value", [0.0, 1.5, -2.25, 0.1, 3.0e38, float("inf")])
def test_cdr_float32_equals_rclpy(value):
    serialization = pytest.importorskip("rclpy.serialization")
    std_msgs = pytest.importorskip("std_msgs.msg")
    data = encode_float32(value)
    assert data == bytes(serialization.serialize_message(std_msgs.Float32(data=value)))
    decoded = decode_scalar(data, F32)
    assert decoded == serialization.deserialize_message(data, std_msgs.Float32).data
    assert decoded == pytest.approx(value, rel=1e-7)


@pytest.mark.parametrize("text", TEXTS)
def test_cdr_string_equals_rclpy(text):
    serialization = pytest.importorskip("rclpy.serialization")
    std_msgs = pytest.importorskip("std_msgs.msg")
    data = encode_string(text)
    assert data == bytes(serialization.serialize_message(std_msgs.String(data=text)))
    assert decode_string(data) == text
    assert serialization.deserialize_message(data, std_msgs.String).data == text


def test_cdr_nan_round_trips():
    assert math.isnan(decode_scalar(encode_float64(math.nan), F64))
    assert math.isnan(decode_scalar(encode_float32(math.nan), F32))


def test_cdr_big_endian_payloads_decode():
    be = b"\x00\x00\x00\x00"
    assert decode_scalar(be + struct.pack(">d", -12.5), F64) == -12.5
    assert decode_scalar(be + struct.pack(">f", 0.75), F32) == 0.75
    raw = "größe".encode() + b"\x00"
    assert decode_string(be + struct.pack(">I", len(raw)) + raw) == "größe"


@pytest.mark.parametrize("data, type_name, words", [
    (b"", F64, "too short"),
    (b"\x00\x01\x00\x00", F64, "too short"),
    (encode_float64(1.0)[:-1], F64, "too short"),
    (b"\x00\x01\x00\x00\x00\x00", F32, "too short"),
    (b"\x00\x02\x00\x00" + bytes(8), F64, "unknown CDR header"),
    (b"\xff\xff\xff\xff" + bytes(4), F32, "unknown CDR header"),
])
def test_cdr_scalar_errors(data, type_name, words):
    with pytest.raises(BagError, match=words) as info:
        decode_scalar(data, type_name)
    assert type_name in str(info.value)


@pytest.mark.parametrize("data, words", [
    (b"", "malformed"),
    (b"\x00\x01\x00\x00\x01\x00", "malformed"),
    (b"\x00\x03\x00\x00" + bytes(5), "malformed"),
    (encode_string("hello")[:-2], "truncated"),
    (b"\x00\x01\x00\x00\x03\x00\x00\x00abc", "truncated"),  # no NUL terminator
])
def test_cdr_string_errors(data, words):
    with pytest.raises(BagError, match=words):
        decode_string(data)


# ---------------------------------------------------------------------------
# 4. metadata


def test_metadata_round_trip(tmp_path):
    path = tmp_path / "meta.mcap"
    records = {"cable_gallop_ros.synth_wind": {"preset": "storm", "seed": 11, "ratio": 0.5},
               "other": {"ünïcode": "✓", "empty": ""}}
    with BagWriter(path) as bag:
        for name, values in records.items():
            bag.metadata(name, values)
        channel = bag.channel("/wind/speed", F64)
        bag.write(channel, T0, encode_float64(1.0))
    expected = {name: {str(k): str(v) for k, v in values.items()}
                for name, values in records.items()}
    _, report = messages_of(path)
    assert report.metadata == expected
    with open(path, "rb") as stream:
        reader = make_reader(stream, validate_crcs=True)
        assert {m.name: m.metadata for m in reader.iter_metadata()} == expected
        assert reader.get_summary().statistics.metadata_count == 2


def test_metadata_survives_without_close(tmp_path):
    """Metadata written before a flush is on disk even if the writer never closes."""
    path = tmp_path / "open.mcap"
    bag = BagWriter(path)
    try:
        bag.metadata("m", {"a": "b"})
        channel = bag.channel("/wind/speed", F64)
        bag.write(channel, T0, encode_float64(2.0))
        bag.flush()
        messages, report = messages_of(path)
        assert report.metadata == {"m": {"a": "b"}}
        assert values_of(messages) == [2.0]
        assert report.truncated and not report.summary
    finally:
        bag.close()


# ---------------------------------------------------------------------------
# 5. crash safety

WRITER_SCRIPT = textwrap.dedent("""\
    import signal
    import sys
    import time

    from cable_gallop_ros.bag.encoding import encode_float64
    from cable_gallop_ros.bag.writing import BagWriter

    path = sys.argv[1]
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    written = [0]


    class Writer(BagWriter):
        def flush(self):
            super().flush()
            print(f"flushed {written[0]}", flush=True)


    with Writer(path, flush_interval=0.2) as bag:
        channel = bag.channel("/wind/speed", "std_msgs/msg/Float64", "sensor")
        while not stop:
            written[0] += 1
            bag.write(channel, time.time_ns(), encode_float64(float(written[0])))
            time.sleep(0.001)
    print(f"closed {written[0]}", flush=True)
""")


@pytest.fixture
def spawn(tmp_path):
    """Start the writer script (bounded); every process is killed in teardown."""
    script = tmp_path / "writer.py"
    script.write_text(WRITER_SCRIPT, encoding="utf-8")
    procs = []

    def start(bag: Path) -> subprocess.Popen:
        env = dict(os.environ, PYTHONPATH=str(REPO_ROOT) + os.pathsep
                   + os.environ.get("PYTHONPATH", ""))
        proc = subprocess.Popen([sys.executable, str(script), str(bag)], cwd=tmp_path,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env=env)
        procs.append(proc)
        deadline = time.monotonic() + 15.0
        while not (bag.exists() and bag.stat().st_size > 0):
            if proc.poll() is not None or time.monotonic() > deadline:
                proc.kill()
                out, err = proc.communicate(timeout=5)
                pytest.fail(f"writer did not start: {err}")
            time.sleep(0.02)
        return proc

    yield start
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
        try:
            proc.communicate(timeout=5)
        except subprocess.TimeoutExpired:
            pass


def _flushed_counts(stdout: str) -> list[int]:
    return [int(line.split()[1]) for line in stdout.splitlines() if line.startswith("flushed")]


def test_kill_9_loses_at_most_one_flush_interval(tmp_path, spawn):
    bag = tmp_path / "killed.mcap"
    proc = spawn(bag)
    time.sleep(1.5)
    killed_at = time.time_ns()
    proc.send_signal(signal.SIGKILL)
    stdout, _ = proc.communicate(timeout=10)
    assert proc.returncode == -signal.SIGKILL
    flushed = _flushed_counts(stdout)
    assert len(flushed) >= 3, stdout  # about 1.5 s / 0.2 s flushes

    messages, report = messages_of(bag)
    assert report.truncated and not report.summary
    assert report.bad_chunks == [] and report.non_monotonic == 0
    assert any("truncated" in loss for loss in report.losses())
    values = values_of(messages)
    # intact and in order: 1, 2, 3, ... with increasing log times
    assert values == [float(k) for k in range(1, len(values) + 1)]
    times = [m.log_time for m in messages]
    assert times == sorted(times)
    # everything that was reported flushed is there ...
    assert len(values) >= flushed[-1]
    # ... and what was lost is at most ~one flush interval (0.2 s) plus margin
    assert killed_at - times[-1] <= (0.2 + 0.3) * 1e9, (killed_at - times[-1]) / 1e9

    # The mcap library's own reader: make_reader picks the seeking reader, which starts
    # from the footer at the end of the file; a killed file has none, so it fails (with
    # mcap 1.6: RecordLengthLimitExceeded / an McapError). Only check it does not return
    # wrong data: whatever it yields must be a prefix of what read_bag read.
    from mcap.exceptions import McapError

    mcap_values = []
    with open(bag, "rb") as stream:
        try:
            for _, _, message in make_reader(stream, validate_crcs=True).iter_messages():
                mcap_values.append(decode_scalar(message.data, F64))
            mcap_outcome = "read"
        except (McapError, ValueError, EOFError) as exc:
            mcap_outcome = type(exc).__name__
    assert mcap_values == values[:len(mcap_values)]
    print(f"mcap make_reader on the killed file: {mcap_outcome}, {len(mcap_values)} messages")
    # Its streaming reader does read the complete chunks when asked for file order
    # (log-time order buffers everything first and so yields nothing), then fails at the
    # end (mcap 1.6: EndOfFile, or struct.error in a torn record) instead of stopping.
    from mcap.reader import NonSeekingReader

    streamed = []
    with open(bag, "rb") as stream:
        try:
            for _, _, message in NonSeekingReader(stream, validate_crcs=True).iter_messages(
                    log_time_order=False):
                streamed.append(decode_scalar(message.data, F64))
            stream_outcome = "read"
        except (McapError, ValueError, EOFError, struct.error) as exc:
            stream_outcome = type(exc).__name__
    assert streamed == values[:len(streamed)]
    print(f"mcap NonSeekingReader: {stream_outcome}, {len(streamed)} of {len(values)}")


def test_sigterm_closes_a_complete_file(tmp_path, spawn):
    bag = tmp_path / "terminated.mcap"
    proc = spawn(bag)
    time.sleep(0.7)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=10)
    assert proc.returncode == 0, stderr
    closed = [int(line.split()[1]) for line in stdout.splitlines() if line.startswith("closed")]
    assert len(closed) == 1
    messages, report = messages_of(bag)
    assert report.summary and not report.truncated and report.losses() == []
    assert values_of(messages) == [float(k) for k in range(1, closed[0] + 1)]
    with open(bag, "rb") as stream:
        reader = make_reader(stream, validate_crcs=True)
        assert reader.get_summary().statistics.message_count == closed[0]
        assert sum(1 for _ in reader.iter_messages()) == closed[0]


def test_time_bounded_flush_with_a_fake_clock(tmp_path):
    """A message waits at most flush_interval in memory (the clock decides)."""
    now = [0.0]
    path = tmp_path / "clock.mcap"
    bag = BagWriter(path, flush_interval=0.5, clock=lambda: now[0])
    try:
        channel = bag.channel("/wind/speed", F64)
        bag.write(channel, T0, encode_float64(1.0))
        now[0] = 0.4
        bag.write(channel, T0 + 1, encode_float64(2.0))
        # still in memory: only the header (written at once) is on disk
        assert path.stat().st_size > 0  # an MCAP from the first moment
        assert messages_of(path)[0] == []
        now[0] = 0.5
        bag.flush_if_due()
        assert values_of(messages_of(path)[0]) == [1.0, 2.0]
        now[0] = 0.6
        bag.write(channel, T0 + 2, encode_float64(3.0))
        assert len(messages_of(path)[0]) == 2
        now[0] = 1.2
        bag.write(channel, T0 + 3, encode_float64(4.0))  # due: written with this one
        assert values_of(messages_of(path)[0]) == [1.0, 2.0, 3.0, 4.0]
    finally:
        bag.close()
    assert messages_of(path)[1].summary


# ---------------------------------------------------------------------------
# 6. bad files


def test_empty_file(tmp_path):
    path = tmp_path / "empty.mcap"
    path.write_bytes(b"")
    with pytest.raises(BagError, match=r"empty \(0 bytes\)"):
        messages_of(path)


def test_text_file(tmp_path):
    path = tmp_path / "notes.mcap"
    path.write_text("speed,direction\n10,45\n", encoding="utf-8")
    with pytest.raises(BagError, match="not an MCAP file"):
        messages_of(path)


def test_missing_file(tmp_path):
    with pytest.raises(BagError, match="bag not found") as info:
        messages_of(tmp_path / "nope.mcap")
    assert "nope.mcap" in str(info.value)


def test_folder_that_is_not_a_bag_is_a_bag_error(tmp_path):
    with pytest.raises(BagError, match="folder without metadata.yaml or a recording's split"):
        messages_of(tmp_path)
    # bags of their own in a folder are not one recording: an archive, not a bag
    write_wind_bag(tmp_path / "monday.mcap", [0.0, 0.1])
    assert not is_rosbag2_folder(tmp_path)
    with pytest.raises(BagError, match="folder of bags"):
        messages_of(tmp_path)


def test_file_cut_in_the_middle(tmp_path):
    path = tmp_path / "full.mcap"
    offsets = write_batches(path, batches=4, per_batch=50)
    start, length = chunk_ranges(path)[2]
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[:start + length // 2])  # inside the third chunk
    messages, report = messages_of(cut)
    assert values_of(messages) == [float(k) for k in range(100)]  # the first two chunks
    assert report.truncated and not report.summary
    assert report.chunks == 2 and report.bad_chunks == []
    losses = report.losses()
    assert len(losses) == 1 and "truncated" in losses[0] and "100 messages" in losses[0]
    assert offsets[2] == start


def test_every_cut_gives_a_prefix(tmp_path):
    """Cut at every few bytes: never an exception, always a prefix, always reported."""
    path = tmp_path / "full.mcap"
    write_batches(path, batches=3, per_batch=20)
    raw = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    for end in range(8, len(raw), 7):
        cut.write_bytes(raw[:end])
        messages, report = messages_of(cut)
        values = values_of(messages)
        assert values == [float(k) for k in range(len(values))], end
        assert report.truncated, end
        assert report.losses(), end


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_damaged_chunk_is_skipped(tmp_path, compression):
    path = tmp_path / "damaged.mcap"
    write_batches(path, batches=4, per_batch=50, compression=compression)
    offset = damage_chunk(path, 2)
    messages, report = messages_of(path)
    assert values_of(messages) == [float(k) for k in list(range(100)) + list(range(150, 200))]
    assert [o for o, _ in report.bad_chunks] == [offset]
    reason = report.bad_chunks[0][1]
    assert "cannot decode" in reason or "CRC" in reason
    assert report.chunks == 3 and report.summary and not report.truncated
    losses = report.losses()
    assert len(losses) == 1 and f"chunk at byte {offset} skipped" in losses[0]


def test_damaged_first_chunk_keeps_later_chunks(tmp_path):
    path = tmp_path / "damaged.mcap"
    write_batches(path, batches=4, per_batch=50)
    offset = damage_chunk(path, 0)
    messages, report = messages_of(path)
    assert [o for o, _ in report.bad_chunks] == [offset]
    assert values_of(messages) == [float(k) for k in range(50, 200)]


def test_messages_on_undefined_channels_are_counted_as_lost(tmp_path):
    """Without a summary (a killed recorder) a damaged first chunk takes the channel
    definitions with it: the later messages cannot be attributed and must be reported."""
    path = tmp_path / "damaged.mcap"
    write_batches(path, batches=4, per_batch=50)
    offset = damage_chunk(path, 0)
    raw = path.read_bytes()
    cut = tmp_path / "no_summary.mcap"
    cut.write_bytes(raw[:chunk_ranges(path)[3][0]])  # drop the last chunk and the summary
    messages, report = messages_of(cut)
    assert [o for o, _ in report.bad_chunks] == [offset]
    assert messages == [] and report.orphaned == 100
    assert any("100 messages on channels whose definition was lost" in loss
               for loss in report.losses())


def test_bag_without_wind_topics(tmp_path, stays_and_settings):
    path = tmp_path / "other.mcap"
    with BagWriter(path) as bag:
        a = bag.channel("/chatter", STR)
        b = bag.channel("/imu/temperature", F64)
        bag.write(a, T0, encode_string("hi"))
        bag.write(b, T0, encode_float64(20.0))
    topics = messages_of(path)[1].topics
    assert topics == {"/chatter": STR, "/imu/temperature": F64}
    with pytest.raises(BagError, match="no wind topic ending in 'wind/speed'") as info:
        find_wind_topics(topics, None, None)
    assert "/chatter" in str(info.value) and "/imu/temperature" in str(info.value)
    stays, settings = stays_and_settings
    with pytest.raises(BagError, match="no wind topic") as info:
        replay_bag(path, ReplaySetup(stays, settings))
    assert "/chatter" in str(info.value) and "/imu/temperature" in str(info.value)
    with pytest.raises(BagError, match="has no topic /anemo/speed") as info:
        replay_bag(path, ReplaySetup(stays, settings), ReplayOptions(speed_topic="/anemo/speed"))
    assert "/chatter" in str(info.value)


def test_ambiguous_wind_topics():
    topics = {"/a/wind/speed": F64, "/b/wind/speed": F64, "/a/wind/direction": F64}
    with pytest.raises(BagError, match="several topics end in 'wind/speed'"):
        find_wind_topics(topics, None, None)
    assert find_wind_topics(topics, "/b/wind/speed", None) == (
        "/b/wind/speed", "/a/wind/direction")


@pytest.mark.parametrize("type_name, definition", [
    (STR, None),
    ("my_msgs/msg/Wind", "float64 speed\nfloat64 direction\n"),
])
def test_wind_topic_of_an_unsupported_type(tmp_path, stays_and_settings, type_name,
                                           definition):
    path = tmp_path / "typed.mcap"
    with BagWriter(path) as bag:
        s = bag.channel("/wind/speed", type_name, definition=definition)
        d = bag.channel("/wind/direction", F64)
        bag.write(s, T0, encode_string("12.0") if type_name == STR else bytes(20))
        bag.write(d, T0, encode_float64(45.0))
    stays, settings = stays_and_settings
    with pytest.raises(BagError, match=f"topic /wind/speed has type {type_name}") as info:
        replay_bag(path, ReplaySetup(stays, settings))
    assert "std_msgs/msg/Float64 or std_msgs/msg/Float32" in str(info.value)


def test_non_monotonic_log_times(tmp_path, stays_and_settings):
    path = tmp_path / "jumps.mcap"
    times = [0.1 * k for k in range(100)]
    for k in (20, 40, 60, 80, 90):  # a pair 2 s in the past after samples k-1
        times.insert(times.index(0.1 * k), 0.1 * k - 2.0)
    write_wind_bag(path, times)
    messages, report = messages_of(path)
    assert len(messages) == 2 * 105
    assert report.non_monotonic == 5  # the direction of each backward pair
    assert any("5 messages have a log time earlier" in loss for loss in report.losses())
    stays, settings = stays_and_settings
    summary = replay_bag(path, ReplaySetup(stays, settings))
    assert summary.rejected.get("out_of_order") == 10  # both sensors of each pair
    assert any("earlier" in loss for loss in summary.losses)
    assert summary.wind_messages == 210


def test_undecodable_wind_payloads_are_counted(tmp_path, stays_and_settings):
    path = tmp_path / "short.mcap"
    with BagWriter(path) as bag:
        d = bag.channel("/wind/direction", F64)
        s = bag.channel("/wind/speed", F64)
        for k in range(20):
            bag.write(d, T0 + k * 10**8, encode_float64(47.0))
            bag.write(s, T0 + k * 10**8, encode_float64(10.0) if k % 5 else b"\x00\x01")
    stays, settings = stays_and_settings
    summary = replay_bag(path, ReplaySetup(stays, settings))
    assert summary.undecodable == 4
    assert any("4 wind messages could not be decoded" in loss for loss in summary.losses)


# ---------------------------------------------------------------------------
# 7. CLI


def test_synth_wind_is_deterministic(tmp_path):
    paths = [tmp_path / name for name in ("a.mcap", "b.mcap", "c.mcap")]
    for path, seed in zip(paths, (None, None, 99)):
        args = ["synth-wind", path, "--preset", "faults"] + ([] if seed is None else
                                                              ["--seed", seed])
        result = run_cli(*args)
        assert result.returncode == 0, result.stderr
        assert "wrote" in result.stderr
    a, b, c = (message_tuples(p) for p in paths)
    assert a == b
    assert len(a) == len(bag_events(BAG_PRESETS["faults"]))
    assert [m[:3] for m in c] == [m[:3] for m in a]  # same topics and times
    assert [m[3] for m in c] != [m[3] for m in a]  # other values
    meta = messages_of(paths[2])[1].metadata["cable_gallop_ros.synth_wind"]
    assert "seed=99" in meta["recipe"] and "--seed 99" in meta["command"]


def test_replay_json(tmp_path, model_path):
    bag = tmp_path / "faults.mcap"
    assert run_cli("synth-wind", bag, "--preset", "faults").returncode == 0
    result = run_cli("replay", bag, "--model", model_path, "--json")
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert {"bag", "stays", "changes", "rejected", "losses"} <= set(data)
    assert data["bag"] == str(bag)
    assert data["losses"] == []
    assert list(data["stays"]) == ["seed_2c"]
    assert data["rejected"] == {"not_finite": 12, "negative_speed": 4,
                                "direction_out_of_range": 4}  # doc/bags.md


@pytest.mark.parametrize("content, words", [
    (b"", ["empty"]),
    (b"time,speed\n0,10\n", ["not an MCAP file"]),
    (None, ["bag not found"]),
])
def test_replay_bad_file_exits_2(tmp_path, model_path, content, words):
    bag = tmp_path / "bad.mcap"
    if content is not None:
        bag.write_bytes(content)
    result = run_cli("replay", bag, "--model", model_path)
    assert_one_error_line(result, *words)
    assert result.stdout == ""


def test_replay_bag_without_wind_exits_2(tmp_path, model_path):
    bag = tmp_path / "chatter.mcap"
    with BagWriter(bag) as writer:
        writer.write(writer.channel("/chatter", STR), T0, encode_string("hi"))
    result = run_cli("replay", bag, "--model", model_path, "--json")
    assert_one_error_line(result, "no wind topic", "/chatter")


# ---------------------------------------------------------------------------
# 8. bundled bags


BUNDLED = [BAGS / f"{name}.mcap" for name in sorted(BAG_PRESETS)]  # the wind bags


def test_bundled_bags_are_small():
    from cable_gallop_ros.vibration_bags import UNBUNDLED_PRESETS, VIBRATION_PRESETS

    every = sorted(BAGS.glob("*.mcap"))
    assert {p.stem for p in every} == set(BAG_PRESETS) | {
        f"vibration_{name}" for name in VIBRATION_PRESETS.keys() - UNBUNDLED_PRESETS}
    sizes = {p.name: p.stat().st_size for p in every}
    # Under 2 MB each but the onset bag (a day of 1 Hz samples, 4.5 MB: the damping
    # trend needs the hours, doc/vibration.md).
    assert all(size < 2 * 1024 * 1024 for name, size in sizes.items()
               if name != "vibration_onset.mcap"), sizes
    assert sizes["vibration_onset.mcap"] < 5 * 1024 * 1024
    assert sum(sizes.values()) < 10 * 1024 * 1024, sizes


@pytest.mark.parametrize("path", BUNDLED, ids=lambda p: p.stem)
def test_bundled_bag_reads_without_losses(path):
    messages, report = messages_of(path)
    assert report.losses() == [] and report.summary and not report.truncated
    assert report.topics == {"/wind/speed": F64, "/wind/direction": F64}
    meta = report.metadata["cable_gallop_ros.synth_wind"]
    assert meta["preset"] == path.stem
    assert meta["recipe"] == repr(BAG_PRESETS[path.stem])
    events = bag_events(BAG_PRESETS[path.stem])
    assert len(messages) == len(events)
    for message, (t_ns, sensor, value) in zip(messages, events):
        assert message.topic == f"/wind/{sensor}" and message.log_time == t_ns
        assert message.data == encode_float64(value)


@pytest.mark.parametrize("path", BUNDLED, ids=lambda p: p.stem)
def test_bundled_bag_regenerates_identically(tmp_path, path, capsys):
    out = tmp_path / path.name
    assert cli.main(["synth-wind", str(out), "--preset", path.stem]) == 0
    capsys.readouterr()
    assert message_tuples(out) == message_tuples(path)


def test_bundled_bag_regenerates_identically_from_the_command_line(tmp_path):
    out = tmp_path / "faults.mcap"
    result = run_cli("synth-wind", out, "--preset", "faults")
    assert result.returncode == 0, result.stderr
    assert message_tuples(out) == message_tuples(BAGS / "faults.mcap")


# ---------------------------------------------------------------------------
# 8. rosbag2 folders, recovery, definitions of installed interfaces


def _mcap_and_rosbags_values(path) -> tuple[list, list]:
    """The wind speeds of ``path`` as the mcap library (indexed reader, CRCs checked) and
    rosbags (its schemas) read them; both raise on a file they cannot open."""
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    with open(path, "rb") as stream:
        reader = make_reader(stream, validate_crcs=True, decoder_factories=[DecoderFactory()])
        assert reader.get_summary() is not None
        by_mcap = [m.data for _, _, _, m in reader.iter_decoded_messages()]
    with AnyReader([Path(path)]) as reader:
        by_rosbags = [reader.deserialize(raw, c.msgtype).data
                      for c, _, raw in reader.messages()]
    return by_mcap, by_rosbags


def write_rosbag2_folder(folder: Path, splits: list[list[float]], order: list[int]) -> Path:
    """A rosbag2 folder: split k holds speeds splits[k] (0.1 s apart, continuing in
    time); metadata.yaml lists the files in ``order``."""
    folder.mkdir()
    names, k = [], 0
    for index, values in enumerate(splits):
        name = f"{folder.name}_{index}.mcap"
        with BagWriter(folder / name) as bag:
            channel = bag.channel("/wind/speed", F64, "sensor")
            for value in values:
                bag.write(channel, T0 + k * 10**8, encode_float64(value))
                k += 1
        names.append(name)
    metadata = {"rosbag2_bagfile_information": {
        "version": 9, "storage_identifier": "mcap",
        "relative_file_paths": [names[i] for i in order], "compression_mode": ""}}
    (folder / "metadata.yaml").write_text(yaml.safe_dump(metadata), encoding="utf-8")
    return folder


def test_rosbag2_folder_is_read_in_the_order_its_metadata_lists(tmp_path):
    folder = write_rosbag2_folder(tmp_path / "run", [[1.0, 2.0], [3.0], [4.0, 5.0]], [0, 1, 2])
    messages, report = messages_of(folder)
    assert values_of(messages) == [1.0, 2.0, 3.0, 4.0, 5.0]
    assert report.summary and report.losses() == [] and len(report.files) == 3
    assert bag_size(folder) == sum(f.stat().st_size for f in folder.glob("*.mcap"))
    assert report.bytes_read < bag_size(folder)  # counted across the files
    assert summary_topics(folder) == {"/wind/speed": F64}
    shuffled = write_rosbag2_folder(tmp_path / "shuffled", [[1.0], [2.0]], [1, 0])
    messages, report = messages_of(shuffled)
    assert values_of(messages) == [2.0, 1.0]
    assert report.non_monotonic == 1  # the metadata's order, not the file names'


def test_rosbag2_folder_without_metadata_reads_its_files_by_split_index(tmp_path):
    folder = write_rosbag2_folder(tmp_path / "crashed", [[float(k)] for k in range(12)],
                                  list(range(12)))
    (folder / "metadata.yaml").unlink()  # a recorder that died before writing it
    assert is_rosbag2_folder(folder)
    assert values_of(messages_of(folder)[0]) == [float(k) for k in range(12)]


@pytest.mark.parametrize("metadata, words", [
    ("rosbag2_bagfile_information: {storage_identifier: sqlite3, relative_file_paths: [a.db3]}",
     "storage 'sqlite3' is not supported"),
    ("rosbag2_bagfile_information: {storage_identifier: mcap, relative_file_paths: []}",
     "lists no files"),
    ("rosbag2_bagfile_information: {storage_identifier: mcap, compression_mode: FILE, "
     "compression_format: lz4, relative_file_paths: [a.mcap.lz4]}",
     "compressed as a whole with 'lz4' are not supported"),
    ("just text", "not a rosbag2 metadata file"),
    # Found by the property tests: a name longer than a file name can be (the message
    # was 2000 characters long), and a lone surrogate (a UnicodeEncodeError traceback).
    ("rosbag2_bagfile_information: {storage_identifier: mcap, relative_file_paths: [" +
     "x" * 2000 + ".mcap]}", "is not a file name"),
    ('rosbag2_bagfile_information: {storage_identifier: mcap, relative_file_paths: '
     '["\\ud800.mcap"]}', "is not a file name"),
])
def test_bad_rosbag2_metadata_is_refused_in_one_line(tmp_path, model_path, metadata, words):
    folder = tmp_path / "bad"
    folder.mkdir()
    (folder / "metadata.yaml").write_text(metadata, encoding="utf-8")
    assert_one_error_line(run_cli("replay", folder, "--model", model_path), words)


def test_replay_of_a_rosbag2_folder_equals_the_replay_of_the_joined_file(
        tmp_path, stays_and_settings):
    stays, settings = stays_and_settings
    joined = tmp_path / "joined.mcap"
    write_wind_bag(joined, [0.1 * k for k in range(300)], speed=14.0)
    folder = tmp_path / "split"
    folder.mkdir()
    messages = messages_of(joined)[0]
    for index, part in enumerate((messages[:250], messages[250:])):
        with BagWriter(folder / f"split_{index}.mcap") as bag:
            for m in part:
                bag.write(bag.channel(m.topic, m.type_name, "sensor"), m.log_time, m.data)
    (folder / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": {
        "storage_identifier": "mcap",
        "relative_file_paths": ["split_0.mcap", "split_1.mcap"]}}), encoding="utf-8")
    setup = ReplaySetup(stays, settings)
    one, two = (replay_bag(path, setup).to_json() for path in (joined, folder))
    for summary in (one, two):
        summary.pop("bag")
    assert one == two and one["wind_messages"] == 600


def test_recover_after_kill_9_gives_a_file_every_reader_opens(tmp_path, spawn):
    bag = tmp_path / "killed.mcap"
    proc = spawn(bag)
    time.sleep(1.0)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=10)
    messages, report = messages_of(bag)
    assert report.truncated and len(messages) > 100
    from rosbags.highlevel import AnyReader

    with pytest.raises(Exception):  # noqa: B017 - whatever rosbags raises for a torn file
        with AnyReader([bag]) as reader:
            list(reader.messages())
    recovered = tmp_path / "recovered.mcap"
    result = run_cli("recover", bag, "-o", recovered)
    assert result.returncode == 0, result.stderr
    assert f"recovered {len(messages)} messages on 1 topics" in result.stderr
    assert "not recovered: file is truncated" in result.stderr
    again, report = messages_of(recovered)
    assert report.summary and report.losses() == []
    assert [(m.log_time, m.data) for m in again] == [(m.log_time, m.data) for m in messages]
    by_mcap, by_rosbags = _mcap_and_rosbags_values(recovered)
    assert by_mcap == by_rosbags == values_of(messages)
    with open(recovered, "rb") as stream:
        summary = make_reader(stream).get_summary()
    (channel,) = summary.channels.values()
    assert (yaml.safe_load(channel.metadata["offered_qos_profiles"])[0]["reliability"]
            == "best_effort")
    assert_one_error_line(run_cli("recover", bag, "-o", bag), "must be a new file")


def test_recovered_bag_keeps_schemas_metadata_and_times(tmp_path, profile_bag):
    path = profile_bag[0]
    recovered = tmp_path / "copy.mcap"
    report = recover_bag(path, recovered)
    assert report.losses() == []
    original, copy = messages_of(path), messages_of(recovered)
    assert [tuple(m) for m in original[0]] == [tuple(m) for m in copy[0]]
    assert copy[1].schemas == original[1].schemas
    assert copy[1].channel_metadata == original[1].channel_metadata


@pytest.mark.parametrize("type_name", sorted(MESSAGE_DEFINITIONS))
def test_installed_definitions_equal_the_bags_own(type_name):
    """interfaces.message_definition (what `record` writes) and the hand-written
    definitions (what the ROS-free writers use) describe the same fields, in the
    rosbag2 layout: the same sections in the same order."""
    pytest.importorskip("std_msgs")
    installed = _sections(type_name, interfaces.message_definition(type_name))
    own = _sections(type_name)
    assert list(installed) == list(own)
    for name, body in own.items():
        assert _field_lines(installed[name]) == _field_lines(body), name


def test_definition_of_a_type_with_nested_dependencies_reads_back(tmp_path):
    """rcl_interfaces/msg/Log (rosout) through mcap_ros2 and rosbags."""
    rclpy_serialization = pytest.importorskip("rclpy.serialization")
    from rcl_interfaces.msg import Log

    text = interfaces.message_definition("rcl_interfaces/msg/Log")
    assert text.startswith((SHARE / "rcl_interfaces/msg/Log.msg").read_text())
    assert "\n\n" + SEPARATOR + "\nMSG: builtin_interfaces/Time\n" in text
    message = Log(name="node", msg="hello", file="f.py", function="g", line=7, level=20)
    message.stamp.sec = 5
    path = tmp_path / "log.mcap"
    with BagWriter(path) as bag:
        bag.write(bag.channel("/rosout", "rcl_interfaces/msg/Log", definition=text), T0,
                  rclpy_serialization.serialize_message(message))
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    with open(path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        ((_, _, _, decoded),) = list(reader.iter_decoded_messages())
    with AnyReader([path]) as reader:
        ((connection, _, raw),) = list(reader.messages())
        by_rosbags = reader.deserialize(raw, connection.msgtype)
    for got in (decoded, by_rosbags):
        assert (got.name, got.msg, got.line, got.stamp.sec) == ("node", "hello", 7, 5)


@pytest.mark.parametrize("type_name", [
    "os/msg/path", "../std_msgs/msg/Float64", "std_msgs/srv/Empty", "std_msgs.msg/Float64",
    "std_msgs/msg/Float64.x", "std_msgs/msg/", "std_msgs//msg/Float64", "1pkg/msg/Type",
    "std_msgs/msg/NoSuchType", "cable_gallop_ros/msg/Anything", "std_msgs/msg/Float64\n",
    "this/msg/Zen", "./msg/Float64", "std_msgs/msg/__class__", "std_msgs/msg/_Float64",
])
def test_type_names_are_checked_before_anything_is_imported(type_name):
    with pytest.raises(interfaces.InterfaceError) as info:
        interfaces.check_installed(type_name)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("profiles", [
    "a: " + "[" * 3000 + "]" * 3000, "- " * 3000 + "x", "[1, 2]", "- {reliability: x}"])
def test_unreadable_recorded_qos_is_a_named_loss_not_a_crash(tmp_path, profiles):
    path = tmp_path / "qos.mcap"
    writer = BagWriter(path)
    channel = writer.channel("/wind/speed", "std_msgs/msg/Float64",
                             metadata={"offered_qos_profiles": profiles})
    writer.write(channel, 1, encode_float64(3.0))
    writer.close()
    report = ReadReport()
    assert len(list(read_bag(path, report))) == 1
    assert report.qos["/wind/speed"] == {}
    (loss,) = report.losses()
    assert loss.startswith("recorded QoS of /wind/speed unreadable (")


# ---------------------------------------------------------------------------
# damage that once cost minutes or named nothing


def test_gigabytes_of_zeros_after_a_valid_start_are_refused_at_once(tmp_path, model_path):
    """A valid MCAP start then 2 GiB of zeros (a sparse file): the reader stops at the
    first byte that is no record instead of scanning it all (13 minutes, once)."""
    path = tmp_path / "zeros.mcap"
    path.write_bytes((BAGS / "storm.mcap").read_bytes()[:4096])
    with open(path, "r+b") as handle:
        handle.truncate(4096 + 2 * 1024**3)
    result = run_cli("replay", path, "--model", model_path, timeout=60)
    assert_one_error_line(result, "zeros.mcap", "no readable channel", "truncated")


@pytest.mark.parametrize(("damage", "words"), [
    ("random", ("no MCAP record at byte 8",)),
    ("cut", ("runs past the end of the file",)),
])
def test_a_bag_without_a_readable_channel_names_its_damage(tmp_path, model_path, damage,
                                                           words):
    data = (BAGS / "storm.mcap").read_bytes()
    path = tmp_path / f"{damage}.mcap"
    path.write_bytes(data[:8] + bytes([0xFF]) + os.urandom(5000) if damage == "random"
                     else data[:3000])
    result = run_cli("replay", path, "--model", model_path)
    assert_one_error_line(result, f"{damage}.mcap", "no readable channel", *words)


def test_diagnostic_array_cdr_equals_rclpy_serialization_with_repeated_strings():
    """The node's /diagnostics encoder (one pass, strings cached across calls) gives the
    message rclpy reads back and the length rclpy serializes (rclpy leaves its padding
    bytes uninitialised, ours are zero), at every alignment, the second time too."""
    diagnostic_msgs = pytest.importorskip("diagnostic_msgs.msg")
    serialization = pytest.importorskip("rclpy.serialization")
    texts = ["", "a", "ab", "abc", "abcd", "é", "€ 1.250", "stay0001: margin", "x" * 37]
    statuses = [(k % 4, texts[k % 9], texts[(k + 3) % 9], texts[(2 * k) % 9],
                 [(texts[(k + j) % 9], texts[(k * j) % 9]) for j in range(k % 5)])
                for k in range(40)]
    for stamp_ns in (0, 1_765_000_000_123_456_789, -1_500_000_000):
        array = diagnostic_msgs.DiagnosticArray()
        array.header.stamp.sec, array.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        array.status = [diagnostic_msgs.DiagnosticStatus(
            level=bytes([level]), name=name, message=message, hardware_id=hardware_id,
            values=[diagnostic_msgs.KeyValue(key=key, value=value) for key, value in values])
            for level, name, message, hardware_id, values in statuses]
        size = len(serialization.serialize_message(array))
        for _ in range(2):
            data = encode_diagnostic_array(stamp_ns, statuses)
            assert len(data) == size
            assert serialization.deserialize_message(
                data, diagnostic_msgs.DiagnosticArray) == array


def test_a_diagnostic_array_encoded_a_status_at_a_time_is_the_whole_arrays_bytes():
    """The node encodes a large fleet's array in slices: added one status at a time, it
    is byte for byte the array encoded at once; a count that was not met is refused."""
    statuses = [(k % 4, f"monitor: s{k}", "stable" * (k % 3), f"s{k}",
                 [(f"key {j}", f"{k * j / 7:.3f}") for j in range(k % 6)]) for k in range(30)]
    whole = encode_diagnostic_array(1_765_000_000_000_000_123, statuses)
    encoder = DiagnosticArrayEncoder(1_765_000_000_000_000_123, len(statuses))
    for status in statuses[:-1]:
        encoder.add(status)
    with pytest.raises(ValueError, match="29 of 30 statuses"):
        encoder.data()
    encoder.add(statuses[-1])
    assert encoder.data() == whole
