"""Streaming accelerometer input: validation, decimation, windows, never raising."""

import math

import numpy as np
import pytest

from cable_gallop_ros.errors import InputError
from cable_gallop_ros.vibration.accumulator import AccumulatorSettings, SensorAccumulator

NS = 1_000_000_000
T0 = 1_767_225_600 * NS


def _stream(seconds, rate=100.0, start=T0):
    t = start + np.round(np.arange(int(seconds * rate)) * NS / rate).astype(np.int64)
    phase = 2.0 * math.pi * 0.1 * (t - T0) / NS
    xyz = np.stack([np.sin(phase), np.cos(phase), 0.5 + 0 * phase], axis=1)
    return t, xyz


def test_clean_stream_gives_decimated_windows_on_time():
    s = AccumulatorSettings(rate=100.0, output_rate=2.0, window=60.0, step=30.0)
    acc = SensorAccumulator(s)
    t, xyz = _stream(151.0)
    windows = acc.add_batch(t, xyz)
    assert [w.start_ns for w in windows] == [T0, T0 + 30 * NS, T0 + 60 * NS, T0 + 90 * NS]
    w = windows[0]
    assert w.samples.shape == (3, 120) and w.rate == 2.0 and w.missing == 0
    assert w.input_rate == pytest.approx(100.0)
    expected = xyz[:6000].reshape(120, 50, 3).mean(axis=1).T  # boxcar bins of 0.5 s
    np.testing.assert_allclose(w.samples, expected, rtol=1e-12, atol=1e-12)
    assert acc.stats.accepted == len(t) and acc.stats.rejected_total == 0


def test_bad_samples_are_counted_by_reason_and_dropped():
    s = AccumulatorSettings(rate=100.0, output_rate=2.0, window=20.0, step=20.0)
    acc = SensorAccumulator(s)
    t, xyz = _stream(10.0)
    for k in range(200):
        acc.add(int(t[k]), *xyz[k])
    base = int(t[199])
    bad = [(base + 10_000_000, math.nan, 0.0, 0.0, "not_finite"),
           (base + 10_000_000, 0.0, math.inf, 0.0, "not_finite"),
           (base + 10_000_000, 0.0, 0.0, 1e6, "above_limit"),
           (base - 5_000_000, 0.0, 0.0, 0.0, "out_of_order"),
           (base, 0.0, 0.0, 0.0, "duplicate"),
           (base + 1_000_000, 0.0, 0.0, 0.0, "rate_high")]
    for t_ns, x, y, z, _ in bad:
        assert acc.add(t_ns, x, y, z) is None
    for reason in ("not_finite", "above_limit", "out_of_order", "duplicate", "rate_high"):
        assert acc.stats.rejected[reason] == sum(b[4] == reason for b in bad)
    assert acc.stats.last_reject_reason == "rate_high"
    assert acc.stats.accepted == 200


def test_gap_restarts_and_short_dropouts_are_interpolated():
    s = AccumulatorSettings(rate=100.0, output_rate=2.0, window=30.0, step=30.0, max_gap=5.0,
                            max_missing=0.05)
    acc = SensorAccumulator(s)
    t, xyz = _stream(100.0)
    keep = ~((t >= T0 + 10 * NS) & (t < T0 + 17 * NS))  # 7 s silence: a gap
    keep &= ~((t >= T0 + 40 * NS) & (t < T0 + 41 * NS))  # 1 s dropout: 2 empty bins
    windows = acc.add_batch(t[keep], xyz[keep])
    assert acc.stats.gaps == 1
    assert windows[0].start_ns == T0 + 17 * NS  # the window starts after the gap
    assert windows[0].missing == 2 and acc.stats.missing_bins == 2
    assert np.all(np.isfinite(windows[0].samples))


