"""Figures of the damper work: the universal curve with the model's points, the damping
demand rose with a damper's damping, the V_cr rose with and without a damper, and a
record's measured structural damping window by window against the demand.

Every function returns a matplotlib Figure built from the numbers it is given (computed
by :mod:`damping_demand` and :mod:`damper_design`); :func:`plots.save` writes PNG and
SVG. Headless: the Agg backend of :mod:`plots`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from .damper_design import CurvePoints  # noqa: E402
from .damping_demand import DemandRose  # noqa: E402
from .mechanics.angles import direction_from_theta  # noqa: E402
from .mechanics.damper import universal_curve  # noqa: E402
from .model_file import PrecomputedModel  # noqa: E402
from .model_summary import symmetric_thetas  # noqa: E402
from .plots import rose_curve  # noqa: E402
from .vibration_analysis import BagIdentification  # noqa: E402

MODE_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


def figure_universal_curve(series: Sequence[tuple[str, Sequence[CurvePoints]]]) -> Figure:
    """zeta_n / (x_d/L) against eta: the exact points of each case's modes and the
    asymptotic curve R eta / (1 + eta^2) of each distinct R.

    Args:
        series: (title of the case, its modes' points) per case, one panel each.
    """
    fig, axes = plt.subplots(1, len(series), figsize=(6.2 * len(series), 4.6), squeeze=False)
    eta = np.logspace(-2, 2, 400)
    for ax, (title, points) in zip(axes[0], series):
        drawn = set()
        for k, p in enumerate(points):
            colour = MODE_COLOURS[k % len(MODE_COLOURS)]
            ax.plot(p.eta, p.ratio, "o", color=colour, markersize=4,
                    label=f"{p.label}, exact (R = {p.factor:.3f})")
            key = round(p.factor, 3)
            if key not in drawn:
                drawn.add(key)
                ax.plot(eta, universal_curve(eta, p.factor), color="black" if key == 1.0
                        else colour, linewidth=1, linestyle="-" if key == 1.0 else "--",
                        label=f"R η/(1+η²), R = {p.factor:.3f}")
        ax.set_xscale("log")
        ax.set(xlabel="η = c ω_n x_d / T  (κ of Krenk 2000 for a taut string)",
               ylabel="ζ_n / (x_d / L)", title=title)
        ax.axvline(1.0, color="gray", linewidth=0.5)
        ax.grid(True, which="both", linewidth=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Damping by a viscous damper close to an anchorage: exact solutions "
                 "against the universal curve")
    return fig


def _compass_series(model: PrecomputedModel, theta_reduced: np.ndarray, values: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """A quantity over the reduced angle as a closed curve over compass directions (wind
    from) [rad], through the four images of each reduced angle."""
    pairs = []
    for t, v in zip(theta_reduced, values):
        for image in symmetric_thetas(float(t)):
            pairs.append((float(direction_from_theta(image, model.chord_bearing)), v))
    pairs.sort()
    directions = np.array([p[0] for p in pairs])
    data = np.array([p[1] for p in pairs])
    return np.append(directions, directions[0] + 2 * math.pi), np.append(data, data[0])


def figure_demand_rose(model: PrecomputedModel, rose: DemandRose,
                       damping: dict[str, float] | None = None,
                       damping_label: str = "installed") -> Figure:
    """The structural damping ratio each mode needs for V_cr >= V_design, by compass
    direction (wind from), with ``damping`` (each mode's damping, e.g. with the installed
    or designed damper) as circles of the same colour."""
    fig = plt.figure(figsize=(7.5, 7.5))
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)
    theta = np.array([d.theta for d in rose.directions])
    labels = list(model.galerkin.labels)
    top = 0.0
    for k, label in enumerate(labels):
        values = np.array([100.0 * d.required.get(label, np.nan) if d.assessed else np.nan
                           for d in rose.directions])
        directions, data = _compass_series(model, theta, values)
        colour = MODE_COLOURS[k % len(MODE_COLOURS)]
        ax.plot(directions, data, color=colour, linewidth=1.4, label=f"{label}: demand")
        top = max(top, float(np.nanmax(data)) if np.any(np.isfinite(data)) else 0.0)
        if damping and label in damping:
            ring = np.linspace(0.0, 2 * math.pi, 361)
            ax.plot(ring, np.full_like(ring, 100.0 * damping[label]), color=colour,
                    linestyle="--", linewidth=1,
                    label=f"{label}: {damping_label} {100 * damping[label]:.3f} %")
            top = max(top, 100.0 * damping[label])
    bearing = model.chord_bearing
    ax.annotate("", xy=(bearing, 0.9 * top), xytext=(bearing + math.pi, 0.9 * top),
                arrowprops={"arrowstyle": "->", "color": "black", "linewidth": 1.2})
    ax.set_ylim(0.0, 1.1 * top if top > 0 else 1.0)
    ax.set_title(f"Structural damping ratio [%] needed for V_cr ≥ {rose.design_speed:g} m/s "
                 f"by direction (wind from), {model.cable_name}")
    ax.legend(loc="lower left", bbox_to_anchor=(-0.15, -0.2), fontsize=8, ncol=2)
    return fig


def figure_rose_with_damper(without: PrecomputedModel, with_damper: PrecomputedModel,
                            design_speed: float, title: str) -> Figure:
    """V_cr by compass direction (wind from) without and with the damper (the models'
    direction tables through the margin lookup), with the design speed's circle."""
    fig = plt.figure(figsize=(7.5, 7.5))
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)
    top = 1.3 * design_speed
    for model, colour, name in ((without, "tab:red", "without the damper"),
                                (with_damper, "tab:blue", "with the damper")):
        directions, critical, _, _ = rose_curve(model)
        least = float(np.nanmin(critical)) if np.any(np.isfinite(critical)) else math.inf
        ax.plot(directions, np.minimum(critical, top), color=colour, linewidth=1.5,
                label=f"V_cr {name} (least {least:.2f} m/s)")
    ring = np.linspace(0.0, 2 * math.pi, 361)
    ax.plot(ring, np.full_like(ring, design_speed), color="black", linestyle="--",
            linewidth=1, label=f"V_design = {design_speed:g} m/s")
    bearing = without.chord_bearing
    ax.annotate("", xy=(bearing, 0.9 * top), xytext=(bearing + math.pi, 0.9 * top),
                arrowprops={"arrowstyle": "->", "color": "black", "linewidth": 1.2})
    ax.set_ylim(0.0, top)
    ax.set_title(title + "\nradius V [m/s], cut at 1.3 V_design")
    ax.legend(loc="lower left", bbox_to_anchor=(-0.15, -0.16), fontsize=8)
    return fig


