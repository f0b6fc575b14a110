"""Build the model of a stay: static state, modes, Galerkin model, direction table.

The stability problem at one wind direction is set up in one place,
:func:`mechanics.directions.stability_problem_at` (deciding coefficient set, angles,
Reynolds-number range); :func:`stability_at` applies it to a built model (the sweep,
the figures and the margin command), the design point and the direction table call
it directly. What the commands print of a model is :mod:`model_summary`'s.
"""

from __future__ import annotations

import dataclasses
import datetime
import hashlib
import math
from pathlib import Path

import numpy as np

from . import __version__
from .aero_file import aero_to_yaml_dict, load_aero
from .config import CableConfig, cable_from_mapping
from .errors import InputError, UserError
from .mechanics.catenary import StaticConfiguration, solve_static
from .mechanics.damper import damped_modes, equivalent_model
from .mechanics.direction_table import build_direction_table
from .mechanics.directions import DirectionProblem, stability_problem_at
from .mechanics.galerkin import GalerkinModel, build_galerkin, mode_counts
from .mechanics.modes import ChebyshevGrid, LinearModes, solve_modes
from .mechanics.sector_wind import SectorSpans
from .mechanics.span_wind import SpanWind, WindModel
from .model_file import ModelFileError, PrecomputedModel, canonical_json
from .report_json import onset_set_name, segments_json, windows_json
from .yaml_fields import ConfigError


def static_summary(static: StaticConfiguration) -> dict:
    """H [N], c [-], sag [m], gamma [-], tau and kappa ranges, omega0 [rad/s], EA [N]."""
    s = np.linspace(0.0, 1.0, 401)
    tau = static.nondimensional_tension(s)
    kappa = static.nondimensional_curvature(s)
    return {
        "H": float(static.horizontal_tension),
        "c": float(static.shape_constant),
        "sag": float(static.sag),
        "sag_arc_length": float(static.sag_arc_length),
        "gamma": float(static.sag_ratio),
        "tau_min": float(tau.min()),
        "tau_max": float(tau.max()),
        "kappa_min": float(kappa.min()),
        "kappa_max": float(kappa.max()),
        "reference_frequency": float(static.cable.reference_frequency),
        "axial_stiffness": float(static.cable.axial_stiffness),
    }


def static_profile(static: StaticConfiguration, points: int = 101) -> dict:
    """Sampled static shape: s/l [-], x, y [m], tau, kappa [-] (the paper's Fig. 2a/b)."""
    s = np.linspace(0.0, 1.0, points)
    x, y = static.position(s * static.cable.cable_length)
    return {
        "s": s.tolist(),
        "x": x.tolist(),
        "y": y.tolist(),
        "tau": static.nondimensional_tension(s).tolist(),
        "kappa": static.nondimensional_curvature(s).tolist(),
    }


def solve_cable(
    config: CableConfig, labels: list[str]
) -> tuple[StaticConfiguration, LinearModes, LinearModes]:
    """Catenary and enough modes of each family for ``labels``.

    Raises:
        InputError: the cable's numbers give no usable modes (overflow, a singular
            operator): a cable far outside real stays.
    """
    static = solve_static(config.cable)
    n_v, n_w = mode_counts(labels)
    try:
        with np.errstate(over="raise", invalid="raise"):
            in_plane, out_of_plane = solve_modes(
                static, max(n_v, 1), max(n_w, 1), config.settings.collocation_order)
    except (np.linalg.LinAlgError, FloatingPointError, ValueError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"cable {config.name}: its modes cannot be computed ({exc}); "
                         "check its geometry and material") from None
    return static, in_plane, out_of_plane


def galerkin_for(
    config: CableConfig, in_plane: LinearModes, out_of_plane: LinearModes, labels: list[str]
) -> GalerkinModel:
    """The Galerkin model of ``config`` on ``labels``, with its installed dampers (each
    mode at the exact damped frequency and with the damper's damping ratio added to the
    material's: :func:`mechanics.damper.equivalent_model`)."""
    galerkin = build_galerkin(
        in_plane,
        out_of_plane,
        labels,
        config.damping_ratio,
        config.air_density,
        config.cable.diameter,
        config.cable.mass_per_length,
        config.cable.reference_frequency,
    )
    if not config.dampers:
        return galerkin
    damped = damped_modes(solve_static(config.cable), config.dampers, galerkin.labels,
                          config.settings.collocation_order)
    return equivalent_model(galerkin, damped)


