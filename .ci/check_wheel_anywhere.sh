#!/usr/bin/env bash
# Install the package as a user would, from a built wheel into a fresh venv, and run it
# from an empty directory: precompute the installed cable files, replay the installed
# bags with the installed default parameters (the model is built from the shipped cable
# file and cached), run the demo, start the node on its installed params file alone.
# Then build the sdist and run its own packaging tests from the unpacked tree.
#
# Usage: .ci/check_wheel_anywhere.sh [PYTHON]
#   PYTHON: an interpreter with pip and `build` (default: .venv/bin/python of the repo).
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
python="${1:-$repo/.venv/bin/python}"
pkg=cable_gallop_ros

tmp="$(mktemp -d "${TMPDIR:-/tmp}/${pkg}-anywhere.XXXXXX")"
trap 'rm -rf "$tmp"' EXIT
fail() { echo "wheel-from-anywhere check failed: $*" >&2; exit 1; }

echo "building the wheel and the sdist of $pkg in $tmp"
"$python" -m build --wheel --sdist --outdir "$tmp/dist" "$repo" >"$tmp/build.log" 2>&1 \
    || { cat "$tmp/build.log"; fail "build"; }
wheel="$(echo "$tmp"/dist/${pkg}-*.whl)"
sdist="$(echo "$tmp"/dist/${pkg}-*.tar.gz)"

python3 -m venv "$tmp/venv"
"$tmp/venv/bin/python" -m pip install --quiet "${wheel}[ros]" pytest \
    || fail "pip install of the wheel"
bin="$tmp/venv/bin"
share="$tmp/venv/share/$pkg"

mkdir "$tmp/run"
cd "$tmp/run"
export XDG_CACHE_HOME="$tmp/cache"
export ROS_DOMAIN_ID=$(( 100 + RANDOM % 100 ))
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

for cable in "$share"/config/cables/*.yaml; do
    "$bin/cable-gallop" precompute "$cable" -o "$(basename "$cable" .yaml).model.json" \
        --json >/dev/null || fail "precompute $cable"
done
for bag in "$share"/bags/*.mcap; do
    # Default parameters: the installed config/monitor.yaml, whose stay names its cable file.
    "$bin/cable-gallop" replay "$bag" --json >"replay.json" || fail "replay $bag"
    "$bin/python" -c 'import json, sys; s = json.load(open("replay.json"));
sys.exit(0 if s["wind_messages"] > 0 and s["stays"] else 1)' || fail "replay $bag summary"
done
ls "$XDG_CACHE_HOME/$pkg/models/"*.model.json >/dev/null || fail "no model in the cache"

# The dashboard's page ships inside the package (served from it, no other asset).
"$bin/python" -c 'from importlib import resources
static = resources.files("cable_gallop_ros.dashboard").joinpath("static")
for name in ("index.html", "app.js", "style.css"):
    assert static.joinpath(name).read_bytes(), name' || fail "the dashboard page is not in the wheel"

"$bin/cable-gallop" demo --json >demo.json || fail "demo"
"$bin/python" -c 'import json, sys; s = json.load(open("demo.json"));
sys.exit(0 if s["margin_messages"] > 0 and "ERROR" in str(s["level_changes"]) else 1)' \
    || fail "demo summary: $(cat demo.json)"

# The node on the installed params file alone (ros2 run would start the same script).
status=0
timeout --preserve-status -s INT 15 "$bin/gallop_monitor" --ros-args \
    --params-file "$share/config/monitor.yaml" >node.log 2>&1 || status=$?
grep -q "monitoring 1 stay(s) (seed_2c)" node.log || { cat node.log; fail "node did not start"; }
[ "$status" -eq 0 ] || { cat node.log; fail "node exited with status $status on SIGINT"; }

# `ros2 run cable_gallop_ros gallop_monitor` from the wheel: ros2cli is not on the package
# index, so resolve the executable the way its run verb does (ament_index_python's package
# prefix on AMENT_PREFIX_PATH, then lib/<package>/<executable>, executable) and start it.
# (With ros2cli's own ros2pkg and ros2run installed from their sources into such a venv,
# `ros2 run` starts this same file: doc/install.md.)
exe="$(AMENT_PREFIX_PATH="$tmp/venv" "$bin/python" -c 'import os, sys
from ament_index_python.packages import get_package_prefix
path = os.path.join(get_package_prefix("cable_gallop_ros"), "lib", "cable_gallop_ros",
                    "gallop_monitor")
sys.exit(0 if os.access(path, os.X_OK) and print(path) is None else 1)')" \
    || fail "no gallop_monitor in the ament index prefix's lib/$pkg/"
status=0
(unset VIRTUAL_ENV; PATH=/usr/bin:/bin timeout --preserve-status -s INT 15 "$exe" --ros-args \
    --params-file "$share/config/monitor.yaml") >ros2run.log 2>&1 || status=$?
grep -q "monitoring 1 stay(s) (seed_2c)" ros2run.log || { cat ros2run.log; fail "lib/$pkg/gallop_monitor did not start"; }
[ "$status" -eq 0 ] || { cat ros2run.log; fail "lib/$pkg/gallop_monitor exited with status $status"; }

# The sdist holds the tests and they run from it.
mkdir "$tmp/sdist"
tar -xzf "$sdist" -C "$tmp/sdist"
src="$(echo "$tmp"/sdist/${pkg}-*)"
for file in LICENSE package.xml test/conftest.py test/ros_helpers.py config/monitor.yaml; do
    [ -f "$src/$file" ] || fail "the sdist lacks $file"
done
(cd "$src" && "$bin/python" -m pytest -q -p no:cacheprovider test/test_layers.py \
    test/test_packaging.py test/test_dependencies.py) || fail "the sdist's tests"

echo "wheel from anywhere OK: precompute, replay of every bundled bag, demo, node on the" \
    "installed params file, the ros2 run launcher in lib/$pkg/; sdist tests pass"
