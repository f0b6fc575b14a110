"""The damage-tolerant reader of bags: every readable message, and what was lost.

A bag is an MCAP file or a rosbag2 folder (``metadata.yaml`` and its split ``.mcap``
files, read in the order the metadata lists them): :func:`bag_files` says which files.
:func:`read_bag` hands out their messages in file order; bad chunks (CRC,
decompression, framing) are skipped, a truncated file (a recorder killed before it
wrote its summary) ends at its last complete record, and the :class:`ReadReport` says
what was lost. :class:`FileScan` is the one walk over a file's records, shared with the
bulk reader of :mod:`.arrays`, so both report the same losses for the same damage.
:func:`bag_topics` and :func:`find_wind_topics` say what a bag holds and which of its
topics are the wind.
"""

from __future__ import annotations

import os
import re
import stat
import struct
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

from ..files import FileInputError, is_folder, load_yaml, printable, read_text, shown
from . import BagError, BagMissingError
from .encoding import offered_qos
from .whole_file import decompressed


class BagMessage(NamedTuple):
    """One message of a bag: topic, type, times [ns] and CDR payload."""

    topic: str
    type_name: str
    log_time: int
    publish_time: int
    data: bytes


OP_SCHEMA, OP_CHANNEL, OP_MESSAGE = 0x03, 0x04, 0x05
RECORD_HEAD = struct.Struct("<BQ")
MESSAGE_HEAD = struct.Struct("<HIQQ")
_U16, _U32 = struct.Struct("<H"), struct.Struct("<I")
_MAGIC = b"\x89MCAP0\r\n"
ROSBAG2_METADATA = "metadata.yaml"


_OP_HEADER, _OP_FOOTER, _OP_CHUNK, _OP_METADATA, _OP_DATA_END = 0x01, 0x02, 0x06, 0x0C, 0x0F
_KNOWN_OPCODES = frozenset(range(0x01, 0x10))  # the records of the MCAP format, version 0
MAX_RECORD_BYTES = 1 << 30  # a record (a chunk) above this is damage, not data
# Log times are unsigned 64-bit nanoseconds in MCAP, signed in ROS (rclpy, builtin Time):
# one at or past 2**63 (the year 2262) is no time a recorder gave. Every reader skips
# such messages and counts them (ReadReport.far_future), so no engine wraps them negative.
FAR_FUTURE_NS = 1 << 63
# A chunk's declared uncompressed size above this is damage (writers close chunks at 1-4
# MiB); decompression never produces more than the declared size, so this bounds the
# memory one chunk can take whatever its compressed stream holds (a bomb).
MAX_CHUNK_BYTES = 256 << 20
NAME_MAX = 255  # bytes of one file name on the file systems a bag lives on
_CHUNK_HEAD = struct.Struct("<QQQI")


class _RecordDamageError(Exception):
    """The file's record framing is broken at an offset (the reader stops there)."""


class _Chunk(NamedTuple):
    compression: str
    data: bytes
    uncompressed_size: int
    uncompressed_crc: int


def _file_records(stream, size: int):
    """(offset, opcode, body) of every top-level record after the magic, checking the
    framing as it goes: an opcode outside the format or a length past the end of the file
    raises :class:`_RecordDamageError` at once (a file of zeros is refused at its first byte,
    not scanned for minutes)."""
    offset = len(_MAGIC)
    stream.seek(offset)
    while offset < size:
        head = stream.read(RECORD_HEAD.size)
        if len(head) < RECORD_HEAD.size:
            raise _RecordDamageError(f"record header cut short at byte {offset}")
        opcode, length = RECORD_HEAD.unpack(head)
        if opcode not in _KNOWN_OPCODES:
            raise _RecordDamageError(f"no MCAP record at byte {offset} (opcode {opcode:#04x})")
        end = offset + RECORD_HEAD.size + length
        if length > MAX_RECORD_BYTES or end > size:
            raise _RecordDamageError(f"record at byte {offset} runs past the end of the file")
        body = stream.read(length)
        if len(body) < length:
            raise _RecordDamageError(f"record at byte {offset} cut short")
        if opcode == _OP_FOOTER and stream.read(len(_MAGIC)) != _MAGIC:
            raise _RecordDamageError(f"no closing magic after the footer at byte {offset}")
        yield offset, opcode, body
        if opcode == _OP_FOOTER:
            return
        offset = end


