"""The monitor over blocks of messages: the same results as :class:`monitor.WindMonitor`.

:class:`VectorMonitor` takes a block's messages through :class:`.pairing.BlockPairing`,
averages the pairs (:mod:`.windows`), evaluates every stay over the arrays
(:class:`margin.MarginEvaluator`'s public batch methods, the scalar path's arithmetic
over numpy) and steps the levels:

- **STALE** at the logical time last pair + ``stale_timeout``: decided per gap between
  two pairs from the times of the checks in between (the pair's own check and the
  timer ticks that fired before it).
- **Hysteresis**: each utilisation zone (which thresholds it reaches) maps the
  previous level to the next one by :func:`monitor.next_level`, and that map is
  idempotent, so a run of samples in one zone needs one application: a Python loop
  over zone changes only.

With ``exact`` every pair's values are the monitor's; otherwise the bounds of
:mod:`.windows` and :mod:`.arcs` decide most levels, and the exact values are computed
only where they do not (see :mod:`vector`). Times are integer nanoseconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..margin import MarginEvaluator, spread_values_batch
from ..mechanics.angles import TWO_PI
from ..monitor import Level, LevelChange, MonitorSettings, StaySpec, change_reason, next_level
from .arcs import extreme_candidates, stay_bounds, zone_of
from .pairing import BlockPairing, Pairs, nanoseconds
from .windows import (
    Averages,
    WindBounds,
    WindowPlan,
    WindowState,
    bounded_averages,
    exact_averages,
    window_averages,
)


@dataclass
class StayArrays:
    """One stay's results at each pair (arrays named like :class:`monitor.StayResult`)."""

    theta: np.ndarray
    least_critical_speed: np.ndarray
    least_margin: np.ndarray
    peak_utilization: np.ndarray
    spread_assessed: np.ndarray
    spread_above_window: np.ndarray
    level: np.ndarray
    margin: dict[str, np.ndarray] | None = None  # assess_batch at the mean direction
    driving: np.ndarray | None = None  # the utilisation that drove the levels
    above: np.ndarray | None = None  # and whether the speed was above a closed window


def stay_arrays(evaluator: MarginEvaluator, wind: Averages, settings: MonitorSettings,
                with_mean: bool) -> StayArrays:
    """The margins of one stay at every average (levels filled in later; ``driving`` and
    ``above``: what drives the level by ``level_source``)."""
    theta = evaluator.theta_from_direction_batch(wind.direction_from)
    half = np.minimum(settings.spread_factor * wind.direction_sigma, math.pi)
    speed = wind.reference_speed
    if with_mean:
        mean = evaluator.assess_batch(theta, speed, half)
        arc = mean
    else:
        mean = None
        arc = evaluator.spread_batch(theta - half, 2.0 * half, speed)
    least_margin, peak, above = spread_values_batch(speed, arc)
    out = StayArrays(theta, arc["least_critical_speed"], least_margin, peak,
                     arc["spread_assessed"], above, np.zeros(len(theta), np.int8), mean)
    if settings.level_source == "least":
        out.driving, out.above = peak, above
    else:
        out.driving, out.above = mean["utilization"], mean["above_window"]
    return out


def levels_with_hysteresis(driving: np.ndarray, above: np.ndarray, restart: np.ndarray,
                           previous: Level, settings: MonitorSettings) -> np.ndarray:
    """The level after each sample (Level values, int8), as the monitor steps them.

    Args:
        driving: the utilisation that drives the levels (nan: not assessed).
        above: whether the speed lies above a closed unstable window.
        restart: True where the level starts again from STALE (first pair, after STALE).
        previous: the level before the first sample.
    """
    warn, band = settings.warn_utilization, settings.hysteresis
    zone = zone_of(driving, above, settings)
    starts = np.flatnonzero(np.concatenate(([True], zone[1:] != zone[:-1])) | restart)
    out = np.empty(len(driving), np.int8)
    bounds = np.append(starts, len(driving))
    for a, b in zip(bounds[:-1].tolist(), bounds[1:].tolist()):
        if restart[a]:
            previous = Level.STALE
        u = float(driving[a])
        previous = (Level.NOT_ASSESSED if math.isnan(u)
                    else next_level(previous, u, bool(above[a]), warn, band))
        out[a:b] = previous
    return out


