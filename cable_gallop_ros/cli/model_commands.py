"""Model commands: precompute, margin, sweep, calibrate (argument parsing and printing)."""

from __future__ import annotations

import argparse
import math
import shlex
import time

import numpy as np
import yaml

from ..aero_calibration import DEFAULT_REYNOLDS_SPREAD, ROOT_CHOICES, calibrate_set
from ..aero_file import aero_to_yaml_dict
from ..config import load_cable
from ..errors import InputError
from ..files import check_output_files, check_outputs, write_text_file
from ..margin import MarginEvaluator
from ..mechanics.angles import direction_from_theta
from ..mechanics.calibration import COEFFICIENT_NAMES, OnsetTarget
from ..mechanics.galerkin import parse_mode_labels
from ..model_file import load_model, save_model
from ..model_summary import along_span_ranges, critical_mode_summary, precompute_summary
from ..monitor import NS_PER_S, MonitorSettings, StaySpec, WindMonitor
from ..onset_comparisons import compare_coefficient_sets, compare_wind_models
from ..precompute import (
    POSTCRITICAL_SPEEDS,
    POSTCRITICAL_THETAS_DEG,
    build_model,
    require,
    require_uniform_wind,
    stability_at,
    with_aero_sets,
    with_amplitude_table,
    with_wind_model,
)
from ..report_json import segments_json, windows_json
from .common import (
    CommandLineError,
    add_direction_options,
    emit_json,
    finite_number,
    progress_printer,
    theta_of,
)

MAX_SWEEP_SPEEDS = 100_000


def _modes(text: str | None) -> list[str] | None:
    if not text:
        return None
    try:
        return parse_mode_labels(text)
    except ValueError as exc:
        raise CommandLineError(f"--modes: {exc}") from None


# ---------------------------------------------------------------------------
# precompute


def cmd_precompute(args: argparse.Namespace) -> int:
    config = load_cable(args.cable, with_aero=not args.aero)
    if args.aero:
        config = with_aero_sets(config, args.aero)
    if args.wind_model:
        try:
            config = with_wind_model(config, args.wind_model)
        except InputError as exc:
            raise CommandLineError(f"--wind-model: {exc}") from None
    check_outputs({"-o": args.output}, [args.cable, *config.aero_paths])
    check_output_files({"-o": args.output}, folders_made=True)  # before the build
    if args.postcritical:  # refused before the build
        require_uniform_wind(config.wind, "the postcritical amplitude table")
        thetas = parse_speeds(args.postcritical_thetas, "--postcritical-thetas", "deg")
        if thetas[-1] > 90.0:
            raise CommandLineError("--postcritical-thetas: reduced angles lie in 0..90 deg")
        speeds = parse_speeds(args.postcritical_speeds, "--postcritical-speeds")
        if len(speeds) < 2:
            raise CommandLineError("--postcritical-speeds needs START < STOP")
    started = time.perf_counter()
    model = build_model(config, _modes(args.modes), progress=progress_printer("direction table"))
    if args.postcritical:
        model = with_amplitude_table(model, thetas, speeds,
                                     progress=progress_printer("amplitude table"))
    elapsed = time.perf_counter() - started
    save_model(model, args.output)
    summary = precompute_summary(model, config.scruton_number)
    summary["model_file"] = str(args.output)
    summary["elapsed_s"] = elapsed
    if args.json:
        emit_json(summary)
        return 0
    st = summary["static"]
    print(f"cable {model.cable_name}  model {model.model_id}  -> {args.output}")
    print(f"  H = {st['H'] / 1e3:.2f} kN   c = {st['c']:.5f}   sag = {st['sag']:.3f} m   "
          f"gamma = {st['gamma']:.5f}")
    print(f"  tau in [{st['tau_min']:.4e}, {st['tau_max']:.4e}]   "
          f"kappa in [{st['kappa_min']:.4f}, {st['kappa_max']:.4f}]")
    print(f"  omega0 = sqrt(EA/m)/l = {st['reference_frequency']:.4f} rad/s   "
          f"Scruton number = {summary['scruton_number']:.2f}")
    print("  nondimensional frequencies: " + "  ".join(
        f"{k} {v:.4f}" for k, v in summary["frequencies"].items()))
    print("  frequencies [Hz]:           " + "  ".join(
        f"{k} {v:.4f}" for k, v in summary["frequencies_hz"].items()))
    dp = model.design_point
    print(f"  design wind theta = {dp['theta_deg']:.2f} deg: alpha = {dp['alpha_deg']:.2f} deg, "
          f"beta = {dp['beta_deg']:.2f} deg, coefficient set {dp['coefficient_set'] or 'none'}")
    if not dp["assessed"]:
        print("  design wind outside the aerodynamic data's validity: no critical speeds")
    else:
        print("  critical reference speed V_cr [m/s]:")
        for case in summary["critical_speeds"]:
            v = case["V_cr"]
            text = "none below limit" if v == "inf" else f"{v:7.3f}"
            print(f"    {'+'.join(case['modes']):<16} {text}")
    table = summary["direction_table"]
    least = ("none below the search limit" if table["least_V_cr"] is None else
             f"{table['least_V_cr']:.3f} m/s from "
             + ", ".join(f"{d:.1f}" for d in table["least_V_cr_directions_deg"]) + " deg")
    sets = ", ".join(f"{name} {share:.1%}" for name, share in table["set_fractions"].items())
    print(f"  direction table: {table['nodes']} nodes over theta_r 0-90 deg "
          f"({table['double_nodes']} jumps), {table['assessed_fraction']:.1%} of the circle "
          f"assessed ({sets}); least V_cr {least}")
    amplitudes = model.amplitude_table
    if amplitudes is not None:
        print(f"  amplitude table: {len(amplitudes.theta_reduced)} directions x "
              f"{len(amplitudes.speeds)} speeds ({amplitudes.speeds[0]:g}-"
              f"{amplitudes.speeds[-1]:g} m/s), {amplitudes.elapsed_s:.1f} s")
    print(f"  precompute took {elapsed:.2f} s")
    return 0


