"""The field tables of doc/json.md are the fields the writers print.

Every command a table documents is run (in its own process, as a user runs it) and its JSON
is walked together with the table: a field printed but not documented, a documented field
that no run prints, or an object documented where a value is printed, fails. Map keys
(`<mode>`, `<stay>`, ...) stand for every key of their object. The CSV headers are compared
with the column lists of the page.
"""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PAGE = REPO / "doc" / "json.md"
BAGS = REPO / "bags"
CABLE = REPO / "config" / "cables" / "seed_2c.yaml"
# Two accelerometers on the paper's stay (the bundled bags carry one on /seed_2c/accel; the
# second topic is silent): `health` with its `sensors`.
TWO_SENSORS = """\
/**/gallop_monitor:
  ros__parameters:
    stay_names: [seed_2c]
    stays:
      seed_2c:
        cable_file: package://cable_gallop_ros/config/cables/seed_2c.yaml
        accelerometer: {topic: /seed_2c/accel, rate: 2.0, design_speed: 25.0}
        accelerometer_2: {topic: /seed_2c/accel_2, rate: 2.0, design_speed: 25.0}
"""


#: One accelerometer with hourly windows: an archive of two 3 h bags gives 6 windows.
HOURLY_WINDOWS = """\
/**/gallop_monitor:
  ros__parameters:
    stay_names: [seed_2c]
    stays:
      seed_2c:
        cable_file: package://cable_gallop_ros/config/cables/seed_2c.yaml
        accelerometer: {topic: /seed_2c/accel, rate: 2.0, window: 3600.0, step: 3600.0}
"""


def cli(*args, cwd: Path, env: dict | None = None, status: int = 0) -> str:
    result = subprocess.run([sys.executable, "-m", "cable_gallop_ros.cli", *map(str, args)],
                            capture_output=True, text=True, timeout=300, cwd=cwd, env=env)
    assert result.returncode == status, result.stderr[-3000:]
    return result.stdout


def cli_json(*args, cwd: Path, env: dict | None = None) -> dict:
    return json.loads(cli(*args, "--json", cwd=cwd, env=env))


# ---------------------------------------------------------------------------
# The page


def page_sections() -> dict[str, str]:
    """The page's second-level sections by heading."""
    text = PAGE.read_text(encoding="utf-8")
    parts = re.split(r"^## (.+)$", text, flags=re.M)
    return dict(zip(parts[1::2], parts[2::2]))


def documented(heading: str, table: int = 0) -> list[tuple[str, bool]]:
    """(path, optional) of each row of the ``table``-th field table under ``heading``."""
    tables = re.split(r"\n\n(?=\| field \|)", page_sections()[heading])[1:]
    rows = re.findall(r"^\| `([^`]+)`( \*\([^)]*\)\*)? \|", tables[table], flags=re.M)
    assert rows, f"no field table under {heading!r}"
    return [(path, bool(condition)) for path, condition in rows]


def columns(after: str) -> list[str]:
    """The backticked names of the paragraph that starts with ``after``."""
    text = PAGE.read_text(encoding="utf-8")
    paragraph = text[text.index(after) + len(after):].split("\n\n")[0]
    return re.findall(r"`([^`]+)`", paragraph)


class Node:
    """One documented field: its children by key (``<...>``: any key), whether it is a
    list of objects, whether it may be absent, whether a run printed it."""

    def __init__(self) -> None:
        self.children: dict[str, Node] = {}
        self.is_list = False
        self.optional = False
        self.seen = False


def tree(fields: list[tuple[str, bool]]) -> Node:
    root = Node()
    for path, optional in fields:
        node = root
        for token in path.split("."):
            key = token.removesuffix("[]")
            node = node.children.setdefault(key, Node())
            node.is_list |= token.endswith("[]")
        node.optional = optional
    mark_optional(root)
    return root


def mark_optional(node: Node) -> bool:
    """An object whose fields are all conditional is conditional itself."""
    if node.children:
        flags = [mark_optional(child) for child in node.children.values()]
        node.optional |= all(flags)
    return node.optional


