"""Figures: the paper's Fig. 2 and Fig. 3 for a model, the stability rose, the replay report,
and the cable health from vibration (damping against the model, frequencies and tension
over time).

Every function returns a matplotlib Figure built from the model's own numbers
(the tests read the plotted data back and compare them with the model);
:func:`save` writes PNG and SVG. Headless: the Agg backend, no display needed.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from scipy.interpolate import BarycentricInterpolator  # noqa: E402

from .archive import compare  # noqa: E402
from .margin import MarginEvaluator  # noqa: E402
from .mechanics.angles import direction_from_theta  # noqa: E402
from .model_file import PrecomputedModel  # noqa: E402
from .monitor import Level  # noqa: E402
from .precompute import require, stability_at  # noqa: E402
from .vibration_analysis import BagIdentification, model_damping_curves, report_table

LEVEL_COLOURS = {"OK": "tab:green", "WARN": "tab:orange", "ERROR": "tab:red",
                 "STALE": "tab:gray", "NOT_ASSESSED": "tab:purple"}


def save(figure: Figure, folder: str | Path, stem: str) -> list[Path]:
    """Write ``figure`` as STEM.png and STEM.svg into ``folder``; returns the paths."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for suffix in ("png", "svg"):
        path = folder / f"{stem}.{suffix}"
        figure.savefig(path, dpi=120, bbox_inches="tight")
        paths.append(path)
    plt.close(figure)
    return paths


def _mode_curve(model: PrecomputedModel, label: str, samples: int = 201):
    nodes = np.asarray(model.modes["nodes"])
    shape = np.asarray(model.modes[label]["shape"])
    s = np.linspace(0.0, 1.0, samples)
    return s, BarycentricInterpolator(nodes, shape)(s)


def figure_static(model: PrecomputedModel) -> Figure:
    """Paper Fig. 2: (a) static shape and chord, (b) tau(s) and kappa(s), (c) modes."""
    profile = model.static_profile
    fig, (ax_a, ax_b, ax_c) = plt.subplots(1, 3, figsize=(15, 4.2))
    fig.suptitle(f"Static configuration and linear modes of {model.cable_name} "
                 f"(model {model.model_id})")
    x, y = np.asarray(profile["x"]), np.asarray(profile["y"])
    ax_a.plot(x, y, color="tab:blue", label="static shape")
    ax_a.plot([x[0], x[-1]], [y[0], y[-1]], color="tab:orange", label="chord")
    ax_a.set(xlabel="x [m]", ylabel="y [m]", title="(a) static configuration")
    ax_a.set_aspect("equal")
    ax_a.legend()
    s = np.asarray(profile["s"])
    ax_b.plot(s, profile["tau"], color="tab:blue", label="τ = T/EA")
    ax_b.set(xlabel="s / l [-]", ylabel="τ [-]", title="(b) pre-stress and curvature")
    ax_k = ax_b.twinx()
    ax_k.plot(s, profile["kappa"], color="tab:pink", label="κ = κ̄ l")
    ax_k.set_ylabel("κ [-]")
    lines = ax_b.get_lines() + ax_k.get_lines()
    ax_b.legend(lines, [line.get_label() for line in lines], loc="upper center")
    colours = {"v1": "tab:green", "v2": "tab:blue", "w1": "tab:orange", "w2": "tab:olive"}
    for label in ("v1", "v2", "w1", "w2"):
        if label in model.modes:
            sm, psi = _mode_curve(model, label)
            omega = model.modes[label]["frequency"]
            ax_c.plot(sm, psi, color=colours[label], label=f"ψ_{label} (ω = {omega:.4f})",
                      linestyle="-" if label[0] == "v" else "--")
    ax_c.set(xlabel="s / l [-]", ylabel="ψ [-] (∫ψ² ds = 1)", title="(c) linear modes")
    ax_c.legend()
    fig.tight_layout()
    return fig


def critical_curves(model: PrecomputedModel, theta: float, labels: list[str],
                    speeds: np.ndarray):
    """(real parts per speed sorted descending, critical point or None) for a mode set.

    Raises:
        NotAssessedError: the direction is outside the aerodynamic data.
    """
    problem = require(stability_at(model, theta, labels))
    values = problem.eigenvalues(speeds)
    upper = np.where(values.imag >= 0.0, values.real, np.nan)
    real = -np.sort(-np.nan_to_num(upper, nan=-np.inf), axis=1)[:, : len(labels)]
    return real, problem.critical_point(model.table.max_speed)


