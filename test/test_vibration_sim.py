"""Simulator: the force law, the linear limit, determinism, saturation, the sensor."""

import dataclasses
import math

import numpy as np
import pytest

from cable_gallop_ros import config
from cable_gallop_ros.errors import InputError
from cable_gallop_ros.mechanics.aero import horizontal_wind_local, nonlinear_force
from cable_gallop_ros.vibration.simulate import (
    AccelerometerSpec,
    SimulationSettings,
    parse_axis_map,
    simulate,
)
from cable_gallop_ros.vibration.stay import StayModel
from cable_gallop_ros.wind_source import WindRecipe


@pytest.fixture(scope="module")
def seed():
    return config.load_cable(config.Path(__file__).resolve().parent.parent / "config" /
                             "cables" / "seed_2c.yaml")


@pytest.fixture(scope="module")
def stay(seed):
    return StayModel.build(seed)


def test_one_force_law_per_point_speeds_and_still_air(seed):
    """nonlinear_force with a speed per point (the simulator's use) equals the scalar
    calls point by point, and in still air it is the drag of the moving cable."""
    rng = np.random.default_rng(4)
    n = horizontal_wind_local(math.radians(47.0), seed.cable.chord_inclination)
    speeds = rng.uniform(15.0, 25.0, 50)
    velocities = rng.normal(scale=0.3, size=(50, 2))
    batch = nonlinear_force(n, velocities, speeds, seed.aero, seed.air_density,
                            seed.cable.diameter)
    for k in range(50):
        single = nonlinear_force(n, velocities[k], float(speeds[k]), seed.aero,
                                 seed.air_density, seed.cable.diameter)
        np.testing.assert_allclose(batch[k], single, rtol=1e-13, atol=1e-13)
    smooth = seed.aero_sets[1]
    still = nonlinear_force(n, np.array([0.3, -0.4]), 0.0, smooth, seed.air_density,
                            seed.cable.diameter, hold_at_limits=True)
    # |w| = 0.5 m/s normal to the axis: beta* = 0, drag only, along -velocity
    re = 0.5 * seed.cable.diameter / smooth.viscosity()
    cd = smooth.force_coefficients(0.0, np.clip(re, *smooth.valid_reynolds))[0]
    expected = -0.5 * seed.air_density * seed.cable.diameter * 0.5 * cd * np.array([0.3, -0.4])
    np.testing.assert_allclose(still, expected, rtol=1e-12)


