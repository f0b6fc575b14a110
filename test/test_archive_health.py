"""Cable health over an archive of accelerometer bags: every analysed window of every bag
joins its stay's statistics, the same serially, on two processes and on Dask; the
statistics are those of the windows each bag's own replay gives; the trend's slope and
standard error are those of an independent least-squares fit (scipy.stats.linregress).

The archive is conftest's 20-minute calm record written three times, a day apart: each
bag's windows are the same, so the trend must come out flat (the fit itself is checked on
numbers with a known slope)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import ros_helpers as rh

from cable_gallop_ros.archive import archive_bags, archive_text, merge, replay_archive
from cable_gallop_ros.archive_health import SECONDS_PER_DAY, quantity_statistics
from cable_gallop_ros.replay.engines import replay_bag
from cable_gallop_ros.replay.setup import ReplayOptions, replay_setup
from cable_gallop_ros.vibration_bags import write_vibration_bag

STAY = "seed_2c"
CABLE = "package://cable_gallop_ros/config/cables/seed_2c.yaml"
SENSOR = {"topic": "/seed_2c/accel", "position": 0.2, "axis_map": "+a1,+a2,+a3",
          "rate": 2.0, "output_rate": 2.0, "window": 600.0, "step": 300.0}


@pytest.fixture(scope="module")
def days(tmp_path_factory, calm_record):
    """(folder of three one-day-apart bags, params): the calm record on days 0, 1, 2."""
    recipe, _, result = calm_record
    folder = tmp_path_factory.mktemp("accel_archive")
    for day in range(3):
        shifted = dataclasses.replace(recipe, start_time=recipe.start_time
                                      + day * SECONDS_PER_DAY)
        write_vibration_bag(folder / f"day{day}.mcap", shifted, result=result)
    params = rh.write_params(folder.parent / "accel_archive.params.yaml",
                             stays={STAY: {"cable_file": CABLE, "accelerometer": SENSOR}})
    return folder, params


@pytest.fixture(scope="module")
def serial(days):
    """The three bags replayed one by one: (setup, bags, results)."""
    folder, params = days
    setup = replay_setup(params)
    bags = archive_bags([folder])
    return setup, bags, replay_archive(bags, setup)


def test_every_window_of_every_bag_is_in_the_archive_statistics(serial):
    setup, bags, results = serial
    merged = merge(results).to_json()
    vibration = merged["stays"][STAY]["vibration"]
    alone = [replay_bag(b, setup, ReplayOptions()) for b in bags]
    windows = [w for s in alone for w in s.health_windows[STAY]]
    assert len(windows) >= 6 and vibration["windows"] == len(windows)
    assert vibration["bags"] == 3
    for name, stats in vibration["quantities"].items():
        values = np.array([v[name] for _, v in windows if name in v])
        times = np.array([t for t, v in windows if name in v])
        assert stats["windows"] == len(values), name
        assert stats["mean"] == pytest.approx(float(values.mean()), rel=1e-12), name
        assert (stats["min"], stats["max"]) == (values.min(), values.max()), name
        assert (stats["first_time"], stats["last_time"]) == (times[0], times[-1]), name
        # the same record every day: the windows' order within a day leaves a slope far
        # inside its own standard error
        assert abs(stats["trend_per_day"]) < 0.1 * stats["trend_sigma_per_day"], name
    for needed in ("tension", "frequency/v1", "frequency/w2"):
        assert needed in vibration["quantities"]
    tension = vibration["quantities"]["tension"]
    # the calm record is the design stay: its vibration tension is near the design's
    assert 0.9 < tension["mean"] / alone[0].health[STAY]["last"]["tension"] < 1.1
    text = archive_text(merge(results))
    assert f"{STAY} vibration: {len(windows)} windows in 3 bags" in text
    assert "tension: mean" in text and "per day" in text


def test_parallel_and_dask_merge_the_same_health(serial):
    from distributed import Client, LocalCluster

    setup, bags, results = serial
    one_by_one = merge(results).to_json()
    assert one_by_one["stays"][STAY]["vibration"]["windows"] > 0
    assert merge(replay_archive(bags, setup, jobs=2)).to_json() == one_by_one
    with LocalCluster(n_workers=2, processes=False, threads_per_worker=1,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        assert merge(replay_archive(bags, setup, scheduler=client)).to_json() == one_by_one


def test_an_archive_without_accelerometers_has_empty_vibration(days, tmp_path):
    folder, _ = days
    params = rh.write_params(tmp_path / "p.yaml", stays={STAY: {"cable_file": CABLE}})
    merged = merge(replay_archive(archive_bags([folder]), replay_setup(params))).to_json()
    assert merged["stays"][STAY]["vibration"] == {"windows": 0, "bags": 0, "quantities": {}}


def test_the_trend_is_an_ordinary_least_squares_fit():
    from scipy.stats import linregress

    rng = np.random.default_rng(7)
    times = np.sort(rng.uniform(0.0, 40 * SECONDS_PER_DAY, 60)) + 1.7e9
    values = 7.8e5 - 120.0 * (times - times[0]) / SECONDS_PER_DAY + rng.normal(0, 900, 60)
    stats = quantity_statistics(times, values)
    fit = linregress((times - times[0]) / SECONDS_PER_DAY, values)
    assert stats["trend_per_day"] == pytest.approx(fit.slope, rel=1e-9)
    assert stats["trend_sigma_per_day"] == pytest.approx(fit.stderr, rel=1e-9)
    assert abs(stats["trend_per_day"] + 120.0) < 3 * stats["trend_sigma_per_day"]
    assert stats["windows"] == 60 and stats["mean"] == pytest.approx(values.mean())


@pytest.mark.parametrize("count", [1, 2])
def test_too_few_windows_or_one_time_have_no_trend(count):
    stats = quantity_statistics(np.full(count, 5.0), np.arange(count, dtype=float))
    assert stats["trend_per_day"] is None and stats["trend_sigma_per_day"] is None
    same_time = quantity_statistics(np.full(4, 5.0), np.arange(4.0))
    assert same_time["trend_per_day"] is None
    assert math.isfinite(same_time["mean"])


def test_the_report_of_the_archive_shows_the_cable_health(days, model_path, tmp_path):
    import subprocess
    import sys

    folder, params = days
    result = subprocess.run(
        [sys.executable, "-m", "cable_gallop_ros.cli", "report", str(folder), "--model",
         str(model_path), "--params", str(params), "--stay", STAY, "-o", str(tmp_path)],
        capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    page = (tmp_path / "report.html").read_text(encoding="utf-8")
    assert "Cable health: 9 windows in 3 bags" in page
    for text in ("frequency/v1", "measured_damping/v1", "trend_sigma_per_day"):
        assert text in page, text


# ---------------------------------------------------------------------------
# identify over the archive


def identify_options(**more) -> dict:
    """identify_bag's options for the archive's windows (those of the params)."""
    return {"stay": STAY, "position": SENSOR["position"], "axis_map": ("+a1", "+a2", "+a3"),
            "window": SENSOR["window"], "step": SENSOR["step"],
            "output_rate": SENSOR["output_rate"]} | more


def without_timings(merged: dict) -> dict:
    """The JSON identify prints (nan as null), without the timings."""
    from cable_gallop_ros.identify_archive import TIMING_KEYS
    from cable_gallop_ros.report_json import json_ready

    return json_ready(merged | {"bags": [{k: v for k, v in b.items() if k not in TIMING_KEYS}
                                         for b in merged["bags"]]})


def test_identify_of_the_archive_has_the_replays_statistics(serial, days):
    from cable_gallop_ros.config import load_cable
    from cable_gallop_ros.identify_archive import identify_archive
    from cable_gallop_ros.package_data import resolve_path

    _, bags, results = serial
    design = load_cable(resolve_path(CABLE))
    merged = identify_archive(bags, design, identify_options())
    assert [b["bag"] for b in merged["bags"]] == [str(b) for b in bags]
    replayed = merge(results).to_json()["stays"][STAY]["vibration"]
    # the same windows analysed the same way: the node's values, at the same times
    assert merged["stays"][STAY] == replayed
    assert merged["losses"] == []


def test_identify_of_the_archive_is_the_same_on_processes_and_dask(serial, tmp_path):
    from distributed import Client, LocalCluster

    from cable_gallop_ros.identify_archive import identify_archive

    _, bags, _ = serial
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(b"not an MCAP file")
    bags = [*bags, broken]
    one_by_one = without_timings(identify_archive(bags, None, identify_options()))
    assert one_by_one["bags"][-1]["bag"] == str(broken) and "error" in one_by_one["bags"][-1]
    assert len(one_by_one["losses"]) == 1 and str(broken) in one_by_one["losses"][0]
    pooled = identify_archive(bags, None, identify_options(), jobs=2)
    assert without_timings(pooled) == one_by_one
    with LocalCluster(n_workers=2, processes=False, threads_per_worker=1,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        on_dask = identify_archive(bags, None, identify_options(), scheduler=client)
    assert without_timings(on_dask) == one_by_one


def test_identify_command_on_an_archive(days, tmp_path):
    import json
    import subprocess
    import sys

    folder, _ = days
    command = [sys.executable, "-m", "cable_gallop_ros.cli", "identify", str(folder),
               "--window", "600", "--step", "300", "--jobs", "2"]
    result = subprocess.run([*command, "--json"], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    merged = json.loads(result.stdout)
    assert len(merged["bags"]) == 3 and merged["stays"][STAY]["bags"] == 3
    text = subprocess.run(command[:-2], capture_output=True, text=True, timeout=600)
    assert text.returncode == 0 and "seed_2c vibration: 9 windows in 3 bags" in text.stdout
    refused = subprocess.run([*command, "--figures", str(tmp_path)], capture_output=True,
                             text=True, timeout=60)
    assert refused.returncode == 2 and "--figures takes one bag" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1
