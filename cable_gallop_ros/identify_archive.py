"""``identify`` over many accelerometer bags: each bag identified alone, exactly as
``identify BAG`` identifies it, serially, on local processes or on a Dask cluster (the
workers of :func:`archive.map_bags`), in time order; every analysed window merged per stay
into the archive statistics of :mod:`archive_health`.

Each window contributes the values the node would publish for it
(:func:`vibration.fleet.health_values`: a mode's frequency while identified, its damping
while usable, the tension while read), at the end of the window [s, bag clock], so an
archive's statistics from ``identify`` and from ``replay`` are of the same quantities.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from .archive import MAX_JOBS, ArchiveError, map_bags, size_or_zero
from .archive_health import HealthSeries, series_text
from .errors import UserError
from .files import printable
from .monitor import NS_PER_S
from .vibration.fleet import health_values
from .vibration_analysis import identify_bag

#: Per-bag JSON keys that are timings (they differ from run to run, nothing else does).
TIMING_KEYS = ("read_s", "cost_per_window_s")


def identify_one(bag: str, shipped) -> dict:
    """One bag's identification: {"json": its ``identify --json`` object, "windows":
    [(time [s], health values)], "stay": its stay's name}, or {"bag", "error"} when it
    cannot be identified (an unreadable bag, no Imu topic: one bad bag does not stop the
    archive)."""
    design, options = shipped
    try:
        result = identify_bag(bag, design, **options)
    except (UserError, OSError) as exc:
        return {"bag": bag, "error": str(exc) or type(exc).__name__}
    labels = result.stay.labels
    windows = [(r.window.end_ns / NS_PER_S, dict(health_values(r, labels)))
               for r in result.results]
    return {"json": result.to_json(), "windows": windows, "stay": result.stay.config.name}


def identify_archive(bags: list[Path], design, options: dict, jobs: int = 1,
                     scheduler=None, progress: Callable[[int, int, int], None] | None = None
                     ) -> dict:
    """Identify every bag (see the module docstring) and merge.

    Args:
        bags: the bags (:func:`archive.archive_bags`).
        design: the stay's design (a cable config) or None (each bag's recipe).
        options: the keyword arguments of :func:`identify_bag` (no progress).
        jobs, scheduler: as :func:`archive.replay_archive`.
        progress: optional callable(bytes_done, bytes_total, 0) after each bag.

    Returns:
        {"bags": [each bag's identify JSON, or {"bag", "error"}], "stays": {stay:
        :meth:`HealthSeries.to_json`}, "losses": ["<bag>: not identified: <why>"]},
        bags in the order of their first window (then path; bags without one last).

    Raises:
        ArchiveError: no bag could be identified at all.
    """
    sizes = {str(b): size_or_zero(b) for b in bags}
    total = sum(sizes.values())
    done = [0]

    def finished(bag: str, one: dict) -> tuple[str, dict]:
        done[0] += sizes.get(bag, 0)
        if progress is not None:
            progress(done[0], total, 0)
        if "json" in one:
            one["json"]["bag"] = bag  # named as the user named it
        return bag, one

    jobs = max(1, min(jobs, len(bags), MAX_JOBS))
    if scheduler is None and jobs <= 1:
        results = [finished(str(b), identify_one(str(b), (design, options))) for b in bags]
    else:
        results = map_bags(identify_one, (design, options), bags, jobs, scheduler, finished,
                           what="identify")
    if all("error" in one for _, one in results):
        raise ArchiveError("no bag could be identified: " + "; ".join(
            f"{bag}: {one['error']}" for bag, one in results))

    def order(item: tuple[str, dict]):
        windows = item[1].get("windows") or []
        return (not windows, windows[0][0] if windows else 0.0, item[0])

    merged: dict = {"bags": [], "stays": {}, "losses": []}
    for bag, one in sorted(results, key=order):
        if "error" in one:
            merged["bags"].append({"bag": bag, "error": one["error"]})
            merged["losses"].append(f"{bag}: not identified: {one['error']}")
            continue
        merged["bags"].append(one["json"])
        merged["stays"].setdefault(one["stay"], HealthSeries()).extend(one["windows"])
    merged["stays"] = {name: s.to_json() for name, s in merged["stays"].items()}
    return merged


def archive_identify_text(merged: dict) -> str:
    """The text report of :func:`identify_archive`: a line per bag, the statistics."""
    lines = [f"identify of {len(merged['bags'])} bags"]
    for one in merged["bags"]:
        if "error" not in one:
            tension, level = one.get("tension"), one["level"] or "n/a"
            lines.append(f"  {one['bag']}: {one['windows']} windows, level {level}, tension "
                         + ("n/a" if tension is None else f"{tension:.0f} N"))
    for name, data in merged["stays"].items():
        lines += series_text(name, data)
    lines += [f"  loss: {loss}" for loss in merged["losses"]]
    return "\n".join(map(printable, lines))  # names from the bags: no raw control character
