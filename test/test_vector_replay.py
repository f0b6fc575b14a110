"""The vector replay engine gives the streaming monitor's results.

Both engines run on the same inputs: the bundled bags, and bags generated from a
seed with gaps (silences longer than stale_timeout), bursts (faster than
max_input_rate: the token bucket), out-of-order and duplicate messages, bad and
undecodable values, unpaired speeds, Float32 and big-endian payloads, damaged chunks
and truncated files, under varied settings (window 0, short timeouts, level source
mean, low rate limits). The summaries must be equal: every level change at the same
time with the same reason, the same rejects, time in each level, peak utilisation and
least margin; the CSV rows agree to 1e-9 relative (the mean-direction alpha and beta
come from numpy's asin/atan2 in the batch path).
"""

from __future__ import annotations

import csv
import dataclasses
import math
import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

from cable_gallop_ros.archive_stats import ExceedanceAccumulator
from cable_gallop_ros.bag import BagError
from cable_gallop_ros.bag.arrays import read_wind_blocks
from cable_gallop_ros.bag.encoding import decode_scalar
from cable_gallop_ros.bag.reading import ReadReport, read_bag
from cable_gallop_ros.bag.writing import BagWriter
from cable_gallop_ros.margin import NODE_SNAP, MarginEvaluator
from cable_gallop_ros.monitor import MonitorSettings, StaySpec
from cable_gallop_ros.pairing import RateLimiter
from cable_gallop_ros.replay import vector as vector_engine
from cable_gallop_ros.replay.engines import ReplayError, choose_engine, replay_bag
from cable_gallop_ros.replay.setup import ReplayOptions, ReplaySetup
from cable_gallop_ros.vector.arcs import ARC_SLACK, ArcBounds
from cable_gallop_ros.vector.pairing import SensorState, admit_samples

REPO_ROOT = Path(__file__).resolve().parent.parent
BAGS = REPO_ROOT / "bags"
SPEED, DIRECTION = "/wind/speed", "/wind/direction"
TOPICS = {SPEED: (0, "std_msgs/msg/Float64"), DIRECTION: (1, "std_msgs/msg/Float64")}


@pytest.fixture(scope="module")
def two_stays(seed_model):
    evaluator = MarginEvaluator(seed_model)
    return [StaySpec("seed_2c", evaluator),
            StaySpec("turned", evaluator.oriented(math.radians(180.0)))]


def both(bag, stays, settings):
    """(stream, vector) summary JSON of one bag, or the text of the error each raised;
    each with its exceedance table (time per level by sector and speed bin)."""
    out = []
    for engine in ("stream", "vector"):
        table = ExceedanceAccumulator([s.name for s in stays],
                                      int(round(settings.stale_timeout * 1e9)))
        try:
            result = replay_bag(bag, ReplaySetup(stays, settings), ReplayOptions(engine=engine),
                                exceedance=table).to_json()
            result["table"] = table.table.nanoseconds.tolist()
            out.append(result)
        except BagError as exc:
            out.append({"error": str(exc)})
    return out


def assert_same(stream: dict, vector: dict) -> None:
    for key in stream:
        assert vector[key] == stream[key], key


