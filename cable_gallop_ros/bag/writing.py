"""The MCAP writer: a bag in the ROS 2 profile with bounded loss.

Crash safety: the open chunk is closed and written, and the file flushed to disk, at
least every ``flush_interval`` seconds (and when it reaches ``chunk_size``). After a
kill -9 the file holds every closed chunk; :func:`.reading.read_bag` reads it without a
summary section and reports the loss, and :func:`.recovery.recover_bag` rewrites it as a
complete, indexed file that any MCAP reader opens. The MCAP library is imported when a
writer is made.
"""

from __future__ import annotations

import contextlib
import os
import time
from pathlib import Path

from .. import __version__
from ..files import FileInputError, OutputFile
from . import BagError
from .encoding import MESSAGE_DEFINITIONS, QOS_PROFILES


class BagWriter:
    """An MCAP file in the ROS 2 profile with time-bounded chunk flushing.

    Args:
        path: file to write (a character device is written in place; a FIFO, socket or
            folder is refused). How, by ``create`` (see :class:`files.OutputFile`):
            "auto": created at the path itself when nothing is there (after a crash it
            holds every flushed chunk), else written beside it and renamed onto it when
            closed complete; "new": created at the path itself, an existing file refused
            (a recording); "replace": always beside it and renamed when complete (a
            command's output: a failed write leaves the previous file intact and no
            partial file).
        flush_interval: longest time [s] a message waits in memory before its chunk
            is written and the file synced.
        chunk_size: chunk size [bytes] that also closes a chunk.
        compression: "zstd", "lz4" or "none".
        clock: monotonic clock [s] deciding when to flush (for tests).
    """

    def __init__(self, path: str | Path, flush_interval: float = 1.0,
                 chunk_size: int = 1024 * 1024, compression: str = "zstd",
                 clock=time.monotonic, create: str = "auto") -> None:
        if not flush_interval > 0.0:
            raise BagError(f"flush interval must be positive, got {flush_interval!r}")
        from mcap.writer import CompressionType, Writer

        kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                 "none": CompressionType.NONE}
        if compression not in kinds:
            raise BagError(f"unknown compression {compression!r}; use zstd, lz4 or none")
        self.path = Path(path)
        try:
            if create not in ("auto", "new", "replace"):
                raise BagError(f"unknown create mode {create!r}; use auto, new or replace")
            self._output = OutputFile(self.path, "bag", binary=True,
                                      exclusive=create == "new",
                                      in_place_if_new=create == "auto")
        except FileInputError as exc:
            raise BagError(str(exc)) from None
        self._stream = self._output.stream
        self._writer = Writer(self._stream, chunk_size=chunk_size,
                              compression=kinds[compression], enable_crcs=True)
        try:
            self._writer.start(profile="ros2", library=f"cable_gallop_ros {__version__}")
            self._writer.flush()  # the header reaches the disk at once: a crash leaves MCAP
        except OSError as exc:
            raise BagError(str(self._output.failed(exc))) from None
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._flush_interval = flush_interval
        self._clock = clock
        self._pending_since: float | None = None
        self._sequence: dict[int, int] = {}
        self.closed = False

    def channel(self, topic: str, type_name: str, qos: str = "reliable",
                definition: str | bytes | None = None, metadata: dict[str, str] | None = None,
                encoding: str = "ros2msg") -> int:
        """Channel id of ``topic`` (registered on first use).

        Args:
            topic: full topic name.
            type_name: e.g. "std_msgs/msg/Float64".
            qos: "sensor", "reliable" or "latched": the offered QoS written for rosbag2.
            definition: schema text for types not in MESSAGE_DEFINITIONS.
            metadata: the channel metadata to write instead of ``qos`` (e.g. the
                publishers' own offered_qos_profiles, see :func:`qos_profiles_yaml`).
            encoding: the schema encoding of ``definition`` ("ros2msg", "ros2idl").
        """
        if topic in self._channels:
            return self._channels[topic]
        if type_name not in self._schemas:
            text = definition if definition is not None else MESSAGE_DEFINITIONS.get(type_name)
            if text is None:
                raise BagError(f"no message definition for {type_name}")
            data = text.encode("utf-8") if isinstance(text, str) else bytes(text)
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding=encoding, data=data)
        if metadata is None:
            if qos not in QOS_PROFILES:
                raise BagError(f"unknown QoS {qos!r}; use {', '.join(QOS_PROFILES)}")
            metadata = {"offered_qos_profiles": QOS_PROFILES[qos]}
        channel_id = self._writer.register_channel(
            topic=topic, message_encoding="cdr", schema_id=self._schemas[type_name],
            metadata=dict(metadata),
        )
        self._channels[topic] = channel_id
        return channel_id

    def write(self, channel_id: int, log_time_ns: int, data: bytes,
              publish_time_ns: int | None = None) -> None:
        """Add one serialised message; log time from the recorder's clock [ns]."""
        sequence = self._sequence.get(channel_id, 0)
        self._sequence[channel_id] = sequence + 1
        self._writer.add_message(
            channel_id=channel_id, log_time=log_time_ns, data=data,
            publish_time=log_time_ns if publish_time_ns is None else publish_time_ns,
            sequence=sequence,
        )
        if self._pending_since is None:
            self._pending_since = self._clock()
        self.flush_if_due()

    def metadata(self, name: str, values: dict[str, str]) -> None:
        """A metadata record (string to string map)."""
        self._writer.add_metadata(name, {str(k): str(v) for k, v in values.items()})

    def flush_if_due(self) -> None:
        """Write the open chunk if its oldest message waited ``flush_interval``."""
        if self._pending_since is not None and (
            self._clock() - self._pending_since >= self._flush_interval
        ):
            self.flush()

    def flush(self) -> None:
        """Write the open chunk now and sync the file to disk."""
        self._writer.flush()  # closes the chunk in progress and writes what is buffered
        self._output.sync()
        self._pending_since = None

    def size(self) -> int:
        """Bytes handed to the file so far [bytes]: closed chunks, not the open one."""
        return self._stream.tell()

    def still_at_path(self) -> bool:
        """Whether the file written is still the one at :attr:`path` (not deleted, moved
        away or replaced: writing on would fill a file nobody can find); for a file to be
        renamed onto the path when closed, whether its temporary file is still there."""
        try:
            here = os.stat(self._output.written_path)
        except OSError:
            return False
        written = os.fstat(self._stream.fileno())
        return (here.st_dev, here.st_ino) == (written.st_dev, written.st_ino)

    def close(self) -> None:
        """Finish the file: last chunk, indexes, summary, footer."""
        if self.closed:
            return
        self.closed = True
        try:
            self._writer.finish()
        except OSError as exc:
            raise BagError(str(self._output.failed(exc))) from None
        try:
            self._output.commit()
        except FileInputError as exc:
            raise BagError(str(exc)) from None

    def abandon(self) -> None:
        """Stop writing without finishing: a file being replaced is left as it was (the
        new one removed); one created at its path keeps what reached the disk."""
        if not self.closed:
            self.closed = True
            self._output.discard()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, kind, exc, traceback) -> None:
        if kind is None:
            self.close()
            return
        if self._output.written_path == self.path and not isinstance(exc, OSError):
            # Written at its path: finished with what it holds, as a crash-safe file is.
            with contextlib.suppress(BagError, OSError, ValueError):
                self.close()
        else:
            self.abandon()  # a file it was to replace stays as it was
        if isinstance(exc, OSError):
            raise BagError(f"cannot write bag {self.path}: {exc.strerror}") from None

