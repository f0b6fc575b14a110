"""The gallop_monitor node as a separate process on a private ROS domain: its topics agree
with `cable-gallop margin`, levels and alerts follow the wind, bad input and bad parameters
are refused without stopping it, bad start-up files give one error line, and it shuts down
cleanly. The test process plays `ros2 topic echo` / `ros2 topic pub` / `ros2 param set`.
"""

import json
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
import ros_helpers as rh

from cable_gallop_ros import model_file
from cable_gallop_ros.margin import MarginEvaluator
from cable_gallop_ros.monitor import Level
from cable_gallop_ros.outputs import FLEET_DATA_OFFSET, FLEET_TOPIC
from cable_gallop_ros.pairing import REJECT_REASONS

pytest.importorskip("rclpy")

SPEED = 12.0  # m/s, the margin comparisons
DIRECTION = 45.0  # deg from; seed_2c chord bearing 90 deg -> theta 45 deg (a table node)
LEVEL_DIRECTION = 45.5  # deg, the level sequence
STAY = "seed_2c"
STAY_STATUS = f"gallop_monitor: {STAY}"
ANEMOMETER_STATUS = "gallop_monitor: anemometer"
FLOAT_TOPICS = ("margin", "utilization", "critical_speed", "alpha", "beta", "damping_ratio")
TOL = 1e-9
OK, WARN, ERROR, STALE = b"\x00", b"\x01", b"\x02", b"\x03"


# ---------------------------------------------------------------------------
# fixtures


@pytest.fixture(scope="module")
def ros_env():
    """rclpy in this process on a private domain; the environment for node processes."""
    with rh.private_graph(0) as env:
        yield env


@pytest.fixture(scope="module")
def cli_margin(model_path) -> dict:
    """`cable-gallop margin MODEL --speed 12 --direction 45 --json`."""
    result = subprocess.run(
        [sys.executable, "-m", "cable_gallop_ros.cli", "margin", str(model_path),
         "--speed", str(SPEED), "--direction", str(DIRECTION), "--json"],
        capture_output=True, text=True, timeout=60, check=False,
    )
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out["assessed"] is True and out["theta_deg"] == pytest.approx(45.0)
    return out


def expected_from_cli(cli: dict) -> dict[str, float]:
    """The node's topic values (SI, radians) that the CLI's JSON implies."""
    return {
        "margin": cli["margin"],
        "utilization": cli["utilization"],
        "critical_speed": cli["V_cr"],
        "alpha": math.radians(cli["alpha_deg"]),
        "beta": math.radians(cli["beta_deg"]),
        "damping_ratio": cli["damping_ratio"],
    }


@dataclass
class RunningNode:
    process: rh.NodeProcess
    namespace: str
    hardware_id: str


def start_node(env, tmp_dir: Path, label: str, model_path: Path, stays=None,
               extra=(), **params) -> RunningNode:
    """Start gallop_monitor in namespace /gm<pid>_<label> (not waiting for it)."""
    namespace = f"/gm{os.getpid()}_{label}"
    hardware_id = f"anemometer_{label}"
    params.setdefault("diagnostics_period", 0.2)
    params_file = rh.write_params(tmp_dir / f"{label}.params.yaml", stays=stays,
                                  hardware_id=hardware_id, **params)
    names = list(stays) if stays else [STAY]
    command = rh.node_command(params_file, namespace, dict.fromkeys(names, model_path),
                              tuple(extra))
    return RunningNode(rh.NodeProcess(command, env, tmp_dir, label), namespace, hardware_id)


def wait_up(node: RunningNode) -> None:
    probe = rh.Probe("wait_up_probe")
    try:
        rh.wait_until_up(probe, node.process, node.namespace)
    finally:
        probe.close()


@pytest.fixture(scope="module")
def shared(ros_env, model_path, tmp_path_factory):
    """One node for the tests that only need a running monitor (window 0: latest pair)."""
    node = start_node(ros_env, tmp_path_factory.mktemp("shared"), "shared", model_path,
                      window=0.0, stale_timeout=10.0)
    try:
        wait_up(node)
        yield node
    finally:
        node.process.stop()


@pytest.fixture(scope="module")
def two_stays(ros_env, model_path, tmp_path_factory):
    """Float32 input; stay_a with the model's bearing (90 deg), stay_b reversed (270 deg)."""
    node = start_node(ros_env, tmp_path_factory.mktemp("two"), "two", model_path,
                      stays={"stay_a": {"chord_bearing_deg": -1.0},
                             "stay_b": {"chord_bearing_deg": 270.0}},
                      input_type="Float32", window=0.0, stale_timeout=10.0)
    try:
        wait_up(node)
        yield node
    finally:
        node.process.stop()


def measure(probe, node: RunningNode, speed, direction, stay=STAY, topics=FLOAT_TOPICS,
            msg_type=None, count=3) -> dict[str, float]:
    """Publish a constant wind until every topic gave ``count`` messages; the last values."""
    recorded = {t: rh.record_floats(probe, f"{node.namespace}/{stay}/{t}") for t in topics}
    wind = rh.Wind(probe, node.namespace, msg_type)
    done = wind.feed_until(speed, direction,
                           lambda: all(len(v) >= count for v in recorded.values()))
    assert done, (f"no {count} messages on every topic within 10 s: "
                  f"{ {t: len(v) for t, v in recorded.items()} }\n{node.process.stderr()}")
    return {t: v[-1] for t, v in recorded.items()}


def set_parameters(probe, node: RunningNode, *params):
    from rcl_interfaces.srv import SetParameters

    request = SetParameters.Request(parameters=[p.to_parameter_msg() for p in params])
    return probe.call(SetParameters, f"{node.namespace}/gallop_monitor/set_parameters",
                      request).results


def get_parameters(probe, node: RunningNode, *names) -> list:
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python

    response = probe.call(GetParameters, f"{node.namespace}/gallop_monitor/get_parameters",
                          GetParameters.Request(names=list(names)))
    return [parameter_value_to_python(v) for v in response.values]


def param(name, value):
    from rclpy.parameter import Parameter

    return Parameter(name, value=value)


def stay_level(alerts: list[dict], stay=STAY) -> str | None:
    return alerts[-1]["levels"][stay] if alerts else None


