"""The monitor's averaging window over arrays: running sums and averages bit for bit,
and fast averages with bounds.

- **Window sums**: the monitor keeps running sums (add the new pair, subtract the
  popped ones) and re-sums with ``math.fsum`` once more pairs were popped than the
  window holds. The re-sum points follow from the pop counts (a search over their
  running maximum); between two of them the running sums are one ``np.cumsum`` over
  the same signed terms in the same order, which is the same IEEE arithmetic.
  Clearing after a silence of ``stale_timeout`` starts a new sum (:class:`WindowPlan`).
- **Averages**: hypot, log and atan2 through Python's ``math`` (numpy's vectorised
  versions differ from them in the last bit, and the circular deviation near R = 1
  amplifies that), sqrt and the rest with numpy (correctly rounded either way):
  :func:`exact_averages`.
- **Bounds**: numpy's fast averages (prefix sums, vectorised hypot, log, atan2) with
  rigorous error bounds (:func:`bounded_averages`), for the pairs whose exact values
  the levels do not need.

Times are integer nanoseconds.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np

from ..mechanics.angles import TWO_PI, wrap_two_pi
from ..speed_conversion import SpeedSectors


@dataclass
class WindowState:
    """The averaging window between blocks: its pairs and the monitor's running sums.

    Attributes:
        time, sums: the pairs in the window (times [ns]; speed, cos, sin as rows).
        total: the running sums (speed, cos, sin) after the last pair.
        removed: pops since the last re-sum or clear.
        peak: the most pairs the window held since the last re-sum or clear.
        peak_speed: the largest speed sum since then [m/s] (bounds the running sum).
    """

    time: np.ndarray = field(default_factory=lambda: np.empty(0, np.int64))
    values: np.ndarray = field(default_factory=lambda: np.empty((3, 0)))
    total: np.ndarray = field(default_factory=lambda: np.zeros(3))
    removed: int = 0
    peak: int = 0
    peak_speed: float = 0.0


@dataclass
class Averages:
    """The window averages at each pair (arrays), as :class:`monitor.WindAverage`."""

    time: np.ndarray
    measured_speed: np.ndarray
    reference_speed: np.ndarray
    direction_from: np.ndarray
    direction_sigma: np.ndarray
    samples: np.ndarray


def _map(function, *arrays) -> np.ndarray:
    """``function`` of Python's math over arrays, element by element (bit for bit)."""
    lists = [a.tolist() for a in arrays]
    return np.fromiter(map(function, *lists), float, len(arrays[0]))


_EPS = float(np.finfo(float).eps)