def walk(value, node: Node, where: str, problems: list[str]) -> None:
    """Compare the printed ``value`` with the documented ``node`` (its children)."""
    if not node.children:
        return  # a documented value: its content is not a field list
    if value is None:
        return  # documented "null, else: ..."
    if node.is_list:
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            problems.append(f"{where}: documented as a list of objects, got {value!r:.60}")
            return
        for item in value:
            walk_object(item, node, f"{where}[]", problems)
        return
    if not isinstance(value, dict):
        problems.append(f"{where}: documented as an object, got {value!r:.60}")
        return
    walk_object(value, node, where, problems)


def walk_object(value: dict, node: Node, where: str, problems: list[str]) -> None:
    (any_key,) = [k for k in node.children if k.startswith("<")] or [None]
    if any_key is not None:
        child = node.children[any_key]
        child.seen |= bool(value)
        for key, item in value.items():
            walk(item, child, f"{where}.{key}", problems)
        return
    for key, item in value.items():
        child = node.children.get(key)
        if child is None:
            problems.append(f"{where}.{key}".lstrip(".") + ": printed but not documented")
            continue
        child.seen = True
        walk(item, child, f"{where}.{key}", problems)
    for key, child in node.children.items():
        if key not in value and not child.optional:
            problems.append(f"{where}.{key}".lstrip(".") + ": documented but not printed")


def unseen(node: Node, where: str = "") -> list[str]:
    """Documented fields that no run printed (a map key counts once its map had a key)."""
    out = []
    for key, child in node.children.items():
        path = f"{where}.{key}".lstrip(".")
        if not child.seen:
            out.append(path)
        elif child.children:
            out += unseen(child, path)
    return out


def check(heading: str, *outputs: dict, table: int = 0) -> None:
    root = tree(documented(heading, table))
    problems: list[str] = []
    for output in outputs:
        walk_object(output, root, "", problems)
    assert problems == [], f"{heading}: " + "; ".join(sorted(set(problems)))
    assert unseen(root) == [], f"{heading}: documented, printed by no run"


# ---------------------------------------------------------------------------
# The writers


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("json")
    (folder / "two_sensors.yaml").write_text(TWO_SENSORS, encoding="utf-8")
    return folder


@pytest.fixture(scope="module")
def model(work) -> tuple[Path, dict]:
    path = work / "seed.model.json"
    return path, cli_json("precompute", CABLE, "-o", path, cwd=work)


@pytest.fixture(scope="module")
def profile_model(work) -> tuple[Path, dict]:
    """The shipped stay with the wind along the span, on two modes (cheap)."""
    path = work / "profile.model.json"
    return path, cli_json("precompute", REPO / "config" / "cables" / "seed_2c_profile.yaml",
                          "--modes", "v1,w1", "-o", path, cwd=work)


@pytest.fixture(scope="module")
def sector_model(work) -> dict:
    """The shipped profile stay with a terrain per quarter of the wind angle (sea within
    45 deg of the cable plane's normal, city within 45 deg of the plane), two modes and
    a coarse table."""
    text = (REPO / "config" / "cables" / "seed_2c_profile.yaml").read_text()
    text = text.replace("../aero/", str(REPO / "config" / "aero") + "/").replace(
        "    terrain_category: II\n", "    sectors:\n" + "".join(
            f"      - {{from_deg: {a}, to_deg: {a + 90}, terrain_category: '{t}'}}\n"
            for a, t in ((-45, "0"), (45, "IV"), (135, "0"), (225, "IV"))))
    text = text.replace("direction_max_step_deg: 1.0", "direction_max_step_deg: 10.0").replace(
        "direction_tolerance: 0.01", "direction_tolerance: 1.0")  # a coarse table: cheap
    path = work / "sectors.yaml"
    path.write_text(text)
    return cli_json("precompute", path, "--modes", "v1,w1", "-o", work / "sectors.model.json",
                    cwd=work)


