"""A rosbag2 bag folder as Jazzy's ``ros2 bag record -s mcap`` writes it, without ROS.

The folder ``DIR`` holds ``DIR_0.mcap``, ``DIR_1.mcap``, ... (a new file when one reaches
``max_bag_size`` bytes or spans more than ``max_bag_duration`` seconds, checked before
each message as rosbag2_cpp's SequentialWriter does) and, written when the bag is
closed, ``metadata.yaml`` (rosbag2 metadata version 9). Each MCAP file carries, as
rosbag2_storage_mcap writes them, the channel metadata ``offered_qos_profiles`` and
``topic_type_hash`` and a metadata record named ``rosbag2`` whose ``serialized_metadata``
is the bag's metadata at the time: one when the file is opened, one when it is closed.
With ``compression_mode="file"`` each file is zstd-compressed to ``DIR_<i>.mcap.zstd``
once closed (the original removed) as rosbag2_compression does; rosbag2's mcap storage
refuses ``message`` compression and so does this writer (MCAP chunk compression is the
storage's own, see :class:`~.writing.BagWriter`). doc/bags.md compares field by field.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from . import BagError, yaml_out
from .encoding import qos_profiles_yaml
from .writing import BagWriter

METADATA_VERSION = 9
STORAGE_IDENTIFIER = "mcap"
METADATA_FILE = "metadata.yaml"
#: rosbag2_storage_mcap's get_minimum_split_file_size() [bytes]
MIN_SPLIT_SIZE = 1024
#: rosbag2's initial starting time: std::chrono::nanoseconds::max(), until a message
NO_TIME = (1 << 63) - 1
COMPRESSION_MODES = ("none", "file", "message")
COMPRESSION_FORMATS = ("zstd",)
#: zstd level of a whole-file compression: rosbag2_compression_zstd streams with a fresh
#: context, i.e. zstd's default level
FILE_ZSTD_LEVEL = 3


@dataclass
class Topic:
    """One recorded topic, as rosbag2's TopicMetadata."""

    name: str
    type: str
    definition: str | bytes
    offered_qos_profiles: list[dict]  # from encoding.qos_profile
    type_description_hash: str = ""  # "RIHS01_<64 hex>", "" when unknown (as rosbag2)
    definition_encoding: str = "ros2msg"
    message_count: int = 0

    def metadata(self) -> dict:
        return {"name": self.name, "type": self.type, "serialization_format": "cdr",
                "offered_qos_profiles": list(self.offered_qos_profiles),
                "type_description_hash": self.type_description_hash}

    def channel_metadata(self) -> dict[str, str]:
        """The MCAP channel's metadata as rosbag2_storage_mcap writes it."""
        return {"offered_qos_profiles": qos_profiles_yaml(self.offered_qos_profiles),
                "topic_type_hash": self.type_description_hash}


@dataclass
class _File:
    path: str
    starting_time: int = NO_TIME
    duration: int = 0
    message_count: int = 0


@dataclass
class _State:
    """rosbag2_cpp's BagMetadata as the writer keeps it."""

    relative_file_paths: list[str] = field(default_factory=list)
    files: list[_File] = field(default_factory=list)
    duration: int = 0
    starting_time: int = NO_TIME
    message_count: int = 0
    topics: list[Topic] | None = None  # filled when the bag is finalized


def check_split_options(max_bag_size: int, max_bag_duration: float) -> None:
    """Refuse splitting limits rosbag2 refuses (size below the storage's minimum).

    Raises:
        BagError: a negative limit, or a size between 1 and 1023 bytes.
    """
    if max_bag_size < 0 or max_bag_duration < 0:
        raise BagError("--max-bag-size and --max-bag-duration must be 0 (no split) or "
                       "positive")
    if 0 < max_bag_size < MIN_SPLIT_SIZE:
        raise BagError(f"--max-bag-size {max_bag_size} is below the mcap storage's minimum "
                       f"split size ({MIN_SPLIT_SIZE} bytes); give 0 (no split) or more")


def check_compression(mode: str, compression_format: str) -> None:
    """Refuse what ``ros2 bag record -s mcap`` refuses.

    Raises:
        BagError: an unknown mode or format, a format without a mode (ros2bag: "Cannot
            specify compression format without a compression mode"), a mode without a
            format, or message mode (the mcap storage plugin refuses it).
    """
    if mode not in COMPRESSION_MODES:
        raise BagError(f"unknown compression mode {mode!r}; use {', '.join(COMPRESSION_MODES)}")
    if compression_format and compression_format not in COMPRESSION_FORMATS:
        raise BagError(f"unknown compression format {compression_format!r}; use zstd")
    if compression_format and mode == "none":
        raise BagError("--compression-format needs --compression-mode file (as ros2 bag "
                       "record: no format without a mode)")
    if mode == "message":
        raise BagError("--compression-mode message: rosbag2's mcap storage does not support "
                       "message compression (ros2 bag record -s mcap refuses it too); the "
                       "MCAP chunks are already zstd-compressed, or use --compression-mode "
                       "file")
    if mode == "file" and not compression_format:
        raise BagError("--compression-mode file needs --compression-format zstd")