# ---------------------------------------------------------------------------
# margin


def steady_wind_level(model, theta: float, speed: float) -> str | None:
    """The level the monitor gives a steady wind at paper angle ``theta`` [rad] and
    reference speed V [m/s] with the default settings (its own path: a few constant
    pairs through :class:`monitor.WindMonitor`, speed factor 1); None for a speed the
    monitor refuses (above ``speed_limit``)."""
    evaluator = MarginEvaluator(model)
    monitor = WindMonitor([StaySpec(model.cable_name, evaluator)], MonitorSettings())
    direction = math.degrees(direction_from_theta(theta, model.chord_bearing)) % 360.0
    updates = []
    for k in range(3):
        monitor.on_direction(k * NS_PER_S, direction)
        updates += monitor.on_speed(k * NS_PER_S, speed)
    return updates[-1].stays[0].level.name if updates else None


def cmd_margin(args: argparse.Namespace) -> int:
    model = load_model(args.model)
    speed = finite_number(args.speed, "--speed", low=0.0)
    theta = theta_of(args, model.chord_bearing)
    result = MarginEvaluator(model).evaluate(theta, speed)
    here = stability_at(model, theta)
    search = here.checked_onsets(model.table.max_speed) if here.assessed else None
    segment = here.segment_at(speed)
    if segment is None and here.segments:  # outside every range: the nearest segment's set
        segment = here.segments[-1] if speed > here.segments[-1].high else here.segments[0]
    deciding = None if segment is None else segment.coefficients
    inside = search is not None and any(low <= speed <= high for low, high in search.windows)
    along = along_span_ranges(model, theta, speed, deciding)
    out = {
        "model_id": model.model_id,
        "speed": speed,
        "wind_speed_at_cable": speed * along["speed_factor"],
        "reynolds": None if deciding is None else deciding.reynolds_number(
            speed, here.beta, along["speed_factor"], model.diameter, model.kinematic_viscosity),
        "reynolds_basis": None if deciding is None else deciding.basis,
        "reynolds_range": None if deciding is None or not deciding.has_reynolds_box else list(
            deciding.valid_reynolds),
        "wind_speed_at_cable_along_span": along["wind_speed_at_cable"],
        "reynolds_along_span": along["reynolds"],
        "theta_deg": math.degrees(result.theta),
        "direction_deg": math.degrees(direction_from_theta(result.theta, model.chord_bearing)),
        "alpha_deg": math.degrees(result.alpha),
        "beta_deg": math.degrees(result.beta),
        "V_cr": result.critical_speed,
        "window_top": result.window_top,
        "margin": result.margin,
        "utilization": result.utilization,
        "damping_ratio": result.damping_ratio,
        "assessed": result.assessed,
        "reason": result.reason,
        "coefficient_set": result.coefficient_set,
        "calm": result.calm,
        "level": steady_wind_level(model, theta, speed),
        "in_unstable_window": inside,
        "position": result.position,
        "unstable_windows": windows_json(search),
        "unstable_window_sets": [] if search is None else [
            [model.aero_sets[k].name for k in sets] for sets in search.window_sets],
        "coefficient_sets_by_speed": segments_json(here),
        "predicted_amplitude_m": predicted_amplitude_m(model, theta, speed),
    }
    if args.json:
        emit_json(out)
        return 0
    print(f"{model.cable_name} ({model.model_id}): V = {speed:g} m/s "
          f"(U = {out['wind_speed_at_cable']:.3f} m/s at the cable), "
          f"wind from {out['direction_deg']:.2f} deg, theta = {out['theta_deg']:.2f} deg")
    print(f"  alpha = {out['alpha_deg']:.3f} deg   beta = {out['beta_deg']:.3f} deg")
    if not result.assessed:
        print(f"  {result.reason}")
        print(f"  level {out['level'] or 'none: the monitor refuses this speed'}")
        return 0
    damping = ("unknown above the damping table" if math.isnan(result.damping_ratio)
               else f"{result.damping_ratio * 100:.4f} %")
    windows = ", ".join(f"{a:.2f}-{'inf' if b == 'inf' else f'{b:.2f}'} m/s"
                        for a, b in out["unstable_windows"]) or "none"
    basis = f"{out['reynolds_basis']}-flow " if out["reynolds_basis"] else ""
    calm = " (calm: its coefficients held below their Reynolds numbers)" if result.calm else ""
    print(f"  coefficient set {result.coefficient_set} at this speed, {basis}Re = "
          f"{out['reynolds']:.4g}{calm}")
    low, high = out["reynolds_along_span"]
    if model.wind_model.along_span:
        print(f"  along the span: U {out['wind_speed_at_cable_along_span'][0]:.2f}-"
              f"{out['wind_speed_at_cable_along_span'][1]:.2f} m/s, {basis}Re "
              f"{low:.4g}-{high:.4g}")
    print(f"  unstable windows: {windows}; the speed is {result.position} them")
    print(f"  V_cr = {result.critical_speed:.3f} m/s   margin = {result.margin:.3f} m/s   "
          f"utilization = {result.utilization:.4f}   least damping ratio = {damping}")
    print(f"  level {out['level']} (a steady wind, default settings)")
    if model.amplitude_table is not None:
        amplitude = out["predicted_amplitude_m"]
        print("  predicted amplitude: " + (
            "none (the stay at rest is the only stable state, or not predicted)"
            if amplitude is None else f"{amplitude:.3f} m ({amplitude / model.diameter:.2f} "
            "diameters, the largest stable limit cycle, over the span)"))
    return 0


