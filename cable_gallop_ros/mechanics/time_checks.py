"""Time-integration checks of the limit-cycle branches (:mod:`postcritical`).

:func:`time_integration_checks` integrates eq. 10 (scipy ``solve_ivp``) from scaled
states of the largest stable cycle at a speed until the amplitude is stationary and
compares what it settles to with the branches.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .directions import SpeedSegment
from .harmonic_balance import (
    BranchSettings,
    HarmonicBalance,
    cycle_measures,
    span_amplitudes,
    trivial_multiplier,
)
from .nonlinear import NonlinearModel, ReducedSystem
from .postcritical import DirectionBranches

#: Start states of the time-integration checks: the checked cycle's state at phase 0
#: times these factors (a large and a small offset below and above the cycle).
CHECK_FACTORS = (0.5, 0.9, 1.1, 1.5)
_INTEGRATORS = ("DOP853", "RK45")


@dataclass(frozen=True)
class TimeCheck:
    """A long time integration of eq. 10 at one speed, from a scaled cycle state.

    Attributes:
        speed: V [m/s].
        initial_factor: the start state over the checked cycle's state at phase 0 [-].
        initial_amplitude_ratio: the start state's amplitude / b (its free motion over
            the first period) [-].
        amplitude_ratio: the amplitude the integration settled to, over its last two
            periods [-].
        branch_amplitude_ratio: the attractor it is compared with: the stable cycle (or
            0, the trivial state where that is stable too) closest to the result [-].
        deviation: (amplitude_ratio - branch_amplitude_ratio) over
            branch_amplitude_ratio (over the checked cycle's amplitude where the result is
            compared with rest) [-].
        converged: the estimated remaining change (the larger of the Floquet rate's and
            the one the last two changes of the amplitude give) fell below the tolerance
            on two measuring intervals in a row (False: stopped at the period limit).
        remaining: the last estimate of the change still to come, over the checked
            cycle's amplitude [-].
        floquet_multiplier: modulus of the slowest Floquet multiplier excited by an
            offset along the cycle, which sets the length [-].
        periods: integrated time in cycle periods; cable_time_h: the same in hours.
        method: the scipy integrator used; elapsed_s: wall time of the speed's runs [s].
    """

    speed: float
    initial_factor: float
    initial_amplitude_ratio: float
    amplitude_ratio: float
    branch_amplitude_ratio: float
    deviation: float
    converged: bool
    remaining: float
    floquet_multiplier: float
    periods: float
    cable_time_h: float
    method: str
    elapsed_s: float

    def as_json(self) -> dict:
        """The check as the JSON of ``postcritical --json``."""
        return {name: getattr(self, name) for name in self.__dataclass_fields__}


@dataclass(frozen=True)
class _CheckedCycle:
    """The largest stable cycle at one speed, solved there, with its slowest relevant
    decay: state at phase 0 [m, m per nondim. time], period [nondim.], amplitude / b,
    the multiplier's modulus and its decay rate [per nondim. time]."""

    speed: float
    segment: SpeedSegment
    state: np.ndarray
    period: float
    amplitude_ratio: float
    multiplier: float
    rate: float


