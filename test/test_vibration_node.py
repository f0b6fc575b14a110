"""Cable health from vibration in the node and the replay: the accelerometer parameters of
the one schema, the bundled vibration bags replayed through the session (storm raises the
amplitude level, the tension loss is flagged, calm is quiet, the onset bag's damping trend
gives an observed onset beside the model's V_cr), bad accelerometer input counted and never
raised, a live node without accelerometers, and the live node on a vibration bag played
into the graph, recorded, and replayed offline to the same health outputs bit for bit."""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import struct
import threading
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
import ros_helpers as rh
import yaml

from cable_gallop_ros import cli
from cable_gallop_ros.bag.encoding import IMU_TYPE, decode_imu_sample, encode_float64, encode_imu
from cable_gallop_ros.bag.reading import ReadReport, read_bag
from cable_gallop_ros.bag.writing import BagWriter
from cable_gallop_ros.dashboard.cdr import decode_fleet
from cable_gallop_ros.errors import UserError
from cable_gallop_ros.outputs import HEALTH_TOPICS
from cable_gallop_ros.parameters import ParameterError, load_parameters_file
from cable_gallop_ros.replay.engines import replay_bag
from cable_gallop_ros.replay.setup import ReplayOptions, replay_setup
from cable_gallop_ros.sensors.accelerometer import DEMAND_OUTPUTS
from cable_gallop_ros.vibration.stay import StayModel
from cable_gallop_ros.vibration_bags import VIBRATION_PRESETS, stay_config

STAY = "seed_2c"
BAGS = Path(__file__).resolve().parents[1] / "bags"
CABLE = "package://cable_gallop_ros/config/cables/seed_2c.yaml"
NS = 1_000_000_000
HEALTH_PREFIXES = tuple(p.split("/")[0] for p in HEALTH_TOPICS)


def vibration_params(path: Path, topic: str = "/seed_2c/accel", **accelerometer) -> Path:
    """config/monitor.yaml with the seed stay's accelerometer set (the bundled bags' sensor:
    2 Hz, s/l = 0.2, axes a1, a2, a3)."""
    values = {"topic": topic, "position": 0.2, "axis_map": "+a1,+a2,+a3", "rate": 2.0,
              "output_rate": 2.0} | accelerometer
    return rh.write_params(path, stays={STAY: {"cable_file": CABLE,
                                               "accelerometer": values}})


def replay_health(bag: Path, params: Path, **options):
    return replay_bag(bag, replay_setup(params), ReplayOptions(**options))


def health_messages(path: Path) -> list[tuple[str, int, bytes]]:
    """(topic, log time, CDR) of every health output of a recording, in file order."""
    return [(m.topic, m.log_time, m.data) for m in read_bag(path, ReadReport())
            if m.topic.split("/")[-2:][0] in HEALTH_PREFIXES
            or m.topic.rsplit("/", 1)[-1] in HEALTH_PREFIXES]


# ---------------------------------------------------------------------------
# Parameters


@pytest.mark.parametrize("accelerometer, words", [
    ({"axis_map": "+a1,+a1,+a3"}, "axis_map"),
    ({"axis_map": "x,y,z"}, "axis_map"),
    ({"rate": 2.0, "output_rate": 5.0}, "must not exceed"),
    ({"window": 8.0, "output_rate": 1.0}, "fewer than 64 samples"),
    ({"window": 30.0, "output_rate": 2.0}, "fewer than 64 samples"),
    ({"position": 1.0}, "out of range"),
    ({"rate": "fast"}, "must be a number"),
])
def test_bad_accelerometer_settings_are_refused_in_one_line_naming_the_parameter(
        tmp_path, accelerometer, words):
    params = vibration_params(tmp_path / "p.yaml", **accelerometer)
    with pytest.raises(ParameterError) as caught:
        load_parameters_file(params)
    text = str(caught.value)
    assert "\n" not in text and words in text
    assert f"stays.{STAY}.accelerometer." in text


def test_a_misspelt_accelerometer_parameter_is_refused(tmp_path):
    params = vibration_params(tmp_path / "p.yaml", windw=600.0)
    with pytest.raises(ParameterError, match=f"unknown parameter stays.{STAY}.accelerometer"
                       ".windw"):
        load_parameters_file(params)


def test_without_an_accelerometer_the_replay_reports_no_health(tmp_path):
    params = rh.write_params(tmp_path / "p.yaml")
    summary = replay_health(BAGS / "vibration_calm.mcap", params)
    assert "health" not in summary.to_json()
    assert "/seed_2c/accel" in summary.ignored_topics


# ---------------------------------------------------------------------------
# The bundled bags through the replay (the node's session, analysis at the cut)