def _parse_chunk(body: bytes) -> _Chunk:
    start_end_size_crc = _CHUNK_HEAD.unpack_from(body, 0)
    compression, after = _string_at(body, _CHUNK_HEAD.size)
    (length,) = struct.unpack_from("<Q", body, after)
    data = body[after + 8: after + 8 + length]
    if len(data) != length:
        raise ValueError("chunk records cut short")
    if start_end_size_crc[2] > MAX_CHUNK_BYTES:
        raise ValueError(f"chunk claims an uncompressed size above {MAX_CHUNK_BYTES >> 20} MiB")
    return _Chunk(compression, data, start_end_size_crc[2], start_end_size_crc[3])


def _parse_metadata(body: bytes) -> tuple[str, dict[str, str]]:
    name, after = _string_at(body, 0)
    return name, _string_map_at(body, after)


def _chunk_payload(chunk) -> bytes:
    """Decompressed, CRC-checked chunk records (raises ValueError when damaged).

    Decompression streams and stops one byte past the chunk's declared uncompressed size,
    whatever the compressed frames claim: a stream inflating past its declaration is
    damage (a decompression bomb) and costs at most that size of memory."""
    limit = chunk.uncompressed_size + 1
    if chunk.compression == "zstd":
        import zstandard

        # stream_reader, not decompress(): the latter allocates the size written in the
        # frame header, which a hostile file sets to gigabytes.
        with zstandard.ZstdDecompressor().stream_reader(
                chunk.data, read_across_frames=True) as reader:
            data = _read_bounded(reader.read, limit)
    elif chunk.compression == "lz4":
        import lz4.frame

        decompressor = lz4.frame.LZ4FrameDecompressor()
        data = decompressor.decompress(chunk.data, max_length=limit)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise ValueError(f"unsupported chunk compression {chunk.compression!r}")
    if len(data) > chunk.uncompressed_size:
        raise ValueError(f"chunk inflates past its declared {chunk.uncompressed_size} bytes")
    if len(data) != chunk.uncompressed_size:
        raise ValueError("chunk size differs from its header")
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise ValueError("CRC mismatch")
    return data


def _read_bounded(read, limit: int) -> bytes:
    """Up to ``limit`` bytes from ``read(size)`` (which may return less than asked).

    A chunk as writers make them (1-4 MiB) comes in one read, and the join then returns
    it as it is: no second copy, no second allocation of its size."""
    parts, total = [], 0
    while total < limit:
        part = read(min(limit - total, 1 << 24))
        if not part:
            break
        parts.append(part)
        total += len(part)
    return b"".join(parts)


def _string_at(buf: bytes, offset: int) -> tuple[str, int]:
    (length,) = _U32.unpack_from(buf, offset)
    start = offset + 4
    return buf[start:start + length].decode("utf-8"), start + length


def _string_map_at(buf: bytes, offset: int) -> dict[str, str]:
    (size,) = _U32.unpack_from(buf, offset)
    position, end = offset + 4, offset + 4 + size
    out = {}
    while position < end:
        key, position = _string_at(buf, position)
        out[key], position = _string_at(buf, position)
    return out



