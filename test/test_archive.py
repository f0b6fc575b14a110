"""Archives: many bags replayed in parallel (local processes, a local Dask cluster) give
the same merged result as one by one, and the merged summary adds up the bags'.

The archives are generated here: four days of 1.5 h at 1 Hz (folders, rosbag2 folders,
commands), and 30 one-day bags of 24 h at 0.25 Hz (reduced from 20 Hz for test time;
benchmarks/bench_replay.py replays 30 days at 5 Hz, 26 M messages).
"""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from cable_gallop_ros.archive import archive_bags, compare, merge, replay_archive
from cable_gallop_ros.bag import BagError
from cable_gallop_ros.bag.reading import ReadReport, read_bag
from cable_gallop_ros.bag.writing import BagWriter
from cable_gallop_ros.model_file import load_model
from cable_gallop_ros.replay.engines import replay_bag
from cable_gallop_ros.replay.setup import ReplayOptions, replay_setup
from cable_gallop_ros.wind_bags import archive_recipes, write_recipe_bag

REPO_ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def archive(tmp_path_factory, model_path):
    """Four days of 1.5 h at 1 Hz: two files in a folder, two as a rosbag2 bag whose
    metadata.yaml lists them out of name order."""
    root = tmp_path_factory.mktemp("archive")
    days = archive_recipes(4, hours=1.5, rate=1.0, seed=2)  # both stays see their sectors
    folder, bag2 = root / "days", root / "days" / "rosbag"
    bag2.mkdir(parents=True)
    write_recipe_bag(days[0], folder / "day0.mcap")
    write_recipe_bag(days[1], folder / "day1.mcap")
    write_recipe_bag(days[2], bag2 / "z_0.mcap")
    write_recipe_bag(days[3], bag2 / "a_1.mcap")
    (bag2 / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  version: 8\n  storage_identifier: mcap\n"
        "  relative_file_paths:\n    - z_0.mcap\n    - a_1.mcap\n", encoding="utf-8")
    params = root / "params.yaml"
    params.write_text(
        "gallop_monitor:\n  ros__parameters:\n    stay_names: [seed_2c, turned]\n"
        f"    stays:\n      seed_2c:\n        model_file: {model_path}\n"
        f"      turned:\n        model_file: {model_path}\n"
        "        chord_bearing_deg: 200.0\n", encoding="utf-8")
    return folder, params


def test_bags_of_a_folder_and_a_rosbag2_folder(archive, tmp_path):
    folder, _ = archive
    names = [p.name for p in archive_bags([folder])]
    assert names == ["day0.mcap", "day1.mcap", "rosbag"]  # a rosbag2 folder is one bag
    assert archive_bags([folder / "rosbag"]) == [folder / "rosbag"]
    assert archive_bags([folder / "day1.mcap", folder]) == [folder / "day1.mcap",
                                                            *archive_bags([folder])]
    with pytest.raises(BagError, match="not found"):
        archive_bags([tmp_path / "nothing.mcap"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match="without"):
        archive_bags([tmp_path / "empty"])
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "metadata.yaml").write_text("rosbag2_bagfile_information: [", encoding="utf-8")
    with pytest.raises(BagError, match="not valid YAML"):  # bag.reading's bounded reading
        archive_bags([tmp_path / "broken"])


def test_a_rosbag2_folder_replays_as_one_recording(archive):
    """Its split files carry the monitor's state on, as `replay FOLDER` replays it; the
    archive's result for it is that replay's summary."""
    folder, params = archive
    setup = replay_setup(params)
    results = {Path(r.bag).name: r for r in replay_archive(archive_bags([folder]), setup)}
    alone = replay_bag(folder / "rosbag", setup)
    assert results["rosbag"].summary == alone.to_json()
    assert results["rosbag"].size == sum(f.stat().st_size for f in
                                         (folder / "rosbag").glob("*.mcap"))
    files = [replay_bag(folder / "rosbag" / name, setup).to_json()
             for name in ("z_0.mcap", "a_1.mcap")]
    assert alone.to_json()["wind_messages"] == sum(f["wind_messages"] for f in files)


