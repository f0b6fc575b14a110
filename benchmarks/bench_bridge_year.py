"""Benchmark: how long a bridge-year of 100 Hz accelerometer archive takes to identify, by
extrapolation from measured stay-bags (issue goal: a 272-stay bridge at 100 Hz, a year).

Run:  python benchmarks/bench_bridge_year.py [--hours 3] [--copies 4] [--stays 272]
                                             [--workers 1,2,16,64,256]

Writes one stay's accelerometer bag (100 Hz Imu, 1 Hz wind; `bench_imu_read.write_bag`:
two modes in noise) of HOURS into a temporary folder and COPIES hard links of it, then
identifies the copies as `identify FOLDER --cable config/cables/seed_2c.yaml` does
(`identify_archive`, the vector reader, 3 h windows): once in this process one bag after
another (the time per bag, no start-up in it: a worker pays that once), and once on two
local worker processes (`--jobs 2`: the speed-up of this 2-core machine, start-up included).
Prints the measured times, the time per stay-day (the time per bag scaled to 24 h: reading
and analysis both grow with the record's length), and a bridge-year, STAYS x 365
stay-days, on N workers at the measured per-worker rate: the time if the workers scale as
the two local ones did (their parallel efficiency), and the ideal. Nothing of the year is
written: 272 stays x 100 Hz x a year is 8.6e11 messages (about 45 TB as bags).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_imu_read import write_bag  # noqa: E402 (the benchmarks folder is not a package)

STAY_DAYS_PER_YEAR = 365
#: identify's options: 3 h windows (the whole record when it is shorter), the vector reader
OPTIONS = {"stay": "seed_2c", "position": 0.2, "axis_map": ("+a1", "+a2", "+a3"),
           "engine": "vector"}


def duration(seconds: float) -> str:
    """Seconds as h or days, for the table."""
    hours = seconds / 3600.0
    return f"{hours / 24.0:8.1f} days" if hours >= 48 else f"{hours:8.2f} h"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=3.0, help="length of the stay-bag [h]")
    parser.add_argument("--copies", type=int, default=8, help="bags identified per run")
    parser.add_argument("--stays", type=int, default=272, help="stays of the bridge")
    parser.add_argument("--workers", default="1,2,16,64,256", help="worker counts to project")
    args = parser.parse_args()
    from cable_gallop_ros.config import load_cable
    from cable_gallop_ros.identify_archive import identify_archive

    design = load_cable(REPO / "config" / "cables" / "seed_2c.yaml")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        started = time.perf_counter()
        messages = write_bag(folder / "stay_00.mcap", args.hours, 100.0)
        size = (folder / "stay_00.mcap").stat().st_size
        print(f"wrote {messages} Imu messages ({args.hours:g} h at 100 Hz, {size / 1e6:.0f} MB) "
              f"in {time.perf_counter() - started:.1f} s", flush=True)
        for k in range(1, args.copies):
            os.link(folder / "stay_00.mcap", folder / f"stay_{k:02d}.mcap")
        bags = sorted(folder.glob("*.mcap"))
        identify_archive(bags[:1], design, OPTIONS)  # imports and caches warmed
        started, cpu = time.perf_counter(), time.process_time()
        serial = identify_archive(bags, design, OPTIONS)
        serial_s = time.perf_counter() - started
        cpu_s = time.process_time() - cpu
        started = time.perf_counter()
        pooled = identify_archive(bags, design, OPTIONS, jobs=2)
        pooled_s = time.perf_counter() - started
    windows = serial["stays"]["seed_2c"]["windows"]
    same = pooled["stays"] == serial["stays"]
    per_bag = serial_s / len(bags)
    per_stay_day = per_bag * 24.0 / args.hours
    speedup = serial_s / pooled_s
    efficiency = speedup / 2.0
    print(f"serial, in one process: {len(bags)} bags in {serial_s:.1f} s ({cpu_s:.1f} s CPU), "
          f"{per_bag:.2f} s per bag, {windows} windows, "
          f"{messages * len(bags) / serial_s / 1e6:.2f} M Imu msg/s")
    read_s = sum(b["read_s"] for b in serial["bags"]) / len(bags)
    analysis_s = sum(b["cost_per_window_s"] * b["windows"] for b in serial["bags"]) / len(bags)
    print(f"  of a bag: reading {read_s:.2f} s, analysis {analysis_s:.2f} s "
          f"({windows // len(bags)} windows), the rest {per_bag - read_s - analysis_s:.2f} s")
    print(f"--jobs 2: {pooled_s:.1f} s, speed-up {speedup:.2f} (parallel efficiency "
          f"{efficiency:.2f}); the same statistics as serial: {same}")
    print(f"per stay-day (24 h at 100 Hz, 8.64 M messages): {per_stay_day:.1f} s on one worker")
    stay_days = args.stays * STAY_DAYS_PER_YEAR
    year = stay_days * per_stay_day
    print(f"bridge-year: {args.stays} stays x {STAY_DAYS_PER_YEAR} days = {stay_days} "
          f"stay-days, {year / 3600.0:.0f} worker-hours")
    print(f"{'workers':>8} {'at the measured efficiency':>28} {'ideal':>14}")
    for n in (int(w) for w in args.workers.split(",")):
        scaled = year / (n * (efficiency if n > 1 else 1.0))
        print(f"{n:8d} {duration(scaled):>28} {duration(year / n):>14}")


if __name__ == "__main__":
    main()
