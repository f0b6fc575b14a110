"""Several accelerometers on one stay (``stays.<stay>.accelerometer.*``,
``accelerometer_2.*`` ...): the configuration errors in one line; two simulated sensors at
different s/l (the same cable motion, seen at another position with another axis map)
pooled into frequencies within each sensor's uncertainty and a smaller sigma; one sensor
alone published exactly as before; a silent sensor that holds nothing back and is named on
the stay's status; and the live node on a two-sensor bag replayed offline to the same
health outputs bit for bit."""

from __future__ import annotations

import dataclasses
import math
import os
import struct
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
import ros_helpers as rh
import yaml

from cable_gallop_ros.bag.reading import ReadReport, read_bag
from cable_gallop_ros.parameters import ParameterError, load_parameters_file, stay_defaults
from cable_gallop_ros.replay.engines import replay_bag
from cable_gallop_ros.replay.setup import ReplayOptions, replay_setup

STAY = "seed_2c"
BAGS = Path(__file__).resolve().parents[1] / "bags"
CABLE = "package://cable_gallop_ros/config/cables/seed_2c.yaml"
FIRST = {"topic": "/seed_2c/accel", "position": 0.2, "axis_map": "+a1,+a2,+a3",
         "rate": 2.0, "output_rate": 2.0, "window": 300.0, "step": 150.0}
SECOND = FIRST | {"topic": "/seed_2c/accel_2", "position": 0.35, "axis_map": "+a1,+a3,-a2"}
NS = 1_000_000_000


def params_file(path: Path, **sensors: dict) -> Path:
    """config/monitor.yaml with the seed stay and these accelerometer blocks
    (``accelerometer=...``, ``accelerometer_2=...``)."""
    return rh.write_params(path, stays={STAY: {"cable_file": CABLE, **sensors}})


def replay(bag: Path, params: Path, **options):
    return replay_bag(bag, replay_setup(params), ReplayOptions(**options))


