"""Mean wind profile factors: the one definition of how the mean wind grows with height.

The mean wind speed at height z is v_m(z) = c_m(z) V with V the reference speed (the
paper's V). Three forms (topography factor c_t = 1):

- NTC 2018 / CNR-DT 207/2008: c_m(z) = k_r ln(z / z0) for z >= z_min, c_m(z_min) below;
- EN 1991-1-4: the same logarithmic form with k_r = 0.19 (z0 / 0.05)^0.07;
- a power law: c_m(z) = (z / z_ref)^a.

For the two codes V is the code's basic wind velocity (10 m above the code's reference
terrain): c_m as the code writes it, no normalisation. With a ``reference_height`` z_ref
V is instead the mean speed at z_ref over the same terrain, c_m(z) / c_m(z_ref). The power
law is always relative to its reference height (10 m unless given).

Users: the node's anemometer conversion (an anemometer at z_a reading v_a gives
V = v_a / c_m(z_a), :func:`profile_factor`), and the wind along the span of a stay
(:class:`WindProfile`, read by :mod:`.span_wind`), so that both use these numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

# category: (k_r, z0 [m], z_min [m])
NTC2018_TERRAIN = {
    "I": (0.17, 0.01, 2.0),
    "II": (0.19, 0.05, 4.0),
    "III": (0.20, 0.10, 5.0),
    "IV": (0.22, 0.30, 8.0),
    "V": (0.23, 0.70, 12.0),
}
# category: (z0 [m], z_min [m]); k_r from z0
EN1991_TERRAIN = {
    "0": (0.003, 1.0),
    "I": (0.01, 1.0),
    "II": (0.05, 2.0),
    "III": (0.3, 5.0),
    "IV": (1.0, 10.0),
}
CODES = ("NTC2018", "EN1991")
PROFILE_CODES = (*CODES, "power")
POWER_LAW_REFERENCE_HEIGHT = 10.0  # m, default z_ref of a power law


def log_law_constants(terrain_category: str, code: str) -> tuple[float, float, float]:
    """(k_r [-], z0 [m], z_min [m]) of a terrain category in a code.

    Raises:
        InputError: unknown code or category.
    """
    if code == "NTC2018":
        if terrain_category not in NTC2018_TERRAIN:
            raise InputError(
                f"unknown NTC2018 terrain category {terrain_category!r}; "
                f"use one of {', '.join(NTC2018_TERRAIN)}"
            )
        return NTC2018_TERRAIN[terrain_category]
    if code == "EN1991":
        if terrain_category not in EN1991_TERRAIN:
            raise InputError(
                f"unknown EN1991 terrain category {terrain_category!r}; "
                f"use one of {', '.join(EN1991_TERRAIN)}"
            )
        z0, z_min = EN1991_TERRAIN[terrain_category]
        return 0.19 * (z0 / 0.05) ** 0.07, z0, z_min
    raise InputError(f"unknown wind code {code!r}; use one of {', '.join(CODES)}")


def profile_factor(height: float, terrain_category: str, code: str = "NTC2018") -> float:
    """c_m(z) [-] at ``height`` z [m] above ground for a terrain category and code.

    Raises:
        InputError: unknown code or category, or a height that is not positive.
    """
    if not (height > 0.0 and math.isfinite(height)):
        raise InputError(f"height must be a positive number of metres, got {height!r}")
    k_r, z0, z_min = log_law_constants(terrain_category, code)
    return k_r * math.log(max(height, z_min) / z0)


@dataclass(frozen=True)
class TerrainSector:
    """The terrain of the wind directions theta in [from_deg, to_deg) (EN 1991-1-4's
    roughness per sector).

    Attributes:
        from_deg, to_deg: the sector's first and end direction [deg], in the model's wind
            angle theta (the paper's, from the normal of the cable plane; the angle the
            direction table and the margins use); to_deg > from_deg, to_deg - from_deg
            <= 360 (a sector through 0 deg ends above 360).
        terrain_category: the code's category (logarithmic codes), else None.
        exponent: a of the power law, else None.
    """

    from_deg: float
    to_deg: float
    terrain_category: str | None = None
    exponent: float | None = None

    def contains(self, theta_deg: float) -> bool:
        """True if the direction ``theta_deg`` [deg] (any real) is in [from, to)."""
        return (theta_deg - self.from_deg) % 360.0 < self.to_deg - self.from_deg

    @property
    def terrain(self) -> tuple[str | None, float | None]:
        """(terrain_category, exponent): what tells two sectors' profiles apart."""
        return self.terrain_category, self.exponent

    def to_json(self) -> dict:
        out: dict = {"from_deg": self.from_deg, "to_deg": self.to_deg}
        if self.terrain_category is not None:
            out["terrain_category"] = self.terrain_category
        if self.exponent is not None:
            out["exponent"] = self.exponent
        return out


