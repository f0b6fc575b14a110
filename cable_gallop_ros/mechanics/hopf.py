"""Hopf points of the trivial state at one direction, and their first Lyapunov coefficient.

The Hopf points are the speeds where the real part of an eigenvalue pair of the linear
problem (:mod:`directions`) crosses zero inside one coefficient set's speed range: the
edges of the unstable windows, and any later crossing of a second pair. At each, the
*first Lyapunov coefficient* (Kuznetsov's formula with the quadratic and cubic forms of
the system with the cubic force law, whose second and third derivatives at rest are those
of eq. 7) gives the type: negative = supercritical (a small stable cycle on the unstable
side), positive = subcritical (an unstable small cycle on the stable side, which turns at
a fold into the large stable cycle of hysteresis). The branches started there are
:mod:`postcritical`'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .directions import SpeedSegment
from .harmonic_balance import WindSetup, span_amplitudes
from .nonlinear import NonlinearModel, ReducedSystem, cubic_expansion

SUPERCRITICAL = "supercritical"
SUBCRITICAL = "subcritical"
#: What an amplitude table's hopf_type holds per direction ("": no onset there).
HOPF_TYPES = (SUPERCRITICAL, SUBCRITICAL, "")


@dataclass(frozen=True)
class HopfPoint:
    """A Hopf bifurcation of the trivial state at one direction.

    Attributes:
        speed: V [m/s]; frequency: w (nondimensional) of the crossing pair.
        onset: True at a window's lower edge (instability begins above), False at its
            upper edge (the trivial state is stable again above).
        growth_slope: d Re(lambda) / dV at the crossing [per nondimensional time per m/s].
        lyapunov_coefficient: l1 (first-order system in nondimensional time, state in
            diameters b, eigenvector normalised to <q, q> = 1).
        type: "supercritical" (l1 < 0) or "subcritical".
        onset_amplitude_coefficient: k of amplitude_ratio ~ k sqrt(|V - V_H|) from the
            normal form [b / sqrt(m/s)], on the side where the small cycle exists.
        cycle_side: "above" or "below": where the small cycles exist.
        segment: the speed segment (coefficient set) of the crossing.
        eigenvector: critical modal amplitudes (complex, unit norm, largest entry real).
    """

    speed: float
    frequency: float
    onset: bool
    growth_slope: float
    lyapunov_coefficient: float
    type: str
    onset_amplitude_coefficient: float
    cycle_side: str
    segment: SpeedSegment = field(repr=False)
    eigenvector: np.ndarray = field(repr=False)


def hopf_points(setup: WindSetup, speed_range: tuple[float, float],
                max_speed: float = 150.0, ratio: float = 1.002
                ) -> list[tuple[float, bool, SpeedSegment]]:
    """Every Hopf point (V [m/s], onset, segment) of the trivial state in ``speed_range``:
    each speed where the real part of one eigen-branch (the eigenvalues with positive
    imaginary part, ranked by frequency) changes sign inside a coefficient set's speed
    range, not only the edges of the unstable windows (a second pair can cross while the
    first is unstable: the cycle born at the first then meets it). ``onset``: the branch
    becomes unstable as V increases. Sampled on a geometric ladder of ``ratio`` and
    refined by Brent's method."""
    from scipy.optimize import brentq  # on use

    low, high = speed_range
    out = []
    for segment in setup.problem.segments:
        a = max(low, segment.low, 0.1)
        b = min(high, segment.high, max_speed)
        if not a < b:
            continue
        count = int(math.ceil(math.log(b / a) / math.log(ratio))) + 1
        speeds = np.minimum(a * ratio ** np.arange(count), b)

        def ranked(values: np.ndarray) -> np.ndarray:
            upper = values[values.imag > 0.0]
            return upper[np.argsort(upper.imag)]

        eig = segment.problem.eigenvalues(speeds)
        rows = [ranked(v) for v in eig]
        width = min(len(r) for r in rows)
        real = np.array([r[:width].real for r in rows])
        for k in range(width):
            changes = np.flatnonzero(np.sign(real[:-1, k]) != np.sign(real[1:, k]))
            for j in changes:
                def growth(v: float, k=k, problem=segment.problem) -> float:
                    return float(ranked(problem.eigenvalues([v])[0])[k].real)
                try:
                    speed = brentq(growth, speeds[j], speeds[j + 1], xtol=1e-9)
                except ValueError:
                    continue
                out.append((float(speed), bool(real[j + 1, k] > real[j, k]), segment))
    return sorted(out, key=lambda item: item[0])


