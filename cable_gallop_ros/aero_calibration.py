"""A coefficient set of a cable calibrated from observed onset speeds (``cable-gallop
calibrate``): the solve of :mod:`mechanics.calibration` on the cable's model, the set's
validity in yaw and Reynolds number, and its provenance."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .config import CableConfig
from .mechanics.aero import (
    DEFAULT_KINEMATIC_VISCOSITY,
    AeroCoefficients,
    horizontal_wind_local,
    wind_angles,
)
from .mechanics.calibration import (
    COEFFICIENT_NAMES,
    CalibrationError,
    OnsetTarget,
    calibrate,
    linear_coefficient_table,
)
from .precompute import galerkin_for, solve_cable
from .report_json import json_number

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
        "all_roots": [slopes_per_degree(sol) | {"mode_coupling": json_number(c)}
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
