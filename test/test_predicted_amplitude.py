"""The predicted amplitude in the monitor (issue 26, item 5): with a model file's
amplitude table the level follows the limit cycle (ERROR past the onset or above the
amplitude limit, WARN while a stable cycle coexists, a subcritical ERROR held while the wind
falls until it is below the cycle's lowest speed); ``<stay>/predicted_amplitude`` goes out
on its topic, in the fleet message and in /diagnostics; the node's recording replays to the
same bytes. Without a table nothing changes (the other level tests).

The table here is made for the test (a subcritical branch: a cycle of 0.3 b from 14 m/s,
below the onset, growing past the limit at 18 m/s): the rule, not the branch, is under test
(test_postcritical.py computes branches and checks them by time integration).
"""

from __future__ import annotations

import dataclasses
import json
import math
import signal
from collections import defaultdict

import numpy as np
import pytest
import ros_helpers as rh
from test_replay import STAY, namespace, start_node

from cable_gallop_ros import model_file
from cable_gallop_ros.bag.encoding import decode_scalar, decode_string
from cable_gallop_ros.bag.reading import ReadReport, read_bag
from cable_gallop_ros.margin import MarginEvaluator
from cable_gallop_ros.mechanics.postcritical import AmplitudeTable
from cable_gallop_ros.monitor import (
    Level,
    MonitorSettings,
    StaySpec,
    WindMonitor,
    next_level,
    next_level_predicted,
)
from cable_gallop_ros.outputs import FLEET_DATA_OFFSET, FLEET_FIELDS, FLEET_TOPIC
from cable_gallop_ros.replay.engines import replay_bag
from cable_gallop_ros.replay.setup import ReplayOptions, replay_setup

WARN = MonitorSettings().warn_utilization
BAND = MonitorSettings().hysteresis
LIMIT = 0.5
FOLD = 14.0  # m/s: the test table's lowest cycle speed
SPEEDS = np.array([0.0, FOLD - 0.01, FOLD, 16.0, 18.0, 40.0])
AMPLITUDES = np.array([0.0, 0.0, 0.3, 0.4, 0.8, 1.0])


def branch_table() -> AmplitudeTable:
    """The same branch at every wind angle (two nodes over theta_r in [0, pi/2])."""
    return AmplitudeTable(
        theta_reduced=np.array([0.0, math.pi / 2]), speeds=SPEEDS.copy(),
        amplitude_ratio=np.vstack([AMPLITUDES, AMPLITUDES]),
        lowest_cycle_speed=np.array([FOLD, FOLD]), hopf_speed=np.array([15.7, 15.7]),
        hopf_type=("subcritical", "subcritical"), lyapunov_coefficient=np.array([1e-4, 1e-4]))


@pytest.fixture(scope="module")
def ros_env():
    pytest.importorskip("rclpy")
    with rh.private_graph(53) as env:
        yield env


@pytest.fixture(scope="module")
def table_model_path(seed_model, tmp_path_factory):
    path = tmp_path_factory.mktemp("table_model") / "seed_2c.table.model.json"
    model_file.save_model(dataclasses.replace(seed_model, amplitude_table=branch_table()), path)
    return path


@pytest.mark.parametrize(("previous", "utilization", "above", "amplitude", "expected"), [
    (Level.OK, 1.2, False, 0.0, Level.ERROR),        # the linear onset passed
    (Level.OK, 0.5, False, 0.6, Level.ERROR),        # a cycle above the limit coexists
    (Level.OK, 0.5, False, 0.3, Level.WARN),         # a small subcritical cycle coexists
    (Level.ERROR, 0.5, False, 0.3, Level.ERROR),     # falling on the subcritical branch
    (Level.ERROR, 0.5, False, 0.0, Level.OK),        # below the cycle's lowest speed
    (Level.OK, 0.5, True, 0.0, Level.OK),            # above a closed window, nothing moves
    (Level.OK, 0.5, True, 0.3, Level.WARN),          # above it with a coexisting cycle
    (Level.ERROR, 0.5, True, 0.3, Level.WARN),       # ... which is not held as ERROR
    (Level.OK, 0.5, True, 0.7, Level.ERROR),         # ... unless it exceeds the limit
    (Level.OK, 0.9, True, 0.0, Level.OK),            # near the window's top: the table
    (Level.WARN, 0.9, True, 0.0, Level.OK),          # ... decides above it
    (Level.STALE, 0.5, False, 0.3, Level.WARN),
], ids=["onset", "large-cycle", "small-cycle", "held", "released", "above-still",
        "above-cycle", "above-not-held", "above-large", "above-near-top",
        "above-near-top-falling", "from-stale"])
