"""Stability margin of a stay for one wind (speed, direction), from its model's tables.

This is the one evaluation path shared by the CLI, the monitor node and the
offline replay. :meth:`MarginEvaluator.evaluate` handles one sample in plain
Python floats (microseconds per call); :meth:`MarginEvaluator.evaluate_batch` is
the same arithmetic over numpy arrays. Table lookups use only +, -, * and
comparisons, so both give the same V_cr and damping bit for bit; alpha and beta
use the platform's sin/asin/atan2 and agree to rounding.

Interpolation: V_cr(theta) is linear between the two neighbouring table nodes
when both are assessed; if one neighbour has no onset below the search limit
(V_cr = inf) the finite one is used (the lower, conservative value). Damping is
bilinear in (theta, V) on the damping table; above its highest speed it is
reported as unknown (nan), never extrapolated.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np

from .mechanics.directions import OUTSIDE_AERO_DATA, STATUS_TEXT
from .model_file import PrecomputedModel

NOT_ASSESSED_REASON = STATUS_TEXT[OUTSIDE_AERO_DATA]
NODE_SNAP = 1e-9  # in units of the table step


@dataclass(slots=True)  # built per sample: frozen dataclasses cost microseconds
class Margin:
    """Stability margin of one stay for one wind.

    Attributes:
        theta: paper's wind angle [rad] in [0, 2 pi).
        alpha, beta: attack and yaw angles [rad].
        critical_speed: V_cr [m/s] (inf: no onset below the search limit; nan: not assessed).
        margin: V_cr - V [m/s], positive = stable.
        utilization: V / V_cr [-].
        damping_ratio: least total modal damping ratio at V [-] (nan above the table).
        assessed: False where the aerodynamic data are not valid for this wind.
        reason: why not assessed ("" when assessed).
    """

    theta: float
    alpha: float
    beta: float
    critical_speed: float
    margin: float
    utilization: float
    damping_ratio: float
    assessed: bool
    reason: str = ""


class MarginEvaluator:
    """Fast margin lookups for one precomputed model.

    Args:
        model: the precomputed model.
        chord_bearing: plan bearing of this stay's chord, lower to upper anchorage
            [rad]; default the model file's. One model can serve several stays of the
            same make that point different ways.
    """

    def __init__(self, model: PrecomputedModel, chord_bearing: float | None = None) -> None:
        table = model.table
        self.model = model
        self._count = len(table.status)
        self._step = table.step
        self._bearing = model.chord_bearing if chord_bearing is None else chord_bearing
        self._cos_phi = math.cos(model.inclination)
        self._sin_phi = math.sin(model.inclination)
        self._assessed = [bool(x) for x in table.assessed]
        self._critical = [float(x) for x in table.critical_speed]
        self._speed_step = float(table.damping_speeds[1] - table.damping_speeds[0])
        self._speed_top = float(table.damping_speeds[-1])
        self._speed_count = len(table.damping_speeds)
        self._damping = [
            [float(v) for v in row] if ok else None
            for row, ok in zip(table.damping_ratio, self._assessed)
        ]
        self._range_min = _SparseMinimum(
            [c if ok else math.inf for c, ok in zip(self._critical, self._assessed)]
        )
        self._unassessed_before = [0]
        for ok in self._assessed:
            self._unassessed_before.append(self._unassessed_before[-1] + (not ok))
        # Arrays for the batch form.
        self._critical_array = np.asarray(table.critical_speed, dtype=float)
        self._assessed_array = np.asarray(table.assessed, dtype=bool)
        self._damping_array = np.asarray(table.damping_ratio, dtype=float)

    @property
    def chord_bearing(self) -> float:
        """Plan bearing of the stay's chord, lower to upper anchorage [rad]."""
        return self._bearing

    def oriented(self, chord_bearing: float) -> MarginEvaluator:
        """The same model's evaluator for a stay whose chord bearing is ``chord_bearing``
        [rad]; shares the (large) lookup tables instead of rebuilding them."""
        twin = copy.copy(self)
        twin._bearing = chord_bearing
        return twin

    # -- angles -------------------------------------------------------------

    def theta_from_direction(self, direction_from: float) -> float:
        """Paper's theta [rad] in [0, 2 pi) for a meteorological direction [rad]."""
        theta = (direction_from - self._bearing + 0.5 * math.pi) % (2.0 * math.pi)
        return 0.0 if theta >= 2.0 * math.pi else theta

    def theta_from_direction_batch(self, direction_from: np.ndarray) -> np.ndarray:
        """Array form of :meth:`theta_from_direction`."""
        theta = np.mod(np.asarray(direction_from, float) - self._bearing + 0.5 * math.pi,
                       2.0 * math.pi)
        return np.where(theta >= 2.0 * math.pi, 0.0, theta)

    # -- one sample ---------------------------------------------------------

    def evaluate(self, theta: float, speed: float) -> Margin:
        """Margin at paper angle ``theta`` [rad, in [0, 2 pi)] and reference speed V [m/s].

        Raises:
            ValueError: if ``speed`` is negative or not finite, or theta is out of range.
        """
        if not (speed >= 0.0 and speed < math.inf):
            raise ValueError(f"wind speed must be finite and >= 0 m/s, got {speed!r}")
        if not (0.0 <= theta < 2.0 * math.pi):
            raise ValueError(f"theta must lie in [0, 2 pi) rad, got {theta!r}")
        sin_t = math.sin(theta)
        beta = math.asin(sin_t * self._cos_phi)
        alpha = math.atan2(sin_t * self._sin_phi, math.cos(theta))
        i, j, f = self._neighbours(theta)
        if not (self._assessed[i] and (f == 0.0 or self._assessed[j])):
            nan = math.nan
            return Margin(theta, alpha, beta, nan, nan, nan, nan, False, NOT_ASSESSED_REASON)
        critical = self._critical_between(i, j, f)
        damping = self._damping_at(i, j, f, speed)
        return Margin(
            theta,
            alpha,
            beta,
            critical,
            critical - speed,
            speed / critical,
            damping,
            True,
        )

    def critical_speed_at(self, theta: float) -> float:
        """Interpolated V_cr [m/s] at theta [rad, in [0, 2 pi)]; nan where not assessed."""
        i, j, f = self._neighbours(theta)
        if not (self._assessed[i] and (f == 0.0 or self._assessed[j])):
            return math.nan
        return self._critical_between(i, j, f)

    def _neighbours(self, theta: float) -> tuple[int, int, float]:
        """Table nodes i, j = i + 1 (cyclic) around theta and the fraction f between them.

        theta / step is snapped to a node within NODE_SNAP, so an angle on a node (up
        to rounding) reads that node exactly, and needs only that node assessed.
        """
        x = theta / self._step
        nearest = round(x)
        if abs(x - nearest) < NODE_SNAP:
            x = float(nearest)
        i = int(x)
        if i >= self._count:
            i, x = 0, 0.0
        return i, (i + 1 if i + 1 < self._count else 0), x - i

    def _critical_between(self, i: int, j: int, f: float) -> float:
        lo, hi = self._critical[i], self._critical[j]
        if f == 0.0:
            return lo
        if lo < math.inf and hi < math.inf:
            return lo + f * (hi - lo)
        return min(lo, hi)  # one side has no onset: keep the finite, lower one

    def least_critical_speed(self, theta_low: float, width: float) -> tuple[float, bool]:
        """Least V_cr [m/s] over the arc [theta_low, theta_low + width] [rad].

        The interpolated V_cr is piecewise linear, so its minimum over the arc is at a
        table node inside it or at an end. Returns (least V_cr over the assessed part,
        whether the whole arc is assessed); (nan, False) if no part is assessed.
        """
        two_pi = 2.0 * math.pi
        if width >= two_pi:
            theta_low, width = 0.0, two_pi - 1e-12
        theta_low %= two_pi
        theta_high = (theta_low + width) % two_pi
        ends = [self.critical_speed_at(theta_low), self.critical_speed_at(theta_high)]
        first = math.ceil(theta_low / self._step)
        last = math.floor((theta_low + width) / self._step)
        spans = [(first, last)] if last < self._count else [(first, self._count - 1),
                                                           (0, last - self._count)]
        least = math.inf
        unassessed = 0
        for a, b in spans:
            if a <= b:
                least = min(least, self._range_min.query(a, b))
                unassessed += self._unassessed_before[b + 1] - self._unassessed_before[a]
        for value in ends:
            if math.isnan(value):
                unassessed += 1
            else:
                least = min(least, value)
        if least == math.inf and unassessed:
            return math.nan, False
        return least, unassessed == 0

    def _damping_at(self, i: int, j: int, f: float, speed: float) -> float:
        if speed > self._speed_top:
            return math.nan
        y = speed / self._speed_step
        k = int(y)
        if k >= self._speed_count - 1:
            k = self._speed_count - 2
        g = y - k
        row_i = self._damping[i]
        at_i = row_i[k] + g * (row_i[k + 1] - row_i[k])
        if f == 0.0:
            return at_i
        row_j = self._damping[j]
        at_j = row_j[k] + g * (row_j[k + 1] - row_j[k])
        return at_i + f * (at_j - at_i)

    # -- arrays -------------------------------------------------------------

    def evaluate_batch(self, theta: np.ndarray, speed: np.ndarray) -> dict[str, np.ndarray]:
        """Array form of :meth:`evaluate`: a dict of arrays named like :class:`Margin`.

        Invalid samples (negative or non-finite speed, theta out of range) are not
        assessed rather than raising, so one bad sample cannot stop a batch;
        ``valid_input`` marks them.
        """
        theta = np.asarray(theta, dtype=float)
        speed = np.asarray(speed, dtype=float)
        theta, speed = np.broadcast_arrays(theta, speed)
        valid_input = (
            np.isfinite(speed) & (speed >= 0.0) & (theta >= 0.0) & (theta < 2.0 * math.pi)
        )
        safe_theta = np.where(valid_input, theta, 0.0)
        safe_speed = np.where(valid_input, speed, 0.0)
        sin_t = np.sin(safe_theta)
        beta = np.arcsin(sin_t * self._cos_phi)
        alpha = np.arctan2(sin_t * self._sin_phi, np.cos(safe_theta))
        x = safe_theta / self._step
        nearest = np.round(x)
        x = np.where(np.abs(x - nearest) < NODE_SNAP, nearest, x)
        x = np.where(x >= self._count, 0.0, x)
        i = x.astype(np.int64)
        j = np.where(i + 1 < self._count, i + 1, 0)
        f = x - i
        assessed = self._assessed_array[i] & ((f == 0.0) | self._assessed_array[j]) & valid_input
        lo, hi = self._critical_array[i], self._critical_array[j]
        both_finite = (lo < np.inf) & (hi < np.inf)
        with np.errstate(invalid="ignore"):
            critical = np.where(both_finite, lo + f * (hi - lo), np.minimum(lo, hi))
            critical = np.where(f == 0.0, lo, critical)
            y = safe_speed / self._speed_step
            k = np.minimum(y.astype(np.int64), self._speed_count - 2)
            g = y - k
            d = self._damping_array
            at_i = d[i, k] + g * (d[i, k + 1] - d[i, k])
            at_j = d[j, k] + g * (d[j, k + 1] - d[j, k])
            damping = np.where(f == 0.0, at_i, at_i + f * (at_j - at_i))
            damping = np.where(safe_speed > self._speed_top, np.nan, damping)
            critical = np.where(assessed, critical, np.nan)
            margin = critical - speed
            utilization = speed / critical
        return {
            "theta": theta,
            "alpha": alpha,
            "beta": beta,
            "critical_speed": critical,
            "margin": np.where(assessed, margin, np.nan),
            "utilization": np.where(assessed, utilization, np.nan),
            "damping_ratio": np.where(assessed, damping, np.nan),
            "assessed": assessed,
            "valid_input": valid_input,
        }


class _SparseMinimum:
    """Range-minimum queries in O(1) over a fixed list (sparse table)."""

    def __init__(self, values: list[float]) -> None:
        self._levels = [list(values)]
        span = 1
        while 2 * span <= len(values):
            previous = self._levels[-1]
            self._levels.append(
                [min(previous[i], previous[i + span]) for i in range(len(values) - 2 * span + 1)]
            )
            span *= 2

    def query(self, first: int, last: int) -> float:
        """min(values[first:last + 1]) for 0 <= first <= last < len(values)."""
        level = (last - first + 1).bit_length() - 1
        row = self._levels[level]
        return min(row[first], row[last - (1 << level) + 1])