def counters(diag: rh.DiagnosticsLog) -> dict[str, int]:
    values = diag.values(ANEMOMETER_STATUS)
    found = {r: int(values[f"rejected {r}"]) for r in REJECT_REASONS}
    found["total"] = int(values["rejected total"])
    return found


# ---------------------------------------------------------------------------
# 1. topics agree with the command line


def test_margin_topics_equal_cli_margin_for_constant_wind(shared, probe, cli_margin):
    from std_msgs.msg import Float64MultiArray

    fleet = probe.record(Float64MultiArray, f"{shared.namespace}/{FLEET_TOPIC}")
    alerts = rh.record_alerts(probe, shared.namespace)
    got = measure(probe, shared, SPEED, DIRECTION, topics=(*FLOAT_TOPICS, "least_margin"))
    expected = expected_from_cli(cli_margin)
    for topic, value in expected.items():
        assert got[topic] == pytest.approx(value, abs=TOL, rel=0.0), topic
    # One constant direction: no spread, so the least margin is the margin.
    assert got["least_margin"] == pytest.approx(expected["margin"], abs=TOL, rel=0.0)
    # The fleet message: one row, the stay's, with the same values and its level.
    assert probe.spin_until(lambda: len(fleet) >= 3, 5.0)
    dims = fleet[-1].layout.dim
    assert (dims[0].label, dims[0].size) == (f"stay: {STAY}", 1)
    assert fleet[-1].layout.data_offset == FLEET_DATA_OFFSET  # the sample time first
    row = dict(zip(dims[1].label.removeprefix("field: ").split(","),
                   fleet[-1].data[FLEET_DATA_OFFSET:]))
    for topic, value in expected.items():
        assert row[topic] == pytest.approx(value, abs=TOL, rel=0.0), topic
    assert probe.spin_until(lambda: bool(alerts), 5.0)
    assert row["level"] == int(Level[stay_level(alerts)])


# ---------------------------------------------------------------------------
# 2. levels OK -> WARN -> ERROR -> STALE; 3. late subscriber


def test_levels_go_ok_warn_error_stale_on_diagnostics_and_alerts(ros_env, model_path,
                                                                  loaded_model, tmp_path):
    stale_timeout = 1.0
    evaluator = MarginEvaluator(loaded_model)
    theta = evaluator.theta_from_direction(math.radians(LEVEL_DIRECTION))
    v_cr, _ = evaluator.least_critical_speed(theta, 0.0)  # spread 0: sigma 0
    warn, band = 0.8, 0.05
    speeds = {"OK": 5.0, "WARN": 13.5, "ERROR": 17.0}
    assert speeds["OK"] / v_cr < warn - band
    assert warn <= speeds["WARN"] / v_cr < 1.0
    assert speeds["ERROR"] / v_cr >= 1.0

    node = start_node(ros_env, tmp_path, "levels", model_path, window=0.5,
                      stale_timeout=stale_timeout, level_source="least", spread_factor=1.0,
                      warn_utilization=warn, hysteresis=band)
    probe = rh.Probe("probe_levels")
    try:
        diag = rh.DiagnosticsLog(probe, node.hardware_id)
        alerts = rh.wait_until_up(probe, node.process, node.namespace)
        assert alerts[-1]["levels"] == {STAY: "STALE"}
        wind = rh.Wind(probe, node.namespace)
        for name, speed in speeds.items():
            reached = wind.feed_until(speed, LEVEL_DIRECTION,
                                      lambda name=name: stay_level(alerts) == name)
            assert reached, f"no {name} at {speed} m/s: {alerts[-1:]}"
        wind.feed_until(speeds["ERROR"], LEVEL_DIRECTION, lambda: False, timeout=0.8)
        probe.spin_until(lambda: diag.values(STAY_STATUS).get("level") == "ERROR", 2.0)
        steady_error = diag.values(STAY_STATUS)
        silence = time.monotonic()
        assert probe.spin_until(lambda: stay_level(alerts) == "STALE", stale_timeout + 4.0)
        to_stale = time.monotonic() - silence
        probe.spin_until(lambda: diag.latest(STAY_STATUS).level == STALE, 2.0)
        assert node.process.returncode is None
    finally:
        probe.close()
        node.process.stop()

    assert stale_timeout * 0.9 <= to_stale <= stale_timeout + 3.0

    # /diagnostics: the stay's level, one step at a time, each with its key-values
    stays = diag.statuses(STAY_STATUS)
    levels = [s.level for s in stays]
    steps = [x for i, x in enumerate(levels) if i == 0 or x != levels[i - 1]]
    while steps and steps[0] == STALE:
        steps.pop(0)
    assert steps == [OK, WARN, ERROR, STALE], levels
    units = ("reference speed V [m/s]", "theta [deg]", "alpha [deg]", "beta [deg]",
             "V_cr [m/s]", "margin [m/s]", "utilization [-]", "least margin over spread [m/s]",
             "least damping ratio [%]")
    names = {OK: "OK", WARN: "WARN", ERROR: "ERROR", STALE: "STALE"}
    for status in stays:
        values = {kv.key: kv.value for kv in status.values}
        assert status.hardware_id == STAY
        assert values["level"] == names[status.level]
        assert values["model id"] == loaded_model.model_id
        if status.level in (OK, WARN, ERROR):
            assert set(units) <= set(values), sorted(values)
            assert status.message
    assert steady_error["V_cr [m/s]"] == f"{v_cr:.3f}"
    assert steady_error["utilization [-]"] == f"{speeds['ERROR'] / v_cr:.4f}"
    assert steady_error["theta [deg]"] == f"{LEVEL_DIRECTION:.2f}"
    assert steady_error["spread fully assessed"] == "true"
    anemometers = diag.statuses(ANEMOMETER_STATUS)
    assert all(a.hardware_id == node.hardware_id for a in anemometers)
    assert anemometers[-1].level == STALE
    keys = {kv.key for kv in anemometers[-1].values}
    assert {f"rejected {r}" for r in REJECT_REASONS} <= keys
    assert {"mean speed measured [m/s]", "mean direction from [deg]",
            "direction std [deg]"} <= keys
    assert {kv.key: kv.value for kv in anemometers[-1].values}["direction std [deg]"] == "0.00"

    # alerts: every change, in order, with the current levels
    for alert in alerts:
        assert set(alert) == {"changes", "levels", "anemometer"}
        for change in alert["changes"]:
            assert set(change) == {"time", "name", "from", "to", "reason"}
    changes = [c for a in alerts for c in a["changes"]]
    assert [(c["from"], c["to"]) for c in changes if c["name"] == STAY] == [
        ("STALE", "OK"), ("OK", "WARN"), ("WARN", "ERROR"), ("ERROR", "STALE")]
    assert [(c["from"], c["to"]) for c in changes if c["name"] == "anemometer"] == [
        ("STALE", "OK"), ("OK", "STALE")]
    assert alerts[-1]["levels"] == {STAY: "STALE"} and alerts[-1]["anemometer"] == "STALE"
    warn_change = next(c for c in changes if c["name"] == STAY and c["to"] == "WARN")
    assert "(least)" in warn_change["reason"]
    stale_change = next(c for c in changes if c["name"] == STAY and c["to"] == "STALE")
    error_change = next(c for c in changes if c["name"] == STAY and c["to"] == "ERROR")
    assert stale_change["time"] - error_change["time"] >= stale_timeout


