"""The one recorder of the monitor's inputs and outputs, shared by the node and the replay.

Both write the same MCAP: the wind and accelerometer inputs as received (CDR, stamped
with the time the monitor used), every per-stay output topic as published (the health
values of an accelerometer window at the log time of the sample that cut it), the alerts and the
/diagnostics arrays, plus metadata records saying what produced them. Everything is
encoded here (ROS-free CDR from :mod:`bag.encoding`; the fleet message by
:class:`FleetMessages`, whose bytes the node both publishes and records), so a node
recording and an offline replay of it hold byte-identical messages where they hold the
same events. The names are :mod:`outputs`'.
"""

from __future__ import annotations

import collections
import contextlib
import math
import os
from collections.abc import Callable
from pathlib import Path

from .bag import BagError
from .bag.encoding import Float64MultiArrayEncoder, encode_float64, encode_string
from .bag.writing import BagWriter
from .monitor import StaySpec, Update
from .outputs import (
    ALERTS_TOPIC,
    DIAGNOSTICS_TOPIC,
    FLEET_DATA_OFFSET,
    FLEET_FIELDS,
    FLEET_TOPIC,
    fleet_layout,
    fleet_values,
    output_topic,
    published_values,
)

PARAMETERS_METADATA = "cable_gallop_ros.parameters"
STAY_METADATA_PREFIX = "cable_gallop_ros.stay."


class FleetMessages:
    """CDR of the fleet messages (std_msgs/Float64MultiArray, :func:`outputs.fleet_layout`)
    of the stays ``names``, in that order. Each message is encoded once: the node publishes
    those bytes and hands the same to :meth:`OutputRecorder.record_update`. The layout,
    which names every stay, is encoded once for all messages."""

    def __init__(self, names: tuple[str, ...]) -> None:
        self._encoder = Float64MultiArrayEncoder(
            fleet_layout(names), FLEET_DATA_OFFSET + len(names) * len(FLEET_FIELDS),
            FLEET_DATA_OFFSET)

    def encode(self, update: Update) -> bytes:
        """The fleet message of ``update`` (whose stays are the ``names`` given)."""
        return self._encoder.encode(fleet_values(update))


def stay_metadata(stay: StaySpec) -> dict[str, str]:
    """What a recording says of one stay: model, cable, coefficient set, bearing, software."""
    model = stay.evaluator.model
    return {
        "model_id": model.model_id,
        "cable": model.cable_name,
        "aero_sets": ",".join(model.set_names),
        "chord_bearing_deg": repr(math.degrees(stay.evaluator.chord_bearing)),
        "input_digest": str(model.provenance.get("input_digest", "")),
        "software": str(model.provenance.get("software", "")),
    }


def unused_path(path: str | Path) -> Path:
    """``path``, or if a file is there already the first free ``<stem>.<k><suffix>``: a
    recording never replaces an earlier one (a monitor restarted with the same
    record_path keeps every run)."""
    path = Path(path)
    k = 0
    candidate = path
    while _taken(candidate):
        k += 1
        candidate = path.with_name(f"{path.stem}.{k}{path.suffix}")
    return candidate


def _taken(path: Path) -> bool:
    """Whether anything is at ``path`` (a name the file system refuses, e.g. too long,
    is left to the writer, which says why in one line)."""
    try:
        os.lstat(path)
    except FileNotFoundError:
        return False
    except (OSError, ValueError):
        return False
    return True


class _WindowSlot:
    """The place of a window in analysis in the recording (see
    :meth:`OutputRecorder.reserve_window`): its records once analysed, and whether more
    can come."""

    __slots__ = ("records", "closed")

    def __init__(self) -> None:
        self.records: list[list] = []
        self.closed = False


def _ready(entry) -> bool:
    """A held record can be written: data there, or a closed slot whose records have."""
    if isinstance(entry, _WindowSlot):
        return entry.closed and all(record[4] is not None for record in entry.records)
    return entry[4] is not None