def test_the_rule(previous, utilization, above, amplitude, expected):
    got = next_level_predicted(previous, utilization, above, amplitude, LIMIT, WARN, BAND)
    assert got == expected
    # the array form (the batch path) gives the same code
    from cable_gallop_ros.monitor import _predicted_codes

    codes = _predicted_codes(np.array([int(previous)]), np.array([utilization]),
                             np.array([above]), np.array([amplitude]), np.array([LIMIT]),
                             WARN, BAND)
    assert int(codes[0]) == int(expected)


@pytest.mark.parametrize("previous", list(Level))
@pytest.mark.parametrize("utilization", [0.1, 0.76, 0.79, 0.8, 0.96, 1.0, 1.3])
@pytest.mark.parametrize("above", [False, True])
def test_without_an_amplitude_it_is_the_linear_rule(previous, utilization, above):
    assert next_level_predicted(previous, utilization, above, math.nan, LIMIT, WARN,
                                BAND) == next_level(previous, utilization, above, WARN, BAND)


def _ramp_monitor(evaluator: MarginEvaluator, direction_deg: float, speeds, batch_min: int):
    stays = [StaySpec(f"s{k}", evaluator, LIMIT) for k in range(3)]
    monitor = WindMonitor(stays, MonitorSettings(window=1.0), batch_min=batch_min)
    out = []
    for k, v in enumerate(speeds):
        t = k * 100_000_000
        monitor.on_direction(t, direction_deg)
        (update,) = monitor.on_speed(t, float(v))
        out.append((update.stays.columns(("level", "predicted_amplitude",
                                          "utilization")), update.changes,
                    update.wind.reference_speed))
    return out


def test_a_fall_on_the_subcritical_branch_holds_error_to_the_lowest_cycle_speed(seed_model):
    """A ramp up through the onset and back down at theta = 45.5 deg (V_cr about 15.7
    m/s): WARN from the cycle's lowest speed on the way up, ERROR at the onset, held all
    the way down while the cycle exists, OK below it; the stays evaluated one by one and
    as a batch give the same levels, amplitudes and change records."""
    model = dataclasses.replace(seed_model, amplitude_table=branch_table())
    evaluator = MarginEvaluator(model)
    direction = next(d for d in np.arange(0.0, 360.0, 0.5)  # theta = 45.5 deg
                     if abs(math.degrees(evaluator.theta_from_direction(math.radians(d)))
                            - 45.5) < 1e-9)
    critical = evaluator.evaluate(math.radians(45.5), 10.0).critical_speed
    assert FOLD < critical < 17.0
    up = np.linspace(10.0, 17.0, 71)
    speeds = np.concatenate([up, up[::-1]])
    single = _ramp_monitor(evaluator, direction, speeds, batch_min=10)
    batch = _ramp_monitor(evaluator, direction, speeds, batch_min=1)
    for (a, changes_a, _), (b, changes_b, _) in zip(single, batch):
        assert np.array_equal(a[:, :2], b[:, :2], equal_nan=True)
        assert [(c.name, c.level, c.reason) for c in changes_a] == [
            (c.name, c.level, c.reason) for c in changes_b]
    levels = [Level(int(columns[0, 0])) for columns, _, _ in single]
    amplitudes = [columns[0, 1] for columns, _, _ in single]
    mean = np.array([v for _, _, v in single])  # V over the 1 s window
    rising = np.arange(len(speeds)) < len(up)
    for k, level in enumerate(levels):
        if mean[k] >= critical:
            assert level == Level.ERROR, (k, mean[k])
        elif not rising[k] and mean[k] >= FOLD:
            assert level == Level.ERROR, (k, mean[k])  # held on the way down
        elif mean[k] >= FOLD:
            assert level == Level.WARN, (k, mean[k])
        assert amplitudes[k] == pytest.approx(np.interp(mean[k], SPEEDS, AMPLITUDES))
    assert levels[-1] != Level.ERROR
    text = [c.reason for _, changes, _ in single for c in changes if c.level == Level.ERROR]
    assert text and all("predicted amplitude" in t and f"limit {LIMIT:g} b" in t for t in text)