def test_late_alerts_subscriber_receives_current_state(shared, probe):
    alerts = rh.record_alerts(probe, shared.namespace)
    wind = rh.Wind(probe, shared.namespace)
    assert wind.feed_until(5.0, LEVEL_DIRECTION, lambda: stay_level(alerts) == "OK")
    assert wind.feed_until(17.0, LEVEL_DIRECTION, lambda: stay_level(alerts) == "ERROR")
    current = alerts[-1]
    assert any(c["name"] == STAY and c["to"] == "ERROR" for c in current["changes"])

    late = rh.Probe("late_alerts_subscriber")  # created after the change, like `ros2 topic echo`
    try:
        from std_msgs.msg import String

        received = late.record(String, f"{shared.namespace}/alerts",
                               rh.latched_qos(), convert=lambda m: json.loads(m.data))
        assert late.spin_until(lambda: bool(received), 10.0), "late subscriber got nothing"
    finally:
        late.close()
    assert received[0] == current
    assert received[0]["levels"] == {STAY: "ERROR"} and received[0]["anemometer"] == "OK"


# ---------------------------------------------------------------------------
# 4. bad input


def test_bad_input_is_counted_and_node_keeps_answering(shared, probe, cli_margin):
    expected = expected_from_cli(cli_margin)
    diag = rh.DiagnosticsLog(probe, shared.hardware_id)
    margins = rh.record_floats(probe, f"{shared.namespace}/{STAY}/margin")
    wind = rh.Wind(probe, shared.namespace)
    assert wind.feed_until(SPEED, DIRECTION, lambda: bool(margins)
                           and diag.latest(ANEMOMETER_STATUS) is not None)
    start = counters(diag)
    # The first speeds may pair with the previous test's direction (within max_skew).
    good_so_far = len(margins)

    cases = [
        ("NaN speed", math.nan, DIRECTION, "not_finite"),
        ("+inf speed", math.inf, DIRECTION, "not_finite"),
        ("negative speed", -3.0, DIRECTION, "negative_speed"),
        ("speed above limit", 150.0, DIRECTION, "speed_above_limit"),
        ("direction 400 deg", None, 400.0, "direction_out_of_range"),
        ("direction -5 deg", None, -5.0, "direction_out_of_range"),
        ("NaN direction", None, math.nan, "not_finite"),
    ]
    for label, speed, direction, reason in cases:
        before = counters(diag)[reason]
        counted = wind.feed_until(speed, direction, lambda r=reason, b=before:
                                  counters(diag)[r] > b, timeout=5.0)
        assert counted, f"{label}: 'rejected {reason}' did not rise: {counters(diag)}"
        assert shared.process.returncode is None, f"node died on {label}"
    status = diag.latest(ANEMOMETER_STATUS)
    assert status.level == WARN and status.message.startswith("receiving; rejecting input")

    before = counters(diag)["rate_limited"]
    # A burst at ~10x max_input_rate (200 Hz) for longer than its half-second bucket:
    # the excess is dropped and counted.
    deadline = time.monotonic() + 4.0
    while time.monotonic() < deadline and counters(diag)["rate_limited"] <= before:
        for _ in range(20):
            wind.send(SPEED, DIRECTION)
            time.sleep(0.0005)
        probe.spin_until(lambda: False, 0.001)
    assert counters(diag)["rate_limited"] > before

    before = counters(diag)["unpaired"]  # direction sensor silent: speeds only
    assert wind.feed_until(SPEED, None, lambda: counters(diag)["unpaired"] > before, 5.0)

    got = measure(probe, shared, SPEED, DIRECTION)
    for topic, value in expected.items():
        assert got[topic] == pytest.approx(value, abs=TOL, rel=0.0), topic
    assert shared.process.returncode is None
    end = counters(diag)
    assert end["total"] == sum(end[r] for r in REJECT_REASONS)
    assert end["not_finite"] - start["not_finite"] >= 3
    assert end["direction_out_of_range"] - start["direction_out_of_range"] >= 2
    # No bad sample ever produced a margin: every one is the good wind's.
    checked = margins[good_so_far:]
    assert checked and all(abs(m - expected["margin"]) <= TOL for m in checked)


# ---------------------------------------------------------------------------
# 5. start-up errors


@dataclass
class StartupRun:
    returncode: int | None  # None: still running when seen up or after 10 s (then stopped)
    seconds: float
    stderr: str
    output: str