def chunk_records(buf: bytes, start: int = 0, stop: int | None = None):
    """(opcode, parsed) for the schema, channel and message records of a chunk payload
    (those that begin in [``start``, ``stop``): a record boundary, and the end).

    Parsed by hand with struct rather than with mcap's record classes: this is the
    replay's hot loop, and the generic reader is several times slower per message.
    """
    offset, end = start, len(buf)
    stop = end if stop is None else stop
    while offset < stop:
        opcode, length = RECORD_HEAD.unpack_from(buf, offset)
        body = offset + 9
        offset = body + length
        if offset > end:
            raise ValueError("record runs past the end of its chunk")
        if opcode == OP_MESSAGE:
            channel_id, _, log_time, publish_time = MESSAGE_HEAD.unpack_from(buf, body)
            yield opcode, (channel_id, log_time, publish_time, buf[body + 22:offset])
        elif opcode == OP_CHANNEL:
            channel_id, schema_id = struct.unpack_from("<HH", buf, body)
            topic, after = _string_at(buf, body + 4)
            _, after = _string_at(buf, after)  # message encoding
            yield opcode, (channel_id, schema_id, topic, _string_map_at(buf, after))
        elif opcode == OP_SCHEMA:
            (schema_id,) = _U16.unpack_from(buf, body)
            name, after = _string_at(buf, body + 2)
            encoding, after = _string_at(buf, after)
            (size,) = _U32.unpack_from(buf, after)
            yield opcode, (schema_id, name, encoding, buf[after + 4:after + 4 + size])


@dataclass
class ReadReport:
    """What reading a bag found, including what was lost.

    Attributes:
        messages: messages delivered.
        chunks: chunks read; bad_chunks: (file offset, reason) of chunks skipped.
        truncated: a file ends before its footer (e.g. the recorder was killed).
        summary: every file has its summary section (closed properly).
        non_monotonic: messages whose log time is earlier than the one before.
        orphaned: messages on channels never defined in the readable part (dropped).
        qos: topic -> recorded offered reliability/durability (see :func:`offered_qos`).
        topics: topic -> type name of every channel seen.
        metadata: name -> values of the metadata records.
        schemas: type name -> (schema encoding, schema data) as recorded.
        channel_metadata: topic -> the channel's metadata as recorded.
        files: the MCAP files read, in order.
        mismatches: where a file's data disagree with its summary's counts (damage that
            left the framing intact, e.g. a record's opcode).
        unreadable_qos: topic -> why its recorded offered QoS cannot be read (played
            with the default QoS).
        far_future: messages with a log time at or past 2**63 ns (skipped).
        redefined: the first three channel ids given another topic or type by a later
            record (each ignored; see :meth:`FileScan.define_channel`); redefinitions:
            how many there were.
    """

    messages: int = 0
    chunks: int = 0
    bad_chunks: list[tuple[int, str]] = field(default_factory=list)
    truncated: bool = False
    summary: bool = False
    non_monotonic: int = 0
    topics: dict[str, str] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    problem: str = ""
    bytes_read: int = 0
    orphaned: int = 0
    qos: dict[str, dict[str, int]] = field(default_factory=dict)
    schemas: dict[str, tuple[str, bytes]] = field(default_factory=dict)
    channel_metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)
    mismatches: list[str] = field(default_factory=list)
    unreadable_qos: dict[str, str] = field(default_factory=dict)
    far_future: int = 0
    redefined: list[str] = field(default_factory=list)
    redefinitions: int = 0

    def losses(self) -> list[str]:
        """Sentences describing every loss or irregularity (empty if none)."""
        out = []
        if self.truncated:
            out.append(f"file is truncated ({self.problem or 'no footer'}); "
                       f"read {self.messages} messages up to the last complete chunk")
        for offset, reason in self.bad_chunks:
            out.append(f"chunk at byte {offset} skipped: {reason}")
        if self.orphaned:
            out.append(f"{self.orphaned} messages on channels whose definition was lost "
                       "were dropped")
        if self.non_monotonic:
            out.append(f"{self.non_monotonic} messages have a log time earlier than the "
                       "message before them")
        if self.far_future:
            out.append(f"{self.far_future} messages with a log time at or past 2**63 ns "
                       "(after the year 2262) were skipped")
        out.extend(self.redefined)
        if self.redefinitions > len(self.redefined):
            out.append(f"{self.redefinitions - len(self.redefined)} more channel "
                       "redefinitions ignored")
        out.extend(self.mismatches)
        for topic, reason in self.unreadable_qos.items():
            out.append(f"recorded QoS of {topic} unreadable ({reason}); the default QoS "
                       "applies when it is played")
        return out

    def _channel_seen(self, topic: str, type_name: str, metadata: dict[str, str]) -> None:
        self.topics[topic] = type_name
        self.channel_metadata.setdefault(topic, dict(metadata))
        if topic in self.qos:
            return
        try:
            self.qos[topic] = offered_qos(metadata)
        except BagError as exc:
            self.qos[topic] = {}
            self.unreadable_qos[topic] = str(exc)


