"""Build the model of a stay: static state, modes, Galerkin model, direction table, summaries.

The stability problem at one wind direction is set up in one place,
:func:`mechanics.directions.stability_problem_at` (deciding coefficient set, angles,
Reynolds-number range); :func:`stability_at` applies it to a built model (the sweep,
the figures and the margin command), the design point and the direction table call
it directly.
"""

from __future__ import annotations

import dataclasses
import datetime
import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import __version__
from .config import (
    CableConfig,
    ConfigError,
    aero_to_yaml_dict,
    cable_from_mapping,
    load_aero,
)
from .errors import InputError, UserError
from .mechanics.aero import (
    DEFAULT_KINEMATIC_VISCOSITY,
    AeroCoefficients,
    horizontal_wind_local,
    wind_angles,
)
from .mechanics.angles import direction_from_theta, wrap_two_pi
from .mechanics.calibration import (
    COEFFICIENT_NAMES,
    CalibrationError,
    OnsetTarget,
    calibrate,
    linear_coefficient_table,
)
from .mechanics.catenary import StaticConfiguration, solve_static
from .mechanics.damper import damped_modes, equivalent_model
from .mechanics.direction_table import build_direction_table
from .mechanics.directions import DirectionProblem, stability_problem_at
from .mechanics.galerkin import GalerkinModel, build_galerkin, mode_counts
from .mechanics.modes import ChebyshevGrid, LinearModes, solve_modes
from .mechanics.span_wind import SpanWind, WindModel
from .mechanics.stability import CriticalPoint, OnsetSearch
from .model_file import ModelFileError, PrecomputedModel, canonical_json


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
             out_of_plane: LinearModes) -> SpanWind | None:
    """The wind along the span of ``config`` (None for the paper's uniform wind)."""
    if not config.wind.along_span:
        return None
    shapes = {label: shape for family in (in_plane, out_of_plane)
              for label, shape in zip(family.labels(), family.shapes)}
    return SpanWind(static, config.wind, in_plane.grid, shapes)


def span_of_model(model: PrecomputedModel) -> SpanWind | None:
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
    return SpanWind(solve_static(config.cable), model.wind_model, grid, shapes)


def wind_model_summary(model: PrecomputedModel, span: SpanWind | None = None) -> dict:
    """The wind model of ``model`` as ``precompute --json`` reports it: kind, k_v at the
    lower anchorage side's least, mid-span and largest along the span, whether the local
    inclination is used and the yaw angles along the span at the design direction [deg]."""
    theta = math.radians(model.design_point["theta_deg"])
    span = span if span is not None else span_of_model(model)
    if span is None:
        k_v = np.full(3, model.speed_factor)
        _, beta = wind_angles(horizontal_wind_local(theta, model.inclination))
        beta = np.array([beta, beta])
    else:
        s = np.linspace(0.0, 1.0, 513)
        factors = span.speed_factors(s)
        k_v = np.array([factors.min(), span.reference_speed_factor, factors.max()])
        beta = span.wind_angles_at(theta, s)[1]
    out = {"kind": model.wind_model.kind, "k_v_min": float(k_v[0]),
           "k_v_mid": float(k_v[1]), "k_v_max": float(k_v[2]),
           "local_inclination": model.wind_model.local_inclination,
           "beta_range_deg": [float(np.degrees(beta.min())), float(np.degrees(beta.max()))]}
    if model.wind_model.profile is not None:
        out["profile"] = model.wind_model.profile.to_json()
    return out


