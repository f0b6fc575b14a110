"""Benchmark of the numerical core: precompute, one margin lookup, a batch of lookups.

Run:  python benchmarks/bench_core.py [--repeat N]

Prints medians over N repeats, each beside a yardstick measured in the same run
on the same machine (so figures from different machines can be compared as
ratios):

- precompute of the paper's cable, 2 + 2 modes, adaptive direction table, with the
  calibrated coefficient set alone and with the shipped two sets (goal < 2 s);
  yardstick: one dense 4x4 eigen-solve batch of 1000 matrices;
- one margin evaluation from the table (goal < 2 us); yardstick: one call of a
  pure-Python function doing three math.sin calls;
- a batch of 1e6 samples (goal < 0.5 s); yardstick: numpy sin over 1e6 floats.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
import time
from pathlib import Path

import numpy as np

from cable_gallop_ros.config import load_cable
from cable_gallop_ros.margin import MarginEvaluator
from cable_gallop_ros.precompute import build_model

REPO = Path(__file__).resolve().parents[1]
SEED = REPO / "config" / "cables" / "seed_2c.yaml"


def median_seconds(func, repeat: int) -> float:
    """Median wall time of ``func()`` over ``repeat`` runs [s]."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        func()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def per_call_seconds(func, calls: int, repeat: int) -> float:
    """Median over ``repeat`` rounds of the mean time of one of ``calls`` calls [s]."""

    def loop() -> None:
        for _ in range(calls):
            func()

    return median_seconds(loop, repeat) / calls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="repeats per figure (median)")
    args = parser.parse_args()

    config = load_cable(SEED)
    seed_only = dataclasses.replace(config, aero_sets=config.aero_sets[:1],
                                    aero_paths=config.aero_paths[:1])
    precompute_seed = median_seconds(lambda: build_model(seed_only), args.repeat)
    precompute = median_seconds(lambda: build_model(config), args.repeat)
    matrices = np.random.default_rng(0).normal(size=(1000, 4, 4))
    eig_yardstick = median_seconds(lambda: np.linalg.eigvals(matrices), args.repeat)

    model = build_model(config)
    evaluator = MarginEvaluator(model)
    theta = math.radians(45.3)
    single = per_call_seconds(lambda: evaluator.evaluate(theta, 12.0), 20000, args.repeat)

    def three_sines(x: float = 0.3) -> float:
        return math.sin(x) + math.sin(2 * x) + math.sin(3 * x)

    single_yardstick = per_call_seconds(three_sines, 20000, args.repeat)

    rng = np.random.default_rng(1)
    thetas = rng.uniform(0.0, 2 * math.pi, 1_000_000)
    speeds = rng.uniform(0.0, 40.0, 1_000_000)
    batch = median_seconds(lambda: evaluator.evaluate_batch(thetas, speeds), args.repeat)
    batch_yardstick = median_seconds(lambda: np.sin(thetas), args.repeat)

    nodes = len(model.table.theta_reduced)
    print(f"precompute 2+2 modes, seed set only  : {precompute_seed:8.3f} s    (goal < 2 s)   "
          f"yardstick 1000 eig 4x4: {eig_yardstick * 1e3:.2f} ms, "
          f"ratio {precompute_seed / eig_yardstick:.0f}x")
    print(f"precompute 2+2 modes, shipped 2 sets : {precompute:8.3f} s    (goal < 2 s)   "
          f"ratio {precompute / eig_yardstick:.0f}x; {nodes} table nodes")
    print(f"one margin evaluation                : {single * 1e6:8.3f} us   (goal < 2 us)  "
          f"yardstick 3 math.sin: {single_yardstick * 1e6:.3f} us, "
          f"ratio {single / single_yardstick:.1f}x")
    print(f"batch of 1e6 margin evaluations      : {batch:8.3f} s    (goal < 0.5 s) "
          f"yardstick np.sin 1e6: {batch_yardstick * 1e3:.1f} ms, "
          f"ratio {batch / batch_yardstick:.1f}x")


if __name__ == "__main__":
    main()
