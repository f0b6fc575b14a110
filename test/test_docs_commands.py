"""Every shell command of the README and of the pages in doc/ is run.

Each ```` ```sh ```` block is run by bash (``set -eo pipefail``) in a scratch copy of the
source tree, in page order: the blocks of one page share their folder, so the README's
walkthrough builds on each step. A ```` ```text ```` block right after a command is output
it must print (lines of ``...`` skipped). A block that needs a Jazzy system, or minutes, says
so in the page source, in a ``<!-- docs-test ... -->`` comment right above it: the reason
(``why``) and what runs instead (``run``: a script; ``replace``: substitutions in the block's
text; ``skip``: nothing, the reason names what covers it). Every other block runs as written;
a marker without a reason, or one that changes nothing, fails; doc/building.md lists every
marker (checked). After some blocks, CHECKS compare what they made or printed with what the
page says of it.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
PAGES = [REPO / "README.md", *sorted((REPO / "doc").glob("*.md"))]
#: What a scratch copy of the source tree holds.
TREE = ("README.md", "LICENSE", "package.xml", "setup.py", "setup.cfg", "pyproject.toml",
        "MANIFEST.in", "resource", "config", "bags", "doc", "launch", "benchmarks",
        "cable_gallop_ros", ".ci", "test")  # test: a study script reads its synthetic records
BLOCK_TIMEOUT = 600  # s
#: Pages whose commands write figures into doc/figures (removed from their copy first).
FIGURE_PAGES = ("validation.md", "vibration.md", "damping.md", "postcritical.md")


@dataclass
class Block:
    page: str
    line: int
    text: str
    output: str | None  # the ```text block right after it, if any
    marker: dict | None = None  # the <!-- docs-test --> comment right above it, if any


MARKER_KEYS = {"why", "run", "replace", "skip"}


def marker(text: str, where: str) -> dict:
    """A ``<!-- docs-test`` comment's YAML, checked: a reason and one of run, replace, skip."""
    data = yaml.safe_load(text)
    assert isinstance(data, dict) and set(data) <= MARKER_KEYS, f"{where}: {data!r}"
    assert isinstance(data.get("why"), str) and data["why"].strip(), (
        f"{where}: a docs-test marker must say why the block is not run as written")
    assert sum(k in data for k in ("run", "replace", "skip")) == 1, (
        f"{where}: a docs-test marker says one of run, replace or skip")
    assert data.get("skip", True) is True, f"{where}: skip: true or no skip"
    assert isinstance(data.get("run", ""), str) and isinstance(data.get("replace", {}), dict)
    return data


def blocks(page: Path) -> list[Block]:
    """The page's ```sh blocks, each with the ```text block that follows it and the
    ``<!-- docs-test`` marker right above it (only blank lines between); a marker above
    anything but a sh block fails."""
    found: list[Block] = []
    lines = page.read_text(encoding="utf-8").splitlines()
    pending: tuple[int, dict] | None = None  # (line of the marker, the marker)
    k = 0
    while k < len(lines):
        if lines[k] == "<!-- docs-test":
            end = lines.index("-->", k)
            assert pending is None, f"{page.name}:{pending[0]}: a marker above a marker"
            pending = (k + 1, marker("\n".join(lines[k + 1:end]), f"{page.name}:{k + 1}"))
            k = end + 1
            continue
        fence = re.match(r"^(`{3,})(.*)$", lines[k])
        if not fence:
            assert pending is None or not lines[k].strip(), (
                f"{page.name}:{pending[0]}: a docs-test marker not right above a sh block")
            k += 1
            continue
        end = next(j for j in range(k + 1, len(lines)) if lines[j] == fence.group(1))
        info, body = fence.group(2).strip(), "\n".join(lines[k + 1:end])
        assert info, f"{page.name}:{k + 1}: a fenced block without a language (sh, yaml, text)"
        assert pending is None or info == "sh", (
            f"{page.name}:{pending[0]}: a docs-test marker above a {info} block")
        if info == "sh":
            found.append(Block(page.name, k + 1, body, None, pending and pending[1]))
            pending = None
        elif info == "text" and found and found[-1].output is None and not "".join(
                lines[found[-1].line + len(found[-1].text.splitlines()) + 1:k]).strip():
            found[-1].output = body
        k = end + 1
    assert pending is None, f"{page.name}:{pending[0]}: a docs-test marker at the end"
    return found


def reduce(block: Block) -> str:
    """The script to run for ``block``: as written, or as its marker says."""
    mark = block.marker
    if mark is None:
        return block.text
    if "skip" in mark:
        return "true"
    if "run" in mark:
        return mark["run"]
    reduced = block.text
    for old, new in mark["replace"].items():
        assert old in reduced, f"{block.page}:{block.line}: {old!r} is not in the block"
        reduced = reduced.replace(old, new)
    assert reduced != block.text, f"{block.page}:{block.line}: the marker changes nothing"
    return reduced


