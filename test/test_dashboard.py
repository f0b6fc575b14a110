"""The dashboard without a browser: the CDR it reads, its bounded state, the server's
safety rules (loopback by default, token, Host and Origin checks, read-only, at most a few
pushes a second), the command line's refusals, the bag feed, and the Foxglove layout
(every topic it names is one the node publishes)."""

from __future__ import annotations

import asyncio
import json
import math
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cable_gallop_ros.bag.encoding import encode_diagnostic_array, encode_float64_multi_array
from cable_gallop_ros.bag.reading import read_bag
from cable_gallop_ros.dashboard import topics as names
from cable_gallop_ros.dashboard.bag_feed import BagFeed
from cable_gallop_ros.dashboard.cdr import (
    CdrError,
    FleetMessage,
    StatusMessage,
    decode_diagnostics,
    decode_fleet,
)
from cable_gallop_ros.dashboard.state import DashboardState, History, Limits, fleet_time
from cable_gallop_ros.outputs import FLEET_DATA_OFFSET, FLEET_FIELDS, fleet_layout

REPO = Path(__file__).resolve().parents[1]
STORM = REPO / "bags" / "storm.mcap"
LAYOUT = REPO / "config" / "foxglove" / "bridge.json"
WIDTH = len(FLEET_FIELDS)
LEVEL = FLEET_FIELDS.index("level")


def fleet(stays: tuple[str, ...], rows: np.ndarray) -> FleetMessage:
    """A fleet message as the node encodes it, decoded by the dashboard."""
    return decode_fleet(encode_float64_multi_array(fleet_layout(stays), rows))


def rows_of(n: int, margin: float, level: int) -> np.ndarray:
    out = np.full((n, WIDTH), np.nan)
    out[:, FLEET_FIELDS.index("margin")] = margin
    out[:, FLEET_FIELDS.index("utilization")] = 1.0 - margin / 20.0
    out[:, LEVEL] = level
    return out


# ---------------------------------------------------------------------------
# CDR


def test_fleet_and_diagnostics_decode_as_rclpy_serialises_them():
    """The decoders read rclpy's own serialisation (an independent encoder)."""
    pytest.importorskip("rclpy")
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=label, size=size, stride=stride)
                      for label, size, stride in fleet_layout(("a", "b_2"))]
    msg.data = [float(k) for k in range(2 * WIDTH)]
    decoded = decode_fleet(serialize_message(msg))
    assert decoded.labels == tuple(d.label for d in msg.layout.dim)
    assert decoded.data.tolist() == list(msg.data)
    array = DiagnosticArray()
    array.header.stamp.sec, array.header.stamp.nanosec = 1767225600, 5
    array.status = [DiagnosticStatus(level=b"\x02", name="gallop_monitor: a", message="m\u00e9",
                                     hardware_id="a", values=[KeyValue(key="k", value="v")])]
    stamp, statuses = decode_diagnostics(serialize_message(array))
    assert stamp == 1767225600 * 10**9 + 5
    assert statuses == [StatusMessage(2, "gallop_monitor: a", "m\u00e9", "a", (("k", "v"),))]


def test_diagnostics_decode_as_the_package_encodes_them():
    statuses = [(1, "gallop_monitor: s", "approaching", "s", [("level", "WARN"), ("x", "1")]),
                (0, "gallop_monitor: anemometer", "", "anemometer", [])]
    stamp, decoded = decode_diagnostics(encode_diagnostic_array(123_456_789_012, statuses))
    assert stamp == 123_456_789_012
    assert [tuple(s[:4]) + (tuple(s[4]),) for s in statuses] == [tuple(s) for s in decoded]


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=200), st.integers(0, 300))
def test_a_damaged_payload_is_a_cdr_error_never_another_failure(noise, cut):
    good = encode_diagnostic_array(1, [(0, "gallop_monitor: s", "ok", "s", [("k", "v")])])
    for payload in (noise, b"\x00\x01\x00\x00" + noise, good[:cut], good[:cut] + noise):
        for decode in (decode_fleet, decode_diagnostics):
            try:
                decode(payload)
            except CdrError:
                pass


