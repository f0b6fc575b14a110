"""The per-stay health monitor (streaming, what a node feeds) and `cable-gallop identify`.

Expected values are computed here from the model or from the samples, never typed in.
"""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from cable_gallop_ros import cli, config
from cable_gallop_ros.bag.encoding import IMU_TYPE, encode_float64, encode_imu
from cable_gallop_ros.bag.writing import BagWriter
from cable_gallop_ros.errors import InputError
from cable_gallop_ros.vibration.accumulator import AccumulatorSettings
from cable_gallop_ros.vibration.health import HealthSettings, StayHealthMonitor, WindHistory
from cable_gallop_ros.vibration.stay import StayModel
from cable_gallop_ros.vibration.tension import critical_speed
from cable_gallop_ros.vibration_analysis import identify_bag
from cable_gallop_ros.vibration_bags import VIBRATION_PRESETS, read_vibration_bag

ROOT = Path(__file__).resolve().parent.parent
BAGS = ROOT / "bags"
NS = 1_000_000_000


@pytest.fixture(scope="module")
def design():
    return config.load_cable(ROOT / "config" / "cables" / "seed_2c.yaml")


@pytest.fixture(scope="module")
def calm_bag():
    return read_vibration_bag(BAGS / "vibration_calm.mcap")


def run_cli(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cable_gallop_ros.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=120, check=False)


