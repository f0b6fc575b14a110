"""Property-based tests of the bag reader (bag.reading.read_bag and friends) and of the offline
replay over damaged and hostile bags.

Inputs: the shipped bags (bags/faults.mcap, bags/veer.mcap) and rewrites of faults.mcap
in several chunks (uncompressed, so that edits land inside the records, and lz4), damaged
as a disk, a copy or a killed recorder would: truncated at any offset, bytes flipped,
garbage inserted, words overwritten with huge lengths, ranges deleted, with offsets aimed
at record starts and length fields as often as anywhere. And bags written from scratch
with hostile content: QoS metadata nested deep, alias bombs, huge strings, schema names
that are not names, payloads that are not CDR, log times anywhere in 64 bits; and
rosbag2 folders whose metadata.yaml is edited.

Contract: the bag is read (what it delivers is the original or the report names a loss),
or a BagError (a UserError) of one line names the file; a replay returns its summary
(rejects counted by reason) or a UserError; never another exception, never a hang (a
hard time limit per call), never a write to an input (the originals and every damaged
copy are checked after each call, the command line's on copies too).
"""

from __future__ import annotations

import math
import os
import shutil
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
import yaml
from hypothesis import event, given
from hypothesis import strategies as st
from property_support import (
    NUMPY_WARNINGS_FAIL,
    RAW_YAML_VALUES,
    REPO_ROOT,
    Labelled,
    apply_mutations,
    assert_clear_error,
    byte_mutations,
    document_edits,
    dump_yaml,
    outcome,
    property_settings,
    snapshot,
    unchanged,
)

from cable_gallop_ros.bag import BagError
from cable_gallop_ros.bag.encoding import MESSAGE_DEFINITIONS, encode_float32, encode_float64
from cable_gallop_ros.bag.reading import ReadReport, read_bag, summary_topics
from cable_gallop_ros.bag.recovery import recover_bag
from cable_gallop_ros.bag.writing import BagWriter
from cable_gallop_ros.errors import UserError
from cable_gallop_ros.pairing import REJECT_REASONS
from cable_gallop_ros.replay.engines import replay_bag
from cable_gallop_ros.replay.setup import ReplayOptions, replay_setup

pytestmark = NUMPY_WARNINGS_FAIL

BAGS = REPO_ROOT / "bags"
F64 = "std_msgs/msg/Float64"
T0 = 1_767_225_600 * 10**9  # 2026-01-01T00:00:00Z [ns]
SECONDS = 30.0  # hard limit of one read or replay (a few tenths of a second each)
_RECORD = struct.Struct("<BQ")


@pytest.fixture(scope="module", autouse=True)
def shipped_bags_untouched():
    before = snapshot([BAGS])
    yield
    assert snapshot([BAGS]) == before


def _messages(path: Path) -> tuple[list[tuple], ReadReport]:
    report = ReadReport()
    messages = [(m.topic, m.type_name, m.log_time, m.publish_time, m.data)
                for m in read_bag(path, report)]
    return messages, report


def _rewrite(source: Path, target: Path, compression: str, per_chunk: int) -> None:
    """``source``'s messages in chunks of ``per_chunk`` messages."""
    with BagWriter(target, flush_interval=1e9, compression=compression) as bag:
        channels = {}
        for k, (topic, type_name, log_time, publish_time, data) in enumerate(
                _messages(source)[0]):
            if topic not in channels:
                channels[topic] = bag.channel(topic, type_name, "sensor")
            bag.write(channels[topic], log_time, data, publish_time)
            if k % per_chunk == per_chunk - 1:
                bag.flush()