def figure_eigen(model: PrecomputedModel, theta: float,
                 speeds: np.ndarray | None = None) -> Figure:
    """Paper Fig. 3 at wind angle ``theta`` [rad]: (a) single-mode real parts with the
    critical points, (b) the resonant pair (v1, w2), (c) its critical mode."""
    speeds = np.linspace(10.0, 20.0, 201) if speeds is None else np.asarray(speeds)
    critical_curves(model, theta, ["v1"], speeds[:1])  # refuses an unassessed wind first
    fig, (ax_a, ax_b, ax_c) = plt.subplots(1, 3, figsize=(15, 4.2))
    direction = math.degrees(float(direction_from_theta(theta, model.chord_bearing)))
    here = stability_at(model, theta)
    deciding = ", ".join(
        f"{x.coefficients.name} {x.low:.4g}-{x.high:.4g} m/s"
        for x in here.segments if x.low < speeds[-1] and x.high > speeds[0]) or "none"
    fig.suptitle(f"Eigenvalues against wind speed, {model.cable_name}, θ = "
                 f"{math.degrees(theta):.2f}° (wind from {direction:.1f}°), coefficients "
                 f"{deciding}")
    markers = {"v": "o", "w": "s"}
    for label in [x for x in ("v1", "v2", "w1", "w2") if x in model.galerkin.labels]:
        real, point = critical_curves(model, theta, [label], speeds)
        colour = "tab:blue" if label[0] == "v" else "tab:orange"
        ax_a.plot(speeds, real[:, 0], color=colour,
                  linestyle="-" if label.endswith("1") else ":", label=f"ψ_{label}")
        if point is not None and speeds[0] <= point.speed <= speeds[-1]:
            ax_a.plot([point.speed], [0.0], marker=markers[label[0]], color="black",
                      linestyle="none", label=f"V_cr ψ_{label} = {point.speed:.2f} m/s")
    ax_a.axhline(0.0, color="gray", linewidth=0.8)
    ax_a.set(xlabel="reference wind speed V [m/s]", ylabel="Re λ [-] (time unit 1/ω0)",
             title="(a) single-mode models")
    ax_a.legend(fontsize=8)
    pair = ["v1", "w2"]
    real, point = critical_curves(model, theta, pair, speeds)
    ax_b.plot(speeds, real[:, 0], color="tab:green", label="critical eigenvalue")
    ax_b.plot(speeds, real[:, 1], color="tab:blue", label="other eigenvalue")
    if point is not None:
        ax_b.plot([point.speed], [0.0], marker="o", color="black", linestyle="none",
                  label=f"V_cr = {point.speed:.2f} m/s")
    ax_b.axhline(0.0, color="gray", linewidth=0.8)
    ax_b.set(xlabel="reference wind speed V [m/s]", ylabel="Re λ [-]",
             title="(b) two-mode model (ψ_v1, ψ_w2)")
    ax_b.legend(fontsize=8)
    if point is not None:
        nodes = np.asarray(model.modes["nodes"])
        s = np.linspace(0.0, 1.0, 201)
        v = np.zeros(len(s), complex)
        w = np.zeros(len(s), complex)
        for label, q in zip(point.labels, point.modal_vector):
            curve = BarycentricInterpolator(nodes, np.asarray(model.modes[label]["shape"]))(s)
            if label[0] == "v":
                v += q * curve
            else:
                w += q * curve
        ax_c.plot(s, v.real, color="tab:orange", label="v, real")
        ax_c.plot(s, v.imag, color="tab:orange", linestyle="--", label="v, imaginary")
        ax_c.plot(s, w.real, color="tab:blue", label="w, real")
        ax_c.plot(s, w.imag, color="tab:blue", linestyle="--", label="w, imaginary")
        ax_c.legend(fontsize=8)
    ax_c.set(xlabel="s / l [-]", ylabel="mode component [-]",
             title="(c) critical mode of (ψ_v1, ψ_w2)")
    fig.tight_layout()
    return fig


ROSE_STEP_DEG = 0.05  # sampling of the rose curve [deg]: finer than any table segment
SET_COLOURS = ("tab:red", "tab:blue", "tab:green", "tab:brown", "tab:pink")


def rose_curve(model: PrecomputedModel, step_deg: float = ROSE_STEP_DEG):
    """(directions from [rad], V_cr [m/s], set index deciding at V_cr, window top V_top
    [m/s]) sampled round the circle, read through the margin lookup (what the monitor
    uses), sorted by direction; V_top nan where not assessed or without a window."""
    evaluator = MarginEvaluator(model)
    theta = np.radians(np.arange(0.0, 360.0, step_deg))
    critical = np.array([evaluator.critical_speed_at(float(t)) for t in theta])
    at_onset = evaluator.evaluate_batch(theta, np.where(np.isfinite(critical), critical, 0.0))
    top = np.where(np.isfinite(critical), at_onset["window_top"], np.nan)
    directions = np.asarray(direction_from_theta(theta, model.chord_bearing))
    order = np.argsort(directions)
    return directions[order], critical[order], at_onset["set_index"][order], top[order]


