"""A terrain per sector of wind directions (cable files' ``wind.profile.sectors``).

The direction table covers the reduced angle; a node stands for four directions and,
where they see different terrains, holds the envelope of their results. Checked here:
one sector over the whole circle is the single-terrain model bit for bit; terrains laid
out so that each node's four directions share one give, on each side of the folded
boundary, that terrain's own direct solves; a node whose directions see two terrains
holds the least V_cr, the union of the windows and the least damping of both; the model
file and the precompute summary record the sectors; the anemometer is converted with
the sector of the wind's direction, the same way by the monitor and the vector engine.
"""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
import yaml

from cable_gallop_ros import config as config_module
from cable_gallop_ros import model_file, model_summary, precompute
from cable_gallop_ros.mechanics import direction_table
from cable_gallop_ros.mechanics.directions import stability_problem_at
from cable_gallop_ros.mechanics.sector_wind import SectorSpans
from cable_gallop_ros.mechanics.span_wind import WindModel
from cable_gallop_ros.mechanics.wind_profile import TerrainSector, WindProfile
from cable_gallop_ros.yaml_fields import ConfigError

PROFILE_CABLE = "config/cables/seed_2c_profile.yaml"
BASE = {"code": "EN1991", "lower_anchorage_height": 50.0}
# terrain 0 (open sea) for winds within 45 deg of the cable plane's normal, IV (city)
# within 45 deg of the plane: each reduced angle's four directions share a terrain
QUARTERS = [{"from_deg": -45.0, "to_deg": 45.0, "terrain_category": "0"},
            {"from_deg": 45.0, "to_deg": 135.0, "terrain_category": "IV"},
            {"from_deg": 135.0, "to_deg": 225.0, "terrain_category": "0"},
            {"from_deg": 225.0, "to_deg": 315.0, "terrain_category": "IV"}]
SEA, CITY = ("0", None), ("IV", None)


def _mapping(repo_root, profile: dict) -> dict:
    source = yaml.safe_load((repo_root / PROFILE_CABLE).read_text())
    source = copy.deepcopy(source)
    source["wind"]["profile"] = profile
    source["aero"] = [str(repo_root / "config" / "aero" / name)
                      for name in ("seed_2c.yaml", "smooth_cylinder.yaml")]
    source["model"].update(direction_max_step_deg=10.0, direction_tolerance=1.0,
                           report_cases=[])
    return source


def _config(repo_root, profile: dict):
    return config_module.cable_from_mapping(_mapping(repo_root, profile), "sectors test")


@pytest.fixture(scope="module")
def models(repo_root):
    """The shipped profile stay (coarse table): terrain II, terrain II as one sector
    over the circle, and the QUARTERS layout."""
    profiles = {"single": {**BASE, "terrain_category": "II"},
                "one": {**BASE, "sectors": [{"from_deg": 0.0, "to_deg": 360.0,
                                             "terrain_category": "II"}]},
                "quarters": {**BASE, "sectors": QUARTERS}}
    return {name: precompute.build_model(_config(repo_root, p)) for name, p in profiles.items()}


def test_one_sector_over_the_circle_is_the_single_terrain_model(models):
    single, one = models["single"].table, models["one"].table
    for name in ("theta_reduced", "alpha", "beta", "status", "critical_speed",
                 "deciding_set", "speed_range", "critical_branch", "damping_ratio",
                 "held_below"):
        assert np.array_equal(getattr(single, name), getattr(one, name), equal_nan=True), name
    assert single.windows == one.windows and single.segments == one.segments
    assert models["single"].design_point == models["one"].design_point


def _direct(model, terrain, theta):
    span = precompute.span_of_model(model).spans[terrain]
    problem = stability_problem_at(
        model.galerkin, model.aero_sets, model.inclination, model.speed_factor, theta,
        diameter=model.diameter, kinematic_viscosity=model.kinematic_viscosity, span=span)
    return problem.find_onsets(150.0)