# ---------------------------------------------------------------------------
# Checks after a block: (page, a line of the block) -> check(folder, stdout, page text)


def _message_lists(path: Path) -> list[tuple[str, int, bytes]]:
    from mcap.reader import make_reader

    with open(path, "rb") as stream:
        return [(c.topic, m.log_time, m.data) for _, c, m in make_reader(stream).iter_messages()]


def check_demo(folder: Path, out: str, text: str) -> None:
    """Rows with the stay, its level and numbers with units, progress lines with the time
    elapsed and left, the alerts, the summary: no bare ``data:`` lines."""
    assert "data:" not in out
    header = next(line for line in out.splitlines() if "margin [m/s]" in line)
    assert "V_cr [m/s]" in header and "level" in header and "stay" in header
    rows = [line.split() for line in out.splitlines() if re.match(r"^\s+\d+\.\d\s+seed_2c ",
                                                                   line)]
    assert [float(r[0]) for r in rows] == [5.0 * k for k in range(1, len(rows) + 1)]
    assert len(rows) >= 5 and {r[2] for r in rows} <= {"OK", "WARN", "ERROR", "STALE"}
    assert any(re.match(r"^# progress: \d+ of 30 s of the bag played; \d+ s elapsed, "
                        r"about \d+ s to go$", line) for line in out.splitlines())
    assert "# alert: seed_2c STALE -> OK" in out
    assert "# summary (seed_2c" in out and "#   final levels:" in out


def check_demo_quiet(folder: Path, out: str, text: str) -> None:
    assert out.startswith("# summary (seed_2c") and "progress" not in out, out[:300]


def check_walkthrough_yaml(folder: Path, out: str, text: str) -> None:
    """The walkthrough's YAML excerpts are what the shipped example files hold."""
    section = text[text.index("<!-- walkthrough -->"):text.index("<!-- /walkthrough -->")]
    cable, params = (yaml.safe_load(b) for b in re.findall(r"```yaml\n(.*?)```", section,
                                                             flags=re.S))
    shipped = yaml.safe_load((REPO / "config/cables/harbour_c11.yaml").read_text("utf-8"))
    for group, values in cable.items():
        assert {k: shipped[group][k] for k in values} == values, group
    shipped = yaml.safe_load((REPO / "config/harbour_c11.params.yaml").read_text("utf-8"))
    (key, node), = params.items()
    for name, value in node["ros__parameters"].items():
        assert shipped[key]["ros__parameters"][name] == value, name


def check_precompute_walkthrough(folder: Path, out: str, text: str) -> None:
    """The numbers step 4 quotes are the ones precompute prints."""
    h_kn = float(re.search(r"H = ([\d.]+) kN", out).group(1))
    sag = float(re.search(r"sag = ([\d.]+) m", out).group(1))
    hz = dict(re.findall(r"(v1|w1) ([\d.]+)", out.split("frequencies [Hz]:")[1]))
    least = re.search(r"least V_cr ([\d.]+) m/s from ([\d.]+), ([\d.]+) deg", out).groups()
    step = text[text.index("**4. "):text.index("**5. ")]
    assert f"H {h_kn:.0f} kN" in step and f"sag {sag:.2f} m" in step
    assert f"v1 {float(hz['v1']):.3f} Hz" in step and f"w1 {float(hz['w1']):.3f} Hz" in step
    assert (f"{float(least[0]):.2f} m/s for wind from {float(least[1]):.0f}° and "
            f"{float(least[2]):.0f}°") in step


def check_margin_walkthrough(folder: Path, out: str, text: str) -> None:
    """Step 5's margin, utilization and window; step 7's thresholds follow from them."""
    margin, utilization = re.search(r"margin = ([\d.]+) m/s\s+utilization = ([\d.]+)",
                                    out).groups()
    low, high = re.search(r"unstable windows: ([\d.]+)-([\d.]+) m/s", out).groups()
    assert (folder / "out" / "rose.png").stat().st_size > 10_000
    step5 = text[text.index("**5. "):text.index("**6. ")]
    assert f"margin of {float(margin):.2f} m/s (utilization {float(utilization):.3f})" in step5
    assert f"between {float(low):.2f} and {float(high):.2f} m/s" in step5
    step7 = text[text.index("**7. "):text.index("**8. ")]
    v_cr = 10.0 / float(utilization)
    assert f"WARN at V = {0.8 * v_cr:.1f} m/s" in step7 and f"ERROR at {v_cr:.2f} m/s" in step7


