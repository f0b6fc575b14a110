"""The ``cable-gallop`` command: precompute, margin, sweep, calibrate.

Every subcommand prints a human-readable report, or one JSON object with
``--json`` (field names in the README). User mistakes print one line
``cable-gallop: error: ...`` on stderr and exit with status 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import shlex
import sys
import time
from pathlib import Path

import numpy as np
import yaml

from .config import ConfigError, aero_to_yaml_dict, load_cable
from .margin import MarginEvaluator
from .mechanics.aero import (
    horizontal_wind_local,
    linear_damping_matrix,
    wind_angles,
)
from .mechanics.calibration import (
    COEFFICIENT_NAMES,
    CalibrationError,
    OnsetTarget,
    calibrate,
    linear_coefficient_table,
)
from .mechanics.catenary import CableGeometryError
from .mechanics.galerkin import parse_mode_labels
from .mechanics.stability import StabilityProblem
from .model_file import (
    ModelFileError,
    PrecomputedModel,
    build_model,
    galerkin_for,
    load_model,
    save_model,
    solve_cable,
)
from .wind_source import WindRecipe

USER_ERRORS = (ConfigError, ModelFileError, CalibrationError, CableGeometryError, ValueError,
               OSError)


class UserError(Exception):
    """A mistake in the command line; printed as one line."""


# ---------------------------------------------------------------------------
# Small helpers


def _json_number(value: float):
    """JSON has no inf/nan: inf becomes "inf", nan becomes null."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return value


def _emit_json(obj: dict) -> None:
    print(json.dumps(obj, indent=2, allow_nan=False))


def _theta_of(args: argparse.Namespace, chord_bearing: float) -> float:
    """Paper theta [rad] from --theta or --direction (meteorological, from)."""
    if args.theta is not None and args.direction is not None:
        raise UserError("give either --direction or --theta, not both")
    if args.theta is None and args.direction is None:
        raise UserError("give the wind direction with --direction DEG (or --theta DEG)")
    value = args.theta if args.theta is not None else args.direction
    name = "--theta" if args.theta is not None else "--direction"
    if not math.isfinite(value) or not -360.0 <= value <= 360.0:
        raise UserError(f"{name} must be a finite angle in degrees within [-360, 360]")
    if args.theta is not None:
        return math.radians(value) % (2 * math.pi)
    return (math.radians(value) - chord_bearing + math.pi / 2) % (2 * math.pi)


def _add_direction_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--direction",
        type=float,
        help="meteorological wind direction [deg]: blowing from, clockwise from true north",
    )
    parser.add_argument(
        "--theta", type=float, help="the paper's wind angle theta [deg] (instead of --direction)"
    )


def _progress_printer(label: str):
    """A progress bar on stderr for long work (only on a terminal)."""
    if not sys.stderr.isatty():
        return None
    last = [0.0]

    def report(done: int, total: int) -> None:
        now = time.monotonic()
        if done == total or now - last[0] > 0.2:
            last[0] = now
            fraction = done / total if total else 1.0
            bar = "#" * int(30 * fraction)
            end = "\n" if done == total else ""
            print(f"\r{label} [{bar:<30}] {fraction:6.1%}", end=end, file=sys.stderr,
                  flush=True)

    return report


# ---------------------------------------------------------------------------
# precompute


def cmd_precompute(args: argparse.Namespace) -> int:
    config = load_cable(args.cable)
    modes = parse_mode_labels(args.modes) if args.modes else None
    started = time.perf_counter()
    model = build_model(config, modes, progress=_progress_printer("direction table"))
    elapsed = time.perf_counter() - started
    save_model(model, args.output)
    summary = precompute_summary(model, config.scruton_number)
    summary["model_file"] = str(args.output)
    summary["elapsed_s"] = elapsed
    if args.json:
        _emit_json(summary)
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
          f"beta = {dp['beta_deg']:.2f} deg")
    if not dp["assessed"]:
        print("  design wind outside the aerodynamic data's validity: no critical speeds")
    else:
        print("  critical reference speed V_cr [m/s]:")
        for case in summary["critical_speeds"]:
            v = case["V_cr"]
            text = "none below limit" if v == "inf" else f"{v:7.3f}"
            print(f"    {'+'.join(case['modes']):<16} {text}")
    table = summary["direction_table"]
    print(f"  direction table: {table['nodes']} directions at {table['step_deg']:g} deg, "
          f"{table['assessed']} assessed; least V_cr {table['least_V_cr']:.3f} m/s at "
          f"{table['least_V_cr_direction_deg']:.1f} deg (from)")
    print(f"  precompute took {elapsed:.2f} s")
    return 0


