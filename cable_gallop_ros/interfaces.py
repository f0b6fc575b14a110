"""Installed ROS 2 message interfaces: strict type names, .msg files, full definitions.

A message type comes from outside (a bag's schema name, a topic type on the graph), so
its name is checked before anything is looked up or imported: ``<pkg>/msg/<Type>``
with identifier-only parts, and ``<pkg>`` an interface package installed here (listed
in the ament index, with the ``.msg`` file in its share folder). Only then may
:func:`ros_tools.message_class` import ``<pkg>.msg``.

Packages are found as ament finds them: the prefixes of ``AMENT_PREFIX_PATH`` (a
sourced /opt/ros or colcon workspace), then this interpreter's prefix, where the ROS 2
wheels put their ``share/`` folders. No ROS import.

:func:`message_definition` builds the ``ros2msg`` schema text as rosbag2 records it:
the type's ``.msg`` file, then every type it uses, depth first in sorted order, each
once, as ``"\\n" + "=" * 80 + "\\nMSG: <pkg>/<Type>\\n" + <its .msg file>``.
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

from .bag import BagError

_NAME = r"[A-Za-z][A-Za-z0-9_]*"
_TYPE_NAME = re.compile(rf"({_NAME})/msg/({_NAME})")  # used with fullmatch
# The type of a field line: "pkg/Type[] name", "Type name", "float64 x" ...
_FIELD_TYPE = re.compile(r"^\s*([A-Za-z0-9_/]+)(?:\[[^\]]*\])?\s+")
PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring"})
SEPARATOR = "=" * 80
_MAX_DEPTH = 50  # nesting deeper than this is a cycle, not a message


class InterfaceError(BagError):
    """A message type name is malformed, or its interface is not installed here."""


def prefixes() -> list[Path]:
    """The install prefixes searched for interface packages, in order."""
    found = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    found.append(Path(sys.prefix))
    return list(dict.fromkeys(found))


def split_type_name(type_name: str) -> tuple[str, str]:
    """(package, type) of ``<pkg>/msg/<Type>``.

    Raises:
        InterfaceError: any other form (a path, dots, another interface kind ...).
    """
    match = _TYPE_NAME.fullmatch(type_name) if isinstance(type_name, str) else None
    if match is None:
        raise InterfaceError(f"{type_name!r} is not a message type name of the form "
                             "package/msg/Type (letters, digits and underscores)")
    return match.group(1), match.group(2)


def share_folder(package: str) -> Path:
    """The share folder of an installed package (registered in the ament index).

    Raises:
        InterfaceError: no prefix has the package.
    """
    if not re.fullmatch(_NAME, package):
        raise InterfaceError(f"{package!r} is not a ROS package name")
    for prefix in prefixes():
        marker = prefix / "share" / "ament_index" / "resource_index" / "packages" / package
        if marker.is_file():
            return prefix / "share" / package
    raise InterfaceError(f"package {package} is not installed here (searched "
                         f"{', '.join(str(p) for p in prefixes())})")


def msg_file(package: str, name: str) -> Path:
    """The installed ``.msg`` file of ``package``'s message ``name``.

    Raises:
        InterfaceError: the package or the file is not installed.
    """
    if not re.fullmatch(_NAME, name):
        raise InterfaceError(f"{name!r} is not a message name")
    path = share_folder(package) / "msg" / f"{name}.msg"
    if not path.is_file():
        raise InterfaceError(f"message type {package}/msg/{name} is not installed here "
                             f"(no {path})")
    return path


def check_installed(type_name: str) -> tuple[str, str]:
    """(package, type) of ``type_name``, checked: well formed and installed.

    Raises:
        InterfaceError: malformed name, or no such installed message.
    """
    package, name = split_type_name(type_name)
    try:
        msg_file(package, name)
    except InterfaceError as exc:
        if str(exc).startswith("message type"):
            raise
        raise InterfaceError(f"message type {type_name} is not installed here: {exc}") from None
    return package, name


def field_types(text: str, package: str) -> list[str]:
    """The non-primitive field types of a .msg text as ``pkg/Type``, sorted, each once
    (a type without a package is of ``package``, as rosidl reads it)."""
    found = set()
    for line in text.splitlines():
        match = _FIELD_TYPE.match(line)
        if match is None or match.group(1) in PRIMITIVE_TYPES:
            continue
        kind = match.group(1)
        if kind.count("/") == 2:  # "pkg/msg/Type" is allowed in field types
            head, _, tail = kind.split("/")
            kind = f"{head}/{tail}"
        found.add(kind if "/" in kind else f"{package}/{kind}")
    return sorted(found)


def message_definition(type_name: str) -> str:
    """The ``ros2msg`` schema text of an installed message, as rosbag2 records it.

    Raises:
        InterfaceError: malformed name, or the message or one it uses is not installed.
    """
    package, name = check_installed(type_name)
    seen: set[str] = set()

    def text_of(pkg: str, msg: str, depth: int) -> str:
        if depth > _MAX_DEPTH:
            raise InterfaceError(f"the definition of {type_name} nests deeper than "
                                 f"{_MAX_DEPTH} levels")
        text = msg_file(pkg, msg).read_text(encoding="utf-8")
        out = [text]
        for dependency in field_types(text, pkg):
            if dependency in seen:
                continue
            seen.add(dependency)
            dep_pkg, _, dep_msg = dependency.partition("/")
            if not (re.fullmatch(_NAME, dep_pkg) and re.fullmatch(_NAME, dep_msg)):
                raise InterfaceError(f"{type_name} uses a field type {dependency!r} that "
                                     "is not package/Type")
            out.append(f"\n{SEPARATOR}\nMSG: {dependency}\n")
            out.append(text_of(dep_pkg, dep_msg, depth + 1))
        return "".join(out)

    return text_of(package, name, 0)
