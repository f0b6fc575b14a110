"""V_cr over the wind rose compared across the inputs of a cable: each coefficient set
alone (with and without the Reynolds term), each wind model along the span."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .config import CableConfig
from .errors import InputError
from .mechanics.directions import DirectionProblem, stability_problem_at
from .precompute import galerkin_for, require, solve_cable, span_for, wind_models_for
from .report_json import onset_set_name, windows_json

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
    models = wind_models_for(config, kinds)
    if any(m.profile is not None and m.profile.sectors for m in models.values()):
        raise InputError("the wind-model comparison reads one terrain at reduced angles; "
                         "this wind.profile has terrain sectors: compare a copy of the cable "
                         "file per terrain (its terrain_category instead of sectors)")
    labels = list(settings.modes)
    static, in_plane, out_of_plane = solve_cable(config, labels)
    galerkin = galerkin_for(config, in_plane, out_of_plane, labels)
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
