"""Shared fixtures: the paper's seed stay (case 2C), its modes and its precomputed model.

The shipped cable file uses two coefficient sets: the calibrated one where it is valid
(yaw 29-31 deg, V 12.56-21 m/s) and a generic smooth cylinder everywhere else, so every
direction is assessed. The ``seed_only`` fixtures keep the calibrated coefficients alone as
the paper applies them (every speed, yaw 27-33 deg: ``paper_aero``), for tests of what
happens outside every set's validity and of the steep cliff of V_cr near 44.96 deg.
"""

import dataclasses
import math
from pathlib import Path

import pytest

from cable_gallop_ros import config, model_file, precompute
from cable_gallop_ros.mechanics.catenary import solve_static
from cable_gallop_ros.mechanics.galerkin import build_galerkin
from cable_gallop_ros.mechanics.modes import solve_modes

REPO_ROOT = Path(__file__).resolve().parent.parent
SEED_CABLE = REPO_ROOT / "config" / "cables" / "seed_2c.yaml"
SEED_AERO = REPO_ROOT / "config" / "aero" / "seed_2c.yaml"

#: Files whose tests start ROS nodes and processes on deadlines (start-up, discovery,
#: rates): under pytest-xdist they all run on one worker, one after another as without it,
#: so that two live graphs never compete for the two cores (run side by side on a loaded
#: machine, start-ups missed their 10 s). test_docs_commands marks its pages that do.
LIVE_ROS_FILES = frozenset({
    "test_dashboard_browser.py", "test_dependencies.py", "test_faults.py", "test_node.py",
    "test_play.py", "test_record_play.py", "test_vibration_imu.py",
    "test_vibration_node.py", "test_vibration_sensors.py", "test_load_cell.py",
    "test_record_rosbag2.py",
})
#: Files of mostly offline tests with a few live ones: those (the tests that use the
#: ``ros_env`` fixture or are marked ``live_ros``) join the live group, the rest run beside it.
PARTLY_LIVE_FILES = frozenset({"test_docs_json.py", "test_replay.py",
                               "test_predicted_amplitude.py"})
LIVE_ROS_GROUP = "live_ros"
#: The files of the full suite only: live nodes, the commands of the pages, the site's build,
#: and the files of many command-line processes (seconds each), bags and long records. Every
#: test of these is marked ``slow``; ``python -m pytest -m "not slow"`` is the quick tier
#: (doc/building.md): the numerics, the monitor, configuration and model files in-process.
SLOW_FILES = LIVE_ROS_FILES | PARTLY_LIVE_FILES | frozenset({
    "test_docs_commands.py", "test_docs.py", "test_dashboard.py", "test_dashboard_foxglove.py",
    "test_archive.py", "test_archive_health.py", "test_bag.py", "test_cli.py",
    "test_faults_catalogue.py",
    "test_plots.py", "test_properties_bag.py", "test_vector_replay.py",
    "test_vibration_bags.py", "test_vibration_damping.py", "test_vibration_health.py",
    "test_vibration_monitor.py", "test_vibration_plots.py",
    # in-process, but 20-40 s each (a module fixture of simulated records, hypothesis on
    # model files, simulated stays, a cache rebuilt per test, two years of measured wind)
    "test_levels.py", "test_model_cache.py", "test_properties_model.py",
    "test_vibration_gaps.py", "test_vibration_sim.py", "test_limit_cycle_amplitude.py",
    "test_vibration_rates.py",
})
#: Files whose tests share nothing worth keeping at module scope, so pytest-xdist may spread
#: them over its workers; every other file's tests run on one worker (its module fixtures
#: are built once).
SPREAD_FILES = frozenset({"test_docs_commands.py"})
#: Files that share session fixtures worth building once (the nonlinear models of the seed
#: stay; the simulated calm record): one xdist group for each.
SHARED_GROUPS = {"test_nonlinear.py": "nonlinear", "test_postcritical.py": "nonlinear",
                 "test_vibration_bags.py": "calm_record", "test_archive_health.py": "calm_record",
                 "test_vibration_rates.py": "calm_record"}
