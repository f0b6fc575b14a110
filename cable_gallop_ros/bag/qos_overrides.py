"""``--qos-profile-overrides-path``: per-topic subscription QoS as ``ros2 bag record`` takes it.

The file maps a topic name to a profile with the keys of ros2bag's parser
(``ros2bag.api.interpret_dict_as_qos_profile``): ``history`` (keep_last, keep_all,
system_default), ``depth``, ``reliability`` (reliable, best_effort, system_default,
best_available), ``durability`` (volatile, transient_local, system_default,
best_available), ``liveliness`` (automatic, manual_by_topic, system_default,
best_available), ``deadline`` / ``lifespan`` / ``liveliness_lease_duration`` as
``{sec, nsec}`` (0 0 = unspecified), ``avoid_ros_namespace_conventions``. Missing keys
take rclpy's QoSProfile defaults (reliable, volatile, keep last when only a depth is
given). The override is what the recorder subscribes with; the bag still records what
the publishers offered (rosbag2 does the same). Everything is checked before recording
starts, each error one line naming the topic and key. No ROS here: the profile is rmw
enum values and nanoseconds, turned into an rclpy QoSProfile by the recorder.
"""

from __future__ import annotations

from pathlib import Path

from ..files import FileInputError, load_yaml, read_text, shown
from . import BagError
from .encoding import POLICY_VALUES

_POLICIES = ("history", "reliability", "durability", "liveliness")
_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")
_KEYS = (*_POLICIES, "depth", *_DURATIONS, "avoid_ros_namespace_conventions")
#: rclpy QoSProfile's defaults for keys a profile leaves out (rmw enum values)
DEFAULTS = {"reliability": 1, "durability": 2, "liveliness": 0}
MAX_DEPTH = 1 << 31  # rmw's depth is a size_t; past this it is a typo


def _policy(topic: str, key: str, value) -> int:
    names = [n for n in POLICY_VALUES[key] if n != "unknown"]
    if not isinstance(value, str) or value.lower() not in names:
        raise BagError(f"QoS override of {topic}: {key} {shown(value)} is not one of "
                       f"{', '.join(names)}")
    return POLICY_VALUES[key][value.lower()]


def _duration_ns(topic: str, key: str, value) -> int:
    if not isinstance(value, dict) or set(value) != {"sec", "nsec"}:
        raise BagError(f"QoS override of {topic}: {key} must be {{sec: S, nsec: N}} (both, "
                       f"as ros2 bag takes it), got {shown(value)}")
    sec, nsec = value["sec"], value["nsec"]
    if not all(isinstance(v, int) and not isinstance(v, bool) for v in (sec, nsec)):
        raise BagError(f"QoS override of {topic}: {key} sec and nsec must be integers, got "
                       f"{shown(value)}")
    total = sec * 1_000_000_000 + nsec
    if sec < 0 or nsec < 0 or total >= 1 << 63:
        raise BagError(f"QoS override of {topic}: {key} {shown(value)} is negative or past "
                       "the largest duration")
    return total


def parse_qos_overrides(document, where: str = "QoS overrides") -> dict[str, dict]:
    """Per-topic profiles from the loaded YAML ``document``.

    Returns: {topic: {"history", "depth", "reliability", "durability", "liveliness"
    (rmw enum values), "deadline", "lifespan", "liveliness_lease_duration" [ns],
    "avoid_ros_namespace_conventions"}}.

    Raises:
        BagError: not a mapping of topics to profiles, an unknown key or policy name, a
            negative or non-integer depth or duration, no history and no depth.
    """
    if document is None:
        return {}
    if not isinstance(document, dict):
        raise BagError(f"{where}: expected a mapping of topic names to QoS profiles, got "
                       f"{type(document).__name__}")
    out: dict[str, dict] = {}
    for topic, profile in document.items():
        if not isinstance(topic, str) or not topic.startswith("/"):
            raise BagError(f"{where}: topic {shown(topic)} is not a full topic name "
                           "(/name)")
        if not isinstance(profile, dict):
            raise BagError(f"QoS override of {topic}: expected a mapping of policies, got "
                           f"{shown(profile)}")
        unknown = [k for k in profile if k not in _KEYS]
        if unknown:
            raise BagError(f"QoS override of {topic}: unexpected key {shown(unknown[0])} (use "
                           f"{', '.join(_KEYS)})")
        result: dict = dict(DEFAULTS)
        for key in _POLICIES:
            if key in profile:
                result[key] = _policy(topic, key, profile[key])
        if "depth" in profile:
            depth = profile["depth"]
            if not isinstance(depth, int) or isinstance(depth, bool) or not (
                    0 <= depth < MAX_DEPTH):
                raise BagError(f"QoS override of {topic}: depth {shown(depth)} is not a "
                               "non-negative integer")
            result["depth"] = depth
        if "history" not in result:
            if "depth" not in result:
                raise BagError(f"QoS override of {topic}: give history and/or depth (as "
                               "rclpy's QoSProfile requires)")
            result["history"] = POLICY_VALUES["history"]["keep_last"]
        if result["history"] == POLICY_VALUES["history"]["keep_last"] and not result.get(
                "depth"):
            raise BagError(f"QoS override of {topic}: history keep_last needs a depth of at "
                           "least 1")
        result.setdefault("depth", 0)
        for key in _DURATIONS:
            result[key] = _duration_ns(topic, key, profile[key]) if key in profile else 0
        avoid = profile.get("avoid_ros_namespace_conventions", False)
        if not isinstance(avoid, bool):
            raise BagError(f"QoS override of {topic}: avoid_ros_namespace_conventions "
                           f"{shown(avoid)} is not true or false")
        result["avoid_ros_namespace_conventions"] = avoid
        out[topic] = result
    return out


def load_qos_overrides(path: str | Path) -> dict[str, dict]:
    """The overrides file ``path`` read and checked (see :func:`parse_qos_overrides`).

    Raises:
        BagError: unreadable, not YAML, or not valid overrides; one line.
    """
    try:
        document = load_yaml(read_text(path, "QoS profile overrides"), path)
    except FileInputError as exc:
        raise BagError(str(exc)) from None
    return parse_qos_overrides(document, str(path))
