"""Many bags: an archive replayed in parallel, locally or on a Dask cluster, and merged.

Inputs: bags (an MCAP file, or a rosbag2 folder: its split files read as one recording,
as ``cable-gallop replay FOLDER`` reads it; see :func:`bag.reading.bag_files`) and folders of
bags (any other folder: every .mcap directly inside, sorted by name, then every rosbag2
folder inside, by name).

The rule for state across bags: **each bag replays independently**, from a fresh
monitor (STALE until its first pair, its own final STALE) and fresh accelerometer
windows (a window never spans two bags). Nothing is guessed from
timestamps. So a bag boundary shows as a short STALE (the window starts empty again),
the per-bag summaries add up to the merged one, and the result does not depend on how
bags are spread over workers: they are merged per stay in time order (start time, then
path) whatever the worker count or the engine that ran them. A bag with the stays'
accelerometers (the parameters give them) is replayed with its cable health, and every
analysed window joins its stay's archive statistics (:mod:`archive_health`).

Parallelism: ``jobs`` local processes (:class:`concurrent.futures.ProcessPoolExecutor`)
or a Dask distributed scheduler (``scheduler``: its address, or a
``distributed.Client``); the setup (stays, models, settings) is shipped to each
worker once.
"""

from __future__ import annotations

import logging
import math
import os
import socket
import time
from collections.abc import Callable
from concurrent.futures import CancelledError, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path

from .archive_health import HealthSeries, series_text
from .archive_stats import Episodes, ExceedanceAccumulator, ExceedanceTable, episodes
from .bag import BagError, BagMissingError
from .bag.reading import bag_files, bag_size, is_rosbag2_folder
from .errors import UserError
from .files import is_folder, printable
from .monitor import NS_PER_S
from .replay.engines import replay_bag
from .replay.setup import ReplayOptions, ReplaySetup

WARN_OR_WORSE = ("WARN", "ERROR")
#: How long connecting to a Dask scheduler may take before it counts as unreachable [s].
CONNECT_TIMEOUT_S = 10.0
#: Local worker processes at most (each takes about 100 MB): --jobs is capped at this and
#: at the number of bags.
MAX_JOBS = 32


class ArchiveError(UserError, ValueError):
    """An archive cannot be replayed as asked (no Dask, an unreachable scheduler)."""


# ---------------------------------------------------------------------------
# which bags


def archive_bags(inputs: list[str | Path]) -> list[Path]:
    """The bags of ``inputs`` (bags and folders of bags, see the module docstring), in
    order.

    Raises:
        BagError: an input that does not exist, bad rosbag2 metadata, a folder without bags.
    """
    out: list[Path] = []
    for item in map(Path, inputs):
        if is_folder(item) and not is_rosbag2_folder(item):
            entries = sorted(item.iterdir())
            found = [p for p in entries if p.suffix == ".mcap" and p.is_file()]
            found += [p for p in entries if is_rosbag2_folder(p)]
            if not found:
                raise BagError(f"{item}: a folder without .mcap files or rosbag2 bags")
        else:
            found = [item]
        for bag in found:
            bag_files(bag)  # a missing file or bad rosbag2 metadata: refused before any replay
        out += found
    return out


# ---------------------------------------------------------------------------
# one bag


@dataclass
class BagResult:
    """One bag's replay: its summary (JSON form), exceedance table and timing.

    Attributes:
        bag: the bag (a file or a rosbag2 folder); summary:
            :meth:`replay.results.ReplaySummary.to_json` (empty when the bag failed).
        table: time per stay, sector, speed bin and level (None when the bag failed).
        seconds: wall time of the replay [s]; size: the bag's size [bytes].
        error: why the bag could not be replayed at all (a file that is not MCAP, no
            readable wind message, an unreadable file), None when it was replayed.
        missing: the bag could not be read where it was replayed (not found there, no
            permission): a lost bag, which makes the command fail (see
            :func:`missing_bags`), as opposed to a damaged one.
        worker: where a missing bag was looked for ("host pid N", or a Dask worker's
            address); "" otherwise (the results do not depend on the workers).
        health: per stay, (time [s], values) of each analysed accelerometer window.
    """

    bag: str
    summary: dict
    table: ExceedanceTable | None
    seconds: float
    size: int
    error: str | None = None
    missing: bool = False
    worker: str = ""
    health: dict[str, list[tuple[float, dict[str, float]]]] = field(default_factory=dict)

    @property
    def wind_messages(self) -> int:
        """Wind messages replayed (0 for a bag that failed)."""
        return self.summary.get("wind_messages", 0)

    @property
    def start_time(self) -> float | None:
        """The bag's first message [s, bag clock], None if it failed or had none."""
        return self.summary.get("start_time")