def test_each_quarter_gives_its_own_terrains_results(models):
    """Below 45 deg every node is the open-sea terrain's direct solve, above it the
    city's, bit for bit; 45 deg is a double node holding both."""
    model = models["quarters"]
    table = model.table
    theta = table.theta_reduced
    at_edge = np.flatnonzero(np.isclose(theta, math.radians(45.0), rtol=0, atol=1e-12))
    assert len(at_edge) == 2 and table.double_node[at_edge].all()
    picks = [k for k in range(len(theta)) if theta[k] < math.radians(35.0)][::3]
    picks += [k for k in range(len(theta)) if theta[k] > math.radians(55.0)][::3]
    picks += list(at_edge)
    for k in picks:
        terrain = SEA if k == at_edge[0] or theta[k] < math.radians(45.0) else CITY
        search = _direct(model, terrain, float(theta[k]))
        assert table.critical_speed[k] == search.critical_speed
        assert table.windows[k] == search.windows
    # and the terrains differ there (the check above could not pass by accident)
    left, right = at_edge
    assert table.critical_speed[left] != table.critical_speed[right]
    # the design direction (45 deg) lies on the boundary: its point is the lower side's,
    # as the double node's conservative copy, and so is a direct solve there
    lower = min((left, right), key=lambda k: table.critical_speed[k])
    assert model.design_point["unstable_windows"][0][0] == table.critical_speed[lower]
    here = precompute.stability_at(model, math.radians(45.0)).find_onsets(150.0)
    assert here.critical_speed == table.critical_speed[lower]


def test_a_node_seeing_two_terrains_holds_their_envelope(models):
    """Sea for winds from one side of the cable plane, city from the other: every node
    stands for directions of both, and holds the least V_cr, the union of the windows,
    the least damping and the speeds where both are assessed."""
    model = models["quarters"]
    halves = WindProfile(code="EN1991", lower_anchorage_height=50.0, sectors=(
        TerrainSector(-90.0, 90.0, "0"), TerrainSector(90.0, 270.0, "IV")))
    quarters = precompute.span_of_model(model)
    assert quarters.image_terrains(math.radians(20.0)) == (SEA,)
    assert quarters.image_terrains(math.radians(65.0)) == (CITY,)
    one = quarters.spans[SEA]
    spans = SectorSpans(one.static, WindModel(profile=halves, local_inclination=True),
                        one.grid, one._shapes)
    for degrees in (0.0, 20.0, 65.0, 90.0):
        assert spans.image_terrains(math.radians(degrees)) == (SEA, CITY)
    theta = math.radians(40.0)
    nodes = []
    for terrain in (SEA, CITY):
        problem = stability_problem_at(
            model.galerkin, model.aero_sets, model.inclination, model.speed_factor, theta,
            diameter=model.diameter, kinematic_viscosity=model.kinematic_viscosity,
            span=spans.spans[terrain])
        nodes.append(direction_table._solved_node(problem, 150.0))
    envelope = direction_table._envelope(nodes)
    assert envelope.speed == min(n.speed for n in nodes)
    assert nodes[0].speed != nodes[1].speed  # two terrains, two answers
    unstable = np.linspace(5.0, 60.0, 221)
    inside = [any(a <= v <= b for a, b in envelope.search.windows) for v in unstable]
    either = [any(a <= v <= b for n in nodes for a, b in n.search.windows) for v in unstable]
    assert inside == either
    speeds = np.linspace(0.5, 40.0, 80)
    expected = np.minimum(*(n.problem.least_damping_ratio(speeds) for n in nodes))
    assert np.array_equal(envelope.problem.least_damping_ratio(speeds), expected,
                          equal_nan=True)
    low, high = envelope.problem.speed_range
    assert low == max(n.problem.speed_range[0] for n in nodes)
    assert high == min(n.problem.speed_range[1] for n in nodes)


def test_the_model_file_and_the_summary_record_the_sectors(models, tmp_path):
    model = models["quarters"]
    path = tmp_path / "quarters.model.json"
    model_file.save_model(model, path)
    loaded = model_file.load_model(path)
    assert loaded.wind_model == model.wind_model
    assert [s.to_json() for s in loaded.wind_model.profile.sectors] == QUARTERS
    summary = model_summary.wind_model_summary(loaded)
    assert [{k: v for k, v in s.items() if k != "k_v_mid"} for s in summary["sectors"]] \
        == QUARTERS
    sea, city = summary["sectors"][0]["k_v_mid"], summary["sectors"][1]["k_v_mid"]
    assert sea > city > 1.0  # rougher terrain, slower wind at the stay
    # k_v at the design direction (45 deg) is the sector's holding it, [45, 135): the city
    assert summary["k_v_mid"] == pytest.approx(city, rel=1e-15)
    # margin's U = k_v V takes the direction's sector
    for degrees, terrain in ((20.0, sea), (60.0, city), (170.0, sea)):
        along = model_summary.along_span_ranges(loaded, math.radians(degrees), 20.0, None)
        assert along["speed_factor"] == pytest.approx(terrain, rel=1e-15)
    # a damaged sector list is refused, naming the field
    envelope = json.loads(path.read_text())
    envelope["payload"]["wind_model"]["profile"]["sectors"][1]["from_deg"] = 50.0
    envelope["sha256"] = __import__("hashlib").sha256(
        model_file.canonical_json(envelope["payload"]).encode()).hexdigest()
    path.write_text(json.dumps(envelope))
    with pytest.raises(model_file.ModelFileError, match=r"wind_model.profile.*gap"):
        model_file.load_model(path)