def precompute_summary(model: PrecomputedModel, scruton: float | None = None) -> dict:
    """The precompute report as a JSON-ready dict (documented in the README)."""
    table = model.table
    assessed = np.flatnonzero(table.assessed)
    finite = [k for k in assessed if math.isfinite(table.critical_speed[k])]
    least = min(finite, key=lambda k: table.critical_speed[k]) if finite else None
    bearing_deg = math.degrees(model.chord_bearing)
    frequencies = {
        label: model.modes[label]["frequency"]
        for label in sorted(k for k in model.modes if k != "nodes")
    }
    return {
        "model_id": model.model_id,
        "cable": model.cable_name,
        "static": model.static,
        "frequencies": frequencies,
        "frequencies_hz": {
            label: value * model.static["reference_frequency"] / (2.0 * math.pi)
            for label, value in frequencies.items()
        },
        "scruton_number": scruton,
        "design_point": {k: v for k, v in model.design_point.items() if k != "cases"},
        "critical_speeds": model.design_point["cases"],
        "model_modes": list(model.galerkin.labels),
        "direction_table": {
            "step_deg": math.degrees(table.step),
            "nodes": len(table.status),
            "assessed": int(len(assessed)),
            "least_V_cr": _json_number(table.critical_speed[least]) if least is not None
            else None,
            "least_V_cr_direction_deg": (
                (math.degrees(table.theta[least]) + bearing_deg - 90.0) % 360.0
                if least is not None else None
            ),
        },
    }


# ---------------------------------------------------------------------------
# margin


def cmd_margin(args: argparse.Namespace) -> int:
    model = load_model(args.model)
    if not math.isfinite(args.speed) or args.speed < 0.0:
        raise UserError(f"--speed must be a finite wind speed >= 0 m/s, got {args.speed}")
    theta = _theta_of(args, model.chord_bearing)
    result = MarginEvaluator(model).evaluate(theta, args.speed)
    out = {
        "model_id": model.model_id,
        "speed": args.speed,
        "wind_speed_at_cable": args.speed * model.speed_factor,
        "theta_deg": math.degrees(result.theta),
        "direction_deg": (math.degrees(result.theta) + math.degrees(model.chord_bearing)
                          - 90.0) % 360.0,
        "alpha_deg": math.degrees(result.alpha),
        "beta_deg": math.degrees(result.beta),
        "V_cr": _json_number(result.critical_speed),
        "margin": _json_number(result.margin),
        "utilization": _json_number(result.utilization),
        "damping_ratio": _json_number(result.damping_ratio),
        "assessed": result.assessed,
        "reason": result.reason,
    }
    if args.json:
        _emit_json(out)
        return 0
    print(f"{model.cable_name} ({model.model_id}): V = {args.speed:g} m/s "
          f"(U = {out['wind_speed_at_cable']:.3f} m/s at the cable), "
          f"wind from {out['direction_deg']:.2f} deg, theta = {out['theta_deg']:.2f} deg")
    print(f"  alpha = {out['alpha_deg']:.3f} deg   beta = {out['beta_deg']:.3f} deg")
    if not result.assessed:
        print(f"  {result.reason}")
        return 0
    damping = ("unknown above the damping table" if math.isnan(result.damping_ratio)
               else f"{result.damping_ratio * 100:.4f} %")
    print(f"  V_cr = {result.critical_speed:.3f} m/s   margin = {result.margin:.3f} m/s   "
          f"utilization = {result.utilization:.4f}   least damping ratio = {damping}")
    return 0


# ---------------------------------------------------------------------------
# sweep


def _parse_speeds(text: str) -> np.ndarray:
    try:
        start, stop, step = (float(x) for x in text.split(":"))
    except ValueError:
        raise UserError(f"--speeds must be START:STOP:STEP in m/s, got {text!r}") from None
    if not all(math.isfinite(x) for x in (start, stop, step)):
        raise UserError("--speeds must hold finite numbers")
    if start < 0.0 or stop < start or step <= 0.0:
        raise UserError("--speeds needs 0 <= START <= STOP and STEP > 0")
    count = int(math.floor((stop - start) / step + 1e-9)) + 1
    if count > 100000:
        raise UserError(f"--speeds gives {count} speeds; at most 100000")
    return start + step * np.arange(count)