def build_model(config: CableConfig, modes: list[str] | None = None, progress=None
                ) -> PrecomputedModel:
    """Precompute the model of ``config`` on ``modes`` (default: the config's set).

    Args:
        config: the validated cable description (with its coefficient sets).
        modes: mode labels of the model, e.g. ["v1", "v2", "w1", "w2"].
        progress: optional callable(done, total) for the direction table (total None
            while the table is still being refined).
    """
    if not config.aero_sets:
        raise ModelFileError("the cable description names no aerodynamic data (field 'aero')")
    settings = config.settings
    labels = list(modes or settings.modes)
    case_labels = sorted({label for case in settings.report_cases for label in case})
    static, in_plane, out_of_plane = solve_cable(config, labels + case_labels)
    galerkin = galerkin_for(config, in_plane, out_of_plane, labels)
    span = span_for(config, static, in_plane, out_of_plane)
    table = build_direction_table(
        galerkin,
        config.aero_sets,
        config.cable.chord_inclination,
        config.speed_factor,
        diameter=config.cable.diameter,
        kinematic_viscosity=config.kinematic_viscosity,
        max_speed=settings.max_speed,
        max_step_deg=settings.direction_max_step_deg,
        tolerance=settings.direction_tolerance,
        relative_tolerance=settings.direction_relative_tolerance,
        damping_speed_step=settings.damping_speed_step,
        damping_max_speed=settings.damping_max_speed,
        progress=progress,
        required_nodes=[math.radians(settings.design_theta_deg)],
        span=span,
    )
    design_point = _design_point(
        galerkin_for(config, in_plane, out_of_plane, sorted(set(labels) | set(case_labels))),
        labels, config, span)
    mode_data = {"nodes": in_plane.grid.nodes.tolist()}
    for family in (in_plane, out_of_plane):
        for label, freq, shape in zip(family.labels(), family.frequencies, family.shapes):
            mode_data[label] = {"frequency": float(freq), "shape": shape.tolist()}
    inputs = {
        "cable": config.source,
        "aero_sets": [aero_to_yaml_dict(x) for x in config.aero_sets],
        "modes": labels,
    }
    digest = hashlib.sha256(canonical_json(inputs).encode()).hexdigest()[:12]
    provenance = {
        "software": f"cable_gallop_ros {__version__}",
        "created_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(
            timespec="seconds"
        ),
        "inputs": inputs,
        "aero_paths": list(config.aero_paths),
        "input_digest": digest,
    }
    return PrecomputedModel(
        model_id=f"{config.name}-{digest}",
        cable_name=config.name,
        chord_bearing=config.chord_bearing,
        inclination=config.cable.chord_inclination,
        speed_factor=config.speed_factor,
        galerkin=galerkin,
        aero_sets=tuple(config.aero_sets),
        diameter=config.cable.diameter,
        kinematic_viscosity=config.kinematic_viscosity,
        table=table,
        static=static_summary(static),
        modes=mode_data,
        static_profile=static_profile(static),
        design_point=design_point,
        provenance=provenance,
        wind_model=config.wind,
    )


def span_for(config: CableConfig, static: StaticConfiguration, in_plane: LinearModes,
             out_of_plane: LinearModes) -> SpanWind | SectorSpans | None:
    """The wind along the span of ``config`` (None for the paper's uniform wind; one
    per terrain with terrain sectors)."""
    if not config.wind.along_span:
        return None
    shapes = {label: shape for family in (in_plane, out_of_plane)
              for label, shape in zip(family.labels(), family.shapes)}
    return _span(static, config.wind, in_plane.grid, shapes)


def _span(static: StaticConfiguration, wind: WindModel, grid: ChebyshevGrid,
          shapes: dict) -> SpanWind | SectorSpans:
    if wind.profile is not None and wind.profile.sectors:
        return SectorSpans(static, wind, grid, shapes)
    return SpanWind(static, wind, grid, shapes)