def test_a_huge_declared_length_is_refused_without_allocating():
    payload = b"\x00\x01\x00\x00" + (0xFFFFFFF0).to_bytes(4, "little")
    with pytest.raises(CdrError, match="does not fit"):
        decode_fleet(payload)


# ---------------------------------------------------------------------------
# state


def test_history_keeps_the_last_hour_and_the_worst_of_each_interval():
    h = History(capacity=60, span=3600.0)  # one point a minute
    t = np.arange(0.0, 3 * 3600.0, 0.5)  # three hours at 2 Hz
    margin = 5.0 + np.sin(t / 300.0)
    margin[5000] = -2.0  # a short excursion between two points
    for ti, mi in zip(t, margin):
        h.add(float(ti), float(mi), 1.0 - float(mi) / 20.0)
    first, times, margins, _ = h.since(0)
    assert len(times) == 60 and first == h.total - 60
    assert times[-1] - times[0] <= 3600.0
    assert np.all(np.diff(times) > 0)
    early = History(capacity=60, span=3600.0)
    for ti, mi in zip(t[:5040], margin[:5040]):
        early.add(float(ti), float(mi), 0.0)
    assert float(np.min(early.since(0)[2])) == -2.0  # kept though not on a point
    h.add(10.0, 1.0, 0.5)  # the clock went back: a new history
    assert h.epoch == 1 and h.total == 1


def test_state_memory_is_bounded_whatever_arrives():
    limits = Limits(history_points=6000, alerts=20, text=50, status_values=5)
    state = DashboardState("/bridge", limits)
    stays = tuple(f"s{k}" for k in range(10))
    for k in range(8000):  # 4000 s at 2 Hz: more than the hour kept
        state.on_fleet(int((1e9 + k * 0.5) * 1e9), fleet(stays, rows_of(10, 3.0, k % 5)))
    for k in range(500):
        state.on_alert(json.dumps({"changes": [{"time": k, "name": "s1", "from": "OK",
                                                "to": "WARN", "reason": "x" * 10_000}],
                                   "levels": {"s1": "WARN"}}))
    state.on_diagnostics([StatusMessage(0, f"gallop_monitor: {task}", "m" * 1000, "h",
                                        tuple((f"k{j}", "v") for j in range(100)))
                          for task in [f"other{k}" for k in range(100)] + ["s1"]])
    assert all(h.capacity == 600 for h in state.histories.values())
    assert len(state.alerts) == 20 and all(len(a["reason"]) <= 50 for a in state.alerts)
    assert len(state.node_statuses) <= 16
    assert len(state.rows["s1"].status) <= 50
    message, cursor = state.message()
    assert sum(len(h["t"]) for h in message["history"].values()) == 10 * 600
    again, _ = state.message(cursor)
    # Only the newest point of each stay again (it may still be merged into).
    assert all(len(h["t"]) == 1 for h in again["history"].values())
    json.dumps(message, allow_nan=False)  # nan went out as null


def test_a_fleet_message_with_its_sample_time_is_plotted_at_that_time():
    """The node's fleet message carries its sample time ahead of the table (data_offset):
    the live feed plots it at that time, not at the time it was received."""
    state = DashboardState("/bridge", Limits())
    sample_ns = 1_767_225_600_250_000_000
    sec, nanosec = divmod(sample_ns, 10**9)
    payload = encode_float64_multi_array(
        fleet_layout(("a",)), [sec, nanosec, *rows_of(1, 3.0, 0).ravel()],
        data_offset=FLEET_DATA_OFFSET)
    decoded = decode_fleet(payload)
    assert decoded.leading.tolist() == [sec, nanosec] and decoded.data.size == WIDTH
    state.on_fleet(fleet_time(decoded, 10**18), decoded)  # received much later
    assert fleet_time(fleet(("a",), rows_of(1, 3.0, 0)), 7) == 7  # no time in it
    for sec, nanosec in ((math.nan, 0.0), (math.inf, 0.0), (1.5, 0.0), (1.0, 1e9),
                         (-1.0, 0.0), (1e300, 0.0)):  # not a time: another publisher's
        other = decode_fleet(encode_float64_multi_array(
            fleet_layout(("a",)), [sec, nanosec, *rows_of(1, 3.0, 0).ravel()],
            data_offset=FLEET_DATA_OFFSET))
        assert fleet_time(other, 7) == 7, (sec, nanosec)
    message, _ = state.message()
    assert message["history"]["a"]["t"] == [round(sample_ns / 1e9, 3)]
    assert message["stays"][0]["margin"] == 3.0
    pytest.importorskip("rclpy")
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray

    hostile = Float64MultiArray()
    hostile.layout.data_offset, hostile.data = 5, [1.0]  # an offset past the data
    with pytest.raises(CdrError, match="data_offset"):
        decode_fleet(serialize_message(hostile))