def cmd_sweep(args: argparse.Namespace) -> int:
    model = load_model(args.model)
    theta = _theta_of(args, model.chord_bearing)
    speeds = _parse_speeds(args.speeds)
    galerkin = model.galerkin
    if args.modes:
        galerkin = galerkin.subset(parse_mode_labels(args.modes))
    alpha, beta = wind_angles(horizontal_wind_local(theta, model.inclination))
    if not model.aero.is_valid(beta):
        raise UserError(
            f"wind at theta = {math.degrees(theta):.2f} deg has beta = "
            f"{math.degrees(beta):.2f} deg, outside the aerodynamic data's validity range "
            f"[{math.degrees(model.aero.valid_beta[0]):.2f}, "
            f"{math.degrees(model.aero.valid_beta[1]):.2f}] deg: not assessed"
        )
    problem = StabilityProblem(
        galerkin, linear_damping_matrix(alpha, beta, model.aero), beta, model.speed_factor
    )
    values = problem.eigenvalues(speeds)
    order = np.argsort(-values.real, axis=1, kind="stable")
    values = np.take_along_axis(values, order, axis=1)
    point = problem.critical_point(model.table.max_speed)
    out = {
        "model_id": model.model_id,
        "modes": list(galerkin.labels),
        "theta_deg": math.degrees(theta),
        "alpha_deg": math.degrees(float(alpha)),
        "beta_deg": math.degrees(float(beta)),
        "speeds": speeds.tolist(),
        "real_parts": values.real.tolist(),
        "imag_parts": values.imag.tolist(),
        "V_cr": None if point is None else point.speed,
        "critical_mode": None if point is None else critical_mode_summary(model, point),
    }
    if args.json:
        _emit_json(out)
        return 0
    print(f"{model.cable_name}: modes {'+'.join(galerkin.labels)}, theta = "
          f"{out['theta_deg']:.2f} deg (alpha {out['alpha_deg']:.2f}, beta "
          f"{out['beta_deg']:.2f} deg)")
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


def critical_mode_summary(model: PrecomputedModel, point) -> dict:
    """The critical mode (paper Fig. 3c): modal amplitudes and v(s), w(s) on the nodes.

    v(s) = sum over v modes q_j psi_j(s), w(s) likewise; complex, shown as real and
    imaginary parts; normalised so |q| = 1 with the largest amplitude real.
    """
    nodes = np.asarray(model.modes["nodes"])
    parts = {"v": np.zeros(len(nodes), complex), "w": np.zeros(len(nodes), complex)}
    for label, q in zip(point.labels, point.modal_vector):
        parts[label[0]] += q * np.asarray(model.modes[label]["shape"])
    q2 = np.abs(point.modal_vector) ** 2
    share = float(sum(x for label, x in zip(point.labels, q2) if label[0] == "w") / q2.sum())
    return {
        "eigenvalue": [point.eigenvalue.real, point.eigenvalue.imag],
        "amplitudes": {label: [q.real, q.imag] for label, q in
                       zip(point.labels, point.modal_vector)},
        "out_of_plane_share": share,
        "s": nodes.tolist(),
        "v_real": parts["v"].real.tolist(),
        "v_imag": parts["v"].imag.tolist(),
        "w_real": parts["w"].real.tolist(),
        "w_imag": parts["w"].imag.tolist(),
    }


# ---------------------------------------------------------------------------
# calibrate


def _parse_assignments(items: list[str], what: str) -> dict[str, float]:
    values = {}
    for item in items:
        name, sep, number = item.partition("=")
        if not sep:
            raise UserError(f"{what} expects NAME=VALUE, got {item!r}")
        try:
            values[name.strip()] = float(number)
        except ValueError:
            raise UserError(f"{what} {item!r}: {number!r} is not a number") from None
    return values


def _parse_targets(items: list[str]) -> list[OnsetTarget]:
    targets = []
    for item in items:
        modes, sep, speed = item.partition("=")
        if not sep:
            raise UserError(f"--target expects MODES=SPEED such as v1+w2=15.7, got {item!r}")
        try:
            value = float(speed)
        except ValueError:
            raise UserError(f"--target {item!r}: {speed!r} is not a speed in m/s") from None
        if not math.isfinite(value) or value <= 0.0:
            raise UserError(f"--target {item!r}: the onset speed must be positive")
        targets.append(OnsetTarget(tuple(parse_mode_labels(modes.replace("+", ","))), value))
    return targets


ROOT_CHOICES = {
    "least-norm": "least Euclidean norm of the unknowns (slopes per radian)",
    "coupled": "the root whose critical modes of the mixed v/w targets are most evenly "
    "shared between in-plane and out-of-plane motion (mode_coupling: smaller family "
    "share of |q|^2)",
}