class OutputRecorder:
    """An MCAP recording of the monitor (see the module docstring).

    Args:
        path: the MCAP file to create (an existing file is never replaced: see
            ``keep_existing``).
        namespace: the node's namespace (outputs are recorded under it).
        flush_interval: longest time [s] recorded data wait in memory.
        wait_for_clock: the times come from a sim-time clock, which reads 0 until the
            first /clock message. Nothing is written at such a time (a bag starting at
            log time 0 would claim to span decades); the latest alert given before the
            clock was valid is the current state for late subscribers, so it is written
            at the first valid time instead.
        keep_going: on a write failure (full disk, vanished folder) stop recording and
            say why in :attr:`failure` instead of raising (the node: monitoring must go on
            when its recorder fails); False raises BagError (the replay: its output is
            the point).
        keep_existing: write to :func:`unused_path` of ``path`` (the node); False
            replaces a file there (the replay's explicit output).

    Attributes:
        path: the file actually written.
        failure: why recording stopped, or None while it works.
    """

    def __init__(self, path: str | Path, namespace: str, flush_interval: float = 1.0,
                 wait_for_clock: bool = False, keep_going: bool = False,
                 keep_existing: bool = False) -> None:
        self.path = unused_path(path) if keep_existing else Path(path)
        self.writer = BagWriter(self.path, flush_interval=flush_interval,
                                create="new" if keep_existing else "replace")
        self.namespace = namespace.rstrip("/")
        self.failure: str | None = None
        self._keep_going = keep_going
        self._channels: dict[str, int] = {}
        self._waiting = wait_for_clock
        self._held_alert: str | None = None
        # Records waiting behind a /diagnostics array being encoded (its data still None)
        # or a window still being analysed (a _WindowSlot not closed yet).
        self._held: collections.deque = collections.deque()
        self._filling: _WindowSlot | None = None  # the slot written into, if any

    def _guarded(self, action, *args) -> None:
        """Run a write; a failure stops the recording (or raises, see ``keep_going``)."""
        if self.failure is not None:
            return
        try:
            action(*args)
        except (OSError, BagError) as exc:
            reason = getattr(exc, "strerror", None) or str(exc)
            if not self._keep_going:
                self.writer.abandon()  # a file it was to replace stays as it was
                raise BagError(f"writing {self.path} failed: {reason}") from None
            self.failure = f"writing {self.path} failed: {reason}"
            try:
                self.writer.close()
            except (OSError, BagError, ValueError):
                pass  # the file holds what reached the disk; recover reads it

    def _clock_invalid(self, t_ns: int) -> bool:
        """True while the clock has not given a valid time; the first valid time writes
        the held alert."""
        if not self._waiting:
            return False
        if t_ns <= 0:
            return True
        self._waiting = False
        if self._held_alert is not None:
            self.record_alert(self._held_alert, t_ns)
            self._held_alert = None
        return False

    def describe(self, stays: list[StaySpec], parameters: dict[str, str],
                 extra: dict[str, dict[str, str]] | None = None) -> None:
        """Metadata records: the parameters and every stay's model."""
        self._guarded(self.writer.metadata, PARAMETERS_METADATA, parameters)
        for stay in stays:
            self._guarded(self.writer.metadata, STAY_METADATA_PREFIX + stay.name,
                          stay_metadata(stay))
        for name, values in (extra or {}).items():
            self._guarded(self.writer.metadata, name, values)

    def _write(self, topic: str, type_name: str, qos: str, t_ns: int, data: bytes) -> None:
        self._hold_or_write([topic, type_name, qos, t_ns, data])

    def _hold_or_write(self, entry: list) -> None:
        if self._filling is not None:  # an analysed window's outputs, at its place
            self._filling.records.append(entry)
        elif self._held or not _ready(entry):  # behind one not ready yet, or not ready
            self._held.append(entry)
        else:
            self._write_now(*entry)

    def reserve_window(self, t_ns: int) -> _WindowSlot | None:
        """Keep the place, at the log time ``t_ns`` of the sample that cut it, of a window
        the node analyses on its worker thread; what is recorded meanwhile waits in memory
        behind it (the file stays in log-time order). Fill it with :meth:`filling`, or
        :meth:`close_slot` it empty (a window that gave no result)."""
        if self._clock_invalid(t_ns) or self.failure is not None:
            return None
        slot = _WindowSlot()
        self._hold_or_write(slot)
        return slot

    @contextlib.contextmanager
    def filling(self, slot: _WindowSlot | None):
        """Inside the block, what is recorded goes into ``slot`` (an analysed window's
        health values, alert and /diagnostics); the slot is closed at its end."""
        outer, self._filling = self._filling, slot
        try:
            yield
        finally:
            self._filling = outer
            self.close_slot(slot)

    def close_slot(self, slot: _WindowSlot | None) -> None:
        """Nothing more goes into ``slot``: it is written when it comes first."""
        if slot is not None:
            slot.closed = True
            self._release()

    def _write_now(self, topic: str, type_name: str, qos: str, t_ns: int,
                   data: bytes) -> None:
        channel = self._channels.get(topic)
        if channel is None:
            channel = self._channels[topic] = self.writer.channel(topic, type_name, qos)
        self.writer.write(channel, t_ns, data)

    def record_input(self, topic: str, type_name: str, data: bytes, t_ns: int) -> None:
        """A wind message as received (CDR) at the monitor's time ``t_ns``."""
        if not self._clock_invalid(t_ns):
            self._guarded(self._write, topic, type_name, "sensor", t_ns, data)

    def record_update(self, update: Update, fleet_message: bytes) -> None:
        """Every per-stay value the node publishes for ``update`` and its fleet message
        (the CDR published: :meth:`FleetMessages.encode`), at its sample time."""
        t_ns = update.wind.time_ns
        if self._clock_invalid(t_ns):
            return
        for result in update.stays:
            for suffix, value in published_values(result):
                topic = output_topic(self.namespace, f"{result.name}/{suffix}")
                self._guarded(self._write, topic, "std_msgs/msg/Float64", "reliable", t_ns,
                              encode_float64(value))
        self._guarded(self._write, output_topic(self.namespace, FLEET_TOPIC),
                      "std_msgs/msg/Float64MultiArray", "reliable", t_ns, fleet_message)

    def record_health(self, stay: str, values: list[tuple[str, float]], t_ns: int) -> None:
        """The health values of one analysed window of ``stay`` (topic suffix, value), at the
        log time ``t_ns`` of the accelerometer sample that cut the window."""
        if self._clock_invalid(t_ns):
            return
        for suffix, value in values:
            self._guarded(self._write, output_topic(self.namespace, f"{stay}/{suffix}"),
                          "std_msgs/msg/Float64", "reliable", t_ns, encode_float64(value))

    def record_alert(self, text: str, t_ns: int) -> None:
        """An alerts message (latched topic)."""
        if self._clock_invalid(t_ns):
            self._held_alert = text
            return
        self._guarded(self._write, output_topic(self.namespace, ALERTS_TOPIC),
                      "std_msgs/msg/String", "latched", t_ns, encode_string(text))

    def record_diagnostics(self, data: bytes, t_ns: int) -> None:
        """A /diagnostics array (its CDR ``data``) stamped ``t_ns``."""
        self.reserve_diagnostics(t_ns)(data)

    def reserve_diagnostics(self, t_ns: int) -> Callable[[bytes], None]:
        """Keep the place of the /diagnostics array stamped ``t_ns`` while it is encoded
        (the node encodes a large fleet's in slices); returns the function that records
        its CDR. What is recorded in the meantime waits in memory behind it: the file
        stays in log-time order, and the array at its stamp, where a replay ticks."""
        if self._clock_invalid(t_ns) or self.failure is not None:
            return lambda _data: None
        entry = [DIAGNOSTICS_TOPIC, "diagnostic_msgs/msg/DiagnosticArray", "reliable", t_ns,
                 None]
        self._hold_or_write(entry)

        def record(data: bytes) -> None:
            entry[4] = data
            self._release()

        return record

    def _release(self, everything: bool = False) -> None:
        """Write the held records up to the first that is not ready: an array not encoded
        yet, a window slot not closed or holding such an array (``everything``: all of
        them, skipping what is not ready)."""
        held = self._held
        while held and (everything or _ready(held[0])):
            entry = held.popleft()
            for record in entry.records if isinstance(entry, _WindowSlot) else (entry,):
                if record[4] is not None:
                    self._guarded(self._write_now, *record)

    def flush_if_due(self) -> None:
        """Write what waited ``flush_interval``; a recording whose file was deleted or
        moved away has failed (what it writes from now on would be lost)."""
        self._guarded(self.writer.flush_if_due)
        if self.failure is None and not self.writer.still_at_path():
            self._guarded(self._vanished)

    def _vanished(self) -> None:
        raise BagError("the file was deleted or moved away while recording")

    def close(self) -> None:
        self._release(everything=True)
        self._guarded(self.writer.close)