def read_rows(path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def assert_rows_close(a: list[dict], b: list[dict]) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert x.keys() == y.keys()
        for key in x:
            if key in ("stay", "level", "assessed", "coefficient_set", "time_s"):
                assert x[key] == y[key], key
            else:
                u, v = float(x[key]), float(y[key])
                assert (math.isnan(u) and math.isnan(v)) or u == pytest.approx(
                    v, rel=1e-9, abs=1e-12), (key, x, y)


# ---------------------------------------------------------------------------
# the bundled bags


BUNDLED = sorted(p.stem for p in BAGS.glob("*.mcap"))


def test_every_bundled_bag_is_compared():
    assert {"storm", "veer", "faults", "vibration_storm"} <= set(BUNDLED)


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_bags_give_the_same_summary_and_rows(name, two_stays, tmp_path):
    settings = MonitorSettings()
    setup = ReplaySetup(two_stays, settings)
    stream = replay_bag(BAGS / f"{name}.mcap", setup,
                        ReplayOptions(csv_path=str(tmp_path / "s.csv"), engine="stream"))
    vector = replay_bag(BAGS / f"{name}.mcap", setup,
                        ReplayOptions(csv_path=str(tmp_path / "v.csv"), engine="vector"))
    assert_same(stream.to_json(), vector.to_json())
    assert len(stream.changes) >= 3
    assert_rows_close(read_rows(tmp_path / "s.csv"), read_rows(tmp_path / "v.csv"))


def test_auto_takes_vector_unless_mcap_output(two_stays, tmp_path):
    setup = ReplaySetup(two_stays, MonitorSettings())
    with pytest.raises(ReplayError, match="MCAP"):
        replay_bag(BAGS / "faults.mcap", setup,
                   ReplayOptions(mcap_path=str(tmp_path / "out.mcap"), engine="vector"))
    with pytest.raises(ReplayError, match="unknown replay engine"):
        replay_bag(BAGS / "faults.mcap", setup, ReplayOptions(engine="fast"))
    auto = replay_bag(BAGS / "faults.mcap", setup,  # auto: the streaming path
                      ReplayOptions(mcap_path=str(tmp_path / "out.mcap")))
    assert (tmp_path / "out.mcap").stat().st_size > 0
    assert auto.to_json() == replay_bag(BAGS / "faults.mcap", setup).to_json()


# ---------------------------------------------------------------------------
# the token bucket and order checks alone, against the monitor's own classes


def monitor_verdicts(times, values, rate) -> list[int]:
    """The pairing's _in_order + RateLimiter, step by step (0 = accepted)."""
    limiter = RateLimiter(rate)
    last = None
    out = []
    for t, v in zip(times, values):
        if last is not None and t < last[0]:
            out.append(1)
        elif last is not None and t == last[0] and v == last[1]:
            out.append(2)
        elif limiter.admit(t):
            last = (t, v)
            out.append(0)
        else:
            out.append(3)
    return out


@settings(max_examples=200, deadline=None)
@given(gaps=st.lists(st.integers(-3_000_000, 80_000_000), min_size=1, max_size=300),
       values=st.lists(st.sampled_from([1.0, 2.0, 3.0]), min_size=300, max_size=300),
       rate=st.sampled_from([10.0, 33.3, 200.0, 1000.0]),
       split=st.integers(1, 300))
def test_order_and_token_bucket_match_the_monitor(gaps, values, rate, split):
    times = np.cumsum(np.asarray(gaps, np.int64)) + 10**12
    v = np.asarray(values[:len(times)])
    expected = monitor_verdicts(times.tolist(), v.tolist(), rate)
    state = SensorState.for_rate(rate)
    got = np.concatenate([admit_samples(times[:split], v[:split], state),
                          admit_samples(times[split:], v[split:], state)])
    assert got.tolist() == expected


# ---------------------------------------------------------------------------
# the bounds of the least V_cr over an arc, against the margin lookup itself


@pytest.mark.parametrize("which", ["seed_model", "seed_only_model", "calibrated_only_model"])
def test_arc_bounds_hold_the_least_critical_speed(which, request):
    """ArcBounds' bounds hold least_critical_speed (with the wind's speed) on the adaptive
    table: random arcs, and arcs ending on nodes (double nodes among them) or just beside
    one, near enough to snap onto it or not, at speeds inside and below the smooth
    cylinder's Reynolds range. This checks both properties the bounds rely on: the least
    over an arc is a minimum (to ARC_SLACK), and an end snaps onto a node from less than
    the bins' overlap (the calibrated set alone leaves a 40 deg span without a node)."""
    evaluator = MarginEvaluator(request.getfixturevalue(which))
    bins = ArcBounds(evaluator)
    rng = np.random.default_rng(4)
    nodes = evaluator.node_angles()
    after = np.diff(np.append(nodes, nodes[0] + 2 * math.pi))
    n = 40_000
    low = rng.uniform(0.0, 2 * math.pi, n)
    width = np.exp(rng.uniform(math.log(1e-7), math.log(2 * math.pi), n))
    on_node = rng.random(n) < 0.5  # start or end on a node or beside it
    k = rng.integers(0, len(nodes), n)
    # up to twice the snapping distance either side (the larger neighbouring spacing)
    reach = 2.0 * NODE_SNAP * np.maximum(after[k], after[k - 1])
    picked = nodes[k] + rng.choice([0.0, 1.0], n) * rng.uniform(-reach, reach)
    ends_there = rng.random(n) < 0.5
    low = np.where(on_node & ~ends_there, picked, low)
    low = np.where(on_node & ends_there, picked - width, low) % (2 * math.pi)
    speed = np.where(rng.random(n) < 0.5, rng.uniform(0.0, 1.0, n), rng.uniform(0.0, 40.0, n))
    spread = evaluator.spread_batch(low, width, speed)
    least = spread["least_critical_speed"]
    e = 1e-12  # the arcs' ends known to within this
    q = bins.query(low - e, low + e, low + width - e, low + width + e, speed, speed)
    lower, upper, assessed, nowhere = q.least_low, q.least_high, q.assessed, q.nowhere
    assert bins.overlap > 2.0 * NODE_SNAP * after.max()
    assert not np.any(assessed & nowhere)
    assert np.all(np.isnan(least[nowhere]))
    assert not np.any(np.isnan(least[assessed]))
    held = least[assessed]
    assert np.all(held >= lower[assessed] * (1.0 - ARC_SLACK))
    assert np.all(held <= upper[assessed] * (1.0 + ARC_SLACK))
    # The window tops likewise: the highest is a maximum, the lowest a minimum.
    for key, low_bound, high_bound in (("highest_top", q.highest_low, q.highest_high),
                                       ("lowest_top", q.lowest_low, q.lowest_high)):
        value = spread[key][assessed]
        finite = np.isfinite(value)
        assert np.all(value[finite] >= low_bound[assessed][finite] * (1.0 - ARC_SLACK)), key
        assert np.all(value[finite] <= high_bound[assessed][finite] * (1.0 + ARC_SLACK)), key
    # the bounds decide most arcs, and both ways where the model has unassessed winds
    if which == "seed_model":  # every wind is assessed (a calm too)
        assert assessed.mean() > 0.5 and not nowhere.any()
    else:
        assert assessed.mean() > 0.02 and nowhere.mean() > 0.05
    assert np.mean(upper[assessed] <= lower[assessed] * 1.01) > 0.5


# ---------------------------------------------------------------------------
# generated bags


@dataclasses.dataclass
class Faults:
    """What a generated bag contains beyond a clean 2-sensor signal."""

    seed: int
    seconds: float
    rate: float
    gaps: int
    bursts: int
    disorder: int
    duplicates: int
    bad: int
    undecodable: int
    float32: bool
    big_endian: bool
    lonely_speeds: int
    calms: int = 0  # spells of near-calm wind, below a coefficient set's Reynolds range
    speed_first: float = 0.0  # share of pairs whose speed is written before the direction
    offset_ms: int = 0  # speeds stamped up to this far from their direction's stamp


def generated_events(f: Faults) -> list[tuple[int, str, bytes]]:
    """(time [ns], topic, CDR payload) in file order."""
    rng = np.random.default_rng(f.seed)
    n = int(f.seconds * f.rate)
    t = 1_767_225_600 * 10**9 + np.round(np.arange(n) / f.rate * 1e9).astype(np.int64)
    # a direction wandering through the assessed sector (45 deg) and out of it
    direction = 45.0 + np.cumsum(rng.normal(0.0, 0.4, n)) + rng.choice([0.0, 90.0], n,
                                                                     p=[0.97, 0.03])
    speed = np.clip(14.0 + 4.0 * np.sin(np.arange(n) / (7.0 * f.rate)) + rng.normal(0, 1, n),
                    0.0, None)
    for _ in range(f.calms):
        a, size = int(rng.integers(0, n)), int(rng.uniform(10.0, 40.0) * f.rate)
        speed[a:a + size] = rng.uniform(0.0, 0.6, len(speed[a:a + size]))
    keep = np.ones(n, bool)
    for _ in range(f.gaps):
        a = rng.integers(0, n)
        keep[a:a + int(rng.uniform(2.0, 9.0) * f.rate)] = False
    fmt = "<f" if f.float32 else "<d"
    head = b"\x00\x00\x00\x00" if f.big_endian else b"\x00\x01\x00\x00"
    order = ">" if f.big_endian else "<"

    def payload(value: float) -> bytes:
        return head + struct.pack(order + fmt[1], value)

    events = []
    first = rng.random(n) < f.speed_first
    offset = (rng.integers(-f.offset_ms, f.offset_ms + 1, n) * 1_000_000 if f.offset_ms
              else np.zeros(n, np.int64))
    for k in np.flatnonzero(keep).tolist():
        pair = [(int(t[k]), DIRECTION, payload(float(direction[k] % 360.0))),
                (int(t[k] + offset[k]), SPEED, payload(float(speed[k])))]
        events += pair[::-1] if first[k] else pair
    for j in range(f.lonely_speeds):  # speeds long after the last direction: unpaired
        events.append((int(t[-1]) + 700_000_000 * (j + 1), SPEED, payload(12.0 + j)))
    for _ in range(f.bursts):
        k, size = int(rng.integers(0, n)), int(rng.integers(5, 60))
        for j in range(size):
            stamp = int(t[k]) + 1000 * j
            events.append((stamp, DIRECTION, payload(float(direction[k] % 360.0))))
            events.append((stamp, SPEED, payload(float(speed[k]) + 0.01 * j)))
    events.sort(key=lambda e: e[0])
    for _ in range(f.duplicates):
        k = int(rng.integers(0, len(events)))
        events.insert(k + 1, events[k])
    for _ in range(f.disorder):
        k = int(rng.integers(1, len(events)))
        stamp, topic, data = events[k]
        events[k] = (stamp - int(rng.integers(1, 3 * 10**9)), topic, data)
    bad_values = [math.nan, math.inf, -3.0, 400.0, 150.0, -math.inf]
    for _ in range(f.bad):
        k = int(rng.integers(0, len(events)))
        topic = DIRECTION if rng.random() < 0.5 else SPEED
        events.insert(k, (events[k][0] + 1, topic, payload(float(rng.choice(bad_values)))))
    for _ in range(f.undecodable):
        k = int(rng.integers(0, len(events)))
        junk = [b"\x00\x01", b"\x00\x01\x00\x00\x01", b"\x07\x07\x07\x07" * 3][
            int(rng.integers(0, 3))]  # shorter than a CDR header, than a value; a bad header
        events.insert(k, (events[k][0], SPEED, junk))
    return events


def write_events(path: Path, events, type_name: str, chunk_size: int = 4096) -> Path:
    with BagWriter(path, chunk_size=chunk_size) as bag:
        channels = {topic: bag.channel(topic, type_name, "sensor") for topic in (SPEED,
                                                                                   DIRECTION)}
        for stamp, topic, data in events:
            bag.write(channels[topic], stamp, data)
    return path


SETTINGS = [
    MonitorSettings(),
    MonitorSettings(window=0.0, stale_timeout=1.0, max_input_rate=25.0),
    MonitorSettings(window=3.0, stale_timeout=0.3, level_source="mean", hysteresis=0.0,
                    max_skew=0.05),
    MonitorSettings(window=20.0, spread_factor=3.0, warn_utilization=0.6, hysteresis=0.3,
                    max_input_rate=12.0, speed_limit=18.0),
]

faults = st.builds(
    Faults, seed=st.integers(0, 2**31), seconds=st.floats(20.0, 90.0),
    rate=st.sampled_from([5.0, 10.0, 20.0]), gaps=st.integers(0, 3),
    bursts=st.integers(0, 3), disorder=st.integers(0, 4), duplicates=st.integers(0, 6),
    bad=st.integers(0, 6), undecodable=st.integers(0, 3), float32=st.booleans(),
    big_endian=st.booleans(), lonely_speeds=st.integers(0, 3), calms=st.integers(0, 2),
    speed_first=st.sampled_from([0.0, 0.5, 1.0]), offset_ms=st.sampled_from([0, 0, 40, 700]))


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(f=faults, which=st.integers(0, len(SETTINGS) - 1), block=st.sampled_from([97, 1 << 18]))
def test_generated_bags_give_the_same_summary(f, which, block, two_stays, tmp_path,
                                              monkeypatch):
    monkeypatch.setattr(vector_engine, "BLOCK_MESSAGES", block)
    type_name = "std_msgs/msg/Float32" if f.float32 else "std_msgs/msg/Float64"
    path = write_events(tmp_path / "gen.mcap", generated_events(f), type_name)
    stream, vector = both(path, two_stays, SETTINGS[which])
    assert "error" not in stream
    assert_same(stream, vector)
    assert np.sum(stream["table"]) > 0


def test_a_generated_bag_has_every_fault(two_stays, tmp_path):
    """The generator makes what it promises (so the test above can fail)."""
    f = Faults(seed=3, seconds=60.0, rate=10.0, gaps=2, bursts=3, disorder=4, duplicates=6,
               bad=6, undecodable=3, float32=False, big_endian=False, lonely_speeds=3)
    path = write_events(tmp_path / "gen.mcap", generated_events(f), "std_msgs/msg/Float64")
    stream, vector = both(path, two_stays, SETTINGS[1])
    assert_same(stream, vector)
    for reason in ("out_of_order", "duplicate", "rate_limited", "not_finite", "unpaired"):
        assert stream["rejected"].get(reason, 0) > 0, reason
    assert stream["undecodable"] == 3
    steps = {(c["from"], c["to"]) for c in stream["changes"]}
    assert any(to == "STALE" for _, to in steps) and any(to == "WARN" for _, to in steps)


@pytest.fixture(scope="module")
def boxed_stays(calibrated_only_model):
    """Two stays of the shipped calibrated set alone: assessed only inside its yaw and
    Reynolds ranges (V 12.56-21 m/s), so the wind crosses the speed check often."""
    evaluator = MarginEvaluator(calibrated_only_model)
    return [StaySpec("seed_2c", evaluator),
            StaySpec("turned", evaluator.oriented(math.radians(180.0)))]


@pytest.mark.parametrize("kind", ["shipped", "boxed"])
@pytest.mark.parametrize("which", range(len(SETTINGS)))
def test_calm_wind_and_reynolds_ranges_give_the_same_summary(which, kind, two_stays,
                                                             boxed_stays, tmp_path):
    """Near-calm spells. The shipped sets assess a calm (the smooth cylinder holds its
    coefficients below its Reynolds range): never NOT_ASSESSED. The calibrated set alone
    holds for 12.56-21 m/s only: the spread is then not assessed at the wind's speed
    below or above that (least_critical_speed's speed check, which the bounds of the
    summary mode must see too). The engines agree either way."""
    stays = two_stays if kind == "shipped" else boxed_stays
    f = Faults(seed=11, seconds=120.0, rate=10.0, gaps=1, bursts=0, disorder=0,
               duplicates=0, bad=0, undecodable=0, float32=False, big_endian=False,
               lonely_speeds=0, calms=3)
    path = write_events(tmp_path / "calm.mcap", generated_events(f), "std_msgs/msg/Float64")
    stream, vector = both(path, stays, SETTINGS[which])
    assert "error" not in stream
    assert_same(stream, vector)
    not_assessed = any(c["to"] == "NOT_ASSESSED" for c in stream["changes"])
    assert not_assessed is (kind == "boxed")
    rows = []
    for engine in ("stream", "vector"):
        out = tmp_path / f"{engine}.csv"
        replay_bag(path, ReplaySetup(stays, SETTINGS[which]),
                   ReplayOptions(csv_path=str(out), engine=engine))
        rows.append(read_rows(out))
    assert_rows_close(*rows)


@pytest.mark.parametrize("which", range(len(SETTINGS)))
def test_a_generated_bag_gives_the_same_rows(which, two_stays, tmp_path):
    """Every row of the CSV (the exact path) on a bag with every fault."""
    f = Faults(seed=5, seconds=50.0, rate=10.0, gaps=2, bursts=2, disorder=3, duplicates=4,
               bad=4, undecodable=2, float32=False, big_endian=True, lonely_speeds=2)
    path = write_events(tmp_path / "gen.mcap", generated_events(f), "std_msgs/msg/Float64")
    rows = []
    for engine in ("stream", "vector"):
        out = tmp_path / f"{engine}.csv"
        replay_bag(path, ReplaySetup(two_stays, SETTINGS[which]),
                   ReplayOptions(csv_path=str(out), engine=engine))
        rows.append(read_rows(out))
    assert len(rows[0]) > 500
    assert_rows_close(*rows)


# ---------------------------------------------------------------------------
# damaged files: the bulk reader sees what read_bag sees


def damage(path: Path, index: int) -> None:
    with open(path, "rb") as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    raw = bytearray(path.read_bytes())
    where = chunks[index].chunk_start_offset + chunks[index].chunk_length - 24
    raw[where:where + 8] = bytes(b ^ 0xFF for b in raw[where:where + 8])
    path.write_bytes(bytes(raw))


def bulk_messages(path):
    report = ReadReport()
    blocks = list(read_wind_blocks(path, report, TOPICS, block_messages=50))
    values = np.concatenate([b.value for b in blocks]) if blocks else np.empty(0)
    times = np.concatenate([b.time for b in blocks]) if blocks else np.empty(0, np.int64)
    return times.tolist(), values.tolist(), report


def streamed_messages(path):
    report = ReadReport()
    msgs = list(read_bag(path, report, set(TOPICS)))
    return ([m.log_time for m in msgs], [decode_scalar(m.data, m.type_name) for m in msgs],
            report)


@pytest.mark.parametrize("cut", [None, 0.3, 0.71])
@pytest.mark.parametrize("damaged", [None, 0, 2])
def test_damaged_and_cut_bags_read_alike(tmp_path, damaged, cut, two_stays):
    f = Faults(seed=8, seconds=40.0, rate=10.0, gaps=1, bursts=0, disorder=0, duplicates=0,
               bad=0, undecodable=0, float32=False, big_endian=False, lonely_speeds=0)
    path = write_events(tmp_path / "d.mcap", generated_events(f), "std_msgs/msg/Float64",
                        chunk_size=2048)
    if damaged is not None:
        damage(path, damaged)
    if cut is not None:
        raw = path.read_bytes()
        path.write_bytes(raw[:int(len(raw) * cut)])
    a, b = bulk_messages(path), streamed_messages(path)
    assert a[0] == b[0] and a[1] == b[1]
    assert a[2] == b[2]
    assert a[2].losses() or (damaged is None and cut is None)
    stream, vector = both(path, two_stays, MonitorSettings())
    assert_same(stream, vector)


@pytest.mark.parametrize("metadata", [True, False])
def test_a_rosbag2_folder_reads_alike(tmp_path, metadata, two_stays):
    """Split files (the second damaged, the third cut) read as one bag by both readers,
    with the same report (files, per-file labels, bytes counted across files)."""
    import yaml

    f = Faults(seed=12, seconds=60.0, rate=10.0, gaps=1, bursts=1, disorder=1, duplicates=1,
               bad=1, undecodable=0, float32=False, big_endian=False, lonely_speeds=1)
    events = generated_events(f)
    folder = tmp_path / "run"
    folder.mkdir()
    names = [f"run_{k}.mcap" for k in range(3)]
    third = len(events) // 3
    for k, name in enumerate(names):
        write_events(folder / name, events[k * third:(k + 1) * third if k < 2 else None],
                     "std_msgs/msg/Float64", chunk_size=2048)
    damage(folder / names[1], 1)
    raw = (folder / names[2]).read_bytes()
    (folder / names[2]).write_bytes(raw[:int(len(raw) * 0.6)])
    if metadata:  # else a recorder that died before writing it: split files by index
        (folder / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": {
            "storage_identifier": "mcap", "relative_file_paths": names}}), encoding="utf-8")
    a, b = bulk_messages(folder), streamed_messages(folder)
    assert a[0] == b[0] and a[1] == b[1]
    assert a[2] == b[2]
    assert len(a[2].files) == 3 and a[2].bad_chunks and a[2].truncated
    assert a[2].problem.startswith("run_2.mcap: ")
    stream, vector = both(folder, two_stays, MonitorSettings())
    assert "error" not in stream
    assert_same(stream, vector)


