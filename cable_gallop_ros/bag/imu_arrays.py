"""The accelerometers (sensor_msgs/msg/Imu) and scalars of an MCAP bag read in bulk, as
arrays, a whole chunk at a time.

:func:`.reading.read_bag` hands out one message at a time and
:func:`.encoding.decode_imu` decodes it with struct: about 0.2 M messages/s. Here a
chunk is the unit of work. :func:`_locate` follows the chain of its records as *runs*
(consecutive message records of one size), probing only where a run is expected to end
(the run before of that size says where: a 100 Hz accelerometer beside a 1 Hz wind
gives runs of 100 and 2, over and over); once the last runs repeat a pattern, the
pattern is taken for as long as the head of each run it predicts is there. The runs of
each record size (in a reused buffer) are then joined
into one structured numpy array, and every record head in it is checked (opcode and
length: the chain is then exactly the file's). An Imu's CDR has a fixed layout once its
frame_id's length is known (header stamp sec/nanosec, frame_id, then 37 doubles
8-aligned: orientation 4 + 9 covariance, angular velocity 3 + 9, linear acceleration
3 + 9), so every Imu record of a chunk is checked and decoded in one step; a std_msgs
Float64/Float32 likewise. A record whose layout differs (another frame_id length,
big-endian CDR, a damaged payload) goes through :func:`.encoding.decode_imu` (or
:func:`.encoding.decode_scalar`), so a payload gives the same numbers, or is refused,
exactly as on the streaming path. Schema and channel records inside a chunk are parsed
where they stand, as :func:`.reading.read_bag` parses them (the message records around
them still in bulk); a chunk whose chain does not hold is read record by record, so the
same damage gives the same losses.

Messages of every other type are handed to the caller one at a time, in file order.
The walk over the file's records is :class:`.reading.FileScan`'s, so the same damage
gives the same losses in the :class:`.reading.ReadReport` (``test/test_imu_arrays.py``
holds both readers equal on the bundled bags and on damaged, truncated, gapped and
jittered ones).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import BagError
from .arrays import ChunkConsumer
from .encoding import IMU_TYPE, decode_imu, decode_scalar
from .reading import (
    FAR_FUTURE_NS,
    OP_MESSAGE,
    RECORD_HEAD,
    BagMessage,
    FileScan,
    ReadReport,
    chunk_records,
    scan_bag,
)

# channel codes besides an Imu topic's index
_OTHER, _SCALAR, _UNKNOWN = -1, -2, -3  # _UNKNOWN the least: code.min() finds it
_CDR_LE_WORD, _CDR_BE_WORD = 0x00000100, 0x00000000  # the 4 CDR header bytes, read as <u4
_PAYLOAD = 31  # record head (opcode, length) + channel, sequence, log and publish time
_HEAD = 16  # CDR header, stamp sec and nanosec, frame_id length
_DOUBLES = 37
_ACCELERATION = 25  # index of linear_acceleration.x among the doubles
_SCALAR_SIZE = {"std_msgs/msg/Float64": 8, "std_msgs/msg/Float32": 4}
NS_PER_S = 1_000_000_000


@functools.lru_cache(maxsize=64)
def _record_dtype(record_size: int) -> np.dtype:
    """Message records of ``record_size`` bytes: the record head and, where the payload
    holds them, the CDR header, an Imu's stamp and frame_id length, and a scalar's value
    read little and big endian, as 8 and as 4 bytes (the fields overlap)."""
    names = ["opcode", "length", "channel", "log_time", "publish_time"]
    formats = ["u1", "<u8", "<u2", "<u8", "<u8"]
    offsets = [0, 1, 9, 15, 23]
    data = record_size - _PAYLOAD
    if data >= 4:
        names.append("cdr")
        formats.append("<u4")
        offsets.append(_PAYLOAD)
    for size, letter in ((8, "d"), (4, "f")):
        if data >= 4 + size:
            names += [f"le{size}", f"be{size}"]
            formats += [f"<{letter}", f">{letter}"]
            offsets += [_PAYLOAD + 4, _PAYLOAD + 4]
    if data >= _HEAD:
        names += ["sec", "nanosec", "frame_length"]
        formats += ["<i4", "<u4", "<u4"]
        offsets += [_PAYLOAD + 4, _PAYLOAD + 8, _PAYLOAD + 12]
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


def _run_length(buf: bytes, position: int, head: tuple[int, int], size: int,
                available: int, guess: int) -> int:
    """The records of ``size`` bytes with ``head`` from ``position`` on (at least 1, at
    most ``available``), probing only about ``guess`` (the count of the run before of
    that size) or, off it, galloping and halving."""
    unpack = RECORD_HEAD.unpack_from
    low, high = 1, available  # the first record off the run is in [low, high]
    guess = min(guess, available)
    if guess > 1:
        if unpack(buf, position + (guess - 1) * size) == head:
            low = guess
        else:
            high = guess - 1
    if low == guess and guess < available:
        if unpack(buf, position + guess * size) != head:
            return guess
        step, low = guess, guess + 1
        while low + step < high and unpack(buf, position + (low + step) * size) == head:
            low, step = low + step + 1, 2 * step
        high = min(high, low + step)
    while low < high:
        middle = (low + high) // 2
        if unpack(buf, position + middle * size) == head:
            low = middle + 1
        else:
            high = middle
    return low


class _Blocks:
    """The runs of a chunk as blocks, per record size: [offset, count, repeats, spacing
    [bytes], first ordinal, ordinal step]: ``repeats`` runs of ``count`` records,
    ``spacing`` bytes and ``ordinal step`` records apart (the runs of a 100 Hz
    accelerometer between those of a 1 Hz wind: one block)."""

    def __init__(self) -> None:
        self.by_size: dict[int, list[list[int]]] = {}
        self.count = 0  # records of the chunk (set at the end)

    def add(self, offset: int, size: int, count: int, first: int, repeats: int = 1,
            spacing: int = 0, step: int = 0) -> None:
        blocks = self.by_size.setdefault(size, [])
        if blocks and blocks[-1][1] == count:
            last = blocks[-1]
            if last[2] > 1:
                lattice = last[3], last[5]
            elif repeats > 1:
                lattice = spacing, step
            else:
                lattice = offset - last[0], first - last[4]
            if (offset == last[0] + last[2] * lattice[0]
                    and first == last[4] + last[2] * lattice[1]
                    and (repeats == 1 or (spacing, step) == lattice)):
                last[2] += repeats
                last[3], last[5] = lattice
                return
        blocks.append([offset, count, repeats, spacing, first, step])


_PERIODS = (2, 3, 4, 6)  # runs in a repeating pattern looked for (consecutive runs
# differ in size: a pattern has two runs at least)


def _locate(buf: bytes, position: int, expected: dict[int, int]) -> tuple[_Blocks, int]:
    """The runs of message records of a chunk from ``position`` on, as blocks, and where
    they stop: at the end, or at a record of another kind (schema, channel), a message
    record too short for its head or one running past the end of the chunk.

    Runs are followed one by one (:func:`_run_length`) until the last ones repeat a
    pattern; the pattern is then taken as repeating for as long as the head of every
    run it predicts is where it says (checked in one numpy step), and the walk goes on
    after it. The caller checks every record's head."""
    unpack = RECORD_HEAD.unpack_from
    blocks = _Blocks()
    recent: list[tuple[int, int, int]] = []  # (offset, size, count) walked
    end, ordinal = len(buf), 0
    while position < end:
        if end - position < 9:
            break
        head = unpack(buf, position)
        if head[0] != OP_MESSAGE or head[1] < 22:
            break
        size = 9 + head[1]
        available = (end - position) // size
        if not available:
            break
        count = _run_length(buf, position, head, size, available, expected.get(size, 1))
        expected[size] = count
        blocks.add(position, size, count, ordinal)
        recent.append((position, size, count))
        position += count * size
        ordinal += count
        for period in _PERIODS:
            if (len(recent) >= 2 * period and [r[1:] for r in recent[-period:]]
                    == [r[1:] for r in recent[-2 * period:-period]]):
                repeats = _repeats(buf, position, recent[-period:])
                if repeats:
                    pattern = recent[-period:]
                    spacing = position - pattern[0][0]
                    step = sum(r[2] for r in pattern)
                    first = ordinal
                    for offset, size, count in pattern:
                        blocks.add(offset + spacing, size, count, first, repeats, spacing,
                                   step)
                        first += count
                    position += repeats * spacing
                    ordinal += repeats * step
                recent.clear()
                break
    blocks.count = ordinal
    return blocks, position


