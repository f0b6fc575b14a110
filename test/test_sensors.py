"""The sensor-kind interface (cable_gallop_ros.sensors): the accelerometer's declarations
reproduce the parameters the node had before the interface (names, defaults, ranges, units,
descriptions), so existing params files work unchanged; a stay's keys find their kind. The
load cell: its validation counters, its window averages (against numpy) and its comparison
with the vibration tension."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from cable_gallop_ros import parameters
from cable_gallop_ros.sensors.accelerometer import ACCELEROMETER
from cable_gallop_ros.sensors.kinds import KINDS, kind_of_key
from cable_gallop_ros.sensors.load_cell import (
    LOAD_CELL,
    ForceWindow,
    LoadCell,
    LoadCellSettings,
    compare,
)

NS = 1_000_000_000
# The first accelerometer's entries as the node declared them before the sensor interface
# (taken from parameters.STAY_SCHEMA of main at 3feec0b), with the one key added since
# (design_speed, issue 25): (name, type, default, unit, low, high, description). Every one
# is read-only and in the "stay" section.
BEFORE = (
    ('accelerometer.topic', str, '', '', None, None,
     "sensor_msgs/msg/Imu topic of the stay's accelerometer (header stamp = sample "
     "time); '' = no accelerometer"),
    ('accelerometer.position', float, 0.2, '', 0.001, 0.999,
     'sensor abscissa s/l from the lower anchorage'),
    ('accelerometer.axis_map', str, '+a1,+a2,+a3', '', None, None,
     "the stay direction of the sensor's x,y,z axes: a1 along the cable (upwards), a2 "
     'in plane, a3 out of plane, each signed and used once'),
    ('accelerometer.rate', float, 100.0, 'Hz', 1.0, 10000.0,
     'nominal sample rate'),
    ('accelerometer.output_rate', float, 2.0, 'Hz', 0.01, 1000.0,
     'rate of the analysed samples (boxcar bins; at most rate)'),
    # (the least analysed samples rose from 16 to 64 later: a shorter window had never
    # been analysed, sensors.accelerometer.MIN_WINDOW_SAMPLES)
    ('accelerometer.window', float, 10800.0, 's', 8.0, 604800.0,
     'analysis window (3 h: see doc/vibration.md on window lengths; at least 64 '
     'analysed samples)'),
    ('accelerometer.step', float, 600.0, 's', 1.0, 604800.0,
     'time between analysis windows'),
    ('accelerometer.max_abs', float, 50.0, 'm/s^2', 0.1, 1000.0,
     'larger |acceleration| on an axis is rejected (above_limit)'),
    ('accelerometer.max_gap', float, 5.0, 's', 0.01, 3600.0,
     'a longer silence is a gap, skipped by the analysis (over a tenth of the window '
     'it restarts the window)'),
    ('accelerometer.max_missing', float, 0.01, '', 0.0, 0.5,
     'largest fraction of interpolated (short-dropout) bins in a window (more: '
     'withheld)'),
    ('accelerometer.rate_tolerance', float, 0.05, '', 0.001, 0.5,
     'largest relative deviation of the measured rate from rate (more: window '
     'withheld)'),
    ('accelerometer.amplitude_limit_ratio', float, 0.5, '', 0.01, 10.0,
     'ERROR at this zero-to-peak modal amplitude / diameter b, WARN at 80 % of it (0.5'
     ' b: a serviceability default usually attributed to PTI DC45.1 and FHWA-'
     'HRT-05-083; no such clause was found in what could be read of either)'),
    ('accelerometer.design_speed', float, 0.0, 'm/s', 0.0, 200.0,
     "V_design: the reference wind speed V the stay must withstand; each window then "
     "gives the damping demand at its mean wind direction and the reserve of the measured "
     "structural damping against it (WARN when a mode's reserve is below zero by more "
     "than 1.96 sigma; doc/damping.md); 0 = no demand"),
    ('accelerometer.tension_tolerance', float, 0.05, '', 0.001, 0.5,
     'WARN when the measured tension differs from the design by more than this '
     'fraction (beyond 2 sigma)'),
)


def test_the_accelerometer_declares_the_parameters_of_before_exactly():
    got = [(p.name, p.kind, p.default, p.unit, p.low, p.high, p.description)
           for p in ACCELEROMETER.schema]
    assert got == list(BEFORE)
    assert all(p.read_only and p.section == "stay" and p.choices == ()
               for p in ACCELEROMETER.schema)


def test_the_stay_schema_holds_the_accelerometers_in_the_old_order():
    names = [p.name for p in parameters.STAY_SCHEMA]
    assert names[:4] == ["model_file", "cable_file", "chord_bearing_deg", "lower_end"]
    keys = [name for name, *_ in BEFORE]
    expected = keys + [name.replace("accelerometer.", f"accelerometer_{k}.")
                       for k in (2, 3, 4) for name in keys]
    assert names[4:4 + len(expected)] == expected
    for k in (2, 3, 4):
        spec = parameters.STAY_BY_NAME[f"accelerometer_{k}.topic"]
        before = "accelerometer." if k == 2 else f"accelerometer_{k - 1}."
        assert spec.description == ("sensor_msgs/msg/Imu topic of a further accelerometer "
                                    f"of the stay ('' = none; needs {before}topic)")
        rate = parameters.STAY_BY_NAME[f"accelerometer_{k}.rate"]
        assert rate == dataclasses.replace(parameters.STAY_BY_NAME["accelerometer.rate"],
                                           name=f"accelerometer_{k}.rate")


def test_every_sensor_key_has_its_kind_and_no_other_key_has_one():
    for kind in KINDS:
        for prefix in kind.prefixes:
            for key in kind.keys:
                assert kind_of_key(prefix + key) is kind
    for key in ("model_file", "lower_end", "accelerometer_5.topic", "accelerometers.topic",
                "accelerometer_x.rate"):
        assert kind_of_key(key) is None, key


@pytest.mark.parametrize("kind", KINDS, ids=lambda k: k.name)
def test_a_kind_declares_what_the_rest_of_the_package_reads(kind):
    assert kind.keys[0] == "topic" and kind.schema[0].default == ""
    assert kind.message_type.count("/msg/") == 1 and kind.received.startswith("received ")
    assert kind.outputs and kind.counters
    assert len(set(kind.prefixes)) == kind.max_count
    # a kind's first sensor at its defaults (topic given) has no problems of its own
    values = {key: spec.default for key, spec in zip(kind.keys, kind.schema)} | {
        "topic": "t"}
    assert kind.problems(f"stays.s.{kind.prefix}", values) == []


# ---------------------------------------------------------------------------
# The load cell: validation counters, window averages, the comparison


def _cell(**settings) -> LoadCell:
    return LoadCell("s", LoadCellSettings("force", **settings), horizon=100.0)


def test_load_cell_readings_are_validated_and_counted():
    cell = _cell(max_force=2.0e6)
    samples = [(1, 7.0e5, 0.0, 0.0), (2, math.nan, 0.0, 0.0), (3, math.inf, 0.0, 0.0),
               (4, -5.0, 0.0, 0.0), (5, 3.0e6, 0.0, 0.0), (1, 7.1e5, 0.0, 0.0),
               (6, 7.2e5, 0.0, 0.0)]
    for sample in samples:
        cell.feed(sample)
    assert cell.accepted == 2 and cell.last_force == 7.2e5 and cell.last_ns == 6
    assert cell.rejected == {"not_finite": 2, "negative": 1, "above_limit": 1,
                             "out_of_order": 1}
    assert set(cell.rejected) == set(LOAD_CELL.counters) - {"malformed", "no_clock"}
    # the axis chooses the component of wrench.force
    other = _cell(axis="z")
    other.feed((1, -1.0, 0.0, 5.0e5))
    assert other.accepted == 1 and other.last_force == 5.0e5


def test_load_cell_window_mean_scatter_and_rate_against_numpy():
    rng = np.random.default_rng(3)
    forces = 7.0e5 + 1.4e3 * rng.standard_normal(600)
    cell = _cell(rate=10.0)
    stamps = [10 * NS + k * NS // 10 for k in range(len(forces))]  # 10 Hz from t = 10 s
    for t, f in zip(stamps, forces):
        cell.feed((t, f, 0.0, 0.0))
    window = cell.window_force(20 * NS, 60 * NS)  # the seconds 20 ... 59: 400 readings
    inside = forces[100:500]
    assert window.samples == 400 and window.reason == ""
    assert window.force == pytest.approx(inside.mean(), rel=1e-12)
    assert window.scatter == pytest.approx(inside.std(), rel=1e-6)
    assert window.rate == pytest.approx(10.0)
    slow = _cell(rate=20.0)  # the readings come at half the nominal rate
    for t, f in zip(stamps, forces):
        slow.feed((t, f, 0.0, 0.0))
    assert slow.window_force(20 * NS, 60 * NS).reason == "wrong_rate"
    assert slow.window_force(200 * NS, 260 * NS).reason == "no_samples"
    assert slow.windows_withheld == {"no_samples": 1, "wrong_rate": 1}


def test_load_cell_agrees_within_the_combined_uncertainty_or_the_tolerance():
    window = ForceWindow(0, 100 * NS, 7.0e5, 1.0e3, 100, 1.0)
    settings = LoadCellSettings("f", uncertainty=0.01, tension_tolerance=0.05)
    same = compare(window, 7.05e5, 1.0e3, settings)
    assert same.agree and same.difference == pytest.approx(-5.0e3)
    # sigma: 1 % of the force, the scatter / sqrt(n), the tension's sigma
    assert same.difference_sigma == pytest.approx(math.sqrt(7.0e3**2 + 1.0e2**2 + 1.0e3**2))
    off = compare(ForceWindow(0, 100 * NS, 7.7e5, 1.0e3, 100, 1.0), 7.0e5, 1.0e3, settings)
    assert not off.agree and off.ratio == pytest.approx(0.1)  # a 10 % calibration offset
    assert "they disagree" in off.text()
    assert compare(dataclasses.replace(window, reason="wrong_rate", force=math.nan),
                   7.0e5, 1.0e3, settings) is None


def test_a_load_cell_needs_the_stays_accelerometer_and_its_own_topic():
    values = parameters.stay_defaults() | {"load_cell.topic": "force"}
    found = parameters.stay_problems("s", values)
    assert found == ["stays.s.load_cell.topic is set but stays.s.accelerometer.topic is "
                     "not (a load cell is read over the accelerometer's windows)"]
    values |= {"accelerometer.topic": "force", "accelerometer.rate": 2.0}
    (found,) = parameters.stay_problems("s", values)
    assert "is also stays.s.accelerometer.topic: each load cell needs its own topic" in found


def test_a_load_cell_stale_between_two_readings_is_refused():
    values = parameters.stay_defaults() | {"load_cell.topic": "force",
                                           "accelerometer.topic": "accel",
                                           "load_cell.rate": 0.1, "load_cell.stale_timeout": 5.0}
    (found,) = parameters.stay_problems("s", values)
    assert found == ("stays.s.load_cell.stale_timeout = 5.0 s must exceed the 10 s between "
                     "readings at stays.s.load_cell.rate = 0.1 Hz")
    assert parameters.stay_problems("s", values | {"load_cell.stale_timeout": 30.0}) == []
