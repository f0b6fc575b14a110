"""Streaming input of one accelerometer: stamped samples in, analysis windows out.

For a node that feeds raw Imu samples as they arrive (e.g. 100 Hz) and analyses windows
of hours in batches. Per sample the work is O(1) and allocation free: validate, add to
the running sums of the current output bin, and when the bin is complete store its mean
in a ring buffer. Windows are copies of the ring buffer, handed out every ``step``
seconds once ``window`` seconds are held.

Each sample is checked, in this order, and a rejected one is counted by reason and
dropped (nothing ever raises on bad data; mirrors the wind validation of
:mod:`cable_gallop_ros.monitor`):

- ``not_finite``: a NaN or infinite component;
- ``above_limit``: a component beyond +/- ``max_abs`` [m/s^2] (absurd for a cable);
- ``out_of_order``: a stamp earlier than the previous accepted one;
- ``duplicate``: the same stamp again;
- ``rate_high``: closer than a quarter of the nominal period to the previous sample
  (timestamp jitter of up to +/- 25 % of the period leaves at least half of it).

Bins by timestamp. Output bin k holds the samples stamped in [t0 - T/2 + k T_out,
t0 - T/2 + (k + 1) T_out) (t0 the first sample, T the nominal input period, T_out the
output period): its edges lie halfway between nominal samples, so a stamp off by up to
+/- 25 % of T still lands in its own bin (with edges on the samples themselves, +/- 50 ms
of jitter on a 2 Hz sensor left 1186 of 21600 bins of 3 h empty and the window was
withheld). On a regular stream the bins are those of edges on the samples.

Events that are not rejections. Output bins with no sample are empty. A run of empty bins
no longer than ``max_gap`` (a short dropout) is filled by linear interpolation when a
window is cut, and counted ``missing``; a longer one (a ``gap``) is masked: the window
carries ``valid`` False there and the analysis skips it (spectra of the segments that
avoid it, correlations of the sample pairs on either side). A silence longer than
``max_gap_fraction`` of the window (and than ``max_gap``) restarts the window: the held
samples are dropped and filling starts again (``restarts``; the longest such silence is
kept for the reason a caller gives when no window comes). A window is withheld (counted
as ``windows_rejected`` by reason) when more than ``max_missing`` of its bins were
interpolated (``too_many_missing``), when more than ``max_gap_fraction`` of them are
masked (``gaps``), or when its measured input rate over the bins it holds differs from
``rate`` by more than ``rate_tolerance`` (``wrong_rate``).

Decimation: output bins are 1/``output_rate`` long and hold the mean of their samples
(a boxcar: its nulls fall on the multiples of the output rate, so what would alias onto
the low cable frequencies is suppressed; the droop at f is sinc(f / output_rate), 2.4 %
at 0.24 Hz for a 2 Hz output). Times are integer nanoseconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..sensors.accelerometer import REJECT_REASONS, WINDOW_REJECT_REASONS

NS_PER_S = 1_000_000_000


_AXES = {"a1": 0, "a2": 1, "a3": 2}


def parse_axis_map(axis_map: tuple[str, str, str]) -> np.ndarray:
    """3 x 3 signed permutation R with sensor = R @ (a1, a2, a3) components.

    ``axis_map`` names, for the sensor's x, y and z axes, the local direction each one
    points along: "+a1" (cable axis, towards the upper anchorage), "+a2" (in plane,
    normal to the axis), "+a3" (out of plane), or the same with "-".

    Raises:
        InputError: if the entries are not a signed permutation of a1, a2, a3.
    """
    if len(axis_map) != 3:
        raise InputError("axis_map needs three entries (sensor x, y, z)")
    rotation = np.zeros((3, 3))
    for row, item in enumerate(axis_map):
        text = str(item).strip()
        sign = -1.0 if text.startswith("-") else 1.0
        name = text.lstrip("+-")
        if name not in _AXES:
            raise InputError(f"axis_map entry {item!r}: use +a1, -a1, +a2, -a2, +a3 or -a3")
        rotation[row, _AXES[name]] = sign
    if not np.allclose(np.abs(rotation).sum(axis=0), 1.0):
        raise InputError(f"axis_map {axis_map!r} must use each of a1, a2, a3 once")
    return rotation


@dataclass(frozen=True)
class AccumulatorSettings:
    """Behaviour of :class:`SensorAccumulator`.

    Attributes:
        rate: nominal input rate [Hz].
        output_rate: rate of the analysis samples [Hz] (the input rate must be a
            multiple of it within tolerance; equal rates mean no decimation).
        window: window length [s]; step: time between windows [s].
        max_abs: largest plausible |acceleration| per axis [m/s^2].
        max_gap: a run of empty bins longer than this is a gap, masked rather than
            interpolated [s].
        max_missing: largest fraction of interpolated bins in a window [-].
        rate_tolerance: largest relative deviation of the measured input rate [-].
        max_gap_fraction: largest fraction of a window's bins in gaps; a silence longer
            than this fraction of the window restarts it [-].
    """

    rate: float = 100.0
    output_rate: float = 2.0
    window: float = 10800.0
    step: float = 600.0
    max_abs: float = 50.0
    max_gap: float = 5.0
    max_missing: float = 0.01
    rate_tolerance: float = 0.05
    max_gap_fraction: float = 0.1

    def __post_init__(self) -> None:
        problems = []
        if not (math.isfinite(self.rate) and 0.0 < self.rate <= 10000.0):
            problems.append("rate must lie in (0, 10000] Hz")
        if not (math.isfinite(self.output_rate) and 0.0 < self.output_rate <= self.rate):
            problems.append("output_rate must lie in (0, rate]")
        if not (math.isfinite(self.window) and self.window * self.output_rate >= 16):
            problems.append("window must hold at least 16 output samples")
        if not (math.isfinite(self.step) and 0.0 < self.step):
            problems.append("step must be > 0 s")
        if not (self.max_abs > 0.0 and self.max_gap > 0.0):
            problems.append("max_abs and max_gap must be > 0")
        if not (0.0 <= self.max_missing < 1.0 and 0.0 < self.rate_tolerance < 1.0):
            problems.append("max_missing must lie in [0, 1), rate_tolerance in (0, 1)")
        if not 0.0 <= self.max_gap_fraction <= 0.5:
            problems.append("max_gap_fraction must lie in [0, 0.5]")
        if problems:
            raise InputError("; ".join(problems))

    @property
    def restart_gap(self) -> float:
        """A silence longer than this restarts the window [s]."""
        return max(self.max_gap, self.max_gap_fraction * self.window)


@dataclass
class SensorStatistics:
    """Counters of one accelerometer input (for diagnostics)."""

    accepted: int = 0
    rejected: dict[str, int] = field(default_factory=lambda: dict.fromkeys(REJECT_REASONS, 0))
    gaps: int = 0
    missing_bins: int = 0
    windows: int = 0
    windows_rejected: dict[str, int] = field(
        default_factory=lambda: dict.fromkeys(WINDOW_REJECT_REASONS, 0))
    last_reject_reason: str = ""
    last_reject_ns: int | None = None
    #: silences that restarted the window, the longest of them [s] and the stamp of
    #: the sample before it [ns] (None before the first).
    restarts: int = 0
    longest_restart_gap: float = 0.0
    longest_restart_ns: int | None = None
    #: the longest stretch of bins filled without a restart so far [s].
    longest_run: float = 0.0

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())


@dataclass(frozen=True)
class SensorWindow:
    """One analysis window.

    Attributes:
        start_ns: time of the first output sample [ns]; rate: output rate [Hz].
        samples: uniformly spaced output samples [m/s^2], shape (3, n), sensor axes (nan
            in gaps).
        missing: output bins filled by interpolation; input_rate: measured input rate [Hz]
            over the bins outside gaps.
        valid: per output sample, False in a gap (masked); None: no gap.
    """

    start_ns: int
    rate: float
    samples: np.ndarray
    missing: int
    input_rate: float
    valid: np.ndarray | None = None

    @property
    def gap_bins(self) -> int:
        """Output samples in gaps."""
        return 0 if self.valid is None else int(np.count_nonzero(~self.valid))

    @property
    def end_ns(self) -> int:
        """Time just after the last output sample [ns]."""
        return self.start_ns + int(round(self.samples.shape[1] / self.rate * NS_PER_S))


class SensorAccumulator:
    """Validates one accelerometer's samples and cuts analysis windows (see module doc)."""

    def __init__(self, settings: AccumulatorSettings) -> None:
        self.settings = settings
        self.stats = SensorStatistics()
        self._bin_ns = NS_PER_S / settings.output_rate
        self._half_input_ns = 0.5 * NS_PER_S / settings.rate  # bin edges between samples
        self._min_dt = int(0.25 * NS_PER_S / settings.rate)
        self._gap_ns = int(settings.restart_gap * NS_PER_S)
        self._gap_bins = int(math.floor(settings.max_gap * settings.output_rate + 1e-9))
        self._size = int(round(settings.window * settings.output_rate))
        self._step_bins = max(1, int(round(settings.step * settings.output_rate)))
        self._ring = np.empty((self._size, 3))
        self._counts = np.zeros(self._size, dtype=np.int32)
        self._last_ns: int | None = None
        self._restart()

    def _restart(self) -> None:
        self._origin: int | None = None  # start of bin 0 [ns]
        self._bin = 0  # index of the open bin from the origin
        self._sx = self._sy = self._sz = 0.0
        self._n = 0
        self._filled = 0  # bins closed since the origin
        self._since_window = 0

    def _note_restart(self, last_ns: int, silence_ns: int) -> None:
        stats = self.stats
        stats.restarts += 1
        stats.longest_run = max(stats.longest_run, self._filled / self.settings.output_rate)
        if silence_ns / NS_PER_S > stats.longest_restart_gap:
            stats.longest_restart_gap = silence_ns / NS_PER_S
            stats.longest_restart_ns = last_ns

    @property
    def run(self) -> float:
        """Seconds of bins filled since the window (re)started [s]."""
        return self._filled / self.settings.output_rate

    def _reject(self, t_ns: int, reason: str) -> None:
        self.stats.rejected[reason] += 1
        self.stats.last_reject_reason = reason
        self.stats.last_reject_ns = t_ns

    def add(self, t_ns: int, x: float, y: float, z: float) -> SensorWindow | None:
        """Feed one sample (sensor axes, m/s^2); returns a window when one is due."""
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
            self._reject(t_ns, "not_finite")
            return None
        limit = self.settings.max_abs
        if abs(x) > limit or abs(y) > limit or abs(z) > limit:
            self._reject(t_ns, "above_limit")
            return None
        last = self._last_ns
        if last is not None:
            if t_ns < last:
                self._reject(t_ns, "out_of_order")
                return None
            if t_ns == last:
                self._reject(t_ns, "duplicate")
                return None
            if t_ns - last < self._min_dt:
                self._reject(t_ns, "rate_high")
                return None
            silence = t_ns - last
            if silence > self._gap_bins * self._bin_ns:
                self.stats.gaps += 1
            if silence > self._gap_ns:
                self._note_restart(last, silence)
                self._restart()
        self._last_ns = t_ns
        self.stats.accepted += 1
        if self._origin is None:
            self._origin = t_ns
        index = int((t_ns - self._origin + self._half_input_ns) // self._bin_ns)
        window = None
        while index > self._bin:  # close the open bin and any empty ones after it
            window = self._close_bin() or window
        self._sx += x
        self._sy += y
        self._sz += z
        self._n += 1
        return window

    def add_batch(self, t_ns: np.ndarray, xyz: np.ndarray) -> list[SensorWindow]:
        """Feed many samples ((k,) stamps, (k, 3) values); the windows that fell due."""
        return [window for _, window in self.add_block(t_ns, xyz)]

    def add_block(self, t_ns: np.ndarray, xyz: np.ndarray) -> list[tuple[int, SensorWindow]]:
        """Feed many samples in order, bit for bit as :meth:`add` one by one: (index of the
        sample that made it due, window) of each window that fell due.

        A block of plain samples (finite, within ``max_abs``, spaced by at least the
        shortest accepted interval and by less than a gap) is binned as arrays: each bin's
        sums run in sample order from the open bin's partial sums (a running sum along a
        row, the order of :meth:`add`'s additions), and only the bins are closed in Python.
        Any other block goes sample by sample."""
        t = np.asarray(t_ns, dtype=np.int64)
        values = np.asarray(xyz, dtype=float)
        if len(t) and self._plain(t, values):
            return self._add_plain(t, values)
        out = []
        for k, (stamp, (x, y, z)) in enumerate(zip(t.tolist(), values.tolist())):
            window = self.add(stamp, x, y, z)
            if window is not None:
                out.append((k, window))
        return out

    def _plain(self, t: np.ndarray, values: np.ndarray) -> bool:
        """Whether every sample of the block would be accepted without a gap or restart."""
        if not (np.isfinite(values).all() and np.abs(values).max() <= self.settings.max_abs):
            return False
        steps = np.diff(t) if self._last_ns is None else np.diff(t, prepend=self._last_ns)
        longest = min(self._gap_bins * self._bin_ns, self._gap_ns)
        return bool(len(steps) == 0 or (steps.min() >= max(self._min_dt, 1)
                                        and steps.max() <= longest))

    def _add_plain(self, t: np.ndarray, values: np.ndarray) -> list[tuple[int, SensorWindow]]:
        if self._origin is None:
            self._origin = int(t[0])
        self._last_ns = int(t[-1])
        self.stats.accepted += len(t)
        index = ((t - self._origin) + self._half_input_ns) // self._bin_ns
        starts = np.flatnonzero(np.diff(index, prepend=index[0] - 1))
        lengths = np.diff(starts, append=len(t))
        # One row per bin touched: the open bin's partial sums (or 0.0) then its samples,
        # zero-padded (adding +0.0 changes no sum that started from +0.0).
        rows = np.zeros((3, len(starts), int(lengths.max()) + 1))
        group = np.repeat(np.arange(len(starts)), lengths)
        rank = np.arange(len(t)) - starts[group] + 1
        rows[:, group, rank] = values.T
        continuing = int(index[0]) == self._bin
        if continuing:
            rows[:, 0, 0] = (self._sx, self._sy, self._sz)
        sums = np.cumsum(rows, axis=2)[:, :, -1].T.tolist()
        out = []
        for g, (first, length, bin_index) in enumerate(zip(
                starts.tolist(), lengths.tolist(), index[starts].astype(np.int64).tolist())):
            window = None
            while bin_index > self._bin:
                window = self._close_bin() or window
            if window is not None:
                out.append((first, window))
            self._sx, self._sy, self._sz = sums[g]
            self._n = (self._n if g == 0 and continuing else 0) + length
        return out

    def _close_bin(self) -> SensorWindow | None:
        slot = self._filled % self._size
        if self._n:
            self._ring[slot] = (self._sx / self._n, self._sy / self._n, self._sz / self._n)
        else:
            self._ring[slot] = math.nan
            self.stats.missing_bins += 1
        self._counts[slot] = self._n
        self._sx = self._sy = self._sz = 0.0
        self._n = 0
        self._bin += 1
        self._filled += 1
        self._since_window += 1
        if self._filled >= self._size and self._since_window >= self._step_bins:
            self._since_window = 0
            return self._cut()
        return None

    def _cut(self) -> SensorWindow | None:
        s = self.settings
        first = self._filled - self._size
        order = (np.arange(self._size) + first) % self._size
        samples = self._ring[order].T.copy()
        counts = self._counts[order]
        empty = counts == 0
        valid = None
        if empty.any():
            gap = _long_runs(empty, self._gap_bins)
            if gap.any():
                valid = ~gap
                if np.count_nonzero(gap) > s.max_gap_fraction * self._size:
                    self.stats.windows_rejected["gaps"] += 1
                    return None
            empty &= ~gap
        missing = int(np.count_nonzero(empty))
        if missing > s.max_missing * self._size:
            self.stats.windows_rejected["too_many_missing"] += 1
            return None
        held = self._size if valid is None else int(np.count_nonzero(valid))
        input_rate = float(counts.sum()) / (held / s.output_rate)
        if abs(input_rate / s.rate - 1.0) > s.rate_tolerance:
            self.stats.windows_rejected["wrong_rate"] += 1
            return None
        if missing:
            good = counts > 0
            k = np.arange(self._size)
            for axis in range(3):
                samples[axis, empty] = np.interp(k[empty], k[good], samples[axis, good])
        self.stats.windows += 1
        self.stats.longest_run = max(self.stats.longest_run, self.run)
        start = self._origin + int(round(first * self._bin_ns))
        return SensorWindow(start, s.output_rate, samples, missing, input_rate, valid)


def _long_runs(flags: np.ndarray, longest: int) -> np.ndarray:
    """True where ``flags`` is True in a run of more than ``longest`` items."""
    edges = np.diff(np.concatenate([[0], flags.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    out = np.zeros(len(flags), dtype=bool)
    for a, b in zip(starts, ends):
        if b - a > longest:
            out[a:b] = True
    return out


def _duration(seconds: float) -> str:
    """3 h, 20 min or 45 s, as a window length reads best."""
    for unit, size in (("h", 3600.0), ("min", 60.0)):
        if seconds >= size and abs(seconds / size - round(seconds / size)) < 1e-9:
            return f"{round(seconds / size)} {unit}"
    return f"{seconds:g} s"


def _stamp(t_ns: int) -> str:
    """UTC date and time of a stamp [ns]."""
    import datetime

    when = datetime.datetime.fromtimestamp(t_ns / NS_PER_S, tz=datetime.timezone.utc)
    return when.strftime("%Y-%m-%d %H:%M:%S UTC")


def fitting_window(seconds: float) -> float:
    """A round window length [s] no longer than ``seconds``: whole 10 min from 20 min
    on, whole minutes from 2 min, else whole seconds."""
    for size, least in ((600.0, 1200.0), (60.0, 120.0)):
        if seconds >= least:
            return math.floor(seconds / size) * size
    return float(math.floor(seconds))


def no_window_reason(stats: SensorStatistics, settings: AccumulatorSettings, run: float,
                     first_ns: int | None = None, option: str = "--window") -> str:
    """Why an accelerometer gave no analysis window, and what would give one.

    Args:
        stats: the accumulator's counters; settings: its settings.
        run: seconds of bins filled since the last restart (:attr:`SensorAccumulator.run`).
        first_ns: stamp of the record's first sample [ns] (the gap's offset is given
            from it), or None.
        option: how to name the window setting in the fix (``--window`` for identify,
            ``accelerometer.window`` for the node).
    """
    window = _duration(settings.window)
    if stats.accepted == 0:
        rejected = ", ".join(f"{n} {why}" for why, n in stats.rejected.items() if n)
        return f"no sample accepted ({rejected or 'none received'})"
    longest = max(stats.longest_run, run)
    if stats.restarts and longest < settings.window:
        gap, at = stats.longest_restart_gap, stats.longest_restart_ns
        where = "" if at is None else f" at {_stamp(at)}"
        if at is not None and first_ns is not None:
            where += f" ({(at - first_ns) / 3.6e12:.2f} h into the record)"
        fits = fitting_window(longest)
        fix = (f"try {option} {fits:g}" if fits * settings.output_rate >= 16
               else "no stretch between them is long enough for a window")
        return (f"a {gap:.0f} s gap{where} restarted the {window} window (a silence over "
                f"{settings.restart_gap:g} s, {100 * settings.max_gap_fraction:g} % of the "
                f"window, does; {stats.restarts} such gap(s)); the longest stretch without "
                f"one is {longest:.0f} s: {fix}")
    withheld = stats.windows_rejected
    parts = []
    if withheld["gaps"]:
        parts.append(f"{withheld['gaps']} for gaps over {100 * settings.max_gap_fraction:g} "
                     "% of the window")
    if withheld["too_many_missing"]:
        parts.append(f"{withheld['too_many_missing']} for more than "
                     f"{100 * settings.max_missing:g} % of their bins empty "
                     f"({stats.missing_bins} empty bins in all)")
    if withheld["wrong_rate"]:
        parts.append(f"{withheld['wrong_rate']} for a measured input rate more than "
                     f"{100 * settings.rate_tolerance:g} % off the nominal {settings.rate:g} Hz")
    if parts:
        return (f"every {window} window was withheld: {'; '.join(parts)} (a shorter "
                f"{option} between the dropouts, or a nominal rate that matches the sensor)")
    return (f"no full {window} window of valid samples (the longest stretch is "
            f"{longest:.0f} s): try {option} {fitting_window(longest):g}")