def _natural_key(path: Path) -> list:
    """bag_2.mcap before bag_10.mcap."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", path.name)]


def _split_files(folder: Path) -> list[Path] | None:
    """The .mcap files of a folder without metadata.yaml by split index, if they are one
    recording's split files as rosbag2 names them (``<folder>_<index>.mcap``); else None."""
    found = sorted((p for p in folder.glob("*.mcap") if p.is_file()), key=_natural_key)
    split = re.compile(re.escape(folder.name) + r"_\d+\.mcap")
    if found and all(split.fullmatch(p.name) for p in found):
        return found
    return None


def is_rosbag2_folder(path: str | Path) -> bool:
    """Whether ``path`` is a rosbag2 bag folder: it has a metadata.yaml, or (a recorder
    that died before writing it) holds only split files named as rosbag2 names them,
    ``<folder>_<index>.mcap``. Any other folder is not one bag (an archive of bags)."""
    path = Path(path)
    return is_folder(path) and ((path / ROSBAG2_METADATA).is_file()
                                or _split_files(path) is not None)


def _rosbag2_files(folder: Path) -> list[Path]:
    """The MCAP files of a rosbag2 folder in the order its metadata.yaml lists them (or,
    for a recording that died before writing it, its split files by index)."""
    meta_path = folder / ROSBAG2_METADATA
    if not meta_path.is_file():
        found = _split_files(folder)
        if found is None:
            raise BagError(f"{folder} is a folder without {ROSBAG2_METADATA} or a recording's "
                           f"split files ({folder.name}_<index>.mcap): not a bag (replay and "
                           "report take it as a folder of bags)")
        return found
    try:
        info = load_yaml(read_text(meta_path, "rosbag2 metadata"), meta_path)
        info = info["rosbag2_bagfile_information"]
        storage = info.get("storage_identifier", "")
        names = info["relative_file_paths"]
        compressed = info.get("compression_mode", "") or ""
    except FileInputError as exc:
        raise BagError(str(exc)) from None
    except (LookupError, TypeError, AttributeError) as exc:
        raise BagError(f"{meta_path} is not a rosbag2 metadata file "
                       f"({type(exc).__name__})") from None
    if storage != "mcap":
        raise BagError(f"{folder}: rosbag2 storage {shown(storage)} is not supported (only "
                       "mcap)")
    if not isinstance(compressed, str):
        raise BagError(f"{meta_path}: compression_mode {shown(compressed)} is not a string")
    whole_files = compressed.upper() == "FILE"
    if whole_files and info.get("compression_format") != "zstd":
        raise BagError(f"{folder}: files compressed as a whole with "
                       f"{shown(info.get('compression_format'))} are not supported (only zstd)")
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise BagError(f"{meta_path}: relative_file_paths lists no files")
    if any("\x00" in n for n in names):  # no file name holds one
        raise BagError(f"{meta_path}: a name in relative_file_paths holds a NUL character")
    files = []
    listed: set[Path] = set()
    root = folder.resolve()
    for name in names:
        # rosbag2 writes names relative to the folder; older versions prefixed the
        # folder's own name. A bag never points outside its folder.
        try:
            encoded = os.fsencode(Path(name).name)
        except UnicodeEncodeError:
            encoded = None
        if encoded is None or len(encoded) > NAME_MAX:
            raise BagError(f"{meta_path}: {shown(name)} in relative_file_paths is not a file "
                           f"name (at most {NAME_MAX} bytes of this file system's encoding)")
        path = (folder / Path(name).name).resolve()
        if path.parent != root:
            raise BagError(f"{meta_path}: file {shown(name)} is outside the bag folder")
        if path in listed:  # read once per listing: 20 000 listings took 34 s
            raise BagError(f"{meta_path}: relative_file_paths lists {shown(name)} twice")
        listed.add(path)
        files.append(path)  # a .mcap.zstd is decompressed when opened (_content)
    return files



