"""V from the anemometer with a terrain per sector: the factor V / reading by the wind's
mean direction (``speed_conversion: model`` when the stays' models have terrain sectors).

The stays' sectors are in each model's wind angle theta; the anemometer reports compass
directions. Each stay's chord bearing turns its sectors into compass sectors, and all
stays must name one terrain per compass direction (one anemometer, one V).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .mechanics.angles import TWO_PI, direction_from_theta, wrap_two_pi
from .mechanics.wind_profile import WindProfile
from .parameters import ParameterError


@dataclass(frozen=True)
class SpeedSectors:
    """V / measured speed by the wind's mean direction: an anemometer reading in a
    terrain sector is converted with that sector's profile, 1 / k_v(z_a).

    Attributes:
        starts: meteorological direction [rad] (blowing from, clockwise from north) in
            [0, 2 pi) where each sector begins, increasing; a sector ends where the next
            begins (the last where the first does).
        factors: V / measured speed in each sector.
    """

    starts: tuple[float, ...]
    factors: tuple[float, ...]

    def at(self, direction_from: np.ndarray) -> np.ndarray:
        """The factor at each mean direction [rad] (array in, array out); within
        EDGE_TOLERANCE of a boundary the larger of its two sectors' (the higher V)."""
        starts, factors = np.asarray(self.starts), np.asarray(self.factors)

        def sector(d: np.ndarray) -> np.ndarray:
            return factors[np.searchsorted(starts, wrap_two_pi(d), side="right") - 1]

        d = np.asarray(direction_from, dtype=float)
        return np.maximum(sector(d), np.maximum(sector(d - self.EDGE_TOLERANCE),
                                                sector(d + self.EDGE_TOLERANCE)))

    EDGE_TOLERANCE = 1e-9  # rad

    def uncertain(self, direction_from: np.ndarray, error: np.ndarray) -> np.ndarray:
        """True where a direction within ``error`` [rad] of each may have another
        factor (a boundary lies within it)."""
        starts = np.asarray(self.starts)
        gap = np.abs(wrap_two_pi(np.asarray(direction_from)[..., None] - starts + np.pi)
                     - np.pi)
        return np.any(gap <= np.asarray(error)[..., None] + 2.0 * self.EDGE_TOLERANCE,
                      axis=-1)

    @classmethod
    def of_stays(cls, profiles: Mapping[str, WindProfile | None],
                 bearings: Mapping[str, float] | None, height: np.ndarray) -> SpeedSectors:
        """The factors of the stays' sectored profiles at anemometer ``height`` [m],
        each stay's sectors (in its own wind angle theta) turned to compass directions by
        its chord bearing; every stay must give the same ones.

        Raises:
            ParameterError: a stay without a bearing, or stays whose terrains differ at
                some compass direction.
        """
        found: dict[str, SpeedSectors] = {}
        for name, profile in profiles.items():
            if bearings is None or name not in bearings:
                raise ParameterError(f"speed_conversion model: stay {name}'s terrain "
                                     "sectors need its chord bearing")
            factors = {key: 1.0 / float(p.factor(height)[0])
                       for key, p in profile.terrains().items()}
            pairs = sorted((float(direction_from_theta(math.radians(x.from_deg),
                                                       bearings[name])),
                            factors[x.terrain]) for x in profile.sectors)
            merged = [pairs[0]]
            for start, factor in pairs[1:]:
                if factor != merged[-1][1]:
                    merged.append((start, factor))
            if len(merged) > 1 and merged[-1][1] == merged[0][1]:
                merged.pop(0)  # the last sector runs on through north into the first's
            found[name] = cls(tuple(a for a, _ in merged), tuple(b for _, b in merged))
        names = sorted(found)
        first = found[names[0]]
        for name in names[1:]:
            if not first.same_as(found[name]):
                raise ParameterError(
                    f"speed_conversion model: stays {names[0]} and {name} have different "
                    "terrains at some compass direction (their sectors, turned by their "
                    "chord bearings, differ); one anemometer gives one V only for one "
                    "terrain per direction")
        return first

    def same_as(self, other: SpeedSectors) -> bool:
        """The same factor at every direction (boundaries within 1e-9 rad)."""
        probe = np.concatenate([np.asarray(self.starts), np.asarray(other.starts)])
        middles = []
        edges = np.sort(np.unique(probe))
        for a, b in zip(edges, np.append(edges[1:], edges[0] + TWO_PI)):
            middles.append(0.5 * (a + b))
        middles = np.array(middles)
        return bool(np.array_equal(self.at(middles), other.at(middles)))