def predicted_amplitude_m(model, theta: float, speed: float) -> float | None:
    """The largest stable limit cycle's amplitude [m] (max over the span) at paper angle
    ``theta`` [rad] and V [m/s] from the model's amplitude table; None without a table,
    where only the trivial state is stable, or where the table predicts nothing (outside
    its speeds, the motion not periodic, not assessed)."""
    table = model.amplitude_table
    if table is None:
        return None
    ratio = table.lookup(theta, speed)
    return ratio * model.diameter if math.isfinite(ratio) and ratio > 0.0 else None


# ---------------------------------------------------------------------------
# sweep


def parse_speeds(text: str, option: str = "--speeds", unit: str = "m/s") -> np.ndarray:
    """START:STOP:STEP (reference speeds [m/s], or another ``unit``) as an array."""
    try:
        start, stop, step = (float(x) for x in text.split(":"))
    except ValueError:
        raise CommandLineError(f"{option} must be START:STOP:STEP in {unit}, got "
                               f"{text!r}") from None
    if not all(math.isfinite(x) for x in (start, stop, step)):
        raise CommandLineError(f"{option} must hold finite numbers")
    if start < 0.0 or stop < start or step <= 0.0:
        raise CommandLineError(f"{option} needs 0 <= START <= STOP and STEP > 0")
    count = int(math.floor((stop - start) / step + 1e-9)) + 1
    if count > MAX_SWEEP_SPEEDS:
        raise CommandLineError(f"{option} gives {count} values; at most {MAX_SWEEP_SPEEDS}")
    return start + step * np.arange(count)