def test_levels_come_from_fleet_alerts_and_diagnostics_and_stale_from_silence():
    now = [100.0]
    state = DashboardState("/bridge", Limits(stale_after=5.0), clock=lambda: now[0])
    message, _ = state.message()
    assert message["stale"] and message["stale_for"] is None
    state.on_fleet(10**18, fleet(("a", "b"), rows_of(2, 2.0, 0)))
    assert [s["level"] for s in state.message()[0]["stays"]] == ["OK", "OK"]
    state.on_alert(json.dumps({"changes": [{"time": 1.0, "name": "b", "from": "OK",
                                            "to": "ERROR", "reason": "<b>r</b>"}],
                               "levels": {"a": "OK", "b": "ERROR"}, "anemometer": "OK"}))
    state.on_diagnostics([StatusMessage(1, "gallop_monitor: a", "approaching", "a",
                                        (("level", "WARN"), ("theta [deg]", "45.50"))),
                          StatusMessage(2, "someone_else: a", "x", "a", (("level", "OK"),))])
    message, _ = state.message()
    assert [(s["name"], s["level"]) for s in message["stays"]] == [("a", "WARN"),
                                                                    ("b", "ERROR")]
    assert message["stays"][0]["theta_deg"] == 45.5
    assert message["alerts"][0]["reason"] == "<b>r</b>"  # data, as it came
    now[0] += 6.0
    message, _ = state.message()
    assert message["stale"]
    assert [s["level"] for s in message["stays"]] == ["STALE", "STALE"]
    assert [s["reported_level"] for s in message["stays"]] == ["WARN", "ERROR"]
    state.on_alert("{not json")
    state.on_alert(json.dumps({"changes": 5}))
    assert state.counts["alerts refused"] == 2


def test_the_latched_alert_received_again_is_not_logged_twice():
    state = DashboardState()
    text = json.dumps({"changes": [{"time": 5.0, "name": "a", "from": "STALE", "to": "OK",
                                    "reason": ""}], "levels": {"a": "OK"}})
    state.on_alert(text)
    state.on_alert(text)
    assert len(state.alerts) == 1


# ---------------------------------------------------------------------------
# server


@pytest.fixture()
def served():
    from cable_gallop_ros.dashboard.server import DashboardServer

    started = []

    def start(token=None, push_rate=4.0, state=None):
        state = state or DashboardState()
        server = DashboardServer(state, "127.0.0.1", 0, token=token, push_rate=push_rate)
        server.start()
        started.append(server)
        return server, state

    yield start
    for server in started:
        server.stop()


def get(url: str, method: str = "GET", headers: dict | None = None):
    request = urllib.request.Request(url, method=method, headers=headers or {})
    try:
        with urllib.request.urlopen(request, timeout=10) as response:
            return response.status, dict(response.headers), response.read()
    except urllib.error.HTTPError as exc:
        return exc.code, dict(exc.headers), exc.read()