STARTUP_CASES = {
    "missing_model": ("missing", ()),
    "garbage_model": ("garbage", ()),
    "tampered_model": ("tampered", ()),
    "integer_for_real": ("good", ("-p", "window:=1")),
    "text_for_real": ("good", ("-p", "window:=abc")),
    "out_of_range": ("good", ("-p", "warn_utilization:=1.5")),
    "unknown_input_type": ("good", ("-p", "input_type:=Float16")),
    # the start-up refusals of the failure catalogue (doc/failures.md): one line each, status 2
    "params_file_missing": ("good", ("--params-file", "{tmp}/absent.params.yaml")),
    "params_file_malformed": ("good", ("--params-file", "{tmp}/malformed.params.yaml")),
    "bad_topic": ("good", ("-p", "speed_topic:=bad topic")),
    "stay_name_digit": ("good", ("-p", "stay_names:=[2c]", "-p", "stays.2c.model_file:=x")),
    "stay_name_space": ("good", ("-p", "stay_names:=[a b]")),
    "stay_names_repeated": ("good", ("-p", f"stay_names:=[{STAY}, {STAY}]")),
    "stay_names_empty": ("good", ("-p", "stay_names:=[]")),
    "misspelt_parameter": ("good", ("-p", "warn_utilisation:=0.5")),
    "huge_integer": ("good", ("-p", "input_queue_depth:=" + "7" * 5000)),
    "accelerometer_axis_map": ("good", ("-p", f"stays.{STAY}.accelerometer.topic:=accel",
                                        "-p", f"stays.{STAY}.accelerometer.axis_map:=x,y,z")),
    "accelerometer_topic": ("good", ("-p", f"stays.{STAY}.accelerometer.topic:=bad topic")),
}


STARTUP_PARALLEL = 2  # processes at a time (each is timed: keep them from starving)


@pytest.fixture(scope="module")
def startup_runs(ros_env, model_path, tmp_path_factory) -> dict[str, StartupRun]:
    """Every start-up case, two at a time, until it exits or says it is monitoring."""
    tmp = tmp_path_factory.mktemp("startup")
    garbage = tmp / "garbage.model.json"
    garbage.write_bytes(bytes(range(256)) * 4)
    tampered = tmp / "tampered.model.json"
    envelope = json.loads(model_path.read_text(encoding="utf-8"))
    envelope["sha256"] = "0" * 64
    tampered.write_text(json.dumps(envelope), encoding="utf-8")
    files = {"missing": tmp / "absent.model.json", "garbage": garbage, "tampered": tampered,
             "good": model_path}
    params = rh.write_params(tmp / "params.yaml")
    (tmp / "malformed.params.yaml").write_text("a: [\n", encoding="utf-8")
    env = dict(ros_env, RCUTILS_LOGGING_BUFFERED_STREAM="0")
    pending = list(STARTUP_CASES)
    active: dict[str, rh.NodeProcess] = {}
    runs: dict[str, StartupRun] = {}
    deadline = time.monotonic() + 40.0
    try:
        while (pending or active) and time.monotonic() < deadline:
            while pending and len(active) < STARTUP_PARALLEL:
                label = pending.pop(0)
                which, extra = STARTUP_CASES[label]
                extra = tuple(item.replace("{tmp}", str(tmp)) for item in extra)
                command = rh.node_command(params, f"/gm{os.getpid()}_{label}",
                                          {STAY: files[which]}, extra)
                active[label] = rh.NodeProcess(command, env, tmp, label)
            for label, node in list(active.items()):
                seconds = time.monotonic() - node.started
                if (node.returncode is not None or "monitoring " in node.stderr()
                        or seconds > 10.0):
                    runs[label] = StartupRun(node.returncode, seconds, node.stderr(),
                                             node.output())
                    node.stop(signal.SIGINT)
                    del active[label]
            time.sleep(0.05)
    finally:
        for label, node in active.items():
            node.stop(signal.SIGINT)
            runs[label] = StartupRun(None, math.inf, node.stderr(), node.output())
    for label in pending:
        runs[label] = StartupRun(None, math.inf, "(not started: out of time)", "")
    return runs