def replay_one(bag: str | Path, setup: ReplaySetup, options: ReplayOptions = ReplayOptions(),
                progress: Callable[[int, int], None] | None = None) -> BagResult:
    """Replay one bag from a fresh monitor (see the module docstring).

    A bag that cannot be replayed at all (not MCAP, cut before its first chunk, no
    readable wind, unreadable) is a result with ``error`` set, not an exception: one
    bad file does not stop an archive. Damaged chunks and truncation within a bag are
    the summary's ``losses``.
    """
    started = time.perf_counter()
    names = [s.name for s in setup.stays]
    accumulator = ExceedanceAccumulator(names, int(round(setup.settings.stale_timeout
                                                         * NS_PER_S)))
    try:
        size = bag_size(bag)
        summary = replay_bag(bag, setup, options, progress=progress,
                             exceedance=accumulator)
    except (BagError, OSError) as exc:
        missing = isinstance(exc, (BagMissingError, OSError))
        return BagResult(str(bag), {}, None, time.perf_counter() - started,
                         size_or_zero(bag), error=str(exc) or type(exc).__name__,
                         missing=missing, worker=_worker_name() if missing else "")
    return BagResult(str(bag), summary.to_json(), accumulator.table,
                     time.perf_counter() - started, size, health=summary.health_windows)


def _worker_name() -> str:
    """Where this process runs: a Dask worker's address, else host and process id."""
    try:
        from distributed import get_worker

        return f"Dask worker {get_worker().address}"
    except (ImportError, ValueError):  # not in a Dask task
        return f"{socket.gethostname()} pid {os.getpid()}"


def size_or_zero(bag: str | Path) -> int:
    """The bag's size [bytes], 0 when it cannot be measured (it is gone)."""
    try:
        return bag_size(bag)
    except (BagError, OSError):
        return 0


_WORKER: dict = {}


def _init_worker(task: Callable, shipped) -> None:
    _WORKER["task"], _WORKER["shipped"] = task, shipped


def _run_in_worker(bag: str):
    return _WORKER["task"](bag, _WORKER["shipped"])


def _replay_task(bag: str, shipped) -> BagResult:
    setup, options = shipped
    return replay_one(bag, setup, options)


# ---------------------------------------------------------------------------
# many bags


def map_bags(task: Callable, shipped, bags: list[Path], jobs: int, scheduler,
             finished: Callable, what: str = "replay") -> list:
    """``task(bag, shipped)`` for every bag on ``jobs`` local processes or a Dask
    scheduler (an address or a ``distributed.Client``), ``shipped`` sent to each worker
    once; each result passed through ``finished(bag as given, result)`` as it arrives.

    Returns:
        What ``finished`` returned, in the order the bags finished.

    Raises:
        ArchiveError: a worker process died, or the cluster is unreachable or failed
            (``what`` names the work in the message); nothing is returned then.
    """
    if scheduler is not None:
        return _on_dask(task, shipped, bags, scheduler, finished)
    results = []
    try:
        with ProcessPoolExecutor(max_workers=jobs, initializer=_init_worker,
                                 initargs=(task, shipped)) as pool:
            futures = {pool.submit(_run_in_worker, str(b)): str(b) for b in bags}
            results = [finished(futures[f], f.result()) for f in as_completed(futures)]
    except BrokenProcessPool:
        # A worker killed (out of memory, a signal): nothing of this run is merged.
        raise ArchiveError(
            f"a {what} worker process died after {len(results)} of {len(bags)} bags "
            "(killed? out of memory?); nothing was merged: run again, or with fewer "
            "--jobs") from None
    return results


