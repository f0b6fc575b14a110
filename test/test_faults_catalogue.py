"""The failure catalogue's second part (issue 22): writes only where asked, names that never
become paths, bounded memory, time that misbehaves, bags lost on a cluster, strict YAML.

Every case is a hostile input of a kind the first catalogue (test_faults.py, test_files.py)
did not try; the contract is a correct result or one line ``cable-gallop: error: ...``,
nothing destroyed, nothing written outside its place, bounded memory.

Nothing here writes to a real device node: device and FIFO handling is exercised with a
FIFO and a socket file in tmp_path, and /dev/null only where a command must write it in
place (checked to be a character device afterwards). ENOSPC comes from /dev/full, which
the commands write in place (a character device), or from a monkeypatched os.fsync for a
regular file (named in each test).
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import shutil
import signal
import socket
import stat
import struct
import subprocess
import sys
import time
import tracemalloc
import zlib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cable_gallop_ros import files
from cable_gallop_ros.bag.encoding import encode_float64
from cable_gallop_ros.bag.reading import (
    _CHUNK_HEAD,
    FAR_FUTURE_NS,
    ReadReport,
    _Chunk,
    _chunk_payload,
    _file_records,
    read_bag,
)
from cable_gallop_ros.bag.writing import BagWriter
from cable_gallop_ros.config import load_cable
from cable_gallop_ros.files import FileInputError, OutputFile, check_outputs, safe_file_stem
from cable_gallop_ros.package_data import PackageFileError, resolve_path
from cable_gallop_ros.replay.engines import replay_bag
from cable_gallop_ros.replay.setup import ReplayOptions, replay_setup
from cable_gallop_ros.yaml_fields import ConfigError

REPO_ROOT = Path(__file__).resolve().parent.parent
STORM = REPO_ROOT / "bags" / "storm.mcap"
T0 = 1_767_225_600 * 10**9
ERROR_LINE = re.compile(r"^cable-gallop: error: [^\n]+\n$")


def run_cli(*args, cwd=None, timeout: float = 120.0, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cable_gallop_ros.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, cwd=cwd,
                          check=False, **kwargs)


class _Result:
    """What a command run in process printed (the fields of a CompletedProcess)."""

    def __init__(self, returncode: int, stdout: str, stderr: str) -> None:
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


@pytest.fixture()
def cli(capsys):
    """Run ``cable-gallop`` in this process (no interpreter start: a second saved per call)."""
    from cable_gallop_ros.cli import main

    def run(*args) -> _Result:
        capsys.readouterr()
        status = main([str(a) for a in args])
        out, err = capsys.readouterr()
        return _Result(status, out, err)

    return run


def assert_one_line(result, *fragments: str) -> None:
    assert result.returncode == 2, (result.returncode, result.stdout, result.stderr)
    assert ERROR_LINE.match(result.stderr), result.stderr
    for fragment in fragments:
        assert fragment in result.stderr, result.stderr


def wind_bag(path: Path, times, topics=("/wind/speed", "/wind/direction"),
             compression: str = "zstd", chunk_size: int = 1 << 20) -> Path:
    """A wind bag: a direction and a speed message at each log time [ns]."""
    with BagWriter(path, compression=compression, chunk_size=chunk_size) as out:
        speed = out.channel(topics[0], "std_msgs/msg/Float64", "sensor")
        direction = out.channel(topics[1], "std_msgs/msg/Float64", "sensor")
        for k, t in enumerate(times):
            out.write(direction, t, encode_float64(45.0 + (k % 7)))
            out.write(speed, t, encode_float64(8.0 + (k % 11)))
    return path


@pytest.fixture()
def fifo(tmp_path):
    path = tmp_path / "pipe"
    os.mkfifo(path)
    return path


@pytest.fixture()
def socket_file(tmp_path):
    path = tmp_path / "sock"
    server = socket.socket(socket.AF_UNIX)
    server.bind(str(path))
    yield path
    server.close()


def is_char_device(path: str) -> bool:
    return stat.S_ISCHR(os.stat(path).st_mode)


# ---------------------------------------------------------------------------
# 1. writes go only where asked, to what was asked


@pytest.mark.parametrize("special", ["fifo", "socket_file"])
def test_an_output_onto_a_fifo_or_socket_is_refused_not_replaced(cli, special, request,
                                                                 tmp_path):
    target = request.getfixturevalue(special)
    started = time.monotonic()
    result = run_cli("synth-wind", target, "--duration", "5", timeout=30)
    assert time.monotonic() - started < 20  # a FIFO without a reader never blocks it
    assert_one_line(result, "refused")
    mode = os.stat(target).st_mode
    assert stat.S_ISFIFO(mode) if special == "fifo" else stat.S_ISSOCK(mode)
    assert_one_line(cli("replay", STORM, "--csv", target), "refused")
    assert_one_line(cli("recover", STORM, "-o", target), "refused")


def test_a_model_written_to_dev_null_leaves_the_device(seed_model):
    from cable_gallop_ros.model_file import save_model

    save_model(seed_model, "/dev/null")  # in place: no temp file renamed onto /dev
    assert is_char_device("/dev/null")


def test_recover_into_dev_null_is_written_in_place():
    result = run_cli("recover", STORM, "-o", "/dev/null")
    assert result.returncode == 0, result.stderr  # fsync is not asked of a device
    assert is_char_device("/dev/null")


def test_a_hard_link_of_the_input_is_the_input(cli, tmp_path, model_path):
    bag = tmp_path / "in.mcap"
    shutil.copy(STORM, bag)
    before = bag.read_bytes()
    linked = tmp_path / "link.mcap"
    os.link(bag, linked)
    symlinked = tmp_path / "sym.csv"
    symlinked.symlink_to(bag)
    assert_one_line(cli("recover", bag, "-o", linked), "must be a new file")
    for option, out in (("--csv", linked), ("--mcap", linked), ("--csv", symlinked)):
        assert_one_line(cli("replay", bag, "--model", model_path, option, out),
                        "is an input of this command")
    assert_one_line(cli("replay", bag, bag, "--model", model_path, "--stats-csv", linked),
                    "is an input of this command")
    assert bag.read_bytes() == before and linked.read_bytes() == before


def test_identify_never_writes_its_retuned_cable_over_its_input(cli, tmp_path):
    cable = tmp_path / "c.yaml"
    shutil.copy(REPO_ROOT / "config" / "cables" / "seed_2c.yaml", cable)
    before = cable.read_bytes()
    link = tmp_path / "c_link.yaml"
    os.link(cable, link)
    for out in (cable, link):
        assert_one_line(cli("identify", STORM, "--cable", cable, "--retuned-cable", out),
                        "--retuned-cable", "is an input")
    assert cable.read_bytes() == before


def test_check_outputs_compares_device_and_inode(tmp_path):
    a = tmp_path / "a"
    a.write_text("x")
    os.link(a, tmp_path / "b")
    with pytest.raises(FileInputError, match="is an input"):
        check_outputs({"-o": tmp_path / "b"}, [a])
    with pytest.raises(FileInputError, match="name the same file"):
        check_outputs({"--csv": a, "--mcap": tmp_path / "b"}, [])
    check_outputs({"-o": tmp_path / "c"}, [a])  # a new file is no input


@pytest.mark.parametrize("option", ["--csv", "--mcap", "--json"])
def test_a_full_device_is_one_line(option, model_path):
    """/dev/full: every write fails with ENOSPC (written in place: a character device)."""
    if option == "--json":
        with open("/dev/full", "w") as full:
            result = subprocess.run([sys.executable, "-m", "cable_gallop_ros.cli", "replay",
                                     str(STORM), "--model", str(model_path), "--json"],
                                    stdout=full, stderr=subprocess.PIPE, text=True,
                                    timeout=120, check=False)
    else:
        result = run_cli("replay", STORM, "--model", model_path, option, "/dev/full")
    assert_one_line(result, "No space left on device")
    assert "Traceback" not in result.stderr


def test_stats_csv_into_a_full_device_is_one_line(cli, tmp_path, model_path):
    result = cli("replay", STORM, STORM, "--model", model_path, "--stats-csv", "/dev/full")
    assert_one_line(result, "exceedance CSV /dev/full", "No space left on device")


def test_a_failed_write_keeps_the_previous_file(tmp_path, monkeypatch):
    """ENOSPC at the final sync (monkeypatched os.fsync, in process): the previous file is
    intact and no temporary file is left."""
    target = tmp_path / "out.csv"
    target.write_text("previous\n")

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(files.os, "fsync", full)
    with pytest.raises(FileInputError, match="No space left on device"), \
            OutputFile(target, "CSV") as handle:
        handle.write("new\n" * 1000)
    assert target.read_text() == "previous\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]


def test_an_output_is_never_visible_half_written(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("previous\n")
    with pytest.raises(RuntimeError), OutputFile(target, "text") as handle:
        handle.write("half")
        raise RuntimeError("stopped mid-way")
    assert target.read_text() == "previous\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_closed_stdout_is_one_line(model_path):
    result = run_cli("replay", STORM, "--model", model_path, preexec_fn=lambda: os.close(1))
    assert_one_line(result, "standard output", "closed")


def test_names_too_long_for_the_file_system_are_one_line(cli, tmp_path, model_path):
    long_name = tmp_path / ("x" * 300 + ".mcap")
    long_path = "/".join(["y" * 200] * 500)  # 100 kB
    for bag in (long_name, long_path):
        result = cli("replay", bag, "--model", model_path)
        assert_one_line(result)
        assert len(result.stderr) < 400
    assert_one_line(cli("replay", STORM, "--model", model_path, "--csv", long_name),
                    "File name too long")
    assert_one_line(cli("synth-wind", long_name, "--duration", "2"), "File name too long")


def test_plot_into_a_path_under_a_file_is_one_line(cli, tmp_path, model_path):
    (tmp_path / "f").write_text("a file")
    assert_one_line(cli("plot", "static", model_path, "-o", tmp_path / "f" / "sub"),
                    "is a file, not a folder")


def test_a_recording_is_created_exclusively(tmp_path):
    existing = tmp_path / "kept.mcap"
    existing.write_bytes(b"earlier recording")
    with pytest.raises(Exception, match="exists already"):
        BagWriter(existing, create="new")
    assert existing.read_bytes() == b"earlier recording"


# ---------------------------------------------------------------------------
# 2. names never become paths


def test_a_cable_name_never_leaves_the_cache_folder(tmp_path, monkeypatch):
    from cable_gallop_ros.model_cache import cache_folder, model_for_cable

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    folder = tmp_path / "deep" / "er"
    folder.mkdir(parents=True)
    source = (REPO_ROOT / "config" / "cables" / "seed_2c.yaml").read_text()
    source = source.replace("../aero/", str(REPO_ROOT / "config" / "aero") + "/")
    cable = folder / "evil.yaml"
    cable.write_text(source.replace("name: seed_2c", 'name: "../../../../sub/dir\\e[2J"'))
    built = model_for_cable(cable)
    assert built.path is not None and built.path.parent == cache_folder()
    written = {p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file()}
    assert written == {Path("deep/er/evil.yaml"), built.path.relative_to(tmp_path)}
    assert re.fullmatch(r"[A-Za-z0-9_-]+-[0-9a-f]{16}\.model\.json", built.path.name)


def test_safe_stems_are_plain_and_distinct():
    names = ["seed_2c", "../x", "..\\x", "sub/dir", "sub_dir", "", ".", "a\nb", "a\x1bb",
             "/abs", "é" * 300]
    stems = [safe_file_stem(n) for n in names]
    assert stems[0] == "seed_2c"
    assert len(set(stems)) == len(stems)
    assert all(re.fullmatch(r"[A-Za-z0-9_-]{1,80}", s) for s in stems), stems


def test_package_urls_stay_in_the_share_folder(tmp_path):
    for url in ("package://cable_gallop_ros//etc/passwd", "package://cable_gallop_ros/../x",
                "package://cable_gallop_ros/config/../../x"):
        with pytest.raises(PackageFileError):
            resolve_path(url)
    assert resolve_path("package://cable_gallop_ros/config/monitor.yaml").is_file()


def test_control_characters_in_names_are_escaped(cli, tmp_path, model_path):
    fake = "/x\nloss: none\x1b[2J\r"
    bag = wind_bag(tmp_path / "evil.mcap", [T0 + k * 100_000_000 for k in range(50)],
                   topics=(fake + "/wind/speed", fake + "/wind/direction"))
    result = cli("replay", bag, "--model", model_path)
    assert result.returncode == 0, result.stderr
    assert "\x1b" not in result.stdout and "\r" not in result.stdout
    assert "\\x1b[2J" in result.stdout
    assert not any(line.startswith("loss: none") for line in result.stdout.splitlines())
    odd = tmp_path / "odd\x1b[31mname\n.mcap"
    failed = cli("replay", odd, "--model", model_path)
    assert_one_line(failed, "\\x1b[31m")


# ---------------------------------------------------------------------------
# 3. bounded resources


def _lz4_bomb(size: int) -> bytes:
    import lz4.frame

    compressor = lz4.frame.LZ4FrameCompressor()
    parts = [compressor.begin()]
    block = b"\x00" * (16 << 20)
    parts += [compressor.compress(block) for _ in range(size // len(block))]
    parts.append(compressor.flush())
    return b"".join(parts)


def _zstd_bomb(size: int) -> bytes:
    import io

    import zstandard

    out = io.BytesIO()
    with zstandard.ZstdCompressor().stream_writer(out, size=size, closefd=False) as writer:
        block = b"\x00" * (16 << 20)
        for _ in range(size // len(block)):
            writer.write(block)
    return out.getvalue()  # its frame header declares ``size``


@pytest.mark.parametrize("codec", ["lz4", "zstd"])
def test_a_decompression_bomb_costs_its_declared_size(codec):
    """A 512 MiB stream in a chunk declaring 9 kB: refused after 9 kB of output."""
    bomb = _lz4_bomb(512 << 20) if codec == "lz4" else _zstd_bomb(512 << 20)
    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match="inflates past its declared 9000 bytes"):
            _chunk_payload(_Chunk(codec, bomb, 9000, 0))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 8 << 20, peak


def _replace_second_chunk(path: Path, codec: str, payload: bytes) -> None:
    """Put ``payload`` as the second chunk's compressed records, keeping its header (its
    declared uncompressed size); the later records are shifted, the summary left stale
    (read without it: the first chunk defines the channels)."""
    raw = path.read_bytes()
    with open(path, "rb") as stream:
        chunks = [r for r in _file_records(stream, len(raw)) if r[1] == 0x06]
    offset, _, body = chunks[1]
    start, end, size, crc = _CHUNK_HEAD.unpack_from(body, 0)
    head = _CHUNK_HEAD.pack(start, end, size, 0) + struct.pack("<I", len(codec)) + codec.encode()
    new_body = head + struct.pack("<Q", len(payload)) + payload
    record = struct.pack("<BQ", 0x06, len(new_body)) + new_body
    path.write_bytes(raw[:offset] + record + raw[offset + 9 + len(body):])


@pytest.mark.parametrize("codec", ["lz4", "zstd"])
def test_a_bomb_chunk_in_a_bag_is_a_damaged_chunk(tmp_path, codec, model_path):
    bag = wind_bag(tmp_path / "bomb.mcap", [T0 + k * 100_000_000 for k in range(3000)],
                   compression=codec, chunk_size=16384)
    _replace_second_chunk(bag, codec, _lz4_bomb(64 << 20) if codec == "lz4"
                         else _zstd_bomb(64 << 20))
    report = ReadReport()
    count = sum(1 for _ in read_bag(bag, report))
    assert 0 < count < 6000
    assert any("inflates past its declared" in reason for _, reason in report.bad_chunks)
    setup = replay_setup(None, [], str(model_path))
    for engine in ("stream", "vector"):
        summary = replay_bag(bag, setup, ReplayOptions(engine=engine)).to_json()
        assert any("inflates past" in loss for loss in summary["losses"]), summary["losses"]


def test_jobs_are_capped_at_the_bags(monkeypatch, tmp_path, model_path):
    from cable_gallop_ros import archive

    asked = []

    class RefusedError(Exception):
        pass

    def pool(max_workers, **_):
        asked.append(max_workers)
        raise RefusedError

    monkeypatch.setattr(archive, "ProcessPoolExecutor", pool)
    setup = replay_setup(None, [], str(model_path))
    with pytest.raises(RefusedError):
        archive.replay_archive([STORM, STORM, STORM], setup, jobs=100_000)
    many = [STORM] * (archive.MAX_JOBS + 10)
    with pytest.raises(RefusedError):
        archive.replay_archive(many, setup, jobs=100_000)
    assert asked == [3, archive.MAX_JOBS]


def test_a_wind_longer_than_memory_is_refused_before_allocation(tmp_path):
    started = time.monotonic()
    result = run_cli("synth-wind", tmp_path / "w.mcap", "--duration", "1e12")
    assert_one_line(result, "would need about", "PiB", "is available")
    assert time.monotonic() - started < 30
    assert not (tmp_path / "w.mcap").exists()


def test_fifo_and_device_inputs_never_block(cli, fifo, model_path):
    for bag in (fifo, "/dev/zero"):
        started = time.monotonic()
        assert_one_line(cli("replay", bag, "--model", model_path))
        assert time.monotonic() - started < 20


# ---------------------------------------------------------------------------
# 4. time that misbehaves


def _both_engines(bag: Path, setup) -> tuple[dict | str, dict | str]:
    out = []
    for engine in ("stream", "vector"):
        try:
            out.append(replay_bag(bag, setup, ReplayOptions(engine=engine)).to_json())
        except Exception as exc:  # noqa: BLE001 - compared: the same error from both
            out.append(f"{type(exc).__name__}: {exc}")
    return out[0], out[1]


def test_times_at_or_past_2_63_are_skipped_and_counted_alike(tmp_path, model_path):
    times = [T0 + k * 100_000_000 for k in range(300)] + [FAR_FUTURE_NS, 2**64 - 1]
    bag = wind_bag(tmp_path / "far.mcap", times)
    stream, vector = _both_engines(bag, replay_setup(None, [], str(model_path)))
    assert stream == vector
    assert stream["duration"] == pytest.approx(29.9 + 5.0, abs=0.2)  # + the final STALE
    assert any("4 messages with a log time at or past 2**63" in x for x in stream["losses"])
    with pytest.raises(Exception, match="no readable messages"):
        setup = replay_setup(None, [], str(model_path))
        replay_bag(wind_bag(tmp_path / "all.mcap", [2**63 + k for k in range(10)]), setup)


def test_times_going_back_never_shorten_the_bag(tmp_path, model_path):
    forward = [T0 + k * 100_000_000 for k in range(600)]
    bag = wind_bag(tmp_path / "back.mcap", forward + [T0 - 10**10 + k for k in range(50)])
    stream, vector = _both_engines(bag, replay_setup(None, [], str(model_path)))
    assert stream == vector
    assert stream["duration"] >= 59.9
    for stay in stream["stays"].values():
        assert all(v >= 0.0 for v in stay["seconds_in_level"].values())
        assert stay["final_level"] == "STALE"  # the last accepted sample was at 59.9 s
    assert stream["rejected"].get("out_of_order", 0) > 0


_DELTA = st.one_of(st.integers(0, 3 * 10**8), st.integers(-2 * 10**9, 0),
                   st.sampled_from([0, 1, 10**9 * 3600, -(10**12)]))


@settings(max_examples=int(25 * float(os.environ.get("CABLE_GALLOP_PROPERTY_SCALE", "1"))),
          deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                HealthCheck.too_slow])
@given(deltas=st.lists(_DELTA, min_size=1, max_size=120),
       far=st.lists(st.integers(0, 119), max_size=3))
def test_engines_agree_on_any_time_sequence(tmp_path_factory, model_path, deltas, far):
    """Random log-time sequences (forwards, backwards, repeated, an hour's gap, times past
    2**63): the streaming and the vector replay give the same summary or the same error."""
    times, t = [], T0
    for k, delta in enumerate(deltas):
        t = max(t + delta, 0)
        times.append(FAR_FUTURE_NS + k if k in far else t)
    bag = wind_bag(tmp_path_factory.mktemp("times") / "t.mcap", times)
    stream, vector = _both_engines(bag, _SETUP.get(model_path)
                                   or _SETUP.setdefault(model_path, replay_setup(
                                       None, [], str(model_path))))
    assert stream == vector


_SETUP: dict = {}


def _patch_channel_id(path: Path, topic: bytes, new_id: int) -> None:
    """Give the channel record of ``topic`` (in an uncompressed chunk) the id ``new_id``,
    fixing the chunk's CRC: a valid file whose id is defined twice."""
    raw = bytearray(path.read_bytes())
    at = raw.index(struct.pack("<I", len(topic)) + topic)
    struct.pack_into("<H", raw, at - 4, new_id)  # id, schema id, then the topic
    with open(path, "rb") as stream:
        for offset, opcode, body in _file_records(stream, len(raw)):
            if opcode == 0x06 and offset < at < offset + 9 + len(body):
                break
    body_at = offset + 9
    (name_length,) = struct.unpack_from("<I", raw, body_at + _CHUNK_HEAD.size)
    records_at = body_at + _CHUNK_HEAD.size + 4 + name_length + 8
    records_end = offset + 9 + len(body)
    struct.pack_into("<I", raw, body_at + 24, zlib.crc32(raw[records_at:records_end]))
    path.write_bytes(bytes(raw))


