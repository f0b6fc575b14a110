"""Commands that need rclpy: wind, demo, play, record (argument parsing and printing).

rclpy is imported only when one of them runs, so the rest of the command line
works without ROS.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from datetime import datetime, timezone
from pathlib import Path

from ..bag.reading import check_bag, summary_topics
from ..config import load_cable
from ..files import check_output_files, printable
from ..model_file import save_model
from ..package_data import package_file
from ..precompute import build_model
from ..ros_process import ros_process
from ..ros_tools import DEFAULT_CLOCK_RATE
from ..wind_source import WindRecipe
from .common import CommandLineError, emit_json, finite_number

WIND_PRESETS = {"constant": 0.0, "ramp": 0.0, "turbulent": 0.1}


def _stderr(line: str) -> None:
    print(printable(line), file=sys.stderr)  # topic names from a bag: escaped


def _recipe_from_args(args: argparse.Namespace) -> WindRecipe:
    intensity = args.intensity if args.intensity is not None else WIND_PRESETS[args.mode]
    if args.mode == "ramp" and args.speed_end is None:
        raise CommandLineError("--mode ramp needs --speed-end")
    speed_end = args.speed_end if args.mode == "ramp" else args.speed
    try:
        return WindRecipe(
            duration=args.duration, rate=args.rate, speed_start=args.speed, speed_end=speed_end,
            turbulence_intensity=intensity, integral_time=args.integral_time,
            direction_start=args.direction,
            direction_end=args.direction if args.direction_end is None else args.direction_end,
            direction_sigma_deg=args.direction_sigma, seed=args.seed)
    except ValueError as exc:
        raise CommandLineError(f"wind: {exc}") from None


def _stopped_by(stop) -> None:
    if stop.signal_name:
        _stderr(f"stopped by {stop.signal_name}")


def cmd_wind(args: argparse.Namespace) -> int:
    recipe = _recipe_from_args(args)
    import rclpy

    from ..ros_tools import publish_wind

    with ros_process([]) as stop:
        node = rclpy.create_node("cable_gallop_wind")
        try:
            _stderr(f"publishing {recipe.count} samples at {recipe.rate:g} Hz on "
                    f"{args.speed_topic} and {args.direction_topic}")
            sent = publish_wind(node, recipe, args.speed_topic, args.direction_topic,
                                args.type, wait=stop.wait, should_stop=stop,
                                wait_for_subscribers=args.wait)
        finally:
            node.destroy_node()
    _stopped_by(stop)
    _stderr(f"published {sent} speed and direction samples")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    from ..ros_tools import run_demo

    rate = finite_number(args.rate, "--rate", low=1e-3, high=1000.0)
    if not args.dashboard and (args.bind or args.token):
        raise CommandLineError("--bind and --token need --dashboard")
    bind = args.bind or "127.0.0.1:8080"
    if args.dashboard:
        from ..dashboard.app import require_aiohttp
        from ..dashboard.server import check_exposure, parse_bind

        check_exposure(parse_bind(bind)[0], args.token)  # refused before anything starts
        require_aiohttp()
    bag = Path(args.bag) if args.bag else package_file("bags/storm.mcap")
    summary_topics(bag)  # refuses a missing or broken bag before anything starts
    config = load_cable(package_file("config/cables/seed_2c.yaml"))
    model = build_model(config)
    model_path = Path(args.output).resolve()
    save_model(model, model_path)
    say = None if args.json or args.quiet else print
    if say:
        say(f"# model of {config.name} written to {model_path}; starting the node")
    # The private graph is chosen before rclpy starts (run_demo sets it up).
    from ..ros_tools import use_private_ros_graph

    env = use_private_ros_graph(os.environ.get("ROS_DOMAIN_ID"))
    with ros_process([]) as stop:
        dashboard = None
        try:
            if args.dashboard:
                from ..dashboard.app import start_dashboard

                # On the demo's private graph, following the bag's /clock as the node does.
                dashboard = start_dashboard(bind=bind, token=args.token, use_sim_time=True)
                _stderr(f"dashboard: {dashboard.url}")
                sys.stderr.flush()
            summary = run_demo(model_path, bag, rate, echo=say,
                               domain_id=env["ROS_DOMAIN_ID"], should_stop=stop)
            summary["model_id"] = model.model_id
            _print_demo_summary(summary, args.json, config.name, model.model_id)
            if dashboard is not None and not stop():
                _stderr(f"the bag has ended; the dashboard stays at {dashboard.url} "
                        "until Ctrl-C")
                sys.stderr.flush()
                while not stop.wait(0.5):
                    pass
        finally:
            if dashboard is not None:
                dashboard.stop()
    _stopped_by(stop)
    return 0


def _print_demo_summary(summary: dict, as_json: bool, stay: str, model_id: str) -> None:
    if as_json:
        emit_json(summary)
        sys.stdout.flush()
        return

    def number(value: float, digits: int = 3) -> str:
        return "n/a" if math.isnan(value) else f"{value:.{digits}f}"

    print(f"# summary ({stay}, model {model_id})")
    print(f"#   margin messages received: {summary['margin_messages']} "
          f"(bag messages played: {summary['messages_played']})")
    print(f"#   least margin over the direction spread: {number(summary['least_margin'])} "
          f"m/s; at the mean direction: {number(summary['least_margin_mean_direction'])} m/s; "
          f"peak utilisation {number(summary['peak_utilization'])}")
    for change in summary["level_changes"]:
        print(f"#   level change: {change}")
    if summary["first_error_time"] is not None:
        when = datetime.fromtimestamp(summary["first_error_time"], timezone.utc)
        print(f"#   first ERROR at {when:%Y-%m-%d %H:%M:%S} UTC (bag clock)")
    print(f"#   final levels: {summary['final_levels']}")
    sys.stdout.flush()


def cmd_play(args: argparse.Namespace) -> int:
    from ..ros_tools import play_bag

    check_bag(args.bag)  # a bag that is not there: one line, before ROS starts
    remap = {}
    for item in args.remap or []:
        old, sep, new = item.partition(":=")
        if not sep:
            raise CommandLineError(f"--remap expects OLD:=NEW, got {item!r}")
        remap[old] = new
    with ros_process([]) as stop:
        _stderr(f"playing {args.bag} at {args.rate:g}x")
        result = play_bag(args.bag, rate=args.rate, loop=args.loop,
                          start_offset=args.start_offset, clock_rate=args.clock,
                          topics=set(args.topics) if args.topics else None, remap=remap,
                          should_stop=stop, echo=_stderr,
                          clock_topics=frozenset(args.clock_topics),
                          clock_all_topics=args.clock_topics_all)
    _stopped_by(stop)
    _stderr(f"published {result['published']} messages ({result['loops']} pass(es))")
    for loss in result["losses"]:
        _stderr(f"loss: {loss}")
    return 0


def _record_target(args: argparse.Namespace) -> tuple[str, bool]:
    """(path, is a rosbag2 folder) of ``record``'s output, checked before ROS starts."""
    if args.output and args.folder:
        raise CommandLineError("give the output once: OUT.mcap, a folder name, or -o DIR")
    name = args.folder or args.output
    if name is None:  # as ros2 bag record: a folder named after the local start time
        name = datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S")
    folder = args.folder is not None or not name.endswith(".mcap")
    if not folder:
        check_output_files({"output": name})
        if os.path.isfile(name):  # checked again, atomically, when the file is made
            raise CommandLineError(f"{printable(name)} exists already: a recording never "
                                   "replaces a file (give a new one)")
        split = args.max_bag_size or args.max_bag_duration
        if split or args.compression_mode != "none" or args.compression_format:
            raise CommandLineError("--max-bag-size, --max-bag-duration and compression "
                                   "write a rosbag2 folder: give -o DIR (or a name without "
                                   ".mcap)")
        return name, False
    path = Path(name)
    if not path.name or path.name in (".", ".."):
        raise CommandLineError(f"{printable(name)} is not a name for a new bag folder")
    if os.path.lexists(path):  # checked again, atomically, when the folder is made
        raise CommandLineError(f"output folder {printable(name)} exists already: a "
                               "recording never replaces one (give a new name)")
    if not path.parent.is_dir():
        raise CommandLineError(f"the folder {printable(str(path.parent))} of "
                               f"{printable(name)} does not exist")
    return name, True