def bag_files(path: str | Path) -> list[Path]:
    """The MCAP files of a bag, in reading order: ``path`` itself, or the split files
    of a rosbag2 folder (see :func:`_rosbag2_files`).

    Raises:
        BagError: missing path, a folder that is not a bag, bad rosbag2 metadata.
    """
    path = Path(path)
    try:
        info = os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        raise BagMissingError(f"bag not found: {_short(path)}") from None
    except ValueError:
        raise BagMissingError(f"bag name {shown(str(path))} holds a NUL character") from None
    except OSError as exc:  # e.g. a name longer than the file system allows
        raise BagMissingError(f"cannot read bag {_short(path)}: {exc.strerror}") from None
    if stat.S_ISDIR(info.st_mode):
        return _rosbag2_files(path)
    return [path]


def _short(path: Path) -> str:
    """``path`` for a message, cut when absurdly long, control characters escaped."""
    text = printable(str(path))
    return text if len(text) <= 300 else f"{text[:120]}...{text[-120:]}"


def check_bag(path: str | Path) -> None:
    """Refuse, before any work, a bag whose files are missing, unreadable, empty or not
    MCAP (the checks :func:`scan_bag` makes; nothing is read past the magic).

    Raises:
        BagError: one line naming the file and why.
    """
    for file in bag_files(path):
        _open_bag(file).close()


def _content(path: Path) -> Path:
    """The MCAP file holding the bag file ``path``: itself, or for a file rosbag2
    compressed whole (``.zstd``) its decompressed copy (:mod:`.whole_file`), made when it
    is first opened; the lists of a bag's files name the original."""
    return decompressed(path) if path.suffix == ".zstd" else path


def _open_bag(path: Path):
    try:
        path.stat()
    except FileNotFoundError:
        raise BagMissingError(f"bag not found: {_short(path)}") from None
    except OSError as exc:
        raise BagMissingError(f"cannot read bag {_short(path)}: {exc.strerror}") from None
    original, path = path, _content(path)
    size = path.stat().st_size
    if size == 0:
        raise BagError(f"{original} is empty (0 bytes): not an MCAP bag")
    try:
        stream = open(path, "rb")  # noqa: SIM115 (closed by the caller)
    except OSError as exc:
        raise BagMissingError(f"cannot read bag {original}: {exc.strerror}") from None
    if stream.read(8) != _MAGIC:
        stream.close()
        raise BagError(f"{original} is not an MCAP file (no MCAP magic at its start)")
    stream.seek(0)
    return stream


def _summary_definitions(stream, counts: list | None = None):
    """Schemas (name, encoding, data) and channels (topic, type, metadata) by id from the
    summary section; ({}, {}) without one. Appends the summary's (chunk count, message
    count) to ``counts`` when it has statistics."""
    from mcap.reader import make_reader

    try:
        summary = make_reader(stream).get_summary()
    except Exception:  # noqa: BLE001 - no or damaged summary: read without it
        summary = None
    finally:
        stream.seek(0)
    if summary is None:
        return {}, {}
    schemas = {k: (v.name, v.encoding, v.data) for k, v in summary.schemas.items()}
    channels = {k: (c.topic, schemas.get(c.schema_id, ("",))[0], dict(c.metadata))
                for k, c in summary.channels.items()}
    if counts is not None and summary.statistics is not None:
        counts.append((summary.statistics.chunk_count, summary.statistics.message_count))
    return schemas, channels


