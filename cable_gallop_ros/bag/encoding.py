"""CDR of the messages the project writes, their ros2msg definitions, and offered QoS.

No ROS import: CDR (little endian, decoded in either byte order) for the few types the
project writes without rclpy (std_msgs Float64, Float32, String and Float64MultiArray,
diagnostic_msgs/DiagnosticArray, an accelerometer's sensor_msgs/Imu, a load cell's
geometry_msgs/WrenchStamped) is encoded here;
other types come pre-serialised (the node's inputs, rclpy's serializer). The
``offered_qos_profiles`` channel metadata of rosbag2 is written and read here too. No
MCAP library either: this is all the node needs when it does not record.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ..files import FileInputError, load_yaml
from . import BagError, yaml_out

_SEPARATOR = "=" * 80 + "\n"
_TIME = "int32 sec\nuint32 nanosec\n"
# ros2msg definitions of the types the project writes without ROS (the .msg fields,
# dependencies appended as rosbag2 does; test_bag.py checks them against
# interfaces.message_definition, which `record` uses for every other type).
MESSAGE_DEFINITIONS = {
    "std_msgs/msg/Float64": "float64 data\n",
    "std_msgs/msg/Float32": "float32 data\n",
    "std_msgs/msg/String": "string data\n",
    "std_msgs/msg/Float64MultiArray": "MultiArrayLayout layout\nfloat64[] data\n"
    + _SEPARATOR + "MSG: std_msgs/MultiArrayLayout\nMultiArrayDimension[] dim\n"
    "uint32 data_offset\n" + _SEPARATOR + "MSG: std_msgs/MultiArrayDimension\n"
    "string label\nuint32 size\nuint32 stride\n",
    "rosgraph_msgs/msg/Clock": "builtin_interfaces/Time clock\n" + _SEPARATOR
    + "MSG: builtin_interfaces/Time\n" + _TIME,
    # rosbag2's order: the types used, sorted, each followed by the ones it uses.
    "diagnostic_msgs/msg/DiagnosticArray": "std_msgs/Header header\n"
    "DiagnosticStatus[] status\n" + _SEPARATOR
    + "MSG: diagnostic_msgs/DiagnosticStatus\nbyte OK=0\nbyte WARN=1\nbyte ERROR=2\n"
    "byte STALE=3\nbyte level\nstring name\nstring message\nstring hardware_id\n"
    "KeyValue[] values\n" + _SEPARATOR
    + "MSG: diagnostic_msgs/KeyValue\nstring key\nstring value\n" + _SEPARATOR
    + "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n" + _SEPARATOR
    + "MSG: builtin_interfaces/Time\n" + _TIME,
    # An accelerometer's readings (cable health from vibration); the same layout.
    "sensor_msgs/msg/Imu": "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\n"
    "float64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\n"
    "float64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\n"
    "float64[9] linear_acceleration_covariance\n" + _SEPARATOR
    + "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
    + _SEPARATOR + "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
    + _SEPARATOR + "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
    + _SEPARATOR + "MSG: builtin_interfaces/Time\n" + _TIME,
}
# A load cell's readings (the cable force): the force in wrench.force, torque zero.
MESSAGE_DEFINITIONS["geometry_msgs/msg/WrenchStamped"] = (
    "std_msgs/Header header\nWrench wrench\n" + _SEPARATOR
    + "MSG: geometry_msgs/Wrench\nVector3 force\nVector3 torque\n"
    + _SEPARATOR + "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
    + _SEPARATOR + "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
    + _SEPARATOR + "MSG: builtin_interfaces/Time\n" + _TIME)
IMU_TYPE = "sensor_msgs/msg/Imu"
WRENCH_TYPE = "geometry_msgs/msg/WrenchStamped"

# rmw's "infinite" duration (RMW_DURATION_INFINITE, INT64_MAX ns) as Jazzy's rosbag2
# writes it in offered_qos_profiles; Foxy-era bags hold Fast DDS's {2147483647, 4294967295}.
INFINITE_DURATION = {"sec": 9223372036, "nsec": 854775807}

# rmw's policy enum values and the names rosbag2 metadata version 9 writes for them
# (rmw_qos_*_policy_to_str; "unknown" where rmw has no name).
POLICY_NAMES = {
    "history": {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"},
    "reliability": {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown",
                    4: "best_available"},
    "durability": {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown",
                   4: "best_available"},
    "liveliness": {0: "system_default", 1: "automatic", 3: "manual_by_topic", 4: "unknown",
                   5: "best_available"},
}
POLICY_VALUES = {policy: {name: value for value, name in names.items()}
                 for policy, names in POLICY_NAMES.items()}


def policy_value(policy: str, value) -> int:
    """The rmw enum value of a QoS policy written either way rosbag2 has written it: the
    name of version 9 ("reliable") or the number of versions 4-8 (1).

    Raises:
        ValueError: neither a known name nor an integer.
    """
    if isinstance(value, bool):
        raise ValueError(f"{policy} {value!r} is not a policy")
    if isinstance(value, int):
        return value
    if isinstance(value, str):
        if value.strip().isdigit():
            return int(value)
        if value in POLICY_VALUES[policy]:
            return POLICY_VALUES[policy][value]
    raise ValueError(f"{policy} {value!r} is not one of {', '.join(POLICY_VALUES[policy])}")


def qos_profile(depth: int, reliability: int, durability: int, history: int = 1,
                liveliness: int = 1, deadline=None, lifespan=None,
                liveliness_lease_duration=None,
                avoid_ros_namespace_conventions: bool = False) -> dict:
    """One offered QoS profile as Jazzy's rosbag2 records it (metadata version 9): the
    policies given as rmw enum values (reliability 1 reliable / 2 best effort, durability
    1 transient local / 2 volatile, history 1 keep last, 3 unknown as discovery reports a
    remote publisher's) and written by name; durations {"sec", "nsec"}, default infinite.
    """
    return {
        "history": POLICY_NAMES["history"][int(history)], "depth": int(depth),
        "reliability": POLICY_NAMES["reliability"][int(reliability)],
        "durability": POLICY_NAMES["durability"][int(durability)],
        "deadline": dict(deadline or INFINITE_DURATION),
        "lifespan": dict(lifespan or INFINITE_DURATION),
        "liveliness": POLICY_NAMES["liveliness"][int(liveliness)],
        "liveliness_lease_duration": dict(liveliness_lease_duration or INFINITE_DURATION),
        "avoid_ros_namespace_conventions": bool(avoid_ros_namespace_conventions),
    }


def qos_profiles_yaml(profiles: list[dict]) -> str:
    """The ``offered_qos_profiles`` channel metadata: rosbag2's YAML list of profiles, laid
    out as its yaml-cpp writes it (``[]`` for none)."""
    return yaml_out.dump(list(profiles))


QOS_PROFILES = {
    "sensor": qos_profiles_yaml([qos_profile(depth=50, reliability=2, durability=2)]),
    "reliable": qos_profiles_yaml([qos_profile(depth=10, reliability=1, durability=2)]),
    "latched": qos_profiles_yaml([qos_profile(depth=1, reliability=1, durability=1)]),
}

_CDR_LE = b"\x00\x01\x00\x00"
_CDR_BE = b"\x00\x00\x00\x00"


# ---------------------------------------------------------------------------
# CDR of scalar std_msgs


def encode_float64(value: float) -> bytes:
    """CDR (little endian) of std_msgs/msg/Float64."""
    return _CDR_LE + struct.pack("<d", value)


def encode_float32(value: float) -> bytes:
    """CDR (little endian) of std_msgs/msg/Float32."""
    return _CDR_LE + struct.pack("<f", value)


def encode_string(text: str) -> bytes:
    """CDR (little endian) of std_msgs/msg/String."""
    out = _CdrWriter()
    out.string(text)
    return out.data()


class _CdrWriter:
    """Little-endian CDR with alignment relative to the end of the 4-byte header."""

    def __init__(self) -> None:
        self.parts: list[bytes] = [_CDR_LE]
        self.size = 0

    def _align(self, n: int) -> None:
        pad = -self.size % n
        if pad:
            self.parts.append(b"\x00" * pad)
            self.size += pad

    def _put(self, fmt: str, value, n: int) -> None:
        self._align(n)
        self.parts.append(struct.pack(fmt, value))
        self.size += n

    def uint8(self, value: int) -> None:
        self._put("<B", value, 1)

    def int32(self, value: int) -> None:
        self._put("<i", value, 4)

    def uint32(self, value: int) -> None:
        self._put("<I", value, 4)

    def string(self, text: str) -> None:
        raw = text.encode("utf-8") + b"\x00"
        pad = -self.size % 4  # the length's alignment, inline: /diagnostics has thousands
        self.parts.append(b"\x00" * pad + struct.pack("<I", len(raw)) + raw)
        self.size += pad + 4 + len(raw)

    def float64s(self, values) -> None:
        raw = struct.pack(f"<{len(values)}d", *values)
        self._align(8)
        self.parts.append(raw)
        self.size += len(raw)

    def data(self) -> bytes:
        return b"".join(self.parts)


class Float64MultiArrayEncoder:
    """CDR (little endian) of std_msgs/msg/Float64MultiArray messages of one layout
    (``length`` values, the first ``data_offset`` of them before the array the dimensions
    describe): the layout is encoded once, so that each message costs one copy of its data
    (the fleet message of a thousand stays has a 9 KB label).

    Args:
        dimensions: (label, size, stride) of each MultiArrayDimension.
        length: the number of values of every message.
        data_offset: MultiArrayLayout.data_offset, values ahead of the array.
    """

    def __init__(self, dimensions: Sequence[tuple[str, int, int]], length: int,
                 data_offset: int = 0) -> None:
        if not 0 <= data_offset <= length:
            raise ValueError(f"data_offset {data_offset} outside 0..{length}")
        out = _CdrWriter()
        out.uint32(len(dimensions))
        for label, size, stride in dimensions:
            out.string(label)
            out.uint32(size)
            out.uint32(stride)
        out.uint32(data_offset)
        out.uint32(length)
        out._align(8)
        self._head = out.data()
        self.length = length

    def encode(self, values: Sequence[float] | np.ndarray) -> bytes:
        """The message holding ``values`` (``length`` floats)."""
        data = np.ascontiguousarray(values, dtype="<f8")
        if data.size != self.length:
            raise ValueError(f"this layout holds {self.length} values, got {data.size}")
        return self._head + data.tobytes()


def encode_float64_multi_array(dimensions: Sequence[tuple[str, int, int]],
                               values: Sequence[float] | np.ndarray,
                               data_offset: int = 0) -> bytes:
    """CDR (little endian) of one std_msgs/msg/Float64MultiArray.

    Args:
        dimensions: (label, size, stride) of each MultiArrayDimension.
        values: the data, any sequence of floats (the first ``data_offset`` ahead of the
            array).
        data_offset: MultiArrayLayout.data_offset.
    """
    values = np.ascontiguousarray(values, dtype="<f8").ravel()
    return Float64MultiArrayEncoder(dimensions, values.size, data_offset).encode(values)


def encode_diagnostic_array(stamp_ns: int, statuses) -> bytes:
    """CDR (little endian) of diagnostic_msgs/msg/DiagnosticArray.

    Args:
        stamp_ns: header stamp [ns]; frame_id is empty.
        statuses: (level, name, message, hardware_id, [(key, value), ...]) each, in the
            field order of DiagnosticStatus (e.g. :class:`status.Status`).
    """
    statuses = list(statuses)
    encoder = DiagnosticArrayEncoder(stamp_ns, len(statuses))
    for status in statuses:
        encoder.add(status)
    return encoder.data()


class DiagnosticArrayEncoder:
    """A diagnostic_msgs/msg/DiagnosticArray encoded one status at a time (the node
    encodes a large fleet's array in slices between its input callbacks).

    Args:
        stamp_ns: header stamp [ns]; frame_id is empty.
        count: how many statuses the array has; :meth:`data` refuses any other number.
    """

    def __init__(self, stamp_ns: int, count: int) -> None:
        # One pass into a bytearray, each string's length and bytes cached: an array of a
        # thousand stays holds tens of thousands of strings, most of them repeated (keys,
        # names, levels); in process, 272 stays: 3.8 ms with the writer, 1.9 ms this way.
        self._out = bytearray(_CDR_LE)
        sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
        self._out += struct.pack("<iII", sec, nanosec, 1)  # stamp, frame_id "" (the NUL)
        self._out += b"\x00\x00\x00\x00"  # its NUL and padding to 4
        self._out += _COUNT.pack(count)
        self._count, self._added = count, 0
        if len(_STRINGS) > _STRING_CACHE:
            _STRINGS.clear()  # numbers change: refilled with what repeats

    def add(self, status) -> None:
        """Append one status: (level, name, message, hardware_id, [(key, value), ...])."""
        level, name, message, hardware_id, values = status
        out, put, pack_count = self._out, self._put, _COUNT.pack
        out.extend(_BYTE.pack(level))  # a byte needs no alignment
        put(name)
        put(message)
        put(hardware_id)
        pad = -(len(out) - 4) % 4
        if pad:
            out.extend(_PADS[pad])
        out.extend(pack_count(len(values)))
        for key, value in values:
            put(key)
            put(value)
        self._added += 1

    def _put(self, text: str) -> None:
        body = _STRINGS.get(text)
        if body is None:
            raw = text.encode("utf-8")
            body = _STRINGS[text] = _COUNT.pack(len(raw) + 1) + raw + b"\x00"
        out = self._out
        pad = -(len(out) - 4) % 4
        if pad:
            out.extend(_PADS[pad])
        out.extend(body)

    def data(self) -> bytes:
        """The CDR message; every status announced must have been added."""
        if self._added != self._count:
            raise ValueError(f"{self._added} of {self._count} statuses added")
        return bytes(self._out)


_BYTE, _COUNT = struct.Struct("<B"), struct.Struct("<I")
_PADS = (b"", b"\x00", b"\x00\x00", b"\x00\x00\x00")
_STRINGS: dict[str, bytes] = {}  # the encoded strings of /diagnostics, shared by calls
_STRING_CACHE = 50_000  # entries at most


def _stamp(stamp_ns: int) -> tuple[int, int]:
    """builtin_interfaces/Time (sec, nanosec) of a time [ns]."""
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    if not -(2**31) <= sec < 2**31:
        raise BagError(f"stamp {stamp_ns} ns does not fit builtin_interfaces/Time")
    return sec, nanosec


# Orientation and angular rate "not provided" (REP 145): covariance element 0 is -1.
_NOT_PROVIDED = (-1.0,) + (0.0,) * 8
_IMU_DOUBLES = 37  # orientation 4 + 9, angular velocity 3 + 9, acceleration 3 + 9


class ImuReading(NamedTuple):
    """The fields of a sensor_msgs/msg/Imu that an accelerometer fills.

    Attributes:
        stamp_ns: header stamp [ns since the epoch] (the sample time).
        frame_id: the sensor's frame.
        acceleration: linear_acceleration (x, y, z) [m/s^2] in the sensor frame.
        acceleration_covariance: linear_acceleration_covariance, row major [(m/s^2)^2].
    """

    stamp_ns: int
    frame_id: str
    acceleration: tuple[float, float, float]
    acceleration_covariance: tuple[float, ...]


def encode_imu(stamp_ns: int, frame_id: str, acceleration, acceleration_variance) -> bytes:
    """CDR (little endian) of an accelerometer-only sensor_msgs/msg/Imu: orientation
    (0, 0, 0, 1) and angular velocity zero, both marked "not provided".

    Args:
        stamp_ns: sample time [ns since the epoch].
        frame_id: sensor frame.
        acceleration: (x, y, z) [m/s^2] in the sensor frame.
        acceleration_variance: per-axis noise variance [(m/s^2)^2] (the diagonal of the
            covariance): one number for all axes, or three.
    """
    try:
        variance = [float(v) for v in acceleration_variance]
    except TypeError:  # one number for the three axes
        variance = [float(acceleration_variance)] * 3
    if len(variance) != 3:
        raise BagError("acceleration variance: give one number or three")
    covariance = [variance[0], 0.0, 0.0, 0.0, variance[1], 0.0, 0.0, 0.0, variance[2]]
    out = _CdrWriter()
    sec, nanosec = _stamp(stamp_ns)
    out.int32(sec)
    out.uint32(nanosec)
    out.string(frame_id)
    out.float64s((0.0, 0.0, 0.0, 1.0, *_NOT_PROVIDED, 0.0, 0.0, 0.0, *_NOT_PROVIDED,
                  *(float(a) for a in acceleration), *covariance))
    return out.data()


def _stamped_layout(data: bytes, what: str = "Imu", doubles: int = _IMU_DOUBLES
                    ) -> tuple[str, int, int, int]:
    """(byte order, stamp [ns], end of frame_id, offset of the doubles) of a CDR message
    that is a std_msgs/Header and then ``doubles`` float64 (sensor_msgs/msg/Imu: 37,
    geometry_msgs/msg/WrenchStamped: 6), every length checked.

    Raises:
        BagError: on a short, truncated or malformed payload.
    """
    if len(data) < 16:
        raise BagError(f"{what} payload of {len(data)} bytes is too short")
    header = data[:4]
    if header != _CDR_LE and header != _CDR_BE:
        raise BagError(f"{what} payload has an unknown CDR header {bytes(header).hex()}")
    order = "<" if header == _CDR_LE else ">"
    sec, nanosec, length = struct.unpack_from(order + "iII", data, 4)
    end = 16 + length
    if length < 1 or end > len(data) or data[end - 1] != 0:
        raise BagError(f"{what} payload has a malformed frame_id")
    start = 4 + (-(-(end - 4) // 8)) * 8  # the doubles are 8-aligned after the header
    if start + 8 * doubles > len(data):
        raise BagError(f"{what} payload of {len(data)} bytes is truncated")
    return order, sec * 1_000_000_000 + nanosec, end, start


def decode_imu(data: bytes) -> ImuReading:
    """The accelerometer fields of a CDR sensor_msgs/msg/Imu (either byte order).

    Raises:
        BagError: on a short, truncated or malformed payload.
    """
    data = bytes(data)
    order, stamp_ns, end, start = _stamped_layout(data)
    values = struct.unpack_from(f"{order}{_IMU_DOUBLES}d", data, start)
    return ImuReading(stamp_ns, data[16:end - 1].decode("utf-8", errors="replace"),
                      tuple(values[25:28]), tuple(values[28:37]))


_ACCELERATION_OFFSET = 8 * 25  # linear_acceleration after orientation and angular velocity


def decode_imu_sample(data: bytes) -> tuple[int, float, float, float]:
    """(header stamp [ns], linear_acceleration x, y, z [m/s^2]) of a CDR
    sensor_msgs/msg/Imu: what a node needs per sample, with :func:`decode_imu`'s checks
    and without its copies (about a third of its time).

    Raises:
        BagError: on a short, truncated or malformed payload.
    """
    order, stamp_ns, _, start = _stamped_layout(data)
    x, y, z = struct.unpack_from(order + "3d", data, start + _ACCELERATION_OFFSET)
    return stamp_ns, x, y, z


def encode_wrench_stamped(stamp_ns: int, frame_id: str, force, torque=(0.0, 0.0, 0.0)
                          ) -> bytes:
    """CDR (little endian) of a geometry_msgs/msg/WrenchStamped.

    Args:
        stamp_ns: sample time [ns since the epoch].
        frame_id: sensor frame.
        force: (x, y, z) [N]; torque: (x, y, z) [N m].
    """
    out = _CdrWriter()
    sec, nanosec = _stamp(stamp_ns)
    out.int32(sec)
    out.uint32(nanosec)
    out.string(frame_id)
    out.float64s((*(float(f) for f in force), *(float(t) for t in torque)))
    return out.data()


def decode_wrench_force(data: bytes) -> tuple[int, float, float, float]:
    """(header stamp [ns], wrench.force x, y, z [N]) of a CDR
    geometry_msgs/msg/WrenchStamped (either byte order).

    Raises:
        BagError: on a short, truncated or malformed payload.
    """
    order, stamp_ns, _, start = _stamped_layout(data, "WrenchStamped", 6)
    x, y, z = struct.unpack_from(order + "3d", data, start)
    return stamp_ns, x, y, z


def decode_scalar(data: bytes, type_name: str) -> float:
    """The ``data`` field of a CDR std_msgs Float64 or Float32.

    Raises:
        BagError: on a short or malformed payload.
    """
    fmt = "d" if type_name == "std_msgs/msg/Float64" else "f"
    size = 8 if fmt == "d" else 4
    if len(data) < 4 + size:
        raise BagError(f"{type_name} payload of {len(data)} bytes is too short")
    head = data[:4]
    if head == _CDR_LE:
        return struct.unpack_from("<" + fmt, data, 4)[0]
    if head == _CDR_BE:
        return struct.unpack_from(">" + fmt, data, 4)[0]
    raise BagError(f"{type_name} payload has an unknown CDR header {head.hex()}")


def decode_string(data: bytes) -> str:
    """The ``data`` field of a CDR std_msgs/msg/String."""
    if len(data) < 8 or data[:4] not in (_CDR_LE, _CDR_BE):
        raise BagError("malformed std_msgs/msg/String payload")
    order = "<" if data[:4] == _CDR_LE else ">"
    (length,) = struct.unpack_from(order + "I", data, 4)
    raw = data[8:8 + length]
    if len(raw) != length or not raw.endswith(b"\x00"):
        raise BagError("truncated std_msgs/msg/String payload")
    return raw[:-1].decode("utf-8", errors="replace")



# ---------------------------------------------------------------------------
# Offered QoS of a recorded channel


def offered_qos(metadata: dict[str, str]) -> dict[str, int]:
    """Reliability and durability (rmw enum values) to offer again for a recorded channel.

    As rosbag2 plays: reliable only if every recorded publisher offered reliable,
    transient local only if every one offered it (1 = reliable / transient local,
    2 = best effort / volatile); {} when no profiles were recorded. Policies are read by
    name (metadata version 9) or number (versions 4-8), as rosbag2 reads them.

    Raises:
        BagError: the recorded profiles cannot be read.
    """
    try:
        profiles = load_yaml(metadata.get("offered_qos_profiles", ""), "offered_qos_profiles"
                             ) or []
        reliability = {policy_value("reliability", p["reliability"]) for p in profiles}
        durability = {policy_value("durability", p["durability"]) for p in profiles}
    except FileInputError as exc:
        raise BagError(str(exc)) from None
    except (LookupError, TypeError, ValueError, OverflowError):  # Overflow: a policy of .inf
        raise BagError("offered_qos_profiles is not a list of profiles with reliability "
                       "and durability") from None
    if not profiles:
        return {}
    return {"reliability": 1 if reliability == {1} else 2,
            "durability": 1 if durability == {1} else 2}