def replay_archive(bags: list[Path], setup: ReplaySetup,
                   options: ReplayOptions = ReplayOptions(), jobs: int = 1,
                   scheduler=None, progress: Callable[[int, int, int], None] | None = None
                   ) -> list[BagResult]:
    """Replay every bag, ``jobs`` at a time (or on a Dask cluster), in time order.

    Args:
        bags: the bags (see :func:`archive_bags`).
        setup, options: how each is replayed.
        jobs: local worker processes (1: in this process); at most :data:`MAX_JOBS` and
            the number of bags are started.
        scheduler: a Dask distributed scheduler address ("tcp://host:8786") or a
            ``distributed.Client``; then ``jobs`` is not used.
        progress: optional callable(bytes_done, bytes_total, messages_done).

    Returns:
        The results sorted by start time, then path: the same whatever the workers.

    Raises:
        ArchiveError: ``options`` with a CSV or MCAP output (one bag's outputs).
    """
    if options.csv_path or options.mcap_path:
        raise ArchiveError("an archive is replayed without --csv or --mcap (they take one "
                           "bag)")
    total = sum(size_or_zero(b) for b in bags)
    done = [0, 0]

    def finished(bag: str, result: BagResult) -> BagResult:
        result.bag = bag  # named as the user named it (a Dask worker got it absolute)
        done[0] += result.size
        done[1] += result.wind_messages
        if progress is not None:
            progress(done[0], total, done[1])
        return result

    jobs = max(1, min(jobs, len(bags), MAX_JOBS))
    if scheduler is None and jobs <= 1:
        results = []
        for bag in bags:
            partial = None if progress is None else (
                lambda read, size, base=done[0]: progress(base + read, total, done[1]))
            results.append(finished(str(bag), replay_one(bag, setup, options, partial)))
    else:
        results = map_bags(_replay_task, (setup, options), bags, jobs, scheduler, finished)
    return sorted(results, key=lambda r: (r.start_time is None, r.start_time or 0.0, r.bag))


def _on_dask(task, shipped, bags, scheduler, finished) -> list:
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
        from distributed.scheduler import KilledWorker
    except ImportError as exc:
        raise ArchiveError(f"--scheduler needs dask distributed ({exc}); install it with "
                           "pip install 'cable_gallop_ros[cluster]'") from None
    if isinstance(scheduler, Client):
        client = scheduler
    else:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ArchiveError(f"cannot reach the Dask scheduler {scheduler}: {exc}") from None

    results: list = []
    # A lost scheduler makes the client log a traceback per reconnection attempt from
    # its own thread; the one line below says it instead.
    client_log = logging.getLogger("distributed.client")
    level = client_log.level
    client_log.setLevel(logging.CRITICAL)
    try:
        sent = client.scatter(shipped, broadcast=True)
        # Absolute paths: a worker's working folder is its own, not the client's.
        given = {str(Path(b).absolute()): str(b) for b in bags}
        futures = {client.submit(task, path, sent, pure=False): name
                   for path, name in given.items()}
        for future in dask_completed(list(futures)):
            results.append(finished(futures[future], future.result()))
        client_log.setLevel(level)  # kept quiet after a failure: it goes on retrying
        return results
    except (OSError, TimeoutError, CancelledError, KilledWorker) as exc:
        # The cluster went away or lost its workers mid-run (a task's own error is a
        # bug and keeps its traceback); CommClosedError is an OSError.
        reason = str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__
        raise ArchiveError(
            f"the Dask cluster of {scheduler_text(scheduler)} failed after {len(results)} of "
            f"{len(bags)} bags ({type(exc).__name__}: {reason}); nothing was merged") from None
    finally:
        if client is not scheduler:
            client.close()


def scheduler_text(scheduler) -> str:
    """A scheduler (an address or a ``distributed.Client``) for a message, without
    asking the scheduler (it may be gone)."""
    if isinstance(scheduler, str):
        return scheduler
    address = getattr(getattr(scheduler, "scheduler", None), "address", None)
    return address if isinstance(address, str) else "the client's scheduler"


# ---------------------------------------------------------------------------
# merged


@dataclass
class StayArchive:
    """One stay over the archive (times [s] of the bags' clock)."""

    seconds_in_level: dict[str, float] = field(default_factory=dict)
    level_changes: int = 0
    first_error_time: float | None = None
    first_error_bag: str | None = None
    peak_utilization: float = math.nan
    peak_bag: str | None = None
    least_margin: float = math.nan
    least_margin_time: float | None = None
    least_margin_bag: str | None = None
    warn_episodes: Episodes = field(default_factory=Episodes)
    error_episodes: Episodes = field(default_factory=Episodes)
    vibration: HealthSeries = field(default_factory=HealthSeries)

    def to_json(self) -> dict:
        def number(x):
            return None if isinstance(x, float) and math.isnan(x) else x

        return {
            "seconds_in_level": self.seconds_in_level,
            "hours_in_level": {k: v / 3600.0 for k, v in self.seconds_in_level.items()},
            "level_changes": self.level_changes,
            "first_error_time": self.first_error_time,
            "first_error_bag": self.first_error_bag,
            "peak_utilization": number(self.peak_utilization),
            "peak_bag": self.peak_bag,
            "least_margin": number(self.least_margin),
            "least_margin_time": self.least_margin_time,
            "least_margin_bag": self.least_margin_bag,
            "warn_or_worse_episodes": self.warn_episodes.to_json(),
            "error_episodes": self.error_episodes.to_json(),
            "vibration": self.vibration.to_json(),
        }