def cmd_sweep(args: argparse.Namespace) -> int:
    model = load_model(args.model)
    theta = theta_of(args, model.chord_bearing)
    speeds = parse_speeds(args.speeds)
    here = require(stability_at(model, theta, _modes(args.modes)))
    values = here.eigenvalues(speeds)
    order = np.argsort(-np.nan_to_num(values.real, nan=-np.inf), axis=1, kind="stable")
    values = np.take_along_axis(values, order, axis=1)
    point = here.critical_point(model.table.max_speed)
    labels = list(here.segments[0].problem.model.labels)
    out = {
        "model_id": model.model_id,
        "modes": labels,
        "theta_deg": math.degrees(theta),
        "alpha_deg": math.degrees(here.alpha),
        "beta_deg": math.degrees(here.beta),
        "speeds": speeds.tolist(),
        "real_parts": values.real.tolist(),
        "imag_parts": values.imag.tolist(),
        "V_cr": None if point is None else point.speed,
        "critical_mode": None if point is None else critical_mode_summary(model, point),
    }
    if args.json:
        emit_json(out)
        return 0
    print(f"{model.cable_name}: modes {'+'.join(labels)}, theta = {out['theta_deg']:.2f} deg "
          f"(alpha {out['alpha_deg']:.2f}, beta {out['beta_deg']:.2f} deg)")
    print("  real parts of the eigenvalues (nondimensional time), largest first; "
          "complex pairs once")
    for v, row in zip(speeds, values):
        shown = [lam.real for lam in row if lam.imag >= 0.0]
        print(f"  V = {v:8.3f} m/s  " + "  ".join(f"{x: .4e}" for x in shown))
    text = "none below the search limit" if point is None else f"{point.speed:.4f} m/s"
    print(f"  V_cr = {text}")
    if point is not None:
        mode = out["critical_mode"]
        amplitudes = "  ".join(f"{k} {abs(complex(*v)):.3f}" for k, v in mode["amplitudes"].items())
        print(f"  critical mode: eigenvalue {mode['eigenvalue'][0]:.3e} "
              f"{mode['eigenvalue'][1]:+.5f}i; |q|: {amplitudes}; out-of-plane share "
              f"{mode['out_of_plane_share']:.3f}")
    return 0


# ---------------------------------------------------------------------------
# calibrate


def _parse_assignments(items: list[str], what: str) -> dict[str, float]:
    values = {}
    for item in items:
        name, sep, number = item.partition("=")
        if not sep:
            raise CommandLineError(f"{what} expects NAME=VALUE, got {item!r}")
        try:
            values[name.strip()] = float(number)
        except ValueError:
            raise CommandLineError(f"{what} {item!r}: {number!r} is not a number") from None
    return values


def _parse_targets(items: list[str]) -> list[OnsetTarget]:
    targets = []
    for item in items:
        modes, sep, speed = item.partition("=")
        if not sep:
            raise CommandLineError(
                f"--target expects MODES=SPEED such as v1+w2=15.7, got {item!r}")
        try:
            value = float(speed)
        except ValueError:
            raise CommandLineError(f"--target {item!r}: {speed!r} is not a speed in m/s") from None
        if not math.isfinite(value) or value <= 0.0:
            raise CommandLineError(f"--target {item!r}: the onset speed must be positive")
        try:
            labels = parse_mode_labels(modes.replace("+", ","))
        except ValueError as exc:
            raise CommandLineError(f"--target {item!r}: {exc}") from None
        targets.append(OnsetTarget(tuple(labels), value))
    return targets