def cmd_calibrate(args: argparse.Namespace) -> int:
    config = load_cable(args.cable, with_aero=False)
    theta = _theta_of(args, config.chord_bearing)
    alpha, beta = wind_angles(horizontal_wind_local(theta, config.cable.chord_inclination))
    alpha, beta = float(alpha), float(beta)
    fixed = _parse_assignments(args.fix or [], "--fix")
    unknowns = [x.strip() for x in args.solve.split(",") if x.strip()]
    for name in list(fixed) + unknowns:
        if name not in COEFFICIENT_NAMES:
            raise UserError(f"unknown coefficient {name!r}; use {', '.join(COEFFICIENT_NAMES)}")
    # Slopes on the command line are per degree; the solver works per radian.
    fixed = {k: (v * 180.0 / math.pi if k.endswith("_slope") else v) for k, v in fixed.items()}
    targets = _parse_targets(args.target or [])
    labels = sorted({label for t in targets for label in t.modes})
    _, in_plane, out_of_plane = solve_cable(config, labels)
    galerkin = galerkin_for(config, in_plane, out_of_plane, labels)
    result = calibrate(galerkin, alpha, beta, config.speed_factor, fixed, unknowns, targets,
                       config.settings.max_speed, prefer=args.prefer)
    per_degree = {
        k: (v * math.pi / 180.0 if k.endswith("_slope") else v) for k, v in result.values.items()
    }
    provenance = {
        "method": "calibrated with `cable-gallop calibrate`: the unknown coefficients were "
        "solved so that each target mode set has its Hopf onset at its target speed",
        "cable": config.name,
        "theta_deg": math.degrees(theta),
        "alpha_deg": math.degrees(alpha),
        "calibration_beta_deg": math.degrees(beta),
        "fixed": {k: per_degree[k] for k in fixed},
        "solved": {k: per_degree[k] for k in unknowns},
        "slopes_unit": "per degree of yaw",
        "targets": [{"modes": list(t.modes), "V_cr": t.speed} for t in targets],
        "achieved": [{"modes": list(t.modes), "V_cr": v} for t, v in
                     zip(targets, result.achieved)],
        "all_roots": [
            {k: (v * math.pi / 180.0 if k.endswith("_slope") else v) for k, v in sol.items()}
            | {"mode_coupling": _json_number(c)}
            for sol, c in zip(result.solutions, result.couplings)
        ],
        "prefer": args.prefer,
        "root_choice": ROOT_CHOICES[args.prefer],
        "validity": f"linear in beta within +/- {args.half_width:g} deg of the calibration "
        "yaw angle; not to be extrapolated",
        "note": args.note or "",
    }
    table = linear_coefficient_table(
        args.name or f"{config.name}_calibrated",
        beta,
        result.values,
        math.radians(args.half_width),
        points=5,
        provenance=provenance,
    )
    if table.drag.min() <= 0.0:
        raise CalibrationError("the calibrated drag turns negative inside the validity range; "
                               "narrow --half-width")
    document = aero_to_yaml_dict(table)
    if args.output:
        header = (
            "# Aerodynamic coefficient set written by `cable-gallop calibrate`; schema in\n"
            "# config/README.md. Regenerate rather than edit: see provenance.command.\n"
        )
        document["provenance"]["command"] = shlex.join(["cable-gallop", *args.argv])
        Path(args.output).write_text(header + yaml.safe_dump(document, sort_keys=False),
                                     encoding="utf-8")
    out = {
        "theta_deg": math.degrees(theta),
        "alpha_deg": math.degrees(alpha),
        "beta_deg": math.degrees(beta),
        "values": per_degree,
        "slopes_unit": "per degree",
        "roots": provenance["all_roots"],
        "achieved": provenance["achieved"],
        "output": args.output,
    }
    if args.json:
        _emit_json(out)
        return 0
    print(f"calibration at theta = {out['theta_deg']:.2f} deg (alpha {out['alpha_deg']:.3f}, "
          f"beta {out['beta_deg']:.3f} deg) for {config.name}")
    for k in COEFFICIENT_NAMES:
        unit = " /deg" if k.endswith("_slope") else ""
        tag = "fixed" if k in fixed else ("solved" if k in unknowns else "zero")
        print(f"  {k:<9} = {per_degree[k]: .6f}{unit}  ({tag})")
    for item in provenance["achieved"]:
        print(f"  V_cr {'+'.join(item['modes']):<10} = {item['V_cr']:.4f} m/s")
    if len(result.solutions) > 1:
        print(f"  {len(result.solutions)} roots found (all listed in the file's provenance); "
              f"kept by {args.prefer}:")
        for k, root in enumerate(provenance["all_roots"]):
            text = "  ".join(f"{name} {root[name]: .5f}" for name in COEFFICIENT_NAMES)
            coupling = root["mode_coupling"]
            share = "" if coupling is None else f"  mode coupling {coupling:.3f}"
            print(f"   {'*' if k == 0 else ' '} {text}{share}")
    if args.output:
        print(f"  written to {args.output}")
    return 0


