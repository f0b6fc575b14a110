"""After the onset: branches of limit cycles of the reduced model against wind speed.

At one wind direction the linear problem (:mod:`directions`) gives the Hopf points
(:mod:`hopf`: where the growth rate crosses zero inside one coefficient set's speed range,
supercritical or subcritical). From each, a branch of periodic solutions of the nonlinear
reduced model (:mod:`nonlinear`) is continued in the reference speed V:

- each cycle solved by *harmonic balance*, its stability from its Floquet multipliers and
  its amplitudes measured as :mod:`harmonic_balance` does;
- *pseudo-arclength continuation* in (X, V) (amplitudes in diameters b, V in m/s), started
  from two solutions at fixed small amplitude next to the Hopf point, so that folds are
  passed.

:func:`direction_branches` gives every branch at one direction, :func:`build_amplitude_table`
the predicted amplitude over directions and speeds (the model file's amplitude table).
Checks: :mod:`time_checks` integrates eq. 10 in time and compares what it settles to with
the branches.
"""

from __future__ import annotations

import bisect
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .directions import DirectionProblem
from .harmonic_balance import (
    BranchSettings,
    CyclePoint,
    HarmonicBalance,
    WindSetup,
    cycle_measures,
    wind_setup,
)
from .hopf import HopfPoint, hopf_point, hopf_points
from .nonlinear import NonlinearModel

# ---------------------------------------------------------------------------
# Branches


@dataclass
class Branch:
    """A branch of periodic solutions started at a Hopf point.

    Attributes:
        hopf: the Hopf point it starts from.
        points: the cycles along the branch, in continuation order.
        end: why the continuation stopped.
        folds: speeds [m/s] of the turning points (V extremal along the branch).
        elapsed_s: wall time of the branch [s].
    """

    hopf: HopfPoint
    points: list[CyclePoint]
    end: str
    folds: list[float]
    elapsed_s: float

    def stable_cycles(self, speed: float) -> list[tuple[float, dict[str, float]]]:
        """(amplitude ratio [-], modal amplitude ratios {label: [-]}) of each stable cycle
        of this branch at V [m/s] (linear interpolation between neighbouring stable
        points)."""
        out = []
        for a, b in zip(self.points[:-1], self.points[1:]):
            if a.stable and b.stable and min(a.speed, b.speed) <= speed <= max(a.speed,
                                                                                  b.speed):
                if a.speed == b.speed:
                    p = max(a, b, key=lambda c: c.amplitude_ratio)
                    out.append((p.amplitude_ratio, dict(p.modal_amplitude_ratio)))
                    continue
                t = (speed - a.speed) / (b.speed - a.speed)
                out.append((a.amplitude_ratio + t * (b.amplitude_ratio - a.amplitude_ratio),
                            {k: v + t * (b.modal_amplitude_ratio[k] - v)
                             for k, v in a.modal_amplitude_ratio.items()}))
        return out

    def stable_amplitudes(self, speed: float) -> list[float]:
        """Amplitude ratios [-] of the stable cycles of this branch at V [m/s]."""
        return [amplitude for amplitude, _ in self.stable_cycles(speed)]

    @property
    def lowest_stable_speed(self) -> float:
        """The lowest speed [m/s] of a stable cycle of the branch (nan if none)."""
        speeds = [p.speed for p in self.points if p.stable]
        return min(speeds) if speeds else math.nan


