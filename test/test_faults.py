"""Fault injection: what a full disk, a read-only, missing or vanished recording target,
a signal at any moment and a clock that never comes do to the node and to the ROS
commands (record, play, wind).

The contract: monitoring goes on whatever happens to the recording, and says so on
/diagnostics and the log; SIGINT and SIGTERM end every process with status 0 and a
complete file; SIGKILL loses at most the flush interval of a recording, which
`cable-gallop recover` reads back; without /clock under use_sim_time the node says why
it judges nothing. Full-disk and read-only cases mount a small tmpfs, which needs
root (CI runs as root); elsewhere they are skipped with the reason.

Every wait is bounded. The signal moments are random but seeded (printed with -s).
"""

from __future__ import annotations

import contextlib
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import ros_helpers as rh

from cable_gallop_ros.bag.reading import ReadReport, read_bag, summary_topics

pytest.importorskip("rclpy")

STAY = "seed_2c"
SPEED, DIRECTION = 12.0, 45.0
FLUSH = 0.2  # s, record_flush_interval of the recording nodes
SEED = int(os.environ.get("FAULTS_SEED", "20261214"))


@pytest.fixture(scope="module")
def ros_env():
    with rh.private_graph(47) as env:
        yield env


class Monitor:
    """A gallop_monitor process in its own namespace, with its /diagnostics log."""

    def __init__(self, env, tmp: Path, label: str, model_path: Path, probe: rh.Probe,
                 extra: tuple[str, ...] = (), **params) -> None:
        self.namespace = f"/faults{os.getpid()}_{label}"
        self.hardware_id = f"anemometer_{label}"
        params.setdefault("diagnostics_period", 0.2)
        params_file = rh.write_params(tmp / f"{label}.yaml", hardware_id=self.hardware_id,
                                      **params)
        command = rh.node_command(params_file, self.namespace, {STAY: model_path}, extra)
        self.diag = rh.DiagnosticsLog(probe, self.hardware_id)
        self.margins = rh.record_floats(probe, f"{self.namespace}/{STAY}/margin")
        self.process = rh.NodeProcess(command, env, tmp, label)
        self.probe = probe

    def status(self, which: str):
        return self.diag.latest(f"gallop_monitor: {which}")

    def values(self, which: str) -> dict[str, str]:
        return self.diag.values(f"gallop_monitor: {which}")

    def feed_until(self, condition, timeout: float = 15.0, period: float = 0.02) -> bool:
        wind = getattr(self, "_wind", None) or rh.Wind(self.probe, self.namespace)
        self._wind = wind
        return wind.feed_until(SPEED, DIRECTION, condition, timeout=timeout, period=period)

    def stop(self, sig=signal.SIGTERM) -> tuple[int, float]:
        return self.process.stop(sig)


def assert_clean_exit(returncode: int, seconds: float, output: str) -> None:
    assert returncode == 0, output
    assert seconds < 5.0, f"took {seconds} s to stop\n{output}"
    assert "Traceback" not in output, output


@contextlib.contextmanager
def tmpfs(path: Path, size: str, read_only: bool = False):
    """A tmpfs of ``size`` mounted at ``path`` (skips the test where mounting is not
    allowed: it needs root)."""
    path.mkdir(parents=True, exist_ok=True)
    options = f"size={size}" + (",ro" if read_only else "")
    result = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)],
                            capture_output=True, text=True, check=False)
    if result.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here (needs root): {result.stderr.strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], check=False)


# ---------------------------------------------------------------------------
# recording targets


def test_a_full_disk_stops_the_recording_not_the_monitoring(ros_env, model_path, tmp_path,
                                                           probe):
    with tmpfs(tmp_path / "small", "256k") as disk:
        filler = disk / "filler"
        with contextlib.suppress(OSError), open(filler, "wb") as handle:
            handle.write(os.urandom(200 * 1024))  # leaves about 56 kB: full in seconds
        record = disk / "storm.mcap"
        node = Monitor(ros_env, tmp_path, "fulldisk", model_path, probe,
                       record_path=str(record), record_flush_interval=FLUSH, window=0.0)
        try:
            rh.wait_until_up(probe, node.process, node.namespace)
            failed = node.feed_until(lambda: node.status("recorder") is not None
                                     and node.status("recorder").level == b"\x02",
                                     timeout=60.0, period=0.002)
            assert failed, node.process.output()
            recorder = node.status("recorder")
            assert "No space left on device" in recorder.message, recorder.message
            assert "monitoring goes on" in recorder.message
            before = len(node.margins)
            assert node.feed_until(lambda: len(node.margins) >= before + 20), \
                node.process.output()
        finally:
            returncode, seconds = node.stop()
        output = node.process.output()
        assert_clean_exit(returncode, seconds, output)
        assert output.count("No space left on device") == 1, output  # said once, not per sample
        # What reached the disk is readable: recover gives a complete file elsewhere.
        recovered = tmp_path / "recovered.mcap"
        result = subprocess.run([sys.executable, "-m", "cable_gallop_ros.cli", "recover",
                                 str(record), "-o", str(recovered)], capture_output=True,
                                text=True, timeout=60, check=False)
        assert result.returncode == 0, result.stderr
        assert "/diagnostics" in summary_topics(recovered)