# ---------------------------------------------------------------------------
# wind and demo (need rclpy)

WIND_PRESETS = {"constant": 0.0, "ramp": 0.0, "turbulent": 0.1}


def _recipe_from_args(args: argparse.Namespace) -> WindRecipe:
    intensity = args.intensity if args.intensity is not None else WIND_PRESETS[args.mode]
    speed_end = args.speed_end if args.mode == "ramp" and args.speed_end is not None else None
    if args.mode == "ramp" and speed_end is None:
        raise UserError("--mode ramp needs --speed-end")
    return WindRecipe(
        duration=args.duration,
        rate=args.rate,
        speed_start=args.speed,
        speed_end=args.speed if speed_end is None else speed_end,
        turbulence_intensity=intensity,
        integral_time=args.integral_time,
        direction_start=args.direction,
        direction_end=args.direction if args.direction_end is None else args.direction_end,
        direction_sigma_deg=args.direction_sigma,
        seed=args.seed,
    )


def cmd_wind(args: argparse.Namespace) -> int:
    recipe = _recipe_from_args(args)
    import rclpy

    from .ros_tools import publish_wind

    rclpy.init()
    node = rclpy.create_node("cable_gallop_wind")
    try:
        print(f"publishing {recipe.count} samples at {recipe.rate:g} Hz on "
              f"{args.speed_topic} and {args.direction_topic}", file=sys.stderr)
        sent = publish_wind(node, recipe, args.speed_topic, args.direction_topic, args.type,
                            wait_for_subscribers=args.wait)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print(f"published {sent} speed and direction samples", file=sys.stderr)
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    from .ros_tools import package_file, run_demo

    config = load_cable(package_file("config/cables/seed_2c.yaml"))
    model = build_model(config)
    model_path = Path(args.output).resolve()
    save_model(model, model_path)
    bag = Path(args.bag) if args.bag else package_file("bags/storm.mcap")
    print(f"# model of {config.name} written to {model_path}")
    summary = run_demo(model_path, bag, args.rate)
    summary["model_id"] = model.model_id
    if args.json:
        _emit_json({k: _json_number(v) if isinstance(v, float) else v
                    for k, v in summary.items()})
        return 0
    print("# summary")
    print(f"#   margin messages received: {summary['margin_messages']} "
          f"(bag messages played: {summary['messages_played']})")
    print(f"#   least margin: {summary['least_margin']:.3f} m/s, peak utilisation "
          f"{summary['peak_utilization']:.3f}")
    for change in summary["level_changes"]:
        print(f"#   level change: {change}")
    print(f"#   final levels: {summary['final_levels']}")
    return 0


# ---------------------------------------------------------------------------
# bags: synth-wind, replay, play, record


def cmd_synth_wind(args: argparse.Namespace) -> int:
    from .bag import BagWriter, encode_float64
    from .wind_source import BAG_PRESETS, bag_events

    recipe = BAG_PRESETS[args.preset]
    if args.seed is not None:
        recipe = dataclasses.replace(recipe, wind=dataclasses.replace(recipe.wind,
                                                                      seed=args.seed))
    if args.duration is not None:
        wind = dataclasses.replace(recipe.wind, duration=args.duration,
                                   ramp_duration=recipe.wind.ramp_duration or
                                   recipe.wind.duration)
        recipe = dataclasses.replace(recipe, wind=wind)
    events = bag_events(recipe)
    with BagWriter(args.output, compression=args.compression) as bag:
        bag.metadata("cable_gallop_ros.synth_wind", {
            "preset": args.preset, "recipe": repr(recipe),
            "command": shlex.join(["cable-gallop", *args.argv]),
        })
        channels = {
            "speed": bag.channel(recipe.speed_topic, "std_msgs/msg/Float64", "sensor"),
            "direction": bag.channel(recipe.direction_topic, "std_msgs/msg/Float64", "sensor"),
        }
        for t_ns, sensor, value in events:
            bag.write(channels[sensor], t_ns, encode_float64(value))
    print(f"wrote {len(events)} messages ({args.preset}, {recipe.wind.duration:g} s) to "
          f"{args.output}", file=sys.stderr)
    return 0


