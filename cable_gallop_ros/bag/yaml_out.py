"""YAML written in the block layout of yaml-cpp's emitter, which rosbag2 writes with.

rosbag2 (C++) serialises its metadata and QoS profiles with yaml-cpp; writing the same
layout keeps our ``metadata.yaml``, the MCAP ``rosbag2`` metadata record and the
channels' ``offered_qos_profiles`` byte-comparable with a bag of ``ros2 bag record``:
mappings in insertion order, a sequence under a key indented by two with ``- `` items,
a mapping inside an item continuing after its dash, ``[]`` / ``{}`` for empty
containers, ``~`` for null, ``""`` for an empty string. Any string that a YAML reader
would not read back as that same string (``true``, ``5``, ``a: b``, leading spaces, control
characters) is double-quoted. No ROS, no I/O.
"""

from __future__ import annotations

import functools
import json
import re

import yaml

_PLAIN = re.compile(r"[A-Za-z0-9_/.~+-][A-Za-z0-9_/.:+-]*")
# Plain for sure: starting with a letter or "/" it is no number, and it is not one of YAML
# 1.1's booleans or nulls (a quick path: a folder of 10 000 split files lists 10 000 names)
_SURELY_PLAIN = re.compile(r"[A-Za-z/][A-Za-z0-9_/.+-]*")
_WORDS = {"y", "n", "yes", "no", "on", "off", "true", "false", "null"}


@functools.lru_cache(maxsize=1024)
def _reads_back(text: str) -> bool:
    try:
        return yaml.safe_load(text) == text
    except yaml.YAMLError:
        return False


def _scalar(value) -> str:
    if value is None:
        return "~"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    text = str(value)
    if _SURELY_PLAIN.fullmatch(text) and text.lower() not in _WORDS:
        return text
    if _PLAIN.fullmatch(text) and not text.endswith(":") and _reads_back(text):
        return text
    return json.dumps(text)  # JSON's escapes are valid in a YAML double-quoted scalar


def _is_container(value) -> bool:
    return isinstance(value, (dict, list, tuple)) and len(value) > 0


def _lines(value, indent: int) -> list[str]:
    """The lines of a non-empty mapping or sequence, each starting ``indent`` spaces in."""
    pad = " " * indent
    out: list[str] = []
    if isinstance(value, dict):
        for key, item in value.items():
            head = f"{pad}{_scalar(key)}:"
            if isinstance(item, dict) and item:
                out.append(head)
                out.extend(_lines(item, indent + 2))
            elif isinstance(item, (list, tuple)) and item:
                out.append(head)
                out.extend(_lines(item, indent + 2))
            else:
                out.append(f"{head} {_inline(item)}")
        return out
    for item in value:
        if _is_container(item):
            inner = _lines(item, indent + 2)
            out.append(f"{pad}- {inner[0][indent + 2:]}")
            out.extend(inner[1:])
        else:
            out.append(f"{pad}- {_inline(item)}")
    return out


def _inline(value) -> str:
    if isinstance(value, dict):
        return "{}"
    if isinstance(value, (list, tuple)):
        return "[]"
    return _scalar(value)


def dump(value) -> str:
    """``value`` (dicts, lists, str, int, bool, None) as yaml-cpp's ``YAML::Dump`` writes it:
    no trailing newline (an empty container or a scalar on one line)."""
    if not _is_container(value):
        return _inline(value)
    return "\n".join(_lines(value, 0))
