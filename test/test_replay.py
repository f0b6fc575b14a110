"""Offline replay of wind bags and live bag play: the bundled bags show the levels that
doc/bags.md documents (checked against an independent numpy computation of the window
average and the model's critical speeds), the node's own MCAP recording replays to the
same values bit for bit and the same level changes, live play with /clock gives the same
level sequence as the replay, `cable-gallop record` stores what the graph carries, and the
replay's CSV and summary are consistent.

The seed model's chord bearing is 90 deg, so a wind from D deg has theta = D deg.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import signal
import struct
import subprocess
import sys
import threading
import time
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np
import pytest
import ros_helpers as rh
from property_support import time_limit

from cable_gallop_ros import model_file
from cable_gallop_ros.bag.encoding import (
    decode_scalar,
    decode_string,
    encode_float64,
    encode_string,
)
from cable_gallop_ros.bag.reading import ReadReport, read_bag
from cable_gallop_ros.bag.writing import BagWriter
from cable_gallop_ros.margin import MarginEvaluator
from cable_gallop_ros.monitor import NS_PER_S, Level, MonitorSettings, StaySpec, next_level
from cable_gallop_ros.outputs import (
    CSV_FIELDS,
    FLEET_DATA_OFFSET,
    FLEET_FIELDS,
    FLEET_TOPIC,
    OUTPUT_TOPICS,
    fleet_time_ns,
)
from cable_gallop_ros.parameters import BY_NAME, load_parameters_file
from cable_gallop_ros.replay.engines import replay_bag
from cable_gallop_ros.replay.setup import ReplayOptions, ReplaySetup, replay_setup
from cable_gallop_ros.wind_bags import BAD_VALUE_KINDS, BAG_PRESETS, BagRecipe, bag_events
from cable_gallop_ros.wind_source import WindRecipe, generate

REPO_ROOT = Path(__file__).resolve().parent.parent
BAGS = REPO_ROOT / "bags"
MONITOR_YAML = REPO_ROOT / "config" / "monitor.yaml"
SPEED_TOPIC, DIRECTION_TOPIC = "/wind/speed", "/wind/direction"
STAY = "seed_2c"
# What each bad value of BAG_PRESETS is rejected as (the monitor's reason names).
BAD_KIND_REASON = {
    "nan_speed": "not_finite",
    "inf_speed": "not_finite",
    "nan_direction": "not_finite",
    "negative_speed": "negative_speed",
    "direction_400": "direction_out_of_range",
}


# ---------------------------------------------------------------------------
# helpers (no ROS)


def default_values() -> dict:
    """The node's default parameters (config/monitor.yaml)."""
    return load_parameters_file(MONITOR_YAML)


def stays_of(params, model) -> list[StaySpec]:
    """The params' stays on ``model`` (the bundled config keeps the model's bearing)."""
    for name in params.stay_names:
        assert params.stays[name]["chord_bearing_deg"] == -1.0
    return [StaySpec(name, MarginEvaluator(model)) for name in params.stay_names]


def wind_events(path: Path, speed_topic=SPEED_TOPIC, direction_topic=DIRECTION_TOPIC):
    """(log time [ns], "speed"/"direction", value) of a bag's wind, in file order."""
    out = []
    for msg in read_bag(path, ReadReport(), {speed_topic, direction_topic}):
        sensor = "speed" if msg.topic == speed_topic else "direction"
        out.append((msg.log_time, sensor, decode_scalar(msg.data, msg.type_name)))
    return out


def bits(values) -> list[bytes]:
    """Bit patterns of floats (so NaNs compare too)."""
    return [struct.pack("<d", v) for v in values]


@dataclasses.dataclass
class Averages:
    """Independent window averages at every accepted pair."""

    t: np.ndarray  # ns
    speed: np.ndarray  # reference speed V [m/s]
    direction: np.ndarray  # circular mean, from [rad]
    sigma: np.ndarray  # circular std [rad]


def independent_averages(events, settings) -> Averages:
    """Pairs (each valid speed with the latest valid direction within max_skew) and their
    window averages: plain mean speed, circular mean and std of the directions over
    [t - window, t], recomputed with numpy cumulative sums."""
    skew_ns = int(round(settings.max_skew * NS_PER_S))
    last_direction = None
    t_pairs, v_pairs, d_pairs = [], [], []
    for t, sensor, value in events:
        if not math.isfinite(value):
            continue
        if sensor == "direction":
            if 0.0 <= value <= 360.0:
                last_direction = (t, value)
        elif (0.0 <= value <= settings.speed_limit and last_direction is not None
              and abs(t - last_direction[0]) <= skew_ns):
            t_pairs.append(t)
            v_pairs.append(value)
            d_pairs.append(last_direction[1])
    t = np.asarray(t_pairs, dtype=np.int64)
    # No silence: the monitor's window is never cleared in these bags.
    assert np.all(np.diff(t) < int(round(settings.stale_timeout * NS_PER_S)))
    rad = np.radians(np.asarray(d_pairs))
    first = np.searchsorted(t, t - int(round(settings.window * NS_PER_S)), side="left")
    count = np.arange(1, len(t) + 1) - first

    def window_mean(x):
        c = np.concatenate(([0.0], np.cumsum(x)))
        return (c[1:] - c[first]) / count

    mean_cos, mean_sin = window_mean(np.cos(rad)), window_mean(np.sin(rad))
    resultant = np.minimum(np.hypot(mean_cos, mean_sin), 1.0)
    sigma = np.sqrt(np.maximum(-2.0 * np.log(resultant), 0.0))
    direction = np.mod(np.arctan2(mean_sin, mean_cos), 2.0 * math.pi)
    speed = window_mean(np.asarray(v_pairs)) * settings.speed_factor
    return Averages(t, speed, direction, sigma)