def test_a_channel_id_redefined_mid_file_is_a_loss(tmp_path, model_path):
    bag = tmp_path / "redefined.mcap"
    with BagWriter(bag, compression="none", chunk_size=4096) as out:
        speed = out.channel("/wind/speed", "std_msgs/msg/Float64", "sensor")
        direction = out.channel("/wind/direction", "std_msgs/msg/Float64", "sensor")
        for k in range(400):
            t = T0 + k * 100_000_000
            out.write(direction, t, encode_float64(45.0))
            out.write(speed, t, encode_float64(10.0))
            if k == 300:
                other = out.channel("/other/topic", "std_msgs/msg/Float64", "sensor")
                out.write(other, t, encode_float64(1.0))
    _patch_channel_id(bag, b"/other/topic", speed)
    report = ReadReport()
    speeds = sum(1 for m in read_bag(bag, report) if m.topic == "/wind/speed")
    assert speeds == 400  # the id keeps its first topic
    assert any("redefined as /other/topic" in loss for loss in report.losses())
    stream, vector = _both_engines(bag, replay_setup(None, [], str(model_path)))
    assert stream == vector
    assert any("redefined as /other/topic" in loss for loss in stream["losses"])


def test_a_recorded_clock_going_back_is_listed(tmp_path, model_path):
    from cable_gallop_ros.bag.encoding import encode_float64 as f64

    bag = tmp_path / "clock.mcap"
    with BagWriter(bag) as out:
        speed = out.channel("/wind/speed", "std_msgs/msg/Float64", "sensor")
        direction = out.channel("/wind/direction", "std_msgs/msg/Float64", "sensor")
        clock = out.channel("/clock", "rosgraph_msgs/msg/Clock", "sensor")
        for k in range(200):
            t = T0 + k * 100_000_000
            sim = (k if k < 100 else k - 60) * 100_000_000  # 9.9 s, then 4.0 s at k = 100
            out.write(clock, t, b"\x00\x01\x00\x00" + struct.pack("<iI", *divmod(sim, 10**9)))
            out.write(direction, t, f64(45.0))
            out.write(speed, t, f64(10.0))
    stream, vector = _both_engines(bag, replay_setup(None, [], str(model_path)))
    assert stream == vector
    assert any(loss.startswith("/clock jumped back 1 times (the largest by 5.900 s)")
               for loss in stream["losses"]), stream["losses"]