def cmd_calibrate(args: argparse.Namespace) -> int:
    config = load_cable(args.cable, with_aero=False)
    check_outputs({"-o": args.output}, [args.cable])
    check_output_files({"-o": args.output})
    theta = theta_of(args, config.chord_bearing)
    fixed = _parse_assignments(args.fix or [], "--fix")
    unknowns = [x.strip() for x in args.solve.split(",") if x.strip()]
    finite_number(args.half_width, "--half-width", low=0.0)
    spread = None if args.reynolds_spread == 0.0 else args.reynolds_spread
    solved = calibrate_set(config, theta, fixed, unknowns, _parse_targets(args.target or []),
                           args.half_width, prefer=args.prefer, name=args.name,
                           note=args.note or "", reynolds_spread=spread)
    provenance = solved.provenance
    if args.output:
        document = aero_to_yaml_dict(solved.coefficients)
        document["provenance"]["command"] = shlex.join(["cable-gallop", *args.argv])
        header = (
            "# Aerodynamic coefficient set written by `cable-gallop calibrate`; schema in\n"
            "# config/README.md. Regenerate rather than edit: see provenance.command.\n"
        )
        write_text_file(args.output, header + yaml.safe_dump(document, sort_keys=False),
                        "coefficient set")
    out = {
        "theta_deg": math.degrees(theta),
        "alpha_deg": math.degrees(solved.alpha),
        "beta_deg": math.degrees(solved.beta),
        "values": solved.values,
        "slopes_unit": "per degree",
        "roots": provenance["all_roots"],
        "achieved": provenance["achieved"],
        "valid_beta_deg": [math.degrees(x) for x in solved.coefficients.valid_beta],
        "reynolds": provenance.get("reynolds"),
        "output": args.output,
    }
    if args.json:
        emit_json(out)
        return 0
    print(f"calibration at theta = {out['theta_deg']:.2f} deg (alpha {out['alpha_deg']:.3f}, "
          f"beta {out['beta_deg']:.3f} deg) for {config.name}")
    for k in COEFFICIENT_NAMES:
        unit = " /deg" if k.endswith("_slope") else ""
        tag = "fixed" if k in fixed else ("solved" if k in unknowns else "zero")
        print(f"  {k:<9} = {solved.values[k]: .6f}{unit}  ({tag})")
    for item in provenance["achieved"]:
        print(f"  V_cr {'+'.join(item['modes']):<10} = {item['V_cr']:.4f} m/s")
    low, high = out["valid_beta_deg"]
    print(f"  valid for |beta| {low:.2f} to {high:.2f} deg", end="")
    box = provenance.get("reynolds")
    if box:
        (re_low, re_high), (v_low, v_high) = box["valid_reynolds"], box["valid_speeds"]
        print(f" and Re {re_low:.4g} to {re_high:.4g} (V {v_low:.2f} to {v_high:.2f} m/s)")
    else:
        print(" at any Reynolds number")
    roots = provenance["all_roots"]
    if len(roots) > 1:
        print(f"  {len(roots)} roots found (all listed in the file's provenance); "
              f"kept by {args.prefer}:")
        for k, root in enumerate(roots):
            text = "  ".join(f"{name} {root[name]: .5f}" for name in COEFFICIENT_NAMES)
            coupling = root["mode_coupling"]
            share = "" if coupling is None else f"  mode coupling {coupling:.3f}"
            print(f"   {'*' if k == 0 else ' '} {text}{share}")
    if args.output:
        print(f"  written to {args.output}")
    return 0


# ---------------------------------------------------------------------------
# aero-compare


def _speed_text(value) -> str:
    return "none" if value == math.inf else f"{value:.2f}"