def test_windows_fall_due_every_step_and_only_disjoint_ones_enter_the_trend(design, calm_bag):
    stamps, readings, _ = calm_bag.accel["/seed_2c/accel"]
    window, step = 3600.0, 1800.0
    settings = HealthSettings(position=0.2, accumulator=AccumulatorSettings(
        rate=2.0, output_rate=2.0, window=window, step=step))
    monitor = StayHealthMonitor(StayModel.build(design), settings)
    (ts, vs), (_, vd) = calm_bag.scalars["/wind/speed"], calm_bag.scalars["/wind/direction"]
    wind = list(zip(ts.tolist(), vs.tolist(), vd.tolist()))  # speed and direction together
    results = []
    for t, (x, y, z) in zip(stamps.tolist(), readings.T.tolist()):
        while wind and wind[0][0] <= t:  # as a node receives them: the wind interleaved
            monitor.on_wind(*wind.pop(0))
        result = monitor.on_sample(t, x, y, z)
        if result is not None:
            results.append(result)
    record = (stamps[-1] - stamps[0]) / NS
    assert len(results) == int((record - window) // step) + 1
    assert [r.window.start_ns for r in results] == [
        int(stamps[0]) + k * int(step * NS) for k in range(len(results))]
    assert [r.in_trend for r in results] == [k % 2 == 0 for k in range(len(results))]
    assert monitor.stats.windows == len(results) and monitor.stats.rejected_total == 0
    # the window's wind is the mean of the wind samples inside it
    first = results[0].window
    inside = (ts >= first.start_ns) & (ts < first.end_ns)
    assert first.speed == pytest.approx(vs[inside].mean(), rel=1e-3)
    assert all(r.tension is not None for r in results)
    assert results[-1].onsets["w1"].points == sum(r.in_trend for r in results)


def test_wind_history_means_and_refuses_bad_settings():
    wind = WindHistory(span=100.0, bin_width=10.0)
    for k in range(200):  # 1 Hz for 200 s, direction 350 -> 10 deg across north
        wind.add(k * NS, float(k), 350.0 + 20.0 * (k % 2))
    speed, direction, count = wind.mean(150 * NS, 200 * NS)
    assert count == 50 and speed == pytest.approx(np.mean(np.arange(150, 200)))
    assert min(direction, 360.0 - direction) < 1e-9  # the circular mean of 350 and 10
    assert wind.mean(0, 50 * NS)[2] == 0  # beyond the span: forgotten
    with pytest.raises(InputError):
        WindHistory(span=0.0)
    with pytest.raises(InputError, match="position"):
        HealthSettings(position=1.5)
    with pytest.raises(InputError, match="axis_map"):
        HealthSettings(position=0.2, axis_map=("+a1", "+a1", "+a3"))


def test_tension_is_withheld_beyond_the_onset_and_read_true_below_it(design):
    """In the storm, beyond V_cr the model predicts galloping and the frequencies are not
    read as tension. Below it, near the onset, the coupled mode at v1's frequency moves
    mostly out of plane; w2 is told from it by frequency, not read there (which made w1
    and w2 fit no single tension, and read anyway claimed a loss of 0.4-1.9 %), so the
    windows below V_cr give the design's tension within their uncertainty."""
    storm = identify_bag(BAGS / "vibration_storm.mcap", design, window=3600.0, step=600.0)
    record = VIBRATION_PRESETS["storm"].wind.duration
    assert len(storm.results) == int((record - 3600.0) // 600.0) + 1
    model = storm.stay.frequencies_hz()
    below = []
    for r in storm.results:
        modes = r.window.modes
        if modes["w2"].identified:  # never at the coupled mode's frequency
            assert abs(modes["w2"].frequency - model["w2"]) < 0.5 * (model["w2"] - model["v1"])
        if r.window.model.least_damping_ratio < 0.0:
            assert r.tension is None and "predicts galloping" in r.tension_reason
            continue
        below.append(r)
        assert r.tension is not None, r.tension_reason
        assert abs(r.tension.tension_change) < 3.0 * r.tension.tension_change_sigma
    assert len(below) >= 2 and len(below) < len(storm.results)
    assert storm.tension is not None and storm.tension_windows >= 1


def test_identify_json_and_retuned_cable(tmp_path, design, capsys):
    out = tmp_path / "measured.yaml"
    assert cli.main(["identify", str(BAGS / "vibration_tension_loss.mcap"), "--json",
                     "--retuned-cable", str(out)]) == 0
    record = json.loads(capsys.readouterr().out)
    for key in ("frequencies_hz", "frequency_sigma_hz", "damping_ratio", "damping_sigma",
                "tension", "tension_sigma", "tension_change", "tension_change_sigma",
                "damping_vs_model", "onset", "model_V_cr", "series", "retuned_cable"):
        assert key in record, key
    assert set(record["frequencies_hz"]) == {"v1", "v2", "w1", "w2"}
    assert record["tension_change"] < -0.05
    retuned = config.load_cable(out)
    assert retuned.cable.cable_length == pytest.approx(record["cable_length"])
    shift = record["retuned_cable"]
    assert shift["V_cr_measured"] == pytest.approx(critical_speed(retuned), abs=1e-9)
    assert shift["V_cr_design"] == pytest.approx(critical_speed(design), abs=1e-9)
    assert shift["V_cr_shift"] == pytest.approx(shift["V_cr_measured"] - shift["V_cr_design"])
    text = yaml.safe_load(out.read_text())
    assert text["name"] == "seed_2c_measured"


def test_identify_from_a_model_file_equals_the_cable_file(model_path, capsys):
    bag = str(BAGS / "vibration_calm.mcap")
    assert cli.main(["identify", bag, "--json", "--model", str(model_path)]) == 0
    from_model = json.loads(capsys.readouterr().out)
    assert cli.main(["identify", bag, "--json", "--cable",
                     "package://cable_gallop_ros/config/cables/seed_2c.yaml"]) == 0
    from_cable = json.loads(capsys.readouterr().out)
    for key in ("frequencies_hz", "damping_ratio", "tension", "model_damping_ratio"):
        assert from_model[key] == from_cable[key], key


def _bag_without_recipe(path: Path, imu: bool = True) -> Path:
    with BagWriter(path) as bag:
        speed = bag.channel("/wind/speed", "std_msgs/msg/Float64", "sensor")
        accel = bag.channel("/s1/accel", IMU_TYPE, "sensor") if imu else None
        for k in range(100):
            t = 1_000 * NS + k * NS // 2
            bag.write(speed, t, encode_float64(5.0))
            if accel is not None:
                bag.write(accel, t, encode_imu(t, "a", (0.0, 9.8, 0.0), 1e-8))
    return path


@pytest.mark.parametrize("args, message", [
    (["--cable", "x.yaml", "--model", "y.json"], "either --cable or --model"),
    ([], "give the stay's design"),
    (["--cable", "package://cable_gallop_ros/config/cables/seed_2c.yaml"],
     "no sensor geometry"),
    (["--cable", "package://cable_gallop_ros/config/cables/seed_2c.yaml", "--position",
      "0.2", "--axis-map", "+a1,+a2"], "three entries"),
    (["--cable", "package://cable_gallop_ros/config/cables/seed_2c.yaml", "--position",
      "0.2", "--axis-map", "+a1,+a2,+a3", "--output-rate", "0"], "positive number of Hz"),
    (["--cable", "package://cable_gallop_ros/config/cables/seed_2c.yaml", "--position",
      "0.2", "--axis-map", "+a1,+a2,+a3", "--window", "40", "--step", "0"], "step must be"),
    (["--cable", "package://cable_gallop_ros/config/cables/seed_2c.yaml", "--position",
      "0.2", "--axis-map", "+a1,+a2,+a3", "--window", "1000"], "longer than the record"),
    # 18 samples at 2 Hz: the analysis's band-pass cannot take them (it failed with a
    # traceback before)
    (["--cable", "package://cable_gallop_ros/config/cables/seed_2c.yaml", "--position",
      "0.2", "--axis-map", "+a1,+a2,+a3", "--window", "9"], "fewer than 64 samples"),
])
def test_identify_refuses_bad_input_in_one_line(tmp_path, args, message):
    bag = _bag_without_recipe(tmp_path / "real.mcap")
    result = run_cli("identify", bag, *args)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cable-gallop: error:")
    assert message in lines[0]


def test_identify_of_a_bag_without_accelerometer_names_its_topics(tmp_path):
    bag = _bag_without_recipe(tmp_path / "wind.mcap", imu=False)
    result = run_cli("identify", bag)
    assert result.returncode == 2
    assert "no sensor_msgs/msg/Imu topic" in result.stderr and "/wind/speed" in result.stderr


def test_synth_vibration_refuses_a_bad_duration(tmp_path):
    result = run_cli("synth-vibration", tmp_path / "x.mcap", "--preset", "calm",
                     "--duration", "nan")
    assert result.returncode == 2 and "positive number of seconds" in result.stderr
    assert not (tmp_path / "x.mcap").exists()


def test_a_node_fed_at_100_hz_reports_what_identify_reports_from_the_2_hz_record(design,
                                                                                  calm_bag):
    """The calm record held for 50 samples at 100 Hz (what a 100 Hz sensor of the same
    motion sends, without its extra noise): the monitor's boxcar bins give back the 2 Hz
    samples, so the window equals the offline identification of the bag."""
    offline = identify_bag(BAGS / "vibration_calm.mcap", design)
    stamps, readings, _ = calm_bag.accel["/seed_2c/accel"]
    settings = HealthSettings(position=0.2, accumulator=AccumulatorSettings(
        rate=100.0, output_rate=2.0, window=offline.settings.accumulator.window))
    monitor = StayHealthMonitor(StayModel.build(design), settings)
    (ts, vs), (_, vd) = calm_bag.scalars["/wind/speed"], calm_bag.scalars["/wind/direction"]
    wind = list(zip(ts.tolist(), vs.tolist(), vd.tolist()))[::-1]
    results = []
    for t0, sample in zip(stamps.tolist(), readings.T.tolist()):
        for k in range(50):
            t = t0 + k * (NS // 100)
            while wind and wind[-1][0] <= t:
                monitor.on_wind(*wind.pop())
            result = monitor.on_sample(t, *sample)
            if result is not None:
                results.append(result)
    (online,) = results
    (expected,) = offline.results
    for label, e in expected.window.modes.items():
        assert online.window.modes[label].frequency == pytest.approx(e.frequency, rel=1e-9)
        assert online.window.modes[label].damping_ratio == pytest.approx(e.damping_ratio,
                                                                         rel=1e-6)
    assert online.tension.tension == pytest.approx(expected.tension.tension, rel=1e-9)
    assert monitor.stats.accepted == 50 * len(stamps)


def test_jobs_analysed_later_give_what_on_sample_gives(design, calm_bag):
    """cut() takes the window's wind when it falls due, so a worker that analyses the jobs
    after the stream has moved on reports the same as on_sample()."""
    stamps, readings, _ = calm_bag.accel["/seed_2c/accel"]
    (ts, vs), (_, vd) = calm_bag.scalars["/wind/speed"], calm_bag.scalars["/wind/direction"]
    settings = HealthSettings(position=0.2, accumulator=AccumulatorSettings(
        rate=2.0, output_rate=2.0, window=3600.0, step=3600.0))
    stay = StayModel.build(design)
    now, later = StayHealthMonitor(stay, settings), StayHealthMonitor(stay, settings)
    wind = list(zip(ts.tolist(), vs.tolist(), vd.tolist()))[::-1]
    direct, jobs = [], []
    for t, sample in zip(stamps.tolist(), readings.T.tolist()):
        while wind and wind[-1][0] <= t:
            now.on_wind(*wind[-1])
            later.on_wind(*wind.pop())
        result = now.on_sample(t, *sample)
        direct += [result] if result is not None else []
        job = later.cut(t, *sample)
        jobs += [job] if job is not None else []
    record = (stamps[-1] - stamps[0]) / NS
    assert len(jobs) == len(direct) == int((record - 3600.0) // 3600.0) + 1
    for job, result in zip(jobs, direct):
        again = later.analyse(job)
        assert again.window.speed == result.window.speed
        assert again.tension.tension == result.tension.tension
        assert {k: e.damping_ratio for k, e in again.window.modes.items()} == {
            k: e.damping_ratio for k, e in result.window.modes.items()}


def test_an_accelerometer_only_record_still_gives_frequencies_and_tension(design, tmp_path):
    from cable_gallop_ros.bag.reading import read_bag

    path = tmp_path / "imu_only.mcap"
    with BagWriter(path) as writer:  # the calm bag without its wind, and without a recipe
        channel = writer.channel("/seed_2c/accel", IMU_TYPE, "sensor")
        for m in read_bag(BAGS / "vibration_calm.mcap"):
            if m.topic == "/seed_2c/accel":
                writer.write(channel, m.log_time, bytes(m.data))
    alone = identify_bag(path, design, position=0.2, axis_map=("+a1", "+a2", "+a3"))
    full = identify_bag(BAGS / "vibration_calm.mcap", design)
    assert alone.wind_topics is None and math.isnan(alone.model_critical_speed)
    assert all(math.isnan(v) for v in alone.model_damping_ratio.values())
    assert alone.frequencies_hz == full.frequencies_hz
    assert alone.tension.tension == full.tension.tension