def continue_branch(model: NonlinearModel, setup: WindSetup, hopf: HopfPoint,
                    speed_range: tuple[float, float], settings: BranchSettings = BranchSettings(),
                    sensors: Sequence[float] = ()) -> Branch:
    """Continue the branch of cycles born at ``hopf`` while V stays in ``speed_range``
    [m/s] (and in the Hopf point's coefficient set's range).

    Raises:
        InputError: the first cycles next to the Hopf point cannot be found.
    """
    started = time.perf_counter()
    segment = hopf.segment
    hb = HarmonicBalance(model, setup, segment, settings)
    n = model.size
    vec = hopf.eigenvector
    ref = int(np.argmax(np.abs(vec)))
    hb.reference = ref
    low = max(speed_range[0], segment.low)
    high = min(speed_range[1], segment.high)
    amp_index = n + ref  # X[1, ref]: first cosine harmonic of the reference mode

    def guess(amplitude: float) -> np.ndarray:
        x = np.zeros((hb.width, n))
        x[1] = amplitude * vec.real / vec[ref].real
        x[2] = -amplitude * vec.imag / vec[ref].real
        x[2, ref] = 0.0
        side = 1.0 if hopf.cycle_side == "above" else -1.0
        ratio = amplitude / max(hopf.onset_amplitude_coefficient, 1e-9)
        return np.concatenate([x.ravel(), [hopf.frequency, hopf.speed + side * ratio ** 2]])

    def fixed_amplitude(target: float):
        grad = np.zeros(hb.width * n + 2)
        grad[amp_index] = 1.0
        return lambda z: (z[amp_index] - target, grad)

    a0 = settings.start_amplitude
    z0, _ = hb.solve(guess(a0), fixed_amplitude(a0))
    z1, _ = hb.solve(guess(2 * a0) if z0 is None else _scaled(z0, 2.0, amp_index, hb),
                     fixed_amplitude(2 * a0))
    if z0 is None or z1 is None:
        raise InputError(f"no periodic solution found next to the Hopf point at "
                         f"{hopf.speed:.3f} m/s")
    weights = np.ones(hb.width * n + 2)
    weights[-2] = 0.0  # the frequency takes no part in the arclength
    points = [_point(hb, z0, sensors), _point(hb, z1, sensors)]
    path = [z0, z1]
    tangent = _unit(z1 - z0, weights)
    step = settings.initial_step
    end = "max_points"
    while len(points) < settings.max_points:
        z_prev = path[-1]
        dv_tangent = abs(tangent[-1])
        if dv_tangent * step > settings.max_speed_step:
            step = max(settings.min_step, settings.max_speed_step / dv_tangent)
        predictor = z_prev + step * tangent

        def arclength(z, predictor=predictor, tangent=tangent):
            return float((weights * tangent) @ (z - predictor)), weights * tangent

        z_new, iterations = hb.solve(predictor, arclength)
        if z_new is None:
            step *= 0.5
            if step < settings.min_step:
                end = "corrector_failed"
                break
            continue
        x, _, speed = hb.split(z_new)
        new_tangent = _unit(z_new - z_prev, weights)
        if new_tangent @ (weights * tangent) < 0.5:  # turned back: a step too long
            step *= 0.5
            if step < settings.min_step:
                end = "corrector_failed"
                break
            continue
        point = _point(hb, z_new, sensors)
        if not low <= speed <= high:
            end = "speed_range"
            if segment.low <= speed <= segment.high:  # one point past the window's
                points.append(point)                 # edge, so that the edge is read
            break
        points.append(point)
        path.append(z_new)
        tangent = new_tangent
        if point.amplitude_ratio > settings.max_amplitude_ratio:
            end = "max_amplitude"
            break
        if z_new[amp_index] * z0[amp_index] < 0.0 and min(
                point.amplitude_ratio, points[-2].amplitude_ratio) < 1.0:
            end = "returned_to_rest"  # through zero amplitude: at another Hopf point
            points.pop()
            break
        if iterations <= 3:
            step = min(settings.max_step, 1.5 * step)
        elif iterations > 6:
            step *= 0.7
    speeds = np.array([p.speed for p in points])
    folds = [float(speeds[k]) for k in range(1, len(speeds) - 1)
             if (speeds[k] - speeds[k - 1]) * (speeds[k + 1] - speeds[k]) < 0.0]
    return Branch(hopf, points, end, folds, time.perf_counter() - started)


def _scaled(z: np.ndarray, factor: float, index: int, hb: HarmonicBalance) -> np.ndarray:
    out = z.copy()
    out[:-2] *= factor
    return out


def _unit(vector: np.ndarray, weights: np.ndarray) -> np.ndarray:
    return vector / math.sqrt(float(vector @ (weights * vector)))