def test_replay_command_engines_print_the_same_summary(model_path):
    import json
    import subprocess
    import sys

    out = {}
    for engine in ("stream", "vector", "auto"):
        result = subprocess.run(
            [sys.executable, "-m", "cable_gallop_ros.cli", "replay", str(BAGS / "storm.mcap"),
             "--model", str(model_path), "--engine", engine, "--json"],
            capture_output=True, text=True, timeout=120, check=False)
        assert result.returncode == 0, result.stderr
        out[engine] = json.loads(result.stdout)
    assert out["stream"] == out["vector"] == out["auto"]
    assert out["stream"]["stays"]["seed_2c"]["first_error_time"] is not None


def test_speed_and_direction_of_different_types(two_stays, tmp_path):
    """Float32 speeds beside Float64 directions: each decoded by its own type."""
    f = Faults(seed=9, seconds=30.0, rate=10.0, gaps=1, bursts=0, disorder=1, duplicates=1,
               bad=2, undecodable=1, float32=False, big_endian=False, lonely_speeds=0)
    path = tmp_path / "mixed.mcap"
    with BagWriter(path) as bag:
        speed = bag.channel(SPEED, "std_msgs/msg/Float32", "sensor")
        direction = bag.channel(DIRECTION, "std_msgs/msg/Float64", "sensor")
        for stamp, topic, data in generated_events(f):
            if topic == SPEED and len(data) == 12:  # re-encode the Float64 speed as Float32
                data = data[:4] + struct.pack("<f", struct.unpack("<d", data[4:])[0])
            bag.write(speed if topic == SPEED else direction, stamp, data)
    stream, vector = both(path, two_stays, MonitorSettings())
    assert "error" not in stream and stream["updates"] > 100
    assert_same(stream, vector)