# ---------------------------------------------------------------------------
# 6. archives that lose bags say so (a real scheduler and two workers elsewhere)


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """A Dask scheduler and two workers, started in a folder of their own."""
    pytest.importorskip("distributed")
    elsewhere = tmp_path_factory.mktemp("elsewhere")
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "cwd": elsewhere,
             "start_new_session": True}  # a group each: the workers' children end with them
    processes = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                                   "--host", "127.0.0.1", "--port", str(port),
                                   "--no-dashboard"], **quiet)]
    try:
        processes.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nworkers", "2",
             "--nthreads", "1", "--no-dashboard"], **quiet))
        from distributed import Client

        with Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
        yield address
    finally:
        for process in reversed(processes):  # the groups of the processes started here
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGKILL)
            process.wait(timeout=30)


@pytest.fixture(scope="module")
def small_bags(tmp_path_factory):
    root = tmp_path_factory.mktemp("client")
    (root / "bags").mkdir()
    for k in range(3):
        wind_bag(root / "bags" / f"b{k}.mcap",
                 [T0 + 86_400 * 10**9 * k + j * 200_000_000 for j in range(300)])
    return root


def test_relative_bags_replay_on_workers_elsewhere(dask_cluster, small_bags, model_path):
    names = [f"bags/b{k}.mcap" for k in range(3)]
    local = run_cli("replay", *names, "--model", model_path, "--json", cwd=small_bags)
    remote = run_cli("replay", *names, "--model", model_path, "--json",
                     "--scheduler", dask_cluster, cwd=small_bags)
    assert remote.returncode == 0, remote.stderr
    assert remote.stdout == local.stdout  # every bag read, named as given
    assert '"bag": "bags/b0.mcap"' in remote.stdout


