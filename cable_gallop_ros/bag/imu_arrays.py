"""The accelerometers (sensor_msgs/msg/Imu) of an MCAP bag read in bulk, as arrays.

:func:`.reading.read_bag` hands out one message at a time and
:func:`.encoding.decode_imu` decodes it with struct: about 0.2 M messages/s. An Imu's
CDR has a fixed layout once its frame_id's length is known (header stamp sec/nanosec,
frame_id, then 37 doubles 8-aligned: orientation 4 + 9 covariance, angular velocity
3 + 9, linear acceleration 3 + 9), so a chunk's runs of message records of one size
(:func:`.arrays.chunk_items`, the wind's bulk reader's) are viewed as structured numpy
arrays and their stamps and accelerations taken in one step. A record of the run whose
layout differs (another frame_id length, big-endian CDR, a damaged payload) and every
record outside a run go through :func:`.encoding.decode_imu`, so a payload decodes to
the same numbers, or is refused, exactly as on the streaming path.

Messages of every other type are handed to the caller one at a time, in file order.
The walk over the file's records is :class:`.reading.FileScan`'s, so the same damage
gives the same losses in the :class:`.reading.ReadReport` (``test/test_imu_arrays.py``
holds both readers equal on the bundled bags and on damaged, truncated, gapped and
jittered ones).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import BagError
from .arrays import ChunkConsumer, chunk_items
from .encoding import IMU_TYPE, decode_imu
from .reading import (
    FAR_FUTURE_NS,
    BagMessage,
    FileScan,
    ReadReport,
    scan_bag,
)

_OTHER, _UNKNOWN = -1, -2  # channel codes besides an Imu topic's index
_CDR_LE_WORD = 0x00000100  # the 4 CDR header bytes of little endian, read as <u4
_PAYLOAD = 31  # record head (opcode, length) + channel, sequence, log and publish time
_HEAD = 16  # CDR header, stamp sec and nanosec, frame_id length
_DOUBLES = 37
_ACCELERATION = 25  # index of linear_acceleration.x among the doubles
NS_PER_S = 1_000_000_000
# Records a run needs to take the array path: shorter runs (a 2 Hz accelerometer between
# the wind's messages) cost less one at a time than numpy's set-up per run.
_MIN_RUN = 16


@functools.lru_cache(maxsize=64)
def _run_dtype(record_size: int) -> np.dtype:
    """Message records of ``record_size`` bytes: the record head and, when the payload
    holds it, the Imu's CDR header, stamp and frame_id length."""
    names = ["opcode", "length", "channel", "log_time", "publish_time"]
    formats = ["u1", "<u8", "<u2", "<u8", "<u8"]
    offsets = [0, 1, 9, 15, 23]
    if record_size - _PAYLOAD >= _HEAD:
        names += ["cdr", "sec", "nanosec", "frame_length"]
        formats += ["<u4", "<i4", "<u4", "<u4"]
        offsets += [_PAYLOAD, _PAYLOAD + 4, _PAYLOAD + 8, _PAYLOAD + 12]
    return np.dtype({"names": names, "formats": formats, "offsets": offsets,
                     "itemsize": record_size})