def cmd_aero_compare(args: argparse.Namespace) -> int:
    config = load_cable(args.cable, with_aero=not args.aero)
    if args.aero:
        config = with_aero_sets(config, args.aero)
    try:
        thetas = [float(x) for x in args.theta_list.split(",")] if args.theta_list else None
    except ValueError:
        raise CommandLineError(f"--thetas must be degrees separated by commas, got "
                               f"{args.theta_list!r}") from None
    if args.wind_model:
        return _compare_wind_models(config, args, thetas)
    rows = compare_coefficient_sets(config, *([thetas] if thetas else []))
    names = [s.name for s in config.aero_sets]
    if args.json:
        emit_json({"cable": config.name, "coefficient_sets": names, "rows": rows})
        return 0
    print(f"V_cr [m/s] of each coefficient set alone (within its Reynolds range), "
          f"{config.name}; 'no Re': the Reynolds term of the damping dropped; - : set not "
          "valid there; <=: unstable already at the lowest speed of its range")
    header = "| theta_r [deg] | beta [deg] | " + " | ".join(
        f"{n} | {n} no Re | dV_cr(Re)" for n in names)
    if len(names) == 2:
        header += f" | {names[0]} - {names[1]}"
    print(header + " |")
    print("|" + "---|" * (2 + 3 * len(names) + (len(names) == 2)))
    for row in rows:
        cells = [f"{row['theta_deg']:g}", f"{row['beta_deg']:.2f}"]
        for name in names:
            got = row["sets"][name]
            bound = "<=" if got is not None and got["at_range_start"] else ""
            cells += ["-"] * 3 if got is None else [
                bound + _speed_text(got["V_cr"]), bound + _speed_text(got["V_cr_without_re"]),
                f"{got['delta_re']:+.2f}"]
        if len(names) == 2:
            a, b = (row["sets"][n] for n in names)
            both = a is not None and b is not None and math.isfinite(a["V_cr"] - b["V_cr"])
            cells.append(f"{a['V_cr'] - b['V_cr']:+.2f}" if both else "-")
        print("| " + " | ".join(cells) + " |")
    return 0


def _compare_wind_models(config, args: argparse.Namespace, thetas: list[float] | None
                         ) -> int:
    kinds = [k.strip() for k in args.wind_model.split(",") if k.strip()]
    try:
        result = compare_wind_models(config, kinds, *([thetas] if thetas else []))
    except InputError as exc:
        raise CommandLineError(f"--wind-model: {exc}") from None
    if args.json:
        emit_json({"cable": config.name,
                   "coefficient_sets": [s.name for s in config.aero_sets], **result})
        return 0

    def cell(got) -> str:
        if got is None:
            return "-"
        windows = ", ".join(f"{a:.2f}-{_speed_text(b)}" for a, b in got["unstable_windows"])
        return f"{_speed_text(got['V_cr'])} ({windows or 'stable'})"

    print(f"V_cr [m/s] (unstable windows) of {config.name} under each wind model, the "
          f"coefficient sets by priority ({', '.join(s.name for s in config.aero_sets)}); "
          "- : not assessed")
    for kind, summary in result["wind_models"].items():
        print(f"  {kind}: k_v {summary['k_v_min']:.3f}-{summary['k_v_max']:.3f} along the "
              f"span, {'local' if summary['local_inclination'] else 'chord'} inclination")
    print("| theta_r [deg] | " + " | ".join(kinds) + " |")
    print("|" + "---|" * (1 + len(kinds)))
    for row in result["rows"]:
        print(f"| {row['theta_deg']:g} | "
              + " | ".join(cell(row["models"][k]) for k in kinds) + " |")
    print(f"| design {config.settings.design_theta_deg:g} | "
          + " | ".join(cell(result["design_point"][k]) for k in kinds) + " |")
    return 0


# ---------------------------------------------------------------------------
# parsers