def test_a_bag_missing_on_a_worker_fails_the_command(dask_cluster, small_bags, model_path,
                                                     monkeypatch, capsys):
    """The client sees the bag, the workers do not (as relative paths were before):
    modelled by a path that is listed but absent, past the client's own check."""
    from cable_gallop_ros.cli import bag_commands, main

    present = [small_bags / "bags" / "b0.mcap", small_bags / "bags" / "b1.mcap"]
    gone = small_bags / "bags" / "gone.mcap"
    monkeypatch.setattr(bag_commands, "archive_bags", lambda _: [*present, gone])
    monkeypatch.setattr(bag_commands, "replay_inputs", lambda _: [])
    args = ["replay", str(present[0]), "--model", str(model_path), "--scheduler", dask_cluster]
    assert main(args) == 2
    out, err = capsys.readouterr()
    assert "b0.mcap" in out and "gone.mcap: not replayed (missing on Dask worker tcp://" in out
    assert re.fullmatch(r"cable-gallop: error: 1 of 3 bags could not be read where they "
                        r"were replayed.*bag not found: \S*gone\.mcap \(on Dask worker "
                        r"tcp://[\d.:]+\).*--allow-missing accepts this\)\n", err), err
    assert main([*args, "--allow-missing"]) == 0
    out, err = capsys.readouterr()
    assert "gone.mcap: not replayed (missing on Dask worker" in out and err == ""


