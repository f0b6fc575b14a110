"""Benchmark of the offline replay engines against two readers of the same file, and of
an archive replayed in parallel.

Run:  python benchmarks/bench_replay.py [--hours 24] [--rate 20] [--repeat 3]
                                        [--archive-days 30] [--archive-rate 5] [--jobs 2]

Writes a synthetic bag (wind speed and direction at RATE Hz for HOURS; 24 h at 20 Hz
is about 3.5 million messages) and one an eighth as long to a temporary folder, with
the paper's stay precomputed once into a model file there (each child loads it), then
measures, each in its own child process (so each has its own peak memory):

- mcap: iterating the file's messages with the mcap library's reader;
- rosbags: iterating them with rosbags' AnyReader (raw, not deserialised);
- stream: `replay_bag(..., ReplayOptions(engine="stream"))`, the monitor sample by sample,
  with the node's default parameters on the paper's stay;
- vector: `replay_bag(..., ReplayOptions(engine="vector"))`, whole chunks as arrays (the same
  summary: checked here);
- vector on the short bag: memory does not grow with the length of the bag.

The readers and the vector engine run REPEAT times and the fastest run counts (the machine
is shared: the fastest run is the one least disturbed); the stream engine runs once.

Then an archive of ARCHIVE_DAYS one-day bags at ARCHIVE_RATE Hz (`archive_recipes`)
replayed with 1 and JOBS local processes and on a local Dask cluster of JOBS worker
processes; the merged results must be identical.

Goals: vector >= 3 M wind messages/s; peak memory independent of the bag's length.
Figures depend on the machine and on what else runs on it (a 2-core shared machine
here): every rate is printed beside the two readers' measured in the same run.
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def write_bag(path: Path, hours: float, rate: float) -> int:
    """A long synthetic storm: the storm preset's ramp stretched over ``hours``."""
    from cable_gallop_ros.bag.encoding import encode_float64
    from cable_gallop_ros.bag.writing import BagWriter
    from cable_gallop_ros.wind_source import WindRecipe, generate

    recipe = WindRecipe(duration=hours * 3600.0, rate=rate, speed_start=8.0, speed_end=20.0,
                        turbulence_intensity=0.05, integral_time=10.0, direction_start=45.5,
                        direction_end=45.5, direction_sigma_deg=0.3, seed=21)
    t, speeds, directions = generate(recipe)
    start_ns = 1_767_225_600 * 1_000_000_000
    with BagWriter(path) as bag:
        speed = bag.channel("/wind/speed", "std_msgs/msg/Float64", "sensor")
        direction = bag.channel("/wind/direction", "std_msgs/msg/Float64", "sensor")
        for ts, v, d in zip(t.tolist(), speeds.tolist(), directions.tolist()):
            t_ns = start_ns + int(ts * 1e9)
            bag.write(direction, t_ns, encode_float64(d))
            bag.write(speed, t_ns, encode_float64(v))
    return 2 * len(t)


def _write_day(args: tuple) -> int:
    from cable_gallop_ros.wind_bags import write_recipe_bag

    recipe, path = args
    return write_recipe_bag(recipe, path)


def write_archive(folder: Path, days: int, rate: float, jobs: int) -> int:
    """``days`` one-day bags (day000.mcap, ...) of `archive_recipes`; messages written."""
    from cable_gallop_ros.wind_bags import archive_recipes

    folder.mkdir(parents=True, exist_ok=True)
    work = [(r, folder / f"day{k:03d}.mcap")
            for k, r in enumerate(archive_recipes(days, 24.0, rate, seed=30))]
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        return sum(pool.map(_write_day, work))


