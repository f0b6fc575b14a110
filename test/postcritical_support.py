"""Shared set-up of the postcritical tests: the seed stay's nonlinear model and the wind
at a direction (built from the session's seed model)."""

from __future__ import annotations

import math

from cable_gallop_ros.mechanics.harmonic_balance import wind_setup
from cable_gallop_ros.mechanics.nonlinear import build_nonlinear_model
from cable_gallop_ros.precompute import config_from_model, solve_cable, stability_at


def nonlinear_setup(model, theta_deg: float, form: str = "rederived"):
    """(nonlinear model, wind setup) of ``model`` at the paper's angle theta [deg]."""
    config = config_from_model(model)
    labels = list(model.galerkin.labels)
    static, in_plane, out_of_plane = solve_cable(config, labels)
    nonlinear = build_nonlinear_model(static, in_plane, out_of_plane, model.galerkin,
                                      form=form)
    here = stability_at(model, math.radians(theta_deg))
    setup = wind_setup(here, model.inclination, model.speed_factor, config.air_density,
                       model.diameter, model.kinematic_viscosity)
    return nonlinear, setup