@functools.lru_cache(maxsize=64)
def _layout(record_size: int, frame_length: int) -> np.dtype | None:
    """The frame_id's terminating byte and linear_acceleration of little-endian Imu
    records of ``record_size`` bytes whose frame_id (with its nul) has ``frame_length``
    bytes; None where :func:`.encoding.decode_imu` would refuse that layout."""
    end = _HEAD + frame_length  # end of frame_id in the payload
    start = 4 + (-(-(end - 4) // 8)) * 8  # the doubles are 8-aligned after the CDR header
    if frame_length < 1 or start + 8 * _DOUBLES > record_size - _PAYLOAD:
        return None
    return np.dtype({"names": ["nul", "acceleration"], "formats": ["u1", ("<f8", (3,))],
                     "offsets": [_PAYLOAD + end - 1,
                                 _PAYLOAD + start + 8 * _ACCELERATION],
                     "itemsize": record_size})


def _parse_chunk(buf: bytes) -> list:
    return chunk_items(buf, _run_dtype, _MIN_RUN)


@dataclass
class ImuArrays:
    """The decoded Imu messages of a bag, per topic in file order.

    Attributes:
        stamps: topic -> header stamps [ns] (int64).
        acceleration: topic -> linear_acceleration [m/s^2], shape (3, k).
        frames: topic -> the frame_id of its first decoded message (topics in the order
            of their first decoded message; a topic none of whose messages decodes is
            absent).
        undecodable: Imu messages that did not decode (counted, skipped).
    """

    stamps: dict[str, np.ndarray]
    acceleration: dict[str, np.ndarray]
    frames: dict[str, str]
    undecodable: int = 0


class _ImuReader(ChunkConsumer):
    """State of one bulk read: channel codes, the report and the arrays per topic."""

    def __init__(self, report: ReadReport, other: Callable[[BagMessage], None]) -> None:
        self.report, self.other = report, other
        self.scan: FileScan | None = None
        # channel id -> index of its Imu topic, _OTHER or _UNKNOWN (ids are uint16)
        self.code = np.full(1 << 16, _UNKNOWN, dtype=np.int32)
        self.topics: list[str] = []
        self.index: dict[str, int] = {}
        self.parts: list[list[tuple[np.ndarray, np.ndarray]]] = []
        self.pending: list[tuple[list[int], list[tuple[float, float, float]]]] = []
        self.frames: dict[str, str] = {}
        self.undecodable = 0
        self.last_time = -1  # carried across the files of a bag, as read_bag does

    def _define(self, channel_id: int, topic: str, type_name: str) -> None:
        if type_name != IMU_TYPE:
            self.code[channel_id] = _OTHER
            return
        if topic not in self.index:
            self.index[topic] = len(self.topics)
            self.topics.append(topic)
            self.parts.append([])
            self.pending.append(([], []))
        self.code[channel_id] = self.index[topic]

    def _single(self, channel_id: int, log_time: int, publish_time: int, data) -> None:
        """A message outside a run: :func:`.reading.read_bag`'s rules, one at a time."""
        code = int(self.code[channel_id])
        report = self.report
        if code == _UNKNOWN:
            report.orphaned += 1
            return
        if log_time >= FAR_FUTURE_NS:
            report.far_future += 1
            return
        if log_time < self.last_time:
            report.non_monotonic += 1
        self.last_time = log_time
        report.messages += 1
        if code == _OTHER:
            topic, type_name = self.scan.channels[channel_id]
            self.other(BagMessage(topic, type_name, log_time, publish_time, data))
            return
        try:
            imu = decode_imu(data)
        except BagError:
            self.undecodable += 1
            return
        stamps, values = self.pending[code]
        stamps.append(imu.stamp_ns)
        values.append(imu.acceleration)
        self.frames.setdefault(self.topics[code], imu.frame_id)

    def _run(self, run: np.ndarray) -> None:
        """A run of records of one size: the same rules on arrays."""
        report = self.report
        code = self.code[run["channel"]]
        known = code != _UNKNOWN
        report.orphaned += int(np.count_nonzero(~known))
        far = known & (run["log_time"] >= np.uint64(FAR_FUTURE_NS))
        if far.any():  # skipped before the cast: int64 would wrap them negative
            report.far_future += int(np.count_nonzero(far))
            known &= ~far
        if not known.all():
            code, run = code[known], run[known]
        if not len(run):
            return
        times = run["log_time"].astype(np.int64)
        report.non_monotonic += (int(times[0]) < self.last_time) + int(
            np.count_nonzero(times[1:] < times[:-1]))
        self.last_time = int(times[-1])
        report.messages += len(run)
        imu = code >= 0
        if not imu.all():
            for k in np.flatnonzero(~imu).tolist():
                topic, type_name = self.scan.channels[int(run["channel"][k])]
                self.other(BagMessage(topic, type_name, int(times[k]),
                                      int(run["publish_time"][k]), _payload(run, k)))
            code, run = code[imu], run[imu]
            if not len(run):
                return
        stamps, acceleration, ok = self._decode(run)
        if not ok.all():
            code = np.where(ok, code, _OTHER)
        if code[0] == code[-1] and (code == code[0]).all():
            order = [int(code[0])]  # the usual run: one sensor, every payload decoded
        else:
            present, first = np.unique(code, return_index=True)
            order = present[np.argsort(first)].tolist()
        for topic_code in order:
            if topic_code < 0:
                continue
            mine = code == topic_code
            self._flush(topic_code)
            if len(order) == 1:
                self.parts[topic_code].append((stamps, acceleration))
            else:
                self.parts[topic_code].append((stamps[mine], acceleration[mine]))
            topic = self.topics[topic_code]
            if topic not in self.frames:
                k = int(np.argmax(mine))
                self.frames[topic] = decode_imu(_payload(run, k)).frame_id

    def _decode(self, run: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(stamps [ns], accelerations (k, 3), decoded) of a run of Imu records: the
        records of the run's usual layout as arrays, the others by decode_imu."""
        count = len(run)
        stamps = np.zeros(count, np.int64)
        acceleration = np.zeros((count, 3))
        fast = np.zeros(count, bool)
        size = run.dtype.itemsize
        if "cdr" in run.dtype.names:
            little = run["cdr"] == _CDR_LE_WORD
            if little.any():
                frame_length = int(run["frame_length"][int(np.argmax(little))])
                layout = _layout(size, frame_length)
                if layout is not None:
                    fields = run.view(layout)
                    fast = little & (run["frame_length"] == frame_length) & (
                        fields["nul"] == 0)
                    stamps = (run["sec"].astype(np.int64) * NS_PER_S
                              + run["nanosec"].astype(np.int64))
                    acceleration = np.array(fields["acceleration"])
        ok = fast.copy()
        for k in np.flatnonzero(~fast).tolist():
            try:
                imu = decode_imu(_payload(run, k))
            except BagError:
                self.undecodable += 1
                continue
            stamps[k] = imu.stamp_ns
            acceleration[k] = imu.acceleration
            ok[k] = True
        return stamps, acceleration, ok

    def _flush(self, topic_code: int) -> None:
        """Move the topic's messages decoded one at a time into its parts (file order)."""
        stamps, values = self.pending[topic_code]
        if stamps:
            self.parts[topic_code].append((np.array(stamps, dtype=np.int64),
                                           np.array(values, dtype=float).reshape(-1, 3)))
            self.pending[topic_code] = ([], [])

    def take(self) -> ImuArrays:
        stamps, acceleration = {}, {}
        for topic in self.frames:
            code = self.index[topic]
            self._flush(code)
            parts = self.parts[code]
            stamps[topic] = np.concatenate([p[0] for p in parts])
            acceleration[topic] = np.concatenate([p[1] for p in parts]).T
        return ImuArrays(stamps, acceleration, dict(self.frames), self.undecodable)


def _payload(run: np.ndarray, k: int) -> bytes:
    """The CDR payload of record ``k`` of a run."""
    return run[k:k + 1].tobytes()[_PAYLOAD:]


def read_imu_arrays(path: str | Path, report: ReadReport,
                    other: Callable[[BagMessage], None]) -> ImuArrays:
    """Every Imu message of the bag ``path`` decoded into arrays; every other message
    handed to ``other`` in file order.

    The same stamps, accelerations, frames and undecodable messages as
    :func:`.reading.read_bag` with :func:`.encoding.decode_imu`, and the same report.

    Args:
        path: the bag: an MCAP file or a rosbag2 folder (see :func:`.reading.bag_files`).
        report: filled as :func:`.reading.read_bag` fills it.
        other: called with each message that is not a sensor_msgs/msg/Imu.

    Raises:
        BagError: missing, empty or non-MCAP file, a folder that is not a bag.
    """
    reader = _ImuReader(report, other)
    for scan in scan_bag(path, report):
        reader.start(scan)
        for items in scan.records(_parse_chunk):
            reader.apply(items)
    return reader.take()