def time_integration_checks(model: NonlinearModel, result: DirectionBranches,
                            speeds: Sequence[float],
                            factors: Sequence[float] = CHECK_FACTORS,
                            tolerance: float = 1e-3, max_periods: float = 5000.0,
                            rtol: float = 1e-6, settings: BranchSettings = BranchSettings(),
                            progress=None) -> list[TimeCheck]:
    """Integrate eq. 10 at each speed V [m/s] from scaled states of the largest stable
    cycle there and compare the amplitude each run settles to with the branches.

    The cycle is solved at V exactly; each run starts from ``factors`` x its state at
    phase 0 (all runs of a speed integrated together as one system by scipy
    ``solve_ivp``, ``rtol``; the first 10 periods are integrated by DOP853 and by RK45
    and the one needing fewer force evaluations is used: the coefficients held at a
    set's limits put kinks in the force that cost DOP853 many rejected steps).

    Length. An offset along the cycle decays as mu^(t/T) with the slowest Floquet
    multiplier mu it excites (the components of the largest offset of ``factors``, at
    least 10 %, larger than ``tolerance``); the run is measured every interval of whole
    periods with rate x interval >= 0.5 (at least 10 periods, at most ``max_periods``):
    from the change of the amplitude over an interval, dA, the change still to come is
    dA / (exp(rate x interval) - 1), or dA r / (1 - r) with r the ratio of the last two
    changes when that is larger. A run has converged when that is below ``tolerance`` x
    the cycle's amplitude on two intervals in a row; it stops unconverged after
    ``max_periods`` periods.

    ``progress``: callable(done, total) in integrated periods, after each interval.

    Raises:
        InputError: no stable cycle at a speed (nothing periodic to check), a bad
            factor or tolerance, or the integration failed.
    """
    factors = [float(f) for f in factors]
    if not factors or not all(0.0 < f <= 10.0 for f in factors):
        raise InputError("check factors must be numbers in (0, 10]")
    if not 0.0 < tolerance < 0.05:
        raise InputError("the check tolerance must be in (0, 0.05)")
    offset = max(0.1, max(abs(f - 1.0) for f in factors))
    cycles = [_checked_cycle(model, result, float(v), settings, tolerance, offset)
              for v in speeds]
    total = max_periods * len(cycles)
    out = []
    for k, cycle in enumerate(cycles):
        def report(periods: float, k=k) -> None:
            if progress is not None:
                progress(k * max_periods + min(periods, max_periods), total)

        out += _integrate_cycle(model, result, cycle, factors, tolerance, max_periods, rtol,
                                report)
    if progress is not None:
        progress(total, total)
    return out


def _checked_cycle(model: NonlinearModel, result: DirectionBranches, speed: float,
                   settings: BranchSettings, tolerance: float, offset: float
                   ) -> _CheckedCycle:
    """The largest stable cycle at V, solved at V, and the slowest multiplier that an
    offset of ``offset`` x its state excites (components above ``tolerance``)."""
    setup = result.setup
    segment = setup.problem.segment_at(speed)
    if segment is None:
        raise InputError(f"no coefficient set decides at {speed} m/s")
    best = None
    for branch in result.branches:
        if branch.hopf.segment.set_index != segment.set_index:
            continue
        for a, b in zip(branch.points[:-1], branch.points[1:]):
            if a.stable and b.stable and min(a.speed, b.speed) <= speed <= max(a.speed,
                                                                                  b.speed):
                if best is None or max(a.amplitude_ratio, b.amplitude_ratio) > best[0]:
                    best = (max(a.amplitude_ratio, b.amplitude_ratio), a, b, branch)
    if best is None:
        raise InputError(f"no stable cycle at {speed} m/s: nothing periodic to check there")
    _, a, b, branch = best
    hb = HarmonicBalance(model, setup, segment, settings)
    hb.reference = int(np.argmax(np.abs(branch.hopf.eigenvector)))
    z, _ = hb.solve(_interpolate(a.state, b.state, speed),
                    lambda z: (z[-1] - speed, np.eye(len(z))[-1]))
    if z is None:
        raise InputError(f"the cycle at {speed} m/s could not be solved there")
    phi, velocity = hb.monodromy(z)
    values, vectors = np.linalg.eig(phi)
    vectors = vectors / np.linalg.norm(vectors, axis=0)
    state = hb.state_at(z, np.array([0.0]))[0]
    weights = np.abs(np.linalg.solve(vectors, offset * state.astype(complex)))
    weights /= np.linalg.norm(state)
    nontrivial = np.ones(len(values), dtype=bool)
    nontrivial[trivial_multiplier(values, vectors, velocity)] = False
    excited = nontrivial & (weights > tolerance)
    moduli = np.abs(values[excited if excited.any() else nontrivial])
    multiplier = float(moduli.max())
    if multiplier >= 1.0:
        raise InputError(f"the cycle at {speed} m/s is not stable once solved there")
    period = 2.0 * np.pi / float(z[-2])
    amplitude = cycle_measures(hb, z)["amplitude_ratio"]
    return _CheckedCycle(speed, segment, state, period, amplitude, multiplier,
                         -math.log(multiplier) / period)