class WindowPlan:
    """The monitor's window over one block of new pairs: which pairs each window holds
    and where the running sums restart (clears, re-sums).

    Args:
        time, speed, direction: the new pairs (time [ns], measured speed [m/s],
            direction from [rad]).
        clear: per pair, True where the monitor clears the window first (a silence).
        window_ns: the window [ns]; 0 keeps the latest pair only.
        state: the window carried from the previous block (changed by :meth:`commit`).
    """

    def __init__(self, time, speed, direction, clear, window_ns: int,
                 state: WindowState) -> None:
        m = len(time)
        carried = len(state.time)
        self.m, self.carried, self.state = m, carried, state
        self.base = state.total.copy()  # the running sums before the block
        self.last_sums: np.ndarray | None = None  # the exact sums after its last pair
        self.speed_sums: np.ndarray | None = None  # every pair's (for the next bound)
        self.t = np.concatenate((state.time, time))
        x = np.concatenate((state.values, np.vstack((speed, np.cos(direction),
                                                     np.sin(direction)))), axis=1)
        if m and not _trig_is_libm(direction[: min(m, 64)]):
            x[1, carried:] = _map(math.cos, direction)
            x[2, carried:] = _map(math.sin, direction)
        self.x = x
        index = np.arange(carried, carried + m)
        # first pair of each pair's window: since the last clear, not older than the window
        start = np.maximum.accumulate(np.where(clear, index, 0))
        if window_ns == 0:
            first = index.copy()
        else:
            first = np.maximum(start, np.searchsorted(self.t, time - window_ns, side="left"))
        self.first = first
        self.count = index - first + 1
        self.previous_first = np.concatenate(([0], first[:-1]))
        self.pops = pops = np.where(clear, 0, first - self.previous_first)
        self.cumulative = cumulative = np.cumsum(pops)
        # re-sum after pair i when pops since the last restart exceed the pairs held
        reach = np.maximum.accumulate(cumulative - self.count).tolist() if m else []
        clears = np.flatnonzero(clear).tolist()
        self.segments = [(0, -1)]  # (first pair, kind): -1 carried on, 0 clear, 1 re-sum
        position, threshold, c = -1, -state.removed, 0
        while True:
            resum = bisect.bisect_right(reach, threshold)
            while c < len(clears) and clears[c] <= position:
                c += 1
            if resum >= m and c == len(clears):
                break
            if c < len(clears) and clears[c] <= resum:
                position, kind = clears[c], 0
            else:
                position, kind = resum, 1
            self.segments.append((position, kind))
            threshold = int(cumulative[position])
        starts = np.array([p for p, _ in self.segments], np.int64)
        self.segment_of = np.searchsorted(starts, np.arange(m), side="right") - 1

    def _terms(self, a: int, b: int) -> tuple[np.ndarray, np.ndarray]:
        """The signed terms of pairs a..b-1 (each pair's value, then minus every pair it
        pops, in that order) and where each pair's terms start (relative, b - a + 1)."""
        per_pair = 1 + self.pops[a:b]
        start = np.concatenate(([0], np.cumsum(per_pair)))
        owner = np.repeat(np.arange(a, b), per_pair)
        offset = np.arange(int(start[-1])) - start[owner - a]
        source = np.where(offset == 0, self.carried + owner,
                          self.previous_first[owner] + offset - 1)
        terms = self.x[:, source]
        terms[:, offset > 0] *= -1.0
        return terms, start

    def sums(self, exact: np.ndarray | None = None) -> np.ndarray:
        """The monitor's running sums (3, m) after each pair, bit for bit, for the
        segments marked in ``exact`` (default all; the others are left undefined).

        A segment restarts from the carried sums, from zero (a clear) or from
        ``math.fsum`` of the window (a re-sum); then each pair adds its value and
        subtracts those it pops, one ``np.cumsum``: the monitor's IEEE steps in order.
        """
        m = self.m
        out = np.empty((3, m))
        for j, (pair, kind) in enumerate(self.segments):
            if exact is not None and not exact[j]:
                continue
            end = self.segments[j + 1][0] if j + 1 < len(self.segments) else m
            if kind == 1:
                window = self.x[:, self.first[pair]:self.carried + pair + 1]
                out[:, pair] = [math.fsum(row) for row in window.tolist()]
                base = out[:, pair]
                pair += 1
            else:
                base = np.zeros(3) if kind == 0 else self.base
            if pair >= end:
                continue
            terms, start = self._terms(pair, end)
            running = np.cumsum(np.concatenate((base[:, None], terms), axis=1), axis=1)
            out[:, pair:end] = running[:, start[1:]]
        if m and (exact is None or exact[self.segment_of[-1]]):
            self.last_sums = out[:, -1].copy()
        if exact is None:
            self.speed_sums = out[0]
        return out

    def fast_sums(self) -> tuple[np.ndarray, np.ndarray]:
        """(window sums (3, m) from prefix sums, a bound of their distance from the
        monitor's running sums (3, m)).

        The prefix difference is within gamma_k (sum|x| of both prefixes) of the exact
        window sum (Higham's bound for recursive summation). The monitor's running sum
        is within u sum|S| over its steps since its last restart: at most 3 n + 1 steps
        (it re-sums once it has popped more than the n pairs it holds, and has then added
        at most 2 n), each |S| at most the largest window sum since the restart: the
        speeds' (their sum: they are >= 0) or the count of pairs (|cos|, |sin| <= 1).
        """
        u = _EPS / 2.0
        prefix = np.zeros((3, self.x.shape[1] + 1))
        np.cumsum(self.x, axis=1, out=prefix[:, 1:])
        end = np.arange(self.carried + 1, self.carried + self.m + 1)
        sums = prefix[:, end] - prefix[:, self.first]
        # sum|x|: the speeds are >= 0 (their prefix is it), |cos|, |sin| <= 1 (a count)
        steps = end.astype(float)
        gamma = steps * u / (1.0 - steps * u) * (1.0 + 1e-9)
        count = self.count.astype(float)
        self.speed_sums = sums[0]
        held = float(max(self.state.peak, int(self.count.max()) if self.m else 0))
        largest = max(self.state.peak_speed, float(sums[0].max(initial=0.0)))
        steps_of_monitor = (3.0 * count + 2.0) * u * (1.0 + 1e-6)
        # speeds are >= 0 (their prefix is their sum|x|); |cos|, |sin| <= 1 (a count)
        speed = (gamma * (prefix[0, end] + prefix[0, self.first])
                 + steps_of_monitor * largest + u * sums[0])
        trig = (gamma * (steps + self.first) + steps_of_monitor * held
                + u * np.abs(sums[1:]))
        return sums, np.vstack((speed, trig))

    def commit(self) -> None:
        """Carry the window on after the block's last pair (its exact sums computed)."""
        if self.m == 0:
            return
        sums_last = self.last_sums
        state = self.state
        last_restart = self.segments[-1][0] if len(self.segments) > 1 else -1
        state.removed = int(self.cumulative[-1] - (self.cumulative[last_restart]
                                                   if last_restart >= 0 else -state.removed))
        start = max(last_restart, 0)
        held, speed = int(self.count[start:].max()), float(self.speed_sums[start:].max())
        if last_restart < 0:
            held, speed = max(held, state.peak), max(speed, state.peak_speed)
        state.peak, state.peak_speed = held, speed
        state.time = self.t[self.first[-1]:]
        state.values = self.x[:, self.first[-1]:]
        state.total = np.array(sums_last, dtype=float)