def health_messages(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    """{topic under the stay: [(log time, CDR)]} of every std_msgs/Float64 health output of
    a recording (whatever its namespace)."""
    out: dict[str, list] = defaultdict(list)
    for m in read_bag(path, ReadReport()):
        _, found, under = m.topic.partition(f"/{STAY}/")
        if found and m.type_name == "std_msgs/msg/Float64" and under.split("/")[0] in (
                "frequency", "measured_damping", "tension", "tension_change",
                "amplitude_ratio", "observed_onset", "accelerometer", "accelerometer_2",
                "accelerometer_3"):
            out[f"/{STAY}/{under}"].append((m.log_time, m.data))
    return dict(out)


def value(data: bytes) -> float:
    return struct.unpack_from("<d", data, 4)[0]


# ---------------------------------------------------------------------------
# Configuration


@pytest.mark.parametrize("sensors, words", [
    ({"accelerometer_2": SECOND}, "accelerometer_2.topic is set but stays.seed_2c."
                                  "accelerometer.topic is not"),
    ({"accelerometer": FIRST, "accelerometer_3": SECOND | {"topic": "/c"}},
     "accelerometer_3.topic is set but stays.seed_2c.accelerometer_2.topic is not"),
    ({"accelerometer": FIRST, "accelerometer_2": SECOND | {"topic": FIRST["topic"]}},
     "is also stays.seed_2c.accelerometer.topic"),
    ({"accelerometer": FIRST, "accelerometer_2": SECOND | {"axis_map": "+a2,+a2,+a3"}},
     "stays.seed_2c.accelerometer_2.axis_map"),
    ({"accelerometer": FIRST, "accelerometer_5": SECOND}, "unknown parameter"),
])
def test_bad_combinations_of_accelerometers_are_one_line_errors(tmp_path, sensors, words):
    with pytest.raises(ParameterError) as caught:
        load_parameters_file(params_file(tmp_path / "p.yaml", **sensors))
    assert "\n" not in str(caught.value) and words in str(caught.value)


def test_two_stays_on_one_accelerometer_topic_are_a_one_line_error(tmp_path):
    from cable_gallop_ros.errors import InputError
    from cable_gallop_ros.vibration.fleet import FleetHealth

    stay = {"cable_file": CABLE, "accelerometer": FIRST}
    params = rh.write_params(tmp_path / "p.yaml", stays={STAY: stay, "other": stay})
    setup = replay_setup(params)  # each stay's parameters are fine alone
    with pytest.raises(InputError) as caught:
        FleetHealth(setup.stays, setup.parameters)
    assert "\n" not in str(caught.value)
    assert "stays.other.accelerometer.topic = '/seed_2c/accel' is also stays.seed_2c" in str(
        caught.value)


# ---------------------------------------------------------------------------
# Two simulated sensors on one stay


@pytest.fixture(scope="module")
def two_sensors(tmp_path_factory, calm_record):
    """20 minutes of the calm preset seen by two sensors (s/l 0.2 and 0.35, the second
    with its y and z axes on a3 and -a2): the simulations, the stay and their bag. The
    first is conftest's calm record (simulated once per session)."""
    from cable_gallop_ros.vibration.simulate import AccelerometerSpec
    from cable_gallop_ros.vibration_bags import simulate_recipe, write_vibration_bag

    recipe, stay, first_result = calm_record
    second = dataclasses.replace(recipe, sensor=dataclasses.replace(
        recipe.sensor, position=SECOND["position"],
        axis_map=tuple(SECOND["axis_map"].split(","))))
    assert isinstance(second.sensor, AccelerometerSpec)
    _, second_result = simulate_recipe(second)
    bag = tmp_path_factory.mktemp("two") / "two.mcap"
    write_vibration_bag(bag, recipe, result=first_result,
                        more=((SECOND["topic"], second_result),))
    return recipe, stay, (first_result, second_result), bag


def window_results(stay, times, readings, sensor: dict):
    """The health results of one sensor's windows (stamps [ns], readings (3, k) [m/s^2];
    no wind), with the accelerometer parameters ``sensor`` over the defaults."""
    from cable_gallop_ros.vibration.fleet import health_settings
    from cable_gallop_ros.vibration.health import StayHealthMonitor

    values = stay_defaults() | {f"accelerometer.{k}": v for k, v in sensor.items()}
    monitor = StayHealthMonitor(stay, health_settings(STAY, values))
    out = []
    for t, (x, y, z) in zip(np.asarray(times).tolist(), np.asarray(readings).T.tolist()):
        found = monitor.on_sample(t, x, y, z)
        if found is not None:
            out.append(found)
    return out


def simulated(recipe, result) -> tuple[np.ndarray, np.ndarray]:
    """(stamps [ns], readings) of a simulation, as the bag has them."""
    return (int(round(recipe.start_time * NS)) + np.round(result.sample_times * NS).astype(
        np.int64), result.readings)


@pytest.fixture(scope="module")
def calm_window():
    """The bundled calm bag (3 h, one sensor): its stay and its one 3 h window's result."""
    from cable_gallop_ros.vibration.stay import StayModel
    from cable_gallop_ros.vibration_bags import read_vibration_bag, stay_config

    data = read_vibration_bag(BAGS / "vibration_calm.mcap")
    stay = StayModel.build(stay_config(data.recipe), data.recipe.modes)
    times, readings, _ = data.accel[f"/{STAY}/accel"]
    results = window_results(stay, times, readings, {"topic": "/a", "rate": 2.0,
                                                     "output_rate": 2.0})
    assert len(results) == 1 and results[0].tension is not None
    return stay, results[0]


def test_two_sensors_pool_into_each_ones_frequencies_with_a_smaller_sigma(two_sensors):
    from cable_gallop_ros.vibration.fleet import combine_windows

    recipe, stay, (first, second), _ = two_sensors
    ones = window_results(stay, *simulated(recipe, first), FIRST)
    twos = window_results(stay, *simulated(recipe, second), SECOND)
    assert len(ones) == len(twos) == 7  # (1200 - 300) / 150 + 1
    compared = 0
    for a, b in zip(ones, twos):
        assert a.window.end_ns == b.window.end_ns
        both = combine_windows(stay, [("accelerometer", a), ("accelerometer_2", b)], 0.05)
        for label, (f, sigma) in both.frequency.items():
            ma, mb = a.window.modes[label], b.window.modes[label]
            if not (ma.identified and mb.identified):
                continue
            compared += 1
            for single in (ma, mb):
                assert abs(f - single.frequency) <= 2.0 * single.frequency_sigma, label
            assert sigma < min(ma.frequency_sigma, mb.frequency_sigma), label
            assert min(ma.frequency, mb.frequency) <= f <= max(ma.frequency, mb.frequency)
        assert both.amplitude["accelerometer_2"] == max(
            m.amplitude_ratio for m in b.window.response.modes.values())
    assert compared >= 7  # modes identified by both sensors in several windows


def test_one_sensor_alone_is_published_exactly_as_its_own_window(two_sensors, calm_window):
    from cable_gallop_ros.vibration.fleet import (
        combine_windows,
        combined_values,
        health_level,
        health_values,
    )

    recipe, stay, (first, _), _ = two_sensors
    results = window_results(stay, *simulated(recipe, first), FIRST) + [calm_window[1]]
    for result in results:
        alone = combine_windows(stay, [("accelerometer", result)], 0.05)
        labels = tuple(stay.labels)
        assert combined_values(alone, labels, False) == health_values(result, labels)
        assert (alone.level, alone.reason) == health_level(result, 0.05)
        assert alone.tension is result.tension


def test_the_tension_of_two_sensors_is_inverted_from_their_pooled_frequencies(calm_window):
    from cable_gallop_ros.vibration.fleet import combine_windows

    stay, result = calm_window
    # The same record on two topics: the pooled frequencies are the sensor's with
    # sigma / sqrt(2), so the tension is the sensor's, with a smaller uncertainty.
    both = combine_windows(stay, [("accelerometer", result), ("accelerometer_2", result)],
                           0.05)
    single = result.tension
    assert both.tension is not None and both.tension is not single
    assert both.tension.tension == pytest.approx(single.tension, rel=1e-9)
    assert both.tension.tension_change_sigma < 0.8 * single.tension_change_sigma
    for label, (f, sigma) in both.frequency.items():
        mode = result.window.modes[label]
        if mode.identified:
            assert f == pytest.approx(mode.frequency, rel=1e-12)
            assert sigma == pytest.approx(mode.frequency_sigma / math.sqrt(2.0), rel=1e-9)


def test_the_replay_of_two_sensors_publishes_the_stay_and_each_sensors_amplitude(
        two_sensors, tmp_path):
    _, _, _, bag = two_sensors
    out = tmp_path / "out.mcap"
    summary = replay(bag, params_file(tmp_path / "p.yaml", accelerometer=FIRST,
                                      accelerometer_2=SECOND), mcap_path=str(out))
    health = summary.health[STAY]
    assert set(health["sensors"]) == {"accelerometer", "accelerometer_2"}
    assert all(s["input"]["accepted"] == 2401 for s in health["sensors"].values())
    assert not summary.losses
    messages = health_messages(out)
    stay_amplitude = [value(d) for _, d in messages[f"/{STAY}/amplitude_ratio"]]
    each = [[value(d) for _, d in messages[f"/{STAY}/{s}/amplitude_ratio"]]
            for s in ("accelerometer", "accelerometer_2")]
    # Each window published when each sensor's analysis is done: the first alone, then
    # both (the same window end), so the stay's amplitude is the larger one's.
    assert len(stay_amplitude) == 14 == health["windows"]
    assert len(each[0]) == 14 and len(each[1]) == 7
    assert stay_amplitude[1::2] == [max(a, b) for a, b in zip(each[0][1::2], each[1])]


def test_a_silent_sensor_holds_nothing_back_and_is_named_on_the_status(two_sensors,
                                                                       tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    _, _, _, bag = two_sensors
    single, silent = tmp_path / "single.mcap", tmp_path / "silent.mcap"
    replay(bag, params_file(tmp_path / "a.yaml", accelerometer=FIRST), mcap_path=str(single))
    summary = replay(bag, params_file(tmp_path / "b.yaml", accelerometer=FIRST,
                                      accelerometer_2=SECOND | {"topic": "/nobody/accel"}),
                     mcap_path=str(silent))
    assert any("stay seed_2c accelerometer_2: the bag has no" in x for x in summary.losses)
    alone, with_silent = health_messages(single), health_messages(silent)
    assert with_silent.pop(f"/{STAY}/accelerometer/amplitude_ratio") == alone[
        f"/{STAY}/amplitude_ratio"]
    assert with_silent == alone  # the first sensor's values, bit for bit, at the same times
    arrays = [deserialize_message(m.data, DiagnosticArray)
              for m in read_bag(silent, topics={"/diagnostics"})]
    status = [s for a in arrays for s in a.status if s.name.endswith(f"{STAY} vibration")][-1]
    values = {kv.key: kv.value for kv in status.values}
    assert "accelerometer_2 not in the latest window (no samples)" in status.message
    assert status.level == b"\x01"  # WARN
    assert values["accelerometers combined"] == "accelerometer"
    for label in ("v1", "v2", "w1", "w2"):  # the one sensor's, as pooled
        assert values[f"combined frequency {label} [Hz]"] == values[
            f"accelerometer frequency {label} [Hz]"]
    assert values["combined tension [N]"] == values["accelerometer tension [N]"]
    assert values["accelerometer_2 accepted samples"] == "0"
    assert int(values["accelerometer accepted samples"]) == 2401


# ---------------------------------------------------------------------------
# The live node


@pytest.fixture(scope="module")
def ros_env():
    pytest.importorskip("rclpy")
    with rh.private_graph(92) as env:
        yield env


def test_live_node_with_two_sensors_and_its_offline_replay_agree_bit_for_bit(
        two_sensors, ros_env, tmp_path):
    _, _, _, bag = two_sensors
    ns = f"/vm{os.getpid()}"
    recording = tmp_path / "node.mcap"
    relative = {"accelerometer": FIRST | {"topic": f"{STAY}/accel"},
                "accelerometer_2": SECOND | {"topic": f"{STAY}/accel_2"},
                "accelerometer_3": SECOND | {"topic": f"{STAY}/accel_3"}}  # never played
    params = params_file(tmp_path / "p.yaml", **relative)
    document = yaml.safe_load(params.read_text(encoding="utf-8"))
    document[rh.NODE_KEY]["ros__parameters"]["record_path"] = str(recording)
    params.write_text(yaml.safe_dump(document, sort_keys=False), encoding="utf-8")
    node = rh.NodeProcess(rh.node_command(params, ns, {}, ("-p", "use_sim_time:=true")),
                          ros_env, tmp_path, "live2")
    probe = rh.Probe("probe_two_sensors")
    second = rh.record_floats(probe, f"{ns}/{STAY}/accelerometer_2/amplitude_ratio")
    alerts = rh.record_alerts(probe, ns)
    remap = {"/wind/speed": f"{ns}/wind/speed", "/wind/direction": f"{ns}/wind/direction",
             f"/{STAY}/accel": f"{ns}/{STAY}/accel",
             SECOND["topic"]: f"{ns}/{STAY}/accel_2"}
    try:
        assert probe.spin_until(lambda: bool(alerts), rh.STARTUP_TIMEOUT), node.output()
        rh.play_under_sim_time(probe, bag, remap, lambda: len(second) >= 6)
    finally:
        probe.close()
        rc, _ = node.stop(timeout=rh.HEALTH_STOP_TIMEOUT)
    assert rc == 0, node.output()
    live = health_messages(recording)
    recorded = [value(d) for _, d in live[f"/{STAY}/accelerometer_2/amplitude_ratio"]]
    assert len(recorded) >= 6, node.output()[-3000:]  # 7 windows, less the clock's start
    # what went out was recorded; the node also records the window in analysis when it
    # stops, which the probe (gone by then) did not receive
    assert recorded[:len(second)] == second and len(recorded) - len(second) <= 1
    assert f"/{STAY}/accelerometer_3/amplitude_ratio" not in live  # silent: nothing made up
    assert any(t.startswith(f"/{STAY}/frequency/") for t in live)

    replayed = tmp_path / "replay.mcap"
    summary = replay(recording, params, mcap_path=str(replayed))
    assert summary.health[STAY]["sensors"]["accelerometer_3"]["input"]["accepted"] == 0
    assert health_messages(replayed) == live  # every health value, bit for bit