def _replay_stays_and_settings(args: argparse.Namespace):
    from .node import StartupError, load_parameters_file, load_stays, settings_from_values

    try:
        values = load_parameters_file(args.params) if args.params else \
            load_parameters_file(_package_file("config/monitor.yaml"))
        for item in args.set or []:
            name, _, text = item.partition("=")
            if name not in values or name == "stays":
                raise UserError(f"--set: unknown parameter {name!r}")
            default = values[name]
            values[name] = type(default)(text) if not isinstance(default, list) else text
        settings = settings_from_values(values)
        if args.model:
            stay = args.stay or load_model(args.model).cable_name
            stays = load_stays([stay], {stay: {"model_file": args.model,
                                               "chord_bearing_deg": -1.0,
                                               "lower_end": "first"}})
        else:
            stays = load_stays(values["stay_names"], values["stays"])
    except StartupError as exc:
        raise UserError(str(exc)) from None
    return stays, settings


def _package_file(relative: str) -> Path:
    from .ros_tools import package_file

    return package_file(relative)


def cmd_replay(args: argparse.Namespace) -> int:
    from .replay import dumps, replay_bag, summary_text

    stays, settings = _replay_stays_and_settings(args)
    summary = replay_bag(args.bag, stays, settings, args.speed_topic, args.direction_topic,
                         csv_path=args.csv, mcap_path=args.mcap,
                         progress=_progress_printer("replay"))
    print(dumps(summary) if args.json else summary_text(summary))
    return 0


def cmd_play(args: argparse.Namespace) -> int:
    from .ros_tools import play_bag

    remap = {}
    for item in args.remap or []:
        old, sep, new = item.partition(":=")
        if not sep:
            raise UserError(f"--remap expects OLD:=NEW, got {item!r}")
        remap[old] = new
    try:
        result = play_bag(args.bag, rate=args.rate, loop=args.loop,
                          start_offset=args.start_offset, publish_clock=args.clock,
                          topics=set(args.topics) if args.topics else None, remap=remap,
                          echo=lambda line: print(line, file=sys.stderr))
    except KeyboardInterrupt:
        return 130
    print(f"published {result['published']} messages ({result['loops']} pass(es))",
          file=sys.stderr)
    for loss in result["losses"]:
        print(f"loss: {loss}", file=sys.stderr)
    return 0


def cmd_record(args: argparse.Namespace) -> int:
    from .ros_tools import record_topics

    counts = record_topics(args.output, args.topics, duration=args.duration,
                           flush_interval=args.flush_interval,
                           echo=lambda line: print(line, file=sys.stderr))
    for topic, count in counts.items():
        print(f"{topic}: {count} messages", file=sys.stderr)
    return 0


# ---------------------------------------------------------------------------
# pictures: plot and report


def _replay_rows(args: argparse.Namespace, bag: str):
    import tempfile

    from .replay import read_replay_csv, replay_bag

    stays, settings = _replay_stays_and_settings(args)
    with tempfile.TemporaryDirectory() as folder:
        csv_path = Path(folder) / "replay.csv"
        summary = replay_bag(bag, stays, settings, args.speed_topic, args.direction_topic,
                             csv_path=str(csv_path), progress=_progress_printer("replay"))
        return summary, read_replay_csv(csv_path), stays


def _plots():
    try:
        from . import plots
    except ImportError as exc:
        raise UserError(f"the figures need matplotlib ({exc}); install it with "
                        "pip install 'cable_gallop_ros[plot]'") from None
    return plots