def bag_metadata(state: _State, compression_format: str, compression_mode: str,
                 custom_data: dict[str, str], ros_distro: str) -> dict:
    """rosbag2's BagMetadata node (yaml.hpp convert<BagMetadata>::encode), keys in its
    order; times [ns]."""
    topics = state.topics or []
    return {
        "version": METADATA_VERSION,
        "storage_identifier": STORAGE_IDENTIFIER,
        "duration": {"nanoseconds": state.duration},
        "starting_time": {"nanoseconds_since_epoch": state.starting_time},
        "message_count": state.message_count,
        "topics_with_message_count": [
            {"topic_metadata": t.metadata(), "message_count": t.message_count}
            for t in topics],
        "compression_format": compression_format,
        "compression_mode": compression_mode,
        "relative_file_paths": list(state.relative_file_paths),
        "files": [{"path": f.path,
                   "starting_time": {"nanoseconds_since_epoch": f.starting_time},
                   "duration": {"nanoseconds": f.duration},
                   "message_count": f.message_count} for f in state.files],
        "custom_data": dict(custom_data) or None,  # yaml-cpp writes an empty map as ~
        "ros_distro": ros_distro,
    }


def metadata_yaml(metadata: dict) -> str:
    """The text of ``metadata.yaml`` (MetadataIo::write_metadata)."""
    return yaml_out.dump({"rosbag2_bagfile_information": metadata})


def _compress_file(path: Path) -> Path:
    """``path`` zstd-compressed to ``path.zstd`` (one frame), the original removed."""
    import zstandard

    target = path.with_name(path.name + ".zstd")
    try:
        with open(path, "rb") as source, open(target, "xb") as out:
            zstandard.ZstdCompressor(level=FILE_ZSTD_LEVEL).copy_stream(source, out)
            out.flush()
            os.fsync(out.fileno())
        path.unlink()
    except OSError as exc:
        raise BagError(f"cannot compress {path} to {target.name}: {exc.strerror}") from None
    return target


