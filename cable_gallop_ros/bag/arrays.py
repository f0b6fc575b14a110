"""The wind of an MCAP bag read in bulk: whole chunks parsed into numpy arrays.

:func:`.reading.read_bag` hands out one message at a time (the node's order, the
streaming replay's input). For archive-scale replay that is most of the cost, so
:func:`read_wind_blocks` parses a chunk's records in *runs*: consecutive message
records of equal size (std_msgs Float64/Float32 payloads are fixed-size CDR) are
viewed as one structured numpy array, their payloads decoded in one step. Records
of another size (schemas, channels, odd payloads) take the slower struct path of
:mod:`.reading`. A chunk is parsed completely before any of it is used, so a damaged
chunk is skipped whole, exactly as :func:`.reading.read_bag` skips it.

Everything :func:`.reading.read_bag` reports is reported the same way (counts, bad
chunks, truncation, orphaned and non-monotonic messages, topics, QoS, metadata),
so a bag gives the same messages and the same losses through either reader
(``test/test_vector_replay.py`` checks it on damaged files).
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import BagError
from .reading import (
    FAR_FUTURE_NS,
    MESSAGE_HEAD,
    OP_CHANNEL,
    OP_MESSAGE,
    OP_SCHEMA,
    RECORD_HEAD,
    FileScan,
    ReadReport,
    chunk_records,
    scan_bag,
)

#: Sensor codes of :class:`WindBlock`.
SPEED, DIRECTION = 0, 1
_NOT_WANTED, _UNKNOWN = -1, -2
_CDR_LE_WORD, _CDR_BE_WORD = 0x00000100, 0x00000000  # the 4 header bytes read as <u4
_MESSAGE_OVERHEAD = 9 + 22  # record head (opcode, length) + channel, sequence, two times
_SCALAR_SIZE = {"std_msgs/msg/Float64": 8, "std_msgs/msg/Float32": 4}
_FIRST_LOOK = 64  # records checked before a run is trusted to go on (then x4 each step)


@dataclass
class WindBlock:
    """Wind messages in file order, as arrays of equal length.

    Attributes:
        time: log time [ns] (int64).
        sensor: SPEED or DIRECTION (int8).
        value: the decoded ``data`` field [m/s or the direction's units] (nan where
            not decoded).
        decoded: False where the payload is not a CDR Float64/Float32 of the topic's
            type (too short, unknown CDR header).
        bytes_read: file offset reached when the block was complete [bytes].
    """

    time: np.ndarray
    sensor: np.ndarray
    value: np.ndarray
    decoded: np.ndarray
    bytes_read: int

    def __len__(self) -> int:
        return len(self.time)


def _run_dtype(record_size: int) -> np.dtype:
    """Message records of ``record_size`` bytes as a structured dtype (overlapping value
    fields: the payload read both little and big endian, as 8 and as 4 bytes)."""
    names = ["opcode", "length", "channel", "log_time"]
    formats = ["u1", "<u8", "<u2", "<u8"]
    offsets = [0, 1, 9, 15]
    data_size = record_size - _MESSAGE_OVERHEAD
    if data_size >= 4:  # room for the CDR header
        names.append("cdr")
        formats.append("<u4")
        offsets.append(31)
    for size, letter in ((8, "d"), (4, "f")):
        if data_size >= 4 + size:
            names += [f"le{size}", f"be{size}"]
            formats += [f"<{letter}", f">{letter}"]
            offsets += [35, 35]
    return np.dtype({"names": names, "formats": formats, "offsets": offsets,
                     "itemsize": record_size})


def chunk_items(buf: bytes, run_dtype: Callable[[int], np.dtype], min_run: int = 4) -> list:
    """A chunk's items in order: ("run", structured array) for each run of at least
    ``min_run`` consecutive message records of one size, viewed with ``run_dtype(record
    size)`` (a dtype with the record head's ``opcode`` at byte 0 and ``length`` at 1), or
    (opcode, fields) as :func:`.reading.chunk_records` gives them for every other record.

    Raises what :func:`.reading.chunk_records` raises on the same damage.
    """
    items = []
    position, end = 0, len(buf)
    while position < end:
        if end - position < 9:
            list(chunk_records(buf[position:]))  # raises struct.error as reading does
        opcode, length = RECORD_HEAD.unpack_from(buf, position)
        size = 9 + length
        last = position + (min_run - 1) * size  # a run's last record at the least
        if (opcode == OP_MESSAGE and length >= 22 and last + size <= end
                and RECORD_HEAD.unpack_from(buf, last) == (opcode, length)):
            run = _run_at(buf, position, size, length, run_dtype(size), min_run)
            if run is not None:
                items.append(("run", run))
                position += len(run) * size
                continue
        if opcode == OP_MESSAGE:
            # As reading.chunk_records reads it (also a malformed short record).
            if position + size > end:
                raise ValueError("record runs past the end of its chunk")
            channel_id, _, log_time, publish_time = MESSAGE_HEAD.unpack_from(
                buf, position + 9)
            items.append((OP_MESSAGE, (channel_id, log_time, publish_time,
                                        buf[position + 31:position + size])))
        else:
            items.extend(chunk_records(buf[position:position + size]))
        position += size
    return items


def _run_at(buf: bytes, position: int, size: int, length: int, dtype: np.dtype,
            min_run: int):
    """The longest run of message records of ``size`` bytes at ``position`` (None if
    shorter than ``min_run`` records: those go the struct path)."""
    available = (len(buf) - position) // size
    look = _FIRST_LOOK
    while True:
        count = min(available, look)
        view = np.frombuffer(buf, dtype=dtype, count=count, offset=position)
        same = (view["opcode"] == OP_MESSAGE) & (view["length"] == length)
        if not same.all():
            count = int(np.argmin(same))
            break
        if count == available:
            break
        look *= 4
    if count < min_run:
        return None
    return np.frombuffer(buf, dtype=dtype, count=count, offset=position)


class _Parts:
    """Pieces of one block being assembled (arrays per run)."""

    def __init__(self) -> None:
        self.time: list[np.ndarray] = []
        self.sensor: list[np.ndarray] = []
        self.value: list[np.ndarray] = []
        self.decoded: list[np.ndarray] = []
        self.count = 0

    def add(self, time, sensor, value, decoded) -> None:
        if len(time):
            self.time.append(time)
            self.sensor.append(sensor)
            self.value.append(value)
            self.decoded.append(decoded)
            self.count += len(time)

    def take(self, bytes_read: int) -> WindBlock:
        def join(parts, dtype):
            return np.concatenate(parts) if parts else np.empty(0, dtype)

        block = WindBlock(join(self.time, np.int64), join(self.sensor, np.int8),
                          join(self.value, float), join(self.decoded, bool), bytes_read)
        self.__init__()
        return block


class ChunkConsumer:
    """What a bulk reader does with a file (:meth:`start`) and with the parsed items of
    its chunks (:meth:`apply`, :func:`chunk_items`): the channels and schemas go to the
    :class:`FileScan`, the messages to the reader's :meth:`_run` (a run of equal records)
    and :meth:`_single`; :meth:`_define` says what a channel is to the reader."""

    scan: FileScan
    code: np.ndarray  # per channel id: the reader's code, UNKNOWN before its definition
    UNKNOWN = _UNKNOWN

    def start(self, scan: FileScan) -> None:
        """Read the file of ``scan`` next (channel ids are the file's own)."""
        self.scan = scan
        self.code[:] = self.UNKNOWN
        for channel_id, (topic, type_name) in scan.channels.items():
            self._define(channel_id, topic, type_name)

    def apply(self, items: list) -> None:
        """Use a parsed chunk: define channels, take its messages."""
        for kind, fields in items:
            if kind == "run":
                self.scan.found_messages += len(fields)
                self._run(fields)
            elif kind == OP_MESSAGE:
                self.scan.found_messages += 1
                self._single(*fields)
            elif kind == OP_CHANNEL:
                topic, type_name = self.scan.define_channel(*fields)
                self._define(fields[0], topic, type_name)
            elif kind == OP_SCHEMA:
                self.scan.define_schema(*fields)

    def _define(self, channel_id: int, topic: str, type_name: str) -> None:
        raise NotImplementedError

    def _run(self, run: np.ndarray) -> None:
        raise NotImplementedError

    def _single(self, channel_id: int, log_time: int, publish_time: int, data) -> None:
        raise NotImplementedError


class _WindReader(ChunkConsumer):
    """State of one bulk read: the file's channels, the report and the block in progress."""

    def __init__(self, report: ReadReport, topics: dict[str, tuple[int, str]]) -> None:
        self.report = report
        self.topics = topics
        self.scan: FileScan | None = None
        # channel id -> SPEED, DIRECTION, _NOT_WANTED or _UNKNOWN (ids are uint16)
        self.code = np.full(1 << 16, _UNKNOWN, dtype=np.int8)
        self.last_time = -1  # carried across the files of a bag, as read_bag does
        self.parts = _Parts()

    def _define(self, channel_id: int, topic: str, type_name: str) -> None:
        self.code[channel_id] = self.topics[topic][0] if topic in self.topics else _NOT_WANTED

    # -- one chunk --------------------------------------------------------------

    def parse_chunk(self, buf: bytes) -> list:
        """The chunk's items in order (see :func:`chunk_items`)."""
        return chunk_items(buf, _run_dtype)

    def _run(self, run: np.ndarray) -> None:
        code = self.code[run["channel"]]
        known = code != _UNKNOWN
        self.report.orphaned += int(np.count_nonzero(~known))
        far = known & (run["log_time"] >= np.uint64(FAR_FUTURE_NS))
        if far.any():  # skipped before the cast: int64 would wrap them negative
            self.report.far_future += int(np.count_nonzero(far))
            known &= ~far
        times = run["log_time"].astype(np.int64)
        if not known.all():
            times, code, run = times[known], code[known], run[known]
        if len(times):
            previous = np.concatenate(([self.last_time], times[:-1]))
            self.report.non_monotonic += int(np.count_nonzero(times < previous))
            self.last_time = int(times[-1])
        wanted = code >= 0
        if not wanted.any():
            return
        if not wanted.all():
            times, code, run = times[wanted], code[wanted], run[wanted]
        if "cdr" in run.dtype.names:
            cdr = run["cdr"]
            little, big = cdr == _CDR_LE_WORD, cdr == _CDR_BE_WORD
        else:  # shorter than a CDR header: nothing decodes
            little = big = np.zeros(len(times), bool)
        sizes = {_SCALAR_SIZE[type_name] for _, type_name in self.topics.values()}
        field = f"le{min(sizes)}"
        if len(sizes) == 1 and field in run.dtype.names and little.all():
            # the usual run: one type, little-endian CDR, every payload long enough
            self.report.messages += len(times)
            self.parts.add(times, code.astype(np.int8), run[field].astype(float),
                           np.ones(len(times), bool))
            return
        value = np.full(len(times), np.nan)
        decoded = np.zeros(len(times), bool)
        for sensor, type_name in {v for v in self.topics.values()}:
            size = _SCALAR_SIZE[type_name]
            mine = code == sensor
            if f"le{size}" not in run.dtype.names or not mine.any():
                continue  # a payload too short for the type: not decoded
            ok_le, ok_be = mine & little, mine & big
            value[ok_le] = run[f"le{size}"][ok_le]
            value[ok_be] = run[f"be{size}"][ok_be]
            decoded |= ok_le | ok_be
        self.report.messages += len(times)
        self.parts.add(times, code.astype(np.int8), value, decoded)

    def _single(self, channel_id: int, log_time: int, publish_time: int, data) -> None:
        """A message outside a run (struct path): the same rules, one at a time."""
        size = _MESSAGE_OVERHEAD + len(data)
        record = bytearray(size)
        record[0] = OP_MESSAGE
        struct.pack_into("<QHIQQ", record, 1, size - 9, channel_id, 0, log_time, 0)
        record[_MESSAGE_OVERHEAD:] = bytes(data)
        self._run(np.frombuffer(bytes(record), dtype=_run_dtype(size)))

def read_wind_blocks(path: str | Path, report: ReadReport, topics: dict[str, tuple[int, str]],
                     block_messages: int = 1 << 18) -> Iterator[WindBlock]:
    """The messages of ``topics`` in file order, in blocks of about ``block_messages``.

    The same messages, values and losses as :func:`.reading.read_bag` with
    :func:`.encoding.decode_scalar` (a payload it would refuse has ``decoded`` False).

    Args:
        path: the bag: an MCAP file or a rosbag2 folder (see :func:`.reading.bag_files`).
        report: filled as :func:`.reading.read_bag` fills it.
        topics: topic -> (SPEED or DIRECTION, its type: std_msgs/msg/Float64 or Float32).
        block_messages: messages per block (memory stays bounded by it).

    Raises:
        BagError: missing, empty or non-MCAP file, a folder that is not a bag.
    """
    for _, type_name in topics.values():
        if type_name not in _SCALAR_SIZE:
            raise BagError(f"bulk reading supports {' and '.join(_SCALAR_SIZE)}, not "
                           f"{type_name}")
    reader = _WindReader(report, topics)
    for scan in scan_bag(path, report):
        reader.start(scan)
        for items in scan.records(reader.parse_chunk):
            reader.apply(items)
            if reader.parts.count >= block_messages:
                yield reader.parts.take(report.bytes_read)
    if reader.parts.count:
        yield reader.parts.take(report.bytes_read)
