"""The postcritical command: limit-cycle branches after the Hopf onset (issue 26, items 1-4)."""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Sequence

import numpy as np

from ..mechanics.angles import direction_from_theta
from ..mechanics.galerkin import parse_mode_labels
from ..mechanics.harmonic_balance import BranchSettings, wind_setup
from ..mechanics.nonlinear import AERO_FORMS, ELASTIC_FORMS, build_nonlinear_model
from ..mechanics.postcritical import DirectionBranches, direction_branches
from ..mechanics.time_checks import CHECK_FACTORS, time_integration_checks
from ..model_file import load_model
from ..precompute import (
    config_from_model,
    require,
    require_uniform_wind,
    solve_cable,
    stability_at,
)
from .common import (
    CommandLineError,
    add_direction_options,
    emit_json,
    finite_number,
    progress_printer,
    theta_of,
)
from .model_commands import parse_speeds

MAX_CHECKS = 20


def _positions(text: str | None, name: str) -> list[float]:
    if not text:
        return []
    try:
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise CommandLineError(f"{name} must be comma-separated numbers, got {text!r}") from None
    return values


def branches_at(model, theta: float, speeds: np.ndarray, labels: list[str] | None = None,
                form: str = "rederived", aero: str = "exact", sensors: Sequence[float] = (),
                max_amplitude: float = 100.0):
    """(nonlinear model, the direction's problem, its branches) of ``model`` at paper
    angle ``theta`` [rad] over the reference speeds ``speeds`` [m/s] (their step is the
    largest speed step of the continuation)."""
    require_uniform_wind(model.wind_model, "the postcritical branches")
    labels = list(labels or model.galerkin.labels)
    config = config_from_model(model)
    static, in_plane, out_of_plane = solve_cable(config, labels)
    galerkin = model.galerkin.subset(labels)
    nonlinear = build_nonlinear_model(static, in_plane, out_of_plane, galerkin, form=form)
    here = require(stability_at(model, theta, labels))
    setup = wind_setup(here, model.inclination, model.speed_factor, config.air_density,
                       model.diameter, model.kinematic_viscosity)
    settings = BranchSettings(aero=aero, max_speed_step=float(speeds[1] - speeds[0]),
                              max_amplitude_ratio=max_amplitude)
    result = direction_branches(nonlinear, setup, (float(speeds[0]), float(speeds[-1])),
                                settings, sensors, model.table.max_speed)
    return nonlinear, here, result


def checked_speeds(text: str) -> np.ndarray:
    """--speeds of the branches: START:STOP:STEP with at least two speeds."""
    speeds = parse_speeds(text)
    if len(speeds) < 2:
        raise CommandLineError("--speeds needs START < STOP")
    return speeds


def postcritical_result(args: argparse.Namespace):
    """Load the model, set up the direction and compute its branches (and checks)."""
    model = load_model(args.model)
    theta = theta_of(args, model.chord_bearing)
    speeds = checked_speeds(args.speeds)
    sensors = _positions(args.sensors, "--sensors")
    for s in sensors:
        finite_number(s, "--sensors", 0.001, 0.999)
    labels = parse_mode_labels(args.modes) if args.modes else None
    max_amplitude = finite_number(args.max_amplitude, "--max-amplitude", 0.1, 1000.0)
    started = time.perf_counter()
    nonlinear, here, result = branches_at(model, theta, speeds, labels, args.form, args.aero,
                                          sensors, max_amplitude)
    check_speeds = _positions(args.check_speeds, "--check-speeds")
    if not check_speeds and args.checks:
        check_speeds = _auto_check_speeds(result, speeds, args.checks)
    if len(check_speeds) > MAX_CHECKS:
        raise CommandLineError(f"at most {MAX_CHECKS} check speeds")
    for v in check_speeds:
        if here.segment_at(v) is None:
            raise CommandLineError(f"--check-speeds: no coefficient set decides at {v} m/s")
    factors = _positions(args.check_factors, "--check-factors") or list(CHECK_FACTORS)
    checks = time_integration_checks(
        nonlinear, result, check_speeds, factors,
        max_periods=finite_number(args.max_periods, "--max-periods", 10.0, 1e6),
        progress=progress_printer("time integration")
    ) if check_speeds else []
    return model, theta, speeds, result, checks, time.perf_counter() - started


