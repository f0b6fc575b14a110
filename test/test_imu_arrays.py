"""The accelerometers read as arrays (``bag.imu_arrays``, issue 27 item 2) against the
streaming reader: the same VibrationBag (every stamp, acceleration, frame, scalar,
force, count and loss) and the same ``identify`` output whichever engine, on the
bundled bags, on a 100 Hz two-sensor bag with odd payloads, on damaged and truncated
files and on records with gaps and jitter."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from cable_gallop_ros import cli, config
from cable_gallop_ros.bag.encoding import (
    IMU_TYPE,
    encode_float32,
    encode_float64,
    encode_imu,
    encode_wrench_stamped,
)
from cable_gallop_ros.bag.writing import BagWriter
from cable_gallop_ros.errors import InputError
from cable_gallop_ros.vibration.simulate import SimulationResult
from cable_gallop_ros.vibration_analysis import identify_bag
from cable_gallop_ros.vibration_bags import read_vibration_bag, write_vibration_bag

ROOT = Path(__file__).resolve().parent.parent
BAGS = ROOT / "bags"
CALM = BAGS / "vibration_calm.mcap"
NS = 1_000_000_000
T0 = 1_767_225_600 * NS
TIMING = ("engine", "read_s", "cost_per_window_s")  # what may differ between engines


def bits(values: np.ndarray) -> np.ndarray:
    """The bytes of an array, so that nan payloads and -0.0 count too."""
    return np.ascontiguousarray(values).view(np.uint8)


def assert_same_bag(a, b) -> None:
    """Two VibrationBags equal field for field, arrays bit for bit."""
    assert a.report == b.report
    assert a.undecodable == b.undecodable and a.recipe == b.recipe
    for name in ("accel", "forces", "scalars"):
        left, right = getattr(a, name), getattr(b, name)
        assert list(left) == list(right), name
        for topic in left:
            for x, y in zip(left[topic], right[topic]):
                if isinstance(x, np.ndarray):
                    assert x.dtype == y.dtype and x.shape == y.shape, (name, topic)
                    assert np.array_equal(bits(x), bits(y)), (name, topic)
                else:
                    assert x == y, (name, topic)


def both(path: Path):
    stream, vector = read_vibration_bag(path, "stream"), read_vibration_bag(path, "vector")
    assert_same_bag(stream, vector)
    return stream


def identify_json(path: Path, engine: str, **kwargs) -> dict:
    out = identify_bag(path, None, engine=engine, **kwargs).to_json()
    assert out["engine"] == ("stream" if engine == "stream" else "vector")
    assert out["read_s"] > 0.0
    return {k: v for k, v in out.items() if k not in TIMING}


def assert_same_identification(path: Path, **kwargs) -> dict:
    stream = identify_json(path, "stream", **kwargs)
    vector = identify_json(path, "vector", **kwargs)
    # json text: every float by its shortest round-trip repr, nan included
    assert json.dumps(stream, sort_keys=True) == json.dumps(vector, sort_keys=True)
    return stream


@pytest.mark.parametrize("name", sorted(p.name for p in BAGS.glob("*.mcap")))
def test_both_readers_read_every_bundled_bag_alike(name):
    bag = both(BAGS / name)
    if name.startswith("vibration_"):
        assert bag.accel and bag.undecodable == 0 and not bag.report.losses()


def odd_bag(path: Path, seconds: float = 120.0, rate: float = 100.0) -> dict:
    """Two accelerometers at ``rate`` Hz (interleaved, records of one size: one run holds
    both), 1 Hz wind, and odd payloads among them: another frame_id length, big-endian
    CDR, a cut payload, a frame_id without its nul, a stamp with nanosec past 1e9.
    Returns what was written (topic -> stamps and accelerations)."""
    rng = np.random.default_rng(5)
    count = int(seconds * rate)
    stamps = T0 + np.round(np.arange(count) * NS / rate).astype(np.int64)
    written = {"/a/accel": ([], []), "/b/accel": ([], [])}
    with BagWriter(path, create="replace", chunk_size=256 * 1024) as bag:
        speed = bag.channel("/wind/speed", "std_msgs/msg/Float64", "sensor")
        direction = bag.channel("/wind/direction", "std_msgs/msg/Float64", "sensor")
        channels = {topic: bag.channel(topic, IMU_TYPE, "sensor") for topic in written}
        for k, t in enumerate(stamps.tolist()):
            if k % int(rate) == 0:
                bag.write(speed, t, encode_float64(5.0 + k * 1e-4))
                bag.write(direction, t, encode_float64(45.0))
            for topic, channel in channels.items():
                value = rng.normal(0.0, 1.0, 3)
                frame = "imu_a" if topic == "/a/accel" else "imu_b"
                data = encode_imu(t, frame, value, 1e-4)
                if k == 500:
                    frame = "a_longer_frame"  # another size: outside the run
                    data = encode_imu(t, frame, value, 1e-4)
                elif k == 501:  # same size, frame_id shorter by one: padding differs
                    data = encode_imu(t, "imu_", value, 1e-4)
                    frame = "imu_"
                elif k == 777 and topic == "/b/accel":  # big endian: its own decode
                    data = _big_endian(t, frame, value)
                elif k == 900 and topic == "/a/accel":  # cut payload: undecodable
                    bag.write(channel, t, data[:-8])
                    continue
                elif k == 901 and topic == "/a/accel":  # frame_id without its nul
                    data = data[:21] + b"x" + data[22:]
                    bag.write(channel, t, data)
                    continue
                elif k == 1200 and topic == "/b/accel":  # nanosec 1.5e9: read as written
                    data = bytearray(data)
                    data[8:12] = (1_500_000_000).to_bytes(4, "little")
                    data = bytes(data)
                    t_stamp = (t // NS) * NS + 1_500_000_000
                    bag.write(channel, t, data)
                    written[topic][0].append(t_stamp)
                    written[topic][1].append(value)
                    continue
                bag.write(channel, t, data)
                written[topic][0].append(t)
                written[topic][1].append(value)
    return written


def _big_endian(stamp_ns: int, frame: str, value) -> bytes:
    """A big-endian CDR Imu (what a big-endian host's rclpy writes)."""
    import struct

    sec, nanosec = divmod(stamp_ns, NS)
    text = frame.encode() + b"\0"
    head = b"\x00\x00\x00\x00" + struct.pack(">iII", sec, nanosec, len(text)) + text
    head += b"\0" * (-(len(head) - 4) % 8)
    doubles = [0.0, 0.0, 0.0, 1.0, -1.0] + [0.0] * 8 + [0.0] * 3 + [-1.0] + [0.0] * 8
    doubles += list(value) + [1e-4, 0, 0, 0, 1e-4, 0, 0, 0, 1e-4]
    return head + struct.pack(">37d", *doubles)


@pytest.fixture(scope="module")
def odd(tmp_path_factory):
    path = tmp_path_factory.mktemp("odd") / "odd.mcap"
    return path, odd_bag(path)


def test_a_100_hz_two_sensor_bag_with_odd_payloads_reads_alike(odd):
    """Each sensor's stamps and accelerations as written, bit for bit, through either
    reader; the cut payload and the frame_id without a nul counted as undecodable."""
    path, written = odd
    bag = both(path)
    assert bag.undecodable == 2
    assert list(bag.accel) == ["/a/accel", "/b/accel"]
    for topic, (stamps, values) in written.items():
        got_stamps, got_values, frame = bag.accel[topic]
        assert frame == ("imu_a" if topic == "/a/accel" else "imu_b")
        assert np.array_equal(got_stamps, np.array(stamps, np.int64))
        assert np.array_equal(bits(got_values), bits(np.array(values).T))
    assert len(bag.scalars["/wind/speed"][0]) == 120


def damaged_copies(path: Path, folder: Path) -> list[Path]:
    """The file cut at 60 % (a recorder killed), a byte flipped in the middle chunk (it
    does not decode or its CRC fails), and a third's opcode overwritten (framing lost
    from there)."""
    data = path.read_bytes()
    out = []
    cut = folder / f"cut_{path.stem}.mcap"
    cut.write_bytes(data[:int(len(data) * 0.6)])
    out.append(cut)
    chunks, offset = [], 8  # the records after the magic: opcode (1 byte), length (8)
    while data[offset] != 0x02:  # to the footer
        if data[offset] == 0x06:
            chunks.append(offset)
        offset += 9 + int.from_bytes(data[offset + 1:offset + 9], "little")
    flipped = bytearray(data)
    flipped[chunks[len(chunks) // 2] + 200] ^= 0xFF  # in its compressed records
    (folder / f"flip_{path.stem}.mcap").write_bytes(bytes(flipped))
    out.append(folder / f"flip_{path.stem}.mcap")
    chunk = chunks[len(chunks) // 3]
    broken = bytearray(data)
    broken[chunk] = 0x55
    (folder / f"frame_{path.stem}.mcap").write_bytes(bytes(broken))
    out.append(folder / f"frame_{path.stem}.mcap")
    return out


def test_damaged_and_truncated_bags_lose_the_same_under_both_readers(odd, tmp_path):
    path, _ = odd
    for damaged in damaged_copies(path, tmp_path) + damaged_copies(CALM, tmp_path):
        bag = both(damaged)
        assert bag.report.losses(), damaged.name  # the damage is seen, and alike


def test_identify_is_the_same_whichever_engine_on_the_bundled_bags(capsys):
    """Calm (one 3 h window) and the load cell bag, by the CLI: the JSON equal but for the
    engine and the timings; an unknown engine is refused by argparse."""
    outputs = {}
    for engine in ("stream", "vector", "auto"):
        assert cli.main(["identify", str(BAGS / "vibration_load_cell.mcap"), "--json",
                         "--engine", engine]) == 0
        out = json.loads(capsys.readouterr().out)
        assert out["engine"] == ("stream" if engine == "stream" else "vector")
        outputs[engine] = {k: v for k, v in out.items() if k not in TIMING}
    assert outputs["stream"] == outputs["vector"] == outputs["auto"]
    assert outputs["stream"]["load_cell"]["accepted"] > 0
    calm = assert_same_identification(CALM)
    assert calm["windows"] == 1 and calm["tension"] is not None
    with pytest.raises(SystemExit):
        cli.main(["identify", str(CALM), "--engine", "fast"])
    with pytest.raises(InputError, match="unknown engine"):
        read_vibration_bag(CALM, "fast")


def rewritten(bag, path: Path, keep=None, jitter_s: float = 0.0, second: bool = False
              ) -> Path:
    """The calm bag's record written again: only the samples ``keep``, stamps moved by
    up to ``jitter_s``, with ``second`` a second sensor (the readings halved) beside it."""
    stamps, readings, _ = bag.accel[bag.recipe.accel_topic]
    (ws, speed), (_, direction) = bag.scalars["/wind/speed"], bag.scalars["/wind/direction"]
    keep = np.ones(len(stamps), bool) if keep is None else keep
    times = (stamps - stamps[0]) / NS
    shift = np.random.default_rng(3).uniform(-jitter_s, jitter_s, len(times))
    shift[[0, -1]] = 0.0
    times = times + shift

    def result(values):
        return SimulationResult(("v1",), times[keep], values[:, keep], values[:, keep], None,
                                None, (ws - stamps[0]) / NS, speed, direction,
                                np.zeros(int(keep.sum())), 0.125)

    more = (("/seed_2c/accel_2", result(0.5 * readings)),) if second else ()
    write_vibration_bag(path, bag.recipe, result=result(readings), more=more)
    return path


def test_identify_is_the_same_on_gaps_jitter_two_sensors_and_damage(tmp_path):
    bag = read_vibration_bag(CALM)
    t = (bag.accel[bag.recipe.accel_topic][0] - bag.accel[bag.recipe.accel_topic][0][0]) / NS
    gap = rewritten(bag, tmp_path / "gap.mcap", keep=(t < 4200.0) | (t >= 4800.0))
    out = assert_same_identification(gap, window=10800.0)
    assert out["windows"] == 1 and out["series"][0]["gap_s"] == pytest.approx(600.0, abs=1)
    jitter = rewritten(bag, tmp_path / "jitter.mcap", jitter_s=0.05)
    assert assert_same_identification(jitter, window=10800.0)["input"]["missing_bins"] == 0
    two = rewritten(bag, tmp_path / "two.mcap", second=True)
    assert len(both(two).accel) == 2
    assert assert_same_identification(two, stay="accel_2")["windows"] == 1
    cut, flipped, _ = damaged_copies(CALM, tmp_path)
    assert assert_same_identification(cut)["windows"] == 1  # the 6480 s left
    out = assert_same_identification(flipped)
    assert math.isfinite(out["sensor"]["rate_hz"]) and out["input"]["accepted"] > 0


def test_identify_is_the_same_whichever_engine_at_100_hz(odd):
    """The 100 Hz two-sensor bag with its odd payloads (no recipe: the design, position
    and axes given), each sensor in 60 s windows."""
    path, _ = odd
    design = config.load_cable(ROOT / "config" / "cables" / "seed_2c.yaml")
    for stay in ("a", "b"):
        runs = [identify_bag(path, design, stay=stay, position=0.2,
                             axis_map=("+a1", "+a2", "+a3"), window=60.0, engine=engine)
                for engine in ("stream", "vector")]
        stream, vector = ({k: v for k, v in r.to_json().items() if k not in TIMING}
                          for r in runs)
        assert json.dumps(stream, sort_keys=True) == json.dumps(vector, sort_keys=True)
        assert stream["sensor"]["rate_hz"] == pytest.approx(100.0)
        assert stream["input"]["accepted"] > 11000
        # b's stamp 1.5 s into its second (nanosec past 1e9) is a jump ahead: no window
        assert stream["windows"] == (1 if stay == "a" else 0), stream["reason"]


def test_a_rosbag2_folder_of_split_files_reads_alike(odd, tmp_path):
    """The odd bag as the two split files of a rosbag2 folder without metadata (a
    recorder that died): channels, losses and the last time carried across the files."""
    path, _ = odd
    folder = tmp_path / "split"
    folder.mkdir()
    stream = read_vibration_bag(path, "stream")
    half = len(stream.accel["/a/accel"][0]) // 2
    for index, keep in enumerate((slice(None, half), slice(half, None))):
        with BagWriter(folder / f"split_{index}.mcap", create="replace") as bag:
            for topic, (stamps, values, frame) in stream.accel.items():
                channel = bag.channel(topic, IMU_TYPE, "sensor")
                for s, v in zip(stamps[keep].tolist(), values[:, keep].T.tolist()):
                    bag.write(channel, s, encode_imu(s, frame, v, 1e-4))
    bag = both(folder)
    assert len(bag.report.files) == 2 and bag.report.non_monotonic > 0  # b after a
    for topic, (stamps, _, _) in stream.accel.items():
        assert np.array_equal(bag.accel[topic][0], stamps)


def mixed_bag(path: Path, seconds: float = 12.0) -> dict[str, int]:
    """Uncompressed 64 KiB chunks holding every kind of record the bulk path meets:
    two accelerometers of different record sizes interleaved at 100 Hz (runs of one
    record each), 1 Hz wind as Float64 and Float32 (a signalling nan, a big-endian and
    a cut payload among them), a 10 Hz load cell (handed on one at a time), a log time
    past 2^63 ns, one earlier than the one before and a cut Imu payload, all in the
    middle of chunks. Returns the channel ids."""
    import struct

    rate = 100
    with BagWriter(path, create="replace", chunk_size=64 * 1024, compression="none") as bag:
        ids = {"speed": bag.channel("/wind/speed", "std_msgs/msg/Float64", "sensor"),
               "direction": bag.channel("/wind/direction", "std_msgs/msg/Float32",
                                        "sensor"),
               "force": bag.channel("/seed_2c/force", "geometry_msgs/msg/WrenchStamped",
                                    "sensor"),
               "a": bag.channel("/a/accel", IMU_TYPE, "sensor"),
               "b": bag.channel("/b/accel", IMU_TYPE, "sensor")}
        rng = np.random.default_rng(11)
        for k in range(int(seconds * rate)):
            t = T0 + k * NS // rate
            if k % rate == 0:
                speed = encode_float64(6.0 + 0.01 * k)
                direction = encode_float32(40.0 + 0.001 * k)
                if k == 3 * rate:
                    direction = b"\0\x01\0\0" + struct.pack("<I", 0x7F800001)  # sNaN
                elif k == 5 * rate:
                    speed = b"\0\0\0\0" + struct.pack(">d", 7.25)  # big endian
                elif k == 7 * rate:
                    speed = speed[:9]  # too short: undecodable
                bag.write(ids["speed"], t, speed)
                bag.write(ids["direction"], t, direction)
            if k % 10 == 5:
                bag.write(ids["force"], t, encode_wrench_stamped(t, "cell", (0.0, 0.0, 1e6)))
            a = encode_imu(t, "imu_a", rng.normal(0.0, 1.0, 3), 1e-4)
            b = encode_imu(t, "the_second_sensor", rng.normal(0.0, 1.0, 3), 1e-4)
            log_a = t
            if k == 250:
                log_a = 1 << 63  # far future: skipped and counted
            elif k == 420:
                log_a = t - NS  # earlier than the one before
            elif k == 611:
                a = a[:-3]  # cut: undecodable, and a record of its own size
            bag.write(ids["a"], log_a, a)
            bag.write(ids["b"], t, b)
    return ids


def chunks_of(data: bytes) -> list[int]:
    """File offsets of the chunk records of an MCAP file."""
    out, offset = [], 8
    while data[offset] != 0x02:
        if data[offset] == 0x06:
            out.append(offset)
        offset += 9 + int.from_bytes(data[offset + 1:offset + 9], "little")
    return out


def patched(path: Path, out: Path, chunk: int, record: int, change) -> Path:
    """``path`` with record ``record`` of an uncompressed chunk changed in place by
    ``change(bytearray, offset of the record)`` and that chunk's CRC cleared (not
    checked), so the damage reaches the record parsers rather than the CRC."""
    data = bytearray(path.read_bytes())
    start = chunks_of(bytes(data))[chunk] + 9
    data[start + 24:start + 28] = bytes(4)  # uncompressed CRC 0: not checked
    assert data[start + 28:start + 32] == bytes(4)  # compression "" (none)
    offset = start + 40  # the records, after their length
    for _ in range(record):
        offset += 9 + int.from_bytes(data[offset + 1:offset + 9], "little")
    change(data, offset)
    out.write_bytes(bytes(data))
    return out


def test_a_chunk_of_every_kind_of_record_reads_alike(tmp_path):
    """The bulk path against the streaming one where a chunk mixes record sizes,
    types, losses and damage; and the same loss under either reader when a record in
    the middle of a chunk is damaged: its channel undefined, its length or its opcode
    changed."""
    path = tmp_path / "mixed.mcap"
    ids = mixed_bag(path)
    bag = both(path)
    report = bag.report
    assert report.far_future == 1 and report.non_monotonic == 1 and not report.bad_chunks
    assert bag.undecodable == 2  # the cut Imu and the cut speed
    assert list(bag.accel) == ["/a/accel", "/b/accel"]
    assert len(bag.accel["/a/accel"][0]) == 1200 - 2 and len(bag.accel["/b/accel"][0]) == 1200
    assert bag.scalars["/wind/speed"][1][5] == 7.25
    assert np.isnan(bag.scalars["/wind/direction"][1][3])
    assert len(bag.forces["/seed_2c/force"][0]) == 120
    middle = len(chunks_of(path.read_bytes())) // 2
    orphan = patched(path, tmp_path / "orphan.mcap", middle, 101,
                     lambda d, o: d.__setitem__(slice(o + 9, o + 11), (999).to_bytes(2, "little")))
    assert both(orphan).report.orphaned == 1
    longer = patched(path, tmp_path / "longer.mcap", middle, 77,
                     lambda d, o: d.__setitem__(o + 1, d[o + 1] + 1))
    assert both(longer).report.losses()
    opcode = patched(path, tmp_path / "opcode.mcap", middle, 55,
                     lambda d, o: d.__setitem__(o, 0x04))  # read as a channel record
    assert both(opcode).report.losses()
    assert ids["a"] != 999 and ids["b"] != 999


def test_a_skipped_record_inside_a_run_leaves_the_others_whole(tmp_path):
    """One accelerometer, one log time past 2^63 ns in the middle of its run: the reader of
    runs before this one picked the others out field by field and lost their frame_id
    and doubles (wrong accelerations, silently)."""
    path = tmp_path / "far.mcap"
    rng = np.random.default_rng(1)
    with BagWriter(path, create="replace") as bag:
        channel = bag.channel("/s/accel", IMU_TYPE, "sensor")
        for k in range(2000):
            t = T0 + k * NS // 100
            bag.write(channel, (1 << 63) if k == 1000 else t,
                      encode_imu(t, "accelerometer", rng.normal(size=3), 1e-4))
    bag = both(path)
    assert bag.report.far_future == 1 and bag.accel["/s/accel"][1].shape == (3, 1999)