def cmd_plot(args: argparse.Namespace) -> int:
    plots = _plots()

    model = load_model(args.model)
    if args.kind == "static":
        paths = plots.save(plots.figure_static(model), args.output, "static")
    elif args.kind == "eigen":
        theta = _theta_of(args, model.chord_bearing)
        paths = plots.save(plots.figure_eigen(model, theta), args.output, "eigen")
    else:
        wind = None
        if args.wind:
            _, rows, stays = _replay_rows(args, args.wind)
            wind = plots.rose_wind_from_csv(rows, stays[0].name)
        paths = plots.save(plots.figure_rose(model, wind), args.output, "rose")
    for path in paths:
        print(path)
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    plots = _plots()

    model = load_model(args.model)
    summary, rows, stays = _replay_rows(args, args.bag)
    stay = stays[0].name
    data = summary.to_json()
    mine = data["stays"][stay]
    mask = rows["stay"] == stay
    stay_rows = {k: v[mask] for k, v in rows.items()}
    table = {
        "bag": data["bag"],
        "stay": stay,
        "bag duration [s]": data["duration"],
        "wind messages": data["wind_messages"],
        "first ERROR after [s]": mine["first_error_after"] if mine["first_error_after"]
        is not None else "never",
        "peak utilisation [-]": mine["peak_utilization"],
        "least margin [m/s]": mine["least_margin"],
        "final level": mine["final_level"],
    }
    table |= {f"time in {k} [s]": v for k, v in sorted(mine["seconds_in_level"].items())}
    table |= {f"rejected {k}": v for k, v in data["rejected"].items()}
    for k, loss in enumerate(data["losses"]):
        table[f"loss {k + 1}"] = loss
    figures = [("Timeline", plots.figure_timeline(stay_rows, stay, data["changes"],
                                                  start=summary.start_time)),
               ("Stability rose with the bag's wind",
                plots.figure_rose(model, plots.rose_wind_from_csv(rows, stay)))]
    provenance = {
        "model id": model.model_id,
        "cable": model.cable_name,
        "coefficient set": model.aero.name,
        "coefficient provenance": json.dumps(model.aero.provenance, indent=1)[:4000],
        "model software": model.provenance.get("software"),
        "model created": model.provenance.get("created_utc"),
        "level changes": json.dumps(data["changes"], indent=1)[:8000],
    }
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    page = out / "report.html"
    page.write_text(plots.report_html(f"Dry-galloping replay report: {stay}", table, figures,
                                      provenance), encoding="utf-8")
    print(page)
    return 0


# ---------------------------------------------------------------------------
# entry point