def _integrate_cycle(model: NonlinearModel, result: DirectionBranches, cycle: _CheckedCycle,
                     factors: list[float], tolerance: float, max_periods: float,
                     rtol: float, report) -> list[TimeCheck]:
    from scipy.integrate import solve_ivp  # on use

    started = time.perf_counter()
    setup = result.setup
    n = model.size
    system = ReducedSystem(model, setup.wind(cycle.speed, cycle.segment))
    runs = len(factors)
    period = cycle.period
    interval = period * min(max(10.0, math.ceil(0.5 / (cycle.rate * period))),
                            math.floor(max_periods))
    growth = math.exp(cycle.rate * interval) - 1.0
    samples = 512  # over the last two periods: the peak within 1e-4 of a sinusoid's

    def rhs(t, y):
        y = y.reshape(runs, 2 * n)
        q, p = y[:, :n], y[:, n:]
        return np.concatenate([p, system.acceleration(q, p)], axis=1).ravel()

    def amplitudes(solution, end: float) -> np.ndarray:
        times = end - 2.0 * period + 2.0 * period * np.arange(samples) / samples
        y = solution.sol(times).reshape(runs, 2 * n, samples)
        return np.array([span_amplitudes(model, y[k, :n].T)[0] for k in range(runs)])

    def step(y0, start, method, length=interval):
        solution = solve_ivp(rhs, (start, start + length), y0, method=method, rtol=rtol,
                             atol=1e-9 * setup.diameter, dense_output=True)
        if not solution.success:
            raise InputError(f"time integration at {cycle.speed} m/s failed: "
                             f"{solution.message}")
        return solution

    y = np.concatenate([f * cycle.state for f in factors])
    trials = [step(y, 0.0, method, min(10.0 * period, interval)).nfev
              for method in _INTEGRATORS]
    method = _INTEGRATORS[int(np.argmin(trials))]
    solution = step(y, 0.0, method)
    first = solution.sol(np.linspace(0.0, period, samples // 2)).reshape(runs, 2 * n, -1)
    initial = [span_amplitudes(model, first[k, :n].T)[0] / setup.diameter
               for k in range(runs)]
    t = interval
    previous = amplitudes(solution, t) / setup.diameter
    below = np.zeros(runs, dtype=int)
    last_change = np.full(runs, np.inf)
    remaining = np.full(runs, math.inf)
    done: dict[int, tuple[float, float, float]] = {}  # run -> (amplitude, remaining, time)
    while len(done) < runs and t < max_periods * period - 1e-9 * period:
        solution = step(solution.y[:, -1], t, method)
        t += interval
        now = amplitudes(solution, t) / setup.diameter
        change = now - previous
        remaining = np.abs(change) / growth / cycle.amplitude_ratio
        # The measured decay too, not only the Floquet rate: a slower one (the ratio of
        # two successive changes closer to 1) keeps the run going, so that the check
        # does not rest on the branch's own multiplier alone.
        ratio = np.abs(change) / np.maximum(np.abs(last_change), 1e-300)
        measured = np.where(ratio < 1.0, np.abs(change) * ratio / np.maximum(1.0 - ratio,
                                                                              1e-12), 0.0)
        remaining = np.maximum(remaining, measured / cycle.amplitude_ratio)
        last_change = change
        below = np.where(remaining < tolerance, below + 1, 0)
        for k in range(runs):
            if k not in done and below[k] >= 2:
                done[k] = (float(now[k]), float(remaining[k]), t)
        previous = now
        report(t / period)
    candidates = [cycle.amplitude_ratio] + [
        a for a in result.stable_amplitudes(cycle.speed)
        if abs(a - cycle.amplitude_ratio) > 0.05 * cycle.amplitude_ratio]
    if float(cycle.segment.problem.growth_rate([cycle.speed])[0]) < 0.0:
        candidates.append(0.0)  # the trivial state is stable too
    elapsed = time.perf_counter() - started
    seconds = 1.0 / model.reference_frequency
    out = []
    for k, factor in enumerate(factors):
        amplitude, left, end = done.get(k, (float(previous[k]), float(remaining[k]), t))
        branch = float(min(candidates, key=lambda a: abs(a - amplitude)))
        deviation = (amplitude - branch) / (branch or cycle.amplitude_ratio)
        out.append(TimeCheck(cycle.speed, factor, float(initial[k]), amplitude, branch,
                             deviation, k in done, left, cycle.multiplier, end / period,
                             end * seconds / 3600.0, method, elapsed))
    return out


def _interpolate(a: np.ndarray, b: np.ndarray, speed: float) -> np.ndarray:
    if a[-1] == b[-1]:
        return a.copy()
    t = (speed - a[-1]) / (b[-1] - a[-1])
    return a + t * (b - a)
