"""Several monitor nodes, one diagnostic_aggregator tree: every status of every node in
exactly one group (diagnostic_groups, config/diagnostic_aggregator.yaml)."""

from __future__ import annotations

from pathlib import Path

import pytest
import ros_helpers as rh
import yaml

from cable_gallop_ros.diagnostic_groups import analyzers, matching_analyzers

pytest.importorskip("rclpy")

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "config" / "diagnostic_aggregator.yaml"
BRIDGES = {"Bridge A": "/bridge_a", "Bridge B": "/bridge_b"}


@pytest.fixture(scope="module")
def ros_env():
    with rh.private_graph(17) as env:
        yield env


def _statuses_of(monitor) -> list[str]:
    """The names of every status the node publishes on /diagnostics: the stays' (the
    session's array) and the node's own (transport, ...), as published."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    arrays = []
    original = monitor.outputs.publish_diagnostics
    monitor.outputs.publish_diagnostics = lambda array, t_ns: (
        arrays.append([status.name for status in array]), original(array, t_ns))
    published = []
    monitor.outputs.diagnostics.publish = published.append
    monitor.session.publish_diagnostics(monitor._now_ns())
    monitor.outputs.work.finish()
    monitor._on_steady_timer()
    names = [name for array in arrays for name in array]
    for data in published:
        names += [status.name for status in deserialize_message(data, DiagnosticArray).status]
    return names


def test_the_shipped_file_is_the_layouts_analyzers():
    assert yaml.safe_load(SHIPPED.read_text(encoding="utf-8")) == analyzers(BRIDGES)


def test_every_status_of_two_bridges_falls_in_exactly_one_group(ros_env, model_path):
    """Two monitors in their namespaces with diagnostics_use_fqn: every status, the stays'
    and the nodes' own, in its bridge's group and no other; without the fully qualified
    names the same statuses fall in none (and the two nodes' names collide)."""
    from rclpy.parameter import Parameter as RosParameter

    from cable_gallop_ros import node as node_module

    config = yaml.safe_load(SHIPPED.read_text(encoding="utf-8"))
    names_by_bridge, plain = {}, []
    for path, namespace in BRIDGES.items():
        for fqn in (True, False):
            overrides = [RosParameter("stay_names", value=["S01", "S02"]),
                         RosParameter("diagnostics_use_fqn", value=fqn),
                         RosParameter("stays.S01.model_file", value=str(model_path)),
                         RosParameter("stays.S02.model_file", value=str(model_path))]
            monitor = node_module.GallopMonitorNode(namespace=namespace,
                                                    parameter_overrides=overrides)
            try:
                names = _statuses_of(monitor)
            finally:
                monitor.destroy_node()
            if fqn:
                names_by_bridge[path] = names
            else:
                plain += names
    for path, names in names_by_bridge.items():
        assert len(names) >= 4  # the two stays, the anemometer, the transport at least
        assert {name: matching_analyzers(config, name) for name in names} == {
            name: [f"Stays/{path}"] for name in names}
    a, b = names_by_bridge.values()
    assert not set(a) & set(b)
    assert all(matching_analyzers(config, name) == [] for name in plain)
    assert len(set(plain)) < len(plain)  # the same names from both nodes


def test_a_layout_a_status_could_fall_twice_in_is_refused():
    with pytest.raises(ValueError, match="inside"):
        analyzers({"Bridge": "/bridge", "Shard": "/bridge/shard0"})
    with pytest.raises(ValueError, match="absolute"):
        analyzers({"Bridge": "bridge_a"})
    # a namespace that only begins like another is a different group
    config = analyzers({"A": "/bridge", "B": "/bridge_b"})
    assert matching_analyzers(config, "/bridge_b/gallop_monitor: S01") == ["Stays/B"]


def test_analyzers_this_module_cannot_check_are_named():
    config = {"analyzers": {"ros__parameters": {"path": "Stays", "x": {
        "type": "diagnostic_aggregator/GenericAnalyzer", "path": "X", "regex": ["^/a"]}}}}
    with pytest.raises(ValueError, match="regex"):
        matching_analyzers(config, "/a/gallop_monitor: S01")
    config["analyzers"]["ros__parameters"]["x"] = {
        "type": "diagnostic_aggregator/AnalyzerGroup", "path": "X"}
    with pytest.raises(ValueError, match="AnalyzerGroup"):
        matching_analyzers(config, "/a/gallop_monitor: S01")
    with pytest.raises(ValueError, match="analyzers.ros__parameters"):
        matching_analyzers({"aggregator": {}}, "/a/gallop_monitor: S01")
