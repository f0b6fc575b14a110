"""The sensor-kind interface (cable_gallop_ros.sensors): the accelerometer's declarations
reproduce the parameters the node had before the interface (names, defaults, ranges, units,
descriptions), so existing params files work unchanged; a stay's keys find their kind."""

from __future__ import annotations

import dataclasses

import pytest

from cable_gallop_ros import parameters
from cable_gallop_ros.sensors.accelerometer import ACCELEROMETER
from cable_gallop_ros.sensors.kinds import KINDS, kind_of_key

# The first accelerometer's entries as the node declared them before the sensor interface
# (taken from parameters.STAY_SCHEMA of main at 3feec0b): (name, type, default, unit, low,
# high, description). Every one is read-only and in the "stay" section.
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
    ('accelerometer.window', float, 10800.0, 's', 8.0, 604800.0,
     'analysis window (3 h: see doc/vibration.md on window lengths; at least 16 '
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
