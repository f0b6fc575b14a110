"""The measured damping against the demand, in the node's and the replay's health path.

Each analysed window of a stay with ``accelerometer.design_speed`` gives the damping
demand for V_design at the window's wind direction and the reserve of the measured
structural damping (measured total minus the model's aerodynamic part) against it; a
reserve below zero beyond 1.96 sigma raises the vibration level to WARN. Checked on the
bundled calm record, whose stay was simulated with a known structural damping (the
model's 0.08 % in every mode): its demand at 20 m/s from 47 deg is zero (not flagged), at
25 m/s 1.5-3 % (flagged). The live node = replay identity of these values is in
test_vibration_node (the calm record's test runs with a design speed).
"""

from __future__ import annotations

import math
import struct
import sys
from pathlib import Path

import pytest

from cable_gallop_ros.damping_demand import RESERVE_WARNING, damping_reserve
from cable_gallop_ros.errors import UserError
from cable_gallop_ros.mechanics.damper import modal_damping_ratios
from cable_gallop_ros.monitor import Level
from cable_gallop_ros.vibration.fleet import reserve_level

sys.path.insert(0, str(Path(__file__).resolve().parent))
import test_vibration_node as vn  # noqa: E402  (the bag slicer and the params writer)

LABELS = ("v1", "v2", "w1", "w2")


def _reserve(structural: dict[str, float], sigma: float, demand: dict[str, float]) -> dict:
    zero = dict.fromkeys(LABELS, 0.0)
    return damping_reserve(structural, dict.fromkeys(structural, sigma), zero, zero, demand)


def test_the_reserve_warns_only_when_its_upper_bound_is_below_zero():
    demand = dict.fromkeys(LABELS, 0.002)
    # reserve -0.001 with sigma 0.001: upper +0.00096, not enough evidence to warn
    close = _reserve({"v1": 0.001, "w2": 0.003}, 0.001, demand)
    assert close["level"] == "OK" and close["message"] == ""
    assert close["by_mode"]["v2"]["reserve"] is None  # not measured: no reserve
    short = _reserve({"v1": 0.001, "w2": 0.003}, 0.0001, demand)
    assert short["level"] == "WARN" and short["message"] == RESERVE_WARNING
    assert short["by_mode"]["v1"]["upper"] == pytest.approx(-0.001 + 1.96e-4)
    # no damping suffices at that direction: an infinite demand is short of anything
    endless = _reserve({"w2": 0.05}, 0.001, dict(demand, w2=math.inf))
    assert endless["level"] == "WARN" and endless["by_mode"]["w2"]["reserve"] == -math.inf
    nothing = _reserve({}, 0.001, demand)
    assert nothing["level"] is None


def test_a_short_reserve_raises_ok_to_warn_and_is_added_to_a_worse_reason():
    demand = dict.fromkeys(LABELS, 0.002)
    short = _reserve({"v1": 0.001}, 0.0001, demand)
    level, reason = reserve_level(Level.OK, "amplitude 0.1 b", short)
    assert level == Level.WARN and reason.startswith(RESERVE_WARNING)
    assert "v1 -0.100 %" in reason and "w2" not in reason
    level, reason = reserve_level(Level.ERROR, "amplitude 0.9 b", short)
    assert level == Level.ERROR and reason.startswith("amplitude 0.9 b; " + RESERVE_WARNING)
    assert reserve_level(Level.OK, "x", None) == (Level.OK, "x")
    assert reserve_level(Level.OK, "x", _reserve({"v1": 0.01}, 0.0001, demand)) == (
        Level.OK, "x")


@pytest.fixture(scope="module")
def calm_slice(tmp_path_factory) -> Path:
    """The first 40 minutes of the bundled calm record (2 m/s from 47 deg)."""
    folder = tmp_path_factory.mktemp("calm")
    return vn.bag_slice(vn.BAGS / "vibration_calm.mcap", folder / "calm_40min.mcap", 0.0,
                        2400.0)