_here = Path(__file__).resolve().parent
assert all((_here / name).is_file() for name in SLOW_FILES | SPREAD_FILES)
assert not PARTLY_LIVE_FILES & LIVE_ROS_FILES


def pytest_collection_modifyitems(config, items):
    """Mark the tests of SLOW_FILES ``slow``; keep each other file on one xdist worker,
    and every live-ROS test on the same one (``--dist loadgroup``, the README's test
    command)."""
    for item in items:
        name = item.path.name
        if name in SLOW_FILES:
            item.add_marker(pytest.mark.slow)
        live = name in LIVE_ROS_FILES or (name in PARTLY_LIVE_FILES and (
            "ros_env" in getattr(item, "fixturenames", ())
            or item.get_closest_marker("live_ros") is not None))
        if live:
            item.add_marker(pytest.mark.xdist_group(LIVE_ROS_GROUP))
        elif name not in SPREAD_FILES:
            item.add_marker(pytest.mark.xdist_group(SHARED_GROUPS.get(name, name)))


@pytest.fixture(scope="session")
def repo_root():
    return REPO_ROOT


@pytest.fixture(scope="session")
def seed_config():
    """The seed cable description with its calibrated coefficient set."""
    return config.load_cable(SEED_CABLE)


@pytest.fixture(scope="session")
def paper_aero(seed_config):
    """The calibrated coefficients as the paper's analysis applies them: at every speed
    (no Reynolds-number range) and over +/- 3 deg of yaw, the shipped set's earlier
    width. The shipped set is narrower (doc/aerodynamics.md); the tests of the search
    algorithms use this one for its steep cliff of V_cr near theta = 44.96 deg."""
    from cable_gallop_ros.aero_calibration import slopes_per_radian
    from cable_gallop_ros.mechanics.calibration import linear_coefficient_table

    prov = seed_config.aero.provenance
    values = slopes_per_radian(prov["fixed"] | prov["solved"])
    return linear_coefficient_table(
        "paper_calibrated", math.radians(prov["calibration_beta_deg"]), values,
        math.radians(3.0), points=5, provenance={"method": "the shipped set, widened"})


@pytest.fixture(scope="session")
def seed_static(seed_config):
    """The solved catenary of the seed stay."""
    return solve_static(seed_config.cable)


@pytest.fixture(scope="session")
def seed_modes(seed_config, seed_static):
    """(in_plane, out_of_plane) linear modes of the seed stay, 4 of each family."""
    return solve_modes(seed_static, 4, 4, seed_config.settings.collocation_order)


@pytest.fixture(scope="session")
def galerkin(seed_config, seed_modes):
    """The seed stay's Galerkin model on modes v1, v2, w1, w2 (built once per session)."""
    c = seed_config
    return build_galerkin(*seed_modes, ["v1", "v2", "w1", "w2"], c.damping_ratio,
                          c.air_density, c.cable.diameter, c.cable.mass_per_length,
                          c.cable.reference_frequency)


@pytest.fixture(scope="session")
def nonlinear_design(seed_model):
    """(nonlinear model, wind set-up) of the seed stay at the design direction (45 deg)."""
    from postcritical_support import nonlinear_setup

    return nonlinear_setup(seed_model, 45.0)


@pytest.fixture(scope="session")
def nonlinear_crisis(seed_model):
    """The same at theta = 0, the generic set's drag-crisis window."""
    from postcritical_support import nonlinear_setup

    return nonlinear_setup(seed_model, 0.0)


@pytest.fixture(scope="session")
def seed_model(seed_config):
    """The precomputed model of the seed stay (built once per session)."""
    return precompute.build_model(seed_config)


@pytest.fixture(scope="session")
def model_path(seed_model, tmp_path_factory):
    """The seed stay's model file, written once from the in-memory model."""
    path = tmp_path_factory.mktemp("seed_model") / "seed_2c.model.json"
    model_file.save_model(seed_model, path)
    return path


@pytest.fixture(scope="session")
def loaded_model(model_path):
    """The seed stay's model as loaded back from its file."""
    return model_file.load_model(model_path)


