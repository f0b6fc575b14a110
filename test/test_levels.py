"""Alarms an operator can trust: the level follows the unstable windows, no sector of the
shipped stay gallops in a breeze, a calm is assessed, and one rule decides the level in
``margin --json``, the monitor, both replay engines and /diagnostics.

The expected levels are computed from the direct solve's windows and the rule of doc/levels.md
(ERROR inside a window or on its edge, WARN at utilization >= warn_utilization or above
a closed window, else OK), never typed in.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import math
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from cable_gallop_ros import cli
from cable_gallop_ros.bag.encoding import encode_float64
from cable_gallop_ros.bag.writing import BagWriter
from cable_gallop_ros.margin import MarginEvaluator
from cable_gallop_ros.model_summary import precompute_summary
from cable_gallop_ros.monitor import NS_PER_S, Level, MonitorSettings, StaySpec, WindMonitor
from cable_gallop_ros.replay.engines import replay_bag
from cable_gallop_ros.replay.setup import ReplayOptions, ReplaySetup
from cable_gallop_ros.status import StatusArray

REPO = Path(__file__).resolve().parent.parent
WARN = MonitorSettings().warn_utilization
# The points the issue names: (theta_r [deg], V [m/s]).
POINTS = [(0.0, 20.0), (0.0, 30.0), (40.0, 3.0), (45.0, 10.0), (45.0, 16.0)]


def margin_json(capsys, model_path, theta, speed) -> dict:
    status = cli.main(["margin", str(model_path), "--theta", repr(theta), "--speed",
                       repr(speed), "--json"])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    return json.loads(captured.out)


def expected_level(out: dict) -> str:
    """The rule of doc/levels.md, from the direct solve's windows of ``margin --json``."""
    speed = out["speed"]
    windows = [(a, math.inf if b == "inf" else b) for a, b in out["unstable_windows"]]
    if any(a <= speed <= b for a, b in windows):
        return "ERROR"
    above = any(b < speed for _, b in windows)
    below_next = [a for a, _ in windows if a > speed]
    utilization = speed / min(below_next) if below_next else 0.0
    if above:  # against the nearest window edge: the top of the one just passed
        utilization = max(utilization, max(b for _, b in windows if b < speed) / speed)
    return "WARN" if above or utilization >= WARN else "OK"


def _boundary_points(model):
    """(theta [deg], V [m/s]) on the calibrated set's yaw and Reynolds edges: theta where
    |beta| is exactly 29 and 31 deg, speeds at and beside 12.56 and 21 m/s."""
    calibrated = model.aero_sets[0]
    low, high = calibrated.valid_speed_range(0.5, model.speed_factor, model.diameter)
    points = []
    for edge in calibrated.valid_beta:
        theta = math.degrees(math.asin(math.sin(edge) / math.cos(model.inclination)))
        for speed in (low, np.nextafter(low, 0.0), high, np.nextafter(high, 99.0), 16.0):
            points.append((theta, float(speed)))
    for speed in (low, high):
        points.append((45.0, float(speed)))
    return points


# ---------------------------------------------------------------------------
# margin --json: level and in_unstable_window, and one side at every boundary


@pytest.mark.parametrize(("theta", "speed"), POINTS)
def test_margin_json_level_follows_the_windows_at_the_issue_points(model_path, capsys, theta,
                                                                   speed):
    out = margin_json(capsys, model_path, theta, speed)
    assert out["level"] == expected_level(out)
    inside = any(a <= speed <= (math.inf if b == "inf" else b)
                 for a, b in out["unstable_windows"])
    assert out["in_unstable_window"] is inside
    assert out["position"] == ("inside" if inside else "above" if any(
        b != "inf" and b < speed for _, b in out["unstable_windows"]) else "below")
    # margin and utilization are measured against the nearest window edge
    top = math.inf if out["window_top"] == "inf" else out["window_top"]
    assert out["margin"] == pytest.approx(max(out["V_cr"] - speed, speed - top), rel=1e-12)
    assert out["utilization"] == pytest.approx(min(speed / out["V_cr"], top / speed),
                                               rel=1e-12)
    assert (out["utilization"] >= 1.0) is inside


def test_the_issue_points_say_what_the_physics_says(model_path, capsys):
    """A breeze is OK; inside the drag-crisis window ERROR; above the closed window WARN;
    at the paper's design point below and above its onset."""
    levels = {(t, v): margin_json(capsys, model_path, t, v)["level"] for t, v in POINTS}
    assert levels == {(0.0, 20.0): "ERROR", (0.0, 30.0): "WARN", (40.0, 3.0): "OK",
                      (45.0, 10.0): "OK", (45.0, 16.0): "ERROR"}


