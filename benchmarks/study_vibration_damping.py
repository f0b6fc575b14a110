"""Study of the identified damping and tension on the simulator's records of the paper's stay.

Run:  python benchmarks/study_vibration_damping.py [--records N] [--hours H] [--spin-up S]
      [--cases ZETA:FACTOR,...]

For each case (structural damping ratio ZETA of every mode, mean tension scaled by FACTOR)
it simulates N records of H hours of the calm recipe (2 m/s from 47 deg) at 2 Hz, each after
S seconds of spin-up, with seeds 100 (case 1) ... 109, 200 ... 209 and so on, identifies each
record as one window (``analyse_window``, the code path of ``cable-gallop identify``) and
prints, per mode, the truth (the linear model's modal damping at the recipe's wind), how many
records identified it, the median of the estimates and its bias, and how often the stated
sigma covers the truth; then the tension's z = (T - T_true) / sigma_T over 1 h windows and
over whole records. The defaults are the study quoted in doc/vibration-method.md (about
4-6 min per case on a 2-core machine; ``test/test_vibration_damping.py`` runs one short
record of it).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from cable_gallop_ros import config
from cable_gallop_ros.mechanics.catenary import solve_static
from cable_gallop_ros.vibration.health import analyse_window, checked_tension
from cable_gallop_ros.vibration.simulate import SimulationSettings
from cable_gallop_ros.vibration.stay import StayModel
from cable_gallop_ros.vibration.tension import tensions
from cable_gallop_ros.vibration_bags import VIBRATION_PRESETS, simulate_recipe, stay_config

REPO = Path(__file__).resolve().parents[1]
SEED = REPO / "config" / "cables" / "seed_2c.yaml"
CASES = ((0.003, 1.0), (0.003, 0.93), (0.01, 1.0), (0.01, 0.93))
HOUR = 3600.0  # s
CALM = VIBRATION_PRESETS["calm"].wind


@dataclass
class CaseResult:
    """What the records of one case gave.

    Attributes:
        zeta: structural damping ratio of every mode [-]; factor: mean tension factor [-].
        truth: per mode, the linear model's damping ratio at the recipe's wind [-].
        estimates: per mode, (damping ratio, its sigma) [-] of each record that identified it.
        records: how many records were simulated.
        tension_z: per window length [s], z of every window whose tension was estimated.
    """

    zeta: float
    factor: float
    truth: dict[str, float]
    records: int
    estimates: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    tension_z: dict[float, list[float]] = field(default_factory=dict)


def case_cable(zeta: float, folder: Path) -> Path:
    """The paper's stay with structural damping ``zeta`` [-], written to ``folder``."""
    data = yaml.safe_load(SEED.read_text(encoding="utf-8"))
    data["material"]["damping_ratio"] = zeta
    data["aero"] = [str((SEED.parent / p).resolve()) for p in data["aero"]]
    path = folder / f"seed_2c_zeta_{zeta:g}.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def study_case(zeta: float, factor: float, seeds: list[int], record_seconds: float,
               spin_up: float) -> CaseResult:
    """Simulate and identify the records of one case.

    Args:
        zeta: structural damping ratio of every mode [-].
        factor: the true stay's mean tension over the design's [-] (the identification
            uses the design's model, as on a bridge).
        seeds: one record per seed of the recipe's wind.
        record_seconds: length of each record [s]; spin_up: simulated before it [s].
    """
    with tempfile.TemporaryDirectory() as folder:
        cable = case_cable(zeta, Path(folder))
        design = StayModel.build(config.load_cable(cable))
        base = VIBRATION_PRESETS["calm"]
        wind = dataclasses.replace(base.wind, duration=record_seconds)
        recipe = dataclasses.replace(base, cable=str(cable), tension_factor=factor, wind=wind,
                                     settings=SimulationSettings(spin_up=spin_up,
                                                                 keep_states=False))
        truth = StayModel.build(stay_config(recipe))
        state = truth.modal_state(wind.speed_start, math.radians(wind.direction_start))
        true_tension = tensions(solve_static(truth.config.cable))["mean"]
        rate = recipe.sensor.rate
        result = CaseResult(zeta, factor, {k: float(state.damping_ratio[k])
                                           for k in truth.labels}, len(seeds),
                            {k: [] for k in truth.labels},
                            {w: [] for w in sorted({HOUR, record_seconds})})
        for seed in seeds:
            _, record = simulate_recipe(dataclasses.replace(
                recipe, wind=dataclasses.replace(wind, seed=seed)))
            for window in result.tension_z:
                n = int(window * rate)
                for start in range(0, record.readings.shape[1] - n + 1, n):
                    w = analyse_window(record.readings[:, start:start + n], rate, 0, design,
                                       recipe.sensor.position, recipe.sensor.axis_map,
                                       wind.speed_start, wind.direction_start)
                    if window == record_seconds:
                        for k, e in w.modes.items():
                            if e.identified and math.isfinite(e.damping_ratio):
                                result.estimates[k].append((e.damping_ratio, e.damping_sigma))
                    found = {k: e for k, e in w.modes.items() if k[0] == "w" and e.identified}
                    t, _ = checked_tension(design,
                                           {k: e.frequency for k, e in found.items()},
                                           {k: e.frequency_sigma for k, e in found.items()})
                    if t is not None:
                        result.tension_z[window].append(
                            (t.tension - true_tension) / t.tension_sigma)
        return result