def _point(hb: HarmonicBalance, z: np.ndarray, sensors: Sequence[float]) -> CyclePoint:
    measures = cycle_measures(hb, z, sensors)
    multipliers = hb.floquet(z)
    largest = float(np.abs(multipliers).max()) if len(multipliers) else 0.0
    return CyclePoint(state=z.copy(), stable=largest < 1.0, floquet_max=largest, **measures)


# ---------------------------------------------------------------------------
# One direction, and the amplitude table


@dataclass
class DirectionBranches:
    """The branches of cycles at one direction over a range of speeds.

    Attributes:
        setup: the wind at this direction.
        speed_range: (lowest, highest) reference speed [m/s] searched.
        hopf: the Hopf points in the range, increasing in speed.
        branches: one per Hopf point not already reached as the end of an earlier
            branch (a branch joining two Hopf points is computed once).
        elapsed_s: wall time [s].
    """

    setup: WindSetup
    speed_range: tuple[float, float]
    hopf: list[HopfPoint]
    branches: list[Branch]
    elapsed_s: float

    @property
    def onset(self) -> HopfPoint | None:
        """The lowest Hopf point where the trivial state loses stability (V_cr)."""
        onsets = [h for h in self.hopf if h.onset]
        return onsets[0] if onsets else None

    def stable_amplitudes(self, speed: float) -> list[float]:
        """Amplitude ratios [-] of every stable cycle at V [m/s] (empty: none)."""
        return sorted(a for branch in self.branches for a in branch.stable_amplitudes(speed))

    def predicted_modal_amplitudes(self, speed: float) -> dict[str, float] | None:
        """Per mode, the first-harmonic amplitude / b [-] at the antinode of the cycle
        :meth:`predicted_amplitude` reads at V [m/s] (the quantity ``identify`` measures
        per mode); zeros where only rest is stable, None where nothing is predicted."""
        cycles = [c for branch in self.branches for c in branch.stable_cycles(speed)]
        if cycles:
            return max(cycles, key=lambda c: c[0])[1]
        if self.predicted_amplitude(speed) == 0.0:
            return dict.fromkeys(self.setup.problem.problem_at(speed).model.labels, 0.0)
        return None

    def predicted_amplitude(self, speed: float) -> float:
        """The largest stable cycle amplitude / b at V [m/s]: what the stay settles to
        after a large disturbance; 0 where only the trivial state is stable there, nan
        where nothing is stable (the motion is not periodic: not predicted) or no set
        decides."""
        amplitudes = self.stable_amplitudes(speed)
        if amplitudes:
            return amplitudes[-1]
        problem = self.setup.problem.problem_at(speed)
        if problem is None:
            return math.nan
        return 0.0 if float(problem.growth_rate([speed])[0]) < 0.0 else math.nan

    @property
    def lowest_cycle_speed(self) -> float:
        """The lowest speed [m/s] at which a stable cycle exists (a fold next to a stable
        point counts at the fold): below it the motion dies out (nan: no stable cycle)."""
        speeds = []
        for branch in self.branches:
            pts = branch.points
            for k, p in enumerate(pts):
                if not p.stable:
                    continue
                speeds.append(p.speed)
                for j in (k - 1, k + 1):
                    if 0 < j < len(pts) - 1 and (pts[j].speed - pts[j - 1].speed) * (
                            pts[j + 1].speed - pts[j].speed) < 0.0:
                        speeds.append(min(pts[j].speed, p.speed))
        return min(speeds) if speeds else math.nan


#: m/s: how far beyond the asked speeds (and their Hopf points) a branch is continued.
BRANCH_MARGIN = 2.0


