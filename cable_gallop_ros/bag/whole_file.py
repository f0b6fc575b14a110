"""Bag files rosbag2 compressed whole (``ros2 bag record --compression-mode file``):
each ``DIR_<i>.mcap.zstd`` decompressed once per process into a temporary folder, so that
the readers of :mod:`.reading` read it like any other MCAP file."""

from __future__ import annotations

from pathlib import Path

from ..files import shown
from . import BagError, BagMissingError

_DECOMPRESSED: dict[tuple[Path, int, int], Path] = {}  # (file, size, mtime ns) -> copy
_SPARE_BYTES = 1 << 30  # left free on the temporary folder's disk by a decompression


def decompressed(path: Path) -> Path:
    """The MCAP file of a bag file rosbag2 compressed whole with zstd (``*.mcap.zstd``,
    ``--compression-mode file``), decompressed once per process into a temporary folder
    (removed at exit) that every reader then reads like any other file.

    Raises:
        BagMissingError: the file cannot be read; BagError: not a zstd stream, or it
            would fill the temporary folder's disk.
    """
    import atexit
    import shutil
    import tempfile

    import zstandard

    try:
        info = path.stat()
    except OSError as exc:
        raise BagMissingError(f"cannot read bag {shown(str(path))}: {exc.strerror}") from None
    key = (path, info.st_size, info.st_mtime_ns)
    if key in _DECOMPRESSED:
        return _DECOMPRESSED[key]
    try:
        folder = Path(tempfile.mkdtemp(prefix="cable_gallop_zstd_"))
    except OSError as exc:
        raise BagError(f"{shown(str(path))}: no temporary folder to decompress it into "
                       f"({exc.strerror})") from None
    atexit.register(shutil.rmtree, folder, True)
    target = folder / path.stem  # DIR_0.mcap.zstd -> DIR_0.mcap
    room = shutil.disk_usage(folder).free - _SPARE_BYTES
    written = 0
    try:
        with open(path, "rb") as source, open(target, "wb") as out:
            reader = zstandard.ZstdDecompressor().stream_reader(source)
            while block := reader.read(1 << 20):
                written += len(block)
                if written > room:
                    raise BagError(f"{shown(str(path))}: decompressed it would leave less than "
                                   f"{_SPARE_BYTES >> 30} GiB free in {folder.parent}")
                out.write(block)
    except zstandard.ZstdError as exc:
        shutil.rmtree(folder, True)
        raise BagError(f"{shown(str(path))} is not a zstd-compressed file ({exc})") from None
    except OSError as exc:  # the bag unreadable, or the temporary disk full or read-only
        shutil.rmtree(folder, True)
        raise BagError(f"{shown(str(path))}: cannot decompress it into {folder.parent} "
                       f"({exc.strerror})") from None
    except BaseException:
        shutil.rmtree(folder, True)
        raise
    _DECOMPRESSED[key] = target
    return target