@dataclass
class ArchiveSummary:
    """Every bag's summary merged per stay, in time order."""

    bags: list[dict]
    stays: dict[str, StayArchive]
    table: ExceedanceTable
    wind_messages: int = 0
    updates: int = 0
    rejected: dict[str, int] = field(default_factory=dict)
    losses: list[str] = field(default_factory=list)
    covered_seconds: float = 0.0
    span_seconds: float = 0.0
    #: per stay and bag (in order), (time [s], level name) of each change (for figures)
    steps: dict[str, list[list[tuple[float, str]]]] = field(default_factory=dict)

    def to_json(self) -> dict:
        """JSON-ready form (documented in doc/json.md)."""
        return {
            "bags": self.bags,
            "wind_messages": self.wind_messages,
            "updates": self.updates,
            "covered_seconds": self.covered_seconds,
            "span_seconds": self.span_seconds,
            "stays": {name: {**s.to_json(), "exceedance": self.table.rows(name)}
                      for name, s in self.stays.items()},
            "rejected": self.rejected,
            "losses": self.losses,
        }


def merge(results: list[BagResult]) -> ArchiveSummary:
    """The archive's summary from per-bag results already in time order. A bag that
    failed is listed with its ``error`` (and among the losses) and adds nothing else.

    Raises:
        ArchiveError: no results, or no bag could be replayed.
    """
    if not results:
        raise ArchiveError("no bags to merge")
    replayed = [r for r in results if r.error is None]
    if not replayed:
        raise ArchiveError("no bag could be replayed: " + "; ".join(
            f"{r.bag}: {r.error}" for r in results))
    names = list(replayed[0].summary["stays"])
    merged = ArchiveSummary([], {n: StayArchive() for n in names},
                            ExceedanceTable.empty(names, replayed[0].table.sectors,
                                                  replayed[0].table.speed_edges))
    starts, ends = [], []
    for r in results:
        if r.error is not None:
            merged.bags.append({"bag": r.bag, "start_time": None, "end_time": None,
                                "duration": None, "wind_messages": 0, "updates": 0,
                                "losses": [], "error": r.error, "missing": r.missing,
                                "worker": r.worker or None})
            merged.losses.append(f"{r.bag}: not replayed"
                                 + (f" (missing on {r.worker})" if r.missing else "")
                                 + f": {r.error}")
            for name in names:  # steps stay aligned with bags
                merged.steps.setdefault(name, []).append([])
            continue
        s = r.summary
        merged.bags.append({"bag": r.bag, "start_time": s["start_time"],
                            "end_time": s["end_time"], "duration": s["duration"],
                            "wind_messages": s["wind_messages"], "updates": s["updates"],
                            "losses": s["losses"], "error": None, "missing": False,
                            "worker": None})
        merged.wind_messages += s["wind_messages"]
        merged.updates += s["updates"]
        merged.table = merged.table + r.table
        for reason, count in s["rejected"].items():
            merged.rejected[reason] = merged.rejected.get(reason, 0) + count
        merged.losses += [f"{r.bag}: {loss}" for loss in s["losses"]]
        if s["start_time"] is not None:
            starts.append(s["start_time"])
            ends.append(s["end_time"])
            merged.covered_seconds += s["duration"]
        for name in names:
            merged.steps.setdefault(name, []).append(
                [(c["time"], c["to"]) for c in s["changes"] if c["name"] == name])
        for name, one in s["stays"].items():
            a = merged.stays[name]
            for level, seconds in one["seconds_in_level"].items():
                a.seconds_in_level[level] = a.seconds_in_level.get(level, 0.0) + seconds
            a.level_changes += one["level_changes"]
            if one["first_error_time"] is not None and a.first_error_time is None:
                a.first_error_time, a.first_error_bag = one["first_error_time"], r.bag
            peak = one["peak_utilization"]
            if peak is not None and (math.isnan(a.peak_utilization)
                                     or peak > a.peak_utilization):
                a.peak_utilization, a.peak_bag = peak, r.bag
            least = one["least_margin"]
            if least is not None and (math.isnan(a.least_margin) or least < a.least_margin):
                a.least_margin, a.least_margin_bag = least, r.bag
                a.least_margin_time = one["least_margin_time"]
            end = s["end_time"] if s["end_time"] is not None else 0.0
            a.warn_episodes = a.warn_episodes.merged(
                episodes(s["changes"], name, end, WARN_OR_WORSE))
            a.error_episodes = a.error_episodes.merged(
                episodes(s["changes"], name, end, ("ERROR",)))
            a.vibration.extend(r.health.get(name, []))
    if starts:
        merged.span_seconds = max(ends) - min(starts)
    return merged