def check_node_run(folder: Path, out: str, text: str) -> None:
    recording = folder / "out" / "harbour_c11.mcap"
    topics = {t for t, _, _ in _message_lists(recording)}
    assert {"/wind/speed", "/wind/direction", "/diagnostics", "/harbour_c11/margin"} <= topics


def check_diagnostics(folder: Path, out: str, text: str) -> None:
    """The keys step 8 prints are those doc/node.md lists for a stay's status."""
    node_page = (REPO / "doc" / "node.md").read_text(encoding="utf-8")
    table = node_page[node_page.index("## What a stay's status says"):]
    table = table[:table.index("\n## ", 5)]
    documented = re.findall(r"^\| `([^`]+)` \|", table, flags=re.M)
    stay = out[out.index("gallop_monitor: harbour_c11"):out.index("gallop_monitor: anemometer")]
    printed = re.findall(r"^    (.+?) = ", stay, flags=re.M)
    assert printed == documented
    assert re.match(r"^(OK|WARN|ERROR) gallop_monitor: harbour_c11 - ", out)


def check_replay_walkthrough(folder: Path, out: str, text: str) -> None:
    assert "harbour_c11: " in out and "ERROR" in out and "WARN" in out


def check_report(folder: Path, out: str, text: str) -> None:
    page = (folder / "out" / "report" / "report.html").read_text(encoding="utf-8")
    assert "harbour_c11" in page and "<img" in page


def check_figures(folder: Path, out: str, text: str) -> None:
    for name in ("static", "eigen", "rose", "rose_seed_only"):
        made = folder / "doc" / "figures" / f"{name}.png"
        assert made.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name


def check_vibration_figures(folder: Path, out: str, text: str) -> None:
    for name in ("vibration_damping", "vibration_timeline"):
        made = folder / "doc" / "figures" / f"{name}.png"
        assert made.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name


def check_calibration(folder: Path, out: str, text: str) -> None:
    """The documented command writes the shipped coefficient set (its note aside)."""
    def numbers(path: Path) -> dict:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
        data["provenance"].pop("note")
        data["provenance"].pop("command")
        return data

    assert numbers(folder / "config/aero/seed_2c.yaml") == numbers(
        REPO / "config/aero/seed_2c.yaml")


def check_wind_bags(folder: Path, out: str, text: str) -> None:
    """synth-wind writes the bundled bags' messages exactly (the header names the
    software that wrote it)."""
    for name in ("storm", "veer", "faults"):
        assert _message_lists(folder / "bags" / f"{name}.mcap") == _message_lists(
            REPO / "bags" / f"{name}.mcap"), name


def check_vibration_bags(folder: Path, out: str, text: str) -> None:
    """The calm preset's first minute: its accelerometer at 2 Hz, the wind at 0.5 Hz, the
    same samples as the bundled bag's first minute."""
    messages = _message_lists(folder / "bags" / "vibration_calm.mcap")
    assert sum(t == "/seed_2c/accel" for t, _, _ in messages) == 60 * 2 + 1
    assert sum(t == "/wind/speed" for t, _, _ in messages) == 60 // 2 + 1
    bundled = _message_lists(REPO / "bags" / "vibration_calm.mcap")
    last = max(time for _, time, _ in messages)
    assert messages == [m for m in bundled if m[1] <= last]


def check_sphinx(folder: Path, out: str, text: str) -> None:
    assert (folder / "out" / "doc" / "node.html").is_file()


def check_rosdoc2(folder: Path, out: str, text: str) -> None:
    assert (folder / "out" / "rosdoc2" / "cable_gallop_ros" / "node.html").is_file()


CHECKS = {
    ("README.md", ".venv/bin/cable-gallop demo"): check_demo,
    ("README.md", "cable-gallop aero-compare config/cables/harbour_c11.yaml"):
        check_walkthrough_yaml,
    ("README.md", "cable-gallop precompute config/cables/harbour_c11.yaml"):
        check_precompute_walkthrough,
    ("README.md", "cable-gallop margin out/harbour_c11.model.json"): check_margin_walkthrough,
    ("README.md", "cable-gallop wind --mode ramp"): check_node_run,
    ("README.md", "DiagnosticArray"): check_diagnostics,
    ("README.md", "cable-gallop replay out/harbour_c11.mcap"): check_replay_walkthrough,
    ("README.md", "cable-gallop report out/harbour_c11.mcap"): check_report,
    ("cli.md", "cable-gallop demo --quiet"): check_demo_quiet,
    ("validation.md", "cable-gallop plot static"): check_figures,
    ("validation.md", "cable-gallop calibrate"): check_calibration,
    ("vibration.md", "--figures doc/figures"): check_vibration_figures,
    ("bags.md", "cable-gallop synth-wind bags/storm.mcap"): check_wind_bags,
    ("bags.md", "cable-gallop synth-vibration"): check_vibration_bags,
    ("building.md", "python -m sphinx"): check_sphinx,
    ("building.md", "rosdoc2 build"): check_rosdoc2,
}


