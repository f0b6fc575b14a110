"""Vibration commands: synth-vibration, identify (argument parsing and printing only; the
logic is in :mod:`cable_gallop_ros.vibration_bags` and
:mod:`cable_gallop_ros.vibration_analysis`, over :mod:`cable_gallop_ros.vibration`)."""

from __future__ import annotations

import argparse
import math
import shlex
import sys
import time
from pathlib import Path

from ..archive import MAX_JOBS, archive_bags
from ..bag.reading import bag_files, is_rosbag2_folder
from ..config import load_cable
from ..damping_demand import damping_reserve, demand_at
from ..files import check_output_files, check_outputs, require_memory
from ..identify_archive import archive_identify_text, identify_archive
from ..mechanics.angles import theta_from_direction
from ..mechanics.damper import modal_damping_ratios
from ..model_file import load_model
from ..package_data import resolve_path
from ..precompute import config_from_model, require_uniform_wind
from ..vibration_analysis import identify_bag, retune, summary_text
from ..vibration_bags import (
    READ_ENGINES,
    VIBRATION_PRESETS,
    preset_recipe,
    write_vibration_bag,
)
from .bag_commands import positive_int
from .common import (
    CommandLineError,
    archive_progress_printer,
    emit_json,
    finite_number,
    progress_printer,
)
from .figure_commands import figure_module

#: identify's exit status when it analysed no window (0: results, 1: a bug, 2: a user
#: error): the output still says why, with `level` null.
NOTHING_ANALYSED = 3


def cmd_synth_vibration(args: argparse.Namespace) -> int:
    recipe = preset_recipe(args.preset, args.seed, args.duration)
    # A lower bound, before anything is simulated: three axes of float64 in the few
    # arrays each sample passes through, and the wind's samples as synth-wind counts them.
    duration = recipe.wind.duration
    require_memory(duration * (recipe.sensor.rate * 3 * 8 * 8 + recipe.wind.rate * 300),
                   f"a vibration record of {duration:g} s", at_least=True)
    started = time.perf_counter()
    result = write_vibration_bag(args.output, recipe,
                                 command=shlex.join(["cable-gallop", *args.argv]))
    print(f"wrote {len(result.sample_times)} accelerometer samples ({args.preset}, "
          f"{recipe.wind.duration:g} s) to {args.output} in "
          f"{time.perf_counter() - started:.1f} s", file=sys.stderr)
    return 0


def design_of(args: argparse.Namespace):
    """The stay as designed: --cable, --model, or None (the bag's recipe decides)."""
    if args.cable and args.model:
        raise CommandLineError("give either --cable or --model, not both")
    if args.cable:
        return load_cable(resolve_path(args.cable))
    if args.model:
        return config_from_model(load_model(args.model))
    return None


def axis_map_of(text: str | None) -> tuple[str, ...] | None:
    """--axis-map +a1,+a2,+a3 as a tuple (checked by the analysis)."""
    if text is None:
        return None
    items = tuple(part.strip() for part in text.split(","))
    if len(items) != 3:
        raise CommandLineError(f"--axis-map needs three entries (sensor x, y, z), got {text!r}")
    return items


def identify_options(args: argparse.Namespace) -> dict:
    """identify_bag's keyword arguments from identify's options (one bag or many)."""
    return {"stay": args.stay, "position": args.position,
            "axis_map": axis_map_of(args.axis_map), "window": args.window,
            "step": args.step, "output_rate": args.output_rate,
            "speed_topic": args.speed_topic, "direction_topic": args.direction_topic,
            "load_cell_topic": args.load_cell_topic,
            "load_cell_anchorage": args.load_cell_anchorage, "engine": args.engine}


#: identify's figures (--figures): the last only with --design-speed.
FIGURES = ("vibration_damping", "vibration_timeline", "vibration_reserve")