def _replayed(calm_slice: Path, tmp_path: Path, design_speed: float):
    tmp_path.mkdir(exist_ok=True)
    params = vn.vibration_params(tmp_path / "p.yaml", topic=f"{vn.STAY}/accel",
                                 window=600.0, step=600.0, design_speed=design_speed)
    recording = tmp_path / "replay.mcap"
    summary = vn.replay_health(calm_slice, params, mcap_path=str(recording))
    published = {}
    for topic, _, data in vn.health_messages(recording):
        published.setdefault(topic.split(f"{vn.STAY}/", 1)[1], []).append(
            struct.unpack_from("<d", data, 4)[0])
    return summary.health[vn.STAY], published, recording


def test_a_stay_above_its_demand_is_not_flagged_and_one_below_is(calm_slice, tmp_path):
    above, published, _ = _replayed(calm_slice, tmp_path / "above", 20.0)
    assert above["windows"] == 4 and above["design_speed"] == 20.0
    assert above["damping_demand"] == dict.fromkeys(LABELS, 0.0)  # no onset below 20 m/s
    assert above["damping_reserve"]["level"] == "OK" and above["worst_level"] == "OK"
    assert published["damping_demand/v1"] == [0.0] * 4

    below, published, _ = _replayed(calm_slice, tmp_path / "below", 25.0)
    demand = below["damping_demand"]
    assert 0.01 < min(demand.values()) and max(demand.values()) < 0.05
    reserve = below["damping_reserve"]
    assert reserve["level"] == "WARN" and reserve["message"] == RESERVE_WARNING
    assert below["final_level"] == "WARN"
    # every window's reserve of a measured mode is its structural damping minus the demand,
    # and the structural damping measured is the simulated one within its uncertainty
    simulated = vn.stay_config(vn.VIBRATION_PRESETS["calm"])
    installed = modal_damping_ratios(vn.StayModel.build(simulated).galerkin)
    measured = [(k, m) for k, m in reserve["by_mode"].items() if m["structural"] is not None]
    assert measured
    for label, m in measured:
        assert m["reserve"] == m["structural"] - demand[label]
        assert abs(m["structural"] - installed[label]) < 3.0 * m["sigma"]
        assert published[f"damping_reserve/{label}"][-1] == m["reserve"]
    assert len(published["damping_demand/w2"]) == 4


def test_no_design_speed_publishes_no_demand(calm_slice, tmp_path):
    health, published, _ = _replayed(calm_slice, tmp_path, 0.0)
    assert health["damping_demand"] is None and health["damping_reserve"] is None
    assert not [t for t in published if t.startswith("damping_")]
    assert health["windows"] == 4


def test_a_design_speed_on_a_wind_along_the_span_is_refused(tmp_path):
    params = vn.rh.write_params(tmp_path / "p.yaml", stays={vn.STAY: {
        "cable_file": "package://cable_gallop_ros/config/cables/seed_2c_profile.yaml",
        "accelerometer": {"topic": "accel", "rate": 2.0, "output_rate": 2.0,
                          "design_speed": 20.0}}})
    with pytest.raises(UserError, match=r"accelerometer\.design_speed.*along the span"):
        vn.replay_health(vn.BAGS / "vibration_calm.mcap", params)


def test_the_report_shows_the_reserve_of_a_stay_with_a_design_speed(calm_slice, model_path,
                                                                     tmp_path):
    """`report` with the params of a stay that has a design speed: its table gives the
    latest window's reserve level and its vibration section the reserve over time."""
    import subprocess

    from test_vibration_plots import _Page

    params = vn.vibration_params(tmp_path / "p.yaml", topic=f"/{vn.STAY}/accel",
                                 window=600.0, step=600.0, design_speed=25.0)
    run = subprocess.run([sys.executable, "-m", "cable_gallop_ros.cli", "report",
                          str(calm_slice), "--model", str(model_path), "--params", str(params),
                          "-o", str(tmp_path / "out")],
                         capture_output=True, text=True, timeout=300, check=False)
    assert run.returncode == 0, run.stderr[-2000:]
    page = _Page()
    page.feed((tmp_path / "out" / "report.html").read_text(encoding="utf-8"))
    rows = dict(page.rows)
    assert rows["V_design [m/s]"] == "25.000" and rows["damping reserve (latest window)"] == "WARN"
    assert "Measured structural damping against the demand" in page.images