def _repeats(buf: bytes, position: int, pattern: list[tuple[int, int, int]]) -> int:
    """How many times the runs ``pattern`` (offset, size, count) repeat from
    ``position`` on, judged by the head of each run's first record."""
    spacing = position - pattern[0][0]
    heads = [(offset - pattern[0][0], RECORD_HEAD.pack(OP_MESSAGE, size - 9))
             for offset, size, _ in pattern]
    fits = (len(buf) - position) // spacing
    for repeat in range(fits):
        start = position + repeat * spacing
        for offset, head in heads:
            if buf[start + offset:start + offset + 9] != head:
                return repeat
    return fits


class _Located:
    """A chunk of message records only: per record size, every record as one structured
    array (heads checked) and the records' places in the chunk (ordinals)."""

    __slots__ = ("count", "groups")

    def __init__(self, buf: bytes, blocks: _Blocks, scratch: bytearray) -> None:
        """``scratch``: where the runs of each size are joined, at least ``len(buf)``
        bytes (reused chunk after chunk, since a fresh buffer of a chunk's size costs
        page faults: what a chunk gives its reader are copies, no view of it)."""
        self.count = blocks.count
        self.groups: list[tuple[np.ndarray, np.ndarray | None]] = []
        whole = len(blocks.by_size) == 1
        view = memoryview(buf)
        into, place = memoryview(scratch), 0
        for size, pieces in blocks.by_size.items():
            if len(pieces) == 1 and pieces[0][2] == 1:  # one run: viewed where it is
                records = np.frombuffer(buf, _record_dtype(size), pieces[0][1], pieces[0][0])
            else:
                start, raw = place, np.dtype(f"V{size}")  # raw: numpy would repack fields
                for offset, count, repeats, spacing, _, _ in pieces:
                    if repeats > 1 and count * size < 4096:  # short rows: one numpy copy
                        np.frombuffer(scratch, raw, repeats * count, place).reshape(
                            repeats, count)[...] = np.ndarray(
                            (repeats, count), raw, buf, offset, (spacing, size))
                        place += repeats * count * size
                        continue
                    for k in range(repeats):  # long rows: memcpy each
                        row = offset + k * spacing
                        into[place:place + size * count] = view[row:row + size * count]
                        place += size * count
                records = np.frombuffer(scratch, _record_dtype(size), (place - start) // size,
                                        start)
            if ((records["opcode"] != OP_MESSAGE).any()
                    or (records["length"] != size - 9).any()):
                raise _NotRunsError
            ordinals = None
            if not whole:  # each record's place in the chunk
                ordinals = np.concatenate([
                    ((first + step * np.arange(repeats))[:, None] + np.arange(count)).ravel()
                    for _, count, repeats, _, first, step in pieces])
            self.groups.append((records, ordinals))