def summary_topics(path: str | Path) -> dict[str, str]:
    """Topic -> type from the summary sections; cheap: no data read. {} when a file of
    the bag has no summary (the caller then reads the bag)."""
    topics: dict[str, str] = {}
    for file in bag_files(path):
        stream = _open_bag(file)
        try:
            _, channels = _summary_definitions(stream)
        finally:
            stream.close()
        if not channels:
            return {}
        topics.update((topic, type_name) for topic, type_name, _ in channels.values())
    return topics


def read_bag(path: str | Path, report: ReadReport | None = None,
             topics: set[str] | None = None) -> Iterator[BagMessage]:
    """Messages of the bag ``path`` (an MCAP file or a rosbag2 folder) in file order,
    skipping what is damaged.

    Fills ``report`` as it goes (counts, losses, topics, schemas, metadata). Bad chunks
    (CRC, decompression) are skipped; a truncated file ends at its last complete record.

    Raises:
        BagError: missing, empty or non-MCAP file, a folder that is not a bag.
    """
    report = report if report is not None else ReadReport()
    last_time = -1
    for scan in scan_bag(path, report):
        last_time = yield from _read_file(scan, topics, last_time)


def bag_size(path: str | Path) -> int:
    """Bytes of all the files of a bag (what ``ReadReport.bytes_read`` counts up to)."""
    return sum(_content(file).stat().st_size for file in bag_files(path))


def bag_topics(path: str | Path) -> dict[str, str]:
    """Topic -> type of a bag: from its summary, or by reading it (no summary).

    Raises:
        BagError: a bag in which no channel is readable, naming the damage found.
    """
    topics = summary_topics(path)
    if topics:
        return topics
    report = ReadReport()
    for _ in read_bag(path, report, topics=set()):
        pass
    if not report.topics and report.losses():
        raise BagError(f"{path}: no readable channel ({'; '.join(report.losses())})")
    return report.topics


WIND_TYPES = ("std_msgs/msg/Float64", "std_msgs/msg/Float32")


def _names(items) -> str:
    """Names for a message: at most ten, each cut to 80 characters ("none" when empty)."""
    items = sorted(items)
    listed = [n if len(n) <= 80 else f"{n[:70]}..." for n in items[:10]]
    more = f" and {len(items) - 10} more" if len(items) > 10 else ""
    return (", ".join(listed) or "none") + more


def find_wind_topics(topics: dict[str, str], speed_topic: str | None,
                     direction_topic: str | None) -> tuple[str, str]:
    """The speed and direction topics: given, or the ones ending in wind/speed, wind/direction.

    Raises:
        BagError: if a topic is missing or ambiguous, or of an unsupported type.
    """
    chosen = []
    for given, suffix in ((speed_topic, "wind/speed"), (direction_topic, "wind/direction")):
        if given is not None:
            if given not in topics:
                raise BagError(f"the bag has no topic {_names([given])}; topics: "
                               f"{_names(topics)}")
            name = given
        else:
            matches = sorted(t for t in topics if t.endswith(suffix))
            if not matches:
                raise BagError(f"the bag has no wind topic ending in '{suffix}'; topics: "
                               f"{_names(topics)} (name them with "
                               "--speed-topic/--direction-topic)")
            if len(matches) > 1:
                raise BagError(f"several topics end in '{suffix}': {_names(matches)}; "
                               "choose one with --speed-topic/--direction-topic")
            name = matches[0]
        if topics[name] not in WIND_TYPES:
            raise BagError(f"topic {_names([name])} has type {_names([topics[name] or 'unknown'])}"
                           f"; wind topics must be {' or '.join(WIND_TYPES)}")
        chosen.append(name)
    return chosen[0], chosen[1]


