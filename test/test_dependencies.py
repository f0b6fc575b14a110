"""Every import is declared for every installer: package.xml (rosdep keys) and setup.py
(pip), both ways: nothing imported is undeclared, nothing declared is unused.

IMPORTS maps each third-party import name to its Jazzy rosdep key and to the pip
distribution that brings it (None: no pip distribution; allowed only where the code
runs on a ROS system alone, i.e. the launch file). The keys were checked against
ros/rosdistro (rosdep/base.yaml, rosdep/python.yaml and jazzy/distribution.yaml).
A key of None: rosdep has none (Dask); allowed only for what an optional pip extra
brings, imported by the one function that needs it (a missing install is one error
line there), never by what a ROS install must run.
A new import fails here until it is added to IMPORTS, package.xml and setup.py.
"""

from __future__ import annotations

import ast
import os
import runpy
import subprocess
import sys
import textwrap
import types
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = "cable_gallop_ros"

# import name -> (rosdep key, pip distribution or None)
IMPORTS = {
    "numpy": ("python3-numpy", "numpy"),
    "scipy": ("python3-scipy", "scipy"),
    "yaml": ("python3-yaml", "pyyaml"),
    "matplotlib": ("python3-matplotlib", "matplotlib"),
    # mcap, lz4 and zstandard have no rosdep key: the pip key mcap-ros2-support installs
    # mcap, which requires lz4 and zstandard.
    "mcap": ("mcap-ros2-support", "mcap"),
    "lz4": ("mcap-ros2-support", "lz4"),
    "zstandard": ("mcap-ros2-support", "zstandard"),
    "mcap_ros2": ("mcap-ros2-support", "mcap-ros2-support"),
    "rclpy": ("rclpy", "ros-jazzy-rclpy"),
    "std_msgs": ("std_msgs", "ros-jazzy-common-interfaces"),
    "diagnostic_msgs": ("diagnostic_msgs", "ros-jazzy-common-interfaces"),
    # the accelerometers' sensor_msgs/msg/Imu (the tests check its CDR against rclpy's)
    "sensor_msgs": ("sensor_msgs", "ros-jazzy-common-interfaces"),
    # the load cells' geometry_msgs/msg/WrenchStamped
    "geometry_msgs": ("geometry_msgs", "ros-jazzy-common-interfaces"),
    # dependencies of the rclpy wheel
    "rosgraph_msgs": ("rosgraph_msgs", "ros-jazzy-rclpy"),
    "builtin_interfaces": ("builtin_interfaces", "ros-jazzy-rclpy"),
    "rcl_interfaces": ("rcl_interfaces", "ros-jazzy-rclpy"),
    "ament_index_python": ("ament_index_python", "ros-jazzy-rclpy"),
    # only `ros2 launch` runs the launch file: ROS packages without a pip distribution
    "launch": ("launch", None),
    "launch_ros": ("launch_ros", None),
    "pytest": ("python3-pytest", "pytest"),
    "hypothesis": ("python3-hypothesis", "hypothesis"),
    "rosbags": ("python3-rosbags-pip", "rosbags"),
    "setuptools": ("python3-setuptools", "setuptools"),
    # archive replay on a Dask cluster (the `cluster` extra, also in `test`): no rosdep
    # key; the requirement dask[distributed] brings the distributed distribution too
    "dask": (None, "dask"),
    # the vibration tests' independent SSI-cov (test extra only): no rosdep key
    "strid": (None, "strid"),
    "distributed": (None, "dask"),
    # the dashboard's web server (the `dashboard` extra, also in `test`)
    "aiohttp": ("python3-aiohttp", "aiohttp"),
    # the dashboard's Foxglove live view and layout (the `foxglove` extra): no rosdep key
    # (Jazzy's foxglove packages are the C++ bridge and messages, not this SDK)
    "foxglove": (None, "foxglove-sdk"),
    # the dashboard's browser tests drive Debian's chromium (test extra only): no key
    "playwright": (None, "playwright"),
}
#: pip extras whose imports may have no rosdep key (see IMPORTS)
WITHOUT_ROSDEP_KEY = ("cluster", "foxglove")