def add_parsers(sub) -> None:
    """Register the model commands on the subparsers ``sub``."""
    p = sub.add_parser("precompute", help="build the model file of a stay")
    p.add_argument("cable", help="cable description (YAML)")
    p.add_argument("-o", "--output", required=True, help="model file to write (JSON)")
    p.add_argument("--modes", help="mode set, e.g. v1,v2,w1,w2 (default: the cable file's)")
    p.add_argument("--aero", action="append", metavar="AERO.yaml",
                   help="coefficient set(s) instead of the cable file's, in priority order "
                   "(repeat the option)")
    p.add_argument("--postcritical", action="store_true",
                   help="also store the predicted limit-cycle amplitude over directions and "
                   "speeds (doc/postcritical.md; minutes)")
    thetas, speeds = (":".join(f"{x:g}" for x in t)
                      for t in (POSTCRITICAL_THETAS_DEG, POSTCRITICAL_SPEEDS))
    p.add_argument("--postcritical-thetas", default=thetas,
                   help=f"--postcritical: reduced wind angles START:STOP:STEP [deg] "
                   f"(default {thetas})")
    p.add_argument("--postcritical-speeds", default=speeds,
                   help=f"--postcritical: reference speeds START:STOP:STEP [m/s] "
                   f"(default {speeds})")
    p.add_argument("--wind-model", dest="wind_model", metavar="KIND",
                   help="build under another wind model than the cable file's: uniform "
                   "(its k_v at mid-span), profile, profile+inclination, uniform+inclination")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_precompute)

    p = sub.add_parser("margin", help="stability margin for one wind")
    p.add_argument("model", help="model file from `precompute`")
    p.add_argument("--speed", type=float, required=True,
                   help="reference wind speed V [m/s] (U = k_v V at the cable)")
    add_direction_options(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_margin)

    p = sub.add_parser("sweep", help="eigenvalue real parts against wind speed")
    p.add_argument("model", help="model file from `precompute`")
    p.add_argument("--speeds", required=True, help="START:STOP:STEP reference speeds [m/s]")
    p.add_argument("--modes", help="subset of the model's modes, e.g. v1,w2")
    add_direction_options(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("aero-compare", help="V_cr of each coefficient set alone, with and "
                       "without the Reynolds term, over the wind rose")
    p.add_argument("cable", help="cable description (YAML)")
    p.add_argument("--aero", action="append", metavar="AERO.yaml",
                   help="coefficient set(s) instead of the cable file's (repeat)")
    p.add_argument("--thetas", dest="theta_list",
                   help="reduced wind angles theta_r [deg], comma-separated")
    p.add_argument("--wind-model", dest="wind_model", metavar="KIND[,KIND...]",
                   help="compare wind models instead of sets: uniform, profile, "
                   "profile+inclination, uniform+inclination (profile: the cable file's "
                   "wind.profile; uniform: its k_v at mid-span)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_aero_compare)

    p = sub.add_parser("calibrate", help="solve aerodynamic coefficients from onset speeds")
    p.add_argument("cable", help="cable description (YAML); its aero reference may be absent")
    add_direction_options(p)
    p.add_argument("--fix", action="append", metavar="NAME=VALUE",
                   help="known coefficient (cd, cl, cd_slope, cl_slope; slopes per degree)")
    p.add_argument("--solve", required=True, help="unknowns, e.g. cl,cd_slope,cl_slope")
    p.add_argument("--target", action="append", metavar="MODES=SPEED",
                   help="observed onset, e.g. v1=16.1 or v1+w2=15.7 (reference speed, m/s)")
    p.add_argument("--half-width", type=float, default=1.0,
                   help="validity half-width in yaw around the calibration angle [deg] "
                   "(default 1: fitted slopes are data near their yaw angle only)")
    p.add_argument("--reynolds-spread", type=float, default=DEFAULT_REYNOLDS_SPREAD,
                   help="the set holds for Reynolds numbers within this factor of its "
                   "targets' (default %(default)s; 0: no Reynolds limit)")
    p.add_argument("--prefer", choices=sorted(ROOT_CHOICES), default="least-norm",
                   help="which root to keep when several reproduce the targets")
    p.add_argument("--name", help="name of the coefficient set")
    p.add_argument("--note", help="free text stored in the provenance")
    p.add_argument("-o", "--output", help="coefficient file to write (YAML)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_calibrate)
