"""Per-sector terrain: the wind along the span of each terrain, and which terrains a node
of the reduced direction table stands for.

The linear problem of one terrain has the four-fold symmetry of the paper's angle theta
(theta -> 180 deg - theta, theta + 180 deg, -theta: physics notes section 3), so the
direction table covers theta_r = fold(theta) in [0, 90] deg and each node stands for four
wind directions. With a terrain per sector those four directions may see different
terrains. A node then holds the envelope of the terrains of its four directions
(:func:`.direction_table.build_direction_table`): the least V_cr, every unstable window of
any of them, the least damping, assessed only where all are. What the margin reads at the
actual direction is therefore exact where its four directions share a terrain and on the
safe side elsewhere (doc/wind-along-span.md says why this and not a table of the whole
circle).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from .catenary import StaticConfiguration
from .modes import ChebyshevGrid
from .span_wind import SpanWind, WindModel


def image_directions(theta_reduced: float) -> tuple[float, float, float, float]:
    """The four wind angles theta [rad] in [0, 2 pi) that fold to ``theta_reduced``."""
    t = float(theta_reduced)
    return t, math.pi - t, math.pi + t, (2.0 * math.pi - t) % (2.0 * math.pi)


class SectorSpans:
    """The wind along the span of every terrain of a profile with sectors.

    Args:
        static, grid, shapes: as :class:`.span_wind.SpanWind`.
        wind: the wind model; its profile has sectors.

    Attributes:
        wind: the wind model.
        spans: terrain key (:meth:`.wind_profile.WindProfile.terrains`) -> its SpanWind.
    """

    def __init__(self, static: StaticConfiguration, wind: WindModel, grid: ChebyshevGrid,
                 shapes: Mapping[str, np.ndarray]) -> None:
        self.wind = wind
        self.spans = {key: SpanWind(static, WindModel(profile=profile,
                                                      local_inclination=wind.local_inclination),
                                    grid, shapes)
                      for key, profile in wind.profile.terrains().items()}

    def terrains_at(self, theta: float) -> tuple[tuple, ...]:
        """Terrain keys at wind angle ``theta`` [rad]: its sector's, both neighbours' on a
        boundary."""
        return self.wind.profile.terrains_at(math.degrees(theta))

    def containing(self, theta: float) -> SpanWind:
        """The SpanWind of the sector holding ``theta`` [rad] ([from, to): on a boundary,
        the sector that begins there)."""
        degrees = math.degrees(theta)
        for sector in self.wind.profile.sectors:
            if sector.contains(degrees):
                return self.spans[sector.terrain]
        raise AssertionError("the sectors cover the circle")  # checked by WindProfile

    def image_terrains(self, theta_reduced: float) -> tuple[tuple, ...]:
        """The distinct terrain keys of the four directions of ``theta_reduced`` [rad], in
        the order of :meth:`.wind_profile.WindProfile.terrains`."""
        keys = {key for theta in image_directions(theta_reduced)
                for key in self.terrains_at(theta)}
        return tuple(key for key in self.spans if key in keys)

    def boundaries(self) -> list[float]:
        """The sector boundaries as wind angles theta [rad] in [0, 2 pi)."""
        return [math.radians(b) for b in self.wind.profile.boundaries_deg()]
