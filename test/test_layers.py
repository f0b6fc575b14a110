"""The package's import graph runs one way, from the numerics up to the command line.

Every module of the package is listed in LAYER_GROUPS, lowest first; a module may import
only modules listed before it (function-level imports count too). A new module must
be placed here, which is where its place in the architecture is decided, and on
doc/architecture.md, which lists the same layers and says what each module owns.
One room, one trade: no module is longer than MAX_MODULE_LINES.
"""

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = "cable_gallop_ros"
ROOT = Path(__file__).resolve().parents[1] / PACKAGE

#: The layers, lowest first, each with its modules in import order. doc/architecture.md
#: lists the same layers and modules (test_the_architecture_page_is_this_list).
LAYER_GROUPS: list[tuple[str, list[str]]] = [
    # the package itself (its __version__), the one base error, files, package data, the
    # bag errors and the CDR of the messages (no MCAP, no ROS: the sensor kinds decode with it)
    ("base", ["", "errors", "files", "package_data", "bag", "bag.yaml_out", "bag.encoding"]),
    # pure numerics: the stay's mechanics and aerodynamics, the synthetic wind
    ("numerics", [
        "mechanics", "mechanics.angles", "mechanics.wind_profile", "mechanics.catenary",
        "mechanics.modes", "mechanics.galerkin", "mechanics.damper", "mechanics.coefficients",
        "mechanics.aero", "mechanics.stability", "mechanics.span_moments", "mechanics.span_wind",
        "mechanics.sector_wind", "mechanics.directions",
        "mechanics.direction_table", "mechanics.calibration",
        # after the onset: the nonlinear reduced model (eq. 10) and its limit-cycle branches
        "mechanics.nonlinear", "mechanics.harmonic_balance", "mechanics.hopf",
        "mechanics.postcritical", "mechanics.time_checks", "wind_source"]),
    # files (their fields, the coefficient sets, the cable), the built model and its reports
    ("model", ["yaml_fields", "aero_file", "config", "model_file", "report_json", "precompute",
               "model_summary", "aero_calibration", "onset_comparisons", "damping_demand",
               "damper_design", "model_cache"]),
    # one margin arithmetic: its lookup tables, then the lookups
    ("margin", ["margin_tables", "margin"]),
    # one parameter's entry, the sensor kinds (what each declares), the one parameter
    # schema, the one pairing rule, the monitor, the output vocabulary
    ("monitor", ["parameter_schema", "sensors", "sensors.accelerometer", "sensors.load_cell",
                 "sensors.kinds",
                 "parameters", "speed_conversion", "pairing", "monitor", "outputs"]),
    # the monitor over arrays (the vector engine's core)
    ("vector", ["vector", "vector.pairing", "vector.windows", "vector.arcs",
                "vector.monitor"]),
    # cable health from vibration: ROS-free, no bags, below the session that feeds it
    ("vibration", [
        "vibration", "vibration.stay", "vibration.identify", "vibration.response",
        "vibration.tension", "vibration.damping_trend", "vibration.accumulator",
        "vibration.health", "vibration.simulate", "vibration.fleet"]),
    # statuses, the session (what is published, and when), the stays
    ("session", ["status", "diagnostic_groups", "session", "stays"]),
    # bags (MCAP without ROS), the one recorder, the synthetic bags
    ("bags", ["bag.writing", "bag.rosbag2", "bag.qos_overrides", "bag.whole_file", "bag.reading",
              "bag.arrays", "bag.imu_arrays",
              "bag.recovery", "interfaces", "recording", "wind_bags", "vibration_bags"]),
    # offline over bags: replay, archives, identification, figures
    ("offline", ["archive_stats", "archive_health", "replay", "replay.setup", "replay.results",
                 "replay.vector", "replay.engines", "archive", "vibration_analysis",
                 "identify_archive", "amplitude_comparison",
                 "plots", "damper_plots"]),
    # the dashboard's ROS-free parts: the one adapter to the output vocabulary, CDR of the
    # messages it reads whole, its bounded state, the roses, the bag feed, the web and
    # Foxglove servers, the Foxglove layout
    ("dashboard", ["dashboard", "dashboard.topics", "dashboard.cdr", "dashboard.state",
                   "dashboard.rose", "dashboard.bag_feed", "dashboard.server",
                   "dashboard.foxglove_live", "dashboard.foxglove_layout"]),
    # ROS shells: the node, then the dashboard's ROS feed and the dashboard started (ROS
    # or a bag)
    ("ros", ["ros_process", "ros_tools", "recorder", "node_publishing", "node",
             "dashboard.ros_feed", "dashboard.app"]),
    # the command line
    ("cli", ["cli.common", "cli.model_commands", "cli.postcritical_commands",
             "cli.bag_commands", "cli.figure_commands", "cli.vibration_commands",
             "cli.damper_commands", "cli.ros_commands", "cli.dashboard_commands", "cli",
             "cli.__main__"]),
]
LAYERS = [name for _, names in LAYER_GROUPS for name in names]


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def package_imports(path: Path, name: str) -> set[str]:
    """Names (relative to the package) of the package modules ``path`` imports."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    is_package = path.name == "__init__.py"
    here = name.split(".") if name else []
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name == PACKAGE or alias.name.startswith(PACKAGE + "."):
                    found.add(alias.name[len(PACKAGE) + 1:])
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                if node.module and (node.module == PACKAGE
                                    or node.module.startswith(PACKAGE + ".")):
                    base = node.module[len(PACKAGE) + 1:]
                else:
                    continue
            else:
                anchor = here if is_package else here[:-1]
                anchor = anchor[:len(anchor) - (node.level - 1)] if node.level > 1 else anchor
                base = ".".join(anchor + ([node.module] if node.module else []))
            for alias in node.names:
                candidate = f"{base}.{alias.name}" if base else alias.name
                found.add(candidate if candidate in LAYERS else base)
    return found - {name}


def all_modules() -> dict[str, Path]:
    return {module_name(p): p for p in ROOT.rglob("*.py") if "__pycache__" not in p.parts}


def test_every_module_has_a_place_in_the_layers():
    assert sorted(set(all_modules()) - set(LAYERS)) == []
    assert sorted(set(LAYERS) - set(all_modules())) == []


#: Longest module [lines]: past it a module holds more than one trade and is split.
MAX_MODULE_LINES = 800


def test_no_module_is_longer_than_the_limit():
    lengths = {name or PACKAGE: len(path.read_text(encoding="utf-8").splitlines())
               for name, path in all_modules().items()}
    assert {name: n for name, n in sorted(lengths.items()) if n > MAX_MODULE_LINES} == {}


def test_imports_run_one_way():
    rank = {name: k for k, name in enumerate(LAYERS)}
    wrong = []
    for name, path in sorted(all_modules().items()):
        for imported in sorted(package_imports(path, name)):
            assert imported in rank, f"{name} imports unknown module {imported!r}"
            if rank[imported] >= rank[name]:
                wrong.append(f"{name} imports {imported}")
    assert wrong == []


# vibration/ is numerics only: no ROS, no bags (LAYERS puts them above it) and no files;
# reading and writing them is vibration_bags' and vibration_analysis' trade.
_IO_MODULES = {"os", "io", "pathlib", "shutil", "tempfile", "json", "yaml", "pickle",
               "subprocess", "socket", "rclpy", "mcap", "zstandard", "lz4"}
_IO_PACKAGE_MODULES = {"files", "package_data", "model_file", "model_cache"}
_IO_CALLS = {"open", "read_text", "write_text", "read_bytes", "write_bytes"}


def test_vibration_is_ros_free_and_io_free():
    found = []
    for name, path in sorted(all_modules().items()):
        if name.split(".")[0] != "vibration":
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                found += [f"{name} imports {a.name}" for a in node.names
                          if a.name.split(".")[0] in _IO_MODULES]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                if node.module.split(".")[0] in _IO_MODULES:
                    found.append(f"{name} imports {node.module}")
            elif isinstance(node, ast.Call):
                called = node.func.attr if isinstance(node.func, ast.Attribute) else (
                    node.func.id if isinstance(node.func, ast.Name) else "")
                if called in _IO_CALLS:
                    found.append(f"{name} calls {called}() (line {node.lineno})")
        found += [f"{name} imports {m}" for m in package_imports(path, name)
                  if m in _IO_PACKAGE_MODULES]
    assert found == []


def test_nothing_imports_the_node():
    importers = [name for name, path in all_modules().items()
                 if "node" in package_imports(path, name)]
    assert importers == []


# The node starts without scipy: the model's tables are all it reads (the interpolants of
# the coefficient sets and the onset searches import scipy when a model is built).
_NO_SCIPY = """
import sys
import cable_gallop_ros.node
from cable_gallop_ros.parameters import NodeParameters, defaults, stay_defaults
from cable_gallop_ros.stays import load_stays
stays = load_stays(NodeParameters(defaults() | {"stay_names": ["a", "b", "c"]}, {
    "a": stay_defaults() | {"model_file": sys.argv[1]},
    "b": stay_defaults() | {"model_file": sys.argv[1], "chord_bearing_deg": 10.0},
    "c": stay_defaults() | {"cable_file": sys.argv[2]}}), log=print)