def test_parallel_and_dask_give_the_serial_result(archive):
    from distributed import Client, LocalCluster

    folder, params = archive
    setup = replay_setup(params)
    files = archive_bags([folder])
    serial = merge(replay_archive(files, setup)).to_json()
    pooled = merge(replay_archive(files, setup, jobs=2)).to_json()
    assert pooled == serial
    with LocalCluster(n_workers=2, processes=False, threads_per_worker=1,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        on_dask = merge(replay_archive(files, setup, scheduler=client)).to_json()
    assert on_dask == serial
    streamed = merge(replay_archive(files, setup, ReplayOptions(engine="stream"))).to_json()
    assert streamed == serial
    # in time order, whatever the order they finished in
    starts = [b["start_time"] for b in serial["bags"]]
    assert starts == sorted(starts) and len(starts) == 3


def test_merged_summary_adds_up_the_bags(archive):
    folder, params = archive
    setup = replay_setup(params)
    results = replay_archive(archive_bags([folder]), setup)
    merged = merge(results).to_json()
    assert merged["wind_messages"] == sum(r.summary["wind_messages"] for r in results)
    for name in ("seed_2c", "turned"):
        stay = merged["stays"][name]
        per_bag = [r.summary["stays"][name] for r in results]
        for level, seconds in stay["seconds_in_level"].items():
            assert seconds == pytest.approx(sum(s["seconds_in_level"].get(level, 0.0)
                                                for s in per_bag))
        assert stay["level_changes"] == sum(s["level_changes"] for s in per_bag)
        assert stay["least_margin"] == min(s["least_margin"] for s in per_bag
                                           if s["least_margin"] is not None)
        # the exceedance table holds all the time the stay had a level
        table_hours = sum(row["hours"] for row in stay["exceedance"])
        level_hours = sum(v for k, v in stay["hours_in_level"].items() if k != "STALE")
        assert table_hours == pytest.approx(level_hours, rel=1e-9)
        warn = stay["warn_or_worse_episodes"]
        assert warn["count"] >= stay["error_episodes"]["count"]
        assert warn["total_s"] == pytest.approx(
            stay["seconds_in_level"].get("WARN", 0.0) + stay["seconds_in_level"].get(
                "ERROR", 0.0))
    assert merged["stays"]["seed_2c"]["warn_or_worse_episodes"]["count"] > 0


def test_a_changed_threshold_shows_its_effect(archive):
    folder, params = archive
    files = archive_bags([folder])
    a = merge(replay_archive(files, replay_setup(params)))
    b = merge(replay_archive(files, replay_setup(params, ["warn_utilization=0.5"])))
    diff = compare(a, b)["turned"]
    assert diff["hours_in_level"]["WARN"] > 0.0  # a lower threshold: more time at WARN,
    assert diff["hours_in_level"]["OK"] == pytest.approx(-diff["hours_in_level"]["WARN"])
    assert diff["peak_utilization"] == 0.0  # the same wind on the same model


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "cable_gallop_ros.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=120, check=False)


def test_replay_command_on_an_archive(archive, tmp_path):
    folder, params = archive
    stats = tmp_path / "stats.csv"
    result = run_cli("replay", folder, "--params", params, "--jobs", "2", "--json",
                     "--stats-csv", stats)
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert len(data["bags"]) == 3 and set(data["stays"]) == {"seed_2c", "turned"}
    rows = list(csv.reader(stats.open(encoding="utf-8")))
    assert rows[0][:3] == ["stay", "sector_from_deg", "sector_to_deg"] and len(rows) > 4
    named = run_cli("replay", folder / "rosbag", folder / "day1.mcap", folder / "day0.mcap",
                    "--params", params, "--json")  # several bags named: the same archive
    assert named.returncode == 0, named.stderr
    assert json.loads(named.stdout) == data
    compared = run_cli("replay", folder, "--params", params, "--compare-set",
                       "hysteresis=0.0", "--json")
    assert compared.returncode == 0, compared.stderr
    assert set(json.loads(compared.stdout)) == {"A", "B", "difference"}
    refused = run_cli("replay", folder, "--params", params, "--csv", tmp_path / "x.csv")
    assert refused.returncode == 2 and "one bag" in refused.stderr
    refused = run_cli("replay", folder, "--params", params, "--jobs", "0")
    assert refused.returncode == 2 and "--jobs" in refused.stderr
    for target in (folder / "day0.mcap", folder / "rosbag" / "a_1.mcap",
                   folder / "rosbag" / "metadata.yaml", params):
        size = target.stat().st_size
        refused = run_cli("replay", folder, "--params", params, "--stats-csv", target)
        assert refused.returncode == 2 and "would destroy it" in refused.stderr, target
        assert target.stat().st_size == size


def test_exceedance_rose_shows_the_table(archive):
    from cable_gallop_ros import plots
    from cable_gallop_ros.monitor import Level

    folder, params = archive
    merged = merge(replay_archive(archive_bags([folder]), replay_setup(params)))
    figure = plots.figure_exceedance_rose(merged.table, "seed_2c")
    wind_ax, exceed_ax = figure.axes
    table = merged.table
    k = table.stays.index("seed_2c")
    observed = table.seconds[k].sum(axis=(1, 2)) / 3600.0
    # stacked bars: per sector the tops of the bars are the hours observed
    tops = {}
    for bar in wind_ax.patches:
        sector = round(bar.get_x() / (2 * 3.141592653589793 / table.sectors) + 0.45)
        tops[sector % table.sectors] = max(tops.get(sector % table.sectors, 0.0),
                                           bar.get_y() + bar.get_height())
    for sector, hours in enumerate(observed):
        assert tops.get(sector, 0.0) == pytest.approx(hours, abs=1e-12)
    heights = [bar.get_height() for bar in exceed_ax.patches]
    warn = table.sector_hours("seed_2c", (Level.WARN,)).sum(axis=1)
    error = table.sector_hours("seed_2c", (Level.ERROR,)).sum(axis=1)
    assert heights == pytest.approx(list(warn) + list(error))
    assert sum(warn) > 0 and sum(error) > 0
    plots.plt.close(figure)


def test_report_command_on_an_archive_with_configuration_b(archive, model_path, tmp_path):
    folder, _ = archive
    result = run_cli("report", folder, "--model", model_path, "-o", tmp_path,
                     "--compare-set", "warn_utilization=0.5", "--jobs", "2")
    assert result.returncode == 0, result.stderr
    page = (tmp_path / "report.html").read_text(encoding="utf-8")
    assert page.startswith("<!DOCTYPE html>") and page.count("data:image/png;base64,") == 4
    sets = ", ".join(load_model(model_path).set_names)
    for text in ("Exceedance by wind sector and speed", "Configuration B", "B - A",
                 "WARN or worse episodes", "least margin at", sets):
        assert text in page, text


def test_report_refuses_to_overwrite_an_input(archive, model_path, tmp_path):
    folder, params = archive
    kept = tmp_path / "report.html"  # the parameters, where the report would go
    kept.write_text(params.read_text(encoding="utf-8"), encoding="utf-8")
    result = run_cli("report", folder, "--model", model_path, "--params", kept,
                     "-o", tmp_path)
    assert result.returncode == 2 and "would destroy it" in result.stderr
    assert kept.read_text(encoding="utf-8") == params.read_text(encoding="utf-8")


def test_progress_across_bags_shows_rate_and_eta_on_a_terminal(monkeypatch, capsys):
    from cable_gallop_ros.cli import common

    monkeypatch.setattr(common.sys.stderr, "isatty", lambda: False)
    assert common.archive_progress_printer("replay") is None  # not a terminal: silent
    monkeypatch.setattr(common.sys.stderr, "isatty", lambda: True)
    clock = iter([0.0, 10.0, 20.0])
    monkeypatch.setattr(common.time, "monotonic", lambda: next(clock))
    report = common.archive_progress_printer("replay")
    report(50, 100, 2_000_000)  # half done after 10 s: 0.2 M msg/s, 10 s to go
    report(100, 100, 4_000_000)
    err = capsys.readouterr().err
    assert "50.0%" in err and "0.20 M msg/s" in err and "ETA 0:10" in err
    assert "100.0%" in err and err.endswith("\n")


def _flip_chunk(path: Path, index: int) -> int:
    """Corrupt chunk ``index`` of an MCAP file (its CRC fails); returns its offset."""
    from mcap.reader import make_reader

    with open(path, "rb") as stream:
        chunk = make_reader(stream).get_summary().chunk_indexes[index]
    raw = bytearray(path.read_bytes())
    where = chunk.chunk_start_offset + chunk.chunk_length - 24
    raw[where:where + 8] = bytes(b ^ 0xFF for b in raw[where:where + 8])
    path.write_bytes(bytes(raw))
    return chunk.chunk_start_offset


def test_bad_bags_in_an_archive_are_named_not_fatal(archive, model_path, tmp_path):
    """A cut bag and one with a damaged chunk replay with their losses named; a file that
    is not MCAP and an empty one are listed as not replayed; the rest is merged, the same
    serially and on two processes."""
    folder, params = archive
    bad = tmp_path / "bad"
    bad.mkdir()
    raw = (folder / "day0.mcap").read_bytes()
    (bad / "a_cut.mcap").write_bytes(raw[:len(raw) // 2])
    with BagWriter(bad / "b_damaged.mcap", chunk_size=32768) as out:  # several chunks
        channels = {}
        for msg in read_bag(folder / "day1.mcap", ReadReport()):
            if msg.topic not in channels:
                channels[msg.topic] = out.channel(msg.topic, msg.type_name, "sensor")
            out.write(channels[msg.topic], msg.log_time, msg.data)
    offset = _flip_chunk(bad / "b_damaged.mcap", 1)
    (bad / "c_text.mcap").write_text("not a bag\n", encoding="utf-8")
    (bad / "d_empty.mcap").write_bytes(b"")
    setup = replay_setup(params)
    serial = merge(replay_archive(archive_bags([bad]), setup)).to_json()
    assert merge(replay_archive(archive_bags([bad]), setup, jobs=2)).to_json() == serial
    by_name = {Path(b["bag"]).name: b for b in serial["bags"]}
    assert by_name["a_cut.mcap"]["error"] is None and by_name["b_damaged.mcap"]["error"] is None
    assert by_name["c_text.mcap"]["error"] and by_name["d_empty.mcap"]["error"]
    losses = "\n".join(serial["losses"])
    assert "a_cut.mcap: file is truncated" in losses
    assert f"b_damaged.mcap: chunk at byte {offset} skipped" in losses
    assert "c_text.mcap: not replayed: " in losses and "d_empty.mcap: not replayed: " in losses
    whole = replay_bag(folder / "day1.mcap", setup).to_json()
    assert 0 < by_name["b_damaged.mcap"]["wind_messages"] < whole["wind_messages"]
    assert serial["wind_messages"] == (by_name["a_cut.mcap"]["wind_messages"]
                                       + by_name["b_damaged.mcap"]["wind_messages"])
    result = run_cli("replay", bad, "--params", params)
    assert result.returncode == 0, result.stderr
    assert "c_text.mcap: not replayed" in result.stdout and "a_cut.mcap: file is" in result.stdout
    report = run_cli("report", bad, "--model", model_path, "-o", tmp_path / "report")
    assert report.returncode == 0, report.stderr
    page = (tmp_path / "report" / "report.html").read_text(encoding="utf-8")
    assert "<h2>Losses</h2>" in page and "b_damaged.mcap: chunk at byte" in page
    assert page.count("not replayed: ") == 2
    (bad / "a_cut.mcap").unlink()
    (bad / "b_damaged.mcap").unlink()
    nothing = run_cli("replay", bad, "--params", params)  # nothing readable: one line, status 2
    assert nothing.returncode == 2 and len(nothing.stderr.strip().splitlines()) == 1
    assert "no bag could be replayed" in nothing.stderr and "c_text.mcap" in nothing.stderr


def test_a_dead_dask_scheduler_is_one_line(archive, monkeypatch):
    import socket

    from cable_gallop_ros import archive as archive_module

    folder, params = archive
    with socket.socket() as probe:  # a port on this machine with nobody listening
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    monkeypatch.setattr(archive_module, "CONNECT_TIMEOUT_S", 1.0)
    with pytest.raises(archive_module.ArchiveError) as caught:
        replay_archive(archive_bags([folder]), replay_setup(params),
                       scheduler=f"tcp://127.0.0.1:{port}")
    text = str(caught.value)
    assert text.startswith(f"cannot reach the Dask scheduler tcp://127.0.0.1:{port}")
    assert "\n" not in text


def _die_in_worker(bag: str, shipped):
    """A replay worker killed mid-run (as by the kernel's out-of-memory killer)."""
    import os

    os._exit(9)


def test_a_worker_process_that_dies_is_one_line(archive, monkeypatch):
    from cable_gallop_ros import archive as archive_module

    folder, params = archive
    # The pool's processes are forked from this one: they run the patched function.
    monkeypatch.setattr(archive_module, "_replay_task", _die_in_worker)
    with pytest.raises(archive_module.ArchiveError) as caught:
        replay_archive(archive_bags([folder]), replay_setup(params), jobs=2)
    text = str(caught.value)
    assert text.startswith("a replay worker process died after 0 of ") and "\n" not in text


def test_a_dask_scheduler_lost_mid_run_is_one_line(archive):
    import signal
    import socket

    from cable_gallop_ros import archive as archive_module

    folder, params = archive
    bags = archive_bags([folder])
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    scheduler = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                                  "--host", "127.0.0.1", "--port", str(port),
                                  "--no-dashboard"], **quiet)
    worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address,
                               "--nworkers", "1", "--nthreads", "1", "--no-dashboard"],
                              **quiet)
    try:
        from distributed import Client

        with Client(address, timeout=30) as client:
            client.wait_for_workers(1, timeout=60)

        def kill_scheduler(*_):  # after the first bag's result
            if scheduler.poll() is None:
                scheduler.send_signal(signal.SIGKILL)

        with pytest.raises(archive_module.ArchiveError) as caught:
            replay_archive(bags, replay_setup(params), scheduler=address,
                           progress=kill_scheduler)
        text = str(caught.value)
        done = re.match(rf"the Dask cluster of {re.escape(address)} failed after (\d+) of "
                        rf"{len(bags)} bags", text)
        assert done and 1 <= int(done.group(1)) < len(bags), text
        assert "nothing was merged" in text and "\n" not in text
    finally:
        for process in (worker, scheduler):
            process.kill()
            process.wait(timeout=30)


