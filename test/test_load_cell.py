"""A load cell beside the vibration method: 20 minutes of the load_cell preset (the calm
record with a load cell at the lower anchorage reading the simulated stay's static tension
with 0.2 % noise). identify reads both topics: a healthy load cell agrees with the
vibration tension there within the combined uncertainty, one with a 10 % calibration
offset is flagged; the live node publishes the window's force and puts the comparison in
/diagnostics."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import pytest
import ros_helpers as rh

from cable_gallop_ros.mechanics.catenary import solve_static
from cable_gallop_ros.vibration.tension import tensions
from cable_gallop_ros.vibration_analysis import identify_bag, summary_text
from cable_gallop_ros.vibration_bags import (
    preset_recipe,
    stay_config,
    write_vibration_bag,
)

STAY = "seed_2c"
CABLE = "package://cable_gallop_ros/config/cables/seed_2c.yaml"


@pytest.fixture(scope="module")
def bags(tmp_path_factory, calm_record) -> dict[str, Path]:
    """The 20-minute record written twice from one simulation (conftest's calm record: the
    load_cell preset simulates the calm one's stay, wind and sensor): a healthy load cell,
    and one reading 10 % high (its gain 1.1)."""
    from conftest import SIMULATED_FIELDS

    recipe = preset_recipe("load_cell", duration=1200.0)
    calm, _, result = calm_record
    assert all(getattr(recipe, f) == getattr(calm, f) for f in SIMULATED_FIELDS)
    folder = tmp_path_factory.mktemp("load_cell")
    out = {"healthy": folder / "healthy.mcap", "offset": folder / "offset.mcap"}
    write_vibration_bag(out["healthy"], recipe, result=result)
    high = dataclasses.replace(recipe, load_cell=dataclasses.replace(recipe.load_cell,
                                                                     gain=1.1))
    write_vibration_bag(out["offset"], high, result=result)
    out["true_lower"] = tensions(solve_static(stay_config(recipe).cable))["lower"]
    return out


def test_identify_a_healthy_load_cell_agrees_with_the_vibration_tension(bags):
    result = identify_bag(bags["healthy"], None)
    lc = result.load_cell
    assert lc is not None and lc.topic == f"/{STAY}/force"
    assert lc.cell.accepted == 1201 and sum(lc.cell.rejected.values()) == 0
    c = lc.comparison
    assert c is not None and c.agree and c.anchorage == "lower"
    true = bags["true_lower"]
    # each side near the simulated stay's static tension at the lower anchorage
    assert abs(c.force - true) < 3.0 * c.force_sigma
    assert abs(c.tension - true) < 3.0 * c.tension_sigma + 1e-3 * true
    assert abs(c.difference) <= 2.0 * c.difference_sigma
    data = json.loads(json.dumps(result.to_json()))["load_cell"]
    assert data["agree"] is True and data["force"] == pytest.approx(c.force)
    assert data["vibration_tension"] == pytest.approx(c.tension)
    assert "they agree" in summary_text(result)


def test_identify_flags_a_load_cell_ten_percent_high(bags):
    result = identify_bag(bags["offset"], None)
    c = result.load_cell.comparison
    assert c is not None and not c.agree
    assert c.ratio == pytest.approx(0.10, abs=0.01)
    assert abs(c.difference) > max(2.0 * c.difference_sigma, 0.05 * c.tension)
    assert "they DISAGREE" in summary_text(result)


def test_identify_without_a_load_cell_topic_has_none(tmp_path):
    """The bundled calm record has no load cell: no comparison, null in the JSON."""
    bag = Path(__file__).resolve().parents[1] / "bags" / "vibration_calm.mcap"
    result = identify_bag(bag, None, window=1200.0)
    assert result.load_cell is None and result.to_json()["load_cell"] is None


# ---------------------------------------------------------------------------
# The live node


@pytest.fixture(scope="module")
def ros_env():
    pytest.importorskip("rclpy")
    with rh.private_graph(93) as env:
        yield env


def test_live_node_publishes_the_force_and_the_comparison(bags, ros_env, tmp_path):
    ns = f"/lc{os.getpid()}"
    params = rh.write_params(tmp_path / "p.yaml", stays={STAY: {
        "cable_file": CABLE,
        "accelerometer": {"topic": f"{STAY}/accel", "rate": 2.0, "output_rate": 2.0,
                          "window": 600.0, "step": 300.0},
        "load_cell": {"topic": f"{STAY}/force", "rate": 1.0}}},
        # played at 100x the accelerometer sends 200 samples a second: a stall of a busy
        # machine longer than the default 50-deep queue would drop samples, and a gap
        # restarts the window (as in test_vibration_node)
        input_queue_depth=2000)
    node = rh.NodeProcess(rh.node_command(params, ns, {}, ("-p", "use_sim_time:=true")),
                          ros_env, tmp_path, "load_cell")
    probe = rh.Probe("probe_load_cell")
    force = rh.record_floats(probe, f"{ns}/{STAY}/measured_force")
    tension = rh.record_floats(probe, f"{ns}/{STAY}/tension")
    alerts = rh.record_alerts(probe, ns)
    diagnostics = rh.DiagnosticsLog(probe, "anemometer")
    remap = {"/wind/speed": f"{ns}/wind/speed", "/wind/direction": f"{ns}/wind/direction",
             f"/{STAY}/accel": f"{ns}/{STAY}/accel", f"/{STAY}/force": f"{ns}/{STAY}/force"}
    name = f"gallop_monitor: {STAY} vibration"

    def compared() -> list[dict[str, str]]:
        """The vibration statuses so far that compare the load cell with a tension."""
        found = [{kv.key: kv.value for kv in status.values}
                 for status in diagnostics.statuses(name)]
        return [v for v in found if "load cell and vibration agree" in v]

    try:
        assert probe.spin_until(lambda: bool(alerts), rh.STARTUP_TIMEOUT), node.output()
        rh.play_under_sim_time(probe, bags["healthy"], remap,
                               lambda: len(force) >= 2 and bool(compared()), rate=100.0,
                               clock_rate=200.0)
    finally:
        probe.close()
        rc, _ = node.stop(timeout=rh.HEALTH_STOP_TIMEOUT)
    assert rc == 0, node.output()
    assert len(force) >= 2, node.output()[-3000:]
    true = bags["true_lower"]
    assert all(abs(f / true - 1.0) < 0.01 for f in force)  # 0.2 % noise, 600 readings
    assert compared(), "; ".join(f"{k}={v}" for k, v in diagnostics.values(name).items()
                                 if "load" in k or "tension" in k)
    values = compared()[-1]
    assert values["load cell and vibration agree"] == "yes", values
    window_force = float(values["load cell window force [N]"])
    assert any(abs(window_force - f) <= 1.0 for f in force)  # the published value
    difference = float(values["load cell - vibration [N]"])
    vibration = float(values["vibration tension at the lower anchorage [N]"])
    assert difference == pytest.approx(window_force - vibration, abs=2.0)
    assert tension  # the vibration method's mean tension is published beside
    assert int(values["load cell accepted readings"]) > 0


def test_the_replay_of_the_bundled_load_cell_bag_gives_identifys_window_force(tmp_path,
                                                                               capsys):
    """The offline replay (the node's session over the bag) averages the load cell over the
    same 3 h window as identify: the same force to the last bit, beside the vibration path's
    counters."""
    from cable_gallop_ros import cli

    bag = Path(__file__).resolve().parent.parent / "bags" / "vibration_load_cell.mcap"
    params = rh.write_params(tmp_path / "p.yaml", stays={STAY: {
        "cable_file": CABLE,
        "accelerometer": {"topic": f"{STAY}/accel", "rate": 2.0, "output_rate": 2.0},
        "load_cell": {"topic": f"{STAY}/force", "rate": 1.0}}})
    assert cli.main(["replay", str(bag), "--params", str(params), "--json"]) == 0
    health = json.loads(capsys.readouterr().out)["health"][STAY]
    assert health["windows"] == 1 and health["input"]["accepted"] == 21601
    expected = identify_bag(bag, None).load_cell.comparison.force
    assert health["last"]["measured_force"].hex() == expected.hex()