@pytest.mark.parametrize("target", ["missing folder", "read-only mount", "file in the way",
                                    "name too long"])
def test_an_unwritable_target_leaves_monitoring_running(ros_env, model_path, tmp_path, probe,
                                                        target):
    with contextlib.ExitStack() as stack:
        if target == "missing folder":
            record = tmp_path / "no" / "such" / "folder" / "r.mcap"
        elif target == "read-only mount":
            record = stack.enter_context(tmpfs(tmp_path / "ro", "64k", read_only=True)) / "r.mcap"
        elif target == "file in the way":
            (tmp_path / "plain").write_text("not a folder\n", encoding="utf-8")
            record = tmp_path / "plain" / "r.mcap"
        else:  # a component longer than the file system's 255 bytes (ENAMETOOLONG)
            record = tmp_path / ("r" * 300 + ".mcap")
        node = Monitor(ros_env, tmp_path, target.replace(" ", "_").replace("-", "_"),
                       model_path, probe, record_path=str(record))
        try:
            rh.wait_until_up(probe, node.process, node.namespace)
            assert node.feed_until(lambda: len(node.margins) >= 5
                                   and node.status("recorder") is not None), \
                node.process.output()
            recorder = node.status("recorder")
            assert recorder.level == b"\x02"
            assert "monitoring goes on" in recorder.message
            assert (str(record) in recorder.message if target != "name too long"
                    else "File name too long" in recorder.message), recorder.message
        finally:
            returncode, seconds = node.stop()
        assert_clean_exit(returncode, seconds, node.process.output())
        assert "not recording" in node.process.output()


def test_a_recording_deleted_while_running_is_reported(ros_env, model_path, tmp_path, probe):
    record = tmp_path / "r.mcap"
    node = Monitor(ros_env, tmp_path, "vanish", model_path, probe, record_path=str(record),
                   record_flush_interval=FLUSH)
    try:
        rh.wait_until_up(probe, node.process, node.namespace)
        assert node.feed_until(lambda: len(node.margins) >= 5 and node.values("recorder"))
        assert node.status("recorder").level == b"\x00"
        record.unlink()
        assert node.feed_until(lambda: node.status("recorder").level == b"\x02"), \
            node.process.output()
        assert "deleted or moved away" in node.status("recorder").message
        before = len(node.margins)
        assert node.feed_until(lambda: len(node.margins) >= before + 5)
    finally:
        returncode, seconds = node.stop()
    assert_clean_exit(returncode, seconds, node.process.output())
    assert not record.exists()  # nothing recreated behind the user's back


def test_an_existing_recording_is_never_replaced(ros_env, model_path, tmp_path, probe):
    record = tmp_path / "r.mcap"
    earlier = b"an earlier run's recording\n"
    record.write_bytes(earlier)
    node = Monitor(ros_env, tmp_path, "keep", model_path, probe, record_path=str(record))
    try:
        rh.wait_until_up(probe, node.process, node.namespace)
        assert node.feed_until(lambda: len(node.margins) >= 5 and node.values("recorder"))
        assert node.values("recorder")["record path"] == str(tmp_path / "r.1.mcap")
    finally:
        returncode, seconds = node.stop()
    assert_clean_exit(returncode, seconds, node.process.output())
    assert record.read_bytes() == earlier
    report = ReadReport()
    assert sum(1 for m in read_bag(tmp_path / "r.1.mcap", report)
               if m.topic.endswith("/wind/speed")) >= 5
    assert report.losses() == []


# ---------------------------------------------------------------------------
# signals


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "cable_gallop_ros.cli", *args]