def along_span_ranges(model: PrecomputedModel, theta: float, speed: float,
                      coefficients) -> dict:
    """At reference speed V [m/s] and paper angle ``theta`` [rad]: the least and largest
    wind speed at the cable U(s) [m/s] and Reynolds number of ``coefficients`` (in its own
    basis, at the local yaw) along the span, as [low, high] (equal ends for the uniform
    wind at the chord); Reynolds None without a set."""
    span = span_of_model(model)
    if span is None:
        k_v = np.array([model.speed_factor])
        _, beta = wind_angles(horizontal_wind_local(theta, model.inclination))
        beta = np.array([beta])
    else:
        s = np.linspace(0.0, 1.0, 257)
        k_v = span.speed_factors(s)
        beta = span.wind_angles_at(theta, s)[1]
    out = {"wind_speed_at_cable": [float(speed * k_v.min()), float(speed * k_v.max())],
           "reynolds": None}
    if coefficients is not None:
        values = [coefficients.reynolds_number(speed, float(b), float(k), model.diameter,
                                               model.kinematic_viscosity)
                  for b, k in zip(beta, k_v)]
        out["reynolds"] = [min(values), max(values)]
    return out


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
    margin and its windows always come from one side.
    """
    galerkin = model.galerkin if modes is None else model.galerkin.subset(list(modes))
    span = span_of_model(model)

    def at(yaw_sets=None) -> DirectionProblem:
        return stability_problem_at(galerkin, model.aero_sets, model.inclination,
                                    model.speed_factor, theta, diameter=model.diameter,
                                    kinematic_viscosity=model.kinematic_viscosity,
                                    yaw_sets=yaw_sets, span=span)

    here = at()
    if span is not None:  # the sets change along the span, continuously: no yaw edge
        return here
    on_edge = [k for k in here.yaw_sets
               if min(abs(abs(here.beta) - e) for e in model.aero_sets[k].valid_beta) < 1e-12]
    if not on_edge:
        return here
    candidates = [here] + [at(tuple(k for k in here.yaw_sets if k != edge))
                           for edge in on_edge]

    def rank(problem: DirectionProblem) -> tuple[bool, float]:
        search = problem.find_onsets(model.table.max_speed)
        return (search is None, math.inf if search is None else search.critical_speed)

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


def windows_json(search: OnsetSearch | None) -> list:
    """Unstable windows as JSON: [[V_from, V_to], ...] [m/s], V_to "inf" if still open."""
    if search is None:
        return []
    return [[low, "inf" if math.isinf(high) else high] for low, high in search.windows]


def onset_set_name(here: DirectionProblem, search: OnsetSearch | None) -> str:
    """Name of the coefficient set that decides at the onset V_cr ("" if none), else at
    the lowest assessed speed."""
    if search is not None and search.windows:
        segment = here.segment_at(search.windows[0][0])
    else:
        segment = here.segments[0] if here.segments else None
    return "" if segment is None else segment.coefficients.name


def segments_json(here: DirectionProblem) -> list[dict]:
    """Which coefficient set decides at which speeds: [{from, to, set, held_below}] [m/s]
    (to "inf": no upper limit; held_below: the set's coefficients are held below that
    speed, its calm range, 0 if not)."""
    return [{"from": x.low, "to": _json_number(x.high), "set": x.coefficients.name,
             "held_below": x.held_below} for x in here.segments]


def _design_point(galerkin: GalerkinModel, labels: list[str], config: CableConfig,
                  span: SpanWind | None = None) -> dict:
    """V_cr and windows of each report case, and of the model, at the design direction."""
    settings = config.settings
    theta = math.radians(settings.design_theta_deg)

    def at(modes: list[str]) -> DirectionProblem:
        return stability_problem_at(galerkin.subset(modes), config.aero_sets,
                                    config.cable.chord_inclination, config.speed_factor,
                                    theta, diameter=config.cable.diameter,
                                    kinematic_viscosity=config.kinematic_viscosity, span=span)

    here = at(labels)
    cases = []
    if here.assessed:
        for case in settings.report_cases:
            search = require(at(list(case))).checked_onsets(settings.max_speed)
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


# ---------------------------------------------------------------------------
# Summaries (the JSON of precompute and sweep, documented in doc/json.md)


def _json_number(value):
    """JSON has no inf/nan: inf becomes "inf", nan becomes null."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return value


def json_ready(value):
    """``value`` with every float made JSON-safe (see :func:`_json_number`), recursively."""
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return _json_number(float(value))
    return value


def frequencies_hz(model: PrecomputedModel) -> dict[str, float]:
    """Natural frequency [Hz] of every computed mode, by label."""
    omega0 = model.static["reference_frequency"]
    return {label: model.modes[label]["frequency"] * omega0 / (2.0 * math.pi)
            for label in sorted(k for k in model.modes if k != "nodes")}


