"""Tension from measured frequencies: the vibration method on the project's own model.

The unknown is the unstretched cable length l between the anchorages (the chord, the
mass, EA and the supports are as designed). Through the inextensible catenary
(:func:`mechanics.catenary.solve_static`) l sets the horizontal tension H and the whole
static state; through the collocation modes (:func:`mechanics.modes.solve_modes`) it sets
the out-of-plane frequencies f_wk = omega_wk(l) sqrt(EA/m) / (2 pi l). The estimate is
the l that minimises sum_k ((f_wk(l) - f_k) / sigma_k)^2 over the identified
out-of-plane modes (w1, w2 when both are there); its standard uncertainty is the
linearised one, sigma_l = (sum_k (df_wk/dl / sigma_k)^2)^(-1/2), carried to the
tensions by their derivatives in l.

Out-of-plane modes are used because they depend on the tension distribution alone
(-(tau w')' = omega^2 w); the in-plane ones also depend on the sag's elastic stretching
(the Irvine effect) and so on EA, which the method would then have to know as well.

Which tension. ``tension`` is the mean static tension along the cable,
T_mean = (1/l) integral_0^l T(s) ds with T = H / cos(theta(s)) [N], the quantity a
taut-string reading of the frequencies approximates; H (horizontal component, constant
along the span) and the anchorage tensions T(0) (lower) and T(l) (upper) are given too.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass

import numpy as np

# scipy.optimize and scipy.stats are imported where used (see identify's imports)
from ..config import CableConfig
from ..errors import InputError
from ..mechanics.catenary import StaticConfiguration, solve_static
from ..mechanics.directions import stability_problem_at
from ..mechanics.modes import solve_modes
from ..precompute import galerkin_for, solve_cable


def with_cable_length(config: CableConfig, cable_length: float) -> CableConfig:
    """``config`` with another unstretched cable length [m] (source mapping updated)."""
    cable = dataclasses.replace(config.cable, cable_length=float(cable_length))
    source = copy.deepcopy(config.source)
    source.setdefault("geometry", {})["cable_length"] = float(cable_length)
    return dataclasses.replace(config, cable=cable, source=source)


def mean_tension(static: StaticConfiguration) -> float:
    """T_mean = (1/l) integral_0^l H / cos(theta(s)) ds [N] (closed form)."""
    a = static.catenary_parameter
    c = static.shape_constant
    length = static.cable.cable_length
    u1, u2 = math.asinh(c), math.asinh(length / a + c)
    # integral sqrt(1 + (s/a + c)^2) ds = a/2 [x sqrt(1 + x^2) + asinh(x)]
    def g(x: float) -> float:
        return 0.5 * (x * math.sqrt(1.0 + x * x) + math.asinh(x))
    return static.horizontal_tension * a * (g(math.sinh(u2)) - g(math.sinh(u1))) / length


def tensions(static: StaticConfiguration) -> dict[str, float]:
    """H, mean, lower- and upper-anchorage static tension [N]."""
    length = static.cable.cable_length
    return {
        "H": float(static.horizontal_tension),
        "mean": mean_tension(static),
        "lower": float(static.tension(0.0)),
        "upper": float(static.tension(length)),
    }


def length_for_tension(config: CableConfig, tension: float, which: str = "mean") -> float:
    """Unstretched length [m] whose catenary has the static tension ``tension`` [N].

    Args:
        config: the stay (chord, mass; its length only brackets the search).
        tension: the target [N].
        which: "mean" (mean tension along the cable) or "H" (horizontal tension).

    Raises:
        InputError: if no length longer than the chord gives that tension.
    """
    if which not in ("mean", "H"):
        raise InputError("which must be 'mean' or 'H'")
    chord = config.cable.chord_length

    def residual(length: float) -> float:
        static = solve_static(dataclasses.replace(config.cable, cable_length=length))
        return math.log(tensions(static)[which] / tension)

    low, high = chord * (1.0 + 1e-7), config.cable.cable_length
    while residual(high) > 0.0:
        high = chord + 2.0 * (high - chord)
        if high > 10.0 * chord:
            raise InputError(f"no cable length gives a {which} tension of {tension:g} N")
    if residual(low) < 0.0:
        raise InputError(f"{tension:g} N is beyond the taut limit of this chord")
    from scipy.optimize import brentq

    return float(brentq(residual, low, high, xtol=1e-9, rtol=1e-14))


def out_of_plane_frequencies(config: CableConfig, cable_length: float, count: int) -> np.ndarray:
    """f_w1 .. f_w<count> [Hz] of ``config`` with unstretched length ``cable_length`` [m]."""
    cfg = with_cable_length(config, cable_length)
    static = solve_static(cfg.cable)
    _, out_of_plane = solve_modes(static, 1, count, cfg.settings.collocation_order)
    return out_of_plane.frequencies * cfg.cable.reference_frequency / (2.0 * math.pi)


@dataclass(frozen=True)
class TensionEstimate:
    """Tension of a stay from its out-of-plane frequencies.

    Attributes:
        cable_length, cable_length_sigma: unstretched length of the fitted state and its
            standard uncertainty [m].
        tension, tension_sigma: mean static tension along the cable [N] (see module doc).
        horizontal_tension, horizontal_tension_sigma: H [N].
        lower_tension, upper_tension: static tension at the anchorages [N].
        design_tension: mean static tension of the design state [N].
        tension_change: tension / design_tension - 1 [-]; tension_change_sigma its
            standard uncertainty.
        modes: the labels used; measured and fitted frequencies [Hz] per label.
        chi2: sum of squared normalised residuals (0 with one mode).
    """

    cable_length: float
    cable_length_sigma: float
    tension: float
    tension_sigma: float
    horizontal_tension: float
    horizontal_tension_sigma: float
    lower_tension: float
    upper_tension: float
    design_tension: float
    tension_change: float
    tension_change_sigma: float
    modes: tuple[str, ...]
    measured: dict[str, float]
    fitted: dict[str, float]
    chi2: float


def estimate_tension(config: CableConfig, frequencies: dict[str, float],
                     sigmas: dict[str, float]) -> TensionEstimate:
    """Fit the unstretched length to identified out-of-plane frequencies.

    Args:
        config: the stay as designed (chord, m, EA, collocation order).
        frequencies: {label: f [Hz]}; the labels w1, w2, ... are used, others ignored.
        sigmas: {label: standard uncertainty [Hz]} of the same labels (> 0).

    Raises:
        InputError: if no out-of-plane frequency with a positive uncertainty is given.
    """
    labels = sorted((k for k in frequencies
                     if k.startswith("w") and math.isfinite(frequencies[k])
                     and math.isfinite(sigmas.get(k, math.nan)) and sigmas[k] > 0.0),
                    key=lambda k: int(k[1:]))
    if not labels:
        raise InputError("no identified out-of-plane frequency (w1, w2, ...) with an "
                         "uncertainty: the tension cannot be estimated")
    count = max(int(k[1:]) for k in labels)
    index = [int(k[1:]) - 1 for k in labels]
    f_meas = np.array([frequencies[k] for k in labels])
    sig = np.array([sigmas[k] for k in labels])
    design = config.cable.cable_length
    chord = config.cable.chord_length

    def model(length: float) -> np.ndarray:
        return out_of_plane_frequencies(config, length, count)[index]

    def cost(length: float) -> float:
        return float(np.sum(((model(length) - f_meas) / sig) ** 2))

    slack = design - chord
    low, high = chord + 0.2 * slack, chord + 3.0 * slack
    from scipy.optimize import minimize_scalar

    fit = minimize_scalar(cost, bounds=(low, high), method="bounded",
                          options={"xatol": 1e-6 * slack})
    length = float(fit.x)
    step = 1e-4 * slack
    slope = (model(length + step) - model(length - step)) / (2.0 * step)
    length_sigma = float(1.0 / math.sqrt(np.sum((slope / sig) ** 2)))

    def tension_at(value: float) -> dict[str, float]:
        return tensions(solve_static(dataclasses.replace(config.cable, cable_length=value)))

    now = tension_at(length)
    up, down = tension_at(length + step), tension_at(length - step)
    d_mean = (up["mean"] - down["mean"]) / (2.0 * step)
    d_h = (up["H"] - down["H"]) / (2.0 * step)
    design_tension = tension_at(design)["mean"]
    return TensionEstimate(
        cable_length=length, cable_length_sigma=length_sigma,
        tension=now["mean"], tension_sigma=abs(d_mean) * length_sigma,
        horizontal_tension=now["H"], horizontal_tension_sigma=abs(d_h) * length_sigma,
        lower_tension=now["lower"], upper_tension=now["upper"],
        design_tension=design_tension, tension_change=now["mean"] / design_tension - 1.0,
        tension_change_sigma=abs(d_mean) * length_sigma / design_tension,
        modes=tuple(labels), measured=dict(zip(labels, f_meas.tolist())),
        fitted=dict(zip(labels, model(length).tolist())), chi2=cost(length),
    )


def inconsistency(estimate: TensionEstimate, probability: float = 0.999) -> str:
    """Why the fitted state does not explain the frequencies, or "": with two or more
    out-of-plane modes the chi-square of the fit is tested at ``probability`` (1e-3 of
    false alarms). A failed test means the peaks are not those of the cable alone, e.g.
    near a galloping onset, where the aerodynamic coupling of the resonant pair puts
    the lightly damped in-plane mode into the out-of-plane signal."""
    dof = len(estimate.modes) - 1
    if dof < 1:
        return ""
    from scipy.stats import chi2 as chi2_distribution  # here: see identify's imports

    limit = float(chi2_distribution.ppf(probability, dof))
    if estimate.chi2 <= limit:
        return ""
    return (f"the out-of-plane frequencies {', '.join(estimate.modes)} fit no single tension "
            f"(chi2 {estimate.chi2:.3g} > {limit:.3g} for {dof} degree(s) of freedom)")


@dataclass(frozen=True)
class CriticalSpeedShift:
    """V_cr at the design direction of the stay as designed and as measured [m/s].

    Attributes:
        theta_deg: the config's design theta [deg]; modes: the model's modes.
        design, measured: V_cr [m/s] (inf: no onset below the search limit; nan: not
            assessed); change: measured - design [m/s].
    """

    theta_deg: float
    modes: tuple[str, ...]
    design: float
    measured: float
    change: float


def critical_speed(config: CableConfig, modes: list[str] | None = None) -> float:
    """V_cr [m/s] of ``config`` at its design direction on ``modes`` (default: the
    config's), as ``precompute`` computes the design point: the same static state,
    modes, Galerkin model and :func:`mechanics.directions.stability_problem_at` with the
    cable's coefficient sets; inf: no onset below the search limit; nan: not assessed."""
    labels = list(modes or config.settings.modes)
    _, in_plane, out_of_plane = solve_cable(config, labels)
    here = stability_problem_at(galerkin_for(config, in_plane, out_of_plane, labels),
                                config.aero_sets, config.cable.chord_inclination,
                                config.speed_factor,
                                math.radians(config.settings.design_theta_deg),
                                diameter=config.cable.diameter,
                                kinematic_viscosity=config.kinematic_viscosity)
    if not here.assessed:
        return math.nan
    return here.checked_onsets(config.settings.max_speed).critical_speed


def critical_speed_shift(design: CableConfig, measured: CableConfig,
                         modes: list[str] | None = None) -> CriticalSpeedShift:
    """How V_cr at the design direction moves from the design to the measured stay."""
    labels = tuple(modes or design.settings.modes)
    v_design = critical_speed(design, list(labels))
    v_measured = critical_speed(measured, list(labels))
    return CriticalSpeedShift(design.settings.design_theta_deg, labels, v_design, v_measured,
                              v_measured - v_design)