def figure_rose(model: PrecomputedModel, wind=None, v_max: float | None = None) -> Figure:
    """V_cr against compass direction (wind from), coloured by the coefficient set that
    decides each sector, the chord drawn, unassessed sectors shaded.

    Args:
        model: the model.
        wind: optional (direction_from [deg], reference speed V [m/s], level names)
            arrays to overlay, coloured by level.
        v_max: radial limit [m/s] (default: from the data).
    """
    directions, critical, sets, window_top = rose_curve(model)
    finite = critical[np.isfinite(critical)]
    closed = window_top[np.isfinite(window_top)]
    top = v_max or (float(np.nanmax(np.concatenate([finite, closed]))) * 1.15
                    if len(finite) else 30.0)
    if v_max is None and wind is not None and len(wind[1]):
        top = max(top, 1.05 * float(np.nanmax(np.asarray(wind[1], dtype=float))))
    fig = plt.figure(figsize=(7, 7))
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)
    windowed = np.isfinite(critical)
    if windowed.any():  # the unstable speeds: from V_cr to the window's top
        band_top = np.where(np.isnan(window_top), top, np.minimum(window_top, top))
        ax.fill_between(directions, np.where(windowed, critical, np.nan),
                        np.where(windowed, band_top, np.nan), color="tab:red", alpha=0.12,
                        linewidth=0, label="unstable window (V_cr to its top)")
    for index, name in enumerate(model.set_names):
        shown = np.where((sets == index) & np.isfinite(critical), critical, np.nan)
        if np.any(np.isfinite(shown)):
            ax.plot(directions, shown, color=SET_COLOURS[index % len(SET_COLOURS)],
                    linewidth=1.5, label=f"V_cr [m/s], set {name} deciding at the onset")
    # Shade each run of unassessed directions as one wedge (few patches, small SVG).
    step = math.radians(ROSE_STEP_DEG)
    unassessed = np.isnan(critical)
    flags = np.concatenate([[False], unassessed, [False]])
    starts = np.flatnonzero(flags[1:-1] & ~flags[:-2])
    ends = np.flatnonzero(flags[1:-1] & ~flags[2:])
    for a, b in zip(starts, ends):
        width = (b - a + 1) * step
        ax.bar(directions[a] - step / 2 + width / 2, top, width=width, color="lightgray",
               alpha=0.5, linewidth=0)
    bearing = model.chord_bearing
    ax.plot([bearing + math.pi, bearing], [top, top], color="black", linewidth=0)
    ax.annotate("", xy=(bearing, 0.9 * top), xytext=(bearing + math.pi, 0.9 * top),
                arrowprops={"arrowstyle": "->", "color": "black", "linewidth": 1.5})
    ax.plot([], [], color="black", label="chord in plan, lower → upper anchorage")
    if wind is not None:
        wd, wv, levels = (np.asarray(x) for x in wind)
        for level, colour in LEVEL_COLOURS.items():
            mask = levels == level
            if np.any(mask):
                ax.scatter(np.radians(wd[mask]), wv[mask], s=4, color=colour,
                           label=f"wind samples: {level}")
    handles, labels = ax.get_legend_handles_labels()
    if unassessed.any():
        handles.append(Patch(color="lightgray", alpha=0.5))
        labels.append("not assessed (outside every coefficient set)")
    ax.set_ylim(0.0, top)
    ax.set_title(f"Critical wind speed by direction (wind from), {model.cable_name}\n"
                 f"coefficients {', '.join(model.set_names)}; radius V [m/s]")
    ax.legend(handles, labels, loc="lower left", bbox_to_anchor=(-0.15, -0.18), fontsize=8)
    return fig


COMPARE_STYLES = ("-", "--", ":", "-.")


def figure_rose_comparison(models: list[PrecomputedModel]) -> Figure:
    """V_cr against compass direction (wind from) of several models of one stay, e.g.
    built under different wind models (``precompute --wind-model``), one line each,
    labelled by the model's wind model; unassessed directions are gaps."""
    fig = plt.figure(figsize=(7, 7))
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)
    top = 0.0
    for k, model in enumerate(models):
        directions, critical, _, _ = rose_curve(model)
        finite = critical[np.isfinite(critical)]
        top = max(top, float(finite.max()) if len(finite) else 0.0)
        wind = model.wind_model
        label = wind.label + (f" (k_v {model.speed_factor:.3f})" if not wind.along_span
                              else "")
        least = f", least {finite.min():.2f} m/s" if len(finite) else ", no onset"
        ax.plot(directions, np.where(np.isfinite(critical), critical, np.nan),
                linestyle=COMPARE_STYLES[k % len(COMPARE_STYLES)],
                color=SET_COLOURS[k % len(SET_COLOURS)], linewidth=1.5,
                label=f"{model.cable_name}: {label}{least}")
    top = 1.15 * top if top > 0.0 else 30.0
    bearing = models[0].chord_bearing
    ax.annotate("", xy=(bearing, 0.9 * top), xytext=(bearing + math.pi, 0.9 * top),
                arrowprops={"arrowstyle": "->", "color": "black", "linewidth": 1.5})
    ax.plot([], [], color="black", label="chord in plan, lower → upper anchorage")
    ax.set_ylim(0.0, top)
    ax.set_title("Critical wind speed by direction (wind from) under each wind model\n"
                 "radius: reference speed V [m/s]")
    ax.legend(loc="lower left", bbox_to_anchor=(-0.15, -0.2), fontsize=8)
    return fig