def direction_branches(model: NonlinearModel, setup: WindSetup,
                       speed_range: tuple[float, float],
                       settings: BranchSettings = BranchSettings(),
                       sensors: Sequence[float] = (), max_speed: float = 150.0
                       ) -> DirectionBranches:
    """Hopf points and branches of cycles at one direction for V in ``speed_range``
    [m/s]; ``sensors``: positions s/l [-] whose amplitudes each point reports.

    The Hopf points are searched over the whole speed range of every coefficient set
    that overlaps ``speed_range``, not only inside it: a branch born outside the window
    (e.g. the onset below a window that starts above V_cr) still carries the window's
    cycles. Each branch is continued over the window widened to reach its Hopf point and
    by ``BRANCH_MARGIN`` on either side, so that a fold just outside the window (a
    subcritical branch's, below its Hopf point) is passed and the branch comes back."""
    started = time.perf_counter()
    low, high = speed_range
    overlapping = [s for s in setup.problem.segments if s.low <= high and s.high >= low]
    reach = (min([low] + [s.low for s in overlapping]),
             max([high] + [s.high for s in overlapping]))
    found = [(v, onset, segment) for v, onset, segment in hopf_points(setup, reach, max_speed)
             if any(segment is s for s in overlapping)]
    hopf = [hopf_point(model, setup, v, onset, segment) for v, onset, segment in found]
    branches: list[Branch] = []
    reached: list[tuple[float, float, int]] = []  # (V, frequency, set) of branch ends
    for point in hopf:
        if any(abs(point.speed - v) < 1e-3 * max(1.0, v) and
               abs(point.frequency - w) < 0.05 * w and s == point.segment.set_index
               for v, w, s in reached):
            continue
        widened = (min(low, point.speed) - BRANCH_MARGIN,
                   max(high, point.speed) + BRANCH_MARGIN)
        branch = continue_branch(model, setup, point, widened, settings, sensors)
        branches.append(branch)
        if branch.end == "returned_to_rest" and branch.points:
            last = branch.points[-1]
            reached.append((last.speed, float(last.state[-2]), point.segment.set_index))
    return DirectionBranches(setup, (float(speed_range[0]), float(speed_range[1])), hopf,
                             branches, time.perf_counter() - started)


_ANGLE_SLACK = 1e-9  # rad: a table's end angle read back from its file