def cmd_record(args: argparse.Namespace) -> int:
    from ..bag.qos_overrides import load_qos_overrides
    from ..bag.rosbag2 import check_compression, check_split_options
    from ..recorder import record_topics

    target, is_folder = _record_target(args)
    folder = None
    if is_folder:
        check_split_options(args.max_bag_size, args.max_bag_duration)
        check_compression(args.compression_mode, args.compression_format or "")
        folder = {"max_bag_size": args.max_bag_size,
                  "max_bag_duration": args.max_bag_duration,
                  "compression_mode": args.compression_mode,
                  "compression_format": args.compression_format or ""}
    overrides = (load_qos_overrides(args.qos_profile_overrides_path)
                 if args.qos_profile_overrides_path else None)

    with ros_process([]) as stop:
        result = record_topics(target, args.topics, duration=args.duration,
                               flush_interval=args.flush_interval,
                               use_sim_time=args.use_sim_time, should_stop=stop,
                               echo=_stderr, all_topics=args.all, folder=folder,
                               qos_overrides=overrides)
    _stopped_by(stop)
    for topic, count in result["counts"].items():
        _stderr(f"{topic}: {count} messages")
    if result["dropped_before_clock"]:
        _stderr(f"{result['dropped_before_clock']} messages received before the first /clock "
                "were not recorded")
    if is_folder and result["files"]:
        _stderr(f"wrote rosbag2 folder {target}: metadata.yaml and "
                f"{', '.join(p.name for p in result['files'])}")
    return 0