def _record_items(buf: bytes) -> list:
    """:func:`chunk_records` of a buffer, parsed whole before any of it is used."""
    return list(chunk_records(buf))


class FileScan:
    """One MCAP file of a bag, framed and checked for a reader: the one place that walks a
    file's records, so every reader (:func:`read_bag`, :mod:`.arrays`) reports the same
    losses for the same damage.

    On creation it reads the summary's schemas and channels (a damaged first chunk then
    orphans nothing) into :attr:`schema_names`, :attr:`channels` and the report.
    :meth:`records` hands out each readable record's items.

    Attributes:
        path: the file; label: its name for loss messages when the bag has several files.
        base: bytes of the bag's files before this one (``bytes_read`` counts across them).
        schema_names: schema id -> type name; channels: channel id -> (topic, type name).
        complete: the file has its summary section (set once :meth:`records` is done).
        found_messages: message records the reader met (every one, wanted or not, also
            orphaned); the reader counts them, :meth:`records` checks them against the
            summary's statistics at the end.
    """

    def __init__(self, path: Path, report: ReadReport, label: str = "", base: int = 0) -> None:
        self.path, self.report, self.label, self.base = path, report, label, base
        self.stream = _open_bag(path)
        counts: list[tuple[int, int]] = []
        schemas, channel_info = _summary_definitions(self.stream, counts)
        self.summary_counts = counts[0] if counts else None  # (chunks, messages)
        self.found_messages = 0
        self.channels = {k: (topic, type_name)
                         for k, (topic, type_name, _) in channel_info.items()}
        for name, encoding, data in schemas.values():
            report.schemas.setdefault(name, (encoding, data))
        for topic, type_name, metadata in channel_info.values():
            report._channel_seen(topic, type_name, metadata)
        self.schema_names = {k: v[0] for k, v in schemas.items()}
        self.complete = False

    def define_schema(self, schema_id: int, name: str, encoding: str, data) -> None:
        """A schema record read in the data section."""
        self.schema_names[schema_id] = name
        self.report.schemas.setdefault(name, (encoding, bytes(data)))

    def define_channel(self, channel_id: int, schema_id: int, topic: str,
                       metadata: dict[str, str]) -> tuple[str, str]:
        """A channel record read in the data section; returns the (topic, type name) the
        id stands for. An id is defined once per file (MCAP): a later record giving it
        another topic or type is counted as a loss and ignored, so every reader takes the
        id's messages as the same topic's."""
        channel = (topic, self.schema_names.get(schema_id, ""))
        known = self.channels.get(channel_id)
        if known is not None and known != channel:
            self.report.redefinitions += 1
            if len(self.report.redefined) < 3:  # a hostile file may hold millions
                self.report.redefined.append(
                    f"{self.label}channel {channel_id} of {known[0]} ({known[1]}) redefined "
                    f"as {topic} ({channel[1]}): the later definition is ignored")
            return known
        self.channels[channel_id] = channel
        self.report._channel_seen(topic, channel[1], metadata)
        return channel

    def records(self, decode: Callable[[bytes], list] = _record_items) -> Iterator[list]:
        """The items of each readable chunk or loose schema, channel or message record, in
        file order, as ``decode(buffer of records)`` returns them (by default
        :func:`chunk_records`'s (opcode, fields)); metadata records go to the report.

        A chunk that cannot be decoded (CRC, codec, framing: ``decode`` raising) is
        skipped and reported; broken framing, an unreadable loose record or a missing
        data-end record or footer ends the file as truncated. Closes the file at the end.
        """
        report, label = self.report, self.label
        has_summary = footer = False
        found_chunks = 0  # every chunk record, readable or not
        bad_before = len(report.bad_chunks)
        try:
            size = os.fstat(self.stream.fileno()).st_size
            framed = _file_records(self.stream, size)
            while True:
                try:
                    offset, opcode, body = next(framed)
                except StopIteration:
                    break
                except (_RecordDamageError, OSError) as exc:
                    report.truncated = True
                    report.problem = f"{label}{exc}"
                    break
                report.bytes_read = self.base + offset
                try:
                    if opcode == _OP_CHUNK:
                        found_chunks += 1
                        try:
                            items = decode(_chunk_payload(_parse_chunk(body)))
                        except Exception as exc:  # noqa: BLE001 - any damage: CRC, codec, framing
                            reason = (str(exc) if isinstance(exc, ValueError)
                                      else type(exc).__name__)
                            report.bad_chunks.append((offset, f"{label}cannot decode ({reason})"))
                            continue
                        report.chunks += 1
                    elif opcode in (OP_MESSAGE, OP_SCHEMA, OP_CHANNEL):
                        items = decode(RECORD_HEAD.pack(opcode, len(body)) + body)
                    elif opcode == _OP_METADATA:
                        name, values = _parse_metadata(body)
                        report.metadata[name] = values
                        continue
                    else:
                        has_summary = has_summary or opcode == _OP_DATA_END
                        footer = footer or opcode == _OP_FOOTER
                        continue
                except (struct.error, ValueError, UnicodeDecodeError) as exc:
                    report.truncated = True
                    report.problem = (f"{label}unreadable record at byte {offset}: "
                                      f"{type(exc).__name__}")
                    break
                yield items
            if not report.truncated and not (has_summary and footer):
                report.truncated = True
                report.problem = f"{label}{'no footer' if has_summary else 'no data-end record'}"
                has_summary = False
            if not report.truncated and self.summary_counts is not None:
                # A record whose opcode was damaged into another kind is skipped without a
                # trace (a chunk read as an index) or read as a message it is not: only the
                # summary's counts show it.
                chunks, messages = self.summary_counts
                bad = len(report.bad_chunks) - bad_before
                if found_chunks != chunks or (not bad and self.found_messages != messages):
                    report.mismatches.append(
                        f"{label}the summary lists {messages} messages in {chunks} chunks, "
                        f"the data holds {self.found_messages} in {found_chunks}: records "
                        "are damaged")
        finally:
            self.stream.close()
        self.complete = has_summary