def test_precompute(model, profile_model, sector_model):
    assert profile_model[1]["wind_model"]["profile"]["code"] == "EN1991"
    assert len(sector_model["wind_model"]["sectors"]) == 4
    check("`precompute --json`", model[1], profile_model[1], sector_model)


def test_margin(model, profile_model, work):
    """Inside a window, below one, in a calm and not assessed (above the speeds of every
    set): the same fields."""
    outputs = [cli_json("margin", model[0], "--speed", speed, "--direction", direction,
                        cwd=work)
               for speed, direction in (("16", "45"), ("10", "0"), ("0.3", "0"),
                                        ("700", "0"))]
    assert {o["position"] for o in outputs[:2]} == {"inside", "below"}
    assert outputs[2]["calm"] and not outputs[3]["assessed"]
    along = cli_json("margin", profile_model[0], "--speed", "20", "--theta", "45", cwd=work)
    low, high = along["reynolds_along_span"]
    assert low < along["reynolds"] < high
    check("`margin --json`", *outputs, along)


def test_aero_compare(work):
    out = cli_json("aero-compare", CABLE, "--thetas", "0,45", cwd=work)
    assert out["rows"][0]["sets"]["seed_2c_calibrated"] is None  # null where not valid
    check("`aero-compare --json`", out)


def test_aero_compare_wind_models(work):
    out = cli_json("aero-compare", REPO / "config" / "cables" / "seed_2c_profile.yaml",
                   "--thetas", "0,45", "--wind-model", "uniform,profile+inclination", cwd=work)
    assert out["wind_models"]["uniform"]["kind"] == "uniform"
    check("`aero-compare --wind-model --json`", out)


def test_sweep(model, work):
    out = cli_json("sweep", model[0], "--theta", "45", "--speeds", "15:16:0.5", "--modes",
                   "v1,w2", cwd=work)
    check("`sweep --json`", out)


def test_postcritical(model, work):
    """The design direction near V_cr with one short time integration."""
    out = cli_json("postcritical", model[0], "--theta", "45", "--speeds", "15:16.5:0.25",
                   "--check-speeds", "16.25", "--max-periods", "20", cwd=work)
    assert out["hopf"] is not None and out["time_integration_checks"]
    check("`postcritical --json`", out)


def test_calibrate(work):
    out = cli_json("calibrate", CABLE, "--theta", "45", "--fix", "cd=0.3", "--solve",
                   "cl,cd_slope,cl_slope", "--target", "v1=16.1", "--target", "w1=16.8",
                   "--target", "v1+w2=15.7", "--prefer", "coupled", "-o",
                   work / "calibrated.yaml", cwd=work)
    check("`calibrate --json`", out)


def test_damping_demand(model, work):
    """Without and with the guide's constant (its Scruton numbers null, then given)."""
    bare = cli_json("damping-demand", model[0], "--design-speed", "15", "--step", "10",
                    cwd=work)
    given = cli_json("damping-demand", model[0], "--design-speed", "15", "--step", "10",
                     "--guide-constant", "40", cwd=work)
    assert bare["guide_criterion"]["constant"] is None
    assert given["guide_criterion"]["scruton_number_required"] > 0
    check("`damping-demand --json`", bare, given)


def test_damper(work):
    """A fixed position and plane (the coefficient searched: about 30 s)."""
    out = cli_json("damper", CABLE, "--design-speed", "15", "--position", "14", "--planes",
                   "both", cwd=work)
    assert out["feasible"] and out["least_V_cr"] >= 15.0
    check("`damper --json`", out)