def assert_one_error_line(run: StartupRun, *words: str) -> None:
    assert run.returncode not in (None, 0), f"did not exit with an error:\n{run.output}"
    assert run.seconds < 8.0
    assert "Traceback" not in run.output, run.output
    lines = [line for line in run.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, run.stderr
    assert lines[0].startswith("gallop_monitor: error: "), lines[0]
    for word in words:
        assert word in lines[0], lines[0]


@pytest.mark.parametrize("case, words", [
    ("missing_model", ("model file not found", "absent.model.json")),
    ("garbage_model", ("garbage.model.json", "not a cable_gallop_ros model file")),
    ("tampered_model", ("tampered.model.json", "checksum mismatch")),
])
def test_bad_model_file_exits_nonzero_with_one_error_line(startup_runs, case, words):
    assert_one_error_line(startup_runs[case], STAY, *words)


def test_integer_for_real_parameter_is_taken_as_that_number(startup_runs):
    run = startup_runs["integer_for_real"]  # window:=1 is 1.0 s, as a user means it
    assert run.returncode is None and "monitoring 1 stay(s)" in run.stderr, run.output


@pytest.mark.parametrize("case, words", [
    ("params_file_missing", ("parameters file not found", "absent.params.yaml")),
    ("params_file_malformed", ("cannot start", "malformed.params.yaml")),
    ("bad_topic", ("speed_topic or direction_topic is not a valid topic name",)),
    ("stay_name_digit", ("stays.2c.model_file", "ROS name token")),
    ("stay_name_space", ("'a b' is not a valid ROS name token",)),
    ("stay_names_repeated", ("stay names must be unique", f"repeated: {STAY}")),
    ("stay_names_empty", ("stay_names is empty",)),
    ("misspelt_parameter", ("unknown parameter warn_utilisation",
                            "did you mean warn_utilization?")),
    ("huge_integer", ("input_queue_depth must be a whole number", "777...777")),
    ("accelerometer_axis_map", (f"stays.{STAY}.accelerometer.axis_map", "'x,y,z'")),
    ("accelerometer_topic", (f"stays.{STAY}.accelerometer.topic", "not a valid topic name")),
])
def test_start_up_refusals_are_one_line(startup_runs, case, words):
    assert_one_error_line(startup_runs[case], *words)
    assert startup_runs[case].returncode == 2
    assert len(startup_runs[case].stderr) < 400  # a line, not a dump of the input


def test_text_for_real_parameter_exits_with_one_error_line_naming_the_value(startup_runs):
    assert_one_error_line(startup_runs["text_for_real"], "window", "must be a number", "'abc'")


def test_out_of_range_parameter_at_start_exits_with_one_error_line(startup_runs):
    assert_one_error_line(startup_runs["out_of_range"], "warn_utilization", "1.5",
                          "0.01 to 0.99")
    line = startup_runs["out_of_range"].stderr.strip()
    assert line.count("warn_utilization") == 1, line  # said once, not repeated


def test_unknown_input_type_at_start_is_refused(startup_runs):
    assert_one_error_line(startup_runs["unknown_input_type"], "input_type")


# ---------------------------------------------------------------------------
# 6. run-time parameters


def test_nonsense_parameters_are_refused_with_a_reason(shared, probe, loaded_model):
    from rclpy.parameter import Parameter

    refused = [
        param("warn_utilization", 1.5),
        param("window", -1.0),
        param("level_source", "banana"),
        param("speed_factor", "fast"),  # a string for a real-valued parameter
        param("warn_utilization", math.nan),
        param("warn_utilization", 0.03),  # below hysteresis 0.05
        param("input_type", "Float32"),  # read-only
    ]
    answers = []
    for p in refused:
        (result,) = set_parameters(probe, shared, p)
        answers.append((p.name, p.value, result.successful, result.reason))
    bad = [a for a in answers if a[2] or not a[3].strip()]
    assert not bad, f"accepted or refused without a reason: {bad}"
    assert get_parameters(probe, shared, "warn_utilization", "window", "level_source",
                          "speed_factor", "hysteresis") == [0.8, 0.0, "least", 1.0, 0.05]
    assert shared.process.returncode is None

    evaluator = MarginEvaluator(loaded_model)
    v_cr = evaluator.evaluate(evaluator.theta_from_direction(math.radians(DIRECTION)),
                              SPEED).critical_speed
    speed = 0.75 * v_cr
    alerts = rh.record_alerts(probe, shared.namespace)
    wind = rh.Wind(probe, shared.namespace)
    assert wind.feed_until(5.0, DIRECTION, lambda: stay_level(alerts) == "OK")
    got = measure(probe, shared, speed, DIRECTION, topics=("utilization",))
    assert got["utilization"] == pytest.approx(0.75, abs=1e-9)
    probe.spin_for(0.3)
    assert stay_level(alerts) == "OK"  # 0.75 < 0.8
    try:
        (result,) = set_parameters(probe, shared, Parameter("warn_utilization", value=0.7))
        assert result.successful, result.reason
        assert get_parameters(probe, shared, "warn_utilization") == [0.7]
        assert wind.feed_until(speed, DIRECTION, lambda: stay_level(alerts) == "WARN")
        change = alerts[-1]["changes"][-1]
        assert (change["name"], change["from"], change["to"]) == (STAY, "OK", "WARN")
    finally:
        (result,) = set_parameters(probe, shared, Parameter("warn_utilization", value=0.8))
        assert result.successful, result.reason


def test_whole_number_for_real_parameter_is_accepted_at_run_time(shared, probe):
    """`ros2 param set /gallop_monitor stale_timeout 12` means 12.0 s, not a type error,
    and is kept as that real."""
    (result,) = set_parameters(probe, shared, param("stale_timeout", 12))
    try:
        assert result.successful, result.reason
        (value,) = get_parameters(probe, shared, "stale_timeout")
        assert value == 12.0 and type(value) is float  # `ros2 param get`: Double, not Integer
        (refused,) = set_parameters(probe, shared, param("stale_timeout", 0))
        assert not refused.successful and "stale_timeout" in refused.reason
    finally:
        (result,) = set_parameters(probe, shared, param("stale_timeout", 10.0))
        assert result.successful, result.reason


def test_fully_qualified_status_names_tell_two_monitors_apart(ros_env, model_path, tmp_path,
                                                            probe):
    node = start_node(ros_env, tmp_path, "fqn", model_path, diagnostics_use_fqn=True)
    try:
        rh.wait_until_up(probe, node.process, node.namespace)
        diag = rh.DiagnosticsLog(probe, node.hardware_id)
        assert probe.spin_until(lambda: bool(diag.arrays), 3.0), node.process.output()
        names = {s.name for s in diag.arrays[-1].status}
        fqn = f"{node.namespace}/gallop_monitor"
        assert names == {f"{fqn}: {STAY}", f"{fqn}: anemometer"}
    finally:
        node.process.stop()


# ---------------------------------------------------------------------------
# 7. shutdown


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_shutdown_on_signal_is_clean_and_prompt(ros_env, model_path, tmp_path, sig):
    node = start_node(ros_env, tmp_path, f"stop_{sig.name.lower()}", model_path)
    probe = rh.Probe("probe_shutdown")
    try:
        rh.wait_until_up(probe, node.process, node.namespace)
        margins = rh.record_floats(probe, f"{node.namespace}/{STAY}/margin")
        assert rh.Wind(probe, node.namespace).feed_until(SPEED, DIRECTION,
                                                         lambda: bool(margins))
    finally:
        probe.close()
        returncode, seconds = node.process.stop(sig)
    # SIGINT and SIGTERM are a stop request (ros_process): the executor loop ends within
    # its poll, the node is destroyed and main() returns 0.
    assert returncode == 0, node.process.output()
    assert seconds < 5.0
    output = node.process.output()
    assert "Traceback" not in output and "Exception" not in output, output


# ---------------------------------------------------------------------------
# 8. input options


def test_float32_input_gives_the_cli_margin(two_stays, probe, cli_margin):
    from std_msgs.msg import Float32

    got = measure(probe, two_stays, SPEED, DIRECTION, stay="stay_a", msg_type=Float32)
    for topic, value in expected_from_cli(cli_margin).items():  # 12 and 45 are exact in Float32
        assert got[topic] == pytest.approx(value, abs=TOL, rel=0.0), topic


def test_direction_in_radians_gives_the_degrees_margin(shared, probe, cli_margin):
    expected = expected_from_cli(cli_margin)
    (result,) = set_parameters(probe, shared, param("direction_units", "rad"))
    assert result.successful, result.reason
    try:
        got = measure(probe, shared, SPEED, math.radians(DIRECTION))
    finally:
        (result,) = set_parameters(probe, shared, param("direction_units", "deg"))
        assert result.successful, result.reason
    for topic, value in expected.items():
        assert got[topic] == pytest.approx(value, abs=TOL, rel=0.0), topic


def test_direction_convention_to_gives_the_from_margin(shared, probe, cli_margin):
    expected = expected_from_cli(cli_margin)
    (result,) = set_parameters(probe, shared, param("direction_convention", "to"))
    assert result.successful, result.reason
    try:
        got = measure(probe, shared, SPEED, DIRECTION + 180.0)
    finally:
        (result,) = set_parameters(probe, shared, param("direction_convention", "from"))
        assert result.successful, result.reason
    for topic, value in expected.items():
        assert got[topic] == pytest.approx(value, abs=TOL, rel=0.0), topic


def test_each_stay_uses_its_own_chord_bearing(two_stays, probe, loaded_model):
    from std_msgs.msg import Float32

    direction = math.radians(DIRECTION)
    expected = {}
    for stay, bearing in (("stay_a", None), ("stay_b", math.radians(270.0))):
        evaluator = MarginEvaluator(loaded_model, bearing)
        expected[stay] = evaluator.evaluate(evaluator.theta_from_direction(direction), SPEED)
    assert abs(expected["stay_a"].beta - expected["stay_b"].beta) > 0.5
    diag = rh.DiagnosticsLog(probe, two_stays.hardware_id)
    alerts = rh.record_alerts(probe, two_stays.namespace)
    margin_b = rh.record_floats(probe, f"{two_stays.namespace}/stay_b/margin")
    got = {stay: measure(probe, two_stays, SPEED, DIRECTION, stay=stay,
                         topics=("alpha", "beta"), msg_type=Float32)
           for stay in ("stay_a", "stay_b")}
    probe.spin_until(lambda: bool(diag.values("gallop_monitor: stay_b")), 2.0)
    for stay in got:
        assert got[stay]["beta"] == pytest.approx(expected[stay].beta, abs=TOL, rel=0.0)
        assert got[stay]["alpha"] == pytest.approx(expected[stay].alpha, abs=TOL, rel=0.0)
        theta = diag.values(f"gallop_monitor: {stay}")["theta [deg]"]
        assert theta == f"{math.degrees(expected[stay].theta):.2f}"
    assert diag.values("gallop_monitor: stay_a")["theta [deg]"] == "45.00"
    assert diag.values("gallop_monitor: stay_b")["theta [deg]"] == "225.00"
    # stay_b sees the wind from its other side (theta + 180 deg, beta < 0): by the
    # section's symmetry the same linear problem, so the same onset and level.
    assert expected["stay_b"].assessed
    assert expected["stay_b"].critical_speed == pytest.approx(
        expected["stay_a"].critical_speed, rel=1e-9)
    assert probe.spin_until(lambda: bool(margin_b), 2.0)
    assert margin_b[-1] == pytest.approx(expected["stay_b"].margin, abs=TOL)
    assert alerts[-1]["levels"]["stay_a"] == alerts[-1]["levels"]["stay_b"]


def test_a_fleet_gets_every_stays_topics_after_start_and_one_fleet_message(
        ros_env, model_path, tmp_path, probe):
    """More stays than get their topics before the node is ready: the others' topics are
    created after, and then carry the stay's margin; the fleet message holds every stay
    in order with that stay's bearing."""
    from std_msgs.msg import Float64MultiArray

    from cable_gallop_ros.node_publishing import EAGER_STAYS

    count = EAGER_STAYS + 5
    bearings = {f"s{k:03d}": float(7 * k % 360) for k in range(count - 1)}
    bearings["last"] = 90.0  # the model's own: theta 45 deg, assessed, a margin
    node = start_node(ros_env, tmp_path, "fleet", model_path,
                      stays={name: {"chord_bearing_deg": b} for name, b in bearings.items()},
                      window=0.0, stale_timeout=10.0)
    try:
        wait_up(node)
        last = list(bearings)[-1]
        fleet = probe.record(Float64MultiArray, f"{node.namespace}/{FLEET_TOPIC}")
        got = measure(probe, node, SPEED, DIRECTION, stay=last, topics=("margin",))
        assert probe.spin_until(lambda: bool(fleet), 5.0)
    finally:
        node.process.stop()
    assert "topics of all" in node.process.output()
    evaluator = MarginEvaluator(model_file.load_model(model_path))
    expected = {}
    for name, bearing in bearings.items():
        oriented = evaluator.oriented(math.radians(bearing))
        expected[name] = oriented.evaluate(
            oriented.theta_from_direction(math.radians(DIRECTION)), SPEED)
    assert got["margin"] == pytest.approx(expected[last].margin, abs=TOL, rel=0.0)
    dims = fleet[-1].layout.dim
    assert dims[0].label == "stay: " + ",".join(bearings)
    fields = dims[1].label.removeprefix("field: ").split(",")
    table = fleet[-1].data[FLEET_DATA_OFFSET:]
    rows = [table[k * len(fields):(k + 1) * len(fields)] for k in range(count)]
    for name, row in zip(bearings, rows):
        beta = row[fields.index("beta")]
        assert beta == pytest.approx(expected[name].beta, abs=TOL, rel=0.0), name


# ---------------------------------------------------------------------------
# cable-gallop wind: the synthetic anemometer


def test_wind_command_publishes_the_recipe_on_both_topics(ros_env, probe):
    """`cable-gallop wind` publishes the recipe's samples (as WindRecipe generates them)."""
    from std_msgs.msg import Float64

    from cable_gallop_ros.wind_source import WindRecipe, generate

    ns = f"/wind{os.getpid()}"
    speeds = probe.record(Float64, f"{ns}/speed", 100, convert=lambda m: m.data)
    directions = probe.record(Float64, f"{ns}/direction", 100, convert=lambda m: m.data)
    args = ["--mode", "turbulent", "--speed", "12", "--intensity", "0.1", "--seed", "3",
            "--direction", "45", "--direction-sigma", "1", "--rate", "20", "--duration", "3",
            "--integral-time", "5"]
    process = subprocess.Popen(
        [sys.executable, "-m", "cable_gallop_ros.cli", "wind", *args,
         "--speed-topic", f"{ns}/speed", "--direction-topic", f"{ns}/direction"],
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        probe.spin_until(lambda: process.poll() is not None, timeout=20.0)
        probe.spin_for(0.5)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, process.stderr.read()
    _, expected_speed, expected_direction = generate(WindRecipe(
        duration=3.0, rate=20.0, speed_start=12.0, speed_end=12.0, turbulence_intensity=0.1,
        integral_time=5.0, direction_start=45.0, direction_end=45.0, direction_sigma_deg=1.0,
        seed=3))
    # The command waits for this subscriber; then every sample arrives, bit for bit.
    assert len(speeds) == len(expected_speed) and len(directions) == len(expected_direction)
    for received, expected in ((speeds, expected_speed), (directions, expected_direction)):
        start = list(expected).index(received[0])
        assert received == list(expected[start:start + len(received)])


def test_the_node_declares_every_parameter_as_the_schema_says(ros_env, model_path):
    """What `ros2 param describe` shows is the schema: description with unit, read-only,
    range; and a parameter left unset has the schema's default."""
    from rclpy.parameter import Parameter as RosParameter

    from cable_gallop_ros import parameters
    from cable_gallop_ros.node import GallopMonitorNode

    overrides = [RosParameter("stay_names", value=["north"]),
                 RosParameter("stays.north.model_file", value=str(model_path)),
                 RosParameter("stays.north.accelerometer.topic", value="north/accel")]
    node = GallopMonitorNode(namespace=f"/described{os.getpid()}",
                             parameter_overrides=overrides)
    try:
        specs = {spec.name: spec for spec in parameters.SCHEMA}
        specs |= {f"stays.north.{spec.name}": spec for spec in parameters.STAY_SCHEMA
                  if node.has_parameter(f"stays.north.{spec.name}")}
        assert len(specs) > len(parameters.SCHEMA) + 10  # stay and sensor keys included
        given = {p.name for p in overrides}
        for name, spec in specs.items():
            (descriptor,) = node.describe_parameters([name])
            assert descriptor.description.startswith(spec.description), name
            if spec.unit:
                assert f"[{spec.unit}]" in descriptor.description, name
            assert descriptor.read_only == spec.read_only, name
            ranges = list(descriptor.floating_point_range) + list(descriptor.integer_range)
            if spec.kind in (int, float) and spec.low is not None:
                (declared,) = ranges
                assert (declared.from_value, declared.to_value) == (spec.low, spec.high), name
            else:
                assert ranges == [], name
            if name not in given:
                assert node.get_parameter(name).value == spec.default, name
    finally:
        node.destroy_node()


def test_a_large_fleets_diagnostics_array_goes_out_in_slices_between_the_wind(
        ros_env, model_path, tmp_path, monkeypatch):
    """A /diagnostics array of a large fleet takes tens of ms to format and encode, so the
    node does it in slices between its input callbacks: a wind pair that arrives meanwhile
    is handled before the array is out. The array published is still the one of the tick's
    time, byte for byte, and the recording holds it at that time, in log-time order; an
    array still being encoded when the node stops is finished and recorded."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter as RosParameter
    from std_msgs.msg import Float64

    from cable_gallop_ros import node as node_module
    from cable_gallop_ros import node_publishing
    from cable_gallop_ros.bag.encoding import encode_diagnostic_array
    from cable_gallop_ros.bag.reading import ReadReport, read_bag
    from cable_gallop_ros.status import StatusArray

    # A slice of one status: many executor turns for 100 stays on any machine.
    monkeypatch.setattr(node_publishing, "SLICE_SECONDS", 1e-9)
    names = [f"s{k:03d}" for k in range(100)]
    namespace = f"/sliced{os.getpid()}"
    recording = tmp_path / "sliced.mcap"
    overrides = [RosParameter("stay_names", value=names), RosParameter("window", value=0.0),
                 RosParameter("record_path", value=str(recording)),
                 RosParameter("diagnostics_period", value=60.0)]
    overrides += [RosParameter(f"stays.{name}.model_file", value=str(model_path))
                  for name in names]
    monitor = node_module.GallopMonitorNode(namespace=namespace, parameter_overrides=overrides)
    wind = monitor.create_publisher(Float64, f"{namespace}/wind/speed", 10)
    direction = monitor.create_publisher(Float64, f"{namespace}/wind/direction", 10)
    executor = SingleThreadedExecutor()
    executor.add_node(monitor)
    events: list[str] = []
    session = monitor.session
    original_speed, original_publish = session.on_speed, monitor.outputs.diagnostics.publish
    monkeypatch.setattr(session, "on_speed", lambda t, v: (
        events.append("speed"), original_speed(t, v))[1])
    monkeypatch.setattr(monitor.outputs.diagnostics, "publish", lambda data: (
        events.append(data), original_publish(data))[1])

    def spin_until(condition, timeout=10.0) -> bool:
        end = time.monotonic() + timeout
        while not condition() and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        return condition()

    try:
        assert spin_until(lambda: monitor.outputs._created == len(names))
        direction.publish(Float64(data=DIRECTION))
        wind.publish(Float64(data=SPEED))
        assert spin_until(lambda: monitor.monitor.stats.pairs == 1)
        assert spin_until(lambda: not monitor.outputs.work.pending)
        events.clear()
        t_ns = monitor._now_ns()
        def array_at(stamp_ns: int) -> bytes:
            return encode_diagnostic_array(stamp_ns, StatusArray(
                monitor.monitor, stamp_ns, session.node_label, session.hardware_id,
                session.health))

        expected = array_at(t_ns)
        session.tick(t_ns)
        wind.publish(Float64(data=SPEED))
        assert spin_until(lambda: len(events) == 2)
        assert events == ["speed", expected]
        last_ns = monitor._now_ns()
        expected_last = array_at(last_ns)
        session.tick(last_ns)  # still being encoded when the node stops
        assert monitor.outputs.work.pending
    finally:
        monitor.destroy_node()
    report = ReadReport()
    recorded = [m for m in read_bag(recording, report)]
    arrays = [(m.log_time, m.data) for m in recorded if m.topic == "/diagnostics"]
    assert arrays[-2] == (t_ns, expected)
    assert arrays[-1] == (last_ns, expected_last)
    assert report.non_monotonic == 0
    speeds = [m.log_time for m in recorded if m.topic.endswith("wind/speed")]
    assert speeds[-2] < t_ns < speeds[-1] < last_ns


def test_a_speed_resolved_by_a_later_input_is_recorded_before_that_input(
        ros_env, model_path, tmp_path):
    """A speed waiting for the direction of its time is paired by the next input of a
    later time; its outputs carry the speed's time, so they are recorded before that
    input (a later direction, or an accelerometer message even when it does not decode),
    and the recording stays in log-time order."""
    from rclpy.parameter import Parameter as RosParameter

    from cable_gallop_ros import node as node_module
    from cable_gallop_ros.bag.encoding import encode_float64
    from cable_gallop_ros.bag.reading import ReadReport, read_bag

    namespace = f"/order{os.getpid()}"
    recording = tmp_path / "order.mcap"
    overrides = [RosParameter("stay_names", value=["a"]), RosParameter("window", value=0.0),
                 RosParameter("output_rate", value=0.0),
                 RosParameter("record_path", value=str(recording)),
                 RosParameter("stays.a.model_file", value=str(model_path)),
                 RosParameter("stays.a.accelerometer.topic", value="a/accel")]
    monitor = node_module.GallopMonitorNode(namespace=namespace, parameter_overrides=overrides)
    speed_topic, direction_topic = monitor._speed_topic, monitor._direction_topic
    (sensor, subscription), = monitor._sensor_subscriptions
    try:
        monitor._handle(direction_topic, encode_float64(DIRECTION), {})
        monitor._handle(speed_topic, encode_float64(SPEED), {})  # waits: no direction of its time
        assert monitor.monitor.stats.pairs == 0
        monitor._handle(direction_topic, encode_float64(DIRECTION), {})  # resolves it
        assert monitor.monitor.stats.pairs == 1
        monitor._handle(speed_topic, encode_float64(SPEED + 1.0), {})
        # a malformed sensor message still resolves the waiting speed
        monitor._handle_sensor(sensor, sensor.key, b"\x00\x01\x00\x00", {}, subscription)
        assert monitor.monitor.stats.pairs == 2 and sensor.malformed == 1
    finally:
        monitor.destroy_node()
    report = ReadReport()
    recorded = list(read_bag(recording, report))
    assert report.non_monotonic == 0
    topics = [m.topic.removeprefix(namespace + "/") for m in recorded]
    inputs = [k for k, topic in enumerate(topics)
              if topic in ("wind/speed", "wind/direction", "a/accel")]
    margins = [k for k, topic in enumerate(topics) if topic == "a/margin"]
    assert len(inputs) == 5 and len(margins) == 2
    # each margin sits between its speed and the input that resolved it
    assert inputs[1] < margins[0] < inputs[2] and inputs[3] < margins[1] < inputs[4]
    assert recorded[margins[0]].log_time == recorded[inputs[1]].log_time


def test_the_fleet_message_is_encoded_once_and_recorded_as_published(
        ros_env, model_path, tmp_path, monkeypatch):
    """Each fleet message is encoded once: the bytes the node publishes are the bytes its
    recording holds (FleetMessages.encode runs once per message, not again to record)."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter as RosParameter
    from std_msgs.msg import Float64

    from cable_gallop_ros import node as node_module
    from cable_gallop_ros.bag.reading import read_bag
    from cable_gallop_ros.recording import FleetMessages

    encoded: list[bytes] = []
    encode = FleetMessages.encode
    monkeypatch.setattr(FleetMessages, "encode", lambda self, update: (
        encoded.append(encode(self, update)), encoded[-1])[1])
    namespace = f"/fleetonce{os.getpid()}"
    recording = tmp_path / "fleet.mcap"
    overrides = [RosParameter("stay_names", value=["a", "b"]),
                 RosParameter("window", value=0.0), RosParameter("output_rate", value=0.0),
                 RosParameter("record_path", value=str(recording))]
    overrides += [RosParameter(f"stays.{name}.model_file", value=str(model_path))
                  for name in ("a", "b")]
    monitor = node_module.GallopMonitorNode(namespace=namespace, parameter_overrides=overrides)
    published: list[bytes] = []
    publish = monitor.outputs._fleet.publish
    monkeypatch.setattr(monitor.outputs._fleet, "publish", lambda data: (
        published.append(data), publish(data))[1])
    wind = monitor.create_publisher(Float64, f"{namespace}/wind/speed", 10)
    direction = monitor.create_publisher(Float64, f"{namespace}/wind/direction", 10)
    executor = SingleThreadedExecutor()
    executor.add_node(monitor)

    def spin_until(condition, timeout=10.0) -> bool:
        end = time.monotonic() + timeout
        while not condition() and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        return condition()

    try:
        for k in range(3):
            direction.publish(Float64(data=DIRECTION))
            wind.publish(Float64(data=SPEED + k))
            assert spin_until(lambda k=k: monitor.monitor.stats.pairs == k + 1)
    finally:
        monitor.destroy_node()
    recorded = [m.data for m in read_bag(recording) if m.topic == f"{namespace}/{FLEET_TOPIC}"]
    assert len(published) == 3
    assert recorded == published
    assert encoded == published


def test_help_and_no_arguments_print_the_usage():
    """`gallop_monitor --help` prints the usage (exit 0); a bare `gallop_monitor`, which
    nothing could configure, prints it on stderr (exit 2) instead of a parameter error."""
    command = [sys.executable, "-m", "cable_gallop_ros.node"]
    helped = subprocess.run(command + ["--help"], capture_output=True, text=True, timeout=60)
    assert helped.returncode == 0 and helped.stdout.startswith("usage: gallop_monitor")
    assert "--params-file" in helped.stdout and helped.stderr == ""
    bare = subprocess.run(command, capture_output=True, text=True, timeout=60)
    assert bare.returncode == 2 and bare.stderr.startswith("usage: gallop_monitor")
    # -h after --ros-args belongs to ROS, not to us: the node starts (and is refused here
    # for its empty stay_names, as before)
    ros = subprocess.run(command + ["--ros-args", "-p", "stay_names:=[]"],
                         capture_output=True, text=True, timeout=60)
    assert ros.returncode == 2 and "usage:" not in ros.stderr