class Rosbag2Writer:
    """A rosbag2 folder (metadata version 9, mcap storage) fed with serialised messages.

    Args:
        folder: the bag folder to create (an existing one is refused, as rosbag2 does).
        max_bag_size: split when the file written reaches this size [bytes]; 0 = never.
            The size is what has reached the file (closed chunks), as the mcap storage
            reports it.
        max_bag_duration: split when a message is more than this after the file's first
            message [s]; 0 = never.
        compression_mode: "none" or "file" ("message" is refused, see module doc).
        compression_format: "zstd" with "file", else "".
        flush_interval: longest time [s] data wait in memory (see BagWriter).
        chunk_size: MCAP chunk size [bytes] (see BagWriter).
        custom_data: rosbag2's custom_data (string to string).
        ros_distro: written as ros_distro (default: $ROS_DISTRO, else "jazzy").
    """

    def __init__(self, folder: str | Path, max_bag_size: int = 0,
                 max_bag_duration: float = 0.0, compression_mode: str = "none",
                 compression_format: str = "", flush_interval: float = 1.0,
                 chunk_size: int = 1024 * 1024, custom_data: dict[str, str] | None = None,
                 ros_distro: str | None = None) -> None:
        check_split_options(max_bag_size, max_bag_duration)
        check_compression(compression_mode, compression_format)
        self.folder = Path(folder)
        self._max_size = int(max_bag_size)
        self._max_duration_ns = int(round(max_bag_duration * 1e9))
        self._file_mode = compression_mode == "file"
        # rosbag2 writes "" and "" without compression (SequentialWriter), the upper-case
        # mode and the format with it (SequentialCompressionWriter).
        self._compression = ((compression_format, compression_mode.upper())
                             if self._file_mode else ("", ""))
        self._flush_interval = flush_interval
        self._chunk_size = chunk_size
        self._custom = dict(custom_data or {})
        self._distro = ros_distro if ros_distro is not None else (
            os.environ.get("ROS_DISTRO") or "jazzy")
        try:
            self.folder.mkdir(parents=True, exist_ok=False)
        except FileExistsError:
            raise BagError(f"output folder {self.folder} exists already: a recording never "
                           "replaces one (give a new name)") from None
        except OSError as exc:
            raise BagError(f"cannot create bag folder {self.folder}: {exc.strerror}") from None
        self._topics: dict[str, Topic] = {}
        self._channels: dict[str, int] = {}
        self._state = _State()
        self._writer: BagWriter | None = None
        self.closed = False
        # The first file is listed before its opening record (SequentialWriter::open calls
        # init_metadata first); a split file after it (split_bagfile_local).
        self._state.relative_file_paths.append(self._file_name(0))
        self._state.files.append(_File(self._file_name(0)))
        self._open_file(0)

    # -- files --------------------------------------------------------------------

    def _file_name(self, index: int) -> str:
        return f"{self.folder.name}_{index}.mcap"  # SequentialWriter::format_storage_uri

    def _metadata(self) -> dict:
        return bag_metadata(self._state, *self._compression, self._custom, self._distro)

    def _record_metadata(self) -> None:
        """The MCAP ``rosbag2`` record (McapStorage::update_metadata)."""
        self._writer.metadata("rosbag2", {
            "serialized_metadata": yaml_out.dump(self._metadata())})

    def _open_file(self, index: int) -> None:
        # Chunks zstd-compressed, unless the whole file is compressed afterwards (then
        # plain, as the mcap storage's default: compressing twice gains nothing).
        self._writer = BagWriter(self.folder / self._file_name(index),
                                 flush_interval=self._flush_interval,
                                 chunk_size=self._chunk_size,
                                 compression="none" if self._file_mode else "zstd",
                                 create="new")
        self._record_metadata()
        self._channels = {}
        for topic in self._topics.values():
            self._register(topic)

    def _close_file(self) -> None:
        """Close the open file; compress it in file mode (its listed name follows)."""
        writer, self._writer = self._writer, None
        writer.close()
        if self._file_mode:
            compressed = _compress_file(writer.path)
            paths = self._state.relative_file_paths
            paths[paths.index(writer.path.name)] = compressed.name
            # rosbag2 renames relative_file_paths only: files[].path keeps the .mcap name

    def _split(self) -> None:
        self._record_metadata()
        self._close_file()
        index = len(self._state.relative_file_paths)
        self._open_file(index)
        self._state.relative_file_paths.append(self._file_name(index))
        self._state.files.append(_File(self._file_name(index)))

    def _should_split(self, t_ns: int) -> bool:
        if self._max_size and self._writer.size() >= self._max_size:
            return True
        return bool(self._max_duration_ns) and (
            t_ns - self._state.files[-1].starting_time > self._max_duration_ns)

    # -- topics and messages --------------------------------------------------------

    def _register(self, topic: Topic) -> None:
        self._channels[topic.name] = self._writer.channel(
            topic.name, topic.type, definition=topic.definition,
            encoding=topic.definition_encoding, metadata=topic.channel_metadata())

    def add_topic(self, topic: Topic) -> None:
        """Register a topic (in every file from now on, as rosbag2 re-creates its topics
        in each split file). A topic added twice keeps its first metadata."""
        if topic.name in self._topics:
            return
        self._topics[topic.name] = topic
        self._register(topic)

    def write(self, topic: str, log_time_ns: int, data: bytes,
              publish_time_ns: int | None = None) -> None:
        """One serialised (CDR) message received at ``log_time_ns`` [ns]."""
        if topic not in self._topics:
            raise BagError(f"topic {topic} was not added before its first message")
        state = self._state
        if self._should_split(log_time_ns):
            self._split()
            state.files[-1].starting_time = log_time_ns
        current = state.files[-1]
        state.starting_time = min(state.starting_time, log_time_ns)
        current.starting_time = min(current.starting_time, log_time_ns)
        state.duration = max(state.duration, log_time_ns - state.starting_time)
        current.duration = max(current.duration, log_time_ns - current.starting_time)
        current.message_count += 1
        self._writer.write(self._channels[topic], log_time_ns, data, publish_time_ns)
        self._topics[topic].message_count += 1

    def flush_if_due(self) -> None:
        """Write the open chunk if its oldest message waited ``flush_interval``."""
        if self._writer is not None:
            self._writer.flush_if_due()

    @property
    def file_paths(self) -> list[Path]:
        """The bag's files, in order, as listed so far."""
        return [self.folder / name for name in self._state.relative_file_paths]

    def close(self) -> dict:
        """Finish the last file, compress it (file mode), write metadata.yaml; returns the
        metadata written."""
        if self.closed:
            return self._metadata()
        self.closed = True
        state = self._state
        state.topics = list(self._topics.values())  # SequentialWriter::finalize_metadata
        state.message_count = sum(t.message_count for t in state.topics)
        self._record_metadata()
        self._close_file()
        metadata = self._metadata()
        path = self.folder / METADATA_FILE
        try:
            with open(path, "x", encoding="utf-8") as out:
                out.write(metadata_yaml(metadata))
                out.flush()
                os.fsync(out.fileno())
        except OSError as exc:
            raise BagError(f"cannot write {path}: {exc.strerror}") from None
        return metadata

    def abandon(self) -> None:
        """Stop on an error: the open file keeps what reached the disk; no metadata.yaml
        (a reader then takes the split files by index, as after a crash)."""
        if not self.closed:
            self.closed = True
            if self._writer is not None:
                self._writer.abandon()

    def __enter__(self) -> Rosbag2Writer:
        return self

    def __exit__(self, kind, exc, traceback) -> None:
        if kind is None:
            self.close()
        else:
            self.abandon()