def _start_kind(kind: str, env, tmp: Path, model_path: Path, probe) -> tuple:
    """The process under test and, for record, a wind source to record."""
    helpers: list[rh.NodeProcess] = []
    if kind == "node":
        node = Monitor(env, tmp, "sig", model_path, probe, record_path=str(tmp / "node.mcap"),
                       record_flush_interval=FLUSH)
        return node.process, tmp / "node.mcap", helpers, node
    if kind == "wind":
        return rh.NodeProcess(_cli("wind", "--duration", "60", "--rate", "50"), env, tmp,
                              "wind"), None, helpers, None
    if kind == "play":
        bag = Path(__file__).resolve().parents[1] / "bags" / "storm.mcap"
        return rh.NodeProcess(_cli("play", str(bag)), env, tmp, "play"), None, helpers, None
    namespace = f"/sig{os.getpid()}"
    helpers.append(rh.NodeProcess(_cli("wind", "--duration", "60", "--rate", "50",
                                       "--speed-topic", f"{namespace}/speed",
                                       "--direction-topic", f"{namespace}/direction"),
                                  env, tmp, "source"))
    out = tmp / "record.mcap"
    return rh.NodeProcess(_cli("record", str(out), "--topics", f"{namespace}/speed",
                               f"{namespace}/direction", "--flush-interval", str(FLUSH)),
                          env, tmp, "record"), out, helpers, None


def _wait_running(kind: str, process: rh.NodeProcess, node, probe) -> None:
    if node is not None:
        rh.wait_until_up(probe, process, node.namespace)
        return
    started = {"wind": "publishing", "play": "playing", "record": "# recording"}[kind]
    deadline = time.monotonic() + 15.0
    while started not in process.stderr() and time.monotonic() < deadline:
        assert process.returncode is None, process.output()
        time.sleep(0.05)
    assert started in process.stderr(), process.output()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("kind", ["node", "record", "play", "wind"])
def test_a_stop_signal_at_a_random_moment_ends_cleanly(ros_env, model_path, tmp_path, probe,
                                                       kind, sig):
    _stop_at_a_random_moment(ros_env, model_path, tmp_path, probe, kind, sig)


# Every other signal whose default action ends a process, each once over the commands that
# write or publish a bag (issue 22): before, each ended them with the bag left open.
OTHER_STOPS = [("node", signal.SIGHUP), ("record", signal.SIGQUIT), ("play", signal.SIGUSR1),
               ("node", signal.SIGUSR2), ("record", signal.SIGALRM), ("play", signal.SIGPIPE)]


@pytest.mark.parametrize(("kind", "sig"), OTHER_STOPS,
                         ids=[f"{k}-{s.name}" for k, s in OTHER_STOPS])
def test_every_terminating_signal_closes_the_bag(ros_env, model_path, tmp_path, probe, kind,
                                                 sig):
    _stop_at_a_random_moment(ros_env, model_path, tmp_path, probe, kind, sig)


def _stop_at_a_random_moment(ros_env, model_path, tmp_path, probe, kind, sig) -> None:
    moment = random.Random(f"{SEED}-{kind}-{sig.name}").uniform(0.0, 2.0)
    print(f"{kind} {sig.name} after {moment:.2f} s")
    process, output_file, helpers, node = _start_kind(kind, ros_env, tmp_path, model_path,
                                                      probe)
    try:
        _wait_running(kind, process, node, probe)
        if node is not None:
            assert node.feed_until(lambda: len(node.margins) >= 1)
            deadline = time.monotonic() + moment
            node.feed_until(lambda: time.monotonic() >= deadline)
        else:
            time.sleep(moment)
    finally:
        returncode, seconds = process.stop(sig)
        for helper in helpers:
            helper.stop(signal.SIGINT)
    assert_clean_exit(returncode, seconds, process.output())
    assert "Exception" not in process.output() and "RCLError" not in process.output()
    if output_file is not None:  # a complete file: read without recovery, nothing lost
        report = ReadReport()
        count = sum(1 for _ in read_bag(output_file, report))
        assert count > 0 and report.losses() == [], report.losses()


def test_play_of_absurd_log_times_stops_on_a_signal(ros_env, tmp_path):
    from cable_gallop_ros.bag.encoding import encode_float64
    from cable_gallop_ros.bag.writing import BagWriter

    bag = tmp_path / "absurd.mcap"
    writer = BagWriter(bag)
    channel = writer.channel("/absurd/speed", "std_msgs/msg/Float64")
    for t_ns in (0, 1, 2**63 - 10):
        writer.write(channel, t_ns, encode_float64(5.0))
    writer.close()
    for sig in (signal.SIGINT, signal.SIGTERM):
        player = rh.NodeProcess(_cli("play", str(bag)), ros_env, tmp_path, f"absurd_{sig}")
        deadline = time.monotonic() + 15.0
        while "next message" not in player.stderr() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert "next message (/absurd/speed) in 9.22e+09 s" in player.stderr(), player.output()
        returncode, seconds = player.stop(sig)
        assert_clean_exit(returncode, seconds, player.output())
        assert f"stopped by {sig.name}" in player.stderr()