def figure_timeline(rows: dict[str, np.ndarray], stay: str, changes: list[dict],
                    start: float | None = None) -> Figure:
    """Replay timeline of one stay: wind, V_cr, utilisation, levels shaded, first ERROR.

    Args:
        rows: replay CSV columns of this stay.
        stay: its name; changes: the replay's level changes.
        start: bag start time [s] (default: the first row's time).
    """
    start = rows["time_s"][0] if start is None else start
    t = rows["time_s"] - start
    fig, (ax_v, ax_d, ax_u) = plt.subplots(3, 1, figsize=(12, 8), sharex=True)
    fig.suptitle(f"Replay timeline of {stay}")
    ax_v.plot(t, rows["reference_speed"], color="tab:blue", label="mean wind speed V [m/s]")
    ax_v.plot(t, rows["critical_speed"], color="tab:red", label="V_cr at the mean direction")
    ax_v.set_ylabel("speed [m/s]")
    ax_v.legend(fontsize=8)
    ax_d.plot(t, rows["direction_deg"], color="tab:green", label="mean direction (from)")
    ax_d.set_ylabel("direction [deg]")
    ax_d.legend(fontsize=8)
    ax_u.plot(t, rows["peak_utilization"], color="tab:purple",
              label="V/V_cr (least over the spread)")
    ax_u.plot(t, rows["utilization"], color="tab:gray", linewidth=0.8,
              label="V/V_cr at the mean direction")
    ax_u.axhline(1.0, color="tab:red", linewidth=0.8)
    ax_u.set(ylabel="utilisation [-]", xlabel="time since the start of the bag [s]")
    levels = rows["level"]
    edges = np.flatnonzero(levels[1:] != levels[:-1]) + 1
    bounds = np.concatenate([[0], edges, [len(levels)]])
    for a, b in zip(bounds[:-1], bounds[1:]):
        colour = LEVEL_COLOURS.get(str(levels[a]), "white")
        for ax in (ax_v, ax_d, ax_u):  # each band runs to the next change
            ax.axvspan(t[a], t[min(b, len(t) - 1)], color=colour, alpha=0.12, linewidth=0)
    first_error = next((c["time"] for c in changes
                        if c["name"] == stay and c["to"] == "ERROR"), None)
    if first_error is not None:
        for ax in (ax_v, ax_d, ax_u):
            ax.axvline(first_error - start, color="tab:red", linestyle="--")
        ax_u.annotate("first ERROR", (first_error - start, 1.0), color="tab:red")
    ax_u.legend(fontsize=8)
    fig.tight_layout()
    return fig


def figure_data_uri(figure: Figure) -> str:
    """PNG of ``figure`` as a data: URI (for self-contained HTML)."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=100, bbox_inches="tight")
    plt.close(figure)
    return "data:image/png;base64," + base64.b64encode(buffer.getvalue()).decode("ascii")


def report_html(title: str, summary: dict, figures: list[tuple[str, Figure]],
                provenance: dict,
                sections: list[tuple[str, dict, list[tuple[str, Figure]]]] = (),
                extra_html: str = "") -> str:
    """A self-contained HTML page: summary table, embedded figures, further sections
    (heading, table, figures), ``extra_html`` (an archive's section), provenance."""
    def cell(value) -> str:
        if value is None or (isinstance(value, float) and math.isnan(value)):
            return "n/a"
        return html.escape(f"{value:.3f}" if isinstance(value, float) else str(value))

    def table(rows: dict) -> None:
        parts.append("<table>")
        for key, value in rows.items():
            parts.append(f"<tr><th>{html.escape(str(key))}</th><td>{cell(value)}</td></tr>")
        parts.append("</table>")

    def images(items: list[tuple[str, Figure]], level: str) -> None:
        for caption, figure in items:
            parts.append(f"<{level}>{html.escape(caption)}</{level}><img alt="
                         f"'{html.escape(caption)}' src='{figure_data_uri(figure)}'>")

    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
             "</title><style>body{font-family:sans-serif;margin:2em}table{border-collapse:"
             "collapse}td,th{border:1px solid #ccc;padding:4px 8px}</style></head><body>",
             f"<h1>{html.escape(title)}</h1><h2>Summary</h2>"]
    table(summary)
    images(figures, "h2")
    for heading, rows, items in sections:
        parts.append(f"<h2>{html.escape(heading)}</h2>")
        table(rows)
        images(items, "h3")
    parts.append(extra_html)
    parts.append("<h2>Provenance</h2><table>")
    for key, value in provenance.items():
        parts.append(f"<tr><th>{html.escape(str(key))}</th><td><pre>{html.escape(str(value))}"
                     "</pre></td></tr>")
    parts.append("</table></body></html>")
    return "".join(parts)


def rose_wind_from_csv(rows: dict[str, np.ndarray], stay: str):
    """(direction_from, V, level) arrays of one stay from replay rows, for figure_rose."""
    mask = rows["stay"] == stay
    return rows["direction_deg"][mask], rows["reference_speed"][mask], rows["level"][mask]