def _hot_offsets(data: bytes) -> set[int]:
    """Record starts and length fields of ``data``: top-level records and, in
    uncompressed chunks, the records inside them."""
    hot, offset = set(), 8
    while offset + 9 <= len(data):
        opcode, length = _RECORD.unpack_from(data, offset)
        hot.update((offset, offset + 1))
        if opcode == 0x06 and offset + 9 + 40 <= len(data):  # a chunk: its header fields
            body = offset + 9
            hot.update(body + k for k in (0, 8, 16, 24, 28))
            (name_length,) = struct.unpack_from("<I", data, body + 28)
            if name_length == 0:  # uncompressed: aim at the records inside too
                inner, end = body + 32 + 8, min(body + 9 + length, len(data))
                while inner + 9 <= end:
                    hot.update((inner, inner + 1))
                    inner += 9 + _RECORD.unpack_from(data, inner)[1]
        offset += 9 + length
    return hot


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    """name -> Labelled((bytes, original messages, hot offsets)) of each bag variant."""
    folder = tmp_path_factory.mktemp("bag_variants")
    paths = {"faults": BAGS / "faults.mcap", "veer": BAGS / "veer.mcap",
             "faults_plain": folder / "faults_plain.mcap",
             "faults_lz4": folder / "faults_lz4.mcap"}
    _rewrite(paths["faults"], paths["faults_plain"], "none", 700)
    _rewrite(paths["faults"], paths["faults_lz4"], "lz4", 900)
    out = {}
    for name, path in paths.items():
        data = path.read_bytes()
        messages, report = _messages(path)
        assert report.losses() == [] and messages
        out[name] = Labelled((data, messages, _hot_offsets(data)), name)
    return out


@pytest.fixture(scope="module")
def setup(seed_only_model_path):
    return replay_setup(model_path=str(seed_only_model_path))


def _damaged(bags, name: str, data) -> tuple[bytes, list, list]:
    raw, messages, hot = bags[name].value
    steps = data.draw(byte_mutations(len(raw), hot), label="mutations")
    return apply_mutations(raw, steps), messages, steps


def _silent_change_possible(steps) -> bool:
    """A chunk whose CRC field is zeroed has no CRC (the format's "not computed"), so an
    edit inside it cannot be seen; such examples are only held to the no-crash rule."""
    return any(step[0] == "overwrite" and not any(step[2]) for step in steps)


@property_settings(max_examples=300, deadline_s=10.0)
@given(st.sampled_from(["faults", "veer", "faults_plain", "faults_lz4"]), st.data())
def test_damaged_bags_are_read_with_their_losses_named_or_refused(bags, name, data):
    damaged, original, steps = _damaged(bags, name, data)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder).resolve() / "damaged.mcap"
        path.write_bytes(damaged)
        with unchanged(path.parent):
            kind, value = outcome(lambda: _messages(path), SECONDS, "read_bag")
            if kind == "ok":
                outcome(lambda: summary_topics(path), SECONDS, "summary_topics")
    event(kind)
    if kind == "error":
        assert isinstance(value, BagError)
        assert_clear_error(value, path)
        return
    messages, report = value
    assert report.messages == len(messages)
    if messages != original and not _silent_change_possible(steps):
        assert report.losses(), "the messages changed and the report says nothing"


@property_settings(max_examples=150, deadline_s=10.0)
@given(st.sampled_from(["faults", "faults_plain", "faults_lz4"]), st.data())
def test_damaged_bags_replay_with_counted_rejects_or_are_refused(bags, setup, name, data):
    damaged, original, steps = _damaged(bags, name, data)
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder).resolve()
        path = root / "damaged.mcap"
        path.write_bytes(damaged)
        csv_path = root / "out" / "replay.csv"
        csv_path.parent.mkdir()
        with unchanged(path):
            kind, value = outcome(lambda: replay_bag(path, setup,
                                                     ReplayOptions(csv_path=str(csv_path))),
                                  SECONDS, "replay_bag")
    event(kind)
    if kind == "error":
        assert isinstance(value, UserError)
        assert_clear_error(value, path)
        return
    assert set(value.rejected) <= set(REJECT_REASONS)
    assert all(count > 0 for count in value.rejected.values())
    assert value.wind_messages > 0 and value.updates <= value.wind_messages
    for stay in value.stays.values():
        assert math.isnan(stay.peak_utilization) or stay.peak_utilization >= 0.0
        assert all(seconds >= 0.0 or not math.isfinite(seconds)
                   for seconds in stay.seconds_in_level.values())
    delivered = [m for m in _messages_or_none(damaged) if m[0] in
                 (value.speed_topic, value.direction_topic)]
    wanted = [m for m in original if m[0] in (value.speed_topic, value.direction_topic)]
    if delivered != wanted and not _silent_change_possible(steps):
        assert value.losses, "the replay's input changed and its summary says nothing"