def symmetric_thetas(theta_reduced: float) -> list[float]:
    """The wind angles [rad] in [0, 2 pi) that share the reduced angle ``theta_reduced``:
    theta, 180 deg - theta, theta + 180 deg and -theta (duplicates removed)."""
    t = float(theta_reduced)
    return sorted({wrap_two_pi(x) for x in (t, math.pi - t, math.pi + t, -t)})


def table_coverage(table) -> tuple[float, dict[str, float]]:
    """(share of the full circle assessed, share decided by each coefficient set).

    Between two nodes the table is assessed only where both are (see :mod:`margin`), by
    the set both share; by the symmetry the reduced quarter circle stands for the whole.
    """
    width = np.diff(table.theta_reduced)
    whole = math.fsum(width)  # a ratio of exact sums: a fully assessed table gives 1.0

    def share(segments: np.ndarray) -> float:
        return math.fsum(width[segments]) / whole

    both = table.assessed[:-1] & table.assessed[1:]
    shares = {}
    for index, name in enumerate(table.set_names):
        same = both & (table.deciding_set[:-1] == index) & (table.deciding_set[1:] == index)
        shares[name] = share(same)
    return share(both), shares


def precompute_summary(model: PrecomputedModel, scruton: float | None = None) -> dict:
    """The precompute report as a JSON-ready dict (documented in doc/json.md)."""
    table = model.table
    finite = np.flatnonzero(table.assessed & np.isfinite(table.critical_speed))
    least = finite[np.argmin(table.critical_speed[finite])] if len(finite) else None
    frequencies = {label: model.modes[label]["frequency"]
                   for label in sorted(k for k in model.modes if k != "nodes")}
    assessed_fraction, set_fractions = table_coverage(table)
    directions = [] if least is None else sorted(
        math.degrees(direction_from_theta(t, model.chord_bearing))
        for t in symmetric_thetas(table.theta_reduced[least]))
    return {
        "model_id": model.model_id,
        "cable": model.cable_name,
        "static": model.static,
        "frequencies": frequencies,
        "frequencies_hz": frequencies_hz(model),
        "scruton_number": scruton,
        "design_point": {k: v for k, v in model.design_point.items() if k != "cases"},
        "critical_speeds": model.design_point["cases"],
        "model_modes": list(model.galerkin.labels),
        "coefficient_sets": list(model.set_names),
        "wind_model": wind_model_summary(model),
        "direction_table": {
            "nodes": len(table.theta_reduced),
            "double_nodes": int(table.double_node.sum() // 2),
            "max_step_deg": max(float(np.degrees(np.diff(table.theta_reduced)).max()), 0.0),
            "tolerance": table.tolerance,
            "relative_tolerance": table.relative_tolerance,
            "assessed_fraction": assessed_fraction,
            "set_fractions": set_fractions,
            "least_V_cr": None if least is None else _json_number(
                float(table.critical_speed[least])),
            "least_V_cr_theta_reduced_deg": None if least is None else math.degrees(
                table.theta_reduced[least]),
            "least_V_cr_directions_deg": directions,
        },
    }


def critical_mode_summary(model: PrecomputedModel, point: CriticalPoint) -> dict:
    """The critical mode (paper Fig. 3c): modal amplitudes and v(s), w(s) on the nodes.

    v(s) = sum over v modes q_j psi_j(s), w(s) likewise; complex, shown as real and
    imaginary parts; normalised so |q| = 1 with the largest amplitude real.
    ``out_of_plane_share`` is the w modes' share of |q|^2.
    """
    nodes = np.asarray(model.modes["nodes"])
    parts = {"v": np.zeros(len(nodes), complex), "w": np.zeros(len(nodes), complex)}
    for label, q in zip(point.labels, point.modal_vector):
        parts[label[0]] += q * np.asarray(model.modes[label]["shape"])
    q2 = np.abs(point.modal_vector) ** 2
    share = float(sum(x for label, x in zip(point.labels, q2) if label[0] == "w") / q2.sum())
    return {
        "eigenvalue": [point.eigenvalue.real, point.eigenvalue.imag],
        "amplitudes": {label: [q.real, q.imag] for label, q in
                       zip(point.labels, point.modal_vector)},
        "out_of_plane_share": share,
        "s": nodes.tolist(),
        "v_real": parts["v"].real.tolist(),
        "v_imag": parts["v"].imag.tolist(),
        "w_real": parts["w"].real.tolist(),
        "w_imag": parts["w"].imag.tolist(),
    }


# ---------------------------------------------------------------------------
# Calibration of a coefficient set from observed onsets

ROOT_CHOICES = {
    "least-norm": "least Euclidean norm of the unknowns (slopes per radian)",
    "coupled": "the root whose critical modes of the mixed v/w targets are most evenly "
    "shared between in-plane and out-of-plane motion (mode_coupling: smaller family "
    "share of |q|^2)",
}
SLOPE_UNIT = "per degree of yaw"


def slopes_per_degree(values: dict[str, float]) -> dict[str, float]:
    """Coefficients with their beta-slopes converted from per radian to per degree."""
    return {k: v * math.pi / 180.0 if k.endswith("_slope") else v for k, v in values.items()}


def slopes_per_radian(values: dict[str, float]) -> dict[str, float]:
    """Coefficients with their beta-slopes converted from per degree to per radian."""
    return {k: v * 180.0 / math.pi if k.endswith("_slope") else v for k, v in values.items()}


@dataclass(frozen=True)
class CalibratedSet:
    """A coefficient set solved from onset speeds, and what the solve found.

    Attributes:
        coefficients: the set (linear in beta within the half-width), provenance inside.
        alpha, beta: calibration wind angles [rad].
        values: cd, cl, cd_slope, cl_slope with slopes per degree.
    """

    coefficients: AeroCoefficients
    alpha: float
    beta: float
    values: dict[str, float]

    @property
    def provenance(self) -> dict:
        """The provenance written into the set (method, targets, achieved, all roots)."""
        return self.coefficients.provenance


#: Default width of a calibrated set's Reynolds box: the targets' Reynolds numbers
#: divided and multiplied by this (see :func:`calibrate_set`).
DEFAULT_REYNOLDS_SPREAD = 1.25
REYNOLDS_SPREAD_REASON = (
    "calibrated coefficients describe the flow state at the Reynolds numbers of their "
    "target onsets only; a circular cylinder's drag and lift change steeply with Re in "
    "the critical range (its drag crisis spans about a factor 2 to 2.5 in Re, Roshko "
    "1961, Achenbach 1968), so the set is kept within a factor of the spread of the "
    "targets' Re on either side, about half the crisis width; outside, the next set in "
    "priority decides")


def calibrate_set(config: CableConfig, theta: float, fixed_per_degree: dict[str, float],
                  unknowns: list[str], targets: list[OnsetTarget], half_width_deg: float,
                  prefer: str = "least-norm", name: str | None = None,
                  note: str = "",
                  reynolds_spread: float | None = DEFAULT_REYNOLDS_SPREAD) -> CalibratedSet:
    """Solve ``unknowns`` so each target's onset is at its speed; build the set.

    Args:
        config: the cable (its own aero reference is not used).
        theta: calibration wind angle [rad].
        fixed_per_degree: known coefficients, slopes per degree.
        unknowns: names from COEFFICIENT_NAMES to solve for.
        targets: observed onsets.
        half_width_deg: validity half-width in yaw around the calibration angle [deg].
        prefer: root choice (see :data:`ROOT_CHOICES`).
        name: name of the set (default ``<cable>_calibrated``).
        note: free text for the provenance.
        reynolds_spread: the set's Reynolds box is [least target Re / spread, largest
            target Re * spread] (total basis, Re = k_v V_target b / nu); None: no box
            (valid at any Re, not recommended).

    Raises:
        CalibrationError: unknown coefficient, no root, a spread not above 1, or a set
            whose drag turns negative.
    """
    for key in list(fixed_per_degree) + list(unknowns):
        if key not in COEFFICIENT_NAMES:
            raise CalibrationError(f"unknown coefficient {key!r}; use "
                                   f"{', '.join(COEFFICIENT_NAMES)}")
    if prefer not in ROOT_CHOICES:
        raise CalibrationError(f"prefer must be one of {', '.join(ROOT_CHOICES)}")
    if reynolds_spread is not None and not (math.isfinite(reynolds_spread)
                                            and reynolds_spread > 1.0):
        raise CalibrationError(f"--reynolds-spread must be a finite number above 1, got "
                               f"{reynolds_spread!r}")
    alpha, beta = wind_angles(horizontal_wind_local(theta, config.cable.chord_inclination))
    alpha, beta = float(alpha), float(beta)
    labels = sorted({label for t in targets for label in t.modes})
    _, in_plane, out_of_plane = solve_cable(config, labels)
    galerkin = galerkin_for(config, in_plane, out_of_plane, labels)
    result = calibrate(galerkin, alpha, beta, config.speed_factor,
                       slopes_per_radian(fixed_per_degree), list(unknowns), targets,
                       config.settings.max_speed, prefer=prefer)
    per_degree = slopes_per_degree(result.values)
    provenance = {
        "method": "calibrated with `cable-gallop calibrate`: the unknown coefficients were "
        "solved so that each target mode set has its Hopf onset at its target speed",
        "cable": config.name,
        "theta_deg": math.degrees(theta),
        "alpha_deg": math.degrees(alpha),
        "calibration_beta_deg": math.degrees(beta),
        "fixed": {k: per_degree[k] for k in fixed_per_degree},
        "solved": {k: per_degree[k] for k in unknowns},
        "slopes_unit": SLOPE_UNIT,
        "targets": [{"modes": list(t.modes), "V_cr": t.speed} for t in targets],
        "achieved": [{"modes": list(t.modes), "V_cr": v} for t, v in
                     zip(targets, result.achieved)],
        "all_roots": [slopes_per_degree(sol) | {"mode_coupling": _json_number(c)}
                      for sol, c in zip(result.solutions, result.couplings)],
        "prefer": prefer,
        "root_choice": ROOT_CHOICES[prefer],
        "validity": f"linear in beta within +/- {half_width_deg:g} deg of the calibration "
        "yaw angle; not to be extrapolated",
        "note": note,
    }
    valid_reynolds = None
    if reynolds_spread is not None:
        nu = config.kinematic_viscosity or DEFAULT_KINEMATIC_VISCOSITY
        per_speed = config.speed_factor * config.cable.diameter / nu
        target_re = [t.speed * per_speed for t in targets]
        valid_reynolds = (min(target_re) / reynolds_spread, max(target_re) * reynolds_spread)
        provenance["reynolds"] = {
            "basis": "total: Re = k_v V b / nu at the mean state",
            "kinematic_viscosity": nu,
            "targets": [{"modes": list(t.modes), "reynolds": r}
                        for t, r in zip(targets, target_re)],
            "spread": reynolds_spread,
            "valid_reynolds": list(valid_reynolds),
            "valid_speeds": [valid_reynolds[0] / per_speed, valid_reynolds[1] / per_speed],
            "reason": REYNOLDS_SPREAD_REASON,
        }
    coefficients = linear_coefficient_table(
        name or f"{config.name}_calibrated", beta, result.values,
        math.radians(half_width_deg), points=5, provenance=provenance,
        valid_reynolds=valid_reynolds)
    if coefficients.drag.min() <= 0.0:
        raise CalibrationError("the calibrated drag turns negative inside the validity range; "
                               "narrow --half-width")
    return CalibratedSet(coefficients, alpha, beta, per_degree)



# ---------------------------------------------------------------------------
# Comparing coefficient sets over the wind rose

COMPARE_THETAS_DEG = (0.0, 10.0, 20.0, 30.0, 40.0, 42.5, 45.0, 47.5, 50.0, 60.0, 70.0,
                      80.0, 90.0)


def compare_coefficient_sets(config: CableConfig, thetas_deg=COMPARE_THETAS_DEG,
                             modes: list[str] | None = None) -> list[dict]:
    """V_cr of each of the cable's coefficient sets alone, with and without the Reynolds
    term of the damping, at each reduced wind angle of ``thetas_deg`` [deg].

    Returns one row per angle: ``theta_deg``, ``beta_deg`` and per set (by name) either
    None (the set is not valid at that yaw angle) or {``V_cr``, ``V_cr_without_re``,
    ``delta_re`` = V_cr - V_cr_without_re, ``unstable_windows``, ``valid_speeds``
    [V_lo, V_hi] (the set's Reynolds range), ``at_range_start`` (unstable already at
    V_lo: V_cr is then an upper bound)} [m/s] (inf: no onset below the search limit).
    """
    settings = config.settings
    labels = list(modes or settings.modes)
    _, in_plane, out_of_plane = solve_cable(config, labels)
    galerkin = galerkin_for(config, in_plane, out_of_plane, labels)
    rows = []
    for theta_deg in thetas_deg:
        theta = math.radians(theta_deg)
        row = {"theta_deg": theta_deg, "sets": {}}
        for index, coefficients in enumerate(config.aero_sets):
            def at(reynolds_term: bool, index=index, theta=theta) -> DirectionProblem:
                return stability_problem_at(
                    galerkin, config.aero_sets, config.cable.chord_inclination,
                    config.speed_factor, theta, diameter=config.cable.diameter,
                    kinematic_viscosity=config.kinematic_viscosity, set_index=index,
                    reynolds_term=reynolds_term)

            with_re = at(True)
            row["beta_deg"] = math.degrees(with_re.beta)
            if not coefficients.is_valid(with_re.beta):
                row["sets"][coefficients.name] = None
                continue
            search = require(with_re).checked_onsets(settings.max_speed)
            without = require(at(False)).checked_onsets(settings.max_speed).critical_speed
            onset = search.critical_speed
            row["sets"][coefficients.name] = {
                "V_cr": onset, "V_cr_without_re": without,
                "delta_re": 0.0 if onset == without else onset - without,
                "unstable_windows": windows_json(search),
                "valid_speeds": list(with_re.speed_range),
                "at_range_start": bool(search.critical is not None
                                       and search.critical.at_range_start)}
        rows.append(row)
    return rows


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


def compare_wind_models(config: CableConfig, kinds: list[str],
                        thetas_deg=COMPARE_THETAS_DEG) -> dict:
    """V_cr and unstable windows [m/s] of the stay under each wind model of ``kinds``
    (:func:`wind_models_for`), the cable file's coefficient sets by their priority rule,
    at each reduced wind angle of ``thetas_deg`` [deg] and at the design direction.

    Returns {``wind_models``: {kind: wind-model summary}, ``rows``: [{``theta_deg``,
    ``models``: {kind: {``V_cr``, ``unstable_windows``, ``coefficient_set``} or None
    (not assessed)}}], ``design_point``: {kind: the same}}; V_cr inf: no onset.
    """
    settings = config.settings
    labels = list(settings.modes)
    static, in_plane, out_of_plane = solve_cable(config, labels)
    galerkin = galerkin_for(config, in_plane, out_of_plane, labels)
    models = wind_models_for(config, kinds)
    spans = {kind: span_for(dataclasses.replace(config, wind_model=model), static, in_plane,
                            out_of_plane) for kind, model in models.items()}

    def onset(kind: str, theta_deg: float) -> dict | None:
        here = stability_problem_at(
            galerkin, config.aero_sets, config.cable.chord_inclination, config.speed_factor,
            math.radians(theta_deg), diameter=config.cable.diameter,
            kinematic_viscosity=config.kinematic_viscosity, span=spans[kind])
        if not here.assessed:
            return None
        search = here.checked_onsets(settings.max_speed)
        return {"V_cr": search.critical_speed, "unstable_windows": windows_json(search),
                "coefficient_set": onset_set_name(here, search)}

    rows = []
    for theta_deg in thetas_deg:
        rows.append({"theta_deg": theta_deg,
                     "models": {kind: onset(kind, theta_deg) for kind in models}})
    summaries = {}
    for kind, model in models.items():
        span = spans[kind]
        s = np.linspace(0.0, 1.0, 513)
        factors = span.speed_factors(s) if span is not None else np.full(1, config.speed_factor)
        summaries[kind] = {"kind": model.kind, "local_inclination": model.local_inclination,
                           "k_v_min": float(factors.min()), "k_v_max": float(factors.max())}
    return {"wind_models": summaries, "rows": rows,
            "design_point": {kind: onset(kind, settings.design_theta_deg) for kind in models}}
