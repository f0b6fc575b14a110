"""What the commands report of a built model: the precompute summary (doc/json.md), the
critical mode, the wind model along the span, the symmetric directions."""

from __future__ import annotations

import math

import numpy as np

from .mechanics.aero import horizontal_wind_local, wind_angles
from .mechanics.angles import direction_from_theta, wrap_two_pi
from .mechanics.sector_wind import SectorSpans
from .mechanics.span_wind import SpanWind
from .mechanics.stability import CriticalPoint
from .model_file import PrecomputedModel
from .precompute import span_at, span_of_model
from .report_json import json_number


def wind_model_summary(model: PrecomputedModel,
                       span: SpanWind | SectorSpans | None = None) -> dict:
    """The wind model of ``model`` as ``precompute --json`` reports it: kind, k_v at the
    lower anchorage side's least, mid-span and largest along the span, whether the local
    inclination is used and the yaw angles along the span at the design direction [deg]
    (with terrain sectors: in the design direction's sector, and each sector with its
    k_v at mid-span)."""
    theta = math.radians(model.design_point["theta_deg"])
    every = span if span is not None else span_of_model(model)
    span = span_at(every, theta)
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
    if isinstance(every, SectorSpans):
        out["sectors"] = [{**sector.to_json(), "k_v_mid": every.spans[
            sector.terrain].reference_speed_factor}
            for sector in model.wind_model.profile.sectors]
    return out


def along_span_ranges(model: PrecomputedModel, theta: float, speed: float,
                      coefficients) -> dict:
    """At reference speed V [m/s] and paper angle ``theta`` [rad]: the least and largest
    wind speed at the cable U(s) [m/s] and Reynolds number of ``coefficients`` (in its own
    basis, at the local yaw) along the span, as [low, high] (equal ends for the uniform
    wind at the chord); Reynolds None without a set; and k_v at mid-span there."""
    span = span_at(span_of_model(model), theta)
    if span is None:
        k_v = np.array([model.speed_factor])
        _, beta = wind_angles(horizontal_wind_local(theta, model.inclination))
        beta = np.array([beta])
    else:
        s = np.linspace(0.0, 1.0, 257)
        k_v = span.speed_factors(s)
        beta = span.wind_angles_at(theta, s)[1]
    out = {"wind_speed_at_cable": [float(speed * k_v.min()), float(speed * k_v.max())],
           "reynolds": None,
           # k_v(1/2): the model's, or with terrain sectors that of the direction's sector
           "speed_factor": (span.reference_speed_factor if model.wind_model.profile is not None
                            and model.wind_model.profile.sectors else model.speed_factor)}
    if coefficients is not None:
        values = [coefficients.reynolds_number(speed, float(b), float(k), model.diameter,
                                               model.kinematic_viscosity)
                  for b, k in zip(beta, k_v)]
        out["reynolds"] = [min(values), max(values)]
    return out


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
            "least_V_cr": None if least is None else json_number(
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