def add_parsers(sub) -> None:
    """Register the ROS commands on the subparsers ``sub``."""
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

    p = sub.add_parser("play", help="publish a bag into the ROS graph with its timing")
    p.add_argument("bag", help="MCAP file or rosbag2 folder")
    p.add_argument("--rate", type=float, default=1.0, help="speed factor")
    p.add_argument("--loop", action="store_true")
    p.add_argument("--start-offset", type=float, default=0.0, help="skip this much [s]")
    p.add_argument("--clock", type=float, nargs="?", const=DEFAULT_CLOCK_RATE, metavar="HZ",
                   help="publish /clock for use_sim_time from a steady timer, HZ times a "
                   f"second of wall time (default {DEFAULT_CLOCK_RATE:g}), best effort as "
                   "ros2 bag play")
    p.add_argument("--clock-topics", nargs="+", default=(), metavar="TOPIC",
                   help="also publish /clock with the recorded time of each message of these "
                   "(recorded) topics, just before it")
    p.add_argument("--clock-topics-all", action="store_true",
                   help="also publish /clock with the recorded time of every message")
    p.add_argument("--topics", nargs="+", help="only these topics")
    p.add_argument("--remap", action="append", metavar="OLD:=NEW")
    p.set_defaults(func=cmd_play)

    p = sub.add_parser(
        "record", help="record topics of the ROS graph to an MCAP file or a rosbag2 folder",
        description="Record topics of the ROS graph as ros2 bag record -s mcap does: to one "
        "MCAP file (OUT.mcap) or to a rosbag2 folder (-o DIR, or a name without .mcap): "
        "metadata.yaml and DIR_0.mcap, DIR_1.mcap, ... (doc/bags.md).")
    p.add_argument("output", nargs="?",
                   help="OUT.mcap: one MCAP file; a name without .mcap: a rosbag2 folder "
                   "(default with neither this nor -o: a folder rosbag2_<date>-<time>)")
    p.add_argument("-o", "--output", dest="folder", metavar="DIR",
                   help="the rosbag2 folder to create (metadata.yaml and DIR_<n>.mcap)")
    chosen = p.add_mutually_exclusive_group(required=True)
    chosen.add_argument("--topics", nargs="+", metavar="TOPIC",
                        help="topics to record, with their types as the graph advertises "
                        "them (e.g. /bridge/wind/speed /bridge/seed_2c/margin)")
    chosen.add_argument("-a", "--all", action="store_true",
                        help="record every topic with a publisher (hidden topics left out), "
                        "also those that appear while recording")
    p.add_argument("--duration", type=float, help="stop after this long [s]")
    p.add_argument("--flush-interval", type=float, default=1.0,
                   help="longest time data wait in memory [s]")
    p.add_argument("--use-sim-time", action="store_true",
                   help="stamp with /clock time; nothing is stamped before the first /clock")
    p.add_argument("-b", "--max-bag-size", type=int, default=0, metavar="BYTES",
                   help="folder: start a new file once one reaches this size [bytes] "
                   "(0: never; at least 1024)")
    p.add_argument("-d", "--max-bag-duration", type=float, default=0.0, metavar="S",
                   help="folder: start a new file when a message comes more than this after "
                   "the file's first [s] (0: never)")
    p.add_argument("--compression-mode", choices=("none", "file", "message"), default="none",
                   help="folder: file compresses each file to DIR_<n>.mcap.zstd once closed; "
                   "message is refused, as rosbag2's mcap storage refuses it (the MCAP "
                   "chunks are zstd-compressed anyway)")
    p.add_argument("--compression-format", choices=("zstd",),
                   help="with --compression-mode file")
    p.add_argument("--qos-profile-overrides-path", metavar="YAML",
                   help="subscription QoS per topic, as ros2 bag record takes it "
                   "(doc/bags.md)")
    p.set_defaults(func=cmd_record)

    p = sub.add_parser("demo", help="play the storm bag into the monitor node on the "
                       "paper's stay and echo its margins")
    p.add_argument("-o", "--output", default="out/seed_2c.model.json",
                   help="where to write the model file")
    p.add_argument("--bag", help="wind bag to play (default: the bundled bags/storm.mcap)")
    p.add_argument("--rate", type=float, default=10.0, help="playback speed factor")
    output = p.add_mutually_exclusive_group()
    output.add_argument("--quiet", action="store_true", help="print the summary alone")
    output.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--dashboard", action="store_true",
                   help="also serve the live web page of the node (its URL on stderr); it "
                   "stays up after the bag until Ctrl-C")
    p.add_argument("--bind", help="HOST:PORT of the page (default 127.0.0.1:8080; any "
                   "other address needs --token)")
    p.add_argument("--token", help="required on every request of the page (?token=...)")
    p.set_defaults(func=cmd_demo)
