"""The predicted limit-cycle amplitude against the amplitude identified from the
accelerometer (issue 26, item 6). The long records and the figure are
benchmarks/study_limit_cycle_amplitude.py's (doc/postcritical.md); these run its code path
on a short record and on the bundled storm bag."""

import math
from pathlib import Path

import pytest

from cable_gallop_ros import config
from cable_gallop_ros.amplitude_comparison import (
    bag_comparison,
    branches_for,
    cycle_state,
    simulated_comparison,
)
from cable_gallop_ros.errors import InputError
from cable_gallop_ros.vibration.simulate import AccelerometerSpec, SimulationSettings
from cable_gallop_ros.vibration.stay import StayModel
from cable_gallop_ros.wind_source import WindRecipe

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def stay():
    return StayModel.build(config.load_cable(ROOT / "config" / "cables" / "seed_2c.yaml"))


def test_a_simulated_galloping_record_agrees_with_the_predicted_cycle(stay):
    """40 min at 20 m/s from 45.5 deg in 0.25 % turbulence, simulated with the nonlinear
    reduced model (RK4, its own force assembly) from the predicted cycle's state: the v1
    and w2 amplitudes identified from the accelerometer (noise, bias, gravity, the band-pass
    and the mode shapes) after the first 10 min are within 20 % of the cycle's. (From rest
    the cycle takes hours to build up: the study's records.)"""
    model, branches = branches_for(stay, math.radians(45.5))
    start = cycle_state(model, branches, 20.0)
    wind = WindRecipe(duration=2400.0, rate=0.5, speed_start=20.0, speed_end=20.0,
                      turbulence_intensity=0.0025, direction_start=45.5,
                      direction_end=45.5, seed=7)
    result = simulated_comparison(stay, wind, 600.0, SimulationSettings(
        initial_state=start, elastic_form="rederived"), AccelerometerSpec(),
        window=600.0, step=300.0)
    assert result.modes == ("v1", "w2")
    assert result.predicted_mean["w2"] > 2.0  # a cycle of metres, not buffeting
    assert result.worst_deviation < 0.2, result.deviation


def test_the_bundled_storm_bag_is_the_cycle_of_a_linear_structure(stay):
    """The storm bag was simulated without the elastic terms: in its 1.5 h at 20 m/s the
    identified amplitudes are about twice the paper's model's cycle, and near the cycle of
    the same model without elastic terms (form none), 5 % turbulence and all."""
    bag = ROOT / "bags" / "vibration_storm.mcap"
    paper = bag_comparison(bag, 7200.0)
    linear = bag_comparison(bag, 7200.0, form="none")
    assert paper.modes == linear.modes == ("v1", "w2")
    assert min(paper.deviation.values()) > 0.5
    assert linear.worst_deviation < 0.25, linear.deviation


def test_no_predicted_cycle_in_the_steady_phase_is_refused(stay):
    wind = WindRecipe(duration=600.0, rate=0.5, speed_start=14.0, speed_end=14.0,
                      direction_start=45.5, direction_end=45.5)
    with pytest.raises(InputError, match="no cycle is predicted"):
        simulated_comparison(stay, wind, 0.0, SimulationSettings(elastic_form="rederived"),
                             AccelerometerSpec(), window=600.0, step=600.0)