# ---------------------------------------------------------------------------
# 7. duplicate keys


def test_a_duplicate_key_in_a_cable_file_is_refused(tmp_path):
    source = (REPO_ROOT / "config" / "cables" / "seed_2c.yaml").read_text()
    source = source.replace("../aero/", str(REPO_ROOT / "config" / "aero") + "/")
    lines = source.splitlines()
    first = next(k for k, line in enumerate(lines) if "chord_length" in line) + 1
    second = first + 1
    lines.insert(first, "  chord_length: 70.0")
    cable = tmp_path / "dup.yaml"
    cable.write_text("\n".join(lines) + "\n")
    with pytest.raises(ConfigError, match=rf"duplicate key 'chord_length' \(lines {first} "
                                          rf"and {second}\)"):
        load_cable(cable)


@pytest.mark.parametrize("kind", ["params", "aero"])
def test_duplicate_keys_in_params_and_aero_files_are_refused(tmp_path, kind, model_path):
    if kind == "params":
        params = tmp_path / "p.yaml"
        params.write_text("gallop_monitor:\n  ros__parameters:\n    window: 1.0\n"
                          "    window: 30.0\n")
        assert_one_line(run_cli("replay", STORM, "--params", params, "--model", model_path),
                        "duplicate key 'window' (lines 3 and 4)")
    else:
        aero = tmp_path / "a.yaml"
        text = (REPO_ROOT / "config" / "aero" / "smooth_cylinder.yaml").read_text()
        aero.write_text(text + "name: again\n")
        with pytest.raises(ConfigError, match="duplicate key 'name'"):
            from cable_gallop_ros.aero_file import load_aero

            load_aero(aero)


def test_merge_keys_are_not_duplicates():
    data = files.load_yaml("base: &b {x: 1}\nd:\n  <<: *b\n  x: 2\n", "m.yaml")
    assert data["d"] == {"x": 2}


# ---------------------------------------------------------------------------
# 5. signals (the in-process part; test_faults.py stops real processes with each)


def test_every_terminating_signal_is_a_stop_request():
    pytest.importorskip("rclpy")
    from cable_gallop_ros.ros_process import STOP_SIGNALS, ros_process

    wanted = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT, signal.SIGUSR1,
              signal.SIGUSR2, signal.SIGALRM, signal.SIGPIPE}
    assert wanted <= set(STOP_SIGNALS)
    with ros_process([]) as stop:
        for number in sorted(wanted):
            assert callable(signal.getsignal(number))
        os.kill(os.getpid(), signal.SIGUSR2)
        deadline = time.monotonic() + 5
        while not stop() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert stop() and stop.signal_name == "SIGUSR2"
