"""Coverage of the stated damping sigma on many synthetic records of known modes.

Run:  python benchmarks/study_synthetic_coverage.py [--records N] [--first-seed S]

The records are those of ``test/test_vibration_damping.py`` (test/vibration_support.py:
the exact response of four linear modes at the paper's stay's frequencies under white
excitation, v1 also along a3 with weight 0.3, 3 h at 2 Hz), but N of them per case from
seed S on, so that a coverage is known to about +/-8 % (N = 30) instead of +/-15 % (the
test's 10). Prints per case and mode: records that identified it, median bias, 1-sigma
coverage, the scatter of the estimates and the median stated sigma [% of damping ratio].
About a minute per case on a 2-core machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "test"))

from vibration_support import record, stay_modes  # noqa: E402

from cable_gallop_ros import config  # noqa: E402
from cable_gallop_ros.vibration.identify import identify_modes  # noqa: E402
from cable_gallop_ros.vibration.stay import StayModel  # noqa: E402
from cable_gallop_ros.vibration_bags import VIBRATION_PRESETS, stay_config  # noqa: E402

SEED_CABLE = REPO / "config" / "cables" / "seed_2c.yaml"
CASES = ((0.003, 1.0), (0.01, 0.93))  # as the test: record seeds 1000 * case + seed
RATE = 2.0  # Hz
DURATION = 10800.0  # s


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--records", type=int, default=30, help="records per case")
    parser.add_argument("--first-seed", type=int, default=100,
                        help="seed of the first record (the test uses 0-9)")
    args = parser.parse_args(argv)
    design = StayModel.build(config.load_cable(SEED_CABLE))
    print(f"# {args.records} synthetic records of 3 h per case, seeds {args.first_seed}-"
          f"{args.first_seed + args.records - 1}")
    print("| case | mode | identified | median bias | 1σ coverage | scatter [%] | "
          "median σ [%] |")
    print("|---|---|---|---|---|---|---|")
    for case, (zeta, factor) in enumerate(CASES):
        recipe = dataclasses.replace(VIBRATION_PRESETS["calm"], tension_factor=factor)
        modes = stay_modes(StayModel.build(stay_config(recipe)).frequencies_hz(), zeta)
        estimates: dict[str, list[tuple[float, float]]] = {k: [] for k in modes}
        for seed in range(args.first_seed, args.first_seed + args.records):
            a2, a3 = record(1000 * case + seed, modes, DURATION, RATE)
            for label, e in identify_modes(a2, a3, RATE, design.frequencies_hz()).items():
                if e.identified:
                    estimates[label].append((e.damping_ratio, e.damping_sigma))
        name = f"{100 * zeta:g} %, " + ("healthy" if factor == 1.0
                                        else f"{100 * (factor - 1):+.0f} % tension")
        for k, (label, found) in enumerate(estimates.items()):
            x = np.array(found).reshape(-1, 2)
            print(f"| {name if k == 0 else ''} | {label} | {len(x)}/{args.records} | "
                  f"{np.median(x[:, 0]) / zeta - 1:+.3f} | "
                  f"{np.mean(np.abs(x[:, 0] - zeta) <= x[:, 1]):.2f} | "
                  f"{100 * np.std(x[:, 0]):.3f} | {100 * np.median(x[:, 1]):.3f} |",
                  flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