# ---------------------------------------------------------------------------
# a fleet: the streaming monitor evaluates stays sharing a model's tables as arrays


@pytest.fixture(scope="module")
def fleet(seed_model):
    """BATCH_MIN_STAYS + 4 stays of one model, their chords every 15 degrees: the node's
    monitor takes them through its batch path (monitor._evaluate_batch)."""
    from cable_gallop_ros.monitor import BATCH_MIN_STAYS

    evaluator = MarginEvaluator(seed_model)
    return [StaySpec(f"s{k:02d}", evaluator.oriented(math.radians(15.0 * k)))
            for k in range(BATCH_MIN_STAYS + 4)]


def test_a_fleet_on_the_batch_path_gives_the_same_summary_and_rows(fleet, tmp_path):
    from cable_gallop_ros.monitor import WindMonitor

    assert WindMonitor(fleet, MonitorSettings())._batches  # the batch path, not stay by stay
    f = Faults(seed=21, seconds=60.0, rate=10.0, gaps=1, bursts=1, disorder=2, duplicates=2,
               bad=2, undecodable=1, float32=False, big_endian=False, lonely_speeds=1)
    path = write_events(tmp_path / "fleet.mcap", generated_events(f), "std_msgs/msg/Float64")
    for which in (0, 1, 2):
        stream, vector = both(path, fleet, SETTINGS[which])
        assert "error" not in stream
        assert_same(stream, vector)
        # the stays face different winds: not one level history repeated 24 times
        histories = {tuple((c["time"], c["to"]) for c in stream["changes"] if c["name"] == s.name)
                     for s in fleet}
        assert len(histories) > 3
    rows = []
    for engine in ("stream", "vector"):
        out = tmp_path / f"{engine}.csv"
        replay_bag(path, ReplaySetup(fleet, SETTINGS[1]),
                   ReplayOptions(csv_path=str(out), engine=engine))
        rows.append(read_rows(out))
    assert len(rows[0]) > 100 * len(fleet)
    assert_rows_close(*rows)