def exact_averages(time: np.ndarray, sums: np.ndarray, count: np.ndarray,
                   speed_factor: float | SpeedSectors) -> Averages:
    """The monitor's averages from its running sums, bit for bit (math's hypot, log and
    atan2, which numpy's vectorised versions do not match in the last bit)."""
    mean = sums / count
    resultant = _map(math.hypot, mean[1], mean[2])
    # R <= 0: the directions cancel, no mean direction (sigma pi, no log taken)
    spread = -2.0 * _map(math.log, np.where(resultant > 0.0, np.minimum(resultant, 1.0), 1.0))
    sigma = np.where(spread > 1e-14, np.sqrt(np.maximum(spread, 0.0)), 0.0)
    sigma = np.where(resultant <= 0.0, math.pi, sigma)
    angle = wrap_two_pi(_map(math.atan2, mean[2], mean[1]))
    return Averages(time, mean[0], mean[0] * _factor(speed_factor, angle), angle, sigma,
                    count)


def _factor(speed_factor: float | SpeedSectors, angle: np.ndarray):
    """V / measured speed: the monitor's (:meth:`MonitorSettings.reference_speed`)."""
    return speed_factor.at(angle) if isinstance(speed_factor, SpeedSectors) else speed_factor


def window_averages(time: np.ndarray, speed: np.ndarray, direction: np.ndarray,
                    clear: np.ndarray, window_ns: int, speed_factor: float | SpeedSectors,
                    state: WindowState) -> Averages:
    """The monitor's window averages after each new pair, bit for bit (see
    :class:`WindowPlan`); ``state`` is carried on."""
    plan = WindowPlan(time, speed, direction, clear, window_ns, state)
    sums = plan.sums()
    plan.commit()
    return exact_averages(time, sums, plan.count, speed_factor)