def least_over_spread(evaluator: MarginEvaluator, avg: Averages, settings) -> np.ndarray:
    """Least V_cr over mean +/- spread_factor * sigma at every average (nan: unassessed)."""
    return spread_over(evaluator, avg, settings)[0]


def spread_over(evaluator: MarginEvaluator, avg: Averages, settings):
    """(least V_cr, highest and lowest window top) over mean +/- spread_factor * sigma at
    every average, from the model's lookup (nan: unassessed)."""
    out = np.empty((3, len(avg.t)))
    for i, (d, s) in enumerate(zip(avg.direction, avg.sigma)):
        theta = evaluator.theta_from_direction(float(d))
        half = min(settings.spread_factor * float(s), math.pi)
        out[:, i] = evaluator.spread(theta - half, 2.0 * half)[:3]
    return out


def utilization_over_spread(evaluator: MarginEvaluator, avg: Averages, settings):
    """(peak utilization, above a closed window) over the spread, the rule of doc/levels.md
    applied here: min(V / least V_cr, highest top / V), V > lowest top."""
    least, highest, lowest = spread_over(evaluator, avg, settings)
    with np.errstate(divide="ignore", invalid="ignore"):
        util = np.minimum(avg.speed / least, np.maximum(highest, 0.0) / avg.speed)
    return util, avg.speed > lowest


def stay_steps(summary, name=STAY) -> list[tuple[str, str]]:
    return [(c["from"], c["to"]) for c in summary.changes if c["name"] == name]


def change_ns(change: dict) -> int:
    return int(round(change["time"] * NS_PER_S))


def sample_period_ns(recipe: BagRecipe) -> int:
    return int(round(NS_PER_S / recipe.wind.rate))


def write_wind_bag(path: Path, events, extra=()) -> Path:
    """A bag of (t_ns, sensor, value) wind events plus (t_ns, topic, text) String messages."""
    rows = [(t, 0, ("wind", sensor, value)) for t, sensor, value in events]
    rows += [(t, 1, ("text", topic, text)) for t, topic, text in extra]
    rows.sort(key=lambda r: (r[0], r[1]))
    with BagWriter(path) as bag:
        wind = {"speed": bag.channel(SPEED_TOPIC, "std_msgs/msg/Float64", "sensor"),
                "direction": bag.channel(DIRECTION_TOPIC, "std_msgs/msg/Float64", "sensor")}
        for t, _, (kind, key, value) in rows:
            if kind == "wind":
                bag.write(wind[key], t, encode_float64(value))
            else:
                bag.write(bag.channel(key, "std_msgs/msg/String"), t, encode_string(value))
    return path


@pytest.fixture(scope="module")
def values():
    return default_values()


@pytest.fixture(scope="module")
def settings(values):
    return MonitorSettings.from_parameters(values.values)


@pytest.fixture(scope="module")
def stays(values, seed_model):
    return stays_of(values, seed_model)


@pytest.fixture(scope="module")
def evaluator(stays):
    return stays[0].evaluator


# ---------------------------------------------------------------------------
# 1. the bundled bags show what doc/bags.md documents