def test_the_page_is_static_self_contained_and_read_only(served):
    server, _ = served()
    base = f"http://127.0.0.1:{server.port}"
    status, headers, body = get(base + "/")
    assert status == 200 and b"<table id=\"stays\">" in body
    assert "script-src 'self'" in headers["Content-Security-Policy"]
    assert "default-src 'none'" in headers["Content-Security-Policy"]
    for asset in ("/", "/app.js", "/style.css"):
        text = get(base + asset)[2].decode()
        # works offline: nothing loaded from another origin
        assert "http://" not in text.replace("http://www.w3.org/2000/svg", "")
        assert "https://" not in text
    assert "innerHTML" not in get(base + "/app.js")[2].decode()  # values written as text
    for method in ("POST", "PUT", "DELETE", "PATCH"):
        assert get(base + "/", method)[0] == 405
        assert get(base + "/state.json", method)[0] == 405
    assert get(base + "/admin")[0] == 404
    assert get(base + "/", headers={"Host": "attacker.example"})[0] == 421


def test_a_token_is_required_on_every_endpoint_when_set(served):
    server, _ = served(token="s3cret-token")
    base = f"http://127.0.0.1:{server.port}"
    for path in ("/", "/app.js", "/state.json", "/ws"):
        assert get(base + path)[0] == 401
        assert get(base + path + "?token=wrong")[0] == 401
    assert get(base + "/?token=s3cret-token")[0] == 200
    assert get(base + "/state.json", headers={"Authorization": "Bearer s3cret-token"})[0] == 200
    assert server.url.endswith("/?token=s3cret-token")


def test_a_non_local_bind_needs_a_token():
    from cable_gallop_ros.dashboard.server import BindError, DashboardServer, parse_bind

    assert parse_bind("[::1]:8080") == ("::1", 8080)
    with pytest.raises(BindError, match="--token"):
        DashboardServer(DashboardState(), "0.0.0.0", 0)
    with pytest.raises(BindError, match="HOST:PORT"):
        parse_bind("8080")


def _count_pushes(url: str, seconds: float, origin: str | None = None) -> int | str:
    aiohttp = pytest.importorskip("aiohttp")

    async def run():
        headers = {"Origin": origin} if origin else {}
        async with aiohttp.ClientSession() as session:
            try:
                async with session.ws_connect(url, headers=headers) as ws:
                    count = 0
                    end = time.monotonic() + seconds
                    while (left := end - time.monotonic()) > 0:
                        try:
                            msg = await ws.receive(timeout=left)
                        except asyncio.TimeoutError:
                            break
                        if msg.type != aiohttp.WSMsgType.TEXT:
                            break
                        json.loads(msg.data)
                        count += 1
                    return count
            except aiohttp.WSServerHandshakeError as exc:
                return f"refused {exc.status}"

    return asyncio.run(run())


def test_pushes_are_at_most_a_few_a_second_whatever_the_feed_rate(served):
    server, state = served(push_rate=4.0)
    stop = threading.Event()
    fed = [0]

    def feed() -> None:  # a fleet message every millisecond
        while not stop.is_set():
            state.on_fleet(int(1e18) + fed[0] * 10**9, fleet(("a",), rows_of(1, 3.0, 0)))
            fed[0] += 1
            time.sleep(0.001)

    worker = threading.Thread(target=feed, daemon=True)
    worker.start()
    try:
        pushes = _count_pushes(f"ws://127.0.0.1:{server.port}/ws", 3.0)
    finally:
        stop.set()
        worker.join()
    assert fed[0] > 300
    assert 2 <= pushes <= 4.0 * 3.0 + 2  # the first message, then one a period at most


def test_a_websocket_from_another_sites_page_is_refused(served):
    server, _ = served()
    url = f"ws://127.0.0.1:{server.port}/ws"
    assert _count_pushes(url, 0.5, origin="http://attacker.example") == "refused 403"
    assert _count_pushes(url, 0.5, origin=f"http://127.0.0.1:{server.port}") >= 1


# ---------------------------------------------------------------------------
# command line


def run_cli(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cable_gallop_ros.cli", *args],
                          capture_output=True, text=True, timeout=timeout, check=False)


def cli_main(*args: str) -> int:
    """The command line in this process (its imports are paid once per test session)."""
    from cable_gallop_ros.cli import main

    return main(list(args))