def figure_reserve_timeline(result: BagIdentification, design_speed: float) -> Figure:
    """Per mode, over the record (window middles, hours from the first window's start):
    the measured structural damping of each window with its 1.96 sigma bar against the
    window's damping demand for V_design ``design_speed`` [m/s] at its mean direction;
    a window whose reserve is WARN is marked. Windows without a demand are left out."""
    labels = result.stay.labels
    fig, axes = plt.subplots(len(labels), 1, figsize=(11, 2.4 * len(labels)), sharex=True,
                             squeeze=False)
    fig.suptitle(f"Measured structural damping of {result.stay.config.name} against the "
                 f"demand for V_design = {design_speed:g} m/s")
    windows = [r for r in result.results if r.demand is not None and r.reserve is not None]
    t0 = result.results[0].window.start_ns if result.results else 0
    hours = np.array([(r.window.start_ns + r.window.end_ns) / 2 - t0 for r in windows]) / 3.6e12
    for ax, label, colour in zip(axes[:, 0], labels, MODE_COLOURS):
        modes = [r.reserve["by_mode"][label] for r in windows]
        measured = np.array([m["structural"] is not None for m in modes], dtype=bool)
        structural = np.array([m["structural"] if m["structural"] is not None else math.nan
                               for m in modes])
        sigma = np.array([m["sigma"] if m["sigma"] is not None else math.nan for m in modes])
        demand = np.array([r.demand[label] for r in windows])
        short = np.array([m["upper"] is not None and m["upper"] < 0.0 for m in modes],
                         dtype=bool)
        ax.errorbar(hours[measured], 100 * structural[measured],
                    yerr=196 * sigma[measured], fmt="o", color=colour, capsize=2,
                    label="measured structural (1.96 σ)")
        ax.step(hours, 100 * demand, where="mid", color="black", label="demand")
        if np.any(short):
            ax.plot(hours[short], 100 * structural[short], "x", color="tab:red",
                    markersize=9, label="reserve WARN")
        ax.axhline(0.0, color="grey", linewidth=0.5)
        ax.set_ylabel(f"{label}: ζ [%]")
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    axes[-1, 0].set_xlabel("window middle [h from the first window's start]")
    fig.tight_layout()
    return fig