assert stays[0].evaluator.model.aero_sets, "the model was loaded"
print("scipy modules:", ",".join(sorted(m for m in sys.modules if m.split(".")[0] == "scipy")))
"""


def test_the_node_imports_and_loads_models_without_scipy(model_path, tmp_path,
                                                         monkeypatch):
    """A model file, and a cable file whose model is in the cache (the shipped
    config's case)."""
    pytest.importorskip("rclpy")
    from cable_gallop_ros.model_cache import model_for_cable

    cable = ROOT.parent / "config" / "cables" / "seed_2c.yaml"
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert model_for_cable(cable).path is not None  # built and cached
    result = subprocess.run([sys.executable, "-c", _NO_SCIPY, str(model_path), str(cable)],
                            capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 0, result.stderr
    *log, modules = result.stdout.splitlines()
    assert any("from the cache" in line for line in log), log
    assert modules.strip() == "scipy modules:"


# The architecture page: its layers are LAYER_GROUPS, heading by heading and module by
# module, and every code name it gives a module is in that module.
ARCHITECTURE = ROOT.parent / "doc" / "architecture.md"


def _page_sections() -> dict[str, str]:
    text = ARCHITECTURE.read_text(encoding="utf-8")
    parts = re.split(r"^## (.+)$", text, flags=re.M)
    return {title.strip(): body for title, body in zip(parts[1::2], parts[2::2])}


def _page_layers() -> list[tuple[str, list[tuple[str, str]]]]:
    """(layer, [(module, what it owns)]) as the page's "Layers" section lists them."""
    body = _page_sections()["Layers"]
    layers = []
    for heading, block in zip(*[iter(re.split(r"^### (.+)$", body, flags=re.M)[1:])] * 2):
        entries = re.findall(r"^- `([^`]+)`: (.+)$", block, flags=re.M)
        layers.append((heading.split(":")[0].strip(),
                       [("" if name == PACKAGE else name, what) for name, what in entries]))
    return layers


def _names_in(text: str) -> set[str]:
    """Code names (identifiers, not modules or layers) quoted in ``text``."""
    layers = {title for title, _ in LAYER_GROUPS}
    return {n for n in re.findall(r"`([A-Za-z_][A-Za-z0-9_]*)`", text)
            if n not in LAYERS and n not in layers and n != PACKAGE}


def _has(module: str, name: str) -> bool:
    import importlib

    try:
        return hasattr(importlib.import_module(f"{PACKAGE}.{module}" if module else PACKAGE),
                       name)
    except ImportError:  # a module that needs rclpy where it is not installed
        return True


def test_the_architecture_page_is_this_list():
    layers = _page_layers()
    assert [title for title, _ in layers] == [title for title, _ in LAYER_GROUPS]
    for (title, entries), (_, names) in zip(layers, LAYER_GROUPS):
        assert [name for name, _ in entries] == names, f"layer {title}"
    listed = [name for _, entries in layers for name, _ in entries]
    assert sorted(listed) == sorted(all_modules())  # every module, each once


def test_every_name_on_the_architecture_page_exists():
    """Each layer entry's code names are its module's; each change scenario names existing
    modules, and its code names are in one of them."""
    for _, entries in _page_layers():
        for module, what in entries:
            for name in _names_in(what):
                assert _has(module, name), f"{module}: no {name}"
    changes = _page_sections()["Where a change lands"]
    for item in re.findall(r"^- \*\*(.+?)\*\*(.+?)(?=^- |\Z)", changes, flags=re.M | re.S):
        text = " ".join(item)
        modules = [m for m in re.findall(r"`([a-z_.]+)`", text) if m in LAYERS]
        quoted = set(re.findall(r"`([a-z_]+(?:\.[a-z_]+)+)`", text))
        assert quoted <= set(LAYERS), f"{item[0]}: {sorted(quoted - set(LAYERS))}"
        assert modules, item[0]
        for name in _names_in(text):
            assert any(_has(m, name) for m in modules), f"{item[0]}: no module has {name}"
