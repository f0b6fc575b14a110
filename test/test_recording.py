"""The recorder shared by the node and the replay, without ROS: a /diagnostics array
whose encoding is still under way, and a window in analysis, keep their place in the
file."""

from __future__ import annotations

from cable_gallop_ros.bag.encoding import encode_diagnostic_array, encode_float64
from cable_gallop_ros.bag.reading import ReadReport, read_bag
from cable_gallop_ros.outputs import DIAGNOSTICS_TOPIC
from cable_gallop_ros.recording import OutputRecorder

SPEED, FLOAT64 = "/wind/speed", "std_msgs/msg/Float64"


def _array(t_ns: int) -> bytes:
    return encode_diagnostic_array(t_ns, [(0, "monitor: s", "stable", "s", [("k", f"{t_ns}")])])


def test_records_made_while_an_array_is_encoded_wait_behind_it(tmp_path):
    """The node reserves an array's place at its stamp and records it when encoded: what
    is recorded in between, and a second array finished first, are written after it, so
    the file is in log-time order (no non-monotonic message) and each array at its stamp
    (where a replay ticks)."""
    recorder = OutputRecorder(tmp_path / "r.mcap", "/m")
    recorder.record_input(SPEED, FLOAT64, encode_float64(1.0), 1)
    first = recorder.reserve_diagnostics(2)
    recorder.record_input(SPEED, FLOAT64, encode_float64(3.0), 3)
    recorder.record_alert('{"changes":[]}', 4)
    second = recorder.reserve_diagnostics(5)
    recorder.record_input(SPEED, FLOAT64, encode_float64(6.0), 6)
    second(_array(5))
    recorder.flush_if_due()
    first(_array(2))
    recorder.record_input(SPEED, FLOAT64, encode_float64(7.0), 7)
    recorder.close()
    report = ReadReport()
    messages = list(read_bag(tmp_path / "r.mcap", report))
    assert [m.log_time for m in messages] == [1, 2, 3, 4, 5, 6, 7]
    assert [m.topic for m in messages] == [SPEED, DIAGNOSTICS_TOPIC, SPEED, "/m/alerts",
                                           DIAGNOSTICS_TOPIC, SPEED, SPEED]
    assert [m.data for m in messages if m.topic == DIAGNOSTICS_TOPIC] == [_array(2), _array(5)]
    assert report.non_monotonic == 0 and report.losses() == []


def test_closing_with_an_array_never_encoded_writes_everything_else(tmp_path):
    """A recording closed while an array is still reserved (the node drains its work
    first; this is the recorder's own guarantee) loses only that array."""
    recorder = OutputRecorder(tmp_path / "r.mcap", "/m")
    recorder.reserve_diagnostics(1)
    recorder.record_input(SPEED, FLOAT64, encode_float64(2.0), 2)
    recorder.record_diagnostics(_array(3), 3)
    recorder.close()
    assert [(m.topic, m.log_time) for m in read_bag(tmp_path / "r.mcap")] == [
        (SPEED, 2), (DIAGNOSTICS_TOPIC, 3)]


def test_an_analysed_window_is_recorded_at_the_sample_that_cut_it(tmp_path):
    """The node reserves a window's place when the sample that completes it arrives and
    fills it when its worker is done: the window's health values, alert and /diagnostics
    array (itself encoded later) go at the cut's log time, what was recorded meanwhile
    after them; a second window that comes back first waits behind the first; a window
    that gives no result leaves nothing."""
    recorder = OutputRecorder(tmp_path / "r.mcap", "/m")
    recorder.record_input(SPEED, FLOAT64, encode_float64(1.0), 1)
    first = recorder.reserve_window(2)
    recorder.record_input(SPEED, FLOAT64, encode_float64(3.0), 3)
    second = recorder.reserve_window(4)
    failed = recorder.reserve_window(5)
    recorder.record_input(SPEED, FLOAT64, encode_float64(6.0), 6)
    with recorder.filling(second):
        recorder.record_health("s", [("tension", 40.0)], 4)
    recorder.close_slot(failed)
    with recorder.filling(first):
        recorder.record_health("s", [("tension", 20.0), ("amplitude_ratio", 0.2)], 2)
        recorder.record_alert('{"changes":[1]}', 2)
        array = recorder.reserve_diagnostics(2)
    recorder.record_input(SPEED, FLOAT64, encode_float64(7.0), 7)
    array(_array(2))
    recorder.close()
    report = ReadReport()
    messages = list(read_bag(tmp_path / "r.mcap", report))
    assert [(m.topic, m.log_time) for m in messages] == [
        (SPEED, 1), ("/m/s/tension", 2), ("/m/s/amplitude_ratio", 2), ("/m/alerts", 2),
        (DIAGNOSTICS_TOPIC, 2), (SPEED, 3), ("/m/s/tension", 4), (SPEED, 6), (SPEED, 7)]
    assert report.non_monotonic == 0 and report.losses() == []


def test_closing_with_a_window_in_analysis_writes_everything_else(tmp_path):
    recorder = OutputRecorder(tmp_path / "r.mcap", "/m")
    recorder.reserve_window(1)
    recorder.record_input(SPEED, FLOAT64, encode_float64(2.0), 2)
    recorder.close()
    assert [(m.topic, m.log_time) for m in read_bag(tmp_path / "r.mcap")] == [(SPEED, 2)]
