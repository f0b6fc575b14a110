"""Cable health over an archive: every analysed accelerometer window of every bag, per
stay, summarised with its trend.

A bag's replay publishes one set of health values per analysed window (the node's
``<stay>/tension``, ``<stay>/frequency/<mode>``, ``<stay>/measured_damping/<mode>`` ...
topics, :func:`vibration.fleet.health_values`), stamped with the log time of the sample
that cut the window. An archive keeps them per stay in time order (bags as merged, each
replayed from a fresh monitor) and summarises each quantity over the archive: how many
windows gave it, its mean, least and largest value, and its linear trend against time
(least squares, per day, with the slope's standard error from the scatter of the
windows about the line; the windows are taken as independent, which overlapping
windows are not, so the error is a lower bound then).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

SECONDS_PER_DAY = 86400.0
#: The quantities the text report names (every one is in the JSON).
TEXT_QUANTITIES = ("tension", "frequency", "measured_damping")


@dataclass
class HealthSeries:
    """One stay's analysed windows: (time [s, bag clock], values by topic suffix)."""

    windows: list[tuple[float, dict[str, float]]] = field(default_factory=list)
    bags: int = 0

    def extend(self, windows: list[tuple[float, dict[str, float]]]) -> None:
        """Add one bag's windows (in their order); a bag without any adds nothing."""
        if windows:
            self.windows.extend(windows)
            self.bags += 1

    def quantities(self) -> list[str]:
        """Every topic suffix a window gave, in first-seen order."""
        seen: dict[str, None] = {}
        for _, values in self.windows:
            seen.update(dict.fromkeys(values))
        return list(seen)

    def statistics(self, name: str) -> dict:
        """The summary of one quantity (see :func:`quantity_statistics`)."""
        points = [(t, v[name]) for t, v in self.windows if name in v]
        times = np.array([p[0] for p in points])
        return quantity_statistics(times, np.array([p[1] for p in points]))

    def to_json(self) -> dict:
        """``windows``, ``bags``, and per quantity its statistics (doc/json.md)."""
        return {"windows": len(self.windows), "bags": self.bags,
                "quantities": {name: self.statistics(name) for name in self.quantities()}}


def quantity_statistics(times: np.ndarray, values: np.ndarray) -> dict:
    """Windows, mean, min, max, first and last time [s] and the linear trend of one
    quantity over time.

    Args:
        times: the windows' times [s], values: the quantity's values (its unit), same
            length, at least one.

    Returns:
        ``trend_per_day`` [unit/day] and ``trend_sigma_per_day`` (the slope's standard
        error) are None with fewer than three windows or when every window has the same
        time (no line to fit, or none with a scatter to judge it by).
    """
    n = len(values)
    out = {"windows": n, "mean": float(np.mean(values)), "min": float(np.min(values)),
           "max": float(np.max(values)), "first_time": float(times[0]),
           "last_time": float(times[-1]), "trend_per_day": None,
           "trend_sigma_per_day": None}
    days = (times - times[0]) / SECONDS_PER_DAY
    spread = float(np.sum((days - days.mean()) ** 2))
    if n >= 3 and spread > 0.0:
        slope, intercept = np.polyfit(days, values, 1)
        residual = values - (slope * days + intercept)
        sigma = math.sqrt(float(np.sum(residual**2)) / (n - 2) / spread)
        out["trend_per_day"], out["trend_sigma_per_day"] = float(slope), sigma
    return out


def series_text(name: str, data: dict) -> list[str]:
    """Lines of the text report for one stay's windows (``data``:
    :meth:`HealthSeries.to_json`): the mean and trend of the tension, of each mode's
    frequency and of its measured damping."""
    if not data["windows"]:
        return []
    lines = [f"  {name} vibration: {data['windows']} windows in {data['bags']} bags"]
    for quantity, s in data["quantities"].items():
        if quantity.split("/")[0] not in TEXT_QUANTITIES:
            continue
        trend = ("no trend (fewer than 3 windows)" if s["trend_per_day"] is None else
                 f"trend {s['trend_per_day']:+.4g} ± {s['trend_sigma_per_day']:.2g} per day")
        lines.append(f"    {quantity}: mean {s['mean']:.6g} over {s['windows']} windows "
                     f"(min {s['min']:.6g}, max {s['max']:.6g}); {trend}")
    return lines
