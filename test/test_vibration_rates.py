"""Accelerometers at real rates: a sensor faster than the integration step is sampled within
each step (cubic Hermite interpolation of the step), which matches an integration at the
sensor's own period; the calm record at 100 Hz identifies as the 2 Hz one within their
uncertainties; and the node's session (the replay) reads the 100 Hz bag into the same
windows as identify."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import ros_helpers as rh

from cable_gallop_ros.replay.engines import replay_bag
from cable_gallop_ros.replay.setup import ReplayOptions, replay_setup
from cable_gallop_ros.vibration.fleet import health_values
from cable_gallop_ros.vibration.simulate import SimulationSettings, simulate
from cable_gallop_ros.vibration.stay import StayModel
from cable_gallop_ros.vibration_analysis import identify_bag
from cable_gallop_ros.vibration_bags import (
    preset_recipe,
    simulate_recipe,
    stay_config,
    write_vibration_bag,
)

STAY = "seed_2c"


def test_samples_within_a_step_match_a_step_at_the_sensor_period():
    """Free decay in a steady wind (no turbulence, no direction scatter: the same forcing
    at any step), 60 s at 100 Hz: the 0.1 s integration sampled 10 times per step against
    the 0.01 s integration sampled at every step."""
    recipe = preset_recipe("calm", duration=60.0)
    stay = StayModel.build(stay_config(recipe), recipe.modes)
    wind = dataclasses.replace(recipe.wind, turbulence_intensity=0.0, direction_sigma_deg=0.0)
    sensor = dataclasses.replace(recipe.sensor, rate=100.0)
    n = len(stay.labels)
    start = SimulationSettings(initial_state=((0.05,) * n, (0.0,) * n))
    dense = simulate(stay, wind, sensor, start)
    fine = simulate(stay, wind, sensor, dataclasses.replace(start, max_step=0.01))
    assert dense.info["samples_per_step"] == 10 and dense.step == pytest.approx(0.1)
    assert fine.info["samples_per_step"] == 1 and fine.step == pytest.approx(0.01)
    np.testing.assert_array_equal(dense.sample_times, fine.sample_times)
    scale = np.abs(fine.acceleration_local).max()
    assert scale > 0.1  # m/s^2: a real decay, not a stay at rest
    difference = np.abs(dense.acceleration_local - fine.acceleration_local).max() / scale
    at_steps = np.abs(dense.acceleration_local[:, ::10]
                      - fine.acceleration_local[:, ::10]).max() / scale
    # the step's own error (RK4 at 0.1 s against 0.01 s) and the interpolation's on top
    assert at_steps < 1e-3 and difference < 1.5 * at_steps + 1e-4
    q_scale = np.abs(fine.q).max()
    assert np.abs(dense.q - fine.q).max() / q_scale < 1e-3


def test_a_2_hz_sensor_is_sampled_as_before():
    """At 2 Hz (slower than the 0.125 s step) nothing changed: every 4th step sampled."""
    recipe = preset_recipe("calm", duration=30.0)
    stay = StayModel.build(stay_config(recipe), recipe.modes)
    result = simulate(stay, recipe.wind, recipe.sensor, SimulationSettings())
    assert result.info["samples_per_step"] == 1 and result.info["substeps"] == 4
    assert len(result.sample_times) == 61


@pytest.fixture(scope="module")
def records(tmp_path_factory, calm_record):
    """The 20-minute calm record at 2 Hz (conftest's) and at 100 Hz, as bags."""
    folder = tmp_path_factory.mktemp("rates")
    recipe_2, _, result_2 = calm_record
    write_vibration_bag(folder / "calm_2hz.mcap", recipe_2, result=result_2)
    recipe_100 = preset_recipe("calm_100hz", duration=recipe_2.wind.duration)
    _, result_100 = simulate_recipe(recipe_100)
    write_vibration_bag(folder / "calm_100hz.mcap", recipe_100, result=result_100)
    return folder / "calm_2hz.mcap", folder / "calm_100hz.mcap", len(result_100.sample_times)


def test_the_100_hz_record_identifies_as_the_2_hz_record(records):
    slow_bag, fast_bag, samples = records
    assert samples == 1200 * 100 + 1
    slow, fast = identify_bag(slow_bag, None), identify_bag(fast_bag, None, engine="vector")
    assert fast.stats.accepted == samples and fast.settings.accumulator.rate == 100.0
    assert len(slow.results) == len(fast.results) == 1
    # the modes both records identify (20 minutes at 2 Hz leave v1, 1.1 % from w2, to the
    # 100 Hz record's noise realisation alone here)
    both = [k for k in slow.stay.labels
            if math.isfinite(slow.frequencies_hz[k]) and math.isfinite(fast.frequencies_hz[k])]
    assert len(both) >= 3 and {"w1", "w2"} <= set(both)
    for label in both:
        sigma = math.hypot(slow.frequency_sigma[label], fast.frequency_sigma[label])
        assert abs(fast.frequencies_hz[label] - slow.frequencies_hz[label]) < 3 * sigma, label
        sigma = math.hypot(slow.damping_sigma[label], fast.damping_sigma[label])
        assert abs(fast.damping_ratio[label] - slow.damping_ratio[label]) < 3 * sigma, label
    sigma = math.hypot(slow.tension.tension_sigma, fast.tension.tension_sigma)
    assert abs(fast.tension.tension - slow.tension.tension) < 3 * sigma


def test_the_node_session_reads_the_100_hz_bag_into_identifys_windows(records, tmp_path):
    _, fast_bag, _ = records
    sensor = {"topic": f"/{STAY}/accel", "position": 0.2, "axis_map": "+a1,+a2,+a3",
              "rate": 100.0, "output_rate": 2.0, "window": 600.0, "step": 300.0}
    params = rh.write_params(tmp_path / "p.yaml", stays={STAY: {
        "cable_file": "package://cable_gallop_ros/config/cables/seed_2c.yaml",
        "accelerometer": sensor}})
    replayed = replay_bag(fast_bag, replay_setup(params), ReplayOptions())
    offline = identify_bag(fast_bag, None, window=600.0, step=300.0, engine="stream")
    expected = [(r.window.end_ns / 1e9, dict(health_values(r, offline.stay.labels)))
                for r in offline.results]
    assert len(expected) == 3 and replayed.health_windows[STAY] == expected
    assert replayed.health[STAY]["input"]["accepted"] == 1200 * 100 + 1