def _messages_or_none(data: bytes) -> list:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "copy.mcap"
        path.write_bytes(data)
        try:
            return _messages(path)[0]
        except BagError:
            return []


# ---------------------------------------------------------------------------
# Bags written from scratch with hostile content


_QOS_TEXTS = st.one_of(
    RAW_YAML_VALUES,
    st.sampled_from(["- reliability: .inf\n  durability: 1", "- reliability: 1e400",
                     "- {reliability: [1], durability: {}}", "[{reliability: 1}]",
                     "- reliability: 99999999999999999999999999\n  durability: 2",
                     "- reliability: '1'\n  durability: '2'", "{}", "", "- - - -"]),
)
_TYPES = st.sampled_from([F64, "std_msgs/msg/Float32", "./msg/Float64",
                          "std_msgs/msg/__class__", "", "x" * 5000, "this/msg/Zen",
                          "std_msgs/msg/String", "a/b/c/d", "std_msgs//Float64"])
_TOPICS = st.sampled_from(["/wind/speed", "/wind/direction", "/ns/wind/speed", "",
                           "/x" * 2000, "wind/speed", "/wind/speed\x00", "/ünï/wind/speed"])
_PAYLOADS = st.one_of(st.floats().map(encode_float64), st.floats(width=32).map(encode_float32),
                      st.binary(max_size=24))
_TIMES = st.one_of(st.integers(0, 2**64 - 1), st.sampled_from([0, 1, 2**63 - 10, 2**64 - 1]),
                   st.integers(T0, T0 + 60 * 10**9))


@st.composite
def hostile_bags(draw):
    """(channels, messages, metadata records) of a bag to write with BagWriter."""
    channels = draw(st.lists(st.tuples(_TOPICS, _TYPES, _QOS_TEXTS), min_size=1, max_size=4,
                             unique_by=lambda c: c[0]))
    messages = draw(st.lists(st.tuples(st.integers(0, len(channels) - 1), _TIMES, _PAYLOADS),
                             max_size=40))
    metadata = draw(st.dictionaries(st.text(max_size=10), st.dictionaries(
        st.text(max_size=10), st.one_of(st.text(max_size=10), RAW_YAML_VALUES), max_size=3),
        max_size=2))
    return Labelled((channels, messages, metadata),
                    f"{len(channels)} channels ({', '.join(repr(c[:2])[:60] for c in channels)}"
                    f"), {len(messages)} messages")


def _write_hostile(path: Path, channels, messages, metadata) -> None:
    with BagWriter(path, compression="none") as bag:
        ids = []
        for topic, type_name, qos in channels:
            definition = MESSAGE_DEFINITIONS.get(type_name, "float64 data\n")
            ids.append(bag.channel(topic, type_name, definition=definition,
                                   metadata={"offered_qos_profiles": qos}))
        for index, log_time, payload in messages:
            bag.write(ids[index], log_time, payload)
        for name, values in metadata.items():
            bag.metadata(name, values)


@property_settings(max_examples=100, deadline_s=10.0)
@given(hostile_bags())
def test_hostile_bags_are_read_replayed_and_recovered_or_refused(setup, bag):
    channels, messages, metadata = bag.value
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder).resolve()
        path = root / "hostile.mcap"
        try:
            _write_hostile(path, channels, messages, metadata)
        except (ValueError, UnicodeEncodeError, struct.error):
            return  # not even writable (e.g. a topic with a lone surrogate)
        before = snapshot([path])
        results = [
            outcome(lambda: _messages(path), SECONDS, "read_bag"),
            outcome(lambda: summary_topics(path), SECONDS, "summary_topics"),
            outcome(lambda: replay_bag(path, setup), SECONDS,
                    "replay_bag"),
            outcome(lambda: recover_bag(path, root / "recovered.mcap"), SECONDS,
                    "recover_bag"),
        ]
        assert snapshot([path]) == before, "an input was written to"
        for kind, value in results:
            if kind == "error":
                assert_clear_error(value, path)
        read_kind, read = results[0]
        assert read_kind == "ok"  # the writer's own file always reads
        # Only named losses: an unreadable recorded QoS (played with the default QoS), and
        # log times at or past 2^63 ns, skipped and counted (far_future).
        report = read[1]
        named = len(report.unreadable_qos) + (report.far_future > 0)
        far = sum(1 for _, log_time, _ in messages if log_time >= 2**63)
        assert report.far_future == far
        assert len(read[0]) == len(messages) - far and len(report.losses()) == named or \
            report.non_monotonic
        if results[2][0] == "ok":
            summary = results[2][1]
            assert set(summary.rejected) <= set(REJECT_REASONS)
            assert summary.wind_messages <= len(messages)


