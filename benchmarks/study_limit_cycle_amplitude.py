"""The predicted limit-cycle amplitude against the one identified from the accelerometer
(issue 26, item 6; doc/postcritical.md, "Against the measured path").

Two records, per 20 min window every 10 min: each mode's amplitude at its antinode / b
identified from the accelerometer (sqrt(2) RMS of the band-passed acceleration / omega^2,
the `identify` response code) beside the first harmonic of the predicted cycle at the
window's mean wind (the branches of `postcritical` at the steady phase's mean direction):

- the bundled storm bag (bags/vibration_storm.mcap: 10 -> 20 m/s over 2 h, 1.5 h at 20 m/s,
  5 % turbulence, 0.3 deg direction fluctuation; simulated with a linear structure),
  compared with the paper's model (elastic form rederived) and with the bag's own model
  (form none);
- a record simulated now with the nonlinear reduced model (elastic form rederived): the
  same ramp, a longer hold (``--hold`` hours), ``--turbulence`` and ``--direction-sigma``.

``--sweep`` adds, at 20 m/s and 45.5 deg, records started on the predicted cycle in
several turbulence intensities and direction fluctuations (``--sweep-hours`` each).

    python benchmarks/study_limit_cycle_amplitude.py --figure doc/figures
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

from cable_gallop_ros.amplitude_comparison import (
    AmplitudeComparison,
    bag_comparison,
    branches_for,
    cycle_state,
    simulated_comparison,
)
from cable_gallop_ros.config import load_cable
from cable_gallop_ros.package_data import resolve_path
from cable_gallop_ros.vibration.simulate import AccelerometerSpec, SimulationSettings
from cable_gallop_ros.vibration.stay import StayModel
from cable_gallop_ros.wind_source import WindRecipe

ROOT = Path(__file__).resolve().parents[1]
CABLE = "package://cable_gallop_ros/config/cables/seed_2c.yaml"
BAG_RAMP_S = 7200.0  # the storm bag's ramp: its steady phase starts there


def summary(name: str, c: AmplitudeComparison, seconds: float) -> str:
    cells = ", ".join(f"{k} {c.identified_mean[k]:.2f} / {c.predicted_mean[k]:.2f} b "
                      f"({c.deviation[k]:+.1%})" for k in c.modes)
    steady = sum(w.start_s >= c.steady_from_s for w in c.windows)
    return (f"{name}: theta {c.theta_deg:.2f} deg, form {c.elastic_form}, steady from "
            f"{c.steady_from_s / 3600:.2f} h, {steady} windows; identified / predicted: "
            f"{cells}; {seconds:.0f} s")


def fresh_record(stay: StayModel, args: argparse.Namespace
                 ) -> tuple[AmplitudeComparison, float]:
    """The storm bag's wind (10 -> 20 m/s from 45.5 deg) with a longer hold, on the
    nonlinear reduced model; the steady phase is the hold's last 2 h (all of a shorter
    hold)."""
    started = time.perf_counter()
    ramp, hold = args.ramp * 3600.0, args.hold * 3600.0
    wind = WindRecipe(duration=ramp + hold, rate=0.5, speed_start=10.0, speed_end=20.0,
                      ramp_duration=ramp, turbulence_intensity=args.turbulence,
                      integral_time=10.0, direction_start=45.5, direction_end=45.5,
                      direction_sigma_deg=args.direction_sigma, seed=args.seed)
    out = simulated_comparison(stay, wind, ramp + max(0.0, hold - 7200.0),
                               SimulationSettings(spin_up=args.spin_up,
                                                  elastic_form="rederived"),
                               AccelerometerSpec())
    return out, time.perf_counter() - started


def sweep(stay: StayModel, hours: float, seed: int) -> None:
    model, branches = branches_for(stay, math.radians(45.5))
    start = cycle_state(model, branches, 20.0)
    print(f"sweep: 20 m/s from 45.5 deg, started on the predicted cycle, {hours:g} h each "
          "(steady phase: after the first 20 min)")
    for sigma in (0.0, 0.3):
        for turbulence in (0.0, 0.0025, 0.01, 0.05):
            t0 = time.perf_counter()
            wind = WindRecipe(duration=hours * 3600.0, rate=0.5, speed_start=20.0,
                              speed_end=20.0, turbulence_intensity=turbulence,
                              direction_start=45.5, direction_end=45.5,
                              direction_sigma_deg=sigma, seed=seed)
            c = simulated_comparison(stay, wind, 1200.0, SimulationSettings(
                initial_state=start, elastic_form="rederived"), AccelerometerSpec())
            print("  " + summary(f"I = {turbulence:.2%}, direction sigma {sigma:g} deg", c,
                                 time.perf_counter() - t0))


def figure(bag: AmplitudeComparison, own: AmplitudeComparison, fresh: AmplitudeComparison,
           folder: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(9, 7.5), sharey=True)
    colours = {"v1": "tab:blue", "w2": "tab:red"}
    panels = ((axes[0], bag, own, "bundled storm bag (linear structure, I = 5 %, 0.3 deg)"),
              (axes[1], fresh, None, "simulated with the nonlinear reduced model"))
    for ax, c, other, title in panels:
        mid = [(w.start_s + w.end_s) / 7200.0 for w in c.windows]
        for k in c.modes:
            ax.plot(mid, [w.identified[k] for w in c.windows], "o-", ms=3,
                    color=colours.get(k), label=f"{k} identified")
            ax.plot(mid, [math.nan if w.predicted is None else w.predicted[k]
                          for w in c.windows], "--", color=colours.get(k),
                    label=f"{k} predicted (rederived)")
            if other is not None:
                ax.plot(mid, [math.nan if w.predicted is None else w.predicted[k]
                              for w in other.windows], ":", color=colours.get(k),
                        label=f"{k} predicted (form none: the bag's model)")
        ax.axvspan(c.steady_from_s / 3600.0, c.windows[-1].end_s / 3600.0, color="0.92",
                   zorder=0)
        wind = ax.twinx()
        wind.plot(mid, [w.speed for w in c.windows], color="0.5", lw=1)
        wind.set_ylabel("V [m/s]", color="0.4")
        wind.set_ylim(0.0, 25.0)
        ax.set_title(title, fontsize=10)
        ax.set_ylabel("amplitude at the antinode / b")
        ax.legend(fontsize=7, loc="lower right" if other is not None else "upper left")
    axes[1].set_xlabel("time [h] (window centres; grey: steady phase)")
    fig.tight_layout()
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "limit_cycle_amplitude.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bag", default=str(ROOT / "bags" / "vibration_storm.mcap"))
    parser.add_argument("--ramp", type=float, default=2.0, help="hours from 10 to 20 m/s")
    parser.add_argument("--hold", type=float, default=5.0, help="hours at 20 m/s")
    parser.add_argument("--spin-up", type=float, default=6000.0, help="s at 10 m/s first")
    parser.add_argument("--turbulence", type=float, default=0.0025)
    parser.add_argument("--direction-sigma", type=float, default=0.0, help="deg")
    parser.add_argument("--seed", type=int, default=25)
    parser.add_argument("--sweep", action="store_true")
    parser.add_argument("--sweep-hours", type=float, default=2.0)
    parser.add_argument("--figure", type=Path, default=None, help="folder of the figure")
    args = parser.parse_args()
    stay = StayModel.build(load_cable(resolve_path(CABLE)))
    t0 = time.perf_counter()
    bag = bag_comparison(args.bag, BAG_RAMP_S)
    print(summary("bundled bag against the paper's model", bag, time.perf_counter() - t0))
    t0 = time.perf_counter()
    own = bag_comparison(args.bag, BAG_RAMP_S, form="none")
    print(summary("bundled bag against its own model", own, time.perf_counter() - t0))
    fresh, seconds = fresh_record(stay, args)
    print(summary(f"fresh record (I = {args.turbulence:.2%}, direction sigma "
                  f"{args.direction_sigma:g} deg, {args.hold:g} h hold)", fresh, seconds))
    if args.sweep:
        sweep(stay, args.sweep_hours, args.seed)
    if args.figure is not None:
        print(f"wrote {figure(bag, own, fresh, args.figure)}")


if __name__ == "__main__":
    main()