def span_at(span: SpanWind | SectorSpans | None, theta: float) -> SpanWind | None:
    """The wind along the span at the actual wind angle ``theta`` [rad]: with terrain
    sectors that of the sector holding it (on a boundary, the one beginning there)."""
    return span.containing(theta) if isinstance(span, SectorSpans) else span


def spans_at(span: SpanWind | SectorSpans | None, theta: float) -> list[SpanWind | None]:
    """The winds along the span to assess at ``theta`` [rad]: one, or with terrain
    sectors both neighbours' on a boundary (the caller reads the lower V_cr, as the
    direction table's double node there does)."""
    if isinstance(span, SectorSpans):
        return [span.spans[key] for key in span.terrains_at(theta)]
    return [span]


def span_of_model(model: PrecomputedModel) -> SpanWind | SectorSpans | None:
    """The wind along the span of a loaded model, rebuilt from its cable description and
    its mode shapes (None for the uniform wind).

    Raises:
        ModelFileError: the model's mode shapes are not on a collocation grid.
    """
    if not model.wind_model.along_span:
        return None
    config = config_from_model(model)
    nodes = np.asarray(model.modes["nodes"], dtype=float)
    grid = ChebyshevGrid.of_order(len(nodes) - 1)
    if not np.allclose(grid.nodes, nodes, rtol=0.0, atol=1e-12):
        raise ModelFileError(f"model {model.model_id}: its mode shapes are not on the "
                             "collocation nodes")
    shapes = {label: np.asarray(entry["shape"], dtype=float)
              for label, entry in model.modes.items() if label != "nodes"}
    return _span(solve_static(config.cable), model.wind_model, grid, shapes)


def with_aero_sets(config: CableConfig, paths: list[str]) -> CableConfig:
    """``config`` with its coefficient sets replaced by the sets in ``paths`` (priority
    order), as ``precompute --aero`` does.

    Raises:
        ConfigError: an unreadable set, or two sets of the same name.
    """
    sets = tuple(load_aero(p) for p in paths)
    names = [x.name for x in sets]
    if len(set(names)) != len(names):
        raise ConfigError(f"--aero names two coefficient sets of the same name {names}")
    resolved = tuple(str(Path(p).resolve()) for p in paths)
    return dataclasses.replace(config, aero_sets=sets, aero_paths=resolved, aero=sets[0],
                               aero_path=resolved[0])


def config_from_model(model: PrecomputedModel) -> CableConfig:
    """The cable description ``model`` was built from (its provenance), with the model's
    coefficient sets and modes: what re-solves the stay in another state (e.g. the
    tension read from measured frequencies) without its YAML file.

    Raises:
        ModelFileError: the model does not record a usable cable description.
    """
    source = model.provenance.get("inputs", {}).get("cable")
    if not isinstance(source, dict):
        raise ModelFileError(f"model {model.model_id} does not record its cable description")
    try:
        config = cable_from_mapping(source, f"model {model.model_id}, inputs.cable",
                                    with_aero=False)
    except ConfigError as exc:
        raise ModelFileError(str(exc)) from None
    paths = tuple(str(p) for p in model.provenance.get("aero_paths") or ())
    return dataclasses.replace(
        config, aero_sets=tuple(model.aero_sets), aero=model.aero_sets[0],
        aero_paths=paths, aero_path=paths[0] if paths else None,
        settings=dataclasses.replace(config.settings, modes=tuple(model.galerkin.labels)))


class NotAssessedError(UserError, ValueError):
    """A wind direction lies outside every coefficient set's validity."""


def require(here: DirectionProblem) -> DirectionProblem:
    """``here`` if some coefficient set decides there, or a NotAssessedError saying why
    none does."""
    if not here.assessed:
        raise NotAssessedError(
            f"wind at theta = {math.degrees(here.theta):.2f} deg has beta = "
            f"{math.degrees(here.beta):.2f} deg, outside every coefficient set's validity:"
            " not assessed")
    return here


