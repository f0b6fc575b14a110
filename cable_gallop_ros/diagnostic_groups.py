"""The monitors' /diagnostics grouped for diagnostic_aggregator: several nodes, one tree.

A large fleet runs as several monitor nodes on one machine or more (one per bridge, or
shards of one bridge's stays), each in its own namespace with ``diagnostics_use_fqn:
true``: every status it publishes is then named by the node's fully qualified name
(``/bridge_a/gallop_monitor: S01 vibration``). diagnostic_aggregator's
``aggregator_node`` (the ROS package that turns /diagnostics into the /diagnostics_agg
tree that rqt_robot_monitor shows) groups statuses with GenericAnalyzers that match such
name prefixes (``startswith``). No broker of ours sits between the nodes and that tree.

This module writes the analyzers of a layout (:func:`analyzers`, the parameters file of
``aggregator_node``; config/diagnostic_aggregator.yaml is one) and tells which of a file's
analyzers a status name falls in (:func:`matching_analyzers`, the GenericAnalyzer's
rules for the keys it supports), so that a test can prove, without the aggregator
installed, that every status of every node lands in exactly one group.
"""

from __future__ import annotations

import re
from collections.abc import Mapping

GENERIC_ANALYZER = "diagnostic_aggregator/GenericAnalyzer"
#: The GenericAnalyzer's matching keys checked here: a status belongs to an analyzer when
#: its name equals one of ``name``/``expected``, starts with one of ``startswith`` or
#: contains one of ``contains``.
MATCH_KEYS = ("name", "expected", "startswith", "contains")


def analyzers(groups: Mapping[str, str], top: str = "Stays") -> dict:
    """The parameters of ``aggregator_node`` for monitors in the namespaces of
    ``groups`` (its path in the tree, e.g. "Bridge A" -> the node's namespace
    "/bridge_a"): one GenericAnalyzer per namespace under the tree's ``top`` path.

    Raises:
        ValueError: on a namespace that is not absolute, or one inside another (a
            status would then fall in two groups).
    """
    prefixes = {}
    for path, namespace in groups.items():
        if not namespace.startswith("/") or namespace == "/":
            raise ValueError(f"group {path!r}: namespace {namespace!r} must be absolute "
                             "and not the root (e.g. /bridge_a)")
        prefixes[path] = namespace.rstrip("/") + "/"
    for a, prefix_a in prefixes.items():
        for b, prefix_b in prefixes.items():
            if a != b and prefix_b.startswith(prefix_a):
                raise ValueError(f"groups {a!r} and {b!r}: namespace {prefix_b} is inside "
                                 f"{prefix_a}")
    params: dict = {"path": top}
    for path, prefix in prefixes.items():
        key = re.sub(r"\W+", "_", path.strip().lower()).strip("_") or "group"
        if key in params:
            raise ValueError(f"group {path!r}: its parameter name {key!r} is taken")
        params[key] = {"type": GENERIC_ANALYZER, "path": path, "startswith": [prefix]}
    return {"analyzers": {"ros__parameters": params}}


def matching_analyzers(config: Mapping, status_name: str) -> list[str]:
    """The paths ("Stays/Bridge A") of the analyzers in ``config`` (an aggregator
    parameters file as read, ``analyzers: ros__parameters: ...``) that take the status
    ``status_name``.

    Raises:
        ValueError: on a file that is not an aggregator's analyzers, an analyzer of
            another type than GenericAnalyzer, or one matching by a key not checked here
            (e.g. ``regex``).
    """
    try:
        params = config["analyzers"]["ros__parameters"]
    except (KeyError, TypeError):
        raise ValueError("not a diagnostic_aggregator parameters file: no "
                         "analyzers.ros__parameters") from None
    top = str(params.get("path", ""))
    found = []
    for key, analyzer in params.items():
        if key == "path" or not isinstance(analyzer, Mapping):
            continue
        if analyzer.get("type") != GENERIC_ANALYZER:
            raise ValueError(f"analyzer {key!r}: type {analyzer.get('type')!r} is not "
                             f"checked here (only {GENERIC_ANALYZER})")
        unknown = sorted(set(analyzer) - {"type", "path", "timeout", *MATCH_KEYS})
        if unknown:
            raise ValueError(f"analyzer {key!r}: key(s) {', '.join(unknown)} not checked here")
        lists = {k: _strings(analyzer.get(k, []), key, k) for k in MATCH_KEYS}
        if (status_name in lists["name"] or status_name in lists["expected"]
                or any(status_name.startswith(p) for p in lists["startswith"])
                or any(part in status_name for part in lists["contains"])):
            found.append("/".join(p for p in (top, str(analyzer.get("path", key))) if p))
    return found


def _strings(value, analyzer: str, key: str) -> list[str]:
    values = [value] if isinstance(value, str) else value
    if not isinstance(values, list) or not all(isinstance(v, str) for v in values):
        raise ValueError(f"analyzer {analyzer!r}: {key} must be a string or a list of them")
    return values