def test_the_node_publishes_the_predicted_amplitude_and_replays_it_bit_for_bit(
        ros_env, table_model_path, tmp_path):
    """Live: ``<stay>/predicted_amplitude`` on its topic (the table's value at the mean
    wind), in the fleet message's column and in /diagnostics; the level rule's changes in
    the alerts; the recording replayed offline gives the same bytes and changes."""
    label = "amp"
    ns = namespace(label)
    recording = tmp_path / "node.mcap"
    node, params_file = start_node(ros_env, tmp_path, label, table_model_path,
                                   diagnostics_period=0.2, record_path=str(recording),
                                   output_rate=4.0, window=1.0, stale_timeout=1.0)
    probe = rh.Probe("probe_amp")
    try:
        live_alerts = rh.wait_until_up(probe, node, ns)
        wind = rh.Wind(probe, ns)
        for v in [*np.linspace(12.0, 17.0, 60), *np.linspace(17.0, 12.0, 60)]:
            wind.send(float(v), 45.5)
            probe.spin_for(0.03)
        # the node's timer reports STALE after the last wind (the replay does too)
        assert probe.spin_until(lambda: live_alerts and live_alerts[-1]["anemometer"]
                                == "STALE", 5.0)
        probe.spin_for(0.3)
    finally:
        probe.close()
        rc, _ = node.stop(signal.SIGINT)
    assert rc == 0, node.output()

    by_topic = defaultdict(list)
    for msg in read_bag(recording, ReadReport()):
        by_topic[msg.topic].append(msg)
    published = [decode_scalar(m.data, m.type_name)
                 for m in by_topic[f"{ns}/{STAY}/predicted_amplitude"]]
    assert published and max(published) >= 0.3 and min(published) == 0.0
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64MultiArray

    fleet = [deserialize_message(m.data, Float64MultiArray)
             for m in by_topic[f"{ns}/{FLEET_TOPIC}"]]
    column = FLEET_DATA_OFFSET + FLEET_FIELDS.index("predicted_amplitude")
    assert [msg.data[column] for msg in fleet] == published
    alerts = [json.loads(decode_string(m.data)) for m in by_topic[f"{ns}/alerts"]]
    changes = [c for a in alerts for c in a["changes"] if c["name"] == STAY]
    # up through the cycle's lowest speed and the onset, down on the subcritical branch
    # (ERROR held to 14 m/s, where the linear rule alone would fall at 0.95 V_cr)
    assert [c["to"] for c in changes] == ["OK", "WARN", "ERROR", "WARN", "STALE"]
    fall = changes[-2]["reason"]
    assert "predicted amplitude 0.000 b" in fall and float(fall.split("V = ")[1][:5]) < FOLD
    diagnostics = [m for m in by_topic["/diagnostics"]]
    assert any(b"predicted amplitude / b [-]" in m.data for m in diagnostics)

    setup = replay_setup(params_file)
    replayed = tmp_path / "replay.mcap"
    summary = replay_bag(recording, setup, ReplayOptions(
        speed_topic=f"{ns}/wind/speed", direction_topic=f"{ns}/wind/direction",
        mcap_path=str(replayed)))
    out = defaultdict(list)
    for msg in read_bag(replayed, ReadReport()):
        out[msg.topic].append(msg)
    for topic in (f"{ns}/{STAY}/predicted_amplitude", f"{ns}/{STAY}/margin",
                  f"{ns}/{FLEET_TOPIC}"):
        assert [(m.log_time, m.data) for m in out[topic]] == [
            (m.log_time, m.data) for m in by_topic[topic]], topic
    node_changes = [c for a in alerts for c in a["changes"]]
    assert node_changes == summary.changes