def test_storm_bag_goes_ok_warn_error_at_the_model_times(stays, settings, evaluator):
    recipe = BAG_PRESETS["storm"]
    summary = replay_bag(BAGS / "storm.mcap", ReplaySetup(stays, settings))
    events = wind_events(BAGS / "storm.mcap")
    avg = independent_averages(events, settings)
    util, above = utilization_over_spread(evaluator, avg, settings)
    assert not above.any()  # the storm stays below the top of the window
    assert summary.losses == [] and summary.rejected == {}
    assert summary.updates == len(avg.t)

    # doc/bags.md: OK -> WARN -> ERROR, ERROR stays to the end, then STALE when the wind stops.
    assert stay_steps(summary) == [("STALE", "OK"), ("OK", "WARN"), ("WARN", "ERROR"),
                                   ("ERROR", "STALE")]
    one_sample = sample_period_ns(recipe)
    i_warn = int(np.argmax(util >= settings.warn_utilization))
    i_error = int(np.argmax(util >= 1.0))
    assert util[i_warn] >= settings.warn_utilization and util[i_error] >= 1.0
    assert 0 < i_warn < i_error
    changes = {c["to"]: c for c in summary.changes if c["name"] == STAY}
    assert abs(change_ns(changes["WARN"]) - avg.t[i_warn]) <= one_sample
    assert abs(change_ns(changes["ERROR"]) - avg.t[i_error]) <= one_sample
    first_error = summary.stays[STAY].first_error_time
    assert abs(int(round(first_error * NS_PER_S)) - avg.t[i_error]) <= one_sample
    # The model agrees that hysteresis keeps ERROR to the end: it never falls the band below 1.
    assert np.all(util[i_error + 1:] >= 1.0 - settings.hysteresis)
    # STALE exactly stale_timeout after the last sample; the peak is the model's peak.
    stale_ns = int(round(settings.stale_timeout * NS_PER_S))
    assert changes["STALE"]["time"] == (int(avg.t[-1]) + stale_ns) / 1e9
    assert summary.stays[STAY].final_level == "STALE"
    assert summary.stays[STAY].peak_utilization == pytest.approx(util.max(), rel=1e-9)