def test_the_fleet_message_shows_each_windows_least_reserve_from_one_step_after_it(
        calm_slice, tmp_path):
    """The fleet message's last column: nan until one step after the first window was
    cut, then the least reserve of the latest window shown so far (never a later one)."""
    from cable_gallop_ros.bag.reading import read_bag
    from cable_gallop_ros.dashboard.cdr import decode_fleet
    from cable_gallop_ros.outputs import FLEET_FIELDS, FLEET_RESERVE, fleet_time_ns

    health, _, recording = _replayed(calm_slice, tmp_path, 25.0)
    windows = [(m.log_time, struct.unpack_from("<d", m.data, 4)[0])
               for m in read_bag(recording) if m.topic.endswith(f"{vn.STAY}/amplitude_ratio")]
    reserves = {m.log_time: [] for m in read_bag(recording)}
    for m in read_bag(recording):
        if "/damping_reserve/" in m.topic:
            reserves[m.log_time].append(struct.unpack_from("<d", m.data, 4)[0])
    cuts = [(t, min(reserves[t])) for t, _ in windows]
    assert len(cuts) == 4 and all(v < 0.0 for _, v in cuts)  # every window short
    step_ns = 600 * 10**9
    column = FLEET_FIELDS.index(FLEET_RESERVE)
    rows = 0
    for m in read_bag(recording):
        if not m.topic.endswith("/fleet"):
            continue
        message = decode_fleet(m.data)
        t = fleet_time_ns(message.leading)
        shown = [v for cut, v in cuts if cut + step_ns <= t]
        value = message.data.reshape(-1, len(FLEET_FIELDS))[0, column]
        if shown:
            assert value == shown[-1]
            rows += 1
        else:
            assert math.isnan(value)
    assert rows > 100  # the 40 minutes hold three steps after the first cut
    assert health["damping_reserve"]["level"] == "WARN"


def test_two_accelerometers_of_a_stay_must_share_its_design_speed(tmp_path):
    params = vn.rh.write_params(tmp_path / "p.yaml", stays={vn.STAY: {
        "cable_file": "package://cable_gallop_ros/config/cables/seed_2c.yaml",
        "accelerometer": {"topic": "a1", "rate": 2.0, "design_speed": 25.0},
        "accelerometer_2": {"topic": "a2", "rate": 2.0, "design_speed": 0.0}}})
    with pytest.raises(UserError, match=r"accelerometer_2\.design_speed = 0\.0 differs from "
                       r"stays\.seed_2c\.accelerometer\.design_speed = 25\.0"):
        vn.replay_health(vn.BAGS / "vibration_calm.mcap", params)


def test_an_infinite_demand_is_written_as_json(calm_slice, tmp_path, monkeypatch):
    """Where no damping suffices the demand is infinite: the replay's JSON says "inf" for
    it and "-inf" for the reserve (JSON has no infinity) and the level is WARN."""
    import json

    from cable_gallop_ros.replay.results import dumps
    from cable_gallop_ros.vibration import health as health_module

    monkeypatch.setattr(health_module, "window_demand",
                        lambda stay, window, speed: dict.fromkeys(stay.labels, math.inf))
    params = vn.vibration_params(tmp_path / "p.yaml", topic=f"{vn.STAY}/accel",
                                 window=600.0, step=600.0, design_speed=25.0)
    summary = vn.replay_health(calm_slice, params)
    mine = json.loads(dumps(summary))["health"][vn.STAY]
    assert mine["damping_demand"] == dict.fromkeys(LABELS, "inf")
    measured = [m for m in mine["damping_reserve"]["by_mode"].values() if m["structural"]]
    assert measured and all(m["reserve"] == "-inf" for m in measured)
    assert mine["damping_reserve"]["level"] == "WARN"