def replay_report_html(model: PrecomputedModel, summary, rows: dict[str, np.ndarray],
                       stay: str, archive=None,
                       vibration: BagIdentification | None = None,
                       vibration_figures: list[tuple[str, Figure]] = ()) -> str:
    """The self-contained HTML replay report of one stay: summary table, timeline, rose,
    the cable health from vibration when the bag has an accelerometer, provenance.

    Args:
        model: the stay's model.
        summary: the replay's :class:`replay.results.ReplaySummary`.
        rows: the replay CSV's columns (all stays).
        stay: the stay reported on.
        archive: optional :class:`archive.ArchiveSummary` of the bag: its statistics
            (exceedance by wind sector and speed, episodes, roses) are added.
        vibration: the identification of the bag's accelerometer, or None.
        vibration_figures: further (title, figure) of its section (the damping reserve).
    """
    data = summary.to_json()
    mine = data["stays"][stay]
    mask = rows["stay"] == stay
    stay_rows = {k: v[mask] for k, v in rows.items()}
    table = {
        "bag": data["bag"],
        "stay": stay,
        "bag duration [s]": data["duration"],
        "wind messages": data["wind_messages"],
        "first ERROR after [s]": mine["first_error_after"] if mine["first_error_after"]
        is not None else "never",
        "peak utilisation [-]": mine["peak_utilization"],
        "least margin [m/s]": mine["least_margin"],
        "final level": mine["final_level"],
    }
    table |= {f"time in {k} [s]": v for k, v in sorted(mine["seconds_in_level"].items())}
    table |= {f"rejected {k}": v for k, v in data["rejected"].items()}
    for k, loss in enumerate(data["losses"]):
        table[f"loss {k + 1}"] = loss
    reserve = vibration.results[-1].reserve if vibration and vibration.results else None
    if reserve is not None:
        table["V_design [m/s]"] = vibration.settings.design_speed
        table["damping reserve (latest window)"] = reserve["level"] or "no mode measured"
    figures = [("Timeline", figure_timeline(stay_rows, stay, data["changes"],
                                            start=summary.start_time)),
               ("Stability rose with the bag's wind",
                figure_rose(model, rose_wind_from_csv(rows, stay)))]
    provenance = {
        "model id": model.model_id,
        "cable": model.cable_name,
        "coefficient sets": ", ".join(model.set_names),
        "coefficient provenance": json.dumps({x.name: x.provenance for x in model.aero_sets},
                                             indent=1)[:4000],
        "model software": model.provenance.get("software"),
        "model created": model.provenance.get("created_utc"),
        "level changes": json.dumps(data["changes"], indent=1)[:8000],
    }
    sections = []
    if vibration is not None:
        sections.append(("Cable health from vibration", report_table(vibration), [
            ("Measured against predicted damping", figure_vibration_damping(vibration)),
            ("Frequencies and tension over time", figure_vibration_timeline(vibration)),
            *vibration_figures]))
    extra = "" if archive is None else archive_section_html(archive, stay)
    return report_html(f"Dry-galloping replay report: {stay}", table, figures, provenance,
                       sections, extra)


# ---------------------------------------------------------------------------
# archives


def _sector_angles(sectors: int) -> np.ndarray:
    """Centres of the direction sectors [rad] (sector k centred on k * 360/sectors deg)."""
    return np.arange(sectors) * (2.0 * math.pi / sectors)


def figure_exceedance_rose(table, stay: str) -> Figure:
    """Two roses of an archive for one stay (wind from, compass bearings): (a) hours of
    wind per direction sector, stacked by speed bin; (b) hours at WARN and at ERROR per
    sector.

    Args:
        table: the archive's :class:`archive_stats.ExceedanceTable`.
        stay: the stay shown.
    """
    angles = _sector_angles(table.sectors)
    width = 2.0 * math.pi / table.sectors * 0.9
    fig = plt.figure(figsize=(13, 6.2))
    fig.suptitle(f"Archive of {stay}: wind and exceedance by direction (wind from)")
    ax_w = fig.add_subplot(1, 2, 1, projection="polar")
    ax_e = fig.add_subplot(1, 2, 2, projection="polar")
    for ax in (ax_w, ax_e):
        ax.set_theta_zero_location("N")
        ax.set_theta_direction(-1)
    k = table.stays.index(stay)
    observed = table.seconds[k].sum(axis=2) / 3600.0  # (sectors, speed bins)
    colours = plt.get_cmap("viridis")(np.linspace(0.0, 1.0, len(table.speed_edges)))
    bottom = np.zeros(table.sectors)
    for b, low in enumerate(table.speed_edges):
        high = table.speed_edges[b + 1] if b + 1 < len(table.speed_edges) else None
        label = f"V {low:g}–{high:g} m/s" if high is not None else f"V ≥ {low:g} m/s"
        if observed[:, b].any():
            ax_w.bar(angles, observed[:, b], width=width, bottom=bottom, color=colours[b],
                     label=label)
        bottom += observed[:, b]
    ax_w.set_title("(a) hours of wind per sector, by reference speed")
    ax_w.legend(loc="lower left", bbox_to_anchor=(-0.25, -0.2), fontsize=7, ncol=2)
    bottom = np.zeros(table.sectors)
    for level in (Level.WARN, Level.ERROR):
        hours = table.sector_hours(stay, (level,)).sum(axis=1)
        ax_e.bar(angles, hours, width=width, bottom=bottom, color=LEVEL_COLOURS[level.name],
                 label=f"hours at {level.name}")
        bottom += hours
    ax_e.set_title("(b) hours at WARN and ERROR per sector")
    ax_e.legend(loc="lower left", bbox_to_anchor=(-0.25, -0.2), fontsize=8)
    return fig