def test_veer_bag_with_the_calibrated_set_alone_goes_not_assessed_at_the_model_time(
        seed_only_model, settings, tmp_path):
    """Leaving the calibrated set's validity with no set behind it: NOT_ASSESSED, never a
    made-up margin."""
    recipe = BAG_PRESETS["veer"]
    evaluator = MarginEvaluator(seed_only_model)
    csv_path = tmp_path / "veer.csv"
    summary = replay_bag(BAGS / "veer.mcap", ReplaySetup([StaySpec(STAY, evaluator)], settings),
                         ReplayOptions(csv_path=str(csv_path)))
    avg = independent_averages(wind_events(BAGS / "veer.mcap"), settings)
    least = least_over_spread(evaluator, avg, settings)
    beta_max = seed_only_model.aero_sets[0].valid_beta[1]
    beta = np.array([
        evaluator.evaluate(evaluator.theta_from_direction(float(d)), float(v)).beta
        for d, v in zip(avg.direction, avg.speed)])
    gone = (beta > beta_max) & np.isnan(least)
    assert gone.any()
    i_gone = int(np.argmax(gone))

    assert stay_steps(summary) == [("STALE", "WARN"), ("WARN", "NOT_ASSESSED"),
                                   ("NOT_ASSESSED", "STALE")]
    first_util = avg.speed[0] / least[0]
    assert settings.warn_utilization <= first_util < 1.0  # WARN at the start, from the model
    change = next(c for c in summary.changes if c["name"] == STAY and c["to"] == "NOT_ASSESSED")
    assert abs(change_ns(change) - avg.t[i_gone]) <= sample_period_ns(recipe)
    # Never ERROR; before leaving the data the model's utilisation stays below 1.
    assert summary.stays[STAY].first_error_time is None
    assert np.nanmax(avg.speed[:i_gone] / least[:i_gone]) < 1.0
    # "never a margin outside it": no margin where the mean direction's beta is outside.
    with open(csv_path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(avg.t)
    outside = [r for r in rows if float(r["beta_deg"]) > math.degrees(beta_max)]
    assert outside
    assert all(r["assessed"] == "false" and math.isnan(float(r["margin"])) for r in outside)


def test_veer_bag_with_the_shipped_sets_hands_over_to_the_generic_set(stays, settings,
                                                                     evaluator, tmp_path):
    """The shipped stay: the calibrated set decides while it is valid (WARN), the generic
    smooth cylinder after (OK at 14 m/s, V_cr near 20 m/s there): every sample has a margin."""
    csv_path = tmp_path / "veer.csv"
    summary = replay_bag(BAGS / "veer.mcap", ReplaySetup(stays, settings),
                         ReplayOptions(csv_path=str(csv_path)))
    avg = independent_averages(wind_events(BAGS / "veer.mcap"), settings)
    util, above = utilization_over_spread(evaluator, avg, settings)
    assert np.all(np.isfinite(util))
    expected = []
    level = "STALE"
    for u, a in zip(util, above):  # the hysteresis rule, on the independent utilisation
        new = next_level(Level[level], float(u), bool(a), settings.warn_utilization,
                         settings.hysteresis).name
        if new != level:
            expected.append((level, new))
            level = new
    assert stay_steps(summary)[:-1] == expected == [("STALE", "WARN"), ("WARN", "OK")]
    with open(csv_path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    sets = {r["coefficient_set"] for r in rows}
    assert sets == {"seed_2c_calibrated", "smooth_cylinder"}
    assert all(r["assessed"] == "true" for r in rows)


def test_faults_bag_stale_at_dropout_and_every_bad_value_counted(stays, settings, tmp_path):
    recipe = BAG_PRESETS["faults"]
    events = bag_events(recipe)
    # The bundled bag is its preset, value for value.
    recorded = wind_events(BAGS / "faults.mcap")
    assert [(t, s) for t, s, _ in recorded] == [(t, s) for t, s, _ in events]
    assert bits(v for _, _, v in recorded) == bits(v for _, _, v in events)

    summary = replay_bag(BAGS / "faults.mcap", ReplaySetup(stays, settings),
                         ReplayOptions(csv_path=str(tmp_path / "a.csv")))
    start_ns = int(round(recipe.start_time * NS_PER_S))
    stale_ns = int(round(settings.stale_timeout * NS_PER_S))
    (drop_start, drop_length), = recipe.dropouts
    times, _, _ = generate(recipe.wind)
    last_before = start_ns + int(round(max(t for t in times if t < drop_start) * NS_PER_S))
    first_after = start_ns + int(round(min(t for t in times if t >= drop_start + drop_length)
                                       * NS_PER_S))
    stay_changes = [c for c in summary.changes if c["name"] == STAY]
    to_stale = [c for c in stay_changes if c["to"] == "STALE"]
    assert to_stale[0]["time"] == (last_before + stale_ns) / 1e9  # exactly, not a sample later
    back = stay_changes[stay_changes.index(to_stale[0]) + 1]
    assert back["from"] == "STALE" and back["to"] == "OK" and back["time"] == first_after / 1e9
    assert to_stale[-1] is stay_changes[-1] and len(to_stale) == 2
    assert {c["to"] for c in stay_changes} <= {"OK", "WARN", "STALE"}
    assert stay_changes[0]["from"] == "STALE" and stay_changes[0]["to"] in ("OK", "WARN")

    expected = Counter(BAD_KIND_REASON[kind] for _, kind in recipe.bad_values)
    assert set(BAD_KIND_REASON) == set(BAD_VALUE_KINDS)
    assert summary.rejected == dict(expected)

    # None in the averages: without the bad values every row of the CSV is the same.
    clean = write_wind_bag(tmp_path / "clean.mcap",
                           bag_events(dataclasses.replace(recipe, bad_values=())))
    clean_summary = replay_bag(clean, ReplaySetup(stays, settings),
                               ReplayOptions(csv_path=str(tmp_path / "b.csv")))
    assert clean_summary.rejected == {}
    assert (tmp_path / "a.csv").read_text() == (tmp_path / "b.csv").read_text()
    assert clean_summary.changes == summary.changes


# ---------------------------------------------------------------------------
# 5. CSV columns and rows; time in each level adds up


def test_csv_has_documented_columns_and_one_row_per_stay_per_update(seed_model, settings,
                                                                    tmp_path):
    evaluator = MarginEvaluator(seed_model)
    two = [StaySpec(STAY, evaluator), StaySpec("reversed", evaluator.oriented(math.radians(270)))]
    csv_path = tmp_path / "faults.csv"
    summary = replay_bag(BAGS / "faults.mcap", ReplaySetup(two, settings),
                         ReplayOptions(csv_path=str(csv_path)))
    with open(csv_path, newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = list(reader)
    assert tuple(header) == CSV_FIELDS
    assert len(rows) == summary.updates * len(two)
    assert all(len(r) == len(CSV_FIELDS) for r in rows)
    col = {name: i for i, name in enumerate(header)}
    # Each update: one row per stay, in the stays' order, at one time.
    for k in range(summary.updates):
        pair = rows[2 * k:2 * k + 2]
        assert [r[col["stay"]] for r in pair] == [STAY, "reversed"]
        assert pair[0][col["time_s"]] == pair[1][col["time_s"]]
    assert len({r[col["time_s"]] for r in rows}) == summary.updates
    peak = max(float(r[col["peak_utilization"]]) for r in rows if r[col["stay"]] == STAY)
    assert peak == summary.stays[STAY].peak_utilization
    # The reversed stay sees every wind from the other side: theta + 180 deg, the same
    # linear problem (the symmetry of the section), so the same onset and level.
    for a, b in zip(rows[0::2], rows[1::2]):
        for name in ("level", "coefficient_set", "assessed"):
            assert a[col[name]] == b[col[name]], name
        assert float(a[col["critical_speed"]]) == pytest.approx(
            float(b[col["critical_speed"]]), rel=1e-12)  # the angle rounds differently


@pytest.mark.parametrize("bag", ["storm", "veer", "faults"])
def test_seconds_in_level_add_up_to_the_bag_duration(stays, settings, bag):
    summary = replay_bag(BAGS / f"{bag}.mcap", ReplaySetup(stays, settings))
    for name, s in summary.stays.items():
        total = sum(s.seconds_in_level.values())
        assert total == pytest.approx(summary.end_time - summary.start_time, abs=1e-6), name
        assert all(v >= 0.0 for v in s.seconds_in_level.values())


def test_seconds_in_level_count_stale_time_before_the_first_pair(stays, settings, tmp_path):
    # Speeds from the start, the direction sensor only from 2 s on: 2 s unpaired (STALE).
    t0 = int(round(BAG_PRESETS["storm"].start_time * NS_PER_S))
    events = []
    for k in range(100):
        t = t0 + k * 100_000_000
        if k >= 20:
            events.append((t, "direction", 45.5))
        events.append((t, "speed", 10.0))
    summary = replay_bag(write_wind_bag(tmp_path / "late.mcap", events),
                         ReplaySetup(stays, settings))
    assert summary.rejected == {"unpaired": 20}
    s = summary.stays[STAY]
    assert s.seconds_in_level.get("STALE", 0.0) == pytest.approx(2.0, abs=1e-6)
    assert sum(s.seconds_in_level.values()) == pytest.approx(
        summary.end_time - summary.start_time, abs=1e-6)


def test_a_silence_of_years_replays_at_once_with_its_stale_time(stays, settings, tmp_path):
    # Found by the property tests: a gap of years between two messages made replay tick
    # /diagnostics once a second through it (a hang). Ticks stop an hour into a silence.
    t0 = int(round(BAG_PRESETS["storm"].start_time * NS_PER_S))
    gap_ns = 10 * 365 * 86400 * NS_PER_S
    events = []
    for start in (t0, t0 + gap_ns):
        for k in range(20):
            events += [(start + k * 100_000_000, "direction", 45.5),
                       (start + k * 100_000_000, "speed", 10.0)]
    with time_limit(60.0, "replay of a silence of years"):  # was a hang
        summary = replay_bag(write_wind_bag(tmp_path / "years.mcap", events),
                             ReplaySetup(stays, settings),
                             ReplayOptions(mcap_path=str(tmp_path / "out.mcap")))
    # 1 s diagnostics period: the silence is ticked for its first hour only.
    arrays = [m for m in read_bag(tmp_path / "out.mcap") if m.topic == "/diagnostics"]
    assert 3600 <= len(arrays) <= 3600 + 20
    s = summary.stays[STAY]
    assert [c["to"] for c in summary.changes if c["name"] == STAY][-3:] == ["STALE", "OK", "STALE"]
    assert s.seconds_in_level["STALE"] == pytest.approx(
        gap_ns / NS_PER_S - 1.9 - settings.stale_timeout, rel=1e-9, abs=2.0)
    assert sum(s.seconds_in_level.values()) == pytest.approx(
        summary.end_time - summary.start_time, abs=1e-6)


# ---------------------------------------------------------------------------
# ROS fixtures


@pytest.fixture(scope="module")
def ros_env():
    """rclpy in this process on a private domain (not test_node.py's); the node env."""
    pytest.importorskip("rclpy")
    with rh.private_graph(37) as env:
        yield env


@pytest.fixture(scope="module")
def model_path(seed_model, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("replay_model") / "seed_2c.model.json"
    model_file.save_model(seed_model, path)
    return path


def namespace(label: str) -> str:
    return f"/gr{os.getpid()}_{label}"


def start_node(env, tmp_path: Path, label: str, model_path: Path, extra=(), **params):
    """gallop_monitor with config/monitor.yaml + ``params``; returns (process, params file).
    The model file is written into the params file, so an offline replay reads the same."""
    params_file = rh.write_params(tmp_path / f"{label}.params.yaml",
                                  stays={STAY: {"model_file": str(model_path)}},
                                  hardware_id=f"anemometer_{label}", **params)
    command = rh.node_command(params_file, namespace(label), {}, tuple(extra))
    return rh.NodeProcess(command, env, tmp_path, label), params_file


def stays_and_settings(params_file: Path):
    """Stays and settings exactly as the node builds them from ``params_file``."""
    setup = replay_setup(params_file)
    return setup.stays, setup.settings


def anemometer(alerts: list[dict]) -> str | None:
    return alerts[-1]["anemometer"] if alerts else None


# ---------------------------------------------------------------------------
# 2. determinism: the node's own recording replays bit for bit


def test_node_recording_replays_to_identical_outputs_and_changes(ros_env, model_path,
                                                                 tmp_path):
    label = "det"
    ns = namespace(label)
    recording = tmp_path / "node.mcap"
    stale_timeout = 1.0
    output_rate = 4.0  # Hz, against 20 Hz of wind
    node, params_file = start_node(ros_env, tmp_path, label, model_path,
                                   stale_timeout=stale_timeout, diagnostics_period=0.2,
                                   record_path=str(recording), output_rate=output_rate)
    values = load_parameters_file(params_file).values
    assert values["window"] == 10.0 and values["record_path"] == str(recording)
    # A ramp through V_cr with direction fluctuation, 20 Hz.
    _, ramp_speeds, ramp_directions = generate(WindRecipe(
        duration=9.0, rate=20.0, speed_start=12.0, speed_end=24.0, turbulence_intensity=0.03,
        integral_time=5.0, direction_start=45.5, direction_end=45.5, direction_sigma_deg=0.5,
        seed=5))
    bad = [(math.nan, None), (-5.0, None), (None, 400.0), (None, math.nan), (math.inf, None)]
    probe = rh.Probe("probe_det")
    try:
        alerts = rh.wait_until_up(probe, node, ns)
        wind = rh.Wind(probe, ns)
        for v, d in zip(ramp_speeds, ramp_directions):
            wind.send(v, d)
            probe.spin_for(0.05)
        for v, d in bad:
            wind.send(v, d)
            probe.spin_for(0.05)
        # Silence > stale_timeout: the node's timer reports STALE.
        assert probe.spin_until(lambda: anemometer(alerts) == "STALE", stale_timeout + 4.0)
        for k in range(60):
            wind.send(20.0 + 0.1 * (k % 3), 45.5 + 0.4 * ((k % 2) - 0.5))
            probe.spin_for(0.05)
        assert probe.spin_until(lambda: anemometer(alerts) == "STALE", stale_timeout + 4.0)
        probe.spin_for(0.3)
    finally:
        probe.close()
        rc, _ = node.stop(signal.SIGINT)
    assert rc == 0, node.output()

    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64MultiArray

    report = ReadReport()
    by_topic = defaultdict(list)
    for msg in read_bag(recording, report):
        by_topic[msg.topic].append(msg)
    assert report.losses() == [] and report.summary, report.problem
    speed_topic, direction_topic = f"{ns}/wind/speed", f"{ns}/wind/direction"
    setup = replay_setup(params_file)  # the node's parameters: stays, settings, naming
    replayed = tmp_path / "replay.mcap"
    summary = replay_bag(recording, setup,
                         ReplayOptions(speed_topic=speed_topic, direction_topic=direction_topic,
                                       mcap_path=str(replayed)))
    out = defaultdict(list)
    for msg in read_bag(replayed, ReadReport()):
        out[msg.topic].append(msg)

    # Every published value, in order, bit for bit, at the same times, same counts; the
    # fleet message too.
    for topic in (*OUTPUT_TOPICS, FLEET_TOPIC):
        name = f"{ns}/{STAY}/{topic}" if topic != FLEET_TOPIC else f"{ns}/{FLEET_TOPIC}"
        # predicted_amplitude goes out only with an amplitude table (none here)
        assert bool(by_topic[name]) == (topic != "predicted_amplitude"), topic
        assert [(m.log_time, m.data) for m in out[name]] == [
            (m.log_time, m.data) for m in by_topic[name]], topic
    # The output rate: the stay values went out on a grid of 1 / output_rate s of sample
    # time and at once with every level change (a change at a speed sample is published at
    # that sample), not with every pair.
    fleet_times = [m.log_time for m in by_topic[f"{ns}/{FLEET_TOPIC}"]]
    assert [m.log_time for m in by_topic[f"{ns}/{STAY}/beta"]] == fleet_times
    speed_times = sorted(m.log_time for m in by_topic[speed_topic])
    change_times = {change_ns(c) for c in summary.changes if change_ns(c) in speed_times}
    assert change_times <= set(fleet_times)
    period_ns = int(round(NS_PER_S / output_rate))
    largest_step = max(b - a for a, b in zip(speed_times, speed_times[1:])
                       if b - a < stale_timeout * NS_PER_S)
    gaps = [b - a for a, b in zip(fleet_times, fleet_times[1:]) if b not in change_times]
    assert min(gaps) >= period_ns - largest_step
    assert summary.updates > 100 and len(fleet_times) < summary.updates / 3
    # The fleet message: one row per stay labelled by name, the per-stay topics' values
    # (nan where a topic was not published), the level code.
    fleet = [deserialize_message(m.data, Float64MultiArray)
             for m in by_topic[f"{ns}/{FLEET_TOPIC}"]]
    assert [(d.label, d.size, d.stride) for d in fleet[0].layout.dim] == [
        (f"stay: {STAY}", 1, len(FLEET_FIELDS)),
        ("field: " + ",".join(FLEET_FIELDS), len(FLEET_FIELDS), len(FLEET_FIELDS))]
    for topic in OUTPUT_TOPICS:
        column = FLEET_FIELDS.index(topic)
        published = {m.log_time: decode_scalar(m.data, m.type_name)
                     for m in by_topic[f"{ns}/{STAY}/{topic}"]}
        in_fleet = [published.get(t, math.nan) for t in fleet_times]
        assert bits(in_fleet) == bits(msg.data[FLEET_DATA_OFFSET + column]
                                      for msg in fleet), topic
    levels = [Level(int(msg.data[FLEET_DATA_OFFSET + FLEET_FIELDS.index("level")])).name
              for msg in fleet]
    # each message carries its sample time, which is the time it was recorded at
    assert [fleet_time_ns(msg.data) for msg in fleet] == fleet_times
    assert {msg.layout.data_offset for msg in fleet} == {FLEET_DATA_OFFSET}
    assert "ERROR" in levels and set(levels) <= {"OK", "WARN", "ERROR"}

    # Level changes: the recorded alerts (the timer's STALE included) equal the replay's,
    # times and reasons too.
    node_alerts = [json.loads(decode_string(m.data)) for m in by_topic[f"{ns}/alerts"]]
    node_changes = [c for a in node_alerts for c in a["changes"]]
    assert node_changes == summary.changes
    replay_alerts = [json.loads(decode_string(m.data)) for m in out[f"{ns}/alerts"]]
    assert [c for a in replay_alerts for c in a["changes"]] == summary.changes
    steps = stay_steps(summary)
    assert steps[0][0] == "STALE" and ("WARN", "ERROR") in steps
    to_stale = [s for s in steps if s[1] == "STALE"]
    assert len(to_stale) >= 2 and to_stale[-1] == ("ERROR", "STALE"), steps
    assert node_alerts[-1]["levels"] == {STAY: "STALE"}
    # The node reported both STALEs from its timer, alone in their alerts; the replay runs
    # the same timer (the recording's /diagnostics times), so every alert is the same
    # message: the same changes grouped the same way, the same levels.
    timer_alerts = [a for a in node_alerts
                    if a["changes"] and all(c["to"] == "STALE" for c in a["changes"])]
    assert len(timer_alerts) >= 2
    assert [m.data for m in out[f"{ns}/alerts"]] == [m.data for m in by_topic[f"{ns}/alerts"]]
    # /diagnostics: every array the node published, byte for byte at the same times.
    node_diagnostics = by_topic["/diagnostics"]
    assert len(node_diagnostics) > 20
    assert [(m.log_time, m.data) for m in out["/diagnostics"]] == [
        (m.log_time, m.data) for m in node_diagnostics]
    # Change times are sample times to the ns: a change at a speed sample's log time, a
    # STALE exactly stale_timeout after the last accepted sample before the silence.
    speed_ns = sorted(m.log_time for m in by_topic[speed_topic])
    stale_ns = int(round(stale_timeout * NS_PER_S))
    for c in node_changes:
        if c["to"] == "STALE":
            before = [t for t in speed_ns if t + stale_ns <= change_ns(c) + 1000]
            assert c["time"] == (before[-1] + stale_ns) / 1e9, c
        else:
            assert any(c["time"] == t / 1e9 for t in speed_ns), c
    # The bad values reached the recording and were rejected alike.
    assert summary.rejected.get("not_finite") == 3
    assert summary.rejected.get("negative_speed") == 1
    assert summary.rejected.get("direction_out_of_range") == 1


# ---------------------------------------------------------------------------
# 3. live play with /clock gives the replay's levels


def live_bag(path: Path, heartbeat_topic: str, speed_first: bool = False) -> Path:
    """~70 s of storm-like wind ramping through V_cr, a dropout and bad values, between
    heartbeat messages (before: so /clock flows while the node discovers the player;
    after: so sim time passes the final stale_timeout); ``speed_first``: each speed
    written before the direction of its stamp (as a per-topic recorder may)."""
    recipe = BagRecipe(
        WindRecipe(duration=70.0, rate=10.0, speed_start=10.0, speed_end=22.0,
                   ramp_duration=60.0, turbulence_intensity=0.03, integral_time=5.0,
                   direction_start=45.5, direction_end=45.5, direction_sigma_deg=0.3, seed=11),
        dropouts=((38.0, 8.0),),
        bad_values=tuple((20.0 + 0.05 * k, kind) for k, kind in enumerate(BAD_VALUE_KINDS)))
    events = bag_events(recipe)
    if speed_first:  # within each stamp, the speeds (sensor 0) before the directions
        events = sorted(events, key=lambda e: (e[0], e[1] != "speed"))
    start = int(round(recipe.start_time * NS_PER_S))
    beats = [(start + int(k * 0.5 * NS_PER_S), heartbeat_topic, f"beat {k}")
             for k in range(-60, 2 * 85)]
    return write_wind_bag(path, events, beats)


@pytest.mark.parametrize("speed_first", [False, True], ids=["direction_first", "speed_first"])
def test_live_play_with_clock_gives_the_replay_level_sequence(ros_env, model_path, tmp_path,
                                                              speed_first):
    """Played with /clock (sim time: a speed and the direction of its stamp arrive within
    one /clock step, so the node stamps them alike), the node's level sequence is the
    replay's, whichever of the two the bag writes first (pairing.py)."""
    from cable_gallop_ros.ros_tools import play_bag

    label = "live_s" if speed_first else "live"
    ns = namespace(label)
    bag = live_bag(tmp_path / "live.mcap", f"{ns}/heartbeat", speed_first)
    node, params_file = start_node(ros_env, tmp_path, label, model_path, window=10.0,
                                   stale_timeout=5.0, extra=("-p", "use_sim_time:=true"))
    stays, settings = stays_and_settings(params_file)
    summary = replay_bag(bag, ReplaySetup(stays, settings))
    expected = [(c["name"], c["from"], c["to"]) for c in summary.changes]
    assert ("seed_2c", "WARN", "ERROR") in expected and ("seed_2c", "STALE", "ERROR") in expected

    stop = threading.Event()
    played: dict = {}
    player = threading.Thread(target=lambda: played.update(play_bag(
        bag, rate=10.0, clock_rate=40.0, should_stop=stop.is_set,
        remap={SPEED_TOPIC: f"{ns}/wind/speed", DIRECTION_TOPIC: f"{ns}/wind/direction"})),
        daemon=True)
    probe = rh.Probe("probe_live")
    try:
        alerts = rh.wait_until_up(probe, node, ns)
        player.start()
        deadline = time.monotonic() + 30.0
        while player.is_alive() and time.monotonic() < deadline:
            probe.spin_for(0.05)
        assert not player.is_alive(), "play_bag did not finish within 30 s"
        probe.spin_until(lambda: anemometer(alerts) == "STALE", 5.0)
        probe.spin_for(0.2)
    finally:
        stop.set()
        if player.ident is not None:
            player.join(timeout=5.0)
        probe.close()
        node.stop(signal.SIGINT)
    assert played.get("published", 0) > 1000 and played["losses"] == []
    live = [(c["name"], c["from"], c["to"]) for a in alerts for c in a["changes"]]
    assert live == expected, f"live {live}\nreplay {expected}\n{node.output()[-2000:]}"


# ---------------------------------------------------------------------------
# 4. cable-gallop record


def test_record_command_stores_float_and_string_topics(ros_env, tmp_path):
    from std_msgs.msg import Float64, String

    ns = namespace("rec")
    float_topic, text_topic = f"{ns}/value", f"{ns}/text"
    output = tmp_path / "recorded.mcap"
    probe = rh.Probe("probe_rec")
    float_pub = probe.node.create_publisher(Float64, float_topic, 10)
    text_pub = probe.node.create_publisher(String, text_topic, 10)
    command = [sys.executable, "-m", "cable_gallop_ros.cli", "record", str(output),
               "--topics", float_topic, text_topic, "--duration", "3.0"]
    process = subprocess.Popen(command, env=ros_env, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    sent = 0
    try:
        deadline = time.monotonic() + 20.0
        while process.poll() is None and time.monotonic() < deadline:
            float_pub.publish(Float64(data=sent * 0.25 + 1e-3))
            text_pub.publish(String(data=f"message {sent}: ü"))
            sent += 1
            probe.spin_for(0.05)
    finally:
        if process.poll() is None:
            process.kill()
        stdout, stderr = process.communicate(timeout=10.0)
        probe.close()
    assert process.returncode == 0, stderr

    report = ReadReport()
    messages = list(read_bag(output, report))
    assert report.losses() == [] and report.summary
    assert report.topics == {float_topic: "std_msgs/msg/Float64",
                             text_topic: "std_msgs/msg/String"}
    floats = [decode_scalar(m.data, m.type_name) for m in messages if m.topic == float_topic]
    texts = [decode_string(m.data) for m in messages if m.topic == text_topic]
    assert len(floats) >= 20 and len(texts) >= 20
    # What was received is what was sent, in order, payloads intact (best effort: a
    # subsequence, normally all after discovery).
    sent_floats = [k * 0.25 + 1e-3 for k in range(sent)]
    sent_texts = [f"message {k}: ü" for k in range(sent)]
    float_index = [sent_floats.index(x) for x in floats]
    text_index = [sent_texts.index(x) for x in texts]
    assert float_index == sorted(set(float_index))
    assert text_index == sorted(set(text_index))
    assert all(a.log_time <= b.log_time for a, b in zip(messages, messages[1:]))
    assert f"{float_topic}: {len(floats)} messages" in stderr
    assert f"{text_topic}: {len(texts)} messages" in stderr


# ---------------------------------------------------------------------------
# 4. the demo: one JSON object with --json


def test_demo_json_prints_one_json_object_and_nothing_else(ros_env, tmp_path):
    bag = write_wind_bag(tmp_path / "short.mcap", bag_events(BagRecipe(WindRecipe(
        duration=12.0, rate=10.0, speed_start=12.0, speed_end=20.0, direction_start=45.5,
        direction_end=45.5, seed=3))))
    result = subprocess.run(
        [sys.executable, "-m", "cable_gallop_ros.cli", "demo", "--bag", str(bag), "--rate",
         "4", "--json", "-o", str(tmp_path / "m.json")],
        capture_output=True, text=True, timeout=120, check=False, env=ros_env, cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-3000:]
    summary = json.loads(result.stdout)  # the whole of stdout is one JSON document
    # The margins go out at the node's default output rate over the 12 s of bag time.
    assert summary["margin_messages"] >= 0.8 * 12.0 * BY_NAME["output_rate"].default
    # The two least margins are different quantities, named apart: over the direction
    # spread (the least_margin topic, as replay's least_margin) and at the mean direction.
    assert summary["least_margin"] <= summary["least_margin_mean_direction"]
    assert summary["messages_played"] == 2 * 121