@dataclass(frozen=True)
class AmplitudeTable:
    """Predicted cycle amplitude over reduced wind angle and speed (for a model file).

    Attributes:
        theta_reduced: angles theta_r [rad], increasing in [0, pi/2].
        speeds: reference speeds V [m/s], increasing.
        amplitude_ratio: largest stable cycle amplitude / b [-], (angles, speeds): 0 where
            only the trivial state is stable, nan where not assessed or not periodic.
        lowest_cycle_speed: per angle [m/s] (nan: no stable cycle).
        hopf_speed, hopf_type: the onset (V_cr [m/s]) and "supercritical" |
            "subcritical" | "" per angle.
        lyapunov_coefficient: at the onset, per angle (nan: none).
        elastic_form, aero: the model's forms (see :mod:`nonlinear`).
        elapsed_s: wall time of the build [s].
    """

    theta_reduced: np.ndarray
    speeds: np.ndarray
    amplitude_ratio: np.ndarray
    lowest_cycle_speed: np.ndarray
    hopf_speed: np.ndarray
    hopf_type: tuple[str, ...]
    lyapunov_coefficient: np.ndarray
    elastic_form: str = "rederived"
    aero: str = "exact"
    elapsed_s: float = 0.0

    def lookup(self, theta: float, speed: float) -> float:
        """Amplitude / b [-] at any wind angle theta [rad] (folded) and V [m/s]: linear in
        both between the table's nodes, nan outside its speeds or angles (a table of part
        of the quadrant says nothing of the rest) or next to a nan.

        The arithmetic of :meth:`lookup_many` in plain floats: the monitor calls this per
        stay and sample, where numpy's per-call cost was six times the work."""
        from .direction_table import fold_theta

        t, angles, speeds = float(fold_theta(theta)), self.theta_reduced, self.speeds
        if not (speeds[0] <= speed <= speeds[-1]
                and angles[0] - _ANGLE_SLACK <= t <= angles[-1] + _ANGLE_SLACK):
            return math.nan
        j = min(max(bisect.bisect_left(speeds, speed) - 1, 0), len(speeds) - 2)
        v0, v1 = float(speeds[j]), float(speeds[j + 1])
        r = 0.0 if v1 == v0 else (speed - v0) / (v1 - v0)
        rows = self.amplitude_ratio

        def at_speed(row: int) -> float:
            return (1.0 - r) * float(rows[row, j]) + r * float(rows[row, j + 1])

        if len(angles) == 1:
            return at_speed(0)
        i = min(max(bisect.bisect_left(angles, t) - 1, 0), len(angles) - 2)
        a, b = float(angles[i]), float(angles[i + 1])
        u = 0.0 if b == a else min(max((t - a) / (b - a), 0.0), 1.0)
        return (1.0 - u) * at_speed(i) + u * at_speed(i + 1)

    def lookup_many(self, theta: np.ndarray, speed: float) -> np.ndarray:
        """:meth:`lookup` of every angle of ``theta`` [rad] at one V [m/s] (the monitor's
        stays of one model sharing a wind)."""
        from .direction_table import fold_theta

        t = np.asarray(fold_theta(np.asarray(theta, dtype=float)), dtype=float)
        if not self.speeds[0] <= speed <= self.speeds[-1]:
            return np.full(t.shape, math.nan)
        outside = ((t < self.theta_reduced[0] - _ANGLE_SLACK)
                   | (t > self.theta_reduced[-1] + _ANGLE_SLACK))
        j = int(np.clip(np.searchsorted(self.speeds, speed) - 1, 0, len(self.speeds) - 2))
        v0, v1 = self.speeds[j], self.speeds[j + 1]
        r = 0.0 if v1 == v0 else (speed - v0) / (v1 - v0)
        at_speed = (1.0 - r) * self.amplitude_ratio[:, j] + r * self.amplitude_ratio[:, j + 1]
        if len(self.theta_reduced) == 1:
            return np.where(outside, math.nan, at_speed[0])
        i = np.clip(np.searchsorted(self.theta_reduced, t) - 1, 0, len(self.theta_reduced) - 2)
        a, b = self.theta_reduced[i], self.theta_reduced[i + 1]
        u = np.clip(np.where(b == a, 0.0, (t - a) / np.where(b == a, 1.0, b - a)), 0.0, 1.0)
        return np.where(outside, math.nan, (1.0 - u) * at_speed[i] + u * at_speed[i + 1])


def build_amplitude_table(model: NonlinearModel, problems: Sequence[DirectionProblem],
                          inclination: float, speed_factor: float, air_density: float,
                          diameter: float, speeds: np.ndarray,
                          kinematic_viscosity: float | None = None,
                          settings: BranchSettings = BranchSettings(), progress=None
                          ) -> AmplitudeTable:
    """The amplitude table over the directions of ``problems`` (each from
    :func:`directions.stability_problem_at` at a reduced angle in [0, pi/2], increasing)
    and the reference speeds ``speeds`` [m/s]; what ``precompute --postcritical`` is to
    call. ``progress``: callable(done, total) after each direction."""
    started = time.perf_counter()
    speeds = np.asarray(speeds, dtype=float)
    rows, lowest, onset_v, types, l1 = [], [], [], [], []
    for k, problem in enumerate(problems):
        setup = wind_setup(problem, inclination, speed_factor, air_density, diameter,
                           kinematic_viscosity)
        result = direction_branches(model, setup, (float(speeds[0]), float(speeds[-1])),
                                    settings)
        rows.append([result.predicted_amplitude(float(v)) for v in speeds])
        lowest.append(result.lowest_cycle_speed)
        onset = result.onset
        onset_v.append(math.nan if onset is None else onset.speed)
        types.append("" if onset is None else onset.type)
        l1.append(math.nan if onset is None else onset.lyapunov_coefficient)
        if progress is not None:
            progress(k + 1, len(problems))
    return AmplitudeTable(np.array([p.theta for p in problems], dtype=float), speeds,
                          np.array(rows, dtype=float), np.array(lowest), np.array(onset_v),
                          tuple(types), np.array(l1), model.elastic.form, settings.aero,
                          time.perf_counter() - started)