def test_kill_9_loses_at_most_the_flush_interval(ros_env, model_path, tmp_path, probe):
    """SIGKILL at random moments of a recording node: the recovered file ends within the
    flush interval (plus one feed period and scheduling) of the kill."""
    rng = random.Random(f"{SEED}-kill")
    lost = []
    for run in range(3):
        record = tmp_path / f"killed{run}.mcap"
        node = Monitor(ros_env, tmp_path, f"kill{run}", model_path, probe,
                       record_path=str(record), record_flush_interval=FLUSH)
        try:
            rh.wait_until_up(probe, node.process, node.namespace)
            assert node.feed_until(lambda n=node: len(n.margins) >= 5)
            deadline = time.monotonic() + rng.uniform(0.5, 2.0)
            node.feed_until(lambda d=deadline: time.monotonic() >= d)
            killed_ns = time.time_ns()
        finally:
            node.process.stop(signal.SIGKILL)
        recovered = tmp_path / f"recovered{run}.mcap"
        result = subprocess.run(_cli("recover", str(record), "-o", str(recovered)),
                                capture_output=True, text=True, timeout=60, check=False)
        assert result.returncode == 0, result.stderr
        last = max(m.log_time for m in read_bag(recovered, ReadReport())
                   if m.topic.endswith("/wind/speed"))
        lost.append((killed_ns - last) / 1e9)
    print(f"seconds lost on kill -9 (flush interval {FLUSH} s): {lost}")
    assert max(lost) < FLUSH + 0.3, lost


# ---------------------------------------------------------------------------
# the clock


def test_a_clock_that_never_comes_is_said_not_silent(ros_env, model_path, tmp_path, probe):
    node = Monitor(ros_env, tmp_path, "noclock", model_path, probe, stale_timeout=1.0,
                   extra=("-p", "use_sim_time:=true"))
    try:
        assert node.feed_until(lambda: node.status("clock") is not None
                               and node.status("clock").level == b"\x01"
                               and int(node.values("clock")["rejected no_clock"]) > 0), \
            node.process.output()
        assert "/clock has not advanced" in node.status("clock").message
        assert node.values("input transport") != {}
        assert node.margins == []  # nothing judged without a time
    finally:
        returncode, seconds = node.stop()
    assert_clean_exit(returncode, seconds, node.process.output())


def test_a_clock_that_jumps_back_is_flagged(ros_env, model_path, tmp_path, probe):
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock

    clock = probe.node.create_publisher(Clock, "/clock", 10)
    sim = [100.0]

    def tick() -> None:
        sim[0] += 0.05
        sec = int(sim[0])
        clock.publish(Clock(clock=Time(sec=sec, nanosec=int((sim[0] - sec) * 1e9))))

    node = Monitor(ros_env, tmp_path, "clockback", model_path, probe, stale_timeout=2.0,
                   extra=("-p", "use_sim_time:=true"))
    try:
        rh.wait_until_up(probe, node.process, node.namespace)
        assert node.feed_until(lambda: tick() or (len(node.margins) >= 3 and node.values(
            "clock").get("clock jumps back") == "0")), node.process.output()
        sim[0] = 50.0  # a clock source restarted
        assert node.feed_until(lambda: tick() or (
            node.values("clock").get("clock jumps back", "0") != "0"
            and node.status("clock").level == b"\x01")), node.process.output()
        assert "jumped back by 5" in node.status("clock").message
        assert node.values("clock")["clock jumps back"] == "1"
        assert "the clock jumped back by 5" in node.process.output()
    finally:
        returncode, seconds = node.stop()
        probe.node.destroy_publisher(clock)
    assert_clean_exit(returncode, seconds, node.process.output())


def test_play_of_a_name_too_long_is_one_line(ros_env, tmp_path):
    for bag in (tmp_path / ("p" * 300 + ".mcap"), "/".join(["q" * 200] * 500)):
        result = subprocess.run(_cli("play", str(bag)), env=ros_env, capture_output=True,
                                text=True, timeout=60, check=False)
        assert result.returncode == 2, result.stderr
        assert result.stderr.startswith("cable-gallop: error: ") and \
            result.stderr.count("\n") == 1, result.stderr


