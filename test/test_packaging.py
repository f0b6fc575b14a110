"""The files a Jazzy system uses to run the node: launch file, params file, entry points,
and the one parameter schema they must agree with."""

import ast
import re
from pathlib import Path

import yaml

from cable_gallop_ros import parameters
from cable_gallop_ros.sensors.kinds import KINDS

REPO = Path(__file__).resolve().parents[1]


def test_launch_file_starts_the_installed_executable_with_the_shipped_params():
    source = (REPO / "launch" / "gallop_monitor.launch.py").read_text(encoding="utf-8")
    tree = ast.parse(source)
    calls = {node.func.id: node for node in ast.walk(tree)
             if isinstance(node, ast.Call) and isinstance(node.func, ast.Name)}
    node_call = calls["Node"]
    keywords = {k.arg: k.value for k in node_call.keywords}
    assert ast.literal_eval(keywords["package"]) == "cable_gallop_ros"
    executable = ast.literal_eval(keywords["executable"])
    setup = (REPO / "setup.py").read_text(encoding="utf-8")
    assert re.search(rf'"{executable} = cable_gallop_ros\.node:main"', setup)
    assert '"config", "monitor.yaml"' in source
    assert any(isinstance(n, ast.FunctionDef) and n.name == "generate_launch_description"
               for n in tree.body)


def test_params_file_holds_every_parameter_at_its_schema_default():
    data = yaml.safe_load((REPO / "config" / "monitor.yaml").read_text(encoding="utf-8"))
    (key, section), = data.items()
    assert key == "/**/gallop_monitor"
    params = dict(section["ros__parameters"])
    stays = params.pop("stays")
    expected = parameters.defaults()
    expected.pop("stay_names")  # the shipped file names its stay
    names = params.pop("stay_names")
    assert params == expected  # every parameter, none unknown, each at its default
    for name in names:
        flat = {key: value for key, value in stays[name].items() if not isinstance(value, dict)}
        # The file shows the first sensor of each kind; the further ones (accelerometer_2.*
        # ...) are the first one's keys and defaults under another prefix.
        for kind in KINDS:
            first = {f"{kind.prefix}{key}": value
                     for key, value in stays[name].get(kind.name, {}).items()}
            assert first == {k: v for k, v in parameters.stay_defaults().items()
                             if k.startswith(kind.prefix)}, kind.name
            flat |= first | {f"{prefix}{key[len(kind.prefix):]}": value
                             for key, value in first.items() for prefix in kind.prefixes[1:]}
        assert set(flat) == set(parameters.STAY_BY_NAME)
    # The file loads as the node would read it.
    loaded = parameters.load_parameters_file(REPO / "config" / "monitor.yaml")
    assert loaded.stay_names == names


def test_accelerometer_defaults_are_the_cores():
    """The schema's accelerometer defaults are those of the ROS-free core (one truth)."""
    from cable_gallop_ros.vibration.accumulator import AccumulatorSettings
    from cable_gallop_ros.vibration.fleet import health_settings
    from cable_gallop_ros.vibration.response import AcceptanceLimits

    values = parameters.stay_defaults() | {"accelerometer.topic": "accel"}
    settings = health_settings("s", values)
    assert settings.accumulator == AccumulatorSettings()
    assert settings.limits == AcceptanceLimits()
    assert health_settings("s", parameters.stay_defaults()) is None  # no topic: none


def test_the_parameter_page_renders_the_schema():
    """The node's page renders its parameter table from the schema when the site is built
    (doc/_ext/cable_gallop_docs.py; test_docs.py checks the built table): no typed copy."""
    page = (REPO / "doc" / "node.md").read_text(encoding="utf-8")
    extension = (REPO / "doc" / "_ext" / "cable_gallop_docs.py").read_text(encoding="utf-8")
    assert "```{parameter-table}" in page
    assert "readme_table()" in extension
    assert not any(f"| `{p.name}`" in page for p in parameters.SCHEMA)