def missing_bags(summary: ArchiveSummary) -> list[dict]:
    """The bags of ``summary`` that could not be read where they were replayed."""
    return [b for b in summary.bags if b.get("missing")]


def compare(a: ArchiveSummary, b: ArchiveSummary) -> dict:
    """Per stay, what configuration B changes against A: hours in each level, episodes,
    peak utilisation and least margin (B - A)."""
    out = {}
    for name in a.stays:
        x, y = a.stays[name].to_json(), b.stays[name].to_json()
        levels = sorted(set(x["hours_in_level"]) | set(y["hours_in_level"]))

        def diff(p, q):
            return None if p is None or q is None else q - p

        out[name] = {
            "hours_in_level": {k: diff(x["hours_in_level"].get(k, 0.0),
                                       y["hours_in_level"].get(k, 0.0)) for k in levels},
            "warn_or_worse_episodes": diff(x["warn_or_worse_episodes"]["count"],
                                           y["warn_or_worse_episodes"]["count"]),
            "error_episodes": diff(x["error_episodes"]["count"],
                                   y["error_episodes"]["count"]),
            "peak_utilization": diff(x["peak_utilization"], y["peak_utilization"]),
            "least_margin": diff(x["least_margin"], y["least_margin"]),
        }
    return out


def archive_text(summary: ArchiveSummary, title: str = "archive") -> str:
    """The human-readable archive report."""
    lines = [f"{title}: {len(summary.bags)} bags, {summary.wind_messages} wind messages, "
             f"{summary.covered_seconds / 3600.0:.2f} h of bag time over a span of "
             f"{summary.span_seconds / 3600.0:.2f} h"]
    for name, s in summary.stays.items():
        data = s.to_json()
        hours = ", ".join(f"{k} {v:.2f} h" for k, v in sorted(data["hours_in_level"].items()))
        warn, error = data["warn_or_worse_episodes"], data["error_episodes"]
        least = data["least_margin"]
        lines.append(f"  {name}: {hours or 'no levels'}; WARN or worse {warn['count']} "
                     f"episodes ({warn['total_s'] / 3600.0:.2f} h, longest "
                     f"{warn['longest_s']:.0f} s); ERROR {error['count']} episodes "
                     f"({error['total_s'] / 3600.0:.2f} h); least margin "
                     + ("n/a" if least is None else
                        f"{least:.3f} m/s at {data['least_margin_time']:.1f} s in "
                        f"{data['least_margin_bag']}"))
    for name, s in summary.stays.items():
        lines += series_text(name, s.vibration.to_json())
    if summary.rejected:
        lines.append("  rejected input: " + ", ".join(f"{k} {v}" for k, v in
                                                       summary.rejected.items()))
    for loss in summary.losses:
        lines.append(f"  loss: {loss}")
    return "\n".join(map(printable, lines))  # names from the bags: no raw control character


def exceedance_csv_rows(summary: ArchiveSummary) -> list[list]:
    """The exceedance table as CSV rows (header first), every stay."""
    keys = ["sector_from_deg", "sector_to_deg", "speed_from", "speed_to", "hours",
            "hours_OK", "hours_WARN", "hours_ERROR", "hours_NOT_ASSESSED"]
    rows = [["stay", *keys]]
    for name in summary.stays:
        for row in summary.table.rows(name):
            rows.append([name, *(row[k] for k in keys)])
    return rows