def figure_level_timeline(steps: list[list[tuple[float, str]]], stay: str,
                          bags: list[dict]) -> Figure:
    """The level of one stay across an archive: each bag's level changes as a step line
    over its span (STALE from its start until the first level), bags shaded; time in
    hours (days for spans over two days) from the first bag's start.

    Args:
        steps: per bag (in the order of ``bags``), (time [s], level name) of its changes.
        stay: the stay's name; bags: the archive's bag records (start and end times).
    """
    order = ["STALE", "NOT_ASSESSED", "OK", "WARN", "ERROR"]
    starts = [b["start_time"] for b in bags if b["start_time"] is not None]
    start = min(starts, default=0.0)
    span = max((b["end_time"] for b in bags if b["end_time"] is not None), default=start)
    scale, unit = (86400.0, "days") if span - start > 2 * 86400.0 else (3600.0, "hours")
    fig, ax = plt.subplots(figsize=(12, 3.2))
    shown = set()
    for bag, changes in zip(bags, steps):
        if bag["start_time"] is None:
            continue
        a, b = (bag["start_time"] - start) / scale, (bag["end_time"] - start) / scale
        ax.axvspan(a, b, color="tab:blue", alpha=0.06, linewidth=0)
        t = np.array([bag["start_time"]] + [c[0] for c in changes] + [bag["end_time"]])
        names = ["STALE"] + [c[1] for c in changes]
        y = np.array([order.index(n) for n in names] + [order.index(names[-1])])
        ax.step((t - start) / scale, y, where="post", color="black", linewidth=0.8)
        for name in set(names):
            mask = y[:-1] == order.index(name)
            ax.plot((t[:-1][mask] - start) / scale, y[:-1][mask], "o", markersize=2.5,
                    color=LEVEL_COLOURS[name], label=None if name in shown else name)
            shown.add(name)
    if shown:
        ax.legend(fontsize=8, ncol=5, loc="upper right")
    ax.set_yticks(range(len(order)), order)
    ax.set(xlabel=f"{unit} since the start of the archive", title=f"Level of {stay}")
    fig.tight_layout()
    return fig