_LIBM_TRIG: bool | None = None


def _trig_is_libm(sample: np.ndarray) -> bool:
    """Whether numpy's cos and sin give math's values here (checked once, on a fixed
    probe of 4096 angles plus the first directions): with a vectorised implementation
    they differ in the last bit for a share of all inputs, and the probe sees that."""
    global _LIBM_TRIG
    if _LIBM_TRIG is None:
        probe = np.random.default_rng(12).uniform(0.0, TWO_PI, 4096)
        _LIBM_TRIG = (np.array_equal(np.cos(probe), _map(math.cos, probe))
                      and np.array_equal(np.sin(probe), _map(math.sin, probe)))
    return (_LIBM_TRIG and np.array_equal(np.cos(sample), _map(math.cos, sample))
            and np.array_equal(np.sin(sample), _map(math.sin, sample)))



# ---------------------------------------------------------------------------
# bounds: what the monitor's values can be, from numpy's fast arithmetic



@dataclass
class WindBounds:
    """Fast averages with intervals that hold the monitor's exact values.

    Attributes:
        wind: numpy's averages (close to the monitor's, not bit for bit).
        speed_low, speed_high: V lies in [low, high] [m/s].
        direction_error: the mean direction lies within this of ``wind``'s [rad].
        sigma_low, sigma_high: the circular deviation lies in [low, high] [rad].
        known: False where no bound holds (the directions nearly cancel).
    """

    wind: Averages
    speed_low: np.ndarray
    speed_high: np.ndarray
    direction_error: np.ndarray
    sigma_low: np.ndarray
    sigma_high: np.ndarray
    known: np.ndarray


def bounded_averages(time, sums, error, count, speed_factor: float | SpeedSectors
                     ) -> WindBounds:
    """:func:`exact_averages` with numpy, and how far from it the result can be, given
    running sums within ``error`` (3, m) of the monitor's. With factors by direction, a
    pair whose direction bound reaches a sector boundary has no bound (computed
    exactly)."""
    mean = sums / count
    mean_error = error / count + 2.0 * _EPS * np.abs(mean)
    resultant = np.hypot(mean[1], mean[2])
    r_error = mean_error[1] + mean_error[2] + 8.0 * _EPS * resultant
    r_low, r_high = resultant - r_error, resultant + r_error
    known = r_low > 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        spread_low = -2.0 * np.log(np.minimum(r_high, 1.0)) * (1.0 - 1e-12)
        spread_high = -2.0 * np.log(np.minimum(np.where(known, r_low, 1.0), 1.0)) * (
            1.0 + 1e-12)
        sigma_low = np.where(spread_low > 1e-14, np.sqrt(np.maximum(spread_low, 0.0)), 0.0)
        sigma_high = np.where(spread_high > 1e-14, np.sqrt(np.maximum(spread_high, 0.0)),
                              0.0)
        # unknown pairs are computed exactly; 0 keeps their arcs inside the bins' turns
        direction_error = np.where(known, (mean_error[1] + mean_error[2]) / r_low, 0.0)
    angle = wrap_two_pi(np.arctan2(mean[2], mean[1]))
    if isinstance(speed_factor, SpeedSectors):
        crossing = known & speed_factor.uncertain(angle, direction_error * (1.0 + 1e-9)
                                                  + 1e-13)
        known = known & ~crossing
        direction_error = np.where(crossing, 0.0, direction_error)
    factor = _factor(speed_factor, angle)
    speed = mean[0] * factor
    speed_error = (mean_error[0] * factor + 4.0 * _EPS * np.abs(speed)) + 1e-300
    # sigma_high stands for the deviation (only the bounds are used where not exact)
    wind = Averages(time, mean[0], speed, angle, sigma_high, count)
    return WindBounds(wind, speed - speed_error, speed + speed_error,
                      direction_error * (1.0 + 1e-9) + 1e-13, sigma_low * (1.0 - 1e-12),
                      sigma_high * (1.0 + 1e-12) + 1e-300, known)
