"""The limit-cycle amplitude predicted after the onset against the one measured (issue 26,
item 6).

Measured: per window of an accelerometer record, each mode's displacement amplitude at its
antinode / b as :func:`vibration.response.response_statistics` identifies it (the
band-passed acceleration of the mode's direction / omega^2, carried from the sensor to
the antinode by the mode shape); the sinusoid-equivalent sqrt(2) RMS (``rms_ratio``),
which is a steady cycle's amplitude, and the window's largest value (``amplitude_ratio``,
what the level uses). Predicted: per window, the first harmonic of each mode of the
largest stable cycle of the nonlinear reduced model at the window's mean wind
(:meth:`mechanics.postcritical.DirectionBranches.predicted_modal_amplitudes`): the same
quantity. The branches are computed once, at the circular mean direction of the record's
steady phase, and read at each window's mean reference speed V (the anemometer's, at
mid-span; U = k_v V on both sides).

:func:`bag_comparison` does it for a recorded bag, :func:`simulated_comparison` for a
record simulated with the nonlinear reduced model (the elastic terms included) in a
turbulent wind. ``benchmarks/study_limit_cycle_amplitude.py`` runs both and draws the
figure of doc/postcritical.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .bag.reading import find_wind_topics
from .config import CableConfig, load_cable
from .errors import InputError
from .mechanics.angles import theta_from_direction
from .mechanics.harmonic_balance import BranchSettings, HarmonicBalance, wind_setup
from .mechanics.nonlinear import NonlinearModel, build_nonlinear_model
from .mechanics.postcritical import DirectionBranches, direction_branches
from .vibration.accumulator import parse_axis_map
from .vibration.response import response_statistics
from .vibration.simulate import AccelerometerSpec, SimulationSettings, simulate
from .vibration.stay import StayModel
from .vibration_bags import SCALAR_TYPES, read_vibration_bag
from .wind_source import WindRecipe

#: A mode takes part in the comparison when its predicted amplitude is at least this
#: fraction of the largest mode's (the others carry only buffeting).
CYCLE_MODE_FRACTION = 0.1


@dataclass(frozen=True)
class AmplitudeWindow:
    """One window of the comparison.

    Attributes:
        start_s, end_s: window [s from the record's start].
        speed: mean reference speed V [m/s]; theta_deg: mean paper angle [deg].
        identified: {mode: sqrt(2) RMS amplitude at the antinode / b} [-].
        peak: {mode: largest amplitude at the antinode / b in the window} [-].
        predicted: {mode: first-harmonic amplitude / b of the predicted cycle} [-], None
            where nothing periodic is predicted.
    """

    start_s: float
    end_s: float
    speed: float
    theta_deg: float
    identified: dict[str, float]
    peak: dict[str, float]
    predicted: dict[str, float] | None


@dataclass(frozen=True)
class AmplitudeComparison:
    """Windows over a record and their agreement in the steady phase.

    Attributes:
        windows: every window, in time order.
        steady_from_s: start of the steady phase [s from the record's start].
        theta_deg: the direction of the branches [deg]; elastic_form: their model's form.
        modes: the modes of the cycle (predicted at least ``CYCLE_MODE_FRACTION`` of the
            largest) compared in the steady phase.
        identified_mean, predicted_mean: per mode, the mean over the steady windows [-].
        deviation: per mode, identified_mean / predicted_mean - 1 [-].
    """

    windows: list[AmplitudeWindow]
    steady_from_s: float
    theta_deg: float
    elastic_form: str
    modes: tuple[str, ...]
    identified_mean: dict[str, float]
    predicted_mean: dict[str, float]
    deviation: dict[str, float]

    @property
    def worst_deviation(self) -> float:
        """The largest |deviation| over the cycle's modes [-]."""
        return max(abs(v) for v in self.deviation.values())


def branches_for(stay: StayModel, theta: float, form: str = "rederived",
                 speeds: tuple[float, float] = (10.0, 30.0)
                 ) -> tuple[NonlinearModel, DirectionBranches]:
    """(the stay's nonlinear reduced model, its branches at paper angle ``theta`` [rad]
    over ``speeds`` [m/s], clipped to the direction's assessed speeds)."""
    cfg = stay.config
    problem = stay.stability(theta)
    low, high = problem.speed_range
    if not math.isfinite(low):
        raise InputError(f"no coefficient set holds the wind at theta = "
                         f"{math.degrees(theta):.2f} deg")
    model = build_nonlinear_model(stay.static, stay.in_plane, stay.out_of_plane, stay.galerkin,
                                  form=form)
    setup = wind_setup(problem, cfg.cable.chord_inclination, cfg.speed_factor, cfg.air_density,
                       cfg.cable.diameter, cfg.kinematic_viscosity)
    return model, direction_branches(model, setup, (max(speeds[0], low),
                                                    min(speeds[1], high)),
                                     BranchSettings(max_speed_step=0.25))


def cycle_state(model: NonlinearModel, branches: DirectionBranches, speed: float,
                factor: float = 1.0) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(q [m], q_dot [m/s]) at phase 0 of the stable branch point nearest V [m/s], times
    ``factor``: an initial state for :class:`SimulationSettings`."""
    best = None
    for branch in branches.branches:
        for point in branch.points:
            if point.stable and (best is None or abs(point.speed - speed)
                                 < abs(best[1].speed - speed)):
                best = (branch, point)
    if best is None:
        raise InputError("no stable cycle on the branches")
    branch, point = best
    y = HarmonicBalance(model, branches.setup, branch.hopf.segment,
                        BranchSettings()).state_at(point.state, np.array([0.0]))[0]
    n = model.size
    return (tuple(factor * y[:n]), tuple(factor * y[n:] * model.reference_frequency))


def _window_wind(times: np.ndarray, speeds: np.ndarray, directions: np.ndarray,
                 start: float, end: float, bearing: float) -> tuple[float, float]:
    at = (times >= start) & (times < end)
    if not at.any():
        raise InputError(f"no wind reading in the window {start:g}-{end:g} s")
    d = np.radians(directions[at])
    mean = math.atan2(float(np.sin(d).mean()), float(np.cos(d).mean()))
    return float(speeds[at].mean()), math.degrees(float(theta_from_direction(mean, bearing)))


def compare(stay: StayModel, position: float, rate: float, times: np.ndarray,
            local: np.ndarray, wind: tuple[np.ndarray, np.ndarray, np.ndarray],
            steady_from: float, window: float = 1200.0, step: float = 600.0,
            form: str = "rederived") -> AmplitudeComparison:
    """The comparison over a record.

    Args:
        stay, position: the stay and the sensor's s/l [-].
        rate: sample rate [Hz] of ``local``, accelerations along (a1, a2, a3) [m/s^2] at
            ``times`` [s from the start], shape (3, k).
        wind: (times [s], V [m/s], direction from [deg]) of the anemometer.
        steady_from: start of the steady galloping phase [s]; windows starting there or
            later are averaged.
        window, step: window length and step [s].
        form: the elastic form of the predicting model.
    """
    bearing = stay.config.chord_bearing
    w_t, w_v, w_d = (np.asarray(x, dtype=float) for x in wind)
    _, theta_deg = _window_wind(w_t, w_v, w_d, steady_from, math.inf, bearing)
    _, branches = branches_for(stay, math.radians(theta_deg), form)
    windows = []
    for start in np.arange(times[0], times[-1] - window + 1e-9, step):
        at = (times >= start) & (times < start + window)
        modes = response_statistics(local[:, at], rate, stay, position).modes
        speed, theta = _window_wind(w_t, w_v, w_d, start, start + window, bearing)
        windows.append(AmplitudeWindow(
            float(start), float(start + window), speed, theta,
            {k: m.rms_ratio for k, m in modes.items()},
            {k: m.amplitude_ratio for k, m in modes.items()},
            branches.predicted_modal_amplitudes(speed)))
    steady = [w for w in windows if w.start_s >= steady_from - 1e-9]
    if not steady or any(w.predicted is None for w in steady):
        raise InputError("the steady phase has no window with a predicted cycle")
    predicted = {k: float(np.mean([w.predicted[k] for w in steady])) for k in stay.labels}
    top = max(predicted.values())
    if top <= 0.0:
        raise InputError("no cycle is predicted in the steady phase: nothing to compare")
    cycle = tuple(k for k in stay.labels if predicted[k] >= CYCLE_MODE_FRACTION * top)
    identified = {k: float(np.mean([w.identified[k] for w in steady])) for k in stay.labels}
    deviation = {k: identified[k] / predicted[k] - 1.0 for k in cycle}
    return AmplitudeComparison(windows, float(steady_from), theta_deg, form, cycle,
                               identified, predicted, deviation)


def bag_comparison(path: str | Path, steady_from: float, config: CableConfig | None = None,
                   window: float = 1200.0, step: float = 600.0, form: str = "rederived"
                   ) -> AmplitudeComparison:
    """:func:`compare` over a simulated bag's accelerometer (its recipe gives the stay,
    unless ``config``, and the sensor) and wind."""
    bag = read_vibration_bag(path)
    if bag.recipe is None:
        raise InputError(f"{path}: the bag records no recipe (sensor position and axes)")
    recipe = bag.recipe
    stay = StayModel.build(config or load_cable(recipe.cable_path()), recipe.modes)
    stamps, readings, _ = bag.accel[recipe.accel_topic]
    local = parse_axis_map(recipe.sensor.axis_map).T @ readings
    origin = int(stamps[0])
    times = (stamps.astype(np.int64) - origin) / 1e9
    topics = {t: kind for t, kind in bag.report.topics.items() if kind in SCALAR_TYPES}
    speed_topic, direction_topic = find_wind_topics(topics, None, None)
    (ts, vs), (td, vd) = bag.scalars[speed_topic], bag.scalars[direction_topic]
    if len(ts) != len(td) or np.any(ts != td):
        raise InputError(f"{path}: the wind speed and direction are not sampled together")
    wind = ((ts.astype(np.int64) - origin) / 1e9, vs, vd)
    return compare(stay, recipe.sensor.position, recipe.sensor.rate, times, local, wind,
                   steady_from, window, step, form)


def simulated_comparison(stay: StayModel, wind: WindRecipe, steady_from: float,
                         settings: SimulationSettings, sensor: AccelerometerSpec,
                         window: float = 1200.0, step: float = 600.0
                         ) -> AmplitudeComparison:
    """Simulate ``wind`` on the stay (``settings.elastic_form``: the model's elastic terms,
    "rederived" for the nonlinear reduced model) and compare the record with the same
    form's prediction."""
    result = simulate(stay, wind, sensor, settings)
    return compare(stay, sensor.position, sensor.rate, result.sample_times,
                   result.acceleration_local,
                   (result.wind_times, result.wind_speed, result.wind_direction),
                   steady_from, window, step, settings.elastic_form)
