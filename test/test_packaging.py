"""The files a Jazzy system uses to run the node: launch file, params file, entry points."""

import ast
import re
from pathlib import Path

import yaml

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


def test_params_file_declares_only_parameters_the_node_knows():
    from cable_gallop_ros import node

    data = yaml.safe_load((REPO / "config" / "monitor.yaml").read_text(encoding="utf-8"))
    (key, section), = data.items()
    assert key == "/**/gallop_monitor"
    params = section["ros__parameters"]
    known = {**node.SETTINGS_PARAMETERS, **node.CONVERSION_PARAMETERS, **node.OTHER_PARAMETERS}
    stays = params.pop("stays")
    assert set(params) <= set(known), set(params) - set(known)
    for name in params["stay_names"]:
        assert set(stays[name]) <= set(node.STAY_PARAMETERS)
    for name, value in params.items():
        default = known[name].default
        assert type(value) is type(default), f"{name}: {value!r} vs default {default!r}"


def test_readme_documents_every_node_parameter():
    from cable_gallop_ros import node

    readme = (REPO / "README.md").read_text(encoding="utf-8")
    groups = (node.SETTINGS_PARAMETERS, node.CONVERSION_PARAMETERS, node.OTHER_PARAMETERS)
    for name in (n for group in groups for n in group):
        assert f"`{name}`" in readme, name
    for name in node.STAY_PARAMETERS:
        assert f"`stays.<name>.{name}`" in readme, name