def scan_bag(path: str | Path, report: ReadReport) -> Iterator[FileScan]:
    """The files of the bag ``path`` (see :func:`bag_files`), each as a :class:`FileScan`
    to be read through before the next is handed out; sets ``report.files`` and, at the
    end, ``report.summary``.

    Raises:
        BagError: missing, empty or non-MCAP file, a folder that is not a bag (every file
            is checked before any is handed out).
    """
    files = bag_files(path)
    for file in files:
        _open_bag(file).close()  # refuse a bad file before yielding anything
    complete = 0
    base = 0
    for file in files:
        report.files.append(str(file))
        scan = FileScan(file, report, f"{file.name}: " if len(files) > 1 else "", base)
        yield scan
        complete += scan.complete
        base += _content(file).stat().st_size
    report.summary = complete == len(files)


def _read_file(scan: FileScan, topics: set[str] | None, last_time: int):
    """The messages of one MCAP file (see :func:`read_bag`); returns the last log time."""
    report, channels = scan.report, scan.channels
    for items in scan.records():
        for kind, fields in items:
            if kind == OP_MESSAGE:
                scan.found_messages += 1
                channel_id, log_time, publish_time, data = fields
                channel = channels.get(channel_id)
                if channel is None:
                    report.orphaned += 1
                    continue
                if log_time >= FAR_FUTURE_NS:
                    report.far_future += 1
                    continue
                if log_time < last_time:
                    report.non_monotonic += 1
                last_time = log_time
                if topics is not None and channel[0] not in topics:
                    continue
                report.messages += 1
                yield BagMessage(channel[0], channel[1], log_time, publish_time, data)
            elif kind == OP_CHANNEL:
                scan.define_channel(*fields)
            else:
                scan.define_schema(*fields)
    return last_time