EDGE_TOLERANCE_DEG = 1e-9  # a direction this close to a sector boundary is on it


def _on_edge(theta_deg: float, edge_deg: float) -> bool:
    gap = (theta_deg - edge_deg) % 360.0
    return min(gap, 360.0 - gap) <= EDGE_TOLERANCE_DEG


def sector_problem(sectors: tuple[TerrainSector, ...]) -> tuple[str, str] | None:
    """Why ``sectors`` do not cover the circle once, as (the key below ``sectors`` that is
    wrong, e.g. "[2].from_deg", what is wrong), or None if they do: each must start
    where the one before it ends, in increasing direction, the last ending 360 deg after
    the first starts (no gap, no overlap)."""
    if not sectors:
        return "", "must list at least one sector"
    for k, sector in enumerate(sectors):
        width = sector.to_deg - sector.from_deg
        if not (math.isfinite(sector.from_deg) and math.isfinite(sector.to_deg)
                and 0.0 < width <= 360.0):
            return (f"[{k}].to_deg", f"must be above from_deg by at most 360 deg, got "
                    f"{sector.from_deg:g} to {sector.to_deg:g}")
        if not -360.0 <= sector.from_deg < 360.0:
            return f"[{k}].from_deg", f"must be in [-360, 360) deg, got {sector.from_deg:g}"
    for k in range(1, len(sectors)):
        if sectors[k].from_deg != sectors[k - 1].to_deg:
            kind = "a gap" if sectors[k].from_deg > sectors[k - 1].to_deg else "an overlap"
            return (f"[{k}].from_deg", f"must be {sectors[k - 1].to_deg:g}, where sector "
                    f"[{k - 1}] ends ({kind} between them): the sectors must cover the "
                    "circle once, in increasing direction")
    end = sectors[0].from_deg + 360.0
    if sectors[-1].to_deg != end:
        kind = "a gap" if sectors[-1].to_deg < end else "an overlap"
        return (f"[{len(sectors) - 1}].to_deg", f"must be {end:g}, 360 deg after sector [0] "
                f"starts ({kind} between the last sector and the first)")
    return None