@pytest.mark.parametrize("profile, message", [
    ({"sectors": [{"from_deg": 0, "to_deg": 90, "terrain_category": "II"},
                  {"from_deg": 100, "to_deg": 360, "terrain_category": "III"}]},
     r"'wind.profile.sectors\[1\].from_deg' must be 90, .*a gap"),
    ({"sectors": [{"from_deg": 0, "to_deg": 90, "terrain_category": "II"},
                  {"from_deg": 80, "to_deg": 360, "terrain_category": "III"}]},
     r"sectors\[1\].from_deg' .*an overlap"),
    ({"sectors": [{"from_deg": 0, "to_deg": 90, "terrain_category": "II"},
                  {"from_deg": 90, "to_deg": 350, "terrain_category": "III"}]},
     r"sectors\[1\].to_deg' must be 360"),
    ({"sectors": [{"from_deg": 90, "to_deg": 90, "terrain_category": "II"}]},
     r"sectors\[0\].to_deg' must be above from_deg"),
    ({"terrain_category": "II",
      "sectors": [{"from_deg": 0, "to_deg": 360, "terrain_category": "II"}]},
     r"'wind.profile.terrain_category' is given per sector"),
    ({"sectors": [{"from_deg": 0, "to_deg": 360, "terrain_category": "VII"}]},
     r"sectors\[0\].terrain_category' must be one of"),
    ({"sectors": [{"from_deg": 0, "to_deg": 360, "exponent": 0.2}]},
     r"sectors\[0\].exponent' is not used by EN1991"),
    ({"sectors": [{"from_deg": 0, "to_deg": 360, "terrain_category": "II",
                   "direction": 5}]}, r"sectors\[0\].direction' is not a known field"),
    ({"sectors": [{"from_deg": 0, "to_deg": 360}]},
     r"sectors\[0\].terrain_category' must be one of"),
    ({"sectors": []}, r"'wind.profile.sectors' must be a non-empty list"),
    ({"sectors": "all"}, r"'wind.profile.sectors' must be a non-empty list"),
])
def test_bad_sector_lists_are_refused_naming_the_key(repo_root, profile, message):
    with pytest.raises(ConfigError, match=message):
        _config(repo_root, {**BASE, **profile})


def test_a_sector_through_north_and_a_power_law(repo_root):
    loaded = _config(repo_root, {"code": "power", "lower_anchorage_height": 50.0, "sectors": [
        {"from_deg": 15.0, "to_deg": 345.0, "exponent": 0.22},
        {"from_deg": 345.0, "to_deg": 375.0, "exponent": 0.12}]})
    profile = loaded.wind.profile
    assert profile.terrains_at(0.0) == ((None, 0.12),)
    assert profile.terrains_at(180.0) == ((None, 0.22),)
    assert profile.terrains_at(345.0) == ((None, 0.22), (None, 0.12))  # on the boundary


# -- the anemometer: the profile of the wind's sector ---------------------------------


def _values(**changes):
    from cable_gallop_ros import parameters

    return {p.name: p.default for p in parameters.SCHEMA} | changes


def _halves(first_from: float) -> WindProfile:
    return WindProfile(code="EN1991", lower_anchorage_height=50.0, sectors=(
        TerrainSector(first_from, first_from + 180.0, "0"),
        TerrainSector(first_from + 180.0, first_from + 360.0, "IV")))