def cmd_identify(args: argparse.Namespace) -> int:
    bags = archive_bags(args.bag)
    if len(bags) != 1 or Path(args.bag[0]).is_dir() and not is_rosbag2_folder(args.bag[0]):
        return _identify_many(args, bags)
    if args.jobs != 1 or args.scheduler:
        raise CommandLineError("--jobs and --scheduler spread many bags; one bag is "
                               "identified in this process")
    args.bag = bags[0]
    inputs = [*bag_files(args.bag), *(resolve_path(p) for p in (args.cable, args.model) if p)]
    outputs = {"--retuned-cable": args.retuned_cable}
    if args.figures:
        outputs.update({f"--figures {stem}": Path(args.figures) / f"{stem}.{suffix}"
                        for stem in FIGURES[:2 if args.design_speed is None else 3]
                        for suffix in ("png", "svg")})
    if args.design_speed is not None:
        finite_number(args.design_speed, "--design-speed", 0.1, 200.0)
    check_outputs(outputs, inputs)
    check_output_files(outputs, folders_made=True)
    design = design_of(args)
    if args.design_speed is not None and design is not None:
        require_uniform_wind(design.wind, "identify --design-speed (the damping demand)")
    result = identify_bag(args.bag, design, **identify_options(args),
                          progress=progress_printer("identify"),
                          # every window's demand (~50 ms each) only for the reserve figure
                          design_speed=(args.design_speed or 0.0) if args.figures else 0.0)
    if args.retuned_cable:
        retune(result, args.retuned_cable)
    if args.figures:
        plots = figure_module()
        figures = [plots.figure_vibration_damping(result),
                   plots.figure_vibration_timeline(result)]
        if args.design_speed is not None:
            from ..damper_plots import figure_reserve_timeline

            figures.append(figure_reserve_timeline(result, args.design_speed))
        for stem, figure in zip(FIGURES, figures):
            try:
                paths = plots.save(figure, args.figures, stem)
            except OSError as exc:
                raise CommandLineError(f"--figures {args.figures}: cannot write the figures: "
                                       f"{exc.strerror or type(exc).__name__}") from None
            for path in paths:
                print(path, file=sys.stderr)
    against = None if args.design_speed is None else _against_demand(result, args.design_speed)
    if args.json:
        out = result.to_json()
        if against is not None:
            out.update(against)
        emit_json(out)
    else:
        print(summary_text(result))
        if against is not None:
            print(_against_text(against))
    return 0 if result.results else NOTHING_ANALYSED  # the reason says why


def _identify_many(args: argparse.Namespace, bags) -> int:
    """identify over an archive: each bag alone, in parallel, merged (identify_archive)."""
    for option, given in (("--retuned-cable", args.retuned_cable), ("--figures", args.figures),
                          ("--design-speed", args.design_speed is not None)):
        if given:
            raise CommandLineError(f"{option} takes one bag; {len(bags)} were given")
    check_outputs({}, [*(f for bag in bags for f in bag_files(bag)),
                       *(resolve_path(p) for p in (args.cable, args.model) if p)])
    merged = identify_archive(bags, design_of(args), identify_options(args), args.jobs,
                              args.scheduler,
                              archive_progress_printer("identify"))
    if args.json:
        emit_json(merged)
    else:
        print(archive_identify_text(merged))
    analysed = any(one.get("windows") for one in merged["bags"])
    return 0 if analysed else NOTHING_ANALYSED


def _against_demand(result, design_speed: float) -> dict:
    """``damping_demand`` at the record's mean wind direction for V_design and
    ``damping_reserve`` (measured structural damping minus it), for the JSON."""
    stay = result.stay
    config = stay.config
    flags = result.damping_flag
    measured = {k: math.nan if flags.get(k) else v for k, v in result.damping_ratio.items()}
    demand = None
    if math.isfinite(result.mean_direction_deg):
        theta = float(theta_from_direction(math.radians(result.mean_direction_deg),
                                           config.chord_bearing))
        found = demand_at(stay.galerkin, config.aero_sets, config.cable.chord_inclination,
                          config.speed_factor, theta, design_speed,
                          diameter=config.cable.diameter,
                          kinematic_viscosity=config.kinematic_viscosity)
        demand = found.required if found.assessed else None
    if demand is None:
        return {"design_speed": design_speed, "damping_demand": None,
                "damping_reserve": None}
    reserve = damping_reserve(measured, result.damping_sigma, result.model_damping_ratio,
                              modal_damping_ratios(stay.galerkin), demand)
    return {"design_speed": design_speed, "damping_demand": demand,
            "damping_reserve": reserve}


