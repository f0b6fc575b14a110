"""Response levels of one window: RMS and peak acceleration, modal displacement amplitudes.

Per axis (a1, a2, a3 after undoing the sensor's axis map): RMS and peak of the linearly
detrended acceleration [m/s^2] (bias, gravity and slow drift removed).

Per mode: the acceleration of its own direction (a2 for v modes, a3 for w modes) is
band-passed around the mode's frequency (identified, else the model's); the displacement
at the sensor is that acceleration divided by omega^2; dividing by the mode shape at the
sensor psi(s_sensor) and multiplying by the shape's largest value gives the displacement
amplitude at the antinode, reported as a ratio to the diameter b. ``amplitude_ratio`` uses
the largest band-passed value of the window (zero to peak); ``rms_ratio`` the
sinusoid-equivalent sqrt(2) * RMS.

Near a node. Where |psi(s_sensor)| is below ``near_node_fraction`` (default 0.2) of its
largest value the sensor is near a node of that mode: the mode is marked ``near_node`` and
its amplitude does not drive the window's level, which then comes from the modes the
sensor sees (``seen``). The gain max|psi| / |psi(s_sensor)| multiplies every error of the
sensor's amplitude (noise, a neighbour's leakage in the band) and the position error:
close to a node psi ~ psi'(s0) (s - s0), so an error ds of the sensor's abscissa changes
the antinode amplitude by ds / |s - s0|. For a mode with n half-waves |psi| / max ~
n pi |s - s0|; at the fraction 0.2 the sensor is 0.2 / (n pi) of the span from the node
(3.2 % for n = 2, 22 m on a 700 m stay) and an abscissa off by 1 % of the span changes
the second mode's amplitude by 31 %; nearer the node the error has no bound (a sensor at
|psi| = 0.0016 of the maximum read 23 times the true amplitude and set ERROR).

Acceptance limit. The default is a zero-to-peak displacement amplitude of 0.5 b at any
point of the span, a serviceability (user comfort) criterion. It is the figure usually
attributed to the PTI recommendations for stay cables (PTI DC45.1) and the FHWA study of
wind-induced vibration of stay cables (FHWA-HRT-05-083, August 2007, whose appendix I
surveyed 50 users' comfort against simulated cable motion of varied mode, amplitude and
velocity). Neither amplitude clause could be read from here (of DC45.1-18 only the
rain-wind Scruton criterion of its commentary C5.2.3.2 was seen), so treat 0.5 b as a
configurable project default, not a quotation. It is no structural (fatigue) limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..sensors.accelerometer import MIN_WINDOW_SAMPLES
from .identify import band_pass, detrended, pieces
from .stay import StayModel

LEVELS = ("OK", "WARN", "ERROR")
#: Shortest stretch between gaps that is band-passed [samples] (sosfiltfilt's padding):
#: the shortest window the accelerometer's parameters accept.
_SHORTEST = MIN_WINDOW_SAMPLES
#: The level of a window whose sensor sits near a node of every mode.
NOT_ASSESSED = "NOT_ASSESSED"


@dataclass(frozen=True)
class AcceptanceLimits:
    """Limits of the response levels.

    Attributes:
        amplitude_ratio: largest displacement amplitude / diameter b [-] (ERROR at or above).
        warn_fraction: WARN at or above this fraction of the limit [-].
        bandpass: relative half-width of the modal band-pass [-].
        near_node_fraction: a mode whose |psi| at the sensor is below this fraction of
            its largest |psi| is near a node: marked, and left out of the level (see the
            module doc for the default) [-].
    """

    amplitude_ratio: float = 0.5
    warn_fraction: float = 0.8
    bandpass: float = 0.15
    near_node_fraction: float = 0.2

    def __post_init__(self) -> None:
        if not self.amplitude_ratio > 0.0 or not 0.0 < self.warn_fraction < 1.0:
            raise InputError("amplitude_ratio must be > 0 and warn_fraction in (0, 1)")
        if not 0.0 <= self.near_node_fraction < 1.0:
            raise InputError("near_node_fraction must lie in [0, 1)")


@dataclass(frozen=True)
class ModeAmplitude:
    """Displacement amplitude of one mode in one window.

    Attributes:
        frequency: frequency used [Hz]; shape_at_sensor: psi(s_sensor) [-].
        sensor_amplitude: largest displacement at the sensor [m].
        amplitude_ratio: largest antinode displacement / b [-].
        rms_ratio: sqrt(2) RMS antinode displacement / b [-].
        near_node: the sensor is near a node of the mode (|psi| below
            ``near_node_fraction`` of its maximum): the amplitude is unreliable and does
            not drive the window's level.
        level: OK, WARN or ERROR of this amplitude against the limits.
    """

    frequency: float
    shape_at_sensor: float
    sensor_amplitude: float
    amplitude_ratio: float
    rms_ratio: float
    near_node: bool
    level: str


@dataclass(frozen=True)
class ResponseStatistics:
    """Response of one window.

    Attributes:
        rms, peak: per local axis (a1, a2, a3) [m/s^2].
        modes: {label: ModeAmplitude}.
        level: the worst level of the modes the sensor sees (not near a node);
            NOT_ASSESSED when it sees none. worst: the seen mode of the largest amplitude
            ("" when none).
        limit_ratio: the limit used (amplitude / b).
        seen: the modes that set the level, in model order; near_node: the others.
    """

    rms: tuple[float, float, float]
    peak: tuple[float, float, float]
    modes: dict[str, ModeAmplitude]
    level: str
    worst: str
    limit_ratio: float
    seen: tuple[str, ...] = ()
    near_node: tuple[str, ...] = ()

    @property
    def peak_ratio(self) -> float:
        """The largest amplitude / b of the seen modes (nan when none is seen)."""
        return max((self.modes[k].amplitude_ratio for k in self.seen), default=math.nan)


def _near_node(psi: float, biggest: float, limits: AcceptanceLimits) -> bool:
    return abs(psi) < limits.near_node_fraction * biggest


def sensor_modes(stay: StayModel, position: float, limits: AcceptanceLimits
                 ) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(the modes a sensor at s/l ``position`` sees, those it is near a node of), in
    model order."""
    near = {k: _near_node(float(stay.shape_at(k, position)), stay.shape_maximum(k), limits)
            for k in stay.labels}
    return (tuple(k for k in stay.labels if not near[k]),
            tuple(k for k in stay.labels if near[k]))