# ---------------------------------------------------------------------------
# rosbag2 folders


@pytest.fixture(scope="module")
def rosbag2_metadata():
    return Labelled({"rosbag2_bagfile_information": {
        "version": 9, "storage_identifier": "mcap", "duration": {"nanoseconds": 60},
        "relative_file_paths": ["run_0.mcap"], "compression_mode": "",
        "compression_format": "", "topics_with_message_count": [
            {"topic_metadata": {"name": "/wind/speed", "type": F64,
                                "offered_qos_profiles": ""}, "message_count": 1}]}},
        "rosbag2 metadata.yaml")


@property_settings(max_examples=100)
@given(st.data())
def test_rosbag2_folders_with_edited_metadata_are_read_or_refused(rosbag2_metadata, data):
    edited = data.draw(document_edits(rosbag2_metadata.value), label="edited")
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder).resolve() / "run"
        root.mkdir()
        shutil.copyfile(BAGS / "faults.mcap", root / "run_0.mcap")
        (root / "metadata.yaml").write_text(dump_yaml(edited.tree), encoding="utf-8")
        with unchanged(root):
            kind, value = outcome(lambda: _messages(root), SECONDS, "read_bag (rosbag2)")
    event(kind)
    if kind == "error":
        assert isinstance(value, BagError)
        assert_clear_error(value, root)


# ---------------------------------------------------------------------------
# The command line, on copies


@property_settings(max_examples=6, deadline_s=60.0)
@given(st.data())
def test_replay_command_on_a_damaged_copy_exits_cleanly(bags, seed_only_model_path, data):
    damaged, _, _ = _damaged(bags, "faults", data)
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder).resolve()
        bag, model = root / "damaged.mcap", root / "model.json"
        bag.write_bytes(damaged)
        shutil.copyfile(seed_only_model_path, model)
        (root / "out").mkdir()
        env = dict(os.environ, PYTHONPATH=str(REPO_ROOT))
        with unchanged(bag, model, seed_only_model_path, BAGS):
            result = subprocess.run(
                [sys.executable, "-m", "cable_gallop_ros.cli", "replay", str(bag), "--model",
                 str(model), "--csv", str(root / "out" / "replay.csv"), "--json"],
                capture_output=True, text=True, cwd=root, timeout=60, check=False, env=env)
        assert "Traceback" not in result.stderr, result.stderr
        assert result.returncode in (0, 2), (result.returncode, result.stderr)
        if result.returncode == 2:
            lines = result.stderr.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("cable-gallop: error:"), lines
            assert str(bag) in lines[0]
        else:
            assert yaml.safe_load(result.stdout)["wind_messages"] > 0
        # Nothing but the named output was written next to the inputs.
        assert sorted(p.name for p in root.iterdir()) == ["damaged.mcap", "model.json", "out"]


# ---------------------------------------------------------------------------
# The smallest failing examples the properties found, kept as plain tests.


def _one_channel_bag(path: Path, topic: str, qos: str, values=(10.0,)) -> Path:
    with BagWriter(path) as bag:
        channel = bag.channel(topic, F64, metadata={"offered_qos_profiles": qos})
        for k, value in enumerate(values):
            bag.write(channel, T0 + k * 10**8, encode_float64(value))
    return path


def test_a_qos_policy_of_infinity_is_unknown_qos_not_an_overflow(tmp_path):
    path = _one_channel_bag(tmp_path / "b.mcap", "/wind/speed",
                            "- reliability: .inf\n  durability: 1")
    messages, report = _messages(path)
    assert len(messages) == 1 and report.qos == {"/wind/speed": {}}
    assert "/wind/speed" in report.unreadable_qos  # a named loss, not silence