def _html_table(rows: list[dict], columns: list[str]) -> str:
    def cell(value) -> str:
        if value is None:
            return "n/a"
        return html.escape(f"{value:.3f}" if isinstance(value, float) else str(value))

    head = "".join(f"<th>{html.escape(c)}</th>" for c in columns)
    body = "".join("<tr>" + "".join(f"<td>{cell(r.get(c))}</td>" for c in columns) + "</tr>"
                   for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def archive_section_html(archive, stay: str) -> str:
    """HTML of an archive's statistics for one stay: numbers, episodes, the exceedance
    table (hours per level by sector and speed bin), the cable health over the archive
    (with accelerometers), the roses and the level timeline.

    Args:
        archive: an :class:`archive.ArchiveSummary`.
        stay: the stay reported on.
    """
    data = archive.to_json()
    mine = data["stays"][stay]
    numbers = [{"quantity": "bags", "value": len(data["bags"])},
               {"quantity": "wind messages", "value": data["wind_messages"]},
               {"quantity": "hours of bag time", "value": data["covered_seconds"] / 3600.0},
               {"quantity": "span [h]", "value": data["span_seconds"] / 3600.0}]
    numbers += [{"quantity": f"hours {k}", "value": v}
                for k, v in sorted(mine["hours_in_level"].items())]
    for key, label in (("warn_or_worse_episodes", "WARN or worse"),
                       ("error_episodes", "ERROR")):
        e = mine[key]
        numbers += [{"quantity": f"{label} episodes", "value": e["count"]},
                    {"quantity": f"{label} hours", "value": e["total_s"] / 3600.0},
                    {"quantity": f"longest {label} episode [s]", "value": e["longest_s"]}]
    numbers += [{"quantity": "least margin [m/s]", "value": mine["least_margin"]},
                {"quantity": "least margin at [s, bag clock]",
                 "value": mine["least_margin_time"]},
                {"quantity": "least margin in", "value": mine["least_margin_bag"]},
                {"quantity": "peak utilisation [-]", "value": mine["peak_utilization"]}]
    columns = ["sector_from_deg", "sector_to_deg", "speed_from", "speed_to", "hours",
               "hours_OK", "hours_WARN", "hours_ERROR", "hours_NOT_ASSESSED"]
    parts = ["<h2>Archive</h2>", _html_table(numbers, ["quantity", "value"]),
             "<h2>Exceedance by wind sector and speed</h2>",
             _html_table(mine["exceedance"], columns)]
    vibration = mine["vibration"]
    if vibration["windows"]:  # the accelerometer windows of every bag, with their trends
        rows = [{"quantity": name} | q for name, q in vibration["quantities"].items()]
        parts += [f"<h2>Cable health: {vibration['windows']} windows in {vibration['bags']} "
                  "bags (units of each topic; trends per day)</h2>", _html_table(
                      rows, ["quantity", "windows", "mean", "min", "max", "trend_per_day",
                             "trend_sigma_per_day"])]
    for caption, figure in (
            ("Wind and exceedance roses", figure_exceedance_rose(archive.table, stay)),
            ("Level over the archive", figure_level_timeline(archive.steps.get(stay, []),
                                                              stay, data["bags"]))):
        parts.append(f"<h2>{html.escape(caption)}</h2><img alt='{html.escape(caption)}' "
                     f"src='{figure_data_uri(figure)}'>")
    parts.append("<h2>Bags</h2>" + _html_table(
        data["bags"], ["bag", "start_time", "end_time", "duration", "wind_messages",
                       "updates", "error"]))
    if data["losses"]:
        parts.append("<h2>Losses</h2><ul>" + "".join(
            f"<li>{html.escape(loss)}</li>" for loss in data["losses"]) + "</ul>")
    return "".join(parts)


def archive_report_html(model: PrecomputedModel, archive, stay: str,
                        other=None) -> str:
    """The self-contained HTML report of an archive for one stay; with ``other`` (the
    same archive under configuration B) both side by side and their difference."""
    body = archive_section_html(archive, stay)
    if other is not None:
        diff = compare(archive, other)[stay]
        rows = [{"quantity": f"hours {k} (B - A)", "value": v}
                for k, v in sorted(diff["hours_in_level"].items())]
        rows += [{"quantity": f"{k} (B - A)", "value": diff[k]}
                 for k in ("warn_or_worse_episodes", "error_episodes", "peak_utilization",
                           "least_margin")]
        body = ("<h2>Configuration A</h2>" + body + "<h2>Configuration B</h2>"
                + archive_section_html(other, stay) + "<h2>B - A</h2>"
                + _html_table(rows, ["quantity", "value"]))
    provenance = {"model id": model.model_id, "cable": model.cable_name,
                  "coefficient sets": ", ".join(model.set_names),
                  "model software": model.provenance.get("software")}
    data = archive.to_json()
    summary = {"bags": len(data["bags"]), "stay": stay,
               "hours of bag time": data["covered_seconds"] / 3600.0}
    return report_html(f"Dry-galloping archive report: {stay}", summary, [], provenance,
                       extra_html=body)


# ---------------------------------------------------------------------------
# Cable health from vibration


def _mode_axes(labels, title: str):
    columns = 2 if len(labels) > 1 else 1
    rows = math.ceil(len(labels) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(6.5 * columns, 3.6 * rows), squeeze=False)
    fig.suptitle(title)
    for ax in axes.ravel()[len(labels):]:
        ax.set_visible(False)
    return fig, dict(zip(labels, axes.ravel()))


def figure_vibration_damping(result: BagIdentification) -> Figure:
    """Measured total damping of each mode against wind speed (windows binned by 1 m/s,
    +/- one standard uncertainty) beside the model's damping at the record's mean
    direction, the damping trend extrapolated to zero, and the model's V_cr."""
    labels = result.stay.labels
    fig, axes = _mode_axes(labels, f"Damping of {result.stay.config.name}: measured "
                           f"({result.topic}) and predicted at {result.mean_direction_deg:.1f}"
                           " deg")
    measured = [b.speed for bins in result.damping_bins.values() for b in bins]
    v_cr = result.model_critical_speed
    top = max([*measured, v_cr if math.isfinite(v_cr) else 0.0, 1.0]) * 1.15
    speeds = np.linspace(0.0, top, 121)
    curves = model_damping_curves(result, speeds)
    for label, ax in axes.items():
        ax.plot(speeds, 100 * curves[label], color="tab:blue", label="model damping")
        bins = result.damping_bins[label]
        if bins:
            ax.errorbar([b.speed for b in bins], [100 * b.measured for b in bins],
                        yerr=[100 * b.sigma for b in bins], fmt="o", color="tab:red",
                        capsize=3, label="measured (1 m/s bins, ±1σ)")
        onset = result.onsets.get(label)
        if onset is not None and not onset.reason:
            line = np.array([min(b.speed for b in bins), onset.speed])
            ax.plot(line, 100 * (onset.intercept + onset.slope * line), "--",
                    color="tab:red", label=f"trend: onset {onset.speed:.1f} ± "
                    f"{onset.sigma:.1f} m/s")
        if math.isfinite(v_cr):
            ax.axvline(v_cr, color="tab:gray", linestyle=":", label=f"model V_cr {v_cr:.2f}")
        ax.axhline(0.0, color="black", linewidth=0.6)
        ax.set_title(label)
        ax.set_xlabel("reference wind speed V [m/s]")
        ax.set_ylabel("total damping ratio [%]")
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def figure_vibration_timeline(result: BagIdentification) -> Figure:
    """Per window (time of its middle, hours from the first): the identified frequencies
    relative to the model's, the tension change from the design (withheld windows
    marked), and the window's wind speed and peak amplitude."""
    fig, (ax_f, ax_t, ax_v) = plt.subplots(3, 1, figsize=(10, 9), sharex=True)
    fig.suptitle(f"Frequencies and tension of {result.stay.config.name} over time "
                 f"({result.topic})")
    if not result.results:
        return fig
    t0 = result.results[0].window.start_ns
    hours = np.array([(r.window.start_ns + r.window.end_ns) / 2 - t0
                      for r in result.results]) / 3.6e12
    model = result.stay.frequencies_hz()
    for label in result.stay.labels:
        f = np.array([r.window.modes[label].frequency for r in result.results])
        sigma = np.array([r.window.modes[label].frequency_sigma for r in result.results])
        ax_f.errorbar(hours, 100 * (f / model[label] - 1.0), yerr=100 * sigma / model[label],
                      fmt="o-", capsize=2, label=label)
    ax_f.set_ylabel("f / f_model − 1 [%]")
    ax_f.legend(fontsize=8)
    has = np.array([r.tension is not None for r in result.results])
    change = np.array([r.tension.tension_change if r.tension else np.nan
                       for r in result.results])
    sigma = np.array([r.tension.tension_change_sigma if r.tension else np.nan
                      for r in result.results])
    ax_t.errorbar(hours[has], 100 * change[has], yerr=100 * sigma[has], fmt="s-",
                  color="tab:purple", capsize=2, label="tension change")
    if np.any(~has):
        ax_t.plot(hours[~has], np.zeros(int(np.sum(~has))), "x", color="tab:red",
                  label="withheld (galloping possible)")
    ax_t.axhline(0.0, color="black", linewidth=0.6)
    ax_t.set_ylabel("T / T_design − 1 [%]")
    ax_t.legend(fontsize=8)
    ax_v.plot(hours, [r.window.speed for r in result.results], "o-", label="V [m/s]")
    ax_v.set_ylabel("window mean V [m/s]")
    ax_a = ax_v.twinx()
    ax_a.plot(hours, [r.window.response.peak_ratio
                      for r in result.results], "d--", color="tab:orange",
              label="peak amplitude / b")
    ax_a.axhline(result.settings.limits.amplitude_ratio, color="tab:orange", linestyle=":")
    ax_a.set_ylabel("peak amplitude / b [-]")
    ax_v.set_xlabel("window middle [h from the first window's start]")
    fig.tight_layout()
    return fig


def figure_postcritical(results: list[dict]) -> Figure:
    """Amplitude against wind speed, one panel per direction (each the JSON of
    ``postcritical``), in the paper's style: stable cycles solid, unstable dashed, Hopf
    points (circles) and folds (triangles) marked, time-integration checks as crosses."""
    figure, axes = plt.subplots(1, len(results), figsize=(6.0 * len(results), 4.2),
                                squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, result in zip(axes[0], results):
        for k, branch in enumerate(result["branches"]):
            colour = colours[k % len(colours)]
            pts = branch["points"]
            speeds = np.array([p["speed"] for p in pts])
            amps = np.array([p["amplitude_ratio"] for p in pts])
            stable = np.array([p["stable"] for p in pts])
            # One line per run of stable (or unstable) segments: the dashes show.
            segment_stable = stable[:-1] & stable[1:]
            start = 0
            for j in range(1, len(segment_stable) + 1):
                if j == len(segment_stable) or segment_stable[j] != segment_stable[start]:
                    style = "-" if segment_stable[start] else "--"
                    ax.plot(speeds[start:j + 1], amps[start:j + 1], style, color=colour,
                            lw=1.6)
                    start = j
            ax.plot([], [], "-", color=colour,
                    label=f"from {branch['start_speed']:.2f} m/s ({branch['coefficient_set']})")
            for fold in branch["folds"]:
                j = int(np.argmin(np.abs(speeds - fold)))
                ax.plot(fold, amps[j], "v", color=colour, ms=7)
        low, high = result["speeds"][0], result["speeds"][1]
        for h in result["hopf_points"]:  # those outside the speeds would land elsewhere
            if low <= h["V"] <= high:     # (unclipped, so that the axis does not cut them)
                ax.plot(h["V"], 0.0, "o", mfc="white", mec="black", ms=7, clip_on=False)
        checks = result.get("time_integration_checks", [])
        if checks:
            ax.plot([c["speed"] for c in checks], [c["amplitude_ratio"] for c in checks],
                    "kx", ms=7, label="time integration")
        ax.plot([], [], "ko", mfc="white", label="Hopf point")
        ax.plot([], [], "kv", label="fold")
        ax.plot([], [], "k--", label="unstable")
        onset = result["hopf"]
        kind = "" if onset is None else f", onset {onset['type']}"
        ax.set_title(f"theta = {result['theta_deg']:.0f} deg (beta = "
                     f"{result['beta_deg']:.0f} deg){kind}", fontsize=10)
        ax.set_xlabel("reference wind speed V [m/s]")
        ax.set_xlim(result["speeds"][0], result["speeds"][1])
        ax.set_ylim(bottom=0.0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    axes[0][0].set_ylabel("amplitude / diameter b [-] (largest over the span)")
    figure.tight_layout()
    return figure