def test_use_sim_time_at_run_time_needs_a_clock_publisher(ros_env, model_path, tmp_path,
                                                         probe):
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock

    node = Monitor(ros_env, tmp_path, "simtime", model_path, probe)

    def set_sim_time(value: bool):
        request = SetParameters.Request(
            parameters=[Parameter("use_sim_time", value=value).to_parameter_msg()])
        return probe.call(SetParameters, f"{node.namespace}/gallop_monitor/set_parameters",
                          request).results[0]

    try:
        rh.wait_until_up(probe, node.process, node.namespace)
        refused = set_sim_time(True)
        assert not refused.successful
        assert "nothing publishes /clock" in refused.reason
        assert node.feed_until(lambda: len(node.margins) >= 3)  # still on system time
        clock = probe.node.create_publisher(Clock, "/clock", 10)
        # Nothing subscribes to /clock yet: accepted once the node has discovered it.
        assert probe.spin_until(lambda: set_sim_time(True).successful, timeout=10.0)
        assert set_sim_time(False).successful
        probe.node.destroy_publisher(clock)
    finally:
        returncode, seconds = node.stop()
    assert_clean_exit(returncode, seconds, node.process.output())


# ---------------------------------------------------------------------------
# transport: every way a sample is lost is counted


def test_a_publisher_of_another_type_is_counted_and_said(ros_env, model_path, tmp_path, probe):
    from std_msgs.msg import Float32

    node = Monitor(ros_env, tmp_path, "wrongtype", model_path, probe)
    try:
        rh.wait_until_up(probe, node.process, node.namespace)
        wind = rh.Wind(probe, node.namespace, Float32)  # the node expects Float64
        assert wind.feed_until(SPEED, DIRECTION, lambda: int(
            node.values("input transport").get("publishers of another type", "0")) > 0), \
            node.process.output()
        assert node.status("input transport").level == b"\x01"
        assert "incompatible" in node.status("input transport").message
    finally:
        returncode, seconds = node.stop()
    assert_clean_exit(returncode, seconds, node.process.output())
    assert "publishes std_msgs/msg/Float32" in node.process.output()
    assert "another message type than input_type std_msgs/msg/Float64" in node.process.output()


def test_a_burst_loses_no_sample_silently(ros_env, model_path, tmp_path, probe):
    """Thousands of pairs at once overflow the input queue; every sample published is
    received or counted as lost, and every sample received is accepted or rejected with
    a reason: none disappears."""
    node = Monitor(ros_env, tmp_path, "burst", model_path, probe, input_queue_depth=10,
                   max_input_rate=10000.0, window=0.0)
    pairs = 0
    try:
        rh.wait_until_up(probe, node.process, node.namespace)
        wind = rh.Wind(probe, node.namespace)
        # Until the node has one message of each topic: losses before a publisher's first
        # received message are not gaps (the node cannot tell them from messages sent
        # before it subscribed).
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and not (
                node.values("input transport")
                and int(node.values("input transport")["received speed messages"]) > 0
                and int(node.values("input transport")["received direction messages"]) > 0):
            wind.send(SPEED, DIRECTION)
            pairs += 1
            probe.spin_for(0.05)
        # The baseline: what the node has seen of the warm-up (a sample sent before the
        # first one it received is neither received nor a gap).
        probe.spin_for(1.0)
        before = node.values("input transport")
        seen_before = (int(before["received speed messages"])
                       + int(before["received direction messages"])
                       + int(before["lost (sequence gaps)"]))
        assert 2 * pairs - seen_before <= 2 * 4, (pairs, before)  # a few, in discovery
        sent_before = pairs
        for i in range(3000):  # back to back: far faster than the node takes them
            wind.send(SPEED + 1e-3 * (i % 7), DIRECTION)
            pairs += 1
        for _ in range(20):  # then slowly, so a loss at the end of the burst shows as a gap
            wind.send(SPEED, DIRECTION)
            pairs += 1
            probe.spin_for(0.02)

        def accounted() -> bool:
            transport = node.values("input transport")
            if not transport:
                return False
            received = (int(transport["received speed messages"]),
                        int(transport["received direction messages"]))
            seen = sum(received) + int(transport["lost (sequence gaps)"])
            return seen - seen_before == 2 * (pairs - sent_before)

        done = probe.spin_until(accounted, timeout=10.0)
        for _ in range(5):
            if done:
                break
            # The last message sent may itself be lost (best effort under load): nothing
            # after it shows the gap. A few more slow pairs make such a loss a gap.
            for _ in range(5):
                wind.send(SPEED, DIRECTION)
                pairs += 1
                probe.spin_for(0.02)
            done = probe.spin_until(accounted, timeout=5.0)
        assert done, (pairs, node.values("input transport"))
        transport = node.values("input transport")
        print(f"burst of {pairs} pairs: {transport}")
        assert int(transport["lost (sequence gaps)"]) > 0  # the queue did overflow
        assert node.status("input transport").level == b"\x01"  # losses are recent: WARN
        received = (int(transport["received speed messages"])
                    + int(transport["received direction messages"]))

        def handled() -> int:
            # An unpaired speed is an accepted sample whose pair is rejected: counted once.
            a = node.values("anemometer")
            return (int(a["accepted speed samples"]) + int(a["accepted direction samples"])
                    + int(a["rejected total"]) - int(a.get("rejected unpaired", 0)))

        assert probe.spin_until(lambda: handled() == received, timeout=5.0), (
            node.values("anemometer"), transport)
    finally:
        returncode, seconds = node.stop()
    assert_clean_exit(returncode, seconds, node.process.output())