def test_a_wrong_rate_window_is_not_handed_out():
    s = AccumulatorSettings(rate=100.0, output_rate=2.0, window=20.0, step=20.0)
    acc = SensorAccumulator(s)
    t, xyz = _stream(45.0, rate=50.0)
    assert acc.add_batch(t, xyz) == []
    assert acc.stats.windows_rejected["wrong_rate"] == 2
    assert acc.stats.rejected_total == 0


def test_settings_are_validated():
    with pytest.raises(InputError, match="rate must lie in"):
        AccumulatorSettings(rate=0.0)
    with pytest.raises(InputError, match="output_rate must lie in"):
        AccumulatorSettings(rate=10.0, output_rate=20.0)


def test_too_many_missing_bins_reject_the_window():
    s = AccumulatorSettings(rate=100.0, output_rate=2.0, window=30.0, step=30.0, max_gap=5.0)
    acc = SensorAccumulator(s)
    t, xyz = _stream(31.0)
    keep = ~((t >= T0 + 10 * NS) & (t < T0 + 12 * NS))  # 2 s: 4 of 60 bins empty
    assert acc.add_batch(t[keep], xyz[keep]) == []
    assert acc.stats.windows_rejected["too_many_missing"] == 1


def _one_by_one(acc, t, xyz):
    out = []
    for k, (stamp, (x, y, z)) in enumerate(zip(t.tolist(), xyz.tolist())):
        window = acc.add(stamp, x, y, z)
        if window is not None:
            out.append((k, window))
    return out


def _same(a, b):
    """Two accumulators' windows and state, bit for bit."""
    (wa, sa), (wb, sb) = a, b
    assert [k for k, _ in wa] == [k for k, _ in wb]
    for (_, x), (_, y) in zip(wa, wb):
        assert (x.start_ns, x.rate, x.missing, x.input_rate) == (
            y.start_ns, y.rate, y.missing, y.input_rate)
        assert x.samples.tobytes() == y.samples.tobytes()
        assert (x.valid is None) == (y.valid is None)
        if x.valid is not None:
            assert (x.valid == y.valid).all()
    assert sa.stats == sb.stats
    assert (sa._sx, sa._sy, sa._sz, sa._n, sa._bin, sa._filled) == (
        sb._sx, sb._sy, sb._sz, sb._n, sb._bin, sb._filled)


@pytest.mark.parametrize("case", ["regular", "jitter", "bad samples and gaps"])
def test_blocks_give_what_samples_one_by_one_give(case):
    """add_block on blocks of random sizes (the plain ones binned as arrays, the others
    sample by sample) against add() one sample at a time: the same windows at the same
    samples, the same ring, sums and counters, bit for bit."""
    rng = np.random.default_rng(11)
    s = AccumulatorSettings(rate=100.0, output_rate=2.0, window=60.0, step=20.0, max_gap=5.0)
    t, xyz = _stream(400.0)
    xyz = xyz + rng.normal(0.0, 0.3, xyz.shape)  # sums that round differently by order
    if case == "jitter":
        t = t + rng.integers(-2_000_000, 2_000_000, len(t))
    if case == "bad samples and gaps":
        xyz[rng.choice(len(t), 40, replace=False), 1] = np.nan
        xyz[rng.choice(len(t), 10, replace=False), 2] = 1e9
        keep = np.ones(len(t), bool)
        keep[12_000:12_300] = False  # 3 s: a gap within the window
        keep[25_000:27_000] = False  # 20 s: a restart
        t[5000] = t[4999]  # a duplicate
        t, xyz = t[keep], xyz[keep]
    single = SensorAccumulator(s)
    expected = _one_by_one(single, t, xyz)
    blocked, found, start = SensorAccumulator(s), [], 0
    while start < len(t):
        stop = min(len(t), start + int(rng.integers(1, 400)))
        found += [(start + k, w) for k, w in blocked.add_block(t[start:stop], xyz[start:stop])]
        start = stop
    assert len(expected) >= 10
    _same((expected, single), (found, blocked))