@pytest.fixture(scope="session")
def seed_only_config(seed_config, paper_aero):
    """The seed stay with the calibrated coefficients alone, as the paper applies them
    (:func:`paper_aero`: every speed, theta about 40-50.35 deg and the images): most
    directions are then outside every set's validity. (Its aero path names the shipped
    set it is widened from.)"""
    return dataclasses.replace(seed_config, aero_sets=(paper_aero,), aero=paper_aero,
                               aero_paths=(seed_config.aero_path,))


@pytest.fixture(scope="session")
def seed_only_model(seed_only_config):
    """The precomputed model of :func:`seed_only_config`."""
    return precompute.build_model(seed_only_config)


@pytest.fixture(scope="session")
def calibrated_only_model(seed_config):
    """The seed stay with the shipped calibrated set alone, Reynolds range included: a
    wind is assessed only for yaw 29-31 deg and V 12.56-21 m/s (and its images)."""
    return precompute.build_model(dataclasses.replace(
        seed_config, aero_sets=(seed_config.aero,), aero_paths=(seed_config.aero_path,)))


@pytest.fixture(scope="session")
def seed_only_model_path(seed_only_model, tmp_path_factory):
    """The model file of :func:`seed_only_model` (quick to build; the property tests
    damage copies of it)."""
    path = tmp_path_factory.mktemp("seed_only_model") / "seed_2c_seed_only.model.json"
    model_file.save_model(seed_only_model, path)
    return path


@pytest.fixture(scope="session")
def table_reader():
    """read(table, inclination, theta) -> V_cr [m/s] and damping(table, inclination, theta,
    speed): a direction table read through the package's one lookup (margin), at any real
    wind angle [rad], float or array in, same kind out."""
    import numpy as np

    from cable_gallop_ros.margin import MarginEvaluator
    from cable_gallop_ros.mechanics.angles import wrap_two_pi

    evaluators = {}

    def evaluator(table, inclination):
        key = (id(table), inclination)
        if key not in evaluators:
            evaluators[key] = (table, MarginEvaluator.for_table(table, inclination))
        return evaluators[key][1]

    def read(table, inclination, theta):
        ev = evaluator(table, inclination)
        wrapped = wrap_two_pi(np.asarray(theta, dtype=float))
        values = np.array([ev.critical_speed_at(float(t)) for t in wrapped.ravel()])
        return float(values[0]) if np.ndim(theta) == 0 else values.reshape(np.shape(theta))

    def damping(table, inclination, theta, speed):
        ev = evaluator(table, inclination)
        out = ev.evaluate_batch(wrap_two_pi(np.asarray(theta, dtype=float)),
                                np.asarray(speed, dtype=float))["damping_ratio"]
        return float(out) if np.ndim(out) == 0 else out

    read.damping = damping
    return read


#: What a vibration recipe simulates (:func:`vibration_bags.simulate_recipe`): records of
#: recipes equal in these fields are the same simulation.
SIMULATED_FIELDS = ("cable", "tension_factor", "stay", "wind", "sensor", "settings", "modes")


@pytest.fixture(scope="session")
def calm_record():
    """20 minutes of the calm preset, simulated once per session: (recipe, stay, result).
    The load_cell preset's accelerometer and wind are the calm one's (its load cell is
    written from the result with its own noise stream), so its tests start from this
    too (they check that the two recipes simulate the same fields)."""
    from cable_gallop_ros.vibration_bags import preset_recipe, simulate_recipe

    recipe = preset_recipe("calm", duration=1200.0)
    stay, result = simulate_recipe(recipe)
    return recipe, stay, result


@pytest.fixture()
def probe(ros_env, request):
    """A probe node (ros_helpers.Probe) on the module's private graph (its ``ros_env``
    fixture), named after the module and the test, closed after the test."""
    import ros_helpers as rh

    module = request.module.__name__.removeprefix("test_")
    p = rh.Probe(f"{module}_{request.node.name.split('[')[0]}")
    try:
        yield p
    finally:
        p.close()