def test_a_table_of_part_of_the_quadrant_says_nothing_of_the_rest():
    """A table built over 30-40 deg is nan outside those angles (never extrapolated:
    a negative amplitude would read as "no cycle", a large one as ERROR), linear inside."""
    full = branch_table()
    part = dataclasses.replace(full, theta_reduced=np.radians([30.0, 40.0]))
    got = part.lookup_many(np.radians([10.0, 30.0, 35.0, 40.0, 80.0]), 16.0)
    inside = np.interp(16.0, SPEEDS, AMPLITUDES)
    assert np.isnan(got[[0, 4]]).all() and np.allclose(got[1:4], inside)
    single = dataclasses.replace(full, theta_reduced=np.radians([45.0]),
                                 amplitude_ratio=full.amplitude_ratio[:1])
    assert math.isnan(single.lookup(math.radians(50.0), 16.0))
    assert single.lookup(math.radians(45.0), 16.0) == pytest.approx(inside)


def test_the_scalar_lookup_is_the_array_lookup_bit_for_bit():
    """The monitor's one-by-one path (lookup, plain floats) and its batch path
    (lookup_many) give the same amplitude to the bit, inside and outside the table."""
    rng = np.random.default_rng(1)
    thetas, speeds = rng.uniform(-7.0, 7.0, 2000), rng.uniform(-1.0, 45.0, 2000)
    full = branch_table()
    part = dataclasses.replace(full, theta_reduced=np.radians([30.0, 40.0]),
                               amplitude_ratio=np.vstack([AMPLITUDES, 2.0 * AMPLITUDES]))
    for table in (full, part):
        scalar = np.array([table.lookup(t, v) for t, v in zip(thetas, speeds)])
        batch = np.array([table.lookup_many(np.array([t]), v)[0]
                          for t, v in zip(thetas, speeds)])
        assert np.isfinite(scalar).any() and np.isnan(scalar).any()
        assert np.array_equal(scalar, batch, equal_nan=True)


def test_an_anemometer_outage_does_not_end_the_hold(seed_model):
    """ERROR above the onset at theta = 45.5 deg, then the wind stops (STALE) and comes
    back below the onset where the subcritical cycle still exists: the stay is ERROR
    again (the outage said nothing of the cable's motion), one by one as in a batch; below
    the cycle's lowest speed it falls."""
    model = dataclasses.replace(seed_model, amplitude_table=branch_table())
    evaluator = MarginEvaluator(model)
    direction = next(d for d in np.arange(0.0, 360.0, 0.5)
                     if abs(math.degrees(evaluator.theta_from_direction(math.radians(d)))
                            - 45.5) < 1e-9)
    critical = evaluator.evaluate(math.radians(45.5), 10.0).critical_speed
    below = (FOLD + critical) / 2.0
    runs = []
    for batch_min in (10, 1):
        stays = [StaySpec(f"s{k}", evaluator, LIMIT) for k in range(3)]
        monitor = WindMonitor(stays, MonitorSettings(window=1.0), batch_min=batch_min)
        levels = []
        for t, v in ((0, 17.0), (2 * 10**9, 17.0), (30 * 10**9, None), (31 * 10**9, below),
                     (33 * 10**9, below), (40 * 10**9, 10.0), (42 * 10**9, 10.0)):
            if v is None:
                monitor.check_stale(t)
                levels.append(monitor.levels["s0"])
                continue
            monitor.on_direction(t, direction)
            (update,) = monitor.on_speed(t, v)
            levels.append(Level(int(update.stays.columns(("level",))[0, 0])))
        runs.append(levels)
    assert runs[0] == runs[1]
    assert runs[0][:2] == [Level.ERROR, Level.ERROR] and runs[0][2] == Level.STALE
    assert runs[0][3:5] == [Level.ERROR, Level.ERROR]  # held after the outage
    assert runs[0][-1] != Level.ERROR  # below the cycle's lowest speed
