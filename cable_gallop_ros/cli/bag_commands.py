"""Bag commands without ROS: synth-wind, replay, recover (argument parsing and printing)."""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys

from ..bag import bag_files, recover_bag
from ..files import check_outputs
from ..replay import dumps, replay_bag, replay_setup, summary_text
from ..wind_source import BAG_PRESETS, write_recipe_bag
from .common import progress_printer


def cmd_synth_wind(args: argparse.Namespace) -> int:
    recipe = BAG_PRESETS[args.preset]
    if args.seed is not None:
        recipe = dataclasses.replace(recipe, wind=dataclasses.replace(recipe.wind,
                                                                      seed=args.seed))
    if args.duration is not None:
        wind = dataclasses.replace(recipe.wind, duration=args.duration,
                                   ramp_duration=recipe.wind.ramp_duration or
                                   recipe.wind.duration)
        recipe = dataclasses.replace(recipe, wind=wind)
    count = write_recipe_bag(recipe, args.output, args.compression, {
        "preset": args.preset, "command": shlex.join(["cable-gallop", *args.argv])})
    print(f"wrote {count} messages ({args.preset}, {recipe.wind.duration:g} s) to "
          f"{args.output}", file=sys.stderr)
    return 0


def setup_from_args(args: argparse.Namespace):
    """The replay setup of --params, --set, --model and --stay."""
    return replay_setup(args.params, args.set or [], args.model, args.stay)


def cmd_replay(args: argparse.Namespace) -> int:
    check_outputs({"--csv": args.csv, "--mcap": args.mcap},
                  [*bag_files(args.bag), *([args.params] if args.params else []),
                   *([args.model] if args.model else [])])
    setup = setup_from_args(args)
    summary = replay_bag(args.bag, setup.stays, setup.settings, args.speed_topic,
                         args.direction_topic, csv_path=args.csv, mcap_path=args.mcap,
                         progress=progress_printer("replay"), naming=setup.naming,
                         params=setup.parameters)
    print(dumps(summary) if args.json else summary_text(summary))
    return 0


def cmd_recover(args: argparse.Namespace) -> int:
    report = recover_bag(args.bag, args.output, args.compression)
    print(f"recovered {report.messages} messages on {len(report.topics)} topics from "
          f"{args.bag} into {args.output}", file=sys.stderr)
    for loss in report.losses():
        print(f"not recovered: {loss}", file=sys.stderr)
    return 0


def add_replay_options(p: argparse.ArgumentParser, model_required: bool = False) -> None:
    """The options that set up a replay: params, overrides, model, stay, topics."""
    p.add_argument("--params", help="node parameters YAML (default config/monitor.yaml)")
    if model_required:
        p.add_argument("--model", required=True, help="model file from `precompute`")
    else:
        p.add_argument("--model", help="model file (one stay; overrides the params' stays)")
    p.add_argument("--stay", help="stay name with --model (default: the model's cable)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override one node parameter, e.g. window=0.0")
    p.add_argument("--speed-topic", help="default: the topic ending in wind/speed")
    p.add_argument("--direction-topic", help="default: the topic ending in wind/direction")


def add_parsers(sub) -> None:
    """Register the bag commands on the subparsers ``sub``."""
    p = sub.add_parser("synth-wind", help="write a synthetic wind bag (MCAP) from a recipe")
    p.add_argument("output", help="MCAP file to write")
    p.add_argument("--preset", choices=sorted(BAG_PRESETS), default="storm",
                   help="recipe (see cable_gallop_ros/wind_source.py and bags/README.md)")
    p.add_argument("--seed", type=int, help="override the recipe's seed")
    p.add_argument("--duration", type=float, help="override the recipe's length [s]")
    p.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd")
    p.set_defaults(func=cmd_synth_wind)

    p = sub.add_parser("replay", help="run the monitor offline over a bag, fast")
    p.add_argument("bag", help="MCAP file or rosbag2 folder with wind speed and direction")
    add_replay_options(p)
    p.add_argument("--csv", help="write margins and levels per update to this CSV")
    p.add_argument("--mcap", help="write the node's output topics to this MCAP")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("recover", help="rewrite a crashed or damaged recording as a "
                       "complete, indexed MCAP file")
    p.add_argument("bag", help="MCAP file or rosbag2 folder, e.g. cut short by kill -9")
    p.add_argument("-o", "--output", required=True, help="the MCAP file to write")
    p.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd")
    p.set_defaults(func=cmd_recover)
