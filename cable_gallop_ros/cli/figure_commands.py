"""Figure commands: plot, report (argument parsing and printing; figures need matplotlib)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from ..files import check_output_files, check_outputs, write_text_file
from ..mechanics.angles import angle_from_degrees
from ..model_file import load_model
from ..replay.engines import replay_columns
from ..replay.setup import ReplayOptions
from .bag_commands import (
    add_archive_options,
    add_replay_options,
    check_missing,
    compare_setup_from_args,
    replay_inputs,
    run_archive,
    setup_from_args,
)
from .common import CommandLineError, add_direction_options, progress_printer, theta_of


def figure_module():
    """The figures module (it needs matplotlib: a one-line error without it)."""
    try:
        from .. import plots
    except ImportError as exc:
        raise CommandLineError(f"the figures need matplotlib ({exc}); install it with "
                               "pip install 'cable_gallop_ros[plot]'") from None
    return plots


def cmd_plot(args: argparse.Namespace) -> int:
    figures = {"-o": Path(args.output) / f"{args.kind}.png",
               "-o ": Path(args.output) / f"{args.kind}.svg"}
    check_outputs(figures, [args.model, *([args.wind] if args.wind else []),
                            *([args.params] if args.params else []), *(args.compare or [])])
    if args.compare and args.kind != "rose":
        raise CommandLineError("--compare is for the rose")
    if args.compare and args.wind:
        raise CommandLineError("--compare and --wind are two different roses: give one")
    check_output_files(figures, folders_made=True)
    plots = figure_module()
    model = load_model(args.model)
    try:
        paths = _plot(plots, args, model)
    except OSError as exc:  # a full disk, a folder that cannot be made
        raise CommandLineError(f"-o {args.output}: cannot write the figures: "
                               f"{exc.strerror or type(exc).__name__}") from None
    for path in paths:
        print(path)
    return 0


def _plot(plots, args: argparse.Namespace, model) -> list[Path]:
    """The figure of ``args.kind`` written into ``args.output``; returns the paths."""
    if args.kind == "static":
        paths = plots.save(plots.figure_static(model), args.output, "static")
    elif args.kind == "eigen":
        theta = theta_of(args, model.chord_bearing)
        paths = plots.save(plots.figure_eigen(model, theta), args.output, "eigen")
    elif args.kind == "postcritical":
        paths = plots.save(plots.figure_postcritical(postcritical_panels(args, model)),
                           args.output, "postcritical")
    elif args.compare:
        models = [model] + [load_model(path) for path in args.compare]
        paths = plots.save(plots.figure_rose_comparison(models), args.output, "rose")
    else:
        wind = None
        if args.wind:
            setup = setup_from_args(args)
            _, rows = replay_columns(args.wind, setup, ReplayOptions(
                speed_topic=args.speed_topic, direction_topic=args.direction_topic),
                progress_printer("replay"))
            wind = plots.rose_wind_from_csv(rows, setup.stays[0].name)
        paths = plots.save(plots.figure_rose(model, wind), args.output, "rose")
    return paths


def postcritical_panels(args: argparse.Namespace, model) -> list[dict]:
    """The ``postcritical`` JSON (no time integration) at each of --thetas [deg]."""
    from .postcritical_commands import branches_at, checked_speeds, result_json

    if not args.thetas:
        raise CommandLineError("plot postcritical needs --thetas DEG,DEG,...")
    try:
        thetas = [float(x) for x in args.thetas.split(",") if x.strip()]
    except ValueError:
        raise CommandLineError(f"--thetas must be comma-separated angles in deg, got "
                               f"{args.thetas!r}") from None
    if not 1 <= len(thetas) <= 4:
        raise CommandLineError("--thetas takes one to four angles")
    speeds = checked_speeds(args.speeds or "")
    panels = []
    for deg in thetas:
        theta = angle_from_degrees(deg, "--thetas")
        started = time.perf_counter()
        _, _, result = branches_at(model, theta, speeds)
        panels.append(result_json(model, theta, speeds, result, [],
                                  time.perf_counter() - started, "rederived", "exact"))
    return panels


def cmd_report(args: argparse.Namespace) -> int:
    out = Path(args.output)
    page = out / "report.html"
    check_outputs({"-o": page}, replay_inputs(args))
    check_output_files({"-o": page}, folders_made=True)
    plots = figure_module()
    model = load_model(args.model)
    setup = setup_from_args(args)
    stay = setup.stays[0].name
    archive = run_archive(args, setup, "archive")
    other = compare_setup_from_args(args)
    archive_b = None
    if len(archive.bags) == 1 and other is None:
        bag = archive.bags[0]["bag"]
        summary, rows = replay_columns(bag, setup, ReplayOptions(
            speed_topic=args.speed_topic, direction_topic=args.direction_topic),
            progress_printer("replay"))
        vibration, design_speed = _report_vibration(bag, model, args.params, summary, stay)
        extra = []
        if vibration is not None and design_speed > 0.0:
            from ..damper_plots import figure_reserve_timeline

            extra.append(("Measured structural damping against the demand",
                          figure_reserve_timeline(vibration, design_speed)))
        text = plots.replay_report_html(model, summary, rows, stay, archive, vibration,
                                        extra)
    else:
        archive_b = None if other is None else run_archive(args, other, "archive B")
        text = plots.archive_report_html(model, archive, stay, archive_b)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CommandLineError(f"-o {out}: cannot make the folder: {exc.strerror}") from None
    write_text_file(page, text, "report")
    print(page)
    check_missing(args, *(s for s in (archive, archive_b) if s is not None))
    return 0


def _report_vibration(bag, model, params_path: str | None, summary, stay: str):
    """The report's identification of the stay's accelerometer and the design speed of its
    damping demand: the accelerometer that ``--params`` gives the stay of that name (its
    position, axis map and design speed; the topic chosen by the stay's name), else the
    bag's Imu topic with its recipe's geometry
    (:func:`vibration_analysis.report_identification`)."""
    # scipy.signal and the identification cost ~0.9 s to import: only for a report
    from ..parameters import load_parameters_file
    from ..precompute import config_from_model
    from ..sensors.accelerometer import ACCELEROMETER
    from ..vibration_analysis import (
        REPORT_STEP,
        REPORT_WINDOW,
        identify_bag,
        report_identification,
    )

    values = {} if params_path is None else load_parameters_file(params_path).stays.get(stay,
                                                                                       {})
    configured = ACCELEROMETER.values(values)
    if not configured.get("topic"):
        return report_identification(bag, model, summary.ignored_topics, stay), 0.0
    axes = tuple(item.strip() for item in configured["axis_map"].split(","))
    return identify_bag(bag, config_from_model(model), stay=stay,
                        position=configured["position"], axis_map=axes,
                        longest_window=REPORT_WINDOW, step=REPORT_STEP,
                        design_speed=configured["design_speed"]), configured["design_speed"]


def add_parsers(sub) -> None:
    """Register the figure commands on the subparsers ``sub``."""
    p = sub.add_parser("plot", help="figures: static (Fig. 2), eigen (Fig. 3), rose, "
                       "postcritical (limit-cycle amplitude against V)")
    p.add_argument("kind", choices=("static", "eigen", "rose", "postcritical"))
    p.add_argument("model", help="model file from `precompute`")
    p.add_argument("-o", "--output", required=True, help="folder for the PNG and SVG files")
    add_direction_options(p)
    p.add_argument("--wind", help="rose: overlay the wind samples of this bag, by level")
    p.add_argument("--params", help="rose --wind: node parameters YAML")
    p.add_argument("--thetas", help="postcritical: the paper's wind angles theta [deg], "
                   "comma-separated, one panel each")
    p.add_argument("--speeds", help="postcritical: START:STOP:STEP reference speeds [m/s]")
    p.add_argument("--compare", action="append", metavar="MODEL",
                   help="rose: draw the V_cr of this model too (repeat), e.g. the same stay "
                   "precomputed with another --wind-model")
    p.set_defaults(func=cmd_plot, stay=None, set=None, speed_topic=None, direction_topic=None)

    p = sub.add_parser("report", help="self-contained HTML report of a replay: one bag's "
                       "timeline (and its accelerometer's vibration, if it has one), or an "
                       "archive's statistics")
    p.add_argument("bag", nargs="+", help="MCAP files or rosbag2 folders, folders of them")
    add_replay_options(p, model_required=True)
    add_archive_options(p)
    p.add_argument("--compare", metavar="PARAMS_B",
                   help="also report the archive with these node parameters, side by side")
    p.add_argument("--compare-set", action="append", metavar="NAME=VALUE",
                   help="configuration B: override one parameter")
    p.add_argument("-o", "--output", required=True, help="folder for report.html")
    p.set_defaults(func=cmd_report)