def stability_at(model: PrecomputedModel, theta: float,
                 modes: list[str] | None = None) -> DirectionProblem:
    """The stability problem of ``model`` on ``modes`` (default all) at ``theta`` [rad]
    (the deciding coefficient sets by the model's priority order).

    Exactly on a yaw edge of a set (where the table has a double node), the side with the
    lower V_cr, assessed before not assessed: the copy the table's lookup reads, so that a
    margin and its windows always come from one side. With terrain sectors, the terrain
    of the direction's sector; on a boundary the lower V_cr of both sides, likewise.
    """
    galerkin = model.galerkin if modes is None else model.galerkin.subset(list(modes))
    spans = spans_at(span_of_model(model), theta)

    def at(yaw_sets=None, span=spans[0]) -> DirectionProblem:
        return stability_problem_at(galerkin, model.aero_sets, model.inclination,
                                    model.speed_factor, theta, diameter=model.diameter,
                                    kinematic_viscosity=model.kinematic_viscosity,
                                    yaw_sets=yaw_sets, span=span)

    def rank(problem: DirectionProblem) -> tuple[bool, float]:
        search = problem.find_onsets(model.table.max_speed)
        return (search is None, math.inf if search is None else search.critical_speed)

    if spans[0] is not None:  # the sets change along the span, continuously: no yaw edge
        return min((at(span=span) for span in spans), key=rank)
    here = at()
    on_edge = [k for k in here.yaw_sets
               if min(abs(abs(here.beta) - e) for e in model.aero_sets[k].valid_beta) < 1e-12]
    if not on_edge:
        return here
    candidates = [here] + [at(tuple(k for k in here.yaw_sets if k != edge))
                           for edge in on_edge]
    return min(candidates, key=rank)


#: Default reduced wind angles [deg] and reference speeds [m/s] of the amplitude table
#: (``precompute --postcritical``): START:STOP:STEP.
POSTCRITICAL_THETAS_DEG = (0.0, 90.0, 5.0)
POSTCRITICAL_SPEEDS = (10.0, 30.0, 0.5)


#: What a command on a model file says to do instead of a wind along the span.
UNIFORM_REMEDY = "precompute with --wind-model uniform"


def require_uniform_wind(wind: WindModel, what: str, remedy: str = UNIFORM_REMEDY) -> None:
    """Refuse a wind along the span for ``what``, a computation that applies one speed
    k_v V and the chord's inclination to the whole stay (the paper's uniform wind).

    Raises:
        InputError: ``wind`` changes along the span (a profile or the local inclination).
    """
    if wind.along_span:
        raise InputError(f"{what} is not available for a wind along the span yet; {remedy}")


def with_amplitude_table(model: PrecomputedModel, thetas_deg: np.ndarray, speeds: np.ndarray,
                         progress=None) -> PrecomputedModel:
    """``model`` with the amplitude table of its limit cycles (:mod:`postcritical`) at the
    reduced wind angles ``thetas_deg`` [deg, in 0..90, increasing] and reference speeds
    ``speeds`` [m/s]: the branches at each angle continued over the speeds with the exact
    force (eq. 7) and the re-derived elastic terms, amplitudes read at each speed.
    ``progress``: callable(done, total) after each angle.

    Raises:
        InputError: the model's wind changes along the span (:func:`require_uniform_wind`).
    """
    require_uniform_wind(model.wind_model, "the postcritical amplitude table")
    from .mechanics.harmonic_balance import BranchSettings
    from .mechanics.nonlinear import build_nonlinear_model  # on use: scipy
    from .mechanics.postcritical import build_amplitude_table

    thetas = np.radians(np.asarray(thetas_deg, dtype=float))
    speeds = np.asarray(speeds, dtype=float)
    config = config_from_model(model)
    labels = list(model.galerkin.labels)
    static, in_plane, out_of_plane = solve_cable(config, labels)
    nonlinear = build_nonlinear_model(static, in_plane, out_of_plane, model.galerkin)
    problems = [stability_at(model, float(t)) for t in thetas]
    step = float(speeds[1] - speeds[0]) if len(speeds) > 1 else 0.5
    table = build_amplitude_table(nonlinear, problems, model.inclination, model.speed_factor,
                                  config.air_density, model.diameter, speeds,
                                  model.kinematic_viscosity,
                                  BranchSettings(max_speed_step=step), progress)
    return dataclasses.replace(model, amplitude_table=table)