def test_output_rate_thins_only_the_recorded_topics(two_stays, tmp_path):
    """output_rate decimates what the node publishes (the MCAP's per-stay topics and fleet
    message), not what a replay accounts: the summary and the CSV hold every pair, equal
    whatever the rate and the engine."""
    from cable_gallop_ros.replay.setup import DiagnosticsNaming

    bag, settings = BAGS / "storm.mcap", MonitorSettings()
    summaries, rows, fleet_messages = {}, {}, {}
    for rate in (0.0, 2.0):
        naming = DiagnosticsNaming(output_rate=rate)
        for engine in ("stream", "vector"):
            out = tmp_path / f"{engine}{rate}.csv"
            summaries[rate, engine] = replay_bag(
                bag, ReplaySetup(two_stays, settings, naming),
                ReplayOptions(csv_path=str(out), engine=engine)).to_json()
            rows[rate, engine] = read_rows(out)
        mcap = tmp_path / f"out{rate}.mcap"
        replay_bag(bag, ReplaySetup(two_stays, settings, naming),
                   ReplayOptions(mcap_path=str(mcap)))
        with open(mcap, "rb") as handle:
            fleet_messages[rate] = sum(
                1 for _, channel, _ in make_reader(handle).iter_messages()
                if channel.topic == "/fleet")
    first = summaries[0.0, "stream"]
    assert all(s == first for s in summaries.values())
    for engine in ("stream", "vector"):
        assert rows[2.0, engine] == rows[0.0, engine]
    assert_rows_close(rows[0.0, "stream"], rows[0.0, "vector"])
    assert len(rows[0.0, "stream"]) == first["updates"] * len(two_stays)
    assert fleet_messages[0.0] == first["updates"]  # every pair published at rate 0
    assert 0 < fleet_messages[2.0] < fleet_messages[0.0] / 4  # the storm's wind is 20 Hz