def lyapunov_coefficient(model: NonlinearModel, setup: WindSetup, segment: SpeedSegment,
                         speed: float, frequency: float | None = None
                         ) -> tuple[float, complex, np.ndarray, np.ndarray]:
    """First Lyapunov coefficient l1 of the system at the Hopf speed V [m/s].

    The quadratic and cubic forms B, C come from the system with the cubic force law
    (exact polynomial differences); l1 = Re(<p, C(q,q,qb)> - 2 <p, B(q, A^-1 B(q,qb))>
    + <p, B(qb, (2iw - A)^-1 B(q,q))>) / (2 w) (Kuznetsov, Elements of Applied
    Bifurcation Theory, eq. 3.20), with A q = i w q, A^T p = -i w p, <p, q> = 1,
    <q, q> = 1, the state y / b.

    Returns:
        (l1, i w, q, p).
    """
    wind = setup.wind(speed, segment)
    system = ReducedSystem(model, wind, cubic_expansion(wind))
    b = setup.diameter
    size = 2 * model.size

    def f(y: np.ndarray) -> np.ndarray:
        return system.rhs(0.0, b * y) / b

    a = system.jacobian(np.zeros(size))
    values, vectors = np.linalg.eig(a)
    upper = np.flatnonzero(values.imag > 0.0)
    if frequency is None:
        pick = upper[np.argmin(np.abs(values.real[upper]))]
    else:  # the crossing pair: on the axis, at the given frequency
        pick = upper[np.argmin(np.abs(values[upper] - 1j * frequency))]
    lam = values[pick]
    q = vectors[:, pick] / np.linalg.norm(vectors[:, pick])
    left_values, left_vectors = np.linalg.eig(a.T)
    p = left_vectors[:, np.argmin(np.abs(left_values - lam.conjugate()))]
    p = p / np.conj(np.vdot(p, q))  # <p, q> = conj(p) . q = 1

    def quadratic(y):  # B(y, y) for real y
        return f(y) + f(-y)

    def cubic(y):  # C(y, y, y) for real y
        return (f(2 * y) - 2 * f(y) + 2 * f(-y) - f(-2 * y)) / 2.0

    def bilinear(x, y):  # B(x, y), complex arguments
        def real(u, v):
            return 0.25 * (quadratic(u + v) - quadratic(u - v))
        return (real(x.real, y.real) - real(x.imag, y.imag)
                + 1j * (real(x.real, y.imag) + real(x.imag, y.real)))

    scale = 1e-2  # cubic differences of a polynomial: exact, scaled against overflow
    qr, qi = scale * q.real, scale * q.imag

    def c_aab(u, v):
        return (cubic(u + v) - cubic(u - v) - 2.0 * cubic(v)) / 6.0

    def c_abb(u, v):
        return (cubic(u + v) + cubic(u - v) - 2.0 * cubic(u)) / 6.0

    c_qqqb = (cubic(qr) + c_abb(qr, qi) + 1j * (c_aab(qr, qi) + cubic(qi))) / scale ** 3
    b_qqb = bilinear(q, q.conj()).real
    b_qq = bilinear(q, q)
    omega = lam.imag
    first = np.linalg.solve(a, b_qqb)
    second = np.linalg.solve(2j * omega * np.eye(size) - a, b_qq)
    value = (np.vdot(p, c_qqqb) - 2.0 * np.vdot(p, bilinear(q, first.astype(complex)))
             + np.vdot(p, bilinear(q.conj(), second)))
    return float(value.real / (2.0 * omega)), complex(lam), q, p


def hopf_point(model: NonlinearModel, setup: WindSetup, speed: float, onset: bool,
               segment: SpeedSegment) -> HopfPoint:
    """The :class:`HopfPoint` at V [m/s]: l1, type, growth slope, normal-form amplitude."""
    values = segment.problem.eigenvalues([speed])[0]
    upper = values[values.imag > 0.0]
    crossing = upper[np.argmin(np.abs(upper.real))]
    l1, lam, q, _ = lyapunov_coefficient(model, setup, segment, speed, crossing.imag)
    dv = 1e-4 * max(speed, 1.0)
    growth = [_closest(segment.problem.eigenvalues([v])[0], lam).real
              for v in (speed - dv, speed + dv)]
    slope = (growth[1] - growth[0]) / (2.0 * dv)
    # |z|^2 = -slope (V - V_H) / (w l1); y = 2 Re(z q) (state in b)
    n = model.size
    phases = np.linspace(0.0, 2.0 * np.pi, 64, endpoint=False)
    shape = (q[None, :n] * np.exp(1j * phases)[:, None]).real
    span, _, _ = span_amplitudes(model, shape)
    coefficient = 2.0 * span * math.sqrt(abs(slope / (lam.imag * l1))) if l1 else math.inf
    side = "above" if slope / l1 < 0.0 else "below"
    modal = q[:n] / np.linalg.norm(q[:n])
    big = int(np.argmax(np.abs(modal)))
    modal = modal * abs(modal[big]) / modal[big]
    return HopfPoint(float(speed), float(lam.imag), bool(onset), float(slope), l1,
                     SUPERCRITICAL if l1 < 0.0 else SUBCRITICAL, float(coefficient), side,
                     segment, modal)


def _closest(values: np.ndarray, target: complex) -> complex:
    return complex(values[np.argmin(np.abs(values - target))])
