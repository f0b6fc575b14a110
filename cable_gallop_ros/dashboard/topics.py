"""The dashboard's reading of the node's output vocabulary (:mod:`outputs`).

The names themselves (topics, the fleet message's fields and layout, the alerts,
/diagnostics and health topics, :func:`outputs.output_topic`) are :mod:`outputs`' and the
dashboard imports them from there; this module adds only what the dashboard derives from
them: the level words of the fleet's level codes, the fleet labels parsed back, which
topics are health topics, every topic a node publishes, and their message types.
"""

from __future__ import annotations

import re

from ..monitor import Level
from ..outputs import (
    ALERTS_TOPIC,
    DIAGNOSTICS_TOPIC,
    FLEET_TOPIC,
    HEALTH_TOPICS,
    OUTPUT_TOPICS,
    SENSOR_TOPICS,
    output_topic,
)

#: The level words, by the fleet message's level code (0 OK ... 4 NOT_ASSESSED).
LEVEL_WORDS = {int(level): level.name for level in Level}
#: The message types of the topics the dashboard reads.
FLEET_TYPE = "std_msgs/msg/Float64MultiArray"
ALERTS_TYPE = "std_msgs/msg/String"
DIAGNOSTICS_TYPE = "diagnostic_msgs/msg/DiagnosticArray"
FLOAT_TYPE = "std_msgs/msg/Float64"

_HEALTH = re.compile("^(?:" + "|".join(
    re.escape(pattern).replace(re.escape("{label}"), "[A-Za-z0-9_]+")
    for pattern in SENSOR_TOPICS) + ")$")


def level_word(code: float) -> str:
    """The level word of a fleet level code; anything else is "STALE" (not a level the
    node gives: the dashboard cannot say)."""
    try:
        return LEVEL_WORDS.get(int(code), "STALE")
    except (ValueError, OverflowError):  # nan, inf
        return "STALE"


def parse_fleet_labels(labels: list[str]) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(stay names, field names) from the fleet message's two dimension labels
    (``"stay: a,b"``, ``"field: margin,..."``, see :func:`outputs.fleet_layout`).

    Raises:
        ValueError: labels of another shape.
    """
    if len(labels) != 2 or not labels[0].startswith("stay: ") or not labels[1].startswith(
            "field: "):
        raise ValueError("the fleet message's labels are not 'stay: ...' and 'field: ...'")
    stays = labels[0][len("stay: "):]
    fields = labels[1][len("field: "):]
    return (tuple(stays.split(",")) if stays else ()), tuple(fields.split(","))


def health_suffix(stay_topic: str) -> bool:
    """Whether ``stay_topic`` (what follows ``<stay>/``) is one of the health topics."""
    return bool(_HEALTH.match(stay_topic))


def node_topics(namespace: str, stays: tuple[str, ...], modes: tuple[str, ...]
                ) -> dict[str, str]:
    """Every topic (full name -> type) a node in ``namespace`` with these stays publishes,
    a stay's health topics for the model's ``modes`` (v1, w1, ...) included."""
    out = {output_topic(namespace, FLEET_TOPIC): FLEET_TYPE,
           output_topic(namespace, ALERTS_TOPIC): ALERTS_TYPE,
           DIAGNOSTICS_TOPIC: DIAGNOSTICS_TYPE}
    for stay in stays:
        for suffix in OUTPUT_TOPICS:
            out[output_topic(namespace, f"{stay}/{suffix}")] = FLOAT_TYPE
        for pattern in HEALTH_TOPICS:
            for label in (modes if "{label}" in pattern else ("",)):
                out[output_topic(namespace, f"{stay}/{pattern.format(label=label)}")] = FLOAT_TYPE
    return out