def _design_point(galerkin: GalerkinModel, labels: list[str], config: CableConfig,
                  span: SpanWind | SectorSpans | None = None) -> dict:
    """V_cr and windows of each report case, and of the model, at the design direction
    (with terrain sectors: its own sector's; on a boundary the side of the lower V_cr)."""
    settings = config.settings
    theta = math.radians(settings.design_theta_deg)
    spans = spans_at(span, theta)

    def at(modes: list[str], span) -> DirectionProblem:
        return stability_problem_at(galerkin.subset(modes), config.aero_sets,
                                    config.cable.chord_inclination, config.speed_factor,
                                    theta, diameter=config.cable.diameter,
                                    kinematic_viscosity=config.kinematic_viscosity, span=span)

    if len(spans) > 1:
        def least(s) -> float:
            search = at(labels, s).find_onsets(settings.max_speed)
            return math.inf if search is None else search.critical_speed

        spans = [min(spans, key=least)]
    here = at(labels, spans[0])
    cases = []
    if here.assessed:
        for case in settings.report_cases:
            search = require(at(list(case), spans[0])).checked_onsets(settings.max_speed)
            onset = search.critical_speed
            cases.append({"modes": list(case), "V_cr": "inf" if math.isinf(onset) else onset,
                          "unstable_windows": windows_json(search),
                          "coefficient_set": onset_set_name(here, search)})
    search = here.checked_onsets(settings.max_speed) if here.assessed else None
    return {
        "theta_deg": settings.design_theta_deg,
        "alpha_deg": math.degrees(here.alpha),
        "beta_deg": math.degrees(here.beta),
        "assessed": here.assessed,
        "coefficient_set": onset_set_name(here, search),
        "coefficient_sets_by_speed": segments_json(here),
        "unstable_windows": windows_json(search),
        "cases": cases,
    }


WIND_MODEL_KINDS = ("uniform", "profile", "profile+inclination", "uniform+inclination")


def wind_models_for(config: CableConfig, kinds: list[str]) -> dict[str, WindModel]:
    """The wind models named by ``kinds`` (:data:`WIND_MODEL_KINDS`) for ``config``:
    ``uniform`` is the paper's k_v(1/2) V with k_v(1/2) of the cable file (of its profile
    at mid-span if it has one), ``profile`` needs the cable file's ``wind.profile``;
    ``+inclination`` takes the local inclination of the stay.

    Raises:
        InputError: an unknown kind, or a profile asked of a cable file without one.
    """
    out = {}
    for kind in kinds:
        if kind not in WIND_MODEL_KINDS:
            raise InputError(f"unknown wind model {kind!r}; use {', '.join(WIND_MODEL_KINDS)}")
        local = kind.endswith("+inclination")
        if kind.startswith("profile"):
            if config.wind.profile is None:
                raise InputError(f"wind model {kind!r} needs a cable file with "
                                 "wind.profile (config/cables/seed_2c_profile.yaml is one)")
            out[kind] = WindModel(profile=config.wind.profile, local_inclination=local)
        else:
            out[kind] = WindModel(speed_factor=config.speed_factor, local_inclination=local)
    return out


def with_wind_model(config: CableConfig, kind: str) -> CableConfig:
    """``config`` under the wind model ``kind`` (:func:`wind_models_for`), its ``wind``
    section rewritten so that the model records (and its digest covers) what was built.

    Raises:
        InputError: as :func:`wind_models_for`.
    """
    wind_models_for(config, [kind])  # the checks
    section: dict = {"local_inclination": kind.endswith("+inclination")}
    if kind.startswith("profile"):
        section["profile"] = dict(config.source["wind"]["profile"])
    else:
        section["speed_factor"] = config.speed_factor
    source = {**config.source, "wind": section}
    rebuilt = cable_from_mapping(source, f"{config.name} with wind model {kind}",
                                 with_aero=False)
    return dataclasses.replace(rebuilt, aero_sets=config.aero_sets, aero=config.aero,
                               aero_paths=config.aero_paths, aero_path=config.aero_path)