def _peak_rss_mb() -> float:
    """Peak resident memory of this process [MB] (VmHWM: reset by exec, unlike ru_maxrss,
    which a child inherits from the parent that forked it)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def write_model(path: Path) -> None:
    """The paper's stay precomputed once, into ``path``: every child loads it (a model
    file, as the node and ``cable-gallop replay`` do) instead of building its own."""
    from cable_gallop_ros.config import load_cable
    from cable_gallop_ros.model_file import save_model
    from cable_gallop_ros.precompute import build_model

    save_model(build_model(load_cable(REPO / "config/cables/seed_2c.yaml")), path)


def _setup(model_path: str):
    from cable_gallop_ros.margin import MarginEvaluator
    from cable_gallop_ros.model_file import load_model
    from cable_gallop_ros.monitor import MonitorSettings, StaySpec

    model = load_model(Path(model_path))
    return [StaySpec("seed_2c", MarginEvaluator(model))], MonitorSettings()


def child(kind: str, path: str, model_path: str) -> None:
    """Run one measurement and print JSON {seconds, messages, max_rss_mb[, summary]}."""
    out = {}
    if kind == "mcap":
        from mcap.reader import make_reader

        start = time.perf_counter()
        count = 0
        with open(path, "rb") as stream:
            for _ in make_reader(stream).iter_messages():
                count += 1
    elif kind == "rosbags":
        from rosbags.highlevel import AnyReader

        start = time.perf_counter()
        count = 0
        with AnyReader([Path(path)]) as reader:
            for _ in reader.messages():
                count += 1
    else:
        from cable_gallop_ros.replay.engines import replay_bag
        from cable_gallop_ros.replay.setup import ReplayOptions, ReplaySetup

        stays, settings = _setup(model_path)
        start = time.perf_counter()  # the model load is not replay time
        summary = replay_bag(path, ReplaySetup(stays, settings), ReplayOptions(engine=kind))
        count = summary.wind_messages
        out["summary"] = summary.to_json()
    seconds = time.perf_counter() - start
    out |= {"seconds": seconds, "messages": count, "max_rss_mb": _peak_rss_mb()}
    print(json.dumps(out))


def archive_child(folder: str, jobs: int, dask: bool, model_path: str) -> None:
    """Replay the archive in ``folder``; print JSON {seconds, messages, merged}."""
    from cable_gallop_ros.archive import archive_bags, merge, replay_archive
    from cable_gallop_ros.package_data import package_file
    from cable_gallop_ros.parameters import load_parameters_file
    from cable_gallop_ros.replay.setup import DiagnosticsNaming, ReplaySetup

    stays, settings = _setup(model_path)
    setup = ReplaySetup(stays, settings, DiagnosticsNaming(),
                        load_parameters_file(package_file("config/monitor.yaml")))
    bags = archive_bags([folder])
    start = time.perf_counter()
    if dask:
        import dask as dask_config
        from distributed import Client, LocalCluster

        # Dask starts its workers with MALLOC_TRIM_THRESHOLD_=65536, which also fixes
        # glibc's mmap threshold at 128 kB: every large numpy temporary is then mapped and
        # unmapped (up to twice the replay time). A cluster's own setting (see the README).
        environ = "distributed.nanny.pre-spawn-environ."
        dask_config.config.set({environ + "MALLOC_TRIM_THRESHOLD_": 1 << 30,
                                environ + "MALLOC_MMAP_THRESHOLD_": 1 << 25})
        with LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            start = time.perf_counter()  # the cluster's start is not replay time
            merged = merge(replay_archive(bags, setup, scheduler=client))
    else:
        merged = merge(replay_archive(bags, setup, jobs=jobs))
    seconds = time.perf_counter() - start
    print(json.dumps({"seconds": seconds, "messages": merged.wind_messages,
                      "merged": merged.to_json()}))


def measure(*args, repeat: int = 1) -> dict:
    """The fastest of ``repeat`` runs of one child measurement (its JSON)."""
    runs = []
    for _ in range(repeat):
        out = subprocess.run([sys.executable, __file__, "--child", *map(str, args)],
                             check=True, capture_output=True, text=True).stdout
        runs.append(json.loads(out.strip().splitlines()[-1]))
    return min(runs, key=lambda r: r["seconds"])


def run(args: argparse.Namespace, folder: Path) -> bool:
    """Write the bags in ``folder``, measure and print; True when the vector engine ran
    and gave the stream engine's summary."""
    long_bag, short_bag = folder / "long.mcap", folder / "short.mcap"
    model = folder / "seed_2c.model.json"
    write_model(model)
    started = time.perf_counter()
    total = write_bag(long_bag, args.hours, args.rate)
    write_bag(short_bag, args.hours / 8.0, args.rate)
    print(f"wrote {total} messages ({args.hours:g} h at {args.rate:g} Hz, "
          f"{long_bag.stat().st_size / 1e6:.0f} MB) in {time.perf_counter() - started:.0f} s")
    runs = {kind: measure(kind, long_bag, model, repeat=1 if kind == "stream" else args.repeat)
            for kind in ("mcap", "rosbags", "stream", "vector")}
    short = measure("vector", short_bag, model, repeat=args.repeat)
    rate = {kind: r["messages"] / r["seconds"] for kind, r in runs.items()}
    same = runs["stream"]["summary"] == runs["vector"]["summary"]
    for kind, label in (("mcap", "mcap library iteration"), ("rosbags", "rosbags AnyReader"),
                        ("stream", "replay, stream engine"), ("vector", "replay, vector engine")):
        print(f"{label:24s}: {rate[kind]:10.0f} msg/s ({runs[kind]['seconds']:.2f} s, peak "
              f"{runs[kind]['max_rss_mb']:.0f} MB)")
    print(f"vector / mcap {rate['vector'] / rate['mcap']:.1f}, vector / rosbags "
          f"{rate['vector'] / rate['rosbags']:.1f}, vector / stream "
          f"{rate['vector'] / rate['stream']:.1f}; same summary: {same} "
          f"(goal >= 3 M msg/s: {'met' if rate['vector'] >= 3e6 else 'not met'})")
    print(f"peak memory, vector    : {runs['vector']['max_rss_mb']:.0f} MB for {args.hours:g} h,"
          f" {short['max_rss_mb']:.0f} MB for {args.hours / 8:g} h (growth "
          f"{runs['vector']['max_rss_mb'] - short['max_rss_mb']:+.0f} MB)")
    if args.archive_days > 0:
        started = time.perf_counter()
        archive = folder / "archive"
        count = write_archive(archive, args.archive_days, args.archive_rate, args.jobs)
        print(f"wrote an archive of {args.archive_days} one-day bags, {count} messages at "
              f"{args.archive_rate:g} Hz, in {time.perf_counter() - started:.0f} s")
        serial = measure("archive", archive, 1, "local", model)
        pooled = measure("archive", archive, args.jobs, "local", model)
        dask = measure("archive", archive, args.jobs, "dask", model)
        for label, r in (("1 process", serial), (f"{args.jobs} processes", pooled),
                         (f"Dask, {args.jobs} workers", dask)):
            print(f"archive, {label:18s}: {r['seconds']:6.1f} s, "
                  f"{r['messages'] / r['seconds']:10.0f} msg/s")
        print("archive results identical: "
              f"{serial['merged'] == pooled['merged'] == dask['merged']}")
    return math.isfinite(rate["vector"]) and same


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=24.0)
    parser.add_argument("--rate", type=float, default=20.0)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--archive-days", type=int, default=30)
    parser.add_argument("--archive-rate", type=float, default=5.0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        if args.child[0] == "archive":
            archive_child(args.child[1], int(args.child[2]), args.child[3] == "dask",
                          args.child[4])
        else:
            child(*args.child)
        return
    folder = Path(tempfile.mkdtemp(prefix="bench_replay_"))
    try:  # the bags take about 900 MB: removed whatever happens
        ok = run(args, folder)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    if not ok:
        sys.exit(1)


if __name__ == "__main__":
    main()