def response_statistics(local: np.ndarray, rate: float, stay: StayModel, position: float,
                        frequencies: dict[str, float] | None = None,
                        limits: AcceptanceLimits = AcceptanceLimits(),
                        valid: np.ndarray | None = None) -> ResponseStatistics:
    """Levels of one window of local accelerations.

    Args:
        local: accelerations along (a1, a2, a3) [m/s^2], shape (3, k), uniform at ``rate``.
        rate: sample rate [Hz].
        stay: the stay's model (mode shapes, diameter, model frequencies).
        position: sensor abscissa s/l [-].
        frequencies: {label: f [Hz]} to use instead of the model's (e.g. identified ones).
        limits: the acceptance limits.
        valid: per sample, False in a gap (left out: detrended and band-passed piece by
            piece); None: all valid.
    """
    if valid is None:
        from scipy.signal import detrend  # imported here: see identify's imports

        x = detrend(np.asarray(local, dtype=float), axis=1, type="linear")
        parts = [x]
    else:
        x = detrended(local, valid)
        parts = [x[:, a:b] for a, b in pieces(valid, x.shape[1]) if b - a >= _SHORTEST]
        if not parts:
            raise InputError("no stretch of the window is long enough for the modal "
                             "band-pass")
    joined = np.concatenate(parts, axis=1)
    rms = tuple(float(v) for v in np.sqrt(np.mean(joined * joined, axis=1)))
    peak = tuple(float(v) for v in np.max(np.abs(joined), axis=1))
    diameter = stay.config.cable.diameter
    limit = limits.amplitude_ratio
    model = stay.frequencies_hz()
    modes = {}
    for label in stay.labels:
        f = (frequencies or {}).get(label, model[label])
        if not math.isfinite(f):
            f = model[label]
        omega2 = (2.0 * math.pi * f) ** 2
        axis = 1 if label[0] == "v" else 2
        y = np.concatenate([band_pass(part[axis], rate, f, limits.bandpass)
                            for part in parts])
        psi = float(stay.shape_at(label, position))
        biggest = stay.shape_maximum(label)
        near = _near_node(psi, biggest, limits)
        gain = biggest / max(abs(psi), 1e-12) / diameter
        at_sensor = float(np.max(np.abs(y)) / omega2)
        ratio = at_sensor * gain
        rms_ratio = float(math.sqrt(2.0) * np.std(y) / omega2) * gain
        level = ("ERROR" if ratio >= limit else
                 "WARN" if ratio >= limits.warn_fraction * limit else "OK")
        modes[label] = ModeAmplitude(f, psi, at_sensor, ratio, rms_ratio, near, level)
    seen, near = sensor_modes(stay, position, limits)
    if not seen:
        return ResponseStatistics(rms, peak, modes, NOT_ASSESSED, "", limit, seen, near)
    worst = max(seen, key=lambda k: modes[k].amplitude_ratio)
    level = max((modes[k].level for k in seen), key=LEVELS.index)
    return ResponseStatistics(rms, peak, modes, level, worst, limit, seen, near)