def mode_rows(result: CaseResult) -> list[tuple[str, float, int, float, float, float]]:
    """Per mode: (label, truth [%], records that identified it, median [%], bias [-],
    1-sigma coverage [-]); the median, bias and coverage are nan when none did."""
    rows = []
    for label, truth in result.truth.items():
        x = np.array(result.estimates[label]).reshape(-1, 2)
        if len(x):
            median = float(np.median(x[:, 0]))
            coverage = float(np.mean(np.abs(x[:, 0] - truth) <= x[:, 1]))
        else:
            median = coverage = math.nan
        rows.append((label, 100.0 * truth, len(x), 100.0 * median, median / truth - 1.0,
                     coverage))
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--records", type=int, default=10, help="records per case")
    parser.add_argument("--hours", type=float, default=3.0, help="length of each record [h]")
    parser.add_argument("--spin-up", type=float, default=3000.0,
                        help="simulated before each record [s]")
    parser.add_argument("--cases", default=",".join(f"{z}:{f}" for z, f in CASES),
                        help="ZETA:FACTOR pairs, comma separated")
    args = parser.parse_args(argv)
    cases = [tuple(float(v) for v in c.split(":")) for c in args.cases.split(",")]
    print(f"# {args.records} records of {args.hours:g} h per case, spin-up {args.spin_up:g} s, "
          f"calm recipe ({CALM.speed_start:g} m/s from {CALM.direction_start:g} deg)")
    print("| case | mode | truth ζ [%] | identified | median [%] (bias) | 1σ coverage |")
    print("|---|---|---|---|---|---|")
    summaries = []
    for number, (zeta, factor) in enumerate(cases, start=1):
        seeds = list(range(100 * number, 100 * number + args.records))
        result = study_case(zeta, factor, seeds, args.hours * HOUR, args.spin_up)
        name = f"{100 * zeta:g} %, " + ("healthy" if factor == 1.0
                                        else f"{100 * (factor - 1):+.0f} % tension")
        for k, (label, truth, found, median, bias, coverage) in enumerate(mode_rows(result)):
            print(f"| {name if k == 0 else ''} | {label} | {truth:.3f} | {found}/{args.records} "
                  f"| {median:.3f} ({100 * bias:+.0f} %) | {coverage:.2f} |", flush=True)
        summaries.append((name, result))
    print("# tension, z = (T - T_true) / sigma_T: windows, 1-sigma coverage, median z, "
          "largest |z|")
    for name, result in summaries:
        for window, z in result.tension_z.items():
            z = np.array(z)
            if len(z):
                print(f"#   {name}, {window / HOUR:g} h windows: {len(z)}, "
                      f"{np.mean(np.abs(z) <= 1.0):.2f}, {np.median(z):+.2f}, "
                      f"{np.max(np.abs(z)):.1f}")
            else:
                print(f"#   {name}, {window / HOUR:g} h windows: none estimated")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
