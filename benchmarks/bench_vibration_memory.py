"""Benchmark: memory a stay's accelerometer holds in the health monitor, against the
input rate and the record's length (issue goal: O(window) per stay, stated at 100 Hz and
3 h windows).

Run:  python benchmarks/bench_vibration_memory.py [--hours 4] [--rates 2,100]
                                                  [--windows 3600,10800] [--stays 272]

For each rate and window, one `StayHealthMonitor` (what the node keeps per accelerometer:
the sensor's accumulator, its ring of decimated bins, the damping trend) is fed HOURS of
samples (a sine in noise, blocks of one second) with the wind at 1 Hz, every window cut
(not analysed: the analysis runs on the node's worker and keeps one window), and the
memory Python's tracemalloc counts as allocated by them (numpy's arrays included) is read
after the first window and at the end. The node's fleet of STAYS such stays is that
times STAYS (the wind history is one for all stays). The ring is allocated when the
sensor is configured; what it grows by is the trend's points and the counters.
"""

from __future__ import annotations

import argparse
import gc
import tracemalloc
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
NS = 1_000_000_000
T0 = 1_767_225_600 * NS


def held_bytes(rate: float, window: float, hours: float) -> tuple[float, float, int]:
    """(bytes held after the first window, bytes held at the end, windows cut)."""
    from cable_gallop_ros.config import load_cable
    from cable_gallop_ros.vibration.accumulator import AccumulatorSettings
    from cable_gallop_ros.vibration.health import HealthSettings, StayHealthMonitor
    from cable_gallop_ros.vibration.stay import StayModel

    stay = StayModel.build(load_cable(REPO / "config" / "cables" / "seed_2c.yaml"))
    settings = HealthSettings(position=0.2, accumulator=AccumulatorSettings(
        rate=rate, output_rate=2.0, window=window, step=window))
    rng = np.random.default_rng(5)
    gc.collect()
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    monitor = StayHealthMonitor(stay, settings)
    after_first, windows = None, 0
    per = int(rate)
    for second in range(int(hours * 3600)):
        t = T0 + second * NS + (np.arange(per) * (NS // per)).astype(np.int64)
        phase = 2 * np.pi * 0.0847 * (t - T0) / NS
        xyz = np.stack([rng.normal(0, 0.002, per), 0.02 * np.sin(phase) + rng.normal(0, 0.002, per),
                        9.81 + rng.normal(0, 0.002, per)], axis=1)
        monitor.on_wind(int(t[0]), 8.0, 45.5)
        jobs = monitor.cut_block(t, xyz)
        windows += len(jobs)
        del jobs
        if windows and after_first is None:
            after_first = tracemalloc.get_traced_memory()[0] - base
    end = tracemalloc.get_traced_memory()[0] - base
    tracemalloc.stop()
    return after_first or float("nan"), end, windows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=4.0, help="samples fed [h]")
    parser.add_argument("--rates", default="2,100", help="accelerometer rates [Hz]")
    parser.add_argument("--windows", default="3600,10800", help="analysis windows [s]")
    parser.add_argument("--stays", type=int, default=272, help="stays of the fleet")
    args = parser.parse_args()
    print(f"{'rate':>6} {'window':>8} {'windows':>8} {'after the first':>16} "
          f"{'at the end':>12} {'fleet of ' + str(args.stays):>14}")
    for rate in (float(r) for r in args.rates.split(",")):
        for window in (float(w) for w in args.windows.split(",")):
            if window > args.hours * 3600:
                continue
            first, end, windows = held_bytes(rate, window, args.hours)
            print(f"{rate:6g} {window:8g} {windows:8d} {first / 1e6:13.3f} MB "
                  f"{end / 1e6:9.3f} MB {end * args.stays / 1e6:11.1f} MB", flush=True)


if __name__ == "__main__":
    main()