@pytest.fixture(scope="module")
def bundled(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bundled")
    params = vibration_params(folder / "p.yaml")
    out = {}
    for name in ("calm", "tension_loss", "storm"):
        mcap = folder / f"{name}.mcap"
        summary = replay_health(BAGS / f"vibration_{name}.mcap", params, mcap_path=str(mcap))
        out[name] = (summary, mcap)
    return out


def vibration_changes(summary) -> list[dict]:
    return [c for c in summary.changes if c["name"] == f"{STAY}/vibration"]


def test_calm_is_quiet_and_reads_the_design_tension(bundled):
    summary, _ = bundled["calm"]
    health = summary.health[STAY]
    assert health["windows"] == 1 and health["worst_level"] == "OK"
    assert health["peak_amplitude_ratio"] < 0.4  # of a limit of 0.5 b
    assert abs(health["last"]["tension_change"]) < 0.01
    assert sum(health["input"]["rejected"].values()) == 0
    assert [c["to"] for c in vibration_changes(summary)] == ["OK"]


def test_the_storm_raises_the_amplitude_level(bundled):
    summary, mcap = bundled["storm"]
    health = summary.health[STAY]
    assert health["worst_level"] == "ERROR"
    assert health["peak_amplitude_ratio"] > 0.5  # the limit
    assert "tension" not in health["last"]  # galloping: the frequencies are not read
    assert any(c["to"] == "ERROR" and "amplitude" in c["reason"]
               for c in vibration_changes(summary))
    amplitudes = [struct.unpack_from("<d", data, 4)[0] for topic, _, data in
                  health_messages(mcap) if topic.endswith(f"{STAY}/amplitude_ratio")]
    assert len(amplitudes) == health["windows"] == 4
    assert max(amplitudes) == health["peak_amplitude_ratio"]


def test_the_tension_loss_is_flagged(bundled):
    summary, _ = bundled["tension_loss"]
    health = summary.health[STAY]
    assert -0.12 < health["last"]["tension_change"] < -0.08  # simulated: -10 %
    changes = vibration_changes(summary)
    assert changes and f"tension {100 * health['last']['tension_change']:+.2f}" in changes[
        -1]["reason"]


def test_health_outputs_are_numbers_on_the_documented_topics(bundled):
    _, mcap = bundled["calm"]
    messages = health_messages(mcap)
    topics = {topic for topic, _, _ in messages}
    expected = {f"/{STAY}/{p.format(label=label)}" for p in HEALTH_TOPICS
                for label in ("v1", "v2", "w1", "w2") if not p.startswith("observed_onset")
                and p not in DEMAND_OUTPUTS}
    assert topics == expected  # one window gives no trend: no onset; no design speed
    assert all(math.isfinite(struct.unpack_from("<d", data, 4)[0]) for _, _, data in messages)


# ---------------------------------------------------------------------------
# The onset bag: the damping trend extrapolated to an observed onset


ONSET_BAG = BAGS / "vibration_onset.mcap"


@pytest.fixture(scope="module")
def onset_identified() -> dict:
    """`cable-gallop identify bags/vibration_onset.mcap --json` (in this process)."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert cli.main(["identify", str(ONSET_BAG), "--json"]) == 0
    return json.loads(out.getvalue())


@pytest.fixture(scope="module")
def onset_v_cr() -> float:
    """The model's V_cr of the simulated stay at the recipe's mean direction [m/s]."""
    recipe = VIBRATION_PRESETS["onset"]
    stay = StayModel.build(stay_config(recipe))
    theta = math.radians(recipe.wind.direction_start)  # chord bearing 90 deg
    return stay.stability(theta).critical_point().speed


def model_line_onset(record: dict) -> float:
    """Where the weighted line through the *model's* v1 damping at the windows' winds
    (the measured sigmas as weights, as the trend fits the measured damping) reaches
    zero [m/s]: what the trend estimates on this stay."""
    series = record["series"]
    v = np.array([w["speed"] for w in series])
    z = np.array([w["model_damping_ratio"]["v1"] for w in series])
    weight = 1.0 / np.array([w["damping_sigma"]["v1"] for w in series]) ** 2
    design = np.stack([np.ones_like(v), v], axis=1)
    a, b = np.linalg.solve(design.T @ (weight[:, None] * design), design.T @ (weight * z))
    return float(-a / b)


def test_the_onset_bags_damping_trend_gives_the_onset_its_winds_give(onset_identified,
                                                                     onset_v_cr):
    """Two winds below V_cr (0.89 and 0.25 of it) in 3 h windows: v1 is identified in
    each, and the weighted line through its damping reaches zero within three standard
    deviations of where the same line through the model's damping does, with a standard
    deviation under a quarter of V_cr. The two winds lie in different coefficient sets'
    ranges (4 m/s: the smooth cylinder's subcritical drag, 14 m/s: the calibrated set), so
    that line is not the model's damping curve: its zero lies below V_cr. The trend's
    zero must lie within three of its standard deviations of the span from that zero to
    V_cr: the line through the model's damping is what an unbiased identification gives,
    and v1's damping at 14 m/s (0.0095 % in the model, a correlation time as long as the
    window) reads high (0.04-0.14 %, doc/vibration.md), which moves the zero up towards
    V_cr (15.80 +/- 0.48 m/s since the pair's members take their own direction's model,
    15.59 +/- 0.58 before, against 14.29 and 15.75); doc/vibration-method.md says when the
    trend is an onset."""
    record = onset_identified
    assert record["model_V_cr"] == pytest.approx(onset_v_cr, abs=0.05)  # the data's direction
    series = record["series"]
    assert record["windows_in_trend"] == len(series) == 8
    speeds = [w["speed"] for w in series]
    assert max(speeds) > 0.85 * onset_v_cr and min(speeds) < 0.3 * onset_v_cr
    for w in series:
        model = w["model_damping_ratio"]
        if w["speed"] > 12.6:  # the calibrated set: v1 is the critical mode
            assert model["v1"] == min(model.values())
        assert w["damping_ratio"]["v1"] is not None and w["damping_sigma"]["v1"] > 0.0
    onset = record["onset"]["v1"]
    assert onset["reason"] == "" and onset["points"] == 8
    assert math.isfinite(onset["speed"]) and onset["sigma"] > 0.0
    expected = model_line_onset(record)
    assert expected < onset_v_cr
    outside = max(expected - onset["speed"], onset["speed"] - onset_v_cr, 0.0)
    assert outside < 3.0 * onset["sigma"], (onset["speed"], expected, onset_v_cr)
    assert onset["sigma"] < 0.25 * onset_v_cr
    assert -onset["slope"] > 2.0 * onset["slope_sigma"]  # the falling trend is significant


def test_a_replay_of_the_onset_bag_records_that_onset_beside_the_models_v_cr(
        onset_identified, onset_v_cr, tmp_path):
    """The node's session (the offline replay) publishes observed_onset/v1 once the trend
    gives one, the number `identify` gives, beside critical_speed from the wind. The wind
    history of the node's stays takes the wind monitor's V, its mean over `window`; with
    window 0 that is each pair as `identify` takes it, and the onset is the same bit for
    bit (with the default 10 s it is 2.5e-4 m/s lower)."""
    params = vibration_params(tmp_path / "p.yaml", rate=1.0, output_rate=1.0,
                              window=10800.0, step=10800.0)
    document = yaml.safe_load(params.read_text(encoding="utf-8"))
    document[rh.NODE_KEY]["ros__parameters"].update(window=0.0, diagnostics_period=60.0)
    params.write_text(yaml.safe_dump(document, sort_keys=False), encoding="utf-8")
    mcap = tmp_path / "onset.mcap"
    summary = replay_health(ONSET_BAG, params, mcap_path=str(mcap))
    health = summary.health[STAY]
    assert health["windows"] == 8
    expected = onset_identified["onset"]["v1"]["speed"]
    onsets = [struct.unpack_from("<d", data, 4)[0] for topic, _, data in health_messages(mcap)
              if topic == f"/{STAY}/observed_onset/v1"]
    assert onsets and onsets[-1] == expected == health["last"]["observed_onset/v1"]
    assert all(math.isfinite(v) for v in onsets)
    v_cr = [struct.unpack_from("<d", m.data, 4)[0]
            for m in read_bag(mcap, ReadReport(), topics={f"/{STAY}/critical_speed"})]
    assert len(v_cr) > 1000
    assert sorted(v_cr)[len(v_cr) // 2] == pytest.approx(onset_v_cr, abs=0.1)
    # the criterion of the test above (the span from the model line's zero to V_cr)
    expected, sigma = model_line_onset(onset_identified), onset_identified["onset"]["v1"]["sigma"]
    assert max(expected - onsets[-1], onsets[-1] - onset_v_cr, 0.0) < 3.0 * sigma


# ---------------------------------------------------------------------------
# Bad input


def test_bad_accelerometer_samples_are_counted_by_reason_and_never_raise(tmp_path):
    bag = tmp_path / "bad.mcap"
    t0 = 1_700_000_000 * NS
    with BagWriter(bag) as writer:
        speed = writer.channel("/wind/speed", "std_msgs/msg/Float64", "sensor")
        direction = writer.channel("/wind/direction", "std_msgs/msg/Float64", "sensor")
        accel = writer.channel("/seed_2c/accel", IMU_TYPE, "sensor")
        for k in range(400):  # 200 s at 2 Hz
            t = t0 + k * NS // 2
            if k % 4 == 0:
                writer.write(speed, t, encode_float64(5.0))
                writer.write(direction, t, encode_float64(47.0))
            value = {10: math.nan, 11: math.inf, 12: 1e6}.get(k, 0.01 * math.sin(k))
            stamp = t - NS if k == 20 else t  # 20: backwards in time
            if k in (30, 31):
                writer.write(accel, t, b"\x00\x01\x00\x00garbage")  # malformed payloads
                continue
            writer.write(accel, t, encode_imu(stamp, "imu", (0.0, value, value), 1e-6))
    params = vibration_params(tmp_path / "p.yaml", window=60.0, step=60.0)
    summary = replay_health(bag, params)
    counts = summary.health[STAY]["input"]
    assert counts["malformed"] == 2
    assert counts["rejected"]["not_finite"] == 2
    assert counts["rejected"]["above_limit"] == 1
    assert counts["rejected"]["out_of_order"] == 1
    assert summary.health[STAY]["windows"] >= 2
    with pytest.raises(UserError):
        decode_imu_sample(b"\x00\x01\x00\x00garbage")


# ---------------------------------------------------------------------------
# The live node


@pytest.fixture(scope="module")
def ros_env():
    pytest.importorskip("rclpy")
    with rh.private_graph(91) as env:
        yield env


def test_accelerometer_parameters_are_declared_only_for_stays_that_give_one(ros_env,
                                                                           model_path):
    # Unused, they would cost 1000 stays about 0.8 s of start-up.
    from rclpy.parameter import Parameter

    from cable_gallop_ros.node import GallopMonitorNode

    overrides = [Parameter("stay_names", value=["north", "south"]),
                 Parameter("stays.north.model_file", value=str(model_path)),
                 Parameter("stays.south.model_file", value=str(model_path)),
                 Parameter("stays.north.accelerometer.topic", value="north/accel")]
    node = GallopMonitorNode(namespace=f"/declared{os.getpid()}",
                             parameter_overrides=overrides)
    try:
        assert node.has_parameter("stays.north.accelerometer.topic")
        assert node.has_parameter("stays.north.accelerometer.rate")  # the sensor's defaults
        assert not node.has_parameter("stays.south.accelerometer.topic")
        assert node.has_parameter("stays.south.model_file")
    finally:
        node.destroy_node()


@pytest.mark.parametrize("accelerometer", [None, {"topic": ""}],
                         ids=["no_block", "empty_topic"])
def test_a_live_node_without_accelerometers_publishes_margins_and_no_health(
        ros_env, probe, model_path, tmp_path, accelerometer):
    """Zero accelerometers (no accelerometer block, or config/monitor.yaml's empty
    topic): the node follows the wind as ever and has no vibration part at all: no health
    publishers, no Imu subscription, no vibration status, no vibration key in alerts."""
    from diagnostic_msgs.msg import DiagnosticArray

    ns = f"/nov{os.getpid()}_{'block' if accelerometer is None else 'empty'}"
    stay = {} if accelerometer is None else {"accelerometer": accelerometer}
    params = rh.write_params(tmp_path / "p.yaml", stays={STAY: stay}, window=0.0,
                             diagnostics_period=0.2)
    node = rh.NodeProcess(rh.node_command(params, ns, {STAY: model_path}), ros_env,
                          tmp_path, "noaccel")
    statuses = []
    probe.node.create_subscription(
        DiagnosticArray, "/diagnostics",
        lambda msg: statuses.extend(s.name for s in msg.status), 100)
    try:
        alerts = rh.wait_until_up(probe, node, ns)
        margins = rh.record_floats(probe, f"{ns}/{STAY}/margin")
        wind = rh.Wind(probe, ns)
        assert wind.feed_until(10.0, 45.0, lambda: len(margins) >= 3 and len(statuses) > 3), (
            node.output())
        assert all(math.isfinite(m) for m in margins)
        published = {name for name, _ in probe.node.get_publisher_names_and_types_by_node(
            "gallop_monitor", ns)}
        subscribed = probe.node.get_subscriber_names_and_types_by_node("gallop_monitor", ns)
    finally:
        rc, _ = node.stop()
    assert rc == 0, node.output()
    assert f"{ns}/{STAY}/margin" in published and f"{ns}/alerts" in published
    health = [t for t in published if t.startswith(f"{ns}/{STAY}/")
              and t.split(f"{ns}/{STAY}/", 1)[1].split("/")[0] in HEALTH_PREFIXES]
    assert health == [], health
    assert subscribed and not [t for t, types in subscribed if IMU_TYPE in types]
    assert not any(name.endswith(" vibration") for name in statuses), statuses
    assert all("vibration" not in alert for alert in alerts)


def bag_slice(source: Path, target: Path, start: float, end: float) -> Path:
    """Seconds ``start`` to ``end`` of a bag (from its first message), as a bag (same
    channels and QoS)."""
    messages = list(read_bag(source, ReadReport()))
    first = messages[0].log_time + int(start * NS)
    last = messages[0].log_time + int(end * NS)
    with BagWriter(target) as writer:
        channels = {}
        for m in messages:
            if not first <= m.log_time <= last:
                continue
            if m.topic not in channels:
                channels[m.topic] = writer.channel(m.topic, m.type_name, "sensor")
            writer.write(channels[m.topic], m.log_time, m.data)
    return target


def live_and_replayed(ros_env, tmp_path: Path, bag: Path, params: Path, windows: int,
                      rate: float = 100.0):
    """Play ``bag`` into a launched node (sim time, recording on) until it has published
    ``windows`` amplitudes, then replay its recording offline with the same parameters.

    Returns (summary of the replay, the node's recording, health messages by topic of
    the recording and of the replay's MCAP, [(t, data)] each, the alerts received live).
    """
    ns = f"/vn{os.getpid()}_{bag.stem}"
    recording = tmp_path / f"{bag.stem}_node.mcap"
    document = yaml.safe_load(params.read_text(encoding="utf-8"))
    document[rh.NODE_KEY]["ros__parameters"]["record_path"] = str(recording)
    # At 200x the accelerometer sends 200 samples a second: a stall of the shared machine
    # longer than the default 50-deep queue (0.25 s) would drop samples, and a gap restarts
    # the window. The comparison is of the windows the node analysed, whatever the queue.
    document[rh.NODE_KEY]["ros__parameters"]["input_queue_depth"] = 2000
    params.write_text(yaml.safe_dump(document, sort_keys=False), encoding="utf-8")
    node = rh.NodeProcess(rh.node_command(params, ns, {}, ("-p", "use_sim_time:=true")),
                          ros_env, tmp_path, bag.stem)
    probe = rh.Probe(f"probe_{bag.stem}")
    amplitudes = rh.record_floats(probe, f"{ns}/{STAY}/amplitude_ratio")
    alerts = rh.record_alerts(probe, ns)
    remap = {"/wind/speed": f"{ns}/wind/speed", "/wind/direction": f"{ns}/wind/direction",
             f"/{STAY}/accel": f"{ns}/{STAY}/accel"}
    try:
        assert probe.spin_until(lambda: bool(alerts), rh.STARTUP_TIMEOUT), node.output()
        assert "vibration" in alerts[-1]  # the initial state names the accelerometer stays
        rh.play_under_sim_time(probe, bag, remap, lambda: len(amplitudes) >= windows, rate)
    finally:
        probe.close()
        rc, _ = node.stop(timeout=rh.HEALTH_STOP_TIMEOUT)
    assert rc == 0, node.output()
    live = health_messages(recording)
    recorded = [struct.unpack_from("<d", data, 4)[0] for topic, _, data in live
                if topic.endswith("/amplitude_ratio")]
    assert len(recorded) >= windows, node.output()[-3000:]
    # what went out is what was recorded (the node publishes and records the window in
    # analysis when it stops, after the probe has left)
    assert recorded[:len(amplitudes)] == amplitudes and len(recorded) - len(amplitudes) <= 1
    replayed = tmp_path / f"{bag.stem}_replay.mcap"
    summary = replay_health(recording, params, mcap_path=str(replayed))
    assert summary.health[STAY]["windows"] == len(recorded)
    by_topic: dict[str, list] = defaultdict(list)
    for topic, t, data in live:
        by_topic[topic].append((t, data))
    again: dict[str, list] = defaultdict(list)
    for topic, t, data in health_messages(replayed):
        again[topic].append((t, data))
    return summary, recording, by_topic, again, alerts


def test_live_node_on_a_played_vibration_bag_and_its_offline_replay_agree_bit_for_bit(
        ros_env, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    bag = bag_slice(BAGS / "vibration_calm.mcap", tmp_path / "calm_20min.mcap", 0.0, 1200.0)
    # With a design speed the stay falls short of (test_damping_reserve): its demand and
    # reserve are published live as in the replay.
    params = vibration_params(tmp_path / "p.yaml", topic=f"{STAY}/accel", window=300.0,
                              step=150.0, design_speed=25.0)
    # (1200 - 300) / 150 + 1 = 7 windows, less any the clock's start cost.
    _, recording, live, replayed, alerts = live_and_replayed(ros_env, tmp_path, bag, params,
                                                             6)
    # The node's /diagnostics carry the vibration status with its input counters.
    arrays = [deserialize_message(m.data, DiagnosticArray)
              for m in read_bag(recording, topics={"/diagnostics"})]
    vibration = [s for a in arrays for s in a.status if s.name.endswith(f"{STAY} vibration")]
    assert vibration, "no vibration status"
    values = {kv.key: kv.value for kv in vibration[-1].values}
    assert int(values["accepted samples"]) > 2000 and values["windows dropped"] == "0"
    # Five-minute windows identify the in-plane modes (w1 at 0.085 Hz needs longer).
    assert {t for t in live if "/frequency/" in t}, sorted(live)
    assert {t for t in live if "/damping_reserve/" in t}, sorted(live)
    assert len(live[f"{recording_ns(live)}/{STAY}/damping_demand/w2"]) >= 6
    assert values["damping reserve"] == "WARN" and "damping demand w2 [%]" in values
    assert any(c["name"] == f"{STAY}/vibration" and c["to"] == "WARN"
               and "not enough for V_design" in c["reason"] for a in alerts
               for c in a["changes"])
    assert replayed == live  # every health value, bit for bit, at the same log times
    # the fleet messages too, whose last column is the reserve (shown from a step after
    # each window: the same rows live and replayed)
    fleet = [[(m.log_time, m.data) for m in read_bag(path) if m.topic.endswith("/fleet")]
             for path in (recording, tmp_path / f"{bag.stem}_replay.mcap")]
    assert fleet[0] and fleet[0] == fleet[1]
    assert values["fleet reserve late windows"] == "0"
    # every window's outputs at the sample that cut it: the recording in log-time order
    report = ReadReport()
    assert list(read_bag(recording, report)) and report.non_monotonic == 0
    reserve = [decode_fleet(data).data[-1] for _, data in fleet[0]]
    assert math.isnan(reserve[0]) and reserve[-1] < 0.0


def test_a_live_node_takes_eight_accelerometers_at_100_hz_and_its_replay_agrees(
        ros_env, tmp_path):
    """Eight stays' accelerometers at 100 Hz on the wall clock (800 Imu messages a second,
    the sensor intake's polled path) for 15 s: every message sent is handled, or counted
    lost from the sequence numbers (none unexplained), the windows are cut live, and the
    replay of the node's recording publishes the same health values bit for bit."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import qos_profile_sensor_data
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Imu
    from std_msgs.msg import Float64

    names = [f"S{k}" for k in range(8)]
    ns = f"/vn{os.getpid()}_100hz"
    recording = tmp_path / "fast_node.mcap"
    accelerometer = {"position": 0.2, "axis_map": "+a1,+a2,+a3", "rate": 100.0,
                     "output_rate": 10.0, "window": 8.0, "step": 2.0}
    params = rh.write_params(
        tmp_path / "fast.yaml", record_path=str(recording),
        stays={name: {"cable_file": CABLE, "accelerometer": accelerometer | {
            "topic": f"{name}/accel"}} for name in names})
    node = rh.NodeProcess(rh.node_command(params, ns, {}), ros_env, tmp_path, "fast")
    probe = rh.Probe("probe_100hz")
    alerts = rh.record_alerts(probe, ns)
    diagnostics = probe.record(DiagnosticArray, "/diagnostics", 50)  # the node's own too
    accels = [probe.node.create_publisher(Imu, f"{ns}/{name}/accel", qos_profile_sensor_data)
              for name in names]
    speed = probe.node.create_publisher(Float64, f"{ns}/wind/speed", 10)
    direction = probe.node.create_publisher(Float64, f"{ns}/wind/direction", 10)
    samples, period = 1500, 0.01
    rng = np.random.default_rng(7)
    try:
        assert probe.spin_until(lambda: bool(alerts), rh.STARTUP_TIMEOUT), node.output()
        assert probe.spin_until(lambda: all(p.get_subscription_count() for p in accels),
                                rh.STARTUP_TIMEOUT), node.output()
        start_ns, start = time.time_ns(), time.monotonic()
        for k in range(samples):
            # header stamps on the sampling grid: the recording tells which were received
            stamp = start_ns + int(k * period * 1e9)
            for j, publisher in enumerate(accels):
                wave = 0.02 * math.sin(2 * math.pi * 0.9 * k * period + j)
                publisher.publish(encode_imu(stamp, "imu", (
                    wave + 0.005 * rng.standard_normal(), 0.004 * rng.standard_normal(),
                    9.81 + 0.004 * rng.standard_normal()), 1e-6))
            if k % 100 == 0:
                direction.publish(Float64(data=270.0))
                speed.publish(Float64(data=10.0))
            probe.spin_for(max(0.0, start + (k + 1) * period - time.monotonic()))
        probe.spin_for(2.5)  # a /diagnostics array after the last sample
    finally:
        probe.close()
        rc, _ = node.stop(timeout=rh.HEALTH_STOP_TIMEOUT)
    assert rc == 0, node.output()
    received: dict[str, list[int]] = defaultdict(list)
    for m in read_bag(recording, ReadReport()):
        if m.topic.endswith("/accel"):
            received[m.topic.split("/")[-2]].append(
                round((decode_imu_sample(m.data)[0] - start_ns) / (period * 1e9)))
    arrays = [deserialize_message(m.data, DiagnosticArray)
              for m in read_bag(recording, topics={"/diagnostics"})]
    statuses = {s.name: {kv.key: kv.value for kv in s.values} for a in arrays for s in a.status}
    for name in names:
        got = received[name]
        assert got == sorted(set(got)) and len(got) > 0.9 * samples, (name, len(got))
        missing_inside = got[-1] - got[0] + 1 - len(got)
        values = statuses[f"gallop_monitor: {name} vibration"]
        assert int(values["lost (sequence gaps)"]) == missing_inside, (name, values)
        assert int(values["accepted samples"]) == len(got)
    # the node's own statuses go out on the steady timer, not into the recording: the
    # last one received, a second or more after the last sample
    transport = [{kv.key: kv.value for kv in s.values} for a in diagnostics
                 for s in a.status if s.name == "gallop_monitor: input transport"][-1]
    assert int(transport["received accelerometer messages"]) == sum(map(len, received.values()))
    live = health_messages(recording)
    assert sum(1 for topic, _, _ in live if topic.endswith("/amplitude_ratio")) >= 2 * len(names)
    replayed = tmp_path / "fast_replay.mcap"
    replay_health(recording, params, mcap_path=str(replayed))
    assert health_messages(replayed) == live


def recording_ns(messages: dict[str, list]) -> str:
    """The node's namespace in the topics of ``messages``."""
    return next(iter(messages)).split(f"/{STAY}/")[0]


def _last_value(messages: dict[str, list], suffix: str) -> float:
    (topic,) = [t for t in messages if t.endswith(f"{STAY}/{suffix}")]
    return struct.unpack_from("<d", messages[topic][-1][1], 4)[0]


def test_live_node_on_the_galloping_storm_raises_error_as_its_replay(ros_env, tmp_path):
    """The last hour of the storm (mean wind 20 m/s, beyond V_cr): the amplitude level
    goes to ERROR live, and the replay of the node's recording gives every health value
    bit for bit."""
    bag = bag_slice(BAGS / "vibration_storm.mcap", tmp_path / "storm_end.mcap", 9000.0,
                    12600.0)
    params = vibration_params(tmp_path / "p.yaml", topic=f"{STAY}/accel", window=1200.0,
                              step=600.0)
    summary, _, live, replayed, alerts = live_and_replayed(ros_env, tmp_path, bag, params,
                                                           4, rate=200.0)
    assert replayed == live
    assert _last_value(live, "amplitude_ratio") > 0.5  # of b: beyond the limit
    assert alerts[-1]["vibration"] == {STAY: "ERROR"}
    assert any(c["name"] == f"{STAY}/vibration" and c["to"] == "ERROR"
               and "amplitude" in c["reason"] for a in alerts for c in a["changes"])
    assert summary.health[STAY]["worst_level"] == "ERROR"


def test_live_node_finds_the_tension_loss_as_its_replay(ros_env, tmp_path):
    """An hour and a half of the stay with 10 % less tension, 1 h windows every 30 min
    (the second one ends 100 s before the slice does): the live node reports the loss,
    and the replay of its recording gives every health value bit for bit."""
    bag = bag_slice(BAGS / "vibration_tension_loss.mcap", tmp_path / "loss_90min.mcap", 0.0,
                    5500.0)
    params = vibration_params(tmp_path / "p.yaml", topic=f"{STAY}/accel", window=3600.0,
                              step=1800.0)
    _, _, live, replayed, _ = live_and_replayed(ros_env, tmp_path, bag, params, 2,
                                                rate=200.0)
    assert replayed == live
    assert -0.12 < _last_value(live, "tension_change") < -0.08  # simulated: -10 %


# ---------------------------------------------------------------------------
# The analysis worker of the node


class SlowHealth:
    """A FleetHealth stand-in whose analysis waits for a gate (and fails on job "bad")."""

    def __init__(self) -> None:
        self.gate = threading.Event()
        self.started = threading.Event()

    def analyse(self, entry, job):
        self.started.set()
        assert self.gate.wait(10.0)
        if job == "bad":
            raise ValueError("a broken window")
        return f"{entry.name}:{job}"


def test_the_worker_drops_and_counts_windows_when_full_and_keeps_their_order():
    from cable_gallop_ros.vibration.fleet import AnalysisWorker, StayHealth

    health = SlowHealth()
    notified = threading.Semaphore(0)
    worker = AnalysisWorker(health, 2, notified.release)
    a, b = (StayHealth(name, f"{name}/accel", None, 0.05) for name in ("a", "b"))
    try:
        assert worker.submit(a, "w0", 10)
        assert health.started.wait(5.0)  # the worker holds w0: two may wait
        assert worker.submit(b, "w1", 20) and worker.submit(a, "bad", 30)
        assert not worker.submit(b, "w3", 40)  # full: dropped, counted, not blocking
        assert (a.dropped, b.dropped) == (0, 1)
        health.gate.set()
        for _ in range(3):
            assert notified.acquire(timeout=5.0)
        results = worker.take()
    finally:
        health.gate.set()
        worker.stop()
    assert [(e.name, r, t) for e, r, t, _ in results] == [
        ("a", "a:w0", 10), ("b", "b:w1", 20), ("a", None, 30)]
    assert "ValueError: a broken window" in results[-1][3]  # a failure is reported
    assert worker.take() == []



def test_the_worker_can_be_waited_for_a_result():
    """wait_result returns True as soon as a result can be taken, False after its timeout
    (the node's fleet message waits so for a window it must show, then goes on)."""
    from cable_gallop_ros.vibration.fleet import AnalysisWorker, StayHealth

    health = SlowHealth()
    worker = AnalysisWorker(health, 2, lambda: None)
    a = StayHealth("a", "a/accel", None, 0.05)
    try:
        assert worker.submit(a, "w0", 10)
        assert health.started.wait(5.0)
        assert not worker.wait_result(0.05)  # still analysing
        threading.Timer(0.1, health.gate.set).start()
        assert worker.wait_result(5.0)
        assert [r for _, r, _, _ in worker.take()] == ["a:w0"]
    finally:
        health.gate.set()
        worker.stop()


class _FakeNode:
    """The node's window bookkeeping (_in_flight, _publish_done, _catch_up,
    _stop_health) on a stand-in: a worker, a recorder, a session that records each
    window's health at its cut."""

    def __init__(self, worker, recorder) -> None:
        from cable_gallop_ros import node as node_module

        self._node = node_module.GallopMonitorNode
        self._worker, self._recorder, self._in_flight = worker, recorder, {}
        self.session = self
        self.finished = []

    def finish(self, entry, result, t_ns) -> None:
        self.finished.append(t_ns)
        self._recorder.record_health(entry.name, [("tension", float(t_ns))], t_ns)

    def get_logger(self):
        return None

    def _publish_done(self) -> None:
        self._node._publish_done(self)

    def catch_up(self, t_ns: int) -> None:
        self._node._catch_up(self, t_ns)

    def stop(self) -> None:
        self._node._stop_health(self)

    def submit(self, entry, job, t_ns: int, due: int | None = None) -> bool:
        if not self._worker.submit(entry, job, t_ns):
            return False
        self._in_flight[(entry.key, t_ns)] = [due, self._recorder.reserve_window(t_ns)]
        return True


def test_stopping_with_windows_waiting_records_the_one_analysed_at_its_place(tmp_path):
    """A stop with a full queue: the window in analysis is applied and recorded at its
    cut, the waiting ones are dropped (their places closed empty), and the recording
    stays in log-time order."""
    from cable_gallop_ros.recording import OutputRecorder
    from cable_gallop_ros.vibration.fleet import AnalysisWorker, StayHealth

    health = SlowHealth()
    worker = AnalysisWorker(health, 2, lambda: None)
    recorder = OutputRecorder(tmp_path / "r.mcap", "/m")
    node = _FakeNode(worker, recorder)
    a = StayHealth("a", "a/accel", None, 0.05)
    for k, t in enumerate((10, 20, 30)):
        recorder.record_input("/m/a/accel", "std_msgs/msg/Float64", encode_float64(t), t)
        assert node.submit(a, f"w{k}", t)
        if k == 0:
            assert health.started.wait(5.0)  # w0 in analysis, w1 and w2 waiting
    recorder.record_input("/m/a/accel", "std_msgs/msg/Float64", encode_float64(40), 40)
    threading.Timer(0.2, health.gate.set).start()
    node.stop()
    recorder.close()
    report = ReadReport()
    messages = [(m.topic, m.log_time) for m in read_bag(tmp_path / "r.mcap", report)]
    assert node.finished == [10] and node._in_flight == {}
    assert messages == [("/m/a/accel", 10), ("/m/a/tension", 10), ("/m/a/accel", 20),
                        ("/m/a/accel", 30), ("/m/a/accel", 40)]
    assert report.non_monotonic == 0


def test_a_fleet_message_waits_for_a_due_window_once(tmp_path, monkeypatch):
    """The fleet message due after a window's step waits for its analysis; one that
    comes in time is applied first; after a wait in vain the window is late and the
    following messages do not wait for it again."""
    import time

    from cable_gallop_ros import node as node_module
    from cable_gallop_ros.recording import OutputRecorder
    from cable_gallop_ros.vibration.fleet import AnalysisWorker, StayHealth

    monkeypatch.setattr(node_module, "CATCH_UP_TIMEOUT", 0.3)
    health = SlowHealth()
    worker = AnalysisWorker(health, 4, lambda: None)
    node = _FakeNode(worker, OutputRecorder(tmp_path / "r.mcap", "/m"))
    a = StayHealth("a", "a/accel", None, 0.05)
    try:
        assert node.submit(a, "w0", 10, due=100)
        node.catch_up(50)  # not due yet: no wait
        assert node.finished == [] and not health.gate.is_set()
        threading.Timer(0.1, health.gate.set).start()
        node.catch_up(100)  # due: waits for it, applies it
        assert node.finished == [10]
        health.gate.clear()
        assert node.submit(a, "w1", 20, due=110)
        started = time.monotonic()
        for t in (200, 300, 400):
            node.catch_up(t)
        waited = time.monotonic() - started
        assert 0.25 < waited < 0.6  # one timeout, not three
        assert node._in_flight[(a.key, 20)][0] is None  # late: not waited for again
    finally:
        health.gate.set()
        worker.stop()


def test_a_sensors_lost_messages_are_counted_from_its_publishers_sequence_numbers():
    """The node's shedding under load (the input queue full, the oldest dropped) and losses
    on the way show as gaps in the publisher's sequence numbers: counted per sensor while
    one publisher feeds the topic, afresh after a restarted publisher (the wind inputs'
    rule)."""
    from types import SimpleNamespace

    from cable_gallop_ros import node as node_module

    gap = node_module.GallopMonitorNode._sequence_gap
    node = SimpleNamespace(_input_publishers={}, _sequence={}, _last_loss_ns=None)
    one = SimpleNamespace(get_publisher_count=lambda: 1)
    lost = [gap(node, "a", {"publication_sequence_number": n}, one)
            for n in (1, 2, 3, 7, 8, 2, 3, 10)]
    assert lost == [0, 0, 0, 3, 0, 0, 0, 6] and node._last_loss_ns is not None
    assert gap(node, "b", {}, one) == 0  # no sequence number: nothing to say
    two = SimpleNamespace(get_publisher_count=lambda: 2)
    assert [gap(node, "c", {"publication_sequence_number": n}, two) for n in (1, 5)] == [0, 0]