# ---------------------------------------------------------------------------


def scratch_tree(folder: Path) -> Path:
    folder.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "_build", "*.egg-info")
    for name in TREE:
        source = REPO / name
        if source.is_dir():
            shutil.copytree(source, folder / name, ignore=ignore)
        else:
            shutil.copy2(source, folder / name)
    (folder / ".tmp").mkdir()
    return folder


def environment(folder: Path, offset: int) -> dict[str, str]:
    from ros_helpers import domain_id

    from cable_gallop_ros.ros_tools import private_ros_environment

    env = private_ros_environment(domain_id(offset))
    env["PATH"] = f"{BIN}{os.pathsep}{env.get('PATH', '')}"
    env["XDG_CACHE_HOME"] = str(folder / ".cache")
    env["TMPDIR"] = str(folder / ".tmp")
    env.pop("VIRTUAL_ENV", None)
    return env


def run_block(script: str, folder: Path, env: dict) -> subprocess.CompletedProcess:
    # Background jobs (the walkthrough's node) end with the block, whatever happens.
    wrapped = "set -eo pipefail\ntrap 'kill $(jobs -p) 2>/dev/null || true' EXIT\n" + script
    process = subprocess.Popen(["bash", "-c", wrapped], cwd=folder, env=env, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               start_new_session=True)
    try:
        out, err = process.communicate(timeout=BLOCK_TIMEOUT)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        out, err = process.communicate()
        pytest.fail(f"timed out after {BLOCK_TIMEOUT} s:\n{script}\n{err[-3000:]}")
    return subprocess.CompletedProcess(process.args, process.returncode, out, err)


def test_every_check_names_a_block_and_every_marker_parses():
    every = [(b.page, b.text) for page in PAGES for b in blocks(page)]  # markers checked
    for page, line in CHECKS:
        assert any(p == page and line in text for p, text in every), (page, line)


def test_the_markers_are_listed_on_the_building_page():
    """doc/building.md lists every block not run as written (its page, its first line)
    with the reason its marker gives."""
    page = (REPO / "doc" / "building.md").read_text(encoding="utf-8")
    rows = re.findall(r"^\| (\S+) \| `(.+?)` \| (.+) \|$", page, flags=re.M)
    marked = [(b.page, b.text.splitlines()[0], " ".join(b.marker["why"].split()))
              for page in PAGES for b in blocks(page) if b.marker]
    assert rows == marked


#: Pages whose commands start nodes (the demo, the walkthrough, the node benchmarks): they
#: run on conftest's live-ROS xdist worker, one live graph at a time.
NODE_PAGES = ("README.md", "cli.md", "install.md", "performance.md", "vibration.md",
              "dashboard.md")


@pytest.mark.parametrize("page", [
    pytest.param(p, marks=[pytest.mark.xdist_group("live_ros")] if p.name in NODE_PAGES
                 else []) for p in PAGES if blocks(p)], ids=lambda p: p.name)
def test_the_commands_of_the_page_run(page, tmp_path):
    found = blocks(page)
    if page.name == "building.md":
        for tool in ("sphinx-build", "rosdoc2"):
            if shutil.which(tool, path=str(BIN)) is None:
                pytest.skip(f"{tool} is not installed (pip install -e '.[test]' brings it)")
    if page.name in NODE_PAGES:
        pytest.importorskip("rclpy")  # the node, the demo, the node benchmarks
    folder = scratch_tree(tmp_path / "tree")
    if page.name in FIGURE_PAGES:  # the page's commands make them again
        for figure in (folder / "doc" / "figures").glob("*.png"):
            figure.unlink()
    env = environment(folder, 13 + PAGES.index(page))
    text = page.read_text(encoding="utf-8")
    for block in found:
        result = run_block(reduce(block), folder, env)
        where = f"{page.name}:{block.line}"
        assert result.returncode == 0, (
            f"{where} failed ({result.returncode}):\n{block.text}\n--- stdout\n"
            f"{result.stdout[-3000:]}\n--- stderr\n{result.stderr[-3000:]}")
        if block.output is not None:
            printed = [line.strip() for line in result.stdout.splitlines()]
            for line in block.output.splitlines():
                if line.strip() and line.strip() != "...":
                    assert line.strip() in printed, f"{where} did not print: {line}"
        for (name, line), check in CHECKS.items():
            if name == page.name and line in block.text:
                check(folder, result.stdout, text)
