"""Benchmark of reading a bag's accelerometer (sensor_msgs/msg/Imu) messages: our vector
reader against our streaming reader, the mcap library and rosbags, in the same run.

Run:  python benchmarks/bench_imu_read.py [--hours 24] [--rate 100] [--repeat 1]
                                          [--baseline-hours H]

Writes, into a temporary folder and with the package's own writer (`bag.writing.BagWriter`,
its default 1 MiB zstd chunks), a bag of one stay's accelerometer at RATE Hz for HOURS
(24 h at 100 Hz: 8.64 million Imu messages) and its wind at 1 Hz, then reads it, each
reader in a child process of its own, timed from the parent: start-up (the interpreter,
the imports, the summary) is in every figure. Readers:

- vector: `read_vibration_bag(path, "vector")`, what `identify --engine vector` reads:
  every Imu stamp and acceleration as arrays, whole chunks at a time;
- stream: `read_vibration_bag(path, "stream")`, message by message (the reference);
- mcap: the mcap library's reader with mcap_ros2's decoder, every message decoded;
- rosbags: rosbags' AnyReader, every message deserialised.

Each prints its Imu count and a checksum of the accelerations (the sum of x, y and z over
every message), which must agree. Figures are Imu messages per second of wall time and
per second of the child's CPU time (user + system: per core, the readers are single
threaded). The slow readers (stream, mcap, rosbags) read a bag of BASELINE_HOURS (default
the whole bag when it is 3 h or less, else 3 h) written the same way, so that a run takes
minutes; their rate does not depend on the length of the bag.

Goal: vector >= 5 M Imu messages/s per core on the one-day bag. The machine is shared
(2 cores, other engineers' work on them): the fastest of REPEAT runs counts.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
START_NS = 1_767_225_600 * 1_000_000_000
TOPIC = "/seed_2c/accel"
FRAME = "accelerometer"


def imu_payloads(stamps_ns, acceleration, variance: float):
    """CDR payloads of accelerometer Imu messages, built in bulk: the bytes of
    `encode_imu` (checked on the first and the last) with the stamp and the
    acceleration of each message put in."""
    import numpy as np

    from cable_gallop_ros.bag.encoding import encode_imu

    template = np.frombuffer(encode_imu(int(stamps_ns[0]), FRAME, acceleration[0], variance),
                             np.uint8)
    size = len(template)
    out = np.tile(template, (len(stamps_ns), 1))
    sec, nanosec = np.divmod(np.asarray(stamps_ns, np.int64), 1_000_000_000)
    out[:, 4:8] = sec.astype("<i4").view(np.uint8).reshape(-1, 4)
    out[:, 8:12] = nanosec.astype("<u4").view(np.uint8).reshape(-1, 4)
    offset = size - 12 * 8  # linear_acceleration, then its 9 covariances
    out[:, offset:offset + 24] = np.ascontiguousarray(
        acceleration, "<f8").view(np.uint8).reshape(-1, 24)
    rows = [row.tobytes() for row in out]
    for k in (0, len(rows) - 1):
        if rows[k] != encode_imu(int(stamps_ns[k]), FRAME, acceleration[k], variance):
            raise SystemExit("bulk Imu payloads differ from encode_imu")
    return rows


def write_bag(path: Path, hours: float, rate: float) -> int:
    """An accelerometer at ``rate`` Hz (two modes in noise) and 1 Hz wind for ``hours``;
    returns the Imu messages written."""
    import numpy as np

    from cable_gallop_ros.bag.encoding import IMU_TYPE, encode_float64
    from cable_gallop_ros.bag.writing import BagWriter

    rng = np.random.default_rng(27)
    count = int(round(hours * 3600.0 * rate))
    per_second = int(round(rate))
    block = 360_000  # messages encoded at a time (bounded memory)
    with BagWriter(path, flush_interval=3600.0, create="replace") as bag:
        speed = bag.channel("/wind/speed", "std_msgs/msg/Float64", "sensor")
        direction = bag.channel("/wind/direction", "std_msgs/msg/Float64", "sensor")
        accel = bag.channel(TOPIC, IMU_TYPE, "sensor")
        for first in range(0, count, block):
            k = np.arange(first, min(first + block, count))
            t = k / rate
            stamps = START_NS + np.round(t * 1e9).astype(np.int64)
            motion = 0.02 * np.sin(2 * np.pi * 0.0847 * t) + 0.01 * np.sin(2 * np.pi * 0.17 * t)
            acceleration = np.stack([rng.normal(0.0, 0.002, len(k)),
                                     motion + rng.normal(0.0, 0.002, len(k)),
                                     9.81 + motion + rng.normal(0.0, 0.002, len(k))], axis=1)
            payloads = imu_payloads(stamps, acceleration, 4e-6)
            for j, (t_ns, data) in enumerate(zip(stamps.tolist(), payloads)):
                if (first + j) % per_second == 0:
                    bag.write(direction, t_ns, encode_float64(45.5))
                    bag.write(speed, t_ns, encode_float64(8.0 + 0.1 * ((first + j) % 7)))
                bag.write(accel, t_ns, data)
    return count


# -- the readers, each run in a child process ---------------------------------------

def read_vector(path: str) -> tuple[int, float]:
    from cable_gallop_ros.vibration_bags import read_vibration_bag

    _, values, _ = read_vibration_bag(path, "vector").accel[TOPIC]
    return values.shape[1], float(values.sum())


def read_stream(path: str) -> tuple[int, float]:
    from cable_gallop_ros.vibration_bags import read_vibration_bag

    _, values, _ = read_vibration_bag(path, "stream").accel[TOPIC]
    return values.shape[1], float(values.sum())


def read_mcap(path: str) -> tuple[int, float]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    count, total = 0, 0.0
    with open(path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, message in reader.iter_decoded_messages():
            if channel.topic == TOPIC:
                a = message.linear_acceleration
                count += 1
                total += a.x + a.y + a.z
    return count, total


def read_rosbags(path: str) -> tuple[int, float]:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    count, total = 0, 0.0
    with AnyReader([Path(path)], default_typestore=store) as reader:
        for connection, _, raw in reader.messages():
            message = reader.deserialize(raw, connection.msgtype)
            if connection.topic == TOPIC:
                a = message.linear_acceleration
                count += 1
                total += a.x + a.y + a.z
    return count, total


READERS = {"vector": read_vector, "stream": read_stream, "mcap": read_mcap,
           "rosbags": read_rosbags}


def child(name: str, path: str) -> None:
    count, checksum = READERS[name](path)
    print(json.dumps({"count": count, "checksum": checksum}))


def run(name: str, path: Path) -> dict:
    """One reader in a child process: its output, wall time and CPU time [s]."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    done = subprocess.run([sys.executable, __file__, "--child", name, str(path)],
                          capture_output=True, text=True, cwd=REPO, check=False)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{name} failed:\n{done.stderr}")
    out = json.loads(done.stdout.strip().splitlines()[-1])
    out["wall"] = wall
    out["cpu"] = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--hours", type=float, default=24.0)
    parser.add_argument("--rate", type=float, default=100.0)
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--baseline-hours", type=float)
    parser.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(*args.child)
        return 0
    baseline_hours = args.baseline_hours or min(args.hours, 3.0)
    with tempfile.TemporaryDirectory(prefix="bench_imu_") as folder:
        big = Path(folder) / "day.mcap"
        started = time.perf_counter()
        n_big = write_bag(big, args.hours, args.rate)
        print(f"wrote {n_big} Imu messages ({args.hours:g} h at {args.rate:g} Hz, wind at 1 Hz)"
              f" in {time.perf_counter() - started:.1f} s: {big.stat().st_size / 1e6:.0f} MB")
        small = big
        if baseline_hours < args.hours:
            small = Path(folder) / "short.mcap"
            write_bag(small, baseline_hours, args.rate)
        plan = [("vector", big), ("vector", small), ("stream", small), ("mcap", small),
                ("rosbags", small)]
        if small == big:
            plan = plan[:1] + plan[2:]
        rates: dict[tuple[str, Path], dict] = {}
        for _ in range(max(1, args.repeat)):
            for name, path in plan:
                out = run(name, path)
                best = rates.get((name, path))
                if best is None or out["wall"] < best["wall"]:
                    rates[(name, path)] = out
        checks = {}
        for (_, path), out in rates.items():
            checks.setdefault(path, set()).add((out["count"], round(out["checksum"], 3)))
        if any(len(c) != 1 for c in checks.values()):
            raise SystemExit(f"the readers disagree: {checks}")
        base = rates[("vector", small)]
        print(f"{'reader':8s} {'bag':>7s} {'Imu msgs':>9s} {'wall s':>7s} {'cpu s':>7s} "
              f"{'M msg/s':>8s} {'M/cpu-s':>8s} {'vector x':>9s}")
        for (name, path), out in rates.items():
            hours = args.hours if path == big else baseline_hours
            per_wall = out["count"] / out["wall"]
            ratio = (out["count"] / base["wall"]) / per_wall if path == small else 1.0
            print(f"{name:8s} {hours:6g}h {out['count']:9d} {out['wall']:7.2f} "
                  f"{out['cpu']:7.2f} {per_wall / 1e6:8.3f} {out['count'] / out['cpu'] / 1e6:8.3f}"
                  f" {ratio:9.1f}")
        print("(start-up included: each reader is a child process timed from the parent; "
              "'vector x' is how many times faster the vector reader is on the same bag)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