def test_compare_with_a_second_parameter_file(archive, tmp_path):
    """--compare PARAMS_B: configuration B from its own file, side by side with A."""
    folder, params = archive
    params_b = tmp_path / "b.yaml"
    params_b.write_text(params.read_text(encoding="utf-8").replace(
        "    stays:\n", "    warn_utilization: 0.5\n    stays:\n"), encoding="utf-8")
    result = run_cli("replay", folder, "--params", params, "--compare", params_b, "--json")
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    files = archive_bags([folder])
    a = merge(replay_archive(files, replay_setup(params)))
    b = merge(replay_archive(files, replay_setup(params, ["warn_utilization=0.5"])))
    assert data["A"] == json.loads(json.dumps(a.to_json()))
    assert data["B"] == json.loads(json.dumps(b.to_json()))
    assert data["difference"] == json.loads(json.dumps(compare(a, b)))
    assert data["difference"]["turned"]["hours_in_level"]["WARN"] > 0.0
    text = run_cli("replay", folder, "--params", params, "--compare", params_b)
    assert text.returncode == 0, text.stderr
    assert "configuration A:" in text.stdout and "configuration B:" in text.stdout


# ---------------------------------------------------------------------------
# thirty days


MONTH_RATE = 0.25  # Hz: reduced from the anemometers' 20 Hz for test time (bench_replay
#                    replays 30 days at 5 Hz); 4 s between pairs, within stale_timeout