def _auto_check_speeds(result: DirectionBranches, speeds: np.ndarray, count: int
                       ) -> list[float]:
    """``count`` grid speeds with a stable cycle, those whose cycles settle fastest first
    (smallest largest nontrivial Floquet multiplier), returned in increasing order."""
    ranked = []
    for v in speeds:
        best = math.inf
        for branch in result.branches:
            for a, b in zip(branch.points[:-1], branch.points[1:]):
                if a.stable and b.stable and min(a.speed, b.speed) <= v <= max(a.speed,
                                                                                  b.speed):
                    best = min(best, max(a.floquet_max, b.floquet_max))
        if math.isfinite(best):
            ranked.append((best, float(v)))
    return sorted(v for _, v in sorted(ranked)[:count])


def result_json(model, theta: float, speeds: np.ndarray, result: DirectionBranches,
                checks, elapsed: float, form: str, aero: str) -> dict:
    """The JSON of ``postcritical --json`` (fields in doc/postcritical.md)."""
    problem = result.setup.problem
    w0 = model.galerkin.frequencies  # noqa: F841  (nondimensional; Hz below)
    ref = float(model.static["reference_frequency"])
    onset = result.onset

    def hopf_json(h) -> dict:
        labels = model.galerkin.labels
        return {"V": h.speed, "onset": h.onset, "type": h.type,
                "lyapunov_coefficient": h.lyapunov_coefficient,
                "frequency_hz": h.frequency * ref / (2.0 * math.pi),
                "growth_slope": h.growth_slope,
                "onset_amplitude_coefficient": h.onset_amplitude_coefficient,
                "cycle_side": h.cycle_side, "coefficient_set": h.segment.coefficients.name,
                "mode": labels[int(np.argmax(np.abs(h.eigenvector)))]
                if len(h.eigenvector) == len(labels) else None}

    hopf = None
    if onset is not None:
        hopf = hopf_json(onset) | {"lowest_cycle_speed": result.lowest_cycle_speed}
    rows = []
    for v in speeds:
        segment = problem.segment_at(float(v))
        growth = None if segment is None else float(segment.problem.growth_rate([v])[0])
        rows.append({"speed": float(v), "amplitude_ratio": result.predicted_amplitude(float(v)),
                     "stable_amplitude_ratios": result.stable_amplitudes(float(v)),
                     "trivial_state_stable": None if growth is None else growth < 0.0,
                     "coefficient_set": None if segment is None else segment.coefficients.name})
    return {
        "model_id": model.model_id,
        "theta_deg": math.degrees(theta),
        "direction_deg": math.degrees(direction_from_theta(theta, model.chord_bearing)),
        "alpha_deg": math.degrees(problem.alpha),
        "beta_deg": math.degrees(problem.beta),
        "diameter_m": model.diameter,
        "elastic_form": form,
        "aero": aero,
        "speeds": [float(speeds[0]), float(speeds[-1]), float(speeds[1] - speeds[0])],
        "hopf": hopf,
        "hopf_points": [hopf_json(h) for h in result.hopf],
        "branches": [{"start_speed": b.hopf.speed,
                      "coefficient_set": b.hopf.segment.coefficients.name,
                      "end": b.end, "folds": b.folds,
                      "lowest_stable_speed": b.lowest_stable_speed,
                      "elapsed_s": b.elapsed_s,
                      "points": [p.as_json() for p in b.points]} for b in result.branches],
        "amplitude_by_speed": rows,
        "time_integration_checks": [c.as_json() for c in checks],
        "branches_elapsed_s": result.elapsed_s,
        "elapsed_s": elapsed,
    }


def cmd_postcritical(args: argparse.Namespace) -> int:
    model, theta, speeds, result, checks, elapsed = postcritical_result(args)
    out = result_json(model, theta, speeds, result, checks, elapsed, args.form, args.aero)
    if args.json:
        emit_json(out)
        return 0
    _print(out)
    return 0