def _against_text(against: dict) -> str:
    if against["damping_demand"] is None:
        return (f"  damping demand for V_design = {against['design_speed']:g} m/s: not "
                "assessed (no wind direction, or no coefficient set there)")
    reserve = against["damping_reserve"]
    lines = [f"  damping demand for V_design = {against['design_speed']:g} m/s at the mean "
             f"wind direction: level {reserve['level']}"
             + (f" ({reserve['message']})" if reserve["message"] else "")]
    for label, need in against["damping_demand"].items():
        m = reserve["by_mode"][label]
        if m["structural"] is None:
            lines.append(f"    {label}: demand {100 * need:.3f} %, not measured")
        else:
            lines.append(f"    {label}: structural {100 * m['structural']:.3f} +/- "
                         f"{100 * m['sigma']:.3f} %, demand {100 * need:.3f} %, reserve "
                         f"{100 * m['reserve']:+.3f} % (upper {100 * m['upper']:+.3f} %)")
    return "\n".join(lines)


def add_parsers(sub) -> None:
    """Register the vibration commands on the subparsers ``sub``."""
    p = sub.add_parser("synth-vibration", help="simulate a stay's vibration under wind and "
                       "write an accelerometer + wind bag (MCAP) from a recipe")
    p.add_argument("output", help="MCAP file to write")
    p.add_argument("--preset", choices=sorted(VIBRATION_PRESETS), required=True,
                   help="recipe (see cable_gallop_ros/vibration_bags.py, bags/README.md)")
    p.add_argument("--seed", type=int, help="override the recipe's seed")
    p.add_argument("--duration", type=float, help="override the record length [s]")
    p.set_defaults(func=cmd_synth_vibration)

    p = sub.add_parser("identify", help="frequencies, damping, tension and levels of a stay "
                       "from an accelerometer bag, checked against the model")
    p.add_argument("bag", nargs="+",
                   help="MCAP file or rosbag2 folder with a sensor_msgs/msg/Imu topic; "
                   "several, or folders of them: each identified alone and merged")
    p.add_argument("--stay", help="stay name: its Imu topic /<stay>/accel (default: the only one)")
    p.add_argument("--cable", help="the stay's design, a cable YAML (or package:// URL)")
    p.add_argument("--model", help="the stay's design, a model file from `precompute`")
    p.add_argument("--position", type=float, help="accelerometer position s/l (default: the "
                   "bag's recipe)")
    p.add_argument("--axis-map", help="local direction of the sensor's x,y,z axes, e.g. "
                   "+a1,+a2,+a3 (default: the bag's recipe)")
    p.add_argument("--window", type=float, help="analysis window [s] (default 10800, or the "
                   "whole record if shorter)")
    p.add_argument("--step", type=float, help="time between windows [s] (default: the window)")
    p.add_argument("--output-rate", type=float, default=2.0,
                   help="rate the samples are decimated to [Hz] (default 2)")
    p.add_argument("--speed-topic", help="default: the topic ending in wind/speed")
    p.add_argument("--direction-topic", help="default: the topic ending in wind/direction")
    p.add_argument("--load-cell-topic", help="the load cell's geometry_msgs/msg/WrenchStamped "
                   "topic, compared with the vibration tension (default: /<stay>/force or the "
                   "bag's only one)")
    p.add_argument("--load-cell-anchorage", choices=("lower", "upper"), help="the anchorage "
                   "the load cell reads (default: the bag's recipe, else lower)")
    p.add_argument("--retuned-cable", metavar="OUT.yaml", help="write the cable file of the "
                   "stay as measured (its tension) and report the V_cr shift")
    p.add_argument("--figures", metavar="DIR", help="write vibration_damping and "
                   "vibration_timeline (PNG, SVG) into DIR (needs matplotlib)")
    p.add_argument("--design-speed", type=float, metavar="V",
                   help="also the damping demand for V_design [m/s] at the record's mean "
                   "wind direction and the measured structural damping's reserve over it")
    p.add_argument("--engine", choices=READ_ENGINES, default="auto",
                   help="the bag's reader: stream (message by message), vector (the "
                   "accelerometers as arrays from whole chunks) or auto (vector); the same "
                   "results")
    p.add_argument("--jobs", type=positive_int, default=1,
                   help=f"bags identified in parallel locally (at most the number of bags and "
                   f"{MAX_JOBS})")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="identify the bags on this Dask distributed scheduler (e.g. "
                   "tcp://host:8786)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_identify)