@pytest.fixture(scope="module")
def month(tmp_path_factory):
    """A generated archive of 30 one-day bags, 24 h each at MONTH_RATE (1.3 M messages),
    written two at a time."""
    from concurrent.futures import ThreadPoolExecutor

    folder = tmp_path_factory.mktemp("month")
    days = archive_recipes(30, hours=24.0, rate=MONTH_RATE, seed=30)
    with ThreadPoolExecutor(2) as pool:
        list(pool.map(lambda k: write_recipe_bag(days[k], folder / f"day{k:02d}.mcap"),
                      range(len(days))))
    return folder


def test_thirty_days_in_parallel_and_on_dask_give_identical_results(month, archive):
    from distributed import Client, LocalCluster

    _, params = archive
    setup = replay_setup(params)
    files = archive_bags([month])
    assert len(files) == 30
    serial = merge(replay_archive(files, setup)).to_json()
    # two processes (the machine's cores); the Dask cluster below has two workers too
    assert merge(replay_archive(files, setup, jobs=2)).to_json() == serial
    with LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        assert merge(replay_archive(files, setup, scheduler=client)).to_json() == serial
    assert [Path(b["bag"]).name for b in serial["bags"]] == [f.name for f in files]
    assert serial["wind_messages"] == pytest.approx(30 * 86400 * MONTH_RATE * 2, rel=1e-3)
    assert serial["covered_seconds"] == pytest.approx(30 * 86400.0, rel=1e-3)
    assert serial["span_seconds"] == pytest.approx(30 * 86400.0, rel=1e-3)
    for name, stay in serial["stays"].items():
        hours = sum(stay["hours_in_level"].values())
        assert hours == pytest.approx(serial["covered_seconds"] / 3600.0, rel=1e-9), name
        assert stay["warn_or_worse_episodes"]["count"] > 0, name  # storms reach the stays
        assert stay["least_margin_bag"] in {b["bag"] for b in serial["bags"]}