class _Parser(argparse.ArgumentParser):
    """argparse with the one-line error format of every other user mistake."""

    def error(self, message: str) -> None:
        self.exit(2, f"cable-gallop: error: {self.prog}: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="cable-gallop",
        description="Dry-galloping stability of stay cables: precompute models, query margins.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND",
                                parser_class=_Parser)

    p = sub.add_parser("precompute", help="build the model file of a stay")
    p.add_argument("cable", help="cable description (YAML)")
    p.add_argument("-o", "--output", required=True, help="model file to write (JSON)")
    p.add_argument("--modes", help="mode set, e.g. v1,v2,w1,w2 (default: the cable file's)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_precompute)

    p = sub.add_parser("margin", help="stability margin for one wind")
    p.add_argument("model", help="model file from `precompute`")
    p.add_argument("--speed", type=float, required=True,
                   help="reference wind speed V [m/s] (U = k_v V at the cable)")
    _add_direction_options(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_margin)

    p = sub.add_parser("sweep", help="eigenvalue real parts against wind speed")
    p.add_argument("model", help="model file from `precompute`")
    p.add_argument("--speeds", required=True, help="START:STOP:STEP reference speeds [m/s]")
    p.add_argument("--modes", help="subset of the model's modes, e.g. v1,w2")
    _add_direction_options(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("calibrate", help="solve aerodynamic coefficients from onset speeds")
    p.add_argument("cable", help="cable description (YAML); its aero reference may be absent")
    _add_direction_options(p)
    p.add_argument("--fix", action="append", metavar="NAME=VALUE",
                   help="known coefficient (cd, cl, cd_slope, cl_slope; slopes per degree)")
    p.add_argument("--solve", required=True, help="unknowns, e.g. cl,cd_slope,cl_slope")
    p.add_argument("--target", action="append", metavar="MODES=SPEED",
                   help="observed onset, e.g. v1=16.1 or v1+w2=15.7 (reference speed, m/s)")
    p.add_argument("--half-width", type=float, default=3.0,
                   help="validity half-width in yaw around the calibration angle [deg]")
    p.add_argument("--prefer", choices=sorted(ROOT_CHOICES), default="least-norm",
                   help="which root to keep when several reproduce the targets")
    p.add_argument("--name", help="name of the coefficient set")
    p.add_argument("--note", help="free text stored in the provenance")
    p.add_argument("-o", "--output", help="coefficient file to write (YAML)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_calibrate)

    p = sub.add_parser("wind", help="publish synthetic anemometer wind on ROS topics")
    p.add_argument("--mode", choices=sorted(WIND_PRESETS), default="constant")
    p.add_argument("--speed", type=float, default=10.0, help="mean speed (ramp start) [m/s]")
    p.add_argument("--speed-end", type=float, help="ramp end speed [m/s]")
    p.add_argument("--intensity", type=float, help="turbulence intensity sigma_u/mean [-]")
    p.add_argument("--integral-time", type=float, default=10.0,
                   help="turbulence integral time scale [s]")
    p.add_argument("--direction", type=float, default=45.0,
                   help="mean direction [deg], meteorological (from)")
    p.add_argument("--direction-end", type=float, help="direction at the end (veer) [deg]")
    p.add_argument("--direction-sigma", type=float, default=0.0,
                   help="direction fluctuation std [deg]")
    p.add_argument("--rate", type=float, default=20.0, help="sample rate [Hz]")
    p.add_argument("--duration", type=float, default=60.0, help="length [s]")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--speed-topic", default="/wind/speed")
    p.add_argument("--direction-topic", default="/wind/direction")
    p.add_argument("--type", choices=("Float64", "Float32"), default="Float64")
    p.add_argument("--wait", type=float, default=5.0,
                   help="wait up to this long for subscribers before publishing [s]")
    p.set_defaults(func=cmd_wind)

    p = sub.add_parser("synth-wind", help="write a synthetic wind bag (MCAP) from a recipe")
    p.add_argument("output", help="MCAP file to write")
    p.add_argument("--preset", choices=("storm", "veer", "faults"), default="storm",
                   help="recipe (see cable_gallop_ros/wind_source.py and bags/README.md)")
    p.add_argument("--seed", type=int, help="override the recipe's seed")
    p.add_argument("--duration", type=float, help="override the recipe's length [s]")
    p.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd")
    p.set_defaults(func=cmd_synth_wind)

    p = sub.add_parser("replay", help="run the monitor offline over a bag, fast")
    p.add_argument("bag", help="MCAP bag with wind speed and direction")
    p.add_argument("--params", help="node parameters YAML (default config/monitor.yaml)")
    p.add_argument("--model", help="model file (one stay; overrides the params' stays)")
    p.add_argument("--stay", help="stay name with --model (default: the model's cable)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override one node parameter, e.g. window=0.0")
    p.add_argument("--speed-topic", help="default: the topic ending in wind/speed")
    p.add_argument("--direction-topic", help="default: the topic ending in wind/direction")
    p.add_argument("--csv", help="write margins and levels per update to this CSV")
    p.add_argument("--mcap", help="write the node's output topics to this MCAP")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("play", help="publish a bag into the ROS graph with its timing")
    p.add_argument("bag")
    p.add_argument("--rate", type=float, default=1.0, help="speed factor")
    p.add_argument("--loop", action="store_true")
    p.add_argument("--start-offset", type=float, default=0.0, help="skip this much [s]")
    p.add_argument("--clock", action="store_true", help="publish /clock (use_sim_time)")
    p.add_argument("--topics", nargs="+", help="only these topics")
    p.add_argument("--remap", action="append", metavar="OLD:=NEW")
    p.set_defaults(func=cmd_play)

    p = sub.add_parser("record", help="record topics of the ROS graph to MCAP")
    p.add_argument("output")
    p.add_argument("--topics", nargs="+", required=True)
    p.add_argument("--duration", type=float, help="stop after this long [s]")
    p.add_argument("--flush-interval", type=float, default=1.0,
                   help="longest time data wait in memory [s]")
    p.set_defaults(func=cmd_record)

    p = sub.add_parser("plot", help="figures: static (Fig. 2), eigen (Fig. 3), rose")
    p.add_argument("kind", choices=("static", "eigen", "rose"))
    p.add_argument("model", help="model file from `precompute`")
    p.add_argument("-o", "--output", required=True, help="folder for the PNG and SVG files")
    _add_direction_options(p)
    p.add_argument("--wind", help="rose: overlay the wind samples of this bag, by level")
    p.add_argument("--params", help="rose --wind: node parameters YAML")
    p.set_defaults(func=cmd_plot, stay=None, set=None, speed_topic=None, direction_topic=None)

    p = sub.add_parser("report", help="self-contained HTML report of a bag's replay")
    p.add_argument("bag")
    p.add_argument("--model", required=True, help="model file from `precompute`")
    p.add_argument("--stay", help="stay name (default: the model's cable)")
    p.add_argument("--params", help="node parameters YAML (default config/monitor.yaml)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE")
    p.add_argument("--speed-topic")
    p.add_argument("--direction-topic")
    p.add_argument("-o", "--output", required=True, help="folder for report.html")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("demo", help="play the storm bag into the monitor node on the "
                       "paper's stay and echo its margins")
    p.add_argument("-o", "--output", default="out/seed_2c.model.json",
                   help="where to write the model file")
    p.add_argument("--bag", help="wind bag to play (default: the bundled bags/storm.mcap)")
    p.add_argument("--rate", type=float, default=10.0, help="playback speed factor")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=cmd_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = argv
    try:
        return args.func(args)
    except (UserError, *USER_ERRORS) as exc:
        print(f"cable-gallop: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cable-gallop: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader (e.g. `head`) went away: stop quietly, as shell tools do.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    sys.exit(main())
