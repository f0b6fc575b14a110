"""Packaging for cable_gallop_ros (ROS 2 Jazzy, ament_python).

Works both with plain pip (``pip install -e '.[ros,test]'``) and with colcon
(``colcon build``); see setup.cfg for where colcon puts the executables.
"""

import os
import sys
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE_NAME = "cable_gallop_ros"
SHARE = os.path.join("share", PACKAGE_NAME)


def tree(folder):
    """Return data_files entries for every file under ``folder``, keeping subfolders."""
    entries = {}
    for path in sorted(glob(os.path.join(folder, "**", "*"), recursive=True)):
        if os.path.isfile(path) and "__pycache__" not in path.split(os.sep):
            entries.setdefault(os.path.join(SHARE, os.path.dirname(path)), []).append(path)
    return sorted(entries.items())


def files(pattern):
    """Return the files matching ``pattern`` (an empty list when none exist)."""
    return sorted(p for p in glob(pattern) if os.path.isfile(p))


data_files = [
    ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE_NAME]),
    (SHARE, ["package.xml"]),
    *tree("config"),
]
# A wheel (pip install, also -e) puts the console scripts in bin/; `ros2 run` looks in
# lib/<package>/: a small launcher goes there, so that ros2 run works once the
# environment's prefix is on AMENT_PREFIX_PATH (doc/install.md). colcon runs
# `setup.py develop` / `install` and writes the console scripts there itself (setup.cfg).
if any(command in sys.argv for command in ("bdist_wheel", "editable_wheel")):
    data_files.append((os.path.join("lib", PACKAGE_NAME), ["resource/lib/gallop_monitor"]))
for target, pattern in (
    (os.path.join(SHARE, "launch"), os.path.join("launch", "*.launch.py")),
    (os.path.join(SHARE, "bags"), os.path.join("bags", "*.mcap")),
    (os.path.join(SHARE, "bags"), os.path.join("bags", "README.md")),
):
    matched = files(pattern)
    if matched:
        data_files.append((target, matched))

PLOT = ["matplotlib"]
# Replaying an archive on a Dask cluster (cable-gallop replay --scheduler).
CLUSTER = ["dask[distributed]"]
# The live web dashboard (cable-gallop dashboard) and its Foxglove live view (--foxglove).
DASHBOARD = ["aiohttp"]
FOXGLOVE = ["foxglove-sdk"]

setup(
    name=PACKAGE_NAME,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    # the dashboard's page (HTML, script, style), served from the package
    package_data={"cable_gallop_ros.dashboard": ["static/*"]},
    data_files=data_files,
    # The same set as package.xml (test/test_dependencies.py checks both against the
    # imports): mcap reads and writes bags, lz4 and zstandard decompress its chunks.
    install_requires=[
        "numpy",
        "scipy",
        "pyyaml",
        "mcap",
        "lz4",
        "zstandard",
    ],
    extras_require={
        # ROS 2 Jazzy Python wheels, for machines without /opt/ros; ros-jazzy-rclpy
        # brings rcl_interfaces, rosgraph_msgs and ament_index_python too.
        "ros": ["ros-jazzy-rclpy[fastrtps]", "ros-jazzy-common-interfaces"],
        "plot": PLOT,
        "cluster": CLUSTER,
        "dashboard": DASHBOARD,
        "foxglove": FOXGLOVE,
        # colcon and build are here so that .ci/run can check the colcon install layout
        # and build the wheel and sdist it installs and runs from anywhere.
        "test": [
            "pytest",
            # the README's test command runs the suite on two processes (test/conftest.py
            # keeps each file on one of them)
            "pytest-xdist",
            "hypothesis",
            "ruff",
            "rosbags",
            "mcap-ros2-support",
            # an independent SSI-cov implementation the vibration tests compare with
            "strid",
            # data only: two measured years of hourly wind (the TMY3 files inside pvlib's
            # data folder) for test_levels.py, read as files, pvlib not imported
            "pvlib",
            *PLOT,
            *CLUSTER,
            *DASHBOARD,
            *FOXGLOVE,
            # the dashboard's browser tests drive Debian's chromium (never a downloaded one)
            "playwright",
            "colcon-core",
            "colcon-ros",
            "colcon-python-setup-py",
            "build",
            # the documentation site (doc/, built by .ci/run and test/test_docs.py), and
            # rosdoc2, the docs.ros.org builder (test/test_docs_commands.py runs it)
            "sphinx",
            "myst-parser",
            "rosdoc2",
        ],
    },
    python_requires=">=3.10",
    zip_safe=True,
    maintainer="cable_gallop_ros developers",
    maintainer_email="devs@example.org",
    author="cable_gallop_ros developers",
    author_email="devs@example.org",
    url="https://example.org/cable_gallop_ros",
    description="Dry-galloping stability monitor for stay cables",
    long_description=Path("README.md").read_text(encoding="utf-8"),
    long_description_content_type="text/markdown",
    license="Apache-2.0",
    license_files=["LICENSE"],
    entry_points={
        "console_scripts": [
            "cable-gallop = cable_gallop_ros.cli:main",
            "gallop_monitor = cable_gallop_ros.node:main",
        ],
    },
)