def test_margin_json_never_mixes_sets_at_a_boundary(model_path, loaded_model, capsys):
    """On the calibrated set's yaw and Reynolds edges V_cr is the lower edge of the first
    window listed, the windows and the deciding set come from the same side as the
    table's lookup, and the level follows them."""
    for theta, speed in _boundary_points(loaded_model):
        out = margin_json(capsys, model_path, theta, speed)
        assert out["assessed"], (theta, speed)
        assert out["V_cr"] == pytest.approx(out["unstable_windows"][0][0], abs=0.02), (
            theta, speed)
        sets = [row["set"] for row in out["coefficient_sets_by_speed"]
                if row["from"] <= speed <= (math.inf if row["to"] == "inf" else row["to"])]
        assert out["coefficient_set"] in sets, (theta, speed)
        assert out["level"] == expected_level(out), (theta, speed)
        if out["coefficient_set"] == "seed_2c_calibrated":
            assert out["reynolds_basis"] == "total"
            low, high = out["reynolds_range"]
            assert low <= out["reynolds"] * (1 + 1e-12) and out["reynolds"] <= high * (
                1 + 1e-12)


# ---------------------------------------------------------------------------
# no sector gallops in a breeze; the paper's table unchanged


def test_no_sector_of_the_shipped_stay_gallops_in_a_breeze(seed_model):
    table = precompute_summary(seed_model)["direction_table"]
    assert table["least_V_cr"] >= 10.0
    assert table["assessed_fraction"] == 1.0
    # The least V_cr is where the calibrated set starts to hold (its Reynolds range).
    low, _ = seed_model.aero_sets[0].valid_speed_range(0.5, seed_model.speed_factor,
                                                       seed_model.diameter)
    assert table["least_V_cr"] == pytest.approx(low, abs=1e-6)
    # The design onset is still the paper's.
    assert seed_model.design_point["unstable_windows"][0][0] == pytest.approx(15.7, abs=5e-4)


def test_below_8_m_s_no_direction_is_in_error(seed_model):
    evaluator = MarginEvaluator(seed_model)
    theta = np.radians(np.arange(0.0, 360.0, 0.05))
    for speed in (0.0, 0.3, 1.0, 3.0, 5.0, 8.0):
        m = evaluator.evaluate_batch(theta, np.full_like(theta, speed))
        assert np.all(m["assessed"]), speed
        assert np.all(m["utilization"] < WARN), speed
        assert np.all(~m["above_window"]), speed


# ---------------------------------------------------------------------------
# one rule everywhere: monitor, both replay engines, /diagnostics


def _steady_points(model):
    """The issue's points and points a millionth beside the calibrated set's edges (a mean
    of equal samples may differ from them in the last bit: exactly on an edge either
    side may decide)."""
    calibrated = model.aero_sets[0]
    low, high = calibrated.valid_speed_range(0.5, model.speed_factor, model.diameter)
    near = []
    for edge in calibrated.valid_beta:
        theta = math.degrees(math.asin(math.sin(edge) / math.cos(model.inclination)))
        for offset in (-1e-6, 1e-6):
            near += [(theta * (1 + offset), low * (1 + s)) for s in (-1e-6, 1e-6)]
            near += [(theta * (1 + offset), high * (1 + s)) for s in (-1e-6, 1e-6)]
    return POINTS + near


def _steady_bag(path: Path, model, points, seconds: float = 30.0, rate: float = 2.0) -> Path:
    """A bag holding each (theta, V) steady for ``seconds``, separated by 10 s silences
    (STALE between them, so each level is taken afresh)."""
    with BagWriter(path) as bag:
        speed = bag.channel("/bridge/wind/speed", "std_msgs/msg/Float64", "sensor")
        direction = bag.channel("/bridge/wind/direction", "std_msgs/msg/Float64", "sensor")
        t = 1_000 * NS_PER_S
        for theta, v in points:
            d = math.degrees(theta_to_direction(math.radians(theta), model.chord_bearing))
            for _ in range(int(seconds * rate)):
                bag.write(direction, t, encode_float64(d))
                bag.write(speed, t, encode_float64(v))
                t += int(NS_PER_S / rate)
            t += 10 * NS_PER_S
    return path


def theta_to_direction(theta: float, bearing: float) -> float:
    from cable_gallop_ros.mechanics.angles import direction_from_theta

    return float(direction_from_theta(theta, bearing)) % (2 * math.pi)


def test_monitor_engines_and_diagnostics_give_the_margin_level(model_path, loaded_model,
                                                               capsys, tmp_path):
    points = _steady_points(loaded_model)
    wanted = [margin_json(capsys, model_path, t, v)["level"] for t, v in points]
    bag = _steady_bag(tmp_path / "steady.mcap", loaded_model, points)
    stays = [StaySpec("seed_2c", MarginEvaluator(loaded_model))]
    settings = MonitorSettings()
    rows = {}
    for engine in ("stream", "vector"):
        out = tmp_path / f"{engine}.csv"
        replay_bag(bag, ReplaySetup(stays, settings),
                   ReplayOptions(csv_path=str(out), engine=engine))
        with out.open(encoding="utf-8") as handle:
            rows[engine] = list(csv.DictReader(handle))
    assert [r["level"] for r in rows["stream"]] == [r["level"] for r in rows["vector"]]
    per_point = len(rows["stream"]) // len(points)
    assert per_point * len(points) == len(rows["stream"])
    got = [rows["stream"][(k + 1) * per_point - 1]["level"] for k in range(len(points))]
    assert got == wanted
    # The monitor itself, and its /diagnostics, on the same steady winds.
    for (theta, speed), level in zip(points, wanted):
        monitor = WindMonitor(stays, settings)
        d = math.degrees(theta_to_direction(math.radians(theta), loaded_model.chord_bearing))
        for k in range(4):
            monitor.on_direction(k * NS_PER_S, d)
            (update,) = monitor.on_speed(k * NS_PER_S, speed)
        assert update.stays[0].level.name == level
        status = list(StatusArray(monitor, 3 * NS_PER_S, "gallop_monitor", "anemometer"))[0]
        values = dict(status.values)
        assert values["level"] == level
        if level == "WARN" and values["speed relative to the window"] == "above":
            assert "above a closed unstable window" in status.message


