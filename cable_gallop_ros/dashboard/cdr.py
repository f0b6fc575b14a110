"""ROS-free CDR decoding of the two messages the dashboard reads whole: the fleet message
(std_msgs/msg/Float64MultiArray) and /diagnostics (diagnostic_msgs/msg/DiagnosticArray).

The live feed subscribes raw (the same bytes go on to Foxglove) and the bag feed reads
recorded CDR, so both decode here (the scalars and String with :mod:`bag.encoding`'s
decode_scalar and decode_string). Every length is checked against what is left of the
payload: a hostile message is a :class:`CdrError`, never a huge allocation.
"""

from __future__ import annotations

import struct
from typing import NamedTuple

import numpy as np

from ..bag import BagError

_HEADERS = {b"\x00\x01\x00\x00": "<", b"\x00\x00\x00\x00": ">"}  # CDR LE, CDR BE


class CdrError(BagError):
    """A payload that is not the message it claims to be."""


class FleetMessage(NamedTuple):
    """A decoded Float64MultiArray: dimension labels, sizes, the array's data (after the
    layout's data_offset) and the values ahead of it (the fleet message's sample time)."""

    labels: tuple[str, ...]
    sizes: tuple[int, ...]
    data: np.ndarray  # float64
    leading: np.ndarray = np.empty(0)  # float64, the data_offset values


class StatusMessage(NamedTuple):
    """One diagnostic_msgs/DiagnosticStatus."""

    level: int
    name: str
    message: str
    hardware_id: str
    values: tuple[tuple[str, str], ...]


class _Reader:
    """Sequential CDR reads, alignment relative to the end of the 4-byte header."""

    def __init__(self, data: bytes, what: str) -> None:
        if len(data) < 4 or bytes(data[:4]) not in _HEADERS:
            raise CdrError(f"{what}: not a CDR payload")
        self.data = memoryview(data)
        self.order = _HEADERS[bytes(data[:4])]
        self.at = 4
        self.what = what

    def _need(self, n: int) -> None:
        if n < 0 or self.at + n > len(self.data):
            raise CdrError(f"{self.what}: truncated payload")

    def align(self, n: int) -> None:
        self.at += -(self.at - 4) % n

    def uint8(self) -> int:
        self._need(1)
        self.at += 1
        return self.data[self.at - 1]

    def uint32(self) -> int:
        self.align(4)
        self._need(4)
        (value,) = struct.unpack_from(self.order + "I", self.data, self.at)
        self.at += 4
        return value

    def int32(self) -> int:
        value = self.uint32()
        return value - (1 << 32) if value >= 1 << 31 else value

    def count(self, item_bytes: int) -> int:
        """A sequence length, refused when its items cannot fit in what is left."""
        n = self.uint32()
        if n * item_bytes > len(self.data) - self.at:
            raise CdrError(f"{self.what}: a sequence of {n} items does not fit the payload")
        return n

    def string(self) -> str:
        n = self.count(1)
        self._need(n)
        raw = bytes(self.data[self.at:self.at + n])
        self.at += n
        if n == 0:
            return ""
        if raw[-1] != 0:
            raise CdrError(f"{self.what}: a string without its terminating NUL")
        return raw[:-1].decode("utf-8", errors="replace")

    def float64s(self) -> np.ndarray:
        n = self.count(8)
        self.align(8)
        self._need(8 * n)
        out = np.frombuffer(self.data, dtype=self.order + "f8", count=n, offset=self.at)
        self.at += 8 * n
        return out.astype(float)


def decode_fleet(data: bytes) -> FleetMessage:
    """Decode a std_msgs/msg/Float64MultiArray.

    Raises:
        CdrError: a payload that is not one.
    """
    r = _Reader(data, "Float64MultiArray")
    labels, sizes = [], []
    for _ in range(r.count(12)):  # label length, size, stride: 12 bytes at least
        labels.append(r.string())
        sizes.append(r.uint32())
        r.uint32()  # stride
    offset = r.uint32()
    values = r.float64s()
    if offset > values.size:
        raise CdrError(f"Float64MultiArray: data_offset {offset} beyond its "
                       f"{values.size} values")
    return FleetMessage(tuple(labels), tuple(sizes), values[offset:], values[:offset])


def decode_diagnostics(data: bytes) -> tuple[int, list[StatusMessage]]:
    """Decode a diagnostic_msgs/msg/DiagnosticArray: (header stamp [ns], statuses).

    Raises:
        CdrError: a payload that is not one.
    """
    r = _Reader(data, "DiagnosticArray")
    sec = r.int32()
    nanosec = r.uint32()
    r.string()  # frame_id
    statuses = []
    for _ in range(r.count(17)):  # level byte and four lengths at least
        level = r.uint8()
        name, message, hardware_id = r.string(), r.string(), r.string()
        values = tuple((r.string(), r.string()) for _ in range(r.count(8)))
        statuses.append(StatusMessage(level, name, message, hardware_id, values))
    return sec * 1_000_000_000 + nanosec, statuses