def level_change_reason(evaluator: MarginEvaluator, level: Level, direction: float,
                        speed: float, driving: float, above: bool,
                        settings: MonitorSettings) -> str:
    """The monitor's reason text of a level change at one average
    (:func:`monitor.change_reason`)."""
    m = evaluator.evaluate(evaluator.theta_from_direction(direction), speed)
    return change_reason(level, driving, above, settings.level_source, speed, m.reason,
                         m.beta, m.calm)


def stale_text(settings: MonitorSettings) -> str:
    """The reason of a STALE change."""
    return f"no accepted wind for {settings.stale_timeout:g} s"



@dataclass
class BlockOutput:
    """What one block of wind messages produced.

    Attributes:
        wind: the averages at each accepted pair.
        stays: per stay (in order) its arrays, levels filled in.
        changes: every level change, in the monitor's order.
    """

    wind: Averages
    stays: list[StayArrays]
    changes: list[LevelChange]




class VectorMonitor:
    """:class:`monitor.WindMonitor` over blocks of messages (see the module docstring).

    Args:
        stays, settings: as for the monitor.
        tick_period_ns: the replay timer's period [ns] (its ticks, from the first
            message, check for STALE between pairs as the session's timer does).
        with_mean: also evaluate the margin at the mean direction at every pair
            (needed for level_source "mean" and for CSV rows).
        exact: every pair's values as the monitor's; False: only where bounds do not
            decide the level, the extremes, a level change's reason or (``bins``) the
            exceedance table's cell; elsewhere numpy's close values (level_source
            "least" only; the levels, changes, rejects and extremes are the same).
        bins: (speed bin edges [m/s], number of direction sectors) of an exceedance
            table fed from the averages, whose cells must then be exact.
    """

    def __init__(self, stays: list[StaySpec], settings: MonitorSettings, tick_period_ns: int,
                 with_mean: bool = False, exact: bool = True,
                 bins: tuple[tuple[float, ...], int] | None = None) -> None:
        self.stays = list(stays)
        self.settings = settings
        self.with_mean = with_mean or settings.level_source == "mean"
        self.exact = exact
        self.bins = None if bins is None else (np.asarray(bins[0], float), int(bins[1]))
        self.window = WindowState()
        self.pair_count = 0
        self._stale_ns = nanoseconds(settings.stale_timeout)
        self._window_ns = nanoseconds(settings.window)
        self.pairing = BlockPairing(settings, tick_period_ns)
        self._last_pair: int | None = None
        self._last_pair_tick = -1
        self.levels = {s.name: Level.STALE for s in stays}
        self.input_level = Level.STALE

    def feed(self, time: np.ndarray, sensor: np.ndarray, value: np.ndarray,
             decoded: np.ndarray) -> BlockOutput:
        """One block of wind messages in file order (see :class:`bag.arrays.WindBlock`:
        sensor 0 speed, 1 direction; undecodable ones count as messages only)."""
        if len(time) == 0:
            return self._output(np.empty(0, np.int64), [], [])
        return self._pairs(self.pairing.feed(time, sensor, value, decoded))

    def flush(self) -> BlockOutput:
        """The end of the input: the speed still waiting is paired by rule 2 with the
        latest direction (or counted unpaired), as :meth:`pairing.WindPairing.flush`."""
        pairs = self.pairing.flush()
        if len(pairs.time) == 0:
            return self._output(np.empty(0, np.int64), [], [])
        return self._pairs(pairs)

    def _pairs(self, pairs: Pairs) -> BlockOutput:
        t, speed, direction, tick = pairs
        m = len(t)
        self.pair_count += m
        none = self._last_pair is None
        previous = np.concatenate(([-1 if none else self._last_pair], t[:-1]))
        previous_tick = np.concatenate(([self._last_pair_tick], tick[:-1]))
        has_previous = np.ones(m, bool)
        has_previous[:1] = not none
        clear = has_previous & (t - previous >= self._stale_ns)
        due = previous + self._stale_ns
        tick_time = self.pairing.origin + tick * self.pairing.period
        stale = has_previous & ((t >= due) | ((tick > previous_tick) & (tick_time >= due)))
        restart = stale | ~has_previous
        if m:
            self._last_pair, self._last_pair_tick = int(t[-1]), int(tick[-1])
        if self.exact or self.with_mean:
            wind = window_averages(t, speed, direction, clear, self._window_ns,
                                   self.settings.conversion, self.window)
            results = []
            for stay in self.stays:
                arrays = stay_arrays(stay.evaluator, wind, self.settings, self.with_mean)
                arrays.level = levels_with_hysteresis(arrays.driving, arrays.above, restart,
                                                      self.levels[stay.name], self.settings)
                results.append(arrays)
        else:
            wind, results = self._bounded(t, speed, direction, clear, restart)
        changes = self._changes(wind, results, stale, restart, due)
        if m:
            self.input_level = Level.OK
        return self._output(wind, results, changes)

    def _bounded(self, t, speed, direction, clear, restart):
        """Levels and extremes from bounds, exact values only where bounds do not decide
        (and at level changes, extremes, the block's last pair): see :class:`ArcBounds`."""
        settings = self.settings
        plan = WindowPlan(t, speed, direction, clear, self._window_ns, self.window)
        m = plan.m
        sums, error = plan.fast_sums()
        wb = bounded_averages(t, sums, error, plan.count, settings.conversion)
        wind = wb.wind
        need = ~wb.known
        need[-1:] = True  # the window carried on needs the monitor's own sums
        if self.bins is not None:
            need |= self._bin_unsure(wb)
        bounds = [stay_bounds(stay.evaluator, wb, settings) for stay in self.stays]
        for b in bounds:
            need |= ~b.certain | extreme_candidates(b)
        results = [StayArrays(np.full(m, np.nan), np.full(m, np.nan), np.full(m, np.nan),
                              np.full(m, np.nan), np.zeros(m, bool), b.above.copy(),
                              np.zeros(m, np.int8), driving=b.driving.copy(),
                              above=b.above.copy()) for b in bounds]
        known = np.zeros(m, bool)
        self._exact_at(plan, np.flatnonzero(need), wind, results, known)
        for stay, arrays in zip(self.stays, results):
            arrays.level = levels_with_hysteresis(arrays.driving, arrays.above, restart,
                                                  self.levels[stay.name], settings)
        # a change's reason quotes the exact utilisation and speed
        moved = restart.copy()
        for stay, arrays in zip(self.stays, results):
            prior = np.concatenate(([self.levels[stay.name]], arrays.level[:-1]))
            moved |= arrays.level != np.where(restart, Level.STALE, prior)
        self._exact_at(plan, np.flatnonzero(moved & ~known), wind, results, known)
        plan.commit()
        return wind, results

    def _bin_unsure(self, wb: WindBounds) -> np.ndarray:
        """Pairs whose exceedance-table cell (sector, speed bin) bounds do not decide."""
        edges, sectors = self.bins
        width = TWO_PI / sectors
        low = np.searchsorted(edges, wb.speed_low, side="right")
        high = np.searchsorted(edges, wb.speed_high, side="right")
        d = wb.wind.direction_from / width + 0.5
        e = wb.direction_error / width
        return (low != high) | (np.floor(d - e) != np.floor(d + e))

    def _exact_at(self, plan: WindowPlan, index: np.ndarray, wind: Averages,
                  results: list[StayArrays], known: np.ndarray) -> None:
        """The monitor's exact values at pairs ``index``, written into ``wind`` and
        ``results`` (the segments holding them are re-summed as the monitor sums)."""
        if len(index) == 0:
            return
        segments = np.zeros(len(plan.segments), bool)
        segments[plan.segment_of[index]] = True
        sums = plan.sums(segments)
        exact = exact_averages(wind.time[index], sums[:, index], plan.count[index],
                               self.settings.conversion)
        for name in ("measured_speed", "reference_speed", "direction_from",
                     "direction_sigma"):
            getattr(wind, name)[index] = getattr(exact, name)
        for stay, arrays in zip(self.stays, results):
            one = stay_arrays(stay.evaluator, exact, self.settings, False)
            for name in ("theta", "least_critical_speed", "least_margin",
                         "peak_utilization", "spread_assessed", "spread_above_window",
                         "driving", "above"):
                getattr(arrays, name)[index] = getattr(one, name)
        known[index] = True

    def _changes(self, wind: Averages, results: list[StayArrays], stale, restart,
                 due) -> list[LevelChange]:
        """The level changes of the block's pairs, in the order the monitor makes them."""
        before = []
        for arrays, stay in zip(results, self.stays):
            prior = np.concatenate(([self.levels[stay.name]], arrays.level[:-1]))
            before.append(np.where(restart, Level.STALE, prior))
        moved = [arrays.level != b for arrays, b in zip(results, before)]
        where = np.flatnonzero(restart | np.logical_or.reduce(moved) if moved else restart)
        text = stale_text(self.settings)
        changes = []
        for i in where.tolist():
            t = int(wind.time[i])
            if stale[i]:
                d = int(due[i])
                changes.append(LevelChange(d, "anemometer", Level.OK, Level.STALE, text))
                for stay, arrays in zip(self.stays, results):
                    prior = self.levels[stay.name] if i == 0 else Level(arrays.level[i - 1])
                    changes.append(LevelChange(d, stay.name, prior, Level.STALE, text))
            if restart[i]:
                changes.append(LevelChange(t, "anemometer", Level.STALE, Level.OK,
                                           "wind input receiving"))
            for stay, arrays, b, mv in zip(self.stays, results, before, moved):
                if mv[i]:
                    level = Level(arrays.level[i])
                    reason = level_change_reason(
                        stay.evaluator, level, float(wind.direction_from[i]),
                        float(wind.reference_speed[i]), float(arrays.driving[i]),
                        bool(arrays.above[i]), self.settings)
                    changes.append(LevelChange(t, stay.name, Level(b[i]), level, reason))
        for stay, arrays in zip(self.stays, results):
            if len(arrays.level):
                self.levels[stay.name] = Level(arrays.level[-1])
        return changes

    def _output(self, wind, results, changes) -> BlockOutput:
        if not isinstance(wind, Averages):
            empty = np.empty(0)
            wind = Averages(wind, empty, empty, empty, empty, np.empty(0, np.int64))
        return BlockOutput(wind, results, changes)

    def finish(self, end_check_ns: int) -> tuple[list[LevelChange], bool]:
        """The STALE still due at the end: (changes, whether the final check at
        ``end_check_ns`` made them, rather than a timer tick before it)."""
        if self._last_pair is None:
            return [], False
        due = self._last_pair + self._stale_ns
        pairing = self.pairing
        last_tick = (pairing.time_max - pairing.origin) // pairing.period
        by_tick = (last_tick > self._last_pair_tick
                   and pairing.origin + last_tick * pairing.period >= due)
        if not by_tick and end_check_ns < due:
            return [], False
        text = stale_text(self.settings)
        changes = [LevelChange(due, "anemometer", Level.OK, Level.STALE, text)]
        for name, level in self.levels.items():
            changes.append(LevelChange(due, name, level, Level.STALE, text))
            self.levels[name] = Level.STALE
        self.input_level = Level.STALE
        return changes, not by_tick