def test_a_non_local_bind_without_a_token_is_refused_with_status_2(capsys):
    result = run_cli("dashboard", "--bind", "0.0.0.0:8080", "--bag", str(STORM))
    assert result.returncode == 2
    assert result.stderr.startswith("cable-gallop: error: binding to 0.0.0.0")
    assert "--token" in result.stderr
    assert cli_main("dashboard", "--bind", "nonsense") == 2
    assert cli_main("demo", "--dashboard", "--bind", "0.0.0.0:8080") == 2
    assert cli_main("demo", "--token", "t") == 2  # --token without --dashboard
    errors = capsys.readouterr().err.splitlines()
    assert [line.split(":")[:2] for line in errors] == [["cable-gallop", " error"]] * 3
    assert "binding to 0.0.0.0" in errors[1] and "--dashboard" in errors[2]


def test_the_bag_dashboard_serves_the_storm_and_stops(capsys):
    assert cli_main("dashboard", "--bag", str(STORM), "--rate", "1000", "--bind",
                    "127.0.0.1:0", "--duration", "3", "--json") == 0
    out, err = capsys.readouterr()
    assert "dashboard: http://127.0.0.1:" in err
    summary = json.loads(out)
    assert summary["messages"]["fleet"] > 1000  # the whole bag (2 Hz over 600 s)


# ---------------------------------------------------------------------------
# bag feed


def test_the_storm_bag_plays_to_error_and_loops_forward_in_time():
    state = DashboardState()
    feed = BagFeed(STORM, state, rate=1e6, loop=True)
    try:
        assert feed.replayed and feed.namespace == ""
        passes = []
        feed.run(lambda: passes.append(feed.passes) or feed.passes >= 2)
        ends = state.sample_time
        assert state.rows["seed_2c"].level in ("ERROR", "STALE")
        assert any(a["to"] == "ERROR" for a in state.alerts)
        history = state.histories["seed_2c"]
        first, t, margin, _ = history.since(0)
        assert history.epoch == 0  # the second pass went on forward
        assert ends - t[0] <= 3600.0 and np.all(np.diff(t) > 0)
        assert float(np.nanmin(margin)) < 0.0
    finally:
        feed.close()


# ---------------------------------------------------------------------------
# Foxglove layout


def test_the_foxglove_layout_is_the_generated_one_and_names_only_node_topics(tmp_path):
    pytest.importorskip("foxglove")
    from cable_gallop_ros.dashboard.foxglove_layout import _modes, layout_text, layout_topics
    from cable_gallop_ros.replay.engines import replay_bag
    from cable_gallop_ros.replay.setup import ReplayOptions, replay_setup

    assert LAYOUT.read_text(encoding="utf-8") == layout_text("/bridge")
    layout = json.loads(LAYOUT.read_text(encoding="utf-8"))
    named = layout_topics(layout)
    stays, modes = _modes(None)
    published = names.node_topics("/bridge", stays, modes)
    assert named and sorted(named - set(published)) == []
    # What a node really writes (the replay records the node's topics): every topic of
    # the layout but the health ones (those need an accelerometer) is in a recording.
    setup = replay_setup()
    output = tmp_path / "storm_out.mcap"
    replay_bag(STORM, setup, ReplayOptions(mcap_path=str(output), engine="stream"))
    recorded = {m.topic for m in read_bag(output)}
    wind_health = {t for t in named if names.health_suffix(t.split("/", 3)[-1])}
    assert {t.removeprefix("/bridge") if t.startswith("/bridge/") else t
            for t in named - wind_health} <= recorded
    # The layout's plots and tables: a tab per stay and one for its vibration.
    titles = [tab["title"] for tab in layout["content"]["tabs"]]
    assert titles == ["Bridge", "seed_2c", "seed_2c vibration"]


def test_write_foxglove_layout_writes_the_shipped_file(tmp_path):
    pytest.importorskip("foxglove")
    out = tmp_path / "bridge.json"
    assert cli_main("dashboard", "--write-foxglove-layout", str(out)) == 0
    assert out.read_text(encoding="utf-8") == LAYOUT.read_text(encoding="utf-8")
