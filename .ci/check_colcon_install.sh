#!/usr/bin/env bash
# Build this package with colcon in a throwaway workspace and check that the
# install tree has what `ros2 run` / `ros2 launch` / ament_index expect.
#
# Usage: .ci/check_colcon_install.sh [PYTHON]
#   PYTHON: interpreter whose environment has colcon-core, colcon-ros and
#           colcon-python-setup-py (default: .venv/bin/python of the repo).
#           Its sibling `colcon` script runs setup.py with it, so the
#           installed scripts use it too.
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
python="${1:-$repo/.venv/bin/python}"
python="$(cd "$(dirname "$python")" && pwd)/$(basename "$python")"  # absolute: we cd below
pkg=cable_gallop_ros

ws="$(mktemp -d "${TMPDIR:-/tmp}/${pkg}-colcon.XXXXXX")"
trap 'rm -rf "$ws"' EXIT
mkdir -p "$ws/src"
ln -s "$repo" "$ws/src/$pkg"

echo "colcon build of $pkg in $ws"
(
    cd "$ws"
    export COLCON_HOME="$ws/.colcon"
    "$(dirname "$python")/colcon" build --base-paths src --build-base build --install-base install \
        >"$ws/colcon.out" 2>&1
) || { cat "$ws/colcon.out"; echo "colcon build failed" >&2; exit 1; }

prefix="$ws/install/$pkg"
missing=0
need() {
    # need TEST PATH: report PATH unless `test TEST PATH` holds.
    if ! test "$1" "$2"; then
        echo "missing from colcon install (test $1): ${2#"$ws"/}" >&2
        missing=1
    fi
}
for exe in $(grep -o '"[a-z_-]* = cable_gallop_ros' "$repo/setup.py" | tr -d '"' | cut -d" " -f1); do
  need -x "$prefix/lib/$pkg/$exe"
done
need -f "$prefix/share/$pkg/package.xml"
need -f "$prefix/share/ament_index/resource_index/packages/$pkg"

# Every Python package of the source tree (folders with __init__.py) is installed.
site="$(echo "$prefix"/lib/python3*/site-packages)"
while IFS= read -r init; do
    need -f "$site/${init#"$repo"/}"
done < <(find "$repo/$pkg" -name __init__.py -not -path '*/__pycache__/*')

# Every shipped data file is installed under share/<pkg>/ (same globs as setup.py).
shopt -s nullglob globstar
for file in "$repo"/config/** "$repo"/launch/*.launch.py "$repo"/bags/*.mcap "$repo"/bags/README.md; do
    if [ -f "$file" ] && [[ "$file" != */__pycache__/* ]]; then
        need -f "$prefix/share/$pkg/${file#"$repo"/}"
    fi
done

# ament_index resolves the package once the workspace is sourced.
share="$(cd "$ws" && sh -c '. install/setup.sh && "$1" -c "
from ament_index_python.packages import get_package_share_directory
print(get_package_share_directory(\"$2\"))"' sh "$python" "$pkg")" || missing=1
if [ "$share" != "$prefix/share/$pkg" ]; then
    echo "ament_index gave share directory '$share', expected '$prefix/share/$pkg'" >&2
    missing=1
fi

if [ "$missing" -ne 0 ]; then
    echo "--- colcon install tree ---" >&2
    (cd "$ws/install" && find . -not -path '*/__pycache__*' | sort) >&2
    exit 1
fi
echo "colcon install layout OK: lib/$pkg/<every console script>, share/$pkg/package.xml, ament index entry"