def test_at_1000_hz_each_speed_is_paired_with_its_own_direction(ros_env, model_path, tmp_path,
                                                                probe):
    """Pairs sent at 1000 Hz, directions alternating between two values and each speed
    naming its pair: every fleet message (window 0: one pair) shows the direction sent
    with its speed. Taking the backlog topic by topic paired 77 of 1999 speeds with the
    neighbouring direction; the node now takes it in receive order. A lost direction may
    pair its speed with the one before, so mismatches are bounded by the directions lost
    (and a few the middleware delivers out of order)."""
    from std_msgs.msg import Float64MultiArray

    from cable_gallop_ros.outputs import FLEET_DATA_OFFSET, FLEET_FIELDS, FLEET_TOPIC

    node = Monitor(ros_env, tmp_path, "pairing", model_path, probe, window=0.0,
                   output_rate=0.0, max_input_rate=10000.0, input_queue_depth=1000)
    fleet = probe.record(Float64MultiArray, f"{node.namespace}/{FLEET_TOPIC}", qos=5000)
    column = {name: k for k, name in enumerate(FLEET_FIELDS)}
    directions = (45.0, 60.0)
    count = 2000
    try:
        rh.wait_until_up(probe, node.process, node.namespace)
        wind = rh.Wind(probe, node.namespace)
        start = time.monotonic()
        for k in range(count):
            while time.monotonic() < start + k * 1e-3:  # 1000 Hz
                pass
            wind.send(SPEED + 1e-6 * k, directions[k % 2])
        probe.spin_until(lambda: len(fleet) >= count, timeout=10.0)
        probe.spin_for(1.0)
        transport = node.values("input transport")
    finally:
        returncode, seconds = node.stop()
    assert_clean_exit(returncode, seconds, node.process.output())
    beta_by_parity: dict[int, set[float]] = {0: set(), 1: set()}
    pairs = []
    for msg in fleet:
        row = msg.data[FLEET_DATA_OFFSET:FLEET_DATA_OFFSET + len(FLEET_FIELDS)]
        speed = row[column["critical_speed"]] - row[column["margin"]]
        k = round((speed - SPEED) / 1e-6)
        if 0 <= k < count:
            pairs.append((k, round(row[column["beta"]], 9)))
    assert len(pairs) > count // 2, (len(fleet), transport)
    for k, beta in pairs:
        beta_by_parity[k % 2].add(beta)
    # The beta that most pairs of each parity show is that direction's; the others are
    # speeds paired with the other direction.
    expected = {parity: max(betas, key=lambda b: sum(1 for k, x in pairs
                                                      if k % 2 == parity and x == b))
                for parity, betas in beta_by_parity.items()}
    assert expected[0] != expected[1]
    mismatched = sum(1 for k, beta in pairs if beta != expected[k % 2])
    # Besides lost directions, the middleware may deliver a speed before the direction
    # published just ahead of it (the topics have separate readers): seen for 1 of 2000
    # pairs under load. Topic by topic it was 431 and 796 of 2000.
    lost_directions = count - int(transport["received direction messages"])
    assert mismatched <= lost_directions + count // 200, (mismatched, len(pairs), transport)