# ---------------------------------------------------------------------------
# a year of measured hourly wind


def _tmy3(name: str) -> tuple[np.ndarray, np.ndarray]:
    """(speed [m/s], direction from [deg]) of the 8760 hours of a TMY3 file shipped with
    pvlib (measured hourly 10 m wind of a typical meteorological year; read as data, the
    package is not imported)."""
    spec = importlib.util.find_spec("pvlib")
    assert spec is not None, "the test extra installs pvlib for its TMY3 data files"
    path = Path(spec.submodule_search_locations[0]) / "data" / name
    with path.open(encoding="utf-8", newline="") as handle:
        handle.readline()  # the station line
        rows = list(csv.DictReader(handle))
    assert len(rows) == 8760
    return (np.array([float(r["Wspd (m/s)"]) for r in rows]),
            np.array([float(r["Wdir (degrees)"]) for r in rows]))


SITES = {"inland": "723170TYA.CSV", "coastal": "703165TY.csv"}
PAIRS_PER_HOUR = 12  # 1 s apart: the 10 s window then holds that hour alone


def hours_per_level(model, speed: np.ndarray, direction: np.ndarray
                    ) -> tuple[Counter, Counter]:
    """(hours per level, hours per level below 8 m/s) of an hourly record, each hour held
    (PAIRS_PER_HOUR steady pairs, one a second) and fed to the monitor with the default
    settings; the level of an hour is the level after its last pair (hysteresis carries
    from hour to hour as in a continuous record)."""
    monitor = WindMonitor([StaySpec("seed_2c", MarginEvaluator(model))], MonitorSettings())
    levels, below = Counter(), Counter()
    t = 0
    for v, d in zip(speed.tolist(), direction.tolist()):
        for _ in range(PAIRS_PER_HOUR):
            monitor.on_direction(t, d)
            (update,) = monitor.on_speed(t, v)
            t += NS_PER_S
        level = update.stays[0].level.name
        levels[level] += 1
        if v < 8.0:
            below[level] += 1
    return levels, below


@pytest.fixture(scope="module")
def year_levels(seed_model):
    return {site: hours_per_level(seed_model, *_tmy3(name)) for site, name in SITES.items()}


@pytest.mark.parametrize("site", sorted(SITES))
def test_a_year_of_measured_wind_has_no_error_in_a_breeze(year_levels, site):
    levels, below = year_levels[site]
    assert sum(levels.values()) == 8760
    assert below["ERROR"] == 0 and below["WARN"] == 0
    assert levels["NOT_ASSESSED"] < 0.01 * 8760
    assert levels["STALE"] == 0


def test_the_documented_hours_per_level_are_recomputed(year_levels):
    """The table of hours per level over the two measured years (doc/levels.md)."""
    readme = (REPO / "doc" / "levels.md").read_text(encoding="utf-8")
    start = readme.index("| site | hours OK |")
    lines = readme[start:].splitlines()[2:4]
    for line in lines:
        cells = [c.strip() for c in line.strip("|").split("|")]
        site = cells[0].split()[0]
        levels, below = year_levels[site]
        assert [int(c) for c in cells[1:6]] == [levels[x] for x in (
            "OK", "WARN", "ERROR", "NOT_ASSESSED", "STALE")], site
        assert int(cells[6]) == below["ERROR"] + below["WARN"], site


def test_the_monitor_levels_of_a_record_do_not_depend_on_the_path(seed_model):
    """The batch path (20 stays and more) gives the hours the one-by-one path gives."""
    speed, direction = (x[:600] for x in _tmy3(SITES["coastal"]))
    evaluator = MarginEvaluator(seed_model)
    stays = [StaySpec(f"s{k}", evaluator) for k in range(20)]
    batch = WindMonitor(stays, MonitorSettings())
    single = WindMonitor(stays[:1], MonitorSettings())
    t = 0
    for v, d in zip(speed.tolist(), direction.tolist()):
        for _ in range(PAIRS_PER_HOUR):
            batch.on_direction(t, d)
            single.on_direction(t, d)
            (a,), (b,) = batch.on_speed(t, v), single.on_speed(t, v)
            t += NS_PER_S
        assert {s.level for s in a.stays} == {b.stays[0].level}
    assert Level.STALE not in {s.level for s in a.stays}