class _NotRunsError(Exception):
    """A head of a located run differs: the chunk is read record by record."""


@dataclass
class ImuArrays:
    """The decoded Imu (and scalar) messages of a bag, per topic in file order.

    Attributes:
        stamps: topic -> header stamps [ns] (int64).
        acceleration: topic -> linear_acceleration [m/s^2], shape (3, k).
        frames: topic -> the frame_id of its first decoded message (topics in the order
            of their first decoded message; a topic none of whose messages decodes is
            absent).
        undecodable: Imu and scalar messages that did not decode (counted, skipped).
        scalars: topic -> (log times [ns] int64, values float) of the std_msgs Float64
            and Float32 topics when asked for (:func:`read_imu_arrays`), in the order of
            their first decoded message.
    """

    stamps: dict[str, np.ndarray]
    acceleration: dict[str, np.ndarray]
    frames: dict[str, str]
    undecodable: int = 0
    scalars: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)


class _Series:
    """One topic's times and values in file order, written into arrays grown as needed
    (:meth:`reserve` sizes them from the summary's count: the output of a day at 100 Hz
    is 276 MB, and parts joined at the end would take it twice, page faults and all);
    values taken one at a time wait in ``times``/``values`` for the next array."""

    def __init__(self, width: int) -> None:
        self.width = width
        self.count = 0
        self.out_times = np.empty(0, np.int64)
        self.out_values = np.empty((0, width) if width else 0)
        self.times: list[int] = []
        self.values: list = []

    def reserve(self, capacity: int) -> None:
        if capacity > len(self.out_times):
            self._resize(capacity)

    def _resize(self, capacity: int) -> None:
        times, values = self.out_times, self.out_values
        self.out_times = np.empty(capacity, np.int64)
        self.out_values = np.empty((capacity, *values.shape[1:]))
        self.out_times[:self.count] = times[:self.count]
        self.out_values[:self.count] = values[:self.count]

    def add(self, times: np.ndarray, values: np.ndarray) -> None:
        self._flush()
        end = self.count + len(times)
        if end > len(self.out_times):
            self._resize(max(end, 2 * len(self.out_times), 1024))
        self.out_times[self.count:end] = times
        self.out_values[self.count:end] = values
        self.count = end

    def _flush(self) -> None:
        if self.times:
            times, values = self.times, np.array(self.values, dtype=float)
            self.times, self.values = [], []
            self.add(np.array(times, dtype=np.int64),
                     values.reshape(-1, self.width) if self.width else values)

    def take(self) -> tuple[np.ndarray, np.ndarray]:
        self._flush()
        if self.count < len(self.out_times) // 2:  # much reserved in vain: let it go
            self._resize(self.count)
        return self.out_times[:self.count], self.out_values[:self.count]


