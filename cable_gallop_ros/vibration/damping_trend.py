"""Measured damping against the model over wind speed, and onset by extrapolation.

For each analysed window the total damping ratio of every identified mode (with its
standard uncertainty) is set beside the linear model's damping ratio of the same mode
at the window's mean wind speed and direction (:meth:`StayModel.modal_state`: the model
damping at that wind, structural plus aerodynamic), and beside the model's least modal
damping ratio.

Bins. Windows are grouped into reference-speed bins; a bin's damping is the
inverse-variance weighted mean of its windows (sigma = (sum 1/sigma_i^2)^(-1/2)).

Onset. As in flight-flutter testing, where the damping of the critical mode measured at
increasing speeds is extrapolated to zero, a weighted straight line zeta = a + b V is
fitted to the (bin or window) estimates of one mode and the observed onset is the speed
where it reaches zero, V0 = -a/b. Its standard uncertainty comes from the fit's
covariance by the delta method (gradient (-1/b, a/b^2)), the covariance scaled up by
the reduced chi-square when the points scatter more than their stated uncertainties. An
onset is reported only for a falling trend (b < 0) whose slope differs from zero by more
than two standard deviations; otherwise the reason says why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DampingPoint:
    """One window (or bin) of one mode.

    Attributes:
        label: mode; speed: mean reference speed V [m/s]; theta_deg: paper's angle [deg].
        measured, sigma: identified total damping ratio and its standard uncertainty [-].
        model: the model's damping ratio of the mode at that wind [-].
        model_least: the model's least modal damping ratio at that wind [-].
        count: windows merged (1 for a window).
    """

    label: str
    speed: float
    theta_deg: float
    measured: float
    sigma: float
    model: float
    model_least: float
    count: int = 1


def bin_by_speed(points: list[DampingPoint], width: float = 1.0) -> list[DampingPoint]:
    """Inverse-variance weighted means of ``points`` of one mode in speed bins of
    ``width`` [m/s] (bin k holds k*width <= V < (k+1)*width); bins in speed order."""
    groups: dict[int, list[DampingPoint]] = {}
    for p in points:
        if (math.isfinite(p.measured) and math.isfinite(p.sigma) and p.sigma > 0.0
                and math.isfinite(p.speed)):
            groups.setdefault(int(math.floor(p.speed / width)), []).append(p)
    out = []
    for key in sorted(groups):
        g = groups[key]
        w = np.array([1.0 / p.sigma**2 for p in g])
        measured = float(np.sum(w * [p.measured for p in g]) / w.sum())
        out.append(DampingPoint(g[0].label, float(np.mean([p.speed for p in g])),
                                float(np.mean([p.theta_deg for p in g])), measured,
                                float(1.0 / math.sqrt(w.sum())),
                                float(np.mean([p.model for p in g])),
                                float(np.mean([p.model_least for p in g])), len(g)))
    return out


@dataclass(frozen=True)
class OnsetEstimate:
    """Observed onset speed from the damping trend of one mode.

    Attributes:
        label: the mode.
        speed, sigma: V0 [m/s] where the fitted damping reaches zero, and its standard
            uncertainty (nan when not found; see ``reason``).
        intercept, slope: a [-], b [1/(m/s)] of zeta = a + b V; covariance: their 2 x 2
            covariance (scaled by ``reduced_chi2`` when above 1).
        reduced_chi2: chi-square of the fit per degree of freedom.
        points: estimates used.
        reason: why no onset is given, or "".
    """

    label: str
    speed: float
    sigma: float
    intercept: float
    slope: float
    covariance: tuple[tuple[float, float], tuple[float, float]]
    reduced_chi2: float
    points: int
    reason: str = ""


def extrapolate_onset(points: list[DampingPoint], label: str = "") -> OnsetEstimate:
    """Weighted straight-line fit of damping against speed and its zero crossing.

    Args:
        points: estimates of one mode (windows or bins); those without a finite damping,
            uncertainty or speed are left out.
        label: the mode (default: that of the first point).
    """
    usable = [p for p in points
              if math.isfinite(p.measured) and math.isfinite(p.sigma) and p.sigma > 0.0
              and math.isfinite(p.speed)]
    label = label or (points[0].label if points else "")
    nan2 = ((math.nan, math.nan), (math.nan, math.nan))
    if len(usable) < 3 or len({round(p.speed, 6) for p in usable}) < 2:
        return OnsetEstimate(label, math.nan, math.nan, math.nan, math.nan, nan2, math.nan,
                             len(usable), "fewer than three estimates at two speeds")
    v = np.array([p.speed for p in usable])
    z = np.array([p.measured for p in usable])
    w = 1.0 / np.array([p.sigma for p in usable]) ** 2
    design = np.stack([np.ones_like(v), v], axis=1)
    normal = design.T @ (w[:, None] * design)
    covariance = np.linalg.inv(normal)
    a, b = covariance @ (design.T @ (w * z))
    dof = len(v) - 2
    chi2 = float(np.sum(w * (z - a - b * v) ** 2))
    reduced = chi2 / dof if dof > 0 else math.nan
    if dof > 0 and reduced > 1.0:
        covariance = covariance * reduced
    cov = ((float(covariance[0, 0]), float(covariance[0, 1])),
           (float(covariance[1, 0]), float(covariance[1, 1])))
    slope_sigma = math.sqrt(covariance[1, 1])
    if not (b < 0.0 and -b > 2.0 * slope_sigma):
        return OnsetEstimate(label, math.nan, math.nan, float(a), float(b), cov, reduced,
                             len(v), f"no significantly falling trend (slope {b:.3g} +/- "
                             f"{slope_sigma:.2g} per m/s)")
    speed = -a / b
    gradient = np.array([-1.0 / b, a / b**2])
    sigma = float(math.sqrt(gradient @ covariance @ gradient))
    return OnsetEstimate(label, float(speed), sigma, float(a), float(b), cov, reduced, len(v))