WIND_TOPICS = {"/wind/speed": "std_msgs/msg/Float64", "/wind/direction": "std_msgs/msg/Float64"}


@pytest.mark.parametrize(("topics", "mcap_path", "accelerometers", "tables", "expected"), [
    (WIND_TOPICS, None, False, False, "vector"),
    (WIND_TOPICS, "out.mcap", False, False, "stream"),
    (WIND_TOPICS | {"/diagnostics": "diagnostic_msgs/msg/DiagnosticArray"}, None, False,
     False, "stream"),
    (WIND_TOPICS | {"/diagnostics": "std_msgs/msg/String"}, None, False, False, "vector"),
    (WIND_TOPICS, None, True, False, "stream"),
    (WIND_TOPICS, None, False, True, "stream"),
], ids=["plain-wind", "mcap-out", "node-recording", "foreign-diagnostics", "accelerometers",
        "amplitude-table"])
def test_choose_engine_takes_vector_only_where_it_gives_everything(
        topics, mcap_path, accelerometers, tables, expected):
    assert choose_engine("auto", topics, mcap_path, accelerometers, tables) == expected
    if expected == "stream":
        with pytest.raises(ReplayError, match="the vector engine cannot replay this"):
            choose_engine("vector", topics, mcap_path, accelerometers, tables)
    assert choose_engine("stream", topics, mcap_path, accelerometers, tables) == "stream"