def _in_order(pieces: list[tuple[np.ndarray, np.ndarray, np.ndarray]]
              ) -> tuple[np.ndarray, np.ndarray]:
    """(times, values) of pieces (ordinals, times, values) from several record sizes,
    merged into the order of the chunk."""
    if len(pieces) == 1:
        return pieces[0][1], pieces[0][2]
    order = np.argsort(np.concatenate([p[0] for p in pieces]), kind="stable")
    return (np.concatenate([p[1] for p in pieces])[order],
            np.concatenate([p[2] for p in pieces])[order])


class _ImuReader(ChunkConsumer):
    """State of one bulk read: channel codes, the report and the series per topic."""

    UNKNOWN = _UNKNOWN

    def __init__(self, report: ReadReport, other: Callable[[BagMessage], None],
                 scalars: bool) -> None:
        self.report, self.other, self.scalars = report, other, scalars
        self.scan: FileScan | None = None
        # channel id -> index of its Imu topic, _SCALAR, _OTHER or _UNKNOWN (ids are
        # uint16); of a scalar channel: its topic's index and its value's width [bytes]
        self.code = np.full(1 << 16, _UNKNOWN, dtype=np.int32)
        self.scalar_code = np.zeros(1 << 16, dtype=np.int32)
        self.width = np.zeros(1 << 16, dtype=np.int8)
        self.topics: list[str] = []
        self.index: dict[str, int] = {}
        self.series: list[_Series] = []
        self.scalar_topics: list[str] = []
        self.scalar_index: dict[str, int] = {}
        self.scalar_series: list[_Series] = []
        self.frames: dict[str, str] = {}
        self.scalar_order: dict[str, None] = {}  # scalar topics by first decoded message
        self.undecodable = 0
        self.last_time = -1  # carried across the files of a bag, as read_bag does
        self.expected: dict[int, int] = {}  # record size -> count of its last run
        self.scratch: list[bytearray] = []  # see _Located

    def start(self, scan: FileScan) -> None:
        super().start(scan)
        if scan.summary_counts and self.series:
            # the file's message count, shared by its accelerometers (a count beyond
            # one message per 8 bytes of file is damage: it is not taken)
            messages = min(scan.summary_counts[1], scan.path.stat().st_size // 8)
            for series in self.series:
                series.reserve(series.count + messages // len(self.series))

    def _define(self, channel_id: int, topic: str, type_name: str) -> None:
        if type_name == IMU_TYPE:
            if topic not in self.index:
                self.index[topic] = len(self.topics)
                self.topics.append(topic)
                self.series.append(_Series(3))
            self.code[channel_id] = self.index[topic]
        elif self.scalars and type_name in _SCALAR_SIZE:
            if topic not in self.scalar_index:
                self.scalar_index[topic] = len(self.scalar_topics)
                self.scalar_topics.append(topic)
                self.scalar_series.append(_Series(0))
            self.code[channel_id] = _SCALAR
            self.scalar_code[channel_id] = self.scalar_index[topic]
            self.width[channel_id] = _SCALAR_SIZE[type_name]
        else:
            self.code[channel_id] = _OTHER

    # -- a chunk record by record ---------------------------------------------------

    def _single(self, channel_id: int, log_time: int, publish_time: int, data) -> None:
        """A message of a chunk read record by record: :func:`.reading.read_bag`'s rules."""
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
        topic, type_name = self.scan.channels[channel_id]
        if code == _OTHER:
            self.other(BagMessage(topic, type_name, log_time, publish_time, data))
            return
        try:
            if code == _SCALAR:
                value = decode_scalar(data, type_name)
            else:
                imu = decode_imu(data)
        except BagError:
            self.undecodable += 1
            return
        if code == _SCALAR:
            series = self.scalar_series[int(self.scalar_code[channel_id])]
            series.times.append(log_time)
            series.values.append(value)
            self.scalar_order.setdefault(topic)
            return
        series = self.series[code]
        series.times.append(imu.stamp_ns)
        series.values.append(imu.acceleration)
        self.frames.setdefault(self.topics[code], imu.frame_id)

    # -- a chunk of message records only, in bulk ------------------------------------

    def parse(self, buf: bytes) -> list:
        """A chunk's items: a :class:`_Located` for each stretch of message records,
        :func:`.reading.chunk_records`'s items for the records between (schemas,
        channels), each parsed as that function parses the whole chunk, so the same
        damage raises the same error."""
        items: list = []
        position, end, stretches = 0, len(buf), 0
        while position < end:
            blocks, stop = _locate(buf, position, self.expected)
            if blocks.count:
                if len(self.scratch) == stretches:  # a buffer for each stretch
                    self.scratch.append(bytearray())
                if len(self.scratch[stretches]) < len(buf):  # (a new one: the last
                    self.scratch[stretches] = bytearray(len(buf))  # chunk's may be viewed)
                try:
                    items.append(_Located(buf, blocks, self.scratch[stretches]))
                except _NotRunsError:
                    return list(chunk_records(buf))
                stretches += 1
            if stop >= end:
                break
            if end - stop < 9:
                return list(chunk_records(buf))  # raises where read_bag raises
            position = stop + 9 + RECORD_HEAD.unpack_from(buf, stop)[1]
            if position > end:
                return list(chunk_records(buf))
            items.extend(chunk_records(buf, stop, position))
        return items

    def apply(self, items: list) -> None:
        for item in items:
            if isinstance(item, _Located):
                self._chunk(item)
            else:
                super().apply((item,))

    def _chunk(self, chunk: _Located) -> None:
        """:meth:`_single`'s rules on every record of a chunk at once."""
        report = self.report
        self.scan.found_messages += chunk.count
        accepted: list[tuple[np.ndarray, np.ndarray]] = []  # (ordinals, log times)
        imu: dict[int, list] = {}  # topic code -> [(ordinals, stamps, accelerations)]
        scalar: dict[int, list] = {}  # scalar topic -> [(ordinals, times, values)]
        firsts: list[tuple[int, int, str, bytes | None]] = []  # first decoded per topic
        others: list[tuple[int, BagMessage]] = []
        for records, ordinals in chunk.groups:
            if ordinals is None:
                ordinals = np.arange(len(records))
            code = self.code[records["channel"]]
            log_time = records["log_time"]
            if code.min() == _UNKNOWN or log_time.max() >= np.uint64(FAR_FUTURE_NS):
                known = code != _UNKNOWN
                report.orphaned += len(code) - int(np.count_nonzero(known))
                far = known & (log_time >= np.uint64(FAR_FUTURE_NS))
                report.far_future += int(np.count_nonzero(far))
                keep = known & ~far  # far ones dropped before the cast: int64 would wrap
                records, ordinals, code = _some(records, keep), ordinals[keep], code[keep]
                log_time = records["log_time"]
                if not len(records):
                    continue
            times = log_time.astype(np.int64)
            accepted.append((ordinals, times))
            if code.min() >= 0:  # the usual group: an accelerometer's records
                self._imu_group(records, ordinals, code, imu, firsts)
                continue
            kinds = code >= 0
            if kinds.any():
                self._imu_group(_some(records, kinds), ordinals[kinds], code[kinds], imu,
                                firsts)
            kinds = code == _SCALAR
            if kinds.any():
                self._scalar_group(_some(records, kinds), ordinals[kinds], times[kinds], scalar,
                                   firsts)
            for k in np.flatnonzero(code == _OTHER).tolist():
                topic, type_name = self.scan.channels[int(records["channel"][k])]
                others.append((int(ordinals[k]), BagMessage(
                    topic, type_name, int(times[k]), int(records["publish_time"][k]),
                    _payload(records, k))))
        self._sequence(chunk.count, accepted)
        for code, pieces in imu.items():
            self.series[code].add(*_in_order(pieces))
        for code, pieces in scalar.items():
            self.scalar_series[code].add(*_in_order(pieces))
        for _, kind, topic, payload in sorted(firsts, key=lambda f: f[0]):
            if kind:
                self.frames.setdefault(topic, decode_imu(payload).frame_id)
            else:
                self.scalar_order.setdefault(topic)
        for _, message in sorted(others, key=lambda o: o[0]):
            self.other(message)

    def _sequence(self, count: int, accepted: list[tuple[np.ndarray, np.ndarray]]) -> None:
        """Count the chunk's accepted messages and those earlier than the one before."""
        if not accepted:
            return
        if len(accepted) == 1:
            times = accepted[0][1]
        else:
            times = np.empty(count, np.int64)
            for ordinals, part in accepted:
                times[ordinals] = part
            if sum(len(part) for _, part in accepted) < count:  # some were dropped
                present = np.zeros(count, bool)
                for ordinals, _ in accepted:
                    present[ordinals] = True
                times = times[present]
        report = self.report
        report.messages += len(times)
        report.non_monotonic += (int(times[0]) < self.last_time) + int(
            np.count_nonzero(times[1:] < times[:-1]))
        self.last_time = int(times[-1])

    def _imu_group(self, records: np.ndarray, ordinals: np.ndarray, code: np.ndarray,
                   out: dict[int, list], firsts: list) -> None:
        """Decode a group's Imu records, adding (ordinals, stamps, accelerations) per topic."""
        stamps, acceleration, ok = self._decode(records)
        if ok.all() and code[0] == code[-1] and (code == code[0]).all():
            topics = [(int(code[0]), None)]  # the usual group: one sensor, all decoded
        else:
            topics = [(c, ok & (code == c)) for c in sorted(set(code[ok].tolist()))]
        for topic_code, mine in topics:
            if mine is None:
                out.setdefault(topic_code, []).append((ordinals, stamps, acceleration))
                k = 0
            else:
                out.setdefault(topic_code, []).append(
                    (ordinals[mine], stamps[mine], acceleration[mine]))
                k = int(np.argmax(mine))
            topic = self.topics[topic_code]
            if topic not in self.frames:
                firsts.append((int(ordinals[k]), 1, topic, _payload(records, k)))

    def _decode(self, run: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(stamps [ns], accelerations (k, 3), decoded) of Imu records of one size: those
        of the usual layout as arrays, the others by decode_imu."""
        count = len(run)
        stamps = np.zeros(count, np.int64)
        acceleration = np.zeros((count, 3))
        fast = np.zeros(count, bool)
        size = run.dtype.itemsize
        if "sec" in run.dtype.names:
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
        if fast.all():
            return stamps, acceleration, fast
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

    def _scalar_group(self, records: np.ndarray, ordinals: np.ndarray, times: np.ndarray,
                      out: dict[int, list], firsts: list) -> None:
        """Decode a group's Float64/Float32 records as :func:`.encoding.decode_scalar`
        does, adding (ordinals, log times, values) per topic."""
        channel = records["channel"]
        width = self.width[channel]
        data = records.dtype.itemsize - _PAYLOAD
        names = records.dtype.names
        values = np.zeros(len(records))
        ok = np.zeros(len(records), bool)
        if "cdr" in names:
            little, big = records["cdr"] == _CDR_LE_WORD, records["cdr"] == _CDR_BE_WORD
            for size in (8, 4):
                mine = width == size
                if data < 4 + size or not mine.any():
                    continue  # too short for the type: not decoded
                if mine.all() and little.all():
                    with np.errstate(invalid="ignore"):  # a signalling nan, as struct does
                        values, ok = records[f"le{size}"].astype(float), mine
                    break
                ok_le, ok_be = mine & little, mine & big
                with np.errstate(invalid="ignore"):
                    values[ok_le] = records[f"le{size}"][ok_le]
                    values[ok_be] = records[f"be{size}"][ok_be]
                ok = ok | ok_le | ok_be
        self.undecodable += len(ok) - int(np.count_nonzero(ok))
        topic = self.scalar_code[channel]
        for topic_code in sorted(set(topic[ok].tolist())):
            mine = ok & (topic == topic_code)
            out.setdefault(topic_code, []).append(
                (ordinals[mine], times[mine], values[mine]))
            name = self.scalar_topics[topic_code]
            if name not in self.scalar_order:
                firsts.append((int(ordinals[int(np.argmax(mine))]), 0, name, None))

    def take(self) -> ImuArrays:
        stamps, acceleration = {}, {}
        for topic in self.frames:
            stamps[topic], values = self.series[self.index[topic]].take()
            acceleration[topic] = values.T
        scalars = {topic: self.scalar_series[self.scalar_index[topic]].take()
                   for topic in self.scalar_order}
        return ImuArrays(stamps, acceleration, dict(self.frames), self.undecodable, scalars)


def _some(records: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The records where ``mask`` holds, whole: numpy copies a structured array field by
    field, and the bytes no field names (a frame_id, the doubles) would be lost."""
    return records.view(f"V{records.dtype.itemsize}")[mask].view(records.dtype)


def _payload(run: np.ndarray, k: int) -> bytes:
    """The CDR payload of record ``k`` of a run."""
    return run[k:k + 1].tobytes()[_PAYLOAD:]


def read_imu_arrays(path: str | Path, report: ReadReport,
                    other: Callable[[BagMessage], None], scalars: bool = False
                    ) -> ImuArrays:
    """Every Imu message of the bag ``path`` decoded into arrays (with ``scalars``, every
    std_msgs Float64 and Float32 message too); every other message handed to ``other``
    in file order.

    The same stamps, accelerations, frames and undecodable messages as
    :func:`.reading.read_bag` with :func:`.encoding.decode_imu` (and
    :func:`.encoding.decode_scalar`: the log times and values), and the same report.

    Args:
        path: the bag: an MCAP file or a rosbag2 folder (see :func:`.reading.bag_files`).
        report: filled as :func:`.reading.read_bag` fills it.
        other: called with each message that is not a sensor_msgs/msg/Imu (nor, with
            ``scalars``, a std_msgs Float64 or Float32).
        scalars: read the Float64 and Float32 topics into :attr:`ImuArrays.scalars`.

    Raises:
        BagError: missing, empty or non-MCAP file, a folder that is not a bag.
    """
    reader = _ImuReader(report, other, scalars)
    for scan in scan_bag(path, report):
        reader.start(scan)
        for items in scan.records(reader.parse):
            reader.apply(items)
    return reader.take()