@pytest.mark.parametrize("index", [0, 1])
def test_force_coefficients_are_the_values_without_derivatives(seed, index):
    coefficients = seed.aero_sets[index]
    beta = np.radians(np.linspace(-40.0, 40.0, 33))
    reynolds = np.geomspace(2e4, 5e6, 33) if coefficients.has_reynolds else None
    drag, lift = coefficients.force_coefficients(beta, reynolds)
    values = coefficients.values(beta, reynolds)
    np.testing.assert_allclose(drag, values.drag, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(lift, values.lift, rtol=1e-14, atol=1e-15)


def test_coefficients_are_held_at_the_validity_limit_beyond_it(seed):
    n = horizontal_wind_local(math.radians(47.0), seed.cable.chord_inclination)
    lo, hi = seed.aero.valid_beta
    # a large velocity along a2 moves beta* out of range; the held coefficients are the
    # ones at the limit, so the force equals eq. 7 with cd, cl frozen there.
    velocity = np.array([[-15.0, 0.0]])
    args = (seed.aero, seed.air_density, seed.cable.diameter)
    held = nonlinear_force(n, velocity, 20.0, *args, hold_at_limits=True)[0]
    free = nonlinear_force(n, velocity, 20.0, *args)[0]
    w = 20.0 * n - np.array([0.0, -15.0, 0.0])
    beta = -math.asin(w[0] / np.linalg.norm(w))
    assert not lo <= abs(beta) <= hi
    cd, cl, _, _ = seed.aero.evaluate(math.copysign(min(max(abs(beta), lo), hi), beta))
    scale = 0.5 * seed.air_density * seed.cable.diameter * np.linalg.norm(w) / math.cos(beta)
    np.testing.assert_allclose(held, [scale * (cd * w[1] - cl * w[2]),
                                      scale * (cl * w[1] + cd * w[2])], rtol=1e-12)
    assert not np.allclose(held, free)


def test_small_free_decay_has_the_eigenvalues_of_the_linear_model(stay):
    speed, direction = 12.0, 47.0  # chord bearing 90 deg: theta = direction
    problem = stay.stability(math.radians(direction)).problem_at(speed)
    values, vectors = np.linalg.eig(problem.state_matrices(speed)[0])
    upper = np.flatnonzero(values.imag > 0)
    x0 = sum(vectors[:, k].real / np.abs(vectors[:, k]).max() for k in upper) * 1e-3
    omega0 = stay.reference_frequency
    n = stay.galerkin.size
    wind = WindRecipe(duration=800.0, rate=1.0, speed_start=speed, speed_end=speed,
                      direction_start=direction, direction_end=direction)
    result = simulate(stay, wind, AccelerometerSpec(), SimulationSettings(
        initial_state=(tuple(x0[:n]), tuple(x0[n:] * omega0))))
    state = np.vstack([result.q, result.q_dot / omega0])  # the stability problem's state
    left = np.linalg.inv(vectors)
    t = result.sample_times * omega0
    for k in upper:
        c = left[k] @ state  # = c0 exp(lambda t) for the linear model
        growth = np.polyfit(t, np.log(np.abs(c)), 1)[0]
        frequency = np.polyfit(t, np.unwrap(np.angle(c)), 1)[0]
        assert frequency == pytest.approx(values[k].imag, rel=1e-4)
        assert growth == pytest.approx(values[k].real, rel=0.01)


def test_a_shorter_record_is_the_start_of_a_longer_one(stay):
    wind = WindRecipe(duration=120.0, rate=0.5, speed_start=8.0, speed_end=8.0,
                      turbulence_intensity=0.1, direction_start=47.0, direction_end=47.0,
                      direction_sigma_deg=0.3, seed=3)
    settings = SimulationSettings(spin_up=30.0)
    short = simulate(stay, wind, AccelerometerSpec(), settings)
    long = simulate(stay, dataclasses.replace(wind, duration=240.0), AccelerometerSpec(),
                    settings)
    k = len(short.sample_times)
    np.testing.assert_array_equal(short.readings, long.readings[:, :k])
    np.testing.assert_array_equal(short.wind_speed, long.wind_speed[:len(short.wind_speed)])
    assert np.std(short.acceleration_local[1]) > 0.0
    other = simulate(stay, dataclasses.replace(wind, seed=4), AccelerometerSpec(), settings)
    assert not np.array_equal(other.readings, short.readings)


def test_an_unstable_stay_grows_and_saturates(seed):
    # theta = 43.5 deg (beta = 29.13 deg, near the calibrated set's yaw edge): at 18 m/s
    # the calibrated set decides and is far past its onset (the cliff below 44.96 deg),
    # so the linear model diverges; eq. 7 with held coefficients bounds it.
    stay = StayModel.build(seed, ("v1", "w2"))
    here = stay.stability(math.radians(43.5))
    assert here.segment_at(18.0).coefficients.name == seed.aero_sets[0].name
    assert here.problem_at(18.0).growth_rate(18.0)[0] > 0.0
    wind = WindRecipe(duration=3000.0, rate=0.5, speed_start=18.0, speed_end=18.0,
                      direction_start=43.5, direction_end=43.5)
    result = simulate(stay, wind, AccelerometerSpec(), SimulationSettings(
        initial_state=((0.01, 0.0), (0.0, 0.0)), force_order=16))
    amplitude = np.abs(result.q).max(axis=0)
    thirds = np.array_split(amplitude, 3)
    assert thirds[0][:100].max() < 0.2 * thirds[2].max()  # it grew ...
    assert np.all(np.isfinite(amplitude))
    last = thirds[2][len(thirds[2]) // 2:]
    assert last.max() < 1.2 * thirds[2][:len(thirds[2]) // 2].max()  # ... and levelled off


def test_accelerometer_axes_gravity_and_noise(stay):
    spec = AccelerometerSpec(axis_map=("-a3", "+a1", "-a2"), bias=(0.0, 0.0, 0.0),
                             drift_rate=(0.0, 0.0, 0.0), bias_walk=0.0, resolution=0.0)
    rotation = parse_axis_map(spec.axis_map)
    assert np.array_equal(rotation @ np.array([1.0, 2.0, 3.0]), [-3.0, 1.0, -2.0])
    k = 20000
    local = np.zeros((3, k))
    local[2] = 0.5
    angle = stay.tangent_angle(spec.position)
    readings = spec.measure(np.arange(k) / spec.rate, local, angle, np.random.default_rng(1))
    means = readings.mean(axis=1)
    assert means == pytest.approx([-0.5, 9.80665 * math.sin(angle), -9.80665 * math.cos(angle)],
                                  abs=5e-5)
    assert readings.std(axis=1) == pytest.approx([spec.noise_sigma] * 3, rel=0.03)
    with pytest.raises(InputError, match="each of a1, a2, a3 once"):
        parse_axis_map(("+a1", "+a1", "+a3"))


def test_the_mean_winds_set_decides_and_a_wind_no_set_holds_is_refused(seed):
    """theta = 70 deg (beta = 41.7 deg) is outside the calibrated set: the smooth cylinder
    behind it decides, as in the linear model; with the calibrated set alone the recipe
    cannot be simulated."""
    wind = WindRecipe(duration=60.0, rate=0.5, speed_start=12.0, speed_end=12.0,
                      turbulence_intensity=0.05, direction_start=70.0, direction_end=70.0)
    stay = StayModel.build(seed, ("v1", "w1"))
    assert stay.stability(math.radians(70.0)).segment_at(12.0).coefficients.name == (
        seed.aero_sets[1].name)
    result = simulate(stay, wind, AccelerometerSpec(), SimulationSettings(force_order=16))
    assert np.all(np.isfinite(result.readings)) and np.std(result.acceleration_local[2]) > 0
    calibrated_only = StayModel.build(dataclasses.replace(
        seed, aero_sets=seed.aero_sets[:1], aero_paths=seed.aero_paths[:1]), ("v1", "w1"))
    with pytest.raises(InputError, match="outside every coefficient set"):
        simulate(calibrated_only, wind, AccelerometerSpec(), SimulationSettings(force_order=16))


def test_window_peak_and_rms_are_those_of_the_simulated_motion(stay):
    """ResponseStatistics.peak and .rms of an analysed window are the largest |a| and the
    RMS of the simulated kinematic acceleration along a2 and a3 (the sensor's axes turned,
    so the window's readings must be carried back to the stay's directions), to within
    what the sensor adds: its white noise (a peak moves by at most the largest noise
    sample, about 5 sigma in 2400 samples), quantisation and the bias walk."""
    from cable_gallop_ros.vibration.health import analyse_window

    spec = AccelerometerSpec(axis_map=("+a3", "-a1", "-a2"))
    wind = WindRecipe(duration=1200.0, rate=0.5, speed_start=12.0, speed_end=12.0,
                      turbulence_intensity=0.05, direction_start=47.0, direction_end=47.0,
                      direction_sigma_deg=0.3, seed=5)
    result = simulate(stay, wind, spec, SimulationSettings(spin_up=600.0))
    window = analyse_window(result.readings, spec.rate, 0, stay, spec.position,
                            spec.axis_map, 12.0, 47.0)
    true = result.acceleration_local
    tolerance = (6.0 * spec.noise_sigma + spec.resolution
                 + 3.0 * spec.bias_walk * math.sqrt(wind.duration))
    for axis in (1, 2):
        assert np.max(np.abs(true[axis])) > 50.0 * tolerance  # a peak worth checking
        assert window.response.peak[axis] == pytest.approx(np.max(np.abs(true[axis])),
                                                           abs=tolerance)
        assert window.response.rms[axis] == pytest.approx(
            np.sqrt(np.mean(true[axis] ** 2)), abs=tolerance / 3.0)
    assert window.response.peak[0] < tolerance  # a1 holds gravity and bias only
    assert window.response.peak[2] != pytest.approx(window.response.peak[1], rel=0.05)


def test_the_elastic_forms_are_those_of_the_nonlinear_reduced_model(stay, seed):
    """The simulator (RK4, its own force assembly) follows the postcritical model's
    equations (mechanics.nonlinear, solve_ivp) from a galloping-size state in a steady
    wind, with the re-derived elastic terms and with none (its default, a linear
    structure); the two trajectories differ. (RK4 at its default 0.125 s step is 2.5e-4
    off after 60 s, 1.5e-5 at 1/16 s, 6.6e-7 at 1/32 s: h^4.)"""
    from scipy.integrate import solve_ivp

    from cable_gallop_ros.mechanics.harmonic_balance import wind_setup
    from cable_gallop_ros.mechanics.nonlinear import ReducedSystem, build_nonlinear_model

    speed, direction, duration = 20.0, 45.5, 60.0
    q0 = np.array([0.3, 0.05, 0.1, 0.4])  # m: v1, v2, w1, w2, metres of galloping
    wind = WindRecipe(duration=duration, rate=1.0, speed_start=speed, speed_end=speed,
                      direction_start=direction, direction_end=direction)
    here = stay.stability(math.radians(direction))
    setup = wind_setup(here, seed.cable.chord_inclination, seed.speed_factor,
                       seed.air_density, seed.cable.diameter, seed.kinematic_viscosity)
    omega0 = stay.reference_frequency
    paths = {}
    for form in ("rederived", "none"):
        run = simulate(stay, wind, AccelerometerSpec(rate=2.0), SimulationSettings(
            initial_state=(tuple(q0), (0.0,) * 4), elastic_form=form, max_step=1.0 / 32.0))
        nonlinear = build_nonlinear_model(stay.static, stay.in_plane, stay.out_of_plane,
                                          stay.galerkin, form=form)
        system = ReducedSystem(nonlinear, setup.wind(speed, here.segment_at(speed)))
        t = run.sample_times * omega0
        reference = solve_ivp(system.rhs, (0.0, t[-1]), np.concatenate([q0, 0 * q0]),
                              method="DOP853", t_eval=t, rtol=1e-10, atol=1e-12).y[:4]
        assert np.abs(run.q - reference).max() < 1e-5 * np.abs(reference).max()
        paths[form] = run.q
    difference = np.abs(paths["rederived"] - paths["none"]).max()
    assert difference > 1e-2 * np.abs(paths["none"]).max()
    with pytest.raises(InputError, match="elastic_form"):
        SimulationSettings(elastic_form="cubic")
