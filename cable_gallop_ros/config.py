"""Cable-description YAML files (schema ``cable_gallop_ros/cable/1``): validation, loading.

The stay's geometry, material and air, its wind along the span, its coefficient sets (read
by :mod:`aero_file`), its dampers and the model-building settings. Every number is SI
unless its key ends in ``_deg`` (degrees). Errors raise :class:`~.yaml_fields.ConfigError`
with the file, the dotted field name and what was expected. The schemas are documented
in ``config/README.md``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .aero_file import KINEMATIC_VISCOSITY_RANGE, load_aero
from .files import shown
from .mechanics.aero import AeroCoefficients
from .mechanics.catenary import (
    STANDARD_GRAVITY,
    CableGeometryError,
    CableProperties,
    solve_static,
)
from .mechanics.damper import PLANES, Damper
from .mechanics.galerkin import parse_mode_labels
from .mechanics.span_wind import REFERENCE_POINT, WindModel
from .mechanics.wind_profile import (
    EN1991_TERRAIN,
    NTC2018_TERRAIN,
    PROFILE_CODES,
    TerrainSector,
    WindProfile,
    sector_problem,
)
from .yaml_fields import ConfigError, Fields, check_schema, read_yaml_mapping

CABLE_SCHEMA = "cable_gallop_ros/cable/1"


@dataclass(frozen=True)
class ModelSettings:
    """How to build the precomputed model.

    Attributes:
        modes: mode labels of the model (e.g. v1, v2, w1, w2).
        collocation_order: Chebyshev degree of the mode solver.
        direction_max_step_deg: largest node spacing of the adaptive direction table [deg].
        direction_tolerance, direction_relative_tolerance: the table is refined until
            linear interpolation is within max(direction_tolerance [m/s],
            direction_relative_tolerance V_cr) of a direct solve at every tested midpoint.
        max_speed: highest reference speed searched for an onset [m/s].
        damping_speed_step, damping_max_speed: grid of the damping-ratio table [m/s].
        design_theta_deg: paper's theta [deg] of the precompute summary table.
        report_cases: mode sets whose V_cr the precompute summary lists.
    """

    modes: tuple[str, ...] = ("v1", "v2", "w1", "w2")
    collocation_order: int = 64
    direction_max_step_deg: float = 1.0
    direction_tolerance: float = 0.01
    direction_relative_tolerance: float = 5e-4
    max_speed: float = 150.0
    damping_speed_step: float = 0.25
    damping_max_speed: float = 60.0
    design_theta_deg: float = 45.0
    report_cases: tuple[tuple[str, ...], ...] = ()


@dataclass(frozen=True)
class CableConfig:
    """A stay as described by its YAML file.

    Attributes:
        name: identifier of the stay.
        cable: geometry and material.
        chord_bearing: plan bearing of the chord, lower to upper anchorage [rad]
            clockwise from true north.
        damping_ratio: structural damping ratio per mode [-].
        air_density: rho [kg/m^3].
        speed_factor: k_v = U / V, wind speed at the cable over the reference speed.
        aero: the first (highest-priority) coefficient set, or None.
        aero_path: where it was read from.
        settings: model-building settings.
        source: the parsed YAML mapping (kept as provenance).
        aero_sets: every coefficient set, in priority order (the first whose yaw-angle
            validity holds a direction decides it).
        aero_paths: where each was read from.
        kinematic_viscosity: nu of the air [m^2/s], or None (the set's, else 1.5e-5).
        dampers: the dampers installed on the stay (``dampers:`` of the file).
        wind_model: how the wind varies along the span (``wind`` of the file); with a
            profile ``speed_factor`` is its k_v at mid-span, the paper's k_v(1/2).
    """

    name: str
    cable: CableProperties
    chord_bearing: float
    damping_ratio: float
    air_density: float
    speed_factor: float
    aero: AeroCoefficients | None
    aero_path: str | None
    settings: ModelSettings
    source: dict = field(repr=False)
    aero_sets: tuple[AeroCoefficients, ...] = ()
    aero_paths: tuple[str, ...] = ()
    kinematic_viscosity: float | None = None
    dampers: tuple[Damper, ...] = ()
    wind_model: WindModel | None = None

    @property
    def wind(self) -> WindModel:
        """The wind model (uniform at ``speed_factor`` when none was given)."""
        return self.wind_model or WindModel(speed_factor=self.speed_factor)

    @property
    def scruton_number(self) -> float:
        """Sc = m xi / (rho b^2) [-] (design guides ask for at least 10)."""
        return (
            self.cable.mass_per_length
            * self.damping_ratio
            / (self.air_density * self.cable.diameter**2)
        )


def load_cable(path: str | Path, *, with_aero: bool = True,
               check_drag: bool = True) -> CableConfig:
    """Load and validate a cable description (schema ``cable_gallop_ros/cable/1``).

    Args:
        path: the YAML file.
        with_aero: if False, the ``aero`` reference is neither required nor read
            (calibration builds the coefficient set).
        check_drag: passed to :func:`load_aero` for every coefficient set.
    """
    path = Path(path)
    return cable_from_mapping(read_yaml_mapping(path, "cable description"), path,
                              with_aero=with_aero, check_drag=check_drag)


def cable_from_mapping(data: dict, path: Path | str, *, with_aero: bool = True,
                       check_drag: bool = True) -> CableConfig:
    """Validate a cable-description mapping (what :func:`load_cable` reads from a file).

    Args:
        data: the parsed YAML mapping.
        path: where it came from, for messages; ``aero`` references are relative to its
            folder.
        with_aero, check_drag: as for :func:`load_cable`.

    Raises:
        ConfigError: the mapping violates the schema (names the field).
    """
    path = Path(path)
    fields = Fields(data, path)
    check_schema(fields, CABLE_SCHEMA)
    fields.allow_only(
        "schema", "name", "description", "geometry", "material", "air", "wind", "aero", "model",
        "dampers",
    )
    name = fields.text("name")
    geometry = fields.section("geometry")
    geometry.allow_only(
        "chord_length", "chord_inclination_deg", "cable_length", "chord_bearing_deg"
    )
    material = fields.section("material")
    material.allow_only(
        "mass_per_length", "diameter", "elastic_modulus", "damping_ratio", "gravity"
    )
    air = fields.section("air")
    air.allow_only("density", "kinematic_viscosity")
    wind = fields.section("wind")
    # Ranges: every stay that exists, with room to spare; beyond them the numbers of the
    # catenary and the modes overflow or lose all precision.
    chord = geometry.number("chord_length", low=1.0, high=5000.0, unit="m")
    inclination = geometry.number(
        "chord_inclination_deg", low=0.0, high=89.0, unit="deg"
    )
    length = geometry.number("cable_length", low=1.0, high=10000.0, unit="m")
    if length <= chord:
        raise geometry.fail(
            "cable_length",
            f"= {length:g} m must be longer than chord_length = {chord:g} m "
            "(a cable no longer than its chord cannot sag)",
        )
    bearing = geometry.number("chord_bearing_deg", low=0.0, high=360.0, unit="deg")
    mass = material.number("mass_per_length", low=0.01, high=10000.0, unit="kg/m")
    diameter = material.number("diameter", low=0.001, high=5.0, unit="m")
    modulus = material.number("elastic_modulus", low=1e9, high=1e13, unit="Pa")
    damping = material.number("damping_ratio", low=0.0, high=0.2)
    gravity = material.number(
        "gravity", default=STANDARD_GRAVITY, low=9.7, high=9.9, unit="m/s^2"
    )
    density = air.number("density", low=0.5, high=2.0, unit="kg/m^3")
    viscosity = None
    if air.has("kinematic_viscosity"):
        low, high = KINEMATIC_VISCOSITY_RANGE
        viscosity = air.number("kinematic_viscosity", low=low, high=high, unit="m^2/s")
    try:
        cable = CableProperties(
            chord_length=chord,
            chord_inclination=math.radians(inclination),
            cable_length=length,
            mass_per_length=mass,
            diameter=diameter,
            elastic_modulus=modulus,
            gravity=gravity,
        )
    except CableGeometryError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    wind_model, speed_factor = _wind_model(wind, cable)

    aero_sets, aero_paths = (), ()
    if with_aero and fields.has("aero"):
        aero_sets, aero_paths = _aero_references(fields, path, check_drag)
    elif with_aero:
        raise fields.fail("aero", "is required: path of the aerodynamic data file (or a "
                          "list of them, in priority order)")

    settings = _model_settings(fields)
    dampers = _dampers(fields, length) if fields.has("dampers") else ()
    return CableConfig(
        name=name,
        cable=cable,
        chord_bearing=math.radians(bearing),
        damping_ratio=damping,
        air_density=density,
        speed_factor=speed_factor,
        aero=aero_sets[0] if aero_sets else None,
        aero_path=aero_paths[0] if aero_paths else None,
        settings=settings,
        source=fields.data,
        aero_sets=aero_sets,
        aero_paths=aero_paths,
        kinematic_viscosity=viscosity,
        dampers=dampers,
        wind_model=wind_model,
    )


#: Largest damper coefficient and stiffness a cable file may give (far beyond any real
#: stay damper, about 1e6 N s/m; beyond, the nondimensional problem loses precision).
DAMPER_LIMIT = 1e12


def _dampers(fields: Fields, cable_length: float) -> tuple[Damper, ...]:
    """The ``dampers`` list: each {position [m from the lower anchorage], coefficient
    [N s/m], plane, optional stiffness [N/m] and support_stiffness [N/m]}."""
    raw = fields.data["dampers"]
    if not isinstance(raw, list):
        raise fields.fail("dampers", "must be a list of dampers, e.g. [{position: 14.0, "
                          "coefficient: 1.2e5, plane: both}]")
    out = []
    for k, entry in enumerate(raw):
        name = f"dampers[{k}]"
        if not isinstance(entry, dict):
            raise fields.fail(name, "must be a mapping with position, coefficient and plane")
        item = Fields(entry, fields.path, f"{name}.")
        item.allow_only("position", "coefficient", "plane", "stiffness", "support_stiffness")
        position = item.number("position", low=0.0, low_open=True, high=cable_length, unit="m")
        if position >= cable_length:
            raise item.fail("position", f"= {position:g} m must lie strictly between the "
                            f"anchorages (below the cable length {cable_length:g} m)")
        coefficient = item.number("coefficient", low=0.0, high=DAMPER_LIMIT, unit="N s/m")
        plane = item.text("plane")
        if plane not in PLANES:
            raise item.fail("plane", f"must be one of {', '.join(PLANES)} (the cable plane, "
                            f"normal to it, or both), got {shown(plane)}")
        stiffness = item.number("stiffness", default=0.0, low=0.0, high=DAMPER_LIMIT,
                                unit="N/m")
        support = math.inf
        if item.has("support_stiffness"):
            support = item.number("support_stiffness", low=0.0, low_open=True,
                                  high=DAMPER_LIMIT, unit="N/m")
        out.append(Damper(position, coefficient, stiffness, plane, support))
    return tuple(out)


def damper_to_yaml_dict(damper: Damper) -> dict:
    """The ``dampers:`` entry that :func:`cable_from_mapping` reads back into ``damper``."""
    entry = {"position": float(damper.position), "coefficient": float(damper.coefficient),
             "plane": damper.plane, "stiffness": float(damper.stiffness)}
    if math.isfinite(damper.support_stiffness):
        entry["support_stiffness"] = float(damper.support_stiffness)
    return entry


def with_dampers(config: CableConfig, dampers: tuple[Damper, ...]) -> CableConfig:
    """``config`` with ``dampers`` installed, its source mapping (the model's provenance
    and input digest) saying so."""
    source = dict(config.source)
    if dampers:
        source["dampers"] = [damper_to_yaml_dict(d) for d in dampers]
    else:
        source.pop("dampers", None)
    return dataclasses.replace(config, dampers=tuple(dampers), source=source)


SPEED_FACTOR_RANGE = (0.1, 5.0)  # k_v, open below


def _wind_model(wind: Fields, cable: CableProperties) -> tuple[WindModel, float]:
    """The ``wind`` section: (the wind model, k_v at mid-span).

    ``speed_factor`` (a uniform wind, the paper's) or ``profile`` (the height profile of a
    code or a power law), and optionally ``local_inclination``."""
    wind.allow_only("speed_factor", "profile", "local_inclination")
    local = wind.flag("local_inclination", default=False)
    low, high = SPEED_FACTOR_RANGE
    if wind.has("speed_factor") == wind.has("profile"):
        raise wind.fail("speed_factor", "or 'profile' is required, not both: speed_factor "
                        "for a uniform wind k_v V (the paper's), profile for a height profile")
    if wind.has("speed_factor"):
        factor = wind.number("speed_factor", low=low, low_open=True, high=high)
        return WindModel(speed_factor=factor, local_inclination=local), factor
    section = wind.section("profile")
    section.allow_only("code", "terrain_category", "exponent", "lower_anchorage_height",
                       "reference_height", "sectors")
    code = section.text("code")
    if code not in PROFILE_CODES:
        raise section.fail("code", f"must be one of {', '.join(PROFILE_CODES)}, got "
                           f"{shown(code)}")
    sectors: tuple[TerrainSector, ...] = ()
    category = exponent = None
    if section.has("sectors"):
        for key in ("terrain_category", "exponent"):
            if section.has(key):
                raise section.fail(key, "is given per sector when there are sectors (one "
                                   "terrain: no sectors)")
        sectors = _terrain_sectors(section, code)
    else:
        category, exponent = _terrain(section, code)
    reference = (section.number("reference_height", low=0.1, high=1000.0, unit="m")
                 if section.has("reference_height") else None)
    profile = WindProfile(
        code=code, terrain_category=category, exponent=exponent, reference_height=reference,
        lower_anchorage_height=section.number("lower_anchorage_height", low=0.0, high=2000.0,
                                              unit="m"), sectors=sectors)
    static = solve_static(cable)  # the shape gives the heights
    s = np.linspace(0.0, 1.0, 257) * cable.cable_length
    heights = profile.lower_anchorage_height + static.position(s)[1]
    if not np.all(heights > 0.0):
        raise section.fail("lower_anchorage_height", f"puts the stay's lowest point at "
                           f"{heights.min():.2f} m, not above the ground")
    middle_height = profile.lower_anchorage_height + static.position(
        np.array([REFERENCE_POINT * cable.cable_length]))[1]
    middles = []
    for terrain in profile.terrains().values():
        factors = terrain.factor(heights)
        middles.append(float(terrain.factor(middle_height)[0]))
        if not (low < factors.min() and factors.max() <= high):
            raise section.fail("code", f"gives k_v from {factors.min():.3g} to "
                               f"{factors.max():.3g} along the span, outside ({low:g}, {high:g}]")
    # the uniform comparison's k_v(1/2): the largest of the sectors (with sectors)
    return WindModel(profile=profile, local_inclination=local), max(middles)


def _terrain(fields: Fields, code: str) -> tuple[str | None, float | None]:
    """(terrain_category, exponent) of a profile or a sector of it, as ``code`` takes it."""
    if code == "power":
        if fields.has("terrain_category"):
            raise fields.fail("terrain_category", "is not used by a power law (give exponent)")
        return None, fields.number("exponent", low=0.0, low_open=True, high=0.6)
    if fields.has("exponent"):
        raise fields.fail("exponent", f"is not used by {code} (give terrain_category)")
    raw = fields.data.get("terrain_category")
    category = str(raw) if isinstance(raw, int) and not isinstance(raw, bool) else raw
    known = NTC2018_TERRAIN if code == "NTC2018" else EN1991_TERRAIN
    if category not in known:
        raise fields.fail("terrain_category", f"must be one of {', '.join(known)} for "
                          f"{code}, got {shown(raw)}")
    return category, None


def _terrain_sectors(section: Fields, code: str) -> tuple[TerrainSector, ...]:
    """``profile.sectors``: [{from_deg, to_deg, terrain_category | exponent}, ...] covering
    the circle of wind directions theta once, in increasing direction."""
    raw = section.data["sectors"]
    if not isinstance(raw, list) or not raw:
        raise section.fail("sectors", "must be a non-empty list of {from_deg, to_deg, "
                           "terrain_category (or exponent)}")
    sectors = []
    for k, entry in enumerate(raw):
        if not isinstance(entry, dict):
            raise section.fail(f"sectors[{k}]", "must be a mapping {from_deg, to_deg, "
                               "terrain_category (or exponent)}")
        fields = Fields(entry, section.path, f"{section.prefix}sectors[{k}].")
        fields.allow_only("from_deg", "to_deg", "terrain_category", "exponent")
        start = fields.number("from_deg", low=-360.0, high=360.0, unit="deg")
        end = fields.number("to_deg", low=-360.0, high=720.0, unit="deg")
        sectors.append(TerrainSector(start, end, *_terrain(fields, code)))
    problem = sector_problem(tuple(sectors))
    if problem:
        raise section.fail(f"sectors{problem[0]}", problem[1])
    return tuple(sectors)


def _aero_references(fields: Fields, path: Path, check_drag: bool
                     ) -> tuple[tuple[AeroCoefficients, ...], tuple[str, ...]]:
    """The coefficient sets named by ``aero``: one path or a list in priority order."""
    raw = fields.data["aero"]
    entries = raw if isinstance(raw, list) else [raw]
    if not entries or not all(isinstance(e, str) and e and "\x00" not in e for e in entries):
        raise fields.fail("aero", "must be a path or a non-empty list of paths of "
                          "aerodynamic data files")
    sets, paths = [], []
    for k, entry in enumerate(entries):
        name = "aero" if not isinstance(raw, list) else f"aero[{k}]"
        resolved = str((path.parent / entry).resolve())
        try:
            sets.append(load_aero(resolved, check_drag=check_drag))
        except ConfigError as exc:
            raise fields.fail(name, f"refers to unusable aerodynamic data: {exc}") from None
        paths.append(resolved)
    names = [s.name for s in sets]
    if len(set(names)) != len(names):
        raise fields.fail("aero", f"names two coefficient sets of the same name "
                          f"{shown(names)}")
    return tuple(sets), tuple(paths)


def _model_settings(fields: Fields) -> ModelSettings:
    if not fields.has("model"):
        return ModelSettings()
    model = fields.section("model")
    if model.has("direction_step_deg"):
        raise model.fail(
            "direction_step_deg", "is no longer used: the direction table is adaptive; give "
            "direction_max_step_deg (largest node spacing) and direction_tolerance instead")
    model.allow_only(
        "modes", "collocation_order", "direction_max_step_deg", "direction_tolerance",
        "direction_relative_tolerance", "max_speed", "damping_speed_step",
        "damping_max_speed", "design_theta_deg", "report_cases",
    )
    defaults = ModelSettings()
    modes = defaults.modes
    if model.has("modes"):
        try:
            modes = tuple(parse_mode_labels(model.data["modes"]))
        except (ValueError, AttributeError, TypeError) as exc:
            raise model.fail("modes", f"is invalid: {exc}") from None
    cases = []
    raw_cases = model.data.get("report_cases", [])
    if not isinstance(raw_cases, list):
        raise model.fail("report_cases", "must be a list of mode-label lists, e.g. [[v1], [w2]]")
    for k, case in enumerate(raw_cases):
        if not isinstance(case, list):
            raise model.fail(f"report_cases[{k}]", "must be a list of mode labels, e.g. [v1, w2]")
        try:
            cases.append(tuple(parse_mode_labels(case)))
        except (ValueError, AttributeError, TypeError) as exc:
            raise model.fail(f"report_cases[{k}]", f"is invalid: {exc}") from None
    settings = ModelSettings(
        modes=modes,
        collocation_order=model.integer(
            "collocation_order", default=defaults.collocation_order, low=16, high=256
        ),
        direction_max_step_deg=model.number(
            "direction_max_step_deg", default=defaults.direction_max_step_deg, low=0.01,
            high=10.0, unit="deg"),
        direction_tolerance=model.number(
            "direction_tolerance", default=defaults.direction_tolerance, low=1e-4, high=1.0,
            unit="m/s"),
        direction_relative_tolerance=model.number(
            "direction_relative_tolerance", default=defaults.direction_relative_tolerance,
            low=1e-6, high=0.01),
        max_speed=model.number("max_speed", default=defaults.max_speed, low=5.0, high=1000.0,
                               unit="m/s"),
        damping_speed_step=model.number("damping_speed_step",
                                        default=defaults.damping_speed_step, low=0.01,
                                        high=10.0, unit="m/s"),
        damping_max_speed=model.number("damping_max_speed",
                                       default=defaults.damping_max_speed, low=1.0,
                                       high=1000.0, unit="m/s"),
        design_theta_deg=model.number("design_theta_deg", default=defaults.design_theta_deg,
                                      low=0.0, high=360.0, unit="deg"),
        report_cases=tuple(cases),
    )
    _check_table_budget(model, settings)
    return settings


#: Largest direction table a model file may hold: nodes x damping speeds x 8 bytes
#: (the damping rows dominate), a few hundred MB of memory when loaded.
TABLE_BUDGET_BYTES = 256 * 1024 * 1024
MAX_DAMPING_SPEEDS = 20_001


def _check_table_budget(model: Fields, settings: ModelSettings) -> None:
    """Refuse table settings whose smallest table already exceeds the memory budget
    (each setting may be in range while their product is not)."""
    speeds = int(settings.damping_max_speed / settings.damping_speed_step) + 1
    if speeds > MAX_DAMPING_SPEEDS:
        raise model.fail("damping_speed_step", f"gives {speeds} damping speeds up to "
                         f"damping_max_speed; at most {MAX_DAMPING_SPEEDS}")
    nodes = int(90.0 / settings.direction_max_step_deg) + 1  # the adaptive table's start
    size = nodes * speeds * 8
    if size > TABLE_BUDGET_BYTES:
        raise model.fail("direction_max_step_deg", f"with the damping grid needs at least "
                         f"{size / 2**20:.0f} MiB of table ({nodes} nodes x {speeds} speeds); "
                         f"at most {TABLE_BUDGET_BYTES // 2**20} MiB: coarsen "
                         "direction_max_step_deg or damping_speed_step")