@pytest.mark.parametrize("jobs", [1, 2])
def test_progress_counts_every_bag_once_and_ends_at_the_total(archive, jobs):
    """replay_archive's progress: bytes over all the bags, never backwards, ending at their
    total with every wind message counted (what the bar's rate and ETA are made of)."""
    folder, params = archive
    files = archive_bags([folder])
    calls = []
    results = replay_archive(files, replay_setup(params), jobs=jobs,
                             progress=lambda *a: calls.append(a))
    total = sum(f.stat().st_size for bag in files
                for f in ([bag] if bag.is_file() else bag.glob("*.mcap")))
    assert {c[1] for c in calls} == {total}
    done = [c[0] for c in calls]
    assert done == sorted(done) and done[-1] == total
    assert [c[2] for c in calls] == sorted(c[2] for c in calls)
    assert calls[-1][2] == sum(r.wind_messages for r in results) > 0
    assert len(calls) >= len(files)


def test_outputs_that_cannot_be_files_are_refused_before_the_replay(archive, tmp_path):
    folder, params = archive
    cases = [("--stats-csv", tmp_path, "is a folder"),
             ("--stats-csv", tmp_path / "missing" / "s.csv", "does not exist"),
             ("--stats-csv", params / "s.csv", "is a file, not a folder")]
    for option, target, text in cases:
        result = run_cli("replay", folder, "--params", params, option, target)
        assert result.returncode == 2, result.stderr
        assert text in result.stderr and len(result.stderr.strip().splitlines()) == 1
    one = run_cli("replay", folder / "day0.mcap", "--params", params, "--csv",
                  tmp_path / "missing" / "x.csv")
    assert one.returncode == 2 and "does not exist" in one.stderr
    assert not (tmp_path / "missing").exists()