@dataclass(frozen=True)
class WindProfile:
    """The mean wind profile at a stay: k_v(z) = U(z) / V at height z.

    Attributes:
        code: "EN1991", "NTC2018" (logarithmic) or "power".
        lower_anchorage_height: height [m] of the lower anchorage above ground or sea;
            the stay's height at arc length s is this plus its static shape's rise.
        terrain_category: the code's category (logarithmic codes), else None.
        exponent: a of the power law, else None.
        reference_height: z_ref [m] at which V is defined, or None (logarithmic codes:
            the code's basic wind velocity; power law: 10 m).
        sectors: a terrain per sector of wind directions (:class:`TerrainSector`),
            covering the circle once; empty for one terrain (``terrain_category`` or
            ``exponent``), which a profile with sectors does not have.
    """

    code: str
    lower_anchorage_height: float
    terrain_category: str | None = None
    exponent: float | None = None
    reference_height: float | None = None
    sectors: tuple[TerrainSector, ...] = ()

    def __post_init__(self) -> None:
        if self.code not in PROFILE_CODES:
            raise InputError(f"unknown wind profile code {self.code!r}; use one of "
                             f"{', '.join(PROFILE_CODES)}")
        if self.sectors:
            if self.terrain_category is not None or self.exponent is not None:
                raise InputError("a profile with sectors has its terrain in each sector, "
                                 "not terrain_category or exponent of its own")
            problem = sector_problem(self.sectors)
            if problem:
                raise InputError(f"wind profile sectors{problem[0]} {problem[1]}")
            for sector in self.sectors:  # each sector's terrain checked as a profile
                WindProfile(self.code, self.lower_anchorage_height, *sector.terrain,
                            self.reference_height)
        elif self.code == "power":
            if self.exponent is None or not 0.0 < self.exponent < 1.0:
                raise InputError("a power-law profile needs an exponent in (0, 1)")
        else:
            log_law_constants(str(self.terrain_category), self.code)
        for name in ("lower_anchorage_height", "reference_height"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value >= 0.0):
                raise InputError(f"{name} must be a finite height >= 0 m, got {value!r}")
        if self.reference_height is not None and self.reference_height <= 0.0:
            raise InputError("reference_height must be above the ground (> 0 m)")

    def terrains(self) -> dict[tuple, WindProfile]:
        """The profile of each distinct terrain, by :attr:`TerrainSector.terrain` (one,
        keyed (terrain_category, exponent), without sectors), in order of first sector."""
        if not self.sectors:
            return {(self.terrain_category, self.exponent): self}
        out: dict[tuple, WindProfile] = {}
        for sector in self.sectors:
            if sector.terrain not in out:
                out[sector.terrain] = WindProfile(
                    self.code, self.lower_anchorage_height, *sector.terrain,
                    self.reference_height)
        return out

    def terrains_at(self, theta_deg: float) -> tuple[tuple, ...]:
        """Terrain keys (:meth:`terrains`) of the wind direction ``theta_deg`` [deg]: its
        sector's, or both neighbours' exactly on a boundary (whichever is read there
        must be the conservative one)."""
        if not self.sectors:
            return ((self.terrain_category, self.exponent),)
        keys = [s.terrain for s in self.sectors if s.contains(theta_deg)
                or _on_edge(theta_deg, s.from_deg) or _on_edge(theta_deg, s.to_deg)]
        return tuple(dict.fromkeys(keys))

    def boundaries_deg(self) -> list[float]:
        """The sector boundaries [deg] in [0, 360), increasing (empty without sectors)."""
        return sorted({s.from_deg % 360.0 for s in self.sectors}) if self.sectors else []

    def factor(self, height: np.ndarray) -> np.ndarray:
        """k_v [-] at heights z [m] (array in, array out).

        Raises:
            InputError: a height that is not above the ground (z <= 0), or a profile with
                sectors (its factor depends on the direction: :meth:`terrains`).
        """
        if self.sectors:
            raise InputError("a profile with terrain sectors has a factor per sector")
        z = np.asarray(height, dtype=float)
        if not np.all(z > 0.0):
            raise InputError(f"the stay reaches {float(np.min(z)):.3f} m, not above the "
                             "ground: check lower_anchorage_height")
        if self.code == "power":
            reference = self.reference_height or POWER_LAW_REFERENCE_HEIGHT
            return (z / reference) ** self.exponent
        k_r, z0, z_min = log_law_constants(self.terrain_category, self.code)
        values = k_r * np.log(np.maximum(z, z_min) / z0)
        if self.reference_height is not None:
            values = values / (k_r * math.log(max(self.reference_height, z_min) / z0))
        return values

    def to_json(self) -> dict:
        """The profile as the cable file and the model file write it."""
        out = {"code": self.code, "lower_anchorage_height": self.lower_anchorage_height}
        if self.terrain_category is not None:
            out["terrain_category"] = self.terrain_category
        if self.exponent is not None:
            out["exponent"] = self.exponent
        if self.reference_height is not None:
            out["reference_height"] = self.reference_height
        if self.sectors:
            out["sectors"] = [sector.to_json() for sector in self.sectors]
        return out