def imported_names(path: Path) -> set[str]:
    """Top-level names of the absolute imports in ``path`` (pytest.importorskip too),
    without the standard library, this package and the test and benchmark folders' own
    modules."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
              and node.func.attr == "importorskip" and node.args
              and isinstance(node.args[0], ast.Constant)):
            names.add(node.args[0].value)
    local = {p.stem for folder in ("test", "benchmarks") for p in (REPO / folder).glob("*.py")}
    return {n.split(".")[0] for n in names} - set(sys.stdlib_module_names) - {PACKAGE} - local


def package_xml() -> dict[str, set[str]]:
    root = ET.parse(REPO / "package.xml").getroot()
    assert root.tag == "package" and root.get("format") == "3"
    out: dict[str, set[str]] = {}
    for element in root:
        if element.tag.endswith("depend"):
            out.setdefault(element.tag, set()).add(element.text.strip())
    return out


@pytest.fixture(scope="module")
def setup_kwargs():
    """The arguments setup.py passes to setup(), run against a stand-in setuptools."""
    captured: dict = {}
    fake = types.ModuleType("setuptools")
    fake.setup = lambda **kwargs: captured.update(kwargs)
    fake.find_packages = lambda **kwargs: []
    saved = sys.modules.get("setuptools"), os.getcwd()
    sys.modules["setuptools"] = fake
    try:
        os.chdir(REPO)  # setup.py globs its data files relative to itself
        runpy.run_path(str(REPO / "setup.py"), run_name="__main__")
    finally:
        if saved[0] is None:
            sys.modules.pop("setuptools")
        else:
            sys.modules["setuptools"] = saved[0]
        os.chdir(saved[1])
    return captured


def requirement_names(requirements) -> set[str]:
    return {r.split("[")[0].split(";")[0].split("=")[0].split(">")[0].split("<")[0].strip()
            .lower() for r in requirements}


def sources(*patterns: str) -> list[Path]:
    return sorted(p for pattern in patterns for p in REPO.glob(pattern)
                  if "__pycache__" not in p.parts)


def by_type_name() -> set[str]:
    """The message packages the node imports by a sensor kind's type name (no import
    statement names them)."""
    from cable_gallop_ros.sensors.kinds import KINDS

    return {kind.message_type.split("/")[0] for kind in KINDS}


def test_every_import_has_a_key_and_a_pip_name():
    used = by_type_name()
    for path in sources(f"{PACKAGE}/**/*.py", "launch/*.py", "test/*.py", "benchmarks/*.py",
                        "setup.py"):
        used |= imported_names(path)
    assert sorted(used - set(IMPORTS)) == [], "imported but not in IMPORTS (and so " \
        "probably undeclared in package.xml and setup.py)"
    assert sorted(set(IMPORTS) - used) == [], "IMPORTS lists names nothing imports"


def test_package_and_launch_imports_are_run_dependencies(setup_kwargs):
    declared = package_xml()
    run_keys = declared.get("exec_depend", set()) | declared.get("depend", set())
    pip_run = requirement_names(setup_kwargs["install_requires"])
    pip_extras = {extra: requirement_names(reqs)
                  for extra, reqs in setup_kwargs["extras_require"].items()}
    for path in sources(f"{PACKAGE}/**/*.py", "launch/*.py"):
        for name in imported_names(path):
            key, pip = IMPORTS[name]
            where = path.relative_to(REPO)
            if key is None:
                assert any(pip in pip_extras[extra] for extra in WITHOUT_ROSDEP_KEY), (
                    f"{where} imports {name}, which has no rosdep key: only an optional "
                    "extra may bring it")
                continue
            assert key in run_keys, f"{where} imports {name}: add <exec_depend>{key}"
            if path.parent.name == "launch":
                continue  # runs under `ros2 launch` only
            assert pip is not None, f"{where} imports {name}, which pip cannot install"
            assert pip in (pip_run | pip_extras["ros"] | pip_extras["plot"]
                           | pip_extras["dashboard"]), (
                f"{where} imports {name}: add {pip} to install_requires or an extra")


def test_core_imports_need_no_extra(setup_kwargs):
    """What every command needs (not ROS, not the figures) is in install_requires."""
    pip_run = requirement_names(setup_kwargs["install_requires"])
    optional = {"ros-jazzy-rclpy", "ros-jazzy-common-interfaces", "matplotlib", "dask",
                "aiohttp", "foxglove-sdk"}
    for path in sources(f"{PACKAGE}/**/*.py"):
        for name in imported_names(path):
            pip = IMPORTS[name][1]
            assert pip in pip_run | optional, f"{path.name}: {pip} is not in install_requires"


def test_test_imports_are_test_dependencies(setup_kwargs):
    """Every import of the tests and benchmarks is declared, and installed by what .ci/run
    installs (install_requires and the `ros` and `test` extras)."""
    declared = package_xml()
    keys = set().union(*declared.values())
    extras = setup_kwargs["extras_require"]
    pip_ci = requirement_names(setup_kwargs["install_requires"]).union(
        requirement_names(extras["ros"]), requirement_names(extras["test"]))
    for path in sources("test/*.py", "benchmarks/*.py"):
        for name in imported_names(path):
            key, pip = IMPORTS[name]
            assert key is None or key in keys, (
                f"{path.name} imports {name}: add <test_depend>{key}")
            assert pip in pip_ci, f"{path.name} imports {name}: add {pip} to the test extra"


def test_setup_py_imports_are_build_dependencies():
    declared = package_xml()
    build_keys = declared.get("buildtool_depend", set()) | declared.get("build_depend", set())
    pyproject = (REPO / "pyproject.toml").read_text(encoding="utf-8")
    assert 'build-backend = "setuptools.build_meta"' in pyproject
    for name in imported_names(REPO / "setup.py"):
        key, pip = IMPORTS[name]
        assert key in build_keys, f"setup.py imports {name}: add <buildtool_depend>{key}"
        assert f'"{pip}' in pyproject, f"setup.py imports {name}: add {pip} to build-system"


def test_every_declared_key_is_used():
    used = {IMPORTS[n][0] for n in by_type_name()}
    for path in sources(f"{PACKAGE}/**/*.py", "launch/*.py", "test/*.py", "setup.py"):
        used |= {IMPORTS[n][0] for n in imported_names(path) if n in IMPORTS}
    declared = set().union(*package_xml().values())
    assert sorted(declared - used) == [], "package.xml declares keys nothing imports"


BLOCKER = textwrap.dedent("""\
    import sys

    class Refuse:
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in ("mcap", "lz4", "zstandard"):
                raise ImportError(f"{name} is blocked by the test")

    sys.meta_path.insert(0, Refuse())
    import rclpy
    from cable_gallop_ros.node import GallopMonitorNode
    from cable_gallop_ros.errors import UserError

    rclpy.init(args=["--ros-args", *sys.argv[1:]])
    try:
        node = GallopMonitorNode()
    except UserError as exc:
        print(f"refused: {exc}")
    else:
        print("up", sorted(m for m in sys.modules if m.split(".")[0] == "mcap"))
        node.destroy_node()
    rclpy.try_shutdown()
""")


def test_the_node_without_recording_needs_no_mcap_library(model_path, tmp_path):
    pytest.importorskip("rclpy")
    from ros_helpers import domain_id

    from cable_gallop_ros.ros_tools import private_ros_environment

    env = private_ros_environment(domain_id(73))
    stay = ["-p", "stay_names:=[s]", "-p", f"stays.s.model_file:={model_path}"]

    def run(*extra: str) -> str:
        result = subprocess.run([sys.executable, "-c", BLOCKER, *stay, *extra], env=env,
                                capture_output=True, text=True, timeout=60, check=False)
        assert result.returncode == 0, result.stderr
        return result.stdout

    assert run().strip().splitlines()[-1] == "up []"
    refused = run("-p", f"record_path:={tmp_path / 'r.mcap'}")
    assert "refused: record_path needs the MCAP library" in refused
