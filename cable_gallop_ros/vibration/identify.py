"""Natural frequencies and damping ratios of a stay from its ambient acceleration.

Input: one window of uniformly sampled acceleration along the in-plane (a2) and
out-of-plane (a3) directions at the sensor, optionally with gaps (samples marked not
valid, skipped), and the frequencies the model expects (which only place the search
bands). Each in-plane mode is sought in the a2 signal, each out-of-plane mode in the a3
signal.

Where (Welch). The window is cut into Hann-windowed segments of ``segment_duration``
with 50 % overlap, each linearly detrended; the segments that overlap a gap are left
out, and the periodograms of the others averaged (scipy's Welch PSD when there is no
gap). In a band of +/- ``band`` around the expected frequency the highest bin is the
peak; a parabola through the logarithm of the PSD at that bin and its neighbours places
it between bins. A peak must stand ``min_prominence`` times above the median PSD of its
band, else the mode is reported as not identified. A mode whose band holds no mode of
the other family takes only bins where its own direction carries at least as much power
as the other. The members of a resonant pair (v1/w2: 1.1 % apart, each inside the
other's band) are told apart by frequency instead: each band ends halfway to the
partner, the pair's expected frequencies first moved by the ratio the other modes show
(a tension change moves every frequency alike, here by more than half the pair's
spacing). A comparison of directions fails there: near the onset the lightly damped
coupled mode at v1's frequency, which the model labels v1, moves mostly out of plane, so
it would be rejected in a2 and read as w2 in a3. The Welch peak only finds and labels a
mode; its numbers come from the subspace model.

Frequency and damping (SSI-cov). Covariance-driven stochastic subspace identification
(Peeters & De Roeck 1999) of both directions together: the output correlations
R_k = E[y_{t+k} y_t^T] (y = (a2, a3) linearly detrended, the sum over the sample pairs
that avoid gaps divided by their number) fill a block Toeplitz matrix of ``lag_duration``
block rows; its SVD truncated at model order n gives the observability matrix, whose
shift invariance gives the state matrix A, whose eigenvalues mu give the poles
lambda = rate ln(mu): f = |lambda| / 2 pi, zeta = -Re(lambda) / |lambda|, and the mode
shape at the sensor C psi. Orders 4, 6, ... ``max_order`` make the stabilisation
diagram: a pole is stable at order n when a pole of order n - 2 lies within
``stable_frequency`` in frequency, ``stable_damping`` in damping (relative, at least
``stable_damping_floor`` absolute) and has a MAC of at least ``stable_mac`` with it.
A mode's estimate is the median, over the orders, of the stable pole nearest its Welch
peak inside its search band (the same band, with the same halfway cut between the
members of a resonant pair) and within ``pole_tolerance`` Welch bins of the peak; at
least three orders must hold one. Each mode's damping is its own pole's: a neighbour 1 %
away in frequency is a pole of its own, with
a different shape, where a random-decrement fit on a band-passed signal saw a beat (that
estimator, used before, read the damping of a 0.30 % stay low: see doc/vibration-method.md).

The members of a resonant pair take their poles from the model of their own direction
alone (v1 from a2's correlations, w2 from a3's; the same sums, the other direction left
out). At 1 % damping their half-power bands (2 zeta f, about 0.0045 Hz) overlap their
spacing (0.002 Hz) twice over; the model of both directions then often splits them into
poles of mixed shape or leaves them unstable at most orders, and the median over 10 records
of w2's damping fell 23 % low. Each direction carries one member strongly and the other
weakly (the aerodynamic coupling mixes them by about a fifth in amplitude), so its own
model holds one dominant pole in the member's half of the band (doc/vibration-method.md).
Where its own direction's model holds no stable pole there in three orders (the partner's
share of that direction strong), the model of both directions decides, as for the others.

Uncertainty. Delete-one-group jackknife: the window is split into ``groups`` contiguous
time blocks; the correlations of every block are summed separately (sample pairs that
start in it), the identification repeated on the correlations without each block in
turn, and sigma^2 = (G - 1)/G * sum (x_i - mean)^2. Each sigma is at least the
asymptotic standard deviation of an efficient estimator of a lightly damped mode under
broadband excitation from a record of length T (the valid samples' duration): the
analytic signal of such a mode is a complex Ornstein-Uhlenbeck process whose decay rate
and frequency are known to variance zeta omega / T, hence sqrt(zeta / (2 pi f T)) for
the damping ratio and sqrt(zeta f / (2 pi T)) [Hz] for the frequency (60 simulated
single-mode records: SSI-cov's scatter is 1.2 and 1.1 times these). A 95 % interval is
``interval_factor`` (Student t, G - 1 degrees of freedom) times sigma. This counts the
scatter that the random excitation causes; not model-form errors (non-stationary wind,
a mode the model does not hold).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# scipy.signal and scipy.stats are imported where used: together about 0.6 s, which every
# command-line process and node start would pay for nothing (doc/building.md).
from ..errors import InputError


@dataclass(frozen=True)
class IdentificationSettings:
    """Parameters of :func:`identify_modes` (durations in seconds).

    Attributes:
        segment_duration: longest Welch segment [s] (the bin width is its inverse); a
            window shorter than two of them uses half its length, and shorter segments
            still where gaps leave fewer than three.
        band: relative half-width of the frequency search band [-].
        min_prominence: least ratio of the peak PSD to the band's median PSD [-].
        groups: jackknife groups [-].
        lag_duration: block rows of the SSI-cov Toeplitz matrix, as a duration [s]
            (32 s: 64 rows at 2 Hz, about three periods of w1; the block Toeplitz matrix
            is 2 x 64 square).
        max_order: highest SSI model order (orders 4, 6, ... up to it) [-].
        stable_frequency, stable_damping, stable_mac: stabilisation criteria between
            consecutive orders: relative frequency and damping change, least MAC [-].
        stable_damping_floor: the damping change allowed however light the damping
            (0.05 %: 5 % of a damping of 0.01 % would ask for more agreement than the
            orders of a lightly damped, strongly excited mode give) [-].
        pole_tolerance: a stable pole is the mode's within this many Welch bins of its
            peak [-].
    """

    segment_duration: float = 2048.0
    band: float = 0.12
    min_prominence: float = 4.0
    groups: int = 8
    lag_duration: float = 32.0
    max_order: int = 40
    stable_frequency: float = 0.01
    stable_damping: float = 0.05
    stable_mac: float = 0.98
    stable_damping_floor: float = 5e-4
    pole_tolerance: float = 3.0

    def __post_init__(self) -> None:
        if not self.segment_duration > 0.0:
            raise InputError("segment_duration must be > 0 s")
        if not 0.0 < self.band < 0.5:
            raise InputError("band must lie in (0, 0.5)")
        if self.groups < 3:
            raise InputError("groups must be at least 3")
        if not self.lag_duration > 0.0:
            raise InputError("lag_duration must be > 0 s")
        if self.max_order < 6 or self.max_order % 2:
            raise InputError("max_order must be an even number >= 6")
        if not (0.0 < self.stable_frequency < 0.1 and 0.0 < self.stable_damping < 1.0
                and 0.0 < self.stable_mac < 1.0 and self.pole_tolerance > 0.0):
            raise InputError("stabilisation criteria out of range")


@dataclass(frozen=True)
class ModeEstimate:
    """One identified mode.

    Attributes:
        label: mode label (v1, w1, ...).
        identified: False when no clear Welch peak stood in the band or no stable pole
            at it (then all numbers are nan and ``reason`` says why).
        frequency, frequency_sigma: natural frequency and its standard uncertainty [Hz].
        damping_ratio, damping_sigma: total (structural + aerodynamic) damping ratio and
            its standard uncertainty [-], as estimated (it may be negative: see
            ``damping_flag`` of the window analysis).
        prominence: Welch peak PSD over the band's median PSD [-].
        resolution: Welch bin width [Hz].
        orders: model orders whose stable pole made the estimate [-].
        reason: why not identified, or "".
        groups: jackknife groups used (the degrees of freedom of sigma are groups - 1).
        near_node: the sensor sits near a node of the mode (set by the window analysis,
            :func:`.health.analyse_window`): its damping is marked and left out of the
            combinations and the trend.
        damping_flag: why the damping ratio is not a physical one, or "" (set by the
            window analysis: a negative estimate where the stay is stable).
    """

    label: str
    identified: bool
    frequency: float
    frequency_sigma: float
    damping_ratio: float
    damping_sigma: float
    prominence: float
    resolution: float
    orders: int = 0
    reason: str = ""
    groups: int = 0
    near_node: bool = False
    damping_flag: str = ""

    @property
    def interval_factor(self) -> float:
        """Half-width of the 95 % interval in units of sigma (Student t, groups - 1 dof)."""
        from scipy.stats import t as student_t

        return float(student_t.ppf(0.975, max(self.groups - 1, 1)))

    @property
    def damping_usable(self) -> bool:
        """The damping is a number to combine, trend and publish: identified, finite, the
        sensor not near a node of the mode, not flagged."""
        return (self.identified and math.isfinite(self.damping_ratio) and not self.near_node
                and not self.damping_flag)


def _jackknife(full: float, partial: np.ndarray) -> float:
    partial = partial[np.isfinite(partial)]
    g = len(partial)
    if g < 3 or not math.isfinite(full):
        return math.nan
    return float(math.sqrt((g - 1) / g * np.sum((partial - partial.mean()) ** 2)))


def pieces(valid: np.ndarray | None, count: int) -> list[tuple[int, int]]:
    """The runs [start, end) of valid samples (one run of ``count`` when ``valid`` is
    None)."""
    if valid is None:
        return [(0, count)]
    edges = np.diff(np.concatenate([[0], np.asarray(valid, np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


def detrended(x: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
    """``x`` [any unit, (..., n)] less its least-squares line through the valid samples;
    zero where not valid."""
    x = np.asarray(x, dtype=float)
    n = x.shape[-1]
    t = np.arange(n, dtype=float)
    use = np.ones(n, bool) if valid is None else np.asarray(valid, bool)
    tu = t[use]
    design = np.stack([np.ones_like(tu), tu - tu.mean()], axis=1)
    rows = x.reshape(-1, n)
    coef = np.linalg.lstsq(design, rows[:, use].T, rcond=None)[0]
    line = coef[0][:, None] + coef[1][:, None] * (t - tu.mean())[None, :]
    out = rows - line
    out[:, ~use] = 0.0
    return out.reshape(x.shape)


def welch_segments(x: np.ndarray, rate: float, segment_duration: float,
                   valid: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-segment PSDs of Welch's method: frequencies [Hz], segment centres [s],
    PSDs [(m/s^2)^2/Hz] of shape (frequencies, segments), the segments that overlap a
    sample not ``valid`` left out.

    Without gaps their mean over segments is ``scipy.signal.welch(x, rate, nperseg=...,
    detrend="linear")`` (Hann window, 50 % overlap).
    """
    nperseg = int(round(segment_duration * rate))
    if len(x) < nperseg:
        raise InputError(f"window of {len(x) / rate:.0f} s is shorter than one Welch segment "
                         f"({segment_duration:g} s)")
    data = np.asarray(x, float) if valid is None else np.where(valid, x, 0.0)
    from scipy.signal import spectrogram

    freqs, centres, psd = spectrogram(data, fs=rate, window="hann", nperseg=nperseg,
                                      noverlap=nperseg // 2, detrend="linear",
                                      scaling="density", mode="psd")
    if valid is not None:
        bad = np.concatenate([[0], np.cumsum(~np.asarray(valid, bool))])
        starts = np.arange(psd.shape[1]) * (nperseg - nperseg // 2)
        keep = bad[starts + nperseg] - bad[starts] == 0
        centres, psd = centres[keep], psd[:, keep]
    return freqs, centres, psd


def search_band(expected: float, band: float, partners: tuple[float, ...] = ()
                ) -> tuple[float, float]:
    """(low, high) [Hz] of the search band of a mode expected at ``expected`` [Hz]:
    +/- ``band`` relative, ended halfway to a partner of the other family inside it."""
    low, high = expected * (1 - band), expected * (1 + band)
    for p in partners:
        if low < p < high and p != expected:
            if p > expected:
                high = min(high, 0.5 * (expected + p))
            else:
                low = max(low, 0.5 * (expected + p))
    return low, high


def _peak(freqs: np.ndarray, own: np.ndarray, other: np.ndarray, expected: float,
          band: float, partners: tuple[float, ...] = ()) -> tuple[float, float]:
    """(frequency [Hz], prominence) of the mode near ``expected`` in the ``own`` PSD.

    ``partners`` are the expected frequencies [Hz] of the other family's modes. When one
    of them lies inside the band (a resonant pair such as v1/w2), the band ends halfway
    to it: near the onset the pair's lightly damped coupled mode carries more power in
    the partner's direction than in its own, so a comparison of the two directions
    would reject it, while the halfway cut alone keeps each label on its side of the
    pair. Otherwise only bins where the own direction carries at least as much power as
    the other (``own >= other``) can hold the peak, so that a mode of the other family
    the coupling shows in this direction too is not taken for this family's mode. The
    highest such bin, if it is a local maximum of the whole spectrum (at a band edge it
    is often a neighbour's shoulder, but a peak may sit just inside a halfway cut), is
    refined by a parabola through log(own) at it and its neighbours.
    """
    low, high = search_band(expected, band, partners)
    near = [p for p in partners if expected * (1 - band) < p < expected * (1 + band)
            and p != expected]
    inside = np.flatnonzero((freqs >= low) & (freqs <= high))
    if len(inside) < 3:
        return math.nan, 0.0
    allowed = inside if near else inside[own[inside] >= other[inside]]
    if len(allowed) == 0:
        return math.nan, 0.0
    k = allowed[np.argmax(own[allowed])]
    prominence = float(own[k] / np.median(own[inside]))
    # the highest bin must be a maximum of the whole spectrum: at an edge it is often a
    # neighbour's shoulder (the coupled mode beside w2's cut), but a peak may also sit
    # just inside a halfway cut
    if k in (0, len(own) - 1) or own[k - 1] > own[k] or own[k + 1] > own[k]:
        return math.nan, prominence
    y0, y1, y2 = np.log(own[k - 1:k + 2])
    curvature = y0 - 2.0 * y1 + y2
    shift = 0.5 * (y0 - y2) / curvature if curvature < 0.0 else 0.0
    return float(freqs[k] + shift * (freqs[1] - freqs[0])), prominence


def band_pass(x: np.ndarray, rate: float, centre: float, half_width: float) -> np.ndarray:
    """Zero-phase 4th-order Butterworth band-pass of ``x`` around ``centre`` [Hz]."""
    low, high = centre * (1.0 - half_width), centre * (1.0 + half_width)
    high = min(high, 0.499 * rate)
    from scipy.signal import butter, sosfiltfilt

    sos = butter(4, [low, high], btype="bandpass", fs=rate, output="sos")
    return sosfiltfilt(sos, x - np.mean(x))


def window_spectra(x: np.ndarray, rate: float, settings: IdentificationSettings,
                   valid: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(frequencies [Hz], per-segment PSDs) of one direction's signal, with the segment
    length the settings give for its duration, halved while gaps leave fewer than three
    segments (computed once per window and direction, shared by the modes sought in
    it)."""
    segment = min(settings.segment_duration, 0.5 * len(x) / rate)
    while True:
        freqs, _, psd = welch_segments(x, rate, segment, valid)
        if psd.shape[1] >= 3 or segment * rate < 64:
            return freqs, psd
        segment *= 0.5


def locate(own: tuple[np.ndarray, np.ndarray], other: tuple[np.ndarray, np.ndarray],
           expected: float, settings: IdentificationSettings,
           partners: tuple[float, ...] = ()) -> tuple[float, float, float, tuple[float, float]]:
    """(frequency [Hz], prominence, bin width [Hz], search band [Hz]) of the Welch peak of
    the mode near ``expected`` [Hz] whose motion is along the direction of the spectra
    ``own`` (``other``: those of the other direction; both from :func:`window_spectra`;
    ``partners``: the other family's expected frequencies, see :func:`_peak`)."""
    freqs, s_own = own
    frequency, prominence = _peak(freqs, s_own.mean(axis=1), other[1].mean(axis=1),
                                  expected, settings.band, partners)
    return (frequency, prominence, float(freqs[1] - freqs[0]),
            search_band(expected, settings.band, partners))


def correlation_sums(y: np.ndarray, valid: np.ndarray | None, lags: int, groups: int
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Per time block g the sums S[g, k] = sum over t in block g of y[:, t + k] y[:, t]^T
    (k = 0 .. ``lags``, pairs with both samples valid) and their pair counts N[g, k].

    ``y`` (channels, n) is zero where not valid. One FFT cross-correlation per block and
    channel pair (exact to rounding); blocks are contiguous, equal in length."""
    channels, n = y.shape
    from scipy.fft import next_fast_len

    size = next_fast_len(n + lags + 1, real=True)
    mask = np.ones(n) if valid is None else np.asarray(valid, float)
    edges = (np.arange(groups + 1) * n) // groups
    whole = np.fft.rfft(np.vstack([y, mask[None, :]]), size, axis=1)
    sums = np.empty((groups, lags + 1, channels, channels))
    counts = np.empty((groups, lags + 1))
    for g in range(groups):
        part = np.zeros((channels + 1, n))
        part[:channels, edges[g]:edges[g + 1]] = y[:, edges[g]:edges[g + 1]]
        part[channels, edges[g]:edges[g + 1]] = mask[edges[g]:edges[g + 1]]
        block = np.conj(np.fft.rfft(part, size, axis=1))
        for a in range(channels):
            for b in range(channels):
                sums[g, :, a, b] = np.fft.irfft(whole[a] * block[b], size)[:lags + 1]
        counts[g] = np.fft.irfft(whole[channels] * block[channels], size)[:lags + 1]
    return sums, np.rint(counts)


@dataclass(frozen=True)
class Poles:
    """The stable poles of one SSI-cov stabilisation diagram.

    Attributes:
        orders: model order of each pole [-]; frequency [Hz]; damping [-]; shape: the
            mode shape at the sensor (channels, poles), complex.
    """

    orders: np.ndarray
    frequency: np.ndarray
    damping: np.ndarray
    shape: np.ndarray


def _mac(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """MAC of each column of ``a`` with each of ``b``: (columns a, columns b)."""
    cross = np.abs(a.conj().T @ b) ** 2
    return cross / np.outer(np.sum(np.abs(a) ** 2, axis=0), np.sum(np.abs(b) ** 2, axis=0))


def toeplitz_svd(correlations: np.ndarray, rows: int
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(U, singular values) of the block Toeplitz matrix T[a, b] = R_{rows + a - b}
    (a, b = 0 .. rows - 1) of output correlations R_0 .. R_2rows, shape
    (2 rows + 1, channels, channels), R_k = E[y_{t+k} y_t^T]."""
    channels = correlations.shape[1]
    index = rows + np.arange(rows)[:, None] - np.arange(rows)[None, :]
    toeplitz = correlations[index].transpose(0, 2, 1, 3).reshape(rows * channels,
                                                                  rows * channels)
    u, s, _ = np.linalg.svd(toeplitz)
    return u, s


def state_poles(u: np.ndarray, s: np.ndarray, channels: int, order: int, rate: float
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(frequency [Hz], damping ratio [-], shape at the sensor (channels, poles)) of the
    poles in the upper half plane of the order-``order`` model from :func:`toeplitz_svd`:
    the observability matrix O = U_n S_n^(1/2) gives A by least squares on its shift (O
    without its last block row times A = O without its first), C its first block row."""
    o = u[:, :order] * np.sqrt(s[:order])
    a = np.linalg.lstsq(o[:-channels], o[channels:], rcond=None)[0]
    mu, vectors = np.linalg.eig(a)
    upper = mu.imag > 0.0
    lam = np.log(mu[upper]) * rate
    return (np.abs(lam) / (2.0 * math.pi), -lam.real / np.abs(lam),
            o[:channels] @ vectors[:, upper])


def ssi_cov(correlations: np.ndarray, rows: int, rate: float,
            settings: IdentificationSettings) -> Poles:
    """Stable poles of covariance-driven SSI from output correlations R_0 .. R_2rows
    (see :func:`toeplitz_svd`) at ``rate`` [Hz], orders 4, 6, ... ``max_order``."""
    channels = correlations.shape[1]
    u, s = toeplitz_svd(correlations, rows)
    kept: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]] = []
    previous = None
    # an order above the Toeplitz matrix's rank less one block row repeats the last model
    # (one direction alone at 1 Hz: 32 rows), which would count as stable at every order
    top = min(settings.max_order, channels * (rows - 1))
    for order in range(4, top + 1, 2):
        f, z, shape = state_poles(u, s, channels, order, rate)
        if previous is not None and len(f) and len(previous[0]):
            pf, pz, pshape = previous
            near = np.argmin(np.abs(f[:, None] - pf[None, :]), axis=1)
            mac = _mac(shape, pshape)[np.arange(len(f)), near]
            stable = ((np.abs(pf[near] / f - 1.0) < settings.stable_frequency)
                      & (np.abs(pz[near] - z) < np.maximum(settings.stable_damping * np.abs(z),
                                                           settings.stable_damping_floor))
                      & (mac >= settings.stable_mac))
            if stable.any():
                kept.append((order, f[stable], z[stable], shape[:, stable]))
        previous = (f, z, shape)
    if not kept:
        return Poles(np.zeros(0, int), np.zeros(0), np.zeros(0),
                     np.zeros((channels, 0), complex))
    return Poles(np.concatenate([np.full(len(k[1]), k[0]) for k in kept]),
                 np.concatenate([k[1] for k in kept]), np.concatenate([k[2] for k in kept]),
                 np.concatenate([k[3] for k in kept], axis=1))


def pick(poles: Poles, frequency: float, band: tuple[float, float], tolerance: float
         ) -> tuple[float, float, int]:
    """(frequency [Hz], damping ratio [-], orders) of the mode at ``frequency`` [Hz]: the
    medians over the orders of the stable pole nearest it inside ``band`` [Hz] and within
    ``tolerance`` [Hz] of it (nan and 0 when no order holds one)."""
    distance = np.abs(poles.frequency - frequency)
    inside = ((poles.frequency >= band[0]) & (poles.frequency <= band[1])
              & (distance <= tolerance))
    chosen_f, chosen_z = [], []
    for order in np.unique(poles.orders):
        at = np.flatnonzero((poles.orders == order) & inside)
        if len(at):
            j = at[np.argmin(distance[at])]
            chosen_f.append(poles.frequency[j])
            chosen_z.append(poles.damping[j])
    if not chosen_f:
        return math.nan, math.nan, 0
    return float(np.median(chosen_f)), float(np.median(chosen_z)), len(chosen_f)


def identify_modes(in_plane: np.ndarray, out_of_plane: np.ndarray, rate: float,
                   expected: dict[str, float],
                   settings: IdentificationSettings | None = None,
                   valid: np.ndarray | None = None) -> dict[str, ModeEstimate]:
    """Identify every mode of ``expected`` ({label: expected frequency [Hz]}).

    Args:
        in_plane, out_of_plane: acceleration along a2 and a3 [m/s^2], uniformly sampled
            (bias and slow drift may remain: the signals are detrended).
        rate: sample rate [Hz].
        expected: where to look, e.g. the model's frequencies.
        settings: window and method parameters.
        valid: per sample, False in a gap (those samples are skipped; their values are
            not read); None: all valid.
    """
    settings = settings or IdentificationSettings()
    valid = None if valid is None or np.all(valid) else np.asarray(valid, bool)
    y = detrended(np.vstack([in_plane, out_of_plane]), valid)
    spectra = {"v": window_spectra(y[0], rate, settings, valid),
               "w": window_spectra(y[1], rate, settings, valid)}
    partners = {label: tuple(f for k, f in expected.items() if k[0] != label[0]
                             and abs(f / guess - 1.0) < settings.band)
                for label, guess in expected.items()}
    found = {}
    for label, guess in expected.items():  # modes outside a resonant pair first
        if not partners[label]:
            other = "w" if label[0] == "v" else "v"
            found[label] = locate(spectra[label[0]], spectra[other], guess, settings)
    # A tension change moves every frequency alike: the pair's expected frequencies are
    # moved by the ratio the other modes show, so that its halfway cut (see _peak) lies
    # between the members wherever the stay's frequencies have gone.
    ratios = [f[0] / expected[k] for k, f in found.items()
              if math.isfinite(f[0]) and f[1] >= settings.min_prominence]
    scale = float(np.median(ratios)) if ratios else 1.0
    for label, guess in expected.items():
        if partners[label]:
            other = "w" if label[0] == "v" else "v"
            found[label] = locate(spectra[label[0]], spectra[other], scale * guess,
                                  settings, tuple(scale * f for f in partners[label]))
    found = {label: found[label] for label in expected}
    peaks = {k: f[0] for k, f in found.items()
             if math.isfinite(f[0]) and f[1] >= settings.min_prominence}

    n = y.shape[1]
    # a short window takes fewer block rows (each block of the jackknife must still hold
    # several lag spans); below what the highest order needs no mode can be identified
    rows = min(int(round(settings.lag_duration * rate)), n // (2 * settings.groups))
    if rows < settings.max_order // 2 + 1:
        return {label: ModeEstimate(label, False, math.nan, math.nan, math.nan, math.nan,
                                    f[1], f[2], reason=(
                                        f"window of {n / rate:g} s too short for the "
                                        f"subspace model of order {settings.max_order}"))
                for label, f in found.items()}
    groups = settings.groups
    sums, counts = correlation_sums(y, valid, 2 * rows, groups)

    def diagrams(channels: slice) -> tuple[Poles, list[Poles]]:
        # the whole window's stable poles and those without each jackknife group
        s, total_n = sums[:, :, channels, channels], counts.sum(axis=0)
        total_s = s.sum(axis=0)
        return (ssi_cov(total_s / total_n[:, None, None], rows, rate, settings),
                [ssi_cov((total_s - s[g]) / (total_n - counts[g])[:, None, None], rows, rate,
                         settings) for g in range(groups)])

    # A member of a resonant pair takes the model of its own direction alone (see the
    # module doc); every other mode the model of both directions.
    models = {"both": diagrams(slice(0, 2))}
    for family, channel in (("v", 0), ("w", 1)):
        if any(partners[label] for label in expected if label[0] == family):
            models[family] = diagrams(slice(channel, channel + 1))
    duration = (n if valid is None else int(np.count_nonzero(valid))) / rate

    out = {}
    for label, (peak, prominence, resolution, band) in found.items():
        if label not in peaks:
            if math.isfinite(peak) or prominence == 0.0:
                why = (f"no peak standing {settings.min_prominence:g}x above the band "
                       f"(prominence {prominence:.2g})")
            else:
                why = ("no peak of its own in the band (its highest bin is on a neighbour's "
                       "flank)")
            out[label] = ModeEstimate(label, False, math.nan, math.nan, math.nan, math.nan,
                                      prominence, resolution, reason=why)
            continue
        tolerance = settings.pole_tolerance * resolution
        poles, partial = models[label[0] if partners[label] else "both"]
        frequency, zeta, orders = pick(poles, peak, band, tolerance)
        if orders < 3 and partners[label]:  # its own direction holds no stable pole there
            poles, partial = models["both"]
            frequency, zeta, orders = pick(poles, peak, band, tolerance)
        if orders < 3:
            out[label] = ModeEstimate(label, False, math.nan, math.nan, math.nan, math.nan,
                                      prominence, resolution, orders, reason=(
                                          f"no stable pole in the band of the Welch peak "
                                          f"{peak:.5f} Hz (in {orders} of the model orders; "
                                          "3 needed)"))
            continue
        # a partial model is held to the whole window's rule: a pole stable in three orders
        parts = np.array([(f, z) if held >= 3 else (math.nan, math.nan)
                          for f, z, held in (pick(p, frequency, band, tolerance)
                                             for p in partial)])
        f_sigma = _jackknife(frequency, parts[:, 0])
        z_sigma = _jackknife(zeta, parts[:, 1])
        # no estimator beats an efficient one (see the module doc)
        # (also where too few partials held the pole for a jackknife: nan)
        z_floor = math.sqrt(abs(zeta) / (2.0 * math.pi * frequency * duration))
        f_floor = math.sqrt(abs(zeta) * frequency / (2.0 * math.pi * duration))
        z_sigma = max(z_sigma, z_floor) if math.isfinite(z_sigma) else z_floor
        f_sigma = max(f_sigma, f_floor) if math.isfinite(f_sigma) else f_floor
        out[label] = ModeEstimate(label, True, frequency, f_sigma, zeta, z_sigma, prominence,
                                  resolution, orders, groups=groups)
    return out