def test_identify(work):
    """With and without --retuned-cable (the first with --design-speed), an
    accelerometer-only bag's null wind, and the load cell bag's comparison."""
    calm = cli_json("identify", BAGS / "vibration_calm.mcap", "--design-speed", "30", cwd=work)
    retuned = cli_json("identify", BAGS / "vibration_tension_loss.mcap", "--retuned-cable",
                       work / "measured.yaml", cwd=work)
    load_cell = cli_json("identify", BAGS / "vibration_load_cell.mcap", cwd=work)
    assert calm["retuned_cable"] is None and retuned["retuned_cable"]["V_cr_shift"] < 0
    assert calm["load_cell"] is None and load_cell["load_cell"]["agree"] is True
    several = cli_json("identify", BAGS / "vibration_calm.mcap",
                       BAGS / "vibration_tension_loss.mcap", "--window", "3600", cwd=work)
    assert several["stays"]["seed_2c"]["windows"] == 6
    check("`identify --json`", calm, retuned, load_cell, *several["bags"])
    check("`identify --json` of several bags", several)


def test_replay_of_one_bag(work):
    """A wind bag, one with bad samples (`rejected`), a vibration bag without an
    accelerometer configured (its Imu topic ignored) and with two (`health`, `sensors`);
    the CSV's header is the page's column list."""
    storm = cli_json("replay", BAGS / "storm.mcap", "--csv", work / "storm.csv", cwd=work)
    faults = cli_json("replay", BAGS / "faults.mcap", cwd=work)
    ignored = cli_json("replay", BAGS / "vibration_calm.mcap", cwd=work)
    health = cli_json("replay", BAGS / "vibration_calm.mcap", "--params",
                      work / "two_sensors.yaml", cwd=work)
    assert "health" not in storm and set(health["health"]["seed_2c"]["sensors"]) == {
        "accelerometer", "accelerometer_2"}
    assert health["health"]["seed_2c"]["damping_reserve"]["level"] == "WARN"
    assert faults["rejected"] and ignored["ignored_topics"]
    check("`replay --json` of one bag", storm, faults, ignored, health)
    with open(work / "storm.csv", encoding="utf-8", newline="") as stream:
        header = next(csv.reader(stream))
    assert header == columns("CSV columns (`--csv`), one row per evaluated pair and stay:")


def test_replay_of_an_archive(work):
    bags = (BAGS / "storm.mcap", BAGS / "faults.mcap")
    archive = cli_json("replay", *bags, "--stats-csv", work / "stats.csv", cwd=work)
    compared = cli_json("replay", *bags, "--compare-set", "window=5", cwd=work)
    assert set(compared) == {"A", "B", "difference"}
    (work / "hourly.yaml").write_text(HOURLY_WINDOWS, encoding="utf-8")
    health = cli_json("replay", BAGS / "vibration_calm.mcap", BAGS / "vibration_tension_loss.mcap",
                      "--params", work / "hourly.yaml", cwd=work)
    assert health["stays"]["seed_2c"]["vibration"]["windows"] == 6
    check("`replay --json` of an archive", archive, compared["A"], compared["B"], health)
    check("`replay --json` of an archive", {"difference": compared["difference"]}, table=1)
    with open(work / "stats.csv", encoding="utf-8", newline="") as stream:
        header = next(csv.reader(stream))
    assert header == columns("`--stats-csv` columns:")


@pytest.mark.live_ros
def test_demo(work):
    """The demo on the first 12 s of the storm recipe, on a private ROS graph."""
    pytest.importorskip("rclpy")
    from ros_helpers import domain_id

    from cable_gallop_ros.ros_tools import private_ros_environment

    bag = work / "short.mcap"
    cli("synth-wind", bag, "--preset", "storm", "--duration", "12", cwd=work)
    env = private_ros_environment(domain_id(17))
    out = cli_json("demo", "--bag", bag, "--rate", "4", "-o", work / "demo.model.json",
                   cwd=work, env=env)
    check("`demo --json`", out)


def test_dashboard(work):
    """The dashboard on the storm bag (replayed through the monitor, then played at 1000x)."""
    pytest.importorskip("aiohttp")
    out = cli_json("dashboard", "--bag", BAGS / "storm.mcap", "--rate", "1000", "--bind",
                   "127.0.0.1:0", "--duration", "3", cwd=work)
    assert out["messages"]["fleet"] > 1000
    check("`dashboard --json`", out)