def test_deep_flow_nesting_in_qos_metadata_costs_no_time(tmp_path):
    """PyYAML looked 1024 characters ahead for each open bracket (0.3 s a channel)."""
    import time

    with BagWriter(tmp_path / "b.mcap") as bag:
        for k in range(100):
            channel = bag.channel(f"/t{k}", F64, metadata={"offered_qos_profiles": "[" * 3000})
            bag.write(channel, T0, encode_float64(1.0))
    start = time.monotonic()
    messages, report = _messages(tmp_path / "b.mcap")
    assert len(messages) == 100 and all(q == {} for q in report.qos.values())
    assert time.monotonic() - start < 10.0  # was 60 s


def test_a_bag_without_wind_and_with_many_losses_is_one_short_line(tmp_path, setup):
    """Hypothesis found it: wind topics with unreadable QoS and no message, beside long
    topics with unreadable QoS, listed every loss in the error (4572 characters)."""
    with BagWriter(tmp_path / "b.mcap") as bag:
        for topic in ("/wind/speed", "/wind/direction", *(f"/{'x' * 400}{k}" for k in range(8))):
            bag.channel(topic, F64, metadata={"offered_qos_profiles": "7"})
    with pytest.raises(BagError, match="no readable messages") as info:
        replay_bag(tmp_path / "b.mcap", setup)
    text = str(info.value)
    assert text.startswith(str(tmp_path / "b.mcap")) and "\n" not in text
    assert len(text) < 1500 and text.endswith("and 7 more)")


def test_a_replay_error_names_the_bag_and_keeps_long_topics_short(tmp_path, setup):
    path = _one_channel_bag(tmp_path / "b.mcap", "/x" * 2000, "")
    with pytest.raises(BagError, match="no wind topic ending in 'wind/speed'") as info:
        replay_bag(path, setup)
    assert str(info.value).startswith(str(path)) and len(str(info.value)) < 400


def test_a_chunk_whose_opcode_is_damaged_is_a_named_loss(bags, tmp_path):
    raw, original, _ = bags["faults_plain"].value
    first = 8 + 9 + _RECORD.unpack_from(raw, 8)[1]  # the record after the header: a chunk
    assert raw[first] == 0x06
    damaged = bytearray(raw)
    damaged[first] ^= 0x01  # a chunk becomes a message index, which readers skip
    path = tmp_path / "damaged.mcap"
    path.write_bytes(bytes(damaged))
    messages, report = _messages(path)
    assert len(messages) < len(original)
    assert any("the summary lists 3222 messages in" in loss for loss in report.losses())


def test_rosbag2_metadata_with_a_number_for_compression_mode_is_refused(tmp_path):
    root = tmp_path / "run"
    root.mkdir()
    shutil.copyfile(BAGS / "faults.mcap", root / "run_0.mcap")
    (root / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": {
        "storage_identifier": "mcap", "relative_file_paths": ["run_0.mcap"],
        "compression_mode": 5}}), encoding="utf-8")
    with pytest.raises(BagError, match="compression_mode 5 is not a string"):
        _messages(root)


def test_a_long_rosbag2_storage_name_is_shown_short(tmp_path):
    root = tmp_path / "run"
    root.mkdir()
    (root / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": {
        "storage_identifier": "9" * 1934, "relative_file_paths": ["run_0.mcap"]}}),
        encoding="utf-8")
    with pytest.raises(BagError, match="rosbag2 storage '9999") as info:
        _messages(root)
    assert len(str(info.value)) < 300


def test_a_message_index_damaged_into_a_message_is_a_named_loss(bags, tmp_path):
    """A message index whose opcode 0x07 becomes 0x05 reads as a message on a real
    channel (its first field is the channel id): a phantom sample, unless counted."""
    raw, original, _ = bags["faults_plain"].value
    offset = 8
    while _RECORD.unpack_from(raw, offset)[0] != 0x07:
        offset += 9 + _RECORD.unpack_from(raw, offset)[1]
    damaged = bytearray(raw)
    damaged[offset] ^= 0x02
    path = tmp_path / "damaged.mcap"
    path.write_bytes(bytes(damaged))
    messages, report = _messages(path)
    assert len(messages) == len(original) + 1
    assert any("the summary lists 3222 messages in 5 chunks, the data holds 3223" in loss
               for loss in report.losses()), report.losses()