def test_the_anemometer_is_converted_with_its_directions_terrain():
    """Two stays with opposite chords (bearings 90 and 270 deg) whose sectors in their
    own theta name the same compass terrains: one factor per compass sector, 1/k_v(z_a)
    of that terrain, the larger on a boundary; the vector engine's averages apply the
    same factors bit for bit; a stay with other terrains is refused."""
    from cable_gallop_ros.monitor import MonitorSettings
    from cable_gallop_ros.parameters import ParameterError
    from cable_gallop_ros.vector.windows import bounded_averages, exact_averages

    profiles = {"east": _halves(0.0), "west": _halves(-180.0)}
    bearings = {"east": math.radians(90.0), "west": math.radians(270.0)}
    settings = MonitorSettings.from_parameters(
        _values(speed_conversion="model", anemometer_height=40.0), profiles, bearings)
    sea = 1.0 / float(_halves(0.0).terrains()[SEA].factor(np.array([40.0]))[0])
    city = 1.0 / float(_halves(0.0).terrains()[CITY].factor(np.array([40.0]))[0])
    assert city > sea
    for degrees, factor in ((90.0, sea), (10.0, sea), (270.0, city), (190.0, city),
                            (0.0, city), (180.0, city)):
        assert settings.reference_speed(10.0, math.radians(degrees)) == 10.0 * factor

    rng = np.random.default_rng(11)
    count = np.full(400, 7.0)
    directions = rng.uniform(0.0, 2.0 * math.pi, (7, 400))
    speeds = rng.uniform(2.0, 30.0, (7, 400))
    sums = np.stack([speeds.sum(0), np.cos(directions).sum(0), np.sin(directions).sum(0)])
    exact = exact_averages(np.arange(400), sums, count, settings.conversion)
    one_by_one = [settings.reference_speed(float(m), float(d))
                  for m, d in zip(exact.measured_speed, exact.direction_from)]
    assert np.array_equal(exact.reference_speed, one_by_one)
    bounds = bounded_averages(np.arange(400), sums, np.full(sums.shape, 1e-12), count,
                              settings.conversion)
    held = bounds.known
    assert np.all(bounds.speed_low[held] <= exact.reference_speed[held])
    assert np.all(exact.reference_speed[held] <= bounds.speed_high[held])

    with pytest.raises(ParameterError, match="different terrains at some compass"):
        MonitorSettings.from_parameters(_values(speed_conversion="model"),
                                        {"east": _halves(0.0), "west": _halves(0.0)},
                                        bearings)


def test_the_node_and_the_vector_replay_convert_alike(models, tmp_path):
    """The veering storm's wind crosses the sector boundaries: the monitor (the node's
    one-by-one path) and the vector engine give the same summary and rows, with the
    anemometer converted by the sector of each mean direction."""
    from cable_gallop_ros.margin import MarginEvaluator
    from cable_gallop_ros.monitor import MonitorSettings, StaySpec, stay_bearings, stay_profiles
    from cable_gallop_ros.replay.engines import replay_bag
    from cable_gallop_ros.replay.setup import ReplayOptions, ReplaySetup

    # the bag veers from 46 to 79 deg; chords at 110 deg put a boundary at 65 deg (the
    # turned stay's theta is half a turn away: the quarters name the same terrains)
    evaluator = MarginEvaluator(models["quarters"]).oriented(math.radians(110.0))
    stays = [StaySpec("c11", evaluator), StaySpec("c12", evaluator.oriented(
        math.radians(290.0)))]
    settings = MonitorSettings.from_parameters(
        _values(speed_conversion="model", anemometer_height=30.0), stay_profiles(stays),
        stay_bearings(stays))
    assert settings.speed_sectors is not None and len(settings.speed_sectors.starts) == 4
    setup = ReplaySetup(stays, settings)
    bag = __import__("pathlib").Path(__file__).resolve().parents[1] / "bags" / "veer.mcap"
    results = {}
    for engine in ("stream", "vector"):
        results[engine] = replay_bag(bag, setup, ReplayOptions(
            csv_path=str(tmp_path / f"{engine}.csv"), engine=engine))
    assert results["stream"].to_json() == results["vector"].to_json()
    import csv

    rows = {engine: list(csv.DictReader((tmp_path / f"{engine}.csv").open()))
            for engine in results}
    assert len(rows["stream"]) == len(rows["vector"]) > 100
    for a, b in zip(rows["stream"], rows["vector"]):
        assert a["reference_speed"] == b["reference_speed"]  # V, bit for bit
        assert a["level"] == b["level"] and a["stay"] == b["stay"]
    # the wind came from both terrains' sectors
    sea = [((float(r["theta_deg"]) + 45.0) % 180.0) < 90.0 for r in rows["stream"]
           if r["stay"] == "c11"]
    assert any(sea) and not all(sea)