def _print(out: dict) -> None:
    b = out["diameter_m"]
    print(f"{out['model_id']}: theta = {out['theta_deg']:.2f} deg (wind from "
          f"{out['direction_deg']:.2f} deg), alpha = {out['alpha_deg']:.2f} deg, beta = "
          f"{out['beta_deg']:.2f} deg; elastic terms {out['elastic_form']}, force "
          f"{out['aero']}")
    if not out["hopf_points"]:
        print("  no Hopf point in the coefficient sets deciding at these speeds")
    for h in out["hopf_points"]:
        kind = "onset" if h["onset"] else "restabilisation"
        print(f"  Hopf {kind} at {h['V']:.3f} m/s ({h['coefficient_set']}, mode {h['mode']}, "
              f"{h['frequency_hz']:.4f} Hz): {h['type']}, l1 = "
              f"{h['lyapunov_coefficient']:.3e}")
    if out["hopf"] is not None:
        low = out["hopf"]["lowest_cycle_speed"]
        print(f"  lowest speed with a stable cycle: "
              f"{'none' if low is None or math.isnan(low) else f'{low:.3f} m/s'}")
    for br in out["branches"]:
        folds = ("no fold" if not br["folds"] else
                 ("fold at " if len(br["folds"]) == 1 else "folds at ")
                 + ", ".join(f"{v:.3f}" for v in br["folds"]) + " m/s")
        top = max((p["amplitude_ratio"] for p in br["points"]), default=0.0)
        print(f"  branch from {br['start_speed']:.3f} m/s: {len(br['points'])} cycles, "
              f"{folds}, up to {top:.2f} b ({top * b:.2f} m), ended: {br['end']}"
              f" ({br['elapsed_s']:.2f} s)")
    print("  speed [m/s]  largest stable cycle [b]  [m]")
    for row in out["amplitude_by_speed"]:
        a = row["amplitude_ratio"]
        text = ("not periodic / not assessed" if a is None or math.isnan(a)
                else f"{a:8.3f}  {a * b:8.3f}")
        print(f"  {row['speed']:10.3f}  {text}")
    if out["time_integration_checks"]:
        print("  time integration (solve_ivp) from factor x the cycle's state:")
        print("  speed [m/s]  factor  start [b]  settled [b]  branch [b]  deviation  "
              "periods  cable time [h]  converged")
    for c in out["time_integration_checks"]:
        print(f"  {c['speed']:10.3f}  {c['initial_factor']:6.2f}  "
              f"{c['initial_amplitude_ratio']:9.3f}  {c['amplitude_ratio']:11.3f}  "
              f"{c['branch_amplitude_ratio']:10.3f}  {c['deviation']:+9.2%}  "
              f"{c['periods']:7.0f}  {c['cable_time_h']:14.2f}  "
              f"{'yes' if c['converged'] else 'no'}")
    print(f"  took {out['elapsed_s']:.2f} s (branches {out['branches_elapsed_s']:.2f} s)")


def add_parsers(sub) -> None:
    """Register the postcritical command on the subparsers ``sub``."""
    p = sub.add_parser("postcritical", help="limit cycles after the galloping onset: "
                       "amplitude branches against wind speed at one direction")
    p.add_argument("model", help="model file from `precompute`")
    add_direction_options(p)
    p.add_argument("--speeds", required=True, help="START:STOP:STEP reference speeds [m/s]: "
                   "the range of the branches and the spacing of the amplitude rows")
    p.add_argument("--modes", help="subset of the model's modes, e.g. v1,w2")
    p.add_argument("--form", choices=ELASTIC_FORMS, default="rederived",
                   help="elastic terms (doc/postcritical.md; default rederived)")
    p.add_argument("--aero", choices=AERO_FORMS, default="exact",
                   help="force law: exact (eq. 7) or its cubic expansion (eq. 8)")
    p.add_argument("--sensors", default="0.2", help="sensor positions s/l, comma-separated "
                   "(default 0.2, the accelerometer's default position)")
    p.add_argument("--checks", type=int, default=5, help="time integrations at this many "
                   "grid speeds with a stable cycle (0: none)")
    p.add_argument("--check-speeds", help="comma-separated speeds [m/s] of the time "
                   "integrations instead")
    p.add_argument("--check-factors", help="start states of the time integrations: "
                   "comma-separated factors on the cycle's state (default "
                   + ",".join(f"{f:g}" for f in CHECK_FACTORS) + ")")
    p.add_argument("--max-periods", type=float, default=3000.0,
                   help="longest time integration, in cycle periods (default 3000)")
    p.add_argument("--max-amplitude", type=float, default=100.0,
                   help="a branch stops above this amplitude / b (default 100)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_postcritical)
